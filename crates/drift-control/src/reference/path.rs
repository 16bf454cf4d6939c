//! A path: segments of linearly varying curvature (straights, arcs, clothoids) from a start
//! pose, open or closed, with the drift's sideslip profile along it.
//!
//! The path is sampled once, at validation, into a polyline fine enough that its chord error is
//! negligible (spacing 1 % of the smallest radius: a chord error of 1.25·10⁻⁵ R). Each sample
//! carries its arc length s, position, heading, signed curvature κ, the drift direction there
//! and the sideslip scale m ∈ [0, 1] by which the drift's β_ref is multiplied:
//!
//! - the direction is the sign of κ (κ > 0 turns left, a counter-clockwise drift); on a
//!   straight, the sign of the next turn (so the car is already set for it);
//! - m is 0 on straights and where κ changes sign, and rises linearly with the path's turning
//!   ∫|κ| ds away from such points, reaching 1 after half of `sideslip_ramp` \[rad\]: β_ref(s)
//!   passes through zero in a transition, linearly over `sideslip_ramp` radians of turning (a
//!   quarter lap by default, π/2), the same on every scale. A closed path that never changes
//!   direction (a circle) has m = 1 everywhere.
//!
//! [`PathTracker`] projects the car onto the polyline by walking from its last projection, so a
//! figure-eight's crossing, where two parts of the path meet, does not make it jump between
//! lobes; it counts laps of a closed path.

use drift_model::wrap_angle;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

use super::Direction;
use crate::error::{Error, Result, finite, positive};

/// One piece of a path, driven in order from the previous one's end.
///
/// In TOML: `{ kind = "straight", length = 5.0 }`, `{ kind = "arc", radius = 10.0, angle = 3.14 }`
/// (`angle` signed: > 0 turns left) or
/// `{ kind = "clothoid", length = 4.0, curvature_start = 0.1, curvature_end = -0.1 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Segment {
    /// A straight of `length` \[m\], > 0.
    Straight {
        /// Length \[m\], > 0.
        length: f64,
    },
    /// A circular arc.
    Arc {
        /// Radius \[m\], > 0.
        radius: f64,
        /// Signed angle turned \[rad\], ≠ 0: > 0 turns left (counter-clockwise).
        angle: f64,
    },
    /// A clothoid: curvature linear in arc length from `curvature_start` to `curvature_end`.
    Clothoid {
        /// Length \[m\], > 0.
        length: f64,
        /// Signed curvature at the start [1/m] (> 0 turns left).
        curvature_start: f64,
        /// Signed curvature at the end [1/m].
        curvature_end: f64,
    },
}

impl Segment {
    /// Length \[m\].
    #[must_use]
    pub fn length(&self) -> f64 {
        match *self {
            Self::Straight { length } | Self::Clothoid { length, .. } => length,
            Self::Arc { radius, angle } => radius * angle.abs(),
        }
    }

    /// Signed curvature at the start and the end [1/m].
    fn curvatures(&self) -> (f64, f64) {
        match *self {
            Self::Straight { .. } => (0.0, 0.0),
            Self::Arc { radius, angle } => {
                let k = angle.signum() / radius;
                (k, k)
            }
            Self::Clothoid {
                curvature_start,
                curvature_end,
                ..
            } => (curvature_start, curvature_end),
        }
    }

    /// Checks the values.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        match *self {
            Self::Straight { length } => positive("length", length).map(|_| ()),
            Self::Arc { radius, angle } => {
                positive("radius", radius)?;
                finite("angle", angle)?;
                if angle == 0.0 {
                    return Err(Error::InvalidParameter {
                        name: "angle".into(),
                        value: angle,
                        reason: "must not be 0 (> 0 turns left, < 0 right)",
                    });
                }
                Ok(())
            }
            Self::Clothoid {
                length,
                curvature_start,
                curvature_end,
            } => {
                positive("length", length)?;
                finite("curvature_start", curvature_start)?;
                finite("curvature_end", curvature_end).map(|_| ())
            }
        }
    }
}

/// A pose on the plane: position \[m\] and heading \[rad\] (from +x, counter-clockwise).
///
/// In TOML: `{ x = 0.0, y = 0.0, heading = 0.0 }`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// x \[m\].
    pub x: f64,
    /// y \[m\].
    pub y: f64,
    /// Heading \[rad\].
    #[serde(default)]
    pub heading: f64,
}

