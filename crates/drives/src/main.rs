//! rtarm-sim: the plant simulator on a CAN interface. One emulated CiA 402
//! drive per axis of an arm file, the arm's dynamics stepped once per SYNC,
//! and injected faults. Argument parsing, wiring and I/O only: the drive
//! bank is the rtarm-drives library.

use anyhow::{Context, bail};
use clap::Parser;
use rtarm_canopen::bus::{BusError, CanBus};
use rtarm_canopen::socketcan::SocketCanBus;
use rtarm_canopen::time::Instant;
use rtarm_canopen::wire::cob_id::NodeId;
use rtarm_config::{ArmFile, ArmTask, Served};
use rtarm_core::dynamics::Dynamics;
use rtarm_drives::arm::{self, ArmSetup, DriveOptions};
use rtarm_drives::faults::{Fault, FaultyBus, FrameClasses, FrameFaults};
use rtarm_drives::{BankConfig, DriveBank};
use rtarm_plant::Plant;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How long the loop waits for frames before it polls heartbeats and the
/// stop flag again.
const WAIT: Duration = Duration::from_millis(1);

const EXAMPLES: &str = "\
Examples:
  # The palletizer's three drives as nodes 1, 2, 3 on vcan0, 1 ms SYNC:
  rtarm-sim --iface vcan0 --arm config/arms/palletizer.toml

  # PUMA 560 on two buses, the arm's three axes as nodes 11..13 on vcan0,
  # the wrist's as 14..16 on vcan1, a master sending SYNC every 2 ms:
  rtarm-sim --iface vcan0 --nodes 11,12,13 --iface vcan1 --nodes 14,15,16 --arm config/arms/puma560.toml --period 2

  # Lose 2 % of the TPDOs, delay 5 % of them by one SYNC:
  rtarm-sim --iface vcan0 --arm config/arms/palletizer.toml --drop 2 --delay 5 --fault-frames tpdo

  # Node 2 faults (over-current) at 3 s; node 3's heartbeat stops at 5 s:
  rtarm-sim --iface vcan0 --arm config/arms/palletizer.toml --drive-fault 3:0x2310@2 --heartbeat-stop 5@3

  # The bus reports bus-off at 2 s (an error frame, as a CAN controller):
  rtarm-sim --iface vcan0 --arm config/arms/palletizer.toml --bus-off 2

Time: the plant advances exactly one period per SYNC received (on
several buses: once each has had its SYNC, or one its next), whatever
the wall-clock time between SYNCs, so a run is reproducible on a slow
machine: the communication cycle period 0x1006 the master writes (rtarmd
does, at bring-up; the log says so), else --period. Fault times are
simulated time (the sum of the periods of the SYNCs so far). Without SYNC
nothing moves. Heartbeats, SDO and NMT run on the wall clock.

The drives: NMT boot-up, pre-operational until started; expedited SDO;
RPDO1-4 / TPDO1-4 with empty mappings (map them by SDO), transmission type
1 (RPDO data act at the next SYNC, TPDOs on every SYNC); heartbeat from
0x1017; EMCY; CiA 402 state machine; CST (10), CSV (9), CSP (8). The
dictionary is in docs/rtarm-sim.eds. Units: position counts on the motor
(--counts-per-rev x |gear ratio| per joint turn), torque in per-mille of
0x6076 rated motor torque. A drive that is not enabled holds its joint with
a brake.

No vcan? Create one (root):
  modprobe vcan && ip link add dev vcan0 type vcan && ip link set up vcan0
or, on a kernel built without CAN, run inside the project's guest:
  scripts/vcan-vm target/debug/rtarm-sim --iface vcan0 --arm ...";

/// Emulate one CiA 402 drive per joint of an arm on a CAN interface.
#[derive(Debug, Parser)]
#[command(name = "rtarm-sim", version, about, after_long_help = EXAMPLES)]
struct Cli {
    /// CAN interface (SocketCAN), e.g. vcan0 or can0. Repeat it for drives
    /// on several buses, with one --nodes each, in the same order.
    #[arg(long, value_name = "IFACE", required = true)]
    iface: Vec<String>,

