//! A learning environment: one car on a scenario's task (a circle or a path), stepped by an
//! agent's action.
//!
//! [`Env`] holds what every episode shares (the scenario's car, ground, task, actuators and
//! control period, and the [`EnvParams`]); a [`Car`] holds one episode's state. One
//! [`Env::step`] is one control period of the scenario: the action becomes a command, which
//! the scenario's actuators turn into the applied input of each of `steps_per_control` RK4
//! physics steps on the ground's tire under the car (the runner's loop without its sensors: the
//! agent sees the true state).
//!
//! - **Action** [-]: two numbers in [−1, 1] (clipped). [`ActionMode::Direct`]: steering
//!   `a0 · steering_limit` \[rad\] and wheel speed from `wheel_speed_limits[0]` (a1 = −1) to
//!   `wheel_speed_limits[1]` (a1 = 1) [rad/s]. [`ActionMode::Residual`]: the scenario's drift
//!   controller (on the true state) commands, and `a ⊙ residual_scale` is added; either way the
//!   command is then clipped to the limits.
//! - **Observation** ([`OBSERVATION_SIZE`] values): forward and left body velocity u, v [m/s],
//!   yaw rate r \[rad/s\], sideslip β \[rad\], the outward error ε [-], the sine and cosine of
//!   the bearing of the turn's centre from the car's heading [-], and the applied steering over
//!   `steering_limit` and wheel speed over `wheel_speed_limits[1]` [-] (as the last physics step
//!   held them). On a circle ε = (d − R)/R for the distance d from the task's centre (which may
//!   move). On a path ε = −s e/R0: the lateral error e (> 0 left of the path) toward the outside
//!   of the turn (s = +1 where the path turns left, −1 where it turns right) over the path's
//!   nominal radius R0, and the bearing is that of the path's normal toward the turn (the
//!   centre's bearing when the path is a circle and the car on it).
//! - **Reward** [-]: `max(0, 1 − wrap(β − β_ref)² − ε²)`, with β_ref the scenario's
//!   controller's (mirrored for a clockwise turn, and on a path scaled by the path's sideslip
//!   profile): 1 holding the drift exactly, 0 far from it.
//! - **Termination**: the car spins out (|β| > `spin_out_sideslip` above `spin_out_speed`),
//!   leaves the area (d > `max_distance_ratio` · R on a circle, |e| > (`max_distance_ratio` − 1)
//!   · R0 on a path) or its state stops being finite (then the observation is zeros).
//!   **Truncation** after `max_steps` steps.
//! - **Reset**: the scenario's initial state, position and heading perturbed by
//!   `initial_noise` · N(0, 1) [m, rad] and the velocities by a tenth of it [m/s, rad/s], from
//!   the car's PCG generator (seeded by [`Env::reset`]'s seed, else continuing its stream); the
//!   actuators at rest and the controller new.
//!
//! Everything is deterministic: the same seed and actions give the same bits.

use drift_control::reference::{Circle, Path, PathTracker, Reference};
use drift_control::{DriftController, StateEstimator};
use drift_io::scenario::{Ground, Scenario};
use drift_model::{Actuation, Actuators, Rk4, TireModel, Vehicle, VehicleState, wrap_angle};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;

use crate::error::Result;

/// Cars stepped together by [`Env::step_many`] (their rows live on the stack; one car alone
/// takes a chunk of one).
const CHUNK: usize = 32;

/// Values in an observation.
pub const OBSERVATION_SIZE: usize = 9;

/// The observation space's bound on the body velocities [m/s]: far above what the tires can
/// give the shipped cars (the full-size car drifts at 8 m/s), not a limit of the model.
pub const SPEED_BOUND: f64 = 100.0;

/// The observation space's bound on the yaw rate \[rad/s\], like [`SPEED_BOUND`].
pub const YAW_RATE_BOUND: f64 = 100.0;

/// An observation (see the module docs for its parts).
pub type Observation = [f64; OBSERVATION_SIZE];

/// What an action commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActionMode {
    /// The action is the command, scaled to the limits.
    #[default]
    Direct,
    /// The action, times `residual_scale`, is added to the drift controller's command.
    Residual,
}

/// The environment's settings beside its scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvParams {
    /// What an action commands. Default direct.
    pub mode: ActionMode,
    /// Steps of an episode before truncation; None: the scenario's duration over its control
    /// period.
    pub max_steps: Option<u64>,
    /// The area: distances from the centre up to this many radii [-], > 1. Default 3.
    pub max_distance_ratio: f64,
    /// Spin-out: a sideslip magnitude above this \[rad\], in (0, π]. Default 1.75 (100°).
    pub spin_out_sideslip: f64,
    /// Spin-out counts only above this speed [m/s], ≥ 0 (β means little at a standstill).
    /// Default 1.
    pub spin_out_speed: f64,
    /// Spread of the initial position and heading [m, rad] (a tenth of it for the
    /// velocities), ≥ 0. Default 0.1.
    pub initial_noise: f64,
    /// Steering commands within ±this \[rad\], > 0; None: the controller's largest steering.
    pub steering_limit: Option<f64>,
    /// Wheel-speed commands within these [rad/s], 0 ≤ low < high; None: 0 to twice the
    /// wheel speed of the task's drift equilibrium at t = 0.
    pub wheel_speed_limits: Option<[f64; 2]>,
    /// A residual action of 1 adds this [rad, rad/s], each > 0; None: a quarter of the
    /// steering limit and an eighth of the wheel-speed range.
    pub residual_scale: Option<[f64; 2]>,
}