/// One sample of the polyline.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sample {
    /// Arc length from the start \[m\].
    s: f64,
    /// Position \[m\].
    x: f64,
    y: f64,
    /// Heading \[rad\], continuous along the path (not wrapped).
    heading: f64,
    /// Signed curvature [1/m].
    curvature: f64,
    /// Drift direction: +1 counter-clockwise, −1 clockwise.
    direction: f64,
    /// Sideslip scale m [-].
    scale: f64,
}

/// Where a closed path must meet its start: a gap of this fraction of the smallest radius
/// (or of the length, for a path without arcs) [-], or this angle \[rad\].
const CLOSURE_TOLERANCE: f64 = 1e-3;
/// Sample spacing as a fraction of the smallest radius [-].
const SPACING: f64 = 0.01;
/// Curvature below this fraction of the largest is a straight [-].
const STRAIGHT: f64 = 1e-9;

/// A validated, sampled path with the drift's sideslip profile. Build it with [`Path::new`] or
/// [`Path::figure_eight`].
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    start: Pose,
    segments: Vec<Segment>,
    closed: bool,
    sideslip_ramp: f64,
    samples: Vec<Sample>,
    /// Total length \[m\].
    length: f64,
    /// Largest |κ| [1/m] (1/length for a path of straights).
    nominal_curvature: f64,
}

/// The default `sideslip_ramp`: a quarter turn \[rad\].
pub const DEFAULT_SIDESLIP_RAMP: f64 = PI / 2.0;

impl Path {
    /// Samples the path of `segments` from `start`. A `closed` path must end where it starts,
    /// in the same direction (modulo a full turn); `sideslip_ramp` \[rad\] of turning, > 0, is
    /// the length of the sideslip's passage through zero (module docs).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field: `segments` (none), `segments.N.radius`
    /// and the like, `start.x`, `sideslip_ramp`, or `closed` when the path does not close (its
    /// value the gap \[m\]).
    pub fn new(
        start: Pose,
        segments: Vec<Segment>,
        closed: bool,
        sideslip_ramp: f64,
    ) -> Result<Self> {
        finite("start.x", start.x)?;
        finite("start.y", start.y)?;
        finite("start.heading", start.heading)?;
        positive("sideslip_ramp", sideslip_ramp)?;
        if segments.is_empty() {
            return Err(Error::InvalidParameter {
                name: "segments".into(),
                value: 0.0,
                reason: "a path needs at least one segment",
            });
        }
        for (i, segment) in segments.iter().enumerate() {
            segment
                .validate()
                .map_err(|e| e.within(&format!("segments.{i}")))?;
        }
        let largest = segments
            .iter()
            .map(|s| {
                let (a, b) = s.curvatures();
                a.abs().max(b.abs())
            })
            .fold(0.0, f64::max);
        let length: f64 = segments.iter().map(Segment::length).sum();
        let nominal_curvature = if largest > 0.0 { largest } else { 1.0 / length };
        let spacing = SPACING / nominal_curvature;
        let mut samples = sample(start, &segments, spacing);
        let end = *samples.last().unwrap_or(&Sample {
            s: 0.0,
            x: start.x,
            y: start.y,
            heading: start.heading,
            curvature: 0.0,
            direction: 1.0,
            scale: 1.0,
        });
        if closed {
            let gap = (end.x - start.x).hypot(end.y - start.y);
            let turn = wrap_angle(end.heading - start.heading);
            if gap > CLOSURE_TOLERANCE / nominal_curvature || turn.abs() > CLOSURE_TOLERANCE {
                return Err(Error::InvalidParameter {
                    name: "closed".into(),
                    value: gap,
                    reason: "the path does not end where it starts, in the same direction \
                             (the value is the gap [m]): fix the segments or set closed = false",
                });
            }
            // The end is the start: the polyline wraps from the last sample to the first.
            samples.pop();
        }
        profile(
            &mut samples,
            closed,
            sideslip_ramp,
            nominal_curvature,
            length,
        );
        Ok(Self {
            start,
            segments,
            closed,
            sideslip_ramp,
            samples,
            length,
            nominal_curvature,
        })
    }

