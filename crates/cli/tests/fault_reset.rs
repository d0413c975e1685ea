//! `rtarm fault-reset` against rtarmd itself (`--sim`, no CAN): a kept fault
//! refuses the start and says how to acknowledge it; `rtarm fault-reset`
//! acknowledges it once; the next start takes the acknowledgement, enables
//! the arm, plays its program and stops with the drives disabled; then
//! nothing is left to acknowledge.

use rtarm_daemon::fault_record::FaultRecord;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// rtarmd of this build (`cargo test --workspace` builds it).
fn rtarmd() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().and_then(Path::parent).unwrap().join("rtarmd");
    assert!(
        bin.is_file(),
        "{} missing: build the workspace first",
        bin.display()
    );
    bin
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn a_kept_fault_is_acknowledged_once_and_the_next_start_enables() {
    let scratch = std::env::temp_dir().join(format!("rtarm-fault-reset-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    let state = scratch.join("state");
    let config = Path::new("config/rtarmd.sim.toml");
    let record = FaultRecord::new(&state, config);
    record.write("axis 2: EMCY 0x2310 (error register 0x01)").unwrap();
    let start = || {
        Command::new(rtarmd())
            .current_dir(workspace())
            .args([
                "--config",
                "config/rtarmd.sim.toml",
                "--sim",
                "--run",
                "pick",
                "--stop-after-run",
            ])
            .arg("--state-dir")
            .arg(&state)
            .arg("--socket")
            .arg(scratch.join("rtarmd.sock"))
            .output()
            .unwrap()
    };
    let reset = || {
        Command::new(env!("CARGO_BIN_EXE_rtarm"))
            .current_dir(workspace())
            .args(["fault-reset", "--config", "config/rtarmd.sim.toml", "--state-dir"])
            .arg(&state)
            .output()
            .unwrap()
    };

    let refused = start();
    let said = text(&refused);
    assert_eq!(refused.status.code(), Some(3), "{said}");
    assert!(
        said.contains("EMCY 0x2310") && said.contains("rtarm fault-reset --config config/rtarmd.sim.toml"),
        "{said}"
    );

    let acked = reset();
    let said = text(&acked);
    assert!(acked.status.success(), "{said}");
    assert!(
        said.contains("acknowledged") && said.contains("EMCY 0x2310"),
        "{said}"
    );
    assert_eq!(record.read().unwrap(), None);
    assert!(record.ack_path().is_file());
    let again = text(&reset());
    assert!(again.contains("already acknowledged"), "{again}");

    let ran = start();
    let said = text(&ran);
    assert!(ran.status.success(), "{said}");
    for what in [
        "fault acknowledged with rtarm fault-reset: axis 2: EMCY 0x2310",
        "program pick repetition 3/3",
        "controlled stop, drives disabled",
    ] {
        assert!(said.contains(what), "no {what:?} in:\n{said}");
    }
    assert!(!record.ack_path().exists(), "the start took the acknowledgement");
    let after = text(&reset());
    assert!(after.contains("no fault recorded"), "{after}");
    let _ = std::fs::remove_dir_all(&scratch);
}
