//! [`Study`]: one model, one scenario, one grid with its road, the methods to run; and
//! [`StudySpec`], the settings it is resolved from.
//!
//! The settings come in three layers: the model file's defaults (every parameter's mean and
//! spread), the scenario file ([`ScenarioSpec`]: parameters, `[run]`, `[road]`), and the
//! command-line options, each overriding the one before. [`StudySpec`] holds the last two;
//! [`StudySpec::resolve`] checks and combines them into a [`Study`]: the position (default
//! midspan, `x = L/2`), the time grid (default `0, dt, ..., L/v` with the paper's table times
//! merged in), the road (with messages that name the option or the file's key a bad setting
//! came from), the Monte Carlo design. [`Study::run`] computes every method into a
//! [`StudyReport`] ([`super::report`]).

use std::path::{Path, PathBuf};

use super::error::{AnalysisError, Num};
use super::limits::{self, Size, Workload};
use super::methods::{
    finite_difference_reporting, first_order_reporting, monte_carlo, second_order_reporting, Grid,
    McOptions, Method, Order, Surface, FD_STEP,
};
use super::peak::{StaticModel, CRAWL};
use super::random_road::RandomRoad;
use super::report::{Correlated, CoupledRun, StudyReport, Warning};
use super::scenario::{suggest, Scenario, ScenarioSpec};
use super::sobol::{interval_times, SobolOptions, DEFAULT_BOOTSTRAP};
use crate::eval::ResponseError;
use crate::lower::plan::Kernels;
use crate::road::{IsoClass, Psd, SynthesisOptions};
use crate::stats::Design;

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
/// The default seed of a road realisation (`--road-seed`).
pub const DEFAULT_ROAD_SEED: u64 = 1;

/// The road surface asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RoadKind {
    /// No roughness (`r = 0`).
    #[default]
    Smooth,
    /// ISO 8608 roughness.
    Rough,
}

impl RoadKind {
    /// `"smooth"` or `"rough"`.
    pub fn as_str(self) -> &'static str {
        match self {
            RoadKind::Smooth => "smooth",
            RoadKind::Rough => "rough",
        }
    }
}

/// How the phases of the roughness harmonics are treated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Phases {
    /// Random phases: moments over the parameters and the phases.
    #[default]
    Random,
    /// One realisation (from the road seed): moments over the parameters for that road.
    Fixed,
}

impl Phases {
    /// `"random"` or `"fixed"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Phases::Random => "random",
            Phases::Fixed => "fixed",
        }
    }
}

/// Where the roughness spectrum came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Spectrum {
    /// The paper's `A_r = 2e-6` m^3/rad (the default).
    Paper,
    /// `--a-r VALUE` / `a_r`.
    Coefficient(f64),
    /// `--class X` / `class`.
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
    pub phases: Phases,
    /// The realisation's seed (fixed phases).
    pub seed: u64,
    /// Whether the first order adds the roughness-sensitivity term (random phases).
    pub sensitivity: bool,
}

impl RoughRoad {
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

    /// The grid's road: random phases, or the realisation of [`RoughRoad::seed`].
    pub fn surface(&self) -> Result<Surface, AnalysisError> {
        Ok(match self.phases {
            Phases::Random => Surface::RandomPhases {
                road: self.road.clone(),
                sensitivity: self.sensitivity,
            },
            Phases::Fixed => Surface::Fixed(self.road.realisation(self.seed)?),
        })
    }
}

/// One setting and where it came from: the command line or the scenario file's `[road]` table.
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

/// The road options given on the command line (`None`/`false`: not given).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RoadFlags {
    /// `--road`, if given explicitly (an explicit `--road smooth` makes the scenario file's
    /// `[road]` table unused).
    pub kind: Option<RoadKind>,
    /// `--class`.
    pub class: Option<String>,
    /// `--a-r`.
    pub a_r: Option<f64>,
    /// `--harmonics` (signed, so that a bad count can be named).
    pub harmonics: Option<i64>,
    /// `--phases`.
    pub phases: Option<Phases>,
    /// `--road-seed`.
    pub seed: Option<u64>,
    /// `--sensitivity`.
    pub sensitivity: bool,
}

/// `"value"`, or `"value" (did you mean "x"?)` for a near miss among `choices`.
fn quoted_with_hint(value: &str, choices: &[&str]) -> String {
    match suggest(value, choices.iter().copied()) {
        Some(c) => format!("\"{value}\" (did you mean \"{c}\"?)"),
        None => format!("\"{value}\""),
    }
}

/// The road settings, not yet checked: each command-line option, or else the key of the
/// scenario file's `[road]` table (`--class` and `--a-r` are one setting, the spectrum: either
/// option replaces the file's `class` or `a_r`). An explicit `--road smooth` makes the file's
/// `[road]` table unused.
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
    pub phases: Option<Given<Phases>>,
    /// `--road-seed` / `seed`.
    pub seed: Option<Given<u64>>,
    /// `--sensitivity` / `sensitivity`.
    pub sensitivity: Option<Given<bool>>,
    /// The scenario file, for messages about its keys.
    pub file: Option<PathBuf>,
}

impl RoadSettings {
    /// The command-line options alone.
    pub fn from_flags(f: &RoadFlags) -> Self {
        RoadSettings {
            kind: f
                .kind
                .map(|k| Given::flag(k, format!("--road {}", k.as_str()))),
            class: f
                .class
                .clone()
                .map(|c| Given::flag(c.clone(), format!("--class {c}"))),
            a_r: f.a_r.map(|a| Given::flag(a, format!("--a-r {}", Num(a)))),
            harmonics: f
                .harmonics
                .map(|n| Given::flag(n, format!("--harmonics {n}"))),
            phases: f
                .phases
                .map(|p| Given::flag(p, format!("--phases {}", p.as_str()))),
            seed: f.seed.map(|s| Given::flag(s, format!("--road-seed {s}"))),
            sensitivity: f
                .sensitivity
                .then(|| Given::flag(true, "--sensitivity".to_string())),
            file: None,
        }
    }

