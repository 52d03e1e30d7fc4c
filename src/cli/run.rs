//! `vbi run`: every moment method and Monte Carlo on one scenario; the table, JSON, CSV and
//! plots.

use std::path::Path;

use vbi_core::analysis::reliability::{Reliability, Verdicts};
use vbi_core::analysis::sobol::{SobolIndices, INTERACTION_TOLERANCE, NONLINEARITY_TOLERANCE};
use vbi_core::analysis::{design_name, Estimate, McEstimate, Phases, RoughRoad, Spectrum, FD_STEP};

use super::fmt::{self, pct, rel, sci, table};
use super::output::{create_dir, lock_dir, uninterrupted, write_atomic};
use super::plot::{Figure, Panel, Series, Style};
use super::progress::with_stages;
use super::{CliError, Format, Model, RunArgs};

/// Everything `vbi run` computed: the study's report.
pub type RunReport = vbi_core::analysis::StudyReport;

/// Resolves the options into a study (the model chosen by `--model` or the road) and runs
/// it. `progress` shows a bar for the running method, its modes or Monte Carlo samples (on a
/// terminal, after a second).
pub fn compute(args: &RunArgs, progress: bool) -> Result<RunReport, CliError> {
    let spec = args.study_spec()?;
    let model = load_for_quantity(args, &spec)?;
    let study = spec.resolve(model.kernels())?;
    let study = match model.kernels().coupled() {
        Some(_) if study.peak => {
            study.with_static_model(super::peak::moving_force_of(model.kernels()))
        }
        _ => study,
    };
    Ok(with_stages(progress, |p| study.run(p))?)
}

/// The model of `--model` or the vehicle and road, with the kernels of the study's quantity
/// (`--quantity`, or the scenario's `[run] quantity`: [`with_quantity`]).
pub(super) fn load_for_quantity(
    args: &RunArgs,
    spec: &vbi_core::StudySpec,
) -> Result<Model, CliError> {
    let model = Model::load_for(&args.model, spec.vehicle()?, spec.road_settings()?.kind())?;
    let quantity = spec.quantity()?;
    let label = match (&spec.quantity, &args.scenario) {
        (None, Some(path)) => format!(
            "{}: [run] quantity = \"{}\"",
            path.display(),
            quantity.name()
        ),
        _ => format!("--quantity {}", quantity.name()),
    };
    with_quantity(model, &args.model, quantity, &label)
}

/// The kernels of the quantity's response (`--quantity acceleration`: the response `A`),
/// compiled at run time from the model file: a closed-form model's, or a coupled model's system
/// with that response (its built-in kernels hold the responses not derived by `d`); the
/// displacement unchanged.
fn with_quantity(
    model: Model,
    args: &super::ModelArgs,
    quantity: vbi_core::analysis::Quantity,
    label: &str,
) -> Result<Model, CliError> {
    let has = |k: &dyn vbi_core::Kernels| match k.coupled() {
        Some(sys) => sys
            .system()
            .responses
            .iter()
            .any(|r| r == quantity.response()),
        None => k.response() == Some(quantity.response()),
    };
    if quantity == vbi_core::analysis::Quantity::Displacement || has(model.kernels()) {
        return Ok(model);
    }
    let (src, file) = match (&model, &args.model) {
        (Model::Builtin(b), _) => (b.source.to_string(), b.kernels.plan().file.to_string()),
        (Model::Runtime(_), Some(path)) => (
            super::read_input(path, "the model file", "--model")?,
            path.display().to_string(),
        ),
        (Model::Runtime(_), None) => return Ok(model),
    };
    vbi_core::Engine::from_source_response(&src, &file, Some(quantity.response()))
        .map(|e| Model::Runtime(Box::new(e)))
        .map_err(|e| CliError::Input(format!("{label}: {}", super::engine_message(&e))))
}

