//! Unit tests of the command line's helpers (number formatting, the atomic output's temporary
//! names and lock, `--v` ranges). They live here, not in `src/`, because the root package's
//! library and binary build no test harness of their own (`test = false` in `Cargo.toml`:
//! each would compile the crate, generated models included, once more for a handful of tests);
//! `no_unit_tests_in_src` below keeps it that way.

use std::fs;
use std::path::Path;

use vbi::cli::fmt::{pct, rel, sci, sig};
use vbi::cli::output::{lock_dir, temp_owner, temp_path};
use vbi::cli::sweep::parse_range;

#[test]
fn significant_digits() {
    assert_eq!(sci(-0.0012345678), "-1.235e-3");
    assert_eq!(sig(0.123456), "0.1235");
    assert_eq!(sig(12.3456), "12.35");
    assert_eq!(sig(9.99996), "10.00");
    assert_eq!(sig(-0.00012344), "-0.0001234");
    assert_eq!(sig(123456.0), "123456");
    assert_eq!(sig(1e308), "1.000e308");
    assert_eq!(pct(Some(0.0017)), "0.1700%");
    assert_eq!(pct(None), "-");
    assert_eq!(pct(Some(3.527e-16)), "3.527e-14%");
    assert_eq!(rel(1.1, 1.0).map(|r| (r * 1e6).round()), Some(100000.0));
    assert_eq!(rel(1.0, 0.0), None);
}

#[test]
fn temporary_names_and_their_owners() {
    assert_eq!(temp_owner(".summary.tmp-123.json"), Some(123));
    assert_eq!(temp_owner(".history.tmp-7"), Some(7));
    assert_eq!(temp_owner("summary.json"), None);
    assert_eq!(temp_owner(".hidden"), None);
    let p = temp_path(Path::new("out/moments.png"));
    let name = p.file_name().and_then(|n| n.to_str()).expect("name");
    assert_eq!(temp_owner(name), Some(std::process::id()));
}

#[test]
fn a_dead_run_s_temporaries_are_removed_under_the_lock() {
    let dir = std::env::temp_dir().join(format!("vbi_lock_{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("folder");
    // no process has the largest pid
    let dead = dir.join(format!(".summary.tmp-{}.json", libc_max_pid()));
    let mine = temp_path(&dir.join("table.txt"));
    fs::write(&dead, "x").expect("write");
    fs::write(&mine, "x").expect("write");
    fs::write(dir.join("keep.txt"), "x").expect("write");
    let lock = lock_dir(&dir).expect("lock");
    assert!(!dead.exists(), "a dead run's temporary is removed");
    assert!(mine.exists(), "a live run's temporary is kept");
    assert!(dir.join("keep.txt").exists());
    drop(lock);
    let _ = fs::remove_dir_all(&dir);
}

fn libc_max_pid() -> u32 {
    // above Linux's pid_max (4194304 at most)
    4_194_305
}

#[test]
fn ranges_parse_and_junk_is_named() {
    assert_eq!(parse_range("1..40"), Ok((1.0, 40.0)));
    assert_eq!(parse_range("5"), Ok((5.0, 5.0)));
    assert_eq!(parse_range(" 2.5 .. 3"), Ok((2.5, 3.0)));
    assert!(parse_range("1..x").unwrap_err().contains("'x'"));
    assert!(parse_range("..").is_err());
}

/// The root package's library and binary have no test harness (`test = false`): a unit test
/// written in `src/` would never run, so there must be none; they belong in this file.
#[test]
fn no_unit_tests_in_src() {
    fn visit(dir: &Path, found: &mut Vec<String>) {
        for entry in fs::read_dir(dir).expect("src is readable") {
            let path = entry.expect("a directory entry").path();
            if path.is_dir() {
                visit(&path, found);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let text = fs::read_to_string(&path).expect("a source file");
                if text.contains("#[test]") || text.contains("#[cfg(test)]") {
                    found.push(path.display().to_string());
                }
            }
        }
    }
    let mut found = vec![];
    visit(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
        &mut found,
    );
    assert!(found.is_empty(), "unit tests in src/ never run (lib and bin have test = false); move them to tests/suite/cli_units.rs: {found:?}");
}
