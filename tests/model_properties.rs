//! Invariants of the vehicle model over wide input ranges (proptest).

use drift::model::{
    Actuation, Kinetics, TireModel, TireParams, Vehicle, VehicleParams, VehicleState, wrap_angle,
};
use proptest::prelude::*;

/// What rounding leaves of a zero force: ω = V/r is not exact in floating point, so "zero"
/// slips are ~1e-16 and the forces ~1e-12 of the weight \[N\].
const ROUNDING_FORCE: f64 = 1e-8 * 2220.0 * 9.8;

fn fullsize() -> Vehicle {
    Vehicle::new(VehicleParams::fullsize()).expect("the preset is valid")
}

/// Any finite state, far beyond what a drift visits.
fn any_state() -> impl Strategy<Value = VehicleState> {
    (
        -1e4..1e4f64,
        -1e4..1e4f64,
        -100.0..100.0f64,
        -100.0..100.0f64,
        -100.0..100.0f64,
        -50.0..50.0f64,
    )
        .prop_map(|(x, y, yaw, vx, vy, yaw_rate)| VehicleState {
            x,
            y,
            yaw,
            vx,
            vy,
            yaw_rate,
        })
}

/// Any input, reversing and standstill included (ω = 0 exactly a tenth of the time).
fn any_input() -> impl Strategy<Value = Actuation> {
    (
        -1.5..1.5f64,
        prop_oneof![1 => Just(0.0), 9 => -500.0..500.0f64],
    )
        .prop_map(|(steering, wheel_speed)| Actuation {
            steering,
            wheel_speed,
        })
}

/// Any tire the full-size car accepts (h·D < min(l_f, l_r) needs D < 2.65).
fn any_tire() -> impl Strategy<Value = TireModel> {
    prop_oneof![
        (0.1..20.0f64, 0.1..=2.0f64, 0.01..2.0f64)
            .prop_map(|(b, c, d)| TireModel::Pacejka(TireParams { b, c, d })),
        (0.01..2.0f64).prop_map(|mu| TireModel::Constant { mu }),
    ]
}

fn kinetics(state: &VehicleState, input: &Actuation, tire: &TireModel) -> Kinetics {
    fullsize().derivative_with_kinetics(state, input, tire).1
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn derivative_is_finite(state in any_state(), input in any_input(), tire in any_tire()) {
        let (d, k) = fullsize().derivative_with_kinetics(&state, &input, &tire);
        prop_assert!(d.to_array().iter().all(|v| v.is_finite()), "{d:?}");
        prop_assert!(k.front.normal_force.is_finite() && k.rear.normal_force.is_finite());
    }

    #[test]
    fn normal_forces_are_positive_and_carry_the_weight(
        state in any_state(), input in any_input(), tire in any_tire()
    ) {
        let k = kinetics(&state, &input, &tire);
        let weight = 2220.0 * 9.8;
        prop_assert!(k.front.normal_force > 0.0 && k.rear.normal_force > 0.0, "{k:?}");
        let sum = k.front.normal_force + k.rear.normal_force;
        prop_assert!((sum - weight).abs() <= 1e-9 * weight, "sum {sum}");
    }

    #[test]
    fn friction_is_bounded_by_the_peak(state in any_state(), input in any_input(), tire in any_tire()) {
        let k = kinetics(&state, &input, &tire);
        for axle in [k.front, k.rear] {
            prop_assert!(axle.mu_x.hypot(axle.mu_y) <= tire.peak() * (1.0 + 1e-12));
        }
    }

    /// Reflecting the world in the x axis (y, ψ, ẏ, ψ̇ and δ change sign) reflects the
    /// derivative.
    #[test]
    fn mirror_symmetry(state in any_state(), input in any_input(), tire in any_tire()) {
        let car = fullsize();
        let mirrored = VehicleState { y: -state.y, yaw: -state.yaw, vy: -state.vy, yaw_rate: -state.yaw_rate, ..state };
        let mirrored_input = Actuation { steering: -input.steering, ..input };
        let d = car.derivative(&state, &input, &tire).to_array();
        let m = car.derivative(&mirrored, &mirrored_input, &tire).to_array();
        let sign = [1.0, -1.0, -1.0, 1.0, -1.0, -1.0];
        for i in 0..6 {
            let scale = d[i].abs().max(1.0);
            prop_assert!((m[i] - sign[i] * d[i]).abs() <= 1e-9 * scale, "component {i}: {} vs {}", m[i], d[i]);
        }
    }

    /// Driving straight with the wheels rolling at the ground speed: no slip, no force.
    #[test]
    fn zero_slip_gives_zero_force(
        x in -100.0..100.0f64, y in -100.0..100.0f64, yaw in -10.0..10.0f64,
        speed in 0.5..50.0f64, tire in any_tire()
    ) {
        let state = VehicleState { x, y, yaw, vx: speed * yaw.cos(), vy: speed * yaw.sin(), yaw_rate: 0.0 };
        let input = Actuation { steering: 0.0, wheel_speed: speed / 0.33 };
        let (d, k) = fullsize().derivative_with_kinetics(&state, &input, &tire);
        for axle in [k.front, k.rear] {
            prop_assert!(axle.slip < 1e-12, "{axle:?}");
            prop_assert!(axle.force_x.abs() < ROUNDING_FORCE && axle.force_y.abs() < ROUNDING_FORCE, "{axle:?}");
        }
        prop_assert!(d.ax.abs() < 1e-8 && d.ay.abs() < 1e-8 && d.yaw_accel.abs() < 1e-8, "{d:?}");
    }

    /// One axle at zero slip carries no tire force whatever the other does.
    #[test]
    fn zero_rear_slip_gives_zero_rear_force(
        forward in 0.5..30.0f64, yaw_rate in -2.0..2.0f64, steering in -0.6..0.6f64, tire in any_tire()
    ) {
        // v_rx = u = ω r_r and v_ry = v − r l_r = 0.
        let state = VehicleState { vx: forward, vy: yaw_rate * 1.408, yaw_rate, ..VehicleState::default() };
        let input = Actuation { steering, wheel_speed: forward / 0.33 };
        let k = kinetics(&state, &input, &tire);
        prop_assert!(k.rear.slip < 1e-12, "{:?}", k.rear);
        prop_assert!(k.rear.force_x.abs() < ROUNDING_FORCE && k.rear.force_y.abs() < ROUNDING_FORCE, "{:?}", k.rear);
    }

    #[test]
    fn wrap_angle_lands_in_the_half_open_interval(angle in -1e6..1e6f64) {
        let w = wrap_angle(angle);
        prop_assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
        prop_assert!(((angle - w) / std::f64::consts::TAU).fract().abs() < 1e-6
            || (1.0 - ((angle - w) / std::f64::consts::TAU).fract().abs()) < 1e-6);
    }

    #[test]
    fn vehicle_params_toml_round_trip(mass in 0.1..1e4f64, h in 0.0..1.0f64, floor in 0.001..1.0f64) {
        let params = VehicleParams { mass, cg_height: h, slip_speed_floor: floor, ..VehicleParams::fullsize() };
        let text = toml::to_string(&params).expect("serialisable");
        let back: VehicleParams = toml::from_str(&text).expect("parses back");
        prop_assert_eq!(back, params);
    }
}
