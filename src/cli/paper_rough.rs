//! `vbi paper`, section 5.2: the rough road.
//!
//! The paper's rough-road example: ISO 8608 roughness with `A_r = 2e-6` m^3/rad, `v = 5 m/s`,
//! midspan `x = 20 m`, seven random parameters (`m_s, m_u, rho, E, I, k_t, C_t`) at COV 0.05,
//! on the built-in rough-road model (`model/rough_road.vbi`, paper eq 20). Figure 7: the
//! interaction force `-(P + k_t r(v t) + C_t v r'(v t))` of one seeded realisation at the mean
//! parameters; Figures 8 and 9: the mean and the SD of the midspan displacement, smooth road
//! against rough road (random phases: first order with its phase and parameter parts, and
//! Monte Carlo over parameters and phases; plus the first order on Figure 7's realisation);
//! a table of both at the paper's times. Computed as `compute` → `render_tables` → `figures`,
//! like section 5.1 ([`super::paper`]).

use std::fmt::Write as _;

use vbi_core::analysis::limits::{Size, Workload};
use vbi_core::analysis::{
    first_order, mean_of, monte_carlo, Estimate, Grid, McEstimate, McOptions, RandomRoad, RoadKind,
    Scenario, SdParts, Surface, Vehicle,
};
use vbi_core::road::{Profile, Psd, SynthesisOptions};
use vbi_core::stats::Design;

use super::fmt::{self, pct, rel, sci};
use super::paper_common::{md_row, time_grid};
use super::plot::{Figure, Panel, Series, Style};
use super::progress::with_progress;
use super::{Builtin, CliError, Model, TABLE_TIMES};

/// The seven parameters the paper makes random on the rough road.
pub const ROUGH_RANDOM: [&str; 7] = ["m_s", "m_u", "rho", "E", "I", "k_t", "C_t"];

/// The COV of the random parameters of section 5.2.
pub const ROUGH_COV: f64 = 0.05;

/// The speed of section 5.2, m/s.
pub const ROUGH_V: f64 = 5.0;

/// Settings of section 5.2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughPaperOptions {
    /// Monte Carlo samples over parameters and phases (rough road).
    pub samples: usize,
    /// Seed of the realisation of Figure 7.
    pub road_seed: u64,
    /// Number of harmonics (`None`: [`SynthesisOptions::for_span`]'s, 240 for `L = 40`).
    pub harmonics: Option<usize>,
}

impl RoughPaperOptions {
    /// Checks the settings (at least one sample, at least one harmonic).
    pub fn validate(&self) -> Result<(), CliError> {
        if self.samples == 0 {
            return Err(CliError::Input(
                "--rough-samples 0: section 5.2 needs at least 1 Monte Carlo sample (or --skip-rough)"
                    .into(),
            ));
        }
        if self.harmonics == Some(0) {
            return Err(CliError::Input(
                "--harmonics 0: the number of roughness harmonics must be at least 1".into(),
            ));
        }
        // the cost of the section's Monte Carlo (801 times, 10 modes, 7 random parameters),
        // checked before the work like `vbi run`'s
        let default_harmonics = SynthesisOptions::for_span(40.0, 0).n_harmonics;
        let harmonics = self.harmonics.unwrap_or(default_harmonics);
        let size = |label: String, value: usize, default: usize, fix: &str| Size {
            label,
            value: value as f64,
            default: default as f64,
            fix: fix.into(),
        };
        Workload {
            points: 801.0,
            modes: 10.0,
            steps: 0.0,
            harmonics: harmonics as f64,
            random: 7.0,
            value_evaluations: self.samples as f64,
            derivative_evaluations: 0.0,
            stored_samples: 0.0,
            sizes: vec![
                size(
                    format!("--rough-samples {}", self.samples),
                    self.samples,
                    super::DEFAULT_ROUGH_SAMPLES,
                    "use fewer samples (--rough-samples) or --skip-rough",
                ),
                size(
                    format!("--harmonics {harmonics}"),
                    harmonics,
                    default_harmonics,
                    "use fewer harmonics (--harmonics)",
                ),
            ],
        }
        .check()
        .map_err(|e| CliError::Input(e.to_string()))
    }
}

