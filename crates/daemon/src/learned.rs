//! What the programs have learned, kept in the state directory across
//! restarts: one file per (program, scheme, period),
//! `<dir>/<daemon file stem>.<program>.<scheme>.<period µs>us.ilc`, in the
//! format of [`rtarm_config::ilc_store`] (written atomically: a crash
//! leaves the old input or the new one). Its key names the arm, the
//! program's trajectory and start, so a file learned on another motion is
//! never applied: it is set aside (`.rejected`) with a message, and the
//! program learns from zero.
//!
//! What is kept is the program's [`LearnedState`]: u and, for a guarded
//! program, the guard's best input and state (format 2 of the store). A
//! file from before the guard (format 1, u alone) is still read: the
//! guard starts fresh.

use std::path::{Path, PathBuf};

use rtarm_config::ilc_store::{self, StoreError};

use crate::config::{HiConfig, ProgramSpec};
use crate::program::LearnedState;

/// Where program `spec` of `hi` (daemon file `config`) keeps its input,
/// and the key it is kept under.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LearnedFile {
    /// The file.
    pub path: PathBuf,
    /// What it was learned on.
    pub key: String,
}

impl LearnedFile {
    /// Program `spec` of `hi`, whose daemon file is `config`, in `state_dir`.
    pub fn new(state_dir: &Path, config: &Path, hi: &HiConfig, spec: &ProgramSpec) -> LearnedFile {
        let stem = crate::fault_record::instance_name(config);
        let scheme = hi.spec.scheme.to_string();
        let period_us = hi.period.total_micros();
        LearnedFile {
            path: state_dir.join(format!("{stem}.{}.{scheme}.{period_us}us.ilc", spec.name)),
            key: format!(
                "arm={:?} program={} trajectory={:?} start={:?} scheme={scheme} period_us={period_us}",
                hi.arm.name, spec.name, spec.trajectory, spec.start
            ),
        }
    }

    /// The saved state for `shape` (joints, samples), as a [`LearnedState`]
    /// (u, and the guard's part when the file has one), and the
    /// repetitions it was learned from; `Ok(None)` when there is none yet. A file for
    /// another shape or motion is moved aside to `<file>.rejected` and
    /// named in the error.
    pub fn load(&self, shape: (usize, usize)) -> Result<Option<(Vec<f64>, u32)>, String> {
        if !self.path.exists() {
            return Ok(None);
        }
        let reject = |why: String| {
            let aside = self.path.with_extension("ilc.rejected");
            match std::fs::rename(&self.path, &aside) {
                Ok(()) => format!("{why}; moved to {}, learning starts from zero", aside.display()),
                Err(e) => format!("{why}; cannot move it aside ({e}), learning starts from zero"),
            }
        };
        let saved = match ilc_store::load(&self.path) {
            Ok(s) => s,
            Err(e @ StoreError::Io(..)) => return Err(e.to_string()),
            Err(e) => return Err(reject(e.to_string())),
        };
        if (saved.joints, saved.samples) != shape {
            return Err(reject(
                StoreError::Shape {
                    path: self.path.clone(),
                    expected: shape,
                    found: (saved.joints, saved.samples),
                }
                .to_string(),
            ));
        }
        if saved.trajectory != self.key {
            return Err(reject(
                StoreError::Trajectory {
                    path: self.path.clone(),
                    expected: self.key.clone(),
                    found: saved.trajectory,
                }
                .to_string(),
            ));
        }
        let mut state = saved.input;
        if let Some(g) = saved.guard {
            state.extend_from_slice(&g.best);
            let s = g.state;
            state.extend_from_slice(&[
                s.best_rmse,
                s.gain_scale,
                f64::from(s.strikes),
                f64::from(s.reverts),
                f64::from(u8::from(s.frozen)),
            ]);
        }
        Ok(Some((state, saved.iterations)))
    }

    /// What a program with no kept input does, in the words of the
    /// journal at start and of a reload's message.
    pub fn fresh(&self) -> String {
        format!("learns from zero, kept in {}", self.path.display())
    }

    /// A program that took the input kept here, learned from `repetitions`.
    pub fn restored(&self, repetitions: u32) -> String {
        format!(
            "learned input restored from {} ({repetitions} repetitions)",
            self.path.display()
        )
    }

    /// A program that refused the input kept here (`why`).
    pub fn refused(&self, why: impl std::fmt::Display) -> String {
        format!("{}: {why}; learns from zero", self.path.display())
    }

    /// Keeps `state` (a [`LearnedState`] of shape (joints, samples)),
    /// learned from `repetitions`.
    pub fn save(&self, shape: (usize, usize), repetitions: u32, state: &[f64]) -> Result<(), StoreError> {
        let Some(parsed) = LearnedState::parse(state, shape.0 * shape.1) else {
            return Err(StoreError::Format(
                self.path.clone(),
                "learned state length does not match its shape",
            ));
        };
        ilc_store::save_input(
            &self.path,
            shape,
            repetitions,
            parsed.input,
            parsed.guard.map(|(best, g)| (g, best)),
            &self.key,
        )
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::config::{self, RunOptions};

    fn hi(trajectory: &str) -> HiConfig {
        let text = format!(
            "arm = \"arms/palletizer.toml\"\nperiod_ms = 10.0\nscheme = \"ct\"\n[[program]]\nname = \"pick\"\n\
             trajectory = \"{trajectory}\"\nilc = \"p-type\"\n[[bus]]\niface = \"vcan0\"\nnodes = [1, 2, 3]\n"
        );
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/cell.toml");
        config::parse(&text, &path, &RunOptions::default()).unwrap()
    }

    #[test]
    fn an_input_comes_back_only_for_its_own_motion() {
        let dir = std::env::temp_dir().join(format!("rtarm-learned-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let config = Path::new("/etc/rtarm/cell.toml");
        let a = hi("scurve:1.2,0.4,-0.3@2s");
        let file = LearnedFile::new(&dir, config, &a, &a.programs[0]);
        assert_eq!(file.path, dir.join("cell.pick.ct.10000us.ilc"));
        assert_eq!(file.load((3, 201)), Ok(None));
        let input: Vec<f64> = (0..603).map(|i| i as f64 * 1e-3).collect();
        file.save((3, 201), 7, &input).unwrap();
        assert_eq!(file.load((3, 201)), Ok(Some((input.clone(), 7))));
        // A guarded program's state: u, the best input and the guard's scalars.
        let mut state = input.clone();
        state.extend((0..603).map(|i| -(i as f64) * 1e-3));
        state.extend_from_slice(&[2.5e-4, 0.25, 1.0, 2.0, 1.0]);
        file.save((3, 201), 9, &state).unwrap();
        assert_eq!(file.load((3, 201)), Ok(Some((state.clone(), 9))));
        assert!(file.save((3, 201), 9, &state[1..]).is_err());
        file.save((3, 201), 7, &input).unwrap();
        // Another shape: set aside, said, never applied.
        let e = file.load((3, 202)).unwrap_err();
        assert!(
            e.contains("learned for 3 joints × 201 samples") && e.contains(".rejected"),
            "{e}"
        );
        assert!(!file.path.exists() && dir.join("cell.pick.ct.10000us.ilc.rejected").exists());
        // Another motion under the same name: the same.
        file.save((3, 201), 7, &input).unwrap();
        let b = hi("scurve:1.2,0.4,-0.2@2s");
        let other = LearnedFile::new(&dir, config, &b, &b.programs[0]);
        assert_eq!(other.path, file.path);
        let e = other.load((3, 201)).unwrap_err();
        assert!(
            e.contains("learned on trajectory") && e.contains("from zero"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
