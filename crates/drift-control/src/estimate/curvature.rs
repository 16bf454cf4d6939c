//! Windowed path-curvature estimators (paper §III-A): circle fits over the last T samples of
//! (x, y, ẋ, ẏ, ψ̇).
//!
//! Every method returns the signed curvature κ \[1/m\], never the radius: a straight path is
//! κ ≈ 0, finite, where a radius would be infinite. κ > 0 when the path turns
//! counter-clockwise: the fitted centre c lies to the left of the direction of travel, i.e.
//! Σ v_i × (c − p_i) > 0 (× the 2-D cross product).
//!
//! # Numerics
//!
//! Before any fit the window is moved to a local frame: centred on its centroid, rotated to
//! its principal axes (so that a nearly straight window lies along u with its small
//! deviations in v, computed without cancellation) and scaled by its RMS distance from the
//! centroid s. In that frame every moment is O(1) whatever the circle's position and size: a
//! centre at (1000, −500) m fits as well as one at the origin.
//!
//! The algebraic fits work on the circle (or line) A(u² + v²) + B u + C v + D = 0, whose
//! curvature is
//!
//! ```text
//! |κ| = 2|A| / √(B² + C² − 4AD),
//! ```
//!
//! continuous through A = 0 (a line): the reason to prefer that parametrisation to a centre
//! and radius, which run to infinity. The geometric refinement keeps it for nearly straight
//! windows (Chernov–Lesort's parameters, regular at κ = 0).
//!
//! Bounded time: `push` is O(1); `estimate` makes a fixed number of passes over the window
//! (at most [`MAX_ITERATIONS`] Levenberg–Marquardt evaluations and 20 Newton steps), and
//! nothing allocates after [`CurvatureEstimator::new`].

use drift_model::VehicleState;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Maximum Levenberg–Marquardt cost evaluations of the iterative fits
/// ([`Geometric`](CurvatureMethod::Geometric), [`Fused`](CurvatureMethod::Fused)) per
/// estimate.
pub const MAX_ITERATIONS: usize = 10;

/// Maximum Newton steps on the Taubin and Pratt characteristic polynomials.
const NEWTON_STEPS: usize = 20;

/// Below this RMS spread of the window's points about their centroid \[m\] (the car stands
/// still) the window carries no geometry: no estimate.
const MIN_SPREAD: f64 = 1e-6;

/// Curvature, in the scaled local frame (1/s units), below which a fit counts as straight for
/// the fused estimator's start (see [`CurvatureMethod::Fused`]).
const FLAT_CURVATURE: f64 = 1e-6;

/// Largest kinematic radius V/|ψ̇| used, in the scaled local frame (s units): caps the
/// radius of a straight (ψ̇ = 0) sample.
const MAX_KINEMATIC_RADIUS: f64 = 1e12;

/// One sample of the window: the estimated state the controller sees at one step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurvatureSample {
    /// Position x \[m\].
    pub x: f64,
    /// Position y \[m\].
    pub y: f64,
    /// World-frame velocity ẋ \[m/s\].
    pub vx: f64,
    /// World-frame velocity ẏ \[m/s\].
    pub vy: f64,
    /// Yaw rate ψ̇ \[rad/s\].
    pub yaw_rate: f64,
}

impl From<&VehicleState> for CurvatureSample {
    fn from(s: &VehicleState) -> Self {
        Self {
            x: s.x,
            y: s.y,
            vx: s.vx,
            vy: s.vy,
            yaw_rate: s.yaw_rate,
        }
    }
}

impl CurvatureSample {
    fn is_finite(&self) -> bool {
        [self.x, self.y, self.vx, self.vy, self.yaw_rate]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// How the curvature is estimated from the window. In TOML: `{ kind = "geometric" }`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum CurvatureMethod {
    /// Kåsa's algebraic fit: min Σ (u² + v² + B u + C v + D)² (A fixed to 1), on the centred
    /// data. One linear solve; the authors' car used it on T = 25. It is biased towards small
    /// circles on short, noisy arcs and cannot represent a line: exactly collinear points make
    /// its normal matrix singular (then κ = 0), but on a *noisy* straight window its curvature
    /// is about 2 M_vv/|M_vz|, heavy-tailed: with 1 mm noise on 10 points over 0.31 m, RMS
    /// 2.6 1/m where the other fits give 0.07 1/m. Prefer [`Taubin`](Self::Taubin) or better.
    Kasa,
    /// Pratt's algebraic fit: min Σ P_i² subject to B² + C² − 4AD = 1, with
    /// P_i = A z_i + B u_i + C v_i + D, z = u² + v². Solved as the generalised eigenproblem
    /// M a = η N a for its smallest η ≥ 0 by Newton on the characteristic polynomial from
    /// η = 0 (Chernov, *Circular and Linear Regression*, 2010, §5).
    Pratt,
    /// Taubin's algebraic fit: min Σ P_i² subject to mean |∇P_i|² = 4A² z̄ + B² + C² = 1
    /// (centred data), by Newton on its cubic characteristic polynomial from η = 0 (Chernov
    /// 2010, §5.9). The most accurate of the algebraic fits; the start of the geometric ones.
    Taubin,
    /// Geometric fit: min Σ d_i² over the orthogonal distances d_i, by Levenberg–Marquardt
    /// from the Taubin fit ([`MAX_ITERATIONS`] evaluations at most). For arcs up to about a
    /// half circle it uses Chernov and Lesort's parameters (A, D, θ) of the circle
    /// A z + B u + C v + D = 0 with B = E cos θ, C = E sin θ, E = √(1 + 4AD), in which
    ///
    /// ```text
    /// d_i = 2 P_i / (1 + √(1 + 4 A P_i)),
    /// ```
    ///
    /// regular for lines (A = 0); for longer arcs (centre near the centroid, where that
    /// parametrisation is singular) the centre c with R(c) = mean_i |p_i − c|. The default,
    /// as in the authors' simulations (T = 10).
    #[default]
    Geometric,
    /// The paper's fused fit: the centre c minimising
    ///
    /// ```text
    /// J(c) = Σ_i (R_geo,i − R)² + w Σ_i (R_kin,i − R)²,   R_geo,i = |p_i − c|,
    /// R_kin,i = V_i / |ψ̇_i|,   R(c) = Σ_i (R_geo,i + w R_kin,i) / ((1 + w) T),
    /// ```
    ///
    /// with w the [`kinematic_weight`](CurvatureParams::kinematic_weight) (the paper: w = 1,
    /// R = Σ (R_geo + R_kin)/(2T)), by Levenberg–Marquardt on c from the Taubin fit; κ = 1/R.
    ///
    /// Eliminating R, J(c) = Σ (R_geo,i − R̄_geo)² + T w/(1 + w) (R̄_geo − R̄_kin)² + const:
    /// a geometric fit plus a pull of the mean radius towards the mean kinematic radius. On a
    /// short window the geometric term hardly changes as the centre slides along the normal,
    /// so the pull wins and the estimate collapses to R̄_kin = mean V/|ψ̇|, the *yaw-rate*
    /// curvature, while the path curvature is (ψ̇ + β̇)/V (spec §4). The geometric term's
    /// stiffness against a change of curvature is about (κ L)⁴ times the kinematic one's
    /// (L the window's arc length), so w only matters below about (κ L)⁴: on the authors'
    /// 10 samples of a 10 m circle (κ L ≈ 0.03) that is w ≈ 1e-6. Measured in closed loop
    /// (the `paper()` preset, full-size car, fixed 10 m circle, 150 s): w = 1, 0.1 and 0.01
    /// give the same run (282 % radius error, no sustained drift), w = 0 holds R to 0.11 %;
    /// T = 50 with w = 1 still fails (335 %). w = 0 is the geometric fit.
    ///
    /// When both the geometry and the kinematics are straight (curvature below 10⁻⁶/s, s the
    /// window's RMS spread) the centre is at infinity; then κ is the fit's limit
    /// κ = (1 + w) κ_geo κ_kin / (κ_kin + w κ_geo) (the paper's R with R̄_geo = 1/κ_geo),
    /// κ_kin = 1/R̄_kin, which stays finite and tends to 0.
    Fused,
}

/// Configuration of the [`CurvatureEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurvatureParams {
    /// The fit. Default [`CurvatureMethod::Geometric`] (the authors' simulations).
    pub method: CurvatureMethod,
    /// Window length T. Default 10 samples, the authors' simulations (0.09 s of arc at
    /// 100 Hz); their car used Kåsa on 25.
    pub window: FitWindow,
    /// Weight w ∈ [0, 1] of the kinematic term of [`CurvatureMethod::Fused`] \[-\]: 1 is the
    /// paper (equal weights), 0 the geometric fit. Unused by the other methods. Default 1 (the
    /// paper); on short windows anything above about 1e-4 behaves like 1 (see
    /// [`CurvatureMethod::Fused`]).
    pub kinematic_weight: f64,
}