impl Default for EnvParams {
    fn default() -> Self {
        Self {
            mode: ActionMode::Direct,
            max_steps: None,
            max_distance_ratio: 3.0,
            spin_out_sideslip: 1.75,
            spin_out_speed: 1.0,
            initial_noise: 0.1,
            steering_limit: None,
            wheel_speed_limits: None,
            residual_scale: None,
        }
    }
}

/// What one step gave besides the observation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Transition {
    /// The step's reward [-], in [0, 1].
    pub reward: f64,
    /// The episode ended: spin-out, out of the area, or a non-finite state.
    pub terminated: bool,
    /// The episode reached `max_steps`.
    pub truncated: bool,
}

/// The drift controller and its state estimator, for the residual mode.
#[derive(Debug, Clone)]
struct Pilot {
    controller: DriftController,
    estimator: StateEstimator,
}

/// One episode's state.
#[derive(Debug, Clone)]
pub struct Car {
    state: VehicleState,
    applied: Actuation,
    actuators: Actuators,
    pilot: Option<Pilot>,
    steps: u64,
    rng: Pcg64Mcg,
    done: bool,
    /// Where the car is on a path task (unused on a circle).
    tracker: PathTracker,
}

impl Car {
    /// The state [x, y, ψ, ẋ, ẏ, ψ̇] (world frame).
    #[must_use]
    pub fn state(&self) -> &VehicleState {
        &self.state
    }

    /// Steps taken in this episode.
    #[must_use]
    pub fn steps(&self) -> u64 {
        self.steps
    }
}

/// What every episode shares: the scenario's car, ground, task and actuators, and the
/// [`EnvParams`].
#[derive(Debug, Clone)]
pub struct Env {
    vehicle: Vehicle,
    rk4: Rk4,
    ground: Ground,
    /// The ground's tire if it is one everywhere and always ([`Ground::uniform`]): the cars
    /// then need no look-up and go through the model together.
    uniform_tire: Option<TireModel>,
    /// The task.
    task: Task,
    initial: VehicleState,
    period: f64,
    steps_per_control: u32,
    /// β_ref of a counter-clockwise drift \[rad\].
    beta_ref: f64,
    params: EnvParams,
    max_steps: u64,
    low: [f64; 2],
    high: [f64; 2],
    residual_scale: [f64; 2],
    /// A car at rest before its first reset: the actuators at rest, the controller new.
    fresh: Car,
}

