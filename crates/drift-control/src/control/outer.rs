//! The outer (centre) loop: from the car's position and velocity and the reference's
//! [`Guidance`] (for a circle: its centre, the centre's velocity, the radius and the direction)
//! to the target path curvature κ_ref of the inner loop (paper §III-C, spec §6 and §9).
//!
//! Signed curvature: κ > 0 turns counter-clockwise (left). The bearing angle of a
//! counter-clockwise task is
//!
//! ```text
//! φ = atan2(ẏ, ẋ) − atan2(y − C_y, x − C_x)        (wrapped to (−π, π]; the target is φ = π/2)
//! ```
//!
//! A clockwise task mirrors every sign: φ is measured in the mirror image (φ → −φ), where the
//! task is counter-clockwise, and κ_ref is negated. Both laws depend on φ only through cos φ, so
//! the mirror only flips the sign of κ_ref; [`OuterOutput::phi`] is reported in the mirrored
//! (task) frame, where the target is +π/2 in both directions.
//!
//! **Lyapunov property** (spec §6). With a perfect inner loop (path curvature κ = κ_ref) and
//! speed v > 0, d = |p − C| and φ obey ḋ = v cos φ, φ̇ = v(κ − sin φ/d), and
//! V = ½(d − 1/κ0)² + (d/κ0)(1 − sin φ) has V̇ = v d cos φ (1 − κ/κ0). Both laws make
//! 1 − κ/κ0 of the opposite sign to cos φ, so V̇ ≤ 0 with equality only at cos φ = 0, and
//! LaSalle gives global convergence to (φ, d) = (π/2, 1/κ0). (For the paper's law
//! V̇ = −v γ d cos² φ; the paper drops the factor d.) Clamping κ_ref to
//! [ratio_min·κ0, ratio_max·κ0] with ratio_min < 1 < ratio_max keeps that sign, so the clamp
//! does not break the property; `validate` enforces those bounds.

use serde::{Deserialize, Serialize};

use drift_model::wrap_angle;

use crate::error::{Error, Result, positive};
use crate::reference::{CircleGuidance, Guidance, PathGuidance};

/// The control law that turns the bearing angle φ and distance d into a target curvature.
///
/// In TOML: `law = { kind = "paper_curvature", gain = 1.2 }` or
/// `law = { kind = "authors_radius", gain = 0.5 }` (`gain` may be omitted: the defaults below).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum OuterLaw {
    /// The paper's law: κ_ref = κ0 (1 + γ cos φ), κ0 = 1/R0.
    PaperCurvature {
        /// Curvature adjustment rate γ [-], > 0. Default 1.2.
        ///
        /// Linearised about the circle, e obeys ë + (Vγ/R0) ė + (V/R0)² e = 0, so the damping
        /// ratio is ζ = γ/2 (spec §9). The authors' gains correspond to ζ ≈ 0.17–0.25, which
        /// rings after every disturbance; γ 1.2 (ζ 0.6) is in the γ ≈ 1–1.5 band that spec §9
        /// found to remove most of it.
        #[serde(default = "default_paper_gain")]
        gain: f64,
    },
    /// The authors' code: a radius law,
    /// R_ref = R0 + g R0 tanh(d) cos(atan2(C_y − y, C_x − x) − atan2(ẏ, ẋ)), κ_ref = 1/R_ref.
    ///
    /// The angle is π − φ, so cos(…) = −cos φ and R_ref = R0 (1 − g tanh(d) cos φ): to first
    /// order in g this is the paper's law with γ = g tanh(d). d enters tanh in metres, as the
    /// authors wrote it.
    AuthorsRadius {
        /// Radius gain g [-], in (0, 1) so that R_ref ≥ R0 (1 − g) > 0. Default 0.5 (the
        /// authors' fixed and moving centre tasks; they used 1/3 for varying friction).
        #[serde(default = "default_authors_gain")]
        gain: f64,
    },
}

fn default_paper_gain() -> f64 {
    1.2
}

fn default_authors_gain() -> f64 {
    0.5
}

impl Default for OuterLaw {
    fn default() -> Self {
        Self::PaperCurvature {
            gain: default_paper_gain(),
        }
    }
}

impl OuterLaw {
    /// Checks the gain: γ > 0 for the paper's law, g in (0, 1) for the authors' law.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `gain`.
    pub fn validate(&self) -> Result<()> {
        match *self {
            Self::PaperCurvature { gain } => positive("gain", gain).map(|_| ()),
            Self::AuthorsRadius { gain } => {
                if gain.is_finite() && gain > 0.0 && gain < 1.0 {
                    Ok(())
                } else {
                    Err(Error::InvalidParameter {
                        name: "gain".into(),
                        value: gain,
                        reason: "must be in (0, 1) so that the reference radius stays positive",
                    })
                }
            }
        }
    }

    /// The damping gain of the path law, 2ζ [-]: the paper's γ, whose circle law linearises to
    /// the same damping. `None` for the authors' radius law, which has no path form.
    #[must_use]
    pub fn path_gain(&self) -> Option<f64> {
        match *self {
            Self::PaperCurvature { gain } => Some(gain),
            Self::AuthorsRadius { .. } => None,
        }
    }

    /// The unclamped counter-clockwise target curvature [1/m] for bearing `phi` \[rad\] and
    /// distance `distance` \[m\] about a circle of curvature `kappa0` [1/m].
    fn curvature(&self, kappa0: f64, phi: f64, distance: f64) -> f64 {
        match *self {
            Self::PaperCurvature { gain } => kappa0 * (1.0 + gain * phi.cos()),
            // cos(atan2(C − p) − atan2(v)) = cos(π − φ) = −cos φ.
            Self::AuthorsRadius { gain } => kappa0 / (1.0 - gain * distance.tanh() * phi.cos()),
        }
    }
}

