//! Limits checked before the work: every size a user can give (harmonics, samples of a design
//! that stores them, time points, modes, integration steps, file sizes) is bounded by what the
//! machine can do, a memory budget and a time estimate, and refused with a message that names
//! the option, the value, the estimate and the way out, before anything is computed.
//!
//! The estimates are deliberately rough (a factor of two either way): the costs per unit of work
//! are those measured with the release build on a 2-core machine (the figures of `docs/cli.md`),
//! the memory the largest buffers a run holds. They only have to tell a run that takes seconds
//! or minutes from one that would take days or exhaust the memory.

use std::io::Read;
use std::path::Path;

use super::error::AnalysisError;

/// The memory a run may plan to use, in bytes (the road bank's budget too).
pub const MEMORY_BUDGET: f64 = (4u64 << 30) as f64;
/// The CPU time a run may be estimated to take, in s (two hours, about an hour of wall time on 2
/// cores; longer work is refused with the estimate, shorter work shows progress and can be
/// interrupted).
pub const TIME_BUDGET_S: f64 = 2.0 * 3600.0;
/// The largest model, formulas or scenario file read, in bytes (the shipped ones are a few kB).
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// CPU time of one value-only evaluation per mode and time point of a closed-form model, in s
/// (0.3 ms for 10 modes and 801 times).
const S_PER_MODE_POINT: f64 = 40e-9;
/// CPU time per road harmonic, mode and time point of a rough-road evaluation, in s (3.5 ms for
/// 240 harmonics, 10 modes and 801 times).
const S_PER_HARMONIC_MODE_POINT: f64 = 2e-9;
/// CPU time per mode and integration step of a coupled model (about 3 ms for 10 modes and a few
/// thousand steps), in s.
const S_PER_MODE_STEP: f64 = 150e-9;

/// One size a user gave, for messages: `--modes 4294967295`, `[run] samples = 5` in a file.
#[derive(Clone, Debug, PartialEq)]
pub struct Size {
    /// As the user wrote it (the option or the file's key and its value).
    pub label: String,
    /// Its value.
    pub value: f64,
    /// Its default value (the size that drives an estimate is the one furthest above it).
    pub default: f64,
    /// The way out, e.g. `use fewer modes (--modes)`.
    pub fix: String,
}

/// What a study will do, as far as its cost is concerned.
#[derive(Clone, Debug, PartialEq)]
pub struct Workload {
    /// Time points of the output grid.
    pub points: f64,
    /// Modes.
    pub modes: f64,
    /// Integration steps of a coupled model (0 for a closed-form one).
    pub steps: f64,
    /// Road harmonics (0 on a smooth road).
    pub harmonics: f64,
    /// Random parameters.
    pub random: f64,
    /// Value-only evaluations: Monte Carlo samples plus the finite-difference points.
    pub value_evaluations: f64,
    /// Gradient and Hessian evaluations, as value-only equivalents.
    pub derivative_evaluations: f64,
    /// Samples the Monte Carlo design stores (Latin hypercube), else 0.
    pub stored_samples: f64,
    /// The sizes given, each with where it came from.
    pub sizes: Vec<Size>,
}

/// A readable amount of bytes: `512 MiB`, `96 GiB`.
pub fn bytes(b: f64) -> String {
    let units = ["bytes", "kiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    if u + 1 == units.len() && v >= 1024.0 {
        return format!("{} {}", super::error::Num(v), units[u]);
    }
    format!("{:.0} {}", v, units[u])
}

/// A readable duration: `40 s`, `12 min`, `3.5 h`, `15 days`, `4e9 years`.
pub fn duration(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 2.0 * 3600.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 2.0 * 86400.0 {
        let h = format!("{:.1}", s / 3600.0);
        format!("{} h", h.trim_end_matches(".0"))
    } else if s < 730.0 * 86400.0 {
        format!("{:.0} days", s / 86400.0)
    } else {
        format!(
            "{} years",
            super::error::Num((s / (365.25 * 86400.0)).round())
        )
    }
}