impl Env {
    /// The environment of `scenario` (its sensors are not used) with `params`.
    ///
    /// # Errors
    /// [`drift_model::Error::InvalidParameter`] (in [`crate::Error::Model`]) naming the
    /// offending field of `params`; the scenario's controller or actuators failing to build.
    pub fn new(scenario: &Scenario, params: &EnvParams) -> Result<Self> {
        check(params)?;
        let task = match scenario.reference() {
            Reference::Circle(circle) => Task::Circle(*circle),
            Reference::Path(path) => Task::Path(path.path().clone()),
        };
        let vehicle = *scenario.vehicle();
        let controller = DriftController::new(
            scenario.controller().clone(),
            vehicle,
            scenario.reference().clone(),
        )?;
        let rk4 = Rk4::new(scenario.physics_step(), scenario.physics_substeps())?;
        let actuators = Actuators::new(scenario.actuators(), rk4.dt, scenario.resting_actuation())?;
        let period = scenario.controller().period;
        let beta_ref = scenario.controller().sideslip.beta_ref;
        let sideslip = &scenario.controller().sideslip;
        let steering_limit = params
            .steering_limit
            .unwrap_or(sideslip.steering_max.max(-sideslip.steering_min));
        let [low, high] = match params.wheel_speed_limits {
            Some(limits) => limits,
            None => {
                let radius = 1.0 / scenario.reference().nominal_curvature();
                let initial = *scenario.initial();
                let tire = scenario.ground().tire_at(0.0, initial.x, initial.y);
                let drift = vehicle.drift_equilibria(radius, beta_ref, &tire)?;
                let omega = drift.first().map_or(f64::NAN, |e| e.wheel_speed);
                positive("wheel_speed_limits (twice the drift's wheel speed)", omega)?;
                [0.0, 2.0 * omega]
            }
        };
        let residual_scale = params
            .residual_scale
            .unwrap_or([steering_limit / 4.0, (high - low) / 8.0]);
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "duration/period is positive and far below 2^64"
        )]
        let max_steps = params
            .max_steps
            .unwrap_or((scenario.duration() / period).round() as u64);
        let pilot = match params.mode {
            ActionMode::Direct => None,
            ActionMode::Residual => Some(Pilot {
                estimator: StateEstimator::new(controller.estimator(), vehicle)?,
                controller,
            }),
        };
        let fresh = Car {
            state: *scenario.initial(),
            applied: scenario.resting_actuation(),
            actuators,
            pilot,
            steps: 0,
            rng: Pcg64Mcg::seed_from_u64(0),
            done: false,
            tracker: PathTracker::default(),
        };
        let env = Self {
            vehicle,
            rk4,
            ground: scenario.ground().clone(),
            uniform_tire: scenario.ground().uniform(),
            task,
            initial: *scenario.initial(),
            period,
            steps_per_control: scenario.steps_per_control(),
            beta_ref,
            params: *params,
            max_steps,
            low: [-steering_limit, low],
            high: [steering_limit, high],
            residual_scale,
            fresh,
        };
        env.check_limits()?;
        Ok(env)
    }

    fn check_limits(&self) -> Result<()> {
        positive("steering_limit", self.high[0])?;
        if !(self.low[1] >= 0.0 && self.high[1] > self.low[1] && self.high[1].is_finite()) {
            return Err(invalid(
                "wheel_speed_limits",
                self.high[1],
                "must be finite with 0 <= low < high",
            ));
        }
        positive("residual_scale", self.residual_scale[0])?;
        positive("residual_scale", self.residual_scale[1])?;
        if self.max_steps == 0 {
            return Err(invalid("max_steps", 0.0, "must be > 0"));
        }
        Ok(())
    }

    /// A car at rest at the scenario's initial state, its generator seeded by `seed`; call
    /// [`reset`](Self::reset) before stepping it.
    #[must_use]
    pub fn car(&self, seed: u64) -> Car {
        let mut car = self.fresh.clone();
        car.rng = Pcg64Mcg::seed_from_u64(seed);
        car
    }

    /// The smallest commands [steering \[rad\], wheel speed [rad/s]].
    #[must_use]
    pub fn command_low(&self) -> [f64; 2] {
        self.low
    }

    /// The largest commands [steering \[rad\], wheel speed [rad/s]].
    #[must_use]
    pub fn command_high(&self) -> [f64; 2] {
        self.high
    }

    /// What a residual action of 1 adds [rad, rad/s].
    #[must_use]
    pub fn residual_scale(&self) -> [f64; 2] {
        self.residual_scale
    }

    /// Bounds of the observation, element by element: u, v within ±[`SPEED_BOUND`], r within
    /// ±[`YAW_RATE_BOUND`], β within ±π, ε from −1 (a path's: from −`max_distance_ratio`) to
    /// `max_distance_ratio` (the step that leaves the area stays within it at any sane speed),
    /// the bearing's sine and cosine and the applied steering within ±1, the applied wheel
    /// speed from 0 to 1.
    #[must_use]
    pub fn observation_bounds(&self) -> (Observation, Observation) {
        use std::f64::consts::PI;
        let high = [
            SPEED_BOUND,
            SPEED_BOUND,
            YAW_RATE_BOUND,
            PI,
            self.params.max_distance_ratio,
            1.0,
            1.0,
            1.0,
            1.0,
        ];
        let mut low = high.map(|h| -h);
        if let Task::Circle(_) = self.task {
            low[4] = -1.0;
        }
        low[8] = 0.0;
        (low, high)
    }

    /// Steps of an episode before truncation.
    #[must_use]
    pub fn max_steps(&self) -> u64 {
        self.max_steps
    }

    /// Time of one step \[s\]: the scenario's control period.
    #[must_use]
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The circle the task has `car` drift on now: centre \[m\] and radius \[m\]. A circle
    /// task's at the episode time; on a path the osculating circle at the car's projection
    /// (on a straight, one of the path's nominal radius on its left).
    #[must_use]
    pub fn circle(&self, car: &Car) -> ([f64; 2], f64) {
        match &self.task {
            Task::Circle(circle) => {
                let c = circle.at(self.time(car.steps));
                (c.center, c.radius)
            }
            Task::Path(path) => {
                let mut tracker = car.tracker;
                let p = tracker.project(path, [car.state.x, car.state.y]);
                let kappa = if p.curvature == 0.0 {
                    path.nominal_curvature()
                } else {
                    p.curvature
                };
                let (sin, cos) = p.heading.sin_cos();
                (
                    [p.point[0] - sin / kappa, p.point[1] + cos / kappa],
                    1.0 / kappa.abs(),
                )
            }
        }
    }

    /// Where `car` is on the task now (a path's tracker moves along with it).
    fn guide(&self, car: &mut Car) -> Guide {
        let s = &car.state;
        match &self.task {
            Task::Circle(circle) => {
                let c = circle.at(self.time(car.steps));
                let (dx, dy) = (c.center[0] - s.x, c.center[1] - s.y);
                let distance = dx.hypot(dy);
                Guide {
                    outward: (distance - c.radius) / c.radius,
                    toward: (distance > 0.0).then_some(([dx, dy], distance)),
                    beta_ref: c.direction.sign() * self.beta_ref,
                    outside: distance > self.params.max_distance_ratio * c.radius,
                }
            }
            Task::Path(path) => {
                let p = car.tracker.project(path, [s.x, s.y]);
                let sign = p.direction.sign();
                let radius = 1.0 / path.nominal_curvature();
                Guide {
                    outward: -sign * p.lateral_error / radius,
                    // The normal toward the turn: the heading turned a quarter toward it.
                    toward: Some(([-sign * p.heading.sin(), sign * p.heading.cos()], 1.0)),
                    beta_ref: sign * p.sideslip_scale * self.beta_ref,
                    outside: p.lateral_error.abs()
                        > (self.params.max_distance_ratio - 1.0) * radius,
                }
            }
        }
    }

    #[expect(
        clippy::cast_precision_loss,
        reason = "step counts stay far below 2^52"
    )]
    fn time(&self, steps: u64) -> f64 {
        steps as f64 * self.period
    }

    /// Starts an episode of `car` (see the module docs), reseeding its generator with `seed`
    /// if given; writes the first observation into `obs`.
    pub fn reset(&self, car: &mut Car, seed: Option<u64>, obs: &mut Observation) {
        let mut rng = match seed {
            Some(seed) => Pcg64Mcg::seed_from_u64(seed),
            None => car.rng.clone(),
        };
        let mut noise = |scale: f64| scale * self.params.initial_noise * gaussian(&mut rng);
        let i = self.initial;
        let state = VehicleState {
            x: i.x + noise(1.0),
            y: i.y + noise(1.0),
            yaw: i.yaw + noise(1.0),
            vx: i.vx + noise(0.1),
            vy: i.vy + noise(0.1),
            yaw_rate: i.yaw_rate + noise(0.1),
        };
        car.state = state;
        car.applied = self.fresh.applied;
        car.actuators.copy_from(&self.fresh.actuators);
        car.pilot.clone_from(&self.fresh.pilot);
        car.steps = 0;
        car.rng = rng;
        car.done = false;
        car.tracker = PathTracker::default();
        self.observe(car, obs);
    }

    /// One control period of `car` under `action` [-] (see the module docs); writes the next
    /// observation into `obs`.
    pub fn step(&self, car: &mut Car, action: [f64; 2], obs: &mut Observation) -> Transition {
        self.step_one(car, action, false, obs)
    }

    /// [`step`](Self::step), or, if the car's last step ended its episode, [`reset`](Self::reset)
    /// without a seed and a transition of reward 0, neither terminated nor truncated (the
    /// action is ignored): Gymnasium's next-step autoreset.
    pub fn step_or_reset(
        &self,
        car: &mut Car,
        action: [f64; 2],
        obs: &mut Observation,
    ) -> Transition {
        self.step_one(car, action, true, obs)
    }

    /// One car through a chunk of one, with or without the autoreset.
    fn step_one(
        &self,
        car: &mut Car,
        action: [f64; 2],
        autoreset: bool,
        obs: &mut Observation,
    ) -> Transition {
        let mut out = [Transition::default()];
        self.step_chunk::<1>(
            std::slice::from_mut(car),
            &[action],
            autoreset,
            std::slice::from_mut(obs),
            &mut out,
        );
        out[0]
    }

    /// [`step`](Self::step) (or with `autoreset` [`step_or_reset`](Self::step_or_reset)) of
    /// every car of `cars` under the same row of `actions`, writing the same rows of `obs` and
    /// `out`. The same bits as one car at a time: the RK4 steps of neighbouring cars on the
    /// same tire go through [`Vehicle::step_batch`] together, four at a time.
    ///
    /// # Panics
    /// If the slices differ in length.
    pub fn step_many(
        &self,
        cars: &mut [Car],
        actions: &[[f64; 2]],
        autoreset: bool,
        obs: &mut [Observation],
        out: &mut [Transition],
    ) {
        let n = cars.len();
        assert!(
            actions.len() == n && obs.len() == n && out.len() == n,
            "one action, observation and transition per car"
        );
        for (((cars, actions), obs), out) in cars
            .chunks_mut(CHUNK)
            .zip(actions.chunks(CHUNK))
            .zip(obs.chunks_mut(CHUNK))
            .zip(out.chunks_mut(CHUNK))
        {
            self.step_chunk::<CHUNK>(cars, actions, autoreset, obs, out);
        }
    }

    /// [`step_many`](Self::step_many) of at most `C` cars (their rows on the stack).
    fn step_chunk<const C: usize>(
        &self,
        cars: &mut [Car],
        actions: &[[f64; 2]],
        autoreset: bool,
        obs: &mut [Observation],
        out: &mut [Transition],
    ) {
        let mut commands = [None; C];
        for (i, car) in cars.iter_mut().enumerate() {
            if autoreset && car.done {
                self.reset(car, None, &mut obs[i]);
                out[i] = Transition::default();
            } else {
                commands[i] = Some(self.command(car, actions[i]));
            }
        }
        let mut rows = [0; C];
        let mut states = [[0.0; 6]; C];
        let mut inputs = [[0.0; 2]; C];
        let mut tires = [TireModel::Constant { mu: 0.0 }; C];
        let mut next = [[0.0; 6]; C];
        for k in 0..u64::from(self.steps_per_control) {
            let mut m = 0;
            for (i, (car, command)) in cars.iter_mut().zip(&commands).enumerate() {
                let Some(command) = command else { continue };
                car.applied = car.actuators.step(command);
                let s = &car.state;
                if self.uniform_tire.is_none() {
                    let step = car.steps * u64::from(self.steps_per_control) + k;
                    #[expect(
                        clippy::cast_precision_loss,
                        reason = "step counts stay far below 2^52"
                    )]
                    let t0 = step as f64 * self.rk4.dt;
                    tires[m] = self.ground.tire_at(t0, s.x, s.y);
                }
                states[m] = s.to_array();
                inputs[m] = [car.applied.steering, car.applied.wheel_speed];
                rows[m] = i;
                m += 1;
            }
            match &self.uniform_tire {
                Some(tire) => self.advance(&states[..m], &inputs[..m], tire, &mut next[..m]),
                None => {
                    let mut start = 0;
                    while start < m {
                        let tire = tires[start];
                        let end = (start + 1..m).find(|&j| tires[j] != tire).unwrap_or(m);
                        let group = start..end;
                        self.advance(
                            &states[group.clone()],
                            &inputs[group.clone()],
                            &tire,
                            &mut next[group],
                        );
                        start = end;
                    }
                }
            }
            for (row, state) in rows[..m].iter().zip(&next) {
                cars[*row].state = VehicleState::from_array(*state);
            }
        }
        for (i, car) in cars.iter_mut().enumerate() {
            if commands[i].is_some() {
                car.steps += 1;
                out[i] = self.observe(car, &mut obs[i]);
                car.done = out[i].terminated || out[i].truncated;
            }
        }
    }

    /// One RK4 step of every row of `states` under the same row of `inputs` on `tire`, into
    /// `next`: [`Vehicle::step_batch`], or for one car alone [`Vehicle::step`], which it equals
    /// bit for bit.
    fn advance(
        &self,
        states: &[[f64; 6]],
        inputs: &[[f64; 2]],
        tire: &TireModel,
        next: &mut [[f64; 6]],
    ) {
        if let ([state], [[steering, wheel_speed]], [one]) = (states, inputs, &mut *next) {
            let input = Actuation {
                steering: *steering,
                wheel_speed: *wheel_speed,
            };
            let state = VehicleState::from_array(*state);
            *one = self
                .vehicle
                .step(&state, &input, tire, &self.rk4)
                .to_array();
        } else {
            self.vehicle
                .step_batch(states, inputs, tire, &self.rk4, next);
        }
    }

    /// The command of `action` [-] for `car` now (its controller steps in residual mode).
    fn command(&self, car: &mut Car, action: [f64; 2]) -> Actuation {
        let a = action.map(|a| a.clamp(-1.0, 1.0));
        let command = match &mut car.pilot {
            None => [
                a[0] * self.high[0],
                self.low[1] + 0.5 * (a[1] + 1.0) * (self.high[1] - self.low[1]),
            ],
            Some(pilot) => {
                let t = self.time(car.steps);
                let output =
                    pilot
                        .controller
                        .step_through(&mut pilot.estimator, t, Some(&car.state));
                [
                    output.command.steering + a[0] * self.residual_scale[0],
                    output.command.wheel_speed + a[1] * self.residual_scale[1],
                ]
            }
        };
        Actuation {
            steering: command[0].clamp(self.low[0], self.high[0]),
            wheel_speed: command[1].clamp(self.low[1], self.high[1]),
        }
    }

    /// Writes the observation of `car` into `obs` and returns the reward and termination of
    /// being there (truncation counts the car's steps).
    fn observe(&self, car: &mut Car, obs: &mut Observation) -> Transition {
        let guide = self.guide(car);
        let s = &car.state;
        let (sin_yaw, cos_yaw) = s.yaw.sin_cos();
        let (bearing_sin, bearing_cos) = match guide.toward {
            Some(([dx, dy], length)) => (
                (-sin_yaw * dx + cos_yaw * dy) / length,
                (cos_yaw * dx + sin_yaw * dy) / length,
            ),
            None => (0.0, 1.0),
        };
        // The body velocity as `VehicleState::body_velocity` gives it, on the sine and cosine
        // computed above.
        let forward = s.vx * cos_yaw + s.vy * sin_yaw;
        let left = -s.vx * sin_yaw + s.vy * cos_yaw;
        let beta = s.sideslip();
        *obs = [
            forward,
            left,
            s.yaw_rate,
            beta,
            guide.outward,
            bearing_sin,
            bearing_cos,
            car.applied.steering / self.high[0],
            car.applied.wheel_speed / self.high[1],
        ];
        if !obs.iter().all(|v| v.is_finite()) {
            *obs = [0.0; OBSERVATION_SIZE];
            return Transition {
                reward: 0.0,
                terminated: true,
                truncated: false,
            };
        }
        let beta_error = wrap_angle(beta - guide.beta_ref);
        let reward = (1.0 - beta_error * beta_error - guide.outward * guide.outward).max(0.0);
        let spun_out =
            beta.abs() > self.params.spin_out_sideslip && s.speed() > self.params.spin_out_speed;
        let terminated = spun_out || guide.outside;
        Transition {
            reward,
            terminated,
            truncated: !terminated && car.steps >= self.max_steps,
        }
    }
}

