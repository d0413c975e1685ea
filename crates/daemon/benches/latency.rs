//! rtarmd's wake-up latency beside cyclictest's, in one run on this
//! machine: the same SCHED_FIFO priority, the same 1 ms period, the same
//! absolute `clock_nanosleep`, memory locked.
//!
//! * cyclictest (Debian's rt-tests): `cyclictest -m -p PRIO -i 1000 -t 1
//!   -D S -q -h 20000`, its histogram;
//! * rtarmd: `rtarmd --config config/rtarmd.example.toml --sim --priority
//!   PRIO --telemetry ...` (the real palletizer's 1 ms file; the drives in
//!   process, their thread one priority below), SIGTERM after S seconds;
//!   the `latency_us` column of its telemetry, every cycle.
//!
//! Each runs twice, alternating (cyclictest, rtarmd, cyclictest, rtarmd),
//! S/2 seconds each time, so that a change of the machine's load hits
//! both. Prints p50, p99, p99.9 and max of each and their ratios. Needs
//! root (or CAP_SYS_NICE and CAP_IPC_LOCK) and cyclictest:
//!
//!   apt-get install rt-tests
//!   cargo bench -p rtarm-daemon --bench latency [-- SECONDS [PRIO]]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Latencies in µs, one count per microsecond.
#[derive(Default)]
struct Histogram(Vec<u64>);

impl Histogram {
    fn add(&mut self, us: usize, n: u64) {
        if self.0.len() <= us {
            self.0.resize(us + 1, 0);
        }
        self.0[us] += n;
    }

    fn total(&self) -> u64 {
        self.0.iter().sum()
    }

    /// The smallest latency with at least `p` of the samples at or below it.
    fn percentile(&self, p: f64) -> usize {
        let want = (p * self.total() as f64).ceil() as u64;
        let mut seen = 0;
        for (us, n) in self.0.iter().enumerate() {
            seen += n;
            if seen >= want.max(1) {
                return us;
            }
        }
        self.0.len().saturating_sub(1)
    }

    fn max(&self) -> usize {
        self.0.iter().rposition(|&n| n > 0).unwrap_or(0)
    }
}

fn cyclictest(seconds: u64, priority: u8, into: &mut Histogram) -> Result<(), String> {
    let out = Command::new("cyclictest")
        .args([
            "-m",
            "-p",
            &priority.to_string(),
            "-i",
            "1000",
            "-t",
            "1",
            "-q",
            "-h",
            "20000",
        ])
        .arg("-D")
        .arg(seconds.to_string())
        .output()
        .map_err(|e| format!("cannot run cyclictest ({e}): apt-get install rt-tests"))?;
    if !out.status.success() {
        return Err(format!("cyclictest: {}", String::from_utf8_lossy(&out.stderr)));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let mut words = line.split_whitespace();
        if let (Some(us), Some(n)) = (words.next(), words.next())
            && let (Ok(us), Ok(n)) = (us.parse::<usize>(), n.parse::<u64>())
        {
            into.add(us, n);
        }
        // A thread's overflow line ("# Histogram Overflows") is a comment.
    }
    let overflows = text
        .lines()
        .find_map(|l| l.strip_prefix("# Histogram Overflows:"))
        .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
        .unwrap_or(0);
    // Beyond the histogram's 20 ms: counted at its end.
    into.add(20_000, overflows);
    Ok(())
}

fn rtarmd(seconds: u64, priority: u8, scratch: &Path, into: &mut Histogram) -> Result<(), String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let telemetry = scratch.join("telemetry.csv");
    let child = Command::new(env!("CARGO_BIN_EXE_rtarmd"))
        .current_dir(&root)
        .args(["--config", "config/rtarmd.example.toml", "--sim", "--priority"])
        .arg(priority.to_string())
        .arg("--state-dir")
        .arg(scratch)
        .arg("--socket")
        .arg(scratch.join("rtarmd.sock"))
        .arg("--telemetry")
        .arg(&telemetry)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start rtarmd: {e}"))?;
    std::thread::sleep(Duration::from_secs(seconds));
    let pid = child.id().to_string();
    let _ = Command::new("kill").args(["-TERM", &pid]).status();
    let out = child.wait_with_output().map_err(|e| e.to_string())?;
    if !out.status.success() {
        return Err(format!("rtarmd: {}", String::from_utf8_lossy(&out.stderr)));
    }
    let text = std::fs::read_to_string(&telemetry).map_err(|e| format!("{}: {e}", telemetry.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let column = header
        .iter()
        .position(|h| *h == "latency_us")
        .ok_or("no latency_us column")?;
    // The first cycle has no scheduled wake-up to be late for.
    for line in lines.skip(1) {
        if let Some(Ok(us)) = line.split(',').nth(column).map(str::parse::<usize>) {
            into.add(us, 1);
        }
    }
    Ok(())
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let seconds: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(60);
    let priority: u8 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(80);
    let scratch = std::env::temp_dir().join(format!("rtarm-latency-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("scratch directory");
    let (mut cyc, mut rtd) = (Histogram::default(), Histogram::default());
    let half = (seconds / 2).max(1);
    println!(
        "wake-up latency, SCHED_FIFO {priority}, 1 ms period, 2 x {half} s each, alternating ({} CPUs)",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    for round in 1..=2 {
        for (name, result) in [
            ("cyclictest", cyclictest(half, priority, &mut cyc)),
            ("rtarmd --sim", rtarmd(half, priority, &scratch, &mut rtd)),
        ] {
            if let Err(e) = result {
                eprintln!("{name}: {e}");
                std::process::exit(1);
            }
            println!("  round {round}: {name} done");
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let row = |name: &str, h: &Histogram| {
        println!(
            "| {name} | {} | {} | {} | {} | {} |",
            h.total(),
            h.percentile(0.5),
            h.percentile(0.99),
            h.percentile(0.999),
            h.max()
        );
    };
    println!("\n| µs | samples | p50 | p99 | p99.9 | max |\n|---|---:|---:|---:|---:|---:|");
    row("cyclictest", &cyc);
    row("rtarmd --sim", &rtd);
    let ratio = |p: Option<f64>| {
        let (a, b) = match p {
            Some(p) => (rtd.percentile(p), cyc.percentile(p)),
            None => (rtd.max(), cyc.max()),
        };
        a as f64 / (b as f64).max(1.0)
    };
    println!(
        "| rtarmd / cyclictest | | {:.2} | {:.2} | {:.2} | {:.2} |",
        ratio(Some(0.5)),
        ratio(Some(0.99)),
        ratio(Some(0.999)),
        ratio(None)
    );
    println!(
        "{{\"name\":\"wakeup_latency\",\"seconds\":{seconds},\"priority\":{priority},\"p99_ratio\":{:.3},\"cyclictest_p99_us\":{},\"rtarmd_p99_us\":{}}}",
        ratio(Some(0.99)),
        cyc.percentile(0.99),
        rtd.percentile(0.99)
    );
}
