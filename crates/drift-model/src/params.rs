//! Vehicle parameters, their validation and the two preset cars.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, non_negative, positive};
use crate::tire::TireModel;

/// Physical parameters of the bicycle model. SI units throughout.
///
/// In TOML every field but `slip_speed_floor` must be given; unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Mass m \[kg\].
    pub mass: f64,
    /// Yaw moment of inertia about the centre of gravity I_z [kg·m²].
    pub yaw_inertia: f64,
    /// Distance from the centre of gravity to the front axle l_f \[m\].
    pub lf: f64,
    /// Distance from the centre of gravity to the rear axle l_r \[m\].
    pub lr: f64,
    /// Front wheel radius r_f \[m\].
    pub wheel_radius_front: f64,
    /// Rear wheel radius r_r \[m\].
    pub wheel_radius_rear: f64,
    /// Height of the centre of gravity above the ground h \[m\] (0 disables load transfer).
    pub cg_height: f64,
    /// Gravitational acceleration g [m/s²].
    pub gravity: f64,
    /// Low-speed floor on the wheel surface speed |ω·r| in the slip denominators [m/s].
    ///
    /// The paper's slips (v − ω r)/(ω r) are singular at ω = 0. We divide by
    /// max(|ω r|, floor) instead, which is exact whenever |ω r| ≥ floor, continuous in ω, and
    /// keeps the direction of the force right for ω < 0 (reversing). Default 0.1 m/s.
    #[serde(default = "default_slip_speed_floor")]
    pub slip_speed_floor: f64,
}

fn default_slip_speed_floor() -> f64 {
    0.1
}

impl VehicleParams {
    /// The full-size car of the authors' simulations (`prepare.jl`): m 2220 kg,
    /// I_z 1549.034 kg·m², l_f 1.446 m, l_r 1.408 m, r 0.33 m, h 0.53 m, g 9.8 m/s².
    ///
    /// All of the paper's simulation results use this car, with [`TireParams::SNOW`] and
    /// [`TireParams::ICE`](crate::TireParams::ICE).
    ///
    /// [`TireParams::SNOW`]: crate::TireParams::SNOW
    #[must_use]
    pub fn fullsize() -> Self {
        Self {
            mass: 2220.0,
            yaw_inertia: 1549.034,
            lf: 1.446,
            lr: 1.408,
            wheel_radius_front: 0.33,
            wheel_radius_rear: 0.33,
            cg_height: 0.53,
            gravity: 9.8,
            slip_speed_floor: default_slip_speed_floor(),
        }
    }

    /// A 1/10 four-wheel-drive car like the paper's platform.
    ///
    /// Sources: l_f 0.185 m and l_r 0.12 m are the authors' car code; m 3.74 kg,
    /// I_z 0.04712 kg·m² and h 0.074 m are F1TENTH's published values for a similar 1/10
    /// chassis; r 0.05 m is the radius of a common 1/10 off-road wheel (about 100 mm across).
    /// g is 9.81 m/s²; the slip-speed floor is 0.02 m/s, a fifth of the full-size one, for the
    /// smaller wheels and speeds.
    ///
    /// Paired with [`TireParams::RC_FLOOR`](crate::TireParams::RC_FLOOR) it has open-loop stable
    /// drift circles of R 1 m: at β −1.2 rad V 1.156 m/s, δ 0.147 rad, ω 74.9 rad/s (a wheel
    /// surface speed of 3.74 m/s); at β −1.3 rad V 1.143 m/s, δ 0.107 rad, ω 100.4 rad/s
    /// (5.02 m/s). Both lie inside what the authors drove: R 1.0–1.5 m, wheel surface speeds of
    /// 3–7 m/s, δ in [0, π/8].
    #[must_use]
    pub fn rc10() -> Self {
        Self {
            mass: 3.74,
            yaw_inertia: 0.04712,
            lf: 0.185,
            lr: 0.12,
            wheel_radius_front: 0.05,
            wheel_radius_rear: 0.05,
            cg_height: 0.074,
            gravity: 9.81,
            slip_speed_floor: 0.02,
        }
    }

    /// A 1/5-scale rear-biased car, for a class no controller default was tuned on: m 9.5 kg,
    /// I_z 0.57 kg·m², l_f 0.29 m, l_r 0.23 m (55 % of the weight on the rear axle), wheel
    /// radius 0.085 m, h 0.09 m, g 9.81 m/s², slip-speed floor 0.03 m/s.
    ///
    /// Sources and estimates: 1/5 on-road and off-road cars (HPI Baja 5B, FG and similar) weigh
    /// 9–11 kg on a 0.52–0.57 m wheelbase with 170 mm tyres; I_z is the uniform-box estimate
    /// m (L² + W²)/12 for a 0.75 m × 0.40 m chassis; h is a measured-class guess. Paired with
    /// [`TireParams::ASPHALT`](crate::TireParams::ASPHALT) its drifts of R 2.5 m and more have
    /// an open-loop unstable mode (`drift equilibria --vehicle rc5`), as a rear-drive car's
    /// drift commonly has.
    #[must_use]
    pub fn rc5() -> Self {
        Self {
            mass: 9.5,
            yaw_inertia: 0.57,
            lf: 0.29,
            lr: 0.23,
            wheel_radius_front: 0.085,
            wheel_radius_rear: 0.085,
            cg_height: 0.09,
            gravity: 9.81,
            slip_speed_floor: 0.03,
        }
    }

