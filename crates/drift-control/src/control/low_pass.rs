//! A critically damped second-order low-pass for angles: two first-order stages in cascade,
//! each discretised by the backward difference (stable for every time constant and step).

/// Two cascaded first-order low-passes with one time constant, on an angle: the stages move by
/// the wrapped difference, so a measurement crossing ±π does not swing the output round.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AngleLowPass {
    /// Output of the first stage \[rad\].
    first: f64,
    /// Output of the second stage \[rad\].
    second: f64,
    /// Whether the stages hold a sample.
    started: bool,
}

impl AngleLowPass {
    /// Filters `angle` \[rad\] over a step `dt` with time constant `time_constant` (both in one
    /// unit of time, ≥ 0; 0 passes the angle through). The first call starts both stages at
    /// `angle`. A non-finite `angle` leaves the state as it is and returns the last output.
    pub fn update(&mut self, angle: f64, time_constant: f64, dt: f64) -> f64 {
        if !angle.is_finite() {
            return self.second;
        }
        if !self.started || time_constant <= 0.0 {
            *self = Self {
                first: angle,
                second: angle,
                started: true,
            };
            return angle;
        }
        let a = dt / (time_constant + dt);
        self.first =
            drift_model::wrap_angle(self.first + a * drift_model::wrap_angle(angle - self.first));
        self.second = drift_model::wrap_angle(
            self.second + a * drift_model::wrap_angle(self.first - self.second),
        );
        self.second
    }

    /// The state of the mirror image (every angle negated): for an input that changes sign.
    pub fn mirror(&mut self) {
        self.first = -self.first;
        self.second = -self.second;
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::*;

    #[test]
    fn a_step_rises_as_two_stages_of_one_time_constant() {
        let mut f = AngleLowPass::default();
        assert_eq!(f.update(0.0, 1.0, 0.001), 0.0);
        let mut t = 0.0;
        let mut y = 0.0;
        while t < 1.0 - 1e-9 {
            y = f.update(0.5, 1.0, 0.001);
            t += 0.001;
        }
        // Two continuous stages: 1 − (1 + t/τ) e^(−t/τ) at t = τ, times the step.
        let exact = 0.5 * (1.0 - 2.0 * (-1.0_f64).exp());
        assert!((y - exact).abs() < 1e-3, "{y} vs {exact}");
    }

    #[test]
    fn it_follows_an_angle_across_the_cut() {
        let mut f = AngleLowPass::default();
        f.update(PI - 0.01, 0.1, 0.01);
        for _ in 0..200 {
            f.update(-PI + 0.01, 0.1, 0.01);
        }
        let y = f.update(-PI + 0.01, 0.1, 0.01);
        assert!(
            (drift_model::wrap_angle(y - (-PI + 0.01))).abs() < 1e-6,
            "{y}"
        );
    }

    #[test]
    fn a_mirrored_filter_continues_the_mirror_image() {
        let (mut f, mut g) = (AngleLowPass::default(), AngleLowPass::default());
        for k in 0..30 {
            let x = 0.1 * f64::from(k);
            f.update(x, 0.2, 0.01);
            g.update(x, 0.2, 0.01);
        }
        g.mirror();
        for k in 30..60 {
            let x = 0.1 * f64::from(k).sin();
            assert!((f.update(x, 0.2, 0.01) + g.update(-x, 0.2, 0.01)).abs() < 1e-12);
        }
    }

    #[test]
    fn zero_time_constant_passes_and_nan_holds() {
        let mut f = AngleLowPass::default();
        assert_eq!(f.update(0.3, 0.0, 0.01), 0.3);
        assert_eq!(f.update(f64::NAN, 0.1, 0.01), 0.3);
    }
}
