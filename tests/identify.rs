//! Identification from the simulator's own logs (issue 16): the excitation manoeuvre
//! (`scenarios/rc10_excite.toml`, realistic sensors and actuators) is run, its MCAP log written
//! and read back, and `drift_identify` fits the tire and the yaw inertia to it, from the
//! rc10 preset's values as the prior.

use std::path::{Path, PathBuf};

use drift::identify::{Error, Identification, IdentifyParams, Log, Prior, identify};
use drift::io::record::{McapRecorder, read_trace};
use drift::io::scenario::ScenarioFile;
use drift::io::trace::TraceRow;
use drift::model::{ActuatorModel, ActuatorParams, TireParams, VehicleParams};
use drift::sim::runner;

use crate::util::scenarios_dir;

/// The floor tire line of the shipped manoeuvre.
const FLOOR_TIRE: &str = "tire = { kind = \"rc_floor\" }";

/// Runs the excitation manoeuvre on `tire` (a `[ground]` `tire = …` line) with `seed` for
/// `duration` \[s\] and writes its log into `dir`.
fn excitation_log(dir: &Path, tire: &str, seed: u64, duration: f64) -> PathBuf {
    let rows = excitation_rows(&[(FLOOR_TIRE, tire)], seed, duration);
    write_log(&dir.join(format!("excite_{seed}.mcap")), &rows)
}

/// The rows of the excitation manoeuvre with `seed` for `duration` \[s\], each `(from, to)`
/// of `edits` replaced in its file first.
fn excitation_rows(edits: &[(&str, &str)], seed: u64, duration: f64) -> Vec<TraceRow> {
    let path = scenarios_dir().join("rc10_excite.toml");
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    let mut scenario = ScenarioFile::parse(&text, &path)
        .and_then(|f| f.validate(&text, &path))
        .unwrap()
        .with_duration(duration)
        .unwrap();
    scenario.seed = seed;
    runner::run(&scenario).unwrap().rows
}

/// Writes `rows` as an MCAP log at `path`.
fn write_log(path: &Path, rows: &[TraceRow]) -> PathBuf {
    let mut log = McapRecorder::create(path).unwrap();
    for row in rows {
        log.write_step(row, &()).unwrap();
    }
    log.finish().unwrap();
    path.to_owned()
}

fn prior() -> Prior {
    Prior {
        vehicle: VehicleParams::rc10(),
        tire: TireParams::RC_FLOOR,
        actuators: ActuatorModel::Realistic(ActuatorParams::rc10()),
    }
}

/// The fit of the log at `path` at one window placement (the placement test fits at more).
fn fit(path: &Path) -> Result<Identification, Error> {
    fit_with(
        path,
        &IdentifyParams {
            placements: 1,
            ..IdentifyParams::default()
        },
    )
}

fn fit_with(path: &Path, params: &IdentifyParams) -> Result<Identification, Error> {
    let rows = read_trace(path).unwrap();
    let name = path.display().to_string();
    identify(
        &[Log {
            name: &name,
            rows: &rows,
        }],
        &prior(),
        params,
    )
}

/// Relative errors of B, C, D and I_z against `truth` and the rc10's I_z.
fn errors(fit: &Identification, truth: TireParams) -> [f64; 4] {
    let iz = VehicleParams::rc10().yaw_inertia;
    [
        fit.tire.b / truth.b - 1.0,
        fit.tire.c / truth.c - 1.0,
        fit.tire.d / truth.d - 1.0,
        fit.vehicle.yaw_inertia / iz - 1.0,
    ]
}

/// The targets: B, C, D within 5 %, I_z within 10 %, every parameter excited.
fn assert_identified(fit: &Identification, truth: TireParams) {
    let e = errors(fit, truth);
    assert!(
        e[..3].iter().all(|e| e.abs() < 0.05) && e[3].abs() < 0.10,
        "relative errors B, C, D, I_z {e:?}: {fit:?}"
    );
    assert!(fit.estimates.iter().all(|e| e.excited), "{fit:?}");
    assert_eq!(fit.windows.len(), 179);
}

