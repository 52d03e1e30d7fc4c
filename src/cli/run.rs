//! `vbi run`: every moment method and Monte Carlo on one scenario; the table, JSON, CSV and
//! plots.

use std::path::Path;

use serde_json::{json, Value};
use vbi_core::analysis::{
    finite_difference, first_order, monte_carlo, random_road_first_order, random_road_monte_carlo,
    second_order, Estimate, McEstimate, Order, ParamSetting, RoughOptions, FD_STEP,
};
use vbi_core::stats::Design;

use super::fmt::{self, pct, rel, sci, table};
use super::output::{create_dir, write_atomic};
use super::plot::{Figure, Panel, Series, Style};
use super::progress::Progress;
use super::{mean_of, CliError, Format, PhasesArg, RoughRoad, RunArgs, Setup};

/// The parts of the first-order SD over a rough road with random phases
/// ([`vbi_core::analysis::RoughEstimate`]): the total variance is the sum of their squares.
#[derive(Clone, Debug, PartialEq)]
pub struct SdParts {
    /// The SD from the road's phases alone, at the mean parameters.
    pub phase: Vec<f64>,
    /// The SD from the parameters on a smooth road.
    pub parameters: Vec<f64>,
    /// The roughness-sensitivity SD, with `--sensitivity`.
    pub sensitivity: Option<Vec<f64>>,
}

/// Everything `vbi run` computed.
#[derive(Clone, Debug)]
pub struct RunReport {
    /// The model's name.
    pub model: String,
    /// The model file.
    pub model_file: String,
    /// Position along the span.
    pub x: f64,
    /// Mean of the speed parameter `v`, if the model has one.
    pub v: Option<f64>,
    /// Number of modes.
    pub modes: u32,
    /// Evaluation times.
    pub times: Vec<f64>,
    /// Indices into `times` of the table's times.
    pub table_idx: Vec<usize>,
    /// Whether the times were given explicitly.
    pub explicit_times: bool,
    /// The random parameters.
    pub random: Vec<ParamSetting>,
    /// Correlations `(a, b, r)` by name.
    pub correlations: Vec<(String, String, f64)>,
    /// The rough road, `None` for a smooth one.
    pub road: Option<RoughRoad>,
    /// First order (generated gradient); over parameters and phases with random phases.
    pub first: Estimate,
    /// The parts of the first-order SD (random phases only).
    pub parts: Option<SdParts>,
    /// Second order (generated gradient and Hessian); not with random phases.
    pub second: Option<Estimate>,
    /// First order with finite differences; not with random phases.
    pub fd_first: Option<Estimate>,
    /// Second order with finite differences; not with random phases.
    pub fd_second: Option<Estimate>,
    /// Monte Carlo, unless `--samples 0` (over parameters and phases with random phases).
    pub mc: Option<McEstimate>,
}

impl RunReport {
    /// Whether the road is rough with random phases.
    pub fn random_phases(&self) -> bool {
        self.road
            .as_ref()
            .is_some_and(|r| r.phases == PhasesArg::Random)
    }
}

