//! The `drift-sim` command line (being written).
fn main() {}
