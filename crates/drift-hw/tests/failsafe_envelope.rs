//! The negative test of the spin-out envelope (reliability.md row 6): the nominal drifts of the
//! simulator, from start-up to steady state, never trip it.

use drift_hw::onboard::failsafe::{Failsafe, FailsafeConfig, Inputs, Mode, Motion};

fn repo(path: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

#[test]
fn nominal_drifts_never_leave_the_envelope() {
    for name in [
        "rc10_fixed_circle",
        "fixed_circle",
        "fixed_circle_from_rest",
        "moving_center",
        "varying_interaction",
    ] {
        let scenario = drift_io::scenario::load(&repo(&format!("scenarios/{name}.toml"))).unwrap();
        let run = drift_sim::runner::run(&scenario).unwrap();
        let period = scenario.controller().period;
        let mut failsafe = Failsafe::new(FailsafeConfig::default(), period).unwrap();
        // Arm on the first second of the start pose, then follow the run.
        let first = run.rows[0];
        let motion = |r: &drift_io::trace::TraceRow| Motion {
            x: r.x,
            y: r.y,
            speed: r.speed(),
            sideslip: r.beta,
            yaw_rate: r.yaw_rate,
        };
        let mut t = -1.05;
        while t < 0.0 {
            failsafe.update(&fresh(t, motion(&first)));
            t += period;
        }
        assert_eq!(failsafe.mode(), Mode::Driving, "{name}");
        let mut worst = 0.0_f64;
        for row in &run.rows {
            let transition = failsafe.update(&fresh(row.t, motion(row)));
            worst = worst.max(row.beta.abs());
            assert!(
                transition.is_none(),
                "{name}: {transition:?} at {} s",
                row.t
            );
        }
        println!("{name}: largest |beta| {worst:.3} rad");
    }
}

fn fresh(t: f64, motion: Motion) -> Inputs {
    Inputs {
        t,
        last_pose: Some(t),
        last_vesc: Some(t),
        last_enable: Some(t),
        imu_required: true,
        last_imu: Some(t),
        motion: Some(motion),
    }
}
