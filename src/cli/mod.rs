//! The `vbi` command line: `run`, `paper`, `sweep`, `derive`, `check` (see `docs/cli.md`).
//!
//! Lives in the library so that tests can call the same code as the binary
//! ([`run::compute`], [`run::render_table`], [`paper::compute`], ...). Exit codes: 0 success,
//! 1 failure (writing output, a failed check), 2 bad input (options, scenario or model file,
//! parameters the model rejects); bad input never leaves output files behind.

pub mod exceed;
pub mod fmt;
pub mod output;
pub mod paper;
pub mod paper_common;
pub mod paper_coupled;
pub mod paper_pce;
pub mod paper_rough;
pub mod peak;
pub mod plot;
pub mod progress;
pub mod run;
pub mod sweep;
pub mod tools;

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::parser::ValueSource;
use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use vbi_core::analysis::{self, AnalysisError, Phases, RoadFlags, StudySpec, Vehicle};
use vbi_core::stats::Design;
use vbi_core::{Engine, Kernels};

use crate::models::{quarter_car, rough_road, smooth_road, sprung_mass};

pub use vbi_core::analysis::{
    DEFAULT_DT, DEFAULT_MODES, DEFAULT_ROAD_SEED, DEFAULT_SAMPLES, DEFAULT_SEED, TABLE_TIMES,
};

/// Why a command failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CliError {
    /// Bad input: exit code 2.
    #[error("{0}")]
    Input(String),
    /// Anything else: exit code 1.
    #[error("{0}")]
    Failure(String),
}

impl From<AnalysisError> for CliError {
    fn from(e: AnalysisError) -> Self {
        CliError::Input(e.to_string())
    }
}

impl CliError {
    /// The process exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Input(_) => 2,
            CliError::Failure(_) => 1,
        }
    }
}

/// Probabilistic dynamic analysis of a vehicle crossing a bridge.
#[derive(Parser, Debug)]
#[command(name = "vbi", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
// parsed once per process: the size of `RunArgs` does not matter
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Moments (first and second order, finite differences) and Monte Carlo of the response:
    /// a table on stdout, CSV, JSON and plots in the output folder.
    Run(RunArgs),
    /// Recompute the paper's sections 5.1 (Tables 3-9, Figures 2-6) and 5.2 (rough road,
    /// Figures 7-9) into a report folder.
    Paper(PaperArgs),
    /// The peak of |W| and the dynamic amplification factor against the speed, with
    /// first-order bands and the bridge's critical speeds (docs/sweep.md).
    Sweep(sweep::SweepArgs),
    /// Print the derived derivative formulas.
    Derive(DeriveArgs),
    /// Compare the generated gradient with central finite differences, parameter by parameter.
    Check(CheckArgs),
    /// Check a paper's printed formulas and tables against the derived ones (docs/audit.md).
    Audit(AuditArgs),
    /// The probability that the response (|W| at a time, its peak, the DAF) exceeds a limit:
    /// FORM, Monte Carlo, importance sampling (docs/form.md).
    Exceed(exceed::ExceedArgs),
}

/// Options of `vbi audit`.
#[derive(Args, Debug, Clone)]
pub struct AuditArgs {
    /// The formulas file (default: model/paper_formulas.vbf, built in).
    #[arg(long, value_name = "FILE")]
    pub formulas: Option<PathBuf>,
    /// The rough-road formulas, audited against the rough-road model (default:
    /// model/paper_formulas_rough.vbf, built in).
    #[arg(long, value_name = "FILE")]
    pub rough_formulas: Option<PathBuf>,
    /// The printed tables (default: model/paper_tables.toml, built in).
    #[arg(long, value_name = "FILE")]
    pub tables: Option<PathBuf>,
    /// Report times, in s (default 0.1, 0.2, ..., 8).
    #[arg(long, value_delimiter = ',')]
    pub times: Option<Vec<f64>>,
    /// Number of modes.
    #[arg(long, default_value_t = DEFAULT_MODES, allow_hyphen_values = true)]
    pub modes: u32,
    /// Random parameter points besides the means (at most 1000).
    #[arg(long, default_value_t = 3, allow_hyphen_values = true)]
    pub points: usize,
    /// Output format on stdout.
    #[arg(long, value_enum, default_value_t = AuditFormat::Markdown)]
    pub format: AuditFormat,
    /// Also write the report to this file (atomically).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// Output format of `vbi audit`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AuditFormat {
    Markdown,
    Json,
}