impl Default for CurvatureParams {
    fn default() -> Self {
        Self {
            method: CurvatureMethod::Geometric,
            window: FitWindow::Samples(10),
            kinematic_weight: 1.0,
        }
    }
}

/// The length of the fit window.
///
/// In TOML: `window = 60` (samples) or `window = { relative_noise = 0.0025 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FitWindow {
    /// A number of samples \[count\], ≥ 3.
    Samples(usize),
    /// The shortest window whose curvature noise is at most `relative_noise` of the curvature,
    /// resolved by the controller from its drift and the pose noise its filter is told about
    /// ([`FitWindow::resolve`]).
    Noise {
        /// Largest standard deviation of κ̂/κ from the pose noise [-], in (0, 1).
        relative_noise: f64,
    },
}

impl FitWindow {
    /// The window in samples \[count\] for a drift of radius `radius` \[m\] travelled at yaw
    /// rate `time_scale` \[rad/s\], sampled every `period` \[s\], with a position noise of
    /// standard deviation `position_noise` \[m\].
    ///
    /// A fit over N samples spanning an arc θ = N·Ω·T reads κ from the arc's sagitta
    /// R θ²/8; a noise σ averaged over N samples moves it by about σ/√N, so the relative
    /// noise is 8σ/(R θ² √N) and the shortest window that meets a bound ε is
    /// N = (8σ/(R ε) / (Ω T)²)^(2/5), at least 3 samples. [`FitWindow::Samples`] is returned
    /// as it is.
    #[must_use]
    pub fn resolve(self, radius: f64, time_scale: f64, period: f64, position_noise: f64) -> usize {
        match self {
            Self::Samples(n) => n,
            Self::Noise { relative_noise } => {
                let step = time_scale * period;
                let n =
                    (8.0 * position_noise / (radius * relative_noise) / (step * step)).powf(0.4);
                #[expect(
                    clippy::cast_possible_truncation,
                    clippy::cast_sign_loss,
                    reason = "clamped to a small positive count first"
                )]
                let samples = n.ceil().clamp(3.0, MAX_WINDOW as f64) as usize;
                samples
            }
        }
    }
}

/// Longest fit window \[samples\].
const MAX_WINDOW: usize = 100_000;

impl CurvatureParams {
    /// Checks the window (≥ 3 samples) and the weight (finite, in [0, 1]).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `window` or `kinematic_weight`.
    pub fn validate(&self) -> Result<()> {
        match self.window {
            FitWindow::Samples(n) if !(3..=MAX_WINDOW).contains(&n) => {
                return Err(Error::InvalidParameter {
                    name: "window".into(),
                    value: n as f64,
                    reason: "must be between 3 and 100000 samples (a circle needs three points)",
                });
            }
            FitWindow::Noise { relative_noise }
                if !(relative_noise > 0.0 && relative_noise < 1.0) =>
            {
                return Err(Error::InvalidParameter {
                    name: "relative_noise".into(),
                    value: relative_noise,
                    reason: "must be in (0, 1)",
                });
            }
            _ => {}
        }
        if !(0.0..=1.0).contains(&self.kinematic_weight) {
            return Err(Error::InvalidParameter {
                name: "kinematic_weight".into(),
                value: self.kinematic_weight,
                reason: "must be in [0, 1]",
            });
        }
        Ok(())
    }
}

/// A curvature estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurvatureEstimate {
    /// Signed path curvature κ \[1/m\]: > 0 counter-clockwise, ≈ 0 on a straight path.
    pub kappa: f64,
    /// Centre of the fitted circle \[m\]. Very far away on a nearly straight path; ±∞
    /// components (never NaN) when κ = 0 exactly.
    pub center: [f64; 2],
    /// RMS distance of the window's points to the reported circle (centre, radius 1/|κ|),
    /// or to the line when κ = 0 \[m\]. For [`CurvatureMethod::Fused`] the radius is the fused
    /// R, so the residual includes the geometric–kinematic disagreement.
    pub rms_residual: f64,
}

/// The window and the fit: push one [`CurvatureSample`] per control step, read
/// [`estimate`](Self::estimate).
///
/// ```
/// use drift_control::estimate::curvature::{CurvatureEstimator, CurvatureParams, CurvatureSample};
/// let mut est = CurvatureEstimator::new(CurvatureParams::default())?;
/// let (r, v) = (10.0_f64, 3.45); // counter-clockwise about the origin
/// for k in 0..10 {
///     assert!(est.estimate().is_none()); // until the window is full
///     let a = v / r * 0.01 * f64::from(k);
///     est.push(CurvatureSample {
///         x: r * a.cos(), y: r * a.sin(), vx: -v * a.sin(), vy: v * a.cos(), yaw_rate: v / r,
///     });
/// }
/// let fit = est.estimate().expect("window full");
/// assert!((fit.kappa - 0.1).abs() < 1e-9);
/// # Ok::<(), drift_control::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct CurvatureEstimator {
    params: CurvatureParams,
    /// Ring buffer of `params.window` samples.
    samples: Box<[CurvatureSample]>,
    /// Index the next sample goes to.
    next: usize,
    /// Number of samples held (≤ window).
    len: usize,
}