    /// Arm description (TOML, e.g. config/arms/palletizer.toml).
    #[arg(long, value_name = "FILE")]
    arm: PathBuf,

    /// Node ids of the drives, one per axis, comma separated [default: 1..=N];
    /// with several --iface, one --nodes per interface, the axes in order.
    #[arg(long, value_name = "IDS")]
    nodes: Vec<String>,

    /// SYNC period in ms until the master sets 0x1006: the plant advances
    /// this much per SYNC.
    #[arg(long, value_name = "MS", default_value_t = 1.0)]
    period: f64,

    /// Encoder counts per motor revolution.
    #[arg(long, value_name = "COUNTS", default_value_t = 131_072.0)]
    counts_per_rev: f64,

    /// Rated motor torque 0x6076 of every drive in N·m [default: from the
    /// actuator torque limit (limit / (3 |G|)), else 10 N·m / |G|].
    #[arg(long, value_name = "NM")]
    rated_torque: Option<f64>,

    /// Initial joint positions (rad or m), comma separated [default: 0].
    #[arg(long, value_name = "Q", value_delimiter = ',', allow_negative_numbers = true)]
    q0: Vec<f64>,

    /// Drop PCT % of the frames the drives send.
    #[arg(long, value_name = "PCT", default_value_t = 0.0)]
    drop: f64,

    /// Delay PCT % of the frames by SYNCS SYNCs (default 1).
    #[arg(long, value_name = "PCT[:SYNCS]")]
    delay: Option<String>,

    /// Frames --drop/--delay apply to: all, or a list of tpdo,sdo,emcy,heartbeat.
    #[arg(long, value_name = "LIST", default_value = "all")]
    fault_frames: String,

    /// Seed of the drop/delay decisions.
    #[arg(long, value_name = "N", default_value_t = 1)]
    seed: u64,

    /// Drive fault at time T (s): EMCY CODE (default 0x2310), fault state.
    /// @NODE picks one node (default: every node). Repeatable.
    #[arg(long, value_name = "T[:CODE][@NODE]", value_parser = Fault::parse_drive)]
    drive_fault: Vec<Fault>,

    /// Heartbeat stops at time T (s). Repeatable.
    #[arg(long, value_name = "T[@NODE]", value_parser = Fault::parse_heartbeat_stop)]
    heartbeat_stop: Vec<Fault>,

    /// Bus-off at time T (s): an error frame with CAN_ERR_BUSOFF on the
    /// (first) interface, as the CAN controller reports it. Repeatable.
    #[arg(long, value_name = "T", value_parser = Fault::parse_bus_off)]
    bus_off: Vec<Fault>,

    /// Encoder glitch at time T (s): one position sample off by COUNTS, then
    /// EMCY 0x7305 and fault. Repeatable.
    #[arg(long, value_name = "T:COUNTS[@NODE]", value_parser = Fault::parse_encoder_glitch)]
    encoder_glitch: Vec<Fault>,

    /// Torque limit drops to NM (joint side) at time T (s): commands above
    /// it are clipped, statusword bit 11, EMCY 0x8311. Repeatable.
    #[arg(long, value_name = "T:NM[@NODE]", value_parser = Fault::parse_torque_limit)]
    torque_limit: Vec<Fault>,
}

fn frame_faults(cli: &Cli) -> anyhow::Result<FrameFaults> {
    let pct = |p: f64, what: &str| {
        if (0.0..=100.0).contains(&p) {
            Ok(p / 100.0)
        } else {
            bail!("--{what} {p}: a percentage is 0..=100")
        }
    };
    let (delay, delay_syncs) = match &cli.delay {
        None => (0.0, 1),
        Some(s) => {
            let (p, n) = s.split_once(':').unwrap_or((s, "1"));
            let p: f64 = p
                .trim()
                .parse()
                .with_context(|| format!("--delay {s}: {p:?} is not a percentage"))?;
            let n: u32 = n
                .trim()
                .parse()
                .with_context(|| format!("--delay {s}: {n:?} is not a SYNC count"))?;
            if n == 0 {
                bail!("--delay {s}: a delay of 0 SYNCs is no delay");
            }
            (pct(p, "delay")?, n)
        }
    };
    let drop = pct(cli.drop, "drop")?;
    if drop + delay > 1.0 {
        bail!("--drop and --delay add up to more than 100 %");
    }
    let classes =
        FrameClasses::parse(&cli.fault_frames).map_err(|e| anyhow::anyhow!("--fault-frames: {e}"))?;
    Ok(FrameFaults {
        drop,
        delay,
        delay_syncs,
        classes,
        seed: cli.seed,
    })
}

