//! The L1 adaptive component of the curvature loop, as the authors realise it: one third-order
//! linear system from the reference curvature and the measured curvature to the curvature
//! command handed to the curvature PID, discretised exactly by zero-order hold.
//!
//! The L1 structure (paper Fig. "Structure of our applied L1 adaptive controller") is a state
//! predictor ŷ = M(s)(u + σ̂) with the reference model M(s) = m/(s + m), the adaptation
//! σ̂̇ = −Γ (ŷ − y), and the control law u = C(s)(r − σ̂) with the low-pass C(s) = c/(s + c).
//! Eliminating ŷ and σ̂ gives the authors' single system (spec §5), with r = κ_ref, y = κ and
//! u = κ_ac:
//!
//! ```text
//! s (s² + (m + c) s + m (c + γ)) u = c (s² + m s + γ m) r − γ c (s + m) y
//! ```
//!
//! Both transfer functions are strictly proper (numerator degree 2 and 1 over degree 3), so
//! there is no direct feedthrough. The pole at s = 0 makes u integrate the tracking error at
//! low frequency: u ≈ c γ (r − y) / ((c + γ) s).

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, positive};

/// Parameters of the L1 adaptive component. The defaults are the authors' (spec §5).
///
/// In TOML every key is optional (omitted keys take the defaults); unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct L1Params {
    /// Bandwidth c of the low-pass filter C(s) = c/(s + c) [1/s]. Default 1.
    pub c: f64,
    /// Bandwidth m of the reference model M(s) = m/(s + m) [1/s]. Default 0.5.
    pub m: f64,
    /// Adaptation gain Γ of σ̂̇ = −Γ (ŷ − y) [1/s]. Default 0.7.
    pub gamma: f64,
}

impl Default for L1Params {
    fn default() -> Self {
        Self {
            c: 1.0,
            m: 0.5,
            gamma: 0.7,
        }
    }
}

impl L1Params {
    /// Checks that c, m and γ are finite and > 0.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        positive("c", self.c)?;
        positive("m", self.m)?;
        positive("gamma", self.gamma)?;
        Ok(())
    }

    /// The continuous state-space realisation (A, B) with inputs [r, y] and output u = x₀, in
    /// observable canonical form.
    ///
    /// With the denominator s³ + a₂ s² + a₁ s + a₀ (a₂ = m + c, a₁ = m (c + γ), a₀ = 0) and
    /// the numerators b₂ s² + b₁ s + b₀ per input (r: c, c m, c γ m; y: 0, −γ c, −γ c m):
    ///
    /// ```text
    ///     ⎡ −a₂  1  0 ⎤       ⎡ b₂ʳ  b₂ʸ ⎤
    /// A = ⎢ −a₁  0  1 ⎥,  B = ⎢ b₁ʳ  b₁ʸ ⎥,  u = [1 0 0] x
    ///     ⎣ −a₀  0  0 ⎦       ⎣ b₀ʳ  b₀ʸ ⎦
    /// ```
    #[must_use]
    pub fn state_space(&self) -> (SMatrix<f64, 3, 3>, SMatrix<f64, 3, 2>) {
        let Self { c, m, gamma: g } = *self;
        #[rustfmt::skip]
        let a = SMatrix::<f64, 3, 3>::new(
            -(m + c),      1.0, 0.0,
            -m * (c + g),  0.0, 1.0,
            0.0,           0.0, 0.0,
        );
        #[rustfmt::skip]
        let b = SMatrix::<f64, 3, 2>::new(
            c,         0.0,
            c * m,     -g * c,
            c * g * m, -g * c * m,
        );
        (a, b)
    }
}

