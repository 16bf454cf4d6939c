//! The model's accelerations under the constant-μ friction model, as explicit functions of μ.

use crate::bicycle::Vehicle;
use crate::state::{Actuation, VehicleState};

/// The world-frame accelerations (ẍ, ÿ, ψ̈) of one state and input under the constant-μ tire
/// model ([`TireModel::Constant`](crate::TireModel::Constant)), as functions of μ.
///
/// With a constant μ the friction directions −s/|s| do not depend on μ; only the load transfer
/// does. Writing p, q for the unit friction direction of each axle (front in the wheel frame),
/// a_f = p_f cos δ − q_f sin δ and b_f = p_f sin δ + q_f cos δ, the body-frame resultant is
///
/// ```text
/// den = L + μ h (a_f − p_r)
/// F_x = μ W (l_r a_f + l_f p_r) / den
/// F_y = μ W (l_r b_f + l_f q_r + μ h (a_f q_r − p_r b_f)) / den
/// M_z = μ W (l_f l_r (b_f − q_r) − μ h (l_f p_r b_f + l_r a_f q_r)) / den
/// ```
///
/// (W = m g, L = l_f + l_r; the μ² terms of F_x cancel), so every acceleration component is
/// exactly μ (c0 + c1 μ) / (L + k μ). The friction estimator fits μ to observed accelerations
/// with these coefficients, computed once per sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConstantMuResponse {
    /// c0 of (ẍ, ÿ, ψ̈) [m²/s², m²/s², rad·m/s²].
    pub c0: [f64; 3],
    /// c1 of (ẍ, ÿ, ψ̈) [m²/s², m²/s², rad·m/s²].
    pub c1: [f64; 3],
    /// Load-transfer coefficient k = h (a_f − p_r) \[m\].
    pub k: f64,
    /// Wheelbase L \[m\].
    pub wheelbase: f64,
    /// Combined slip s = |(s_x, s_y)| of the front and the rear axle [-] (kinematics only: the
    /// same under any friction model).
    pub slip: [f64; 2],
}

impl ConstantMuResponse {
    /// The accelerations (ẍ, ÿ, ψ̈) [m/s², m/s², rad/s²] at friction coefficient `mu`.
    #[inline]
    #[must_use]
    pub fn acceleration(&self, mu: f64) -> [f64; 3] {
        let den = self.wheelbase + self.k * mu;
        std::array::from_fn(|j| mu * (self.c0[j] + self.c1[j] * mu) / den)
    }

    /// d(ẍ, ÿ, ψ̈)/dμ at `mu` [m/s², m/s², rad/s²].
    #[inline]
    #[must_use]
    pub fn sensitivity(&self, mu: f64) -> [f64; 3] {
        let (l, k) = (self.wheelbase, self.k);
        let den = l + k * mu;
        std::array::from_fn(|j| {
            let (c0, c1) = (self.c0[j], self.c1[j]);
            (c0 * l + 2.0 * c1 * l * mu + c1 * k * mu * mu) / (den * den)
        })
    }
}

impl Vehicle {
    /// The constant-μ response of `state` under `input` (see [`ConstantMuResponse`]).
    #[must_use]
    pub fn constant_mu_response(
        &self,
        state: &VehicleState,
        input: &Actuation,
    ) -> ConstantMuResponse {
        let p = self.params();
        let (front, rear) = self.body_forces_parts(&state.body_velocity(), input);
        let (sin_d, cos_d) = input.steering.sin_cos();
        let (pf, qf, pr, qr) = (front.mu_x, front.mu_y, rear.mu_x, rear.mu_y);
        let a_f = pf * cos_d - qf * sin_d;
        let b_f = pf * sin_d + qf * cos_d;
        let (lf, lr, h) = (p.lf, p.lr, p.cg_height);
        let w = p.mass * p.gravity;
        let body_c0 = [
            w * (lr * a_f + lf * pr),
            w * (lr * b_f + lf * qr),
            w * lf * lr * (b_f - qr),
        ];
        let body_c1 = [
            0.0,
            w * h * (a_f * qr - pr * b_f),
            -w * h * (lf * pr * b_f + lr * a_f * qr),
        ];
        let (sin_y, cos_y) = state.yaw.sin_cos();
        let world = |c: [f64; 3]| {
            [
                (c[0] * cos_y - c[1] * sin_y) / p.mass,
                (c[0] * sin_y + c[1] * cos_y) / p.mass,
                c[2] / p.yaw_inertia,
            ]
        };
        ConstantMuResponse {
            c0: world(body_c0),
            c1: world(body_c1),
            k: h * (a_f - pr),
            wheelbase: p.wheelbase(),
            slip: [front.slip, rear.slip],
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::{Actuation, TireModel, Vehicle, VehicleParams, VehicleState};

    #[test]
    fn equals_the_model_with_a_constant_mu() {
        let car = Vehicle::new(VehicleParams::fullsize()).unwrap();
        let states = [
            VehicleState::from_array([10.0, 0.0, 2.7489, 0.0, 3.4523, 0.34523]),
            VehicleState::from_array([2.0, 3.0, 0.7, 2.5, -1.5, 0.4]),
            VehicleState::default(),
        ];
        let inputs = [(0.12732, 32.27735), (-0.2, 30.0), (0.3, 20.0)];
        for (state, (steering, wheel_speed)) in states.iter().zip(inputs) {
            let input = Actuation {
                steering,
                wheel_speed,
            };
            let response = car.constant_mu_response(state, &input);
            let (_, kinetics) =
                car.derivative_with_kinetics(state, &input, &TireModel::Constant { mu: 0.3 });
            assert_eq!(response.slip, [kinetics.front.slip, kinetics.rear.slip]);
            for mu in [0.02, 0.0743, 0.1216, 0.5, 1.0] {
                let d = car.derivative(state, &input, &TireModel::Constant { mu });
                let a = response.acceleration(mu);
                for (got, want) in a.iter().zip([d.ax, d.ay, d.yaw_accel]) {
                    assert!(
                        (got - want).abs() < 1e-12 * want.abs().max(1.0),
                        "{got} vs {want}"
                    );
                }
                let h = 1e-6;
                let (up, down) = (response.acceleration(mu + h), response.acceleration(mu - h));
                for j in 0..3 {
                    let numeric = (up[j] - down[j]) / (2.0 * h);
                    let s = response.sensitivity(mu)[j];
                    assert!(
                        (numeric - s).abs() < 1e-6 * s.abs().max(1.0),
                        "{numeric} vs {s}"
                    );
                }
            }
        }
    }
}
