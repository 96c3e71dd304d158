//! Repository checks that run as tests (`cargo test -p xtask`): each failure message says
//! what to change.
//!
//! The function-length check reads every Rust file of `crates/*/src` and `xtask/src` with
//! a small lexer that knows enough Rust to count braces: comments (nested block comments
//! too), string, byte-string and raw-string literals, char literals and lifetimes. Test
//! code is skipped: items under `#[cfg(test)]` or `#[test]` (an out-of-line
//! `#[cfg(test)] mod NAME;` skips its file), and `tests/` and `benches/` folders.

use std::path::{Path, PathBuf};

use crate::root;

/// The longest a non-test function may be, in lines from `fn` to its closing brace.
const MAX_FN_LINES: usize = 120;

/// A function longer than the limit.
#[derive(Debug, PartialEq)]
struct LongFn {
    /// Line of its `fn` keyword, from 1.
    line: usize,
    name: String,
    lines: usize,
}

/// What one file holds for the check.
#[derive(Debug, Default, PartialEq)]
struct Scan {
    long: Vec<LongFn>,
    /// Modules declared `#[cfg(test)] mod NAME;`, whose files are test code.
    test_modules: Vec<String>,
}

/// The tokens that matter for finding function bodies: identifiers (keywords included)
/// and punctuation, each with its line. Literals and comments produce none.
#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Punct(char),
}

/// The tokens of `src`, each with its line (from 1).
fn tokens(src: &str) -> Vec<(Tok, usize)> {
    let c: Vec<char> = src.chars().collect();
    let at = |i: usize| c.get(i).copied().unwrap_or('\0');
    let mut out = Vec::new();
    let mut line = 1;
    let mut i = 0;
    // Moves past `c[from..to]`, counting the newlines in it.
    let advance = |line: &mut usize, from: usize, to: usize| {
        *line += c[from..to.min(c.len())]
            .iter()
            .filter(|&&ch| ch == '\n')
            .count();
        to
    };
    while i < c.len() {
        let ch = c[i];
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            let mut j = i;
            while j < c.len() {
                if c[j] == '/' && at(j + 1) == '*' {
                    depth += 1;
                    j += 2;
                } else if c[j] == '*' && at(j + 1) == '/' {
                    depth -= 1;
                    j += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    j += 1;
                }
            }
            i = advance(&mut line, i, j);
        } else if ch == '"' {
            i = advance(&mut line, i, string_end(&c, i + 1));
        } else if ch == '\'' {
            i = if at(i + 1) == '\\' {
                // An escaped char literal: '\n', '\'', '\u{7FFF}'.
                let mut j = i + 3;
                while j < c.len() && c[j] != '\'' {
                    j += 1;
                }
                j + 1
            } else if at(i + 2) == '\'' {
                i + 3
            } else {
                // A lifetime or a loop label: its name follows as an identifier.
                i + 1
            };
        } else if ch.is_alphabetic() || ch == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let word: String = c[start..i].iter().collect();
            let hashes = (i..c.len()).take_while(|&j| c[j] == '#').count();
            if matches!(word.as_str(), "r" | "br" | "cr") && at(i + hashes) == '"' {
                i = advance(&mut line, i, raw_string_end(&c, i + hashes + 1, hashes));
            } else if matches!(word.as_str(), "b" | "c") && at(i) == '"' {
                // A byte or C string: the `"` is read as a string next.
            } else if word == "b" && at(i) == '\'' {
                // A byte literal: the `'` is read as a char literal next.
            } else if word == "r" && hashes == 1 {
                // A raw identifier, `r#type`: the identifier follows.
                i += 1;
            } else {
                out.push((Tok::Ident(word), line));
            }
        } else if ch.is_ascii_digit() {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
        } else {
            out.push((Tok::Punct(ch), line));
            i += 1;
        }
    }
    out
}

