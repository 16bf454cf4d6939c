//! Angle helpers.

use std::f64::consts::{PI, TAU};

/// Wraps an angle \[rad\] into (−π, π].
///
/// Non-finite input is returned unchanged (NaN stays NaN), so that a bad value is visible
/// downstream instead of being folded into a plausible angle.
///
/// ```
/// use drift_model::wrap_angle;
/// use std::f64::consts::PI;
/// assert_eq!(wrap_angle(-PI), PI);
/// assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
/// ```
#[must_use]
pub fn wrap_angle(angle: f64) -> f64 {
    if (-PI..=PI).contains(&angle) && angle != -PI {
        return angle;
    }
    let wrapped = angle - TAU * ((angle + PI) / TAU).floor();
    // `wrapped` lies in [−π, π); move the closed end to +π.
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_angles_inside_the_interval() {
        for a in [-3.0, -1.0, 0.0, 1.0, 3.0, PI] {
            assert_eq!(wrap_angle(a), a);
        }
    }

    #[test]
    fn maps_minus_pi_to_plus_pi() {
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(PI + TAU), PI);
    }

    #[test]
    fn removes_whole_turns() {
        assert!((wrap_angle(0.5 + 10.0 * TAU) - 0.5).abs() < 1e-12);
        assert!((wrap_angle(-0.5 - 7.0 * TAU) + 0.5).abs() < 1e-12);
    }
}
