//! The paper's bicycle model with combined-slip tire forces and load transfer.

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::integrate::Rk4;
use crate::lanes::Real;
use crate::params::VehicleParams;
use crate::state::{Actuation, BodyVelocity, StateDerivative, VehicleState};
use crate::tire::TireModel;

/// A validated vehicle: the model's equations over [`VehicleParams`].
///
/// Kinetics (world frame; f_f· in the front-wheel frame, f_r· in the body frame):
///
/// ```text
/// m ẍ   = f_fx cos(ψ+δ) − f_fy sin(ψ+δ) + f_rx cos ψ − f_ry sin ψ
/// m ÿ   = f_fx sin(ψ+δ) + f_fy cos(ψ+δ) + f_rx sin ψ + f_ry cos ψ
/// I_z ψ̈ = (f_fy cos δ + f_fx sin δ) l_f − f_ry l_r
/// ```
///
/// Contact-point velocities, with u = V cos β and v = V sin β the body-frame velocity:
///
/// ```text
/// v_fx = V cos(β − δ) + ψ̇ l_f sin δ     v_fy = V sin(β − δ) + ψ̇ l_f cos δ
/// v_rx = V cos β                          v_ry = V sin β − ψ̇ l_r
/// ```
///
/// Slips s_ix = (v_ix − ω r_i)/(ω r_i), s_iy = v_iy/(ω r_i), s_i = |(s_ix, s_iy)|; friction
/// coefficients μ_ij = −(s_ij/s_i)·|μ(s_i)| ([`TireModel`]); forces f_ij = μ_ij f_iz with the
/// normal forces of the paper's load transfer:
///
/// ```text
/// den  = l_f + l_r + h (μ_fx cos δ − μ_fy sin δ − μ_rx)
/// f_fz = (l_r − μ_rx h) m g / den,   f_rz = (l_f + (μ_fx cos δ − μ_fy sin δ) h) m g / den
/// ```
///
/// Where the paper is undefined we take its limits: zero force at zero slip, and a floor on
/// |ω r| in the slip denominators ([`VehicleParams::slip_speed_floor`]), so that every finite
/// state and input (V = 0, ω = 0, ω < 0) gives a finite derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    params: VehicleParams,
}

/// Everything about one axle that the derivative computes, for telemetry.
///
/// `T` is `f64` outside this crate (the model computes batches of states in lanes of `T`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AxleKinetics<T = f64> {
    /// Contact-point velocity along the wheel [m/s] (front: wheel frame; rear: body frame).
    pub contact_vx: T,
    /// Contact-point velocity across the wheel, positive left [m/s].
    pub contact_vy: T,
    /// Longitudinal slip s_x [-].
    pub slip_x: T,
    /// Lateral slip s_y [-].
    pub slip_y: T,
    /// Combined slip s = |(s_x, s_y)| [-].
    pub slip: T,
    /// Longitudinal friction coefficient μ_x [-].
    pub mu_x: T,
    /// Lateral friction coefficient μ_y [-].
    pub mu_y: T,
    /// Normal force f_z \[N\].
    pub normal_force: T,
    /// Longitudinal force f_x \[N\].
    pub force_x: T,
    /// Lateral force f_y \[N\].
    pub force_y: T,
}

/// The extended quantities of one model evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Kinetics {
    /// Speed V [m/s].
    pub speed: f64,
    /// Sideslip β ∈ (−π, π] \[rad\].
    pub sideslip: f64,
    /// Front axle (forces in the front-wheel frame).
    pub front: AxleKinetics,
    /// Rear axle (forces in the body frame).
    pub rear: AxleKinetics,
    /// Net force along the body x axis \[N\].
    pub body_force_x: f64,
    /// Net force along the body y axis \[N\].
    pub body_force_y: f64,
    /// Yaw moment about the centre of gravity [N·m].
    pub yaw_moment: f64,
}

/// The terms of the model that depend on the car and a held input but not on the state: what
/// [`Vehicle::step`] computes once and its four RK4 stages share.
///
/// Built by [`Vehicle::hold`]; [`Vehicle::derivative_held`] with it gives the same bits as
/// [`Vehicle::derivative`] with the input it was built from.
///
/// `T` is `f64` outside this crate (inside, the input of a batch of states in lanes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldInput<T = f64> {
    /// sin δ [-].
    sin_steering: T,
    /// cos δ [-].
    cos_steering: T,
    /// The front wheel.
    front: WheelSurface<T>,
    /// The rear wheel.
    rear: WheelSurface<T>,
    /// 1/m [1/kg].
    inv_mass: f64,
    /// 1/I_z [1/(kg·m²)].
    inv_yaw_inertia: f64,
}

