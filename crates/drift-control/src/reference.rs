//! The task as the controller's input: a reference that the outer loop asks, once per step,
//! what to steer by (paper §III-C, spec §6).
//!
//! A [`Reference`] is validated once and owned by the [`DriftController`](crate::DriftController),
//! the same in simulation and on the car. It states its nominal curvature κ0
//! ([`Reference::nominal_curvature`]), around which the feedforward table is built, and at
//! every step [`Reference::at`] turns the task's time t \[s\] and the state estimate into a
//! [`Guidance`]: what the outer loop needs at that instant. The inner loop sees only the outer
//! loop's κ_ref and the guidance's [`Direction`].
//!
//! The first kind is a [`Circle`] about a fixed, orbiting or jumping centre
//! ([`CenterMotion`]); its guidance is the centre, its velocity (when known), the radius and the
//! direction ([`CircleGuidance`]), on which the outer loop runs its bearing law.
//!
//! The second kind is a [`PathTask`]: a [`Path`] of arcs, straights and clothoids (a
//! figure-eight among them), whose `at` projects the estimated position onto the path (keeping
//! its own progress in a [`PathTracker`], which the controller's ownership allows) and answers
//! in path coordinates ([`PathGuidance`]): the foot, arc length, lateral and heading error, the
//! path's signed curvature there, the drift direction and the sideslip scale. The direction is
//! part of each step's answer, not of the reference, because it changes along a figure-eight;
//! the controller mirrors its loops by the answer's direction at every step. A path's
//! [`Reference::nominal_curvature`] is its largest |κ|.

mod circle;
mod path;

pub use circle::{CenterMotion, Circle, CircleGuidance};
pub use path::{DEFAULT_SIDESLIP_RAMP, Path, PathTracker, Pose, Projection, Segment};

use drift_model::{VehicleState, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::error::Result;

/// Which way the car turns: the sign of the path's curvature.
///
/// In TOML: `direction = "counter_clockwise"` or `direction = "clockwise"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Counter-clockwise (κ_ref > 0, β < 0), the paper's case.
    #[default]
    CounterClockwise,
    /// Clockwise (κ_ref < 0): every sign mirrored.
    Clockwise,
}

impl Direction {
    /// +1 for counter-clockwise, −1 for clockwise [-].
    #[must_use]
    pub fn sign(self) -> f64 {
        match self {
            Self::CounterClockwise => 1.0,
            Self::Clockwise => -1.0,
        }
    }
}

/// The task the controller follows.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// A circle about a fixed or moving centre.
    Circle(Circle),
    /// A path, and where the car is on it.
    Path(PathTask),
}

/// A path as a task: the path and the tracker of the car's progress along it.
///
/// Both are private: the tracker's piece and laps belong to this path, so the path cannot be
/// swapped under it. Another path is another task (`Reference::from(path)`).
#[derive(Debug, Clone, PartialEq)]
pub struct PathTask {
    /// The path.
    path: Path,
    /// Where the car was last projected.
    tracker: PathTracker,
}

impl PathTask {
    /// The path.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl From<Path> for Reference {
    fn from(path: Path) -> Self {
        Self::Path(PathTask {
            path,
            tracker: PathTracker::default(),
        })
    }
}

/// The loops are scheduled at no less than this fraction of a path's nominal curvature [-]:
/// on a straight and through a clothoid's zero there is no drift to scale them by, and a
/// quarter is the feedforward table's lower end at its default span.
const SCHEDULE_FLOOR: f64 = 0.25;

impl From<Circle> for Reference {
    fn from(circle: Circle) -> Self {
        Self::Circle(circle)
    }
}

impl Default for Reference {
    /// [`Circle::default`]: R 10 m counter-clockwise about the origin.
    fn default() -> Self {
        Self::Circle(Circle::default())
    }
}

