//! Polynomial chaos against Monte Carlo, as `docs/pce.md` reports it:
//! `cargo run --release --example pce_accuracy [-- --samples N]` (default 100000 samples).
//!
//! For each case (first the tensor design on each, then the other designs: the paper's five
//! random parameters at COV 0.05 and 0.1; a random speed, span
//! or damping at COV 0.05 with v = 5 m/s, before and after the exit at 8 s; the paper's rough
//! road, one fixed profile, seven random parameters): the chaos mean and SD, Monte Carlo's with
//! their 95% intervals, whether the chaos is inside them, the model evaluations each took and
//! the chaos's own error estimate (`!` where flagged);
//! then first order's SD error there (the method the chaos replaces); then what gradient-enhanced
//! regression saves on the paper's case. Markdown on stdout.

use vbi::models::{rough_road, smooth_road};
use vbi_core::analysis::pce::{self, Design, PceOptions};
use vbi_core::analysis::{
    first_order, monte_carlo, Grid, McEstimate, McOptions, Scenario, Surface,
};
use vbi_core::road::{Profile, Psd, SynthesisOptions};
use vbi_core::stats::Design as McDesign;
use vbi_core::Kernels;

struct Case {
    label: &'static str,
    rough: bool,
    random: &'static [&'static str],
    cov: f64,
    v: f64,
    times: &'static [f64],
    opts: PceOptions,
}

const PAPER: &[&str] = &["m_s", "m_u", "rho", "E", "I"];
const TABLE: &[f64] = &[1.6, 2.8, 3.6, 4.4];