/// One line describing a rough road, e.g. `rough road: A_r = 2e-6 m^3/rad (the paper's), 240
/// harmonics (wavelengths 80 m down to 0.333 m), random phases`.
pub fn describe_road(road: &RoughRoad) -> String {
    let spectrum = match road.spectrum {
        Spectrum::Paper => format!("A_r = {} m^3/rad (the paper's)", fmt::num(road.a_r())),
        Spectrum::Coefficient(a) => format!("A_r = {} m^3/rad", fmt::num(a)),
        Spectrum::Class(c) => {
            format!("ISO 8608 class {c}, A_r = {} m^3/rad", fmt::num(road.a_r()))
        }
    };
    let s = &road.road.synthesis;
    let phases = match road.phases {
        Phases::Random => "random phases".to_string(),
        Phases::Fixed => format!("one realisation (phases fixed, road seed {})", road.seed),
    };
    format!(
        "rough road: {spectrum}, {} harmonics (wavelengths {} m down to {} m), {phases}",
        s.n_harmonics,
        fmt::sig(s.l_c),
        fmt::sig(std::f64::consts::TAU / s.w_max())
    )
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

/// The table's lines on the reliability check: the legend of the `!` marker, or that nothing is
/// flagged at the table's times, or why there is no check.
fn reliability_legend(rel: &Reliability, idx: &[usize]) -> String {
    let Some(check) = &rel.check else {
        return format!(
            "reliability check: not available ({})\n",
            rel.unavailable.as_deref().unwrap_or("no check")
        );
    };
    let what = format!(
        "its SD differs by more than {:.0}% from a dimension-reduction check ({} evaluations, no \
         Monte Carlo; docs/reliability.md)",
        rel.threshold * 100.0,
        check.evaluations
    );
    let flagged: Vec<&str> = [
        ("first order", rel.first_order.as_ref()),
        ("second order", rel.second_order.as_ref()),
    ]
    .into_iter()
    .filter(|(_, v)| v.is_some_and(|v| v.any_at(idx)))
    .map(|(name, _)| name)
    .collect();
    if flagged.is_empty() {
        format!("reliability: no Taylor SD flagged at these times (a flag '!' means {what})\n")
    } else {
        format!("! flagged as unreliable ({}): {what}\n", flagged.join(", "))
    }
}

/// What the chaos's own error estimate is, by design.
fn pce_error_name(c: &vbi_core::analysis::pce::PceEstimate) -> &'static str {
    use vbi_core::analysis::pce::Design;
    match c.options.design {
        Design::Tensor => "the variance share its Gauss nodes leave unresolved",
        Design::Smolyak => "none",
        Design::Lhs | Design::Sobol => "the leave-one-out error at that time",
    }
}

