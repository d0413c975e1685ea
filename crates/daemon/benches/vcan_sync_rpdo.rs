//! rtarmd's SYNC → RPDO time on vcan beside the raw vcan round trip, in one
//! boot on the same interface.
//!
//! * raw: write a frame on one socket, an echo thread reads it on another
//!   and writes it back, the first reads the echo (user space to user
//!   space: two wake-ups of a reader);
//! * rtarmd: rtarm-sim (release) serving the palletizer and rtarmd holding
//!   it (`config/rtarmd.sim.toml --simulation --time-scale 5`, so a SYNC
//!   every 50 ms of wall clock in the emulated guest); a third socket
//!   sees every frame with its kernel receive time, and for each SYNC the
//!   time to the last TPDO of the drives (rtarm-sim's part) and from there
//!   to the last RPDO1 rtarmd sends (rtarmd's part: its wake-up on the
//!   TPDOs, the cycle and the RPDOs — one wake-up of a reader and its
//!   answer, the raw round trip's half plus the work); "master" is
//!   rtarmd, "drives" rtarm-sim. Twice in the boot:
//!   * `--collect burst` (what `--simulation` does by default, and every
//!     vcan test): rtarm-sim shares both CPUs with rtarmd, which polls in
//!     steps of period/20 once the first TPDO is in;
//!   * `--collect each` (rtarmd's default, for drives on the wire): woken
//!     by every frame, rtarm-sim on a CPU of its own (SCHED_FIFO 70 on CPU
//!     1; rtarmd and this benchmark's socket on CPU 0), as drives are on
//!     hardware of their own;
//! * raw cycle: the same frames with no work between them (`raw_cycles`),
//!   threads in the places and at the priorities of the `each` run.
//!
//!   cargo build --release -p rtarm-drives --bin rtarm-sim
//!   cargo bench -p rtarm-daemon --features _vcan_tests --bench vcan_sync_rpdo --no-run
//!   scripts/vcan-vm target/release/deps/vcan_sync_rpdo-HASH [CYCLES]
//!
//! In the QEMU guest the timing is emulated (TCG): the ratio compares the
//! paths, the microseconds are not those of real hardware.

#[path = "../../drives/benches/common/vcan.rs"]
mod vcan;

use rtarm_canopen::CanFrame;
use rtarm_canopen::bus::CanBus;
use rtarm_canopen::socketcan::{Filter, SocketCanBus};
use rtarm_canopen::time::Instant as CoInstant;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use vcan::{iface, open, raw_round_trips, stats};

/// RPDO1 of the palletizer's nodes 1..3.
const RPDOS: [u16; 3] = [0x201, 0x202, 0x203];
/// Their TPDO1 and TPDO2.
const TPDOS: [u16; 6] = [0x181, 0x182, 0x183, 0x281, 0x282, 0x283];

/// The release rtarm-sim next to this benchmark's directory.
fn rtarm_sim() -> PathBuf {
    let exe = std::env::current_exe().expect("own path");
    let bin = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/release")
        .join("rtarm-sim");
    assert!(
        bin.is_file(),
        "{} missing: cargo build --release -p rtarm-drives --bin rtarm-sim",
        bin.display()
    );
    bin
}

fn terminate(child: &mut Child) {
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let _ = child.wait();
}

/// Per cycle of a held arm (µs, kernel receive times, after 20 of
/// warm-up): SYNC → the last TPDO1/2 of the drives (rtarm-sim's part), the
/// last TPDO → the last RPDO1 (rtarmd's part: its wake-up, the cycle, the
/// sends) and SYNC → the last RPDO1 (both).
struct Cycles {
    drives: Vec<f64>,
    rtarmd: Vec<f64>,
    total: Vec<f64>,
}

/// How rtarmd collects the TPDOs, and where rtarm-sim runs.
#[derive(Clone, Copy)]
enum Setup {
    /// `--collect burst`, every process on both CPUs.
    Burst,
    /// `--collect each`, rtarm-sim alone on CPU 1.
    Each,
}