impl Workload {
    /// The estimated CPU time, in s.
    pub fn cpu_seconds(&self) -> f64 {
        let per_eval = if self.steps > 0.0 {
            self.modes.max(1.0) * self.steps.max(self.points) * S_PER_MODE_STEP
        } else {
            self.modes * self.points * S_PER_MODE_POINT
        } + self.harmonics * self.modes * self.points * S_PER_HARMONIC_MODE_POINT;
        per_eval * (self.value_evaluations + self.derivative_evaluations)
    }

    /// The estimated memory, in bytes: the Hessian history (one value, gradient and Hessian
    /// entry per time point, held by several buffers, the reports and the plots: about 1.8 kB
    /// per time point measured with 5 random parameters), the road's responses per harmonic and
    /// time point with their gradients, and a Latin hypercube's stored samples.
    pub fn memory_bytes(&self) -> f64 {
        let n = self.random;
        let outputs = 1.0 + n + n * n;
        let history = 8.0 * 8.0 * self.points * outputs;
        let road = 16.0 * self.harmonics * self.points * (1.0 + n);
        let design = 8.0 * self.stored_samples * n.max(1.0);
        history + road + design
    }

    /// The size furthest above its default (the one to reduce), if any was given.
    fn driver(&self) -> Option<&Size> {
        self.sizes
            .iter()
            .filter(|s| s.value > s.default)
            .max_by(|a, b| {
                let ra = a.value / a.default.max(1e-300);
                let rb = b.value / b.default.max(1e-300);
                ra.total_cmp(&rb)
            })
    }

    /// Refuses a workload over the memory budget or the time budget, naming the size that
    /// drives it, the estimate and the way out.
    pub fn check(&self) -> Result<(), AnalysisError> {
        let memory = self.memory_bytes();
        let cpu = self.cpu_seconds();
        let (what, estimate, budget) = if self.stored_samples > 0.0
            && 8.0 * self.stored_samples * self.random.max(1.0) > MEMORY_BUDGET
        {
            let s = self
                .sizes
                .iter()
                .find(|s| s.label.contains("samples"))
                .cloned();
            let label = s.map_or("the samples".to_string(), |s| s.label);
            return Err(AnalysisError::Setting(format!(
                "{label}: the Latin hypercube design stores every sample, about {} for {} random \
                 parameters, more than the {} allowed; use fewer samples or the plain design \
                 (--design plain), which streams them",
                bytes(8.0 * self.stored_samples * self.random.max(1.0)),
                self.random,
                bytes(MEMORY_BUDGET)
            )));
        } else if memory.is_nan() || memory > MEMORY_BUDGET {
            ("need about", bytes(memory), bytes(MEMORY_BUDGET))
        } else if cpu.is_nan() || cpu > TIME_BUDGET_S {
            (
                "take about",
                format!("{} of CPU", duration(cpu)),
                duration(TIME_BUDGET_S),
            )
        } else {
            return Ok(());
        };
        let shape = format!(
            "{} time points, {} modes{}{}, {} evaluations",
            super::error::Num(self.points),
            super::error::Num(self.modes),
            if self.steps > 0.0 {
                format!(", {} integration steps", super::error::Num(self.steps))
            } else {
                String::new()
            },
            if self.harmonics > 0.0 {
                format!(", {} road harmonics", super::error::Num(self.harmonics))
            } else {
                String::new()
            },
            super::error::Num((self.value_evaluations + self.derivative_evaluations).round()),
        );
        let (label, fix) = match self.driver() {
            Some(s) => (s.label.clone(), s.fix.clone()),
            None => (
                "the run".to_string(),
                "use fewer modes, time points or samples".to_string(),
            ),
        };
        Err(AnalysisError::Setting(format!(
            "{label}: the run would {what} {estimate} ({shape}), more than the {budget} allowed; \
             {fix}"
        )))
    }
}

/// Reads a text file of at most [`MAX_FILE_BYTES`]: refuses a larger one (or an endless one,
/// like `/dev/zero`) after reading one byte past the limit, a binary file (a NUL byte) and
/// invalid UTF-8 with the line and column of the first bad byte; a leading UTF-8 byte-order
/// mark is dropped. `what` names the file in messages (`the model file`).
pub fn read_text_file(path: &Path, what: &str) -> Result<String, AnalysisError> {
    let shown = path.display();
    let file = std::fs::File::open(path)
        .map_err(|e| AnalysisError::Setting(format!("cannot read {what} {shown}: {e}")))?;
    if file.metadata().is_ok_and(|m| m.is_dir()) {
        return Err(AnalysisError::Setting(format!(
            "cannot read {what} {shown}: it is a folder"
        )));
    }
    let mut bytes = Vec::new();
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| AnalysisError::Setting(format!("cannot read {what} {shown}: {e}")))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(AnalysisError::Setting(format!(
            "{what} {shown} is larger than {} (the shipped ones are a few kB): give a text file",
            bytes_exact(MAX_FILE_BYTES)
        )));
    }
    text_of(bytes, &shown.to_string(), what)
}

