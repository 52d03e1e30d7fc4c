//! `vbi run --peak`: the peak block of the table, `peak.csv`, `peak_samples.csv` and the
//! histogram figure (docs/peak.md).

use std::path::Path;

use vbi_core::analysis::peak::{McStat, PeakReport, StaticModel, CRAWL};
use vbi_core::analysis::{RoadKind, Vehicle};
use vbi_core::Kernels;

use super::fmt::{pct, rel, sci, sig, table};
use super::output::write_atomic;
use super::plot::{Figure, Panel, Series, Style};
use super::run::RunReport;
use super::{Builtin, CliError};

/// The static model of a coupled vehicle `k`: the built-in smooth-road moving force of the same
/// weight, `(m_s + m_u) g`, with the coupled model's parameter values by name (a model without
/// `m_u`, the sprung mass whose `m_s` is its whole mass, gets `m_u = 0`).
pub fn moving_force_of(k: &dyn Kernels) -> StaticModel<'static> {
    let mf = Builtin::of(Vehicle::MovingForce, RoadKind::Smooth).kernels;
    let fixed = if k.plan().param_index("m_u").is_none() {
        vec![("m_u".to_string(), 0.0)]
    } else {
        Vec::new()
    };
    StaticModel {
        kernels: mf,
        fixed,
        label: format!(
            "the moving force of the same weight (model '{}' with this vehicle's parameters), \
             crawling at {CRAWL} times the speed",
            mf.plan().name
        ),
    }
}

/// A table cell of a Monte Carlo statistic, given the column's formatter of values.
type Cell<'a> = dyn Fn(&McStat, fn(f64) -> String) -> String + 'a;

/// The window's description: from when to when, and whether it includes free vibration.
fn window(p: &PeakReport) -> String {
    let [a, b] = p.window;
    let what = match p.exit_time {
        Some(exit) if p.free_vibration => format!(
            "the crossing and {} s of free vibration after the exit at {} s",
            sig(b - exit),
            sig(exit)
        ),
        Some(exit) if b < exit * (1.0 - 1e-9) => format!(
            "part of the crossing: the vehicle leaves at {} s; give --t-end for the rest",
            sig(exit)
        ),
        Some(_) => "the crossing; no free vibration after it: give --t-end to include it".into(),
        None => "the run's times".into(),
    };
    format!("t = {} to {} s ({what})", sig(a), sig(b))
}