impl CurvatureEstimator {
    /// An empty window.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if `params` does not [validate](CurvatureParams::validate).
    pub fn new(params: CurvatureParams) -> Result<Self> {
        params.validate()?;
        let FitWindow::Samples(window) = params.window else {
            return Err(Error::InvalidParameter {
                name: "window".into(),
                value: f64::NAN,
                reason: "a window set by its noise is resolved by the controller \
                         (DriftController::estimator); give the estimator a number of samples",
            });
        };
        Ok(Self {
            params,
            samples: vec![CurvatureSample::default(); window].into_boxed_slice(),
            next: 0,
            len: 0,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn params(&self) -> &CurvatureParams {
        &self.params
    }

    /// Number of samples in the window \[count\].
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the window holds no sample.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether the window is full (estimates are available).
    #[must_use]
    pub fn is_full(&self) -> bool {
        self.len == self.samples.len()
    }

    /// Adds a sample, dropping the oldest once the window is full. O(1), no allocation.
    pub fn push(&mut self, sample: CurvatureSample) {
        self.samples[self.next] = sample;
        self.next = (self.next + 1) % self.samples.len();
        self.len = (self.len + 1).min(self.samples.len());
    }

    /// Empties the window.
    pub fn reset(&mut self) {
        self.next = 0;
        self.len = 0;
    }

    /// The window's samples, oldest first.
    fn window(&self) -> impl Iterator<Item = &CurvatureSample> + Clone {
        let n = self.samples.len();
        let start = if self.len == n { self.next } else { 0 };
        (0..self.len).map(move |i| &self.samples[(start + i) % n])
    }

    /// The curvature of the window, or `None` ("no estimate") while the window is not full,
    /// while it holds a non-finite sample, or when its points coincide (RMS spread below
    /// 1 µm: the car stands still). Otherwise always finite.
    #[must_use]
    pub fn estimate(&self) -> Option<CurvatureEstimate> {
        if !self.is_full() || !self.window().all(CurvatureSample::is_finite) {
            return None;
        }
        let frame = Frame::new(self.window())?;
        let points = || self.window().map(|s| frame.point(s));
        let fit = match self.params.method {
            CurvatureMethod::Kasa => Fit::Algebraic(algebraic(&frame.moments, Algebraic::Kasa)),
            CurvatureMethod::Pratt => Fit::Algebraic(algebraic(&frame.moments, Algebraic::Pratt)),
            CurvatureMethod::Taubin => Fit::Algebraic(algebraic(&frame.moments, Algebraic::Taubin)),
            CurvatureMethod::Geometric => {
                geometric(points, algebraic(&frame.moments, Algebraic::Taubin))
            }
            CurvatureMethod::Fused => fused(
                points,
                algebraic(&frame.moments, Algebraic::Taubin),
                self.params.kinematic_weight,
            ),
        };
        let estimate = frame.estimate(&fit, points);
        let finite = estimate.kappa.is_finite() && estimate.rms_residual.is_finite();
        finite.then_some(estimate)
    }
}

/// Mean moments of the window's points (u, v) in the local frame, z = u² + v².
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    uu: f64,
    vv: f64,
    uv: f64,
    uz: f64,
    vz: f64,
    zz: f64,
    /// Mean z = uu + vv (1 in the scaled frame, up to rounding).
    z: f64,
}

/// One sample in the local frame.
#[derive(Debug, Clone, Copy)]
struct Point {
    /// Position along the principal axis \[s\].
    u: f64,
    /// Position across it \[s\].
    v: f64,
    /// Velocity along u (rotated, not scaled) \[m/s\].
    vu: f64,
    /// Velocity along v \[m/s\].
    vv: f64,
    /// Kinematic radius V/|ψ̇| \[s\], capped at [`MAX_KINEMATIC_RADIUS`].
    kinematic_radius: f64,
    /// Yaw rate ψ̇ \[rad/s\].
    yaw_rate: f64,
}

impl Point {
    fn z(&self) -> f64 {
        self.u * self.u + self.v * self.v
    }
}

/// The local frame: centroid, principal axes, RMS spread, and the moments in it.
#[derive(Debug, Clone, Copy)]
struct Frame {
    origin: [f64; 2],
    /// cos and sin of the principal axis' angle.
    cos: f64,
    sin: f64,
    /// RMS distance from the centroid s \[m\].
    scale: f64,
    moments: Moments,
}

impl Frame {
    /// `None` when the points coincide (spread below [`MIN_SPREAD`]).
    fn new<'a>(samples: impl Iterator<Item = &'a CurvatureSample> + Clone) -> Option<Self> {
        let n = samples.clone().count() as f64;
        let (sx, sy) = samples
            .clone()
            .fold((0.0, 0.0), |(a, b), s| (a + s.x, b + s.y));
        let origin = [sx / n, sy / n];
        let (mut xx, mut yy, mut xy) = (0.0, 0.0, 0.0);
        for s in samples.clone() {
            let (dx, dy) = (s.x - origin[0], s.y - origin[1]);
            xx += dx * dx;
            yy += dy * dy;
            xy += dx * dy;
        }
        let (xx, yy, xy) = (xx / n, yy / n, xy / n);
        let scale = (xx + yy).sqrt();
        if scale.is_nan() || scale < MIN_SPREAD {
            return None;
        }
        // Principal axis: the major eigenvector of the scatter matrix.
        let angle = 0.5 * (2.0 * xy).atan2(xx - yy);
        let (sin, cos) = angle.sin_cos();
        let mut frame = Self {
            origin,
            cos,
            sin,
            scale,
            moments: Moments::default(),
        };
        let mut m = Moments::default();
        for s in samples {
            let p = frame.point(s);
            let z = p.z();
            m.uu += p.u * p.u;
            m.vv += p.v * p.v;
            m.uv += p.u * p.v;
            m.uz += p.u * z;
            m.vz += p.v * z;
            m.zz += z * z;
        }
        for value in [
            &mut m.uu, &mut m.vv, &mut m.uv, &mut m.uz, &mut m.vz, &mut m.zz,
        ] {
            *value /= n;
        }
        m.z = m.uu + m.vv;
        frame.moments = m;
        Some(frame)
    }

    /// `s` in the local frame.
    fn point(&self, s: &CurvatureSample) -> Point {
        let (dx, dy) = (s.x - self.origin[0], s.y - self.origin[1]);
        let speed = s.vx.hypot(s.vy);
        let radius = if speed < s.yaw_rate.abs() * MAX_KINEMATIC_RADIUS * self.scale {
            speed / s.yaw_rate.abs() / self.scale
        } else {
            MAX_KINEMATIC_RADIUS
        };
        Point {
            u: (self.cos * dx + self.sin * dy) / self.scale,
            v: (-self.sin * dx + self.cos * dy) / self.scale,
            vu: self.cos * s.vx + self.sin * s.vy,
            vv: -self.sin * s.vx + self.cos * s.vy,
            kinematic_radius: radius,
            yaw_rate: s.yaw_rate,
        }
    }

    /// A local-frame position back in the world \[m\].
    fn world(&self, u: f64, v: f64) -> [f64; 2] {
        let (u, v) = (u * self.scale, v * self.scale);
        [
            self.origin[0] + self.cos * u - self.sin * v,
            self.origin[1] + self.sin * u + self.cos * v,
        ]
    }

    /// The world-frame estimate of a local-frame fit, with the sign of the curvature from the
    /// direction of travel.
    fn estimate<I: Iterator<Item = Point>>(
        &self,
        fit: &Fit,
        points: impl Fn() -> I,
    ) -> CurvatureEstimate {
        match *fit {
            Fit::Algebraic(circle) => {
                let Circle { a, b, c, d } = circle.normalised();
                // Direction from p_i to the centre, times 2A: −(B, C) − 2A p_i (finite as A → 0).
                let sign = travel_sign(&points, |p| [-b - 2.0 * a * p.u, -c - 2.0 * a * p.v]);
                // (+ 0.0 turns the −0 of a line into +0.)
                let kappa = 2.0 * a * sign / self.scale + 0.0;
                let center = self.world(-b / (2.0 * a), -c / (2.0 * a));
                let center = if center.iter().all(|v| v.is_finite()) {
                    center
                } else {
                    // A line (or A so small that the centre overflows): the centre is at
                    // infinity along the normal (−B, −C); ±∞ per component, never NaN.
                    let far = |origin: f64, dir: f64| {
                        if dir == 0.0 {
                            origin
                        } else {
                            f64::INFINITY.copysign(dir)
                        }
                    };
                    let n = self.world(-b, -c);
                    [
                        far(self.origin[0], n[0] - self.origin[0]),
                        far(self.origin[1], n[1] - self.origin[1]),
                    ]
                };
                let (mut sum, mut n) = (0.0, 0.0);
                for p in points() {
                    let dist = circle_distance(&Circle { a, b, c, d }, &p);
                    sum += dist * dist;
                    n += 1.0;
                }
                CurvatureEstimate {
                    kappa,
                    center,
                    rms_residual: (sum / n).sqrt() * self.scale,
                }
            }
            Fit::Centre { center, radius } => {
                let sign = travel_sign(&points, |p| [center[0] - p.u, center[1] - p.v]);
                let (mut sum, mut n) = (0.0, 0.0);
                for p in points() {
                    let dist = (p.u - center[0]).hypot(p.v - center[1]) - radius;
                    sum += dist * dist;
                    n += 1.0;
                }
                CurvatureEstimate {
                    kappa: sign / (radius * self.scale),
                    center: self.world(center[0], center[1]),
                    rms_residual: (sum / n).sqrt() * self.scale,
                }
            }
        }
    }
}

/// The sign of Σ v_i × toward(p_i), with toward(p_i) ∝ c − p_i; where the velocities give 0
/// (the car reports none), the successive displacements stand in for them. +1 if both are 0.
fn travel_sign<I: Iterator<Item = Point>>(
    points: &impl Fn() -> I,
    toward: impl Fn(&Point) -> [f64; 2],
) -> f64 {
    let velocity: f64 = points()
        .map(|p| {
            let t = toward(&p);
            p.vu * t[1] - p.vv * t[0]
        })
        .sum();
    if velocity != 0.0 {
        return velocity.signum();
    }
    let mut displacement = 0.0;
    let mut previous: Option<Point> = None;
    for p in points() {
        if let Some(q) = previous {
            let t = toward(&p);
            displacement += (p.u - q.u) * t[1] - (p.v - q.v) * t[0];
        }
        previous = Some(p);
    }
    if displacement < 0.0 { -1.0 } else { 1.0 }
}

/// A circle or line A z + B u + C v + D = 0 in the local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Circle {
    a: f64,
    b: f64,
    c: f64,
    d: f64,
}

