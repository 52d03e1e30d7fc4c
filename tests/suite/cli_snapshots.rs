//! Regression snapshots of the `vbi run` and `vbi paper` tables (numbers to 4 significant
//! digits, no timings). A change in any result shows up as a snapshot diff in review.

use vbi::cli::paper::{self, PaperOptions};
use vbi::cli::run::{self, RunReport};
use vbi::cli::{Builtin, Model, RunArgs, DEFAULT_SAMPLES, DEFAULT_SEED, TABLE_TIMES};
use vbi_core::analysis::{RoadKind, Vehicle};

/// `vbi run` with the default scenario (10000 Monte Carlo samples, the default seed) at the
/// table times: the numbers of the default run's table.
fn default_run() -> RunReport {
    let args = RunArgs {
        times: Some(TABLE_TIMES.to_vec()),
        ..RunArgs::default()
    };
    run::compute(&args, false).expect("default run")
}

#[test]
fn run_table() {
    let r = default_run();
    assert_eq!(
        r.mc.as_ref().map(|m| m.options.samples),
        Some(DEFAULT_SAMPLES)
    );
    insta::assert_snapshot!("run_table", run::render_table(&r, false));
}

#[test]
fn run_table_cov_01_lognormal() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("snap_scenario");
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("scenario.toml");
    std::fs::write(
        &file,
        r#"
random = ["E", "I", "m_s"]
cov = 0.1

[run]
times = [1.6, 3.6]
samples = 4000
design = "lhs"

[param.m_s]
dist = "lognormal"

[[correlation]]
between = ["E", "I"]
r = -0.5
"#,
    )
    .expect("write");
    let args = RunArgs {
        scenario: Some(file),
        ..RunArgs::default()
    };
    let r = run::compute(&args, false).expect("scenario run");
    insta::assert_snapshot!("run_table_scenario", run::render_table(&r, false));
}

#[test]
fn paper_tables() {
    let rep = paper::compute(
        &Model::Builtin(Builtin::of(Vehicle::MovingForce, RoadKind::Smooth)),
        PaperOptions {
            samples: DEFAULT_SAMPLES,
            seed: DEFAULT_SEED,
            modes: 10,
            figures: false,
            rough: None,
            coupled: None,
        },
        false,
    )
    .expect("paper");
    insta::assert_snapshot!("paper_tables", paper::render_tables(&rep, false));
}

/// `vbi run --road rough` (random phases, with the sensitivity term) at the table times, with
/// 40 harmonics and 2000 samples over parameters and phases.
#[test]
fn run_table_rough_road() {
    let mut args = RunArgs {
        times: Some(TABLE_TIMES.to_vec()),
        samples: Some(2000),
        ..RunArgs::default()
    };
    args.road.road = vbi::cli::RoadKind::Rough;
    args.road.harmonics = Some(40);
    args.road.sensitivity = true;
    let r = run::compute(&args, false).expect("rough run");
    assert!(r.random_phases() && r.second.is_none());
    insta::assert_snapshot!("run_table_rough", run::render_table(&r, false));
}

/// Section 5.2 of `vbi paper` at the table times: 240 harmonics, 2000 smooth and 1000 rough
/// Monte Carlo samples.
#[test]
fn paper_rough_tables() {
    let sec = vbi::cli::paper_rough::compute(
        vbi::cli::paper_rough::RoughPaperOptions {
            samples: 1000,
            road_seed: vbi::cli::DEFAULT_ROAD_SEED,
            harmonics: None,
        },
        10,
        2000,
        DEFAULT_SEED,
        false,
        false,
    )
    .expect("section 5.2");
    insta::assert_snapshot!(
        "paper_rough_tables",
        vbi::cli::paper_rough::render_tables(&sec, false)
    );
}

/// The quarter car coupled to the bridge, every method (Monte Carlo with 200 samples), at the
/// paper's times: the table without timings.
#[test]
fn run_table_quarter_car() {
    let mut args = RunArgs {
        times: Some(TABLE_TIMES.to_vec()),
        samples: Some(200),
        ..RunArgs::default()
    };
    args.model.vehicle = Some(vbi::cli::VehicleArg::QuarterCar);
    let r = run::compute(&args, false).expect("quarter car run");
    assert!(r.coupled.is_some() && r.second.is_some());
    // the finite-difference cross-check's differences are rounding (1e-8 of the SD): asserted
    // here, left out of the snapshot, whose other numbers they would not move
    let (fd, first) = (r.fd_first.as_ref().expect("fd"), &r.first);
    for (a, b) in fd.sd.iter().zip(&first.sd) {
        assert!((a - b).abs() <= 1e-6 * b, "{a:e} vs {b:e}");
    }
    let table: String = run::render_table(&r, false)
        .lines()
        .filter(|l| !l.starts_with("  first order: mean "))
        .map(|l| format!("{l}\n"))
        .collect();
    insta::assert_snapshot!("run_table_quarter_car", table);
}
