//! The fault an operator has not acknowledged yet, kept in the state
//! directory (systemd's `StateDirectory=`) so that a daemon restarted after
//! a safety stop does not enable the arm by itself: `<dir>/<instance>.fault`
//! holds the cause; `rtarmd --ack-fault` removes it (and lets enabling reset
//! a drive found in fault).

use std::io;
use std::path::{Path, PathBuf};

/// A daemon instance's name: its daemon file's stem (`/etc/rtarm/can0.toml`
/// → `can0`), which names its fault record, learned inputs and socket.
pub fn instance_name(config: &Path) -> String {
    config
        .file_stem()
        .map_or_else(|| "rtarmd".to_string(), |s| s.to_string_lossy().into_owned())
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
}

#[cfg(test)]
mod test {
    use super::*;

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
}