impl Circle {
    /// The line v = 0 (the principal axis): the fit of collinear points.
    const AXIS: Self = Self {
        a: 0.0,
        b: 0.0,
        c: 1.0,
        d: 0.0,
    };

    /// Scaled so that B² + C² − 4AD = 1 (Pratt's normalisation, in which |κ| = 2|A|); the
    /// principal axis if that is impossible (a degenerate fit).
    fn normalised(&self) -> Self {
        let norm = self.b * self.b + self.c * self.c - 4.0 * self.a * self.d;
        if !(norm > 0.0 && norm.is_finite()) {
            return Self::AXIS;
        }
        let k = norm.sqrt().recip();
        let scaled = Self {
            a: self.a * k,
            b: self.b * k,
            c: self.c * k,
            d: self.d * k,
        };
        if [scaled.a, scaled.b, scaled.c, scaled.d]
            .iter()
            .all(|v| v.is_finite())
        {
            scaled
        } else {
            Self::AXIS
        }
    }
}

/// Signed orthogonal distance of `p` to the normalised `circle` (B² + C² − 4AD = 1),
/// d = 2P/(1 + √(1 + 4AP)) with P = A z + B u + C v + D and 1 + 4AP = |∇P|².
fn circle_distance(circle: &Circle, p: &Point) -> f64 {
    let Circle { a, b, c, d } = *circle;
    let value = a * p.z() + b * p.u + c * p.v + d;
    let gradient = (2.0 * a * p.u + b).hypot(2.0 * a * p.v + c);
    2.0 * value / (1.0 + gradient)
}

/// A fit's result in the local frame.
#[derive(Debug, Clone, Copy)]
enum Fit {
    /// A circle or line in algebraic form.
    Algebraic(Circle),
    /// A centre and radius (the iterative fits on strongly curved windows).
    Centre { center: [f64; 2], radius: f64 },
}

/// The algebraic fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Algebraic {
    Kasa,
    Pratt,
    Taubin,
}

/// An algebraic fit on the local-frame moments.
///
/// Eliminating D from M a = η N a (D = −z̄A for Kåsa and Taubin, D = −(z̄ + 2η)A for Pratt)
/// leaves K(η) (A, B, C)ᵀ = 0 with the symmetric
///
/// ```text
/// K(η) = ⎡ k(η)  M_uz      M_vz     ⎤   k(η) = M_zz − z̄² − 4η z̄    (Taubin)
///        ⎢ M_uz  M_uu − η  M_uv     ⎥   k(η) = M_zz − (z̄ + 2η)²    (Pratt)
///        ⎣ M_vz  M_uv      M_vv − η ⎦
/// ```
///
/// and η the smallest non-negative root of det K(η) (a cubic for Taubin, a quartic for
/// Pratt), found by Newton from 0. (A, B, C) is K's null vector, the largest cross product of
/// two of its rows, which stays well defined (A → 0) for collinear points. Kåsa solves the
/// last two rows at η = 0 (its normal equations with A = 1): their cross product.
fn algebraic(m: &Moments, method: Algebraic) -> Circle {
    let var_z = m.zz - m.z * m.z;
    let k = |eta: f64| match method {
        Algebraic::Taubin | Algebraic::Kasa => (var_z - 4.0 * eta * m.z, -4.0 * m.z),
        Algebraic::Pratt => {
            let t = m.z + 2.0 * eta;
            (m.zz - t * t, -4.0 * t)
        }
    };
    let eta = match method {
        Algebraic::Kasa => 0.0,
        Algebraic::Taubin | Algebraic::Pratt => {
            // det K(η) = k(η) Δ(η) − M_uz² (M_vv − η) − M_vz² (M_uu − η) + 2 M_uz M_vz M_uv,
            // Δ(η) = (M_uu − η)(M_vv − η) − M_uv².
            let det = |eta: f64| {
                let (k, dk) = k(eta);
                let delta = (m.uu - eta) * (m.vv - eta) - m.uv * m.uv;
                let d_delta = 2.0 * eta - m.uu - m.vv;
                let value = k * delta - m.uz * m.uz * (m.vv - eta) - m.vz * m.vz * (m.uu - eta)
                    + 2.0 * m.uz * m.vz * m.uv;
                let slope = dk * delta + k * d_delta + m.uz * m.uz + m.vz * m.vz;
                (value, slope)
            };
            smallest_root(det)
        }
    };
    let (k11, _) = k(eta);
    let r1 = SVector::<f64, 3>::new(k11, m.uz, m.vz);
    let r2 = SVector::<f64, 3>::new(m.uz, m.uu - eta, m.uv);
    let r3 = SVector::<f64, 3>::new(m.vz, m.uv, m.vv - eta);
    let null = if method == Algebraic::Kasa {
        r2.cross(&r3)
    } else {
        let candidates = [r1.cross(&r2), r1.cross(&r3), r2.cross(&r3)];
        let mut best = candidates[0];
        for c in candidates {
            if c.norm_squared() > best.norm_squared() {
                best = c;
            }
        }
        best
    };
    let norm_squared = null.norm_squared();
    if norm_squared.is_nan() || norm_squared <= 0.0 {
        return Circle::AXIS;
    }
    let (a, b, c) = (null[0], null[1], null[2]);
    let d = match method {
        Algebraic::Kasa | Algebraic::Taubin => -m.z * a,
        Algebraic::Pratt => -(m.z + 2.0 * eta) * a,
    };
    Circle { a, b, c, d }
}

/// The smallest non-negative root of `f` (value, slope) by Newton from 0, stopping when a
/// step would go negative, stops decreasing |f| (the rounding floor) or converges
/// (Chernov's safeguards).
fn smallest_root(f: impl Fn(f64) -> (f64, f64)) -> f64 {
    let mut x = 0.0;
    let (mut y, mut slope) = f(x);
    for _ in 0..NEWTON_STEPS {
        if y == 0.0 || slope == 0.0 {
            break;
        }
        let next = x - y / slope;
        if !(next >= 0.0 && next.is_finite()) {
            break;
        }
        let (y_next, slope_next) = f(next);
        if y_next.abs() > y.abs() {
            break;
        }
        let converged = (next - x).abs() <= 1e-15 * next.abs();
        (x, y, slope) = (next, y_next, slope_next);
        if converged {
            break;
        }
    }
    x
}

/// Solves the damped normal equations (H + λ diag H) δ = −g; `None` if not positive
/// definite.
fn damped_step<const N: usize>(
    h: &SMatrix<f64, N, N>,
    g: &SVector<f64, N>,
    lambda: f64,
) -> Option<SVector<f64, N>> {
    let mut damped = *h;
    let trace = h.trace();
    for i in 0..N {
        damped[(i, i)] += lambda * (h[(i, i)] + 1e-12 * trace);
    }
    let step = damped.cholesky()?.solve(&(-g));
    step.iter().all(|v| v.is_finite()).then_some(step)
}

