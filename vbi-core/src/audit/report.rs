//! The audit's report: its data ([`AuditReport`], serialisable) and its markdown form.

use std::fmt::Write as _;

use serde::Serialize;

/// A formula's verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Within the tolerance of the generated kernel everywhere on the grid.
    Agrees,
    /// Beyond the tolerance somewhere.
    Differs,
    /// Transcribed but not evaluated (marked `deferred`).
    NotEvaluated,
}

impl Verdict {
    /// The verdict as shown in the markdown report (`agrees`, `differs`, `not evaluated`).
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees",
            Verdict::Differs => "differs",
            Verdict::NotEvaluated => "not evaluated",
        }
    }
}

/// The audit of one formula.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FormulaResult {
    /// The paper's equation number (`eq23`) or the label of a hand-written formula.
    pub equation: String,
    /// `paper` or `hand`.
    pub source: super::Source,
    /// `W` or `dW/dp`.
    pub quantity: String,
    /// The parameter of a derivative; `null` for the mean.
    pub with_respect_to: Option<String>,
    /// Whether the formula agrees with the kernel, differs, or was not evaluated.
    pub verdict: Verdict,
    /// Largest difference from the kernel, relative to the largest |kernel value| over the
    /// history, over every parameter point; `null` when not evaluated (or not finite).
    pub max_rel_diff: Option<f64>,
    /// How the formula relates to the kernel (empty when it agrees).
    pub diagnosis: String,
    /// Line of the formula in the formulas file.
    pub line: u32,
}

/// One printed table value next to the recomputed one.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TableValue {
    /// The table's number in the paper.
    pub table: u32,
    /// The parameters random in the table.
    pub random: Vec<String>,
    /// The coefficient of variation of the random parameters (dimensionless).
    pub cov: f64,
    /// `RVFMM`, `MCSM`, ...
    pub method: String,
    /// The table column's time (s).
    pub time: f64,
    /// Printed standard deviation (m).
    pub printed: f64,
    /// First-order standard deviation from the kernels' gradient (m).
    pub recomputed: f64,
    /// `|printed - recomputed| / recomputed`.
    pub rel_diff: f64,
    /// Disagreements: beyond the tolerance, a factor of 10 from the recomputed value or from the
    /// other rows of the same column.
    pub flags: Vec<String>,
}

/// A printed relative error checked against the printed rows it is computed from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RelativeErrorCheck {
    /// The table's number in the paper.
    pub table: u32,
    /// The table column's time (s).
    pub time: f64,
    /// As printed [%].
    pub printed_percent: f64,
    /// `|first row - reference row| / reference row` from the printed rows [%].
    pub from_rows_percent: f64,
    /// The range of that value allowed by the rounding of the printed rows [%].
    pub from_rows_range: [f64; 2],
    /// Whether the printed value, give or take half a unit of its last printed digit (at least
    /// 0.005 %), lies in [`from_rows_range`](RelativeErrorCheck::from_rows_range).
    pub consistent: bool,
}

/// A table's reading, as the data file states it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TableNote {
    /// The table's number in the paper.
    pub table: u32,
    /// The table's header as printed (empty if the data file gives none).
    pub header: String,
    /// The parameters random in the table (model parameter names).
    pub random: Vec<String>,
    /// The coefficient of variation of the random parameters (dimensionless).
    pub cov: f64,
    /// The data file's remarks on reading the table, if any.
    pub note: Option<String>,
}

/// A parameter point of the grid.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Point {
    /// `means`, `random 1`, ...
    pub label: String,
    /// Values by parameter, in the model's order.
    pub values: Vec<(String, f64)>,
}

/// The settings the audit ran with.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Settings {
    /// Number of modes of every sum.
    pub modes: u32,
    /// Position along the span at which the formulas are compared (m).
    pub x: f64,
    /// The time history of the comparison (s).
    pub times: Vec<f64>,
    /// Verdict tolerance on the relative difference.
    pub tolerance: f64,
    /// Relative difference beyond which a printed table value is flagged.
    pub table_tolerance: f64,
    /// Half-width of the random points' box, relative to each mean.
    pub spread: f64,
    /// Seed of the random points.
    pub seed: u64,
    /// Quadrature panels (16-point Gauss–Legendre each) per second of integration interval.
    pub panels_per_second: f64,
}

/// The fixed road profile the formulas of a rough-road model are compared on.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RoadNote {
    /// Roughness coefficient `A_r` of the ISO 8608 spectrum (m^3/rad).
    pub a_r: f64,
    /// Number of harmonics `w_k = k 2 pi / l_c`.
    pub harmonics: usize,
    /// Period of the profile (m), twice the mean span.
    pub l_c: f64,
    /// Seed of the phases.
    pub seed: u64,
    /// Standard deviation of the elevation, `sqrt(sum a_k^2 / 2)` (m).
    pub rms: f64,
    /// How `dW/dphi` (the paper's eq 39) is read.
    pub phase: String,
}

