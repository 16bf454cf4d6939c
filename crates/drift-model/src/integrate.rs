//! The fixed-step classical Runge–Kutta integrator.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, positive};
use crate::lanes::Real;

/// Classical fourth-order Runge–Kutta with a fixed step, optionally split into substeps.
///
/// It works on plain arrays on the stack: no heap allocation per step, and the same inputs
/// give bit-identical outputs (the arithmetic is a fixed sequence of IEEE operations).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rk4 {
    /// The step one call to [`step`](Self::step) advances \[s\].
    pub dt: f64,
    /// Number of equal RK4 substeps per step (≥ 1).
    pub substeps: u32,
}

impl Rk4 {
    /// An integrator advancing `dt` \[s\] per call in `substeps` RK4 steps.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if `dt` is not finite and positive or `substeps` is 0.
    pub fn new(dt: f64, substeps: u32) -> Result<Self> {
        positive("dt", dt)?;
        if substeps == 0 {
            return Err(Error::InvalidParameter {
                name: "substeps",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(Self { dt, substeps })
    }

    /// Advances `x` by `dt` under ẋ = f(x).
    ///
    /// ```
    /// use drift_model::Rk4;
    /// // ẋ = −x from x = 1 over 1 s: e^{-1}.
    /// let rk4 = Rk4::new(0.1, 1)?;
    /// let mut x = [1.0];
    /// for _ in 0..10 {
    ///     x = rk4.step(x, |x| [-x[0]]);
    /// }
    /// assert!((x[0] - (-1.0f64).exp()).abs() < 1e-6);
    /// # Ok::<(), drift_model::Error>(())
    /// ```
    #[inline]
    pub fn step<const N: usize>(
        &self,
        x: [f64; N],
        f: impl FnMut(&[f64; N]) -> [f64; N],
    ) -> [f64; N] {
        self.advance(x, f)
    }

    /// [`step`](Self::step) on values in lanes: lane i of the result has the bits of `step`
    /// on lane i.
    #[inline(always)]
    pub(crate) fn advance<T: Real, const N: usize>(
        &self,
        x: [T; N],
        mut f: impl FnMut(&[T; N]) -> [T; N],
    ) -> [T; N] {
        let h = self.dt / f64::from(self.substeps);
        let mut x = x;
        for _ in 0..self.substeps {
            let k1 = f(&x);
            let k2 = f(&axpy(&x, 0.5 * h, &k1));
            let k3 = f(&axpy(&x, 0.5 * h, &k2));
            let k4 = f(&axpy(&x, h, &k3));
            x = std::array::from_fn(|i| {
                x[i] + (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * (h / 6.0)
            });
        }
        x
    }
}

/// x + a·k.
#[inline(always)]
fn axpy<T: Real, const N: usize>(x: &[T; N], a: f64, k: &[T; N]) -> [T; N] {
    std::array::from_fn(|i| x[i] + k[i] * a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn is_fourth_order() {
        // Harmonic oscillator over one period: halving h cuts the error by ~16.
        let period = std::f64::consts::TAU;
        let error = |n: u32| {
            let rk4 = Rk4::new(period, n).unwrap();
            let x = rk4.step([1.0, 0.0], |x| [x[1], -x[0]]);
            (x[0] - 1.0).hypot(x[1])
        };
        let ratio = error(50) / error(100);
        assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
    }

    #[test]
    fn substeps_equal_repeated_steps() {
        let f = |x: &[f64; 2]| [x[1], -x[0].sin()];
        let fine = Rk4::new(0.01, 1).unwrap();
        let mut a = [1.0, 0.0];
        for _ in 0..4 {
            a = fine.step(a, f);
        }
        let b = Rk4::new(0.04, 4).unwrap().step([1.0, 0.0], f);
        assert!((a[0] - b[0]).abs() < 1e-15 && (a[1] - b[1]).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_steps() {
        assert!(Rk4::new(0.0, 1).is_err());
        assert!(Rk4::new(f64::INFINITY, 1).is_err());
        assert!(Rk4::new(0.01, 0).is_err());
    }
}
