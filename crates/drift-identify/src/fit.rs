//! The fit: Levenberg–Marquardt on the multi-step prediction error, in log parameters, with a
//! Gaussian prior about the preset's values.

use drift_model::{
    Actuation, ActuatorModel, Rk4, TireModel, TireParams, Vehicle, VehicleParams, VehicleState,
    wrap_angle,
};
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::windows::{Cut, FrameCoverage, Prepared, prepare};

/// Number of fitted parameters: B, C, D, I_z.
const P: usize = 4;

/// Free offsets of each window's initial state from the logged one: x, y, ψ, ẋ, ẏ, ψ̇
/// (the logged state is an estimate; its velocity errors would otherwise bias the fit).
const Z: usize = 6;

/// Passes of the fit, each with the channels' weights from the previous one's residuals.
const PASSES: usize = 3;

/// The smallest RMS a channel's weight is made from (\[m\], [rad]): noiseless data.
const MIN_RMS: f64 = 1e-12;

/// Absolute step of the Jacobian's forward differences in the initial-state offsets
/// (\[m\], [rad], [m/s], [rad/s]).
const STATE_STEP: f64 = 1e-7;

/// The fitted parameters' names, as a scenario spells them.
pub const NAMES: [&str; P] = ["b", "c", "d", "yaw_inertia"];

/// Relative step of the Jacobian's forward differences, in the log parameters [-].
const JACOBIAN_STEP: f64 = 1e-6;

/// The fit stops when a step lowers the cost by less than this fraction of it [-].
const COST_TOLERANCE: f64 = 1e-7;

/// The fit stops when a step moves no parameter by more than this, in log units (0.001 %)
/// [-].
const STEP_TOLERANCE: f64 = 1e-5;

/// The model's bound on C [-], which the fit holds.
const UPPER_C: f64 = 2.0;

/// The pieces each window is cut into for the continuation's first stage [-] (two: 0.5 s of
/// the default 1 s). Measured on the B 8 / C 1.6 / D 0.55 tire, seed 2: from the prior, LM
/// on the whole windows reached B −64 % with them started one row later (a basin with C at
/// its bound and I_z −66 %), B −1.5 % as cut; on halves first, −1.5 % both.
const CONTINUATION_PIECES: usize = 2;

/// Why a fit could not start.
const NOT_FINITE: &str = "the prediction from the prior is not finite";

/// z of a two-sided 95 % normal interval [-].
const Z95: f64 = 1.959_963_984_540_054;

/// How the fit is set up. The defaults are documented choices, not fitted to a car.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifyParams {
    /// Length of a prediction window \[s\]: long enough that the tire and the inertia shape
    /// the predicted pose (the yaw dynamics of a drifting car settle in a few tenths of a
    /// second), short enough that the open-loop prediction of an unstable drift does not
    /// diverge. Default 1 s, inside the 0.5–2 s of the issue.
    pub window: f64,
    /// Standard deviation of the prior on each parameter's logarithm [-]. Default ln 2: the
    /// preset is taken to be right within a factor of two at one standard deviation.
    pub prior_log_sd: f64,
    /// A parameter whose posterior standard deviation is more than this fraction of the
    /// prior's was not excited: the prior, not the data, decides it [-]. Default 0.3.
    pub excitation_ratio: f64,
    /// Fewest usable windows per log. Default 10.
    pub min_windows: usize,
    /// Most Levenberg–Marquardt iterations per pass. Default 50.
    pub max_iterations: usize,
    /// RK4 substeps per logged interval. Default 1 (the simulator's default). A gap is
    /// stepped period by period, each with these substeps.
    pub substeps: u32,
    /// The longest gap between rows a window spans \[s\]: rows lost on the way (a logger
    /// that fell behind), across which the prediction steps under the input interpolated
    /// linearly between the rows at its ends. A longer gap cuts the windows. Default 0.1 s
    /// (the rc10's servo dead time and lag together: over it the applied input is close to
    /// the line between its ends).
    pub max_gap: f64,
    /// Rows skipped before the first window of each run of them (from the log's first usable
    /// row, and after each gap that cuts the windows) [-]: the same log cut at another
    /// placement. Default 0.
    pub window_offset: usize,
    /// Window placements fitted [-]: the windows from `window_offset`, then shifted by 1/n,
    /// 2/n, … of a window; the first is reported, the others measure how much it depends
    /// on where the windows fall ([`Estimate::placement_spread`]). Default 2; 1 fits once.
    pub placements: usize,
}

impl Default for IdentifyParams {
    fn default() -> Self {
        Self {
            window: 1.0,
            prior_log_sd: std::f64::consts::LN_2,
            excitation_ratio: 0.3,
            min_windows: 10,
            max_iterations: 50,
            substeps: 1,
            max_gap: 0.1,
            window_offset: 0,
            placements: 2,
        }
    }
}

