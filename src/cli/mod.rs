//! The `vbi` command line: `run`, `paper`, `derive`, `check` (see `docs/cli.md`).
//!
//! Lives in the library so that tests can call the same code as the binary
//! ([`run::compute`], [`run::render_table`], [`paper::compute`], ...). Exit codes: 0 success,
//! 1 failure (writing output, a failed check), 2 bad input (options, scenario or model file,
//! parameters the model rejects); bad input never leaves output files behind.

pub mod fmt;
pub mod output;
pub mod paper;
pub mod paper_rough;
pub mod plot;
pub mod progress;
pub mod run;
pub mod tools;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::parser::ValueSource;
use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use vbi_core::analysis::{AnalysisError, Grid, McOptions, RandomRoad, Scenario, ScenarioSpec};
use vbi_core::road::{IsoClass, Psd, SynthesisOptions};
use vbi_core::stats::Design;
use vbi_core::{Engine, Kernels};

use crate::models::{rough_road, smooth_road};

/// The default Monte Carlo seed.
pub const DEFAULT_SEED: u64 = 20_240_501;
/// The default number of Monte Carlo samples (the paper's).
pub const DEFAULT_SAMPLES: usize = 10_000;
/// The default time step of the output grid, in s.
pub const DEFAULT_DT: f64 = 0.01;
/// The default number of modes.
pub const DEFAULT_MODES: u32 = 10;
/// The paper's table times, in s.
pub const TABLE_TIMES: [f64; 4] = [1.6, 2.8, 3.6, 4.4];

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
    /// Print the derived derivative formulas.
    Derive(DeriveArgs),
    /// Compare the generated gradient with central finite differences, parameter by parameter.
    Check(CheckArgs),
    /// Check a paper's printed formulas and tables against the derived ones (docs/audit.md).
    Audit(AuditArgs),
}

/// Options of `vbi audit`.
#[derive(Args, Debug, Clone)]
pub struct AuditArgs {
    /// The formulas file (default: model/paper_formulas.vbf, built in).
    #[arg(long, value_name = "FILE")]
    pub formulas: Option<PathBuf>,
    /// The printed tables (default: model/paper_tables.toml, built in).
    #[arg(long, value_name = "FILE")]
    pub tables: Option<PathBuf>,
    /// Report times, in s (default 0.1, 0.2, ..., 8).
    #[arg(long, value_delimiter = ',')]
    pub times: Option<Vec<f64>>,
    /// Number of modes.
    #[arg(long, default_value_t = DEFAULT_MODES)]
    pub modes: u32,
    /// Random parameter points besides the means.
    #[arg(long, default_value_t = 3)]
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

impl PhasesArg {
    /// `"random"` or `"fixed"`.
    pub fn as_str(self) -> &'static str {
        match self {
            PhasesArg::Random => "random",
            PhasesArg::Fixed => "fixed",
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
    #[arg(long = "a-r", value_name = "A_R", allow_negative_numbers = true)]
    pub a_r: Option<f64>,
    /// Number of roughness harmonics (rough road; default 3 per metre of 2L: 240 for L = 40).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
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

/// Where the roughness spectrum came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Spectrum {
    /// The paper's `A_r = 2e-6` m^3/rad (the default).
    Paper,
    /// `--a-r VALUE`.
    Coefficient(f64),
    /// `--class X`.
    Class(IsoClass),
}

/// A resolved rough road.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughRoad {
    /// Where the spectrum came from.
    pub spectrum: Spectrum,
    /// The spectrum and its harmonics.
    pub road: RandomRoad,
    /// Random phases or one realisation.
    pub phases: PhasesArg,
    /// The realisation's seed (`--phases fixed`).
    pub seed: u64,
    /// Whether the first order adds the roughness-sensitivity term (`--phases random`).
    pub sensitivity: bool,
}

/// The default seed of a road realisation (`--road-seed`).
pub const DEFAULT_ROAD_SEED: u64 = 1;

/// One road setting and where it came from: the command line or the scenario file's `[road]`
/// table.
#[derive(Clone, Debug, PartialEq)]
pub struct Given<T> {
    /// The value.
    pub value: T,
    /// As the user wrote it, for messages: `--a-r -1`, or `[road] a_r = -1` from the file.
    pub label: String,
    /// Whether it came from the scenario file.
    pub from_file: bool,
}

impl<T> Given<T> {
    fn flag(value: T, label: String) -> Self {
        Given {
            value,
            label,
            from_file: false,
        }
    }

