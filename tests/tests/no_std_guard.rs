//! rtarm-core stays `no_std` without `alloc` (issue 2): a bare-metal build
//! that fails if anything in the core's dependency graph needs std or an
//! allocator, and a scan of the core's source for std/alloc uses.
//!
//! The guard crate, tests/no_std_guard, is a `#![no_std] #![no_main]`
//! binary for thumbv7em-none-eabihf with a panic handler and no global
//! allocator that calls the core's dynamics. It is verified to fail when
//! `extern crate alloc; pub fn f() -> alloc::vec::Vec<u8> { alloc::vec![1] }`
//! ("no global memory allocator found"), `extern crate std;` ("can't find
//! crate for `std`") or a `use std::…` is added to a copy of rtarm-core.
//! The first build compiles nalgebra for the target (~30 s on two busy
//! cores); later runs only check freshness.

use std::path::{Path, PathBuf};
use std::process::Command;

const TARGET: &str = "thumbv7em-none-eabihf";

#[test]
fn core_builds_and_links_for_a_bare_metal_target_without_an_allocator() {
    let root = rtarm_tests::workspace_dir();
    let manifest = root.join("tests/no_std_guard/Cargo.toml");
    // Its own target dir, under this build's target dir (no lock contention
    // with the outer cargo, no rebuild of the host artifacts).
    let target_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("no_std_guard");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let output = Command::new(cargo)
        .arg("build")
        .arg("--manifest-path")
        .arg(&manifest)
        .arg("--target")
        .arg(TARGET)
        .env("CARGO_TARGET_DIR", &target_dir)
        .env_remove("CARGO_BUILD_TARGET")
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .current_dir(&root)
        .output()
        .unwrap_or_else(|e| panic!("cannot run cargo: {e}"));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "rtarm-core no longer builds as no_std without alloc for {TARGET} \
         (if the target is missing: rustup target add {TARGET}):\n{stderr}"
    );
    let binary = target_dir.join(TARGET).join("debug/rtarm-no-std-guard");
    assert!(
        binary.is_file(),
        "the guard binary {} was not produced",
        binary.display()
    );
}

/// A use of std or alloc in a line of Rust code (comments excluded), if any.
fn forbidden_use(line: &str) -> Option<&'static str> {
    let code = match line.find("//") {
        Some(i) => &line[..i],
        None => line,
    };
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    // `word` starting at a token boundary (not `core::alloc::`, `nostd::`).
    let at_boundary = |word: &str| {
        code.match_indices(word).any(|(i, _)| {
            let before = &code[..i];
            !before.ends_with(ident) && !before.ends_with("core::")
        })
    };
    [
        ("extern crate alloc", "extern crate alloc"),
        ("extern crate std", "extern crate std"),
        ("use std", "use std"),
        ("std::", "std::"),
        ("alloc::", "alloc::"),
    ]
    .into_iter()
    .find(|(pattern, _)| at_boundary(pattern))
    .map(|(_, what)| what)
}

/// The non-test code of a source file: `#[cfg(test)] mod … { … }` removed.
fn without_test_modules(text: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut lines = text.lines().enumerate().peekable();
    while let Some((n, line)) = lines.next() {
        if line.trim() == "#[cfg(test)]"
            && lines
                .peek()
                .is_some_and(|(_, l)| l.trim_start().starts_with("mod "))
        {
            let mut depth = 0_i64;
            let mut opened = false;
            for (_, l) in lines.by_ref() {
                depth += l.matches('{').count() as i64 - l.matches('}').count() as i64;
                opened |= l.contains('{');
                if opened && depth <= 0 {
                    break;
                }
            }
            continue;
        }
        out.push((n + 1, line));
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries {
        let path = entry.unwrap_or_else(|e| panic!("{e}")).path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn core_source_names_neither_std_nor_alloc() {
    let src = rtarm_tests::workspace_dir().join("crates/core/src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    assert!(
        files.iter().any(|f| f.ends_with("lib.rs")),
        "no lib.rs under {}",
        src.display()
    );
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap_or_default();
    assert!(
        lib.contains("#![no_std]"),
        "crates/core/src/lib.rs lost #![no_std]"
    );
    let mut found = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        for (n, line) in without_test_modules(&text) {
            if let Some(what) = forbidden_use(line) {
                found.push(format!("{}:{n}: `{what}` in: {}", file.display(), line.trim()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "rtarm-core must not use std or alloc:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_scan_sees_what_it_must() {
    for bad in [
        "extern crate alloc;",
        "pub fn f() -> alloc::vec::Vec<u8> { alloc::vec![1] }",
        "    use std::vec::Vec;",
        "extern crate std;",
        "let x = std::f64::consts::PI;",
    ] {
        assert!(forbidden_use(bad).is_some(), "missed {bad:?}");
    }
    for fine in [
        "/// No allocation, no std::thread.",
        "use core::alloc::Layout;",
        "let x = 1; // alloc::vec would be wrong here",
        "fn no_alloc_here() {}",
    ] {
        assert_eq!(forbidden_use(fine), None, "flagged {fine:?}");
    }
    let text = "fn a() {}\n#[cfg(test)]\nmod test {\n    extern crate std;\n    fn b() { let _ = \"{}\"; }\n}\nuse std::x;\n";
    let kept: Vec<&str> = without_test_modules(text).into_iter().map(|(_, l)| l).collect();
    assert_eq!(kept, ["fn a() {}", "use std::x;"]);
}