/// What the fit starts from and holds fixed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prior {
    /// The car: mass and geometry are held; its `yaw_inertia` is the prior's I_z [kg·m²].
    pub vehicle: VehicleParams,
    /// The prior's tire (B, C, D) [-].
    pub tire: TireParams,
    /// The actuator model that turns logged commands into the model's input, for logs that do
    /// not hold the applied input.
    pub actuators: ActuatorModel,
}

/// One log: its name (for messages) and rows.
#[derive(Debug, Clone, Copy)]
pub struct Log<'a> {
    /// The log's name (its file).
    pub name: &'a str,
    /// Its trace rows.
    pub rows: &'a [drift_io::trace::TraceRow],
}

/// One fitted parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The name (`b`, `c`, `d`, `yaw_inertia`).
    pub name: &'static str,
    /// The estimate (B, C, D [-]; I_z [kg·m²]).
    pub value: f64,
    /// The prior's value, in the same unit.
    pub prior: f64,
    /// Standard deviation of the estimate's logarithm [-] ≈ its relative standard deviation,
    /// from the spread of the windows' own scores (the sandwich H⁻¹ (Σ_w s_w s_wᵀ + Λ) H⁻¹,
    /// s_w the window's gradient in θ with its offsets eliminated, Λ the prior's information,
    /// H the marginal Hessian): the windows are taken as independent and the points within one
    /// are not, so noise that the estimator smooths into runs of correlated error, or poses
    /// the filter had to predict across lost frames, widen it. It does not see a bias that
    /// every window shares (the estimated poses' lag).
    pub log_sd: f64,
    /// The same from the Gauss–Newton Hessian alone (the Fisher information with the
    /// residuals' own scale, H⁻¹) [-]: it treats every residual as independent and is
    /// smaller; the excitation test uses it.
    pub fisher_log_sd: f64,
    /// The 95 % interval, exp(ln value ± 1.96 `log_sd`) [unit of the value].
    pub interval: (f64, f64),
    /// Whether the data moved it from the prior (`sd_ratio` below
    /// [`IdentifyParams::excitation_ratio`]).
    pub excited: bool,
    /// Posterior (`fisher_log_sd`) over prior standard deviation [-].
    pub sd_ratio: f64,
    /// Whether it ended on its bound (C = 2).
    pub at_bound: bool,
    /// The largest less the smallest logarithm of the estimate over the window placements
    /// fitted ([`Identification::placements`]) [-] ≈ its relative spread; 0 with one.
    pub placement_spread: f64,
}

impl Estimate {
    /// Whether the estimate depends on where the windows fall more than its interval says:
    /// its placement spread is wider than the interval's half-width (1.96 `log_sd`).
    #[must_use]
    pub fn placement_dependent(&self) -> bool {
        self.placement_spread > Z95 * self.log_sd
    }
}

/// The prediction error of one window.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowResidual {
    /// The log's name.
    pub log: String,
    /// The window's start time \[s\].
    pub start: f64,
    /// RMS position error of the prediction against the logged positions \[m\].
    pub position_rms: f64,
    /// RMS yaw error \[rad\].
    pub yaw_rms: f64,
    /// The logged positions of the rows the window predicts, after its first (x, y) \[m\].
    pub logged: Vec<[f64; 2]>,
    /// The model's positions at those rows from the fitted start, at the estimate \[m\].
    pub predicted: Vec<[f64; 2]>,
}

/// The identified car.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// The car with the identified I_z (mass and geometry as given).
    pub vehicle: VehicleParams,
    /// The identified tire.
    pub tire: TireParams,
    /// B, C, D and I_z, with their intervals.
    pub estimates: [Estimate; P],
    /// Every window's prediction error at the estimate.
    pub windows: Vec<WindowResidual>,
    /// RMS of the position residuals at the last pass's start \[m\] (the position channel's
    /// noise, as the fit weighed it).
    pub position_rms: f64,
    /// RMS of the yaw residuals at the last pass's start \[rad\].
    pub yaw_rms: f64,
    /// Levenberg–Marquardt iterations taken (over both passes).
    pub iterations: usize,
    /// The objective at the estimate [-]: the residuals' Gaussian negative log-likelihood,
    /// each channel's noise profiled out, plus half the prior's and the window offsets'
    /// penalties. Lower is a better fit of the same windows; fits of other windows do not
    /// compare by it.
    pub objective: f64,
    /// Names of the logs whose inputs were replayed through the actuator model.
    pub replayed: Vec<String>,
    /// The logs' rows [-].
    pub rows: usize,
    /// Rows missing in their gaps, spanned or not (each gap's length in periods, less one)
    /// [-]: with `rows`, the fraction of the data lost on the way.
    pub missing_rows: usize,
    /// Gaps longer than [`IdentifyParams::max_gap`], which cut the windows [-].
    pub long_gaps: usize,
    /// The motion-capture frames behind the logs' estimates, summed over the logs that have
    /// their times (`pose_time`); `None` if none has. Rows predicted across a lost frame are
    /// left out of the residuals, so that the intervals count only measured poses.
    pub frames: Option<FrameCoverage>,
    /// The fits with the windows placed elsewhere in the same logs, the reported one first
    /// (its values are `estimates`): how much the estimate depends on where the windows
    /// fall, which the intervals do not see.
    pub placements: Vec<Placement>,
}