    fn file(value: T, label: String) -> Self {
        Given {
            value,
            label: format!("[road] {label}"),
            from_file: true,
        }
    }
}

/// The road settings of `vbi run`, not yet checked: each command-line option, or else the key
/// of the scenario file's `[road]` table (`--class` and `--a-r` are one setting, the spectrum:
/// either option replaces the file's `class` or `a_r`). An explicit `--road smooth` makes the
/// file's `[road]` table unused.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RoadSettings {
    /// `--road` / `kind`.
    pub kind: Option<Given<RoadKind>>,
    /// `--class` / `class`.
    pub class: Option<Given<String>>,
    /// `--a-r` / `a_r`.
    pub a_r: Option<Given<f64>>,
    /// `--harmonics` / `harmonics`.
    pub harmonics: Option<Given<i64>>,
    /// `--phases` / `phases`.
    pub phases: Option<Given<PhasesArg>>,
    /// `--road-seed` / `seed`.
    pub seed: Option<Given<u64>>,
    /// `--sensitivity` / `sensitivity`.
    pub sensitivity: Option<Given<bool>>,
    /// The scenario file, for messages about its keys.
    pub file: Option<PathBuf>,
}

/// `"value"`, or `"value" (did you mean "x"?)` for a near miss among `choices`.
fn quoted_with_hint(value: &str, choices: &[&str]) -> String {
    match vbi_core::analysis::suggest(value, choices.iter().copied()) {
        Some(c) => format!("\"{value}\" (did you mean \"{c}\"?)"),
        None => format!("\"{value}\""),
    }
}

impl RoadSettings {
    /// The command-line options alone.
    pub fn from_args(args: &RoadArgs) -> Self {
        let kind = (args.road_given || args.road == RoadKind::Rough).then(|| {
            let name = match args.road {
                RoadKind::Smooth => "smooth",
                RoadKind::Rough => "rough",
            };
            Given::flag(args.road, format!("--road {name}"))
        });
        RoadSettings {
            kind,
            class: args
                .class
                .clone()
                .map(|c| Given::flag(c.clone(), format!("--class {c}"))),
            a_r: args.a_r.map(|a| Given::flag(a, format!("--a-r {a}"))),
            harmonics: args
                .harmonics
                .map(|n| Given::flag(n, format!("--harmonics {n}"))),
            phases: args
                .phases
                .map(|p| Given::flag(p, format!("--phases {}", p.as_str()))),
            seed: args
                .road_seed
                .map(|s| Given::flag(s, format!("--road-seed {s}"))),
            sensitivity: args
                .sensitivity
                .then(|| Given::flag(true, "--sensitivity".to_string())),
            file: None,
        }
    }

    /// The command-line options over the `[road]` table of a scenario file (`path`, for
    /// messages). Checks the file's `kind` and `phases` strings.
    pub fn merge(
        args: &RoadArgs,
        spec: &ScenarioSpec,
        path: Option<&Path>,
    ) -> Result<Self, CliError> {
        let mut s = Self::from_args(args);
        s.file = path.map(Path::to_path_buf);
        let Some(road) = &spec.road else {
            return Ok(s);
        };
        if s.kind.as_ref().is_some_and(|k| k.value == RoadKind::Smooth) {
            // `--road smooth`: the file's rough road is replaced, with all its settings
            return Ok(s);
        }
        if s.kind.is_none() {
            if let Some(k) = &road.kind {
                let choices = [("smooth", RoadKind::Smooth), ("rough", RoadKind::Rough)];
                let kind =
                    s.file_choice("kind", k, &choices, "the road is \"smooth\" or \"rough\"")?;
                s.kind = Some(Given::file(kind, format!("kind = \"{k}\"")));
            }
        }
        if s.class.is_none() && s.a_r.is_none() {
            s.class = road
                .class
                .clone()
                .map(|c| Given::file(c.clone(), format!("class = \"{c}\"")));
            s.a_r = road.a_r.map(|a| Given::file(a, format!("a_r = {a}")));
        }
        if s.harmonics.is_none() {
            s.harmonics = road
                .harmonics
                .map(|n| Given::file(n, format!("harmonics = {n}")));
        }
        if s.phases.is_none() {
            if let Some(p) = &road.phases {
                let choices = [("random", PhasesArg::Random), ("fixed", PhasesArg::Fixed)];
                let what = "the phases are \"random\" or \"fixed\"";
                let phases = s.file_choice("phases", p, &choices, what)?;
                s.phases = Some(Given::file(phases, format!("phases = \"{p}\"")));
            }
        }
        if s.seed.is_none() {
            s.seed = road.seed.map(|n| Given::file(n, format!("seed = {n}")));
        }
        if s.sensitivity.is_none() {
            s.sensitivity = road
                .sensitivity
                .map(|b| Given::file(b, format!("sensitivity = {b}")));
        }
        Ok(s)
    }

