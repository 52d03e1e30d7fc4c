//! `vbi paper`: the numerical examples of the paper's section 5.1 recomputed.
//!
//! Tables 3-7: each of m_s, m_u, E, rho, I random alone at COV 0.05; Tables 8 and 9: all five
//! at COV 0.05 and 0.1; all at `v = 5 m/s`, `x = 20 m`, SD of the midspan displacement at
//! `t = 1.6, 2.8, 3.6, 4.4 s`, first order (the paper's RVFMM), second order and Monte Carlo.
//! Two tables the paper does not have: the mean at COV 0.1 (its Figure 6) and all five at
//! COV 0.05 with `v = 20 m/s`. Figures 2-6 as plots. The paper's printed values are shown
//! beside ours for comparison only; they are not a reference (see `docs/model.md`).
//! Section 5.2 (the rough road, Figures 7-9) is [`super::paper_rough`], unless skipped.

use std::fmt::Write as _;
use std::path::Path;

use vbi_core::analysis::limits::{Size, Workload};
use vbi_core::analysis::{
    first_order, midspan, monte_carlo, second_order, Estimate, Grid, McEstimate, McOptions,
    Scenario, Surface,
};
use vbi_core::audit::tables::TablesFile;
use vbi_core::stats::Design;

use super::fmt::{self, pct, rel, sci};
use super::output::{create_dir, uninterrupted, write_atomic};
use super::paper_common::{md_row, time_grid};
use super::paper_coupled::{self, CoupledPaperOptions, CoupledSection};
use super::paper_rough::{self, RoughPaperOptions, RoughSection};
use super::plot::{Figure, Panel, Series, Style};
use super::progress::with_progress;
use super::{CliError, Model, PaperArgs, TABLE_TIMES};

/// The paper's printed tables, `model/paper_tables.toml` (also read by `vbi audit`).
const PAPER_TABLES: &str = include_str!("../../model/paper_tables.toml");

/// Values as printed in the paper: the SDs at the table times and the run time, for RVFMM and
/// MCSM (from `model/paper_tables.toml`).
#[derive(Clone, Debug)]
pub struct Printed {
    /// RVFMM SDs at the table times.
    pub rvfmm: Vec<String>,
    /// RVFMM run time.
    pub rvfmm_time: String,
    /// Monte Carlo SDs.
    pub mcsm: Vec<String>,
    /// Monte Carlo run time.
    pub mcsm_time: String,
}

/// The printed rows of table `number` of the tables file.
fn printed(file: &TablesFile, number: u32) -> Result<Printed, CliError> {
    let missing = |what: String| CliError::Failure(format!("model/paper_tables.toml: {what}"));
    let table = file
        .table(number)
        .ok_or_else(|| missing(format!("no table {number}")))?;
    let row = |method: &str| -> Result<(Vec<String>, String), CliError> {
        let r = table
            .row(method)
            .ok_or_else(|| missing(format!("table {number} has no {method} row")))?;
        let values =
            r.sd.get_ref()
                .iter()
                .map(|&v| file.as_printed(table, v))
                .collect();
        Ok((values, r.time.clone().unwrap_or_else(|| "-".into())))
    };
    let ((rvfmm, rvfmm_time), (mcsm, mcsm_time)) = (row("RVFMM")?, row("MCSM")?);
    Ok(Printed {
        rvfmm,
        rvfmm_time,
        mcsm,
        mcsm_time,
    })
}

/// One example of section 5.1.
#[derive(Clone, Debug)]
pub struct Case {
    /// Short identifier, used in file names (`table3`, ...).
    pub id: &'static str,
    /// The paper's table (`Table 3`, ...), `None` for an extra case.
    pub table: Option<&'static str>,
    /// The paper's row label (`COV(m_s) = 0.05`).
    pub label: String,
    /// The random parameters.
    pub random: Vec<&'static str>,
    /// Their COV.
    pub cov: f64,
    /// Vehicle speed.
    pub v: f64,
    /// What the paper printed, if it has this table.
    pub printed: Option<Printed>,
}

/// The five parameters the paper makes random.
pub const PAPER_RANDOM: [&str; 5] = ["m_s", "m_u", "E", "rho", "I"];

