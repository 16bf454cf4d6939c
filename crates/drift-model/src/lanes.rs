//! Arithmetic on one value or on a few independent values at once ("lanes"), so that one
//! implementation of the model serves a single state and a batch of states.
//!
//! Every operation of [`Lanes`] applies the `f64` operation to each lane, so lane i of a
//! computation on `Lanes` has the bits of the same computation on `f64` with lane i's inputs.
//! What the lanes buy is independence: the processor overlaps the lanes' long chains of
//! divisions and square roots, and the compiler packs them into SIMD registers.

use std::ops::{Add, Div, Mul, Neg, Sub};

use crate::trig;

/// A real number, or several in lanes (see the [module docs](self)).
pub(crate) trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
{
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    /// `f` applied to every lane.
    fn map(self, f: impl Fn(f64) -> f64) -> Self;
    /// Square root ([`f64::sqrt`]).
    fn sqrt(self) -> Self;
    /// Absolute value ([`f64::abs`]).
    fn abs(self) -> Self;
    /// Larger of the two ([`f64::max`]).
    fn max(self, other: Self) -> Self;
    /// Sine and cosine of an angle \[rad\] (the model's own, [`trig::sin_cos`]).
    fn sin_cos(self) -> (Self, Self);
}

impl Real for f64 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        f(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Self::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Self::abs(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        Self::max(self, other)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        trig::sin_cos(self)
    }
}

/// `L` independent `f64` values, operated on lane by lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Lanes<const L: usize>(pub(crate) [f64; L]);

impl<const L: usize> Lanes<L> {
    /// Lane i is `f(i)`.
    // A plain loop, not `std::array::from_fn` or `array::map`: the compiler does not always
    // inline those, and then the lanes go through memory on every operation.
    #[inline(always)]
    pub(crate) fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        let mut lanes = [0.0; L];
        for (i, lane) in lanes.iter_mut().enumerate() {
            *lane = f(i);
        }
        Self(lanes)
    }

    /// [`Real::sin_cos`] when a lane is beyond [`trig::REDUCED_LIMIT`].
    #[cold]
    #[inline(never)]
    fn sin_cos_far(self) -> (Self, Self) {
        self.map_pair(trig::sin_cos)
    }

    /// `f` applied to every lane, its two results in two `Lanes`.
    #[inline(always)]
    fn map_pair(self, f: impl Fn(f64) -> (f64, f64)) -> (Self, Self) {
        let mut second = [0.0; L];
        let first = Self::from_fn(|i| {
            let (a, b) = f(self.0[i]);
            second[i] = b;
            a
        });
        (first, Self(second))
    }

    #[inline(always)]
    fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Self::from_fn(|i| f(self.0[i], other.0[i]))
    }
}

macro_rules! lanewise {
    ($($op:ident $method:ident),*) => {$(
        impl<const L: usize> $op for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, rhs: Self) -> Self {
                self.zip(rhs, |a, b| a.$method(b))
            }
        }
    )*};
}
lanewise!(Add add, Sub sub, Mul mul, Div div);

impl<const L: usize> Mul<f64> for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, rhs: f64) -> Self {
        self.map(|a| a * rhs)
    }
}

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl<const L: usize> Real for Lanes<L> {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self([x; L])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Self::from_fn(|i| f(self.0[i]))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        self.zip(other, f64::max)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        // Lane by lane what `trig::sin_cos` does, with one branch for all lanes, so that the
        // common case vectorises.
        if self.0.iter().all(|x| x.abs() <= trig::REDUCED_LIMIT) {
            self.map_pair(trig::sin_cos_reduced)
        } else {
            self.sin_cos_far()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_lane_has_the_scalar_bits() {
        let a = Lanes([0.3, -1.7, 1e-300, f64::MAX]);
        let b = Lanes([7.0, 0.1, -3.0, 0.5]);
        let lanes = ((a * b - b) / a + -a * 0.37).max(b).abs().sqrt();
        let (s, c) = (a + b).sin_cos();
        for i in 0..4 {
            let (x, y) = (a.0[i], b.0[i]);
            let scalar = ((x * y - y) / x + -x * 0.37).max(y).abs().sqrt();
            assert_eq!(lanes.0[i].to_bits(), scalar.to_bits(), "lane {i}");
            let (ss, cc) = trig::sin_cos(x + y);
            assert_eq!(
                (s.0[i].to_bits(), c.0[i].to_bits()),
                (ss.to_bits(), cc.to_bits())
            );
        }
    }

    #[test]
    fn max_ignores_nan_like_f64_max() {
        let m = Lanes([f64::NAN, 1.0]).max(Lanes([2.0, f64::NAN]));
        assert_eq!(m.0, [2.0, 1.0]);
    }
}
