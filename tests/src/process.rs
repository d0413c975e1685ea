//! Child processes of the end-to-end tests (rtarm-sim, rtarmd): spawned in
//! the workspace directory, stdout and stderr collected line by line by
//! threads, waited for with a bound, killed when dropped; and the lock that
//! keeps tests on one vcan interface from running at once.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

static VCAN: Mutex<()> = Mutex::new(());

/// Held by a test for as long as it uses the vcan interface.
pub fn one_at_a_time() -> MutexGuard<'static, ()> {
    VCAN.lock().unwrap_or_else(|e| e.into_inner())
}

/// What rtarmd's "rtarmd: stopped after ..." line among `lines` counts of
/// a loop that fell behind: its TPDOs missing and late and its overruns,
/// summed (0 without such a line).
pub fn fell_behind_by<'a>(lines: impl IntoIterator<Item = &'a str>) -> u64 {
    let Some(line) = lines
        .into_iter()
        .find(|l| l.starts_with("rtarmd: stopped after "))
    else {
        return 0;
    };
    ["TPDOs missing ", ", late ", "; overruns "]
        .iter()
        .map(|what| {
            line.split(what)
                .nth(1)
                .and_then(|rest| rest.split([',', ';', ' ']).next())
                .and_then(|n| n.parse::<u64>().ok())
                .unwrap_or(0)
        })
        .sum()
}

/// The vcan interface of the tests: `RTARM_VCAN`, else vcan0.
pub fn vcan_iface() -> String {
    std::env::var("RTARM_VCAN").unwrap_or_else(|_| "vcan0".into())
}

/// A child process and what it printed (stderr lines prefixed `stderr: `).
pub struct Proc {
    name: &'static str,
    patience: Duration,
    child: Option<Child>,
    out: Arc<Mutex<Vec<String>>>,
    readers: Vec<std::thread::JoinHandle<()>>,
}

impl Proc {
    /// Starts `program` with `args` in the workspace directory; `patience`
    /// bounds every wait on it.
    pub fn spawn(name: &'static str, program: &Path, args: &[&str], patience: Duration) -> Proc {
        let mut child = Command::new(program)
            .args(args)
            .current_dir(crate::workspace_dir())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {}: {e}", program.display()));
        let out = Arc::new(Mutex::new(Vec::new()));
        let mut readers = Vec::new();
        let streams: [(&str, Box<dyn std::io::Read + Send>); 2] = [
            (
                "",
                Box::new(child.stdout.take().unwrap_or_else(|| panic!("{name}: no stdout"))),
            ),
            (
                "stderr: ",
                Box::new(child.stderr.take().unwrap_or_else(|| panic!("{name}: no stderr"))),
            ),
        ];
        for (prefix, stream) in streams {
            let out = Arc::clone(&out);
            readers.push(std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    out.lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push(format!("{prefix}{line}"));
                }
            }));
        }
        Proc {
            name,
            patience,
            child: Some(child),
            out,
            readers,
        }
    }

    /// Everything printed so far.
    pub fn lines(&self) -> Vec<String> {
        self.out.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// The name and everything printed, for a failure message.
    pub fn dump(&self) -> String {
        format!("{} said:\n{}", self.name, self.lines().join("\n"))
    }

    fn child(&mut self) -> &mut Child {
        let name = self.name;
        self.child
            .as_mut()
            .unwrap_or_else(|| panic!("{name} already waited for"))
    }

    /// Waits for a line containing `text`; fails early if the process
    /// exits, and names what `others` printed.
    pub fn wait_for(&mut self, text: &str, others: &[&Proc]) {
        self.wait_for_count(text, 1, others);
    }

    /// Waits for `count` lines containing `text`, as [`Proc::wait_for`].
    pub fn wait_for_count(&mut self, text: &str, count: usize, others: &[&Proc]) {
        let what = match count {
            1 => format!("\"{text}\""),
            n => format!("{n} lines with \"{text}\""),
        };
        let t0 = Instant::now();
        loop {
            if self.lines().iter().filter(|l| l.contains(text)).count() >= count {
                return;
            }
            let exited = self.child().try_wait().unwrap_or(None);
            let all: Vec<String> = others.iter().map(|p| p.dump()).collect();
            assert!(
                exited.is_none(),
                "{} exited ({exited:?}) before {what}; {}\n{}",
                self.name,
                self.dump(),
                all.join("\n")
            );
            assert!(
                t0.elapsed() < self.patience,
                "no {what} within {:?}; {}\n{}",
                self.patience,
                self.dump(),
                all.join("\n")
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Sends signal `sig` (e.g. "-TERM") with kill(1).
    pub fn signal(&mut self, sig: &str) {
        let id = self.child().id();
        let status = Command::new("kill")
            .args([sig, &id.to_string()])
            .status()
            .unwrap_or_else(|e| panic!("run kill: {e}"));
        assert!(status.success(), "kill {sig} {id}");
    }

    /// Waits for the exit; returns the status and everything printed.
    pub fn exit(mut self) -> (ExitStatus, Vec<String>) {
        let patience = self.patience;
        let mut child = self
            .child
            .take()
            .unwrap_or_else(|| panic!("{} already waited for", self.name));
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap_or(None) {
                break s;
            }
            if t0.elapsed() > patience {
                let _ = child.kill();
                panic!("{} did not exit within {patience:?}; {}", self.name, self.dump());
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
        (status, self.lines())
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
