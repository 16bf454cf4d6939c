//! Controllers: the inner loop's PIDs and L1 adaptive block, the grip-drop recovery and the
//! outer (centre) loop.

pub mod curvature_lead;
pub mod entry;
pub mod grip_drop;
pub mod l1;
pub mod low_pass;
pub mod operating_point;
pub mod outer;
pub mod pid;
pub mod radius_trim;
pub mod sideslip_rate;
