//! PID controllers with an explicit time step, output limits, anti-windup, derivative on
//! measurement, a derivative filter, and a per-sample mode that reproduces the authors' PIDs.
//!
//! The law, with h the step of one call (`dt` in [`PidMode::Continuous`], 1 in
//! [`PidMode::PerSample`]):
//!
//! ```text
//! P_k = k_p e_k
//! I_k = I_{k−1} + k_i e_k h            (rectangle rule with the current error; see anti_windup)
//! D_k = (T_f D_{k−1} + k_d Δ_k) / (T_f + h)                   (Δ_k = e_k − e_{k−1}, or −(y_k − y_{k−1}))
//! u_k = clamp(P_k + I_k + D_k, u_min, u_max)
//! ```
//!
//! With T_f = 0 the derivative is the plain difference quotient k_d Δ_k / h.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, finite, non_negative};

/// How a [`Pid`] counts time.
///
/// In TOML: `mode = "continuous"` or `mode = "per_sample"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PidMode {
    /// Continuous-time gains: I = k_i ∫e dt and D = k_d de/dt, with the `dt` of each call.
    /// The first call has no derivative (there is no previous sample).
    #[default]
    Continuous,
    /// The authors' per-sample PID (spec §5): every call is one unit of time and `dt` is
    /// ignored, so I = k_i Σ e (the sum over calls, current error included) and
    /// D = k_d (e_k − e_{k−1}). The previous error starts at 0, so the first call has a
    /// derivative kick of k_d e_0, as in the authors' code. With `anti_windup = false`,
    /// `derivative_on_measurement = false` and `derivative_filter = 0`
    /// ([`PidParams::per_sample`]) it is exactly their controller.
    PerSample,
}

/// Gains, limits and options of a [`Pid`].
///
/// In [`PidMode::PerSample`] time is counted in calls, so `ki` is per call, and `kd` and
/// `derivative_filter` are in calls; the units given below are those of
/// [`PidMode::Continuous`]. The output has the unit of the actuator it drives; the error
/// that of the controlled quantity.
///
/// In TOML every key is optional (omitted keys take the defaults); unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PidParams {
    /// Proportional gain k_p [output/error]. Default 0.
    pub kp: f64,
    /// Integral gain k_i [output/(error·s)], i.e. [1/s] for a dimensionless loop. Default 0.
    pub ki: f64,
    /// Derivative gain k_d [output·s/error], i.e. \[s\] for a dimensionless loop. Default 0.
    pub kd: f64,
    /// Lower output limit u_min \[output\]. May be −∞. Default −`f64::MAX` (unbounded, and
    /// still representable in JSON).
    pub output_min: f64,
    /// Upper output limit u_max \[output\], > `output_min`. May be +∞. Default `f64::MAX`.
    pub output_max: f64,
    /// How time is counted. Default [`PidMode::Continuous`].
    pub mode: PidMode,
    /// Differentiate the measurement instead of the error, so that a setpoint step gives no
    /// derivative kick. Default false.
    ///
    /// This assumes the error convention e = setpoint − measurement, so Δ_k = −(y_k − y_{k−1}).
    /// For a loop written the other way round (e = y − y_ref, as the authors' sideslip and
    /// radius loops are), pass the *negated* measurement (−y). Either way the first call has no
    /// derivative, in both modes.
    pub derivative_on_measurement: bool,
    /// Conditional-integration anti-windup. Default true.
    ///
    /// When the increment k_i e h would push P + I + D past a limit, I grows only up to the
    /// value that puts the unclamped output on that limit (and never moves backwards). So the
    /// output still reaches the limit, the integral stops there, and it unwinds at once when
    /// the error reverses. Increments towards the allowed range are always taken. (Not
    /// back-calculation: there is no tracking time constant to tune.)
    pub anti_windup: bool,
    /// Time constant T_f of the first-order low-pass on the derivative term \[s\]; 0 disables
    /// it. Default 0.
    ///
    /// D(s) = k_d s / (1 + T_f s), discretised by the backward difference (Åström–Hägglund),
    /// which is stable for every T_f ≥ 0 and h > 0.
    pub derivative_filter: f64,
}

