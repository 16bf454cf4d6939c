//! The `[task]` table: a circle (the default kind), a figure-eight or a path of segments.
//!
//! One table for every kind, as `[actuators]` is: each key belongs to some kinds, and a key of
//! another kind is an error that names it, so a typo is never ignored.

use drift_control::reference::{
    CenterMotion, Circle, DEFAULT_SIDESLIP_RAMP, Direction, Path, Pose, Reference, Segment,
};
use serde::{Deserialize, Serialize};

/// The kinds of task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// A circle about a fixed or moving centre: `radius`, `direction`, `center`,
    /// `center_velocity_known`.
    #[default]
    Circle,
    /// Two tangent circles driven in turn from their crossing: `start` (the crossing and the
    /// heading there), `radius`, `second_radius` (default `radius`), `direction` (the first
    /// circle's), `sideslip_ramp`.
    FigureEight,
    /// Segments from a start pose: `start`, `segments`, `closed`, `sideslip_ramp`.
    Path,
}

impl TaskKind {
    fn name(self) -> &'static str {
        match self {
            Self::Circle => "circle",
            Self::FigureEight => "figure_eight",
            Self::Path => "path",
        }
    }
}

/// What the car must do: the `[task]` table (scenarios/README.md). It becomes the controller's
/// [`Reference`] ([`Task::reference`]).
///
/// In TOML, a circle: `radius = 10.0`, `direction = "clockwise"` (default counter-clockwise),
/// `center = { kind = "fixed", x = 0.0, y = 0.0 }`, `center_velocity_known = false` (default
/// true). A figure-eight: `kind = "figure_eight"`, `radius = 10.0`, `start = { x = 0.0, y = 0.0,
/// heading = 0.0 }`. A path: `kind = "path"`, `start`, `segments = [{ kind = "arc", radius = 5.0,
/// angle = 3.1416 }, …]`, `closed = true`. Paths and figure-eights take `sideslip_ramp`, the
/// turning \[rad\] over which the drift's sideslip passes through zero between turns (default
/// π/2, a quarter turn), and `lateral_limit` \[m\], the lateral error past which a run counts as
/// a spin-out (default: none).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// The kind. Default `"circle"`.
    #[serde(default)]
    pub kind: TaskKind,
    /// Circle: R0 \[m\]; figure-eight: the first circle's radius \[m\].
    pub radius: Option<f64>,
    /// Figure-eight: the second circle's radius \[m\]. Default `radius`.
    pub second_radius: Option<f64>,
    /// Circle: which way to circle; figure-eight: the first circle's. Default
    /// counter-clockwise.
    pub direction: Option<Direction>,
    /// Circle: the centre and its motion.
    pub center: Option<CenterMotion>,
    /// Circle: whether the controller is told the centre's velocity. Default true.
    pub center_velocity_known: Option<bool>,
    /// Figure-eight: the crossing; path: the start.
    pub start: Option<Pose>,
    /// Path: the segments, in order.
    pub segments: Option<Vec<Segment>>,
    /// Path: whether it ends where it starts (and is driven in laps). Default false.
    pub closed: Option<bool>,
    /// Figure-eight and path: the sideslip's passage through zero \[rad\] of turning.
    pub sideslip_ramp: Option<f64>,
    /// Figure-eight and path: the lateral error of a spin-out \[m\], > 0.
    pub lateral_limit: Option<f64>,
}

/// Why a `[task]` table is not a task.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskError {
    /// A value the reference rejects (its name relative to `task`).
    Invalid(drift_control::Error),
    /// A key that is missing or does not apply to the kind: the key (relative to `task`) and
    /// the message.
    Key(&'static str, String),
}

impl From<drift_control::Error> for TaskError {
    fn from(e: drift_control::Error) -> Self {
        Self::Invalid(e)
    }
}

impl Task {
    /// The keys set, by name, with the kinds each applies to.
    fn keys(&self) -> [(&'static str, bool, &'static [TaskKind]); 10] {
        use TaskKind::{Circle, FigureEight, Path};
        [
            ("radius", self.radius.is_some(), &[Circle, FigureEight]),
            (
                "second_radius",
                self.second_radius.is_some(),
                &[FigureEight],
            ),
            (
                "direction",
                self.direction.is_some(),
                &[Circle, FigureEight],
            ),
            ("center", self.center.is_some(), &[Circle]),
            (
                "center_velocity_known",
                self.center_velocity_known.is_some(),
                &[Circle],
            ),
            ("start", self.start.is_some(), &[FigureEight, Path]),
            ("segments", self.segments.is_some(), &[Path]),
            ("closed", self.closed.is_some(), &[Path]),
            (
                "sideslip_ramp",
                self.sideslip_ramp.is_some(),
                &[FigureEight, Path],
            ),
            (
                "lateral_limit",
                self.lateral_limit.is_some(),
                &[FigureEight, Path],
            ),
        ]
    }