/// Section 5.2 computed.
#[derive(Clone, Debug)]
pub struct RoughSection {
    /// The settings.
    pub options: RoughPaperOptions,
    /// The smooth road's Monte Carlo samples (section 5.1's count).
    pub smooth_samples: usize,
    /// The Monte Carlo seed.
    pub seed: u64,
    /// The model file.
    pub model_file: String,
    /// Position.
    pub x: f64,
    /// The spectrum and its harmonics.
    pub road: RandomRoad,
    /// Figure 7's realisation.
    pub profile: Profile,
    /// The vehicle's weight `P = (m_s + m_u) g` at the means, N.
    pub weight: f64,
    /// Evaluation times.
    pub times: Vec<f64>,
    /// Indices of the table times.
    pub table_idx: Vec<usize>,
    /// Times of Figure 7 (the vehicle on the span).
    pub force_t: Vec<f64>,
    /// The interaction force at `force_t`, N (negative downwards).
    pub force: Vec<f64>,
    /// The road elevation under the vehicle at `force_t`, m.
    pub elevation: Vec<f64>,
    /// Smooth road, first order.
    pub smooth_first: Estimate,
    /// Smooth road, Monte Carlo over the parameters.
    pub smooth_mc: McEstimate,
    /// Rough road, random phases, first order with the roughness-sensitivity term (the total
    /// without it is `sqrt(phase^2 + param^2)`); its parts are [`RoughSection::parts`].
    pub rough_first: Estimate,
    /// The parts of `rough_first`'s SD.
    pub rough_parts: SdParts,
    /// Rough road, Monte Carlo over parameters and phases.
    pub rough_mc: McEstimate,
    /// Figure 7's realisation, first order over the parameters.
    pub realisation_first: Estimate,
}

impl RoughSection {
    /// The parts of the random-phase first-order SD.
    pub fn parts(&self) -> &SdParts {
        &self.rough_parts
    }

    /// The random-phase first-order SD without the sensitivity term.
    pub fn first_sd_without_sensitivity(&self) -> Vec<f64> {
        let r = self.parts();
        r.phase
            .iter()
            .zip(&r.parameters)
            .map(|(a, b)| a.hypot(*b))
            .collect()
    }
}