/// The fit with the windows at one placement.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// How far the windows were shifted from `IdentifyParams::window_offset`, as a fraction
    /// of a window [-].
    pub shift: f64,
    /// B, C, D [-] and I_z [kg·m²] there, and its windows [-]; or why that placement could not
    /// be fitted.
    pub fit: Result<([f64; P], usize)>,
}

/// A window: which log, its first row and its number of steps.
#[derive(Debug, Clone, Copy)]
struct WindowRef {
    log: usize,
    start: usize,
    steps: usize,
}

/// One window's part of the normal equations (unscaled by s²).
struct WindowSystem {
    /// JθᵀJθ.
    a: SMatrix<f64, P, P>,
    /// JθᵀJz.
    b: SMatrix<f64, P, Z>,
    /// JzᵀJz.
    c: SMatrix<f64, Z, Z>,
    /// Jθᵀr.
    g_theta: SVector<f64, P>,
    /// Jzᵀr.
    g_z: SVector<f64, Z>,
}

/// The problem: the prepared logs, their windows and what is held.
struct Problem<'a> {
    logs: Vec<Prepared>,
    windows: Vec<WindowRef>,
    prior: &'a Prior,
    substeps: u32,
    /// Weights of the position [1/m] and yaw [1/rad] residuals: the reciprocals of their
    /// RMS at the previous pass's estimate (the prior's at the first), so that each channel
    /// counts by its own noise (an estimated pose lags more in position than in yaw, whose
    /// filter has the gyro).
    weights: [f64; 2],
    /// Prior information of the initial-state offsets, 1/σ² per component: σ = L for the
    /// position, 1 rad for the yaw, √(g L) for the velocity, √(g/L) for the yaw rate (weak:
    /// they only keep a window's block regular).
    z_information: SVector<f64, Z>,
}