    /// The road surface: smooth unless given.
    pub fn kind(&self) -> RoadKind {
        self.kind.as_ref().map_or(RoadKind::Smooth, |k| k.value)
    }

    /// A bad-input error, prefixed with the scenario file when a setting of it is named.
    /// The value named `value` among `choices` for `[road] key`, or an error saying `what` the
    /// choices are (with a did-you-mean).
    fn file_choice<T: Copy>(
        &self,
        key: &str,
        value: &str,
        choices: &[(&str, T)],
        what: &str,
    ) -> Result<T, CliError> {
        match choices.iter().find(|(name, _)| *name == value) {
            Some(&(_, v)) => Ok(v),
            None => {
                let names: Vec<&str> = choices.iter().map(|(name, _)| *name).collect();
                let shown = quoted_with_hint(value, &names);
                Err(self.error(true, format!("[road] {key} = {shown}: {what}")))
            }
        }
    }

    fn error(&self, from_file: bool, message: String) -> CliError {
        match (&self.file, from_file) {
            (Some(path), true) => {
                CliError::Input(format!("scenario file {}: {message}", path.display()))
            }
            _ => CliError::Input(message),
        }
    }

    /// The settings checked and resolved; `l` is the span (the harmonics' default count and
    /// their spacing, `2 pi / 2L`, follow from it). `None` for a smooth road.
    pub fn resolve(&self, l: Option<f64>) -> Result<Option<RoughRoad>, CliError> {
        if self.kind() == RoadKind::Smooth {
            let first = [
                self.class.as_ref().map(|g| (&g.label, g.from_file)),
                self.a_r.as_ref().map(|g| (&g.label, g.from_file)),
                self.harmonics.as_ref().map(|g| (&g.label, g.from_file)),
                self.seed.as_ref().map(|g| (&g.label, g.from_file)),
                self.phases.as_ref().map(|g| (&g.label, g.from_file)),
                self.sensitivity.as_ref().map(|g| (&g.label, g.from_file)),
            ]
            .into_iter()
            .flatten()
            .next();
            if let Some((label, from_file)) = first {
                let message = match &self.kind {
                    Some(k) => format!(
                        "{label} describes a rough road, but the road is smooth ({})",
                        k.label
                    ),
                    None if from_file => format!(
                        "{label} describes a rough road: add kind = \"rough\" to [road] (the \
                         road is smooth by default)"
                    ),
                    None => format!(
                        "{label} describes a rough road: add --road rough (the road is smooth by \
                         default)"
                    ),
                };
                let file = from_file || self.kind.as_ref().is_some_and(|k| k.from_file);
                return Err(self.error(file, message));
            }
            return Ok(None);
        }
        let spectrum = match (&self.class, &self.a_r) {
            (Some(c), Some(a)) => {
                return Err(self.error(
                    c.from_file || a.from_file,
                    format!(
                        "{} and {} both set the roughness spectrum: give one of them",
                        c.label, a.label
                    ),
                ))
            }
            (Some(c), None) => Spectrum::Class(
                c.value
                    .parse::<IsoClass>()
                    .map_err(|e| self.error(c.from_file, format!("{}: {e}", c.label)))?,
            ),
            (None, Some(a)) => {
                if !(a.value.is_finite() && a.value >= 0.0) {
                    return Err(self.error(
                        a.from_file,
                        format!(
                            "{}: the roughness coefficient A_r must be a finite number >= 0 \
                             (m^3/rad)",
                            a.label
                        ),
                    ));
                }
                Spectrum::Coefficient(a.value)
            }
            (None, None) => Spectrum::Paper,
        };
        let psd = match spectrum {
            Spectrum::Paper => Psd::paper(),
            Spectrum::Coefficient(a_r) => Psd {
                a_r,
                ..Psd::paper()
            },
            Spectrum::Class(c) => Psd::iso(c),
        };
        let phases = self
            .phases
            .as_ref()
            .map_or(PhasesArg::default(), |p| p.value);
        let sensitivity = self.sensitivity.as_ref().filter(|g| g.value);
        if phases == PhasesArg::Random {
            if let Some(s) = &self.seed {
                let fix = match &self.phases {
                    Some(p) => format!("it needs fixed phases, not {}", p.label),
                    None if s.from_file => "add phases = \"fixed\" to [road]".to_string(),
                    None => "add --phases fixed".to_string(),
                };
                let file = s.from_file || self.phases.as_ref().is_some_and(|p| p.from_file);
                return Err(self.error(
                    file,
                    format!(
                        "{} chooses one road realisation: {fix} (with random phases every Monte \
                         Carlo sample draws its own, from --seed)",
                        s.label
                    ),
                ));
            }
        } else if let (Some(g), Some(p)) = (sensitivity, &self.phases) {
            let message = if g.from_file || p.from_file {
                format!(
                    "{} is a term of the random-phase first order: it needs random phases, not {}",
                    g.label, p.label
                )
            } else {
                "--sensitivity is a term of the random-phase first order: it needs --phases random"
                    .to_string()
            };
            return Err(self.error(g.from_file || p.from_file, message));
        }
        let l = match l {
            Some(l) if l.is_finite() && l > 0.0 => l,
            Some(l) => {
                return Err(CliError::Input(format!(
                    "a rough road needs a positive span L, got L = {l}"
                )))
            }
            None => {
                return Err(CliError::Input(
                    "the model has no parameter L, which sets the roughness harmonics".into(),
                ))
            }
        };
        let seed = self.seed.as_ref().map_or(DEFAULT_ROAD_SEED, |s| s.value);
        let mut synthesis = SynthesisOptions::for_span(l, seed);
        if let Some(n) = &self.harmonics {
            if n.value < 1 {
                return Err(self.error(
                    n.from_file,
                    format!(
                        "{}: the number of roughness harmonics must be at least 1",
                        n.label
                    ),
                ));
            }
            synthesis.n_harmonics = usize::try_from(n.value).unwrap_or(usize::MAX);
        }
        let road = RandomRoad { psd, synthesis };
        road.harmonics()?;
        Ok(Some(RoughRoad {
            spectrum,
            road,
            phases,
            seed,
            sensitivity: sensitivity.is_some(),
        }))
    }
}

