//! A slow integral on the radius error that trims the outer loop's curvature target.
//!
//! The outer law κ_ref = κ0 (1 + γ cos φ) has no integral action: with an inner loop whose
//! path curvature is off by a bias b (a feedforward from a slightly wrong μ̂, the circle fit's
//! bias, the actuators), its equilibrium is cos φ = 0 and κ0 + b = 1/d, a steady radius error
//! of −b/κ0. The trim scales the target, κ_ref → κ_ref (1 + I), with
//! dI/d(Ωt) = k (d − R)/R (R the task's radius, d the car's distance from the centre, Ωt the
//! drift's yaw travel), so that at rest d = R whatever the bias. Linearised, the outer loop is
//! ë + 2ζ ė + e = 0 in yaw travel (ζ = γ/2), and the static gain from I to (d − R)/R is −1: the
//! trim adds a pole near −k, which stays apart from the outer loop's (|λ| = 1) for k ≪ 1. It
//! integrates only in a settled drift (β within `band` of β_ref, no grip-drop recovery, the
//! radius error within `window`) and is clamped to ±`limit`, so that an entry or a recovery
//! does not wind it up; a detected loss of grip resets it (the controller calls
//! [`RadiusTrim::reset`]).

use serde::{Deserialize, Serialize};

use crate::error::{Result, non_negative, positive};

/// Parameters of the [`RadiusTrim`]. In TOML every key is optional; unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RadiusTrimParams {
    /// Integral gain k per radian of yaw travel [-], ≥ 0; 0 turns the trim off. Default 0.05.
    pub gain: f64,
    /// It integrates while |β − β_ref| is below this \[rad\], > 0. Default 0.1.
    pub band: f64,
    /// … and while |d − R|/R is below this [-], > 0. Default 0.03.
    pub window: f64,
    /// Largest |I| [-], > 0. Default 0.1.
    pub limit: f64,
}

impl Default for RadiusTrimParams {
    fn default() -> Self {
        Self {
            gain: 0.05,
            band: 0.1,
            window: 0.03,
            limit: 0.1,
        }
    }
}

impl RadiusTrimParams {
    /// No trim (the paper's and the authors' outer loop).
    #[must_use]
    pub fn disabled() -> Self {
        Self {
            gain: 0.0,
            ..Self::default()
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter) naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        non_negative("gain", self.gain)?;
        positive("band", self.band)?;
        positive("window", self.window)?;
        positive("limit", self.limit)?;
        Ok(())
    }
}

/// The trim's state: I [-].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RadiusTrim {
    trim: f64,
}

impl RadiusTrim {
    /// Integrates over `travel` radians of yaw travel (Ω dt) when the drift is `settled` and
    /// the relative radius error (d − R)/R, `error`, is within the window; returns the factor
    /// 1 + I for κ_ref. Non-finite inputs leave I as it is.
    pub fn update(
        &mut self,
        params: &RadiusTrimParams,
        error: f64,
        travel: f64,
        settled: bool,
    ) -> f64 {
        if settled && error.is_finite() && travel.is_finite() && error.abs() < params.window {
            self.trim =
                (self.trim + params.gain * error * travel).clamp(-params.limit, params.limit);
        }
        1.0 + self.trim
    }

    /// Forgets I (the bias it cancelled belongs to a surface the car has left).
    pub fn reset(&mut self) {
        self.trim = 0.0;
    }

    /// I [-].
    #[must_use]
    pub fn trim(&self) -> f64 {
        self.trim
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The outer loop's static response to the trim, (d − R)/R = b − I for a curvature bias b:
    /// the trim converges to b at the rate k per radian of travel.
    #[test]
    fn it_removes_a_steady_bias_at_rate_k() {
        let params = RadiusTrimParams::default();
        let mut trim = RadiusTrim::default();
        let bias = 0.02;
        // The window must hold the whole approach.
        let params = RadiusTrimParams {
            window: 0.05,
            ..params
        };
        let step = 0.01;
        for _ in 0..(30.0 / step) as usize {
            let error = bias - trim.trim();
            trim.update(&params, error, step, true);
        }
        // After 30 rad at k 0.05: e^(−1.5) of the bias left.
        let left = bias - trim.trim();
        assert!((left - bias * (-1.5f64).exp()).abs() < 2e-4, "{left}");
    }

    #[test]
    fn it_holds_outside_a_settled_drift_and_within_its_limit() {
        let params = RadiusTrimParams::default();
        let mut trim = RadiusTrim::default();
        assert_eq!(trim.update(&params, 0.05, 1.0, false), 1.0);
        // Outside the window it holds too.
        assert_eq!(trim.update(&params, 0.2, 1.0, true), 1.0);
        for _ in 0..1000 {
            trim.update(&params, 0.02, 1.0, true);
        }
        assert_eq!(trim.trim(), params.limit);
        assert_eq!(
            trim.update(&params, f64::NAN, 1.0, true),
            1.0 + params.limit
        );
    }

    #[test]
    fn bad_parameters_name_their_field() {
        let bad = RadiusTrimParams {
            gain: -1.0,
            ..RadiusTrimParams::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("`gain`"));
        let bad = RadiusTrimParams {
            limit: 0.0,
            ..RadiusTrimParams::default()
        };
        assert!(bad.validate().is_err());
        assert!(RadiusTrimParams::disabled().validate().is_ok());
    }
}
