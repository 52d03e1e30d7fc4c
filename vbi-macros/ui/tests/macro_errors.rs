//! UI tests of the `model!` macro (trybuild): every kind of mistake in a model file becomes a
//! `compile_error!` at the call site naming the file, line and column. (A valid model's
//! expansion, compiled without warnings and used, is the root package's `tests/suite/macro_pass.rs`.)
//!
//! They live in the crate `vbi-macros-ui` (`vbi-macros/ui/`), whose only dependency is the
//! macro: trybuild's generated crate gets the dependencies of the crate under test, so here it
//! builds the engine once, for the macro, and nothing else (in `vbi-macros` it also built the
//! macro's own dependencies and vbi-core a second time, for the target).
//!
//! `model!` resolves its path against `CARGO_MANIFEST_DIR`, and trybuild compiles the cases as a
//! generated crate in `<target dir>/tests/trybuild/vbi-macros-ui/`, which then is the manifest
//! dir. So the model files of the cases (`tests/ui/models/*.vbi`) are copied to the same
//! relative place under that crate before trybuild runs, and the cases name them exactly as a
//! crate of this workspace would: `model!("tests/ui/models/<case>.vbi")`. No expected message
//! contains an absolute path, so the cases pass whatever the target dir and wherever the clone.
//!
//! Regenerate the expected output with
//! `TRYBUILD=overwrite cargo test -p vbi-macros-ui --test macro_errors`.

use std::fs;
use std::path::{Path, PathBuf};

/// The directory trybuild builds its generated crate in: `<target dir>/tests/trybuild/vbi-macros-ui/`.
/// Cargo sets `CARGO_TARGET_TMPDIR` to `<target dir>/tmp` for integration tests, and trybuild
/// takes the target dir from `cargo metadata`, so the two agree.
fn trybuild_crate_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("CARGO_TARGET_TMPDIR has a parent")
        .join("tests")
        .join("trybuild")
        .join(env!("CARGO_PKG_NAME"))
}

/// Copies `tests/ui/models/*.vbi` to the generated crate and returns how many there were.
fn stage_models() -> usize {
    let from = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ui/models");
    let to = trybuild_crate_dir().join("tests/ui/models");
    fs::create_dir_all(&to).expect("create the models directory of the trybuild crate");
    // a stale copy of a file the `missing_file` case expects not to exist would break it
    let _ = fs::remove_file(to.join("does_not_exist.vbi"));
    let mut n = 0;
    for entry in fs::read_dir(&from).expect("read tests/ui/models") {
        let path = entry.expect("directory entry").path();
        if path.extension().is_some_and(|e| e == "vbi") {
            let name = path.file_name().expect("file name");
            fs::copy(&path, to.join(name)).expect("copy a model file");
            n += 1;
        }
    }
    n
}

#[test]
fn model_macro_ui() {
    assert!(stage_models() >= 8, "the model files of the UI cases");
    let t = trybuild::TestCases::new();
    for case in [
        "unknown_name",
        "defined_twice",
        "unused_name",
        "negative_spread",
        "syntax_error",
        "three_mistakes",
        "missing_file",
        "no_closed_form",
        "not_linear",
    ] {
        t.compile_fail(format!("tests/ui/{case}.rs"));
    }
    // the cases run when `t` is dropped
}
