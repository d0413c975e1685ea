//! One module per subcommand, plus what they share.

pub mod daemon;
pub mod dynamics;
pub mod excite;
pub mod experiments;
pub mod identify;
pub mod ops;
pub mod plot;
pub mod simulate;

use std::fmt;
use std::io::{self, Write as _};
use std::path::Path;

use rtarm_config::ArmFile;

/// An error with the exit code it deserves.
pub enum CliError {
    /// The user's input is wrong (exit 2).
    Input(anyhow::Error),
    /// Something else failed: writing a file, rendering a plot (exit 1).
    Runtime(anyhow::Error),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Input(_) => 2,
            CliError::Runtime(_) => 1,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Input(e) | CliError::Runtime(e) => write!(f, "{e:#}"),
        }
    }
}

/// Writes `text` to stdout (locked, flushed). A closed pipe (`rtarm ... |
/// head -1`) is not an error: the reader wanted no more, so the command
/// ends quietly with exit 0; any other write error is a runtime failure.
pub fn out(text: fmt::Arguments) -> Result<(), CliError> {
    let mut stdout = io::stdout().lock();
    match stdout.write_fmt(text).and_then(|()| stdout.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(CliError::Runtime(
            anyhow::Error::new(e).context("cannot write to stdout"),
        )),
    }
}

/// Loads an arm file; problems are input errors, printed one per line.
pub fn load_arm(path: &Path) -> Result<ArmFile, CliError> {
    let arm = rtarm_config::load_arm(path)
        .map_err(|e| CliError::Input(anyhow::anyhow!("invalid arm file\n{e}")))?;
    for w in &arm.warnings {
        eprintln!("rtarm: warning: {}: {w}", path.display());
    }
    if arm.model.implementation() == rtarm_core::Implementation::Generic {
        eprintln!(
            "rtarm: note: {}: no customized dynamics match this arm's structure; using the generic RNEA \
             (regenerate with `cargo run -p rtarm-codegen -- --write`)",
            path.display()
        );
    }
    Ok(arm)
}
