//! `drift`: hierarchical drift control for autonomous cars, after Yang, Lu, Yang and Mo.
//!
//! This facade re-exports the workspace's crates; it adds no logic of its own. It owns the
//! workspace-level `tests/`, `benches/` and `examples/`.
//!
//! - [`model`]: the vehicle (bicycle model, Pacejka tires, load transfer), RK4, drift equilibria.
//! - [`control`]: the estimators and controllers, the same in simulation and on the car.
//! - [`io`]: what the simulator and the car share: scenario files, the trace row, the MCAP log.
//! - [`sim`]: the deterministic simulator: the runner with its sensors, metrics, plots, sweeps.
//!
//! ```
//! use drift::model::{Vehicle, VehicleParams};
//! assert!(Vehicle::new(VehicleParams::rc10()).is_ok());
//! ```

pub use drift_control as control;
pub use drift_identify as identify;
pub use drift_io as io;
pub use drift_model as model;
pub use drift_sim as sim;
