//! `rtarm-codegen`: regenerates the customized dynamics committed in
//! `crates/core/src/customized/` from `config/arms/*.toml`.
//!
//! `--write` writes the files, `--check` exits 1 when one is stale,
//! `--ops` prints the operation counts of every arm as JSON lines.

use std::process::ExitCode;

fn main() -> ExitCode {
    let mode = std::env::args().nth(1).unwrap_or_default();
    let root = rtarm_codegen::workspace_root();
    match mode.as_str() {
        "--write" | "--check" => {
            let files = match rtarm_codegen::generate_all(&root) {
                Ok(f) => f,
                Err(e) => {
                    eprintln!("rtarm-codegen: {e}");
                    return ExitCode::from(1);
                }
            };
            let mut stale = 0;
            for (path, code) in files {
                let full = root.join(&path);
                let current = std::fs::read_to_string(&full).unwrap_or_default();
                if current == code {
                    continue;
                }
                if mode == "--check" {
                    eprintln!("stale: {path}");
                    stale += 1;
                } else if let Err(e) = std::fs::write(&full, code) {
                    eprintln!("rtarm-codegen: {path}: {e}");
                    return ExitCode::from(1);
                } else {
                    println!("wrote {path}");
                }
            }
            if stale > 0 {
                eprintln!("run `{}`", rtarm_codegen::REFRESH_COMMAND);
                return ExitCode::from(1);
            }
            ExitCode::SUCCESS
        }
        "--ops" => {
            let arms = match rtarm_codegen::shipped_arms(&root) {
                Ok(a) => a,
                Err(e) => {
                    eprintln!("rtarm-codegen: {e}");
                    return ExitCode::from(1);
                }
            };
            for arm in arms {
                match rtarm_codegen::op_counts_any(&arm.file.model) {
                    Some(Ok(r)) => {
                        let mut v = serde_json::to_value(&r).unwrap_or_default();
                        v["arm"] = serde_json::Value::from(arm.relative.clone());
                        println!("{v}");
                    }
                    Some(Err(e)) => eprintln!("{}: {e}", arm.relative),
                    None => eprintln!("{}: not a serial chain, not customized", arm.relative),
                }
            }
            ExitCode::SUCCESS
        }
        _ => {
            eprintln!("usage: rtarm-codegen --write | --check | --ops");
            ExitCode::from(2)
        }
    }
}