/// Runs every method on the resolved setup. `progress` shows a bar for Monte Carlo (on a
/// terminal, after a second).
pub fn compute_setup(s: &Setup, progress: bool) -> Result<RunReport, CliError> {
    let k = s.model.kernels();
    let (sc, grid) = (&s.scenario, &s.grid);
    let random_road = s.road.as_ref().filter(|r| r.phases == PhasesArg::Random);
    let (first, parts, second, fd_first, fd_second) = match random_road {
        Some(r) => {
            let e = random_road_first_order(
                k,
                sc,
                grid,
                &r.road,
                RoughOptions {
                    sensitivity: r.sensitivity,
                },
            )?;
            let parts = SdParts {
                phase: e.phase_sd,
                parameters: e.param_sd,
                sensitivity: e.sensitivity_sd,
            };
            (e.estimate, Some(parts), None, None, None)
        }
        None => (
            first_order(k, sc, grid)?,
            None,
            Some(second_order(k, sc, grid)?),
            Some(finite_difference(k, sc, grid, Order::Gradient)?),
            Some(finite_difference(k, sc, grid, Order::Hessian)?),
        ),
    };
    let mc = if s.mc.samples == 0 {
        None
    } else {
        let bar = progress.then(|| Progress::new(s.mc.samples, "Monte Carlo"));
        let update = |n: usize| {
            if let Some(b) = &bar {
                b.update(n);
            }
        };
        let r = match random_road {
            Some(road) => random_road_monte_carlo(k, sc, grid, &road.road, s.mc, Some(&update)),
            None => monte_carlo(k, sc, grid, s.mc, Some(&update)),
        };
        if let Some(b) = &bar {
            b.finish();
        }
        Some(r?)
    };
    let plan = k.plan();
    Ok(RunReport {
        model: plan.name.to_string(),
        model_file: plan.file.to_string(),
        x: grid.x,
        v: mean_of(sc, "v"),
        modes: grid.modes,
        times: grid.times.clone(),
        table_idx: s.table_idx.clone(),
        explicit_times: s.explicit_times,
        random: sc.params.iter().filter(|p| p.random).cloned().collect(),
        correlations: sc
            .correlations
            .iter()
            .map(|c| {
                (
                    sc.params[c.a].name.clone(),
                    sc.params[c.b].name.clone(),
                    c.r,
                )
            })
            .collect(),
        road: s.road.clone(),
        first,
        parts,
        second,
        fd_first,
        fd_second,
        mc,
    })
}

/// Resolves the options and runs every method.
pub fn compute(args: &RunArgs, progress: bool) -> Result<RunReport, CliError> {
    compute_setup(&Setup::resolve(args)?, progress)
}

fn design_name(d: Design) -> &'static str {
    match d {
        Design::Plain => "plain",
        Design::LatinHypercube => "lhs",
    }
}

/// The largest `|a - b|` over all times, relative to the largest `|scale|`.
fn max_rel_diff(a: &[f64], b: &[f64], scale: &[f64]) -> f64 {
    let s = scale.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let d = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    if s > 0.0 {
        d / s
    } else {
        d
    }
}

