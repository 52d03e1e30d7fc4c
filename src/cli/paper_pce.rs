//! `vbi paper`'s section on the paper's accuracy claim: its RVFMM (our first order) "matches
//! Monte Carlo to about 1%", against ours: first order, second order and polynomial chaos
//! (docs/pce.md) against Monte Carlo at the paper's times, with the reliability flags of the
//! Taylor SDs (docs/reliability.md), for every case of section 5.1.

use std::fmt::Write as _;

use vbi_core::analysis::pce::{pce, PceEstimate, PceOptions};
use vbi_core::analysis::reliability::{self, Reliability};
use vbi_core::analysis::{Grid, Scenario, Surface};
use vbi_core::Kernels;

use super::fmt::{pct, rel};
use super::paper::{CaseResult, PaperReport};
use super::paper_common::md_row;
use super::CliError;

/// A row of the section: the method, its SDs, its flags, its evaluations.
type Row<'a> = (&'a str, &'a [f64], Option<&'a [bool]>, String);

/// One case's chaos and verdicts.
#[derive(Clone, Debug)]
pub struct ChaosCase {
    /// The chaos on the case's grid.
    pub chaos: PceEstimate,
    /// The verdicts on the Taylor SDs.
    pub reliability: Reliability,
}

/// The chaos (default settings: degree 3, Sobol regression) and the verdicts of every case of
/// section 5.1, on the cases' own grids.
pub fn compute(k: &dyn Kernels, rep: &PaperReport) -> Result<Vec<ChaosCase>, CliError> {
    rep.results
        .iter()
        .map(|r| {
            let mut sc = Scenario::from_plan(k.plan());
            sc.set_mean("v", r.case.v)?;
            sc.set_random(&r.case.random)?;
            sc.set_cov_all(r.case.cov)?;
            let grid = Grid {
                x: rep.x,
                times: r.times.clone(),
                modes: rep.options.modes,
                road: Surface::Smooth,
                response: 0,
                step: None,
            };
            let chaos = pce(k, &sc, &grid, &PceOptions::default())?;
            let reliability = Reliability::new(
                reliability::check(k, &sc, &grid),
                &r.first,
                Some(&r.second),
                None,
                None,
            );
            Ok(ChaosCase { chaos, reliability })
        })
        .collect()
}

/// The section (markdown): per case and table time, the SD errors against Monte Carlo, `!`
/// where a Taylor SD is flagged and `*` where a value is outside Monte Carlo's 95% interval.
pub fn render(rep: &PaperReport, chaos: &[ChaosCase]) -> String {
    let mut s = String::from(
        "## The paper's accuracy claim, checked\n\n\
         The paper: RVFMM (first order) matches Monte Carlo to about 1%. Ours: the SD error of \
         each method against our Monte Carlo at the paper's times; `!` marks a Taylor SD the \
         reliability check flags (docs/reliability.md) or a chaos SD its own error estimate \
         flags (docs/pce.md), `*` a value outside Monte Carlo's 95% interval. Chaos: degree 3, least squares on a scrambled Sobol design (docs/pce.md), with \
         its number of model evaluations.\n\n",
    );
    let mut head = vec!["case".to_string(), "method".into()];
    head.extend(rep.results.first().map_or(vec![], |r| {
        r.table_idx
            .iter()
            .map(|&i| format!("{} s", r.times[i]))
            .collect()
    }));
    head.push("evaluations".into());
    s.push_str(&md_row(&head));
    let _ = writeln!(s, "|---|---|{}--:|", "--:|".repeat(head.len() - 3));
    for (r, c) in rep.results.iter().zip(chaos) {
        let case = format!(
            "{} ({}, v = {} m/s)",
            r.case.table.unwrap_or("extra"),
            r.case.label,
            r.case.v
        );
        let rel_cell = |sd: &[f64], i: usize, flagged: Option<&[bool]>| {
            let (lo, hi) = r.mc.sd_ci95[i];
            let out = if sd[i] < lo || sd[i] > hi { "*" } else { "" };
            let flag = if flagged.is_some_and(|f| f[i]) {
                "!"
            } else {
                ""
            };
            format!("{}{out}{flag}", pct(rel(sd[i], r.mc.estimate.sd[i])))
        };
        let flags = |v: Option<&reliability::Verdicts>| v.map(|v| v.flagged.clone());
        let f1 = flags(c.reliability.first_order.as_ref());
        let f2 = flags(c.reliability.second_order.as_ref());
        let rows: [Row<'_>; 3] = [
            (
                "first order",
                &r.first.sd,
                f1.as_deref(),
                "1 gradient".into(),
            ),
            (
                "second order",
                &r.second.sd,
                f2.as_deref(),
                "1 Hessian".into(),
            ),
            (
                "chaos",
                &c.chaos.estimate.sd,
                Some(c.chaos.flagged.as_slice()),
                c.chaos.evaluations.to_string(),
            ),
        ];
        for (k, (label, sd, flagged, evals)) in rows.into_iter().enumerate() {
            let mut cells = vec![
                if k == 0 { case.clone() } else { String::new() },
                label.to_string(),
            ];
            cells.extend(r.table_idx.iter().map(|&i| rel_cell(sd, i, flagged)));
            cells.push(evals);
            s.push_str(&md_row(&cells));
        }
        let mut cells = vec![String::new(), "Monte Carlo".to_string()];
        cells.extend(r.table_idx.iter().map(|_| "0".to_string()));
        cells.push(r.mc.options.samples.to_string());
        s.push_str(&md_row(&cells));
    }
    let worst = |f: &dyn for<'a> Fn(&'a CaseResult, &'a ChaosCase) -> &'a [f64]| {
        rep.results
            .iter()
            .zip(chaos)
            .flat_map(|(r, c)| {
                let sd = f(r, c);
                r.table_idx
                    .iter()
                    .map(move |&i| rel(sd[i], r.mc.estimate.sd[i]).map_or(0.0, f64::abs))
            })
            .fold(0.0f64, f64::max)
    };
    let _ = writeln!(
        s,
        "\nLargest SD error at these times: first order {}, second order {}, chaos {} (the \
         paper claims about 1% for first order).\n",
        pct(Some(worst(&|r, _| &r.first.sd))),
        pct(Some(worst(&|r, _| &r.second.sd))),
        pct(Some(worst(&|_, c| &c.chaos.estimate.sd))),
    );
    s
}
