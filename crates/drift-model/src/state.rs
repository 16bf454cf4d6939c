//! The model's state, input and state derivative.

use serde::{Deserialize, Serialize};

use crate::angle::wrap_angle;

/// The paper's state X = [x, y, ψ, ẋ, ẏ, ψ̇], all in the world frame.
///
/// World frame: x and y horizontal \[m\], z up; yaw ψ counter-clockwise from +x \[rad\], not
/// wrapped (it is integrated continuously). `vx`, `vy` are the *world-frame* velocity
/// components ẋ, ẏ [m/s]; [`body_velocity`](Self::body_velocity) gives the body-frame ones.
/// In TOML omitted fields are 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleState {
    /// Position x of the centre of gravity \[m\].
    pub x: f64,
    /// Position y of the centre of gravity \[m\].
    pub y: f64,
    /// Heading ψ, counter-clockwise from +x \[rad\].
    pub yaw: f64,
    /// World-frame velocity ẋ [m/s].
    pub vx: f64,
    /// World-frame velocity ẏ [m/s].
    pub vy: f64,
    /// Yaw rate ψ̇, positive counter-clockwise [rad/s].
    pub yaw_rate: f64,
}

impl VehicleState {
    /// The state as the array [x, y, ψ, ẋ, ẏ, ψ̇] (the integrator's layout).
    #[inline]
    #[must_use]
    pub fn to_array(&self) -> [f64; 6] {
        [self.x, self.y, self.yaw, self.vx, self.vy, self.yaw_rate]
    }

    /// The inverse of [`to_array`](Self::to_array).
    #[inline]
    #[must_use]
    pub fn from_array(a: [f64; 6]) -> Self {
        let [x, y, yaw, vx, vy, yaw_rate] = a;
        Self {
            x,
            y,
            yaw,
            vx,
            vy,
            yaw_rate,
        }
    }

    /// Speed V = |(ẋ, ẏ)| [m/s].
    #[must_use]
    pub fn speed(&self) -> f64 {
        self.vx.hypot(self.vy)
    }

    /// Sideslip β = wrap(atan2(ẏ, ẋ) − ψ) ∈ (−π, π] \[rad\]; 0 at standstill.
    ///
    /// A counter-clockwise drift has β < 0 (the velocity points right of the nose).
    #[must_use]
    pub fn sideslip(&self) -> f64 {
        wrap_angle(self.vy.atan2(self.vx) - self.yaw)
    }

    /// Velocity in the body frame (x forward, y left) [m/s] and the yaw rate [rad/s].
    #[must_use]
    pub fn body_velocity(&self) -> BodyVelocity {
        let (s, c) = self.yaw.sin_cos();
        BodyVelocity {
            forward: self.vx * c + self.vy * s,
            left: -self.vx * s + self.vy * c,
            yaw_rate: self.yaw_rate,
        }
    }

    /// Whether every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// Velocity in the body frame (ISO 8855: x forward, y left, z up).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyVelocity {
    /// Forward velocity u [m/s].
    pub forward: f64,
    /// Leftward velocity v [m/s].
    pub left: f64,
    /// Yaw rate r, positive counter-clockwise [rad/s].
    pub yaw_rate: f64,
}

/// The paper's input U = [δ, ω].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuation {
    /// Front steering angle δ, positive to the left \[rad\].
    pub steering: f64,
    /// Wheel rotational speed ω shared by both axles (4WD) [rad/s]; negative is reversing.
    pub wheel_speed: f64,
}

/// The time derivative Ẋ = [ẋ, ẏ, ψ̇, ẍ, ÿ, ψ̈] of a [`VehicleState`], world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateDerivative {
    /// ẋ [m/s].
    pub vx: f64,
    /// ẏ [m/s].
    pub vy: f64,
    /// ψ̇ [rad/s].
    pub yaw_rate: f64,
    /// ẍ [m/s²].
    pub ax: f64,
    /// ÿ [m/s²].
    pub ay: f64,
    /// ψ̈ [rad/s²].
    pub yaw_accel: f64,
}

impl StateDerivative {
    /// The derivative as an array, in the layout of [`VehicleState::to_array`].
    #[inline]
    #[must_use]
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.vx,
            self.vy,
            self.yaw_rate,
            self.ax,
            self.ay,
            self.yaw_accel,
        ]
    }

    /// The derivative from an array in the layout of [`to_array`](Self::to_array).
    #[inline]
    #[must_use]
    pub fn from_array([vx, vy, yaw_rate, ax, ay, yaw_accel]: [f64; 6]) -> Self {
        Self {
            vx,
            vy,
            yaw_rate,
            ax,
            ay,
            yaw_accel,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn sideslip_of_a_counter_clockwise_drift_is_negative() {
        // Heading +y, moving +x: the velocity is to the right of the nose.
        let s = VehicleState {
            yaw: PI / 2.0,
            vx: 1.0,
            ..VehicleState::default()
        };
        assert!((s.sideslip() + PI / 2.0).abs() < 1e-12);
        let b = s.body_velocity();
        assert!(b.forward.abs() < 1e-12 && (b.left + 1.0).abs() < 1e-12);
    }

    #[test]
    fn array_round_trip() {
        let s = VehicleState::from_array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(s.to_array(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }
}
