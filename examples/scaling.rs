//! The scaling figures of the benchmarks: reads criterion's estimates of the scaling groups
//! (run them first), prints each series' times with the slope of `log time` against
//! `log size` (least squares; 1 is linear), and draws `scaling.png` / `.svg` (log10 of both).
//!
//! ```text
//! cargo bench --bench moments -- '^(samples|methods_by_modes|time_points|modes)/'
//! cargo bench --bench rough -- '^rough_harmonics/'
//! cargo run --release --example scaling [-- OUT_DIR]
//! ```
//!
//! The estimates are read from `$CARGO_TARGET_DIR/criterion` (or `target/criterion` in the
//! workspace); a series with fewer than two sizes measured is skipped with a note.

use std::path::{Path, PathBuf};

use vbi::cli::plot::{Figure, Panel, Series, Style};

/// One measured series: criterion's group and function, and the sizes it was run at.
struct Spec {
    group: &'static str,
    function: &'static str,
    sizes: &'static [u64],
    /// What the size is (the panel's abscissa).
    size: &'static str,
}

const SAMPLES: &[u64] = &[100, 1000, 10_000, 100_000, 1_000_000];
const MODES: &[u64] = &[5, 10, 20, 50, 100, 200];
const TIMES: &[u64] = &[201, 401, 801, 1601, 3201];
const MANY_MODES: &[u64] = &[10, 100, 1000, 10_000];
const HARMONICS: &[u64] = &[30, 60, 120, 240, 480, 960];

const SPECS: &[Spec] = &[
    Spec {
        group: "samples",
        function: "monte_carlo",
        sizes: SAMPLES,
        size: "samples",
    },
    Spec {
        group: "samples",
        function: "yardstick",
        sizes: SAMPLES,
        size: "samples",
    },
    Spec {
        group: "methods_by_modes",
        function: "first_order",
        sizes: MODES,
        size: "modes",
    },
    Spec {
        group: "methods_by_modes",
        function: "second_order",
        sizes: MODES,
        size: "modes",
    },
    Spec {
        group: "methods_by_modes",
        function: "monte_carlo_1000",
        sizes: MODES,
        size: "modes",
    },
    Spec {
        group: "modes",
        function: "value",
        sizes: MANY_MODES,
        size: "modes",
    },
    Spec {
        group: "modes",
        function: "first_order",
        sizes: MANY_MODES,
        size: "modes",
    },
    Spec {
        group: "time_points",
        function: "first_order",
        sizes: TIMES,
        size: "output times",
    },
    Spec {
        group: "time_points",
        function: "second_order",
        sizes: TIMES,
        size: "output times",
    },
    Spec {
        group: "time_points",
        function: "monte_carlo_1000",
        sizes: TIMES,
        size: "output times",
    },
    Spec {
        group: "rough_harmonics",
        function: "first_order",
        sizes: HARMONICS,
        size: "harmonics",
    },
    Spec {
        group: "rough_harmonics",
        function: "one_sample",
        sizes: HARMONICS,
        size: "harmonics",
    },
];

fn criterion_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target"));
    target.join("criterion")
}

/// Criterion's mean estimate of one benchmark, in seconds (`None` if it was not run).
fn mean_seconds(dir: &Path, group: &str, function: &str, size: u64) -> Option<f64> {
    let file = dir
        .join(group)
        .join(function)
        .join(size.to_string())
        .join("new")
        .join("estimates.json");
    let text = std::fs::read_to_string(file).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let ns = v.get("mean")?.get("point_estimate")?.as_f64()?;
    (ns.is_finite() && ns > 0.0).then_some(ns * 1e-9)
}

/// The least-squares slope of `y` against `x`.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

fn main() {
    let out = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| ".".into());
    let dir = criterion_dir();
    let mut panels: Vec<Panel> = Vec::new();
    println!("| series | sizes | times | slope (log-log) | last-two slope |");
    println!("|---|---|---|---|---|");
    for (i, s) in SPECS.iter().enumerate() {
        let pts: Vec<(u64, f64)> = s
            .sizes
            .iter()
            .filter_map(|&n| mean_seconds(&dir, s.group, s.function, n).map(|t| (n, t)))
            .collect();
        let name = format!("{}/{}", s.group, s.function);
        if pts.len() < 2 {
            eprintln!("{name}: fewer than two sizes measured in {}", dir.display());
            continue;
        }
        let lx: Vec<f64> = pts.iter().map(|&(n, _)| (n as f64).log10()).collect();
        let ly: Vec<f64> = pts.iter().map(|&(_, t)| t.log10()).collect();
        let k = lx.len();
        let sizes: Vec<String> = pts.iter().map(|(n, _)| n.to_string()).collect();
        let times: Vec<String> = pts.iter().map(|(_, t)| format!("{t:.3e}")).collect();
        println!(
            "| {name} | {} | {} s | {:.2} | {:.2} |",
            sizes.join(", "),
            times.join(", "),
            slope(&lx, &ly),
            slope(&lx[k - 2..], &ly[k - 2..]),
        );
        let series = Series {
            label: s.function.to_string(),
            color: i % 8,
            style: Style::Line,
            x: lx,
            y: ly,
        };
        match panels.iter_mut().find(|p| p.title == s.group) {
            Some(p) => p.series.push(series),
            None => panels.push(Panel {
                title: s.group.to_string(),
                x_label: format!("log10 {}", s.size),
                y_label: "log10 time [s]".to_string(),
                series: vec![series],
            }),
        }
    }
    if panels.is_empty() {
        eprintln!("nothing measured: run the scaling benches first (see the file's header)");
        std::process::exit(1);
    }
    let fig = Figure {
        panels,
        cols: 3,
        panel_size: (520, 380),
    };
    match fig.write(&out, "scaling") {
        Ok(files) => eprintln!("wrote {}", files.join(", ")),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
