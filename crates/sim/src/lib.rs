//! rtarm-sim: the plant simulator (work in progress).