    /// A figure-eight: from the crossing `start`, a full circle of radius `first` \[m\] turning
    /// `direction`, then a full circle of radius `second` \[m\] the other way, back to the
    /// crossing. Closed.
    ///
    /// # Errors
    /// As [`Path::new`], naming `radius`/`second_radius` for a radius that is not > 0.
    pub fn figure_eight(
        start: Pose,
        first: f64,
        second: f64,
        direction: Direction,
        sideslip_ramp: f64,
    ) -> Result<Self> {
        positive("radius", first)?;
        positive("second_radius", second)?;
        let turn = direction.sign() * TAU;
        let segments = vec![
            Segment::Arc {
                radius: first,
                angle: turn,
            },
            Segment::Arc {
                radius: second,
                angle: -turn,
            },
        ];
        Self::new(start, segments, true, sideslip_ramp)
    }

    /// The start pose.
    #[must_use]
    pub fn start(&self) -> Pose {
        self.start
    }

    /// The segments.
    #[must_use]
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Whether the path closes on itself.
    #[must_use]
    pub fn closed(&self) -> bool {
        self.closed
    }

    /// The sideslip ramp \[rad\] of turning.
    #[must_use]
    pub fn sideslip_ramp(&self) -> f64 {
        self.sideslip_ramp
    }

    /// Total length \[m\].
    #[must_use]
    pub fn length(&self) -> f64 {
        self.length
    }

    /// The largest |κ| of the path [1/m]: the curvature its drifts are built around.
    #[must_use]
    pub fn nominal_curvature(&self) -> f64 {
        self.nominal_curvature
    }

    /// The sideslip scale [-] at arc length `s` \[m\] within a lap (a closed path's `s` is
    /// taken modulo its length; an open one's clamped to it).
    #[must_use]
    pub fn sideslip_scale_at(&self, s: f64) -> f64 {
        let s = if self.closed {
            s.rem_euclid(self.length)
        } else {
            s.clamp(0.0, self.length)
        };
        let i = self.samples.partition_point(|p| p.s <= s).saturating_sub(1);
        if i >= self.pieces() {
            return self.samples[i.min(self.samples.len() - 1)].scale;
        }
        let (a, b) = self.piece(i);
        let u = if b.s > a.s {
            (s - a.s) / (b.s - a.s)
        } else {
            0.0
        };
        a.scale + u.clamp(0.0, 1.0) * (b.scale - a.scale)
    }

    /// The polyline's points \[m\], for drawing (a closed path's first point is not repeated).
    pub fn points(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.samples.iter().map(|p| [p.x, p.y])
    }

    /// Pieces of the polyline [count]: from sample i to i + 1 (a closed path's last wraps).
    fn pieces(&self) -> usize {
        if self.closed {
            self.samples.len()
        } else {
            self.samples.len().saturating_sub(1)
        }
    }

    /// The ends of piece `i`.
    fn piece(&self, i: usize) -> (Sample, Sample) {
        let a = self.samples[i];
        match self.samples.get(i + 1) {
            Some(&b) => (a, b),
            // The closing piece: back to the first sample, a lap on.
            None => {
                let first = self.samples[0];
                (
                    a,
                    Sample {
                        s: self.length,
                        heading: first.heading
                            + (a.heading - first.heading + PI).div_euclid(TAU) * TAU,
                        ..first
                    },
                )
            }
        }
    }

    /// The foot of `p` on piece `i`, taken as the circular arc that leaves the piece's first
    /// sample with its heading and turns by the piece's change of heading (exact on arcs and
    /// straights; on a clothoid within O(Δs³ dκ/ds)). Arcs, unlike chords, meet their
    /// neighbours tangentially, so a point off the path has its foot inside one piece, not at a
    /// corner, and the foot moves continuously with it.
    fn foot(&self, i: usize, p: [f64; 2]) -> Foot {
        let (a, b) = self.piece(i);
        let ds = b.s - a.s;
        let turn = b.heading - a.heading;
        let (sin, cos) = a.heading.sin_cos();
        let (rx, ry) = (p[0] - a.x, p[1] - a.y);
        let sigma = if turn.abs() <= 1e-12 || ds <= 0.0 {
            (rx * cos + ry * sin).clamp(0.0, ds.max(0.0))
        } else {
            // The arc's centre c = a + n/k (n the left normal), and the angle from a − c to
            // p − c, turned at curvature k.
            let k = turn / ds;
            let (cx, cy) = (-sin / k, cos / k);
            let (ax, ay) = (-cx, -cy);
            let (px, py) = (rx - cx, ry - cy);
            let angle = (ax * py - ay * px).atan2(ax * px + ay * py);
            (angle / k).clamp(0.0, ds)
        };
        let u = if ds > 0.0 { sigma / ds } else { 0.0 };
        let heading = a.heading + u * turn;
        // The point at σ along the arc: the chord of angle kσ from a.
        let half = 0.5 * u * turn;
        let chord = if half.abs() > 1e-12 {
            sigma * half.sin() / half
        } else {
            sigma
        };
        let (cs, cc) = (a.heading + half).sin_cos();
        let point = [a.x + chord * cc, a.y + chord * cs];
        Foot {
            u,
            distance: (p[0] - point[0]).hypot(p[1] - point[1]),
            point,
            heading,
        }
    }
}