/// Parameters of the [`OuterLoop`]: the law's, not the task's (the radius and direction come
/// with each step's [`Guidance`] from the [`Reference`](crate::reference::Reference)).
///
/// In TOML every key is optional (omitted keys take the defaults); unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OuterParams {
    /// The control law. Default [`OuterLaw::PaperCurvature`] with γ 1.2.
    pub law: OuterLaw,
    /// Run the law in the centre's frame when the guidance tells the centre's velocity
    /// (spec §9). Default true: with a fixed centre (velocity `None` or
    /// zero) the result is exactly the plain law, so enabling it costs nothing.
    pub use_center_velocity: bool,
    /// Smallest |κ_ref| as a fraction of κ0 [-], in (0, 1). Default 0.25.
    pub min_curvature_ratio: f64,
    /// Largest |κ_ref| as a multiple of κ0 [-], > 1. Default 4.
    pub max_curvature_ratio: f64,
    /// Below this speed |v| the heading is undefined and the loop outputs ±κ0 [m/s], > 0.
    /// Default 0.05 (far below any drift speed, above the velocity noise of a car at rest).
    pub min_speed: f64,
}

impl Default for OuterParams {
    fn default() -> Self {
        Self {
            law: OuterLaw::default(),
            use_center_velocity: true,
            min_curvature_ratio: 0.25,
            max_curvature_ratio: 4.0,
            min_speed: 0.05,
        }
    }
}

impl OuterParams {
    /// Checks the law, the clamp ratios (0 < min < 1 < max) and the speed floor.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        self.law.validate()?;
        let min = self.min_curvature_ratio;
        if !(min.is_finite() && min > 0.0 && min < 1.0) {
            return Err(Error::InvalidParameter {
                name: "min_curvature_ratio".into(),
                value: min,
                reason: "must be in (0, 1)",
            });
        }
        let max = self.max_curvature_ratio;
        if !(max.is_finite() && max > 1.0) {
            return Err(Error::InvalidParameter {
                name: "max_curvature_ratio".into(),
                value: max,
                reason: "must be finite and > 1",
            });
        }
        positive("min_speed", self.min_speed)?;
        Ok(())
    }
}

/// How [`OuterLoop::update`] produced its output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OuterStatus {
    /// The law on p − C and v (a fixed centre, no centre velocity, or centre-frame mode off).
    Absolute,
    /// The law in the centre's frame, converted to an absolute path curvature.
    CenterFrame,
    /// The centre moves so fast along the car's heading (w · v̂ < ½ |v|) that the conversion
    /// is meaningless; the law ran on p − C and v instead.
    CenterTooFast,
    /// |v| below `min_speed`: no heading, κ_ref = ±κ0.
    TooSlow,
    /// The car is on the centre (d < 10⁻⁹ R0): no bearing, κ_ref = ±κ0.
    AtCenter,
    /// A non-finite position, velocity or centre: κ_ref = ±κ0 (on a path, its curvature).
    InvalidInput,
    /// The path law on the lateral and heading errors.
    Path,
}

/// The result of one [`OuterLoop::update`]: the command and its telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OuterOutput {
    /// Target path curvature κ_ref [1/m], signed (κ > 0 counter-clockwise), clamped to
    /// [min, max]·κ0 in magnitude, with the task's sign. Always finite.
    pub kappa_ref: f64,
    /// The matching radius 1/|κ_ref| \[m\].
    pub radius_ref: f64,
    /// Bearing angle φ in the task frame \[rad\], in (−π, π]; the target is +π/2. The relative
    /// bearing φ_rel in [`OuterStatus::CenterFrame`]. On a path the heading error θ (course
    /// less the path's heading; the target is 0). NaN only for non-finite inputs.
    pub phi: f64,
    /// Distance d = |p − C| \[m\]; on a path the lateral error e (> 0 left of it). NaN only
    /// for non-finite inputs.
    pub distance: f64,
    /// Which branch produced the output.
    pub status: OuterStatus,
    /// The world-frame curvature of a car on the task circle with the car's velocity, signed
    /// [1/m]: ±κ0 about a fixed centre, κ0 times the centre frame's conversion factor about a
    /// moving one. It varies only with the reference (not with the car's distance or
    /// bearing), so its rate is what a feedforward can anticipate. On a path, its curvature
    /// at the projection.
    pub kappa_nominal: f64,
}

/// Smallest 1 − κ_p e, the path's along-track speed factor, of the path law [-]: the law's
/// curvature term κ_p cos θ / (1 − κ_p e) stays bounded when the car is near the centre of
/// the path's curvature (e → 1/κ_p).
const MIN_ALONG_TRACK: f64 = 0.1;
/// The path law's steepest approach to the path from far away, θ_max \[rad\].
const MAX_APPROACH: f64 = std::f64::consts::FRAC_PI_4;

/// Smallest distance to the centre, relative to R0, at which the bearing is defined [-].
const AT_CENTER_RATIO: f64 = 1e-9;
/// Smallest forward relative speed w · v̂ for the centre-frame conversion, relative to |v| [-].
const MIN_FORWARD_RATIO: f64 = 0.5;

/// The outer loop. Stateless: [`update`](Self::update) takes `&self`, is infallible, does not
/// allocate, and returns a finite κ_ref for every input.
///
/// **Centre frame** (spec §9). Given the centre's velocity v_C, the law runs on r = p − C and
/// w = v − v_C: φ_rel = ∠w − ∠r and κ_rel = law(φ_rel, |r|) is the curvature the path *relative
/// to the centre* should have. For a car that holds its speed (acceleration ⊥ v) the relative
/// path has curvature κ_rel exactly when the absolute path curvature is
///
/// ```text
/// κ_ref = κ_rel |w|³ / (|v|² (w · v̂)) = κ_rel |w|³ / (|v| (w · v))
/// ```
///
/// which is 1 for a fixed centre. A car whose speed also varies (as it must to stay exactly on
/// a circle about a moving centre) needs κ_rel |w| (w · v)/|v|³ instead: the two differ by the
/// factor (ŵ · v̂)² ≥ 1 − (v_C/|w|)², at most 0.15 % for the spec's moving task
/// (v_C 0.131 m/s, |w| 3.45 m/s). The tests show that the spec's form is the one that keeps the
/// relative Lyapunov function decreasing for a constant-speed car. The conversion is
/// used only while w · v̂ ≥ ½ |v|; otherwise ([`OuterStatus::CenterTooFast`]) the law runs in
/// the absolute frame.
///
/// ```
/// use drift_control::control::outer::{OuterLoop, OuterParams};
/// use drift_control::reference::{CircleGuidance, Direction, Guidance};
/// let outer = OuterLoop::new(OuterParams::default())?; // paper's law, γ 1.2
/// let circle = Guidance::Circle(CircleGuidance {
///     center: [0.0, 0.0],
///     center_velocity: None,
///     radius: 10.0,
///     direction: Direction::CounterClockwise,
/// });
/// // On the circle, moving counter-clockwise along it: φ = π/2, κ_ref = κ0.
/// let on = outer.update([10.0, 0.0], [0.0, 3.45], &circle);
/// assert!((on.kappa_ref - 0.1).abs() < 1e-12);
/// // Heading straight out (φ = 0): turn harder, κ0 (1 + γ).
/// let out = outer.update([10.0, 0.0], [3.45, 0.0], &circle);
/// assert!((out.kappa_ref - 0.22).abs() < 1e-12);
/// # Ok::<(), drift_control::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct OuterLoop {
    params: OuterParams,
}