/// A wheel's surface speed and the reciprocal of the slip denominator it gives.
#[derive(Debug, Clone, Copy, PartialEq)]
struct WheelSurface<T> {
    /// Surface speed ω r [m/s].
    speed: T,
    /// Reciprocal of the slip denominator, 1/max(|ω r|, floor) [s/m].
    inv_slip_den: T,
}

/// Body-frame resultant of the tire forces and the per-axle details.
struct BodyForces<T> {
    fx: T,
    fy: T,
    mz: T,
    front: AxleKinetics<T>,
    rear: AxleKinetics<T>,
}

impl Vehicle {
    /// Validates `params` and builds the model.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter) naming the field.
    pub fn new(params: VehicleParams) -> Result<Self> {
        params.validate()?;
        Ok(Self { params })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// Checks that `tire` may be used with this car (see [`VehicleParams::check_tire`]).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter).
    pub fn check_tire(&self, tire: &TireModel) -> Result<()> {
        self.params.check_tire(tire)
    }

    /// The input-only terms of the model for `input`, for repeated
    /// [`derivative_held`](Self::derivative_held) calls under the same input.
    #[inline]
    #[must_use]
    pub fn hold(&self, input: &Actuation) -> HeldInput {
        self.hold_lanes(input.steering, input.wheel_speed)
    }

    /// [`hold`](Self::hold) of inputs in lanes: steering δ \[rad\], wheel speed ω \[rad/s\].
    #[inline(always)]
    pub(crate) fn hold_lanes<T: Real>(&self, steering: T, wheel_speed: T) -> HeldInput<T> {
        let p = &self.params;
        let (sin_steering, cos_steering) = steering.sin_cos();
        let wheel = |radius: f64| {
            let speed = wheel_speed * radius;
            WheelSurface {
                speed,
                inv_slip_den: T::splat(1.0) / speed.abs().max(T::splat(p.slip_speed_floor)),
            }
        };
        HeldInput {
            sin_steering,
            cos_steering,
            front: wheel(p.wheel_radius_front),
            rear: wheel(p.wheel_radius_rear),
            inv_mass: 1.0 / p.mass,
            inv_yaw_inertia: 1.0 / p.yaw_inertia,
        }
    }

    /// The state derivative Ẋ = f(X, U).
    ///
    /// `tire` must have passed [`check_tire`](Self::check_tire); the result is then finite for
    /// every finite state and input.
    #[inline]
    #[must_use]
    pub fn derivative(
        &self,
        state: &VehicleState,
        input: &Actuation,
        tire: &TireModel,
    ) -> StateDerivative {
        self.derivative_held(state, &self.hold(input), tire)
    }

    /// [`derivative`](Self::derivative) under the input that `held` was built from, without
    /// recomputing its input-only terms: the same bits.
    #[inline]
    #[must_use]
    pub fn derivative_held(
        &self,
        state: &VehicleState,
        held: &HeldInput,
        tire: &TireModel,
    ) -> StateDerivative {
        StateDerivative::from_array(self.rates(&state.to_array(), held, tire))
    }

    /// [`derivative_held`](Self::derivative_held) of states in lanes, as arrays in the order
    /// of [`VehicleState::to_array`] and [`StateDerivative::to_array`].
    // Always inlined: the four RK4 stages of a step then form one function whose stages the
    // processor overlaps. `body_forces` is left to the compiler: inlined four times, the scalar
    // step was a third slower.
    #[inline(always)]
    pub(crate) fn rates<T: Real>(
        &self,
        x: &[T; 6],
        held: &HeldInput<T>,
        tire: &TireModel,
    ) -> [T; 6] {
        let [_, _, yaw, vx, vy, yaw_rate] = *x;
        let (sin_yaw, cos_yaw) = yaw.sin_cos();
        let forward = vx * cos_yaw + vy * sin_yaw;
        let left = -vx * sin_yaw + vy * cos_yaw;
        let f = self.body_forces(forward, left, yaw_rate, held, tire);
        [
            vx,
            vy,
            yaw_rate,
            (f.fx * cos_yaw - f.fy * sin_yaw) * held.inv_mass,
            (f.fx * sin_yaw + f.fy * cos_yaw) * held.inv_mass,
            f.mz * held.inv_yaw_inertia,
        ]
    }

    /// The state derivative together with the extended quantities (speed, sideslip, contact
    /// velocities, slips, friction coefficients, normal and tire forces).
    #[must_use]
    pub fn derivative_with_kinetics(
        &self,
        state: &VehicleState,
        input: &Actuation,
        tire: &TireModel,
    ) -> (StateDerivative, Kinetics) {
        let held = self.hold(input);
        let body = state.body_velocity();
        let f = self.body_forces(body.forward, body.left, body.yaw_rate, &held, tire);
        let kinetics = Kinetics {
            speed: state.speed(),
            sideslip: state.sideslip(),
            front: f.front,
            rear: f.rear,
            body_force_x: f.fx,
            body_force_y: f.fy,
            yaw_moment: f.mz,
        };
        (self.derivative_held(state, &held, tire), kinetics)
    }

    /// The body-frame dynamics (u̇, v̇, ṙ) of the body velocity with the inputs held:
    /// u̇ = F_x/m + r v, v̇ = F_y/m − r u, ṙ = M_z/I_z [m/s², m/s², rad/s²].
    ///
    /// Position and heading do not enter the forces, so these three equations are the whole
    /// dynamics of a drift; the equilibrium solver works on them.
    #[must_use]
    pub fn body_acceleration(
        &self,
        body: &BodyVelocity,
        input: &Actuation,
        tire: &TireModel,
    ) -> [f64; 3] {
        let f = self.body_forces(
            body.forward,
            body.left,
            body.yaw_rate,
            &self.hold(input),
            tire,
        );
        let p = &self.params;
        [
            f.fx / p.mass + body.yaw_rate * body.left,
            f.fy / p.mass - body.yaw_rate * body.forward,
            f.mz / p.yaw_inertia,
        ]
    }

    /// One integrator step of the world-frame state with the inputs held: the input-only terms
    /// once ([`hold`](Self::hold)), then RK4 over [`derivative_held`](Self::derivative_held),
    /// bit for bit RK4 over [`derivative`](Self::derivative).
    #[inline]
    #[must_use]
    pub fn step(
        &self,
        state: &VehicleState,
        input: &Actuation,
        tire: &TireModel,
        integrator: &Rk4,
    ) -> VehicleState {
        let held = self.hold(input);
        let next = integrator.advance(state.to_array(), |x| self.rates(x, &held, tire));
        VehicleState::from_array(next)
    }

    #[inline]
    pub(crate) fn body_forces_parts(
        &self,
        body: &BodyVelocity,
        input: &Actuation,
    ) -> (AxleKinetics, AxleKinetics) {
        let f = self.body_forces(
            body.forward,
            body.left,
            body.yaw_rate,
            &self.hold(input),
            &TireModel::Constant { mu: 1.0 },
        );
        (f.front, f.rear)
    }

    /// The tire forces at body velocity (u, v) [m/s] and yaw rate r \[rad/s\].
    #[inline]
    fn body_forces<T: Real>(
        &self,
        u: T,
        v: T,
        r: T,
        held: &HeldInput<T>,
        tire: &TireModel,
    ) -> BodyForces<T> {
        let p = &self.params;
        let (sin_d, cos_d) = (held.sin_steering, held.cos_steering);

        // Contact-point velocities: front in the wheel frame, rear in the body frame.
        let front_v = (
            u * cos_d + (v + r * p.lf) * sin_d,
            (v + r * p.lf) * cos_d - u * sin_d,
        );
        let rear_v = (u, v - r * p.lr);

        let mut front = slip_and_friction(front_v, &held.front, tire);
        let mut rear = slip_and_friction(rear_v, &held.rear, tire);

        // Load transfer.
        let front_long = front.mu_x * cos_d - front.mu_y * sin_d;
        let weight = p.mass * p.gravity;
        let den = T::splat(p.wheelbase()) + (front_long - rear.mu_x) * p.cg_height;
        let weight_per_den = T::splat(weight) / den;
        front.normal_force = (T::splat(p.lr) - rear.mu_x * p.cg_height) * weight_per_den;
        rear.normal_force = (T::splat(p.lf) + front_long * p.cg_height) * weight_per_den;
        for axle in [&mut front, &mut rear] {
            axle.force_x = axle.mu_x * axle.normal_force;
            axle.force_y = axle.mu_y * axle.normal_force;
        }

        BodyForces {
            fx: front.force_x * cos_d - front.force_y * sin_d + rear.force_x,
            fy: front.force_x * sin_d + front.force_y * cos_d + rear.force_y,
            mz: (front.force_y * cos_d + front.force_x * sin_d) * p.lf - rear.force_y * p.lr,
            front,
            rear,
        }
    }
}

/// Slips and friction coefficients of one axle from its contact velocity [m/s] and its wheel;
/// the normal and tire forces are left at zero for the caller.
#[inline(always)]
fn slip_and_friction<T: Real>(
    contact: (T, T),
    wheel: &WheelSurface<T>,
    tire: &TireModel,
) -> AxleKinetics<T> {
    let slip_x = (contact.0 - wheel.speed) * wheel.inv_slip_den;
    let slip_y = contact.1 * wheel.inv_slip_den;
    let slip_squared = slip_x * slip_x + slip_y * slip_y;
    let slip = slip_squared.sqrt();
    let ratio = tire.ratio_lanes(slip, slip_squared);
    let zero = T::splat(0.0);
    AxleKinetics {
        contact_vx: contact.0,
        contact_vy: contact.1,
        slip_x,
        slip_y,
        slip,
        mu_x: -slip_x * ratio,
        mu_y: -slip_y * ratio,
        normal_force: zero,
        force_x: zero,
        force_y: zero,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TireParams;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn fullsize() -> Vehicle {
        Vehicle::new(VehicleParams::fullsize()).unwrap()
    }

    fn check(x: [f64; 6], delta: f64, omega: f64, tire: TireParams, expected: [f64; 6], tol: f64) {
        let d = fullsize().derivative(
            &VehicleState::from_array(x),
            &Actuation {
                steering: delta,
                wheel_speed: omega,
            },
            &tire.into(),
        );
        for (i, (got, want)) in d.to_array().iter().zip(expected).enumerate() {
            assert!(
                (got - want).abs() <= tol,
                "component {i}: got {got}, want {want}"
            );
        }
    }

    #[test]
    fn spec_test_vector_straight_start() {
        check(
            [-1.0, -11.0, 0.0, 1.0, 0.0, 0.0],
            0.3,
            20.0,
            TireParams::SNOW,
            [
                1.0,
                0.0,
                0.0,
                1.270_396_289_09,
                0.210_852_310_378,
                0.436_956_980_021,
            ],
            1e-10,
        );
    }

    #[test]
    fn spec_test_vector_general_state_on_ice() {
        check(
            [2.0, 3.0, 0.7, 2.5, -1.5, 0.4],
            -0.2,
            30.0,
            TireParams::ICE,
            [
                2.5,
                -1.5,
                0.4,
                0.459_576_768_191,
                0.567_684_340_341,
                -0.242_076_968_508,
            ],
            1e-10,
        );
    }

    #[test]
    fn spec_test_vector_the_r10_drift_is_centripetal() {
        // The printed drift state is rounded, so its residual accelerations are ~1e-6.
        check(
            [10.0, 0.0, PI / 2.0 + 3.0 * PI / 8.0, 0.0, 3.4523, 0.34523],
            0.12732,
            32.27735,
            TireParams::SNOW,
            [0.0, 3.4523, 0.34523, -1.191_816_2, -2.0e-6, -4.1e-6],
            2e-6,
        );
    }

    #[test]
    fn hand_derived_pure_rolling_has_no_force() {
        // Moving at 5 m/s with the wheels rolling at exactly 5 m/s: zero slip, zero force.
        let car = fullsize();
        let state = VehicleState {
            vx: 5.0,
            ..VehicleState::default()
        };
        let input = Actuation {
            steering: 0.0,
            wheel_speed: 5.0 / 0.33,
        };
        let (d, k) = car.derivative_with_kinetics(&state, &input, &TireParams::SNOW.into());
        assert_eq!(d.ax, 0.0);
        assert_eq!(d.ay, 0.0);
        assert_eq!(d.yaw_accel, 0.0);
        // Static load split: f_fz = l_r m g / L.
        let expected_front = 1.408 * 2220.0 * 9.8 / (1.446 + 1.408);
        assert!((k.front.normal_force - expected_front).abs() < 1e-9);
    }

    #[test]
    fn hand_derived_pure_spin_from_rest() {
        // At rest with the wheels spinning, s = (0 − ωr)/(ωr) = −1 on both axles, μ_x = D sin(C atan B)
        // forward; with δ = 0 all force is longitudinal.
        let car = fullsize();
        let tire = TireParams::SNOW;
        let input = Actuation {
            steering: 0.0,
            wheel_speed: 20.0,
        };
        let (d, k) = car.derivative_with_kinetics(&VehicleState::default(), &input, &tire.into());
        let mu = tire.d * (tire.c * tire.b.atan()).sin();
        assert!((k.front.mu_x - mu).abs() < 1e-15 && (k.rear.mu_x - mu).abs() < 1e-15);
        // Both axles at the same μ: the total is μ m g whatever the load split.
        assert!((d.ax - mu * 9.8).abs() < 1e-12);
        assert_eq!(d.ay, 0.0);
    }

    #[test]
    fn singular_inputs_stay_finite() {
        let car = fullsize();
        let tire = TireParams::SNOW.into();
        for omega in [0.0, -0.0, 1e-300, -20.0] {
            for vx in [0.0, 1e-12, 3.0] {
                let state = VehicleState {
                    vx,
                    ..VehicleState::default()
                };
                let input = Actuation {
                    steering: 0.2,
                    wheel_speed: omega,
                };
                let d = car.derivative(&state, &input, &tire);
                assert!(
                    d.to_array().iter().all(|v| v.is_finite()),
                    "ω {omega}, vx {vx}"
                );
            }
        }
    }

    #[test]
    fn reversing_wheels_push_backwards() {
        let car = fullsize();
        let input = Actuation {
            steering: 0.0,
            wheel_speed: -10.0,
        };
        let d = car.derivative(&VehicleState::default(), &input, &TireParams::SNOW.into());
        assert!(d.ax < 0.0);
    }

    /// Any state, input, tire and integrator, far beyond what a drift visits: both preset cars,
    /// the magic formula with C = 2 (the shortcut) and any other C, the constant model, ω = 0.
    fn any_case() -> impl Strategy<Value = (Vehicle, VehicleState, Actuation, TireModel, Rk4)> {
        let car = prop_oneof![Just(VehicleParams::fullsize()), Just(VehicleParams::rc10())]
            .prop_map(|p| Vehicle::new(p).unwrap());
        let state = [
            -1e4..1e4f64,
            -1e4..1e4,
            -100.0..100.0,
            -100.0..100.0,
            -100.0..100.0,
            -50.0..50.0,
        ]
        .prop_map(VehicleState::from_array);
        let input = (
            -1.5..1.5f64,
            prop_oneof![1 => Just(0.0), 9 => -500.0..500.0f64],
        )
            .prop_map(|(steering, wheel_speed)| Actuation {
                steering,
                wheel_speed,
            });
        // D < 1.6 suits both cars (h·D < min(l_f, l_r)).
        let tire = prop_oneof![
            (0.1..20.0f64, 0.01..1.6f64).prop_map(|(b, d)| TireParams { b, c: 2.0, d }.into()),
            (0.1..20.0f64, 0.1..=2.0f64, 0.01..1.6f64)
                .prop_map(|(b, c, d)| TireParams { b, c, d }.into()),
            (0.01..1.6f64).prop_map(|mu| TireModel::Constant { mu }),
        ];
        let rk4 = (1e-4..0.1f64, 1..4u32).prop_map(|(dt, n)| Rk4::new(dt, n).unwrap());
        (car, state, input, tire, rk4)
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 5000, failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn step_is_rk4_over_derivative_bit_for_bit(
            (car, state, input, tire, rk4) in any_case()
        ) {
            let plain = rk4.step(state.to_array(), |x| {
                car.derivative(&VehicleState::from_array(*x), &input, &tire).to_array()
            });
            let step = car.step(&state, &input, &tire, &rk4).to_array();
            prop_assert_eq!(step.map(f64::to_bits), plain.map(f64::to_bits), "{:?}", step);
        }
    }
}
