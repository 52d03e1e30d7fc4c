//! `vbi exceed`: the probability that the response exceeds a limit (FORM, crude Monte Carlo,
//! importance sampling at the design point), as a table and JSON.

use clap::{Args, ValueEnum};
use vbi_core::analysis::form::{self, ExceedMethods, ExceedReport, Quantity, Sampling};

use super::fmt::{self, sci, table, table_left};
use super::output::{create_dir, lock_dir, uninterrupted, write_atomic};
use super::progress::with_progress;
use super::{CliError, Format, RunArgs};

/// What `--of` limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Default)]
pub enum QuantityArg {
    /// The largest |W| over the run's times (default 0 to L/v; --t-end, --dt, --times).
    #[default]
    Peak,
    /// The dynamic amplification factor: the peak over the static peak of a crawling crossing.
    Daf,
    /// |W| at one time (--t).
    At,
}

/// A method of `--method`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// FORM: the design point by improved HL-RF on the generated gradient.
    Form,
    /// Crude Monte Carlo (--samples, --seed).
    Mc,
    /// Importance sampling at FORM's design point (--samples, --seed).
    Is,
}

/// Options of `vbi exceed`.
#[derive(Args, Debug, Clone)]
pub struct ExceedArgs {
    /// The limit: failure is the quantity above it (m for |W|, the unit of --quantity, 1 for
    /// the DAF).
    #[arg(long, allow_hyphen_values = true)]
    pub limit: f64,
    /// What the limit is on: the peak of |W| (or of --quantity's response), the DAF, or the
    /// value at one time.
    #[arg(long = "of", value_enum, default_value_t = QuantityArg::Peak)]
    pub of: QuantityArg,
    /// The time of `--of at`, in s.
    #[arg(long, allow_hyphen_values = true)]
    pub t: Option<f64>,
    /// The methods, e.g. form,mc,is (importance sampling runs FORM for its design point).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = vec![MethodArg::Form])]
    pub method: Vec<MethodArg>,
    /// The model, the parameters, the grid and the sampling (`--samples`, `--seed`), as for
    /// `vbi run`; the results go to `exceed.json` and `exceed.txt` in `--out`.
    #[command(flatten)]
    pub run: RunArgs,
}

impl ExceedArgs {
    /// The quantity, `--t` checked against it.
    fn quantity(&self) -> Result<Quantity, CliError> {
        match (self.of, self.t) {
            (QuantityArg::At, Some(t)) if !(t.is_finite() && t >= 0.0) => {
                Err(CliError::Input(format!(
                    "--t {t}: the time of the limited response must be a finite number of \
                     seconds >= 0 (t = 0 is when the vehicle enters the span)"
                )))
            }
            (QuantityArg::At, Some(t)) => Ok(Quantity::At { t }),
            (QuantityArg::At, None) => Err(CliError::Input(
                "--of at needs the time: give --t, e.g. --t 3.6".into(),
            )),
            (_, Some(t)) => Err(CliError::Input(format!(
                "--t {t} is the time of --of at; the peak and the DAF are over the run's \
                 window (--t-end, --dt, --times)"
            ))),
            (QuantityArg::Peak, None) => Ok(Quantity::Peak),
            (QuantityArg::Daf, None) => Ok(Quantity::Daf),
        }
    }

    /// The methods.
    fn methods(&self) -> ExceedMethods {
        ExceedMethods {
            form: self.method.contains(&MethodArg::Form),
            monte_carlo: self.method.contains(&MethodArg::Mc),
            importance_sampling: self.method.contains(&MethodArg::Is),
        }
    }
}

/// Resolves the options into a study (as `vbi run` does) and computes the probability.
/// `progress` shows a bar for the sampling methods (on a terminal, after a second).
pub fn compute(args: &ExceedArgs, progress: bool) -> Result<ExceedReport, CliError> {
    let quantity = args.quantity()?;
    if !args.limit.is_finite() {
        return Err(CliError::Input(format!(
            "--limit {}: the limit must be a finite number (m for |W|, the unit of --quantity, 1 for the DAF)",
            args.limit
        )));
    }
    if args.run.format == Format::Csv {
        return Err(CliError::Input(
            "--format csv: vbi exceed prints a table or JSON (--format table|json)".into(),
        ));
    }
    if args.run.design.is_some() {
        return Err(CliError::Input(
            "--design: vbi exceed samples plainly (Latin hypercube strata do not give the \
             binomial interval of a probability)"
                .into(),
        ));
    }
    let mut spec = args.run.study_spec()?;
    if let Quantity::At { t } = quantity {
        if args.run.times.is_some() {
            return Err(CliError::Input(
                "--times with --of at: the time is --t".into(),
            ));
        }
        spec.times = Some(vec![t]);
    }
    let model = super::run::load_for_quantity(&args.run, &spec)?;
    let study = spec.resolve(model.kernels())?;
    let methods = args.methods();
    let stages = usize::from(methods.monte_carlo) + usize::from(methods.importance_sampling);
    let samples = study.mc.samples;
    let report = with_progress(
        progress && stages > 0,
        samples * stages,
        "sampling",
        |bar| {
            let update = |m: Sampling, done: usize| {
                if let Some(bar) = bar {
                    let before = match m {
                        Sampling::ImportanceSampling if methods.monte_carlo => samples,
                        _ => 0,
                    };
                    bar(before + done);
                }
            };
            form::exceedance(&study, quantity, args.limit, methods, Some(&update))
        },
    )?;
    Ok(report)
}