/// The human-readable report. Without `timings` it is deterministic (the snapshot tests use
/// that).
pub fn render_table(r: &RunReport, timings: bool) -> String {
    let mut out = String::new();
    let n = r.times.len();
    let span = match (r.times.first(), r.times.last()) {
        (Some(a), Some(b)) if !r.explicit_times => format!(" from {a} to {b} s"),
        _ => String::new(),
    };
    let v = r.v.map(|v| format!(", v = {v} m/s")).unwrap_or_default();
    out.push_str(&format!(
        "model {} ({}): W at x = {} m{v}, {} modes, {n} time point{}{span}\n",
        r.model,
        r.model_file,
        r.x,
        r.modes,
        if n == 1 { "" } else { "s" }
    ));
    if let Some(road) = &r.road {
        out.push_str(&road.describe());
        out.push('\n');
    }
    let corr = if r.correlations.is_empty() {
        "independent".to_string()
    } else {
        let c: Vec<String> = r
            .correlations
            .iter()
            .map(|(a, b, x)| format!("r({a}, {b}) = {x}"))
            .collect();
        c.join(", ")
    };
    out.push_str(&format!(
        "random parameters ({}, {corr}):\n",
        r.random.len()
    ));
    let rows: Vec<Vec<String>> = r
        .random
        .iter()
        .map(|p| {
            vec![
                format!("  {}", p.name),
                format!("mean {} {}", fmt::num(p.mean), p.unit),
                format!("sd {}", fmt::num(p.sd())),
                format!("COV {}", fmt::sig(p.cov())),
                p.dist.as_str().to_string(),
            ]
        })
        .collect();
    out.push_str(&fmt::table_left(&rows));
    match &r.mc {
        Some(mc) => out.push_str(&format!(
            "Monte Carlo: {} samples ({} design, seed {}), {} accepted, {} rejected\n",
            mc.options.samples,
            design_name(mc.options.design),
            mc.options.seed,
            mc.accepted,
            mc.rejected
        )),
        None => out.push_str("Monte Carlo: skipped (--samples 0)\n"),
    }
    if let Some(mc) = &r.mc {
        for (i, reason) in mc.rejections.iter().take(3) {
            out.push_str(&format!("  rejected sample {i}: {reason}\n"));
        }
    }
    out.push('\n');

    let idx = &r.table_idx;
    let head = |what: &str| {
        let mut h = vec![what.to_string()];
        for (k, &i) in idx.iter().enumerate() {
            let t = fmt::sig(r.times[i]).trim_end_matches('0').to_string();
            let t = t.trim_end_matches('.');
            h.push(if k == 0 {
                format!("t = {t} s")
            } else {
                format!("{t} s")
            });
        }
        h
    };
    let row = |label: &str, f: &dyn Fn(usize) -> String| {
        let mut v = vec![format!("  {label}")];
        v.extend(idx.iter().map(|&i| f(i)));
        v
    };
    // outside Monte Carlo's CI, beyond rounding (a deterministic output has a zero-width CI)
    let out_mean = |e: &Estimate, m: &McEstimate, i: usize| {
        (e.mean[i] - m.estimate.mean[i]).abs() > m.mean_ci95[i] + 1e-12 * m.estimate.mean[i].abs()
    };
    let out_sd = |e: &Estimate, m: &McEstimate, i: usize| {
        let (lo, hi) = m.sd_ci95[i];
        let tol = 1e-12 * m.estimate.sd[i].abs().max(e.sd[i].abs());
        e.sd[i] < lo - tol || e.sd[i] > hi + tol
    };
    let mut rows = vec![head("mean of W [m]")];
    rows.push(row("first order", &|i| sci(r.first.mean[i])));
    if let Some(second) = &r.second {
        rows.push(row("second order", &|i| sci(second.mean[i])));
    }
    let mut outside = false;
    let mut vs_mc = vec![("first order vs MC", &r.first)];
    if let Some(second) = &r.second {
        vs_mc.push(("second order vs MC", second));
    }
    if let Some(mc) = &r.mc {
        let m = &mc.estimate;
        rows.push(row("Monte Carlo", &|i| sci(m.mean[i])));
        rows.push(row("MC 95% CI +-", &|i| sci(mc.mean_ci95[i])));
        for &(label, e) in &vs_mc {
            rows.push(row(label, &|i| {
                let mark = if out_mean(e, mc, i) { "*" } else { " " };
                format!("{}{mark}", pct(rel(e.mean[i], m.mean[i])))
            }));
            outside |= idx.iter().any(|&i| out_mean(e, mc, i));
        }
        rows.push(row("MC CI (relative) +-", &|i| {
            format!("{} ", pct(rel(m.mean[i] + mc.mean_ci95[i], m.mean[i])))
        }));
    }
    rows.push(vec![]);
    rows.push(head("SD of W [m]"));
    rows.push(row("first order", &|i| sci(r.first.sd[i])));
    if let Some(parts) = &r.parts {
        rows.push(row("  part: road phases", &|i| sci(parts.phase[i])));
        rows.push(row("  part: parameters", &|i| sci(parts.parameters[i])));
        if let Some(s) = &parts.sensitivity {
            rows.push(row("  part: sensitivity", &|i| sci(s[i])));
        }
    }
    if let Some(second) = &r.second {
        rows.push(row("second order", &|i| sci(second.sd[i])));
    }
    if let Some(mc) = &r.mc {
        let m = &mc.estimate;
        rows.push(row("Monte Carlo", &|i| sci(m.sd[i])));
        rows.push(row("MC 95% CI low", &|i| sci(mc.sd_ci95[i].0)));
        rows.push(row("MC 95% CI high", &|i| sci(mc.sd_ci95[i].1)));
        for &(label, e) in &vs_mc {
            rows.push(row(label, &|i| {
                let mark = if out_sd(e, mc, i) { "*" } else { " " };
                format!("{}{mark}", pct(rel(e.sd[i], m.sd[i])))
            }));
            outside |= idx.iter().any(|&i| out_sd(e, mc, i));
        }
        rows.push(row("MC CI (relative)", &|i| {
            format!(
                "{}/+{} ",
                pct(rel(mc.sd_ci95[i].0, m.sd[i])),
                pct(rel(mc.sd_ci95[i].1, m.sd[i]))
            )
        }));
    }
    if !r.random.is_empty() {
        rows.push(vec![]);
        rows.push(head(if r.parts.is_some() {
            "first-order SD by parameter, smooth-road part [m]"
        } else {
            "first-order SD by parameter [m]"
        }));
        for (p, s) in r.random.iter().zip(&r.first.sd_by_parameter) {
            rows.push(row(&p.name, &|i| sci(s[i])));
        }
    }
    out.push_str(&table(&rows));
    if outside {
        out.push_str("* outside Monte Carlo's 95% confidence interval\n");
    }
    if let Some(parts) = &r.parts {
        out.push_str(&format!(
            "first-order variance = (road phases)^2 + (parameters)^2{}\n\
             first-order mean = W at the mean parameters on a smooth road (the phases average out)\n",
            if parts.sensitivity.is_some() {
                " + (sensitivity)^2"
            } else {
                "\n  (the roughness-sensitivity term, the parameter variance of the roughness response, \
                 needs --sensitivity)"
            }
        ));
    }
    match (&r.second, &r.fd_first, &r.fd_second) {
        (Some(second), Some(fd_first), Some(fd_second)) => out.push_str(&format!(
            "\nfinite differences (relative step {}) vs generated derivatives, largest difference over \
             all times relative to the largest SD:\n  first order: mean {}, SD {}; second order: mean {}, SD {}\n",
            FD_STEP,
            sci(max_rel_diff(&fd_first.mean, &r.first.mean, &r.first.sd)),
            sci(max_rel_diff(&fd_first.sd, &r.first.sd, &r.first.sd)),
            sci(max_rel_diff(&fd_second.mean, &second.mean, &second.sd)),
            sci(max_rel_diff(&fd_second.sd, &second.sd, &second.sd)),
        )),
        _ => out.push_str(
            "\nsecond order and finite differences: not available with random phases (--phases fixed \
             gives every method on one road realisation)\n",
        ),
    }
    if timings {
        let mut t = format!("\ntiming: first order {}", fmt::duration(r.first.wall));
        if let (Some(second), Some(fd_first), Some(fd_second)) =
            (&r.second, &r.fd_first, &r.fd_second)
        {
            t.push_str(&format!(
                ", second order {}, finite differences {} + {}",
                fmt::duration(second.wall),
                fmt::duration(fd_first.wall),
                fmt::duration(fd_second.wall),
            ));
        }
        if let Some(mc) = &r.mc {
            let ratio = mc.estimate.wall.as_secs_f64() / r.first.wall.as_secs_f64().max(1e-9);
            t.push_str(&format!(
                ", Monte Carlo {} ({} x first order)",
                fmt::duration(mc.estimate.wall),
                fmt::sig(ratio)
            ));
        }
        out.push_str(&t);
        out.push('\n');
    }
    out
}

