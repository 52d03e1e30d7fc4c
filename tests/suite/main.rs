//! The integration tests of the `vbi` crate, in one test binary: each file of this folder is a
//! module (the CLI and the generated models, snapshots, the hostile-input suite). One binary
//! links the crate and its dependencies once, where a binary per file linked them 21 times, and
//! its tests share one test harness's threads. Run one file's tests with
//! `cargo test --test suite MODULE::` (say `cargo test --test suite hostile::`). A new file here
//! needs its `mod` line below; a new `tests/*.rs` file would be a binary of its own.

mod analysis_moments;
mod audit;
mod cli_run;
mod cli_snapshots;
mod cli_units;
mod coupled_models;
mod coupled_moments;
mod coupled_references;
mod derive_snapshots;
mod form;
mod hostile;
mod macro_pass;
mod pce;
mod peak;
mod quantities;
mod references;
mod reliability;
mod rough_road;
mod runtime_model;
mod sobol;
mod sweep;
mod yardstick;

/// Every `.rs` file of this folder is one of the modules above: a file without its `mod` line
/// would never be compiled, and its tests would silently not run.
#[test]
fn every_file_of_the_suite_is_a_module() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/suite");
    let main = include_str!("main.rs");
    let mut missing = vec![];
    for entry in std::fs::read_dir(&dir).expect("tests/suite is readable") {
        let path = entry.expect("a directory entry").path();
        let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        if path.extension().is_some_and(|e| e == "rs")
            && stem != "main"
            && !main.lines().any(|l| l == format!("mod {stem};"))
        {
            missing.push(stem.to_string());
        }
    }
    assert!(
        missing.is_empty(),
        "files without a `mod` line in tests/suite/main.rs: {missing:?}"
    );
}
