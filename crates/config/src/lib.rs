//! rtarm-config (work in progress).