/// The task an environment's episodes follow.
#[derive(Debug, Clone)]
enum Task {
    Circle(Circle),
    Path(Path),
}

/// Where a car is on the task at one step (see the module docs).
struct Guide {
    /// The outward error ε [-].
    outward: f64,
    /// A vector toward the turn's centre \[m\] (world frame) and its length \[m\]; `None` at
    /// the centre itself.
    toward: Option<([f64; 2], f64)>,
    /// The sideslip the drift holds here \[rad\] (world frame).
    beta_ref: f64,
    /// Whether the car has left the area.
    outside: bool,
}

/// Checks the values of `params` that need no scenario.
fn check(params: &EnvParams) -> Result<()> {
    if !(params.max_distance_ratio > 1.0 && params.max_distance_ratio.is_finite()) {
        return Err(invalid(
            "max_distance_ratio",
            params.max_distance_ratio,
            "must be finite and > 1",
        ));
    }
    if !(params.spin_out_sideslip > 0.0 && params.spin_out_sideslip <= std::f64::consts::PI) {
        return Err(invalid(
            "spin_out_sideslip",
            params.spin_out_sideslip,
            "must be in (0, pi]",
        ));
    }
    non_negative("spin_out_speed", params.spin_out_speed)?;
    non_negative("initial_noise", params.initial_noise)
}

