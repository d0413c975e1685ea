//! rtarm-experiments: the seeds' experiments, reproduced on the in-process
//! plant (`rtarm-plant`), with the report and plots of `rtarm experiments`.
//!
//! One study per paper, each built from its arm file through the setup
//! stage (`rtarm_config::setup`: the same laws and gains rtarmd and `rtarm
//! simulate` build), each returning plain result structs. Everything is
//! seeded and deterministic.
//!
//! - [`direct_drive`]: CT / RCT / IJC / FED / RFED on the CMU DD Arm II
//!   (seed 003: Table 1, T2, sampling periods, ±20 % inertia);
//! - [`palletizer`]: FF, PID, passivity-based and passivity + ILC on the
//!   palletizer, and the Φ × l sweep (seed 000, Fig. 12);
//! - [`delta`]: PD + FF against PD + PD-type ILC on the Delta over 48
//!   iterations (seed 001, Table 2, Fig. 18);
//! - [`report`] and [`plot`]: the markdown report, ordering checks and the
//!   PNG figures (drawn by `rtarm-plot`).
//!
//! The plant always carries what the controller's model lacks, as in the
//! papers: friction of the actuators (the CMU arm), the DC motors and
//! gearbox friction (the palletizer), the gear friction of the Delta.

pub mod delta;
pub mod direct_drive;
pub mod palletizer;
pub mod plot;
pub mod report;