fn cases() -> Vec<Case> {
    let smolyak = |degree: u32, level: Option<u32>| PceOptions {
        degree,
        level,
        design: Design::Smolyak,
        ..PceOptions::default()
    };
    let reg = |degree: u32, design: Design, gradient: bool| PceOptions {
        degree,
        design,
        gradient,
        ..PceOptions::default()
    };
    let tensor = PceOptions {
        design: Design::Tensor,
        ..PceOptions::default()
    };
    vec![
        Case {
            label: "paper, COV 0.05, tensor",
            rough: false,
            random: PAPER,
            cov: 0.05,
            v: 5.0,
            times: TABLE,
            opts: tensor,
        },
        Case {
            label: "paper, COV 0.1, tensor",
            rough: false,
            random: PAPER,
            cov: 0.1,
            v: 5.0,
            times: TABLE,
            opts: tensor,
        },
        Case {
            label: "random v, L, zeta: tensor",
            rough: false,
            random: &["v", "L", "zeta"],
            cov: 0.05,
            v: 5.0,
            times: &[1.6, 8.5],
            opts: tensor,
        },
        Case {
            label: "random v, L, zeta: Sobol degree 3 (default)",
            rough: false,
            random: &["v", "L", "zeta"],
            cov: 0.05,
            v: 5.0,
            times: &[1.6, 8.5],
            opts: PceOptions::default(),
        },
        Case {
            label: "rough road (fixed), 7 random, tensor",
            rough: true,
            random: &["I", "E", "rho", "m_s", "m_u", "k_t", "C_t"],
            cov: 0.05,
            v: 5.0,
            times: TABLE,
            opts: tensor,
        },
        Case {
            label: "paper, COV 0.05",
            rough: false,
            random: PAPER,
            cov: 0.05,
            v: 5.0,
            times: TABLE,
            opts: smolyak(3, None),
        },
        Case {
            label: "paper, COV 0.1",
            rough: false,
            random: PAPER,
            cov: 0.1,
            v: 5.0,
            times: TABLE,
            opts: smolyak(3, None),
        },
        Case {
            label: "paper, COV 0.1, Smolyak degree 4",
            rough: false,
            random: PAPER,
            cov: 0.1,
            v: 5.0,
            times: TABLE,
            opts: smolyak(4, None),
        },
        Case {
            label: "paper, COV 0.1, Sobol degree 3",
            rough: false,
            random: PAPER,
            cov: 0.1,
            v: 5.0,
            times: TABLE,
            opts: reg(3, Design::Sobol, false),
        },
        Case {
            label: "paper, COV 0.1, Sobol degree 4",
            rough: false,
            random: PAPER,
            cov: 0.1,
            v: 5.0,
            times: TABLE,
            opts: reg(4, Design::Sobol, false),
        },
        Case {
            label: "paper, COV 0.1, Sobol degree 5",
            rough: false,
            random: PAPER,
            cov: 0.1,
            v: 5.0,
            times: TABLE,
            opts: reg(5, Design::Sobol, false),
        },
        Case {
            label: "paper, COV 0.1, LHS degree 4",
            rough: false,
            random: PAPER,
            cov: 0.1,
            v: 5.0,
            times: TABLE,
            opts: reg(4, Design::Lhs, false),
        },
        Case {
            label: "paper, COV 0.1, Sobol degree 4, gradient-enhanced",
            rough: false,
            random: PAPER,
            cov: 0.1,
            v: 5.0,
            times: TABLE,
            opts: reg(4, Design::Sobol, true),
        },
        Case {
            label: "random v",
            rough: false,
            random: &["v"],
            cov: 0.05,
            v: 5.0,
            times: &[1.6, 8.5],
            opts: smolyak(30, Some(40)),
        },
        Case {
            label: "random L",
            rough: false,
            random: &["L"],
            cov: 0.05,
            v: 5.0,
            times: &[1.6, 8.5],
            opts: smolyak(20, Some(24)),
        },
        Case {
            label: "random zeta",
            rough: false,
            random: &["zeta"],
            cov: 0.05,
            v: 5.0,
            times: &[1.6, 8.5],
            opts: smolyak(6, None),
        },
        Case {
            label: "random v, L, zeta: Sobol degree 8, gradient-enhanced",
            rough: false,
            random: &["v", "L", "zeta"],
            cov: 0.05,
            v: 5.0,
            times: &[1.6, 8.5],
            opts: reg(8, Design::Sobol, true),
        },
        Case {
            label: "rough road (fixed), 7 random",
            rough: true,
            random: &["I", "E", "rho", "m_s", "m_u", "k_t", "C_t"],
            cov: 0.05,
            v: 5.0,
            times: TABLE,
            opts: smolyak(3, None),
        },
        Case {
            label: "rough road (fixed), 7 random, Sobol degree 3",
            rough: true,
            random: &["I", "E", "rho", "m_s", "m_u", "k_t", "C_t"],
            cov: 0.05,
            v: 5.0,
            times: TABLE,
            opts: reg(3, Design::Sobol, false),
        },
        Case {
            label: "rough road (fixed), 7 random, Sobol degree 4",
            rough: true,
            random: &["I", "E", "rho", "m_s", "m_u", "k_t", "C_t"],
            cov: 0.05,
            v: 5.0,
            times: TABLE,
            opts: reg(4, Design::Sobol, false),
        },
    ]
}

fn setup(c: &Case) -> (&'static dyn Kernels, Scenario, Grid) {
    let k: &'static dyn Kernels = if c.rough {
        &rough_road::MODEL
    } else {
        &smooth_road::MODEL
    };
    let mut sc = Scenario::from_plan(k.plan());
    sc.set_random(c.random).expect("names");
    sc.set_cov_all(c.cov).expect("cov");
    sc.set_mean("v", c.v).expect("v");
    let road = if c.rough {
        let mut o = SynthesisOptions::for_span(40.0, 7);
        o.n_harmonics = 60;
        Surface::Fixed(Profile::synthesize(&Psd::paper(), &o).expect("road"))
    } else {
        Surface::Smooth
    };
    let g = Grid {
        x: 20.0,
        times: c.times.to_vec(),
        modes: 10,
        road,
        response: 0,
        step: None,
    };
    (k, sc, g)
}