/// Output format of `vbi run` on stdout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Default)]
pub enum Format {
    /// A human-readable table.
    #[default]
    Table,
    /// One JSON object.
    Json,
    /// The time histories as CSV.
    Csv,
}

/// Monte Carlo sampling design.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DesignArg {
    /// Independent pseudo-random samples.
    Plain,
    /// Latin hypercube.
    Lhs,
}

impl From<DesignArg> for Design {
    fn from(d: DesignArg) -> Self {
        match d {
            DesignArg::Plain => Design::Plain,
            DesignArg::Lhs => Design::LatinHypercube,
        }
    }
}

/// The road surface of `vbi run`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Default)]
pub enum RoadKind {
    /// No roughness (`r = 0`): the built-in smooth-road model.
    #[default]
    Smooth,
    /// ISO 8608 roughness: the built-in rough-road model (paper eq 20).
    Rough,
}

/// How the phases of the roughness harmonics are treated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Default)]
pub enum PhasesArg {
    /// Random phases: moments over the parameters and the phases.
    #[default]
    Random,
    /// One realisation (from `--road-seed`): moments over the parameters for that road.
    Fixed,
}

impl From<PhasesArg> for Phases {
    fn from(p: PhasesArg) -> Self {
        match p {
            PhasesArg::Random => Phases::Random,
            PhasesArg::Fixed => Phases::Fixed,
        }
    }
}

impl From<RoadKind> for analysis::RoadKind {
    fn from(k: RoadKind) -> Self {
        match k {
            RoadKind::Smooth => analysis::RoadKind::Smooth,
            RoadKind::Rough => analysis::RoadKind::Rough,
        }
    }
}

/// The road options of `vbi run`.
#[derive(Args, Debug, Clone, Default)]
pub struct RoadArgs {
    /// Road surface: smooth, or rough (ISO 8608 roughness, the built-in rough-road model).
    #[arg(long, value_enum, default_value_t = RoadKind::Smooth)]
    pub road: RoadKind,
    /// ISO 8608 road class A..H (rough road; not with --a-r).
    #[arg(long, value_name = "A..H")]
    pub class: Option<String>,
    /// Roughness coefficient A_r in m^3/rad (rough road; default the paper's 2e-6).
    #[arg(long = "a-r", value_name = "A_R", allow_hyphen_values = true)]
    pub a_r: Option<f64>,
    /// Number of roughness harmonics (rough road; default 3 per metre of 2L: 240 for L = 40).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub harmonics: Option<i64>,
    /// Seed of the road realisation's phases (rough road with --phases fixed).
    #[arg(long = "road-seed", value_name = "S")]
    pub road_seed: Option<u64>,
    /// Random phases (moments over parameters and phases) or one fixed realisation.
    #[arg(long, value_enum)]
    pub phases: Option<PhasesArg>,
    /// Add the roughness-sensitivity term to the first-order variance (rough road, random
    /// phases; costs about one first-order evaluation per harmonic).
    #[arg(long)]
    pub sensitivity: bool,
    /// Whether `--road` was given on the command line (set by [`main`]; `road = Rough` counts
    /// as given either way). An explicit `--road smooth` overrides a scenario file's `[road]`.
    #[arg(skip)]
    pub road_given: bool,
}

impl RoadArgs {
    /// The road options given on the command line.
    pub fn flags(&self) -> RoadFlags {
        RoadFlags {
            kind: (self.road_given || self.road == RoadKind::Rough).then(|| self.road.into()),
            class: self.class.clone(),
            a_r: self.a_r,
            harmonics: self.harmonics,
            phases: self.phases.map(Into::into),
            seed: self.road_seed,
            sensitivity: self.sensitivity,
        }
    }
}

/// Options shared by the commands that evaluate a model.
#[derive(Args, Debug, Clone, Default)]
pub struct ModelArgs {
    /// A model file to use instead of the built-in model (smooth road; rough road with
    /// `vbi run --road rough`), interpreted at run time.
    #[arg(long, value_name = "FILE", conflicts_with = "vehicle")]
    pub model: Option<PathBuf>,
    /// The vehicle: the paper's moving force (default), or a sprung mass or quarter car coupled
    /// to the bridge (built-in models/sprung_mass.vbi, model/quarter_car.vbi).
    #[arg(long, value_enum)]
    pub vehicle: Option<VehicleArg>,
}

