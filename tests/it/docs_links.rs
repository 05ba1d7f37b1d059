//! Every relative link of the user documents (README.md, GUIDE.md, docs/*.md) leads somewhere:
//! `[text](path)` and `![alt](path)` name an existing file inside the repository, and a
//! `#anchor` names a heading of the target Markdown file (GitHub's slug of it). Links in code
//! blocks and code spans are not links; `http(s):` and `mailto:` links are not checked.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Markdown text with fenced code blocks blanked out and code spans removed, line by line.
fn prose_lines(text: &str) -> Vec<String> {
    let mut in_fence = false;
    text.lines()
        .map(|line| {
            if line.trim_start().starts_with("```") {
                in_fence = !in_fence;
                return String::new();
            }
            if in_fence {
                return String::new();
            }
            // Drop `code spans` (an odd backtick out is left as it is).
            let mut out = String::new();
            let mut rest = line;
            while let Some(open) = rest.find('`') {
                let Some(close) = rest[open + 1..].find('`') else {
                    break;
                };
                out.push_str(&rest[..open]);
                rest = &rest[open + 1 + close + 1..];
            }
            out.push_str(rest);
            out
        })
        .collect()
}

/// GitHub's anchor of a heading: markup dropped, lower case, every character but letters,
/// digits, `-`, `_` and spaces removed, spaces turned into `-`.
fn slug(heading: &str) -> String {
    // A link in a heading keeps its text only.
    let mut text = String::new();
    let mut rest = heading;
    while let Some(open) = rest.find('[') {
        match rest[open..].find("](").and_then(|mid| {
            rest[open + mid..]
                .find(')')
                .map(|close| (open + mid, open + mid + close))
        }) {
            Some((mid, close)) => {
                text.push_str(&rest[..open]);
                text.push_str(&rest[open + 1..mid]);
                rest = &rest[close + 1..];
            }
            None => break,
        }
    }
    text.push_str(rest);
    text.trim()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, '-' | '_' | ' '))
        .flat_map(char::to_lowercase)
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of a Markdown file's headings (ATX `#` headings outside code blocks), with
/// GitHub's `-1`, `-2`, … for repeated ones.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let mut in_fence = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
            continue;
        }
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if in_fence || !(1..=6).contains(&hashes) || !line[hashes..].starts_with(' ') {
            continue;
        }
        let base = slug(&line[hashes..]);
        let mut anchor = base.clone();
        let mut n = 0;
        while found.contains(&anchor) {
            n += 1;
            anchor = format!("{base}-{n}");
        }
        found.insert(anchor);
    }
    found
}

/// The targets of the inline links and images of a Markdown text, with their line numbers.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut targets = Vec::new();
    for (i, line) in prose_lines(text).iter().enumerate() {
        let mut rest = line.as_str();
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(close) = after.find(')') else { break };
            // `[text](target "title")`: the target is the first word.
            let target = after[..close].split_whitespace().next().unwrap_or("");
            targets.push((i + 1, target.to_string()));
            rest = &after[close + 1..];
        }
    }
    targets
}

/// What is wrong with the relative links of one Markdown file under `root`.
fn broken_links(root: &Path, file: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let name = file
        .strip_prefix(root)
        .unwrap_or(file)
        .display()
        .to_string();
    let root = root.canonicalize().expect("repository root");
    let mut problems = Vec::new();
    for (line, target) in link_targets(&text) {
        if target.is_empty() {
            problems.push(format!("{name}:{line}: ``: a link without a target"));
            continue;
        }
        if target.contains("://") || target.starts_with("mailto:") {
            continue;
        }
        let (path, anchor) = match target.split_once('#') {
            Some((p, a)) => (p, Some(a)),
            None => (target.as_str(), None),
        };
        let resolved: PathBuf = if path.is_empty() {
            file.to_path_buf()
        } else {
            file.parent().expect("a file's folder").join(path)
        };
        let Ok(resolved) = resolved.canonicalize() else {
            problems.push(format!("{name}:{line}: `{target}`: no file {path}"));
            continue;
        };
        if !resolved.starts_with(&root) {
            problems.push(format!(
                "{name}:{line}: `{target}`: points outside the repository"
            ));
            continue;
        }
        let Some(anchor) = anchor else { continue };
        if resolved.extension().is_none_or(|e| e != "md") {
            problems.push(format!(
                "{name}:{line}: `{target}`: an anchor into a file that is not Markdown"
            ));
            continue;
        }
        let target_text = std::fs::read_to_string(&resolved).expect("a Markdown file");
        if !anchors(&target_text).contains(anchor) {
            problems.push(format!(
                "{name}:{line}: `{target}`: {} has no heading with the anchor #{anchor}",
                resolved.strip_prefix(&root).unwrap_or(&resolved).display()
            ));
        }
    }
    problems
}