/// The cases, in the paper's order (plus the `v = 20` one), with the paper's printed values.
pub fn cases() -> Result<Vec<Case>, CliError> {
    let params: Vec<String> = PAPER_RANDOM.iter().map(|s| s.to_string()).collect();
    let file = &vbi_core::audit::tables::parse(PAPER_TABLES, "model/paper_tables.toml", &params)
        .map_err(|e| CliError::Failure(e.to_string()))?;
    let single = |id, table, name: &'static str, number| -> Result<Case, CliError> {
        Ok(Case {
            id,
            table: Some(table),
            label: format!("COV({name}) = 0.05"),
            random: vec![name],
            cov: 0.05,
            v: 5.0,
            printed: Some(printed(file, number)?),
        })
    };
    let all = |id, table, cov, number| -> Result<Case, CliError> {
        Ok(Case {
            id,
            table: Some(table),
            label: format!("COV(all) = {cov}"),
            random: PAPER_RANDOM.to_vec(),
            cov,
            v: 5.0,
            printed: Some(printed(file, number)?),
        })
    };
    Ok(vec![
        single("table3", "Table 3", "m_s", 3)?,
        single("table4", "Table 4", "m_u", 4)?,
        single("table5", "Table 5", "E", 5)?,
        single("table6", "Table 6", "rho", 6)?,
        single("table7", "Table 7", "I", 7)?,
        all("table8", "Table 8", 0.05, 8)?,
        all("table9", "Table 9", 0.1, 9)?,
        Case {
            id: "v20",
            table: None,
            label: "COV(all) = 0.05".into(),
            random: PAPER_RANDOM.to_vec(),
            cov: 0.05,
            v: 20.0,
            printed: None,
        },
    ])
}

/// One case computed.
#[derive(Clone, Debug)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// Evaluation times.
    pub times: Vec<f64>,
    /// Indices of the table times.
    pub table_idx: Vec<usize>,
    /// First order.
    pub first: Estimate,
    /// Second order.
    pub second: Estimate,
    /// Monte Carlo.
    pub mc: McEstimate,
}

/// Settings of [`compute`].
#[derive(Clone, Copy, Debug)]
pub struct PaperOptions {
    /// Monte Carlo samples per case.
    pub samples: usize,
    /// Seed (the same for every case).
    pub seed: u64,
    /// Number of modes.
    pub modes: u32,
    /// Whether to evaluate the whole time grid for the figures (else the table times only; the
    /// table values are the same either way, to rounding).
    pub figures: bool,
    /// Section 5.2 (the rough road); `None` skips it.
    pub rough: Option<RoughPaperOptions>,
    /// "Beyond the paper": the quarter car against the moving force; `None` skips it.
    pub coupled: Option<CoupledPaperOptions>,
}

/// Every case of section 5.1.
pub struct PaperReport {
    /// The settings.
    pub options: PaperOptions,
    /// Position.
    pub x: f64,
    /// The model's file.
    pub model_file: String,
    /// The cases, in [`cases`] order.
    pub results: Vec<CaseResult>,
    /// Section 5.2, unless skipped.
    pub rough: Option<RoughSection>,
    /// "Beyond the paper", unless skipped.
    pub coupled: Option<CoupledSection>,
    /// The paper's accuracy claim checked: chaos and reliability flags of each case.
    pub chaos: Vec<super::paper_pce::ChaosCase>,
}

