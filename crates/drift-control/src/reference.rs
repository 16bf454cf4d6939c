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
//! **Paths** (arcs, straights and clothoids; a figure-eight) are meant to plug in as a second
//! variant of [`Reference`] whose `at` projects the estimated position onto the path (keeping
//! its own progress, which the controller's ownership allows) and answers with a second variant
//! of [`Guidance`] in path coordinates: arc length s \[m\], cross-track error e \[m\], heading
//! error \[rad\], the path's signed curvature at s [1/m] and the drift direction there. The
//! direction is part of each step's answer, not of the reference, because it changes along a
//! figure-eight; the controller mirrors its loops by the answer's direction at every step.
//! Its [`Reference::nominal_curvature`] is the curvature its drifts are built around (for a
//! figure-eight of two circles, 1/R of its lobes).

mod circle;

pub use circle::{CenterMotion, Circle, CircleGuidance};

use drift_model::VehicleState;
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
}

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
        }
    }

    /// The nominal curvature κ0 [1/m], unsigned and > 0 once validated: the curvature the
    /// drift is built around. The feedforward table spans κ0/span … κ0·span, and
    /// [`FeedforwardCurvature::Nominal`](crate::FeedforwardCurvature::Nominal) reads it at κ0.
    /// For a circle 1/R0.
    #[must_use]
    pub fn nominal_curvature(&self) -> f64 {
        match self {
            Self::Circle(circle) => 1.0 / circle.radius,
        }
    }

    /// What the outer loop steers by at the task's time `t` \[s\] (from the task's start) for a
    /// car in `state` (the estimate, world frame). Infallible and allocation-free. A circle's
    /// guidance depends on `t` only; a path's will depend on the state.
    #[must_use]
    pub fn at(&self, t: f64, state: &VehicleState) -> Guidance {
        let _ = state;
        match self {
            Self::Circle(circle) => Guidance::Circle(circle.at(t)),
        }
    }
}

/// What the outer loop needs at one step, as the [`Reference`] states it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Guidance {
    /// Circle a centre: the bearing law on p − C (and the centre's velocity).
    Circle(CircleGuidance),
}

impl Guidance {
    /// Which way the car is to turn at this step.
    #[must_use]
    pub fn direction(&self) -> Direction {
        match self {
            Self::Circle(circle) => circle.direction,
        }
    }

    /// The magnitude of the curvature the drift is to hold at this step [1/m], before the
    /// outer loop's correction: the loops' gains are scheduled on it. For a circle 1/R.
    #[must_use]
    pub fn curvature(&self) -> f64 {
        match self {
            Self::Circle(circle) => 1.0 / circle.radius,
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
        let reference = Reference::from(circle);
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