/// The table's line on the chaos: degree, design, evaluations, terms, LOO error.
fn describe_pce(c: &vbi_core::analysis::pce::PceEstimate) -> String {
    let o = &c.options;
    if o.design == vbi_core::analysis::pce::Design::Tensor {
        let counts: Vec<String> = c.counts.iter().map(ToString::to_string).collect();
        return format!(
            "polynomial chaos: tensor design, Gauss nodes per random parameter {} (chosen by \
             each input's convergence), {} model evaluations ({} terms)\n",
            counts.join(" x "),
            c.evaluations,
            c.terms
        );
    }
    let loo = c
        .loo_error
        .map(|e| format!(", leave-one-out error {}", sci(e)))
        .unwrap_or_default();
    format!(
        "polynomial chaos: degree {}, {} design{}, {} model evaluations{} ({} terms{loo})\n",
        o.degree,
        o.design.name(),
        if o.gradient {
            ", gradient-enhanced"
        } else {
            ""
        },
        c.evaluations,
        if o.gradient { " with gradients" } else { "" },
        c.terms
    )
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
        "model {} ({}): {} at x = {} m{v}, {} modes, {n} time point{}{span}\n",
        r.model,
        r.model_file,
        r.quantity(),
        r.x,
        r.modes,
        if n == 1 { "" } else { "s" }
    ));
    if let Some(c) = &r.coupled {
        out.push_str(&format!(
            "coupled vehicle: {}, largest step {} s; first and second order by forward sensitivities\n",
            c.integrator,
            fmt::num(c.step)
        ));
    }
    if let Some(road) = &r.road {
        out.push_str(&describe_road(road));
        out.push('\n');
    }
    let corr = if r.correlations.is_empty() {
        "independent".to_string()
    } else {
        let c: Vec<String> = r
            .correlations
            .iter()
            .map(|c| format!("r({}, {}) = {}", c.between[0], c.between[1], c.r))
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
        None => out.push_str(&format!(
            "Monte Carlo: skipped ({})\n",
            r.mc_skipped.as_deref().unwrap_or("--samples 0")
        )),
    }
    if let Some(mc) = &r.mc {
        for (i, reason) in mc.rejections.iter().take(3) {
            out.push_str(&format!("  rejected sample {i}: {reason}\n"));
        }
    }
    if let Some(c) = &r.pce {
        out.push_str(&describe_pce(c));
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
    let mut rows = vec![head(&format!(
        "mean of {}{}",
        r.quantity(),
        r.unit_suffix()
    ))];
    rows.push(row("first order", &|i| sci(r.first.mean[i])));
    if let Some(second) = &r.second {
        rows.push(row("second order", &|i| sci(second.mean[i])));
    }
    if let Some(c) = &r.pce {
        rows.push(row("chaos", &|i| sci(c.estimate.mean[i])));
    }
    let mut outside = false;
    let mut vs_mc = vec![("first order vs MC", &r.first)];
    if let Some(second) = &r.second {
        vs_mc.push(("second order vs MC", second));
    }
    if let Some(c) = &r.pce {
        vs_mc.push(("chaos vs MC", &c.estimate));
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
    rows.push(head(&format!("SD of {}{}", r.quantity(), r.unit_suffix())));
    // the reliability marker: '!' where a Taylor SD is flagged (docs/reliability.md)
    let verdicts = r.reliability.as_ref();
    let flag = |v: Option<&Verdicts>, i: usize| {
        if v.is_some_and(|v| v.flagged[i]) {
            "!"
        } else {
            " "
        }
    };
    let first_flags = verdicts.and_then(|x| x.first_order.as_ref());
    let second_flags = verdicts.and_then(|x| x.second_order.as_ref());
    rows.push(row("first order", &|i| {
        format!("{}{}", sci(r.first.sd[i]), flag(first_flags, i))
    }));
    if let Some(parts) = r.parts() {
        rows.push(row("  part: road phases", &|i| sci(parts.phase[i])));
        rows.push(row("  part: parameters", &|i| sci(parts.parameters[i])));
        if let Some(s) = &parts.sensitivity {
            rows.push(row("  part: sensitivity", &|i| sci(s[i])));
        }
    }
    if let Some(second) = &r.second {
        rows.push(row("second order", &|i| {
            format!("{}{}", sci(second.sd[i]), flag(second_flags, i))
        }));
    }
    if let Some(c) = &r.pce {
        rows.push(row("chaos", &|i| {
            let mark = if c.flagged.get(i).copied().unwrap_or(false) {
                "!"
            } else {
                " "
            };
            format!("{}{mark}", sci(c.estimate.sd[i]))
        }));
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
        // the unit of a --quantity (velocity: m/s), else as before
        let unit = if r.quantity.is_some() {
            r.unit_suffix()
        } else {
            " [m]"
        };
        rows.push(head(&if r.parts().is_some() {
            format!("first-order SD by parameter, smooth-road part{unit}")
        } else {
            format!("first-order SD by parameter{unit}")
        }));
        for (p, s) in r.random.iter().zip(&r.first.sd_by_parameter) {
            rows.push(row(&p.name, &|i| sci(s[i])));
        }
    }
    if let Some(c) = &r.pce {
        rows.push(vec![]);
        rows.push(head("chaos Sobol indices, first / total"));
        for (k, p) in r.random.iter().enumerate() {
            rows.push(row(&p.name, &|i| {
                format!("{:.3} / {:.3}", c.first[i][k], c.total[i][k])
            }));
        }
    }
    out.push_str(&table(&rows));
    if outside {
        out.push_str("* outside Monte Carlo's 95% confidence interval\n");
    }
    if let Some(v) = verdicts {
        out.push_str(&reliability_legend(v, idx));
    }
    if let Some(c) = &r.pce {
        if idx
            .iter()
            .any(|&i| c.flagged.get(i).copied().unwrap_or(false))
        {
            out.push_str(&format!(
                "! on the chaos: its own error estimate ({}) exceeds {} there: trust Monte Carlo \
                 there, or use --pce-design tensor (docs/pce.md)\n",
                pce_error_name(c),
                vbi_core::analysis::pce::ERROR_THRESHOLD
            ));
        }
    }
    if let Some(parts) = r.parts() {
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
    if let Some(s) = &r.sobol {
        out.push_str(&sobol_block(r, s));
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
        (Some(_), _, _) => out.push_str(
            "\nfinite differences: skipped (a finite-difference point is outside the model's \
             domain; see the warning)\n",
        ),
        _ => out.push_str(
            "\nsecond order and finite differences: not available with random phases (--phases fixed \
             gives every method on one road realisation)\n",
        ),
    }
    if let Some(peak) = &r.peak {
        out.push_str(&super::peak::render(peak, r));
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
        if let Some(c) = &r.pce {
            t.push_str(&format!(", chaos {}", fmt::duration(c.estimate.wall)));
        }
        if let Some(mc) = &r.mc {
            let ratio = mc.estimate.wall.as_secs_f64() / r.first.wall.as_secs_f64().max(1e-9);
            t.push_str(&format!(
                ", Monte Carlo {} ({} x first order)",
                fmt::duration(mc.estimate.wall),
                fmt::sig(ratio)
            ));
        }
        if let Some(s) = &r.sobol {
            t.push_str(&format!(", Sobol indices {}", fmt::duration(s.wall)));
        }
        out.push_str(&t);
        out.push('\n');
    }
    out
}

/// An index with 3 decimals, `-` where undefined.
fn index(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3}")
    } else {
        "-".into()
    }
}

