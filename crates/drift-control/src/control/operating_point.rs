//! The drift the controller holds at one step, and the plant's own scales there.
//!
//! The loops' gains are written in the plant's units, not in SI, so that one set of defaults
//! holds for any car, radius and grip (`docs/tuning.md`). At the feedforward's grip μ̂ and
//! curvature κ the equilibrium table gives the drift (V, δ_ff, ω_ff), and the vehicle model
//! gives three scales of it:
//!
//! - the **time scale** Ω = V κ [rad/s], the drift's yaw rate: the imaginary part of its
//!   oscillatory mode is close to Ω for both preset cars on every radius, so loops that are a
//!   fixed multiple of Ω fast keep their phase margins when the car or circle changes;
//! - the **wheel-speed sensitivity** |∂ω/∂κ| [rad·m/s] along the table at fixed β: how much
//!   wheel speed one unit of curvature takes in steady state;
//! - the **steering authority** ∂ṙ/∂δ [1/s²]: the yaw acceleration one radian of steering
//!   gives at the drift, through which the steering moves β (∂β̇/∂δ itself is a twentieth of it:
//!   β follows the steering through the yaw rate).
//!
//! All three come from the model at the current operating point, every step; none is fitted.

use drift_model::{Actuation, BodyVelocity, EquilibriumTable, Feedforward, Vehicle};

/// Relative step of the central difference of ω along the table's curvature axis [-].
const CURVATURE_STEP: f64 = 0.05;
/// Step of the central difference of ṙ in the steering \[rad\].
const STEERING_STEP: f64 = 1e-4;

/// A drift equilibrium from the table and the plant's scales at it (counter-clockwise frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    /// The feedforward (V, δ_ff, ω_ff) at the point.
    pub feedforward: Feedforward,
    /// Curvature of the point κ [1/m], > 0.
    pub curvature: f64,
    /// Time scale Ω = V κ [rad/s], > 0.
    pub time_scale: f64,
    /// |∂ω/∂κ| at fixed sideslip [rad·m/s], > 0.
    pub wheel_speed_sensitivity: f64,
    /// ∂ṙ/∂δ at the point [1/s²], > 0.
    pub steering_authority: f64,
}

impl OperatingPoint {
    /// The point at grip `grip` [-] and curvature `curvature` [1/m] (its magnitude; clamped
    /// to the table's range as [`EquilibriumTable::lookup`] clamps). `None` when a scale is not
    /// positive and finite there (no such point on a valid table; callers keep the last one).
    #[must_use]
    pub fn at(
        table: &EquilibriumTable,
        vehicle: &Vehicle,
        grip: f64,
        curvature: f64,
    ) -> Option<Self> {
        let curvatures = table.curvatures();
        let (low, high) = (curvatures[0], curvatures[curvatures.len() - 1]);
        let kappa = curvature.abs().clamp(low, high);
        let ff = table.lookup(grip, kappa);
        let (k_minus, k_plus) = (
            (kappa * (1.0 - CURVATURE_STEP)).max(low),
            (kappa * (1.0 + CURVATURE_STEP)).min(high),
        );
        let wheel_speed_sensitivity = ((table.lookup(grip, k_plus).wheel_speed
            - table.lookup(grip, k_minus).wheel_speed)
            / (k_plus - k_minus))
            .abs();

        let beta = table.sideslip();
        let body = BodyVelocity {
            forward: ff.speed * beta.cos(),
            left: ff.speed * beta.sin(),
            yaw_rate: ff.speed * kappa,
        };
        let tire = table.grip_model().tire(grip);
        let yaw_acceleration = |steering: f64| {
            let input = Actuation {
                steering,
                wheel_speed: ff.wheel_speed,
            };
            vehicle.body_acceleration(&body, &input, &tire)[2]
        };
        let steering_authority = (yaw_acceleration(ff.steering + STEERING_STEP)
            - yaw_acceleration(ff.steering - STEERING_STEP))
            / (2.0 * STEERING_STEP);

        let point = Self {
            feedforward: ff,
            curvature: kappa,
            time_scale: ff.speed * kappa,
            wheel_speed_sensitivity,
            steering_authority,
        };
        let usable = |v: f64| v.is_finite() && v > 0.0;
        (usable(point.time_scale)
            && usable(point.wheel_speed_sensitivity)
            && usable(point.steering_authority))
        .then_some(point)
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use drift_model::{TableGrip, VehicleParams};

    use super::*;

    fn table(vehicle: &Vehicle, beta: f64, kappa0: f64) -> EquilibriumTable {
        let curvatures = (0..9)
            .map(|i| kappa0 * 2f64.powf(f64::from(i) / 4.0 - 1.0))
            .collect();
        EquilibriumTable::generate(
            vehicle,
            beta,
            TableGrip::ConstantMu,
            vec![0.08, 0.12, 0.16],
            curvatures,
        )
        .expect("table")
    }

    #[test]
    fn the_scales_of_the_full_size_drift_match_its_equilibria() {
        let car = Vehicle::new(VehicleParams::fullsize()).expect("valid");
        let beta = -3.0 * PI / 8.0;
        let table = table(&car, beta, 0.1);
        let point = OperatingPoint::at(&table, &car, 0.12, 0.1).expect("a drift");
        // Ω = V/R of the R 10 m drift at μ 0.12 (V ≈ 3.4 m/s).
        assert!((point.time_scale - point.feedforward.speed * 0.1).abs() < 1e-12);
        assert!((0.3..0.4).contains(&point.time_scale), "{point:?}");
        // Finite differences of two solved equilibria 1 % either side of R 10 m.
        let tire = drift_model::TireModel::Constant { mu: 0.12 };
        let solve = |r: f64| car.drift_equilibria(r, beta, &tire).expect("solves")[0];
        let (near, far) = (solve(9.9), solve(10.1));
        let exact = (far.wheel_speed - near.wheel_speed) / (1.0 / 9.9 - 1.0 / 10.1);
        assert!(
            (point.wheel_speed_sensitivity - exact).abs() < 0.05 * exact,
            "{} vs {exact}",
            point.wheel_speed_sensitivity
        );
        // About 1 rad/s² of yaw acceleration per radian of steering.
        assert!((0.8..1.3).contains(&point.steering_authority), "{point:?}");
    }

    #[test]
    fn the_small_car_is_faster_and_steers_harder() {
        let full = Vehicle::new(VehicleParams::fullsize()).expect("valid");
        let rc = Vehicle::new(VehicleParams::rc10()).expect("valid");
        let big = OperatingPoint::at(&table(&full, -1.2, 0.1), &full, 0.12, 0.1).expect("drift");
        let small = OperatingPoint::at(&table(&rc, -1.2, 1.0), &rc, 0.12, 1.0).expect("drift");
        assert!(small.time_scale > 2.5 * big.time_scale);
        assert!(small.steering_authority > 4.0 * big.steering_authority);
        assert!(small.wheel_speed_sensitivity < big.wheel_speed_sensitivity / 3.0);
    }
}
