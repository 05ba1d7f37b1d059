//! The README's command lines list exactly the flags the binary accepts: every leaf subcommand of
//! `jetcodesign` (found by walking `--help`) has a README line, every long flag its `--help` shows is on
//! that line, and every flag on that line is one the binary accepts.

use std::collections::BTreeSet;

use jc_testkit::Cli;

fn help(path: &[String]) -> String {
    let mut args: Vec<String> = path.to_vec();
    args.push("--help".into());
    Cli::new(env!("CARGO_BIN_EXE_jetcodesign")).ok(&args)
}

/// The lines of one `Name:` section of clap's help (until the next unindented line).
fn section<'a>(help: &'a str, name: &str) -> Vec<&'a str> {
    let mut lines = help.lines().skip_while(|l| l.trim_end() != name);
    if lines.next().is_none() {
        return Vec::new();
    }
    lines
        .take_while(|l| l.is_empty() || l.starts_with(' '))
        .filter(|l| !l.trim().is_empty())
        .collect()
}

fn subcommands(help: &str) -> Vec<String> {
    section(help, "Commands:")
        .iter()
        .filter(|l| l.starts_with("  ") && !l.starts_with("   "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(str::to_string)
        .collect()
}

/// Long flags (`--name`) in a piece of text.
fn long_flags(text: &str) -> BTreeSet<String> {
    let mut flags = BTreeSet::new();
    let bytes = text.as_bytes();
    let mut i = 0;
    while let Some(at) = text[i..].find("--") {
        let start = i + at;
        let mut end = start + 2;
        while end < bytes.len() && (bytes[end].is_ascii_alphanumeric() || bytes[end] == b'-') {
            end += 1;
        }
        let before_ok =
            start == 0 || !(bytes[start - 1].is_ascii_alphanumeric() || bytes[start - 1] == b'-');
        if end > start + 2 && before_ok && bytes[start + 2].is_ascii_alphabetic() {
            flags.insert(text[start..end].to_string());
        }
        i = end.max(start + 2);
    }
    flags
}

fn leaves(path: Vec<String>, out: &mut Vec<(Vec<String>, BTreeSet<String>)>) {
    let text = help(&path);
    let subs = subcommands(&text);
    if subs.is_empty() {
        let mut flags: BTreeSet<String> = section(&text, "Options:")
            .iter()
            .flat_map(|l| {
                // Only the flag column, not flags quoted in a description.
                let column = l.trim_start().split("  ").next().unwrap_or("");
                long_flags(column)
            })
            .collect();
        flags.remove("--help");
        flags.remove("--version");
        out.push((path, flags));
    } else {
        for sub in subs {
            let mut p = path.clone();
            p.push(sub);
            leaves(p, out);
        }
    }
}

/// Every `jetcodesign …` command line in the README's code blocks, with its indented continuation lines.
/// `[ROBOT]` stands for the robot option group a code line `# ROBOT: …` spells out.
fn readme_commands() -> Vec<String> {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("README.md");
    let mut commands: Vec<String> = Vec::new();
    let mut in_block = false;
    let mut continuing = false;
    let mut robot_group = None;
    for line in readme.lines() {
        if line.trim_start().starts_with("```") {
            in_block = !in_block;
            continuing = false;
            continue;
        }
        if !in_block {
            continue;
        }
        if let Some(group) = line.trim_start().strip_prefix("# ROBOT:") {
            robot_group = Some(group.trim().to_string());
            continuing = false;
            continue;
        }
        let code = line.split(" # ").next().unwrap_or("");
        if let Some(at) = code.find("jetcodesign ") {
            // Several commands may share a line; each starts at its own `jetcodesign `.
            for part in code[at..]
                .split("jetcodesign ")
                .filter(|p| !p.trim().is_empty())
            {
                commands.push(part.trim().to_string());
            }
            continuing = true;
        } else if continuing && line.starts_with(' ') && !code.trim().is_empty() {
            let last = commands.last_mut().expect("a command to continue");
            last.push(' ');
            last.push_str(code.trim());
        } else {
            continuing = false;
        }
    }
    let uses_group = commands.iter().any(|c| c.contains("[ROBOT]"));
    assert!(
        !uses_group || robot_group.is_some(),
        "the README uses [ROBOT] but no `# ROBOT:` line defines it"
    );
    if let Some(group) = robot_group {
        for command in &mut commands {
            *command = command.replace("[ROBOT]", &group);
        }
    }
    commands
}

#[test]
fn readme_lists_every_flag_of_every_command() {
    let mut found = Vec::new();
    leaves(Vec::new(), &mut found);
    assert!(
        found.len() >= 10,
        "walked only {} subcommands: {found:?}",
        found.len()
    );
    let commands = readme_commands();
    let mut problems = Vec::new();
    for (path, flags) in &found {
        let prefix = path.join(" ");
        let lines: Vec<&String> = commands
            .iter()
            .filter(|c| {
                c.starts_with(&prefix)
                    && c[prefix.len()..].chars().next().is_none_or(|ch| ch == ' ')
            })
            .collect();
        if lines.is_empty() {
            problems.push(format!(
                "`jetcodesign {prefix}` has no command line in the README"
            ));
            continue;
        }
        let documented: BTreeSet<String> = lines.iter().flat_map(|l| long_flags(l)).collect();
        for flag in flags.difference(&documented) {
            problems.push(format!(
                "`jetcodesign {prefix}` accepts {flag}, which its README line does not list"
            ));
        }
        for flag in documented.difference(flags) {
            problems.push(format!(
                "the README lists {flag} for `jetcodesign {prefix}`, which does not accept it"
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "README and --help disagree:\n{}",
        problems.join("\n")
    );
}