fn invalid(name: &'static str, value: f64, reason: &'static str) -> crate::Error {
    drift_model::Error::InvalidParameter {
        name,
        value,
        reason,
    }
    .into()
}

fn positive(name: &'static str, value: f64) -> Result<()> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(invalid(name, value, "must be finite and > 0"))
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<()> {
    if value >= 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(invalid(name, value, "must be finite and >= 0"))
    }
}

/// A standard normal sample.
fn gaussian(rng: &mut Pcg64Mcg) -> f64 {
    StandardNormal.sample(rng)
}

#[cfg(test)]
mod tests {
    use super::*;
    use drift_io::scenario::ScenarioFile;
    use std::path::Path;

    const FIXED: &str = include_str!("../../../scenarios/fixed_circle_ideal.toml");

    fn scenario(text: &str) -> Scenario {
        let path = Path::new("scenario.toml");
        ScenarioFile::parse(text, path)
            .and_then(|f| f.validate(text, path))
            .unwrap()
    }

    fn bits(obs: &Observation) -> [u64; OBSERVATION_SIZE] {
        obs.map(f64::to_bits)
    }

    /// `steps` steps of `action` from a reset with `seed`: the observations.
    fn rollout(env: &Env, seed: u64, steps: usize, action: [f64; 2]) -> Vec<Observation> {
        let mut car = env.car(0);
        let mut obs = [0.0; OBSERVATION_SIZE];
        env.reset(&mut car, Some(seed), &mut obs);
        let mut all = vec![obs];
        for _ in 0..steps {
            env.step(&mut car, action, &mut obs);
            all.push(obs);
        }
        all
    }