impl OuterLoop {
    /// The loop with the given law parameters.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] from [`OuterParams::validate`].
    pub fn new(params: OuterParams) -> Result<Self> {
        params.validate()?;
        Ok(Self { params })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &OuterParams {
        &self.params
    }

    /// The target curvature for the car at `position` \[m\] with world-frame `velocity` [m/s],
    /// following `guidance` (a validated reference's answer for this step).
    #[must_use]
    pub fn update(
        &self,
        position: [f64; 2],
        velocity: [f64; 2],
        guidance: &Guidance,
    ) -> OuterOutput {
        match guidance {
            Guidance::Circle(circle) => self.circle(position, velocity, circle),
            Guidance::Path(path) => self.path(velocity, path, guidance.curvature()),
        }
    }

    /// The path law on the lateral error e \[m\] and the heading error θ \[rad\] at the
    /// projection, where the path's curvature is κ_p [1/m], the loops scheduled at κ_s [1/m]
    /// (`schedule`):
    ///
    /// ```text
    /// κ_ref = κ_p cos θ / (1 − κ_p e) − f(e) − γ κ_s sin θ      (|κ_ref| ≤ ratio_max·κ_s)
    /// f(e) = a κ_s tanh(κ_s e / a),  a = γ sin θ_max
    /// ```
    ///
    /// f is κ_s² e near the path and saturates at a κ_s far from it, where the car then heads
    /// for the path at θ_max (45°) instead of circling: with a linear term, past
    /// |κ_s e| = γ no heading balances it.
    ///
    /// **Lyapunov property.** With κ the car's course curvature and speed v > 0, the path
    /// coordinates obey ė = v sin θ and θ̇ = v (κ − κ_p cos θ / (1 − κ_p e)). For
    /// V = ∫₀ᵉ f + 1 − cos θ (radially unbounded in e), V̇ = v sin θ (f(e) + κ − κ_p cos θ /
    /// (1 − κ_p e)), and the law (with a perfect inner loop, κ = κ_ref) makes
    /// V̇ = −γ κ_s v sin² θ ≤ 0. On the set sin θ = 0, θ̇ = −v f(e) vanishes only at e = 0, so
    /// LaSalle gives e → 0 and θ → 0 (θ = π, driving the path backwards, is a saddle), within
    /// the tube |κ_p e| < 1 − 0.1 where the along-track factor is not floored and while the
    /// clamp is not active. Linearised on the path, ë + γ Ω ė + Ω² e = 0 with Ω = v κ_s: on a
    /// circle the natural frequency and the damping ratio γ/2 of the paper's bearing law.
    fn path(&self, velocity: [f64; 2], path: &PathGuidance, schedule: f64) -> OuterOutput {
        let projection = &path.projection;
        let (e, theta, kp) = (
            projection.lateral_error,
            path.heading_error,
            projection.curvature,
        );
        let speed = velocity[0].hypot(velocity[1]);
        let output = |kappa: f64, status| OuterOutput {
            kappa_ref: kappa,
            radius_ref: 1.0 / kappa.abs(),
            phi: theta,
            distance: e,
            status,
            kappa_nominal: kp,
        };
        if !(e.is_finite() && theta.is_finite() && speed.is_finite()) {
            return output(kp, OuterStatus::InvalidInput);
        }
        if speed < self.params.min_speed {
            return output(kp, OuterStatus::TooSlow);
        }
        // Validation of the controller keeps the authors' law off paths.
        let gamma = self.params.law.path_gain().unwrap_or(0.0);
        let along = (1.0 - kp * e).max(MIN_ALONG_TRACK);
        let a = gamma * MAX_APPROACH.sin();
        let pull = a * schedule * (schedule * e / a).tanh();
        let kappa = kp * theta.cos() / along - pull - gamma * schedule * theta.sin();
        let limit = self.params.max_curvature_ratio * schedule;
        output(kappa.clamp(-limit, limit), OuterStatus::Path)
    }

    /// The bearing law about `circle`'s centre C \[m\] of radius R0 = 1/κ0 \[m\], which moves at
    /// its `center_velocity` [m/s] if known.
    ///
    /// The centre's velocity is used only with `use_center_velocity`; `None`, zero or
    /// non-finite mean a fixed centre and give exactly the plain law. Fallbacks, all finite: |v|
    /// below `min_speed` ([`OuterStatus::TooSlow`]), p = C ([`OuterStatus::AtCenter`]) and
    /// non-finite inputs ([`OuterStatus::InvalidInput`]) give κ_ref = ±κ0, the curvature of the
    /// task circle; see [`OuterStatus`] for the rest.
    fn circle(
        &self,
        position: [f64; 2],
        velocity: [f64; 2],
        circle: &CircleGuidance,
    ) -> OuterOutput {
        let CircleGuidance {
            center,
            center_velocity,
            radius,
            direction,
        } = *circle;
        let kappa0 = 1.0 / radius;
        let sign = direction.sign();
        let r = [position[0] - center[0], position[1] - center[1]];
        let distance = r[0].hypot(r[1]);
        let speed = velocity[0].hypot(velocity[1]);
        let bearing = |v: [f64; 2]| wrap_angle(sign * (v[1].atan2(v[0]) - r[1].atan2(r[0])));
        let phi = bearing(velocity);
        let nominal = |phi: f64, status| OuterOutput {
            kappa_ref: sign * kappa0,
            radius_ref: radius,
            phi,
            distance,
            status,
            kappa_nominal: sign * kappa0,
        };

        if !(distance.is_finite() && speed.is_finite()) {
            return nominal(phi, OuterStatus::InvalidInput);
        }
        if speed < self.params.min_speed {
            return nominal(phi, OuterStatus::TooSlow);
        }
        if distance < AT_CENTER_RATIO * radius {
            return nominal(phi, OuterStatus::AtCenter);
        }

        let moving_center = center_velocity.filter(|vc| {
            self.params.use_center_velocity
                && vc[0].is_finite()
                && vc[1].is_finite()
                && (vc[0] != 0.0 || vc[1] != 0.0)
        });
        let (kappa, phi, status, factor) = match moving_center {
            None => (
                self.params.law.curvature(kappa0, phi, distance),
                phi,
                OuterStatus::Absolute,
                1.0,
            ),
            Some(vc) => {
                let w = [velocity[0] - vc[0], velocity[1] - vc[1]];
                let w_dot_v = w[0] * velocity[0] + w[1] * velocity[1];
                if w_dot_v < MIN_FORWARD_RATIO * speed * speed {
                    (
                        self.params.law.curvature(kappa0, phi, distance),
                        phi,
                        OuterStatus::CenterTooFast,
                        1.0,
                    )
                } else {
                    let phi_rel = bearing(w);
                    let kappa_rel = self.params.law.curvature(kappa0, phi_rel, distance);
                    let w_norm = w[0].hypot(w[1]);
                    let factor = w_norm * w_norm * w_norm / (speed * w_dot_v);
                    (
                        kappa_rel * factor,
                        phi_rel,
                        OuterStatus::CenterFrame,
                        factor,
                    )
                }
            }
        };
        let magnitude = kappa.clamp(
            self.params.min_curvature_ratio * kappa0,
            self.params.max_curvature_ratio * kappa0,
        );
        OuterOutput {
            kappa_ref: sign * magnitude,
            radius_ref: 1.0 / magnitude,
            phi,
            distance,
            status,
            kappa_nominal: sign * kappa0 * factor,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::Direction;
    use drift_model::Rk4;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, SQRT_2};

    /// A kinematic car at constant speed whose course curvature is the path law's κ_ref:
    /// its lateral error e, heading error θ and V = a² ln cosh(κ_s e / a) + 1 − cos θ at each
    /// step of 1 ms, from `p` heading `heading` at 4 m/s on `path`.
    fn follow(
        path: crate::reference::Path,
        p: [f64; 2],
        heading: f64,
        seconds: f64,
    ) -> Vec<(f64, f64, f64)> {
        let outer = OuterLoop::new(OuterParams::default()).unwrap();
        let gamma = outer.params.law.path_gain().unwrap();
        let a = gamma * MAX_APPROACH.sin();
        let mut reference = crate::reference::Reference::from(path);
        let (mut x, mut y, mut course, v, dt) = (p[0], p[1], heading, 4.0, 0.001);
        let mut out = Vec::new();
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a test's step count"
        )]
        for _ in 0..(seconds / dt) as usize {
            let state = drift_model::VehicleState {
                x,
                y,
                yaw: course,
                vx: v * course.cos(),
                vy: v * course.sin(),
                ..drift_model::VehicleState::default()
            };
            let guidance = reference.at(0.0, &state);
            let Guidance::Path(g) = guidance else {
                unreachable!()
            };
            let ks = guidance.curvature();
            let (e, theta) = (g.projection.lateral_error, g.heading_error);
            let lyapunov = a * a * (ks * e / a).cosh().ln() + 1.0 - theta.cos();
            out.push((e, theta, lyapunov));
            let kappa = outer
                .update([x, y], [state.vx, state.vy], &guidance)
                .kappa_ref;
            x += v * dt * (course + 0.5 * v * kappa * dt).cos();
            y += v * dt * (course + 0.5 * v * kappa * dt).sin();
            course += v * kappa * dt;
        }
        out
    }