fn sync_to_rpdo(cycles: usize, setup: Setup) -> Cycles {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scratch = std::env::temp_dir().join(format!("rtarm-sync-rpdo-{}", std::process::id()));
    // rtarmd's socket: not on the guest's 9p /tmp.
    let socket = PathBuf::from(format!("/run/rtarm-sync-rpdo-{}.sock", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("scratch");
    let (sim_cpus, daemon_cpus, collect) = match setup {
        Setup::Burst => (["-o", "0", "taskset", "-c", "0,1"], "0,1", "burst"),
        Setup::Each => (["-f", "70", "taskset", "-c", "1"], "0", "each"),
    };
    // This thread (the sniffer's) beside rtarmd.
    pin_this_thread(daemon_cpus, None);
    let mut sniffer = open(&[]);
    let mut sim = Command::new("chrt")
        .current_dir(&root)
        .args(sim_cpus)
        .arg(rtarm_sim())
        .args([
            "--iface",
            &iface(),
            "--arm",
            "config/arms/palletizer.toml",
            "--period",
            "10",
        ])
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn rtarm-sim");
    std::thread::sleep(Duration::from_millis(500));
    let mut daemon = Command::new("taskset")
        .current_dir(&root)
        .args(["-c", daemon_cpus, env!("CARGO_BIN_EXE_rtarmd")])
        .args([
            "--config",
            "config/rtarmd.sim.toml",
            "--simulation",
            "--time-scale",
            "5",
            "--collect",
            collect,
        ])
        .args(["--iface-override", &iface()])
        .arg("--state-dir")
        .arg(&scratch)
        .arg("--socket")
        .arg(&socket)
        .stdout(Stdio::piped())
        .spawn()
        .expect("spawn rtarmd");
    let out = BufReader::new(daemon.stdout.take().expect("stdout"));
    let mut lines = out.lines();
    let t0 = Instant::now();
    loop {
        match lines.next() {
            Some(Ok(l)) if l.contains("every axis enabled, holding") => break,
            Some(Ok(_)) => {}
            _ => panic!("rtarmd ended before it held the arm"),
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "not holding within 60 s");
    }
    std::thread::spawn(move || for _ in lines {});
    let out = sniff(&mut sniffer, cycles);
    terminate(&mut daemon);
    terminate(&mut sim);
    let _ = std::fs::remove_dir_all(&scratch);
    let _ = std::fs::remove_file(&socket);
    out
}

/// [`Cycles`] of `cycles` SYNCs (after 20 of warm-up) seen on `sniffer`.
fn sniff(sniffer: &mut SocketCanBus, cycles: usize) -> Cycles {
    let mut out = Cycles {
        drives: Vec::with_capacity(cycles),
        rtarmd: Vec::with_capacity(cycles),
        total: Vec::with_capacity(cycles),
    };
    // This cycle's SYNC, last TPDO and last RPDO1.
    let mut at: [Option<CoInstant>; 3] = [None; 3];
    let mut seen = 0usize;
    let us = |a: CoInstant, b: CoInstant| (b - a).total_micros() as f64;
    let t0 = Instant::now();
    while out.total.len() < cycles {
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "{} cycles in 600 s",
            out.total.len()
        );
        let Ok(Some((f, t))) = sniffer.try_recv() else {
            continue;
        };
        match f.id() {
            0x080 => {
                // The previous cycle is complete: its frames came before.
                if let [Some(s), Some(d), Some(r)] = at
                    && s < d
                    && d < r
                {
                    seen += 1;
                    if seen > 20 {
                        out.drives.push(us(s, d));
                        out.rtarmd.push(us(d, r));
                        out.total.push(us(s, r));
                    }
                }
                at = [Some(t), None, None];
            }
            id if TPDOS.contains(&id) && at[0].is_some() && at[2].is_none() => at[1] = Some(t),
            id if RPDOS.contains(&id) && at[0].is_some() => at[2] = Some(t),
            _ => {}
        }
    }
    out
}

/// The calling thread on `cpus` (a taskset list), at SCHED_FIFO `fifo`
/// if given.
fn pin_this_thread(cpus: &str, fifo: Option<u8>) {
    let me = std::fs::read_link("/proc/thread-self").expect("/proc/thread-self");
    let tid = me
        .file_name()
        .expect("PID/task/TID")
        .to_string_lossy()
        .into_owned();
    let run = |program: &str, args: &[&str]| {
        let done = Command::new(program).args(args).stdout(Stdio::null()).status();
        assert!(
            done.is_ok_and(|s| s.success()),
            "{program} {args:?} failed (util-linux)"
        );
    };
    run("taskset", &["-p", "-c", cpus, &tid]);
    if let Some(p) = fifo {
        run("chrt", &["-f", "-p", &p.to_string(), &tid]);
    }
}

/// The cycle's frames with no work between them, seen as [`sniff`] sees
/// rtarmd's: a master thread (SCHED_FIFO 80 on CPU 0, as rtarmd) writes
/// SYNC every 10 ms and, once the six TPDOs are in (a wake-up on each),
/// the three RPDO1s; a drives thread (SCHED_FIFO 70 on CPU 1, as
/// rtarm-sim with `--collect each`) answers each SYNC with the six TPDOs
/// (TPDO1 6 bytes, TPDO2 4, node by node, as rtarm-sim does).
fn raw_cycles(cycles: usize) -> Cycles {
    let stop = Arc::new(AtomicBool::new(false));
    let spawn = |cpus: &'static str, fifo: u8, body: Box<dyn FnOnce(&AtomicBool) + Send>| {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            pin_this_thread(cpus, Some(fifo));
            body(&stop);
        })
    };
    let mut drives_bus = open(&[Filter::exact(0x080)]);
    let drives = spawn(
        "1",
        70,
        Box::new(move |stop| {
            while !stop.load(Ordering::Relaxed) {
                if let Ok(Some(_)) = drives_bus.try_recv() {
                    for node in 1..=3 {
                        let tpdo1 = CanFrame::new(0x180 + node, &[0x27, 0x06, 0, 0, 0, 0]).unwrap();
                        let tpdo2 = CanFrame::new(0x280 + node, &[0; 4]).unwrap();
                        drives_bus.try_send(&tpdo1).unwrap();
                        drives_bus.try_send(&tpdo2).unwrap();
                    }
                }
            }
        }),
    );
    let filters: Vec<Filter> = TPDOS.iter().map(|id| Filter::exact(*id)).collect();
    let mut master_bus = open(&filters);
    let master = spawn(
        "0",
        80,
        Box::new(move |stop| {
            let sync = CanFrame::new(0x080, &[]).unwrap();
            while !stop.load(Ordering::Relaxed) {
                let next = Instant::now() + Duration::from_millis(10);
                master_bus.try_send(&sync).unwrap();
                let mut tpdos = 0;
                while tpdos < TPDOS.len() && Instant::now() < next {
                    if let Ok(Some(_)) = master_bus.try_recv() {
                        tpdos += 1;
                    }
                }
                for id in RPDOS {
                    master_bus
                        .try_send(&CanFrame::new(id, &[0x0F, 0, 0, 0]).unwrap())
                        .unwrap();
                }
                std::thread::sleep(next.saturating_duration_since(Instant::now()));
            }
        }),
    );
    pin_this_thread("0", None);
    let mut sniffer = open(&[]);
    let out = sniff(&mut sniffer, cycles);
    stop.store(true, Ordering::Relaxed);
    drives.join().unwrap();
    master.join().unwrap();
    pin_this_thread("0,1", None);
    out
}