impl Problem<'_> {
    /// The car and tire of log parameters `theta` = ln [B, C, D, I_z]; `None` where the model
    /// rejects them (C > 2, a tire that would tip the car).
    fn model(&self, theta: &SVector<f64, P>) -> Option<(Vehicle, TireModel)> {
        let tire = TireParams {
            b: theta[0].exp(),
            c: theta[1].exp(),
            d: theta[2].exp(),
        };
        let params = VehicleParams {
            yaw_inertia: theta[3].exp(),
            ..self.prior.vehicle
        };
        let vehicle = Vehicle::new(params).ok()?;
        let tire = TireModel::Pacejka(tire);
        vehicle.check_tire(&tire).ok()?;
        Some((vehicle, tire))
    }

    /// A window's predicted states, one per step (the state at its next row), the prediction
    /// starting at the logged state plus `z`.
    fn predict(
        &self,
        w: WindowRef,
        model: &(Vehicle, TireModel),
        z: &SVector<f64, Z>,
    ) -> Vec<VehicleState> {
        let log = &self.logs[w.log];
        let logged = log.states[w.start].to_array();
        let mut state = VehicleState::from_array(std::array::from_fn(|i| logged[i] + z[i]));
        let mut states = Vec::with_capacity(w.steps);
        for k in w.start..w.start + w.steps {
            let input: &Actuation = &log.inputs[k];
            // The interval is positive and finite (checked), so the integrator builds. A gap
            // is stepped period by period, the input interpolated linearly from this row's to
            // the next's (the actuators moved meanwhile; holding this row's would bias the
            // fit at every steering step).
            let dt = log.t[k + 1] - log.t[k];
            #[expect(
                clippy::cast_possible_truncation,
                clippy::cast_sign_loss,
                reason = "a spanned gap is at most max_gap, a few periods"
            )]
            let periods = (dt / log.period).round().max(1.0) as u32;
            if periods == 1 {
                if let Ok(rk4) = Rk4::new(dt, self.substeps) {
                    state = model.0.step(&state, input, &model.1, &rk4);
                }
            } else if let Ok(rk4) = Rk4::new(dt / f64::from(periods), self.substeps) {
                let next = &log.inputs[k + 1];
                for j in 0..periods {
                    let s = f64::from(j) / f64::from(periods);
                    let u = Actuation {
                        steering: input.steering + s * (next.steering - input.steering),
                        wheel_speed: input.wheel_speed + s * (next.wheel_speed - input.wheel_speed),
                    };
                    state = model.0.step(&state, &u, &model.1, &rk4);
                }
            }
            states.push(state);
        }
        states
    }

    /// A window's weighted residuals: per predicted row, x, y and the yaw, each times its
    /// channel's weight [-], the prediction starting at the logged state plus `z`. Rows the
    /// filter predicted across a lost frame are left out.
    fn window(&self, w: WindowRef, model: &(Vehicle, TireModel), z: &SVector<f64, Z>) -> Vec<f64> {
        let log = &self.logs[w.log];
        let mut r = Vec::with_capacity(3 * w.steps);
        for (k, state) in (w.start + 1..).zip(self.predict(w, model, z)) {
            if log.predicted[k] {
                continue;
            }
            let l = &log.states[k];
            r.extend([
                self.weights[0] * (state.x - l.x),
                self.weights[0] * (state.y - l.y),
                self.weights[1] * wrap_angle(state.yaw - l.yaw),
            ]);
        }
        r
    }

    /// Every window's residuals at `theta` and offsets `zs`; `None` if the model rejects
    /// `theta` or a prediction is not finite.
    fn residuals(&self, theta: &SVector<f64, P>, zs: &[SVector<f64, Z>]) -> Option<Vec<Vec<f64>>> {
        let model = self.model(theta)?;
        let r: Vec<Vec<f64>> = (self.windows.par_iter().zip(zs))
            .map(|(w, z)| self.window(*w, &model, z))
            .collect();
        r.iter().flatten().all(|v| v.is_finite()).then_some(r)
    }

    /// Each window's normal equations at `theta`, `zs`, whose residuals are `r` (forward
    /// differences; a step that the model rejects or whose prediction is not finite takes a
    /// backward one); `None` if neither is usable.
    fn systems(
        &self,
        theta: &SVector<f64, P>,
        zs: &[SVector<f64, Z>],
        r: &[Vec<f64>],
    ) -> Option<Vec<WindowSystem>> {
        let both = [1.0, -1.0];
        let shifted: Vec<Vec<((Vehicle, TireModel), f64)>> = (0..P)
            .map(|i| {
                (both.iter())
                    .filter_map(|sign| {
                        let mut t = *theta;
                        t[i] += sign * JACOBIAN_STEP;
                        self.model(&t).map(|m| (m, sign * JACOBIAN_STEP))
                    })
                    .collect()
            })
            .collect();
        let model = self.model(theta)?;
        let finite = |d: &Vec<f64>| d.iter().all(|v| v.is_finite());
        (self.windows.par_iter().zip(zs).zip(r))
            .map(|((w, z), r)| {
                let theta_columns: Vec<Vec<f64>> = (shifted.iter())
                    .map(|steps| {
                        (steps.iter())
                            .map(|(m, h)| difference(&self.window(*w, m, z), r, *h))
                            .find(finite)
                    })
                    .collect::<Option<_>>()?;
                let z_columns: Vec<Vec<f64>> = (0..Z)
                    .map(|j| {
                        (both.iter())
                            .map(|sign| {
                                let mut zj = *z;
                                zj[j] += sign * STATE_STEP;
                                difference(&self.window(*w, &model, &zj), r, sign * STATE_STEP)
                            })
                            .find(finite)
                    })
                    .collect::<Option<_>>()?;
                let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
                Some(WindowSystem {
                    a: SMatrix::from_fn(|i, j| dot(&theta_columns[i], &theta_columns[j])),
                    b: SMatrix::from_fn(|i, j| dot(&theta_columns[i], &z_columns[j])),
                    c: SMatrix::from_fn(|i, j| dot(&z_columns[i], &z_columns[j])),
                    g_theta: SVector::from_fn(|i, _| dot(&theta_columns[i], r)),
                    g_z: SVector::from_fn(|i, _| dot(&z_columns[i], r)),
                })
            })
            .collect()
    }
}

/// The sums of squares of the weighted residuals `r` per channel, position (x and y) and yaw,
/// and their rows (at least 1) [-].
fn channel_squares(r: &[Vec<f64>]) -> (f64, f64, f64) {
    let (mut position, mut yaw, mut n) = (0.0, 0.0, 0usize);
    for c in r.iter().flat_map(|w| w.chunks(3)) {
        position += c[0] * c[0] + c[1] * c[1];
        yaw += c[2] * c[2];
        n += 1;
    }
    #[expect(
        clippy::cast_precision_loss,
        reason = "residual counts are far below 2^52"
    )]
    let n = n.max(1) as f64;
    (position, yaw, n)
}