/// The L1 adaptive component, discretised exactly by zero-order hold for one control period.
///
/// The discrete system is x ← Φ x + Γ_d [r, y]ᵀ with
/// `exp([[A, B], [0, 0]] dt) = [[Φ, Γ_d], [0, I]]` (computed once, at construction), and the
/// output u = x₀. [`update`](Self::update) holds its inputs over the coming period, advances the
/// state and returns the output at the *end* of the period: the exact value the continuous
/// system reaches dt later if the inputs stay as given. (Returning the output before the advance,
/// the other common ordering, would add one period of delay.)
///
/// ```
/// use drift_control::control::l1::{L1Adaptive, L1Params};
/// let mut l1 = L1Adaptive::new(L1Params::default(), 0.01)?;
/// l1.reset_bumpless(0.1, 0.1); // on the reference, 10 m circle
/// for _ in 0..100 {
///     assert!((l1.update(0.1, 0.1) - 0.1).abs() < 1e-12);
/// }
/// # Ok::<(), drift_control::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct L1Adaptive {
    params: L1Params,
    /// Control period \[s\].
    dt: f64,
    /// State transition Φ = e^{A dt} [-].
    phi: SMatrix<f64, 3, 3>,
    /// Input matrix Γ_d = ∫₀^dt e^{A τ} dτ B.
    input: SMatrix<f64, 3, 2>,
    /// State x in the observable canonical form; x₀ = u [1/m].
    state: SVector<f64, 3>,
}

