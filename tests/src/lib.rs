//! Shared helpers for rtarm's cross-crate tests.

use std::path::PathBuf;

/// The repository's `config/arms` directory.
pub fn arms_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/arms")
}