fn open_bus(iface: &str) -> anyhow::Result<SocketCanBus> {
    const ENODEV: i32 = 19;
    const EAFNOSUPPORT: i32 = 97;
    let bus = match SocketCanBus::open(iface, &[]) {
        Ok(b) => b,
        Err(e) => {
            let hint = match e.raw_os_error() {
                Some(EAFNOSUPPORT) => "this kernel has no SocketCAN (built without CONFIG_CAN); run inside \
                     the project's guest, which has vcan0 and vcan1:\n  scripts/vcan-vm target/debug/rtarm-sim ..."
                    .to_string(),
                Some(ENODEV) => format!(
                    "no interface {iface}; for a virtual one (root):\n  modprobe vcan && ip link add dev {iface} \
                     type vcan && ip link set up {iface}\nor, on a kernel without CAN: scripts/vcan-vm target/debug/rtarm-sim ..."
                ),
                _ => format!("is {iface} up? (ip link set up {iface})"),
            };
            bail!("cannot open CAN interface {iface}: {e}\n{hint}");
        }
    };
    Ok(bus)
}

/// Returns once a frame may be waiting on one of `buses` (non-blocking
/// sockets), or after [`WAIT`].
fn wait_frames(buses: &[FaultyBus<SocketCanBus>]) {
    use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
    use std::os::fd::AsFd;
    let mut fds: Vec<PollFd<'_>> = buses
        .iter()
        .map(|b| PollFd::new(b.inner_ref().as_fd(), PollFlags::POLLIN))
        .collect();
    // An error (EINTR on a signal) is a wake-up like any other.
    let _ = poll(&mut fds, PollTimeout::try_from(WAIT).unwrap_or(PollTimeout::NONE));
}

/// The node ids of each `--nodes`.
fn node_lists(cli: &Cli) -> anyhow::Result<Vec<Vec<u8>>> {
    let list = |s: &String| -> anyhow::Result<Vec<u8>> {
        s.split(',')
            .map(|n| {
                n.trim()
                    .parse()
                    .map_err(|_| anyhow::anyhow!("--nodes {s}: {n:?} is not a node id (1..=127)"))
            })
            .collect()
    };
    cli.nodes.iter().map(list).collect()
}

/// The node ids in axis order, and each one's bus (an index into --iface).
fn node_ids(cli: &Cli, axes: usize) -> anyhow::Result<(Vec<NodeId>, Vec<usize>)> {
    let lists = node_lists(cli)?;
    let (raw, bus_of): (Vec<u8>, Vec<usize>) = match (cli.iface.len(), lists.len()) {
        (i, 0) if i > 1 => bail!("--iface given {i} times: give one --nodes for each"),
        (_, 0) => ((1..=axes as u8).collect(), vec![0; axes]),
        // One interface: every --nodes is its.
        (1, _) => {
            let raw = lists.concat();
            let n = raw.len();
            (raw, vec![0; n])
        }
        (i, n) if i != n => bail!("--iface given {i} times and --nodes {n}: one --nodes for each interface"),
        _ => lists
            .iter()
            .enumerate()
            .flat_map(|(b, ids)| ids.iter().map(move |id| (*id, b)))
            .unzip(),
    };
    if let Some(i) = cli
        .iface
        .iter()
        .position(|i| cli.iface.iter().filter(|j| *j == i).count() > 1)
    {
        bail!("--iface {} twice", cli.iface[i]);
    }
    let mut ids = Vec::with_capacity(raw.len());
    for n in raw {
        let id = NodeId::new(n).map_err(|_| anyhow::anyhow!("--nodes: {n} is not a node id (1..=127)"))?;
        if ids.contains(&id) {
            bail!("--nodes: node {n} twice");
        }
        ids.push(id);
    }
    Ok((ids, bus_of))
}