    /// Wheelbase l_f + l_r \[m\].
    #[must_use]
    pub fn wheelbase(&self) -> f64 {
        self.lf + self.lr
    }

    /// Checks every field: finite, positive (h may be 0).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        positive("mass", self.mass)?;
        positive("yaw_inertia", self.yaw_inertia)?;
        positive("lf", self.lf)?;
        positive("lr", self.lr)?;
        positive("wheel_radius_front", self.wheel_radius_front)?;
        positive("wheel_radius_rear", self.wheel_radius_rear)?;
        non_negative("cg_height", self.cg_height)?;
        positive("gravity", self.gravity)?;
        positive("slip_speed_floor", self.slip_speed_floor)?;
        Ok(())
    }

    /// Checks that `tire` is valid and that this car's load transfer stays regular with it.
    ///
    /// The normal forces are positive and their common denominator
    /// l_f + l_r + h(μ_fx cos δ − μ_fy sin δ − μ_rx) is bounded away from zero for every slip
    /// exactly when h·μ_peak < min(l_f, l_r).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the tire field, or `cg_height` when the pairing would
    /// tip the car.
    pub fn check_tire(&self, tire: &TireModel) -> Result<()> {
        tire.validate()?;
        if self.cg_height * tire.peak() >= self.lf.min(self.lr) {
            return Err(Error::InvalidParameter {
                name: "cg_height",
                value: self.cg_height,
                reason: "cg_height times the tire's peak friction must be below min(lf, lr)",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TireParams;

    #[test]
    fn presets_are_valid_with_their_tires() {
        let full = VehicleParams::fullsize();
        full.validate().unwrap();
        full.check_tire(&TireParams::SNOW.into()).unwrap();
        full.check_tire(&TireParams::ICE.into()).unwrap();
        let rc = VehicleParams::rc10();
        rc.validate().unwrap();
        rc.check_tire(&TireParams::RC_FLOOR.into()).unwrap();
        let rc5 = VehicleParams::rc5();
        rc5.validate().unwrap();
        rc5.check_tire(&TireParams::ASPHALT.into()).unwrap();
    }

    #[test]
    fn rc10_has_the_documented_one_metre_drift() {
        let car = crate::Vehicle::new(VehicleParams::rc10()).unwrap();
        let tire = TireParams::RC_FLOOR.into();
        for (beta, speed, steering, omega) in
            [(-1.2, 1.156, 0.147, 74.9), (-1.3, 1.143, 0.107, 100.4)]
        {
            let eq = car.drift_equilibria(1.0, beta, &tire).unwrap();
            let drift = eq.iter().find(|e| e.steering > 0.0).unwrap();
            assert!((drift.speed - speed).abs() < 1e-3, "{drift:?}");
            assert!((drift.steering - steering).abs() < 1e-3, "{drift:?}");
            assert!((drift.wheel_speed - omega).abs() < 0.1, "{drift:?}");
            assert!(drift.is_stable(), "{drift:?}");
        }
    }

    #[test]
    fn rejects_non_physical_values_by_name() {
        let bad = VehicleParams {
            mass: -1.0,
            ..VehicleParams::fullsize()
        };
        let err = bad.validate().unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid parameter `mass` = -1: must be finite and > 0"
        );
        let nan = VehicleParams {
            lr: f64::NAN,
            ..VehicleParams::fullsize()
        };
        assert!(matches!(
            nan.validate(),
            Err(Error::InvalidParameter { name: "lr", .. })
        ));
    }

    #[test]
    fn rejects_a_tire_that_would_tip_the_car() {
        let car = VehicleParams::fullsize();
        let sticky = TireModel::Constant { mu: 3.0 };
        assert!(matches!(
            car.check_tire(&sticky),
            Err(Error::InvalidParameter {
                name: "cg_height",
                ..
            })
        ));
    }

    #[test]
    fn toml_rejects_unknown_fields_and_defaults_the_floor() {
        let text = "mass = 2220.0\nyaw_inertia = 1549.034\nlf = 1.446\nlr = 1.408\n\
                    wheel_radius_front = 0.33\nwheel_radius_rear = 0.33\ncg_height = 0.53\ngravity = 9.8\n";
        let parsed: VehicleParams = toml::from_str(text).unwrap();
        assert_eq!(parsed, VehicleParams::fullsize());
        let typo = format!("{text}masss = 1.0\n");
        assert!(toml::from_str::<VehicleParams>(&typo).is_err());
    }
}