/// The weights that give each channel (position, yaw) of `r`, residuals under
/// `problem.weights`, an RMS of 1.
fn channel_weights(problem: &Problem<'_>, r: &[Vec<f64>]) -> [f64; 2] {
    let (position, yaw, n) = channel_squares(r);
    let position = 0.5 * position;
    let [wp, wy] = problem.weights;
    // The unweighted RMS of a channel [m], [rad].
    let rms = |squares: f64, weight: f64| ((squares / n).sqrt() / weight).max(MIN_RMS);
    [1.0 / rms(position, wp), 1.0 / rms(yaw, wy)]
}

/// The fit's objective at `theta`, `zs` with weighted residuals `r` [-]: the Gaussian
/// negative log-likelihood of the residuals with each channel's noise variance profiled out
/// (n/2 · ln(SSR/n) per channel, the raw residuals), plus half the prior's and the offsets'
/// penalties. Unlike the weighted cost that Levenberg–Marquardt lowers, it does not depend on
/// the channel weights, so that fits of the same windows from different starts compare by it.
fn objective(
    problem: &Problem<'_>,
    prior: &LogPrior,
    theta: &SVector<f64, P>,
    zs: &[SVector<f64, Z>],
    r: &[Vec<f64>],
) -> f64 {
    let (position, yaw, n) = channel_squares(r);
    let [wp, wy] = problem.weights;
    let profiled = |count: f64, squares: f64, weight: f64| {
        0.5 * count
            * (squares / (weight * weight) / count)
                .max(MIN_RMS * MIN_RMS)
                .ln()
    };
    let d = theta - prior.mean;
    let z_penalty: f64 = zs
        .iter()
        .map(|z| z.component_mul(z).dot(&problem.z_information))
        .sum();
    profiled(2.0 * n, position, wp)
        + profiled(n, yaw, wy)
        + 0.5 * ((d.transpose() * prior.information * d)[0] + z_penalty)
}

/// The weighted residuals' mean square per degree of freedom (1 when the weights are the
/// noise's) [-].
fn dof_scale(problem: &Problem<'_>, r: &[Vec<f64>]) -> f64 {
    let n: usize = r.iter().map(Vec::len).sum();
    #[expect(
        clippy::cast_precision_loss,
        reason = "residual counts are far below 2^52"
    )]
    let dof = (n as f64 - (P + Z * problem.windows.len()) as f64).max(1.0);
    sum_squares(r) / dof
}

/// (f(x + h) − f(x)) / h, entry by entry.
fn difference(shifted: &[f64], base: &[f64], h: f64) -> Vec<f64> {
    shifted.iter().zip(base).map(|(a, b)| (a - b) / h).collect()
}

fn sum_squares<'a>(r: impl IntoIterator<Item = &'a Vec<f64>>) -> f64 {
    r.into_iter().flatten().map(|v| v * v).sum()
}

/// A Levenberg–Marquardt step and the marginal Hessian of θ it was solved with.
struct Step {
    /// Δθ [-].
    theta: SVector<f64, P>,
    /// Δz per window (\[m\], [rad], [m/s], [rad/s]).
    z: Vec<SVector<f64, Z>>,
    /// The offsets' Schur complement: the (damped) Hessian of θ alone [-].
    schur: SMatrix<f64, P, P>,
}

/// The Levenberg–Marquardt step of the whole problem, the offsets eliminated window by window
/// (Schur complement), or `None` if a damped block is singular. With `lambda` = 0 its
/// `schur` is the marginal Hessian of θ.
fn solve(
    systems: &[WindowSystem],
    theta_hessian: &SMatrix<f64, P, P>,
    theta_gradient: &SVector<f64, P>,
    zs: &[SVector<f64, Z>],
    z_information: &SVector<f64, Z>,
    scale2: f64,
    lambda: f64,
) -> Option<Step> {
    let mut a = *theta_hessian;
    let mut g = *theta_gradient;
    for s in systems {
        a += s.a / scale2;
        g += s.g_theta / scale2;
    }
    for i in 0..P {
        a[(i, i)] *= 1.0 + lambda;
    }
    let mut schur = a;
    let mut rhs = -g;
    let mut blocks = Vec::with_capacity(systems.len());
    for (s, z) in systems.iter().zip(zs) {
        let mut c = s.c / scale2 + SMatrix::from_diagonal(z_information);
        for i in 0..Z {
            c[(i, i)] *= 1.0 + lambda;
        }
        let gz = s.g_z / scale2 + z_information.component_mul(z);
        let c_inv = c.cholesky()?.inverse();
        let b = s.b / scale2;
        schur -= b * c_inv * b.transpose();
        rhs += b * c_inv * gz;
        blocks.push((c_inv, b, gz));
    }
    let dtheta = schur.cholesky()?.solve(&rhs);
    let dz = blocks
        .iter()
        .map(|(c_inv, b, gz)| c_inv * (-gz - b.transpose() * dtheta))
        .collect();
    Some(Step {
        theta: dtheta,
        z: dz,
        schur,
    })
}

