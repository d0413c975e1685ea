//! Learned ILC inputs on disk, so learning survives a restart (the std side
//! of [`IlcMemory`]).
//!
//! One file per trajectory: a text header line naming the format, the
//! shape, the iterations learned and the trajectory it was learned on, then
//! the input u (samples × joints, sample-major) as little-endian f64, exact.
//!
//! Format 2 (`rtarm-ilc 2`) adds the guard's state ([`IlcGuard`]): the
//! header carries `best_rmse`, `gain_scale`, `strikes`, `reverts` and
//! `frozen`, and the best repetition's input follows u, in the same
//! layout. Format 1 files (no guard) still load: their guard starts fresh.
//! Writes go to a temporary file that is synced and renamed over the old
//! one, so a crash leaves either the old memory or the new one, never half.

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use rtarm_core::ilc::{GuardState, IlcGuard, IlcMemory};

const MAGIC_1: &str = "rtarm-ilc 1";
const MAGIC_2: &str = "rtarm-ilc 2";

/// The guard's part of a saved memory: its state and best input.
#[derive(Clone, Debug, PartialEq)]
pub struct SavedGuard {
    /// Best RMSE, gain scale, strikes, reverts, frozen.
    pub state: GuardState,
    /// The best repetition's input (the layout of u).
    pub best: Vec<f64>,
}

/// A learned input read from disk.
#[derive(Clone, Debug, PartialEq)]
pub struct SavedIlc {
    /// Joints per sample.
    pub joints: usize,
    /// Samples of the trajectory.
    pub samples: usize,
    /// Iterations that produced it.
    pub iterations: u32,
    /// What it was learned on (e.g. the arm file and trajectory spec).
    pub trajectory: String,
    /// u, samples × joints, sample-major.
    pub input: Vec<f64>,
    /// The guard's state (format 2), if it was saved with one.
    pub guard: Option<SavedGuard>,
}

/// Why a saved memory cannot be used.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum StoreError {
    /// Reading or writing failed.
    Io(PathBuf, std::io::ErrorKind),
    /// The file is not an rtarm ILC memory, or is damaged.
    Format(PathBuf, &'static str),
    /// Saved for another shape (joints, samples).
    Shape {
        /// The file.
        path: PathBuf,
        /// What the memory in use has.
        expected: (usize, usize),
        /// What the file holds.
        found: (usize, usize),
    },
    /// Saved for another trajectory.
    Trajectory {
        /// The file.
        path: PathBuf,
        /// The trajectory in use.
        expected: String,
        /// The trajectory in the file.
        found: String,
    },
}

impl fmt::Display for StoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StoreError::Io(p, e) => write!(f, "{}: {e}", p.display()),
            StoreError::Format(p, what) => {
                write!(f, "{}: not a usable rtarm ILC memory: {what}", p.display())
            }
            StoreError::Shape {
                path,
                expected,
                found,
            } => write!(
                f,
                "{}: learned for {} joints × {} samples, this run has {} × {}",
                path.display(),
                found.0,
                found.1,
                expected.0,
                expected.1
            ),
            StoreError::Trajectory {
                path,
                expected,
                found,
            } => write!(
                f,
                "{}: learned on trajectory {found:?}, this run is {expected:?}",
                path.display()
            ),
        }
    }
}

impl std::error::Error for StoreError {}

/// Writes what `memory` has learned to `path`, atomically (format 1).
pub fn save(
    path: &Path,
    memory: &IlcMemory<impl AsRef<[f64]> + AsMut<[f64]>>,
    trajectory: &str,
) -> Result<(), StoreError> {
    save_input(
        path,
        (memory.joints(), memory.samples()),
        memory.iteration(),
        memory.as_slice(),
        None,
        trajectory,
    )
}

/// [`save`] with the state and best input of `guard` (format 2).
pub fn save_with_guard(
    path: &Path,
    memory: &IlcMemory<impl AsRef<[f64]> + AsMut<[f64]>>,
    guard: &IlcGuard<impl AsRef<[f64]> + AsMut<[f64]>>,
    trajectory: &str,
) -> Result<(), StoreError> {
    save_input(
        path,
        (memory.joints(), memory.samples()),
        memory.iteration(),
        memory.as_slice(),
        Some((guard.state(), guard.best_input())),
        trajectory,
    )
}

