//! The crate's stages are one-way: every `crate::` path (also inside `use crate::{…}` groups, and
//! `super::` chains that climb to the crate root) in a file under `src/` names a module of its
//! own stage or of one above it in the stage table of `src/lib.rs`, and every top module of
//! `lib.rs` sits in exactly one stage.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The stage table of `lib.rs`'s doc comment: stage names in order with their modules.
fn parse_stages(lib: &str) -> Result<Vec<(String, Vec<String>)>, String> {
    let mut rows = lib
        .lines()
        .map(str::trim)
        .skip_while(|l| *l != "//! | stage | modules |");
    if rows.next().is_none() {
        return Err("lib.rs has no `//! | stage | modules |` table".into());
    }
    let mut stages = Vec::new();
    for row in rows.skip(1) {
        let Some(row) = row.strip_prefix("//! |") else {
            break;
        };
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let (name, modules) = match cells.as_slice() {
            [name, modules, ""] => (name, modules),
            _ => {
                return Err(format!(
                    "stage table row '{row}' is not `| stage | modules |`"
                ));
            }
        };
        let modules: Vec<String> = modules
            .split_whitespace()
            .map(|m| m.trim_matches('`').to_string())
            .collect();
        stages.push((name.to_string(), modules));
    }
    if stages.is_empty() {
        return Err("the stage table of lib.rs has no rows".into());
    }
    Ok(stages)
}

/// The top modules `lib.rs` declares (`mod x;` / `pub mod x;`).
fn declared_modules(lib: &str) -> Vec<String> {
    lib.lines()
        .filter_map(|l| {
            let l = l.trim();
            let l = l.strip_prefix("pub ").unwrap_or(l);
            let name = l.strip_prefix("mod ")?.strip_suffix(';')?;
            Some(name.trim().to_string())
        })
        .collect()
}