/// Recomputes every case.
pub fn compute(
    model: &Model,
    options: PaperOptions,
    progress: bool,
) -> Result<PaperReport, CliError> {
    let k = model.kernels();
    let plan = k.plan();
    let base = Scenario::from_plan(plan);
    let x = midspan(&base).ok_or_else(|| CliError::Input("the model has no parameter L".into()))?;
    for name in PAPER_RANDOM.iter().chain(["v"].iter()) {
        base.index(name)?;
    }
    if options.samples == 0 {
        return Err(CliError::Input(
            "vbi paper needs at least 1 Monte Carlo sample".into(),
        ));
    }
    // section 5.2's own settings are checked before the long section 5.1 runs
    if let Some(o) = &options.rough {
        o.validate()?;
    }
    let all = cases()?;
    // section 5.1's Monte Carlo (every case, 801 times), checked before the work like `vbi run`
    Workload {
        points: 801.0,
        modes: f64::from(options.modes),
        steps: 0.0,
        harmonics: 0.0,
        random: PAPER_RANDOM.len() as f64,
        value_evaluations: options.samples as f64 * all.len() as f64,
        derivative_evaluations: 0.0,
        stored_samples: 0.0,
        sizes: vec![
            Size {
                label: format!("--samples {}", options.samples),
                value: options.samples as f64,
                default: super::DEFAULT_SAMPLES as f64,
                fix: "use fewer samples (--samples)".into(),
            },
            Size {
                label: format!("--modes {}", options.modes),
                value: f64::from(options.modes),
                default: f64::from(super::DEFAULT_MODES),
                fix: "use fewer modes (--modes)".into(),
            },
        ],
    }
    .check()
    .map_err(|e| CliError::Input(e.to_string()))?;
    let mut results = vec![];
    for (n, case) in all.iter().enumerate() {
        let mut sc = base.clone();
        sc.set_mean("v", case.v)?;
        sc.set_random(&case.random)?;
        sc.set_cov_all(case.cov)?;
        let (times, table_idx) = time_grid(&sc, options.figures)?;
        let grid = Grid {
            x,
            times: times.clone(),
            modes: options.modes,
            road: Surface::Smooth,
            response: 0,
            step: None,
        };
        let first = first_order(k, &sc, &grid)?;
        let second = second_order(k, &sc, &grid)?;
        let label = format!("case {}/{} Monte Carlo", n + 1, all.len());
        let mc = with_progress(progress, options.samples, &label, |p| {
            let o = McOptions {
                samples: options.samples,
                seed: options.seed,
                design: Design::Plain,
            };
            monte_carlo(k, &sc, &grid, o, p)
        });
        results.push(CaseResult {
            case: case.clone(),
            times,
            table_idx,
            first,
            second,
            mc: mc?,
        });
    }
    let rough = match options.rough {
        Some(o) => Some(paper_rough::compute(
            o,
            options.modes,
            options.samples,
            options.seed,
            options.figures,
            progress,
        )?),
        None => None,
    };
    let coupled = match options.coupled {
        Some(o) => Some(paper_coupled::compute(o, progress)?),
        None => None,
    };
    let mut rep = PaperReport {
        options,
        x,
        model_file: plan.file.to_string(),
        results,
        rough,
        coupled,
        chaos: vec![],
    };
    rep.chaos = super::paper_pce::compute(k, &rep)?;
    Ok(rep)
}

/// The SD table of one case in the paper's layout (markdown).
fn case_table(r: &CaseResult, samples: usize, timings: bool) -> String {
    let c = &r.case;
    let idx = &r.table_idx;
    let time = |d: std::time::Duration| {
        if timings {
            fmt::duration(d)
        } else {
            "-".into()
        }
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### {}: {} (v = {} m/s): SD of the midspan displacement [m]\n",
        c.table.unwrap_or("Extra table (not in the paper)"),
        c.label,
        c.v
    );
    let mut head = vec!["Time (s)".to_string(), String::new()];
    head.extend(TABLE_TIMES.iter().map(|t| t.to_string()));
    head.push("time".into());
    s.push_str(&md_row(&head));
    s.push_str("|---|---|--:|--:|--:|--:|--:|\n");
    let row = |label: &str, first: bool, vals: Vec<String>, t: String| {
        let mut v = vec![
            if first {
                c.label.clone()
            } else {
                String::new()
            },
            label.to_string(),
        ];
        v.extend(vals);
        v.push(t);
        md_row(&v)
    };
    let vals = |e: &Estimate| idx.iter().map(|&i| sci(e.sd[i])).collect::<Vec<_>>();
    let m = &r.mc.estimate;
    s.push_str(&row(
        "first order (RVFMM)",
        true,
        vals(&r.first),
        time(r.first.wall),
    ));
    s.push_str(&row(
        "second order",
        false,
        vals(&r.second),
        time(r.second.wall),
    ));
    s.push_str(&row(
        &format!("Monte Carlo ({samples})"),
        false,
        vals(m),
        time(m.wall),
    ));
    s.push_str(&row(
        "MC 95% CI",
        false,
        idx.iter()
            .map(|&i| format!("{} - {}", sci(r.mc.sd_ci95[i].0), sci(r.mc.sd_ci95[i].1)))
            .collect(),
        String::new(),
    ));
    for (label, e) in [
        ("rel. error, first order", &r.first),
        ("rel. error, second order", &r.second),
    ] {
        s.push_str(&row(
            label,
            false,
            idx.iter()
                .map(|&i| {
                    let (lo, hi) = r.mc.sd_ci95[i];
                    let mark = if e.sd[i] < lo || e.sd[i] > hi {
                        " *"
                    } else {
                        ""
                    };
                    format!("{}{mark}", pct(rel(e.sd[i], m.sd[i])))
                })
                .collect(),
            String::new(),
        ));
    }
    s.push_str(&row(
        "MC CI half-width (rel.)",
        false,
        idx.iter()
            .map(|&i| {
                let (lo, hi) = r.mc.sd_ci95[i];
                pct(rel(0.5 * (hi - lo) + m.sd[i], m.sd[i]))
            })
            .collect(),
        String::new(),
    ));
    if let Some(p) = &c.printed {
        s.push_str(&row(
            "paper: RVFMM (as printed)",
            false,
            p.rvfmm.clone(),
            p.rvfmm_time.clone(),
        ));
        s.push_str(&row(
            "paper: MCSM (as printed)",
            false,
            p.mcsm.clone(),
            p.mcsm_time.clone(),
        ));
    }
    s.push('\n');
    s
}