    #[test]
    fn the_path_law_decreases_its_lyapunov_function_and_converges() {
        use crate::reference::{DEFAULT_SIDESLIP_RAMP, Path, Pose, Segment};
        // A circle of 10 m as a closed path, from 3 m outside heading 0.5 rad off the tangent
        // (inside the tube, the clamp inactive): V never rises and e, θ vanish.
        let circle = Path::new(
            Pose::default(),
            vec![Segment::Arc {
                radius: 10.0,
                angle: 2.0 * PI,
            }],
            true,
            DEFAULT_SIDESLIP_RAMP,
        )
        .unwrap();
        let run = follow(circle, [0.0, -3.0], 0.5, 60.0);
        for pair in run.windows(2) {
            assert!(pair[1].2 <= pair[0].2 + 1e-7, "{pair:?}");
        }
        let (e, theta, _) = *run.last().unwrap();
        assert!(e.abs() < 1e-3 && theta.abs() < 1e-3, "{e} {theta}");
        // From 40 m off a figure-eight (the saturated pull: a linear one would circle), the
        // car reaches the path and stays on it through the crossings, to the polyline's
        // resolution.
        let eight = Path::figure_eight(
            Pose::default(),
            10.0,
            10.0,
            Direction::CounterClockwise,
            DEFAULT_SIDESLIP_RAMP,
        )
        .unwrap();
        let run = follow(eight, [0.0, -40.0], 0.0, 120.0);
        let late = &run[run.len() - 20_000..];
        let worst = late.iter().map(|r| r.0.abs()).fold(0.0, f64::max);
        assert!(worst < 0.5, "{worst}");
    }

    /// The loop on a circle of radius `radius` \[m\] in `direction`.
    struct Task {
        outer: OuterLoop,
        radius: f64,
        direction: Direction,
    }

    impl Task {
        fn new(params: OuterParams, radius: f64, direction: Direction) -> Self {
            Self {
                outer: OuterLoop::new(params).unwrap(),
                radius,
                direction,
            }
        }