#[test]
fn three_minutes_of_excitation_identify_the_rc10_floor_tire_and_inertia() {
    let dir = tempfile::tempdir().unwrap();
    let log = excitation_log(dir.path(), FLOOR_TIRE, 1, 180.0);
    let a = fit(&log).unwrap();
    assert_identified(&a, TireParams::RC_FLOOR);
    // The fixed-circle task with the controller built on the identified car: the radius error
    // from 30 s within 0.3 percentage points of the run with the true car.
    let scenario =
        drift::io::scenario::load(&scenarios_dir().join("rc10_fixed_circle.toml")).unwrap();
    drives_as_the_true_car(&scenario, a.vehicle);
    // The same log gives the same bits.
    let b = fit(&log).unwrap();
    assert_eq!(a.tire.b.to_bits(), b.tire.b.to_bits());
    assert_eq!(
        a.vehicle.yaw_inertia.to_bits(),
        b.vehicle.yaw_inertia.to_bits()
    );
}

/// `scenario` run with the controller built on the identified `car`: its radius error from
/// 30 s (RMS and max) within 0.3 percentage points of the run with the true car.
fn drives_as_the_true_car(scenario: &drift::io::scenario::Scenario, car: VehicleParams) {
    let model = drift::model::Vehicle::new(car).unwrap();
    let from_30 = |run: &runner::Run| {
        let m = drift::sim::metrics::compute(&run.rows, scenario.metrics(), &run.events);
        let e = crate::util::from(&m, 30.0);
        (e.rms.unwrap(), e.max.unwrap())
    };
    let truth = from_30(&runner::run(scenario).unwrap());
    let identified = from_30(&runner::run_with_model(scenario, model).unwrap());
    assert!(
        (identified.0 - truth.0).abs() < 0.003 && (identified.1 - truth.1).abs() < 0.003,
        "radius error from 30 s (RMS, max): identified {identified:?}, true {truth:?}"
    );
    eprintln!("radius error from 30 s (RMS, max): identified {identified:?}, true {truth:?}");
}

#[test]
fn other_tires_are_identified_from_the_floor_tire_prior() {
    let dir = tempfile::tempdir().unwrap();
    for truth in [
        TireParams {
            b: 8.0,
            c: 1.6,
            d: 0.55,
        },
        TireParams {
            b: 4.5,
            c: 2.0,
            d: 0.3,
        },
    ] {
        let tire = format!(
            "tire = {{ kind = \"pacejka\", b = {}, c = {}, d = {} }}",
            truth.b, truth.c, truth.d
        );
        let log = excitation_log(dir.path(), &tire, 2, 180.0);
        assert_identified(&fit(&log).unwrap(), truth);
    }
}

/// Fits that went wrong with their windows at one placement (before the fit began on the
/// windows' halves): the B 8 tire, seed 2, one row later (B −64 %, C at its bound, I_z
/// −66 %); the floor tire, seed 4, with a tenth of the mocap frames lost, three rows later
/// (I_z −47 %); the B 8 tire, seed 4, with a tenth of the frames lost, as cut (B −55 %, I_z
/// −72 %). Each is fitted at that offset and half a window further; every placement is
/// within the tolerances and the spread over them is reported.
#[test]
fn the_fit_does_not_depend_on_where_its_windows_fall() {
    let dir = tempfile::tempdir().unwrap();
    let b8 = TireParams {
        b: 8.0,
        c: 1.6,
        d: 0.55,
    };
    let tire = format!(
        "tire = {{ kind = \"pacejka\", b = {}, c = {}, d = {} }}",
        b8.b, b8.c, b8.d
    );
    let dropped = (
        MOCAP,
        "position_noise = 0.001, yaw_noise = 0.00349, drop_fraction = 0.1 }",
    );
    // (tire, edits, seed, rows later, tolerance on B, C, D, tolerance on I_z)
    let cases = [
        (b8, vec![(FLOOR_TIRE, tire.as_str())], 2, 1, 0.05, 0.10),
        (TireParams::RC_FLOOR, vec![dropped], 4, 3, 0.10, 0.10),
        (
            b8,
            vec![(FLOOR_TIRE, tire.as_str()), dropped],
            4,
            0,
            0.10,
            0.10,
        ),
    ];
    for (truth, edits, seed, offset, tire_tolerance, inertia_tolerance) in cases {
        let rows = excitation_rows(&edits, seed, 180.0);
        let name = format!("placed_{seed}_{offset}.mcap");
        let log = write_log(&dir.path().join(name), &rows);
        let params = IdentifyParams {
            window_offset: offset,
            placements: 2,
            ..IdentifyParams::default()
        };
        let fit = fit_with(&log, &params).unwrap();
        assert_eq!(fit.placements.len(), 2);
        let iz = VehicleParams::rc10().yaw_inertia;
        let truths = [truth.b, truth.c, truth.d, iz];
        for p in &fit.placements {
            let (values, windows) = p.fit.as_ref().unwrap();
            assert!(*windows > 170, "{p:?}");
            let e: Vec<f64> = values
                .iter()
                .zip(truths)
                .map(|(v, t)| v / t - 1.0)
                .collect();
            assert!(
                e[..3].iter().all(|e| e.abs() < tire_tolerance) && e[3].abs() < inertia_tolerance,
                "seed {seed}, {offset} rows later, shifted {} of a window: relative errors B, \
                 C, D, I_z {e:?}",
                p.shift
            );
        }
        // The spread reported is the placements' own, and not nothing: the same log cut
        // elsewhere gives other digits.
        for (i, e) in fit.estimates.iter().enumerate() {
            let [a, b] = [0, 1].map(|k| fit.placements[k].fit.as_ref().unwrap().0[i].ln());
            assert!((e.placement_spread - (a - b).abs()).abs() < 1e-12, "{e:?}");
            assert!(e.placement_spread > 0.0, "{e:?}");
        }
        assert_eq!(
            fit.estimates.map(|e| e.value),
            fit.placements[0].fit.as_ref().unwrap().0
        );
    }
}