/// The mean table of the COV 0.1 case (the paper's Figure 6 at the table times).
fn mean_table(r: &CaseResult) -> String {
    let idx = &r.table_idx;
    let m = &r.mc.estimate;
    let mut s = format!(
        "### Extra table (not in the paper): {} (v = {} m/s): mean of the midspan displacement [m]\n\n",
        r.case.label, r.case.v
    );
    let mut head = vec!["Time (s)".to_string()];
    head.extend(TABLE_TIMES.iter().map(|t| t.to_string()));
    s.push_str(&md_row(&head));
    s.push_str("|---|--:|--:|--:|--:|\n");
    let line = |label: &str, f: &dyn Fn(usize) -> String| {
        let mut v = vec![label.to_string()];
        v.extend(idx.iter().map(|&i| f(i)));
        md_row(&v)
    };
    s.push_str(&line("first order (W at the mean)", &|i| {
        sci(r.first.mean[i])
    }));
    s.push_str(&line("second order", &|i| sci(r.second.mean[i])));
    s.push_str(&line("Monte Carlo", &|i| sci(m.mean[i])));
    s.push_str(&line("MC 95% CI half-width", &|i| sci(r.mc.mean_ci95[i])));
    for (label, e) in [
        ("rel. error, first order", &r.first),
        ("rel. error, second order", &r.second),
    ] {
        s.push_str(&line(label, &|i| {
            let mark = if (e.mean[i] - m.mean[i]).abs() > r.mc.mean_ci95[i] {
                " *"
            } else {
                ""
            };
            format!("{}{mark}", pct(rel(e.mean[i], m.mean[i])))
        }));
    }
    s.push('\n');
    s
}

/// The largest |relative error| of an estimate's SD (or mean) against Monte Carlo over the
/// table times, and the largest relative CI half-width.
fn worst(r: &CaseResult, e: &Estimate, sd: bool) -> (f64, f64) {
    let m = &r.mc.estimate;
    let mut err = 0.0f64;
    let mut ci = 0.0f64;
    for &i in &r.table_idx {
        if sd {
            err = err.max(rel(e.sd[i], m.sd[i]).unwrap_or(0.0).abs());
            let (lo, hi) = r.mc.sd_ci95[i];
            ci = ci.max(0.5 * (hi - lo) / m.sd[i].abs());
        } else {
            err = err.max(rel(e.mean[i], m.mean[i]).unwrap_or(0.0).abs());
            ci = ci.max(r.mc.mean_ci95[i] / m.mean[i].abs());
        }
    }
    (err, ci)
}