/// The formulas of one more formulas file, audited against another model's kernels (the
/// rough-road formulas against the rough-road model): the formula part of an [`AuditReport`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelAudit {
    /// The audited model's name.
    pub model: String,
    /// The formulas file's name as known to the audit.
    pub formulas_file: String,
    /// The road profile the formulas and kernels are evaluated on; `null` for a smooth road.
    pub road: Option<RoadNote>,
    /// The parameter points the formulas were compared at: the means first.
    pub points: Vec<Point>,
    /// One result per formula, in file order.
    pub formulas: Vec<FormulaResult>,
}

/// The whole audit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AuditReport {
    /// The audited model's name (from its `model NAME` line; `model` if it has none).
    pub model: String,
    /// The formulas file's name as known to the audit (its path, or a text's name).
    pub formulas_file: String,
    /// The tables file's name as known to the audit (its path, or a text's name).
    pub tables_file: String,
    /// The settings the audit ran with.
    pub settings: Settings,
    /// The parameter points the formulas were compared at: the means first.
    pub points: Vec<Point>,
    /// One result per formula, in file order.
    pub formulas: Vec<FormulaResult>,
    /// Every printed table value with its recomputed value, table by table, row by row.
    pub tables: Vec<TableValue>,
    /// The printed relative errors checked against the printed rows.
    pub relative_errors: Vec<RelativeErrorCheck>,
    /// Each table's reading, in file order.
    pub table_notes: Vec<TableNote>,
    /// The formulas of further formulas files, each against its own model (same settings).
    pub other_models: Vec<ModelAudit>,
}

/// `x` to 4 significant digits, without trailing zeros: `1601`, `0.04545`, `-2`, `1.12e-05`
/// (scientific below 0.01 and from 100000 up).
pub fn sig4(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor() as i32;
    // rounding may carry into the next power of ten
    let rounded: f64 = format!("{x:.3e}").parse().unwrap_or(x);
    let e = if rounded.abs() >= 10f64.powi(e + 1) {
        e + 1
    } else {
        e
    };
    if (-2..5).contains(&e) {
        let decimals = usize::try_from(3 - e).unwrap_or(0);
        trim(&format!("{rounded:.decimals$}"))
    } else {
        let s = format!("{x:.3e}");
        match s.split_once('e') {
            Some((m, exp)) => {
                let exp: i32 = exp.parse().unwrap_or(0);
                format!(
                    "{}e{}{:02}",
                    trim(m),
                    if exp < 0 { "-" } else { "" },
                    exp.abs()
                )
            }
            None => s,
        }
    }
}

