//! The circle: a radius and direction about a centre that stays, orbits or jumps.

use serde::{Deserialize, Serialize};

use super::Direction;
use crate::error::{Result, finite, positive};

/// How the circle's centre moves.
///
/// In TOML: `{ kind = "fixed", x, y }`, `{ kind = "orbit", x, y, radius, speed, start_angle }`
/// or `{ kind = "orbit_jumps", x, y, radius, step_angle, period, start_angle }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum CenterMotion {
    /// A fixed centre.
    Fixed {
        /// x \[m\].
        x: f64,
        /// y \[m\].
        y: f64,
    },
    /// Continuous motion on a circle (the paper's moving-centre task).
    Orbit {
        /// Orbit centre x \[m\].
        x: f64,
        /// Orbit centre y \[m\].
        y: f64,
        /// Orbit radius \[m\].
        radius: f64,
        /// Speed along the orbit [m/s]; negative is clockwise.
        speed: f64,
        /// Angle of the centre on the orbit at t = 0 \[rad\].
        start_angle: f64,
    },
    /// Jumps along a circle, as the authors' code moves the centre.
    OrbitJumps {
        /// Orbit centre x \[m\].
        x: f64,
        /// Orbit centre y \[m\].
        y: f64,
        /// Orbit radius \[m\].
        radius: f64,
        /// Angle of each jump \[rad\]; negative is clockwise.
        step_angle: f64,
        /// Time between jumps \[s\].
        period: f64,
        /// Angle of the centre on the orbit at t = 0 \[rad\].
        start_angle: f64,
    },
}

impl CenterMotion {
    /// The centre \[m\] and its velocity [m/s] at time `t` \[s\]. A jumping centre has zero
    /// velocity between jumps.
    #[must_use]
    pub fn at(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        match *self {
            Self::Fixed { x, y } => ([x, y], [0.0, 0.0]),
            Self::Orbit {
                x,
                y,
                radius,
                speed,
                start_angle,
            } => {
                let rate = speed / radius;
                let (s, c) = (start_angle + rate * t).sin_cos();
                (
                    [x + radius * c, y + radius * s],
                    [-radius * rate * s, radius * rate * c],
                )
            }
            Self::OrbitJumps {
                x,
                y,
                radius,
                step_angle,
                period,
                start_angle,
            } => {
                let jumps = (t / period).floor();
                let (s, c) = (start_angle + step_angle * jumps).sin_cos();
                ([x + radius * c, y + radius * s], [0.0, 0.0])
            }
        }
    }

    /// Whether the centre moves at all.
    #[must_use]
    pub fn moves(&self) -> bool {
        !matches!(self, Self::Fixed { .. })
    }

    /// Checks the orbit's radius and period (finite and > 0) and that every other value is
    /// finite.
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        let all_finite = |values: &[(&'static str, f64)]| {
            values
                .iter()
                .try_for_each(|&(name, value)| finite(name, value).map(|_| ()))
        };
        match *self {
            Self::Fixed { x, y } => all_finite(&[("x", x), ("y", y)]),
            Self::Orbit {
                x,
                y,
                radius,
                speed,
                start_angle,
            } => {
                positive("radius", radius)?;
                all_finite(&[
                    ("x", x),
                    ("y", y),
                    ("speed", speed),
                    ("start_angle", start_angle),
                ])
            }
            Self::OrbitJumps {
                x,
                y,
                radius,
                step_angle,
                period,
                start_angle,
            } => {
                positive("radius", radius)?;
                positive("period", period)?;
                all_finite(&[
                    ("x", x),
                    ("y", y),
                    ("step_angle", step_angle),
                    ("start_angle", start_angle),
                ])
            }
        }
    }
}

/// A circle of radius R0 about a centre that may move: the `[task]` table of scenario files
/// and of the car's configuration (scenarios/README.md).
///
/// In TOML: `radius = 10.0`, `direction = "clockwise"` (default counter-clockwise),
/// `center = { kind = "fixed", x = 0.0, y = 0.0 }`, `center_velocity_known = false`
/// (default true).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Circle {
    /// Expected radius R_exp = R0 = 1/κ0 \[m\], > 0.
    pub radius: f64,
    /// Which way to circle. Default counter-clockwise.
    #[serde(default)]
    pub direction: Direction,
    /// The centre and its motion.
    pub center: CenterMotion,
    /// Whether the controller is told the centre's velocity (a tracked second robot); the
    /// authors' controller was not. Default true.
    #[serde(default = "yes")]
    pub center_velocity_known: bool,
}

fn yes() -> bool {
    true
}

impl Default for Circle {
    /// R0 10 m (the authors' simulation tasks), counter-clockwise about a centre fixed at the
    /// origin, its (zero) velocity known.
    fn default() -> Self {
        Self {
            radius: 10.0,
            direction: Direction::CounterClockwise,
            center: CenterMotion::Fixed { x: 0.0, y: 0.0 },
            center_velocity_known: true,
        }
    }
}