/// The summary paragraph: how far first and second order are from Monte Carlo.
fn summary(rep: &PaperReport) -> String {
    let mut s = String::from("## Summary\n\n");
    let _ = writeln!(
        s,
        "Largest relative difference from Monte Carlo ({} samples) over the four table times, \
         with the largest relative 95% CI half-width of Monte Carlo itself:\n",
        rep.options.samples
    );
    s.push_str("| case | SD, first order | SD, second order | SD, MC CI | mean, first order | mean, second order | mean, MC CI |\n");
    s.push_str("|---|--:|--:|--:|--:|--:|--:|\n");
    for r in &rep.results {
        let (f, ci) = worst(r, &r.first, true);
        let (q, _) = worst(r, &r.second, true);
        let (fm, cim) = worst(r, &r.first, false);
        let (qm, _) = worst(r, &r.second, false);
        let _ = writeln!(
            s,
            "| {}: {}, v = {} | {} | {} | {} | {} | {} | {} |",
            r.case.table.unwrap_or("extra"),
            r.case.label,
            r.case.v,
            pct(Some(f)),
            pct(Some(q)),
            pct(Some(ci)),
            pct(Some(fm)),
            pct(Some(qm)),
            pct(Some(cim))
        );
    }
    s.push_str(
        "\nA difference smaller than the CI half-width is not resolved by this many samples. \
         Rows marked * in the tables lie outside Monte Carlo's 95% confidence interval.\n\n",
    );
    s
}

/// `max_t |a - b| / max_t |b|` over a whole history.
fn history_diff(a: &[f64], b: &[f64]) -> f64 {
    let d = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    let s = b.iter().fold(0.0f64, |m, y| m.max(y.abs()));
    if s > 0.0 {
        d / s
    } else {
        d
    }
}

/// How far first and second order are from Monte Carlo over the whole time grid (only when the
/// grid was computed): the four table times can hide the largest differences.
fn history_summary(rep: &PaperReport) -> String {
    if rep
        .results
        .iter()
        .all(|r| r.times.len() <= TABLE_TIMES.len())
    {
        return String::new();
    }
    let mut s = String::from(
        "Over the whole history (every 0.01 s), the largest difference from Monte Carlo \
         relative to the largest Monte Carlo value:\n\n\
         | case | SD, first order | SD, second order | mean, first order | mean, second order |\n\
         |---|--:|--:|--:|--:|\n",
    );
    for r in &rep.results {
        let m = &r.mc.estimate;
        let _ = writeln!(
            s,
            "| {}: {}, v = {} | {} | {} | {} | {} |",
            r.case.table.unwrap_or("extra"),
            r.case.label,
            r.case.v,
            pct(Some(history_diff(&r.first.sd, &m.sd))),
            pct(Some(history_diff(&r.second.sd, &m.sd))),
            pct(Some(history_diff(&r.first.mean, &m.mean))),
            pct(Some(history_diff(&r.second.mean, &m.mean))),
        );
    }
    s.push('\n');
    s
}

/// The markdown tables (Tables 3-9 and the extra ones) and the summary. Without `timings` the
/// text is deterministic (the snapshot tests use that).
pub fn render_tables(rep: &PaperReport, timings: bool) -> String {
    let mut s = String::new();
    for r in &rep.results {
        s.push_str(&case_table(r, rep.options.samples, timings));
        if r.case.id == "table9" {
            s.push_str(&mean_table(r));
        }
    }
    s.push_str(&summary(rep));
    if let Some(sec) = &rep.rough {
        s.push_str(&paper_rough::render_tables(sec, timings));
    }
    if let Some(sec) = &rep.coupled {
        s.push_str(&paper_coupled::render_tables(sec));
        s.push_str(&paper_coupled::conclusions(sec));
    }
    s
}

fn subset(r: &CaseResult, v: &[f64], t_max: f64) -> (Vec<f64>, Vec<f64>) {
    r.times
        .iter()
        .zip(v)
        .filter(|(t, _)| **t <= t_max + 1e-9)
        .map(|(&t, &y)| (t, y))
        .unzip()
}

fn line(label: &str, color: usize, style: Style, x: Vec<f64>, y: Vec<f64>) -> Series {
    Series {
        label: label.into(),
        color,
        style,
        x,
        y,
    }
}