fn rel_all(a: &[f64], b: &[f64]) -> Vec<Option<f64>> {
    a.iter().zip(b).map(|(&x, &y)| rel(x, y)).collect()
}

/// The JSON report (documented in `docs/cli.md`). NaN and infinities become `null`.
pub fn to_json(r: &RunReport) -> Value {
    let mc = r.mc.as_ref();
    let by: serde_json::Map<String, Value> = r
        .random
        .iter()
        .zip(&r.first.sd_by_parameter)
        .map(|(p, s)| (p.name.clone(), json!(s)))
        .collect();
    fn opt(e: &Option<Estimate>, f: fn(&Estimate) -> &Vec<f64>) -> Option<&Vec<f64>> {
        e.as_ref().map(f)
    }
    fn mean(e: &Estimate) -> &Vec<f64> {
        &e.mean
    }
    fn sd(e: &Estimate) -> &Vec<f64> {
        &e.sd
    }
    let road = match &r.road {
        None => json!({ "kind": "smooth" }),
        Some(road) => json!({
            "kind": "rough",
            "a_r": road.a_r(),
            "class": road.class().map(|c| c.to_string()),
            "harmonics": road.road.synthesis.n_harmonics,
            "l_c": road.road.synthesis.l_c,
            "phases": road.phases.as_str(),
            "seed": (road.phases == PhasesArg::Fixed).then_some(road.seed),
            "sensitivity": road.sensitivity,
        }),
    };
    json!({
        "model": r.model,
        "model_file": r.model_file,
        "x": r.x,
        "v": r.v,
        "modes": r.modes,
        "road": road,
        "t": r.times,
        "table_times": r.table_idx.iter().map(|&i| r.times[i]).collect::<Vec<_>>(),
        "random": r.random.iter().map(|p| json!({
            "name": p.name, "unit": p.unit, "mean": p.mean, "sd": p.sd(), "cov": p.cov(),
            "dist": p.dist.as_str(),
        })).collect::<Vec<_>>(),
        "correlations": r.correlations.iter().map(|(a, b, x)| json!({"between": [a, b], "r": x}))
            .collect::<Vec<_>>(),
        "mean": {
            "first_order": r.first.mean,
            "second_order": opt(&r.second, mean),
            "fd_first_order": opt(&r.fd_first, mean),
            "fd_second_order": opt(&r.fd_second, mean),
            "mc": mc.map(|m| &m.estimate.mean),
        },
        "sd": {
            "first_order": r.first.sd,
            "second_order": opt(&r.second, sd),
            "fd_first_order": opt(&r.fd_first, sd),
            "fd_second_order": opt(&r.fd_second, sd),
            "mc": mc.map(|m| &m.estimate.sd),
        },
        "sd_parts": r.parts.as_ref().map(|p| json!({
            "phase": p.phase,
            "parameters": p.parameters,
            "sensitivity": p.sensitivity,
        })),
        "sd_by_parameter": by,
        "mc": mc.map(|m| json!({
            "samples": m.options.samples,
            "seed": m.options.seed,
            "design": design_name(m.options.design),
            "accepted": m.accepted,
            "rejected": m.rejected,
            "rejections": m.rejections.iter().map(|(i, why)| json!({"sample": i, "reason": why}))
                .collect::<Vec<_>>(),
            "mean_ci95": m.mean_ci95,
            "sd_ci95": m.sd_ci95.iter().map(|&(a, b)| [a, b]).collect::<Vec<_>>(),
        })),
        "rel_error_vs_mc": mc.map(|m| json!({
            "mean": {
                "first_order": rel_all(&r.first.mean, &m.estimate.mean),
                "second_order": r.second.as_ref().map(|e| rel_all(&e.mean, &m.estimate.mean)),
            },
            "sd": {
                "first_order": rel_all(&r.first.sd, &m.estimate.sd),
                "second_order": r.second.as_ref().map(|e| rel_all(&e.sd, &m.estimate.sd)),
            },
        })),
        "timing_ms": {
            "first_order": fmt::ms(r.first.wall),
            "second_order": r.second.as_ref().map(|e| fmt::ms(e.wall)),
            "finite_difference": r.fd_first.as_ref().zip(r.fd_second.as_ref())
                .map(|(a, b)| fmt::ms(a.wall) + fmt::ms(b.wall)),
            "mc": mc.map(|m| fmt::ms(m.estimate.wall)),
        },
    })
}