/// Computes section 5.2 on the built-in rough-road model. `smooth_samples` and `seed` are
/// section 5.1's Monte Carlo settings (the smooth road of Figures 8 and 9 uses them);
/// `figures` evaluates the whole time grid (else the table times only).
pub fn compute(
    options: RoughPaperOptions,
    modes: u32,
    smooth_samples: usize,
    seed: u64,
    figures: bool,
    progress: bool,
) -> Result<RoughSection, CliError> {
    options.validate()?;
    let model = Model::Builtin(Builtin::of(Vehicle::MovingForce, RoadKind::Rough));
    let k = model.kernels();
    let plan = k.plan();
    let mut sc = Scenario::from_plan(plan);
    sc.set_mean("v", ROUGH_V)?;
    sc.set_random(&ROUGH_RANDOM)?;
    sc.set_cov_all(ROUGH_COV)?;
    sc.validate()?;
    let l = mean_of(&sc, "L").ok_or_else(|| CliError::Failure("no parameter L".into()))?;
    let x = l / 2.0;
    let mut synthesis = SynthesisOptions::for_span(l, options.road_seed);
    if let Some(n) = options.harmonics {
        synthesis.n_harmonics = n;
    }
    let road = RandomRoad {
        psd: Psd::paper(),
        synthesis,
    };
    let profile = road.realisation(options.road_seed)?;
    let (times, table_idx) = time_grid(&sc, figures)?;

    // Figure 7: the force at the mean parameters while the vehicle is on the span
    let mean = |name: &str| {
        mean_of(&sc, name).ok_or_else(|| CliError::Failure(format!("no parameter {name}")))
    };
    let (m_s, m_u, k_t, c_t, v) = (
        mean("m_s")?,
        mean("m_u")?,
        mean("k_t")?,
        mean("C_t")?,
        mean("v")?,
    );
    let g = plan
        .constant("g")
        .ok_or_else(|| CliError::Failure(format!("model {} has no constant g", plan.name)))?;
    let weight = (m_s + m_u) * g;
    let force_t: Vec<f64> = times
        .iter()
        .copied()
        .filter(|&t| v * t <= l * (1.0 + 1e-12))
        .collect();
    let elevation: Vec<f64> = force_t.iter().map(|&t| profile.elevation(v * t)).collect();
    let force = force_t
        .iter()
        .zip(&elevation)
        .map(|(&t, &r)| -(weight + k_t * r + c_t * profile.rate(v * t, v)))
        .collect();

    let smooth = Grid {
        x,
        times: times.clone(),
        modes,
        road: Surface::Smooth,
        response: 0,
        step: None,
    };
    let fixed = Grid {
        road: Surface::Fixed(profile.clone()),
        ..smooth.clone()
    };
    let random = |sensitivity| Grid {
        road: Surface::RandomPhases {
            road: road.clone(),
            sensitivity,
        },
        ..smooth.clone()
    };
    let smooth_first = first_order(k, &sc, &smooth)?;
    let realisation_first = first_order(k, &sc, &fixed)?;
    let rough_first = first_order(k, &sc, &random(true))?;
    let rough_parts = rough_first
        .parts
        .clone()
        .ok_or_else(|| CliError::Failure("the random-phase first order has no parts".into()))?;
    let mc = |samples: usize, label: &str, grid: &Grid| {
        with_progress(progress, samples, label, |p| {
            let o = McOptions {
                samples,
                seed,
                design: Design::Plain,
            };
            monte_carlo(k, &sc, grid, o, p)
        })
    };
    let smooth_mc = mc(smooth_samples, "5.2 smooth road Monte Carlo", &smooth)?;
    let rough_mc = mc(
        options.samples,
        "5.2 rough road Monte Carlo",
        &random(false),
    )?;
    Ok(RoughSection {
        options,
        smooth_samples,
        seed,
        model_file: plan.file.to_string(),
        x,
        road,
        profile,
        weight,
        times,
        table_idx,
        force_t,
        force,
        elevation,
        smooth_first,
        smooth_mc,
        rough_first,
        rough_parts,
        rough_mc,
        realisation_first,
    })
}

/// The settings in one paragraph.
pub fn describe(sec: &RoughSection) -> String {
    let s = &sec.road.synthesis;
    format!(
        "Model `{}`, midspan x = {} m, v = {ROUGH_V} m/s, {} random at COV {ROUGH_COV} (Gaussian); \
         road: A_r = {} m^3/rad (ISO 8608 form, waviness 2), {} harmonics (wavelengths {} m down \
         to {} m), phases independent and uniform. Smooth road: the same model with r = 0, \
         Monte Carlo with {} samples; rough road with random phases: first order (the phase \
         variance is exact; the parameter part is first order) and Monte Carlo with {} samples \
         over parameters and phases (seed {}); one realisation: road seed {}, first order over \
         the parameters.\n",
        sec.model_file,
        sec.x,
        ROUGH_RANDOM.join(", "),
        fmt::num(sec.road.psd.a_r),
        s.n_harmonics,
        fmt::sig(s.l_c),
        fmt::sig(std::f64::consts::TAU / s.w_max()),
        sec.smooth_samples,
        sec.options.samples,
        sec.seed,
        sec.options.road_seed,
    )
}