/// What a run did, for the last status line.
struct Summary {
    syncs: u64,
    time: f64,
    frames: rtarm_drives::faults::FrameStats,
    receive_errors: u64,
    /// Each drive's node id and CiA 402 state at exit.
    states: Vec<String>,
}

/// The drive bank on its buses until `stop`, for an arm of any size.
struct Emulate<'a> {
    setup: ArmSetup,
    config: BankConfig,
    ifaces: &'a [String],
    buses: Vec<SocketCanBus>,
    bus_of: Vec<usize>,
    faults: FrameFaults,
    stop: &'a AtomicBool,
}

impl ArmTask for Emulate<'_> {
    type Output = anyhow::Result<Summary>;

    fn run<const N: usize, D>(self, arm: Served<'_, N, D>) -> Self::Output
    where
        D: Dynamics<N> + Copy + Send + Sync + PartialEq + std::fmt::Debug + 'static,
    {
        let Emulate {
            setup,
            config,
            ifaces,
            buses,
            bus_of,
            faults,
            stop,
        } = self;
        let bank = DriveBank::new(
            Plant::new(arm.dynamics, arm::plant_config::<N>(&setup)?),
            setup.axes,
            config,
        )?
        .on_buses(bus_of)?;
        run(bank, ifaces, buses, faults, stop)
    }
}

fn run<const N: usize, D: Dynamics<N>>(
    mut bank: DriveBank<N, D>,
    ifaces: &[String],
    buses: Vec<SocketCanBus>,
    faults: FrameFaults,
    stop: &AtomicBool,
) -> anyhow::Result<Summary> {
    // Each bus its own drop/delay decisions (seeds seed, seed + 1, ...).
    let mut buses: Vec<FaultyBus<SocketCanBus>> = buses
        .into_iter()
        .enumerate()
        .map(|(b, bus)| {
            FaultyBus::new(
                bus,
                FrameFaults {
                    seed: faults.seed.wrapping_add(b as u64),
                    ..faults
                },
            )
        })
        .collect();
    let start = std::time::Instant::now();
    let now = || Instant::from_micros(u64::try_from(start.elapsed().as_micros()).unwrap_or(u64::MAX));
    let mut receive_errors = 0u64;
    let mut down = vec![false; buses.len()];
    while !stop.load(Ordering::Relaxed) {
        wait_frames(&buses);
        for b in 0..buses.len() {
            // What this bus has, then on to the next.
            loop {
                match buses[b].try_recv() {
                    Ok(Some((frame, _))) => {
                        down[b] = false;
                        bank.receive_on(now(), b, &frame, &mut buses);
                    }
                    Ok(None) => break,
                    Err(BusError::Down) => {
                        // Like drives on a dead bus: they run on (their
                        // heartbeat consumers see the master's silence)
                        // until it is back.
                        receive_errors += 1;
                        if !down[b] {
                            let iface = &ifaces[b];
                            eprintln!(
                                "rtarm-sim: the CAN interface went down ({iface}); the drives run on until it is back"
                            );
                        }
                        down[b] = true;
                        break;
                    }
                    Err(e) => {
                        receive_errors += 1;
                        if receive_errors == 1 {
                            eprintln!("rtarm-sim: receive error: {e} (counted, going on)");
                        }
                        break;
                    }
                }
            }
        }
        bank.poll_all(now(), &mut buses);
        if down.iter().any(|d| *d) {
            std::thread::sleep(WAIT);
        }
        for event in bank.take_events() {
            if let rtarm_drives::Event::BusOff { .. } = event {
                let busoff = rtarm_canopen::socketcan::CAN_ERR_BUSOFF;
                if let Err(e) = buses[0].inner().send_error_frame(busoff, &[0; 8]) {
                    eprintln!("rtarm-sim: cannot send the bus-off error frame: {e}");
                }
            }
            println!("rtarm-sim: {event}");
        }
    }
    let states = bank
        .nodes_mut()
        .iter_mut()
        .map(|n| format!("node {} {:?}", n.node().raw(), n.drive().state()))
        .collect();
    let mut frames = rtarm_drives::faults::FrameStats::default();
    for bus in &buses {
        frames += bus.stats();
    }
    Ok(Summary {
        states,
        syncs: bank.syncs(),
        time: bank.time(),
        frames,
        receive_errors,
    })
}