/// The vehicle of `--vehicle`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum VehicleArg {
    /// The paper's moving force: no interaction (model/smooth_road.vbi, model/rough_road.vbi).
    MovingForce,
    /// One mass on a spring and dashpot, coupled to the bridge (model/sprung_mass.vbi).
    SprungMass,
    /// The paper's quarter car, coupled to the bridge (model/quarter_car.vbi).
    QuarterCar,
}

impl From<VehicleArg> for Vehicle {
    fn from(v: VehicleArg) -> Self {
        match v {
            VehicleArg::MovingForce => Vehicle::MovingForce,
            VehicleArg::SprungMass => Vehicle::SprungMass,
            VehicleArg::QuarterCar => Vehicle::QuarterCar,
        }
    }
}

/// Options of `vbi run`.
#[derive(Args, Debug, Clone, Default)]
pub struct RunArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Position along the span in m (default: midspan, L/2).
    #[arg(long, allow_hyphen_values = true)]
    pub x: Option<f64>,
    /// Vehicle speed in m/s: the mean of parameter v (default: the model file's, 5).
    #[arg(long, allow_hyphen_values = true)]
    pub v: Option<f64>,
    /// Number of modes (default 10).
    #[arg(long, allow_hyphen_values = true)]
    pub modes: Option<u32>,
    /// Time step of the output grid in s (default 0.01).
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// End of the output grid in s (default L/v, when the vehicle leaves the span).
    #[arg(long = "t-end", allow_hyphen_values = true)]
    pub t_end: Option<f64>,
    /// Evaluate and report at exactly these times in s, e.g. 1.6,2.8.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub times: Option<Vec<f64>>,
    /// The random parameters, e.g. m_s,E,L (default: those with a spread in the model file).
    #[arg(long, value_delimiter = ',')]
    pub random: Option<Vec<String>>,
    /// Coefficient of variation of every random parameter (default: each one's own).
    #[arg(long, allow_hyphen_values = true)]
    pub cov: Option<f64>,
    /// Monte Carlo samples; 0 skips Monte Carlo (default 10000).
    #[arg(long, allow_hyphen_values = true)]
    pub samples: Option<usize>,
    /// Monte Carlo seed.
    #[arg(long, allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// Monte Carlo design.
    #[arg(long, value_enum)]
    pub design: Option<DesignArg>,
    /// Sobol indices by Monte Carlo with N base samples (N (k + 2) evaluations, k random
    /// inputs; seeded by --seed): in the table, the JSON, sobol.csv and a plot (docs/sobol.md).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub sobol: Option<usize>,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "vbi-out")]
    pub out: PathBuf,
    /// Scenario file (TOML): per-parameter mean, spread, distribution, correlations, run
    /// settings, the road. Command-line options override it.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// What to print on stdout.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    #[command(flatten)]
    pub road: RoadArgs,
    /// Largest integration step in s of a coupled vehicle (default: see docs/vehicles.md).
    #[arg(long, allow_hyphen_values = true)]
    pub step: Option<f64>,
    /// Which response of the model file to report, by name (a coupled vehicle's `W` or `F_c`,
    /// the contact force; default the first, `W`).
    #[arg(long)]
    pub response: Option<String>,
    /// The quantity at x: the displacement (default), velocity, acceleration or bending moment
    /// (the model file's response W, V, A or M; docs/model.md, "Response quantities").
    #[arg(long, value_enum)]
    pub quantity: Option<QuantityArg>,
    /// Leave the timings out of the table and of summary.json (`timing_ms` is null), so that
    /// two identical runs write identical files.
    #[arg(long = "no-timings")]
    pub no_timings: bool,
    /// Also the peak of |response| over the run's times, its static counterpart and the DAF:
    /// at the means, first order (envelope theorem, checked), Monte Carlo with quantiles and a
    /// histogram (docs/peak.md).
    #[arg(long)]
    pub peak: bool,
    /// Polynomial chaos beside the other methods (docs/pce.md).
    #[arg(long)]
    pub pce: bool,
    /// The chaos degree (default 3; implies --pce).
    #[arg(long = "pce-degree", allow_hyphen_values = true)]
    pub pce_degree: Option<u32>,
    /// The chaos design (default sobol; implies --pce).
    #[arg(long = "pce-design", value_enum)]
    pub pce_design: Option<PceDesignArg>,
    /// Gradient-enhanced chaos regression (a design lhs or sobol; implies --pce).
    #[arg(long = "pce-gradient")]
    pub pce_gradient: bool,
}

