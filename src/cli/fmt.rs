//! Number formatting for tables: everything to 4 significant digits.

use std::time::Duration;

/// `v` in scientific notation with 4 significant digits (`-1.234e-3`); `-` for NaN.
pub fn sci(v: f64) -> String {
    if v.is_nan() {
        return "-".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    format!("{v:.3e}")
}

/// `v` with 4 significant digits in positional notation (`0.1234`, `12.34`, `1234`).
pub fn sig(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    if v.abs() >= 1e15 {
        // positional notation would print every digit of a huge number
        return sci(v);
    }
    let d = v.abs().log10().floor() as i32;
    let decimals = (3 - d).max(0) as usize;
    let s = format!("{v:.decimals$}");
    // rounding can add a digit (9.9996 -> 10.000): redo with one decimal less
    let digits = s.chars().filter(char::is_ascii_digit).count();
    let leading_zeros = if d < 0 { (-d) as usize } else { 0 };
    if decimals > 0 && digits > 4 + leading_zeros {
        return format!("{v:.prec$}", prec = decimals - 1);
    }
    s
}

/// A general number: positional with 4 significant digits between 1e-3 and 1e5, scientific
/// otherwise.
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-3..1e5).contains(&a) {
        sig(v)
    } else {
        sci(v)
    }
}

/// A relative error as a percentage with 4 significant digits (`0.1234%`); `-` if undefined.
pub fn pct(v: Option<f64>) -> String {
    match v {
        Some(v) if v.is_finite() && v != 0.0 && (100.0 * v).abs() < 1e-3 => {
            format!("{}%", sci(100.0 * v))
        }
        Some(v) if v.is_finite() => format!("{}%", sig(100.0 * v)),
        _ => "-".into(),
    }
}

/// `(a - b) / |b|`, `None` when `b` is 0 or either is not finite.
pub fn rel(a: f64, b: f64) -> Option<f64> {
    (b != 0.0 && a.is_finite() && b.is_finite()).then(|| (a - b) / b.abs())
}

/// A duration in ms below 1 s, else in s, 4 significant digits.
pub fn duration(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 1.0 {
        format!("{} ms", sig(s * 1e3))
    } else {
        format!("{} s", sig(s))
    }
}

/// Milliseconds as `f64`.
pub fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Left-aligned first column, right-aligned others, columns separated by two spaces.
pub fn table(rows: &[Vec<String>]) -> String {
    aligned(rows, false)
}

/// Every column left-aligned, separated by two spaces.
pub fn table_left(rows: &[Vec<String>]) -> String {
    aligned(rows, true)
}

fn aligned(rows: &[Vec<String>], left: bool) -> String {
    let ncol = rows.iter().map(Vec::len).max().unwrap_or(0);
    let mut width = vec![0; ncol];
    for r in rows {
        for (i, c) in r.iter().enumerate() {
            width[i] = width[i].max(c.chars().count());
        }
    }
    let mut out = String::new();
    for r in rows {
        let mut line = String::new();
        for (i, c) in r.iter().enumerate() {
            let pad = width[i] - c.chars().count();
            if i == 0 || left {
                if i > 0 {
                    line.push_str("  ");
                }
                line.push_str(c);
                line.push_str(&" ".repeat(pad));
            } else {
                line.push_str("  ");
                line.push_str(&" ".repeat(pad));
                line.push_str(c);
            }
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}