/// The two markdown tables (mean, SD) at the paper's times. Without `timings` the text is
/// deterministic (the snapshot tests use that).
pub fn render_tables(sec: &RoughSection, timings: bool) -> String {
    let idx = &sec.table_idx;
    let time = |d: std::time::Duration| {
        if timings {
            fmt::duration(d)
        } else {
            "-".into()
        }
    };
    let mut head = vec!["Time (s)".to_string()];
    head.extend(TABLE_TIMES.iter().map(|t| t.to_string()));
    head.push("time".into());
    let line = |label: &str, f: &dyn Fn(usize) -> String, t: String| {
        let mut v = vec![label.to_string()];
        v.extend(idx.iter().map(|&i| f(i)));
        v.push(t);
        md_row(&v)
    };
    let (sf, sm, rf, rm) = (
        &sec.smooth_first,
        &sec.smooth_mc,
        &sec.rough_first,
        &sec.rough_mc,
    );
    let (ns, nr) = (sec.smooth_samples, sec.options.samples);
    let mut s = format!(
        "### Section 5.2: smooth and rough road (A_r = {} m^3/rad, {} harmonics), {} parameters \
         at COV {ROUGH_COV} (v = {ROUGH_V} m/s): mean of the midspan displacement [m]\n\n",
        fmt::num(sec.road.psd.a_r),
        sec.road.synthesis.n_harmonics,
        ROUGH_RANDOM.len()
    );
    s.push_str(&md_row(&head));
    s.push_str("|---|--:|--:|--:|--:|--:|\n");
    s.push_str(&line(
        "smooth road, first order",
        &|i| sci(sf.mean[i]),
        time(sf.wall),
    ));
    s.push_str(&line(
        &format!("smooth road, Monte Carlo ({ns})"),
        &|i| sci(sm.estimate.mean[i]),
        time(sm.estimate.wall),
    ));
    s.push_str(&line(
        "smooth road, MC 95% CI +-",
        &|i| sci(sm.mean_ci95[i]),
        String::new(),
    ));
    s.push_str(&line(
        "rough road, first order (= smooth)",
        &|i| sci(rf.mean[i]),
        time(rf.wall),
    ));
    s.push_str(&line(
        &format!("rough road, Monte Carlo ({nr})"),
        &|i| sci(rm.estimate.mean[i]),
        time(rm.estimate.wall),
    ));
    s.push_str(&line(
        "rough road, MC 95% CI +-",
        &|i| sci(rm.mean_ci95[i]),
        String::new(),
    ));
    s.push_str(&line(
        "rough road, first order - MC, in MC CIs",
        &|i| {
            let d = rf.mean[i] - rm.estimate.mean[i];
            if rm.mean_ci95[i] > 0.0 {
                fmt::sig(d / rm.mean_ci95[i])
            } else {
                "-".into()
            }
        },
        String::new(),
    ));
    s.push_str(&line(
        &format!(
            "one realisation (road seed {}), first order",
            sec.options.road_seed
        ),
        &|i| sci(sec.realisation_first.mean[i]),
        time(sec.realisation_first.wall),
    ));

    let _ = write!(
        s,
        "\n### Section 5.2: smooth and rough road: SD of the midspan displacement [m]\n\n"
    );
    s.push_str(&md_row(&head));
    s.push_str("|---|--:|--:|--:|--:|--:|\n");
    let ci =
        |m: &McEstimate, i: usize| format!("{} - {}", sci(m.sd_ci95[i].0), sci(m.sd_ci95[i].1));
    let vs = |sd: f64, m: &McEstimate, i: usize| {
        let (lo, hi) = m.sd_ci95[i];
        let mark = if sd < lo || sd > hi { " *" } else { "" };
        format!("{}{mark}", pct(rel(sd, m.estimate.sd[i])))
    };
    let without = sec.first_sd_without_sensitivity();
    let parts = sec.parts();
    let sens = parts.sensitivity.clone().unwrap_or_default();
    s.push_str(&line(
        "smooth road, first order",
        &|i| sci(sf.sd[i]),
        String::new(),
    ));
    s.push_str(&line(
        &format!("smooth road, Monte Carlo ({ns})"),
        &|i| sci(sm.estimate.sd[i]),
        String::new(),
    ));
    s.push_str(&line(
        "smooth road, MC 95% CI",
        &|i| ci(sm, i),
        String::new(),
    ));
    s.push_str(&line(
        "smooth road, rel. error, first order",
        &|i| vs(sf.sd[i], sm, i),
        String::new(),
    ));
    s.push_str(&line(
        "rough road, first order",
        &|i| sci(without[i]),
        String::new(),
    ));
    s.push_str(&line(
        "- part: road phases",
        &|i| sci(parts.phase[i]),
        String::new(),
    ));
    s.push_str(&line(
        "- part: parameters",
        &|i| sci(parts.parameters[i]),
        String::new(),
    ));
    s.push_str(&line(
        "rough road, first order + sensitivity",
        &|i| sci(rf.sd[i]),
        String::new(),
    ));
    s.push_str(&line(
        "- part: sensitivity",
        &|i| sens.get(i).map_or("-".into(), |v| sci(*v)),
        String::new(),
    ));
    s.push_str(&line(
        &format!("rough road, Monte Carlo ({nr})"),
        &|i| sci(rm.estimate.sd[i]),
        String::new(),
    ));
    s.push_str(&line(
        "rough road, MC 95% CI",
        &|i| ci(rm, i),
        String::new(),
    ));
    s.push_str(&line(
        "rough road, rel. error, first order",
        &|i| vs(without[i], rm, i),
        String::new(),
    ));
    s.push_str(&line(
        "rough road, rel. error, first order + sensitivity",
        &|i| vs(rf.sd[i], rm, i),
        String::new(),
    ));
    s.push_str(&line(
        &format!(
            "one realisation (road seed {}), first order",
            sec.options.road_seed
        ),
        &|i| sci(sec.realisation_first.sd[i]),
        String::new(),
    ));
    s.push_str(
        "\nThe first-order variance over a rough road with random phases is (road phases)^2 + \
         (parameters)^2, and + (sensitivity)^2 with the roughness-sensitivity term; its mean is \
         the smooth road's. `*` marks a value outside Monte Carlo's 95% confidence interval; \
         \"in MC CIs\" is the difference in units of the CI half-width. The realisation row is \
         the moments over the parameters on Figure 7's road.\n\n",
    );
    s
}