/// The peak block of the table.
pub fn render(p: &PeakReport, r: &RunReport) -> String {
    let q = r.quantity();
    let unit = r.unit_suffix();
    let mut out = format!("\npeak of |{q}| over {}\n", window(p));
    out.push_str(&format!("  between grid points: {}\n", p.refinement));
    match (&p.static_model, &p.static_unavailable) {
        (Some(m), _) => out.push_str(&format!("  static peak: {m}\n")),
        (None, Some(why)) => {
            out.push_str(&format!("  static peak and DAF: not available ({why})\n"))
        }
        _ => {}
    }
    let has_static = p.at_means.static_peak.is_some();
    let mut head = vec![
        String::new(),
        format!("peak |{q}|{unit}"),
        "time [s]".into(),
    ];
    if has_static {
        head.extend([format!("static{unit}"), "DAF".into()]);
    }
    let mut rows = vec![head];
    let a = &p.at_means;
    let label = if p.first_order_unavailable.is_some() {
        "  at the means, r = 0"
    } else {
        "  at the means"
    };
    let mut row = vec![label.to_string(), sci(a.peak), sig(a.time)];
    if has_static {
        row.extend([
            a.static_peak.map_or("-".into(), sci),
            a.daf.map_or("-".into(), sig),
        ]);
    }
    rows.push(row);
    let fo = p.first_order.as_ref();
    if let Some(fo) = fo {
        let mark = if p.envelope.first_order_reliable {
            ""
        } else {
            "!"
        };
        let mut m = vec![
            "  first order mean".to_string(),
            format!("{}{mark}", sci(fo.peak.mean)),
            String::new(),
        ];
        // the reliability verdict on each SD (docs/peak.md)
        let rel = p.reliability.as_ref();
        let sd_mark = |v: Option<vbi_core::analysis::peak::PeakVerdict>| {
            if !mark.is_empty() || v.is_some_and(|v| v.flagged) {
                "!"
            } else {
                ""
            }
        };
        let mut s = vec![
            "  first order SD".to_string(),
            format!("{}{}", sci(fo.peak.sd), sd_mark(rel.and_then(|r| r.peak))),
            String::new(),
        ];
        if has_static {
            m.push(fo.static_peak.map_or("-".into(), |x| sci(x.mean)));
            m.push(
                fo.daf
                    .map_or("-".into(), |x| format!("{}{mark}", sig(x.mean))),
            );
            s.push(fo.static_peak.map_or("-".into(), |x| {
                let v = rel.and_then(|r| r.static_peak).filter(|v| v.flagged);
                format!("{}{}", sci(x.sd), if v.is_some() { "!" } else { "" })
            }));
            s.push(fo.daf.map_or("-".into(), |x| {
                format!("{}{}", sci(x.sd), sd_mark(rel.and_then(|r| r.daf)))
            }));
        }
        rows.push(m);
        rows.push(s);
    }
    if let Some(mc) = &p.mc {
        let stats: Vec<Option<&McStat>> = {
            let mut v = vec![Some(&mc.peak), Some(&mc.time)];
            if has_static {
                v.extend([mc.static_peak.as_ref(), mc.daf.as_ref()]);
            }
            v
        };
        // values of the time and the DAF positional, the others scientific
        let value: [fn(f64) -> String; 4] = [sci, sig, sci, sig];
        let valued = |label: &str, f: &Cell<'_>| {
            let mut v = vec![format!("  {label}")];
            v.extend(
                stats
                    .iter()
                    .zip(value)
                    .map(|(s, fv)| s.map_or("-".into(), |s| f(s, fv))),
            );
            v
        };
        let line = |label: &str, f: &dyn Fn(&McStat) -> String| valued(label, &|s, _| f(s));
        rows.push(valued("Monte Carlo mean", &|s, fv| fv(s.mean)));
        rows.push(line("MC 95% CI +-", &|s| sci(s.mean_ci95)));
        rows.push(line("Monte Carlo SD", &|s| sci(s.sd)));
        rows.push(line("MC SD 95% CI", &|s| {
            format!("{}..{}", sci(s.sd_ci95[0]), sci(s.sd_ci95[1]))
        }));
        if let Some(fo) = fo {
            let fo_cols = |pick: &dyn Fn(&vbi_core::analysis::peak::MeanSd) -> f64,
                           mcv: &dyn Fn(&McStat) -> f64| {
                let mut v = vec![pct(rel(pick(&fo.peak), mcv(&mc.peak))), String::new()];
                if has_static {
                    v.push(match (fo.static_peak, &mc.static_peak) {
                        (Some(a), Some(b)) => pct(rel(pick(&a), mcv(b))),
                        _ => "-".into(),
                    });
                    v.push(match (fo.daf, &mc.daf) {
                        (Some(a), Some(b)) => pct(rel(pick(&a), mcv(b))),
                        _ => "-".into(),
                    });
                }
                v
            };
            let mut m = vec!["  first order vs MC, mean".to_string()];
            m.extend(fo_cols(&|x| x.mean, &|s| s.mean));
            rows.push(m);
            let mut s = vec!["  first order vs MC, SD".to_string()];
            s.extend(fo_cols(&|x| x.sd, &|s| s.sd));
            rows.push(s);
        }
        for (k, qn) in mc.peak.quantiles.iter().enumerate() {
            rows.push(valued(&format!("quantile {}%", 100.0 * qn.p), &|s, fv| {
                let q = &s.quantiles[k];
                format!(
                    "{} [{}, {}]",
                    fv(q.value),
                    q.ci95[0].map_or("-".into(), fv),
                    q.ci95[1].map_or("-".into(), fv)
                )
            }));
        }
    }
    out.push_str(&table(&rows));
    match &p.mc {
        Some(mc) => out.push_str(&format!(
            "  Monte Carlo: the same {} samples, {} accepted; quantiles with 95% CIs [low, high] \
             from order statistics (binomial, distribution-free; - where the sample cannot bound \
             it)\n",
            mc.samples, mc.accepted
        )),
        None => out.push_str("  Monte Carlo: skipped\n"),
    }
    if let Some(why) = &p.first_order_unavailable {
        out.push_str(&format!("  first order: not available ({why})\n"));
    }
    let e = &p.envelope;
    let check = match (e.rival_peak, e.rival_time, e.gap_in_sds) {
        (Some(rp), Some(rt), Some(n)) => format!(
            "next separate peak {} at t = {} s, gap {} = {} first-order SDs of the gap \
             (threshold {})",
            sci(rp),
            sig(rt),
            sci(e.gap.unwrap_or(f64::NAN)),
            sig(n),
            sig(e.threshold)
        ),
        (Some(rp), Some(rt), None) => format!(
            "next separate peak {} at t = {} s (its gap has no first-order spread)",
            sci(rp),
            sig(rt)
        ),
        _ => "no other separate peak in the window".into(),
    };
    let verdict = if p.first_order.is_none() {
        "no first order to check".to_string()
    } else if e.first_order_reliable {
        "first-order peak moments reliable".to_string()
    } else {
        let mut why = vec![];
        if e.two_near_equal_peaks {
            why.push("two near-equal peaks");
        }
        if e.at_window_edge {
            why.push("peak at the window's edge");
        }
        format!(
            "! first-order peak moments UNRELIABLE ({}): trust Monte Carlo",
            why.join(", ")
        )
    };
    out.push_str(&format!("  envelope check: {check}: {verdict}\n"));
    if let Some(r) = &p.reliability {
        out.push_str(&reliability_line(r));
    }
    out
}