fn describe(
    cli: &Cli,
    arm: &ArmFile,
    axes: &[rtarm_drives::arm::AxisSpec],
    faults: &FrameFaults,
    scheduled: &[Fault],
) -> String {
    let ids: Vec<String> = axes
        .iter()
        .map(|a| format!("{} {}", a.node.raw(), a.name))
        .collect();
    let on = match cli.iface.as_slice() {
        [one] => one.clone(),
        several => {
            let each: Vec<String> = several
                .iter()
                .zip(&cli.nodes)
                .map(|(i, n)| format!("{i} (nodes {n})"))
                .collect();
            each.join(" and ")
        }
    };
    let mut s = format!(
        "rtarm-sim: {} ({} axes, nodes {}) on {on}, {} ms per SYNC",
        arm.name,
        axes.len(),
        ids.join(", "),
        cli.period
    );
    let mut list = Vec::new();
    if faults.drop > 0.0 {
        list.push(format!("drop {} % of {}", faults.drop * 100.0, faults.classes));
    }
    if faults.delay > 0.0 {
        list.push(format!(
            "delay {} % of {} by {} SYNC(s)",
            faults.delay * 100.0,
            faults.classes,
            faults.delay_syncs
        ));
    }
    list.extend(scheduled.iter().map(Fault::to_string));
    if list.is_empty() {
        s.push_str("; no faults");
    } else {
        s.push_str("; faults: ");
        s.push_str(&list.join(", "));
    }
    s
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    if !(cli.period.is_finite() && cli.period > 0.0) {
        bail!("--period {}: must be a positive number of ms", cli.period);
    }
    let arm = rtarm_config::load_arm(&cli.arm).map_err(|e| anyhow::anyhow!("{e}"))?;
    let (nodes, bus_of) = node_ids(&cli, arm.model.dof())?;
    let setup = arm::setup(
        &arm,
        &nodes,
        DriveOptions {
            counts_per_rev: cli.counts_per_rev,
            rated_torque: cli.rated_torque,
        },
    )?;
    let faults = frame_faults(&cli)?;
    let scheduled: Vec<Fault> = [
        &cli.drive_fault,
        &cli.heartbeat_stop,
        &cli.bus_off,
        &cli.encoder_glitch,
        &cli.torque_limit,
    ]
    .into_iter()
    .flatten()
    .copied()
    .collect();
    for f in &scheduled {
        if let Some(n) = f.node
            && !nodes.iter().any(|id| id.raw() == n)
        {
            bail!("fault \"{f}\": node {n} is not one of --nodes");
        }
    }
    let buses = cli
        .iface
        .iter()
        .map(|i| open_bus(i))
        .collect::<anyhow::Result<Vec<_>>>()?;

    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing signal handlers")?;
    }
    println!("{}", describe(&cli, &arm, &setup.axes, &faults, &scheduled));
    let config = BankConfig {
        period: cli.period / 1000.0,
        faults: scheduled,
        q0: cli.q0.clone(),
    };
    let summary = arm.model.dispatch(
        1.0,
        Emulate {
            setup,
            config,
            ifaces: &cli.iface,
            buses,
            bus_of,
            faults,
            stop: &stop,
        },
    )?;
    println!("rtarm-sim: drive states at exit: {}", summary.states.join(", "));
    let f = summary.frames;
    println!(
        "rtarm-sim: stopped after {} SYNCs ({:.3} s simulated); frames sent {}, dropped {}, delayed {}, \
         heartbeats silenced {}, send errors {}, receive errors {}",
        summary.syncs,
        summary.time,
        f.sent,
        f.dropped,
        f.delayed,
        f.silenced,
        f.errors,
        summary.receive_errors
    );
    Ok(())
}
