//! `vbi sweep`: the peak of `|W|` and the DAF against the speed with first-order bands and the
//! critical speeds (`docs/sweep.md`); a summary on stdout, `sweep.csv`, `critical_speeds.csv`,
//! `sweep.json` and the figure `sweep.png`/`.svg` in the output folder.

use std::path::{Path, PathBuf};

use clap::Args;
use vbi_core::analysis::sweep::{CriticalKind, SweepPoint, SweepReport, SweepSpec};
use vbi_core::analysis::{RoadKind, Vehicle};

use super::fmt::{self, sci, sig, table};
use super::output::{create_dir, lock_dir, uninterrupted, write_atomic};
use super::plot::{Figure, Panel, Series, Style};
use super::progress::with_progress_of;
use super::{Builtin, CliError, Format, Model, ModelArgs, RoadArgs, RunArgs};

/// The default number of speeds.
pub const DEFAULT_STEPS: usize = 200;

/// Options of `vbi sweep`.
#[derive(Args, Debug, Clone)]
pub struct SweepArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The speeds in m/s: a range `A..B` (with --steps speeds from A to B, both included), or one
    /// speed.
    #[arg(long, value_name = "A..B", value_parser = parse_range, allow_hyphen_values = true)]
    pub v: (f64, f64),
    /// The number of speeds, evenly spaced over the range.
    #[arg(long, default_value_t = DEFAULT_STEPS, allow_hyphen_values = true)]
    pub steps: usize,
    /// Free vibration after the exit in s, part of each speed's window (default: one natural
    /// period of the first mode at the means).
    #[arg(long, allow_hyphen_values = true)]
    pub after: Option<f64>,
    /// Position along the span in m (default: midspan, L/2).
    #[arg(long, allow_hyphen_values = true)]
    pub x: Option<f64>,
    /// Number of modes (default 10).
    #[arg(long, allow_hyphen_values = true)]
    pub modes: Option<u32>,
    /// Time step of each speed's output grid in s (default 0.01).
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// The random parameters, e.g. m_s,E,L (default: those with a spread in the model file).
    #[arg(long, value_delimiter = ',')]
    pub random: Option<Vec<String>>,
    /// Coefficient of variation of every random parameter (default: each one's own).
    #[arg(long, allow_hyphen_values = true)]
    pub cov: Option<f64>,
    /// Scenario file (TOML), as for `vbi run` (its `[run]` times, t-end and samples are not
    /// used).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    #[command(flatten)]
    pub road: RoadArgs,
    /// Largest integration step in s of a coupled vehicle (default: see docs/vehicles.md).
    #[arg(long, allow_hyphen_values = true)]
    pub step: Option<f64>,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "vbi-sweep")]
    pub out: PathBuf,
    /// What to print on stdout.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
}

/// `A..B` or `A` (clap's value parser of `--v`).
pub fn parse_range(s: &str) -> Result<(f64, f64), String> {
    let num = |t: &str| {
        t.trim()
            .parse::<f64>()
            .map_err(|_| format!("'{t}' is not a speed in m/s (the range is A..B, e.g. 1..40)"))
    };
    match s.split_once("..") {
        Some((a, b)) => Ok((num(a)?, num(b)?)),
        None => {
            let v = num(s)?;
            Ok((v, v))
        }
    }
}

impl SweepArgs {
    /// The options `vbi run` shares with `vbi sweep`, as `vbi run`'s (so that the study is
    /// built by the same code).
    fn run_args(&self) -> RunArgs {
        RunArgs {
            model: self.model.clone(),
            x: self.x,
            modes: self.modes,
            dt: self.dt,
            random: self.random.clone(),
            cov: self.cov,
            scenario: self.scenario.clone(),
            road: self.road.clone(),
            step: self.step,
            ..RunArgs::default()
        }
    }

    /// The sweep's settings: the study's (as `vbi run` reads them) and the speeds.
    pub fn sweep_spec(&self) -> Result<SweepSpec, CliError> {
        let steps = if self.v.0 == self.v.1 && self.steps == DEFAULT_STEPS {
            1
        } else {
            self.steps
        };
        Ok(SweepSpec {
            study: self.run_args().study_spec()?,
            v_min: self.v.0,
            v_max: self.v.1,
            steps,
            after: self.after,
        })
    }
}