/// Each window's score at the fit, in θ with its offsets eliminated: s_w = g_θ − B C⁻¹ g_z
/// of its normal equations under `scale2` (the offsets' prior, `z_information`, in C and
/// g_z), or `None` if a block is singular.
fn window_scores(
    systems: &[WindowSystem],
    zs: &[SVector<f64, Z>],
    z_information: &SVector<f64, Z>,
    scale2: f64,
) -> Option<Vec<SVector<f64, P>>> {
    (systems.iter().zip(zs))
        .map(|(s, z)| {
            let c = s.c / scale2 + SMatrix::from_diagonal(z_information);
            let gz = s.g_z / scale2 + z_information.component_mul(z);
            let solved = c.cholesky()?.solve(&gz);
            Some(s.g_theta / scale2 - s.b / scale2 * solved)
        })
        .collect()
}

/// The Gaussian prior on θ: its mean and information (inverse covariance) [-].
struct LogPrior {
    mean: SVector<f64, P>,
    information: SMatrix<f64, P, P>,
}

/// Where Levenberg–Marquardt stopped.
struct Minimum {
    /// θ = ln [B, C, D, I_z] [-].
    theta: SVector<f64, P>,
    /// Each window's initial-state offsets.
    zs: Vec<SVector<f64, Z>>,
    /// Each window's weighted residuals there.
    r: Vec<Vec<f64>>,
    /// Iterations taken over the passes.
    iterations: usize,
}

/// `windows` cut into `pieces` consecutive windows each (the last piece takes the rest), and
/// the index of each window's first piece.
fn pieces_of(windows: &[WindowRef], pieces: usize) -> (Vec<WindowRef>, Vec<usize>) {
    let mut cut = Vec::with_capacity(windows.len() * pieces);
    let mut firsts = Vec::with_capacity(windows.len());
    for w in windows {
        let steps = (w.steps / pieces.max(1)).max(1);
        firsts.push(cut.len());
        let mut done = 0;
        while done < w.steps {
            let n = steps.min(w.steps - done);
            cut.push(WindowRef {
                log: w.log,
                start: w.start + done,
                steps: n,
            });
            done += n;
        }
    }
    (cut, firsts)
}

/// Levenberg–Marquardt on `problem` from `theta` and offsets `zs`, [`PASSES`] passes of at
/// most `max_iterations` each, every pass with each channel's weight the reciprocal of its
/// RMS residual at its start (the data's noise, estimated, against the priors); `None` if
/// the prediction from the start is not finite.
fn minimise(
    problem: &mut Problem<'_>,
    prior: &LogPrior,
    mut theta: SVector<f64, P>,
    mut zs: Vec<SVector<f64, Z>>,
    max_iterations: usize,
) -> Option<Minimum> {
    let upper_c = UPPER_C.ln();
    let cost_of =
        |problem: &Problem<'_>, theta: &SVector<f64, P>, zs: &[SVector<f64, Z>], r: &[Vec<f64>]| {
            let d = theta - prior.mean;
            let z_cost: f64 = zs
                .iter()
                .map(|z| z.component_mul(z).dot(&problem.z_information))
                .sum();
            sum_squares(r) + (d.transpose() * prior.information * d)[0] + z_cost
        };
    let mut iterations = 0;
    let mut r = Vec::new();
    for _pass in 0..PASSES {
        let unit = problem.residuals(&theta, &zs)?;
        problem.weights = channel_weights(problem, &unit);
        r = problem.residuals(&theta, &zs).unwrap_or(unit);
        let mut cost = cost_of(problem, &theta, &zs, &r);
        let mut lambda = 1e-3;
        for _ in 0..max_iterations {
            iterations += 1;
            let Some(systems) = problem.systems(&theta, &zs, &r) else {
                break;
            };
            let gradient = prior.information * (theta - prior.mean);
            let mut improved = false;
            while lambda < 1e12 {
                let Some(Step {
                    theta: dtheta,
                    z: dz,
                    ..
                }) = solve(
                    &systems,
                    &prior.information,
                    &gradient,
                    &zs,
                    &problem.z_information,
                    1.0,
                    lambda,
                )
                else {
                    lambda *= 10.0;
                    continue;
                };
                let mut trial = theta + dtheta;
                trial[1] = trial[1].min(upper_c);
                let trial_zs: Vec<SVector<f64, Z>> =
                    zs.iter().zip(&dz).map(|(z, d)| z + d).collect();
                if let Some(rt) = problem.residuals(&trial, &trial_zs) {
                    let ct = cost_of(problem, &trial, &trial_zs, &rt);
                    if ct < cost {
                        let gain = (cost - ct) / cost;
                        theta = trial;
                        zs = trial_zs;
                        r = rt;
                        cost = ct;
                        lambda = (lambda / 3.0).max(1e-9);
                        improved = gain > COST_TOLERANCE && dtheta.amax() > STEP_TOLERANCE;
                        break;
                    }
                }
                lambda *= 4.0;
            }
            if !improved {
                break;
            }
        }
    }
    Some(Minimum {
        theta,
        zs,
        r,
        iterations,
    })
}