/// Levenberg–Marquardt stops in a local minimum, and where the windows fall moves the basins.
/// Forty seconds of the excitation on the B 8 / C 1.6 / D 0.55 tire, seed 14: the first
/// placement fitted from the prior alone ends in one (B −16 %, C +15 %); refitted from the
/// second placement's estimate it does not, that minimum's objective is the lower, and
/// `identify` reports it (B, C, D, I_z within 10 %).
#[test]
fn of_the_first_placements_minima_the_better_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let truth = TireParams {
        b: 8.0,
        c: 1.6,
        d: 0.55,
    };
    let tire = "tire = { kind = \"pacejka\", b = 8.0, c = 1.6, d = 0.55 }";
    let log = excitation_log(dir.path(), tire, 14, 40.0);
    let alone = fit(&log).unwrap();
    let e = errors(&alone, truth);
    assert!(e[0] < -0.10 && e[1] > 0.10, "the basin moved: {e:?}");
    let reported = fit_with(&log, &IdentifyParams::default()).unwrap();
    assert!(
        reported.objective < alone.objective,
        "{} against {}",
        reported.objective,
        alone.objective
    );
    let e = errors(&reported, truth);
    assert!(e.iter().all(|e| e.abs() < 0.10), "{e:?}");
}

/// A car nearer a continuous one: physics at 1 ms under the 10 ms control period, whose rows
/// hold the actuators' mean output over each period. The fit, predicting at the log's step
/// under that mean, finds the tire and inertia as it does at the simulator's own step.
#[test]
fn a_car_simulated_at_one_millisecond_is_identified_from_its_mean_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let truth = TireParams {
        b: 8.0,
        c: 1.6,
        d: 0.55,
    };
    let tire = format!(
        "tire = {{ kind = \"pacejka\", b = {}, c = {}, d = {} }}",
        truth.b, truth.c, truth.d
    );
    let rows = excitation_rows(
        &[
            (FLOOR_TIRE, &tire),
            ("physics_step = 0.01 ", "physics_step = 0.001 "),
        ],
        1,
        180.0,
    );
    let log = write_log(&dir.path().join("one_ms.mcap"), &rows);
    assert_identified(&fit(&log).unwrap(), truth);
}

