//! Prints drift equilibria of a preset car and a short open-loop trajectory from one of them.
//!
//! ```text
//! cargo run --release --example equilibrium            # the full-size car on snow, R 10 m
//! cargo run --release --example equilibrium -- rc10    # the 1/10 car on its floor tire, R 1 m
//! ```

use std::f64::consts::PI;

use drift::model::{Rk4, TireModel, TireParams, Vehicle, VehicleParams, VehicleState};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let which = std::env::args().nth(1).unwrap_or_else(|| "fullsize".into());
    let (params, tire, radius, sideslip): (VehicleParams, TireModel, f64, f64) =
        match which.as_str() {
            "fullsize" => (
                VehicleParams::fullsize(),
                TireParams::SNOW.into(),
                10.0,
                -3.0 * PI / 8.0,
            ),
            "rc10" => (
                VehicleParams::rc10(),
                TireParams::RC_FLOOR.into(),
                1.0,
                -1.2,
            ),
            other => return Err(format!("unknown car `{other}`: use `fullsize` or `rc10`").into()),
        };
    let car = Vehicle::new(params)?;
    let equilibria = car.drift_equilibria(radius, sideslip, &tire)?;
    println!("{which}: drift equilibria on R {radius} m at beta {sideslip:.4} rad ({tire:?})");
    println!(
        "  V [m/s]   delta [rad]   omega [rad/s]   omega*r [m/s]   stable   eigenvalues [1/s]"
    );
    for eq in &equilibria {
        let eig: Vec<String> = eq
            .eigenvalues
            .iter()
            .map(|e| format!("{:.4}{:+.4}i", e.re, e.im))
            .collect();
        println!(
            "  {:7.4}   {:11.5}   {:13.5}   {:13.4}   {:6}   {}",
            eq.speed,
            eq.steering,
            eq.wheel_speed,
            eq.wheel_speed * params.wheel_radius_rear,
            eq.is_stable(),
            eig.join(", ")
        );
    }
    let Some(eq) = equilibria.iter().find(|e| e.steering > 0.0) else {
        return Err("no drift branch that steers into the turn".into());
    };

    // Hold the inputs from a point on the circle about the origin and watch it stay there.
    let yaw = PI / 2.0 - sideslip;
    let mut state = VehicleState {
        x: radius,
        vy: eq.speed,
        yaw,
        yaw_rate: eq.yaw_rate(),
        ..Default::default()
    };
    let rk4 = Rk4::new(0.01, 1)?;
    println!("\nopen loop with the inputs held, RK4 at 0.01 s:");
    println!("  t [s]    x [m]     y [m]    beta [rad]   distance from centre [m]");
    for k in 0..=2000u32 {
        if k % 250 == 0 {
            let t = f64::from(k) * rk4.dt;
            println!(
                "  {t:5.2}  {:8.4}  {:8.4}  {:9.5}    {:.6}",
                state.x,
                state.y,
                state.sideslip(),
                state.x.hypot(state.y)
            );
        }
        state = car.step(&state, &eq.actuation(), &tire, &rk4);
    }
    Ok(())
}