impl RoughRoad {
    /// The road's command-line options checked and resolved (without a scenario file; see
    /// [`RoadSettings`]); `l` is the span. `None` for a smooth road.
    pub fn resolve(args: &RoadArgs, l: Option<f64>) -> Result<Option<Self>, CliError> {
        RoadSettings::from_args(args).resolve(l)
    }

    /// `A_r` in m^3/rad.
    pub fn a_r(&self) -> f64 {
        self.road.psd.a_r
    }

    /// The ISO class, if the spectrum is one.
    pub fn class(&self) -> Option<IsoClass> {
        match self.spectrum {
            Spectrum::Class(c) => Some(c),
            _ => None,
        }
    }

    /// One line describing the road, e.g. `rough road: A_r = 2e-6 m^3/rad (the paper's), 240
    /// harmonics (to 3 cycle/m), random phases`.
    pub fn describe(&self) -> String {
        let spectrum = match self.spectrum {
            Spectrum::Paper => format!("A_r = {} m^3/rad (the paper's)", fmt::num(self.a_r())),
            Spectrum::Coefficient(a) => format!("A_r = {} m^3/rad", fmt::num(a)),
            Spectrum::Class(c) => {
                format!("ISO 8608 class {c}, A_r = {} m^3/rad", fmt::num(self.a_r()))
            }
        };
        let s = &self.road.synthesis;
        let phases = match self.phases {
            PhasesArg::Random => "random phases".to_string(),
            PhasesArg::Fixed => format!("one realisation (phases fixed, road seed {})", self.seed),
        };
        format!(
            "rough road: {spectrum}, {} harmonics (wavelengths {} m down to {} m), {phases}",
            s.n_harmonics,
            fmt::sig(s.l_c),
            fmt::sig(std::f64::consts::TAU / s.w_max())
        )
    }
}