fn trim(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

/// Below this, a relative difference is shown as `< 1e-9` (it is rounding and quadrature noise,
/// whose digits are not reproducible across changes of the numerics).
const NOISE: f64 = 1e-9;

fn rel_diff_text(d: Option<f64>) -> String {
    match d {
        None => "—".into(),
        Some(d) if d < NOISE => "< 1e-9".into(),
        Some(d) => sig4(d),
    }
}

fn times_text(times: &[f64]) -> String {
    let n = times.len();
    if n >= 3 {
        let h = (times[n - 1] - times[0]) / (n - 1) as f64;
        let uniform = times
            .iter()
            .enumerate()
            .all(|(k, t)| (t - (times[0] + k as f64 * h)).abs() <= 1e-9 * h.abs().max(1e-300));
        if uniform {
            return format!(
                "t = {}, {}, …, {} s ({n} times)",
                sig4(times[0]),
                sig4(times[1]),
                sig4(times[n - 1])
            );
        }
    }
    let list: Vec<String> = times.iter().map(|t| sig4(*t)).collect();
    format!("t = {} s", list.join(", "))
}

fn points_table(s: &mut String, points: &[Point]) {
    let names: Vec<&str> = points
        .first()
        .map(|p| p.values.iter().map(|(n, _)| n.as_str()).collect())
        .unwrap_or_default();
    let _ = writeln!(s, "| point | {} |", names.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(names.len()));
    for p in points {
        let vals: Vec<String> = p.values.iter().map(|(_, v)| sig4(*v)).collect();
        let _ = writeln!(s, "| {} | {} |", p.label, vals.join(" | "));
    }
}

fn formulas_table(s: &mut String, formulas: &[FormulaResult]) {
    let count = |v: Verdict| formulas.iter().filter(|f| f.verdict == v).count();
    let _ = writeln!(
        s,
        "{} agree, {} differ, {} not evaluated.\n",
        count(Verdict::Agrees),
        count(Verdict::Differs),
        count(Verdict::NotEvaluated)
    );
    let _ = writeln!(
        s,
        "| equation | source | quantity | verdict | max rel. diff | diagnosis |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for f in formulas {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            f.equation,
            f.source.as_str(),
            f.quantity,
            f.verdict.as_str(),
            rel_diff_text(f.max_rel_diff),
            cell(&f.diagnosis)
        );
    }
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

impl AuditReport {
    /// The report as JSON (the fields of [`AuditReport`]).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// The report as markdown; numbers to 4 significant digits.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let st = &self.settings;
        let _ = writeln!(s, "# Paper audit: model `{}`\n", self.model);
        let _ = writeln!(
            s,
            "Formulas from `{}`, tables from `{}`.\n",
            self.formulas_file, self.tables_file
        );
        let _ = writeln!(
            s,
            "Each formula is evaluated by quadrature ({} panels per second) at x = {} m, {}, \
             {} modes, at the parameter points below, and compared with the generated kernel for \
             the same quantity. Verdict `agrees` if the largest difference is below {} of the \
             largest |kernel value| over the history, at every point.\n",
            sig4(st.panels_per_second),
            sig4(st.x),
            times_text(&st.times),
            st.modes,
            sig4(st.tolerance)
        );
        points_table(&mut s, &self.points);
        let _ = writeln!(s, "\n## Formulas\n");
        formulas_table(&mut s, &self.formulas);
        for m in &self.other_models {
            let _ = writeln!(s, "\n## Formulas against model `{}`\n", m.model);
            let _ = writeln!(
                s,
                "Formulas from `{}`, with the same settings, at these points:\n",
                m.formulas_file
            );
            points_table(&mut s, &m.points);
            if let Some(r) = &m.road {
                let _ = writeln!(
                    s,
                    "\nOn one fixed road profile: the ISO 8608 spectrum with A_r = {} m^3/rad, {} \
                     harmonics of period {} m (phases from seed {}; elevation SD {} m), the same \
                     for the formulas and the kernels. {}",
                    sig4(r.a_r),
                    r.harmonics,
                    sig4(r.l_c),
                    r.seed,
                    sig4(r.rms),
                    r.phase
                );
            }
            let _ = writeln!(s);
            formulas_table(&mut s, &m.formulas);
        }
        let _ = writeln!(s, "\n## Tables\n");
        let _ = writeln!(
            s,
            "Printed standard deviations [m] against the first-order standard deviation \
             recomputed from the kernels' gradient at the means, sqrt(sum over the random \
             parameters of (dW/dp * cov * mean_p)^2). Flagged: differences beyond {}%, and \
             values a factor of 10 from the recomputed one or from the other row of their \
             column.\n",
            sig4(st.table_tolerance * 100.0)
        );
        for n in &self.table_notes {
            let _ = write!(
                s,
                "- Table {}: printed header `{}`, read as {} random with COV {}",
                n.table,
                n.header,
                n.random.join(", "),
                sig4(n.cov)
            );
            match &n.note {
                Some(note) => {
                    let _ = writeln!(s, " ({note}).");
                }
                None => {
                    let _ = writeln!(s, ".");
                }
            }
        }
        let _ = writeln!(
            s,
            "\n| table | random | COV | t [s] | method | printed | recomputed | printed/recomputed | flags |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        for v in &self.tables {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                v.table,
                v.random.join(", "),
                sig4(v.cov),
                sig4(v.time),
                v.method,
                sig4(v.printed),
                sig4(v.recomputed),
                sig4(v.printed / v.recomputed),
                cell(&v.flags.join("; "))
            );
        }
        let flagged = self.tables.iter().filter(|v| !v.flags.is_empty()).count();
        let _ = writeln!(
            s,
            "\n{flagged} of {} printed values flagged.",
            self.tables.len()
        );
        if !self.relative_errors.is_empty() {
            let _ = writeln!(s, "\n### Printed relative errors\n");
            let _ = writeln!(
                s,
                "Each printed relative error against the one computed from the printed rows \
                 (with the range their rounding allows).\n"
            );
            let _ = writeln!(
                s,
                "| table | t [s] | printed [%] | from the printed rows [%] | consistent |"
            );
            let _ = writeln!(s, "|---|---|---|---|---|");
            for r in &self.relative_errors {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} ({} … {}) | {} |",
                    r.table,
                    sig4(r.time),
                    sig4(r.printed_percent),
                    sig4(r.from_rows_percent),
                    sig4(r.from_rows_range[0]),
                    sig4(r.from_rows_range[1]),
                    if r.consistent { "yes" } else { "no" }
                );
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::sig4;

    #[test]
    fn four_significant_digits() {
        assert_eq!(sig4(1601.0000001), "1601");
        assert_eq!(sig4(-2.0000000001), "-2");
        assert_eq!(sig4(0.0454545), "0.04545");
        assert_eq!(sig4(1.12e-5), "1.12e-05");
        assert_eq!(sig4(9.99999), "10");
        assert_eq!(sig4(3.2e10), "3.2e10");
        assert_eq!(sig4(0.0), "0");
        assert_eq!(sig4(12345.6), "12350");
        assert_eq!(sig4(123456.0), "1.235e05");
        assert_eq!(sig4(0.00112), "1.12e-03");
    }
}
