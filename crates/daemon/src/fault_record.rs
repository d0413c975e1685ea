//! The fault an operator has not acknowledged yet, kept in the state
//! directory (systemd's `StateDirectory=`) so that a daemon restarted after
//! a safety stop does not enable the arm by itself: `<dir>/<instance>.fault`
//! holds the cause. `rtarmd --ack-fault` removes it (and lets enabling reset
//! a drive found in fault); so does `rtarm fault-reset`, which turns it into
//! `<dir>/<instance>.ack` for the next start to take.

use std::io;
use std::path::{Path, PathBuf};

/// A daemon instance's name: its daemon file's stem (`/etc/rtarm/can0.toml`
/// → `can0`), which names its fault record, learned inputs and socket.
pub fn instance_name(config: &Path) -> String {
    config
        .file_stem()
        .map_or_else(|| "rtarmd".to_string(), |s| s.to_string_lossy().into_owned())
}

/// `$STATE_DIRECTORY` (systemd's `StateDirectory=`, its first entry), else
/// /var/lib/rtarm: where rtarmd and `rtarm fault-reset` look by default.
pub fn default_state_dir() -> PathBuf {
    systemd_dir("STATE_DIRECTORY", "/var/lib/rtarm")
}

/// The first directory of systemd's `$var` (a `:`-separated list), else
/// `default`.
pub fn systemd_dir(var: &str, default: &str) -> PathBuf {
    match std::env::var(var) {
        Ok(list) if !list.is_empty() => PathBuf::from(list.split(':').next().unwrap_or(&list)),
        _ => PathBuf::from(default),
    }
}

/// When the file at `path` was last written (a fault record keeps its
/// time when acknowledged: the rename keeps it).
pub fn written_at(path: &Path) -> Option<std::time::SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// `t` as UTC, ISO 8601 to the second (`2026-12-21T18:40:05Z`).
pub fn utc(t: std::time::SystemTime) -> String {
    let secs = t.duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rest) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's days_from_civil, inverted).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rest / 3600,
        rest % 3600 / 60,
        rest % 60
    )
}

/// The record of one daemon instance (named after its daemon file).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FaultRecord {
    path: PathBuf,
}

impl FaultRecord {
    /// The record of the daemon file `config` in `state_dir`: its file stem
    /// plus `.fault` (`/etc/rtarm/can0.toml` → `<state_dir>/can0.fault`).
    pub fn new(state_dir: &Path, config: &Path) -> FaultRecord {
        let stem = instance_name(config);
        FaultRecord {
            path: state_dir.join(format!("{stem}.fault")),
        }
    }

    /// Where it lives.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The unacknowledged fault, if any.
    pub fn read(&self) -> io::Result<Option<String>> {
        match std::fs::read_to_string(&self.path) {
            Ok(text) => Ok(Some(text.trim_end().to_string())),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// Keep `cause` until acknowledged (the directory is created if
    /// missing; the file is replaced whole, never left half-written).
    pub fn write(&self, cause: &str) -> io::Result<()> {
        if let Some(dir) = self.path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let tmp = self.path.with_extension("fault.tmp");
        std::fs::write(&tmp, format!("{cause}\n"))?;
        std::fs::rename(&tmp, &self.path)
    }

    /// The operator acknowledged it.
    pub fn clear(&self) -> io::Result<()> {
        match std::fs::remove_file(&self.path) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => Err(e),
            _ => Ok(()),
        }
    }

    /// When the fault was kept (the record's modification time).
    pub fn recorded_at(&self) -> Option<std::time::SystemTime> {
        std::fs::metadata(&self.path).and_then(|m| m.modified()).ok()
    }

    /// `rtarm fault-reset`: the fault becomes an acknowledgement for the
    /// next start (renamed whole to [`FaultRecord::ack_path`]); its cause,
    /// `None` when none was kept.
    pub fn acknowledge(&self) -> io::Result<Option<String>> {
        let Some(cause) = self.read()? else {
            return Ok(None);
        };
        std::fs::rename(&self.path, self.ack_path())?;
        Ok(Some(cause))
    }

    /// Where an acknowledged fault waits for the next start.
    pub fn ack_path(&self) -> PathBuf {
        self.path.with_extension("ack")
    }

    /// At start: the cause of a fault acknowledged by `rtarm fault-reset`,
    /// which this start takes (removes).
    pub fn take_acknowledged(&self) -> io::Result<Option<String>> {
        let path = self.ack_path();
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                std::fs::remove_file(&path)?;
                Ok(Some(text.trim_end().to_string()))
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e),
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn utc_is_the_civil_date() {
        let at = |s: u64| utc(std::time::UNIX_EPOCH + std::time::Duration::from_secs(s));
        assert_eq!(at(0), "1970-01-01T00:00:00Z");
        // date -u -d @951782400: 2000-02-29 (a leap day of a century year).
        assert_eq!(at(951_782_400), "2000-02-29T00:00:00Z");
        // date -u -d @1797878405
        assert_eq!(at(1_797_878_405), "2026-12-21T18:40:05Z");
    }

    #[test]
    fn kept_until_cleared() {
        let dir = std::env::temp_dir().join(format!("rtarm-fault-record-{}", std::process::id()));
        let r = FaultRecord::new(&dir.join("state"), Path::new("/etc/rtarm/can0.toml"));
        assert_eq!(r.path(), dir.join("state/can0.fault"));
        assert_eq!(r.read().unwrap(), None);
        r.write("axis 2: EMCY 0x2310 (error register 0x01)").unwrap();
        assert_eq!(
            r.read().unwrap().as_deref(),
            Some("axis 2: EMCY 0x2310 (error register 0x01)")
        );
        r.clear().unwrap();
        assert_eq!(r.read().unwrap(), None);
        r.clear().unwrap();
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn an_acknowledged_fault_waits_for_one_start() {
        let dir = std::env::temp_dir().join(format!("rtarm-fault-ack-{}", std::process::id()));
        let r = FaultRecord::new(&dir, Path::new("can0.toml"));
        assert_eq!(r.acknowledge().unwrap(), None, "nothing to acknowledge");
        r.write("axis 1: following error").unwrap();
        assert!(r.recorded_at().is_some());
        assert_eq!(
            r.acknowledge().unwrap().as_deref(),
            Some("axis 1: following error")
        );
        assert_eq!(r.read().unwrap(), None, "no longer refuses a start");
        assert_eq!(r.ack_path(), dir.join("can0.ack"));
        assert_eq!(
            r.take_acknowledged().unwrap().as_deref(),
            Some("axis 1: following error")
        );
        assert_eq!(r.take_acknowledged().unwrap(), None, "taken once");
        let _ = std::fs::remove_dir_all(dir);
    }
}