/// Options shared by the commands that evaluate a model.
#[derive(Args, Debug, Clone, Default)]
pub struct ModelArgs {
    /// A model file to use instead of the built-in model (smooth road; rough road with
    /// `vbi run --road rough`), interpreted at run time.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
}

/// Options of `vbi run`.
#[derive(Args, Debug, Clone, Default)]
pub struct RunArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Position along the span in m (default: midspan, L/2).
    #[arg(long, allow_negative_numbers = true)]
    pub x: Option<f64>,
    /// Vehicle speed in m/s: the mean of parameter v (default: the model file's, 5).
    #[arg(long, allow_negative_numbers = true)]
    pub v: Option<f64>,
    /// Number of modes (default 10).
    #[arg(long)]
    pub modes: Option<u32>,
    /// Time step of the output grid in s (default 0.01).
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// End of the output grid in s (default L/v, when the vehicle leaves the span).
    #[arg(long = "t-end", allow_negative_numbers = true)]
    pub t_end: Option<f64>,
    /// Evaluate and report at exactly these times in s, e.g. 1.6,2.8.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub times: Option<Vec<f64>>,
    /// The random parameters, e.g. m_s,E,L (default: those with a spread in the model file).
    #[arg(long, value_delimiter = ',')]
    pub random: Option<Vec<String>>,
    /// Coefficient of variation of every random parameter (default: each one's own).
    #[arg(long, allow_negative_numbers = true)]
    pub cov: Option<f64>,
    /// Monte Carlo samples; 0 skips Monte Carlo (default 10000).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Monte Carlo seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Monte Carlo design.
    #[arg(long, value_enum)]
    pub design: Option<DesignArg>,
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
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    pub samples: usize,
    /// Monte Carlo seed.
    #[arg(long, default_value_t = DEFAULT_SEED)]
    pub seed: u64,
    /// Number of modes.
    #[arg(long, default_value_t = DEFAULT_MODES)]
    pub modes: u32,
    /// Monte Carlo samples of section 5.2 (rough road, random phases): each costs about 3.5 ms of
    /// CPU with 240 harmonics (10000 samples: about 18 s on 2 cores).
    #[arg(long = "rough-samples", default_value_t = DEFAULT_ROUGH_SAMPLES)]
    pub rough_samples: usize,
    /// Seed of the road realisation of Figure 7 (and of the one-realisation curves).
    #[arg(long = "road-seed", default_value_t = DEFAULT_ROAD_SEED)]
    pub road_seed: u64,
    /// Number of roughness harmonics in section 5.2 (default 240 for L = 40).
    #[arg(long)]
    pub harmonics: Option<usize>,
    /// Leave out section 5.2 (the rough road).
    #[arg(long = "skip-rough")]
    pub skip_rough: bool,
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
    #[arg(long, allow_negative_numbers = true)]
    pub x: Option<f64>,
    /// Vehicle speed in m/s (the mean of parameter v).
    #[arg(long, allow_negative_numbers = true)]
    pub v: Option<f64>,
    /// Number of modes.
    #[arg(long, default_value_t = DEFAULT_MODES)]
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
    /// `vbi::models::smooth_road`, compiled at build time.
    Generated,
    /// `vbi::models::rough_road`, compiled at build time.
    GeneratedRough,
    /// A model file given with `--model`.
    Runtime(Box<Engine>),
}

impl Model {
    /// Loads `--model FILE`, or the built-in smooth-road model.
    pub fn load(args: &ModelArgs) -> Result<Self, CliError> {
        Self::load_for(args, RoadKind::Smooth)
    }

    /// Loads `--model FILE`, or the built-in model of the road: smooth or rough.
    pub fn load_for(args: &ModelArgs, road: RoadKind) -> Result<Self, CliError> {
        match (&args.model, road) {
            (None, RoadKind::Smooth) => Ok(Model::Generated),
            (None, RoadKind::Rough) => Ok(Model::GeneratedRough),
            (Some(path), _) => Engine::from_file(path)
                .map(|e| Model::Runtime(Box::new(e)))
                .map_err(|e| CliError::Input(e.to_string())),
        }
    }