/// The index after the closing quote of a string whose body starts at `i`.
fn string_end(c: &[char], mut i: usize) -> usize {
    while i < c.len() {
        match c[i] {
            '\\' => i += 2,
            '"' => return i + 1,
            _ => i += 1,
        }
    }
    c.len()
}

/// The index after the `"` and `hashes` `#`s that close a raw string whose body starts
/// at `i`.
fn raw_string_end(c: &[char], mut i: usize, hashes: usize) -> usize {
    while i < c.len() {
        if c[i] == '"' && (1..=hashes).all(|k| c.get(i + k) == Some(&'#')) {
            return i + 1 + hashes;
        }
        i += 1;
    }
    c.len()
}

/// The index of the token that closes the bracket opened at `open`.
fn matching(toks: &[(Tok, usize)], open: usize) -> usize {
    let (opener, closer) = match toks[open].0 {
        Tok::Punct('[') => ('[', ']'),
        Tok::Punct('(') => ('(', ')'),
        _ => ('{', '}'),
    };
    let mut depth = 0usize;
    for (k, (t, _)) in toks.iter().enumerate().skip(open) {
        if *t == Tok::Punct(opener) {
            depth += 1;
        } else if *t == Tok::Punct(closer) {
            depth -= 1;
            if depth == 0 {
                return k;
            }
        }
    }
    toks.len() - 1
}

/// The index of the `{` opening the body of the item whose header starts at `from`, or
/// of the `;` that ends it without one (braces inside `(..)` or `[..]` do not count).
fn body_or_end(toks: &[(Tok, usize)], from: usize) -> usize {
    let mut depth = 0usize;
    for (k, (t, _)) in toks.iter().enumerate().skip(from) {
        match t {
            Tok::Punct('(' | '[') => depth += 1,
            Tok::Punct(')' | ']') => depth = depth.saturating_sub(1),
            Tok::Punct('{' | ';') if depth == 0 => return k,
            _ => {}
        }
    }
    toks.len() - 1
}

/// Whether the attribute tokens `attr` (between `[` and `]`) mark test-only code.
fn is_test_attribute(attr: &[(Tok, usize)]) -> bool {
    let ident = |k: usize, s: &str| matches!(attr.get(k), Some((Tok::Ident(w), _)) if w == s);
    let has = |s: &str| attr.iter().any(|(t, _)| *t == Tok::Ident(s.into()));
    (attr.len() == 1 && ident(0, "test")) || (ident(0, "cfg") && has("test") && !has("not"))
}

/// The functions of `src` over `limit` lines, outside test code.
fn scan(src: &str, limit: usize) -> Scan {
    let toks = tokens(src);
    let mut out = Scan::default();
    let mut i = 0;
    while i < toks.len() {
        match &toks[i].0 {
            Tok::Punct('#') => {
                let inner = toks.get(i + 1).map(|t| &t.0) == Some(&Tok::Punct('!'));
                let open = i + 1 + usize::from(inner);
                if toks.get(open).map(|t| &t.0) != Some(&Tok::Punct('[')) {
                    i += 1;
                    continue;
                }
                let close = matching(&toks, open);
                if !is_test_attribute(&toks[open + 1..close]) {
                    i = close + 1;
                } else if inner {
                    // `#![cfg(test)]`: the rest of this module is test code.
                    break;
                } else {
                    i = skip_item(&toks, close + 1, &mut out.test_modules);
                }
            }
            Tok::Ident(kw) if kw == "fn" => {
                if let Some((Tok::Ident(name), _)) = toks.get(i + 1) {
                    let body = body_or_end(&toks, i + 2);
                    if toks[body].0 == Tok::Punct('{') {
                        let lines = toks[matching(&toks, body)].1 - toks[i].1 + 1;
                        if lines > limit {
                            out.long.push(LongFn {
                                line: toks[i].1,
                                name: name.clone(),
                                lines,
                            });
                        }
                    }
                }
                i += 1;
            }
            _ => i += 1,
        }
    }
    out
}