/// The time histories as CSV, one row per time (columns documented in `docs/cli.md`); Monte
/// Carlo columns are empty with `--samples 0`.
pub fn to_csv(r: &RunReport) -> String {
    let mut head = vec![
        "t".to_string(),
        "mean_first_order".into(),
        "mean_second_order".into(),
        "mean_fd_first_order".into(),
        "mean_fd_second_order".into(),
        "mean_mc".into(),
        "mean_mc_ci95".into(),
        "sd_first_order".into(),
        "sd_second_order".into(),
        "sd_fd_first_order".into(),
        "sd_fd_second_order".into(),
        "sd_mc".into(),
        "sd_mc_ci95_low".into(),
        "sd_mc_ci95_high".into(),
    ];
    head.extend(
        r.random
            .iter()
            .map(|p| format!("sd_first_order_{}", p.name)),
    );
    if let Some(parts) = &r.parts {
        head.extend(["sd_phase".to_string(), "sd_parameters".into()]);
        if parts.sensitivity.is_some() {
            head.push("sd_sensitivity".into());
        }
    }
    let mut out = head.join(",");
    out.push('\n');
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v:e}")
        } else {
            String::new()
        }
    };
    let cell = |e: &Option<Estimate>, f: fn(&Estimate, usize) -> f64, i: usize| {
        e.as_ref().map_or_else(String::new, |e| num(f(e, i)))
    };
    let mean = |e: &Estimate, i: usize| e.mean[i];
    let sd = |e: &Estimate, i: usize| e.sd[i];
    for (i, t) in r.times.iter().enumerate() {
        let mut row = vec![
            format!("{t}"),
            num(r.first.mean[i]),
            cell(&r.second, mean, i),
            cell(&r.fd_first, mean, i),
            cell(&r.fd_second, mean, i),
        ];
        let sds = [
            num(r.first.sd[i]),
            cell(&r.second, sd, i),
            cell(&r.fd_first, sd, i),
            cell(&r.fd_second, sd, i),
        ];
        match &r.mc {
            Some(m) => {
                row.extend([num(m.estimate.mean[i]), num(m.mean_ci95[i])]);
                row.extend(sds);
                row.extend([
                    num(m.estimate.sd[i]),
                    num(m.sd_ci95[i].0),
                    num(m.sd_ci95[i].1),
                ]);
            }
            None => {
                row.extend([String::new(), String::new()]);
                row.extend(sds);
                row.extend([String::new(), String::new(), String::new()]);
            }
        }
        row.extend(r.first.sd_by_parameter.iter().map(|s| num(s[i])));
        if let Some(parts) = &r.parts {
            row.extend([num(parts.phase[i]), num(parts.parameters[i])]);
            if let Some(s) = &parts.sensitivity {
                row.push(num(s[i]));
            }
        }
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// The two figures: mean +- SD bands and SDs by method; SD contribution per parameter.
pub fn figures(r: &RunReport) -> Vec<(String, Figure)> {
    let t = &r.times;
    let plus = |m: &[f64], s: &[f64], k: f64| -> Vec<f64> {
        m.iter().zip(s).map(|(a, b)| a + k * b).collect()
    };
    let mut bands = Panel {
        title: format!("mean +- SD of W at x = {} m", r.x),
        x_label: "t [s]".into(),
        y_label: "W [m]".into(),
        series: vec![],
    };
    let mut sds = Panel {
        title: "standard deviation of W".into(),
        x_label: "t [s]".into(),
        y_label: "SD [m]".into(),
        series: vec![],
    };
    let mut methods: Vec<(&str, &Estimate, usize)> = vec![("first order", &r.first, 0)];
    if let Some(second) = &r.second {
        methods.push(("second order", second, 1));
    }
    if let Some(mc) = &r.mc {
        methods.push(("Monte Carlo", &mc.estimate, 2));
    }
    for &(label, e, c) in &methods {
        bands.series.push(Series {
            label: format!("{label} +- SD"),
            color: c,
            style: Style::Band(plus(&e.mean, &e.sd, 1.0)),
            x: t.clone(),
            y: plus(&e.mean, &e.sd, -1.0),
        });
    }
    for &(label, e, c) in &methods {
        let style = if c == 1 { Style::Dashed } else { Style::Line };
        bands.series.push(Series {
            label: format!("{label} mean"),
            color: c,
            style: style.clone(),
            x: t.clone(),
            y: e.mean.clone(),
        });
        sds.series.push(Series {
            label: label.into(),
            color: c,
            style,
            x: t.clone(),
            y: e.sd.clone(),
        });
    }
    if let Some(mc) = &r.mc {
        sds.series.insert(
            0,
            Series {
                label: "Monte Carlo 95% CI".into(),
                color: 2,
                style: Style::Band(mc.sd_ci95.iter().map(|c| c.1).collect()),
                x: t.clone(),
                y: mc.sd_ci95.iter().map(|c| c.0).collect(),
            },
        );
    }
    if let Some(parts) = &r.parts {
        let mut extra = vec![
            ("first order: road phases", &parts.phase, 3),
            ("first order: parameters", &parts.parameters, 4),
        ];
        if let Some(s) = &parts.sensitivity {
            extra.push(("first order: sensitivity", s, 5));
        }
        for (label, y, c) in extra {
            sds.series.push(Series {
                label: label.into(),
                color: c,
                style: Style::Dashed,
                x: t.clone(),
                y: y.clone(),
            });
        }
    }
    let mut contrib = Panel {
        title: "first-order SD contribution of each random parameter".into(),
        x_label: "t [s]".into(),
        y_label: "SD [m]".into(),
        series: vec![Series {
            label: "all (first order)".into(),
            color: 7,
            style: Style::Dashed,
            x: t.clone(),
            y: r.first.sd.clone(),
        }],
    };
    for (k, (p, s)) in r.random.iter().zip(&r.first.sd_by_parameter).enumerate() {
        contrib.series.push(Series {
            label: p.name.clone(),
            color: k,
            style: Style::Line,
            x: t.clone(),
            y: s.clone(),
        });
    }
    vec![
        (
            "moments".into(),
            Figure {
                panels: vec![bands, sds],
                cols: 1,
                panel_size: (1000, 450),
            },
        ),
        (
            "sd_by_parameter".into(),
            Figure {
                panels: vec![contrib],
                cols: 1,
                panel_size: (1000, 500),
            },
        ),
    ]
}

/// Writes `history.csv`, `summary.json`, `table.txt` and the figures into `dir`; returns the
/// file names.
pub fn write_files(r: &RunReport, dir: &Path) -> Result<Vec<String>, CliError> {
    create_dir(dir)?;
    let mut files = vec![];
    write_atomic(&dir.join("history.csv"), to_csv(r).as_bytes())?;
    files.push("history.csv".to_string());
    let json = serde_json::to_string_pretty(&to_json(r))
        .map_err(|e| CliError::Failure(format!("cannot encode JSON: {e}")))?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    files.push("summary.json".into());
    write_atomic(&dir.join("table.txt"), render_table(r, true).as_bytes())?;
    files.push("table.txt".into());
    for (name, fig) in figures(r) {
        files.extend(fig.write(dir, &name)?);
    }
    Ok(files)
}

/// `vbi run`.
pub fn execute(args: &RunArgs) -> Result<(), CliError> {
    let report = compute(args, true)?;
    let files = write_files(&report, &args.out)?;
    match args.format {
        Format::Table => {
            print!("{}", render_table(&report, true));
            println!("wrote {}: {}", args.out.display(), files.join(", "));
        }
        Format::Json => {
            let s = serde_json::to_string_pretty(&to_json(&report))
                .map_err(|e| CliError::Failure(format!("cannot encode JSON: {e}")))?;
            println!("{s}");
        }
        Format::Csv => print!("{}", to_csv(&report)),
    }
    Ok(())
}
