//! The shipped benchmark suites (`suites/*.toml`) load, and every run of theirs validates.

use std::path::Path;

use drift::sim::{bench, sweep};

#[test]
fn every_shipped_suite_validates_every_run() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("suites");
    let pool = sweep::pool(None).unwrap();
    let mut runs = Vec::new();
    for name in ["robustness", "ci"] {
        let suite = bench::load(&dir.join(format!("{name}.toml")), &[]).unwrap();
        let plan = bench::prepare(&suite, &pool).unwrap();
        assert!(plan.scenarios().iter().all(|s| s.duration() > 0.0));
        runs.push(plan.scenarios().len());
    }
    // 97 cases × 8 seeds; the reduced suite: 44 cases × 2 seeds.
    assert_eq!(runs, [776, 88]);
}