/// The foot of a point on one piece.
#[derive(Debug, Clone, Copy)]
struct Foot {
    /// Fraction along the piece [-].
    u: f64,
    /// Distance from the point \[m\].
    distance: f64,
    /// The foot \[m\].
    point: [f64; 2],
    /// The path's heading there \[rad\], continuous along the path.
    heading: f64,
}

/// The projection of a point onto a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length of the foot within the lap \[m\], in [0, length).
    pub s: f64,
    /// Arc length travelled from the start, laps included \[m\].
    pub progress: f64,
    /// The foot \[m\].
    pub point: [f64; 2],
    /// The path's heading there \[rad\], wrapped.
    pub heading: f64,
    /// Signed lateral error \[m\]: > 0 left of the path.
    pub lateral_error: f64,
    /// The path's signed curvature there [1/m].
    pub curvature: f64,
    /// The drift direction there.
    pub direction: Direction,
    /// The sideslip scale there [-], in [0, 1].
    pub sideslip_scale: f64,
}

/// Follows a car along a [`Path`]: the piece of its last projection and the laps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PathTracker {
    /// The piece of the last projection; `None` before the first.
    piece: Option<usize>,
    /// Completed laps of a closed path (negative when driven backwards past the start).
    laps: i64,
}

impl PathTracker {
    /// Projects `p` \[m\] onto `path`: the first call searches every piece, later ones walk
    /// from the last piece toward the nearer neighbour while the distance falls. A non-finite
    /// `p` returns the last projection's piece start.
    pub fn project(&mut self, path: &Path, p: [f64; 2]) -> Projection {
        let pieces = path.pieces();
        if pieces == 0 {
            let only = path.samples[0];
            let foot = Foot {
                u: 0.0,
                distance: 0.0,
                point: [only.x, only.y],
                heading: only.heading,
            };
            return self.at(path, 0, &foot, p);
        }
        let finite_point = p.iter().all(|v| v.is_finite());
        let mut i = match self.piece {
            Some(i) => i,
            None if finite_point => {
                let mut best = (0, f64::INFINITY);
                for i in 0..pieces {
                    let d = path.foot(i, p).distance;
                    if d < best.1 {
                        best = (i, d);
                    }
                }
                best.0
            }
            None => 0,
        };
        if finite_point && self.piece.is_some() {
            let mut distance = path.foot(i, p).distance;
            // Forward, then backward: at most one lap either way.
            for forward in [true, false] {
                for _ in 0..pieces {
                    let Some(next) = self.step(path, i, forward) else {
                        break;
                    };
                    let d = path.foot(next, p).distance;
                    if d >= distance {
                        break;
                    }
                    self.count(path, i, next);
                    (i, distance) = (next, d);
                }
            }
        }
        self.piece = Some(i);
        let foot = if finite_point {
            path.foot(i, p)
        } else {
            path.foot(i, [path.samples[i].x, path.samples[i].y])
        };
        self.at(path, i, &foot, p)
    }

    /// The neighbouring piece of `i`, forward or backward; `None` past an open path's end.
    fn step(&self, path: &Path, i: usize, forward: bool) -> Option<usize> {
        let pieces = path.pieces();
        match (forward, path.closed) {
            (true, true) => Some((i + 1) % pieces),
            (false, true) => Some((i + pieces - 1) % pieces),
            (true, false) => (i + 1 < pieces).then_some(i + 1),
            (false, false) => i.checked_sub(1),
        }
    }

