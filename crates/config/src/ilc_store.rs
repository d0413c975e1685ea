//! Learned ILC inputs on disk, so learning survives a restart (the std side
//! of [`IlcMemory`]).
//!
//! One file per trajectory: a text header line naming the format, the
//! shape, the iterations learned and the trajectory it was learned on, then
//! the input u (samples × joints, sample-major) as little-endian f64, exact.
//! Writes go to a temporary file that is synced and renamed over the old
//! one, so a crash leaves either the old memory or the new one, never half.

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use rtarm_core::ilc::IlcMemory;

const MAGIC: &str = "rtarm-ilc 1";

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

/// Writes what `memory` has learned to `path`, atomically.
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
        trajectory,
    )
}

/// Writes a learned input u (`shape` = (joints, samples), sample-major,
/// after `iterations`) to `path`, atomically: what [`save`] writes, from a
/// copy of u (rtarmd's, taken off the RT thread).
pub fn save_input(
    path: &Path,
    shape: (usize, usize),
    iterations: u32,
    input: &[f64],
    trajectory: &str,
) -> Result<(), StoreError> {
    let io = |e: std::io::Error| StoreError::Io(path.to_path_buf(), e.kind());
    if input.len() != shape.0 * shape.1 {
        return Err(StoreError::Format(
            path.to_path_buf(),
            "input length does not match its shape",
        ));
    }
    let trajectory = trajectory.replace(['\n', '\r'], " ");
    let mut bytes = format!(
        "{MAGIC} joints={} samples={} iterations={iterations} trajectory={trajectory}\n",
        shape.0, shape.1
    )
    .into_bytes();
    for v in input {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    let tmp = path.with_extension("tmp");
    let mut file = std::fs::File::create(&tmp).map_err(io)?;
    file.write_all(&bytes).map_err(io)?;
    file.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads a memory saved by [`save`].
pub fn load(path: &Path) -> Result<SavedIlc, StoreError> {
    let bytes = std::fs::read(path).map_err(|e| StoreError::Io(path.to_path_buf(), e.kind()))?;
    let bad = |what| StoreError::Format(path.to_path_buf(), what);
    let end = bytes
        .iter()
        .position(|b| *b == b'\n')
        .ok_or(bad("no header line"))?;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| bad("header is not text"))?;
    let rest = header
        .strip_prefix(MAGIC)
        .ok_or(bad("header does not start with \"rtarm-ilc 1\""))?;
    let (fields, trajectory) = rest
        .split_once(" trajectory=")
        .ok_or(bad("header has no trajectory"))?;
    let mut shape = [None; 3];
    for field in fields.split_whitespace() {
        let (key, value) = field.split_once('=').ok_or(bad("header field without ="))?;
        let slot = match key {
            "joints" => 0,
            "samples" => 1,
            "iterations" => 2,
            _ => return Err(bad("unknown header field")),
        };
        shape[slot] = Some(
            value
                .parse::<usize>()
                .map_err(|_| bad("header number is not a number"))?,
        );
    }
    let [Some(joints), Some(samples), Some(iterations)] = shape else {
        return Err(bad("header lacks joints, samples or iterations"));
    };
    let body = &bytes[end + 1..];
    let count = joints.checked_mul(samples).ok_or(bad("shape too large"))?;
    if body.len() != count * 8 {
        return Err(bad("data length does not match the header (truncated?)"));
    }
    let input = body
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
        .collect::<Vec<_>>();
    if input.iter().any(|v| !v.is_finite()) {
        return Err(bad("holds a value that is not finite"));
    }
    Ok(SavedIlc {
        joints,
        samples,
        iterations: u32::try_from(iterations).map_err(|_| bad("iteration count too large"))?,
        trajectory: trajectory.to_string(),
        input,
    })
}

/// Loads `path` into `memory` when it was learned on `trajectory` with the
/// same shape; returns the iterations it holds.
pub fn restore(
    path: &Path,
    memory: &mut IlcMemory<impl AsRef<[f64]> + AsMut<[f64]>>,
    trajectory: &str,
) -> Result<u32, StoreError> {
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
    Ok(saved.iterations)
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
