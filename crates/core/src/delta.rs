//! The Delta robot of seed 001 (placeholder, filled in by its own module work).