impl L1Adaptive {
    /// The component for control period `dt` \[s\], at rest (zero state and output).
    ///
    /// Call [`reset_bumpless`](Self::reset_bumpless) before the first update to start it on
    /// the current reference instead.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for invalid parameters, a `dt` that is not finite and
    /// positive, or one so large that the discretisation overflows.
    pub fn new(params: L1Params, dt: f64) -> Result<Self> {
        params.validate()?;
        positive("dt", dt)?;
        let (a, b) = params.state_space();
        let mut augmented = SMatrix::<f64, 5, 5>::zeros();
        augmented.fixed_view_mut::<3, 3>(0, 0).copy_from(&(a * dt));
        augmented.fixed_view_mut::<3, 2>(0, 3).copy_from(&(b * dt));
        let exp = augmented.exp();
        let phi = exp.fixed_view::<3, 3>(0, 0).into_owned();
        let input = exp.fixed_view::<3, 2>(0, 3).into_owned();
        if !(phi.iter().all(|v| v.is_finite()) && input.iter().all(|v| v.is_finite())) {
            return Err(Error::InvalidParameter {
                name: "dt".into(),
                value: dt,
                reason: "is too large: the discretisation overflows",
            });
        }
        Ok(Self {
            params,
            dt,
            phi,
            input,
            state: SVector::zeros(),
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &L1Params {
        &self.params
    }

    /// The control period \[s\].
    #[must_use]
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The discrete matrices (Φ, Γ_d) of x ← Φ x + Γ_d [r, y]ᵀ.
    #[must_use]
    pub fn discrete_matrices(&self) -> (SMatrix<f64, 3, 3>, SMatrix<f64, 3, 2>) {
        (self.phi, self.input)
    }

    /// The state x (observable canonical form; x₀ is the output) [1/m, 1/(m·s), 1/(m·s²)].
    #[must_use]
    pub fn state(&self) -> [f64; 3] {
        [self.state[0], self.state[1], self.state[2]]
    }

    /// The current output u = κ_ac [1/m].
    #[must_use]
    pub fn output(&self) -> f64 {
        self.state[0]
    }

    /// Holds `reference` r = κ_ref [1/m] and `measurement` y = κ [1/m] over one control period,
    /// advances the state and returns u = κ_ac [1/m] at the end of the period.
    ///
    /// Allocation-free. If either input is not finite the state is left unchanged and the
    /// current output is returned, so that one bad estimate cannot poison the integrator.
    pub fn update(&mut self, reference: f64, measurement: f64) -> f64 {
        if reference.is_finite() && measurement.is_finite() {
            let inputs = SVector::<f64, 2>::new(reference, measurement);
            self.state = self.phi * self.state + self.input * inputs;
        }
        self.state[0]
    }

    /// Sets the state to zero (output 0).
    pub fn reset(&mut self) {
        self.state = SVector::zeros();
    }

    /// Bumpless start: sets the state so that the output equals `reference` [1/m] now, with
    /// u̇ = ü = 0 for the given inputs (`measurement` [1/m]).
    ///
    /// From x₀ = u = r and x₀' = x₀'' = 0 under the held inputs (r, y), the realisation gives
    ///
    /// ```text
    /// x = [ r,  m r,  γ (m r + c y) ]
    /// ```
    ///
    /// Only the integrator is left driven, x₂' = c γ m (r − y), so u leaves r as
    /// c γ m (r − y) t³/6 + O(t⁴). With y = r that is 0: the state is an equilibrium and u
    /// stays at r for as long as y = r (the pole at s = 0 makes the equilibria a line, and this
    /// is the point on it with u = r).
    ///
    /// Non-finite inputs leave the state unchanged.
    pub fn reset_bumpless(&mut self, reference: f64, measurement: f64) {
        if !(reference.is_finite() && measurement.is_finite()) {
            return;
        }
        let L1Params { c, m, gamma } = self.params;
        self.state = SVector::<f64, 3>::new(
            reference,
            m * reference,
            gamma * (m * reference + c * measurement),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drift_model::Rk4;
    use nalgebra::Complex;
    use std::f64::consts::TAU;

    /// Denominator coefficients [a₂, a₁, a₀] and the numerators [b₂, b₁, b₀] of the r and y
    /// paths, written from the transfer function (not from `state_space`).
    fn polynomials(p: &L1Params) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let (c, m, g) = (p.c, p.m, p.gamma);
        (
            [m + c, m * (c + g), 0.0],
            [c, c * m, c * g * m],
            [0.0, -g * c, -g * c * m],
        )
    }

    /// The unit step response of b(s)/a(s) at t = k·dt (k = 1..=n), integrated with fine RK4 on
    /// the *controllable* canonical form z''' = −a₂ z'' − a₁ z' − a₀ z + 1, u = b₂ z'' + b₁ z' + b₀ z.
    fn step_response_rk4(den: [f64; 3], num: [f64; 3], dt: f64, n: usize) -> Vec<f64> {
        let rk4 = Rk4::new(dt, 400).unwrap();
        let mut z = [0.0; 3];
        (0..n)
            .map(|_| {
                z = rk4.step(z, |z| {
                    [
                        z[1],
                        z[2],
                        -den[0] * z[2] - den[1] * z[1] - den[2] * z[0] + 1.0,
                    ]
                });
                num[0] * z[2] + num[1] * z[1] + num[2] * z[0]
            })
            .collect()
    }

    /// b(jω)/a(jω) from the polynomial coefficients.
    fn transfer(den: [f64; 3], num: [f64; 3], omega: f64) -> Complex<f64> {
        let s = Complex::new(0.0, omega);
        let n = num[0] * s * s + num[1] * s + num[2];
        let d = s * s * s + den[0] * s * s + den[1] * s + den[2];
        n / d
    }

    #[test]
    fn defaults_are_the_authors_and_give_their_polynomials() {
        let p = L1Params::default();
        assert_eq!((p.c, p.m, p.gamma), (1.0, 0.5, 0.7));
        let (den, num_r, num_y) = polynomials(&p);
        assert_eq!(den, [1.5, 0.85, 0.0]);
        assert_eq!(num_r, [1.0, 0.5, 0.35]);
        assert_eq!(num_y, [0.0, -0.7, -0.35]);
    }

    #[test]
    fn step_responses_match_the_continuous_system_at_the_samples() {
        for (params, dt) in [
            (L1Params::default(), 0.01),
            (L1Params::default(), 0.1),
            (
                L1Params {
                    c: 3.0,
                    m: 1.7,
                    gamma: 0.2,
                },
                0.05,
            ),
        ] {
            let (den, num_r, num_y) = polynomials(&params);
            let n = (10.0_f64 / dt).round() as usize;
            for (input, num) in [(0, num_r), (1, num_y)] {
                let expected = step_response_rk4(den, num, dt, n);
                let mut l1 = L1Adaptive::new(params, dt).unwrap();
                for (k, want) in expected.iter().enumerate() {
                    let got = if input == 0 {
                        l1.update(1.0, 0.0)
                    } else {
                        l1.update(0.0, 1.0)
                    };
                    assert!(
                        (got - want).abs() < 1e-9,
                        "{params:?} dt {dt} input {input} sample {k}: {got} vs {want}"
                    );
                }
            }
        }
    }

    /// Steady-state complex gain of the sampled output for input sin(ω t_k), fitted over whole
    /// periods (the discrete Fourier sums are exact there, and they cancel the constant that
    /// the integrator keeps).
    fn measured_gain(
        l1: &mut L1Adaptive,
        drive_reference: bool,
        period_samples: usize,
    ) -> Complex<f64> {
        let dt = l1.dt();
        let omega = TAU / (period_samples as f64 * dt);
        let warmup = (80.0 / dt) as usize; // the stable poles (−0.75 ± 0.54j) have died out
        let n = 2000 / period_samples * period_samples;
        let (mut a, mut b) = (0.0, 0.0);
        for k in 0..warmup + n {
            let t = k as f64 * dt;
            let x = (omega * t).sin();
            let u = if drive_reference {
                l1.update(x, 0.0)
            } else {
                l1.update(0.0, x)
            };
            if k >= warmup {
                // u_k ≈ |G| sin(ω t_k + ∠G) + const = Re(G)·sin + Im(G)·cos + const.
                a += u * (omega * t).sin();
                b += u * (omega * t).cos();
            }
        }
        Complex::new(2.0 * a / n as f64, 2.0 * b / n as f64)
    }

    #[test]
    fn frequency_response_matches_the_zoh_system_and_the_transfer_function() {
        let params = L1Params::default();
        let dt = 0.01;
        let (den, num_r, num_y) = polynomials(&params);
        for period_samples in [1000, 250, 100] {
            let omega = TAU / (period_samples as f64 * dt);
            let z = Complex::new(0.0, omega * dt).exp();
            for (drive_reference, num, column) in [(true, num_r, 0), (false, num_y, 1)] {
                let mut l1 = L1Adaptive::new(params, dt).unwrap();
                let measured = measured_gain(&mut l1, drive_reference, period_samples);

                // Exact: u_k = C x_{k+1}, so G(z) = z C (zI − Φ)⁻¹ Γ_d.
                let (phi, input) = l1.discrete_matrices();
                let zi_minus_phi = SMatrix::<Complex<f64>, 3, 3>::identity() * z
                    - phi.map(|v| Complex::new(v, 0.0));
                let gamma_col = input.column(column).map(|v| Complex::new(v, 0.0));
                let x = zi_minus_phi.lu().solve(&gamma_col).unwrap();
                let exact = z * x[0];
                assert!(
                    (measured - exact).norm() < 1e-9 * exact.norm(),
                    "ω {omega}: {measured} vs {exact}"
                );

                // Continuous: the hold delays the input by dt/2 and the early output read
                // advances it by dt, so G ≈ H(jω) e^{+jω dt/2}, up to the hold's O((ω dt)²)
                // amplitude and aliasing terms (ω dt ≤ 0.063 here).
                let h = transfer(den, num, omega) * Complex::new(0.0, omega * dt / 2.0).exp();
                let tolerance = (omega * dt).powi(2);
                assert!(
                    (measured - h).norm() < tolerance * h.norm(),
                    "ω {omega}: {measured} vs H {h}, relative error {}",
                    (measured - h).norm() / h.norm()
                );
            }
        }
    }

    #[test]
    fn bumpless_start_holds_the_reference_while_y_equals_r() {
        for dt in [0.01, 0.1] {
            let mut l1 = L1Adaptive::new(L1Params::default(), dt).unwrap();
            l1.update(3.0, -2.0); // some unrelated history
            l1.reset_bumpless(0.1, 0.1);
            assert_eq!(l1.output(), 0.1);
            for k in 0..5000 {
                let u = l1.update(0.1, 0.1);
                assert!((u - 0.1).abs() < 1e-12, "dt {dt} step {k}: {u}");
            }
        }
    }

    #[test]
    fn bumpless_start_departs_only_with_the_cube_of_time_when_y_differs() {
        let params = L1Params::default();
        let dt = 0.01;
        let mut l1 = L1Adaptive::new(params, dt).unwrap();
        let (r, y) = (0.1, 0.08);
        l1.reset_bumpless(r, y);
        assert_eq!(l1.output(), r);
        let cubic = params.c * params.gamma * params.m * (r - y) * dt.powi(3) / 6.0;
        let departure = l1.update(r, y) - r;
        assert!(
            (departure / cubic - 1.0).abs() < 0.01,
            "{departure} vs {cubic}"
        );
    }

    #[test]
    fn integrates_a_constant_tracking_error() {
        // u ≈ c γ (r − y)/((c + γ) s): the slope settles at 0.7/1.7 · (r − y).
        let params = L1Params::default();
        let dt = 0.01;
        let mut l1 = L1Adaptive::new(params, dt).unwrap();
        l1.reset_bumpless(0.1, 0.1);
        let mut previous = l1.output();
        let mut slope = 0.0;
        for _ in 0..6000 {
            let u = l1.update(0.1, 0.09);
            slope = (u - previous) / dt;
            previous = u;
        }
        let expected = params.c * params.gamma / (params.c + params.gamma) * 0.01;
        assert!(
            (slope / expected - 1.0).abs() < 1e-9,
            "{slope} vs {expected}"
        );
    }

    #[test]
    fn non_finite_inputs_leave_the_state_alone() {
        let mut l1 = L1Adaptive::new(L1Params::default(), 0.01).unwrap();
        l1.reset_bumpless(0.1, 0.1);
        let before = l1.state();
        assert_eq!(l1.update(f64::NAN, 0.1), 0.1);
        assert_eq!(l1.update(0.1, f64::INFINITY), 0.1);
        l1.reset_bumpless(f64::NAN, 0.0);
        assert_eq!(l1.state(), before);
        l1.reset();
        assert_eq!(l1.state(), [0.0; 3]);
    }

    #[test]
    fn rejects_invalid_parameters_and_periods() {
        let name = |result: Result<L1Adaptive>| match result {
            Err(Error::InvalidParameter { name, .. }) => name,
            other => panic!("expected an error, got {other:?}"),
        };
        let p = L1Params::default();
        assert_eq!(name(L1Adaptive::new(L1Params { c: 0.0, ..p }, 0.01)), "c");
        assert_eq!(name(L1Adaptive::new(L1Params { m: -1.0, ..p }, 0.01)), "m");
        assert_eq!(
            name(L1Adaptive::new(
                L1Params {
                    gamma: f64::NAN,
                    ..p
                },
                0.01
            )),
            "gamma"
        );
        assert_eq!(name(L1Adaptive::new(p, 0.0)), "dt");
        assert_eq!(name(L1Adaptive::new(p, f64::INFINITY)), "dt");
        assert_eq!(name(L1Adaptive::new(p, 1e300)), "dt");
    }

    #[test]
    fn toml_defaults_omitted_keys_and_rejects_unknown_ones() {
        let parsed: L1Params = toml::from_str("gamma = 0.5\n").unwrap();
        assert_eq!(
            parsed,
            L1Params {
                gamma: 0.5,
                ..L1Params::default()
            }
        );
        assert!(toml::from_str::<L1Params>("Gamma = 0.5\n").is_err());
    }
}