/// The line of the first-order SDs' reliability verdict.
fn reliability_line(r: &vbi_core::analysis::peak::PeakReliability) -> String {
    if let Some(why) = &r.unavailable {
        return format!("  reliability of the first-order SDs: no check ({why})\n");
    }
    let parts: Vec<String> = [("peak", r.peak), ("static", r.static_peak), ("DAF", r.daf)]
        .into_iter()
        .filter_map(|(n, v)| {
            v.map(|v| {
                format!(
                    "{n} {}%{}",
                    sig(100.0 * v.indicator),
                    if v.flagged { " !" } else { "" }
                )
            })
        })
        .collect();
    let flagged = r.flagged();
    format!(
        "  reliability of the first-order SDs (dimension-reduction check, {} evaluations, \
         threshold {}%): {}{}\n",
        r.evaluations.unwrap_or(0),
        sig(100.0 * r.threshold),
        parts.join(", "),
        if flagged.is_empty() {
            String::new()
        } else {
            format!(
                ": ! the {} SD UNRELIABLE: trust Monte Carlo",
                flagged.join(" and ")
            )
        }
    )
}

/// `v` for a CSV cell (empty when not finite).
fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:e}")
    } else {
        String::new()
    }
}

/// `peak.csv`: one row per quantity and statistic, `quantity,statistic,value,ci95_low,ci95_high`.
pub fn to_csv(p: &PeakReport) -> String {
    let mut out = String::from("quantity,statistic,value,ci95_low,ci95_high\n");
    let mut push = |q: &str, s: &str, v: f64, lo: Option<f64>, hi: Option<f64>| {
        out.push_str(&format!(
            "{q},{s},{},{},{}\n",
            num(v),
            lo.map_or(String::new(), num),
            hi.map_or(String::new(), num)
        ));
    };
    let a = &p.at_means;
    push("peak", "at_means", a.peak, None, None);
    push("time", "at_means", a.time, None, None);
    if let (Some(s), Some(d)) = (a.static_peak, a.daf) {
        push("static", "at_means", s, None, None);
        push("daf", "at_means", d, None, None);
    }
    if let Some(fo) = &p.first_order {
        push("peak", "first_order_mean", fo.peak.mean, None, None);
        push("peak", "first_order_sd", fo.peak.sd, None, None);
        if let Some(s) = fo.static_peak {
            push("static", "first_order_mean", s.mean, None, None);
            push("static", "first_order_sd", s.sd, None, None);
        }
        if let Some(d) = fo.daf {
            push("daf", "first_order_mean", d.mean, None, None);
            push("daf", "first_order_sd", d.sd, None, None);
        }
    }
    if let Some(mc) = &p.mc {
        let mut all = vec![("peak", &mc.peak), ("time", &mc.time)];
        if let Some(s) = &mc.static_peak {
            all.push(("static", s));
        }
        if let Some(d) = &mc.daf {
            all.push(("daf", d));
        }
        for (name, s) in all {
            push(
                name,
                "mc_mean",
                s.mean,
                Some(s.mean - s.mean_ci95),
                Some(s.mean + s.mean_ci95),
            );
            push(name, "mc_sd", s.sd, Some(s.sd_ci95[0]), Some(s.sd_ci95[1]));
            for q in &s.quantiles {
                push(
                    name,
                    &format!("mc_quantile_{}", q.p),
                    q.value,
                    q.ci95[0],
                    q.ci95[1],
                );
            }
        }
    }
    out
}