    /// The kernels.
    pub fn kernels(&self) -> &dyn Kernels {
        match self {
            Model::Generated => &smooth_road::MODEL,
            Model::GeneratedRough => &rough_road::MODEL,
            Model::Runtime(e) => e.as_ref(),
        }
    }

    /// A compiled engine of the model (the built-in one is compiled from its source).
    pub fn engine(&self) -> Result<Engine, CliError> {
        let built_in = |source: &str, file: &str| {
            Engine::from_source(source, file).map_err(|e| CliError::Failure(e.to_string()))
        };
        match self {
            Model::Generated => built_in(smooth_road::SOURCE, &smooth_road::PLAN.file),
            Model::GeneratedRough => built_in(rough_road::SOURCE, &rough_road::PLAN.file),
            Model::Runtime(e) => Ok(e.as_ref().clone()),
        }
    }
}

/// Reads a scenario file.
pub fn read_scenario(path: &Path) -> Result<ScenarioSpec, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        CliError::Input(format!(
            "cannot read the scenario file {}: {e}",
            path.display()
        ))
    })?;
    toml::from_str(&text).map_err(|e| {
        CliError::Input(format!(
            "scenario file {}: {}",
            path.display(),
            e.to_string().trim_end()
        ))
    })
}

/// The mean of a parameter, if the model has it.
pub fn mean_of(sc: &Scenario, name: &str) -> Option<f64> {
    sc.params.iter().find(|p| p.name == name).map(|p| p.mean)
}

/// Everything `vbi run` needs, resolved from the defaults, the scenario file and the options.
pub struct Setup {
    pub model: Model,
    pub scenario: Scenario,
    pub grid: Grid,
    /// Indices into `grid.times` of the times the table reports.
    pub table_idx: Vec<usize>,
    /// Whether `--times` (or the scenario's `times`) gave the times.
    pub explicit_times: bool,
    /// Monte Carlo settings (`samples` may be 0: no Monte Carlo).
    pub mc: McOptions,
    /// The rough road, `None` for a smooth one. With fixed phases its realisation is also in
    /// `grid.road`.
    pub road: Option<RoughRoad>,
}

/// The union of the grid and the table times (sorted, equal within 1e-9 merged), and each
/// table time's index.
fn merge_times(grid: Vec<f64>, table: &[f64]) -> (Vec<f64>, Vec<usize>) {
    let mut all = grid;
    all.extend_from_slice(table);
    all.sort_by(f64::total_cmp);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(1.0);
    all.dedup_by(|b, a| close(*a, *b));
    let idx: Vec<usize> = table
        .iter()
        .map(|&t| all.iter().position(|&g| close(g, t)).unwrap_or(0))
        .collect();
    // the table times exactly (a grid point k*dt may differ from them in the last bit)
    for (&i, &t) in idx.iter().zip(table) {
        all[i] = t;
    }
    (all, idx)
}