/// The chaos's design.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PceDesignArg {
    /// Projection on a Smolyak sparse grid of Gauss-Hermite nodes.
    Smolyak,
    /// Least squares on a Latin hypercube.
    Lhs,
    /// Least squares on a scrambled Sobol sequence.
    Sobol,
    /// Projection on a tensor grid of Gauss nodes, each input's count chosen by convergence.
    Tensor,
}

impl From<PceDesignArg> for vbi_core::analysis::pce::Design {
    fn from(d: PceDesignArg) -> Self {
        match d {
            PceDesignArg::Smolyak => Self::Smolyak,
            PceDesignArg::Lhs => Self::Lhs,
            PceDesignArg::Sobol => Self::Sobol,
            PceDesignArg::Tensor => Self::Tensor,
        }
    }
}

/// The quantity of `--quantity`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum QuantityArg {
    /// W, in m.
    Displacement,
    /// V = dW/dt, in m/s.
    Velocity,
    /// A = d2W/dt2, in m/s^2.
    Acceleration,
    /// The bending moment M = -E I d2W/dx2, in N m.
    Moment,
}

impl From<QuantityArg> for analysis::Quantity {
    fn from(q: QuantityArg) -> Self {
        match q {
            QuantityArg::Displacement => analysis::Quantity::Displacement,
            QuantityArg::Velocity => analysis::Quantity::Velocity,
            QuantityArg::Acceleration => analysis::Quantity::Acceleration,
            QuantityArg::Moment => analysis::Quantity::Moment,
        }
    }
}

impl RunArgs {
    /// The study's settings: these options over the scenario file (read here).
    pub fn study_spec(&self) -> Result<StudySpec, CliError> {
        let spec = StudySpec {
            x: self.x,
            v: self.v,
            modes: self.modes,
            dt: self.dt,
            t_end: self.t_end,
            times: self.times.clone(),
            random: self.random.clone(),
            cov: self.cov,
            samples: self.samples,
            seed: self.seed,
            design: self.design.map(Into::into),
            road: self.road.flags(),
            vehicle: self.model.vehicle.map(Into::into),
            step: self.step,
            response: self.response.clone(),
            peak: self.peak.then_some(true),
            sobol: self.sobol,
            quantity: self.quantity.map(Into::into),
            pce: vbi_core::analysis::study::PceFlags {
                on: self.pce,
                degree: self.pce_degree,
                design: self.pce_design.map(Into::into),
                gradient: self.pce_gradient.then_some(true),
            },
            ..StudySpec::default()
        };
        Ok(match &self.scenario {
            Some(path) => spec.with_scenario_file(path)?,
            None => spec,
        })
    }
}

/// Options of `vbi paper`.
#[derive(Args, Debug, Clone)]
pub struct PaperArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Report folder.
    #[arg(long, value_name = "DIR", default_value = "vbi-paper")]
    pub out: PathBuf,
    /// Monte Carlo samples per case.
    #[arg(long, default_value_t = DEFAULT_SAMPLES, allow_hyphen_values = true)]
    pub samples: usize,
    /// Monte Carlo seed.
    #[arg(long, default_value_t = DEFAULT_SEED)]
    pub seed: u64,
    /// Number of modes.
    #[arg(long, default_value_t = DEFAULT_MODES, allow_hyphen_values = true)]
    pub modes: u32,
    /// Monte Carlo samples of section 5.2 (rough road, random phases): each costs about 3.5 ms of
    /// CPU with 240 harmonics (10000 samples: about 18 s on 2 cores).
    #[arg(long = "rough-samples", default_value_t = DEFAULT_ROUGH_SAMPLES)]
    pub rough_samples: usize,
    /// Seed of the road realisation of Figure 7 (and of the one-realisation curves).
    #[arg(long = "road-seed", default_value_t = DEFAULT_ROAD_SEED)]
    pub road_seed: u64,
    /// Number of roughness harmonics in section 5.2 (default 240 for L = 40).
    #[arg(long, allow_hyphen_values = true)]
    pub harmonics: Option<usize>,
    /// Leave out section 5.2 (the rough road).
    #[arg(long = "skip-rough")]
    pub skip_rough: bool,
    /// Leave out "beyond the paper" (the quarter car coupled to the bridge).
    #[arg(long = "skip-coupled")]
    pub skip_coupled: bool,
}