/// Levenberg–Marquardt on `N` parameters: `evaluate(x)` gives (cost, JᵀJ, Jᵀr) or `None`
/// outside the domain; at most [`MAX_ITERATIONS`] evaluations after the start. Every
/// accepted step lowers the cost, so the result is never worse than `start`.
fn levenberg_marquardt<const N: usize>(
    start: SVector<f64, N>,
    evaluate: impl Fn(&SVector<f64, N>) -> Option<(f64, SMatrix<f64, N, N>, SVector<f64, N>)>,
) -> SVector<f64, N> {
    let Some((mut cost, mut h, mut g)) = evaluate(&start) else {
        return start;
    };
    let mut x = start;
    let mut lambda = 1e-6;
    for _ in 0..MAX_ITERATIONS {
        if cost == 0.0 {
            break;
        }
        let Some(step) = damped_step(&h, &g, lambda) else {
            lambda *= 10.0;
            continue;
        };
        let candidate = x + step;
        match evaluate(&candidate) {
            Some((c, hc, gc)) if c < cost => {
                let small = step.norm() <= 1e-13 * (1.0 + x.norm());
                (x, cost, h, g) = (candidate, c, hc, gc);
                lambda = (lambda * 0.1).max(1e-12);
                if small {
                    break;
                }
            }
            _ => {
                lambda *= 10.0;
                if step.norm() <= 1e-15 * (1.0 + x.norm()) {
                    break;
                }
            }
        }
    }
    x
}

/// The geometric fit from the Taubin circle `start` (see [`CurvatureMethod::Geometric`]).
fn geometric<I: Iterator<Item = Point>>(points: impl Fn() -> I, start: Circle) -> Fit {
    let start = start.normalised();
    let e_squared = start.b * start.b + start.c * start.c;
    if e_squared < 0.25 {
        // Centre within half a radius of the centroid: more than about half a circle.
        if start.a != 0.0 {
            let center = [-start.b / (2.0 * start.a), -start.c / (2.0 * start.a)];
            return centre_fit(&points, center, 0.0);
        }
    }
    // Chernov–Lesort parameters x = (A, D, θ).
    let theta = start.c.atan2(start.b);
    let x0 = SVector::<f64, 3>::new(start.a, start.d, theta);
    let circle_of = |x: &SVector<f64, 3>| {
        let e2 = 1.0 + 4.0 * x[0] * x[1];
        (e2 > 0.0).then(|| {
            let e = e2.sqrt();
            let (s, c) = x[2].sin_cos();
            (
                Circle {
                    a: x[0],
                    b: e * c,
                    c: e * s,
                    d: x[1],
                },
                e,
                c,
                s,
            )
        })
    };
    let evaluate = |x: &SVector<f64, 3>| {
        let (circle, e, cos, sin) = circle_of(x)?;
        let (mut cost, mut h, mut g) = (0.0, SMatrix::<f64, 3, 3>::zeros(), SVector::zeros());
        for p in points() {
            let dist = circle_distance(&circle, &p);
            let q = (2.0 * circle.a * p.u + circle.b).hypot(2.0 * circle.a * p.v + circle.c);
            if q == 0.0 {
                return None; // a point at the centre: no gradient
            }
            let along = p.u * cos + p.v * sin;
            let across = -p.u * sin + p.v * cos;
            // ∂d/∂A = (z + 2D u'/E − d²)/Q, ∂d/∂D = (1 + 2A u'/E)/Q, ∂d/∂θ = E w'/Q.
            let j = SVector::<f64, 3>::new(
                (p.z() + 2.0 * circle.d * along / e - dist * dist) / q,
                (1.0 + 2.0 * circle.a * along / e) / q,
                e * across / q,
            );
            cost += dist * dist;
            h += j * j.transpose();
            g += j * dist;
        }
        cost.is_finite().then_some((cost, h, g))
    };
    let x = levenberg_marquardt(x0, evaluate);
    match circle_of(&x) {
        Some((circle, ..)) => Fit::Algebraic(circle),
        None => Fit::Algebraic(start),
    }
}

/// Levenberg–Marquardt on the centre c (local frame) of
/// J(c) = Σ (ρ_i − R)² + w Σ (k_i − R)², ρ_i = |p_i − c|, k_i the kinematic radii,
/// R(c) = (Σ ρ_i + w Σ k_i)/((1 + w) T); w = 0 is the geometric fit (R = mean ρ).
///
/// With u_i = (p_i − c)/ρ_i and ū their mean, ∂R/∂c = −ū/(1 + w), so the Jacobian rows are
/// −u_i + ū/(1 + w) for the geometric residuals and √w ū/(1 + w) for the kinematic ones.
fn centre_fit<I: Iterator<Item = Point>>(points: &impl Fn() -> I, start: [f64; 2], w: f64) -> Fit {
    let radius_at = |c: &SVector<f64, 2>| {
        let (mut rho, mut kin, mut n) = (0.0, 0.0, 0.0);
        for p in points() {
            rho += (p.u - c[0]).hypot(p.v - c[1]);
            kin += p.kinematic_radius;
            n += 1.0;
        }
        (rho + w * kin) / ((1.0 + w) * n)
    };
    let evaluate = |c: &SVector<f64, 2>| {
        let r = radius_at(c);
        let (mut mean_u, mut n) = (SVector::<f64, 2>::zeros(), 0.0);
        for p in points() {
            let rho = (p.u - c[0]).hypot(p.v - c[1]);
            if rho > 0.0 {
                mean_u += SVector::<f64, 2>::new(p.u - c[0], p.v - c[1]) / rho;
            }
            n += 1.0;
        }
        mean_u /= n;
        let pull = mean_u / (1.0 + w);
        let (mut cost, mut h, mut g) = (0.0, SMatrix::<f64, 2, 2>::zeros(), SVector::zeros());
        let mut kinematic_sum = 0.0;
        for p in points() {
            let offset = SVector::<f64, 2>::new(p.u - c[0], p.v - c[1]);
            let rho = offset.norm();
            let u = if rho > 0.0 { offset / rho } else { offset };
            let j = pull - u;
            let residual = rho - r;
            let kinematic = p.kinematic_radius - r;
            cost += residual * residual + w * kinematic * kinematic;
            h += j * j.transpose();
            g += j * residual;
            kinematic_sum += kinematic;
        }
        h += pull * pull.transpose() * (w * n);
        g += pull * (w * kinematic_sum);
        (cost.is_finite() && r > 0.0).then_some((cost, h, g))
    };
    let c = levenberg_marquardt(SVector::<f64, 2>::new(start[0], start[1]), evaluate);
    Fit::Centre {
        center: [c[0], c[1]],
        radius: radius_at(&c),
    }
}

