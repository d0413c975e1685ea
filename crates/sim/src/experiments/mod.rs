//! The seeds' experiments, reproduced in simulation.
//!
//! One function per experiment of the three papers, each returning plain
//! result structs (the `rtarm experiments` command only prints and plots
//! them). Everything is seeded and deterministic.
//!
//! - [`seed003`]: Khosla's CT / RCT / IJC / FED / RFED on the CMU DD Arm II
//!   (Table 1, T2, sampling periods, ±20 % inertia);
//! - [`seed000`]: FF, PID, passivity-based and passivity + ILC on the
//!   palletizer, and the Φ × l sweep (Fig. 12);
//! - [`seed001`]: PD + FF against PD + PD-type ILC on the Delta over 48
//!   iterations (Table 2, Fig. 18);
//! - [`simulate`]: any scheme by name, with optional ILC, for
//!   `rtarm simulate`, and [`simulate_arm`]: the same on an arm file with a
//!   trajectory SPEC, as `rtarm simulate` runs it;
//! - [`report`] and [`plot`]: the markdown report, ordering checks and PNG
//!   plots of `rtarm experiments`.
//!
//! The plant always carries what the controller's model lacks, as in the
//! papers: friction of the actuators (the CMU arm), the DC motors and
//! gearbox friction (the palletizer), the gear friction of the Delta.

pub mod plot;
pub mod report;
pub mod seed000;
pub mod seed001;
pub mod seed003;
pub mod simulate;
pub mod simulate_arm;

mod runner;

pub use runner::{Failure, RunOptions, RunResult, Sampled, Trace, run};
