//! The example commands the project shows (issue 14), shared by the
//! examples test of rtarm-cli (what runs without CAN) and the vcan test of
//! rtarm-daemon (what needs it, in the guest): the fenced `sh` blocks of
//! README.md, docs/*.md and crates/*/README.md, and the `Examples:`
//! sections of `--help` texts.

use std::path::Path;

/// (where it is shown, its commands) for every Markdown file.
pub fn markdown_commands(root: &Path) -> Vec<(String, Vec<String>)> {
    let mut files = vec![root.join("README.md")];
    for dir in ["docs", "crates"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let p = entry.unwrap().path();
            let readme = p.join("README.md");
            if p.extension().is_some_and(|e| e == "md") {
                files.push(p);
            } else if readme.is_file() {
                files.push(readme);
            }
        }
    }
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            let name = p.strip_prefix(root).unwrap().display().to_string();
            (name, sh_blocks(&text))
        })
        .collect()
}

/// The commands of the fenced `sh` blocks of a Markdown file: comment
/// lines dropped, `\` continuations joined, trailing `# ...` comments and
/// `&` removed.
pub fn sh_blocks(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut inside = false;
    let mut pending = String::new();
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with("```") {
            inside = !inside && t == "```sh";
            continue;
        }
        if inside {
            push_line(&mut out, &mut pending, t);
        }
    }
    out
}

/// The commands of the `Examples:` section of a `--help` text: indented
/// lines up to the next unindented one.
pub fn help_examples(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut pending = String::new();
    let mut inside = false;
    for line in text.lines() {
        if line.starts_with("Examples:") {
            inside = true;
            continue;
        }
        if inside && !line.is_empty() && !line.starts_with(' ') {
            break;
        }
        if inside {
            push_line(&mut out, &mut pending, line.trim());
        }
    }
    out
}

fn push_line(out: &mut Vec<String>, pending: &mut String, t: &str) {
    if t.is_empty() || t.starts_with('#') {
        return;
    }
    let t = match t.find("  #") {
        Some(i) => t[..i].trim_end(),
        None => t,
    };
    if let Some(head) = t.strip_suffix('\\') {
        pending.push_str(head.trim_end());
        pending.push(' ');
        return;
    }
    pending.push_str(t);
    let command = pending.trim().trim_end_matches('&').trim().to_string();
    pending.clear();
    out.push(command);
}

/// The `--help` text of `bin args`.
pub fn help_text(bin: &Path, args: &[&str]) -> String {
    let out = std::process::Command::new(bin).args(args).output().unwrap();
    assert!(out.status.success(), "{} {args:?}", bin.display());
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A command that runs a CAN program (rtarm-sim, or rtarmd other than
/// `--check`), as (program, its arguments), if it is one.
pub fn can_command(command: &str) -> Option<(&'static str, Vec<String>)> {
    let (program, rest) = if let Some(r) = command
        .strip_prefix("cargo run --release -p rtarm-drives --bin rtarm-sim -- ")
        .or_else(|| command.strip_prefix("rtarm-sim "))
    {
        ("rtarm-sim", r)
    } else if let Some(r) = command.strip_prefix("rtarmd ") {
        // --check touches no bus; --sim has its drives in process.
        if r.split_whitespace().any(|w| w == "--check" || w == "--sim") {
            return None;
        }
        ("rtarmd", r)
    } else {
        return None;
    };
    Some((program, rest.split_whitespace().map(str::to_string).collect()))
}
