//! The tables data file: a paper's printed tables of the response's standard deviation, typed in
//! as TOML.
//!
//! ```toml
//! x = 20.0                       # position of the tabulated response [m]
//! times = [1.6, 2.8, 3.6, 4.4]   # the tables' columns [s]
//!
//! [[table]]
//! number = 3
//! header = "COV(m_1) = 0.05"     # as printed
//! random = ["m_s"]               # the parameters random in this table
//! cov = 0.05
//! note = "the header says m_1, presumably m_s"
//! rows = [
//!   { method = "RVFMM", sd = [1.12e-05, 1.71e-05, 1.86e-05, 1.79e-05], time = "6.25 s" },
//!   { method = "MCSM",  sd = [1.13e-05, 1.71e-05, 1.86e-05, 1.79e-05], time = "7.53 h" },
//! ]
//! exponent = "E"                               # printed as 1.12E-05
//! relative_error = [0.17, 0.18, 0.22, 0.15]   # printed, in percent
//! ```

use serde::Deserialize;
use toml::Spanned;

use crate::syntax::ast::{Diagnostic, Diagnostics, Span};

/// The whole data file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TablesFile {
    /// Position of the tabulated response.
    pub x: f64,
    /// The columns: times of the tabulated values.
    pub times: Spanned<Vec<f64>>,
    /// Significant digits of the printed values (3 if absent), for the rounding allowed when
    /// checking printed relative errors against the printed rows.
    #[serde(default)]
    pub digits: Option<i32>,
    /// The `[[table]]` entries, in file order.
    #[serde(rename = "table", default)]
    pub tables: Vec<Table>,
}

/// One printed table.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table {
    /// The table's number in the paper.
    pub number: u32,
    /// The header as printed, e.g. `COV(m_1) = 0.05`.
    #[serde(default)]
    pub header: String,
    /// The parameters random in this table (model parameter names).
    pub random: Vec<Spanned<String>>,
    /// Their coefficient of variation.
    pub cov: f64,
    /// Remarks on the reading of the printed table.
    #[serde(default)]
    pub note: Option<String>,
    /// The printed rows, one per method, in file order.
    pub rows: Vec<Row>,
    /// The printed relative errors between the rows, in percent.
    #[serde(default)]
    pub relative_error: Option<Spanned<Vec<f64>>>,
    /// The letter of the printed exponent, `"e"` (the default) or `"E"` (`1.12E-05`), for
    /// showing the values as printed.
    #[serde(default)]
    pub exponent: Option<String>,
}

/// One printed row: a method and its standard deviations at the file's times.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Row {
    /// The method's name as printed (`RVFMM`, `MCSM`, ...).
    pub method: String,
    /// The printed standard deviations (m), one per entry of [`TablesFile::times`].
    pub sd: Spanned<Vec<f64>>,
    /// The printed run time, as printed (`"6.25 s"`, `"7.53 h"`).
    #[serde(default)]
    pub time: Option<String>,
}

impl TablesFile {
    /// The table numbered `number`.
    pub fn table(&self, number: u32) -> Option<&Table> {
        self.tables.iter().find(|t| t.number == number)
    }

    /// `v` as printed: [`TablesFile::digits`] significant digits and a two-digit exponent with
    /// the table's exponent letter (`1.12e-05`).
    pub fn as_printed(&self, table: &Table, v: f64) -> String {
        let digits = usize::try_from(self.digits.unwrap_or(3).max(1)).unwrap_or(3);
        let s = format!("{v:.*e}", digits - 1);
        let letter = table.exponent.as_deref().unwrap_or("e");
        match s.split_once('e') {
            Some((mantissa, exp)) => {
                let (sign, digits) = match exp.strip_prefix('-') {
                    Some(d) => ("-", d),
                    None => ("+", exp),
                };
                format!("{mantissa}{letter}{sign}{digits:0>2}")
            }
            None => s,
        }
    }
}

impl Table {
    /// The row of a method.
    pub fn row(&self, method: &str) -> Option<&Row> {
        self.rows.iter().find(|r| r.method == method)
    }
}

/// Line and column (1-based, characters) of a byte offset.
pub(crate) fn line_col(src: &str, offset: usize) -> Span {
    let offset = offset.min(src.len());
    let before = &src[..floor_boundary(src, offset)];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    Span {
        line: u32::try_from(line).unwrap_or(u32::MAX),
        col: u32::try_from(col).unwrap_or(u32::MAX),
        len: 1,
    }
}

/// The largest char boundary of `s` at or below `i`.
fn floor_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Parses and checks the tables file against the model's parameter names.
///
/// # Errors
///
/// The TOML error, or every inconsistency found (unknown parameter, row of the wrong length), as
/// `file:line:col` diagnostics.
pub fn parse(src: &str, file: &str, params: &[String]) -> Result<TablesFile, Diagnostics> {
    let diag = |span: Span, message: String| Diagnostic {
        file: file.to_string(),
        span,
        message,
    };
    let data: TablesFile = toml::from_str(src).map_err(|e| {
        let span = e.span().map_or(Span::default(), |r| line_col(src, r.start));
        Diagnostics(vec![diag(span, e.message().trim().to_string())])
    })?;
    let mut diags = Vec::new();
    let n = data.times.get_ref().len();
    if n == 0 {
        diags.push(diag(
            line_col(src, data.times.span().start),
            "'times' is empty".into(),
        ));
    }
    if let Some(bad) = data
        .times
        .get_ref()
        .iter()
        .find(|t| !t.is_finite() || **t < 0.0)
    {
        diags.push(diag(
            line_col(src, data.times.span().start),
            format!("time {bad} is not a finite non-negative number"),
        ));
    }
    for t in &data.tables {
        for r in &t.random {
            if !params.iter().any(|p| p == r.get_ref()) {
                diags.push(diag(
                    line_col(src, r.span().start),
                    format!(
                        "table {}: '{}' is not a parameter of the model; parameters: {}",
                        t.number,
                        r.get_ref(),
                        params.join(", ")
                    ),
                ));
            }
        }
        if let Some(e) = t.exponent.as_deref().filter(|e| *e != "e" && *e != "E") {
            diags.push(diag(
                Span::default(),
                format!("table {}: exponent \"{e}\" is not \"e\" or \"E\"", t.number),
            ));
        }
        if !(t.cov.is_finite() && t.cov >= 0.0) {
            diags.push(diag(
                Span::default(),
                format!(
                    "table {}: cov {} is not a non-negative number",
                    t.number, t.cov
                ),
            ));
        }
        let lengths = t
            .rows
            .iter()
            .map(|r| (&r.sd, format!("row '{}'", r.method)))
            .chain(
                t.relative_error
                    .iter()
                    .map(|e| (e, "relative_error".to_string())),
            );
        for (v, what) in lengths {
            if v.get_ref().len() != n {
                diags.push(diag(
                    line_col(src, v.span().start),
                    format!(
                        "table {}: {what} has {} values but 'times' has {n}",
                        t.number,
                        v.get_ref().len()
                    ),
                ));
            }
        }
    }
    if diags.is_empty() {
        Ok(data)
    } else {
        Err(Diagnostics(diags))
    }
}