    #[test]
    fn the_same_seed_gives_the_same_bits_and_another_seed_other_ones() {
        let env = Env::new(&scenario(FIXED), &EnvParams::default()).unwrap();
        let a = rollout(&env, 7, 50, [0.2, 0.1]);
        let b = rollout(&env, 7, 50, [0.2, 0.1]);
        let c = rollout(&env, 8, 50, [0.2, 0.1]);
        assert!(a.iter().zip(&b).all(|(a, b)| bits(a) == bits(b)));
        assert_ne!(bits(&a[0]), bits(&c[0]));
        // A reset without a seed continues the generator: a new start each time.
        let mut car = env.car(3);
        let (mut first, mut second) = ([0.0; OBSERVATION_SIZE], [0.0; OBSERVATION_SIZE]);
        env.reset(&mut car, None, &mut first);
        env.reset(&mut car, None, &mut second);
        assert_ne!(bits(&first), bits(&second));
    }

    #[test]
    fn many_cars_at_once_are_each_car_alone_bit_for_bit() {
        // Ice left of x = 0 and a wide start: neighbouring cars on different tires.
        let text = FIXED.replace(
            "tire = { kind = \"snow\" }",
            "tire = { kind = \"snow\" }\nregions = [{ x_min = -50.0, x_max = 0.0, y_min = -50.0, \
             y_max = 50.0, tire = { kind = \"ice\" } }]",
        );
        assert_ne!(text, FIXED);
        for mode in [ActionMode::Direct, ActionMode::Residual] {
            let params = EnvParams {
                mode,
                max_steps: Some(20),
                initial_noise: 2.0,
                ..EnvParams::default()
            };
            let env = Env::new(&scenario(&text), &params).unwrap();
            let n = 37; // more than one chunk
            let mut together: Vec<Car> = (0..n).map(|i| env.car(i)).collect();
            let mut obs = vec![[0.0; OBSERVATION_SIZE]; n as usize];
            for (car, o) in together.iter_mut().zip(&mut obs) {
                env.reset(car, None, o);
            }
            let mut alone = together.clone();
            let mut out = vec![Transition::default(); n as usize];
            let mut one = [0.0; OBSERVATION_SIZE];
            let mut ends = 0;
            for k in 0..60 {
                let actions: Vec<[f64; 2]> = (0..n)
                    .map(|i| {
                        let phase = f64::from(u32::try_from(i + k).unwrap());
                        [phase.sin(), (1.7 * phase).cos()]
                    })
                    .collect();
                env.step_many(&mut together, &actions, true, &mut obs, &mut out);
                for (i, car) in alone.iter_mut().enumerate() {
                    let t = env.step_or_reset(car, actions[i], &mut one);
                    assert_eq!(t, out[i]);
                    assert_eq!(bits(&one), bits(&obs[i]));
                    ends += usize::from(t.terminated || t.truncated);
                }
            }
            assert!(ends >= n as usize, "{ends}");
        }
    }