    /// The task as the controller's reference: every key checked against the kind, every
    /// value against the reference's rules (a path is sampled here).
    ///
    /// # Errors
    /// [`TaskError::Key`] for a missing key or one of another kind; [`TaskError::Invalid`]
    /// for a value out of range (`radius`, `segments.1.angle`, `closed` for a path that does
    /// not close, `lateral_limit`).
    pub fn reference(&self) -> Result<Reference, TaskError> {
        let kind = self.kind;
        for (key, set, kinds) in self.keys() {
            if set && !kinds.contains(&kind) {
                return Err(TaskError::Key(
                    key,
                    format!(
                        "`task.{key}` does not apply to kind = \"{}\": remove it, or set the kind \
                         it belongs to",
                        kind.name()
                    ),
                ));
            }
        }
        let missing = |key: &'static str| {
            TaskError::Key(
                key,
                format!(
                    "`task.{key}` is missing: kind = \"{}\" needs it",
                    kind.name()
                ),
            )
        };
        if let Some(limit) = self.lateral_limit
            && !(limit.is_finite() && limit > 0.0)
        {
            return Err(TaskError::Invalid(drift_control::Error::InvalidParameter {
                name: "lateral_limit".into(),
                value: limit,
                reason: "must be finite and > 0",
            }));
        }
        let ramp = self.sideslip_ramp.unwrap_or(DEFAULT_SIDESLIP_RAMP);
        let start = || self.start.ok_or_else(|| missing("start"));
        Ok(match kind {
            TaskKind::Circle => {
                let circle = Circle {
                    radius: self.radius.ok_or_else(|| missing("radius"))?,
                    direction: self.direction.unwrap_or_default(),
                    center: self.center.ok_or_else(|| missing("center"))?,
                    center_velocity_known: self.center_velocity_known.unwrap_or(true),
                };
                circle.validate()?;
                Reference::from(circle)
            }
            TaskKind::FigureEight => {
                let radius = self.radius.ok_or_else(|| missing("radius"))?;
                Reference::from(Path::figure_eight(
                    start()?,
                    radius,
                    self.second_radius.unwrap_or(radius),
                    self.direction.unwrap_or_default(),
                    ramp,
                )?)
            }
            TaskKind::Path => Reference::from(Path::new(
                start()?,
                self.segments.clone().ok_or_else(|| missing("segments"))?,
                self.closed.unwrap_or(false),
                ramp,
            )?),
        })
    }

    /// The task of a circle.
    #[must_use]
    pub fn circle(circle: &Circle) -> Self {
        Self {
            radius: Some(circle.radius),
            direction: Some(circle.direction),
            center: Some(circle.center),
            center_velocity_known: Some(circle.center_velocity_known),
            ..Self::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(text: &str) -> Task {
        toml::from_str(text).expect("parses")
    }

    #[test]
    fn a_circle_needs_no_kind_and_keeps_its_defaults() {
        let t = task("radius = 4.0\ncenter = { kind = \"fixed\", x = 1.0, y = 2.0 }\n");
        let reference = t.reference().unwrap();
        assert_eq!(
            reference,
            Reference::from(Circle {
                radius: 4.0,
                center: CenterMotion::Fixed { x: 1.0, y: 2.0 },
                ..Circle::default()
            })
        );
        assert_eq!(
            Task::circle(&Circle::default()).reference().unwrap(),
            Reference::default()
        );
    }

    #[test]
    fn keys_of_another_kind_and_missing_keys_are_named() {
        let err =
            task("radius = 4.0\ncenter = { kind = \"fixed\", x = 1.0, y = 2.0 }\nclosed = true\n")
                .reference()
                .unwrap_err();
        assert!(
            matches!(&err, TaskError::Key("closed", m) if m.contains("kind = \"circle\"")),
            "{err:?}"
        );
        let err = task("kind = \"figure_eight\"\nradius = 4.0\n")
            .reference()
            .unwrap_err();
        assert!(matches!(err, TaskError::Key("start", _)), "{err:?}");
        let err = task("kind = \"path\"\nstart = { x = 0.0, y = 0.0 }\n")
            .reference()
            .unwrap_err();
        assert!(matches!(err, TaskError::Key("segments", _)), "{err:?}");
        let err = task(
            "kind = \"figure_eight\"\nradius = 4.0\nstart = { x = 0.0, y = 0.0 }\nlateral_limit = -1.0\n",
        )
        .reference()
        .unwrap_err();
        assert!(
            matches!(&err, TaskError::Invalid(drift_control::Error::InvalidParameter { name, .. }) if name == "lateral_limit"),
            "{err:?}"
        );
    }

    #[test]
    fn a_path_of_arcs_closes_or_says_why_not() {
        let closed = "kind = \"path\"\nstart = { x = 0.0, y = 0.0, heading = 0.0 }\nclosed = true\n\
                      segments = [{ kind = \"arc\", radius = 2.0, angle = 3.141592653589793 }, \
                      { kind = \"straight\", length = 1.0 }]\n";
        let err = task(closed).reference().unwrap_err();
        assert!(
            matches!(&err, TaskError::Invalid(drift_control::Error::InvalidParameter { name, .. }) if name == "closed"),
            "{err:?}"
        );
        let eight = task(
            "kind = \"figure_eight\"\nradius = 4.0\nsecond_radius = 3.0\nstart = { x = 0.0, y = 0.0 }\n",
        );
        match eight.reference().unwrap() {
            Reference::Path(p) => {
                assert!((p.path().length() - 14.0 * std::f64::consts::PI).abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
    }
}