/// The human-readable report; without `timings` it is deterministic.
pub fn render_table(r: &ExceedReport, timings: bool) -> String {
    let mut out = String::new();
    let unit = if r.unit == "-" || r.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", r.unit)
    };
    let window = match r.quantity {
        Quantity::At { .. } => String::new(),
        _ => format!(
            " over t = {} to {} s ({} times)",
            r.window.0, r.window.1, r.n_times
        ),
    };
    out.push_str(&format!(
        "model {} ({}): P({} > {}{unit}) at x = {} m{window}, {} modes\n",
        r.model,
        r.model_file,
        r.describe(),
        fmt::num(r.limit),
        r.x,
        r.modes
    ));
    out.push_str(&format!(
        "at the mean parameters: {} = {}{unit}\n",
        r.describe(),
        fmt::num(r.at_mean)
    ));
    let corr = if r.correlations.is_empty() {
        "independent".to_string()
    } else {
        r.correlations
            .iter()
            .map(|c| format!("r({}, {}) = {}", c.between[0], c.between[1], c.r))
            .collect::<Vec<_>>()
            .join(", ")
    };
    out.push_str(&format!(
        "random parameters ({}, {corr}):\n",
        r.random.len()
    ));
    let mut rows: Vec<Vec<String>> = vec![];
    let f = r.form.as_ref();
    for (k, p) in r.random.iter().enumerate() {
        let mut row = vec![
            format!("  {}", p.name),
            format!("mean {} {}", fmt::num(p.mean), p.unit),
            format!("sd {}", fmt::num(p.sd)),
            p.dist.as_str().to_string(),
        ];
        if let Some(f) = f {
            row.push(format!("design point {}", fmt::num(f.design[k])));
            row.push(format!("u* {}", fmt::sig(f.design_u[k])));
            row.push(format!("alpha^2 {}", fmt::sig(f.importance[k])));
        }
        rows.push(row);
    }
    out.push_str(&table_left(&rows));
    out.push('\n');
    let mut rows = vec![vec![
        "method".to_string(),
        "P".into(),
        "95% CI".into(),
        "beta".into(),
        "evaluations".into(),
        "samples failing".into(),
    ]];
    if let Some(f) = f {
        rows.push(vec![
            "  FORM".into(),
            sci(f.probability),
            "-".into(),
            fmt::sig(f.beta),
            format!("{} ({} iterations)", f.evaluations, f.iterations),
            "-".into(),
        ]);
    }
    if let Some(s) = &r.sorm {
        let (p, beta) = match s.probability {
            Some(p) => (sci(p), fmt::sig(-vbi_core::stats::std_normal_quantile(p))),
            None => ("-".into(), "-".into()),
        };
        rows.push(vec![
            "  SORM (Breitung)".into(),
            p,
            "-".into(),
            beta,
            format!("+{} (curvatures)", s.evaluations),
            "-".into(),
        ]);
    }
    for s in [&r.monte_carlo, &r.importance_sampling]
        .into_iter()
        .flatten()
    {
        rows.push(vec![
            format!("  {}", s.method.label()),
            sci(s.probability),
            format!("{} .. {}", sci(s.ci95.0), sci(s.ci95.1)),
            if s.beta.is_finite() {
                fmt::sig(s.beta)
            } else {
                "-".into()
            },
            s.evaluations.to_string(),
            format!("{} of {}", s.failures, s.accepted),
        ]);
    }
    out.push_str(&table(&rows));
    if let Some(e) = &r.envelope {
        out.push_str(&format!(
            "at the design point the peak is at t = {} s{}\n",
            e.time,
            match e.rival_time {
                Some(t) => format!(
                    ", its nearest separate rival at t = {t} s ({:.2}% lower)",
                    e.gap * 100.0
                ),
                None => String::new(),
            }
        ));
    }
    if timings {
        let names = ["FORM (with SORM)", "Monte Carlo", "importance sampling"];
        let parts: Vec<String> = names
            .iter()
            .zip(r.timing_ms)
            .filter_map(|(n, t)| t.map(|t| format!("{n} {}", fmt::sig(t) + " ms")))
            .collect();
        if !parts.is_empty() {
            out.push_str(&format!("\ntiming: {}\n", parts.join(", ")));
        }
    }
    out
}

/// The JSON report (documented in `docs/cli.md`); `timing_ms` null unless `timings`.
pub fn to_json(r: &ExceedReport, timings: bool) -> Result<String, CliError> {
    serde_json::to_value(r)
        .map(|mut v| {
            if !timings {
                v["timing_ms"] = serde_json::Value::Null;
            }
            v
        })
        .and_then(|v| serde_json::to_string_pretty(&v))
        .map_err(|e| CliError::Failure(format!("cannot encode JSON: {e}")))
}

/// `vbi exceed`.
pub fn execute(args: &ExceedArgs) -> Result<(), CliError> {
    let report = compute(args, true)?;
    for w in &report.warnings {
        eprintln!("warning: {}", w.message);
    }
    let timings = !args.run.no_timings;
    let dir = &args.run.out;
    let json = to_json(&report, timings)?;
    let text = render_table(&report, timings);
    uninterrupted(|| -> Result<(), CliError> {
        create_dir(dir)?;
        let _lock = lock_dir(dir)?;
        write_atomic(&dir.join("exceed.json"), json.as_bytes())?;
        write_atomic(&dir.join("exceed.txt"), text.as_bytes())
    })?;
    match args.run.format {
        Format::Json => println!("{json}"),
        _ => {
            print!("{text}");
            println!("wrote {}: exceed.json, exceed.txt", dir.display());
        }
    }
    Ok(())
}