    #[test]
    fn a_zero_residual_is_the_runners_closed_loop_bit_for_bit() {
        let s = scenario(FIXED).with_duration(20.0).unwrap();
        let params = EnvParams {
            mode: ActionMode::Residual,
            initial_noise: 0.0,
            ..EnvParams::default()
        };
        let env = Env::new(&s, &params).unwrap();
        let run = crate::runner::run(&s).unwrap();
        let mut car = env.car(0);
        let mut obs = [0.0; OBSERVATION_SIZE];
        env.reset(&mut car, Some(1), &mut obs);
        let mut rewards = Vec::new();
        for row in &run.rows {
            let s = car.state();
            assert_eq!(
                [s.x, s.y, s.yaw].map(f64::to_bits),
                [row.x, row.y, row.yaw].map(f64::to_bits),
                "t = {}",
                row.t
            );
            let step = env.step(&mut car, [0.0, 0.0], &mut obs);
            assert!(!step.terminated, "t = {}", row.t);
            let (low, high) = env.observation_bounds();
            assert!((0..OBSERVATION_SIZE).all(|i| (low[i]..=high[i]).contains(&obs[i])));
            rewards.push(step.reward);
        }
        assert_eq!(env.max_steps(), 2000);
        // The controller holds the drift by the end: β and the radius on target.
        let last: f64 = rewards[1500..].iter().sum::<f64>() / 500.0;
        assert!(last > 0.99, "{last}");
    }

    #[test]
    fn direct_actions_span_the_limits_and_are_clipped() {
        let params = EnvParams {
            steering_limit: Some(0.3),
            wheel_speed_limits: Some([10.0, 50.0]),
            initial_noise: 0.0,
            ..EnvParams::default()
        };
        let env = Env::new(&scenario(FIXED), &params).unwrap();
        let mut car = env.car(0);
        let mut obs = [0.0; OBSERVATION_SIZE];
        env.reset(&mut car, Some(0), &mut obs);
        env.step(&mut car, [-5.0, 0.5], &mut obs);
        // Ideal actuators: the applied input is the command.
        assert_eq!(car.applied.steering, -0.3);
        assert_eq!(car.applied.wheel_speed, 40.0);
        assert_eq!(obs[7], -1.0);
        assert_eq!(obs[8], 0.8);
        assert_eq!(env.command_low(), [-0.3, 10.0]);
        assert_eq!(env.command_high(), [0.3, 50.0]);
    }

    #[test]
    fn leaving_the_area_spinning_out_and_the_step_limit_end_episodes() {
        let params = EnvParams {
            max_steps: Some(5),
            ..EnvParams::default()
        };
        let env = Env::new(&scenario(FIXED), &params).unwrap();
        let mut car = env.car(0);
        let mut obs = [0.0; OBSERVATION_SIZE];
        env.reset(&mut car, Some(0), &mut obs);
        let flags: Vec<_> = (0..5)
            .map(|_| env.step(&mut car, [0.0, -1.0], &mut obs).truncated)
            .collect();
        assert_eq!(flags, [false, false, false, false, true]);
        // The next-step autoreset: a new episode, reward 0, no flags.
        let after = env.step_or_reset(&mut car, [0.0, 0.0], &mut obs);
        assert_eq!(after, Transition::default());
        assert_eq!(car.steps(), 0);

        car.state.x = 40.0; // 40 m from the centre of a 10 m circle, more than 3 R
        assert!(env.step(&mut car, [0.0, 0.0], &mut obs).terminated);

        env.reset(&mut car, Some(0), &mut obs);
        car.state.vx = 0.0;
        car.state.vy = 5.0; // moving sideways, β = 90°: not yet a spin-out
        assert!(!env.step(&mut car, [0.0, 0.0], &mut obs).terminated);
        car.state.vx = -5.0;
        car.state.vy = 0.5; // moving backwards, β near 180°
        let spun = env.step(&mut car, [0.0, 0.0], &mut obs);
        assert!(spun.terminated && !spun.truncated);
    }

