//! The drift vehicle: the bicycle model of Yang, Lu, Yang and Mo, "A Hierarchical Control
//! Framework for Drift Maneuvering of Autonomous Vehicles", with combined-slip Pacejka tires and
//! load transfer; a deterministic fixed-step RK4 integrator; the actuators between a command
//! and the model's input ([`Actuators`]: dead time, rate-limited lag, range); and the
//! drift-equilibrium solver with the feedforward table built from it.
//!
//! # Conventions
//!
//! - **Units**: SI throughout, `f64`: metres, seconds, radians, kilograms, newtons. Every field's
//!   doc gives its unit in brackets.
//! - **World frame**: x and y horizontal, z up (the motion-capture frame); yaw ψ is measured
//!   counter-clockwise from +x and is not wrapped. [`VehicleState`] holds the paper's
//!   X = [x, y, ψ, ẋ, ẏ, ψ̇] with *world-frame* velocities.
//! - **Body frame**: ISO 8855, x forward, y left, z up ([`BodyVelocity`]).
//! - **Signs**: steering δ is positive to the left; the yaw rate is positive counter-clockwise;
//!   sideslip β = atan2(ẏ, ẋ) − ψ, so a counter-clockwise drift has ψ̇ > 0 and β < 0, and its
//!   equilibrium steers *into* the turn (δ > 0). The wheel speed ω [rad/s] is shared by both axles
//!   (4WD); traction comes from ω r > V cos β.
//!
//! # Example
//!
//! The authors' reference drift: a 10 m circle on snow at β = −3π/8, held open loop.
//!
//! ```
//! use drift_model::{Rk4, TireParams, Vehicle, VehicleParams, VehicleState};
//! use std::f64::consts::PI;
//!
//! let car = Vehicle::new(VehicleParams::fullsize())?;
//! let snow = TireParams::SNOW.into();
//! let eq = car.drift_equilibria(10.0, -3.0 * PI / 8.0, &snow)?[0];
//! assert!((eq.speed - 3.4523).abs() < 1e-4 && (eq.steering - 0.12732).abs() < 1e-5);
//!
//! // Start on the circle about the origin at (10, 0), moving +y, nose 3π/8 inside the circle.
//! let yaw = PI / 2.0 + 3.0 * PI / 8.0;
//! let mut state = VehicleState { x: 10.0, vy: eq.speed, yaw, yaw_rate: eq.yaw_rate(), ..Default::default() };
//! let rk4 = Rk4::new(0.01, 1)?;
//! for _ in 0..1000 {
//!     state = car.step(&state, &eq.actuation(), &snow, &rk4);
//! }
//! // Ten seconds later it is still on the circle.
//! assert!((state.x.hypot(state.y) - 10.0).abs() < 1e-3);
//! # Ok::<(), drift_model::Error>(())
//! ```

mod actuator;
mod angle;
mod batch;
mod bicycle;
mod equilibrium;
mod error;
mod integrate;
mod lanes;
mod mu_response;
mod params;
mod state;
mod table;
mod tire;
mod trig;

pub use actuator::{
    ActuatorModel, ActuatorParams, Actuators, MAX_DEAD_TIME, SteeringParams, WheelSpeedParams,
};
pub use angle::wrap_angle;
pub use bicycle::{AxleKinetics, HeldInput, Kinetics, Vehicle};
pub use equilibrium::{Eigenvalue, Equilibrium, EquilibriumSearch};
pub use error::{Error, Result};
pub use integrate::Rk4;
pub use mu_response::ConstantMuResponse;
pub use params::VehicleParams;
pub use state::{Actuation, BodyVelocity, StateDerivative, VehicleState};
pub use table::{EquilibriumTable, Feedforward, TableGrip};
pub use tire::{TireModel, TireParams};