/// Fits B, C, D and I_z to `logs`, regularised toward `prior`, with the windows shifted
/// `shift` of a window from where `params` places them, by the continuation from the prior
/// or from `start` (B, C, D [-], I_z [kg·m²]; another placement's estimate). The result's `placements` are empty and its estimates' `placement_spread`
/// 0 (one placement).
///
/// # Errors
/// As [`crate::identify`].
pub(crate) fn fit_placed(
    logs: &[Log<'_>],
    prior: &Prior,
    params: &IdentifyParams,
    shift: f64,
    start: Option<[f64; P]>,
) -> Result<Identification> {
    let invalid = |name: &str, value: f64, reason: &'static str| Error::InvalidParameter {
        name: name.to_owned(),
        value,
        reason,
    };
    if !(params.window.is_finite() && params.window > 0.0) {
        return Err(invalid("window", params.window, "must be finite and > 0"));
    }
    if !(params.max_gap.is_finite() && params.max_gap >= 0.0) {
        return Err(invalid(
            "max_gap",
            params.max_gap,
            "must be finite and >= 0",
        ));
    }
    if !(params.prior_log_sd.is_finite() && params.prior_log_sd > 0.0) {
        return Err(invalid(
            "prior_log_sd",
            params.prior_log_sd,
            "must be finite and > 0",
        ));
    }
    Vehicle::new(prior.vehicle)?.check_tire(&TireModel::Pacejka(prior.tire))?;
    if let ActuatorModel::Realistic(a) = &prior.actuators {
        a.validate()?;
    }
    let prepared = logs
        .iter()
        .map(|log| {
            prepare(
                log.name,
                log.rows,
                &prior.vehicle,
                &prior.actuators,
                &Cut {
                    window: params.window,
                    max_gap: params.max_gap,
                    min_windows: params.min_windows.max(1),
                    offset: params.window_offset,
                    shift,
                },
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let windows: Vec<WindowRef> = (prepared.iter().enumerate())
        .flat_map(|(log, p)| {
            (p.windows.iter()).map(move |&(start, steps)| WindowRef { log, start, steps })
        })
        .collect();
    let v = &prior.vehicle;
    let length = v.wheelbase();
    let speed = (v.gravity * length).sqrt();
    let mut problem = Problem {
        logs: prepared,
        windows,
        prior,
        substeps: params.substeps.max(1),
        weights: [1.0, 1.0],
        z_information: SVector::from([
            length.powi(-2),
            length.powi(-2),
            1.0,
            speed.powi(-2),
            speed.powi(-2),
            length / v.gravity,
        ]),
    };
    let theta_prior = SVector::<f64, P>::from([
        prior.tire.b.ln(),
        prior.tire.c.ln(),
        prior.tire.d.ln(),
        prior.vehicle.yaw_inertia.ln(),
    ]);
    let upper_c = UPPER_C.ln();
    let information = SMatrix::<f64, P, P>::identity() / params.prior_log_sd.powi(2);
    let prior_fit = LogPrior {
        mean: theta_prior,
        information,
    };

    // Continuation: first the windows cut into shorter pieces, whose predictions are less
    // nonlinear in θ, from the prior (or `start`); then the whole windows from there, their
    // initial-state offsets those of their first pieces. (The whole windows straight from
    // another placement's estimate, their offsets zero, went to I_z −70 % on the floor tire's
    // seed 4 with a tenth of the frames lost, 53 rows later.)
    let whole = std::mem::take(&mut problem.windows);
    let (pieces, firsts) = pieces_of(&whole, CONTINUATION_PIECES);
    problem.windows = pieces;
    let zs = vec![SVector::<f64, Z>::zeros(); problem.windows.len()];
    let from = start.map_or(theta_prior, |values| SVector::from(values.map(f64::ln)));
    let short = minimise(&mut problem, &prior_fit, from, zs, params.max_iterations)
        .ok_or_else(|| invalid("prior", prior.tire.d, NOT_FINITE))?;
    problem.windows = whole;
    let zs = firsts.iter().map(|&i| short.zs[i]).collect();
    let (start, short_iterations) = (short.theta, short.iterations);
    let Minimum {
        theta,
        zs,
        r,
        iterations,
    } = minimise(&mut problem, &prior_fit, start, zs, params.max_iterations)
        .ok_or_else(|| invalid("prior", prior.tire.d, NOT_FINITE))?;
    let iterations = iterations + short_iterations;
    let objective = objective(&problem, &prior_fit, &theta, &zs, &r);
    // The Fisher information with the final residuals' own scale (weighted RMS 1 per degree
    // of freedom), and the windows' scores under it. Residuals that vanish to the last bit
    // (a noiseless log the model reproduces) leave the scale at the floating-point
    // resolution, not zero.
    let scale2 = dof_scale(&problem, &r).max(f64::EPSILON);
    let (covariance, robust) = problem
        .systems(&theta, &zs, &r)
        .and_then(|systems| {
            let gradient = information * (theta - theta_prior);
            let step = solve(
                &systems,
                &information,
                &gradient,
                &zs,
                &problem.z_information,
                scale2,
                0.0,
            )?;
            let h_inv = step.schur.try_inverse()?;
            let meat = window_scores(&systems, &zs, &problem.z_information, scale2)?
                .iter()
                .fold(information, |m, s| m + s * s.transpose());
            Some((h_inv, h_inv * meat * h_inv))
        })
        .ok_or_else(|| Error::NoInformation {
            logs: logs.iter().map(|l| l.name).collect::<Vec<_>>().join(", "),
        })?;
    let prior_values = [
        prior.tire.b,
        prior.tire.c,
        prior.tire.d,
        prior.vehicle.yaw_inertia,
    ];
    let estimates: [Estimate; P] = std::array::from_fn(|i| {
        let value = theta[i].exp();
        let log_sd = robust[(i, i)].max(0.0).sqrt();
        let fisher_log_sd = covariance[(i, i)].max(0.0).sqrt();
        let sd_ratio = fisher_log_sd / params.prior_log_sd;
        Estimate {
            name: NAMES[i],
            value,
            prior: prior_values[i],
            log_sd,
            fisher_log_sd,
            interval: (value * (-Z95 * log_sd).exp(), value * (Z95 * log_sd).exp()),
            excited: sd_ratio < params.excitation_ratio,
            sd_ratio,
            at_bound: i == 1 && theta[1] >= upper_c,
            placement_spread: 0.0,
        }
    });
    if estimates.iter().all(|e| !e.excited) {
        return Err(Error::NoExcitation {
            logs: logs.iter().map(|l| l.name).collect::<Vec<_>>().join(", "),
            detail: estimates
                .iter()
                .map(|e| format!("{} {:.2}", e.name, e.sd_ratio))
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let fitted = problem.model(&theta);
    let windows = (problem.windows.iter().zip(&r).zip(&zs))
        .map(|((w, r), z)| {
            let log = &problem.logs[w.log];
            #[expect(clippy::cast_precision_loss, reason = "a window's row count is small")]
            let m = (r.len() / 3).max(1) as f64;
            let position: f64 = r.chunks(3).map(|c| c[0] * c[0] + c[1] * c[1]).sum();
            let yaw: f64 = r.chunks(3).map(|c| c[2] * c[2]).sum();
            let [wp, wy] = problem.weights;
            let predicted = fitted.as_ref().map_or_else(Vec::new, |model| {
                (problem.predict(*w, model, z).iter())
                    .map(|s| [s.x, s.y])
                    .collect()
            });
            WindowResidual {
                log: log.name.clone(),
                start: log.t[w.start],
                position_rms: (position / m).sqrt() / wp,
                yaw_rms: (yaw / m).sqrt() / wy,
                logged: (log.states[w.start + 1..=w.start + w.steps].iter())
                    .map(|s| [s.x, s.y])
                    .collect(),
                predicted,
            }
        })
        .collect();
    Ok(Identification {
        vehicle: VehicleParams {
            yaw_inertia: estimates[3].value,
            ..prior.vehicle
        },
        tire: TireParams {
            b: estimates[0].value,
            c: estimates[1].value,
            d: estimates[2].value,
        },
        estimates,
        windows,
        position_rms: 1.0 / problem.weights[0],
        yaw_rms: 1.0 / problem.weights[1],
        iterations,
        objective,
        replayed: problem
            .logs
            .iter()
            .filter(|l| l.replayed)
            .map(|l| l.name.clone())
            .collect(),
        rows: problem.logs.iter().map(|l| l.t.len()).sum(),
        missing_rows: problem.logs.iter().map(|l| l.missing_rows).sum(),
        long_gaps: problem.logs.iter().map(|l| l.long_gaps).sum(),
        frames: (problem.logs.iter().filter_map(|l| l.frames)).reduce(|a, b| FrameCoverage {
            expected: a.expected + b.expected,
            lost: a.lost + b.lost,
            predicted_rows: a.predicted_rows + b.predicted_rows,
        }),
        placements: Vec::new(),
    })
}