    /// The circle task of the fixed-circle scenario written as a closed path of one arc.
    fn circle_as_path() -> String {
        FIXED.replace(
            "radius = 10.0           # [m]\ndirection = \"counter_clockwise\"\n\
             center = { kind = \"fixed\", x = 0.0, y = 0.0 }",
            "kind = \"path\"\nclosed = true\nstart = { x = 10.0, y = 0.0, heading = 1.5707963267948966 }\n\
             segments = [{ kind = \"arc\", radius = 10.0, angle = 6.283185307179586 }]",
        )
    }

    /// A path that is the task's circle observes the car as the circle does: the outward
    /// error, the bearing of the centre and the reward agree to rounding.
    #[test]
    fn a_path_around_the_circle_observes_what_the_circle_does() {
        let text = circle_as_path();
        assert_ne!(text, FIXED, "the [task] table of the scenario moved");
        let params = EnvParams {
            mode: ActionMode::Residual,
            ..EnvParams::default()
        };
        let circle = Env::new(&scenario(FIXED), &params).unwrap();
        let path = Env::new(&scenario(&text), &params).unwrap();
        assert_eq!(circle.command_high(), path.command_high());
        let (mut a, mut b) = (circle.car(0), path.car(0));
        let (mut oa, mut ob) = ([0.0; OBSERVATION_SIZE], [0.0; OBSERVATION_SIZE]);
        circle.reset(&mut a, Some(5), &mut oa);
        path.reset(&mut b, Some(5), &mut ob);
        let mut largest = [0.0_f64; OBSERVATION_SIZE];
        for step in 0..1500 {
            let ta = circle.step(&mut a, [0.0, 0.0], &mut oa);
            // The same car: the circle's state is replayed on the path.
            b.state = a.state;
            b.applied = a.applied;
            b.steps = a.steps;
            let tb = path.observe(&mut b, &mut ob);
            for i in 0..OBSERVATION_SIZE {
                largest[i] = largest[i].max((oa[i] - ob[i]).abs());
            }
            assert!(
                (ta.reward - tb.reward).abs() < 1e-3,
                "step {step}: {ta:?} {tb:?}"
            );
            assert_eq!(ta.terminated, tb.terminated, "step {step}");
        }
        // The projection lands on each polyline piece's arc, so ε and the bearing agree to
        // rounding (measured: 7e-12 and 3e-12).
        assert!(largest.iter().all(|d| *d < 1e-9), "{largest:?}");
    }

    /// A figure-eight environment: the drift controller's commands earn rewards in [0, 1] on
    /// the first lobe, and a car far off the path ends its episode.
    #[test]
    fn a_figure_eight_is_an_environment() {
        let text = include_str!("../../../scenarios/figure_eight.toml");
        let params = EnvParams {
            mode: ActionMode::Residual,
            ..EnvParams::default()
        };
        let env = Env::new(&scenario(text), &params).unwrap();
        let (low, high) = env.observation_bounds();
        assert_eq!((low[4], high[4]), (-3.0, 3.0));
        let mut car = env.car(0);
        let mut obs = [0.0; OBSERVATION_SIZE];
        env.reset(&mut car, Some(1), &mut obs);
        let mut total = 0.0;
        // 8 s: the first lobe's drift (the passage after it is issue 13's open part).
        for _ in 0..800 {
            let t = env.step(&mut car, [0.0, 0.0], &mut obs);
            assert!(!t.terminated, "{obs:?}");
            assert!((0.0..=1.0).contains(&t.reward));
            assert!((0..OBSERVATION_SIZE).all(|i| (low[i]..=high[i]).contains(&obs[i])));
            total += t.reward;
        }
        assert!(total > 400.0, "mean reward {}", total / 800.0);
        // At (0, 45): 25 m outside the first circle (about (0, 10), R0 10 m), more than
        // (3 − 1) R0 off the path.
        car.state.x = 0.0;
        car.state.y = 45.0;
        assert!(env.step(&mut car, [0.0, 0.0], &mut obs).terminated);
    }

    #[test]
    fn bad_parameters_name_their_field() {
        let s = scenario(FIXED);
        let cases = [
            (
                EnvParams {
                    max_distance_ratio: 0.5,
                    ..EnvParams::default()
                },
                "max_distance_ratio",
            ),
            (
                EnvParams {
                    steering_limit: Some(-1.0),
                    ..EnvParams::default()
                },
                "steering_limit",
            ),
            (
                EnvParams {
                    wheel_speed_limits: Some([30.0, 20.0]),
                    ..EnvParams::default()
                },
                "wheel_speed_limits",
            ),
            (
                EnvParams {
                    max_steps: Some(0),
                    ..EnvParams::default()
                },
                "max_steps",
            ),
            (
                EnvParams {
                    initial_noise: f64::NAN,
                    ..EnvParams::default()
                },
                "initial_noise",
            ),
        ];
        for (params, field) in cases {
            let err = Env::new(&s, &params).unwrap_err();
            let crate::Error::Model(drift_model::Error::InvalidParameter { name, .. }) = err else {
                panic!("{err}");
            };
            assert_eq!(name, field);
        }
    }
}