/// The index after the item starting at `from` (more attributes, then a header, then a
/// body or a `;`); records the name of an out-of-line `mod NAME;`.
fn skip_item(toks: &[(Tok, usize)], mut from: usize, test_modules: &mut Vec<String>) -> usize {
    while toks.get(from).map(|t| &t.0) == Some(&Tok::Punct('#')) {
        match toks.get(from + 1) {
            Some((Tok::Punct('['), _)) => from = matching(toks, from + 1) + 1,
            _ => break,
        }
    }
    let end = body_or_end(toks, from);
    if toks.get(end).map(|t| &t.0) == Some(&Tok::Punct('{')) {
        return matching(toks, end) + 1;
    }
    let header: Vec<&Tok> = toks[from..end].iter().map(|(t, _)| t).collect();
    if let Some(k) = header.iter().position(|t| **t == Tok::Ident("mod".into()))
        && let Some(Tok::Ident(name)) = header.get(k + 1)
    {
        test_modules.push(name.clone());
    }
    end + 1
}

/// The Rust files of the workspace's crates, of xtask and of the Python package's crate
/// (`python/`, a workspace of its own) that hold non-test code.
fn source_files() -> Vec<PathBuf> {
    let root = root();
    let mut dirs = vec![root.join("xtask/src"), root.join("python/src")];
    if let Ok(crates) = std::fs::read_dir(root.join("crates")) {
        let mut crates: Vec<PathBuf> = crates.flatten().map(|e| e.path().join("src")).collect();
        crates.sort();
        dirs.extend(crates);
    }
    let mut files = Vec::new();
    for dir in dirs {
        collect_rs(&dir, &mut files);
    }
    files
}

fn collect_rs(dir: &Path, files: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut paths: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
    paths.sort();
    for p in paths {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if p.is_dir() {
            if !matches!(name, "tests" | "benches") {
                collect_rs(&p, files);
            }
        } else if name.ends_with(".rs") {
            files.push(p);
        }
    }
}

/// The folder where the modules declared in `file` live.
fn module_dir(file: &Path) -> PathBuf {
    let parent = file.parent().unwrap_or(Path::new(""));
    match file.file_name().and_then(|n| n.to_str()) {
        Some("lib.rs" | "main.rs" | "mod.rs") => parent.to_path_buf(),
        _ => parent.join(file.file_stem().unwrap_or_default()),
    }
}