impl Reference {
    /// Checks every value.
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        match self {
            Self::Circle(circle) => circle.validate(),
            // A path is validated when it is built.
            Self::Path(_) => Ok(()),
        }
    }

    /// The nominal curvature κ0 [1/m], unsigned and > 0 once validated: the curvature the
    /// drift is built around. The feedforward table spans κ0/span … κ0·span, and
    /// [`FeedforwardCurvature::Nominal`](crate::FeedforwardCurvature::Nominal) reads it at κ0.
    /// For a circle 1/R0, for a path its largest |κ|.
    #[must_use]
    pub fn nominal_curvature(&self) -> f64 {
        match self {
            Self::Circle(circle) => 1.0 / circle.radius,
            Self::Path(task) => task.path.nominal_curvature(),
        }
    }

    /// What the outer loop steers by at the task's time `t` \[s\] (from the task's start) for a
    /// car in `state` (the estimate, world frame). Infallible and allocation-free. A circle's
    /// guidance depends on `t` only; a path's on the state (projected from the last
    /// projection on).
    #[must_use]
    pub fn at(&mut self, t: f64, state: &VehicleState) -> Guidance {
        match self {
            Self::Circle(circle) => Guidance::Circle(circle.at(t)),
            Self::Path(task) => {
                let projection = task.tracker.project(&task.path, [state.x, state.y]);
                let heading_error = if state.speed() > 0.0 {
                    wrap_angle(state.vy.atan2(state.vx) - projection.heading)
                } else {
                    0.0
                };
                Guidance::Path(PathGuidance {
                    projection,
                    heading_error,
                    nominal_curvature: task.path.nominal_curvature(),
                })
            }
        }
    }
}

/// What the outer loop needs at one step, as the [`Reference`] states it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Guidance {
    /// Circle a centre: the bearing law on p − C (and the centre's velocity).
    Circle(CircleGuidance),
    /// Follow a path: the law on the lateral and heading errors.
    Path(PathGuidance),
}

/// A path's answer at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathGuidance {
    /// The car's projection onto the path.
    pub projection: Projection,
    /// The course (the velocity's direction) less the path's heading \[rad\], wrapped; 0 at
    /// rest.
    pub heading_error: f64,
    /// The path's nominal curvature [1/m].
    pub nominal_curvature: f64,
}

impl Guidance {
    /// Which way the car is to turn at this step.
    #[must_use]
    pub fn direction(&self) -> Direction {
        match self {
            Self::Circle(circle) => circle.direction,
            Self::Path(path) => path.projection.direction,
        }
    }

    /// The fraction of the drift's sideslip the loops are to hold here [-], in [0, 1]: 1 on a
    /// circle, a path's sideslip profile on a path.
    #[must_use]
    pub fn sideslip_scale(&self) -> f64 {
        match self {
            Self::Circle(_) => 1.0,
            Self::Path(path) => path.projection.sideslip_scale,
        }
    }

    /// The magnitude of the curvature the drift is to hold at this step [1/m], before the
    /// outer loop's correction: the loops' gains are scheduled on it. For a circle 1/R; for
    /// a path |κ| at the projection, at least a quarter of the path's nominal curvature.
    #[must_use]
    pub fn curvature(&self) -> f64 {
        match self {
            Self::Circle(circle) => 1.0 / circle.radius,
            Self::Path(path) => path
                .projection
                .curvature
                .abs()
                .max(SCHEDULE_FLOOR * path.nominal_curvature),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_circle_states_its_curvature_and_answers_with_its_direction() {
        let circle = Circle {
            radius: 4.0,
            direction: Direction::Clockwise,
            ..Circle::default()
        };
        let mut reference = Reference::from(circle);
        assert_eq!(reference.nominal_curvature(), 0.25);
        let guidance = reference.at(2.0, &VehicleState::default());
        assert_eq!(guidance, Guidance::Circle(circle.at(2.0)));
        assert_eq!(guidance.direction(), Direction::Clockwise);
        assert_eq!(Direction::Clockwise.sign(), -1.0);
        assert_eq!(Direction::CounterClockwise.sign(), 1.0);
        assert!(Reference::default().validate().is_ok());
        let flat = Reference::from(Circle {
            radius: 0.0,
            ..circle
        });
        assert!(flat.validate().is_err());
    }
}
