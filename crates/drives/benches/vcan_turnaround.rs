//! SYNC → TPDO turnaround of rtarm-sim beside a raw vcan round trip, in
//! one run on the same interface.
//!
//! * raw: write a frame on one socket, an echo thread reads it on another
//!   socket and writes it back, the first socket reads the echo;
//! * sim: a master sends SYNC to a running rtarm-sim (the palletizer's three
//!   drives, TPDO1 = statusword + position + torque, 1 ms period) and waits
//!   for the first and for the third TPDO; once with the drives disabled
//!   (braked: no plant step) and once enabled in CST (the plant steps after
//!   the TPDOs are sent).
//!
//! Times are user space to user space (`std::time::Instant` before the
//! write and after the read). SYNCs are spaced by GAP ms (default 5) so
//! that the simulator has finished its plant step before the next one.
//!
//!   cargo bench -p rtarm-drives --features _vcan_tests --bench vcan_turnaround --no-run
//!   scripts/vcan-vm target/release/deps/vcan_turnaround-HASH [ROUNDS [GAP]]
//!
//! In the QEMU guest of scripts/vcan-vm the timing is emulated (TCG): the
//! numbers compare the two paths with each other, they are not latencies of
//! real hardware.

use rtarm_canopen::CanFrame;
use rtarm_canopen::bus::CanBus;
use rtarm_canopen::pdo::MappingEntry;
use rtarm_canopen::remap::{Direction, PdoRemap};
use rtarm_canopen::sdo::{Client, Completion, Mux, Value};
use rtarm_canopen::socketcan::SocketCanBus;
use rtarm_canopen::time::{Duration as CoDuration, Instant as CoInstant};
use rtarm_canopen::wire::cob_id::{NodeId, PdoNumber};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[path = "common/vcan.rs"]
mod vcan;

use vcan::{iface, open, raw_round_trips, recv, stats};

const NODES: [u8; 3] = [51, 52, 53];

fn sdo(bus: &mut SocketCanBus, node: u8, index: u16, sub: u8, value: Option<Value>) {
    let start = Instant::now();
    let now = || CoInstant::from_micros(start.elapsed().as_micros() as u64);
    let mut c = Client::new(NodeId::new(node).unwrap(), CoDuration::from_millis(5000));
    match value {
        Some(v) => c.download(now(), Mux::new(index, sub), v).unwrap(),
        None => c.upload(now(), Mux::new(index, sub)).unwrap(),
    }
    loop {
        c.poll(now(), bus).unwrap();
        if let Some(r) = c.take_result() {
            match r {
                Ok(Completion::Downloaded | Completion::Uploaded(_)) => return,
                Err(e) => panic!("node {node} {index:#06x}:{sub}: {e}"),
            }
        }
        if let Some((f, _)) = bus.try_recv().unwrap() {
            c.receive(&f);
        }
    }
}