/// Resolves the options and runs the sweep (`progress`: a bar over the speeds on a terminal).
pub fn compute(args: &SweepArgs, progress: bool) -> Result<SweepReport, CliError> {
    let spec = args.sweep_spec()?;
    let vehicle = spec.study.vehicle()?;
    let road = spec.study.road_settings()?.kind();
    let model = Model::load_for(&args.model, vehicle, road)?;
    let k = model.kernels();
    // a coupled vehicle's static response is the moving force's of the same weight
    let statik = k
        .coupled()
        .map(|_| Builtin::of(Vehicle::MovingForce, RoadKind::Smooth).kernels);
    let sweep = spec.resolve(k, statik)?;
    let total = sweep.speeds.len();
    Ok(with_progress_of(progress, total, "speeds", "sweep", |p| {
        let report = |done: usize, _: usize| {
            if let Some(p) = p {
                p(done);
            }
        };
        sweep.run(Some(&report))
    })?)
}

/// A CSV number (empty for a non-finite one).
fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:e}")
    } else {
        String::new()
    }
}

/// One row per speed (columns in `docs/sweep.md`).
pub fn to_csv(r: &SweepReport) -> String {
    let mut out = String::from(
        "v,alpha,t_end,points,peak_mean,peak_sd,peak_minus_2sd,peak_minus_1sd,peak_plus_1sd,\
         peak_plus_2sd,peak_value,peak_time,after_exit,daf_mean,daf_sd,daf_minus_2sd,\
         daf_minus_1sd,daf_plus_1sd,daf_plus_2sd,rival_time,rival_magnitude,rival_gap_in_sd,\
         envelope\n",
    );
    for p in &r.points {
        let m = |x: &vbi_core::analysis::sweep::Moments| {
            [
                x.mean,
                x.sd,
                x.minus_2sd,
                x.minus_1sd,
                x.plus_1sd,
                x.plus_2sd,
            ]
            .map(num)
        };
        let mut row = vec![
            format!("{}", p.v),
            num(p.alpha),
            num(p.t_end),
            p.points.to_string(),
        ];
        row.extend(m(&p.peak));
        row.extend([
            num(p.peak_value),
            num(p.peak_time),
            u8::from(p.after_exit).to_string(),
        ]);
        row.extend(m(&p.daf));
        match &p.rival {
            Some(rv) => row.extend([num(rv.time), num(rv.magnitude), num(rv.gap_in_sd)]),
            None => row.extend([String::new(), String::new(), String::new()]),
        }
        row.push(u8::from(p.envelope).to_string());
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// The critical speeds as CSV.
pub fn critical_csv(r: &SweepReport) -> String {
    let mut out = String::from("kind,mode,order,v,alpha,in_range\n");
    for c in &r.critical_speeds {
        out.push_str(&format!(
            "{},{},{},{},{},{}\n",
            kind_name(c.kind),
            c.mode,
            c.order,
            num(c.v),
            num(c.alpha),
            u8::from(c.in_range)
        ));
    }
    out
}

fn kind_name(k: CriticalKind) -> &'static str {
    match k {
        CriticalKind::Resonance => "resonance",
        CriticalKind::Cancellation => "cancellation",
    }
}

/// The JSON report (keys in `docs/sweep.md`; NaN and infinities become `null`).
pub fn to_json(r: &SweepReport) -> Result<String, CliError> {
    serde_json::to_value(r)
        .and_then(|v| serde_json::to_string_pretty(&v))
        .map_err(|e| CliError::Failure(format!("cannot encode JSON: {e}")))
}

/// The summary printed on stdout.
pub fn render_table(r: &SweepReport) -> String {
    let mut out = String::new();
    let (first, last) = match (r.points.first(), r.points.last()) {
        (Some(a), Some(b)) => (a.v, b.v),
        _ => (f64::NAN, f64::NAN),
    };
    out.push_str(&format!(
        "model {} ({}): peak of |W| at x = {} m, {} modes, {} speeds from {} to {} m/s\n",
        r.model,
        r.model_file,
        r.x,
        r.modes,
        r.points.len(),
        first,
        last
    ));
    out.push_str(&format!(
        "window per speed: the crossing L/v and {} s of free vibration after the exit{}, step {} s\n",
        sig(r.after),
        if r.after_default {
            " (one period of mode 1)"
        } else {
            ""
        },
        r.dt
    ));
    if let Some(road) = &r.road {
        out.push_str(&format!(
            "rough road: one realisation (A_r = {} m^3/rad, {} harmonics, road seed {})\n",
            fmt::num(road.a_r),
            road.harmonics,
            road.seed
        ));
    }
    let random: Vec<String> = r
        .random
        .iter()
        .map(|p| format!("{} (sd {})", p.name, fmt::num(p.sd)))
        .collect();
    out.push_str(&format!(
        "random parameters: {}\n",
        if random.is_empty() {
            "none".to_string()
        } else {
            random.join(", ")
        }
    ));
    out.push_str(&format!(
        "static peak ({}, at a crawl): {} m, SD {} m\n",
        r.static_model,
        sci(r.static_peak.mean),
        sci(r.static_peak.sd)
    ));
    let f: Vec<String> = r
        .frequencies
        .iter()
        .map(|w| format!("{} Hz", sig(w / std::f64::consts::TAU)))
        .collect();
    out.push_str(&format!("bridge frequencies f_1..f_3: {}\n", f.join(", ")));
    out.push_str("critical speeds (m/s):\n");
    for c in &r.critical_speeds {
        let what = match c.kind {
            CriticalKind::Resonance => format!("resonance of mode {} (j = {})", c.mode, c.order),
            CriticalKind::Cancellation => format!(
                "cancellation, mode 1 (crossing = {} half periods)",
                2 * c.order - 1
            ),
        };
        out.push_str(&format!(
            "  {:>8}  alpha {:<6}  {what}{}\n",
            sig(c.v),
            sig(c.alpha),
            if c.in_range {
                ""
            } else {
                " (outside the range)"
            }
        ));
    }
    if let Some(m) = r.max_daf() {
        out.push_str(&format!(
            "largest mean DAF: {} (SD {}) at v = {} m/s (alpha {}), peak {} m at t = {} s\n",
            sig(m.daf.mean),
            sci(m.daf.sd),
            sig(m.v),
            sig(m.alpha),
            sci(m.peak.mean),
            sig(m.peak_time)
        ));
    }
    out.push('\n');
    let mut rows = vec![[
        "v [m/s]", "alpha", "peak [m]", "SD", "t [s]", "DAF", "SD", "envelope",
    ]
    .map(String::from)
    .to_vec()];
    let every = r.points.len().div_ceil(20).max(1);
    let row = |p: &SweepPoint| {
        vec![
            sig(p.v),
            sig(p.alpha),
            sci(p.peak.mean),
            sci(p.peak.sd),
            sig(p.peak_time),
            sig(p.daf.mean),
            sci(p.daf.sd),
            if p.envelope { "ok" } else { "rival" }.to_string(),
        ]
    };
    for (i, p) in r.points.iter().enumerate() {
        if i % every == 0 || i + 1 == r.points.len() {
            rows.push(row(p));
        }
    }
    out.push_str(&table(&rows));
    if every > 1 {
        out.push_str(&format!(
            "(every {every}th speed; all of them in sweep.csv)\n"
        ));
    }
    out
}

/// Vertical markers at the critical speeds in the range, from `lo` to `hi`.
fn markers(r: &SweepReport, lo: f64, hi: f64) -> Vec<Series> {
    let mut out = vec![];
    let mut labelled = [false; 2];
    for c in r.critical_speeds.iter().filter(|c| c.in_range) {
        let (i, color, label) = match c.kind {
            CriticalKind::Resonance => (0, 1, "resonance j pi v/L = omega_k"),
            CriticalKind::Cancellation => (1, 4, "cancellation (mode 1)"),
        };
        out.push(Series {
            label: if labelled[i] {
                String::new()
            } else {
                label.to_string()
            },
            color,
            style: Style::Dashed,
            x: vec![c.v, c.v],
            y: vec![lo, hi],
        });
        labelled[i] = true;
    }
    out
}

/// The figure: mean peak and DAF with their +-1 and +-2 SD bands against the speed, the
/// critical speeds marked.
pub fn figure(r: &SweepReport) -> Figure {
    let v: Vec<f64> = r.points.iter().map(|p| p.v).collect();
    let panel = |title: String,
                 y_label: &str,
                 get: &dyn Fn(&SweepPoint) -> vbi_core::analysis::sweep::Moments,
                 reference: (f64, &str)| {
        let m: Vec<_> = r.points.iter().map(get).collect();
        let col = |f: fn(&vbi_core::analysis::sweep::Moments) -> f64| -> Vec<f64> {
            m.iter().map(f).collect()
        };
        let lo = col(|x| x.minus_2sd)
            .into_iter()
            .chain([reference.0])
            .fold(f64::INFINITY, f64::min);
        let hi = col(|x| x.plus_2sd)
            .into_iter()
            .chain([reference.0])
            .fold(f64::NEG_INFINITY, f64::max);
        let mut series = vec![
            Series {
                label: "mean +- 2 SD".into(),
                color: 0,
                style: Style::Band(col(|x| x.plus_2sd)),
                x: v.clone(),
                y: col(|x| x.minus_2sd),
            },
            Series {
                label: "mean +- SD".into(),
                color: 0,
                style: Style::Band(col(|x| x.plus_1sd)),
                x: v.clone(),
                y: col(|x| x.minus_1sd),
            },
            Series {
                label: "mean (first order)".into(),
                color: 0,
                style: Style::Line,
                x: v.clone(),
                y: col(|x| x.mean),
            },
        ];
        if let (Some(a), Some(b)) = (v.first(), v.last()) {
            series.push(Series {
                label: reference.1.to_string(),
                color: 7,
                style: Style::Dashed,
                x: vec![*a, *b],
                y: vec![reference.0, reference.0],
            });
        }
        series.extend(markers(r, lo, hi));
        // headroom above the curves for the legend: one point draws no line
        series.push(Series {
            label: String::new(),
            color: 7,
            style: Style::Line,
            x: v.first().copied().into_iter().collect(),
            y: vec![hi + 0.45 * (hi - lo)],
        });
        Panel {
            title,
            x_label: "v [m/s]".into(),
            y_label: y_label.into(),
            series,
        }
    };
    let peak = panel(
        format!("peak of |W| at x = {} m against the speed", r.x),
        "max |W| [m]",
        &|p| p.peak,
        (r.static_peak.mean, "static peak"),
    );
    let first = r
        .critical_speeds
        .iter()
        .find(|c| c.kind == CriticalKind::Resonance && c.mode == 1);
    let beyond = match first {
        Some(c) if !c.in_range => format!(" (first resonance v_cr = {} m/s)", sig(c.v)),
        _ => String::new(),
    };
    let daf = panel(
        format!("dynamic amplification factor (peak / static peak){beyond}"),
        "DAF [-]",
        &|p| p.daf,
        (1.0, "DAF = 1"),
    );
    Figure {
        panels: vec![peak, daf],
        cols: 1,
        panel_size: (1000, 420),
    }
}

/// Writes `sweep.csv`, `critical_speeds.csv`, `sweep.json` and the figure into `dir` (locked
/// while written, each file atomically); returns the file names.
pub fn write_files(r: &SweepReport, dir: &Path) -> Result<Vec<String>, CliError> {
    create_dir(dir)?;
    let _lock = lock_dir(dir)?;
    let mut files = vec![];
    for (name, text) in [
        ("sweep.csv", to_csv(r)),
        ("critical_speeds.csv", critical_csv(r)),
        ("sweep.json", to_json(r)?),
    ] {
        write_atomic(&dir.join(name), text.as_bytes())?;
        files.push(name.to_string());
    }
    files.extend(figure(r).write(dir, "sweep")?);
    Ok(files)
}

/// `vbi sweep`.
pub fn execute(args: &SweepArgs) -> Result<(), CliError> {
    let report = compute(args, true)?;
    for w in &report.warnings {
        eprintln!("warning: {}", w.message);
    }
    let files = uninterrupted(|| write_files(&report, &args.out))?;
    match args.format {
        Format::Table => {
            print!("{}", render_table(&report));
            println!("wrote {}: {}", args.out.display(), files.join(", "));
        }
        Format::Json => println!("{}", to_json(&report)?),
        Format::Csv => print!("{}", to_csv(&report)),
    }
    Ok(())
}