/// `src` with comments, string and char literals blanked out (newlines kept), so that only code
/// is scanned and its braces balance.
fn code_only(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < c.len() {
        if c[i] == '/' && c.get(i + 1) == Some(&'/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '/' && c.get(i + 1) == Some(&'*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if c[i] == '\n' {
                        out.push('\n');
                    }
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (i == 0
                || !is_ident(c[i - 1])
                || (c[i - 1] == 'b' && (i < 2 || !is_ident(c[i - 2]))))
            && matches!(c.get(i + 1), Some('"') | Some('#'))
            && raw_string_end(&c, i + 1).is_some()
        {
            let end = raw_string_end(&c, i + 1).unwrap();
            out.extend(c[i..end].iter().filter(|&&ch| ch == '\n'));
            out.push_str("\"\"");
            i = end;
        } else if c[i] == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    i += 1;
                }
                if c.get(i) == Some(&'\n') {
                    out.push('\n');
                }
                i += 1;
            }
            out.push_str("\"\"");
            i += 1;
        } else if c[i] == '\'' {
            // A char literal ('x', '\n', '\u{..}'), else a lifetime or label.
            let end = if c.get(i + 1) == Some(&'\\') {
                (i + 3..c.len()).find(|&j| c[j] == '\'').map(|j| j + 1)
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 3)
            } else {
                None
            };
            match end {
                Some(end) => {
                    out.push_str("' '");
                    i = end;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// End (exclusive) of a raw string whose `#`s or quote start at `start`.
fn raw_string_end(c: &[char], start: usize) -> Option<usize> {
    let hashes = c[start..].iter().take_while(|&&ch| ch == '#').count();
    if c.get(start + hashes) != Some(&'"') {
        return None;
    }
    let mut j = start + hashes + 1;
    while j < c.len() {
        if c[j] == '"'
            && c[j + 1..]
                .iter()
                .take(hashes)
                .filter(|&&h| h == '#')
                .count()
                == hashes
        {
            return Some(j + 1 + hashes);
        }
        j += 1;
    }
    None
}

fn is_ident(ch: char) -> bool {
    ch.is_alphanumeric() || ch == '_'
}

/// A path segment at `i` (after whitespace): its text and where it ends.
fn segment(c: &[char], mut i: usize) -> (String, usize) {
    while i < c.len() && c[i].is_whitespace() {
        i += 1;
    }
    let start = i;
    while i < c.len() && is_ident(c[i]) {
        i += 1;
    }
    (c[start..i].iter().collect(), i)
}

/// `::` at `i` (after whitespace): where it ends.
fn colons(c: &[char], mut i: usize) -> Option<usize> {
    while i < c.len() && c[i].is_whitespace() {
        i += 1;
    }
    (c.get(i) == Some(&':') && c.get(i + 1) == Some(&':')).then_some(i + 2)
}

/// The first segment of each item of the `{…}` group opening at `i`.
fn group_heads(c: &[char], i: usize) -> Vec<String> {
    let mut heads = Vec::new();
    let mut depth = 0;
    let mut expect_head = true;
    let mut j = i;
    while j < c.len() {
        match c[j] {
            '{' => {
                depth += 1;
                if depth == 1 {
                    expect_head = true;
                }
            }
            '}' => {
                depth -= 1;
                if depth == 0 {
                    break;
                }
            }
            ',' if depth == 1 => expect_head = true,
            ch if depth == 1 && expect_head && is_ident(ch) => {
                let (head, end) = segment(c, j);
                heads.push(head);
                expect_head = false;
                j = end;
                continue;
            }
            _ => {}
        }
        j += 1;
    }
    heads
}

/// The top modules the code of one file names through the crate root: `crate::x`, the items of
/// `crate::{x, y::z}`, and `super::…::x` where the `super`s climb out of `module` (the file's
/// module path, e.g. `["plant", "start"]`) and the inline modules around them.
fn crate_references(src: &str, module: &[String]) -> Vec<String> {
    let c: Vec<char> = code_only(src).chars().collect();
    let mut found = Vec::new();
    // Brace depths at which inline `mod name {` bodies opened.
    let mut inline: Vec<usize> = Vec::new();
    let mut depth = 0;
    let mut i = 0;
    while i < c.len() {
        match c[i] {
            '{' => {
                depth += 1;
                i += 1;
                continue;
            }
            '}' => {
                if inline.last() == Some(&depth) {
                    inline.pop();
                }
                depth -= 1;
                i += 1;
                continue;
            }
            ch if is_ident(ch) && (i == 0 || !is_ident(c[i - 1])) => {}
            _ => {
                i += 1;
                continue;
            }
        }
        let (word, end) = segment(&c, i);
        let mut next = end;
        match word.as_str() {
            "mod" => {
                let (_, after_name) = segment(&c, end);
                let k = (after_name..c.len()).find(|&k| !c[k].is_whitespace());
                if k.is_some_and(|k| c[k] == '{') {
                    inline.push(depth + 1);
                }
            }
            "crate" | "super" => {
                // Climb: `crate` goes to the root, each `super` one module up.
                let mut level = if word == "crate" {
                    Some(0)
                } else {
                    (module.len() + inline.len()).checked_sub(1)
                };
                let mut at = colons(&c, end);
                while let Some(after) = at {
                    let (seg, seg_end) = segment(&c, after);
                    if seg == "super" {
                        level = level.and_then(|l: usize| l.checked_sub(1));
                        at = colons(&c, seg_end);
                        next = seg_end;
                        continue;
                    }
                    if level == Some(0) {
                        if seg.is_empty() && c.get(after..).is_some() {
                            let brace = (after..c.len()).find(|&k| !c[k].is_whitespace());
                            if let Some(b) = brace.filter(|&b| c[b] == '{') {
                                found.extend(group_heads(&c, b));
                            }
                        } else if !seg.is_empty() {
                            found.push(seg);
                        }
                    }
                    break;
                }
            }
            _ => {}
        }
        i = next;
    }
    found
}

/// The module path of a file under `src/`: `plant/mod.rs` → plant, `plant/start.rs` →
/// plant::start, `sim.rs` → sim.
fn module_path(relative: &Path) -> Vec<String> {
    let mut parts: Vec<String> = relative
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let file = parts.pop().unwrap_or_default();
    let stem = file.strip_suffix(".rs").unwrap_or(&file);
    if stem != "mod" {
        parts.push(stem.to_string());
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Every violation of the stage order: modules in no stage or in two, table entries that are no
/// module, and per file each edge from a stage to one below it (or to a root item).
fn violations(lib: &str, files: &[(PathBuf, String)]) -> Vec<String> {
    let stages = match parse_stages(lib) {
        Ok(s) => s,
        Err(e) => return vec![e],
    };
    let declared = declared_modules(lib);
    let mut problems = Vec::new();
    let mut stage_of: BTreeMap<String, usize> = BTreeMap::new();
    for (k, (name, modules)) in stages.iter().enumerate() {
        for m in modules {
            if let Some(other) = stage_of.insert(m.clone(), k) {
                problems.push(format!(
                    "module `{m}` is in stage {} and in stage {name}",
                    stages[other].0
                ));
            }
            if !declared.contains(m) {
                problems.push(format!(
                    "stage {name} lists `{m}`, which lib.rs does not declare"
                ));
            }
        }
    }
    for m in &declared {
        if !stage_of.contains_key(m) {
            problems.push(format!("top module `{m}` is in no stage of lib.rs's table"));
        }
    }
    for (relative, src) in files {
        let module = module_path(relative);
        let Some(top) = module.first() else {
            continue; // lib.rs: the root and its re-exports, above every stage
        };
        let Some(&from) = stage_of.get(top) else {
            continue; // reported above as a module in no stage
        };
        for target in crate_references(src, &module) {
            let shown = relative.display();
            match stage_of.get(&target) {
                Some(&to) if to > from => problems.push(format!(
                    "src/{shown}: stage {} uses crate::{target} of the later stage {}",
                    stages[from].0, stages[to].0
                )),
                Some(_) => {}
                None => problems.push(format!(
                    "src/{shown}: crate::{target} is no module of a stage (inside the crate, \
                     name items by their module, not by a root re-export)"
                )),
            }
        }
    }
    problems
}

#[test]
fn every_stage_uses_only_itself_and_the_stages_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    let mut paths = Vec::new();
    rust_files(&src, &mut paths);
    paths.sort();
    let files: Vec<(PathBuf, String)> = paths
        .iter()
        .filter(|p| p.file_name().is_some_and(|f| f != "lib.rs") || p.parent() != Some(&src))
        .map(|p| {
            let relative = p.strip_prefix(&src).unwrap().to_path_buf();
            (relative, std::fs::read_to_string(p).unwrap())
        })
        .collect();
    // Guard against a scan that sees nothing: the closed loop names all four stages.
    assert!(files.len() > 30, "{} files under src/", files.len());
    let flight = files
        .iter()
        .find(|(p, _)| p == Path::new("flight/mod.rs"))
        .expect("src/flight/mod.rs");
    let seen = crate_references(&flight.1, &module_path(&flight.0));
    for stage_module in ["jets", "plant", "mpc", "objectives"] {
        assert!(seen.iter().any(|s| s == stage_module), "{seen:?}");
    }
    let problems = violations(&lib, &files);
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

// The checker itself, on made-up crates.

const LIB: &str = "\
//! | stage | modules |
//! |---|---|
//! | low | `a` `b` |
//! | high | `c` |

pub mod a;
mod b;
pub mod c;
";

fn one_file(path: &str, src: &str) -> Vec<String> {
    violations(LIB, &[(PathBuf::from(path), src.to_string())])
}

#[test]
fn paths_in_groups_nested_modules_and_super_chains_are_found() {
    let src = "use crate::{a::x, b, c::{y, z}};\n\
               fn f() { crate::a::g(); let s = \"crate::c\"; } // crate::c\n\
               /* crate::c */ mod tests { use super::super::b; use super::*; }\n\
               fn h<'a>(x: &'a str) -> [char; 2] { ['{', '\\''] }";
    assert_eq!(
        crate_references(src, &["a".to_string()]),
        ["a", "b", "c", "a", "b"]
    );
    // One level deeper the same `super::super` stays inside `a`.
    assert_eq!(
        crate_references(
            "mod tests { use super::super::c; }",
            &["a".to_string(), "x".to_string()]
        ),
        Vec::<String>::new()
    );
    assert_eq!(
        crate_references("mod tests { use super::super::c; }", &["a".to_string()]),
        ["c"]
    );
}

#[test]
fn an_edge_to_a_later_stage_is_reported_with_its_file() {
    assert!(one_file("a/mod.rs", "use crate::b::x;").is_empty());
    assert!(one_file("c.rs", "use crate::{a, b::y};").is_empty());
    assert_eq!(
        one_file("b.rs", "use crate::{a::x, c::y};"),
        ["src/b.rs: stage low uses crate::c of the later stage high"]
    );
    assert_eq!(
        one_file("a/deep.rs", "fn f() { super::super::c::g() }"),
        ["src/a/deep.rs: stage low uses crate::c of the later stage high"]
    );
    assert_eq!(one_file("c.rs", "use crate::Item;").len(), 1);
}

#[test]
fn a_module_outside_the_table_is_reported() {
    let lib = LIB.replace("`a` `b`", "`a`");
    assert_eq!(
        violations(&lib, &[]),
        ["top module `b` is in no stage of lib.rs's table"]
    );
    let lib = LIB.replace("`c` |", "`c` `d` |");
    assert_eq!(
        violations(&lib, &[]),
        ["stage high lists `d`, which lib.rs does not declare"]
    );
    assert_eq!(violations("pub mod a;", &[]).len(), 1);
}