/// README.md, GUIDE.md and every docs/*.md of a repository.
fn user_documents(root: &Path) -> Vec<PathBuf> {
    let mut files = vec![root.join("README.md"), root.join("GUIDE.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .map(|e| e.expect("a docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

#[test]
fn every_relative_link_of_the_documents_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = user_documents(root);
    assert!(files.len() >= 8, "too few documents found: {files:?}");
    let mut checked = 0;
    let mut problems = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).expect("a document");
        checked += link_targets(&text).len();
        problems.extend(broken_links(root, file));
    }
    // The README and the guide link to each other and into docs/: a parser that found no
    // links would pass vacuously.
    assert!(checked >= 50, "only {checked} links found");
    assert!(
        problems.is_empty(),
        "broken links:\n{}",
        problems.join("\n")
    );
}

#[test]
fn slugs_follow_github() {
    assert_eq!(slug(" Co-design studies"), "co-design-studies");
    assert_eq!(
        slug(" The dashboard server (`jetcodesign serve`)"),
        "the-dashboard-server-jetcodesign-serve"
    );
    assert_eq!(
        slug(" Flight fidelity: the lab's jet and the lab's controller"),
        "flight-fidelity-the-labs-jet-and-the-labs-controller"
    );
    assert_eq!(
        slug(" Steady-state (μ + 1) NSGA-II"),
        "steady-state-μ--1-nsga-ii"
    );
    assert_eq!(slug(" See [the guide](GUIDE.md) now"), "see-the-guide-now");
    let repeated = anchors("# A\n## Notes\n```\n# not a heading\n```\n### Notes\n");
    assert_eq!(repeated, ["a", "notes", "notes-1"].map(String::from).into());
}

#[test]
fn broken_links_are_reported() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let root = dir.path().join("repo");
    std::fs::create_dir_all(root.join("docs")).unwrap();
    std::fs::write(root.join("docs/a.md"), "# Alpha\n## Beta gamma\n").unwrap();
    std::fs::write(root.join("pic.png"), b"png").unwrap();
    std::fs::write(dir.path().join("elsewhere.md"), "# Elsewhere\n").unwrap();
    let doc = root.join("README.md");
    std::fs::write(
        &doc,
        "# Top\n\
         [ok](docs/a.md) [ok](docs/a.md#beta-gamma) ![ok](pic.png) [ok](#top) [web](https://x.org/y)\n\
         `[code span](missing.md)`\n\
         ```\n[in a block](missing.md)\n```\n\
         [no file](docs/b.md) [no heading](docs/a.md#delta) ![no image](gone.png)\n\
         [no local heading](#bottom) [outside](../elsewhere.md) [image anchor](pic.png#top) []()\n",
    )
    .unwrap();
    let problems = broken_links(&root, &doc);
    let found: Vec<Vec<&str>> = problems
        .iter()
        .map(|p| p.splitn(4, ": ").collect())
        .collect();
    assert_eq!(
        found,
        [
            ["README.md:7", "`docs/b.md`", "no file docs/b.md"],
            [
                "README.md:7",
                "`docs/a.md#delta`",
                "docs/a.md has no heading with the anchor #delta"
            ],
            ["README.md:7", "`gone.png`", "no file gone.png"],
            [
                "README.md:8",
                "`#bottom`",
                "README.md has no heading with the anchor #bottom"
            ],
            [
                "README.md:8",
                "`../elsewhere.md`",
                "points outside the repository"
            ],
            [
                "README.md:8",
                "`pic.png#top`",
                "an anchor into a file that is not Markdown"
            ],
            ["README.md:8", "``", "a link without a target"],
        ],
        "{problems:#?}"
    );
}