impl Default for PidParams {
    fn default() -> Self {
        Self {
            kp: 0.0,
            ki: 0.0,
            kd: 0.0,
            output_min: -f64::MAX,
            output_max: f64::MAX,
            mode: PidMode::Continuous,
            derivative_on_measurement: false,
            anti_windup: true,
            derivative_filter: 0.0,
        }
    }
}

impl PidParams {
    /// A continuous-time PID with anti-windup, unbounded output and no derivative filter.
    #[must_use]
    pub fn continuous(kp: f64, ki: f64, kd: f64) -> Self {
        Self {
            kp,
            ki,
            kd,
            ..Self::default()
        }
    }

    /// The authors' per-sample PID, exactly (spec §5): sums and differences per call, a
    /// derivative kick on the first call, no anti-windup, unbounded output (the authors clamp
    /// outside the PID, for example ω = clamp(ω_ff − PID, 15, 45)).
    ///
    /// Their sideslip loop is `per_sample(4.0, 0.001, 60.0)`, their radius loop
    /// `per_sample(30.0, 0.001, 5.0)`.
    #[must_use]
    pub fn per_sample(kp: f64, ki: f64, kd: f64) -> Self {
        Self {
            kp,
            ki,
            kd,
            mode: PidMode::PerSample,
            anti_windup: false,
            ..Self::default()
        }
    }

    /// Checks that the gains are finite, the limits are ordered and not NaN, and the filter
    /// constant is finite and ≥ 0. Gains may be negative (a reverse-acting loop).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        finite("kp", self.kp)?;
        finite("ki", self.ki)?;
        finite("kd", self.kd)?;
        for (name, value) in [
            ("output_min", self.output_min),
            ("output_max", self.output_max),
        ] {
            if value.is_nan() {
                return Err(Error::InvalidParameter {
                    name: name.into(),
                    value,
                    reason: "must not be NaN",
                });
            }
        }
        if self.output_min >= self.output_max {
            return Err(Error::InvalidParameter {
                name: "output_max".into(),
                value: self.output_max,
                reason: "must be greater than output_min",
            });
        }
        non_negative("derivative_filter", self.derivative_filter)?;
        Ok(())
    }
}

/// The terms of one [`Pid::update`], for telemetry. All in the output's unit.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidOutput {
    /// Proportional term k_p e \[output\].
    pub p: f64,
    /// Integral term I \[output\].
    pub i: f64,
    /// Derivative term D (after the filter) \[output\].
    pub d: f64,
    /// clamp(p + i + d, u_min, u_max) \[output\].
    pub output: f64,
}

impl PidOutput {
    /// Every term times `unit` (a PID written in other units than its actuator's).
    #[must_use]
    pub fn scaled(self, unit: f64) -> Self {
        Self {
            p: self.p * unit,
            i: self.i * unit,
            d: self.d * unit,
            output: self.output * unit,
        }
    }
}

/// A PID controller (see the [module docs](self) for the law).
///
/// `update` is infallible and does not allocate.
///
/// ```
/// use drift_control::control::pid::{Pid, PidParams};
/// let mut pid = Pid::new(PidParams { output_min: -1.0, output_max: 1.0, ..PidParams::continuous(2.0, 0.5, 0.0) })?;
/// let out = pid.update(0.25, 0.0, 0.1);
/// assert!((out.output - (0.5 + 0.0125)).abs() < 1e-12);
/// assert_eq!(pid.update(10.0, 0.0, 0.1).output, 1.0); // clamped
/// # Ok::<(), drift_control::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    params: PidParams,
    /// Integral term I (already multiplied by k_i) \[output\].
    integral: f64,
    /// Derivative term D (filtered) \[output\].
    derivative: f64,
    /// Error of the previous call \[error\].
    prev_error: f64,
    /// Measurement of the previous call \[error\].
    prev_measurement: f64,
    /// Whether `prev_error` and `prev_measurement` hold a real sample.
    has_previous: bool,
    /// Skip the integration of the next step (set by [`Pid::reset_to`]).
    hold_integral: bool,
    /// The last result, returned again for a call with non-finite inputs.
    last: PidOutput,
}