fn sim_turnarounds(rounds: usize, enable: bool, gap: Duration) -> (Vec<f64>, Vec<f64>) {
    let mut m = open(&[]);
    let arm = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/arms/palletizer.toml");
    let nodes: Vec<String> = NODES.iter().map(u8::to_string).collect();
    let mut child: Child = Command::new(env!("CARGO_BIN_EXE_rtarm-sim"))
        .args([
            "--iface",
            &iface(),
            "--arm",
            arm,
            "--nodes",
            &nodes.join(","),
            "--period",
            "1",
        ])
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn rtarm-sim");
    let mut booted = 0;
    while booted < NODES.len() {
        let f = recv(&mut m, "boot-up");
        if (0x701..=0x77F).contains(&f.id()) && f.data() == [0] {
            booted += 1;
        }
    }
    let tpdo1 = [
        MappingEntry::new(0x6041, 0, 16),
        MappingEntry::new(0x6064, 0, 32),
        MappingEntry::new(0x6077, 0, 16),
    ];
    for n in NODES {
        // TPDO1 = statusword, position, torque; RPDO1 unused (torque 0).
        let node = NodeId::new(n).expect("node id");
        for (mux, value) in PdoRemap::new(Direction::Transmit, PdoNumber::P1, node, &tpdo1).writes() {
            sdo(&mut m, n, mux.index, mux.sub, Some(value));
        }
        sdo(&mut m, n, 0x6060, 0, Some(Value::i8(10)));
        if enable {
            for cw in [0x06u16, 0x07, 0x0F] {
                sdo(&mut m, n, 0x6040, 0, Some(Value::u16(cw)));
            }
        }
    }
    m.try_send(&CanFrame::new(0x000, &[0x01, 0x00]).unwrap()).unwrap();
    let sync = CanFrame::new(0x080, &[]).unwrap();
    let (mut first, mut last) = (Vec::with_capacity(rounds), Vec::with_capacity(rounds));
    for k in 0..rounds + 100 {
        std::thread::sleep(gap);
        let t0 = Instant::now();
        m.try_send(&sync).unwrap();
        let mut got = 0;
        let mut t_first = Duration::ZERO;
        while got < NODES.len() {
            let f = recv(&mut m, "TPDO");
            if NODES.iter().any(|n| 0x180 + u16::from(*n) == f.id()) {
                got += 1;
                if got == 1 {
                    t_first = t0.elapsed();
                }
            }
        }
        let t_last = t0.elapsed();
        if k >= 100 {
            first.push(t_first.as_secs_f64() * 1e6);
            last.push(t_last.as_secs_f64() * 1e6);
        }
    }
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let _ = child.wait();
    (first, last)
}

/// Wall time of one plant step of the palletizer (1 ms, 10 RK4 sub-steps),
/// the work the simulator does after each SYNC's TPDOs.
fn plant_steps(rounds: usize) -> Vec<f64> {
    let arm = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/arms/palletizer.toml");
    let file = rtarm_config::load_arm(arm.as_ref()).unwrap();
    let rtarm_config::AnyArm::Serial3(model) = file.model else {
        panic!("palletizer has 3 axes");
    };
    let mut config = rtarm_plant::PlantConfig::<3>::default();
    for (f, a) in config.friction.iter_mut().zip(&model.actuators) {
        *f = rtarm_plant::Friction::from_actuator(a);
    }
    let mut plant = rtarm_plant::Plant::new(model, config);
    let tau = rtarm_core::linalg::JointVector::<3>::new(1.0, -2.0, 0.5);
    (0..rounds)
        .map(|_| {
            let t0 = Instant::now();
            plant.step(&tau, 0.001).unwrap();
            t0.elapsed().as_secs_f64() * 1e6
        })
        .collect()
}

fn main() {
    // `cargo bench` passes `--bench`; a number sets the rounds.
    let numbers: Vec<u64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let rounds = numbers.first().map_or(2000, |&n| n as usize);
    let gap = Duration::from_millis(numbers.get(1).copied().unwrap_or(5));
    let raw = raw_round_trips(rounds);
    let (idle_first, idle_last) = sim_turnarounds(rounds, false, gap);
    let (first, last) = sim_turnarounds(rounds, true, gap);
    let steps = plant_steps(rounds);
    println!("vcan turnaround on {} (µs, user space to user space)", iface());
    println!(
        "{:<44} {:>5} {:>8} {:>8} {:>8} {:>8} {:>9}",
        "path", "n", "min", "p50", "p90", "p99", "max"
    );
    stats("raw: write -> echo thread -> read", raw);
    stats("sim, braked: SYNC -> first TPDO", idle_first);
    stats("sim, braked: SYNC -> third TPDO", idle_last);
    stats("sim, CST: SYNC -> first TPDO", first);
    stats("sim, CST: SYNC -> third TPDO", last);
    stats("in process: one plant step (1 ms)", steps);
    println!(
        "(SYNCs {} ms apart; plant step 1 ms of simulated time per SYNC)",
        gap.as_millis()
    );
}