/// The paper's fused fit (see [`CurvatureMethod::Fused`]) from the Taubin circle `taubin`.
fn fused<I: Iterator<Item = Point>>(points: impl Fn() -> I, taubin: Circle, w: f64) -> Fit {
    let taubin = taubin.normalised();
    let geometric_curvature = 2.0 * taubin.a.abs();
    let (mut kin, mut n, mut yaw_rate) = (0.0, 0.0, 0.0);
    let (mut mean_vu, mut mean_vv) = (0.0, 0.0);
    for p in points() {
        kin += p.kinematic_radius;
        n += 1.0;
        mean_vu += p.vu;
        mean_vv += p.vv;
        yaw_rate += p.yaw_rate;
    }
    let mean_kinematic = kin / n;
    let kinematic_curvature = mean_kinematic.recip();
    if geometric_curvature < FLAT_CURVATURE && kinematic_curvature < FLAT_CURVATURE {
        let denominator = kinematic_curvature + w * geometric_curvature;
        let kappa = if denominator > 0.0 {
            (1.0 + w) * geometric_curvature * kinematic_curvature / denominator
        } else {
            0.0
        };
        // The Taubin circle with its curvature replaced: A = κ/2 in the normalised form.
        let a = 0.5 * kappa * taubin.a.signum();
        return Fit::Algebraic(Circle { a, ..taubin });
    }
    let start = if geometric_curvature >= FLAT_CURVATURE {
        [-taubin.b / (2.0 * taubin.a), -taubin.c / (2.0 * taubin.a)]
    } else {
        // Straight geometry, curved kinematics: start at the kinematic radius on the side the
        // yaw rate turns to (left of the mean travel direction for ψ̇ > 0).
        let speed = mean_vu.hypot(mean_vv).max(f64::MIN_POSITIVE);
        let side = if yaw_rate < 0.0 { -1.0 } else { 1.0 };
        let reach = side * mean_kinematic / speed;
        [-mean_vv * reach, mean_vu * reach]
    };
    centre_fit(&points, start, w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use drift_model::TireParams;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use rand_pcg::Pcg64;
    use std::f64::consts::PI;

    const ALL: [CurvatureMethod; 5] = [
        CurvatureMethod::Kasa,
        CurvatureMethod::Pratt,
        CurvatureMethod::Taubin,
        CurvatureMethod::Geometric,
        CurvatureMethod::Fused,
    ];

    /// `n` samples every `dt` \[s\] at `speed` \[m/s\] on the circle (`center`, `radius`) from the
    /// polar angle `start` \[rad\], counter-clockwise if `ccw`; exact velocity and yaw rate V/R.
    fn arc(
        center: [f64; 2],
        radius: f64,
        speed: f64,
        dt: f64,
        n: usize,
        ccw: bool,
        start: f64,
    ) -> Vec<CurvatureSample> {
        let turn = if ccw { 1.0 } else { -1.0 };
        (0..n)
            .map(|k| {
                let a = start + turn * speed / radius * dt * k as f64;
                CurvatureSample {
                    x: center[0] + radius * a.cos(),
                    y: center[1] + radius * a.sin(),
                    vx: -turn * speed * a.sin(),
                    vy: turn * speed * a.cos(),
                    yaw_rate: turn * speed / radius,
                }
            })
            .collect()
    }

    fn estimator(method: CurvatureMethod, window: usize) -> CurvatureEstimator {
        CurvatureEstimator::new(CurvatureParams {
            method,
            window: FitWindow::Samples(window),
            ..CurvatureParams::default()
        })
        .unwrap()
    }

    fn fit(method: CurvatureMethod, samples: &[CurvatureSample]) -> Option<CurvatureEstimate> {
        let mut est = estimator(method, samples.len());
        for s in samples {
            est.push(*s);
        }
        est.estimate()
    }

    #[test]
    fn a_window_set_by_its_noise_is_the_shortest_that_meets_its_bound() {
        // The predicted relative noise 8σ/(R θ² √N) of N samples over θ = N·Ω·T.
        let noise = |n: usize, radius: f64, step: f64, sigma: f64| {
            #[expect(clippy::cast_precision_loss, reason = "small counts")]
            let n = n as f64;
            8.0 * sigma / (radius * (n * step).powi(2) * n.sqrt())
        };
        let bound = 0.0025;
        let window = FitWindow::Noise {
            relative_noise: bound,
        };
        // The full-size car at R 10 m and 20 m, the rc10 at R 1 m; 1 mm and 4 mm of noise.
        for (radius, omega, sigma) in [
            (10.0, 0.345, 0.001),
            (20.0, 0.245, 0.001),
            (1.0, 1.156, 0.001),
            (10.0, 0.345, 0.004),
        ] {
            let n = window.resolve(radius, omega, 0.01, sigma);
            let step = omega * 0.01;
            assert!(
                noise(n, radius, step, sigma) <= bound * (1.0 + 1e-9),
                "{radius} {n}"
            );
            assert!(
                noise(n - 1, radius, step, sigma) > bound,
                "{radius} {n}: not the shortest"
            );
        }
        assert_eq!(FitWindow::Samples(17).resolve(10.0, 0.345, 0.01, 0.001), 17);
    }

    #[test]
    fn no_estimate_until_the_window_is_full() {
        let samples = arc([0.0, 0.0], 10.0, 3.45, 0.01, 10, true, 0.0);
        for method in ALL {
            let mut est = estimator(method, 10);
            for s in &samples {
                assert!(est.estimate().is_none() && !est.is_full());
                est.push(*s);
            }
            assert!(est.is_full() && est.estimate().is_some());
            est.reset();
            assert!(est.is_empty() && est.estimate().is_none());
        }
    }

    #[test]
    fn exact_on_a_true_circle_every_method_both_directions() {
        // (centre, R, V, dt, n): the authors' short window (10 points, 0.09 s of a 10 m circle
        // at 3.45 m/s), the same far from the origin, the car's Kåsa window (25), an rc-sized
        // circle, and a window holding more than a whole lap (the geometric fit's long-arc
        // branch).
        let cases = [
            ([0.0, 0.0], 10.0, 3.45, 0.01, 10),
            ([1000.0, -500.0], 10.0, 3.45, 0.01, 10),
            ([3.0, 4.0], 10.0, 3.45, 0.01, 25),
            ([-1.0, 0.5], 1.0, 1.15, 0.01, 30),
            ([20.0, -7.0], 5.0, 3.0, 0.11, 100),
        ];
        let mut worst: f64 = 0.0;
        for (center, radius, speed, dt, n) in cases {
            for ccw in [true, false] {
                for start in [0.3, 2.0, -2.9] {
                    let samples = arc(center, radius, speed, dt, n, ccw, start);
                    let truth = if ccw { 1.0 / radius } else { -1.0 / radius };
                    for method in ALL {
                        let e = fit(method, &samples).unwrap();
                        let error = (e.kappa - truth).abs() / truth.abs();
                        worst = worst.max(error);
                        assert!(
                            error < 1e-9,
                            "{method:?} {center:?} R {radius} n {n} ccw {ccw}: {e:?}"
                        );
                        let centre_error = (e.center[0] - center[0]).hypot(e.center[1] - center[1]);
                        assert!(
                            centre_error < 1e-6 * radius,
                            "{method:?}: centre {:?}",
                            e.center
                        );
                        assert!(e.rms_residual < 1e-9, "{method:?}: {}", e.rms_residual);
                    }
                }
            }
        }
        eprintln!("worst relative curvature error on exact circles: {worst:.1e}");
    }

    /// `n` samples every `dt` at `speed` along the line through `p0` with heading `heading`.
    fn line(p0: [f64; 2], heading: f64, speed: f64, dt: f64, n: usize) -> Vec<CurvatureSample> {
        let (s, c) = heading.sin_cos();
        (0..n)
            .map(|k| {
                let d = speed * dt * k as f64;
                CurvatureSample {
                    x: p0[0] + d * c,
                    y: p0[1] + d * s,
                    vx: speed * c,
                    vy: speed * s,
                    yaw_rate: 0.0,
                }
            })
            .collect()
    }

    #[test]
    fn straight_line_gives_zero_curvature() {
        for (p0, heading) in [
            ([0.0, 0.0], 0.0),
            ([0.0, 0.0], PI / 2.0),
            ([1.0, 2.0], 0.3),
            ([1000.0, -500.0], -2.2),
            ([-3.0, 7.0], PI / 4.0),
        ] {
            for n in [10, 25] {
                let samples = line(p0, heading, 3.45, 0.01, n);
                for method in ALL {
                    let e = fit(method, &samples).unwrap();
                    assert!(
                        e.kappa.is_finite() && e.kappa.abs() < 1e-6,
                        "{method:?}: {e:?}"
                    );
                    assert!(!e.center[0].is_nan() && !e.center[1].is_nan(), "{e:?}");
                    assert!(e.rms_residual < 1e-9, "{e:?}");
                }
            }
        }
    }

    /// Standard deviation of κ from fitting v = c0 + c1 u + (κ/2) u² by least squares to
    /// points at `u` with noise `sigma` across the line: 2σ √\[(XᵀX)⁻¹\]₃₃. The geometric fit
    /// (and Pratt's and Taubin's, which agree with it to first order in the noise) reduce to
    /// this on a nearly straight window; Kåsa does not (see below).
    fn curvature_noise(u: &[f64], sigma: f64) -> f64 {
        let mut xtx = SMatrix::<f64, 3, 3>::zeros();
        for &x in u {
            let row = SVector::<f64, 3>::new(1.0, x, x * x);
            xtx += row * row.transpose();
        }
        2.0 * sigma * xtx.try_inverse().unwrap()[(2, 2)].sqrt()
    }

    /// Kåsa in the local frame equals Kåsa solved directly on the raw coordinates.
    #[test]
    fn kasa_matches_brute_force() {
        let noise = Normal::new(0.0, 1e-3).unwrap();
        let mut rng = Pcg64::seed_from_u64(11);
        for _ in 0..20 {
            let mut samples = line([2.0, -1.0], 0.7, 3.45, 0.01, 10);
            for s in &mut samples {
                s.x += noise.sample(&mut rng);
                s.y += noise.sample(&mut rng);
            }
            // min Σ (x² + y² + B x + C y + D)² directly.
            let mut ata = SMatrix::<f64, 3, 3>::zeros();
            let mut atb = SVector::<f64, 3>::zeros();
            for s in &samples {
                let row = SVector::<f64, 3>::new(s.x, s.y, 1.0);
                ata += row * row.transpose();
                atb -= row * (s.x * s.x + s.y * s.y);
            }
            let sol = ata.lu().solve(&atb).unwrap();
            let r = (sol[0] * sol[0] / 4.0 + sol[1] * sol[1] / 4.0 - sol[2]).sqrt();
            let k = fit(CurvatureMethod::Kasa, &samples).unwrap().kappa;
            assert!(((1.0 / r) - k.abs()).abs() < 1e-6 * k.abs().max(1.0));
        }
    }

    #[test]
    fn straight_line_with_millimetre_noise() {
        // The authors' window: 10 points 34.5 mm apart. 1 mm of noise across the line alone
        // gives σ_κ = 0.073 1/m: most of the 0.1 1/m of their drift circle. A 10-point window
        // at 100 Hz needs positions far better than 1 mm (the Kalman filter's smoothing) to
        // measure a 10 m radius.
        let (n, spacing, sigma) = (10, 0.0345, 1e-3);
        let u: Vec<f64> = (0..n).map(|k| spacing * k as f64).collect();
        let sigma_kappa = curvature_noise(&u, sigma);
        assert!((sigma_kappa - 0.0731).abs() < 1e-4, "{sigma_kappa}");
        let noise = Normal::new(0.0, sigma).unwrap();
        for method in ALL {
            let mut rng = Pcg64::seed_from_u64(11);
            let (mut sum, mut max, runs) = (0.0, 0.0_f64, 400);
            for _ in 0..runs {
                let mut samples = line([2.0, -1.0], 0.7, 3.45, 0.01, n);
                for s in &mut samples {
                    s.x += noise.sample(&mut rng);
                    s.y += noise.sample(&mut rng);
                }
                let k = fit(method, &samples).unwrap().kappa;
                sum += k * k;
                max = max.max(k.abs());
            }
            let rms = (sum / f64::from(runs)).sqrt();
            eprintln!("{method:?}: RMS κ {rms:.4} 1/m, max {max:.3} (σ_κ {sigma_kappa:.4})");
            match method {
                // Kåsa cannot represent a line: on a noisy straight window its curvature is
                // ≈ 2 M_vv/|M_vz| (noise power over a noise moment), heavy-tailed and far from
                // 0 (measured: RMS 2.6 1/m, max 10 1/m, i.e. radii of 0.1–4 m). Finite is all
                // it guarantees here; the brute-force test above shows this is Kåsa itself.
                CurvatureMethod::Kasa => continue,
                _ => assert!(max < 5.0 * sigma_kappa, "{method:?}: max {max}"),
            }
            if method == CurvatureMethod::Fused {
                // ψ̇ = 0: the kinematic term pulls the radius to infinity.
                assert!(rms < 0.01 * sigma_kappa, "{method:?}: {rms}");
            } else {
                // 400 runs: the RMS of a Gaussian is within ±7 % of σ at 95 %; ±15 % allows for
                // the fits' second-order differences.
                assert!(
                    (0.85..1.15).contains(&(rms / sigma_kappa)),
                    "{method:?}: {rms}"
                );
            }
        }
    }

    /// Mean |κ − κ_true| of `method` over `runs` seeded noisy windows.
    fn mean_error(
        method: CurvatureMethod,
        runs: u64,
        samples: &[CurvatureSample],
        sigma: f64,
        truth: f64,
    ) -> f64 {
        let noise = Normal::new(0.0, sigma).unwrap();
        let mut total = 0.0;
        for seed in 0..runs {
            let mut rng = Pcg64::seed_from_u64(seed);
            let mut noisy = samples.to_vec();
            for s in &mut noisy {
                s.x += noise.sample(&mut rng);
                s.y += noise.sample(&mut rng);
            }
            total += (fit(method, &noisy).unwrap().kappa - truth).abs();
        }
        total / runs as f64
    }

    #[test]
    fn geometric_beats_kasa_on_noisy_circles() {
        // The authors' car (Kåsa on 25 samples of a 1 m circle at 1.15 m/s, 1 mm noise) and a
        // longer arc with more noise (a quarter circle of 1 m, 40 points, 2 cm noise).
        for (n, dt, sigma) in [(25, 0.01, 1e-3), (40, 0.034, 0.02)] {
            let samples = arc([0.5, -0.2], 1.0, 1.15, dt, n, true, 0.4);
            let kasa = mean_error(CurvatureMethod::Kasa, 300, &samples, sigma, 1.0);
            let taubin = mean_error(CurvatureMethod::Taubin, 300, &samples, sigma, 1.0);
            let pratt = mean_error(CurvatureMethod::Pratt, 300, &samples, sigma, 1.0);
            let geometric = mean_error(CurvatureMethod::Geometric, 300, &samples, sigma, 1.0);
            eprintln!(
                "n {n} σ {sigma}: mean |κ error| Kåsa {kasa:.4}, Pratt {pratt:.4}, \
                 Taubin {taubin:.4}, geometric {geometric:.4} 1/m"
            );
            assert!(geometric < kasa, "geometric {geometric} vs Kåsa {kasa}");
        }
    }

    #[test]
    fn fused_with_zero_weight_is_the_geometric_fit() {
        let noise = Normal::new(0.0, 2e-3).unwrap();
        let mut rng = Pcg64::seed_from_u64(9);
        for ccw in [true, false] {
            let mut samples = arc([4.0, 1.0], 10.0, 3.45, 0.02, 40, ccw, 1.0);
            for s in &mut samples {
                s.x += noise.sample(&mut rng);
                s.y += noise.sample(&mut rng);
            }
            let geometric = fit(CurvatureMethod::Geometric, &samples).unwrap();
            let mut est = CurvatureEstimator::new(CurvatureParams {
                method: CurvatureMethod::Fused,
                window: FitWindow::Samples(samples.len()),
                kinematic_weight: 0.0,
            })
            .unwrap();
            for s in &samples {
                est.push(*s);
            }
            let fused = est.estimate().unwrap();
            let diff = (fused.kappa - geometric.kappa).abs() / geometric.kappa.abs();
            assert!(diff < 1e-6, "{geometric:?} vs {fused:?}");
            assert!((fused.rms_residual - geometric.rms_residual).abs() < 1e-9);
        }
    }

    #[test]
    fn fused_leans_on_the_yaw_rate_on_a_short_window() {
        // The path is a 10 m circle, but the yaw rate says 8 m (β̇ ≠ 0 in a transient): on the
        // authors' 10-point window the paper's fused estimate is nearly the yaw-rate curvature
        // (spec §4); a small weight moves it back towards the geometry.
        let mut samples = arc([0.0, 0.0], 10.0, 3.45, 0.01, 10, true, 0.0);
        for s in &mut samples {
            s.yaw_rate = 3.45 / 8.0;
        }
        let fused = |w: f64| {
            let mut est = CurvatureEstimator::new(CurvatureParams {
                method: CurvatureMethod::Fused,
                window: FitWindow::Samples(10),
                kinematic_weight: w,
            })
            .unwrap();
            for s in &samples {
                est.push(*s);
            }
            est.estimate().unwrap().kappa
        };
        let (paper, light, none) = (fused(1.0), fused(1e-6), fused(0.0));
        eprintln!("fused κ: w = 1 {paper:.5}, w = 1e-6 {light:.5}, w = 0 {none:.5} 1/m");
        assert!((paper - 1.0 / 8.0).abs() < 1e-3, "{paper}");
        assert!((none - 0.1).abs() < 1e-9, "{none}");
        assert!(light > none && light < paper);
    }

    /// The paper's objective J(c) in world coordinates, written independently of the solver.
    fn fused_objective(samples: &[CurvatureSample], c: [f64; 2], w: f64) -> f64 {
        let rho: Vec<f64> = samples
            .iter()
            .map(|s| (s.x - c[0]).hypot(s.y - c[1]))
            .collect();
        let kin: Vec<f64> = samples
            .iter()
            .map(|s| s.vx.hypot(s.vy) / s.yaw_rate.abs())
            .collect();
        let n = samples.len() as f64;
        let r = (rho.iter().sum::<f64>() + w * kin.iter().sum::<f64>()) / ((1.0 + w) * n);
        rho.iter().map(|g| (g - r).powi(2)).sum::<f64>()
            + w * kin.iter().map(|k| (k - r).powi(2)).sum::<f64>()
    }

    #[test]
    fn fused_finds_the_minimum_of_the_papers_objective() {
        // Noisy positions and yaw rates whose radius disagrees with the path's, on windows of
        // 10 and 50: the returned centre beats every neighbour from 1 mm to 1 m away, and
        // κ = 1/R(c) at that centre.
        let mut rng = Pcg64::seed_from_u64(21);
        let position = Normal::new(0.0, 1e-3).unwrap();
        let rate = Normal::new(0.0, 0.02).unwrap();
        for (n, w) in [(10, 1.0), (50, 1.0), (50, 0.3), (10, 0.05)] {
            let mut samples = arc([2.0, -3.0], 10.0, 3.45, 0.01, n, true, 0.5);
            for s in &mut samples {
                s.x += position.sample(&mut rng);
                s.y += position.sample(&mut rng);
                s.yaw_rate = 3.45 / 9.0 * (1.0 + rate.sample(&mut rng));
            }
            let mut est = CurvatureEstimator::new(CurvatureParams {
                method: CurvatureMethod::Fused,
                window: FitWindow::Samples(n),
                kinematic_weight: w,
            })
            .unwrap();
            for s in &samples {
                est.push(*s);
            }
            let e = est.estimate().unwrap();
            let best = fused_objective(&samples, e.center, w);
            for step in [1e-3, 1e-2, 0.1, 1.0] {
                for k in 0..16 {
                    let a = f64::from(k) * PI / 8.0;
                    let c = [e.center[0] + step * a.cos(), e.center[1] + step * a.sin()];
                    let j = fused_objective(&samples, c, w);
                    assert!(
                        best <= j * (1.0 + 1e-9),
                        "n {n} w {w}: J {best} > {j} at {step} m"
                    );
                }
            }
            let rho: f64 = samples
                .iter()
                .map(|s| (s.x - e.center[0]).hypot(s.y - e.center[1]))
                .sum();
            let kin: f64 = samples
                .iter()
                .map(|s| s.vx.hypot(s.vy) / s.yaw_rate.abs())
                .sum();
            let r = (rho + w * kin) / ((1.0 + w) * n as f64);
            assert!((e.kappa - 1.0 / r).abs() < 1e-9 / r, "{e:?} vs R {r}");
        }
    }

    /// The reference drift of the crate docs (full-size car, snow, R 10 m, β = −3π/8), run
    /// open loop for `seconds` at 100 Hz; `mirror` reflects it into a clockwise drift.
    fn drift(seconds: usize, mirror: bool) -> Vec<CurvatureSample> {
        let (states, _) = crate::testing::steady_drift(TireParams::SNOW.into(), seconds * 100);
        states[1..]
            .iter()
            .map(|state| {
                let mut s = CurvatureSample::from(state);
                if mirror {
                    (s.y, s.vy, s.yaw_rate) = (-s.y, -s.vy, -s.yaw_rate);
                }
                s
            })
            .collect()
    }

    #[test]
    fn every_method_finds_the_steady_drift_circle() {
        for mirror in [false, true] {
            let samples = drift(5, mirror);
            let truth = if mirror { -0.1 } else { 0.1 };
            for method in ALL {
                let mut est = estimator(method, 10);
                for s in &samples {
                    est.push(*s);
                }
                let e = est.estimate().unwrap();
                assert!(
                    (e.kappa - truth).abs() < 1e-4,
                    "{method:?} mirror {mirror}: {e:?}"
                );
                assert!(e.center[0].hypot(e.center[1]) < 0.01, "{method:?}: {e:?}");
            }
        }
    }

    #[test]
    fn the_ring_buffer_keeps_the_newest_window() {
        let samples = arc([1.0, 1.0], 3.0, 2.0, 0.05, 37, false, 0.1);
        for method in ALL {
            let mut long = estimator(method, 10);
            for s in &samples {
                long.push(*s);
            }
            let last = fit(method, &samples[samples.len() - 10..]).unwrap();
            assert_eq!(long.estimate().unwrap(), last, "{method:?}");
        }
    }

    #[test]
    fn degenerate_windows_give_no_estimate() {
        for method in ALL {
            // A car standing still.
            let still = vec![
                CurvatureSample {
                    x: 3.0,
                    y: 4.0,
                    ..CurvatureSample::default()
                };
                10
            ];
            assert!(fit(method, &still).is_none(), "{method:?}");
            // A NaN in the window: no estimate until it has left.
            let mut est = estimator(method, 10);
            let samples = arc([0.0, 0.0], 10.0, 3.45, 0.01, 30, true, 0.0);
            for (k, s) in samples.iter().enumerate() {
                let mut s = *s;
                if k == 5 {
                    s.vx = f64::NAN;
                }
                est.push(s);
                assert_eq!(est.estimate().is_some(), k >= 15, "{method:?} at {k}");
            }
        }
    }

    #[test]
    fn params_validate_and_parse() {
        CurvatureParams::default().validate().unwrap();
        for (window, w) in [(2, 1.0), (10, 1.5), (10, -0.1), (10, f64::NAN)] {
            let p = CurvatureParams {
                window: FitWindow::Samples(window),
                kinematic_weight: w,
                ..CurvatureParams::default()
            };
            assert!(CurvatureEstimator::new(p).is_err(), "{p:?}");
        }
        let p: CurvatureParams =
            toml::from_str("window = 25\nmethod = { kind = \"kasa\" }\n").unwrap();
        assert_eq!(
            (p.method, p.window, p.kinematic_weight),
            (CurvatureMethod::Kasa, FitWindow::Samples(25), 1.0)
        );
        let p: CurvatureParams =
            toml::from_str("method = { kind = \"fused\" }\nkinematic_weight = 0.2\n").unwrap();
        assert_eq!(p.method, CurvatureMethod::Fused);
        assert!(toml::from_str::<CurvatureParams>("windw = 25\n").is_err());
        assert!(toml::from_str::<CurvatureParams>("method = { kind = \"ipopt\" }\n").is_err());
        let round: CurvatureParams =
            toml::from_str(&toml::to_string(&CurvatureParams::default()).unwrap()).unwrap();
        assert_eq!(round, CurvatureParams::default());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// Whatever the window holds, an estimate is `None` or finite, and never panics.
        #[test]
        fn estimates_are_none_or_finite(
            samples in prop::collection::vec(
                (-1e3..1e3f64, -1e3..1e3f64, -10.0..10.0f64, -10.0..10.0f64, -3.0..3.0f64),
                3..30,
            ),
            scale in prop_oneof![Just(1.0), Just(1e-3), Just(1e-7)],
        ) {
            let samples: Vec<CurvatureSample> = samples
                .iter()
                .map(|&(x, y, vx, vy, yaw_rate)| CurvatureSample { x: x * scale + 100.0, y: y * scale, vx, vy, yaw_rate })
                .collect();
            for method in ALL {
                if let Some(e) = fit(method, &samples) {
                    prop_assert!(e.kappa.is_finite() && e.rms_residual.is_finite(), "{method:?}: {e:?}");
                    prop_assert!(!e.center[0].is_nan() && !e.center[1].is_nan());
                }
            }
        }
    }
}