#[test]
fn without_the_applied_input_the_commands_are_replayed_through_the_actuators() {
    let dir = tempfile::tempdir().unwrap();
    let log = excitation_log(dir.path(), FLOOR_TIRE, 3, 180.0);
    let mut rows = read_trace(&log).unwrap();
    for r in &mut rows {
        r.applied_steering = f64::NAN;
        r.applied_wheel_speed = f64::NAN;
    }
    let commanded = write_log(&dir.path().join("commanded.mcap"), &rows);
    let fit = fit(&commanded).unwrap();
    assert_eq!(fit.replayed, [commanded.display().to_string()]);
    assert_identified(&fit, TireParams::RC_FLOOR);
}

#[test]
fn unusable_logs_are_refused_naming_the_file_and_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    // Too short: 5 s of driving is 4 windows of 1 s.
    let short = excitation_log(dir.path(), FLOOR_TIRE, 1, 5.0);
    let e = fit(&short).unwrap_err().to_string();
    assert!(
        e.contains("excite_1.mcap") && e.contains("too short"),
        "{e}"
    );

    // Gaps: a quarter of a second missing every 0.8 s leaves no whole window.
    let rows = read_trace(&excitation_log(dir.path(), FLOOR_TIRE, 2, 60.0)).unwrap();
    let gappy: Vec<TraceRow> = rows.iter().filter(|r| r.t % 0.8 < 0.55).copied().collect();
    let gappy = write_log(&dir.path().join("gappy.mcap"), &gappy);
    let e = fit(&gappy).unwrap_err().to_string();
    assert!(
        e.contains("gappy.mcap") && e.contains("gaps") && !e.contains(" 0 gaps"),
        "{e}"
    );

    // No excitation: a minute of driving straight at a steady speed.
    let straight: Vec<TraceRow> = (0..6000)
        .map(|i| {
            let t = f64::from(i) * 0.01;
            TraceRow {
                t,
                x: t,
                vx: 1.0,
                steering: 0.0,
                wheel_speed: 20.0,
                applied_steering: 0.0,
                applied_wheel_speed: 20.0,
                ..TraceRow::default()
            }
        })
        .collect();
    let straight = write_log(&dir.path().join("straight.mcap"), &straight);
    let e = fit(&straight).unwrap_err();
    assert!(matches!(e, Error::NoExcitation { .. }), "{e}");
    assert!(e.to_string().contains("straight.mcap"), "{e}");

    // Not a drift log.
    let notes = dir.path().join("notes.mcap");
    std::fs::write(&notes, "a text file").unwrap();
    let e = read_trace(&notes).unwrap_err().to_string();
    assert!(e.contains("notes.mcap"), "{e}");
}