/// `1 MiB` for a power of two, else the count of bytes.
fn bytes_exact(b: u64) -> String {
    bytes(b as f64)
}

/// The text of `bytes` (see [`read_text_file`]); `name` is the file's name in messages.
pub fn text_of(mut bytes: Vec<u8>, name: &str, what: &str) -> Result<String, AnalysisError> {
    if bytes.starts_with(b"\xEF\xBB\xBF") {
        bytes.drain(..3);
    }
    if let Some(pos) = bytes.iter().position(|&b| b == 0) {
        let (line, col) = line_col(&bytes, pos);
        return Err(AnalysisError::Setting(format!(
            "{name}:{line}:{col}: a NUL byte: {what} must be a text file (this looks binary)"
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        let pos = e.utf8_error().valid_up_to();
        let bad = e.as_bytes()[pos];
        let (line, col) = line_col(e.as_bytes(), pos);
        AnalysisError::Setting(format!(
            "{name}:{line}:{col}: invalid UTF-8 (byte 0x{bad:02x}): {what} must be UTF-8 text"
        ))
    })
}

/// The line and column (from 1, columns in characters) of byte `pos` of `bytes`.
fn line_col(bytes: &[u8], pos: usize) -> (usize, usize) {
    let before = &bytes[..pos];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    // invalid bytes before `pos` on the line count one column each
    let col = String::from_utf8_lossy(&bytes[start..pos]).chars().count() + 1;
    (line, col)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_errors_name_line_and_column() {
        let e = text_of(b"ab\ncd\xffe".to_vec(), "f.vbi", "the model file").unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.vbi:2:3: invalid UTF-8 (byte 0xff): the model file must be UTF-8 text"
        );
        let e = text_of(b"a\n\n  \0x".to_vec(), "f.vbi", "the model file").unwrap_err();
        assert!(e.to_string().starts_with("f.vbi:3:3: a NUL byte"), "{e}");
        let t = text_of(b"\xEF\xBB\xBFparam".to_vec(), "f", "x").expect("text");
        assert_eq!(t, "param");
    }

    #[test]
    fn endless_files_are_refused_after_the_limit() {
        #[cfg(unix)]
        {
            let e = read_text_file(Path::new("/dev/zero"), "the model file").unwrap_err();
            assert!(e.to_string().contains("larger than 1 MiB"), "{e}");
        }
    }

    #[test]
    fn readable_sizes() {
        assert_eq!(bytes(4.0 * 1024.0 * 1024.0 * 1024.0), "4 GiB");
        assert_eq!(duration(30.0), "30 s");
        assert_eq!(duration(3.0 * 86400.0), "3 days");
    }

    #[test]
    fn the_driving_size_is_named() {
        let w = Workload {
            points: 801.0,
            modes: 4294967295.0,
            steps: 0.0,
            harmonics: 0.0,
            random: 3.0,
            value_evaluations: 10000.0,
            derivative_evaluations: 10.0,
            stored_samples: 0.0,
            sizes: vec![
                Size {
                    label: "--modes 4294967295".into(),
                    value: 4294967295.0,
                    default: 10.0,
                    fix: "use fewer modes (--modes)".into(),
                },
                Size {
                    label: "--samples 20000".into(),
                    value: 20000.0,
                    default: 10000.0,
                    fix: "use fewer samples".into(),
                },
            ],
        };
        let e = w.check().unwrap_err().to_string();
        assert!(
            e.starts_with("--modes 4294967295: the run would take about"),
            "{e}"
        );
        assert!(e.contains("use fewer modes (--modes)"), "{e}");
        let ok = Workload { modes: 10.0, ..w };
        ok.check().expect("the default run fits");
    }
}
