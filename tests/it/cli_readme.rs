//! The documents' command lines agree with the binary. GUIDE.md holds the command synopses:
//! every leaf subcommand of `jetcodesign` (found by walking `--help`) has a line there, every long
//! flag its `--help` shows is on that line, and every flag on that line is one the binary accepts.
//! The README's own `jetcodesign` lines (its tour) name real subcommands and only flags they
//! accept.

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
            // Only the flag column of the lines naming an option, not flags quoted in a
            // description (which `--help` prints on the lines below the option's own).
            .filter(|l| l.trim_start().starts_with('-'))
            .flat_map(|l| {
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

/// Every `jetcodesign …` command line in a document's code blocks, with its indented
/// continuation lines (a ` # ` comment ends a line's code). `[ROBOT]` stands for the robot
/// option group a code line `# ROBOT: …` spells out. Quoted arguments are dropped: the flags in
/// `--slurm-extra "--time=…"` are sbatch's, not ours.
fn doc_commands(name: &str) -> Vec<String> {
    let path = format!("{}/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut commands: Vec<String> = Vec::new();
    let mut in_block = false;
    let mut continuing = false;
    let mut robot_group = None;
    for line in text.lines() {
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
        let code = unquoted(line.split(" # ").next().unwrap_or(""));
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
        "{name} uses [ROBOT] but no `# ROBOT:` line defines it"
    );
    if let Some(group) = robot_group {
        for command in &mut commands {
            *command = command.replace("[ROBOT]", &group);
        }
    }
    commands
}

/// A line with every double-quoted string replaced by `""`.
fn unquoted(line: &str) -> String {
    let mut out = String::new();
    for (i, piece) in line.split('"').enumerate() {
        if i % 2 == 0 {
            out.push_str(piece);
        } else {
            out.push_str("\"\"");
        }
    }
    out
}

/// Whether `command` (without the leading `jetcodesign `) is an invocation of `path`.
fn invokes(command: &str, path: &[String]) -> bool {
    let prefix = path.join(" ");
    command.starts_with(&prefix)
        && command[prefix.len()..]
            .chars()
            .next()
            .is_none_or(|ch| ch == ' ')
}

#[test]
fn guide_lists_every_flag_of_every_command() {
    let mut found = Vec::new();
    leaves(Vec::new(), &mut found);
    assert!(
        found.len() >= 10,
        "walked only {} subcommands: {found:?}",
        found.len()
    );
    let commands = doc_commands("GUIDE.md");
    let mut problems = Vec::new();
    for (path, flags) in &found {
        let prefix = path.join(" ");
        let lines: Vec<&String> = commands.iter().filter(|c| invokes(c, path)).collect();
        if lines.is_empty() {
            problems.push(format!(
                "`jetcodesign {prefix}` has no command line in GUIDE.md"
            ));
            continue;
        }
        let documented: BTreeSet<String> = lines.iter().flat_map(|l| long_flags(l)).collect();
        for flag in flags.difference(&documented) {
            problems.push(format!(
                "`jetcodesign {prefix}` accepts {flag}, which its GUIDE.md line does not list"
            ));
        }
        for flag in documented.difference(flags) {
            problems.push(format!(
                "GUIDE.md lists {flag} for `jetcodesign {prefix}`, which does not accept it"
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "GUIDE.md and --help disagree:\n{}",
        problems.join("\n")
    );
}

#[test]
fn readme_commands_use_only_accepted_flags() {
    let mut found = Vec::new();
    leaves(Vec::new(), &mut found);
    let commands = doc_commands("README.md");
    // The README's tour shows at least designs, fly and study commands.
    assert!(
        commands.len() >= 4,
        "only {} jetcodesign lines in the README: {commands:?}",
        commands.len()
    );
    let mut problems = Vec::new();
    for command in &commands {
        let Some((path, flags)) = found.iter().find(|(path, _)| invokes(command, path)) else {
            problems.push(format!(
                "the README's `jetcodesign {command}` names no subcommand"
            ));
            continue;
        };
        for flag in long_flags(command).difference(flags) {
            problems.push(format!(
                "the README uses {flag} with `jetcodesign {}`, which does not accept it",
                path.join(" ")
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "README and --help disagree:\n{}",
        problems.join("\n")
    );
}

#[test]
fn quoted_arguments_are_not_flags() {
    assert_eq!(
        unquoted(r#"run --slurm-extra "--time=1 --qos=x" --db F"#),
        r#"run --slurm-extra "" --db F"#
    );
    let flags = long_flags(&unquoted(r#"run --slurm-extra "--time=1" --db F"#));
    assert_eq!(flags, ["--db", "--slurm-extra"].map(String::from).into());
    assert!(invokes(
        "study run --preset paper-50",
        &["study".into(), "run".into()]
    ));
    assert!(!invokes("study runner", &["study".into(), "run".into()]));
}