impl Circle {
    /// Checks the radius (finite and > 0) and the centre's motion.
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] naming `radius`, or the centre's field under `center`
    /// (`center.period`).
    pub fn validate(&self) -> Result<()> {
        positive("radius", self.radius)?;
        self.center.validate().map_err(|e| e.within("center"))
    }

    /// The guidance at the task's time `t` \[s\].
    #[must_use]
    pub fn at(&self, t: f64) -> CircleGuidance {
        let (center, center_velocity) = self.center.at(t);
        CircleGuidance {
            center,
            center_velocity: self.center_velocity_known.then_some(center_velocity),
            radius: self.radius,
            direction: self.direction,
        }
    }
}

/// A circle's answer at one step: what the outer loop's bearing law runs on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleGuidance {
    /// Centre C \[m\], world frame.
    pub center: [f64; 2],
    /// The centre's velocity [m/s], when the controller is told it.
    pub center_velocity: Option<[f64; 2]>,
    /// Radius R0 \[m\], > 0.
    pub radius: f64,
    /// Which way to circle.
    pub direction: Direction,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Error;
    use std::f64::consts::PI;

    #[test]
    fn orbit_centre_moves_at_its_speed() {
        let orbit = CenterMotion::Orbit {
            x: 0.0,
            y: 0.0,
            radius: 15.0,
            speed: 0.131,
            start_angle: PI,
        };
        let (c0, v0) = orbit.at(0.0);
        assert!((c0[0] + 15.0).abs() < 1e-12 && c0[1].abs() < 1e-12);
        assert!((v0[0].hypot(v0[1]) - 0.131).abs() < 1e-12);
        let jumps = CenterMotion::OrbitJumps {
            x: 0.0,
            y: 0.0,
            radius: 15.0,
            step_angle: 5f64.to_radians(),
            period: 10.0,
            start_angle: 0.0,
        };
        assert_eq!(jumps.at(9.99).0, jumps.at(0.0).0);
        let (c, _) = jumps.at(10.0);
        assert!((c[0] - 15.0 * 5f64.to_radians().cos()).abs() < 1e-12);
    }

    #[test]
    fn the_guidance_tells_the_centre_velocity_only_when_known() {
        let orbit = CenterMotion::Orbit {
            x: 1.0,
            y: 2.0,
            radius: 15.0,
            speed: 0.131,
            start_angle: 0.0,
        };
        let known = Circle {
            center: orbit,
            direction: Direction::Clockwise,
            ..Circle::default()
        };
        let (center, velocity) = orbit.at(3.0);
        assert_eq!(
            known.at(3.0),
            CircleGuidance {
                center,
                center_velocity: Some(velocity),
                radius: 10.0,
                direction: Direction::Clockwise,
            }
        );
        let unknown = Circle {
            center_velocity_known: false,
            ..known
        };
        assert_eq!(unknown.at(3.0).center_velocity, None);
        assert_eq!(unknown.at(3.0).center, center);
    }

    #[test]
    fn validation_names_the_field() {
        let name = |circle: Circle| match circle.validate() {
            Err(Error::InvalidParameter { name, .. }) => name,
            other => panic!("expected an error, got {other:?}"),
        };
        assert!(Circle::default().validate().is_ok());
        assert_eq!(
            name(Circle {
                radius: -1.0,
                ..Circle::default()
            }),
            "radius"
        );
        let with = |center| Circle {
            center,
            ..Circle::default()
        };
        assert_eq!(
            name(with(CenterMotion::Fixed {
                x: f64::NAN,
                y: 0.0
            })),
            "center.x"
        );
        let jumps = CenterMotion::OrbitJumps {
            x: 0.0,
            y: 0.0,
            radius: 15.0,
            step_angle: 0.1,
            period: 0.0,
            start_angle: 0.0,
        };
        assert_eq!(name(with(jumps)), "center.period");
        let orbit = CenterMotion::Orbit {
            x: 0.0,
            y: 0.0,
            radius: 0.0,
            speed: 0.1,
            start_angle: 0.0,
        };
        // The orbit's radius, not the circle's.
        assert_eq!(name(with(orbit)), "center.radius");
    }

    #[test]
    fn toml_defaults_the_direction_and_the_velocity_and_rejects_unknown_keys() {
        let circle: Circle =
            toml::from_str("radius = 1.2\ncenter = { kind = \"fixed\", x = 1.0, y = 2.0 }\n")
                .expect("parses");
        assert_eq!(
            circle,
            Circle {
                radius: 1.2,
                center: CenterMotion::Fixed { x: 1.0, y: 2.0 },
                ..Circle::default()
            }
        );
        assert!(
            toml::from_str::<Circle>(
                "radius = 1.2\nradiuss = 1.0\ncenter = { kind = \"fixed\", x = 1.0, y = 2.0 }\n"
            )
            .is_err()
        );
    }
}
