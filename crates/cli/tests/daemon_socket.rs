//! `rtarm reload` against a status socket that answers late or never: it
//! waits `--timeout`, and says when none came that the reload may still be
//! running.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixListener;
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// A socket in a fresh directory whose one client's request line is read,
/// then answered with `answer` after `delay` (never if `None`).
fn server(
    name: &str,
    delay: Duration,
    answer: Option<&'static str>,
) -> (PathBuf, std::thread::JoinHandle<String>) {
    let dir = std::env::temp_dir().join(format!("rtarm-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rtarmd.sock");
    let listener = UnixListener::bind(&path).unwrap();
    let served = std::thread::spawn(move || {
        let (stream, _) = listener.accept().unwrap();
        let mut request = String::new();
        BufReader::new(stream.try_clone().unwrap())
            .read_line(&mut request)
            .unwrap();
        std::thread::sleep(delay);
        if let Some(a) = answer {
            writeln!(&stream, "{a}").unwrap();
        } else {
            // Hold the connection until the client gives up.
            let mut rest = String::new();
            let _ = BufReader::new(stream).read_line(&mut rest);
        }
        request
    });
    (path, served)
}

fn reload(socket: &PathBuf, timeout: &str) -> (Option<i32>, String, String, Duration) {
    let t0 = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_rtarm"))
        .args(["reload", "--timeout", timeout, "--socket"])
        .arg(socket)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        t0.elapsed(),
    )
}

#[test]
fn reload_waits_its_timeout_for_a_late_answer() {
    let (socket, served) = server(
        "late",
        Duration::from_millis(1500),
        Some(r#"{"ok":true,"message":"reloaded: scheme ct -> fed"}"#),
    );
    let (code, stdout, stderr, took) = reload(&socket, "10");
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(stdout, "reloaded: scheme ct -> fed\n");
    assert!(took >= Duration::from_millis(1500), "{took:?}");
    assert_eq!(served.join().unwrap().trim(), r#"{"cmd":"reload"}"#);
}

#[test]
fn reload_without_an_answer_says_so_after_its_timeout() {
    let (socket, served) = server("silent", Duration::ZERO, None);
    let (code, _, stderr, took) = reload(&socket, "0.5");
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "no answer from rtarmd at {} within 0.500 s",
            socket.display()
        )),
        "{stderr}"
    );
    assert!(
        stderr.contains("the reload may still be running: `rtarm status`"),
        "{stderr}"
    );
    assert!(
        took >= Duration::from_millis(500) && took < Duration::from_secs(5),
        "{took:?}"
    );
    served.join().unwrap();
}

#[test]
fn reload_refuses_a_timeout_that_is_not_a_positive_number() {
    for bad in ["0", "nan", "inf"] {
        let (code, _, stderr, _) = reload(&PathBuf::from("/nonexistent.sock"), bad);
        assert_eq!(code, Some(2), "{bad}: {stderr}");
        assert!(
            stderr.contains(&format!(
                "--timeout {}: give a positive number of seconds",
                bad.parse::<f64>().unwrap()
            )),
            "{bad}: {stderr}"
        );
    }
}