fn line(label: &str, color: usize, style: Style, x: &[f64], y: &[f64]) -> Series {
    Series {
        label: label.into(),
        color,
        style,
        x: x.to_vec(),
        y: y.to_vec(),
    }
}

/// Figures 7, 8 and 9.
pub fn figures(sec: &RoughSection) -> Vec<(String, Figure)> {
    let t = &sec.times;
    let ft = &sec.force_t;
    let kn: Vec<f64> = sec.force.iter().map(|f| f / 1e3).collect();
    let weight = vec![-sec.weight / 1e3; ft.len()];
    let mm: Vec<f64> = sec.elevation.iter().map(|r| r * 1e3).collect();
    let fig7 = Figure {
        panels: vec![
            Panel {
                title: format!(
                    "Fig. 7: interaction force -(P + k_t r + C_t v r'), v = {ROUGH_V} m/s, road seed {}",
                    sec.options.road_seed
                ),
                x_label: "t [s]".into(),
                y_label: "force [kN]".into(),
                series: vec![
                    line("rough road", 0, Style::Line, ft, &kn),
                    line("smooth road (-P)", 1, Style::Dashed, ft, &weight),
                ],
            },
            Panel {
                title: "road elevation under the tyre, r(v t)".into(),
                x_label: "t [s]".into(),
                y_label: "r [mm]".into(),
                series: vec![line("r(v t)", 0, Style::Line, ft, &mm)],
            },
        ],
        cols: 1,
        panel_size: (900, 400),
    };
    let band = |m: &McEstimate, sd: bool| -> (Vec<f64>, Vec<f64>) {
        if sd {
            (
                m.sd_ci95.iter().map(|c| c.0).collect(),
                m.sd_ci95.iter().map(|c| c.1).collect(),
            )
        } else {
            m.estimate
                .mean
                .iter()
                .zip(&m.mean_ci95)
                .map(|(a, h)| (a - h, a + h))
                .unzip()
        }
    };
    let (lo, hi) = band(&sec.rough_mc, false);
    let fig8 = Figure {
        panels: vec![Panel {
            title: "Fig. 8: mean of the midspan displacement, smooth and rough road".into(),
            x_label: "t [s]".into(),
            y_label: "mean W [m]".into(),
            series: vec![
                line("rough road, MC 95% CI", 2, Style::Band(hi), t, &lo),
                line(
                    "smooth road, first order",
                    0,
                    Style::Line,
                    t,
                    &sec.smooth_first.mean,
                ),
                line(
                    "smooth road, Monte Carlo",
                    1,
                    Style::Dashed,
                    t,
                    &sec.smooth_mc.estimate.mean,
                ),
                line(
                    "rough road, first order (= smooth)",
                    3,
                    Style::Dashed,
                    t,
                    &sec.rough_first.mean,
                ),
                line(
                    "rough road, Monte Carlo",
                    2,
                    Style::Line,
                    t,
                    &sec.rough_mc.estimate.mean,
                ),
                line(
                    "one realisation, first order",
                    4,
                    Style::Line,
                    t,
                    &sec.realisation_first.mean,
                ),
            ],
        }],
        cols: 1,
        panel_size: (900, 450),
    };
    let (lo, hi) = band(&sec.rough_mc, true);
    let (slo, shi) = band(&sec.smooth_mc, true);
    let without = sec.first_sd_without_sensitivity();
    let fig9 = Figure {
        panels: vec![
            Panel {
                title: "Fig. 9(a): SD of the midspan displacement, smooth and rough road".into(),
                x_label: "t [s]".into(),
                y_label: "SD [m]".into(),
                series: vec![
                    line("rough road, MC 95% CI", 2, Style::Band(hi), t, &lo),
                    line(
                        "smooth road, first order",
                        0,
                        Style::Line,
                        t,
                        &sec.smooth_first.sd,
                    ),
                    line("rough road, first order", 3, Style::Line, t, &without),
                    line(
                        "rough road, first order + sensitivity",
                        5,
                        Style::Dashed,
                        t,
                        &sec.rough_first.sd,
                    ),
                    line(
                        "rough road, Monte Carlo",
                        2,
                        Style::Line,
                        t,
                        &sec.rough_mc.estimate.sd,
                    ),
                    line(
                        "one realisation, first order",
                        4,
                        Style::Line,
                        t,
                        &sec.realisation_first.sd,
                    ),
                ],
            },
            Panel {
                title: "Fig. 9(b): the smooth road alone (its own scale)".into(),
                x_label: "t [s]".into(),
                y_label: "SD [m]".into(),
                series: vec![
                    line("smooth road, MC 95% CI", 1, Style::Band(shi), t, &slo),
                    line(
                        "smooth road, first order",
                        0,
                        Style::Line,
                        t,
                        &sec.smooth_first.sd,
                    ),
                    line(
                        "smooth road, Monte Carlo",
                        1,
                        Style::Dashed,
                        t,
                        &sec.smooth_mc.estimate.sd,
                    ),
                ],
            },
        ],
        cols: 1,
        panel_size: (900, 420),
    };
    vec![
        ("fig7_interaction_force".into(), fig7),
        ("fig8_mean_smooth_rough".into(), fig8),
        ("fig9_sd_smooth_rough".into(), fig9),
    ]
}