fn main() {
    // `cargo bench` passes `--bench`; a number sets the cycles.
    let cycles = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(600);
    let raw = raw_round_trips(2000);
    let frames = raw_cycles(cycles);
    let burst = sync_to_rpdo(cycles, Setup::Burst);
    let each = sync_to_rpdo(cycles, Setup::Each);
    let quantiles = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[((v.len() - 1) as f64 * 0.99).round() as usize])
    };
    let ratios = |c: &Cycles| {
        let ((raw50, raw99), (all50, all99), (own50, own99)) =
            (quantiles(&raw), quantiles(&c.total), quantiles(&c.rtarmd));
        format!(
            "SYNC -> RPDO / raw: p50 {:.2}, p99 {:.2}; rtarmd's part / raw: p50 {:.2}, p99 {:.2}",
            all50 / raw50.max(1e-9),
            all99 / raw99.max(1e-9),
            own50 / raw50.max(1e-9),
            own99 / raw99.max(1e-9)
        )
    };
    println!("on {} (µs)", iface());
    println!(
        "{:<44} {:>5} {:>8} {:>8} {:>8} {:>8} {:>9}",
        "path", "n", "min", "p50", "p90", "p99", "max"
    );
    stats("raw: write -> echo thread -> read", raw.clone());
    for (name, c) in [("raw cycle", &frames), ("burst", &burst), ("each", &each)] {
        stats(&format!("{name}: SYNC -> last TPDO (drives)"), c.drives.clone());
        stats(
            &format!("{name}: last TPDO -> last RPDO1 (master)"),
            c.rtarmd.clone(),
        );
        stats(&format!("{name}: SYNC -> last RPDO1"), c.total.clone());
    }
    println!("--collect burst: {}", ratios(&burst));
    println!("--collect each:  {}", ratios(&each));
    let over_frames = |c: &Cycles| {
        let ((f50, f99), (all50, all99)) = (quantiles(&frames.total), quantiles(&c.total));
        format!(
            "p50 {:.2}, p99 {:.2}",
            all50 / f50.max(1e-9),
            all99 / f99.max(1e-9)
        )
    };
    println!(
        "SYNC -> RPDO / the raw cycle's frames: --collect burst {}; --collect each {}",
        over_frames(&burst),
        over_frames(&each)
    );
}