        fn params(&self) -> &OuterParams {
            self.outer.params()
        }

        /// The loop at `p` \[m\] with velocity `v` [m/s] about the centre `c` \[m\] moving at
        /// `vc` [m/s] if known.
        fn update(
            &self,
            p: [f64; 2],
            v: [f64; 2],
            c: [f64; 2],
            vc: Option<[f64; 2]>,
        ) -> OuterOutput {
            let circle = CircleGuidance {
                center: c,
                center_velocity: vc,
                radius: self.radius,
                direction: self.direction,
            };
            self.outer.update(p, v, &Guidance::Circle(circle))
        }
    }

    fn outer(law: OuterLaw, direction: Direction) -> Task {
        Task::new(
            OuterParams {
                law,
                ..OuterParams::default()
            },
            10.0,
            direction,
        )
    }

    const PAPER: OuterLaw = OuterLaw::PaperCurvature { gain: 1.2 };
    const AUTHORS: OuterLaw = OuterLaw::AuthorsRadius { gain: 0.5 };
    const CCW: Direction = Direction::CounterClockwise;
    const CW: Direction = Direction::Clockwise;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
    }

    /// The authors' radius law exactly as written in their code.
    fn authors_literal(g: f64, r0: f64, p: [f64; 2], v: [f64; 2], c: [f64; 2]) -> f64 {
        let d = (p[0] - c[0]).hypot(p[1] - c[1]);
        let angle = (c[1] - p[1]).atan2(c[0] - p[0]) - v[1].atan2(v[0]);
        1.0 / (r0 + g * r0 * d.tanh() * angle.cos())
    }

    #[test]
    fn paper_law_matches_hand_computed_values_in_both_directions() {
        let ccw = outer(PAPER, CCW);
        let cw = outer(PAPER, CW);
        let (p, c) = ([13.0, -1.0], [3.0, -1.0]); // 10 m east of the centre
        // (velocity, φ in the task frame, κ magnitude) for the counter-clockwise task.
        let cases = [
            ([0.0, 3.0], FRAC_PI_2, 0.1),                        // along the circle
            ([3.0, 0.0], 0.0, 0.22),                             // heading out: κ0 (1 + γ)
            ([3.0, 3.0], FRAC_PI_4, 0.1 * (1.0 + 0.6 * SQRT_2)), // 45° out
            ([-3.0, 0.0], PI, 0.025), // heading in: κ0 (1 − γ) < 0, clamped to κ0/4
            ([0.0, -3.0], -FRAC_PI_2, 0.1), // against the task: cos φ = 0
        ];
        for (v, phi, kappa) in cases {
            let out = ccw.update(p, v, c, None);
            assert!(close(out.kappa_ref, kappa), "{v:?}: {out:?}");
            assert!(close(out.phi, phi), "{v:?}: {out:?}");
            assert!(close(out.distance, 10.0) && close(out.radius_ref, 1.0 / kappa));
            assert_eq!(out.status, OuterStatus::Absolute);
            // The mirror image (v_y → −v_y about this centre) on the clockwise task.
            let mirrored = cw.update(p, [v[0], -v[1]], c, None);
            assert!(close(mirrored.kappa_ref, -kappa), "{v:?}: {mirrored:?}");
            assert!(close(mirrored.phi, phi), "{v:?}: {mirrored:?}");
        }
        // Clockwise along its own circle: φ = π/2 in the task frame, κ = −κ0.
        let along = cw.update(p, [0.0, -3.0], c, None);
        assert!(
            close(along.kappa_ref, -0.1) && close(along.phi, FRAC_PI_2),
            "{along:?}"
        );
    }

    #[test]
    fn authors_law_matches_hand_computed_values_and_their_code() {
        let ccw = outer(AUTHORS, CCW);
        let cw = outer(AUTHORS, CW);
        let c = [0.0, 0.0];
        // 1 m east of the centre, heading out: R = 10 − 5 tanh(1).
        let out = ccw.update([1.0, 0.0], [2.0, 0.0], c, None);
        assert!(
            close(out.kappa_ref, 1.0 / (10.0 - 5.0 * 1.0_f64.tanh())),
            "{out:?}"
        );
        assert!(close(out.radius_ref, 10.0 - 5.0 * 1.0_f64.tanh()));
        // Heading in: R = 10 + 5 tanh(1); tangential: R = 10.
        let inward = ccw.update([1.0, 0.0], [-2.0, 0.0], c, None);
        assert!(close(inward.kappa_ref, 1.0 / (10.0 + 5.0 * 1.0_f64.tanh())));
        assert!(close(
            ccw.update([1.0, 0.0], [0.0, 2.0], c, None).kappa_ref,
            0.1
        ));
        assert!(close(
            cw.update([1.0, 0.0], [2.0, 0.0], c, None).kappa_ref,
            -out.kappa_ref
        ));
        // Against the literal formula at scattered points (no clamp is active for g = 0.5).
        for k in 0..50 {
            let t = f64::from(k);
            let p = [12.0 * (0.7 * t).cos(), 9.0 * (1.3 * t).sin() + 0.5];
            let v = [2.0 * (2.1 * t).cos(), 2.0 * (0.4 * t + 1.0).sin()];
            let c = [0.3 * t.sin(), -0.2];
            let want = authors_literal(0.5, 10.0, p, v, c);
            let got = ccw.update(p, v, c, None);
            assert!(close(got.kappa_ref, want), "{p:?} {v:?}: {got:?} vs {want}");
            assert!(close(cw.update(p, v, c, None).kappa_ref, -want));
        }
    }

    #[test]
    fn authors_law_is_the_papers_law_to_first_order() {
        // κ_authors = κ0 / (1 − x), x = g tanh(d) cos φ; the paper's with γ = g tanh(d) is
        // κ0 (1 + x). The difference κ0 x²/(1 − x) is second order in g.
        let wide = |law| {
            let params = OuterParams {
                law,
                min_curvature_ratio: 0.01,
                max_curvature_ratio: 100.0,
                ..OuterParams::default()
            };
            Task::new(params, 10.0, CCW)
        };
        for g in [1e-2, 1e-3, 1e-4] {
            let authors = wide(OuterLaw::AuthorsRadius { gain: g });
            for k in 0..40 {
                let t = f64::from(k);
                let p = [
                    (1.0 + 0.5 * t) * (0.9 * t).cos(),
                    (1.0 + 0.5 * t) * (0.9 * t).sin(),
                ];
                let v = [(1.7 * t).cos(), (1.7 * t).sin()];
                let d = p[0].hypot(p[1]);
                let paper = wide(OuterLaw::PaperCurvature { gain: g * d.tanh() });
                let a = authors.update(p, v, [0.0, 0.0], None).kappa_ref;
                let b = paper.update(p, v, [0.0, 0.0], None).kappa_ref;
                let bound = 0.1 * g * g / (1.0 - g);
                assert!(
                    (a - b).abs() <= bound * (1.0 + 1e-9) + 1e-15,
                    "g {g}: {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn a_fixed_centre_gives_exactly_the_plain_law_in_centre_frame_mode() {
        for law in [PAPER, AUTHORS] {
            for direction in [CCW, CW] {
                let on = outer(law, direction);
                let off = Task::new(
                    OuterParams {
                        use_center_velocity: false,
                        ..*on.params()
                    },
                    on.radius,
                    on.direction,
                );
                for k in 0..60 {
                    let t = f64::from(k);
                    let p = [8.0 * (0.7 * t).cos() + 1.0, 11.0 * (0.3 * t).sin()];
                    let v = [3.0 * (1.9 * t).cos(), 3.0 * (1.9 * t).sin()];
                    let c = [1.0, -2.0];
                    let plain = off.update(p, v, c, None);
                    assert_eq!(on.update(p, v, c, None), plain);
                    assert_eq!(on.update(p, v, c, Some([0.0, 0.0])), plain);
                    // A moving centre is ignored when the mode is off.
                    assert_eq!(off.update(p, v, c, Some([0.5, 0.1])), plain);
                    // And the conversion is continuous at v_C → 0.
                    let nearly = on.update(p, v, c, Some([1e-12, -1e-12]));
                    assert_eq!(nearly.status, OuterStatus::CenterFrame);
                    assert!(
                        (nearly.kappa_ref - plain.kappa_ref).abs() < 1e-12,
                        "{nearly:?}"
                    );
                }
            }
        }
    }

    /// A car on the circle of radius R0 about a centre moving at `vc`, at phase θ = Ω t:
    /// position, velocity and acceleration (exact, from p = C0 + v_C t + R0 (cos θ, sin θ)).
    fn on_moving_circle(r0: f64, omega: f64, vc: [f64; 2], theta: f64) -> [[f64; 2]; 4] {
        let center = [0.0, 0.0];
        let p = [center[0] + r0 * theta.cos(), center[1] + r0 * theta.sin()];
        let w = [-r0 * omega * theta.sin(), r0 * omega * theta.cos()];
        let v = [vc[0] + w[0], vc[1] + w[1]];
        let a = [
            -r0 * omega * omega * theta.cos(),
            -r0 * omega * omega * theta.sin(),
        ];
        [p, v, a, center]
    }

    fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
        a[0] * b[1] - a[1] * b[0]
    }

    fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
        a[0] * b[0] + a[1] * b[1]
    }

    #[test]
    fn centre_frame_gives_the_relative_circle_its_curvature() {
        // The spec's moving task: R0 10 m, V ≈ 3.45 m/s, centre at 0.131 m/s; and a fast centre.
        for (law, direction) in [(PAPER, CCW), (AUTHORS, CCW), (PAPER, CW), (AUTHORS, CW)] {
            let outer = outer(law, direction);
            let sign = direction.sign();
            for vc in [[0.131, 0.0], [0.3, -0.8]] {
                let omega = sign * 0.345;
                for k in 0..72 {
                    let theta = f64::from(k) * 5f64.to_radians();
                    let [p, v, a, c] = on_moving_circle(10.0, omega, vc, theta);
                    let w = [v[0] - vc[0], v[1] - vc[1]];
                    let out = outer.update(p, v, c, Some(vc));
                    assert_eq!(out.status, OuterStatus::CenterFrame);
                    assert!(
                        close(out.phi, FRAC_PI_2) && close(out.distance, 10.0),
                        "{out:?}"
                    );

                    // (a) A car holding its speed with path curvature κ_ref (a ⊥ v) moves on a
                    // relative path of curvature exactly ±κ0, the target circle's.
                    let speed = v[0].hypot(v[1]);
                    let normal = [-v[1] / speed, v[0] / speed];
                    let a_held = [
                        out.kappa_ref * speed * speed * normal[0],
                        out.kappa_ref * speed * speed * normal[1],
                    ];
                    let w_norm = w[0].hypot(w[1]);
                    let kappa_rel = cross(w, a_held) / w_norm.powi(3);
                    assert!(close(kappa_rel, sign * 0.1), "θ {theta}: κ_rel {kappa_rel}");

                    // (b) The exact trajectory about the moving centre (whose speed varies) has
                    // path curvature (v × a)/|v|³ = κ_ref (ŵ · v̂)²: equal where w ∥ v, and
                    // within (v_C/|w|)² everywhere.
                    let kappa_path = cross(v, a) / speed.powi(3);
                    let cos_wv = dot(w, v) / (w_norm * speed);
                    assert!(
                        close(kappa_path, out.kappa_ref * cos_wv * cos_wv),
                        "θ {theta}: path {kappa_path} vs κ_ref {}",
                        out.kappa_ref
                    );
                    let vc_norm = vc[0].hypot(vc[1]);
                    assert!(
                        (kappa_path - out.kappa_ref).abs()
                            <= out.kappa_ref.abs() * (vc_norm / w_norm).powi(2) * 1.000_001
                    );
                }
                // Where w ∥ v_C, the two agree exactly.
                let theta = vc[1].atan2(vc[0]) - sign * FRAC_PI_2;
                let [p, v, a, c] = on_moving_circle(10.0, omega, vc, theta);
                let out = outer.update(p, v, c, Some(vc));
                let speed = v[0].hypot(v[1]);
                assert!(close(cross(v, a) / speed.powi(3), out.kappa_ref), "{out:?}");
            }
        }
    }

    #[test]
    fn a_centre_running_ahead_of_the_car_falls_back_to_the_absolute_law() {
        let outer = outer(PAPER, CCW);
        let (p, v, c) = ([10.0, 0.0], [0.0, 3.0], [0.0, 0.0]);
        let plain = outer.update(p, v, c, None);
        // The centre moves along the car's heading at 2 m/s: w · v̂ = 1 < ½ |v|.
        let out = outer.update(p, v, c, Some([0.0, 2.0]));
        assert_eq!(out.status, OuterStatus::CenterTooFast);
        assert_eq!(out.kappa_ref, plain.kappa_ref);
        // At 1.4 m/s (w · v̂ = 1.6 ≥ 1.5) the conversion is still used.
        let ok = outer.update(p, v, c, Some([0.0, 1.4]));
        assert_eq!(ok.status, OuterStatus::CenterFrame);
    }

    #[test]
    fn degenerate_inputs_give_the_task_curvature() {
        for law in [PAPER, AUTHORS] {
            for direction in [CCW, CW] {
                let outer = outer(law, direction);
                let k0 = direction.sign() * 0.1;
                let stopped = outer.update([10.0, 0.0], [0.0, 0.0], [0.0, 0.0], None);
                assert_eq!(
                    (stopped.kappa_ref, stopped.status),
                    (k0, OuterStatus::TooSlow)
                );
                assert!(stopped.phi.is_finite() && close(stopped.distance, 10.0));
                let crawling = outer.update([10.0, 0.0], [0.03, 0.03], [0.0, 0.0], None);
                assert_eq!(crawling.status, OuterStatus::TooSlow);
                let centred = outer.update([2.0, 3.0], [1.0, 0.0], [2.0, 3.0], Some([0.1, 0.0]));
                assert_eq!(
                    (centred.kappa_ref, centred.status),
                    (k0, OuterStatus::AtCenter)
                );
                assert!(centred.phi.is_finite() && centred.distance == 0.0);
                let both = outer.update([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], Some([0.0, 0.0]));
                assert_eq!(both.kappa_ref, k0);
                for bad in [f64::NAN, f64::INFINITY] {
                    let out = outer.update([bad, 0.0], [1.0, 0.0], [0.0, 0.0], None);
                    assert_eq!((out.kappa_ref, out.status), (k0, OuterStatus::InvalidInput));
                    let out = outer.update([1.0, 0.0], [1.0, bad], [0.0, 0.0], None);
                    assert_eq!(out.status, OuterStatus::InvalidInput);
                    let out = outer.update([1.0, 0.0], [1.0, 0.0], [0.0, bad], None);
                    assert_eq!(out.status, OuterStatus::InvalidInput);
                    // A non-finite centre velocity is treated as unknown.
                    let out = outer.update([10.0, 0.0], [0.0, 3.0], [0.0, 0.0], Some([bad, 0.0]));
                    assert_eq!(out.status, OuterStatus::Absolute);
                }
            }
        }
    }

    #[test]
    fn validation_names_the_field() {
        let name = |params: OuterParams| match OuterLoop::new(params) {
            Err(Error::InvalidParameter { name, .. }) => name,
            other => panic!("expected an error, got {other:?}"),
        };
        let base = OuterParams::default();
        let with_law = |law| OuterParams { law, ..base };
        assert_eq!(
            name(with_law(OuterLaw::PaperCurvature { gain: 0.0 })),
            "gain"
        );
        assert_eq!(
            name(with_law(OuterLaw::AuthorsRadius { gain: 1.0 })),
            "gain"
        );
        let ratio = |min_curvature_ratio, max_curvature_ratio| OuterParams {
            min_curvature_ratio,
            max_curvature_ratio,
            ..base
        };
        assert_eq!(name(ratio(0.0, 4.0)), "min_curvature_ratio");
        assert_eq!(name(ratio(1.0, 4.0)), "min_curvature_ratio");
        assert_eq!(name(ratio(0.25, 1.0)), "max_curvature_ratio");
        assert_eq!(name(ratio(0.25, f64::INFINITY)), "max_curvature_ratio");
        assert_eq!(
            name(OuterParams {
                min_speed: 0.0,
                ..base
            }),
            "min_speed"
        );
    }

    #[test]
    fn toml_defaults_omitted_keys_and_rejects_unknown_ones() {
        let text = "law = { kind = \"authors_radius\" }\nuse_center_velocity = false\n";
        let parsed: OuterParams = toml::from_str(text).unwrap();
        assert_eq!(
            parsed,
            OuterParams {
                law: AUTHORS,
                use_center_velocity: false,
                ..OuterParams::default()
            }
        );
        // The radius and direction are the task's (the reference's), not the law's.
        assert!(toml::from_str::<OuterParams>("radius = 1.2\n").is_err());
        assert!(toml::from_str::<OuterParams>("direction = \"clockwise\"\n").is_err());
        let paper: OuterParams =
            toml::from_str("law = { kind = \"paper_curvature\", gain = 0.4 }\n").unwrap();
        assert_eq!(paper.law, OuterLaw::PaperCurvature { gain: 0.4 });
        assert_eq!(
            toml::from_str::<OuterParams>("").unwrap(),
            OuterParams::default()
        );
        assert!(toml::from_str::<OuterParams>("radiuss = 1.0\n").is_err());
        assert!(
            toml::from_str::<OuterParams>("law = { kind = \"paper_curvature\", gamma = 1.0 }\n")
                .is_err()
        );
    }

    fn arbitrary_law() -> impl Strategy<Value = OuterLaw> {
        prop_oneof![
            (0.3..2.5).prop_map(|gain| OuterLaw::PaperCurvature { gain }),
            (0.2..0.8).prop_map(|gain| OuterLaw::AuthorsRadius { gain }),
        ]
    }

    fn arbitrary_direction() -> impl Strategy<Value = Direction> {
        prop_oneof![Just(CCW), Just(CW)]
    }

    /// The Lyapunov function of spec §6 in the task frame.
    fn lyapunov(r0: f64, distance: f64, phi: f64) -> f64 {
        0.5 * (distance - r0).powi(2) + distance * r0 * (1.0 - phi.sin())
    }

    /// Integrates a constant-speed unicycle whose path curvature is κ_ref (a perfect inner
    /// loop), about a centre moving at the constant `vc`, with RK4 on [x, y, θ, t]. The step is
    /// 0.005·min(R0, d)/v, so that passes close to the centre stay resolved. Returns the largest
    /// increase of V over one step relative to R0², and the final (d, φ) in the task frame, with
    /// d and φ relative to the centre when `vc` is not `None`.
    fn fly(
        outer: &Task,
        start: [f64; 3],
        speed: f64,
        c0: [f64; 2],
        vc: Option<[f64; 2]>,
        duration: f64,
    ) -> (f64, f64, f64) {
        let r0 = outer.radius;
        let sign = outer.direction.sign();
        let vcv = vc.unwrap_or([0.0, 0.0]);
        let geometry = |s: &[f64; 4]| {
            let c = [c0[0] + vcv[0] * s[3], c0[1] + vcv[1] * s[3]];
            let v = [speed * s[2].cos(), speed * s[2].sin()];
            let (r, w) = ([s[0] - c[0], s[1] - c[1]], [v[0] - vcv[0], v[1] - vcv[1]]);
            let phi = sign * (w[1].atan2(w[0]) - r[1].atan2(r[0]));
            (c, v, r[0].hypot(r[1]), phi)
        };
        let f = |s: &[f64; 4]| {
            let (c, v, _, _) = geometry(s);
            let kappa = outer.update([s[0], s[1]], v, c, vc).kappa_ref;
            [v[0], v[1], speed * kappa, 1.0]
        };
        let mut s = [start[0], start[1], start[2], 0.0];
        let (_, _, mut d, mut phi) = geometry(&s);
        let mut v_prev = lyapunov(r0, d, phi);
        let mut worst = f64::NEG_INFINITY;
        while s[3] < duration {
            let h = 0.005 * r0.min(d) / speed;
            s = Rk4::new(h, 1).unwrap().step(s, f);
            (_, _, d, phi) = geometry(&s);
            let v_now = lyapunov(r0, d, phi);
            worst = worst.max((v_now - v_prev) / (r0 * r0));
            v_prev = v_now;
        }
        (worst, d, wrap_angle(phi))
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn output_is_finite_clamped_and_signed_by_the_direction(
            law in arbitrary_law(),
            direction in arbitrary_direction(),
            radius in 0.5..50.0,
            p in prop::array::uniform2(-1e3..1e3),
            v in prop::array::uniform2(-20.0..20.0),
            c in prop::array::uniform2(-1e3..1e3),
            vc in prop::option::of(prop::array::uniform2(-10.0..10.0)),
        ) {
            let outer = Task::new(OuterParams { law, ..OuterParams::default() }, radius, direction);
            let out = outer.update(p, v, c, vc);
            let k0 = 1.0 / radius;
            prop_assert!(out.kappa_ref.is_finite() && out.radius_ref.is_finite(), "{out:?}");
            prop_assert!(out.kappa_ref * direction.sign() > 0.0, "{out:?}");
            let magnitude = out.kappa_ref.abs();
            prop_assert!(magnitude >= 0.25 * k0 * (1.0 - 1e-12) && magnitude <= 4.0 * k0 * (1.0 + 1e-12), "{out:?}");
            prop_assert!(out.phi.is_finite() && out.phi > -PI && out.phi <= PI, "{out:?}");
        }

        /// Spec §6: with a perfect inner loop, V never increases and (φ, d) → (π/2, R0).
        #[test]
        fn lyapunov_function_decreases_and_the_car_converges_to_the_circle(
            law in arbitrary_law(),
            direction in arbitrary_direction(),
            radius in 1.0..20.0,
            speed in 0.5..5.0,
            c0 in prop::array::uniform2(-20.0..20.0),
            offset_angle in -PI..PI,
            offset in 0.05..4.0,
            heading in -PI..PI,
        ) {
            let outer = Task::new(OuterParams { law, ..OuterParams::default() }, radius, direction);
            let start = [
                c0[0] + offset * radius * offset_angle.cos(),
                c0[1] + offset * radius * offset_angle.sin(),
                heading,
            ];
            let (worst, d, phi) = fly(&outer, start, speed, c0, None, 150.0 * radius / speed);
            prop_assert!(worst <= 1e-9, "V rose by {worst}·R0²");
            prop_assert!((d / radius - 1.0).abs() < 1e-3, "d {d} vs R0 {radius}");
            prop_assert!((phi - FRAC_PI_2).abs() < 1e-3, "φ {phi}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 32, failure_persistence: None, ..ProptestConfig::default() })]

        /// The same in the centre's frame: with the centre moving at constant velocity (up to
        /// 30 % of the car's speed) and a constant-speed car, the relative V never increases and
        /// the car converges to the circle about the moving centre.
        #[test]
        fn centre_frame_converges_to_a_circle_about_a_moving_centre(
            law in arbitrary_law(),
            direction in arbitrary_direction(),
            radius in 1.0..20.0,
            speed in 0.5..5.0,
            centre_speed_ratio in 0.0..0.3,
            centre_heading in -PI..PI,
            offset_angle in -PI..PI,
            offset in 0.05..4.0,
            heading in -PI..PI,
        ) {
            let outer = Task::new(OuterParams { law, ..OuterParams::default() }, radius, direction);
            let vc = [
                centre_speed_ratio * speed * centre_heading.cos(),
                centre_speed_ratio * speed * centre_heading.sin(),
            ];
            let start = [offset * radius * offset_angle.cos(), offset * radius * offset_angle.sin(), heading];
            let (worst, d, phi) = fly(&outer, start, speed, [0.0, 0.0], Some(vc), 150.0 * radius / speed);
            prop_assert!(worst <= 1e-9, "relative V rose by {worst}·R0²");
            prop_assert!((d / radius - 1.0).abs() < 1e-3, "d {d} vs R0 {radius}");
            prop_assert!((phi - FRAC_PI_2).abs() < 1e-3, "φ {phi}");
        }
    }
}