    /// Counts a lap when the walk from `from` to `to` crosses a closed path's start.
    fn count(&mut self, path: &Path, from: usize, to: usize) {
        let last = path.pieces() - 1;
        if from == last && to == 0 {
            self.laps += 1;
        } else if from == 0 && to == last {
            self.laps -= 1;
        }
    }

    /// The projection at `foot` on piece `i` for the point `p`.
    fn at(&self, path: &Path, i: usize, foot: &Foot, p: [f64; 2]) -> Projection {
        let (a, b) = if path.pieces() == 0 {
            (path.samples[0], path.samples[0])
        } else {
            path.piece(i)
        };
        let u = foot.u;
        let lerp = |x: f64, y: f64| x + u * (y - x);
        let (point, heading) = (foot.point, foot.heading);
        let curvature = lerp(a.curvature, b.curvature);
        let direction = if curvature.abs() > STRAIGHT * path.nominal_curvature {
            curvature.signum()
        } else if u < 0.5 {
            a.direction
        } else {
            b.direction
        };
        let (sin, cos) = heading.sin_cos();
        #[expect(clippy::cast_precision_loss, reason = "lap counts stay far below 2^52")]
        let laps = self.laps as f64;
        let s = lerp(a.s, b.s);
        Projection {
            s: if s >= path.length { s - path.length } else { s },
            progress: s + laps * path.length,
            point,
            heading: wrap_angle(heading),
            lateral_error: cos * (p[1] - point[1]) - sin * (p[0] - point[0]),
            curvature,
            direction: if direction < 0.0 {
                Direction::Clockwise
            } else {
                Direction::CounterClockwise
            },
            sideslip_scale: lerp(a.scale, b.scale),
        }
    }
}

/// The samples of `segments` from `start`, `spacing` \[m\] apart at most, the path's end last.
fn sample(start: Pose, segments: &[Segment], spacing: f64) -> Vec<Sample> {
    let mut samples = Vec::new();
    let (mut x, mut y, mut heading, mut s) = (start.x, start.y, start.heading, 0.0);
    for segment in segments {
        let length = segment.length();
        let (k0, k1) = segment.curvatures();
        let rate = (k1 - k0) / length;
        let turned = |sigma: f64| heading + k0 * sigma + 0.5 * rate * sigma * sigma;
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a positive count of samples, bounded by length / spacing"
        )]
        let n = ((length / spacing).ceil() as usize).max(1);
        #[expect(clippy::cast_precision_loss, reason = "n is far below 2^52")]
        let h = length / n as f64;
        for k in 0..n {
            #[expect(clippy::cast_precision_loss, reason = "k is far below 2^52")]
            let sigma = k as f64 * h;
            let psi = turned(sigma);
            samples.push(Sample {
                s: s + sigma,
                x,
                y,
                heading: psi,
                curvature: k0 + rate * sigma,
                direction: 1.0,
                scale: 1.0,
            });
            // Simpson's rule over the step: exact to O(h⁵ κ⁴).
            let (mid, end) = (turned(sigma + 0.5 * h), turned(sigma + h));
            x += h / 6.0 * (psi.cos() + 4.0 * mid.cos() + end.cos());
            y += h / 6.0 * (psi.sin() + 4.0 * mid.sin() + end.sin());
        }
        heading = turned(length);
        s += length;
    }
    let last = segments.last().map_or(0.0, |g| g.curvatures().1);
    samples.push(Sample {
        s,
        x,
        y,
        heading,
        curvature: last,
        direction: 1.0,
        scale: 1.0,
    });
    samples
}