/// The Monte Carlo reference: `samples` plain samples, seed 11.
fn reference(k: &dyn Kernels, sc: &Scenario, g: &Grid, samples: usize) -> McEstimate {
    let opts = McOptions {
        samples,
        seed: 11,
        design: McDesign::Plain,
    };
    monte_carlo(k, sc, g, opts, None).expect("mc")
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let samples = args
        .iter()
        .position(|a| a == "--samples")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000usize);
    println!("| case | t [s] | chaos mean | MC mean ± 95% | chaos SD | MC SD [95% CI] | inside | first-order SD err | chaos evals (degree) | chaos error estimate (flag) | MC samples |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for c in cases() {
        let (k, sc, g) = setup(&c);
        let ch = match pce::pce(k, &sc, &g, &c.opts) {
            Ok(ch) => ch,
            Err(e) => {
                println!("| {} | - | {e} |", c.label);
                continue;
            }
        };
        let fo = first_order(k, &sc, &g).expect("first order");
        let mc = reference(k, &sc, &g, samples);
        for (i, t) in g.times.iter().enumerate() {
            let (m, s) = (ch.estimate.mean[i], ch.estimate.sd[i]);
            let (mm, h) = (mc.estimate.mean[i], mc.mean_ci95[i]);
            let (lo, hi) = mc.sd_ci95[i];
            let inside = (m - mm).abs() <= h && (lo..=hi).contains(&s);
            println!(
                "| {} | {t} | {m:.5e} | {mm:.5e} ± {h:.1e} | {s:.5e} | {:.5e} [{lo:.4e}, {hi:.4e}] | {} | {:+.1}% | {} ({}) | {} | {samples} |",
                c.label,
                mc.estimate.sd[i],
                if inside { "yes" } else { "**no**" },
                100.0 * (fo.sd[i] - mc.estimate.sd[i]) / mc.estimate.sd[i],
                ch.evaluations,
                if ch.counts.is_empty() {
                    c.opts.degree.to_string()
                } else {
                    format!("nodes {:?}", ch.counts)
                },
                ch.error.as_ref().map_or("-".into(), |e| format!(
                    "{:.1e}{}",
                    e[i],
                    if ch.flagged[i] { " !" } else { "" }
                )),
            );
        }
    }
    // gradient-enhanced regression on the paper's case (COV 0.05): SD error against the
    // Monte Carlo reference, by design and number of points
    println!();
    println!("| paper's case, COV 0.05, degree 3 (56 terms) | points | evaluations kind | max SD error vs MC | LOO error | wall [ms] |");
    println!("|---|---|---|---|---|---|");
    let c = &cases()[0];
    let (k, sc, g) = setup(c);
    let mc = reference(k, &sc, &g, samples);
    let mut runs: Vec<(String, PceOptions)> = vec![
        (
            "smolyak".into(),
            PceOptions {
                design: Design::Smolyak,
                ..PceOptions::default()
            },
        ),
        ("sobol (default), values".into(), PceOptions::default()),
    ];
    for n in [28, 56, 84, 112, 168] {
        runs.push((
            format!("sobol, values, {n} points"),
            PceOptions {
                design: Design::Sobol,
                points: Some(n),
                ..PceOptions::default()
            },
        ));
    }
    for n in [10, 14, 19, 28] {
        runs.push((
            format!("sobol, gradient-enhanced, {n} points"),
            PceOptions {
                design: Design::Sobol,
                gradient: true,
                points: Some(n),
                ..PceOptions::default()
            },
        ));
    }
    for (label, o) in runs {
        match pce::pce(k, &sc, &g, &o) {
            Ok(ch) => {
                let e = ch
                    .estimate
                    .sd
                    .iter()
                    .zip(&mc.estimate.sd)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs() / b));
                println!(
                    "| {label} | {} | {} | {:.2}% | {} | {:.1} |",
                    ch.evaluations,
                    if o.gradient {
                        "value + gradient"
                    } else {
                        "value"
                    },
                    100.0 * e,
                    ch.loo_error.map_or("-".into(), |e| format!("{e:.1e}")),
                    ch.estimate.wall.as_secs_f64() * 1e3
                );
            }
            Err(e) => println!("| {label} | - | - | {e} | - | - |"),
        }
    }
}
