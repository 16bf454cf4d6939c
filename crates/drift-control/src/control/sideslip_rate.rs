//! The sideslip the sideslip loop's damping acts on: a complementary filter of the estimate β̂
//! and the yaw rate.
//!
//! β = γ − ψ (γ the course, the velocity's direction), so β̇ = γ̇ − r. On a circle the course
//! turns at γ̇ = Vκ, which the speed and the fitted circle give smoothly, and the steering moves
//! the yaw rate: ∂ṙ/∂δ is 30 to 50 times ∂β̇/∂δ on every preset car and radius. So β̇ ≈ Vκ − r,
//! the yaw rate measured by a gyro with little noise, while the derivative of β̂ carries the
//! noise of the velocity's direction (σ_v/V, differentiated). The filter integrates Vκ − r and
//! pulls toward β̂ with time constant T_c: β̂ below 1/T_c, the yaw rate above it. An error of
//! the course rate (the fit's lag through a transient) offsets the output by T_c times that
//! error, which a derivative sees only as it changes.

use drift_model::wrap_angle;

/// The complementary filter's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SideslipRate {
    /// Output \[rad\]; `None` before the first finite sample.
    value: Option<f64>,
}

impl SideslipRate {
    /// One step: `sideslip` β̂ \[rad\], `yaw_rate` r and `course_rate` γ̇ [rad/s] (one frame),
    /// the step `dt` \[s\], and the crossover's time constant `crossover` and the step
    /// `loop_dt` in one unit of loop time (seconds, or radians of travel), `crossover` > 0. The
    /// first call starts at β̂. Non-finite inputs leave the state as it is and return the last
    /// output (NaN before any).
    pub fn update(
        &mut self,
        sideslip: f64,
        yaw_rate: f64,
        course_rate: f64,
        dt: f64,
        crossover: f64,
        loop_dt: f64,
    ) -> f64 {
        let inputs = [sideslip, yaw_rate, course_rate, dt, loop_dt];
        if !inputs.iter().all(|v| v.is_finite()) {
            return self.value.unwrap_or(f64::NAN);
        }
        let value = match self.value {
            None => sideslip,
            Some(previous) => {
                // Backward difference of the pull toward β̂: stable for every step.
                let a = loop_dt / (crossover + loop_dt);
                let predicted = previous + (course_rate - yaw_rate) * dt;
                wrap_angle(predicted + a * wrap_angle(sideslip - predicted))
            }
        };
        self.value = Some(value);
        value
    }

    /// The state of the mirror image: for inputs that change sign.
    pub fn mirror(&mut self) {
        self.value = self.value.map(|v| -v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.01;

    #[test]
    fn it_settles_on_the_estimate_when_the_car_turns_at_the_drifts_rate() {
        let mut f = SideslipRate::default();
        assert_eq!(f.update(-1.0, 0.5, 0.5, DT, 1.0, DT), -1.0);
        let mut y = 0.0;
        for _ in 0..2000 {
            y = f.update(-1.2, 0.5, 0.5, DT, 1.0, DT);
        }
        assert!((y + 1.2).abs() < 1e-6, "{y}");
    }

    #[test]
    fn above_the_crossover_it_follows_the_yaw_rate_not_the_estimate() {
        // The car's sideslip oscillates at 20/T_c with r = Ω − β̇ exactly; the estimate carries
        // the same oscillation plus white-ish noise of ±0.01 rad (alternating sign).
        let (omega, amplitude, frequency) = (1.0, 0.01, 20.0);
        let mut f = SideslipRate::default();
        let mut worst: f64 = 0.0;
        for k in 0..4000 {
            let t = k as f64 * DT;
            let beta = -1.0 + amplitude * (frequency * t).sin();
            let beta_rate = amplitude * frequency * (frequency * t).cos();
            let noise = if k % 2 == 0 { 0.01 } else { -0.01 };
            let y = f.update(beta + noise, omega - beta_rate, omega, DT, 1.0, DT);
            if t > 10.0 {
                worst = worst.max((y - beta).abs());
            }
        }
        // The noise passes at the pull's gain, about DT/T_c; the oscillation through the yaw
        // rate, whole (a low-pass of the estimate alone would cut it to a twentieth).
        assert!(worst < 0.002, "{worst}");
    }

    #[test]
    fn a_wrong_course_rate_offsets_it_by_the_crossover_times_the_error() {
        let mut f = SideslipRate::default();
        let mut y = 0.0;
        for _ in 0..5000 {
            y = f.update(-1.0, 0.5, 0.6, DT, 2.0, DT);
        }
        // In seconds here (loop time = time): offset T_c · (Ω − r) = 2 · 0.1.
        assert!((y - (-1.0 + 0.2)).abs() < 2e-3, "{y}");
    }

    #[test]
    fn a_mirrored_filter_continues_the_mirror_image() {
        let (mut f, mut g) = (SideslipRate::default(), SideslipRate::default());
        for _ in 0..30 {
            f.update(-1.0, 0.5, 0.4, DT, 1.0, DT);
            g.update(-1.0, 0.5, 0.4, DT, 1.0, DT);
        }
        g.mirror();
        for k in 0..30 {
            let beta = -1.0 + 0.01 * f64::from(k);
            let a = f.update(beta, 0.5, 0.45, DT, 1.0, DT);
            let b = g.update(-beta, -0.5, -0.45, DT, 1.0, DT);
            assert!((a + b).abs() < 1e-12, "{a} {b}");
        }
    }

    #[test]
    fn non_finite_inputs_hold_the_state() {
        let mut f = SideslipRate::default();
        assert!(f.update(f64::NAN, 0.0, 0.0, DT, 1.0, DT).is_nan());
        assert_eq!(f.update(0.3, 0.0, 0.0, DT, 1.0, DT), 0.3);
        assert_eq!(f.update(0.5, f64::NAN, 0.0, DT, 1.0, DT), 0.3);
    }
}
