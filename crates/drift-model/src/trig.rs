//! Sine and cosine for the model's step: the same bits on every platform, and inlined without
//! branches so that a batch of states computes them in SIMD lanes.
//!
//! The platform's `sin_cos` (libm) is a function call that differs between C libraries and
//! stops the compiler from vectorising a batch; it was half the time of a batched step. Here:
//! the argument is reduced by the nearest multiple n of π/2 with π/2 split into three parts
//! (Cody–Waite: each part has 33 significant bits, so that n times a part is exact for
//! |n| < 2^20), and sin and cos of the remainder r ∈ [−π/4, π/4] are the minimax polynomials of
//! fdlibm's `__kernel_sin` and `__kernel_cos` (Sun Microsystems, 1993). The results stay
//! within 2 ulp of glibc's `sin` and `cos` over the whole reduced range, near multiples of π/2
//! included (the tests measure it). Beyond [`REDUCED_LIMIT`] the call falls back to
//! [`f64::sin_cos`].

use std::f64::consts::FRAC_2_PI;

/// The largest |x| \[rad\] that the three-part reduction handles (|n| < 2^19, inside the
/// 2^20 the parts allow). A car turning at 1 rad/s takes nine days of unwrapped heading to
/// reach it.
pub(crate) const REDUCED_LIMIT: f64 = 8.0e5;

/// 1.5·2^52: adding it to |v| < 2^51 rounds v to the nearest integer, which the sum's low
/// mantissa bits then hold.
const ROUNDING: f64 = 6_755_399_441_055_744.0;

/// π/2 in three parts of 33 significant bits (the low 20 bits of each are zero), largest first,
/// and what remains \[rad\]; fdlibm's `pio2_1`, `pio2_2`, `pio2_3` and `pio2_3t`.
const FRAC_PI_2_PARTS: [f64; 4] = [
    f64::from_bits(0x3FF9_21FB_5440_0000),
    f64::from_bits(0x3DD0_B461_1A60_0000),
    f64::from_bits(0x3BA3_198A_2E00_0000),
    f64::from_bits(0x397B_839A_2520_49C1),
];

/// fdlibm's `__kernel_sin` coefficients S1…S6.
#[expect(
    clippy::excessive_precision,
    reason = "fdlibm's published digits, kept as published"
)]
const SIN: [f64; 6] = [
    -1.666_666_666_666_663_243_48e-1,
    8.333_333_333_322_489_461_24e-3,
    -1.984_126_982_985_794_931_34e-4,
    2.755_731_370_707_006_767_89e-6,
    -2.505_076_025_340_686_341_95e-8,
    1.589_690_995_211_550_102_21e-10,
];

/// fdlibm's `__kernel_cos` coefficients C1…C6.
#[expect(
    clippy::excessive_precision,
    reason = "fdlibm's published digits, kept as published"
)]
const COS: [f64; 6] = [
    4.166_666_666_666_660_190_37e-2,
    -1.388_888_888_887_410_957_49e-3,
    2.480_158_728_947_672_941_78e-5,
    -2.755_731_435_139_066_330_35e-7,
    2.087_572_321_298_174_827_90e-9,
    -1.135_964_755_778_819_482_65e-11,
];

/// (sin x, cos x) for any x \[rad\].
#[inline(always)]
pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() <= REDUCED_LIMIT {
        sin_cos_reduced(x)
    } else {
        sin_cos_far(x)
    }
}

/// (sin x, cos x) for |x| > [`REDUCED_LIMIT`] \[rad\]: out of line, so that the hot code
/// stays small.
#[cold]
#[inline(never)]
pub(crate) fn sin_cos_far(x: f64) -> (f64, f64) {
    x.sin_cos()
}

/// (sin x, cos x) for |x| ≤ [`REDUCED_LIMIT`] \[rad\], without branches.
#[inline(always)]
pub(crate) fn sin_cos_reduced(x: f64) -> (f64, f64) {
    let shifted = x * FRAC_2_PI + ROUNDING;
    let quadrant = shifted.to_bits() & 3;
    let n = shifted - ROUNDING;
    let [p1, p2, p3, rest] = FRAC_PI_2_PARTS;
    let r = (((x - n * p1) - n * p2) - n * p3) - n * rest;

    // The polynomials in z = r² by Estrin's scheme (three pairs, then their sum), not
    // Horner's: half the chain of dependent operations, which is what a step waits on.
    let z = r * r;
    let z2 = z * z;
    let z4 = z2 * z2;
    let estrin = |c: &[f64; 6]| (c[0] + z * c[1]) + z2 * (c[2] + z * c[3]) + z4 * (c[4] + z * c[5]);
    let sin_r = r + z * r * estrin(&SIN);
    let tail = z2 * estrin(&COS);
    // 1 − z/2 + tail, with the rounding error of 1 − z/2 carried into the sum.
    let half_z = 0.5 * z;
    let w = 1.0 - half_z;
    let cos_r = w + (((1.0 - w) - half_z) + tail);

    // x = n·π/2 + r: rotate (sin r, cos r) by the quadrant n mod 4.
    let (sin, cos) = if quadrant & 1 == 0 {
        (sin_r, cos_r)
    } else {
        (cos_r, -sin_r)
    };
    if quadrant & 2 == 0 {
        (sin, cos)
    } else {
        (-sin, -cos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    /// Distance in units in the last place between two finite doubles of the same sign, or
    /// the absolute difference in units of 2^-53 near zero.
    fn ulps(a: f64, b: f64) -> f64 {
        let scale = a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        let ulp = f64::from_bits(scale.to_bits() + 1) - scale;
        ((a - b) / ulp).abs()
    }

    /// The largest distance to libm's sin and cos over `xs` [ulp].
    fn worst_error(xs: impl Iterator<Item = f64>) -> f64 {
        let mut worst = 0.0_f64;
        for x in xs {
            let (s, c) = sin_cos(x);
            let (ss, cc) = x.sin_cos();
            worst = worst.max(ulps(s, ss)).max(ulps(c, cc));
        }
        worst
    }

    #[test]
    fn agrees_with_libm_to_within_two_ulp_where_the_model_lives() {
        // Headings of long runs, inputs of every quadrant, the reduction's boundaries.
        let grid = (-200_000..=200_000).map(|i| f64::from(i) * 1.234_567e-3);
        let worst = worst_error(grid);
        assert!(worst <= 2.0, "{worst} ulp");
        let boundaries = (-1000..=1000).flat_map(|k| {
            let m = f64::from(k) * FRAC_PI_2;
            [m, m + FRAC_PI_4, m - FRAC_PI_4, m + 1e-9, m - 1e-9]
        });
        let worst = worst_error(boundaries);
        assert!(worst <= 2.0, "{worst} ulp");
    }

    #[test]
    fn agrees_with_libm_up_to_the_limit_and_beyond() {
        let far = (0..20_000).map(|i| REDUCED_LIMIT * (f64::from(i) / 10_000.0 - 1.0));
        let worst = worst_error(far);
        assert!(worst <= 2.0, "{worst} ulp");
        for x in [REDUCED_LIMIT * 1.5, -1e12, 1e300] {
            assert_eq!(sin_cos(x), x.sin_cos());
        }
    }

    #[test]
    fn exact_values_and_specials() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin_cos(PI / 6.0).0, 0.499_999_999_999_999_94);
        assert!(ulps(sin_cos(PI / 3.0).1, 0.5) <= 1.0);
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan());
        }
    }
}