/// `peak_samples.csv`: every accepted Monte Carlo sample's `sample,peak,time,static,daf`.
pub fn samples_csv(p: &PeakReport) -> Option<String> {
    let mc = p.mc.as_ref()?;
    let mut out = String::from("sample,peak,time,static,daf\n");
    for (i, v) in &mc.values {
        out.push_str(&format!(
            "{i},{},{},{},{}\n",
            num(v[0]),
            num(v[1]),
            num(v[2]),
            num(v[3])
        ));
    }
    Some(out)
}

/// A histogram as a stepped band and the vertical lines of the mean at the means, the first
/// order mean and the Monte Carlo quantiles.
fn histogram_panel(
    title: String,
    x_label: String,
    s: &McStat,
    marks: &[(String, f64, usize)],
) -> Panel {
    let h = &s.histogram;
    let (mut x, mut y) = (vec![], vec![]);
    for (k, &c) in h.counts.iter().enumerate() {
        x.extend([h.edges[k], h.edges[k + 1]]);
        y.extend([c as f64, c as f64]);
    }
    let top = y.iter().fold(0.0f64, |m, &v| m.max(v));
    let mut series = vec![
        Series {
            label: "Monte Carlo samples".into(),
            color: 0,
            style: Style::Band(y.clone()),
            x: x.clone(),
            y: vec![0.0; x.len()],
        },
        Series {
            label: String::new(),
            color: 0,
            style: Style::Line,
            x,
            y,
        },
    ];
    for (label, v, c) in marks {
        if v.is_finite() {
            series.push(Series {
                label: label.clone(),
                color: *c,
                style: Style::Dashed,
                x: vec![*v, *v],
                y: vec![0.0, top],
            });
        }
    }
    Panel {
        title,
        x_label,
        y_label: "samples per bin".into(),
        series,
    }
}

/// The histogram figure of the peak (and of the DAF), `None` without Monte Carlo.
pub fn figure(p: &PeakReport, r: &RunReport) -> Option<Figure> {
    let mc = p.mc.as_ref()?;
    let q = r.quantity();
    let marks = |s: &McStat, fo: Option<f64>| {
        let mut m = vec![];
        if let Some(f) = fo {
            m.push(("first-order mean".to_string(), f, 1));
        }
        for (k, qn) in s.quantiles.iter().enumerate() {
            m.push((format!("MC {}% quantile", 100.0 * qn.p), qn.value, 2 + k));
        }
        m
    };
    let fo = p.first_order.as_ref();
    let mut panels = vec![histogram_panel(
        format!(
            "peak of |{q}| over {} to {} s, Monte Carlo",
            sig(p.window[0]),
            sig(p.window[1])
        ),
        format!("peak |{q}|{}", r.unit_suffix()),
        &mc.peak,
        &marks(&mc.peak, fo.map(|f| f.peak.mean)),
    )];
    if let Some(d) = &mc.daf {
        panels.push(histogram_panel(
            "dynamic amplification factor, Monte Carlo".into(),
            "DAF".into(),
            d,
            &marks(d, fo.and_then(|f| f.daf).map(|x| x.mean)),
        ));
    }
    Some(Figure {
        panels,
        cols: 1,
        panel_size: (1000, 420),
    })
}

/// Writes `peak.csv`, `peak_samples.csv` and the histogram (`peak_histogram.png`, `.svg`)
/// into `dir`; returns the file names.
pub fn write_files(p: &PeakReport, r: &RunReport, dir: &Path) -> Result<Vec<String>, CliError> {
    let mut files = vec![];
    write_atomic(&dir.join("peak.csv"), to_csv(p).as_bytes())?;
    files.push("peak.csv".to_string());
    if let Some(s) = samples_csv(p) {
        write_atomic(&dir.join("peak_samples.csv"), s.as_bytes())?;
        files.push("peak_samples.csv".into());
    }
    if let Some(fig) = figure(p, r) {
        files.extend(fig.write(dir, "peak_histogram")?);
    }
    Ok(files)
}