/// Writes a learned input u (`shape` = (joints, samples), sample-major,
/// after `iterations`) to `path`, atomically, with the guard's state and
/// best input when given (format 2; format 1 without): what [`save`]
/// writes, from a copy of u (rtarmd's, taken off the RT thread).
pub fn save_input(
    path: &Path,
    shape: (usize, usize),
    iterations: u32,
    input: &[f64],
    guard: Option<(GuardState, &[f64])>,
    trajectory: &str,
) -> Result<(), StoreError> {
    let io = |e: std::io::Error| StoreError::Io(path.to_path_buf(), e.kind());
    if input.len() != shape.0 * shape.1 || guard.is_some_and(|(_, best)| best.len() != input.len()) {
        return Err(StoreError::Format(
            path.to_path_buf(),
            "input length does not match its shape",
        ));
    }
    let trajectory = trajectory.replace(['\n', '\r'], " ");
    let head = match guard {
        None => format!(
            "{MAGIC_1} joints={} samples={} iterations={iterations}",
            shape.0, shape.1
        ),
        Some((g, _)) => format!(
            "{MAGIC_2} joints={} samples={} iterations={iterations} best_rmse={:e} gain_scale={:e} \
             strikes={} reverts={} frozen={}",
            shape.0,
            shape.1,
            g.best_rmse,
            g.gain_scale,
            g.strikes,
            g.reverts,
            u8::from(g.frozen)
        ),
    };
    let mut bytes = format!("{head} trajectory={trajectory}\n").into_bytes();
    for v in input.iter().chain(guard.map_or(&[][..], |(_, best)| best)) {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    let tmp = path.with_extension("tmp");
    let mut file = std::fs::File::create(&tmp).map_err(io)?;
    file.write_all(&bytes).map_err(io)?;
    file.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads a memory saved by [`save`] (format 1 or 2).
pub fn load(path: &Path) -> Result<SavedIlc, StoreError> {
    let bytes = std::fs::read(path).map_err(|e| StoreError::Io(path.to_path_buf(), e.kind()))?;
    let bad = |what| StoreError::Format(path.to_path_buf(), what);
    let end = bytes
        .iter()
        .position(|b| *b == b'\n')
        .ok_or(bad("no header line"))?;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| bad("header is not text"))?;
    let (version, rest) = if let Some(rest) = header.strip_prefix(MAGIC_2) {
        (2, rest)
    } else if let Some(rest) = header.strip_prefix(MAGIC_1) {
        (1, rest)
    } else {
        return Err(bad(
            "header does not start with \"rtarm-ilc 1\" or \"rtarm-ilc 2\"",
        ));
    };
    let (fields, trajectory) = rest
        .split_once(" trajectory=")
        .ok_or(bad("header has no trajectory"))?;
    let mut counts = [None; 5];
    let mut reals = [None; 2];
    let mut frozen = None;
    for field in fields.split_whitespace() {
        let (key, value) = field.split_once('=').ok_or(bad("header field without ="))?;
        let count = |slot: usize, counts: &mut [Option<usize>; 5]| -> Result<(), StoreError> {
            counts[slot] = Some(
                value
                    .parse::<usize>()
                    .map_err(|_| bad("header number is not a number"))?,
            );
            Ok(())
        };
        let real = |slot: usize, reals: &mut [Option<f64>; 2]| -> Result<(), StoreError> {
            reals[slot] = Some(
                value
                    .parse::<f64>()
                    .map_err(|_| bad("header number is not a number"))?,
            );
            Ok(())
        };
        match (version, key) {
            (_, "joints") => count(0, &mut counts)?,
            (_, "samples") => count(1, &mut counts)?,
            (_, "iterations") => count(2, &mut counts)?,
            (2, "strikes") => count(3, &mut counts)?,
            (2, "reverts") => count(4, &mut counts)?,
            (2, "best_rmse") => real(0, &mut reals)?,
            (2, "gain_scale") => real(1, &mut reals)?,
            (2, "frozen") => frozen = Some(parse_flag(value).ok_or(bad("frozen is neither 0 nor 1"))?),
            _ => return Err(bad("unknown header field")),
        }
    }
    let [Some(joints), Some(samples), Some(iterations), strikes, reverts] = counts else {
        return Err(bad("header lacks joints, samples or iterations"));
    };
    let body = &bytes[end + 1..];
    let count = joints.checked_mul(samples).ok_or(bad("shape too large"))?;
    let copies = if version == 2 { 2 } else { 1 };
    if body.len() != count * 8 * copies {
        return Err(bad("data length does not match the header (truncated?)"));
    }
    let mut values = body
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
        .collect::<Vec<_>>();
    if values.iter().any(|v| !v.is_finite()) {
        return Err(bad("holds a value that is not finite"));
    }
    let guard = if version == 2 {
        let (Some(best_rmse), Some(gain_scale), Some(strikes), Some(reverts), Some(frozen)) =
            (reals[0], reals[1], strikes, reverts, frozen)
        else {
            return Err(bad("format 2 header lacks the guard's state"));
        };
        if best_rmse.is_nan() || best_rmse < 0.0 || !(gain_scale.is_finite() && gain_scale > 0.0) {
            return Err(bad("the guard's best RMSE or gain scale is out of range"));
        }
        let best = values.split_off(count);
        Some(SavedGuard {
            state: GuardState {
                best_rmse,
                gain_scale,
                strikes: u32::try_from(strikes).map_err(|_| bad("strike count too large"))?,
                reverts: u32::try_from(reverts).map_err(|_| bad("revert count too large"))?,
                frozen,
            },
            best,
        })
    } else {
        None
    };
    Ok(SavedIlc {
        joints,
        samples,
        iterations: u32::try_from(iterations).map_err(|_| bad("iteration count too large"))?,
        trajectory: trajectory.to_string(),
        input: values,
        guard,
    })
}

fn parse_flag(value: &str) -> Option<bool> {
    match value {
        "0" => Some(false),
        "1" => Some(true),
        _ => None,
    }
}

/// Loads `path` into `memory` when it was learned on `trajectory` with the
/// same shape; returns the iterations it holds (a guard's state in the
/// file is ignored).
pub fn restore(
    path: &Path,
    memory: &mut IlcMemory<impl AsRef<[f64]> + AsMut<[f64]>>,
    trajectory: &str,
) -> Result<u32, StoreError> {
    restore_input(path, memory, trajectory).map(|s| s.iterations)
}

/// [`restore`], and the guard's state and best input into `guard` when the
/// file has them (format 2; a format 1 file leaves `guard` fresh).
pub fn restore_with_guard(
    path: &Path,
    memory: &mut IlcMemory<impl AsRef<[f64]> + AsMut<[f64]>>,
    guard: &mut IlcGuard<impl AsRef<[f64]> + AsMut<[f64]>>,
    trajectory: &str,
) -> Result<u32, StoreError> {
    let saved = restore_input(path, memory, trajectory)?;
    if let Some(g) = &saved.guard {
        guard
            .restore(&g.best, g.state)
            .map_err(|_| StoreError::Format(path.to_path_buf(), "the guard's input does not fit"))?;
    }
    Ok(saved.iterations)
}

fn restore_input(
    path: &Path,
    memory: &mut IlcMemory<impl AsRef<[f64]> + AsMut<[f64]>>,
    trajectory: &str,
) -> Result<SavedIlc, StoreError> {
    let saved = load(path)?;
    let expected = (memory.joints(), memory.samples());
    if (saved.joints, saved.samples) != expected {
        return Err(StoreError::Shape {
            path: path.to_path_buf(),
            expected,
            found: (saved.joints, saved.samples),
        });
    }
    if saved.trajectory != trajectory.replace(['\n', '\r'], " ") {
        return Err(StoreError::Trajectory {
            path: path.to_path_buf(),
            expected: trajectory.to_string(),
            found: saved.trajectory,
        });
    }
    memory
        .load_from(&saved.input)
        .map_err(|_| StoreError::Format(path.to_path_buf(), "shape does not fit the memory"))?;
    Ok(saved)
}

#[cfg(test)]
mod test {
    use super::*;
    use rtarm_core::ilc::{Learning, LearningLaw};

    fn dir() -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "rtarm-ilc-store-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn learned(storage: &mut [f64]) -> IlcMemory<&mut [f64]> {
        let mut m = IlcMemory::new(storage, 2, 5).unwrap();
        for k in 0..5 {
            let e = [0.1 * k as f64, -0.2 + 0.03 * k as f64];
            m.record(k, &e, &[0.0, 0.0]).unwrap();
        }
        m.end_iteration(&Learning::new(LearningLaw::phase_lead(3.0, 1)));
        m
    }

    #[test]
    fn save_then_restore_gives_the_same_input_exactly() {
        let path = dir().join("round.ilc");
        let mut a = vec![0.0; IlcMemory::required_len(2, 5)];
        let memory = learned(&mut a);
        assert!(memory.as_slice().iter().any(|v| *v != 0.0));
        save(&path, &memory, "palletizer scurve").unwrap();
        assert!(!path.with_extension("tmp").exists());
        let mut b = vec![0.0; IlcMemory::required_len(2, 5)];
        let mut fresh = IlcMemory::new(&mut b, 2, 5).unwrap();
        assert_eq!(restore(&path, &mut fresh, "palletizer scurve").unwrap(), 1);
        assert_eq!(fresh.as_slice(), memory.as_slice());
    }

    #[test]
    fn the_guard_state_comes_back_and_format_1_files_still_load() {
        use rtarm_core::ilc::{GuardConfig, GuardEvent};
        let path = dir().join("guard.ilc");
        let mut a = vec![0.0; IlcMemory::required_len(2, 5)];
        let mut memory = learned(&mut a);
        let mut g = vec![0.0; IlcGuard::required_len(2, 5)];
        let mut guard = IlcGuard::new(&mut g, 2, 5, GuardConfig::DEFAULT).unwrap();
        let learning = Learning::new(LearningLaw::phase_lead(3.0, 1));
        for k in 0..5 {
            memory.record(k, &[0.01, 0.02], &[0.0, 0.0]).unwrap();
        }
        let r = guard.end_iteration(&mut memory, &learning);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Best);
        save_with_guard(&path, &memory, &guard, "t1").unwrap();
        let saved = load(&path).unwrap();
        let sg = saved.guard.unwrap();
        assert_eq!(sg.state, guard.state());
        assert_eq!(sg.best, guard.best_input());
        let mut b = vec![0.0; IlcMemory::required_len(2, 5)];
        let mut fresh = IlcMemory::new(&mut b, 2, 5).unwrap();
        let mut h = vec![0.0; IlcGuard::required_len(2, 5)];
        let mut fresh_guard = IlcGuard::new(&mut h, 2, 5, GuardConfig::DEFAULT).unwrap();
        assert_eq!(
            restore_with_guard(&path, &mut fresh, &mut fresh_guard, "t1").unwrap(),
            2
        );
        assert_eq!(fresh.as_slice(), memory.as_slice());
        assert_eq!(fresh_guard.state(), guard.state());
        assert_eq!(fresh_guard.best_input(), guard.best_input());
        // A format 1 file: the input, a fresh guard.
        save(&path, &memory, "t1").unwrap();
        assert!(std::fs::read(&path).unwrap().starts_with(b"rtarm-ilc 1 "));
        let mut fresh_guard = IlcGuard::new(&mut h, 2, 5, GuardConfig::DEFAULT).unwrap();
        restore_with_guard(&path, &mut fresh, &mut fresh_guard, "t1").unwrap();
        assert_eq!(fresh_guard.state(), rtarm_core::ilc::GuardState::FRESH);
        // A format 2 file cut short is refused.
        save_with_guard(&path, &memory, &guard, "t1").unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 8]).unwrap();
        assert!(load(&path).unwrap_err().to_string().contains("truncated"));
    }

    #[test]
    fn other_shapes_trajectories_and_damaged_files_are_refused() {
        let path = dir().join("refuse.ilc");
        let mut a = vec![0.0; IlcMemory::required_len(2, 5)];
        save(&path, &learned(&mut a), "t1").unwrap();
        let mut b = vec![0.0; IlcMemory::required_len(2, 6)];
        let mut other = IlcMemory::new(&mut b, 2, 6).unwrap();
        let e = restore(&path, &mut other, "t1").unwrap_err();
        assert!(
            e.to_string()
                .contains("learned for 2 joints × 5 samples, this run has 2 × 6"),
            "{e}"
        );
        let mut c = vec![0.0; IlcMemory::required_len(2, 5)];
        let mut same = IlcMemory::new(&mut c, 2, 5).unwrap();
        assert!(matches!(
            restore(&path, &mut same, "t2"),
            Err(StoreError::Trajectory { .. })
        ));
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
        let e = load(&path).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        std::fs::write(&path, b"hello\n").unwrap();
        assert!(matches!(load(&path), Err(StoreError::Format(..))));
        assert!(matches!(
            load(&dir().join("missing.ilc")),
            Err(StoreError::Io(..))
        ));
    }
}
