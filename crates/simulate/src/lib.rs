//! rtarm-simulate: the back end of `rtarm simulate`, the offline tool.
//!
//! A [`Request`] (the command line's words) becomes a
//! `rtarm_config::setup::ControlSpec`; the setup stage builds the law from
//! it, the same stage rtarmd uses, so a law tuned here is the law the
//! daemon runs. [`simulate_file`] then runs it, with optional ILC on top
//! ([`learning`]), for a number of iterations against the in-process plant
//! (`rtarm-plant`), keeping what ILC learned in a file between runs when
//! asked ([`rtarm_config::ilc_store`]), and returns a [`Simulation`] whose
//! [`SimulationReport`] is the JSON of `rtarm simulate --json`.

pub mod learning;
mod request;

pub use request::{
    IterationReport, Request, SampleRows, Simulation, SimulationReport, SpecError, simulate_file,
};
