//! The calibration of the reliability flag (`vbi_core::analysis::reliability`) against Monte
//! Carlo, as `docs/reliability.md` reports it:
//! `cargo run --release --example reliability_calibration [-- --samples N]`.
//!
//! Two separate sets of cases, each a model, a set of random parameters, a COV and a mean speed,
//! at times before and after the vehicle leaves the span: the *calibration* set (COV 0.05 and
//! 0.15, 5 m/s) on which the threshold was chosen, and the *check* set (COV 0.1 and 0.2, 5 and
//! 8 m/s, other times) on which it is only checked. At every case and time the first-order SD is
//! compared with Monte Carlo's (10000 samples by default, Latin hypercube) and the flag with
//! that comparison; the output is markdown: the counts, then the flag's hit and false-alarm rates
//! at other thresholds on both sets, and the threshold the calibration rule picks (`--verbose`
//! adds every pair).

use vbi::models::{rough_road, smooth_road};
use vbi_core::analysis::reliability::{self, Check, Verdicts};
use vbi_core::analysis::{Methods, RoadFlags, RoadKind, StudySpec};
use vbi_core::stats::Design;
use vbi_core::Kernels;

/// One case: the model, the random parameters, the COV, the mean speed, the times.
struct Case {
    rough: bool,
    random: &'static [&'static str],
    cov: f64,
    v: f64,
    times: &'static [f64],
}

/// One compared time: the first order's error against Monte Carlo and its indicator.
struct Row {
    label: String,
    t: f64,
    exit: f64,
    err: f64,
    indicator: f64,
}

const SETS: [&[&str]; 11] = [
    &["m_s", "m_u"],
    &["E", "I"],
    &["rho", "E", "I"],
    &["m_s", "m_u", "rho", "E", "I"],
    &["v"],
    &["L"],
    &["zeta"],
    &["v", "L", "zeta"],
    &["m_s", "m_u", "rho", "E", "I", "v", "L", "zeta"],
    &["m_s", "m_u", "rho", "E", "I", "k_t", "C_t"],
    &["m_s", "m_u", "rho", "E", "I", "k_t", "C_t", "v"],
];

const CAL_TIMES: [f64; 7] = [1.6, 2.8, 3.6, 4.4, 6.0, 8.5, 10.0];
const CHECK_TIMES: [f64; 7] = [1.2, 2.2, 3.2, 5.2, 7.2, 9.0, 11.0];

fn cases(check: bool) -> Vec<Case> {
    let covs: &[f64] = if check { &[0.1, 0.2] } else { &[0.05, 0.15] };
    let speeds: &[f64] = if check { &[5.0, 8.0] } else { &[5.0] };
    let times: &'static [f64] = if check { &CHECK_TIMES } else { &CAL_TIMES };
    let mut out = Vec::new();
    for &cov in covs {
        for &v in speeds {
            for set in SETS {
                out.push(Case {
                    rough: set.contains(&"k_t"),
                    random: set,
                    cov,
                    v,
                    times,
                });
            }
        }
    }
    out
}

fn run(case: &Case, samples: usize) -> Vec<Row> {
    let model: &dyn Kernels = if case.rough {
        &rough_road::MODEL
    } else {
        &smooth_road::MODEL
    };
    let spec = StudySpec {
        v: Some(case.v),
        times: Some(case.times.to_vec()),
        random: Some(case.random.iter().map(|s| s.to_string()).collect()),
        cov: Some(case.cov),
        samples: Some(samples),
        seed: Some(7),
        design: Some(Design::LatinHypercube),
        road: RoadFlags {
            kind: Some(if case.rough {
                RoadKind::Rough
            } else {
                RoadKind::Smooth
            }),
            ..RoadFlags::default()
        },
        ..StudySpec::default()
    };
    let mut study = spec.resolve(model).expect("the case resolves");
    study.methods = Methods {
        second_order: false,
        finite_differences: false,
        monte_carlo: true,
    };
    let r = study.run(None).expect("the case runs");
    let mc = r.mc.as_ref().expect("Monte Carlo ran");
    let rel = r.reliability.as_ref().expect("random parameters");
    let v: &Verdicts = rel
        .first_order
        .as_ref()
        .unwrap_or_else(|| panic!("no verdicts: {}", rel.unavailable.as_deref().unwrap_or("?")));
    let _: &Check = rel.check.as_ref().expect("check");
    let l = study.scenario.means()[model.plan().param_index("L").expect("L")];
    let label = format!(
        "{} {} cov {} v {}",
        if case.rough { "rough" } else { "smooth" },
        case.random.join(","),
        case.cov,
        case.v
    );
    r.table_idx
        .iter()
        .map(|&i| Row {
            label: label.clone(),
            t: r.times[i],
            exit: l / case.v,
            err: (r.first.sd[i] - mc.estimate.sd[i]).abs() / mc.estimate.sd[i],
            indicator: v.indicator[i],
        })
        .collect()
}