/// Sets each sample's drift direction and sideslip scale (module docs).
fn profile(samples: &mut [Sample], closed: bool, ramp: f64, nominal_curvature: f64, length: f64) {
    let n = samples.len();
    let straight = |k: f64| k.abs() <= STRAIGHT * nominal_curvature;
    // A zero of the drift: a straight sample, or one whose curvature's sign differs from the
    // previous sample's.
    let zero = |i: usize, previous: Option<usize>| {
        straight(samples[i].curvature)
            || previous.is_some_and(|j| {
                let (a, b) = (samples[j].curvature, samples[i].curvature);
                !straight(a) && a.signum() != b.signum()
            })
    };
    let previous = |i: usize| match (i, closed) {
        (0, true) => Some(n - 1),
        (0, false) => None,
        (i, _) => Some(i - 1),
    };
    let zeros: Vec<bool> = (0..n).map(|i| zero(i, previous(i))).collect();
    // Turning ∫|κ| ds since the last zero behind (forward pass) and until the next ahead
    // (backward pass); two rounds on a closed path so that the passes wrap.
    let rounds = if closed { 2 } else { 1 };
    // The turning over the piece from sample i to the next, j (the closing piece wraps).
    let step = |i: usize, j: usize| {
        let ds = if j > i {
            samples[j].s - samples[i].s
        } else {
            length - samples[i].s + samples[j].s
        };
        0.5 * (samples[i].curvature.abs() + samples[j].curvature.abs()) * ds
    };
    let mut behind = vec![f64::INFINITY; n];
    let mut turning = f64::INFINITY;
    for k in 0..rounds * n {
        let i = k % n;
        if zeros[i] {
            turning = 0.0;
        } else if k > 0 {
            turning += step((k - 1) % n, i);
        }
        behind[i] = turning;
    }
    let mut ahead = vec![f64::INFINITY; n];
    let mut turning = f64::INFINITY;
    for k in (0..rounds * n).rev() {
        let i = k % n;
        if zeros[i] {
            turning = 0.0;
        } else if k + 1 < rounds * n {
            turning += step(i, (k + 1) % n);
        }
        ahead[i] = turning;
    }
    // The direction: the curvature's sign, or the next turn's on a straight.
    let mut next_turn = None;
    let mut directions = vec![None; n];
    for k in (0..rounds * n).rev() {
        let i = k % n;
        let k_i = samples[i].curvature;
        if !straight(k_i) {
            next_turn = Some(k_i.signum());
        }
        directions[i] = next_turn;
    }
    let last_turn = samples
        .iter()
        .rev()
        .map(|p| p.curvature)
        .find(|&k| !straight(k))
        .map_or(1.0, f64::signum);
    for (i, sample) in samples.iter_mut().enumerate() {
        sample.direction = directions[i].unwrap_or(last_turn);
        let away = behind[i].min(ahead[i]);
        sample.scale = if zeros[i] {
            0.0
        } else {
            (2.0 * away / ramp).min(1.0)
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eight(radius: f64) -> Path {
        Path::figure_eight(
            Pose::default(),
            radius,
            radius,
            Direction::CounterClockwise,
            DEFAULT_SIDESLIP_RAMP,
        )
        .expect("a figure-eight")
    }

    #[test]
    fn a_figure_eight_closes_and_its_lobes_are_circles() {
        let path = eight(10.0);
        assert!((path.length() - 40.0 * PI).abs() < 1e-9);
        // Every point of the first lobe is 10 m from (0, 10), of the second from (0, −10).
        for (i, p) in path.points().enumerate() {
            let centre = if i < path.samples.len() / 2 {
                10.0
            } else {
                -10.0
            };
            let d = p[0].hypot(p[1] - centre);
            assert!((d - 10.0).abs() < 1e-9, "sample {i}: {d}");
        }
    }

    #[test]
    fn a_path_that_does_not_close_is_an_error_naming_the_gap() {
        let segments = vec![Segment::Arc {
            radius: 5.0,
            angle: PI,
        }];
        let err = Path::new(Pose::default(), segments.clone(), true, 1.0).unwrap_err();
        match err {
            Error::InvalidParameter { name, value, .. } => {
                assert_eq!(name, "closed");
                assert!((value - 10.0).abs() < 1e-6, "{value}");
            }
            other => panic!("{other:?}"),
        }
        assert!(Path::new(Pose::default(), segments, false, 1.0).is_ok());
        let bad = vec![
            Segment::Straight { length: 1.0 },
            Segment::Arc {
                radius: -1.0,
                angle: 1.0,
            },
        ];
        match Path::new(Pose::default(), bad, false, 1.0).unwrap_err() {
            Error::InvalidParameter { name, .. } => assert_eq!(name, "segments.1.radius"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_sideslip_passes_through_zero_at_the_crossing_over_the_ramp() {
        let path = eight(10.0);
        let mut tracker = PathTracker::default();
        // A quarter of a lobe after the crossing, the drift is full again; an eighth of one,
        // half; the crossing itself, zero; the lobe's far side, full.
        let on_lobe = |angle: f64| [10.0 * angle.sin(), 10.0 - 10.0 * angle.cos()];
        let full = tracker.project(&path, on_lobe(PI));
        assert!((full.sideslip_scale - 1.0).abs() < 1e-12);
        assert_eq!(full.direction, Direction::CounterClockwise);
        let mut t = PathTracker::default();
        let half = t.project(&path, on_lobe(PI / 8.0));
        assert!((half.sideslip_scale - 0.5).abs() < 0.01, "{half:?}");
        let mut t = PathTracker::default();
        let quarter = t.project(&path, on_lobe(PI / 4.0 + 0.01));
        assert!((quarter.sideslip_scale - 1.0).abs() < 1e-12, "{quarter:?}");
        // The second lobe turns right: an eighth before the crossing, from the far side.
        let second = |angle: f64| [10.0 * angle.sin(), -10.0 + 10.0 * angle.cos()];
        let mut t = PathTracker::default();
        let late = t.project(&path, second(-PI / 8.0));
        assert_eq!(late.direction, Direction::Clockwise);
        assert!((late.sideslip_scale - 0.5).abs() < 0.01, "{late:?}");
        // By arc length: the same profile, a lap on too.
        assert!((path.sideslip_scale_at(PI * 10.0 / 8.0) - 0.5).abs() < 0.01);
        assert_eq!(path.sideslip_scale_at(10.0 * PI), 1.0);
        assert_eq!(path.sideslip_scale_at(path.length() + 10.0 * PI), 1.0);
        assert!(path.sideslip_scale_at(path.length() / 2.0) < 1e-9);
    }

    #[test]
    fn the_tracker_stays_on_its_lobe_through_the_crossing_and_counts_laps() {
        let radius = 10.0;
        let path = eight(radius);
        let mut tracker = PathTracker::default();
        // Drive the path 0.3 m to its left, 1000 steps a lap, for two laps.
        let n = 1000;
        let mut last = None;
        // From just after the crossing, where both lobes are equally near.
        for k in 1..=2 * n {
            let s = f64::from(k) / f64::from(n) * path.length();
            let lobe = (s % path.length()) < path.length() / 2.0;
            let angle = (s % (TAU * radius)) / radius;
            let (centre, sign) = if lobe { (radius, 1.0) } else { (-radius, -1.0) };
            // A point 0.3 m inside the left lobe, outside the right one: left of the path.
            let d = radius - sign * 0.3;
            let p = [d * angle.sin(), centre - sign * d * angle.cos()];
            let q = tracker.project(&path, p);
            assert!((q.lateral_error - 0.3).abs() < 1e-3, "{k}: {q:?}");
            assert!((q.progress - s).abs() < 0.05, "{k}: {} vs {s}", q.progress);
            if let Some(previous) = last {
                assert!(q.progress >= previous);
            }
            last = Some(q.progress);
        }
    }

    #[test]
    fn straights_carry_no_drift_and_the_next_turns_direction() {
        let segments = vec![
            Segment::Straight { length: 10.0 },
            Segment::Arc {
                radius: 5.0,
                angle: -PI,
            },
        ];
        let path = Path::new(Pose::default(), segments, false, 1.0).unwrap();
        let mut t = PathTracker::default();
        let q = t.project(&path, [5.0, 0.2]);
        assert_eq!(q.sideslip_scale, 0.0);
        assert_eq!(q.direction, Direction::Clockwise);
        assert!((q.lateral_error - 0.2).abs() < 1e-9);
        assert!((q.s - 5.0).abs() < 1e-9);
    }

    #[test]
    fn a_clothoid_turns_by_its_mean_curvature() {
        let segments = vec![Segment::Clothoid {
            length: 10.0,
            curvature_start: 0.0,
            curvature_end: 0.2,
        }];
        let path = Path::new(Pose::default(), segments, false, 1.0).unwrap();
        let end = path.samples.last().unwrap();
        assert!((end.heading - 1.0).abs() < 1e-12);
        // The Fresnel integrals: x = ∫cos(0.01 s²) ds over 0..10.
        let x: f64 = (0..10_000)
            .map(|k| (0.01 * ((f64::from(k) + 0.5) * 1e-3).powi(2)).cos() * 1e-3)
            .sum();
        assert!((end.x - x).abs() < 1e-6, "{} vs {x}", end.x);
    }
}