/// Figures 2-6.
pub fn figures(rep: &PaperReport) -> Vec<(String, Figure)> {
    let by_id = |id: &str| rep.results.iter().find(|r| r.case.id == id);
    let mut figs = vec![];
    let displacement = |r: &CaseResult, t_max: f64, title: String| {
        let (t, w) = subset(r, &r.first.mean, t_max);
        Figure {
            panels: vec![Panel {
                title,
                x_label: "t [s]".into(),
                y_label: "W [m]".into(),
                series: vec![line("W at the mean parameters", 0, Style::Line, t, w)],
            }],
            cols: 1,
            panel_size: (900, 450),
        }
    };
    if let Some(r) = by_id("table8") {
        figs.push((
            "fig2_displacement_v5".into(),
            displacement(
                r,
                8.0,
                format!("Fig. 2: midspan displacement, v = 5 m/s, x = {} m", rep.x),
            ),
        ));
    }
    if let Some(r) = by_id("v20") {
        figs.push((
            "fig3_displacement_v20".into(),
            displacement(
                r,
                f64::INFINITY,
                format!(
                    "Fig. 3: midspan displacement, v = 20 m/s, x = {} m (vehicle leaves at 2 s)",
                    rep.x
                ),
            ),
        ));
    }
    let letters = ["a", "b", "c", "d", "e", "f"];
    let mut panels = vec![];
    for (k, id) in ["table3", "table4", "table5", "table6", "table7", "table8"]
        .iter()
        .enumerate()
    {
        if let Some(r) = by_id(id) {
            let (t, f) = subset(r, &r.first.sd, 8.0);
            let (tm, m) = subset(r, &r.mc.estimate.sd, 8.0);
            panels.push(Panel {
                title: format!("Fig. 4({}): SD, {}", letters[k], r.case.label),
                x_label: "t [s]".into(),
                y_label: "SD [m]".into(),
                series: vec![
                    line("first order", 0, Style::Line, t, f),
                    line("Monte Carlo", 1, Style::Dashed, tm, m),
                ],
            });
        }
    }
    figs.push((
        "fig4_sd_each_parameter".into(),
        Figure {
            panels,
            cols: 2,
            panel_size: (700, 380),
        },
    ));
    if let Some(r) = by_id("table9") {
        let (t, lo) = subset(
            r,
            &r.mc.sd_ci95.iter().map(|c| c.0).collect::<Vec<_>>(),
            8.0,
        );
        let (_, hi) = subset(
            r,
            &r.mc.sd_ci95.iter().map(|c| c.1).collect::<Vec<_>>(),
            8.0,
        );
        let (_, f) = subset(r, &r.first.sd, 8.0);
        let (_, q) = subset(r, &r.second.sd, 8.0);
        let (_, m) = subset(r, &r.mc.estimate.sd, 8.0);
        figs.push((
            "fig5_sd_cov01".into(),
            Figure {
                panels: vec![Panel {
                    title: "Fig. 5: SD of the midspan displacement, COV of all parameters 0.1"
                        .into(),
                    x_label: "t [s]".into(),
                    y_label: "SD [m]".into(),
                    series: vec![
                        line("Monte Carlo 95% CI", 2, Style::Band(hi), t.clone(), lo),
                        line("first order", 0, Style::Line, t.clone(), f),
                        line("second order", 1, Style::Dashed, t.clone(), q),
                        line("Monte Carlo", 2, Style::Line, t, m),
                    ],
                }],
                cols: 1,
                panel_size: (900, 450),
            },
        ));
        let (t, f) = subset(r, &r.first.mean, 8.0);
        let (_, q) = subset(r, &r.second.mean, 8.0);
        let (_, m) = subset(r, &r.mc.estimate.mean, 8.0);
        figs.push((
            "fig6_mean_cov01".into(),
            Figure {
                panels: vec![Panel {
                    title: "Fig. 6: mean of the midspan displacement, COV of all parameters 0.1"
                        .into(),
                    x_label: "t [s]".into(),
                    y_label: "mean W [m]".into(),
                    series: vec![
                        line("first order (W at the mean)", 0, Style::Line, t.clone(), f),
                        line("second order", 1, Style::Dashed, t.clone(), q),
                        line("Monte Carlo", 2, Style::Line, t, m),
                    ],
                }],
                cols: 1,
                panel_size: (900, 450),
            },
        ));
    }
    if let Some(sec) = &rep.rough {
        figs.extend(paper_rough::figures(sec));
    }
    if let Some(sec) = &rep.coupled {
        figs.extend(paper_coupled::figures(sec));
    }
    figs
}