/// The default number of Monte Carlo samples of `vbi paper`'s section 5.2 (the paper's 10000).
pub const DEFAULT_ROUGH_SAMPLES: usize = 10_000;

/// Options of `vbi derive`.
#[derive(Args, Debug, Clone)]
pub struct DeriveArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Print LaTeX instead of text.
    #[arg(long, conflicts_with = "rust")]
    pub latex: bool,
    /// Print the generated Rust kernels.
    #[arg(long)]
    pub rust: bool,
}

/// Options of `vbi check`.
#[derive(Args, Debug, Clone)]
pub struct CheckArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Position along the span in m (default L/2).
    #[arg(long, allow_hyphen_values = true)]
    pub x: Option<f64>,
    /// Vehicle speed in m/s (the mean of parameter v).
    #[arg(long, allow_hyphen_values = true)]
    pub v: Option<f64>,
    /// Number of modes.
    #[arg(long, default_value_t = DEFAULT_MODES, allow_hyphen_values = true)]
    pub modes: u32,
    /// Times, in s.
    #[arg(long, value_delimiter = ',', default_values_t = TABLE_TIMES.to_vec())]
    pub times: Vec<f64>,
    /// Relative step of the central differences.
    #[arg(long, default_value_t = 1e-6)]
    pub step: f64,
    /// Largest accepted difference, relative to the largest |derivative| over the times.
    #[arg(long, default_value_t = 1e-5)]
    pub tol: f64,
}

/// The model to evaluate: the generated kernels or a model file interpreted at run time.
pub enum Model {
    /// A model compiled at build time (`vbi::models`).
    Builtin(Builtin),
    /// A model file given with `--model`.
    Runtime(Box<Engine>),
}

/// A model of `vbi::models`: its kernels and its source.
#[derive(Clone, Copy)]
pub struct Builtin {
    /// The generated kernels.
    pub kernels: &'static dyn Kernels,
    /// The model file's text.
    pub source: &'static str,
}

impl Builtin {
    /// The built-in model of a vehicle on a road: the moving force has one model per road, a
    /// coupled vehicle one for both (`r = 0` on a smooth road).
    pub fn of(vehicle: Vehicle, road: analysis::RoadKind) -> Self {
        match (vehicle, road) {
            (Vehicle::MovingForce, analysis::RoadKind::Smooth) => Builtin {
                kernels: &smooth_road::MODEL,
                source: smooth_road::SOURCE,
            },
            (Vehicle::MovingForce, analysis::RoadKind::Rough) => Builtin {
                kernels: &rough_road::MODEL,
                source: rough_road::SOURCE,
            },
            (Vehicle::SprungMass, _) => Builtin {
                kernels: &sprung_mass::MODEL,
                source: sprung_mass::SOURCE,
            },
            (Vehicle::QuarterCar, _) => Builtin {
                kernels: &quarter_car::MODEL,
                source: quarter_car::SOURCE,
            },
        }
    }
}

impl Model {
    /// Loads `--model FILE`, or the built-in model of `--vehicle` on a smooth road.
    pub fn load(args: &ModelArgs) -> Result<Self, CliError> {
        let vehicle = args.vehicle.map_or(Vehicle::MovingForce, Into::into);
        Self::load_for(args, vehicle, analysis::RoadKind::Smooth)
    }

    /// Loads `--model FILE`, or the built-in model of the vehicle and road.
    pub fn load_for(
        args: &ModelArgs,
        vehicle: Vehicle,
        road: analysis::RoadKind,
    ) -> Result<Self, CliError> {
        match &args.model {
            None => Ok(Model::Builtin(Builtin::of(vehicle, road))),
            Some(path) => {
                let src = read_input(path, "the model file", "--model")?;
                Engine::from_source(&src, &path.display().to_string())
                    .map(|e| Model::Runtime(Box::new(e)))
                    .map_err(|e| CliError::Input(engine_message(&e)))
            }
        }
    }

    /// The kernels.
    pub fn kernels(&self) -> &dyn Kernels {
        match self {
            Model::Builtin(b) => b.kernels,
            Model::Runtime(e) => e.as_ref(),
        }
    }