#[test]
fn the_fullsize_car_on_snow_and_ice_from_the_snow_prior() {
    let dir = tempfile::tempdir().unwrap();
    let path = scenarios_dir().join("fullsize_excite.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let snow = "tire = { kind = \"snow\" }";
    assert!(text.contains(snow));
    let prior = Prior {
        vehicle: VehicleParams::fullsize(),
        tire: TireParams::SNOW,
        actuators: ActuatorModel::Realistic(ActuatorParams::fullsize()),
    };
    for (tire, truth) in [("snow", TireParams::SNOW), ("ice", TireParams::ICE)] {
        let text = text.replace(snow, &format!("tire = {{ kind = \"{tire}\" }}"));
        let scenario = ScenarioFile::parse(&text, &path)
            .and_then(|f| f.validate(&text, &path))
            .unwrap();
        let run = runner::run(&scenario).unwrap();
        let log = write_log(&dir.path().join(format!("{tire}.mcap")), &run.rows);
        let rows = read_trace(&log).unwrap();
        let fit = identify(
            &[Log {
                name: tire,
                rows: &rows,
            }],
            &prior,
            &IdentifyParams::default(),
        )
        .unwrap();
        let iz = VehicleParams::fullsize().yaw_inertia;
        let e = [
            fit.tire.b / truth.b - 1.0,
            fit.tire.c / truth.c - 1.0,
            fit.tire.d / truth.d - 1.0,
            fit.vehicle.yaw_inertia / iz - 1.0,
        ];
        assert!(
            e[..3].iter().all(|e| e.abs() < 0.05) && e[3].abs() < 0.10,
            "{tire}: relative errors B, C, D, I_z {e:?}"
        );
        assert!(fit.estimates.iter().all(|e| e.excited), "{tire}: {fit:?}");
        // The paper's fixed circle on this ground, driven on the identified car.
        let circle_path = scenarios_dir().join("fixed_circle.toml");
        let circle = std::fs::read_to_string(&circle_path).unwrap();
        assert!(circle.contains(snow));
        let circle = circle.replace(snow, &format!("tire = {{ kind = \"{tire}\" }}"));
        let circle = ScenarioFile::parse(&circle, &circle_path)
            .and_then(|f| f.validate(&circle, &circle_path))
            .unwrap();
        drives_as_the_true_car(&circle, fit.vehicle);
    }
}

/// The shipped manoeuvre's mocap and IMU lines.
const MOCAP: &str = "position_noise = 0.001, yaw_noise = 0.00349 }";
const IMU: &str = "imu = { rate = 200.0, noise = 0.01 }";

#[test]
fn degraded_data_stay_within_ten_percent_and_the_tool_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let fit_rows =
        |name: &str, rows: &[TraceRow]| fit(&write_log(&dir.path().join(name), rows)).unwrap();
    let within = |fit: &Identification| {
        let e = errors(fit, TireParams::RC_FLOOR);
        assert!(
            e.iter().all(|e| e.abs() < 0.10) && fit.estimates.iter().all(|e| e.excited),
            "relative errors B, C, D, I_z {e:?}: {:?}",
            fit.estimates
        );
    };
    let rows = excitation_rows(&[], 2, 180.0);
    let base = fit_rows("base.mcap", &rows);
    assert_eq!((base.missing_rows, base.long_gaps), (0, 0));
    let frames = base.frames.expect("the rows have pose times");
    assert_eq!((frames.lost, frames.predicted_rows), (0, 0));
    // 3 min of 120 Hz frames.
    assert!((21500..21700).contains(&frames.expected), "{frames:?}");

    // Twice the sensors' noise: the estimates hold, the residuals grow and the intervals of
    // B, D and I_z (C is pinned near its bound) widen.
    let noisy = fit_rows(
        "noisy.mcap",
        &excitation_rows(
            &[
                (MOCAP, "position_noise = 0.002, yaw_noise = 0.00698 }"),
                (IMU, "imu = { rate = 200.0, noise = 0.02 }"),
            ],
            2,
            180.0,
        ),
    );
    within(&noisy);
    assert!(
        noisy.position_rms > 1.1 * base.position_rms,
        "{} vs {} m",
        noisy.position_rms,
        base.position_rms
    );
    for i in [0, 2, 3] {
        let (a, b) = (&base.estimates[i], &noisy.estimates[i]);
        assert!(
            b.log_sd > 1.3 * a.log_sd,
            "{} {} vs {}",
            a.name,
            b.log_sd,
            a.log_sd
        );
    }

    // A tenth of the mocap frames lost before the filter: the estimates hold, the tool counts
    // the lost frames from the log's pose times and counts, and leaves the rows the filter
    // predicted across them out of the residuals.
    let dropped = fit_rows(
        "dropped.mcap",
        &excitation_rows(
            &[(
                MOCAP,
                "position_noise = 0.001, yaw_noise = 0.00349, drop_fraction = 0.1 }",
            )],
            2,
            180.0,
        ),
    );
    within(&dropped);
    let frames = dropped.frames.expect("the rows have pose times");
    #[expect(clippy::cast_precision_loss, reason = "frame counts")]
    let lost = frames.lost as f64 / frames.expected as f64;
    assert!((0.08..0.12).contains(&lost), "{frames:?}");
    assert!((500..2000).contains(&frames.predicted_rows), "{frames:?}");

    // A tenth of the log's rows lost (every row with a hash below a tenth): the windows span
    // the gaps, the estimates hold, and the tool counts what is missing.
    let mut kept = rows.clone();
    let mut k = 0u64;
    kept.retain(|_| {
        k += 1;
        !(k.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 40).is_multiple_of(10)
    });
    let lost = rows.len() - kept.len();
    assert!((1700..1900).contains(&lost), "{lost}");
    let gappy = fit_rows("gappy.mcap", &kept);
    within(&gappy);
    assert_eq!((gappy.rows, gappy.missing_rows), (kept.len(), lost));
    assert_eq!(gappy.long_gaps, 0);
    assert!(gappy.windows.len() > 150, "{}", gappy.windows.len());
}