/// `0.412 [0.398, 0.425]`, the index and its interval (if the time has one).
fn with_ci(v: f64, ci: Option<(f64, f64)>) -> String {
    match ci {
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() => {
            format!("{} [{}, {}]", index(v), index(lo), index(hi))
        }
        _ => index(v),
    }
}

/// The table's block of Sobol indices at the table's times: per input the first-order
/// importance factor, the Sobol first-order and total indices with their intervals; the sum of
/// the first-order indices; the markers where they disagree and their legend.
fn sobol_block(r: &RunReport, s: &SobolIndices) -> String {
    let idx = &r.table_idx;
    let mut out = format!(
        "\nSobol indices by Monte Carlo: N = {} base samples, {} evaluations ({} rows accepted, \
         {} rejected; seed {}), 95% bootstrap intervals ({} replicates)\n",
        s.options.base_samples,
        s.evaluations,
        s.accepted,
        s.rejected,
        s.options.seed,
        s.options.bootstrap
    );
    let time = |i: usize| {
        let t = fmt::sig(r.times[i]);
        let t = if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.')
        } else {
            t.as_str()
        };
        t.to_string()
    };
    let mut head = vec!["".to_string(), "".to_string()];
    for (k, &i) in idx.iter().enumerate() {
        let t = time(i);
        head.push(if k == 0 {
            format!("t = {t} s")
        } else {
            format!("{t} s")
        });
    }
    let mut rows = vec![head];
    let cmp = s.comparison.as_ref();
    let n_in = s.inputs.len();
    let chaos = r
        .pce
        .as_ref()
        .filter(|c| !s.correlated && c.first.iter().chain(&c.total).all(|v| v.len() == n_in));
    let (mut any_nonlinear, mut any_interactions) = (false, false);
    let mut notes: Vec<String> = vec![];
    for (a, name) in s.inputs.iter().enumerate() {
        if let Some(c) = cmp {
            let mut row = vec![format!("  {name}"), "first-order importance".to_string()];
            for &i in idx {
                let flagged = s
                    .ci_at(i)
                    .is_some_and(|k| c.nonlinear.get(k).is_some_and(|v| v[a]));
                any_nonlinear |= flagged;
                if flagged {
                    notes.push(format!(
                        "{name} at {} s: importance {} outside [{}, {}]",
                        time(i),
                        index(c.importance[i][a]),
                        index(s.first_ci95[s.ci_at(i).unwrap_or(0)][a].0),
                        index(s.first_ci95[s.ci_at(i).unwrap_or(0)][a].1)
                    ));
                }
                row.push(format!(
                    "{}{}",
                    index(c.importance[i][a]),
                    if flagged { "~" } else { " " }
                ));
            }
            rows.push(row);
        }
        for (what, values, cis) in [
            ("Sobol first", &s.first, &s.first_ci95),
            ("Sobol total", &s.total, &s.total_ci95),
        ] {
            let label = if cmp.is_none() && what == "Sobol first" {
                format!("  {name}")
            } else {
                String::new()
            };
            let mut row = vec![label, what.to_string()];
            for &i in idx {
                let ci = s.ci_at(i).map(|k| cis[k][a]);
                row.push(format!("{} ", with_ci(values[i][a], ci)));
            }
            rows.push(row);
        }
        // the chaos's indices (from its coefficients), where it ran on the same inputs
        if let Some(c) = chaos {
            for (what, values) in [("chaos first", &c.first), ("chaos total", &c.total)] {
                let mut row = vec![String::new(), what.to_string()];
                for &i in idx {
                    row.push(format!("{} ", index(values[i][a])));
                }
                rows.push(row);
            }
        }
    }
    let mut row = vec!["  sum of Sobol first".to_string(), String::new()];
    for &i in idx {
        let k = s.ci_at(i);
        let flagged = k.is_some_and(|k| cmp.is_some_and(|c| c.interactions[k]));
        any_interactions |= flagged;
        if flagged {
            notes.push(format!(
                "interactions at {} s: sum of first-order indices {}",
                time(i),
                with_ci(s.sum_first[i], k.map(|k| s.sum_first_ci95[k]))
            ));
        }
        row.push(format!(
            "{}{}",
            with_ci(s.sum_first[i], k.map(|k| s.sum_first_ci95[k])),
            if flagged { "&" } else { " " }
        ));
    }
    rows.push(row);
    out.push_str(&table(&rows));
    if s.inputs
        .iter()
        .any(|n| n == vbi_core::analysis::sobol::ROAD_GROUP)
    {
        out.push_str(
            "road: the road's random phases, all harmonics as one input (its importance is the \
             first-order phase share, Var_phi / Var)\n",
        );
    }
    if s.correlated {
        out.push_str(
            "correlated inputs: each index is of the parameter's part independent of the \
             parameters listed before it (Cholesky order); not compared with the first-order \
             importance factors (docs/sobol.md)\n",
        );
    }
    if any_nonlinear {
        out.push_str(&format!(
            "~ first-order importance more than {NONLINEARITY_TOLERANCE} outside the Sobol \
             first-order interval: the response is not linear in that input over its spread\n"
        ));
    }
    if any_interactions {
        out.push_str(&format!(
            "& the interval of the sum of first-order indices lies more than \
             {INTERACTION_TOLERANCE} below 1: inputs interact, which no first-order analysis sees\n"
        ));
    }
    if cmp.is_some() {
        if notes.is_empty() {
            out.push_str(
                "first-order importance and Sobol indices agree at these times (within the \
                 intervals)\n",
            );
        } else {
            out.push_str(&format!("disagreements: {}\n", notes.join("; ")));
        }
    }
    out
}