    /// A compiled engine of the model (the built-in one is compiled from its source).
    pub fn engine(&self) -> Result<Engine, CliError> {
        match self {
            Model::Builtin(b) => Engine::from_source(b.source, &b.kernels.plan().file)
                .map_err(|e| CliError::Failure(e.to_string())),
            Model::Runtime(e) => Ok(e.as_ref().clone()),
        }
    }
}

/// The most model-file errors printed; the rest are counted.
pub const MAX_ERRORS_SHOWN: usize = 20;

/// A text file given as an option (`--model`, `--formulas`, `--tables`), read with the limits
/// of [`analysis::limits::read_text_file`]; the message names the option.
pub fn read_input(path: &std::path::Path, what: &str, option: &str) -> Result<String, CliError> {
    analysis::limits::read_text_file(path, what).map_err(|e| {
        let m = e.to_string();
        CliError::Input(
            if m.starts_with("cannot read") || m.contains(" is larger than ") {
                format!("{option} {}: {m}", path.display())
            } else {
                m
            },
        )
    })
}

/// The message of a model file that does not compile: one `file:line:col: message` per line,
/// each after the `error: ` that [`main`] puts before the first (no doubled prefix), at most
/// [`MAX_ERRORS_SHOWN`] of them and a count of the rest.
pub fn engine_message(e: &vbi_core::EngineError) -> String {
    match e {
        vbi_core::EngineError::Model(d) => {
            let mut lines: Vec<String> =
                d.0.iter()
                    .take(MAX_ERRORS_SHOWN)
                    .map(|d| d.located())
                    .collect();
            if d.0.len() > MAX_ERRORS_SHOWN {
                lines.push(format!(
                    "... and {} more errors in {} (the first ones often cause the others)",
                    d.0.len() - MAX_ERRORS_SHOWN,
                    d.0[0].file
                ));
            }
            lines.join("\nerror: ")
        }
        other => other.to_string(),
    }
}

/// The command line `args` (the program's name first) parsed, as [`main`] does.
///
/// # Errors
///
/// clap's error (say an unknown option, or `--help`, which clap reports as an error to print).
pub fn parse<I, T>(args: I) -> Result<Cli, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let matches = Cli::command().try_get_matches_from(args)?;
    let mut cli = Cli::from_arg_matches(&matches).map_err(|e| e.format(&mut Cli::command()))?;
    let given = |m: &clap::ArgMatches| m.value_source("road") == Some(ValueSource::CommandLine);
    match (&mut cli.command, matches.subcommand()) {
        (Command::Run(a), Some(("run", m))) => a.road.road_given = given(m),
        (Command::Sweep(a), Some(("sweep", m))) => a.road.road_given = given(m),
        (Command::Exceed(a), Some(("exceed", m))) => a.run.road.road_given = given(m),
        _ => {}
    }
    Ok(cli)
}

/// Runs a parsed command.
pub fn dispatch(cli: &Cli) -> Result<(), CliError> {
    match &cli.command {
        Command::Run(a) => run::execute(a),
        Command::Paper(a) => paper::execute(a),
        Command::Sweep(a) => sweep::execute(a),
        Command::Derive(a) => tools::derive(a),
        Command::Check(a) => tools::check(a),
        Command::Audit(a) => tools::audit(a),
        Command::Exceed(a) => exceed::execute(a),
    }
}

/// What a command line did: its exit code and the error text [`main`] prints on stderr.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Outcome {
    /// The process exit code.
    pub code: u8,
    /// The error message as printed (empty on success; warnings are not included).
    pub stderr: String,
}

/// Runs the command line `args` (the program's name first) in this process, as the binary
/// would (the tests of hostile input use it to stay fast); the output on stdout is printed.
pub fn run_in_process<I, T>(args: I) -> Outcome
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    match parse(args) {
        Err(e) => Outcome {
            code: u8::try_from(e.exit_code()).unwrap_or(2),
            stderr: e.render().to_string(),
        },
        Ok(cli) => match dispatch(&cli) {
            Ok(()) => Outcome {
                code: 0,
                stderr: String::new(),
            },
            Err(e) => Outcome {
                code: e.exit_code(),
                stderr: format!("error: {e}\n"),
            },
        },
    }
}

/// Parses the arguments and runs the command; prints errors on stderr.
pub fn main() -> ExitCode {
    output::handle_interrupts();
    let cli = parse(std::env::args_os()).unwrap_or_else(|e| e.exit());
    match dispatch(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