impl Pid {
    /// A controller with zero state.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] from [`PidParams::validate`].
    pub fn new(params: PidParams) -> Result<Self> {
        params.validate()?;
        let mut pid = Self {
            params,
            integral: 0.0,
            derivative: 0.0,
            prev_error: 0.0,
            prev_measurement: 0.0,
            has_previous: false,
            hold_integral: false,
            last: PidOutput::default(),
        };
        pid.reset();
        Ok(pid)
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &PidParams {
        &self.params
    }

    /// The current integral term I \[output\].
    #[must_use]
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Advances the controller by one call and returns its terms.
    ///
    /// - `error`: e = setpoint − measurement (or any error signal) \[error\].
    /// - `measurement`: y, used only with `derivative_on_measurement` \[error\].
    /// - `dt`: time since the previous call \[s\]; ignored in [`PidMode::PerSample`].
    ///
    /// Degenerate inputs never produce NaN:
    /// - `dt` ≤ 0 or non-finite (continuous mode): the call neither integrates nor
    ///   differentiates. P follows the new error, I and D keep their values, and the previous
    ///   sample is *not* replaced, so the next valid call differentiates across the skipped one.
    /// - a non-finite `error` (or `measurement` when it is differentiated): the state is left
    ///   untouched and the previous [`PidOutput`] is returned (all zeros, clamped into the
    ///   limits, before the first call).
    /// - an integral or derivative that would overflow to ±∞ keeps its previous value.
    pub fn update(&mut self, error: f64, measurement: f64, dt: f64) -> PidOutput {
        let params = &self.params;
        if !error.is_finite() || (params.derivative_on_measurement && !measurement.is_finite()) {
            return self.last;
        }
        let h = match params.mode {
            PidMode::Continuous => dt,
            PidMode::PerSample => 1.0,
        };
        let p = params.kp * error;
        if h.is_finite() && h > 0.0 {
            // Derivative. The authors' per-sample PID differentiates from a previous error of 0.
            let delta = if params.derivative_on_measurement {
                if self.has_previous {
                    -(measurement - self.prev_measurement)
                } else {
                    0.0
                }
            } else if self.has_previous || params.mode == PidMode::PerSample {
                error - self.prev_error
            } else {
                0.0
            };
            let tf = params.derivative_filter;
            let d = (tf * self.derivative + params.kd * delta) / (tf + h);
            if d.is_finite() {
                self.derivative = d;
            }

            // Integral, with conditional-integration anti-windup.
            let increment = if self.hold_integral {
                0.0
            } else {
                params.ki * error * h
            };
            self.hold_integral = false;
            let mut candidate = self.integral + increment;
            if params.anti_windup {
                // Integrate up to the limit, never past it, and never away from the old value.
                let rest = p + self.derivative;
                if increment > 0.0 && rest + candidate > params.output_max {
                    candidate = self.integral.max(params.output_max - rest);
                } else if increment < 0.0 && rest + candidate < params.output_min {
                    candidate = self.integral.min(params.output_min - rest);
                }
            }
            if candidate.is_finite() {
                self.integral = candidate;
            }

            self.prev_error = error;
            self.prev_measurement = measurement;
            self.has_previous = true;
        }
        let i = self.integral;
        let d = self.derivative;
        self.last = PidOutput {
            p,
            i,
            d,
            output: (p + i + d).clamp(params.output_min, params.output_max),
        };
        self.last
    }

    /// The state of the mirror image: the error and the measurement change sign from the next
    /// call on (a drift that changes direction), so the integral, the derivative, the
    /// previous sample and the last output do too. With symmetric output limits the next
    /// output is the negated continuation of this one's.
    pub fn mirror(&mut self) {
        self.integral = -self.integral;
        self.derivative = -self.derivative;
        self.prev_error = -self.prev_error;
        self.prev_measurement = -self.prev_measurement;
        let PidOutput { p, i, d, output } = self.last;
        self.last = PidOutput {
            p: -p,
            i: -i,
            d: -d,
            output: (-output).clamp(self.params.output_min, self.params.output_max),
        };
    }

    /// Returns to the state of [`Pid::new`]: no integral, no derivative, no previous sample
    /// (in [`PidMode::PerSample`] the previous error is 0 again, so the next call kicks).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.derivative = 0.0;
        self.prev_error = 0.0;
        self.prev_measurement = 0.0;
        self.has_previous = false;
        self.hold_integral = false;
        let zero = 0.0_f64.clamp(self.params.output_min, self.params.output_max);
        self.last = PidOutput {
            output: zero,
            ..PidOutput::default()
        };
    }