/// The whole markdown report.
pub fn render_report(rep: &PaperReport, images: &[(String, String)]) -> String {
    let o = &rep.options;
    let mut s = String::from(if rep.rough.is_some() {
        "# Sections 5.1 and 5.2 of the paper, recomputed\n\n## Section 5.1: smooth road\n\n"
    } else {
        "# Section 5.1 of the paper, recomputed\n\n"
    });
    let _ = writeln!(
        s,
        "Model `{}`, midspan x = {} m, {} modes, Gaussian parameters, Monte Carlo with {} plain \
         samples (seed {}) per case. SD and mean of the midspan displacement W [m]; the paper's \
         RVFMM is our first order. The paper's printed values are quoted for comparison only: \
         they are not a reference (several are inconsistent with each other, e.g. Table 4's \
         RVFMM row is ten times its MCSM row). Our numbers come from the closed-form kernels; \
         relative errors are against our Monte Carlo, and `*` marks a value outside its 95% \
         confidence interval.\n",
        rep.model_file, rep.x, o.modes, o.samples, o.seed
    );
    let rough_figure = |name: &str| {
        ["fig7_", "fig8_", "fig9_"]
            .iter()
            .any(|p| name.starts_with(p))
    };
    let own_section = |name: &str| rough_figure(name) || name == "beyond_the_paper";
    for (title, file) in images.iter().filter(|(t, _)| !own_section(t)) {
        let _ = writeln!(s, "![{title}]({file})\n");
    }
    for r in &rep.results {
        s.push_str(&case_table(r, rep.options.samples, true));
        if r.case.id == "table9" {
            s.push_str(&mean_table(r));
        }
    }
    s.push_str(&summary(rep));
    s.push_str(&history_summary(rep));
    s.push_str(&super::paper_pce::render(rep, &rep.chaos));
    if let Some(sec) = &rep.rough {
        let own: Vec<(String, String)> = images
            .iter()
            .filter(|(t, _)| rough_figure(t))
            .cloned()
            .collect();
        s.push_str(&paper_rough::render_report(sec, &own));
    }
    if let Some(sec) = &rep.coupled {
        let own: Vec<(String, String)> = images
            .iter()
            .filter(|(t, _)| t == "beyond_the_paper")
            .cloned()
            .collect();
        s.push_str(&paper_coupled::render_report(sec, &own));
    }
    s
}

/// Writes the report folder: `report.md`, the figures (PNG and SVG) and `tables.md`.
pub fn write_report(rep: &PaperReport, dir: &Path) -> Result<Vec<String>, CliError> {
    create_dir(dir)?;
    let mut files = vec![];
    let mut images = vec![];
    for (name, fig) in figures(rep) {
        let written = fig.write(dir, &name)?;
        images.push((name.clone(), format!("{name}.png")));
        files.extend(written);
    }
    write_atomic(&dir.join("tables.md"), render_tables(rep, true).as_bytes())?;
    files.push("tables.md".into());
    write_atomic(
        &dir.join("report.md"),
        render_report(rep, &images).as_bytes(),
    )?;
    files.push("report.md".into());
    Ok(files)
}

/// `vbi paper`.
pub fn execute(args: &PaperArgs) -> Result<(), CliError> {
    let model = Model::load(&args.model)?;
    let rep = compute(
        &model,
        PaperOptions {
            samples: args.samples,
            seed: args.seed,
            modes: args.modes,
            figures: true,
            rough: (!args.skip_rough).then_some(RoughPaperOptions {
                samples: args.rough_samples,
                road_seed: args.road_seed,
                harmonics: args.harmonics,
            }),
            coupled: (!args.skip_coupled).then_some(CoupledPaperOptions {
                samples: args.samples,
                rough_samples: args.rough_samples,
                seed: args.seed,
                modes: args.modes,
                harmonics: args.harmonics,
                figures: true,
            }),
        },
        true,
    )?;
    let files = uninterrupted(|| write_report(&rep, &args.out))?;
    print!("{}", render_tables(&rep, true));
    print!("{}", super::paper_pce::render(&rep, &rep.chaos));
    println!("wrote {}: {}", args.out.display(), files.join(", "));
    Ok(())
}
