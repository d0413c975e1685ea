//! systemd/rtarmd@.service and rtarm-sim@.service pass `systemd-analyze
//! verify` with no output at all (systemd/verify, run on the rtarmd and
//! rtarm-sim this build made).

use std::path::Path;
use std::process::Command;

#[test]
fn unit_verifies_without_warnings() {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../systemd/verify");
    let out = Command::new(&script)
        .arg(env!("CARGO_BIN_EXE_rtarmd"))
        .output()
        .expect("run systemd/verify");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "systemd/verify failed:\n{text}");
    assert_eq!(
        text.trim(),
        "rtarmd@.service, rtarm-sim@.service: systemd-analyze verify clean",
        "unexpected output:\n{text}"
    );
}