/// The section of `report.md`: settings, figures, tables and what they show.
pub fn render_report(sec: &RoughSection, images: &[(String, String)]) -> String {
    let mut s = String::from("## Section 5.2: rough road\n\n");
    s.push_str(&describe(sec));
    s.push('\n');
    let peak = sec.force.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    let i = sec.table_idx.get(2).copied().unwrap_or(0);
    let _ = writeln!(
        s,
        "The moving-force model applies the tyre force `k_t r + C_t r'` to the beam directly (no \
         suspension filtering). On Figure 7's road its largest magnitude is {} times the \
         vehicle's weight, and at t = {} s the SD from the road ({} m) is {} times the smooth \
         road's SD ({} m): a property of the moving-force idealisation with this A_r, reported, \
         not corrected. With random phases the mean is the smooth road's; one realisation's mean \
         (the paper's Figure 8 shows one) differs by up to the phase SD.\n",
        fmt::sig(peak / sec.weight),
        sec.times[i],
        sci(sec.parts().phase[i]),
        fmt::sig(sec.parts().phase[i] / sec.smooth_first.sd[i]),
        sci(sec.smooth_first.sd[i]),
    );
    for (title, file) in images {
        let _ = writeln!(s, "![{title}]({file})\n");
    }
    s.push_str(&render_tables(sec, true));
    s
}