    /// Bumpless start: sets the state so that the next call with this `error` and
    /// `measurement` returns `output` (clamped into the limits).
    ///
    /// I = output − k_p e; the previous sample is set to (e, y), so that call has no
    /// derivative (no kick, in either mode), the derivative filter is cleared, and that one
    /// call does not integrate. Later calls run the normal law from there.
    pub fn reset_to(&mut self, output: f64, error: f64, measurement: f64) {
        self.reset();
        self.integral = output - self.params.kp * error;
        self.prev_error = error;
        self.prev_measurement = measurement;
        self.has_previous = true;
        self.hold_integral = true;
        self.last = PidOutput {
            p: self.params.kp * error,
            i: self.integral,
            d: 0.0,
            output: output.clamp(self.params.output_min, self.params.output_max),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn per_sample_matches_hand_computed_values() {
        // The authors' sideslip gains. Call 1 kicks: D = 60·(0.1 − 0).
        let mut pid = Pid::new(PidParams::per_sample(4.0, 0.001, 60.0)).unwrap();
        let dt_is_ignored = [0.01, 123.0, -1.0];
        let expected = [
            (0.1, 0.4, 0.0001, 6.0),
            (0.2, 0.8, 0.0003, 6.0),
            (-0.1, -0.4, 0.0002, -18.0),
        ];
        for ((e, p, i, d), dt) in expected.into_iter().zip(dt_is_ignored) {
            let out = pid.update(e, 0.0, dt);
            assert!(
                close(out.p, p) && close(out.i, i) && close(out.d, d),
                "{out:?}"
            );
            assert!(close(out.output, p + i + d), "{out:?}");
        }
    }

    #[test]
    fn per_sample_reproduces_the_authors_algorithm() {
        // Their PID: sum += e; out = kp e + ki sum + kd (e − prev); prev = e (prev starts at 0).
        let (kp, ki, kd) = (30.0, 0.001, 5.0);
        let mut pid = Pid::new(PidParams::per_sample(kp, ki, kd)).unwrap();
        let (mut sum, mut prev) = (0.0, 0.0);
        for k in 0..500 {
            let e = (0.37 * f64::from(k)).sin() * 3.0 + 0.5;
            sum += e;
            let reference = kp * e + ki * sum + kd * (e - prev);
            prev = e;
            let out = pid.update(e, 0.0, 0.01);
            assert!(
                close(out.output, reference),
                "call {k}: {out:?} vs {reference}"
            );
        }
    }

    #[test]
    fn continuous_matches_hand_computed_values() {
        let mut pid = Pid::new(PidParams::continuous(2.0, 0.5, 0.1)).unwrap();
        // First call: no derivative; I = 0.5·1·0.1.
        let a = pid.update(1.0, 0.0, 0.1);
        assert!(close(a.p, 2.0) && close(a.i, 0.05) && a.d == 0.0, "{a:?}");
        assert!(close(a.output, 2.05));
        // Second: I = 0.05 + 0.5·3·0.1, D = 0.1·(3 − 1)/0.1.
        let b = pid.update(3.0, 0.0, 0.1);
        assert!(
            close(b.p, 6.0) && close(b.i, 0.2) && close(b.d, 2.0),
            "{b:?}"
        );
        assert!(close(b.output, 8.2));
        // A different dt scales I and D.
        let c = pid.update(2.0, 0.0, 0.5);
        assert!(close(c.i, 0.2 + 0.5 * 2.0 * 0.5) && close(c.d, -0.1 / 0.5));
    }

    #[test]
    fn derivative_filter_is_the_backward_difference_of_kd_s_over_1_plus_tf_s() {
        let params = PidParams {
            derivative_filter: 0.1,
            ..PidParams::continuous(0.0, 0.0, 0.1)
        };
        let mut pid = Pid::new(params).unwrap();
        pid.update(1.0, 0.0, 0.1);
        // D = (0.1·0 + 0.1·2)/(0.1 + 0.1) = 1, then (0.1·1 + 0.1·0)/0.2 = 0.5.
        assert!(close(pid.update(3.0, 0.0, 0.1).d, 1.0));
        assert!(close(pid.update(3.0, 0.0, 0.1).d, 0.5));
        // A ramp e = t settles at k_d de/dt = 0.1.
        let mut pid = Pid::new(params).unwrap();
        let mut d = 0.0;
        for k in 0..400 {
            d = pid.update(0.01 * f64::from(k), 0.0, 0.01).d;
        }
        assert!(close(d, 0.1), "{d}");
    }

    #[test]
    fn output_is_clamped_but_terms_are_reported_unclamped() {
        let params = PidParams {
            output_min: -1.0,
            output_max: 2.0,
            ..PidParams::continuous(10.0, 0.0, 0.0)
        };
        let mut pid = Pid::new(params).unwrap();
        let high = pid.update(1.0, 0.0, 0.01);
        assert_eq!(high.output, 2.0);
        assert!(close(high.p, 10.0));
        assert_eq!(pid.update(-1.0, 0.0, 0.01).output, -1.0);
        assert!(close(pid.update(0.05, 0.0, 0.01).output, 0.5));
    }

    /// Calls spent saturated at the top after the error reverses.
    fn recovery_calls(anti_windup: bool) -> usize {
        let params = PidParams {
            output_min: -1.0,
            output_max: 1.0,
            anti_windup,
            ..PidParams::continuous(0.5, 1.0, 0.0)
        };
        let mut pid = Pid::new(params).unwrap();
        // 5 s of a large error: saturated from 0.5 s on.
        for _ in 0..500 {
            pid.update(1.0, 0.0, 0.01);
        }
        assert_eq!(pid.update(1.0, 0.0, 0.01).output, 1.0);
        (0..10_000)
            .position(|_| pid.update(-0.2, 0.0, 0.01).output < 1.0)
            .unwrap()
    }

    #[test]
    fn anti_windup_recovers_from_saturation_faster() {
        let with = recovery_calls(true);
        let without = recovery_calls(false);
        // With anti-windup the integral stopped at 1 − k_p = 0.5, so the reversed error
        // leaves saturation at once. Without it I = 5.01 after 501 calls and must fall below
        // 1 + 0.1 (u = −0.1 + I) at 0.002 per call: (5.01 − 1.1)/0.002 = 1955 calls.
        assert_eq!(with, 0);
        assert!((1954..=1956).contains(&without), "{without}");
    }

    #[test]
    fn anti_windup_still_integrates_back_from_the_limit() {
        let params = PidParams {
            output_min: 0.0,
            output_max: 1.0,
            ..PidParams::continuous(0.0, 1.0, 0.0)
        };
        let mut pid = Pid::new(params).unwrap();
        for _ in 0..200 {
            pid.update(1.0, 0.0, 0.01);
        }
        assert!((pid.integral() - 1.0).abs() < 0.011, "{}", pid.integral());
        let before = pid.integral();
        pid.update(-1.0, 0.0, 0.01);
        assert!(close(pid.integral(), before - 0.01));
    }

    #[test]
    fn derivative_on_measurement_has_no_setpoint_kick() {
        let on_error = PidParams::continuous(0.0, 0.0, 1.0);
        let on_measurement = PidParams {
            derivative_on_measurement: true,
            ..on_error
        };
        let mut a = Pid::new(on_error).unwrap();
        let mut b = Pid::new(on_measurement).unwrap();
        // y = 0.3 throughout; the setpoint steps from 0.3 to 1.3 at the second call.
        for pid in [&mut a, &mut b] {
            pid.update(0.0, 0.3, 0.01);
        }
        assert!(close(a.update(1.0, 0.3, 0.01).d, 100.0));
        assert_eq!(b.update(1.0, 0.3, 0.01).d, 0.0);
        // A measurement change does act, with the sign of e = r − y: y up → D negative.
        assert!(close(b.update(0.9, 0.4, 0.01).d, -10.0));
    }

    #[test]
    fn derivative_on_measurement_does_not_kick_on_the_first_call_even_per_sample() {
        let params = PidParams {
            derivative_on_measurement: true,
            ..PidParams::per_sample(0.0, 0.0, 5.0)
        };
        let mut pid = Pid::new(params).unwrap();
        assert_eq!(pid.update(1.0, 7.0, 0.0).d, 0.0);
        assert!(close(pid.update(1.0, 7.5, 0.0).d, -2.5));
    }

    #[test]
    fn invalid_steps_neither_integrate_nor_differentiate() {
        let mut pid = Pid::new(PidParams::continuous(1.0, 1.0, 1.0)).unwrap();
        pid.update(1.0, 0.0, 0.1);
        let before = pid.clone();
        for dt in [0.0, -0.1, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let out = pid.update(2.0, 0.0, dt);
            assert!(out.output.is_finite(), "dt {dt}: {out:?}");
            assert!(
                close(out.p, 2.0) && close(out.i, 0.1) && out.d == 0.0,
                "{out:?}"
            );
            assert_eq!(pid.integral(), before.integral());
        }
        // The next valid call differentiates from the last valid sample (e = 1).
        assert!(close(pid.update(2.0, 0.0, 0.1).d, 10.0));
    }

    #[test]
    fn non_finite_errors_return_the_previous_output() {
        let mut pid = Pid::new(PidParams::continuous(1.0, 1.0, 0.0)).unwrap();
        let first = pid.update(0.5, 0.0, 0.1);
        let snapshot = pid.clone();
        assert_eq!(pid.update(f64::NAN, 0.0, 0.1), first);
        assert_eq!(pid.update(f64::INFINITY, 0.0, 0.1), first);
        assert_eq!(pid, snapshot);
    }

    #[test]
    fn reset_to_starts_bumpless_in_both_modes() {
        for params in [
            PidParams::continuous(2.0, 0.7, 0.3),
            PidParams::per_sample(30.0, 0.001, 5.0),
        ] {
            let mut pid = Pid::new(params).unwrap();
            pid.update(5.0, 0.0, 0.01);
            pid.reset_to(12.5, 0.4, 0.0);
            let out = pid.update(0.4, 0.0, 0.01);
            assert!(close(out.output, 12.5), "{params:?}: {out:?}");
            assert_eq!(out.d, 0.0);
            // From there on the normal law: the integral moves again.
            let next = pid.update(0.4, 0.0, 0.01);
            let step = params.ki
                * 0.4
                * if params.mode == PidMode::PerSample {
                    1.0
                } else {
                    0.01
                };
            assert!(close(next.output, 12.5 + step), "{next:?}");
        }
    }

    #[test]
    fn a_mirrored_controller_continues_the_mirror_image() {
        let params = PidParams {
            derivative_on_measurement: true,
            derivative_filter: 0.05,
            ..PidParams::continuous(2.0, 0.5, 0.3)
        };
        let (mut pid, mut mirrored) = (Pid::new(params).unwrap(), Pid::new(params).unwrap());
        let signal = |k: u32| (f64::from(k) * 0.1).sin() + 0.2;
        for k in 0..50 {
            pid.update(signal(k), -signal(k), 0.01);
            mirrored.update(signal(k), -signal(k), 0.01);
        }
        mirrored.mirror();
        for k in 50..80 {
            let a = pid.update(signal(k), -signal(k), 0.01);
            let b = mirrored.update(-signal(k), signal(k), 0.01);
            assert!((a.output + b.output).abs() < 1e-12, "{k}: {a:?} {b:?}");
        }
    }

    #[test]
    fn reset_restores_the_first_call_kick() {
        let mut pid = Pid::new(PidParams::per_sample(0.0, 0.0, 2.0)).unwrap();
        assert!(close(pid.update(1.0, 0.0, 0.0).d, 2.0));
        assert_eq!(pid.update(1.0, 0.0, 0.0).d, 0.0);
        pid.reset();
        assert!(close(pid.update(1.0, 0.0, 0.0).d, 2.0));
    }

    #[test]
    fn validation_names_the_field() {
        let bad = |params: PidParams| match Pid::new(params) {
            Err(Error::InvalidParameter { name, .. }) => name,
            other => panic!("expected an error, got {other:?}"),
        };
        let base = PidParams::default();
        assert_eq!(
            bad(PidParams {
                kp: f64::NAN,
                ..base
            }),
            "kp"
        );
        assert_eq!(
            bad(PidParams {
                ki: f64::INFINITY,
                ..base
            }),
            "ki"
        );
        assert_eq!(
            bad(PidParams {
                output_min: 1.0,
                output_max: 1.0,
                ..base
            }),
            "output_max"
        );
        assert_eq!(
            bad(PidParams {
                output_min: f64::NAN,
                ..base
            }),
            "output_min"
        );
        assert_eq!(
            bad(PidParams {
                derivative_filter: -0.1,
                ..base
            }),
            "derivative_filter"
        );
        // Infinite limits are fine.
        Pid::new(PidParams {
            output_min: f64::NEG_INFINITY,
            output_max: f64::INFINITY,
            ..base
        })
        .unwrap();
    }

    #[test]
    fn toml_defaults_omitted_keys_and_rejects_unknown_ones() {
        let parsed: PidParams = toml::from_str(
            "kp = 4.0\nki = 0.001\nkd = 60.0\nmode = \"per_sample\"\nanti_windup = false\n",
        )
        .unwrap();
        assert_eq!(parsed, PidParams::per_sample(4.0, 0.001, 60.0));
        assert!(toml::from_str::<PidParams>("kpp = 1.0\n").is_err());
        let json = serde_json::to_string(&PidParams::default()).unwrap();
        assert_eq!(
            serde_json::from_str::<PidParams>(&json).unwrap(),
            PidParams::default()
        );
    }

    fn arbitrary_params() -> impl Strategy<Value = PidParams> {
        (
            (-100.0..100.0, -100.0..100.0, -100.0..100.0),
            (-10.0..10.0, 0.01..20.0),
            (any::<bool>(), any::<bool>(), any::<bool>()),
            prop_oneof![Just(0.0), 0.0..1.0],
        )
            .prop_map(|((kp, ki, kd), (min, width), (per_sample, dom, aw), tf)| {
                PidParams {
                    kp,
                    ki,
                    kd,
                    output_min: min,
                    output_max: min + width,
                    mode: if per_sample {
                        PidMode::PerSample
                    } else {
                        PidMode::Continuous
                    },
                    derivative_on_measurement: dom,
                    anti_windup: aw,
                    derivative_filter: tf,
                }
            })
    }

    fn arbitrary_dt() -> impl Strategy<Value = f64> {
        prop_oneof![
            8 => 1e-6..0.5,
            1 => -0.5..0.0,
            1 => Just(0.0),
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn output_stays_within_the_limits(
            params in arbitrary_params(),
            inputs in prop::collection::vec((-1e3..1e3, -1e3..1e3, arbitrary_dt()), 1..80),
        ) {
            let mut pid = Pid::new(params).unwrap();
            for (e, y, dt) in inputs {
                let out = pid.update(e, y, dt);
                prop_assert!(out.output.is_finite(), "{out:?}");
                prop_assert!(
                    (params.output_min..=params.output_max).contains(&out.output),
                    "{out:?} outside [{}, {}]", params.output_min, params.output_max
                );
                prop_assert!(out.p.is_finite() && out.i.is_finite() && out.d.is_finite(), "{out:?}");
            }
        }
    }
}