impl Setup {
    /// Resolves the options: the model file's defaults, then the scenario file, then the
    /// command-line options.
    pub fn resolve(args: &RunArgs) -> Result<Self, CliError> {
        let spec = match &args.scenario {
            Some(path) => read_scenario(path)?,
            None => ScenarioSpec::default(),
        };
        let road_settings = RoadSettings::merge(&args.road, &spec, args.scenario.as_deref())?;
        let model = Model::load_for(&args.model, road_settings.kind())?;
        // the road's own options first: they need no model evaluation
        if road_settings.kind() == RoadKind::Smooth {
            road_settings.resolve(None)?;
        }
        let mut scenario = Scenario::from_plan(model.kernels().plan());
        scenario.apply(&spec)?;
        let run = spec.run.clone().unwrap_or_default();
        if let Some(v) = args.v {
            scenario.set_mean("v", v)?;
        }
        if let Some(names) = &args.random {
            let names: Vec<&str> = names
                .iter()
                .map(|s| s.trim())
                .filter(|s| !s.is_empty() && *s != "none")
                .collect();
            scenario.set_random(&names)?;
        }
        if let Some(cov) = args.cov {
            scenario.set_cov_all(cov)?;
        }
        scenario.validate()?;

        let x = match args.x.or(run.x) {
            Some(x) => x,
            None => mean_of(&scenario, "L").map(|l| l / 2.0).ok_or_else(|| {
                CliError::Input("the model has no parameter L: give the position with --x".into())
            })?,
        };
        let modes = args.modes.or(run.modes).unwrap_or(DEFAULT_MODES);
        let (times, table_idx, explicit_times) = match args.times.clone().or(run.times) {
            Some(times) => {
                if times.is_empty() {
                    return Err(AnalysisError::NoTimes.into());
                }
                let idx = (0..times.len()).collect();
                (times, idx, true)
            }
            None => {
                let dt = args.dt.or(run.dt).unwrap_or(DEFAULT_DT);
                let t_end = match args.t_end.or(run.t_end) {
                    Some(t) => t,
                    None => default_t_end(&scenario)?,
                };
                let grid = Grid::uniform_times(t_end, dt)?;
                let mut table: Vec<f64> = TABLE_TIMES
                    .iter()
                    .copied()
                    .filter(|&t| t <= t_end * (1.0 + 1e-12))
                    .collect();
                if table.is_empty() {
                    table = (1..=4).map(|k| t_end * f64::from(k) / 4.0).collect();
                }
                let (all, idx) = merge_times(grid, &table);
                (all, idx, false)
            }
        };
        let road = road_settings.resolve(mean_of(&scenario, "L"))?;
        if road.is_some() {
            let plan = model.kernels().plan();
            if !plan.uses_road {
                return Err(AnalysisError::ModelIgnoresRoad {
                    model: plan.name.to_string(),
                }
                .into());
            }
        }
        let fixed = match &road {
            Some(r) if r.phases == PhasesArg::Fixed => Some(r.road.realisation(r.seed)?),
            _ => None,
        };
        let grid = Grid {
            x,
            times,
            modes,
            road: fixed,
        };
        grid.validate()?;
        let design = match (args.design, run.design.as_deref()) {
            (Some(d), _) => d.into(),
            (None, None | Some("plain")) => Design::Plain,
            (None, Some("lhs")) => Design::LatinHypercube,
            (None, Some(other)) => {
                return Err(CliError::Input(format!(
                    "scenario file: design must be \"plain\" or \"lhs\", got \"{other}\""
                )))
            }
        };
        let mc = McOptions {
            samples: args.samples.or(run.samples).unwrap_or(DEFAULT_SAMPLES),
            seed: args.seed.or(run.seed).unwrap_or(DEFAULT_SEED),
            design,
        };
        Ok(Setup {
            model,
            scenario,
            grid,
            table_idx,
            explicit_times,
            mc,
            road,
        })
    }
}

/// `L / v` from the scenario's means.
pub fn default_t_end(sc: &Scenario) -> Result<f64, CliError> {
    match (mean_of(sc, "L"), mean_of(sc, "v")) {
        (Some(l), Some(v)) if v > 0.0 && l > 0.0 => Ok(l / v),
        (Some(_), Some(v)) => Err(CliError::Input(format!(
            "the end time L/v needs positive L and v, got v = {v}; give --t-end or a positive --v"
        ))),
        _ => Err(CliError::Input(
            "the model has no parameters L and v: give the end time with --t-end or the times with --times".into(),
        )),
    }
}

/// Parses the arguments and runs the command; prints errors on stderr.
pub fn main() -> ExitCode {
    let matches = Cli::command().get_matches();
    let mut cli = Cli::from_arg_matches(&matches)
        .map_err(|e| e.format(&mut Cli::command()))
        .unwrap_or_else(|e| e.exit());
    if let (Command::Run(a), Some(("run", m))) = (&mut cli.command, matches.subcommand()) {
        a.road.road_given = m.value_source("road") == Some(ValueSource::CommandLine);
    }
    let result = match &cli.command {
        Command::Run(a) => run::execute(a),
        Command::Paper(a) => paper::execute(a),
        Command::Derive(a) => tools::derive(a),
        Command::Check(a) => tools::check(a),
        Command::Audit(a) => tools::audit(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_times_keep_the_grid_and_index_the_table() {
        let grid = Grid::uniform_times(8.0, 0.01).expect("grid");
        let (all, idx) = merge_times(grid, &TABLE_TIMES);
        assert_eq!(all.len(), 801);
        assert_eq!(idx, vec![160, 280, 360, 440]);
        let (all, idx) = merge_times(vec![0.0, 1.0, 2.0], &[0.5, 2.0]);
        assert_eq!(all, vec![0.0, 0.5, 1.0, 2.0]);
        assert_eq!(idx, vec![1, 3]);
    }
}
