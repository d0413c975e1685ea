//! What the vcan benchmarks share (included by path: rtarm-drives'
//! vcan_turnaround and rtarm-daemon's vcan_sync_rpdo): the interface, a
//! socket on it, a receive with a bound, the raw round trip they compare
//! with, and the statistics line.
#![allow(dead_code)]

use rtarm_canopen::CanFrame;
use rtarm_canopen::bus::CanBus;
use rtarm_canopen::socketcan::{Filter, SocketCanBus};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// `$RTARM_VCAN`, else vcan0.
pub fn iface() -> String {
    std::env::var("RTARM_VCAN").unwrap_or_else(|_| "vcan0".into())
}

/// A socket on [`iface`] passing `filters` (all frames if empty), reads
/// waiting 100 ms at most.
pub fn open(filters: &[Filter]) -> SocketCanBus {
    let name = iface();
    let mut bus = SocketCanBus::open(&name, filters)
        .unwrap_or_else(|e| panic!("open {name}: {e} (needs vcan: run through scripts/vcan-vm)"));
    bus.set_wait(Some(Duration::from_millis(100))).unwrap();
    bus
}

/// The next frame, within 10 s.
pub fn recv(bus: &mut SocketCanBus, what: &str) -> CanFrame {
    let t0 = Instant::now();
    loop {
        if let Some((f, _)) = bus.try_recv().unwrap() {
            return f;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "no {what} within 10 s");
    }
}

/// One line: n, min, p50, p90, p99, max of `us`.
pub fn stats(name: &str, mut us: Vec<f64>) {
    us.sort_by(f64::total_cmp);
    let q = |p: f64| us[((us.len() - 1) as f64 * p).round() as usize];
    println!(
        "{name:<44} {:>5} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>9.1}",
        us.len(),
        us[0],
        q(0.5),
        q(0.9),
        q(0.99),
        us[us.len() - 1]
    );
}

/// Raw vcan round trips (µs, user space to user space): write a frame on
/// one socket, an echo thread reads it on another and writes it back, the
/// first reads the echo; 100 rounds of warm-up first.
pub fn raw_round_trips(rounds: usize) -> Vec<f64> {
    let mut a = open(&[Filter::exact(0x002)]);
    let mut b = open(&[Filter::exact(0x001)]);
    let stop = Arc::new(AtomicBool::new(false));
    let echo_stop = Arc::clone(&stop);
    let echo = std::thread::spawn(move || {
        while !echo_stop.load(Ordering::Relaxed) {
            if let Some((f, _)) = b.try_recv().unwrap() {
                b.try_send(&CanFrame::new(0x002, f.data()).unwrap()).unwrap();
            }
        }
    });
    let mut out = Vec::with_capacity(rounds);
    for k in 0..rounds + 100 {
        let frame = CanFrame::new(0x001, &(k as u32).to_le_bytes()).unwrap();
        let t0 = Instant::now();
        a.try_send(&frame).unwrap();
        let back = recv(&mut a, "echo");
        let dt = t0.elapsed();
        assert_eq!(back.data(), frame.data());
        if k >= 100 {
            out.push(dt.as_secs_f64() * 1e6);
        }
    }
    stop.store(true, Ordering::Relaxed);
    echo.join().unwrap();
    out
}