/// The non-test functions over `limit` lines in `files`: (file, function).
fn long_functions(files: &[PathBuf], limit: usize) -> Result<Vec<(PathBuf, LongFn)>, String> {
    let mut scans = Vec::new();
    let mut test_files: Vec<PathBuf> = Vec::new();
    for file in files {
        let src = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
        let scan = scan(&src, limit);
        let dir = module_dir(file);
        for m in &scan.test_modules {
            test_files.push(dir.join(format!("{m}.rs")));
            test_files.push(dir.join(m));
        }
        scans.push((file, scan));
    }
    let in_test = |file: &Path| {
        test_files
            .iter()
            .any(|t| file == t || (t.extension().is_none() && file.starts_with(t)))
    };
    Ok(scans
        .into_iter()
        .filter(|(file, _)| !in_test(file))
        .flat_map(|(file, scan)| scan.long.into_iter().map(|f| (file.clone(), f)))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `fn NAME() {`, `filler` lines, `}`: a function of `filler + 2` lines.
    fn function(name: &str, filler: &[&str]) -> String {
        format!("fn {name}() {{\n{}\n}}\n", filler.join("\n"))
    }

    #[test]
    fn braces_in_literals_and_comments_do_not_count() {
        let tricky = [
            r#"    let s = "}}} \" }";"#,
            r##"    let r = r#"}" } "#;"##,
            r#"    let b = b"}"; let c = '}'; let e = '\''; let u = '\u{7D}';"#,
            "    let l: &'static str = \"{\"; // }}}",
            "    /* } /* nested } */ still a comment } */",
            "    let m = \"a string",
            "over two lines }\";",
            "    let k = b'}'; 'outer: loop { break 'outer; }",
            "    let raw_ident = r#type;",
        ];
        let mut filler: Vec<&str> = vec!["    let x = 1;"; 100];
        filler.extend(tricky);
        let src = format!(
            "{}\n{}",
            function("tricky", &filler),
            function("after", &["    let y = '{';"; 3])
        );
        let scan = scan(&src, 10);
        assert_eq!(
            scan.long,
            vec![LongFn {
                line: 1,
                name: "tricky".into(),
                lines: filler.len() + 2
            }],
            "the closing brace of `tricky` is found, and `after` is 5 lines"
        );
    }

    #[test]
    fn the_limit_is_inclusive() {
        let at = function("at_limit", &["    x();"; MAX_FN_LINES - 2]);
        let over = function("over", &["    x();"; MAX_FN_LINES - 1]);
        let scan = scan(&format!("{at}{over}"), MAX_FN_LINES);
        let names: Vec<&str> = scan.long.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["over"]);
        assert_eq!(scan.long[0].lines, MAX_FN_LINES + 1);
        assert_eq!(scan.long[0].line, MAX_FN_LINES + 1);
    }

    #[test]
    fn test_code_and_declarations_are_skipped() {
        let long = ["    x();"; 20];
        let src = format!(
            "trait T {{\n    fn declared(&self, a: [u8; 4]) -> [u8; 2];\n}}\n\
             struct S {{ f: fn(u32) -> u32 }}\n\
             {}\
             #[cfg(test)]\nmod tests {{\n{}}}\n\
             #[test]\n#[ignore]\n{}\
             #[cfg(all(test, unix))]\nmod more;\n\
             #[cfg(not(test))]\n{}",
            function("kept", &long),
            function("in_test_module", &long),
            function("a_test", &long),
            function("not_test", &long),
        );
        let scan = scan(&src, 10);
        let names: Vec<&str> = scan.long.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["kept", "not_test"]);
        assert_eq!(scan.test_modules, ["more"]);
    }

    #[test]
    fn the_files_of_out_of_line_test_modules_are_skipped() {
        let dir = root().join("target/xtask-repo-checks-test/src");
        std::fs::create_dir_all(dir.join("a/tests")).unwrap();
        let long = function("long", &["    x();"; 20]);
        // In the order a directory walk gives: a test module's file before its parent's.
        let files = [
            ("a/tests.rs", long.clone()),
            ("a/tests/deeper.rs", long.clone()),
            ("a.rs", format!("#[cfg(test)]\nmod tests;\n{long}")),
            ("lib.rs", "mod a;\n#[cfg(test)]\nmod t;\n".to_string()),
            ("t.rs", long.clone()),
        ];
        for (name, text) in &files {
            std::fs::write(dir.join(name), text).unwrap();
        }
        let paths: Vec<PathBuf> = files.iter().map(|(n, _)| dir.join(n)).collect();
        let found = long_functions(&paths, 10).unwrap();
        let where_: Vec<&Path> = found.iter().map(|(p, _)| p.as_path()).collect();
        assert_eq!(where_, [dir.join("a.rs")]);
    }

    #[test]
    fn no_function_is_over_120_lines() {
        let found = long_functions(&source_files(), MAX_FN_LINES).unwrap_or_else(|e| panic!("{e}"));
        let root = root();
        let list: Vec<String> = found
            .iter()
            .map(|(p, f)| {
                let p = p.strip_prefix(&root).unwrap_or(p);
                format!(
                    "  {}:{} `{}` ({} lines)",
                    p.display(),
                    f.line,
                    f.name,
                    f.lines
                )
            })
            .collect();
        assert!(
            list.is_empty(),
            "non-test functions over {MAX_FN_LINES} lines; split each into steps with \
             names (STYLE.md: \"A function longer than a screen or two is usually several \
             steps\"):\n{}",
            list.join("\n")
        );
    }
}