/// `sobol.csv`: per time, for each input its first-order importance factor (if compared), the
/// Sobol first-order and total indices with their intervals (empty at times without), and the
/// sum of the first-order indices (columns in `docs/cli.md`).
pub fn sobol_csv(r: &RunReport, s: &SobolIndices) -> String {
    let mut head = vec!["t".to_string()];
    for name in &s.inputs {
        if s.comparison.is_some() {
            head.push(format!("importance_{name}"));
        }
        for what in ["first", "total"] {
            head.extend([
                format!("{what}_{name}"),
                format!("{what}_{name}_ci95_low"),
                format!("{what}_{name}_ci95_high"),
            ]);
        }
        if s.comparison.is_some() {
            head.push(format!("nonlinear_{name}"));
        }
    }
    head.extend(["sum_first", "sum_first_ci95_low", "sum_first_ci95_high"].map(String::from));
    if s.comparison.is_some() {
        head.push("interactions".into());
    }
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v:e}")
        } else {
            String::new()
        }
    };
    let pair = |ci: Option<(f64, f64)>| match ci {
        Some((lo, hi)) => [num(lo), num(hi)],
        None => [String::new(), String::new()],
    };
    let flag = |f: Option<bool>| match f {
        Some(true) => "1".to_string(),
        Some(false) => "0".to_string(),
        None => String::new(),
    };
    let mut out = head.join(",");
    out.push('\n');
    for (i, t) in r.times.iter().enumerate() {
        let k = s.ci_at(i);
        let mut row = vec![format!("{t}")];
        for a in 0..s.inputs.len() {
            if let Some(c) = &s.comparison {
                row.push(num(c.importance[i][a]));
            }
            row.push(num(s.first[i][a]));
            row.extend(pair(k.map(|k| s.first_ci95[k][a])));
            row.push(num(s.total[i][a]));
            row.extend(pair(k.map(|k| s.total_ci95[k][a])));
            if let Some(c) = &s.comparison {
                row.push(flag(k.map(|k| c.nonlinear[k][a])));
            }
        }
        row.push(num(s.sum_first[i]));
        row.extend(pair(k.map(|k| s.sum_first_ci95[k])));
        if let Some(c) = &s.comparison {
            row.push(flag(k.map(|k| c.interactions[k])));
        }
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// The figure of Sobol indices over time: one panel of first-order indices (with their
/// intervals as bands and the first-order importance factors dashed), one of total indices.
pub fn sobol_figure(r: &RunReport, s: &SobolIndices) -> Figure {
    let t = &r.times;
    let t_ci: Vec<f64> = s.ci_idx.iter().map(|&i| t[i]).collect();
    let panel = |title: &str, values: &[Vec<f64>], cis: &[Vec<(f64, f64)>], importance: bool| {
        let mut p = Panel {
            title: title.to_string(),
            x_label: "t [s]".into(),
            y_label: "index".into(),
            series: vec![],
        };
        for (a, name) in s.inputs.iter().enumerate() {
            if !cis.is_empty() {
                p.series.push(Series {
                    label: String::new(),
                    color: a,
                    style: Style::Band(cis.iter().map(|c| c[a].1).collect()),
                    x: t_ci.clone(),
                    y: cis.iter().map(|c| c[a].0).collect(),
                });
            }
            p.series.push(Series {
                label: name.clone(),
                color: a,
                style: Style::Line,
                x: t.clone(),
                y: values.iter().map(|v| v[a]).collect(),
            });
            if let (true, Some(c)) = (importance, &s.comparison) {
                p.series.push(Series {
                    label: format!("{name}: first-order importance"),
                    color: a,
                    style: Style::Dashed,
                    x: t.clone(),
                    y: c.importance.iter().map(|v| v[a]).collect(),
                });
            }
        }
        p
    };
    let mut first = panel(
        "Sobol first-order indices (95% bootstrap bands) and first-order importance (dashed)",
        &s.first,
        &s.first_ci95,
        true,
    );
    first.series.push(Series {
        label: "sum of first-order indices".into(),
        color: 7,
        style: Style::Dashed,
        x: t.clone(),
        y: s.sum_first.clone(),
    });
    let total = panel(
        "Sobol total indices (95% bootstrap bands)",
        &s.total,
        &s.total_ci95,
        false,
    );
    Figure {
        panels: vec![first, total],
        cols: 1,
        panel_size: (1000, 450),
    }
}

/// The JSON report (documented in `docs/cli.md`; the report's serialisation). NaN and
/// infinities become `null`.
pub fn to_json(r: &RunReport) -> Result<String, CliError> {
    to_json_with(r, true)
}

/// [`to_json`], with `timing_ms` (and the reliability check's `wall_ms`) null unless `timings`
/// (so that two identical runs give the same bytes).
pub fn to_json_with(r: &RunReport, timings: bool) -> Result<String, CliError> {
    // through a `Value`, whose objects keep their keys sorted
    serde_json::to_value(r)
        .map(|mut v| {
            if !timings {
                v["timing_ms"] = serde_json::Value::Null;
                if let Some(check) = v.pointer_mut("/reliability/check/wall_ms") {
                    *check = serde_json::Value::Null;
                }
                if let Some(w) = v.pointer_mut("/pce/wall_ms") {
                    *w = serde_json::Value::Null;
                }
            }
            v
        })
        .and_then(|v| serde_json::to_string_pretty(&v))
        .map_err(|e| CliError::Failure(format!("cannot encode JSON: {e}")))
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
    if let Some(parts) = r.parts() {
        head.extend(["sd_phase".to_string(), "sd_parameters".into()]);
        if parts.sensitivity.is_some() {
            head.push("sd_sensitivity".into());
        }
    }
    let rel = r.reliability.as_ref().filter(|x| x.check.is_some());
    if rel.is_some() {
        head.extend(
            [
                "sd_check",
                "indicator_first_order",
                "flag_first_order",
                "indicator_second_order",
                "flag_second_order",
            ]
            .map(String::from),
        );
    }
    if r.pce.is_some() {
        head.extend(["mean_pce".to_string(), "sd_pce".into()]);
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
        if let Some(parts) = r.parts() {
            row.extend([num(parts.phase[i]), num(parts.parameters[i])]);
            if let Some(s) = &parts.sensitivity {
                row.push(num(s[i]));
            }
        }
        if let Some(rel) = rel {
            row.push(
                rel.check
                    .as_ref()
                    .map_or_else(String::new, |c| num(c.sd[i])),
            );
            for v in [rel.first_order.as_ref(), rel.second_order.as_ref()] {
                match v {
                    Some(v) => {
                        row.push(num(v.indicator[i]));
                        row.push(if v.flagged[i] { "1" } else { "0" }.into());
                    }
                    None => row.extend([String::new(), String::new()]),
                }
            }
        }
        if let Some(c) = &r.pce {
            row.extend([num(c.estimate.mean[i]), num(c.estimate.sd[i])]);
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
        title: format!("mean +- SD of {} at x = {} m", r.quantity(), r.x),
        x_label: "t [s]".into(),
        y_label: format!("{}{}", r.quantity(), r.unit_suffix()),
        series: vec![],
    };
    let mut sds = Panel {
        title: format!("standard deviation of {}", r.quantity()),
        x_label: "t [s]".into(),
        y_label: format!("SD{}", r.unit_suffix()),
        series: vec![],
    };
    let mut methods: Vec<(&str, &Estimate, usize)> = vec![("first order", &r.first, 0)];
    if let Some(second) = &r.second {
        methods.push(("second order", second, 1));
    }
    if let Some(mc) = &r.mc {
        methods.push(("Monte Carlo", &mc.estimate, 2));
    }
    if let Some(c) = &r.pce {
        methods.push(("chaos", &c.estimate, 3));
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
    if let Some(parts) = r.parts() {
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
    write_files_with(r, dir, true)
}

/// [`write_files`], with the timings in `summary.json` and `table.txt` unless `timings` is
/// false. The folder is locked while the files are written ([`lock_dir`]): two runs into one
/// folder leave the files of one of them.
pub fn write_files_with(r: &RunReport, dir: &Path, timings: bool) -> Result<Vec<String>, CliError> {
    create_dir(dir)?;
    let _lock = lock_dir(dir)?;
    let mut files = vec![];
    write_atomic(&dir.join("history.csv"), to_csv(r).as_bytes())?;
    files.push("history.csv".to_string());
    write_atomic(
        &dir.join("summary.json"),
        to_json_with(r, timings)?.as_bytes(),
    )?;
    files.push("summary.json".into());
    write_atomic(&dir.join("table.txt"), render_table(r, timings).as_bytes())?;
    files.push("table.txt".into());
    for (name, fig) in figures(r) {
        files.extend(fig.write(dir, &name)?);
    }
    if let Some(peak) = &r.peak {
        files.extend(super::peak::write_files(peak, r, dir)?);
    }
    if let Some(s) = &r.sobol {
        write_atomic(&dir.join("sobol.csv"), sobol_csv(r, s).as_bytes())?;
        files.push("sobol.csv".into());
        files.extend(sobol_figure(r, s).write(dir, "sobol")?);
    }
    Ok(files)
}

/// `vbi run`.
pub fn execute(args: &RunArgs) -> Result<(), CliError> {
    let report = compute(args, true)?;
    for w in &report.warnings {
        eprintln!("warning: {}", w.message);
    }
    let timings = !args.no_timings;
    let files = uninterrupted(|| write_files_with(&report, &args.out, timings))?;
    match args.format {
        Format::Table => {
            print!("{}", render_table(&report, timings));
            println!("wrote {}: {}", args.out.display(), files.join(", "));
        }
        Format::Json => println!("{}", to_json_with(&report, timings)?),
        Format::Csv => print!("{}", to_csv(&report)),
    }
    Ok(())
}