    /// The command-line options over the `[road]` table of a scenario file (`path`, for
    /// messages). Checks the file's `kind` and `phases` strings.
    pub fn merge(
        flags: &RoadFlags,
        spec: &ScenarioSpec,
        path: Option<&Path>,
    ) -> Result<Self, AnalysisError> {
        let mut s = Self::from_flags(flags);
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
            s.a_r = road
                .a_r
                .map(|a| Given::file(a, format!("a_r = {}", Num(a))));
        }
        if s.harmonics.is_none() {
            s.harmonics = road
                .harmonics
                .map(|n| Given::file(n, format!("harmonics = {n}")));
        }
        if s.phases.is_none() {
            if let Some(p) = &road.phases {
                let choices = [("random", Phases::Random), ("fixed", Phases::Fixed)];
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

    /// The value named `value` among `choices` for `[road] key`, or an error saying `what` the
    /// choices are (with a did-you-mean).
    fn file_choice<T: Copy>(
        &self,
        key: &str,
        value: &str,
        choices: &[(&str, T)],
        what: &str,
    ) -> Result<T, AnalysisError> {
        match choices.iter().find(|(name, _)| *name == value) {
            Some(&(_, v)) => Ok(v),
            None => {
                let names: Vec<&str> = choices.iter().map(|(name, _)| *name).collect();
                let shown = quoted_with_hint(value, &names);
                Err(self.error(true, format!("[road] {key} = {shown}: {what}")))
            }
        }
    }

    /// A bad-setting error, prefixed with the scenario file when a setting of it is named.
    fn error(&self, from_file: bool, message: String) -> AnalysisError {
        match (&self.file, from_file) {
            (Some(path), true) => {
                AnalysisError::Setting(format!("scenario file {}: {message}", path.display()))
            }
            _ => AnalysisError::Setting(message),
        }
    }

    /// The settings checked and resolved; `l` is the span (the harmonics' default count and
    /// their spacing, `2 pi / 2L`, follow from it). `None` for a smooth road.
    pub fn resolve(&self, l: Option<f64>) -> Result<Option<RoughRoad>, AnalysisError> {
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
                if a.value > MAX_A_R {
                    return Err(self.error(
                        a.from_file,
                        format!(
                            "{}: the roughness coefficient A_r must be at most {MAX_A_R} m^3/rad \
                             (ISO 8608 class H, the roughest class, has {:.3}; the paper's road \
                             2e-6)",
                            a.label,
                            Psd::iso(IsoClass::H).a_r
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
        let phases = self.phases.as_ref().map_or(Phases::default(), |p| p.value);
        let sensitivity = self.sensitivity.as_ref().filter(|g| g.value);
        if phases == Phases::Random {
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
                return Err(AnalysisError::Setting(format!(
                    "a rough road needs a positive span L, got L = {l}"
                )))
            }
            None => {
                return Err(AnalysisError::Setting(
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
            if n.value > MAX_HARMONICS {
                return Err(self.error(
                    n.from_file,
                    format!(
                        "{}: at most {MAX_HARMONICS} roughness harmonics (each needs its own \
                         response at every time point; the default is 3 per metre of 2L, {} \
                         for this span): use fewer harmonics (--harmonics)",
                        n.label, synthesis.n_harmonics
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

/// The most roughness harmonics a road may have (the memory and time checks of the study bound
/// them further with the other sizes).
pub const MAX_HARMONICS: i64 = 1_000_000;

/// The largest roughness coefficient `A_r`, in m^3/rad (about 60 times ISO 8608 class H's, the
/// roughest class; a larger one is no road, and its samples would all be rejected).
pub const MAX_A_R: f64 = 1.0;

/// Reads and parses a scenario file.
pub fn read_scenario(path: &Path) -> Result<ScenarioSpec, AnalysisError> {
    let text = limits::read_text_file(path, "the scenario file")?;
    parse_scenario(&text, path)
}

/// Parses the text of the scenario file `path` (named in messages).
pub fn parse_scenario(text: &str, path: &Path) -> Result<ScenarioSpec, AnalysisError> {
    toml::from_str(text).map_err(|e: toml::de::Error| {
        let at = e.span().map_or(String::new(), |span| {
            let before = &text.as_bytes()[..span.start.min(text.len())];
            let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
            let start = before
                .iter()
                .rposition(|&b| b == b'\n')
                .map_or(0, |i| i + 1);
            let col = String::from_utf8_lossy(&before[start..]).chars().count() + 1;
            format!(":{line}:{col}")
        });
        AnalysisError::Setting(format!(
            "scenario file {}{at}: {}",
            path.display(),
            e.to_string().trim_end()
        ))
    })
}

/// The mean of a parameter, if the model has it.
pub fn mean_of(sc: &Scenario, name: &str) -> Option<f64> {
    sc.params.iter().find(|p| p.name == name).map(|p| p.mean)
}

/// Midspan, `L / 2`, from the scenario's mean span (the default position); `None` if the model
/// has no parameter `L`.
pub fn midspan(sc: &Scenario) -> Option<f64> {
    mean_of(sc, "L").map(|l| l / 2.0)
}

/// `L / v` (when the vehicle leaves the span) from the scenario's means.
pub fn default_t_end(sc: &Scenario) -> Result<f64, AnalysisError> {
    match (mean_of(sc, "L"), mean_of(sc, "v")) {
        (Some(l), Some(v)) if v > 0.0 && l > 0.0 => Ok(l / v),
        (Some(_), Some(v)) => Err(AnalysisError::Setting(format!(
            "the end time L/v needs positive L and v, got v = {}; give --t-end or a positive --v",
            Num(v)
        ))),
        _ => Err(AnalysisError::Setting(
            "the model has no parameters L and v: give the end time with --t-end or the times with --times".into(),
        )),
    }
}

/// The union of a grid and table times (sorted, equal within 1e-9 relative merged, the table
/// times kept exactly), and each table time's index.
pub fn merge_times(grid: Vec<f64>, table: &[f64]) -> (Vec<f64>, Vec<usize>) {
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

/// The Monte Carlo design by name, `"plain"` or `"lhs"`.
pub fn design_by_name(name: &str) -> Option<Design> {
    match name {
        "plain" => Some(Design::Plain),
        "lhs" => Some(Design::LatinHypercube),
        _ => None,
    }
}

/// The name of a design, `"plain"` or `"lhs"`.
pub fn design_name(d: Design) -> &'static str {
    match d {
        Design::Plain => "plain",
        Design::LatinHypercube => "lhs",
    }
}

/// The settings of a study above the model file's: the scenario file and the command-line
/// options (`None`: not given). [`StudySpec::resolve`] combines them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StudySpec {
    /// The scenario file's contents ([`ScenarioSpec::default`] without one).
    pub scenario: ScenarioSpec,
    /// The scenario file, for messages.
    pub scenario_path: Option<PathBuf>,
    /// The scenario file's text, to place its settings' errors at their lines.
    pub scenario_text: Option<String>,
    /// `--x`: the position.
    pub x: Option<f64>,
    /// `--v`: the mean speed.
    pub v: Option<f64>,
    /// `--modes`.
    pub modes: Option<u32>,
    /// `--dt`: the time step of the output grid.
    pub dt: Option<f64>,
    /// `--t-end`: the end of the output grid.
    pub t_end: Option<f64>,
    /// `--times`: exactly these times.
    pub times: Option<Vec<f64>>,
    /// `--random`: exactly these parameters are random (`none` and empty names ignored).
    pub random: Option<Vec<String>>,
    /// `--cov`: the COV of every random parameter.
    pub cov: Option<f64>,
    /// `--samples` (0 skips Monte Carlo).
    pub samples: Option<usize>,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--design`.
    pub design: Option<Design>,
    /// The road options.
    pub road: RoadFlags,
    /// `--vehicle`.
    pub vehicle: Option<Vehicle>,
    /// `--step`: a coupled model's largest integration step.
    pub step: Option<f64>,
    /// `--response`: which `response` of the model file, by name.
    pub response: Option<String>,
    /// `--peak`: the peak block ([`super::peak::analyse`]).
    pub peak: Option<bool>,
    /// `--sobol N`: Sobol indices by Monte Carlo with `N` base samples (0: none).
    pub sobol: Option<usize>,
    /// `--quantity`: displacement, velocity, acceleration or bending moment (the response
    /// [`Quantity::response`]; a closed-form model's kernels must be that response's).
    pub quantity: Option<Quantity>,
    /// `--pce`, `--pce-degree`, `--pce-design`, `--pce-gradient`: polynomial chaos.
    pub pce: PceFlags,
}

/// The polynomial chaos options of a [`StudySpec`] (`None`: not given). Any of them asks for
/// the chaos; the scenario file's `[run] pce*` keys fill the rest.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PceFlags {
    /// `--pce`.
    pub on: bool,
    /// `--pce-degree`.
    pub degree: Option<u32>,
    /// `--pce-design`.
    pub design: Option<super::pce::Design>,
    /// `--pce-gradient`.
    pub gradient: Option<bool>,
}

/// The vehicle model of a study: the paper's moving force, or a vehicle coupled to the bridge
/// (`model/sprung_mass.vbi`, `model/quarter_car.vbi`). The caller picks the model file by it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Vehicle {
    /// The paper's moving force (eq 15 smooth, eq 20 rough): no interaction.
    #[default]
    MovingForce,
    /// One mass on a spring and dashpot, coupled to the bridge.
    SprungMass,
    /// The paper's two-degree-of-freedom quarter car, coupled to the bridge.
    QuarterCar,
}

impl Vehicle {
    /// Every vehicle, in the order of the documentation.
    pub const ALL: [Vehicle; 3] = [
        Vehicle::MovingForce,
        Vehicle::SprungMass,
        Vehicle::QuarterCar,
    ];

    /// The name used by `--vehicle` and the scenario file (`moving-force`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Vehicle::MovingForce => "moving-force",
            Vehicle::SprungMass => "sprung-mass",
            Vehicle::QuarterCar => "quarter-car",
        }
    }

    /// The vehicle of a name, if it is one.
    pub fn by_name(name: &str) -> Option<Vehicle> {
        Vehicle::ALL.into_iter().find(|v| v.name() == name)
    }
}

/// What a study reports at the point `x`: the bridge's displacement, or a quantity the model
/// file derives from it (`response V = d(W, t)`, `response A = d(W, t, 2)`,
/// `response M = -E*I*d(W, x, 2)`; docs/model.md, "Response quantities"). Each is the response
/// of the model file named [`Quantity::response`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Quantity {
    /// `W`, in m.
    #[default]
    Displacement,
    /// `V = dW/dt`, in m/s.
    Velocity,
    /// `A = d2W/dt2`, in m/s^2.
    Acceleration,
    /// The bending moment `M = -E I d2W/dx2`, in N m (the sign of `W`).
    Moment,
}

impl Quantity {
    /// Every quantity, in the order of the documentation.
    pub const ALL: [Quantity; 4] = [
        Quantity::Displacement,
        Quantity::Velocity,
        Quantity::Acceleration,
        Quantity::Moment,
    ];

    /// The name used by `--quantity` and the scenario file (`displacement`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Displacement => "displacement",
            Quantity::Velocity => "velocity",
            Quantity::Acceleration => "acceleration",
            Quantity::Moment => "moment",
        }
    }

    /// The quantity of a name, if it is one.
    pub fn by_name(name: &str) -> Option<Quantity> {
        Quantity::ALL.into_iter().find(|q| q.name() == name)
    }

    /// The name of the model file's response that holds it.
    pub fn response(self) -> &'static str {
        match self {
            Quantity::Displacement => "W",
            Quantity::Velocity => "V",
            Quantity::Acceleration => "A",
            Quantity::Moment => "M",
        }
    }

    /// The quantity a response name holds, if it is one of [`Quantity::response`].
    pub fn of_response(name: &str) -> Option<Quantity> {
        Quantity::ALL.into_iter().find(|q| q.response() == name)
    }

    /// Its SI unit.
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Displacement => "m",
            Quantity::Velocity => "m/s",
            Quantity::Acceleration => "m/s^2",
            Quantity::Moment => "N m",
        }
    }
}

/// The methods a study runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Methods {
    /// Second order (generated Hessian).
    pub second_order: bool,
    /// First and second order with finite differences.
    pub finite_differences: bool,
    /// Monte Carlo.
    pub monte_carlo: bool,
}

impl Methods {
    /// Every method the grid's road allows: second order and finite differences need one
    /// road profile (not random phases).
    pub fn all_for(road: &Surface) -> Self {
        let one_profile = !matches!(road, Surface::RandomPhases { .. });
        Methods {
            second_order: one_profile,
            finite_differences: one_profile,
            monte_carlo: true,
        }
    }
}

/// A resolved study: ready to [`Study::run`].
pub struct Study<'m> {
    /// The model.
    pub model: &'m dyn Kernels,
    /// The parameters.
    pub scenario: Scenario,
    /// Where, when, and on which road.
    pub grid: Grid,
    /// Indices into `grid.times` of the times a table reports.
    pub table_idx: Vec<usize>,
    /// Whether the times were given explicitly (`--times` or `[run] times`).
    pub explicit_times: bool,
    /// The rough road as resolved (`None` for a smooth one); its surface is `grid.road`.
    pub road: Option<RoughRoad>,
    /// The methods (first order always).
    pub methods: Methods,
    /// Monte Carlo settings.
    pub mc: McOptions,
    /// Why Monte Carlo is skipped (`--samples 0` or `[run] samples = 0`), if it is.
    pub mc_skipped: Option<String>,
    /// Polynomial chaos settings, when asked for.
    pub pce: Option<super::pce::PceOptions>,
    /// Warnings found while resolving the settings (say a COV above 1).
    pub warnings: Vec<Warning>,
    /// Whether the run computes the peak block ([`super::peak`]).
    pub peak: bool,
    /// The model of the static response of a coupled vehicle (the moving force of the same
    /// weight), set by the caller ([`Study::with_static_model`]); a closed-form model crawls
    /// itself.
    pub static_model: Option<StaticModel<'m>>,
    /// Sobol indices by Monte Carlo ([`super::sobol`]), if asked for (its seed is Monte
    /// Carlo's).
    pub sobol: Option<SobolOptions>,
}

impl StudySpec {
    /// The scenario file read from `path` under these options.
    pub fn with_scenario_file(mut self, path: &Path) -> Result<Self, AnalysisError> {
        let text = limits::read_text_file(path, "the scenario file")?;
        self.scenario = parse_scenario(&text, path)?;
        self.scenario_path = Some(path.to_path_buf());
        self.scenario_text = Some(text);
        Ok(self)
    }

    /// The road settings, the options over the scenario file's `[road]` (checked when the study
    /// is resolved). Their [`RoadSettings::kind`] chooses the model when none is given.
    pub fn road_settings(&self) -> Result<RoadSettings, AnalysisError> {
        RoadSettings::merge(&self.road, &self.scenario, self.scenario_path.as_deref())
    }

    /// The vehicle: `--vehicle`, else the scenario file's `[run] vehicle`, else the moving force.
    pub fn vehicle(&self) -> Result<Vehicle, AnalysisError> {
        if let Some(v) = self.vehicle {
            return Ok(v);
        }
        let run = self.scenario.run.as_ref();
        match run.and_then(|r| r.vehicle.as_deref()) {
            None => Ok(Vehicle::MovingForce),
            Some(name) => Vehicle::by_name(name).ok_or_else(|| {
                AnalysisError::Setting(format!(
                    "{}: [run] vehicle must be one of {}, got \"{name}\"",
                    self.scenario_file(),
                    Vehicle::ALL.map(|v| format!("\"{}\"", v.name())).join(", ")
                ))
            }),
        }
    }

    /// The quantity: `--quantity`, else the scenario file's `[run] quantity`, else the
    /// displacement.
    pub fn quantity(&self) -> Result<Quantity, AnalysisError> {
        if let Some(q) = self.quantity {
            return Ok(q);
        }
        let run = self.scenario.run.as_ref();
        match run.and_then(|r| r.quantity.as_deref()) {
            None => Ok(Quantity::Displacement),
            Some(name) => Quantity::by_name(name).ok_or_else(|| {
                AnalysisError::Setting(format!(
                    "{}: [run] quantity must be one of {}, got \"{name}\"",
                    self.scenario_file(),
                    Quantity::ALL
                        .map(|q| format!("\"{}\"", q.name()))
                        .join(", ")
                ))
            }),
        }
    }

    /// The chaos settings: the options over the scenario file's `[run] pce*` keys; `None`
    /// when neither asks for the chaos.
    fn resolve_pce(
        &self,
        run: &super::scenario::RunSpec,
        file: &str,
        grid: &Grid,
        sc: &Scenario,
    ) -> Result<Option<super::pce::PceOptions>, AnalysisError> {
        use super::pce::{Design as PceDesign, PceOptions};
        let f = &self.pce;
        let wanted = f.on
            || f.degree.is_some()
            || f.design.is_some()
            || f.gradient.is_some()
            || run.pce.unwrap_or(false)
            || run.pce_degree.is_some()
            || run.pce_design.is_some()
            || run.pce_gradient.is_some();
        if !wanted || (run.pce == Some(false) && !f.on) {
            return Ok(None);
        }
        let design = match (f.design, run.pce_design.as_deref()) {
            (Some(d), _) => d,
            (None, None) => PceDesign::default(),
            (None, Some(name)) => PceDesign::by_name(name).ok_or_else(|| {
                AnalysisError::Setting(format!(
                    "{file}: [run] pce-design must be \"smolyak\", \"lhs\", \"sobol\" or \"tensor\", got \"{name}\""
                ))
            })?,
        };
        let opts = PceOptions {
            degree: f
                .degree
                .or(run.pce_degree)
                .unwrap_or(super::pce::DEFAULT_DEGREE),
            design,
            gradient: f.gradient.or(run.pce_gradient).unwrap_or(false),
            seed: self.seed.or(run.seed).unwrap_or(DEFAULT_SEED),
            ..PceOptions::default()
        };
        opts.validate()?;
        opts.check_size(sc.random_indices().len())?;
        if matches!(grid.road, Surface::RandomPhases { .. }) {
            return Err(AnalysisError::Setting(
                "polynomial chaos (--pce) is not available over a road with random phases (it \
                 expands the response of one road): give --phases fixed"
                    .into(),
            ));
        }
        if opts.design == PceDesign::Sobol
            && sc.random_indices().len() > super::pce::design::SOBOL_MAX_DIM
        {
            return Err(AnalysisError::Setting(format!(
                "the chaos's Sobol design holds at most {} random parameters, got {}: use \
                 --pce-design lhs or smolyak",
                super::pce::design::SOBOL_MAX_DIM,
                sc.random_indices().len()
            )));
        }
        Ok(Some(opts))
    }

    /// The scenario file's name for messages.
    fn scenario_file(&self) -> String {
        self.scenario_path
            .as_ref()
            .map_or("the scenario file".to_string(), |p| p.display().to_string())
    }

    /// The study on `model`: the model file's defaults, then the scenario file, then the
    /// options; checked (every error names the option, the file's key or the parameter).
    pub fn resolve<'m>(&self, model: &'m dyn Kernels) -> Result<Study<'m>, AnalysisError> {
        let spec = &self.scenario;
        let road_settings = self.road_settings()?;
        // the road's own options first: they need no model evaluation
        if road_settings.kind() == RoadKind::Smooth {
            road_settings.resolve(None)?;
        }
        let mut warnings = Vec::new();
        let mut scenario = Scenario::from_plan(model.plan());
        let at = |table: &str, k: usize, key: Option<&str>| {
            let (path, text) = (self.scenario_path.as_ref()?, self.scenario_text.as_ref()?);
            let (line, col) = super::scenario::locate_key(text, table, k, key)?;
            Some(format!("{}:{line}:{col}", path.display()))
        };
        scenario.apply_located(spec, &at)?;
        let file = self
            .scenario_path
            .as_ref()
            .map_or("the scenario file".to_string(), |p| p.display().to_string());
        if let Some(cov) = spec.cov {
            warnings.extend(Warning::large_cov(cov, &format!("{file}: cov = {cov}")));
        }
        for (name, p) in &spec.param {
            if let Some(cov) = p.cov {
                let what = format!("{file}: [param.{name}] cov = {cov}");
                warnings.extend(Warning::large_cov(cov, &what));
            }
        }
        let run = spec.run.clone().unwrap_or_default();
        // the chaos's keys (`run` is taken apart below)
        let run_pce = super::scenario::RunSpec {
            pce: run.pce,
            pce_degree: run.pce_degree,
            pce_design: run.pce_design.clone(),
            pce_gradient: run.pce_gradient,
            seed: run.seed,
            ..Default::default()
        };
        if let Some(v) = self.v {
            scenario
                .set_mean("v", v)
                .map_err(given(format!("--v {}", Num(v))))?;
        }
        if let Some(names) = &self.random {
            let names: Vec<&str> = names
                .iter()
                .map(|s| s.trim())
                .filter(|s| !s.is_empty() && *s != "none")
                .collect();
            scenario.set_random(&names)?;
        }
        if let Some(cov) = self.cov {
            scenario
                .set_cov_all(cov)
                .map_err(given(format!("--cov {}", Num(cov))))?;
            if let Some(p) = scenario
                .params
                .iter()
                .find(|p| p.random && !p.spread_sd().is_finite())
            {
                return Err(AnalysisError::Setting(format!(
                    "--cov {}: the standard deviation of '{}' (mean {}) would not be a finite \
                     number; a COV is a fraction of the mean, e.g. 0.05",
                    Num(cov),
                    p.name,
                    Num(p.mean)
                )));
            }
            warnings.extend(Warning::large_cov(cov, &format!("--cov {cov}")));
        }
        scenario
            .validate()
            .map_err(|e| match (&e, &self.scenario_path) {
                (
                    AnalysisError::CorrelationNotRandom { .. }
                    | AnalysisError::NotPositiveDefinite { .. },
                    Some(path),
                ) if !spec.correlation.is_empty() => {
                    let at = self
                        .scenario_text
                        .as_deref()
                        .and_then(|t| super::scenario::locate_key(t, "correlation", 0, None))
                        .map_or(String::new(), |(l, c)| format!(":{l}:{c}"));
                    AnalysisError::InFile {
                        at: format!("{}{at}", path.display()),
                        source: Box::new(e),
                    }
                }
                _ => e,
            })?;

        let x = match self.x.or(run.x) {
            Some(x) => x,
            None => midspan(&scenario).ok_or_else(|| {
                AnalysisError::Setting(
                    "the model has no parameter L: give the position with --x".into(),
                )
            })?,
        };
        let x_label = match (self.x, run.x) {
            (Some(x), _) => format!("--x {}", Num(x)),
            (None, Some(x)) => format!("{file}: [run] x = {}", Num(x)),
            (None, None) => format!("the default position x = L/2 = {}", Num(x)),
        };
        if !x.is_finite() {
            return Err(AnalysisError::Setting(format!(
                "{x_label}: the position must be a finite number of metres"
            )));
        }
        if let Err(e) = crate::eval::check_requirements(model, &scenario.means(), x) {
            let mut options = vec![];
            if self.x.is_some() || run.x.is_some() {
                options.push(x_label.clone());
            }
            if let Some(v) = self.v {
                options.push(format!("--v {}", Num(v)));
            }
            return Err(if options.is_empty() {
                e.into()
            } else {
                given(options.join(", "))(e.into())
            });
        }
        let modes = self.modes.or(run.modes).unwrap_or(DEFAULT_MODES);
        // where each size came from, for the messages of the checks
        let label = |flag: &str, key: &str, v: String| match self.scenario_path.as_ref() {
            Some(_) if !key.is_empty() => format!("{file}: [run] {key} = {v}"),
            _ => format!("{flag} {v}"),
        };
        let modes_label = if self.modes.is_some() || run.modes.is_none() {
            format!("--modes {modes}")
        } else {
            label("--modes", "modes", modes.to_string())
        };
        if modes == 0 {
            return Err(AnalysisError::Setting(format!(
                "{modes_label}: the number of modes must be at least 1"
            )));
        }
        let times_label;
        let times_fix;
        let (times, table_idx, explicit_times) = match self.times.clone().or(run.times) {
            Some(times) => {
                times_label = if self.times.is_some() {
                    format!("--times ({} times)", times.len())
                } else {
                    format!("{file}: [run] times ({} times)", times.len())
                };
                times_fix = "give fewer times".to_string();
                if times.is_empty() {
                    return Err(AnalysisError::NoTimes);
                }
                check_times(&times, &times_label)?;
                let idx = (0..times.len()).collect();
                (times, idx, true)
            }
            None => {
                let dt = self.dt.or(run.dt).unwrap_or(DEFAULT_DT);
                let dt_label = match (self.dt, run.dt) {
                    (Some(d), _) => format!("--dt {}", Num(d)),
                    (None, Some(d)) => label("--dt", "dt", Num(d).to_string()),
                    (None, None) => format!("the default --dt {DEFAULT_DT}"),
                };
                if !(dt.is_finite() && dt > 0.0) {
                    return Err(AnalysisError::Setting(format!(
                        "{dt_label}: the time step of the output grid must be a positive number \
                         of seconds"
                    )));
                }
                let (t_end, t_end_label) = match (self.t_end, run.t_end) {
                    (Some(t), _) => (t, format!("--t-end {}", Num(t))),
                    (None, Some(t)) => (t, label("--t-end", "t-end", Num(t).to_string())),
                    (None, None) => {
                        let t = default_t_end(&scenario)?;
                        let v = match self.v {
                            Some(v) => format!(" from --v {}", Num(v)),
                            None => String::new(),
                        };
                        (t, format!("the default end time L/v = {} s{v}", Num(t)))
                    }
                };
                if !(t_end.is_finite() && t_end >= 0.0) {
                    return Err(AnalysisError::Setting(format!(
                        "{t_end_label}: the end time must be a finite number of seconds >= 0 \
                         (t = 0 is when the vehicle enters the span){}",
                        if self.t_end.is_none() && run.t_end.is_none() {
                            "; give --t-end or --times"
                        } else {
                            ""
                        }
                    )));
                }
                let points = (t_end / dt).floor() + 1.0;
                times_fix = if self.t_end.is_none() && run.t_end.is_none() {
                    "give a shorter --t-end, a larger --dt or the times with --times".to_string()
                } else {
                    "give a shorter end time, a larger --dt or the times with --times".to_string()
                };
                times_label = format!(
                    "{t_end_label} with {dt_label} ({} time points)",
                    Num(points)
                );
                if points > MAX_POINTS {
                    return Err(AnalysisError::Setting(format!(
                        "{times_label}: at most {} time points (the history of every method is \
                         kept at each); {times_fix}",
                        Num(MAX_POINTS)
                    )));
                }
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
            let plan = model.plan();
            if !plan.uses_road {
                return Err(AnalysisError::ModelIgnoresRoad {
                    model: plan.name.to_string(),
                });
            }
        }
        let surface = match &road {
            Some(r) => r.surface()?,
            None => Surface::Smooth,
        };
        let response = resolve_quantity(
            self,
            model,
            self.response.as_deref().or(run.response.as_deref()),
        )?;
        let step = match (self.step, run.step) {
            (Some(h), _) => Some(check_step(h, "--step")?),
            (None, Some(h)) => Some(check_step(h, &format!("{file}: [run] step"))?),
            (None, None) => None,
        };
        if step.is_some() && model.coupled().is_none() {
            return Err(AnalysisError::Setting(format!(
                "the integration step ({}) applies to coupled vehicles only; model '{}' is a closed-form moving-force model",
                if self.step.is_some() {
                    "--step".to_string()
                } else {
                    format!("{file}: [run] step")
                },
                model.plan().name
            )));
        }
        let grid = Grid {
            x,
            times,
            modes,
            road: surface,
            response,
            step,
        };
        grid.validate()?;
        let design = match (self.design, run.design.as_deref()) {
            (Some(d), _) => d,
            (None, None) => Design::Plain,
            (None, Some(name)) => design_by_name(name).ok_or_else(|| {
                AnalysisError::Setting(format!(
                    "{file}: [run] design must be \"plain\" or \"lhs\", got \"{name}\""
                ))
            })?,
        };
        let samples = self.samples.or(run.samples).unwrap_or(DEFAULT_SAMPLES);
        let mc_skipped = (samples == 0).then(|| {
            if self.samples.is_some() {
                "--samples 0".to_string()
            } else {
                "[run] samples = 0".to_string()
            }
        });
        let mut methods = Methods::all_for(&grid.road);
        methods.monte_carlo = samples > 0;
        let mc = McOptions {
            samples,
            seed: self.seed.or(run.seed).unwrap_or(DEFAULT_SEED),
            design,
        };
        let sobol = match (self.sobol, run.sobol) {
            (Some(n), _) => Some((n, format!("--sobol {n}"))),
            (None, Some(n)) => Some((n, format!("{file}: [run] sobol = {n}"))),
            (None, None) => None,
        };
        let sobol = match sobol {
            None | Some((0, _)) => None,
            Some((1, label)) => {
                return Err(AnalysisError::Setting(format!(
                    "{label}: Sobol indices need at least 2 base samples (rows of the matrices A \
                     and B); a few thousand give intervals of a few hundredths"
                )))
            }
            Some((_, label)) if scenario.random_indices().is_empty() => {
                return Err(AnalysisError::Setting(format!(
                    "{label}: Sobol indices need at least one random parameter (--random)"
                )))
            }
            Some((n, label)) => Some((
                SobolOptions {
                    base_samples: n,
                    seed: mc.seed,
                    bootstrap: DEFAULT_BOOTSTRAP,
                },
                label,
            )),
        };
        let pce = self.resolve_pce(&run_pce, &file, &grid, &scenario)?;
        let samples_label = if self.samples.is_some() || run.samples.is_none() {
            format!("--samples {samples}")
        } else {
            label("--samples", "samples", samples.to_string())
        };
        let work = workload(
            model,
            &scenario,
            &grid,
            road.as_ref(),
            methods,
            mc,
            pce,
            Labels {
                sobol: sobol
                    .as_ref()
                    .map(|(o, label)| (o.base_samples, label.clone(), table_idx.clone())),
                modes: modes_label,
                samples: samples_label,
                times: (times_label, times_fix),
                harmonics: road_settings.harmonics.as_ref().map(|g| g.label.clone()),
                step: self
                    .step
                    .map(|h| format!("--step {}", Num(h)))
                    .or_else(|| run.step.map(|h| format!("{file}: [run] step = {}", Num(h)))),
            },
        )?;
        let peak = self.peak.or(run.peak).unwrap_or(false);
        let mut work = work;
        if peak && methods.monte_carlo {
            // the peak block's Monte Carlo: every sample's history again, and its static peak
            work.value_evaluations += mc.samples as f64;
        }
        work.check()?;
        Ok(Study {
            pce,
            model,
            scenario,
            grid,
            table_idx,
            explicit_times,
            road,
            methods,
            mc,
            mc_skipped,
            warnings,
            peak,
            static_model: None,
            sobol: sobol.map(|(o, _)| o),
        })
    }
}

/// Where the sizes of a study came from, for [`workload`]'s messages.
struct Labels {
    modes: String,
    samples: String,
    /// The time points and the way to fewer.
    times: (String, String),
    harmonics: Option<String>,
    step: Option<String>,
    /// Sobol's base samples, their label and the table's times (the rows kept for the
    /// bootstrap are at those and a coarse grid).
    sobol: Option<(usize, String, Vec<usize>)>,
}

/// The study's cost in the terms of [`limits::Workload`].
#[allow(clippy::too_many_arguments)] // one per method's settings, as the study holds them
fn workload(
    model: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    road: Option<&RoughRoad>,
    methods: Methods,
    mc: McOptions,
    pce: Option<super::pce::PceOptions>,
    labels: Labels,
) -> Result<Workload, AnalysisError> {
    let n = sc.params.iter().filter(|p| p.random).count() as f64;
    let points = grid.times.len() as f64;
    let harmonics = road.map_or(0.0, |r| r.road.synthesis.n_harmonics as f64);
    let sensitivity = road.is_some_and(|r| r.sensitivity && r.phases == Phases::Random);
    let mut derivative = 1.0 + n;
    if sensitivity {
        derivative += harmonics * (1.0 + n);
    }
    let mut value = pce.map_or(0.0, |o| {
        if o.gradient {
            0.0
        } else {
            o.evaluations(n as usize) as f64
        }
    });
    if let Some(o) = pce.filter(|o| o.gradient) {
        derivative += (o.evaluations(n as usize) as f64) * (1.0 + n);
    }
    if methods.second_order {
        derivative += 1.0 + n + n * (n + 1.0) / 2.0;
    }
    if methods.finite_differences {
        value += (1.0 + 2.0 * n) + (1.0 + 2.0 * n + 2.0 * n * (n - 1.0).max(0.0));
    }
    if methods.monte_carlo {
        value += mc.samples as f64;
    }
    // Sobol: N (k + 2) + 1 value evaluations (the road's phases one more input), and the rows
    // kept for the bootstrap, N (k + 2) values at each interval time, counted as stored samples
    // of n values each
    let mut sobol_rows = 0.0;
    let mut sobol_size = None;
    if let Some((base, label, table_idx)) = labels.sobol {
        let phases = matches!(grid.road, Surface::RandomPhases { .. });
        let k = n + if phases { 1.0 } else { 0.0 };
        value += base as f64 * (k + 2.0) + 1.0;
        let kept = interval_times(grid.times.len(), &table_idx).len() as f64;
        sobol_rows = base as f64 * (k + 2.0) * kept / n.max(1.0);
        sobol_size = Some(Size {
            label,
            value: base as f64,
            default: 2000.0,
            fix: "use fewer base samples (--sobol)".into(),
        });
    }
    let mut sizes = vec![
        Size {
            label: labels.modes,
            value: f64::from(grid.modes),
            default: f64::from(DEFAULT_MODES),
            fix: "use fewer modes (--modes)".into(),
        },
        Size {
            label: labels.samples,
            value: if methods.monte_carlo {
                mc.samples as f64
            } else {
                0.0
            },
            default: DEFAULT_SAMPLES as f64,
            fix: "use fewer samples (--samples)".into(),
        },
        Size {
            label: labels.times.0,
            value: points,
            default: 801.0,
            fix: labels.times.1,
        },
    ];
    if let (Some(label), Some(r)) = (labels.harmonics, road) {
        let l = r.road.synthesis.l_c;
        sizes.push(Size {
            label,
            value: harmonics,
            default: SynthesisOptions::for_span(l / 2.0, 1).n_harmonics as f64,
            fix: "use fewer harmonics (--harmonics)".into(),
        });
    }
    sizes.extend(sobol_size);
    let mut steps = 0.0;
    if let Some(sys) = model.coupled() {
        let t_max = grid.times.iter().fold(0.0f64, |m, &t| m.max(t));
        let h = at_means(grid, sc, |req| crate::ode::step_of(sys, req))?;
        if h > 0.0 {
            // the extrapolated scheme's two runs: steps h and h/2
            steps = 3.0 * (t_max / h).ceil() + points;
        }
        if let Some(label) = labels.step {
            sizes.push(Size {
                label,
                value: steps,
                default: 1e5,
                fix: "use a larger --step".into(),
            });
        }
    }
    Ok(Workload {
        points,
        modes: f64::from(grid.modes),
        steps,
        harmonics,
        random: n,
        value_evaluations: value,
        derivative_evaluations: derivative,
        stored_samples: sobol_rows
            + match (methods.monte_carlo, mc.design) {
                (true, Design::LatinHypercube) => mc.samples as f64,
                _ => 0.0,
            },
        sizes,
    })
}

/// Whether the response `req.response` of a coupled model reads the vehicle's states (its
/// row's global columns, at the mean parameters on the span, are not all zero).
/// `f` of the evaluation request at the parameters' means (with the road's harmonics on a road
/// with random phases): what a coupled model's default step and warnings are decided on.
fn at_means<T>(
    grid: &Grid,
    sc: &Scenario,
    f: impl FnOnce(&crate::eval::Request<'_>) -> T,
) -> Result<T, AnalysisError> {
    let harmonics = match &grid.road {
        Surface::RandomPhases { road, .. } => Some(road.harmonics()?),
        _ => None,
    };
    let p = sc.means();
    let req = grid
        .request(&p)
        .with_road(grid.road.profile().or(harmonics.as_ref()));
    Ok(f(&req))
}

fn reads_vehicle(sys: &dyn crate::lower::system::Coupled, req: &crate::eval::Request<'_>) -> bool {
    let plan = sys.system();
    let cols = plan.n_cols();
    let mut rows = vec![0.0; plan.n_global_rows() * cols];
    let m = crate::lower::plan::ModeContext {
        p: req.params,
        x: req.x,
        j: 1.0,
        road: req.road,
    };
    sys.global_rows(
        crate::lower::plan::Order::Value,
        &m,
        0.5 * req.times.last().copied().unwrap_or(1.0),
        &mut rows,
    );
    let row = plan.n_global_eqs + req.response;
    let [_, globals, sums, ..] = plan.col_starts();
    rows[row * cols + globals..row * cols + sums]
        .iter()
        .any(|&c| c != 0.0)
}

/// The response of the study's quantity ([`StudySpec::quantity`]) and `--response`: the
/// index among a coupled model's responses; a closed-form model's kernels must be those of the
/// quantity's response (the caller loads them: [`Kernels::response`]).
fn resolve_quantity(
    spec: &StudySpec,
    model: &dyn Kernels,
    response: Option<&str>,
) -> Result<usize, AnalysisError> {
    let quantity = spec.quantity()?;
    let option = match spec.quantity {
        Some(q) => format!("--quantity {}", q.name()),
        None => format!(
            "{}: [run] quantity = \"{}\"",
            spec.scenario_file(),
            quantity.name()
        ),
    };
    if quantity == Quantity::Displacement && model.response().is_none() {
        return resolve_response(model, response);
    }
    if let Some(name) = response {
        return Err(AnalysisError::Setting(format!(
            "{option} and --response {name} both choose the response: give one of them"
        )));
    }
    let wanted = quantity.response();
    let missing = |has: String| {
        AnalysisError::Setting(format!(
            "{option}: model '{}' ({}) has no response '{wanted}' (the {} {}); its responses: \
             {has}. docs/model.md, \"Response quantities\", says how a model file derives one",
            model.plan().name,
            model.plan().file,
            quantity.name(),
            match quantity {
                Quantity::Displacement => "W".to_string(),
                Quantity::Velocity => "d(W, t)".to_string(),
                Quantity::Acceleration => "d(W, t, 2)".to_string(),
                Quantity::Moment => "-E*I*d(W, x, 2)".to_string(),
            }
        ))
    };
    match model.coupled() {
        Some(sys) => {
            let names = &sys.system().responses;
            names.iter().position(|r| r == wanted).ok_or_else(|| {
                missing(
                    names
                        .iter()
                        .map(|r| r.to_string())
                        .collect::<Vec<_>>()
                        .join(", "),
                )
            })
        }
        None => match model.response() {
            Some(r) if r == wanted => Ok(0),
            Some(r) => Err(missing(format!("these kernels are those of '{r}'"))),
            None => Err(missing("these kernels are those of its first".to_string())),
        },
    }
}

/// The index of the response named `name` among the model's (`None`: the first).
fn resolve_response(model: &dyn Kernels, name: Option<&str>) -> Result<usize, AnalysisError> {
    let Some(name) = name else { return Ok(0) };
    let names: Vec<String> = match model.coupled() {
        Some(sys) => sys
            .system()
            .responses
            .iter()
            .map(|r| r.to_string())
            .collect(),
        None => vec![model.plan().name.to_string()],
    };
    match model.coupled() {
        Some(sys) => sys
            .system()
            .responses
            .iter()
            .position(|r| r == name)
            .ok_or_else(|| {
                AnalysisError::Setting(format!(
                    "model '{}' has no response '{name}'; its responses: {}",
                    model.plan().name,
                    names.join(", ")
                ))
            }),
        None => Err(AnalysisError::Setting(format!(
            "--response '{name}': model '{}' has one response (choosing one is for coupled vehicles)",
            model.plan().name
        ))),
    }
}

/// Wraps an error with the option (and value) it came from.
fn given(label: String) -> impl FnOnce(AnalysisError) -> AnalysisError {
    move |e| AnalysisError::Given {
        given: label,
        source: Box::new(e),
    }
}

/// The most points an output grid may have.
pub const MAX_POINTS: f64 = 1e7;

/// Finite, non-negative times, or an error naming `what` (the option) and the time.
fn check_times(times: &[f64], what: &str) -> Result<(), AnalysisError> {
    match times.iter().find(|t| !(t.is_finite() && **t >= 0.0)) {
        None => Ok(()),
        Some(&t) => Err(AnalysisError::Setting(format!(
            "{what}: the time {} s is {}: times are finite and >= 0 (t = 0 is when the vehicle \
             enters the span)",
            Num(t),
            if t.is_finite() {
                "negative"
            } else {
                "not a finite number"
            }
        ))),
    }
}

/// A positive finite integration step, or an error naming `what`.
fn check_step(h: f64, what: &str) -> Result<f64, AnalysisError> {
    if h.is_finite() && h > 0.0 {
        Ok(h)
    } else {
        Err(AnalysisError::Setting(format!(
            "{what} = {}: the integration step must be a positive number of seconds",
            Num(h)
        )))
    }
}

impl<'m> Study<'m> {
    /// The study with `model` as the static model of the peak block (a coupled vehicle's
    /// moving force of the same weight).
    pub fn with_static_model(mut self, model: StaticModel<'m>) -> Self {
        self.static_model = Some(model);
        self
    }

    /// The static model of the peak block, or why there is none.
    fn static_for_peak(&self) -> Result<StaticModel<'m>, String> {
        if let Some(sys) = self.model.coupled() {
            let name = sys.system().responses[self.grid.response].to_string();
            if name != "W" {
                return Err(format!(
                    "the static counterpart of {name} is not computed (the DAF is of the \
                     displacement W)"
                ));
            }
        }
        match (&self.static_model, self.model.coupled()) {
            (Some(s), _) => Ok(s.clone()),
            (None, None) => Ok(StaticModel {
                kernels: self.model,
                fixed: Vec::new(),
                label: format!(
                    "model '{}' crawling at {CRAWL} times the speed (smooth road)",
                    self.model.plan().name
                ),
            }),
            (None, Some(_)) => Err(
                "a coupled vehicle's static response is the moving force's of \
                                    the same weight, and no moving-force model was given"
                    .to_string(),
            ),
        }
    }
}

impl Study<'_> {
    /// Runs the methods, one after the other. `progress`, if given, is called as
    /// `progress(method, done, total)`: for the moment methods with the modes done out of the
    /// modes of all their evaluations (every 64 modes), for Monte
    /// Carlo with the samples done out of the samples. The report carries the resolution's
    /// warnings and those of the run (say a Monte Carlo run that rejected more than 1% of its
    /// samples).
    pub fn run(
        &self,
        progress: Option<&(dyn Fn(Method, usize, usize) + Sync)>,
    ) -> Result<StudyReport, AnalysisError> {
        let (k, sc, grid) = (self.model, &self.scenario, &self.grid);
        // each moment method's reports of modes, labelled with the method
        let labelled = |method: Method| {
            move |done: usize, total: usize| {
                if let Some(report) = progress {
                    report(method, done, total);
                }
            }
        };
        let [r1, r2, r3, r4] = [
            Method::FirstOrder,
            Method::SecondOrder,
            Method::FdFirstOrder,
            Method::FdSecondOrder,
        ]
        .map(labelled);
        let on = progress.is_some();
        let first = first_order_reporting(k, sc, grid, on.then_some(&r1))?;
        let m = self.methods;
        let second = m
            .second_order
            .then(|| second_order_reporting(k, sc, grid, on.then_some(&r2)))
            .transpose()?;
        let mut warnings = self.warnings.clone();
        // finite differences check the generated derivatives: a perturbed point that the
        // model's `require` refuses (a mean at a bound, say x = L with L random) skips them
        // with a warning naming the point, instead of stopping the run
        let (fd_first, fd_second) = if m.finite_differences {
            let both = finite_difference_reporting(k, sc, grid, Order::Gradient, on.then_some(&r3))
                .and_then(|a| {
                    let b = finite_difference_reporting(
                        k,
                        sc,
                        grid,
                        Order::Hessian,
                        on.then_some(&r4),
                    )?;
                    Ok((a, b))
                });
            match both {
                Ok((a, b)) => (Some(a), Some(b)),
                Err(AnalysisError::Response(e @ ResponseError::Requirement { .. })) => {
                    warnings.push(Warning {
                        message: format!(
                            "finite differences skipped: a finite-difference point (the means \
                             moved by the relative step {FD_STEP}) is outside the model's \
                             domain: {e}; the other methods are unaffected"
                        ),
                    });
                    (None, None)
                }
                Err(e) => return Err(e),
            }
        } else {
            (None, None)
        };
        let samples = |done: usize| {
            if let Some(report) = progress {
                report(Method::MonteCarlo, done, self.mc.samples);
            }
        };
        let mc = (m.monte_carlo && self.mc.samples > 0)
            .then(|| {
                let p: Option<&(dyn Fn(usize) + Sync)> = on.then_some(&samples);
                monte_carlo(k, sc, grid, self.mc, p)
            })
            .transpose()?;
        // Sobol indices by Monte Carlo, compared with the first-order importance factors
        let sobol = match self.sobol {
            Some(options) => {
                let rows = |done: usize| {
                    if let Some(report) = progress {
                        report(Method::Sobol, done, options.base_samples);
                    }
                };
                let p: Option<&(dyn Fn(usize) + Sync)> = on.then_some(&rows);
                let ci = interval_times(grid.times.len(), &self.table_idx);
                let mut s = super::sobol::sobol(k, sc, grid, options, &ci, p)?;
                s.comparison = s.compare(&first);
                warnings.extend(Warning::sobol_rejections(&s));
                Some(s)
            }
            None => None,
        };
        if let Some(sys) = k.coupled() {
            let moving: Vec<&str> = sys
                .system()
                .switch_params
                .iter()
                .filter_map(|&i| sc.params.get(i as usize))
                .filter(|p| p.random)
                .map(|p| p.name.as_str())
                .collect();
            warnings.extend(Warning::moving_switch(&moving));
        }
        if let Some(mc) = &mc {
            warnings.extend(Warning::rejections(mc, sc));
            if mc.accepted < 2 {
                warnings.push(Warning {
                    message: format!(
                        "Monte Carlo accepted {} sample{}: its SD and confidence intervals are \
                         undefined (shown as - in the table, null in JSON); use more samples \
                         (--samples)",
                        mc.accepted,
                        if mc.accepted == 1 { "" } else { "s" }
                    ),
                });
            }
        }
        // the peak block (docs/peak.md)
        let peak = if self.peak {
            let mc = (m.monte_carlo && self.mc.samples > 0).then_some(self.mc);
            let r = super::peak::analyse(k, self.static_for_peak(), sc, grid, mc)?;
            warnings.extend(r.warnings().into_iter().map(|message| Warning { message }));
            Some(r)
        } else {
            None
        };
        // polynomial chaos (docs/pce.md): a design point outside the model's domain skips it
        // with a warning naming the point
        let pce = match self.pce.filter(|_| !sc.random_indices().is_empty()) {
            None => None,
            Some(o) => match super::pce::pce(k, sc, grid, &o) {
                Ok(e) => Some(e),
                Err(e @ AnalysisError::Setting(_)) => {
                    warnings.push(Warning {
                        message: format!("polynomial chaos skipped: {e}"),
                    });
                    None
                }
                Err(e) => return Err(e),
            },
        };
        // the verdicts on the Taylor moments (docs/reliability.md)
        let reliability = (!sc.random_indices().is_empty()).then(|| {
            super::reliability::Reliability::new(
                super::reliability::check(k, sc, grid),
                &first,
                second.as_ref(),
                fd_first.as_ref(),
                fd_second.as_ref(),
            )
        });
        if let Some(r) = &reliability {
            warnings.extend(r.warning(&grid.times, &self.table_idx));
        }
        if let Some(c) = &pce {
            warnings.extend(
                c.warning(&grid.times, &self.table_idx)
                    .map(|message| Warning { message }),
            );
        }
        let plan = k.plan();
        let coupled = match k.coupled() {
            Some(sys) => {
                let (step, reads) = at_means(grid, sc, |req| {
                    (crate::ode::step_of(sys, req), reads_vehicle(sys, req))
                })?;
                let run = CoupledRun {
                    response: sys.system().responses[grid.response].to_string(),
                    step,
                    integrator: crate::ode::INTEGRATOR,
                };
                if grid.road.is_rough() && grid.step.is_none() && reads {
                    warnings.push(Warning::vehicle_response_on_a_rough_road(
                        &run.response,
                        run.step,
                    ));
                }
                Some(run)
            }
            None => None,
        };
        let quantity = match k.coupled() {
            Some(sys) => Quantity::of_response(&sys.system().responses[grid.response]),
            None => k
                .response()
                .map_or(Some(Quantity::Displacement), Quantity::of_response),
        }
        .filter(|&q| q != Quantity::Displacement);
        Ok(StudyReport {
            quantity,
            model: plan.name.to_string(),
            model_file: plan.file.to_string(),
            x: grid.x,
            v: mean_of(sc, "v"),
            modes: grid.modes,
            times: grid.times.clone(),
            table_idx: self.table_idx.clone(),
            explicit_times: self.explicit_times,
            random: sc.params.iter().filter(|p| p.random).cloned().collect(),
            correlations: sc
                .correlations
                .iter()
                .map(|c| Correlated {
                    between: [sc.params[c.a].name.clone(), sc.params[c.b].name.clone()],
                    r: c.r,
                })
                .collect(),
            road: self.road.clone(),
            first,
            second,
            fd_first,
            fd_second,
            mc,
            mc_skipped: self.mc_skipped.clone(),
            pce,
            warnings,
            coupled,
            reliability,
            peak,
            sobol,
        })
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

    #[test]
    fn a_run_reports_each_method_with_increasing_counts_ending_at_its_total() {
        let src = include_str!("../../../model/smooth_road.vbi");
        let e = crate::Engine::from_source(src, "model/smooth_road.vbi").expect("model compiles");
        let spec = StudySpec {
            modes: Some(70),
            times: Some(vec![0.5, 1.6]),
            samples: Some(20),
            random: Some(vec!["m_s".into(), "E".into()]),
            ..StudySpec::default()
        };
        let study = spec.resolve(&e).expect("resolves");
        let seen = std::sync::Mutex::new(Vec::new());
        let report = |m: Method, done: usize, total: usize| {
            seen.lock().expect("not poisoned").push((m, done, total));
        };
        let reported = study.run(Some(&report)).expect("runs");
        let quiet = study.run(None).expect("runs");
        assert_eq!(
            reported.first.sd, quiet.first.sd,
            "reporting changes no number"
        );
        let seen = seen.into_inner().expect("not poisoned");
        // the methods one after the other; 2 random parameters: 1 + 2n and 1 + 2n + 2n(n - 1)
        // evaluations for finite differences
        let order = [
            (Method::FirstOrder, 70),
            (Method::SecondOrder, 70),
            (Method::FdFirstOrder, 5 * 70),
            (Method::FdSecondOrder, 9 * 70),
            (Method::MonteCarlo, 20),
        ];
        let mut methods: Vec<Method> = seen.iter().map(|r| r.0).collect();
        methods.dedup();
        assert_eq!(methods, order.map(|o| o.0).to_vec());
        for (method, total) in order {
            let counts: Vec<usize> = seen.iter().filter(|r| r.0 == method).map(|r| r.1).collect();
            assert!(
                seen.iter().all(|r| r.0 != method || r.2 == total),
                "{method:?}"
            );
            assert_eq!(counts.last(), Some(&total), "{method:?}: {counts:?}");
            if method != Method::MonteCarlo {
                // Monte Carlo's workers report in any order
                assert!(
                    counts.windows(2).all(|w| w[0] < w[1]),
                    "{method:?}: {counts:?}"
                );
            }
        }
    }

    #[test]
    fn designs_by_name() {
        for d in [Design::Plain, Design::LatinHypercube] {
            assert_eq!(design_by_name(design_name(d)), Some(d));
        }
        assert_eq!(design_by_name("sobol"), None);
    }
}