fn counts(rows: &[Row], threshold: f64) -> [(usize, usize); 3] {
    let mut c = [(0, 0); 3];
    for r in rows {
        let band = if r.err > 0.10 {
            0
        } else if r.err <= 0.03 {
            2
        } else {
            1
        };
        c[band].1 += 1;
        if r.indicator > threshold {
            c[band].0 += 1;
        }
    }
    c
}

fn table(name: &str, rows: &[Row], threshold: f64) {
    let c = counts(rows, threshold);
    println!(
        "\n{name}: {} (case, time) pairs, threshold {threshold}\n",
        rows.len()
    );
    println!("| first order vs Monte Carlo | pairs | flagged | share flagged |");
    println!("|---|---|---|---|");
    for (label, (f, n)) in ["off by more than 10%", "3% to 10%", "within 3%"]
        .iter()
        .zip(c)
    {
        let share = if n == 0 {
            "-".to_string()
        } else {
            format!("{:.0}%", 100.0 * f as f64 / n as f64)
        };
        println!("| {label} | {n} | {f} | {share} |");
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let samples = args
        .iter()
        .position(|a| a == "--samples")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000);
    let verbose = args.iter().any(|a| a == "--verbose");
    let t0 = std::time::Instant::now();
    let cal: Vec<Row> = cases(false).iter().flat_map(|c| run(c, samples)).collect();
    let chk: Vec<Row> = cases(true).iter().flat_map(|c| run(c, samples)).collect();
    println!(
        "Monte Carlo: {samples} samples (Latin hypercube) per case; {:.0} s",
        t0.elapsed().as_secs_f64()
    );
    let thr = reliability::FLAG_THRESHOLD;
    table("Calibration set", &cal, thr);
    table("Check set", &chk, thr);
    // the rule the threshold was chosen by: the largest of these that flags every pair of the
    // calibration set where first order is off by more than 10%
    let grid = [0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15];
    let chosen = grid
        .iter()
        .copied()
        .filter(|&t| {
            let c = counts(&cal, t);
            c[0].0 == c[0].1
        })
        .fold(f64::NAN, f64::max);
    println!(
        "\nThe rule (the largest threshold below that flags every calibration pair off by more \
         than 10%) gives {chosen}; the code uses {thr}.\n"
    );
    println!("| threshold | calibration: off > 10% flagged | within 3% flagged | check: off > 10% flagged | within 3% flagged |");
    println!("|---|---|---|---|---|");
    for t in grid {
        let (a, b) = (counts(&cal, t), counts(&chk, t));
        println!(
            "| {t} | {}/{} | {}/{} | {}/{} | {}/{} |",
            a[0].0, a[0].1, a[2].0, a[2].1, b[0].0, b[0].1, b[2].0, b[2].1
        );
    }
    if verbose {
        println!("\n| case | t | exit | first-order error | indicator |");
        println!("|---|---|---|---|---|");
        for r in cal.iter().chain(&chk) {
            println!(
                "| {} | {} | {:.1} | {:.3} | {:.3} |",
                r.label, r.t, r.exit, r.err, r.indicator
            );
        }
    }
}
