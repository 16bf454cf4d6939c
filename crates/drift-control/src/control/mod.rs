//! Controllers: the inner loop's PIDs and L1 adaptive block, and the outer (centre) loop.

pub mod l1;
pub mod outer;
pub mod pid;
