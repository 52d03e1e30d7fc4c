//! [`Scenario`]: which parameters are random, with what distribution and correlation.
//!
//! A scenario starts from a model's [`Plan`]: every parameter at the mean and spread stated in
//! the model file, the random ones being those with a positive standard deviation there. It is
//! then adjusted by a [`ScenarioSpec`] (the TOML scenario file of `vbi run --scenario`) and by
//! individual setters (`--v`, `--random`, `--cov`).
//!
//! Spreads are kept as given: a coefficient of variation stays a COV when the mean changes (the
//! standard deviation follows the mean), a standard deviation stays fixed.

use std::collections::BTreeMap;

use nalgebra::DMatrix;

use super::error::AnalysisError;
use crate::lower::plan::Plan;
use crate::stats::{self, Dist, DistKind, Spread};

/// The COV a parameter gets when it is made random but has no spread of its own (the paper's
/// value).
pub const DEFAULT_COV: f64 = 0.05;

/// One parameter of a scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSetting {
    /// The parameter's name in the model file.
    pub name: String,
    /// Its unit, as written in the model file.
    pub unit: String,
    /// Its mean (the value used by deterministic parameters).
    pub mean: f64,
    /// Its spread (used only when the parameter is random).
    pub spread: Spread,
    /// Its marginal distribution (used only when the parameter is random).
    pub dist: DistKind,
    /// Whether it is random.
    pub random: bool,
}

impl ParamSetting {
    /// The standard deviation implied by the spread (whether or not the parameter is random).
    pub fn spread_sd(&self) -> f64 {
        self.spread.sd(self.mean)
    }

    /// The standard deviation: [`ParamSetting::spread_sd`] if random, 0 otherwise.
    pub fn sd(&self) -> f64 {
        if self.random {
            self.spread_sd()
        } else {
            0.0
        }
    }

    /// The coefficient of variation `sd / |mean|` (NaN for a zero mean with a spread).
    pub fn cov(&self) -> f64 {
        match self.spread {
            Spread::Cov(c) if self.random => c,
            _ => self.sd() / self.mean.abs(),
        }
    }

    /// The marginal distribution (deterministic, `sd = 0`, if not random).
    pub fn distribution(&self) -> Dist {
        Dist::new(self.dist, self.mean, self.sd())
    }
}

/// A correlation coefficient between two random parameters (of the underlying standard normals,
/// see [`stats::Sampler`]; for normal inputs it is the inputs' correlation).
#[derive(Clone, Debug, PartialEq)]
pub struct Correlation {
    /// Index of the first parameter in the model's order.
    pub a: usize,
    /// Index of the second parameter.
    pub b: usize,
    /// The coefficient, in `[-1, 1]`.
    pub r: f64,
}

/// Every parameter of a model with its mean, spread, distribution and whether it is random, and
/// the correlations among the random ones.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// The model's name (for messages).
    pub model: String,
    /// One entry per model parameter, in the model's order.
    pub params: Vec<ParamSetting>,
    /// Correlations between pairs of random parameters (all others are independent).
    pub correlations: Vec<Correlation>,
}

/// The `[param.NAME]` table of a scenario file.
#[derive(Clone, Debug, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamSpec {
    /// New mean.
    pub mean: Option<f64>,
    /// Standard deviation (exclusive with `cov`).
    pub sd: Option<f64>,
    /// Coefficient of variation (exclusive with `sd`).
    pub cov: Option<f64>,
    /// Distribution.
    pub dist: Option<DistKind>,
    /// Whether the parameter is random.
    pub random: Option<bool>,
}

/// A `[[correlation]]` entry of a scenario file.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorrelationSpec {
    /// The two parameters (exactly two: more or fewer names are an error naming the line).
    #[serde(deserialize_with = "two_names")]
    pub between: [String; 2],
    /// The correlation coefficient.
    pub r: f64,
}

/// Exactly two names (a list of another length is refused, not cut to two).
fn two_names<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[String; 2], D::Error> {
    use serde::Deserialize;
    let names = Vec::<String>::deserialize(d)?;
    match <[String; 2]>::try_from(names) {
        Ok(pair) => Ok(pair),
        Err(names) => Err(serde::de::Error::custom(format!(
            "a correlation is between exactly two parameters, got {} names ({})",
            names.len(),
            names.join(", ")
        ))),
    }
}

/// Where a key of a scenario file's text is, `(line, column)` from 1: `key` in the table
/// `table` (`""` the top level, `"param.m_s"`, `"run"`, `"correlation"` with its
/// `occurrence`, counted from 0, for an array of tables), or the table's header without a
/// key. Tables and keys written as plain `[table]` headers and `key = value` lines are found;
/// `None` for other spellings (inline tables, dotted keys).
pub fn locate_key(
    text: &str,
    table: &str,
    occurrence: usize,
    key: Option<&str>,
) -> Option<(usize, usize)> {
    let norm = |h: &str| -> String {
        h.chars()
            .filter(|c| !c.is_whitespace() && *c != '"')
            .collect()
    };
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut inside = table.is_empty();
    let mut header = None;
    for (n, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        let col = line.len() - trimmed.len() + 1;
        if let Some(rest) = trimmed.strip_prefix('[') {
            let body = rest.split(']').next().unwrap_or("");
            let name = norm(body.trim_start_matches('['));
            let k = seen.entry(name.clone()).or_insert(0);
            let index = *k;
            *k += 1;
            inside = name == table && index == occurrence;
            if inside {
                header = Some((n + 1, col));
                if key.is_none() {
                    return header;
                }
            }
            continue;
        }
        if !inside {
            continue;
        }
        if let Some(key) = key {
            let name = trimmed.split('=').next().unwrap_or("");
            if trimmed.contains('=') && norm(name) == key {
                return Some((n + 1, col));
            }
        }
    }
    header
}

/// Places a scenario file's key: `(table, occurrence, key)` to `file:line:col` (see
/// [`Scenario::apply_located`]).
pub type Locator<'a> = dyn Fn(&str, usize, Option<&str>) -> Option<String> + 'a;

/// The `[run]` table of a scenario file: settings of the analysis rather than of the
/// parameters (each is overridden by the command-line option of the same name).
#[derive(Clone, Debug, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RunSpec {
    /// Position along the span.
    pub x: Option<f64>,
    /// Number of modes.
    pub modes: Option<u32>,
    /// Time step of the output grid.
    pub dt: Option<f64>,
    /// End of the output grid.
    pub t_end: Option<f64>,
    /// Report at these times only.
    pub times: Option<Vec<f64>>,
    /// Monte Carlo samples (0 skips Monte Carlo).
    pub samples: Option<usize>,
    /// Monte Carlo seed.
    pub seed: Option<u64>,
    /// Monte Carlo design, `"plain"` or `"lhs"`.
    pub design: Option<String>,
    /// The vehicle: `"moving-force"`, `"sprung-mass"` or `"quarter-car"`.
    pub vehicle: Option<String>,
    /// A coupled model's largest integration step in s.
    pub step: Option<f64>,
    /// Which `response` of the model file to report, by name (say `"F_c"`).
    pub response: Option<String>,
    /// The peak block: the peak of |response|, its static counterpart and the DAF
    /// (`vbi run --peak`).
    pub peak: Option<bool>,
    /// Sobol indices by Monte Carlo with this many base samples (`--sobol N`; 0: none).
    pub sobol: Option<usize>,
    /// The quantity: `"displacement"`, `"velocity"`, `"acceleration"` or `"moment"`.
    pub quantity: Option<String>,
    /// Polynomial chaos beside the other methods (`docs/pce.md`).
    pub pce: Option<bool>,
    /// The chaos degree (implies `pce = true`).
    pub pce_degree: Option<u32>,
    /// The chaos design, `"smolyak"`, `"lhs"` or `"sobol"` (implies `pce = true`).
    pub pce_design: Option<String>,
    /// Gradient-enhanced chaos regression (implies `pce = true`).
    pub pce_gradient: Option<bool>,
}

/// The `[road]` table of a scenario file: the road surface, the settings of the command-line
/// options `--road`, `--class`, `--a-r`, `--harmonics`, `--phases`, `--road-seed` and
/// `--sensitivity` (each overridden by its option). The keys are those of the `road` object of
/// `vbi run`'s JSON output. Values are checked by the caller (like [`RunSpec::design`]); an
/// unknown key is rejected while parsing, with a suggestion:
///
/// ```toml
/// [road]
/// kind = "rough"      # "smooth" or "rough"
/// class = "C"         # ISO 8608 class A..H (or a_r = 2e-6, m^3/rad; not both)
/// harmonics = 240
/// phases = "fixed"    # "random" or "fixed"
/// seed = 3            # the realisation's phases (phases = "fixed")
/// sensitivity = false # the roughness-sensitivity term (phases = "random")
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RoadSpec {
    /// The road surface, `"smooth"` or `"rough"`.
    pub kind: Option<String>,
    /// ISO 8608 road class, a letter `A..H` (exclusive with `a_r`).
    pub class: Option<String>,
    /// Roughness coefficient `A_r` in m^3/rad (exclusive with `class`).
    pub a_r: Option<f64>,
    /// Number of roughness harmonics (signed, so that the caller can name a bad count).
    pub harmonics: Option<i64>,
    /// `"random"` or `"fixed"`.
    pub phases: Option<String>,
    /// Seed of the road realisation's phases.
    pub seed: Option<u64>,
    /// Whether the random-phase first order adds the roughness-sensitivity term.
    pub sensitivity: Option<bool>,
}

impl RoadSpec {
    /// The keys of the table, in the documented order.
    pub const KEYS: [&'static str; 7] = [
        "kind",
        "class",
        "a_r",
        "harmonics",
        "phases",
        "seed",
        "sensitivity",
    ];

    /// Whether the table sets anything besides `kind` (the settings of a rough road).
    pub fn has_rough_settings(&self) -> bool {
        self.class.is_some()
            || self.a_r.is_some()
            || self.harmonics.is_some()
            || self.phases.is_some()
            || self.seed.is_some()
            || self.sensitivity.is_some()
    }

    /// The message for an unknown key: a suggestion (by spelling, or the table's name for a
    /// command-line option's spelling such as `road-seed`) and the known keys.
    fn unknown_key(key: &str) -> String {
        let by_option = match key {
            "road" => Some("kind"),
            "road-seed" | "road_seed" => Some("seed"),
            "a-r" => Some("a_r"),
            _ => None,
        };
        let hint = by_option
            .or_else(|| suggest(key, Self::KEYS))
            .map(|c| format!(" (did you mean `{c}`?)"))
            .unwrap_or_default();
        let known = Self::KEYS.map(|k| format!("`{k}`")).join(", ");
        format!("unknown key `{key}` in [road]{hint}, expected one of {known}")
    }
}

impl<'de> serde::Deserialize<'de> for RoadSpec {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = RoadSpec;

            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a [road] table")
            }

            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<RoadSpec, A::Error> {
                use serde::de::Error;
                fn set<T, E: Error>(
                    slot: &mut Option<T>,
                    key: &'static str,
                    value: T,
                ) -> Result<(), E> {
                    if slot.is_some() {
                        return Err(E::duplicate_field(key));
                    }
                    *slot = Some(value);
                    Ok(())
                }
                let mut r = RoadSpec::default();
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "kind" => set(&mut r.kind, "kind", map.next_value()?)?,
                        "class" => set(&mut r.class, "class", map.next_value()?)?,
                        "a_r" => set(&mut r.a_r, "a_r", map.next_value()?)?,
                        "harmonics" => set(&mut r.harmonics, "harmonics", map.next_value()?)?,
                        "phases" => set(&mut r.phases, "phases", map.next_value()?)?,
                        "seed" => set(&mut r.seed, "seed", map.next_value()?)?,
                        "sensitivity" => {
                            set(&mut r.sensitivity, "sensitivity", map.next_value()?)?;
                        }
                        other => return Err(A::Error::custom(RoadSpec::unknown_key(other))),
                    }
                }
                Ok(r)
            }
        }
        deserializer.deserialize_map(Visitor)
    }
}

/// A scenario file, as deserialized (from TOML by the command line):
///
/// ```toml
/// random = ["I", "E", "rho", "m_s", "m_u"]   # which parameters are random
/// cov = 0.05                                   # COV of the random ones without their own spread
///
/// [run]
/// x = 20.0
/// times = [1.6, 2.8, 3.6, 4.4]
///
/// [param.m_s]
/// mean = 1800.0
/// sd = 120.0
/// dist = "lognormal"
///
/// [road]
/// kind = "rough"
/// class = "C"
///
/// [[correlation]]
/// between = ["E", "I"]
/// r = 0.3
/// ```
#[derive(Clone, Debug, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Exactly these parameters are random (before the per-parameter `random` flags apply).
    pub random: Option<Vec<String>>,
    /// COV of every random parameter that has no `sd` or `cov` of its own in this file.
    pub cov: Option<f64>,
    /// Run settings.
    pub run: Option<RunSpec>,
    /// The road surface (left to the caller, like `[run]`).
    pub road: Option<RoadSpec>,
    /// Per-parameter settings.
    #[serde(default)]
    pub param: BTreeMap<String, ParamSpec>,
    /// Correlations between random parameters.
    #[serde(default)]
    pub correlation: Vec<CorrelationSpec>,
}

/// The closest candidate within edit distance 2 (or equal ignoring case), if any (the model
/// language's suggestion rule).
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    crate::syntax::suggest::closest(name, candidates)
}

/// Checks a value given for a parameter: finite, and for a spread non-negative.
fn check_value(name: &str, what: &'static str, value: f64) -> Result<(), AnalysisError> {
    if !value.is_finite() {
        return Err(AnalysisError::NotFinite {
            name: name.to_string(),
            what,
            value,
        });
    }
    Ok(())
}

fn check_spread(name: &str, what: &'static str, value: f64) -> Result<(), AnalysisError> {
    check_value(name, what, value)?;
    if value < 0.0 {
        return Err(AnalysisError::NegativeSpread {
            name: name.to_string(),
            what,
            value,
        });
    }
    Ok(())
}

impl Scenario {
    /// Every parameter at the model file's mean, spread and distribution; random are those with
    /// a positive standard deviation in the model file. A model-file spread is kept as a COV
    /// (`sd / |mean|`) so that it follows a changed mean, unless the mean is zero.
    pub fn from_plan(plan: &Plan) -> Self {
        let params = plan
            .params
            .iter()
            .map(|p| {
                let spread = if p.mean != 0.0 {
                    Spread::Cov(p.sd / p.mean.abs())
                } else {
                    Spread::Sd(p.sd)
                };
                ParamSetting {
                    name: p.name.to_string(),
                    unit: p.unit.to_string(),
                    mean: p.mean,
                    spread,
                    dist: p.dist,
                    random: p.sd > 0.0,
                }
            })
            .collect();
        Scenario {
            model: plan.name.to_string(),
            params,
            correlations: Vec::new(),
        }
    }

    /// The index of a parameter, or an error naming it with a suggestion.
    pub fn index(&self, name: &str) -> Result<usize, AnalysisError> {
        self.params
            .iter()
            .position(|p| p.name == name)
            .ok_or_else(|| {
                let names = self.params.iter().map(|p| p.name.as_str());
                AnalysisError::UnknownParam {
                    name: name.to_string(),
                    model: self.model.clone(),
                    hint: suggest(name, names)
                        .map(|c| format!(" (did you mean '{c}'?)"))
                        .unwrap_or_default(),
                    known: self
                        .params
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                }
            })
    }

    /// The setting of a parameter by name.
    pub fn param(&self, name: &str) -> Result<&ParamSetting, AnalysisError> {
        Ok(&self.params[self.index(name)?])
    }

    /// Sets a parameter's mean.
    pub fn set_mean(&mut self, name: &str, mean: f64) -> Result<(), AnalysisError> {
        check_value(name, "mean", mean)?;
        let i = self.index(name)?;
        self.params[i].mean = mean;
        Ok(())
    }

    /// Sets a parameter's standard deviation.
    pub fn set_sd(&mut self, name: &str, sd: f64) -> Result<(), AnalysisError> {
        check_spread(name, "standard deviation", sd)?;
        let i = self.index(name)?;
        self.params[i].spread = Spread::Sd(sd);
        Ok(())
    }

    /// Sets a parameter's coefficient of variation.
    pub fn set_cov(&mut self, name: &str, cov: f64) -> Result<(), AnalysisError> {
        check_spread(name, "COV", cov)?;
        let i = self.index(name)?;
        self.params[i].spread = Spread::Cov(cov);
        Ok(())
    }

    /// Sets a parameter's distribution.
    pub fn set_dist(&mut self, name: &str, dist: DistKind) -> Result<(), AnalysisError> {
        let i = self.index(name)?;
        self.params[i].dist = dist;
        Ok(())
    }

    /// Makes one parameter random or deterministic. A parameter made random without a spread
    /// gets the COV [`DEFAULT_COV`].
    pub fn set_random_flag(&mut self, name: &str, random: bool) -> Result<(), AnalysisError> {
        let i = self.index(name)?;
        let p = &mut self.params[i];
        p.random = random;
        if random && p.spread_sd() == 0.0 {
            p.spread = Spread::Cov(DEFAULT_COV);
        }
        Ok(())
    }

    /// Makes exactly the named parameters random (every name must be a parameter of the model).
    pub fn set_random<S: AsRef<str>>(&mut self, names: &[S]) -> Result<(), AnalysisError> {
        let idx = names
            .iter()
            .map(|n| self.index(n.as_ref()))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, p) in self.params.iter_mut().enumerate() {
            p.random = idx.contains(&i);
        }
        for n in names {
            self.set_random_flag(n.as_ref(), true)?;
        }
        Ok(())
    }

    /// Gives every random parameter the coefficient of variation `cov`.
    pub fn set_cov_all(&mut self, cov: f64) -> Result<(), AnalysisError> {
        if !cov.is_finite() || cov < 0.0 {
            return Err(AnalysisError::BadCovAll { value: cov });
        }
        for p in self.params.iter_mut().filter(|p| p.random) {
            p.spread = Spread::Cov(cov);
        }
        Ok(())
    }

    /// Sets the correlation between two parameters (replacing an earlier one of the same pair).
    /// Both must be random when the scenario is used (checked by [`Scenario::validate`]).
    pub fn set_correlation(&mut self, a: &str, b: &str, r: f64) -> Result<(), AnalysisError> {
        let (ia, ib) = (self.index(a)?, self.index(b)?);
        if ia == ib {
            return Err(AnalysisError::SelfCorrelation {
                name: a.to_string(),
            });
        }
        if !r.is_finite() || r.abs() > 1.0 {
            return Err(AnalysisError::BadCorrelation {
                a: a.to_string(),
                b: b.to_string(),
                r,
            });
        }
        self.correlations
            .retain(|c| !((c.a == ia && c.b == ib) || (c.a == ib && c.b == ia)));
        self.correlations.push(Correlation { a: ia, b: ib, r });
        Ok(())
    }

    /// Applies a scenario file: first `random`, then each `[param.NAME]` (mean, distribution,
    /// spread, random flag), then `cov` for the random parameters without a spread of their own
    /// in the file, then the correlations. The `[run]` and `[road]` tables are left to the caller.
    pub fn apply(&mut self, spec: &ScenarioSpec) -> Result<(), AnalysisError> {
        self.apply_located(spec, &|_, _, _| None)
    }

    /// [`Scenario::apply`], each error placed by `at(table, occurrence, key)` (the
    /// `file:line:col` of the key that caused it, found by `locate_key`; `None`: unplaced).
    pub fn apply_located(
        &mut self,
        spec: &ScenarioSpec,
        at: &Locator<'_>,
    ) -> Result<(), AnalysisError> {
        let place = |table: &str, k: usize, key: Option<&str>| {
            let loc = at(table, k, key);
            move |e: AnalysisError| match loc {
                Some(at) => AnalysisError::InFile {
                    at,
                    source: Box::new(e),
                },
                None => e,
            }
        };
        if let Some(names) = &spec.random {
            self.set_random(names)
                .map_err(place("", 0, Some("random")))?;
        }
        for (name, p) in &spec.param {
            let table = format!("param.{name}");
            self.index(name).map_err(place(&table, 0, None))?;
            if let Some(m) = p.mean {
                self.set_mean(name, m)
                    .map_err(place(&table, 0, Some("mean")))?;
            }
            if let Some(d) = p.dist {
                self.set_dist(name, d)
                    .map_err(place(&table, 0, Some("dist")))?;
            }
            match (p.sd, p.cov) {
                (Some(_), Some(_)) => {
                    return Err(place(&table, 0, Some("cov"))(AnalysisError::SdAndCov {
                        name: name.clone(),
                    }));
                }
                (Some(sd), None) => self
                    .set_sd(name, sd)
                    .map_err(place(&table, 0, Some("sd")))?,
                (None, Some(cov)) => {
                    self.set_cov(name, cov)
                        .map_err(place(&table, 0, Some("cov")))?
                }
                (None, None) => {}
            }
            if let Some(r) = p.random {
                self.set_random_flag(name, r)
                    .map_err(place(&table, 0, Some("random")))?;
            }
        }
        if let Some(cov) = spec.cov {
            if !cov.is_finite() || cov < 0.0 {
                return Err(place("", 0, Some("cov"))(AnalysisError::BadCovAll {
                    value: cov,
                }));
            }
            for i in 0..self.params.len() {
                let own = spec
                    .param
                    .get(&self.params[i].name)
                    .is_some_and(|p| p.sd.is_some() || p.cov.is_some());
                if self.params[i].random && !own {
                    self.params[i].spread = Spread::Cov(cov);
                }
            }
        }
        for (k, c) in spec.correlation.iter().enumerate() {
            let (a, b) = (&c.between[0], &c.between[1]);
            let earlier = spec.correlation[..k].iter().position(|d| {
                (&d.between[0] == a && &d.between[1] == b)
                    || (&d.between[0] == b && &d.between[1] == a)
            });
            if let Some(first) = earlier {
                let r0 = spec.correlation[first].r;
                if r0 != c.r {
                    let before = at("correlation", first, Some("r"))
                        .map_or(String::new(), |p| format!(" (at {p})"));
                    return Err(place("correlation", k, Some("r"))(AnalysisError::Setting(
                        format!(
                            "the correlation between '{a}' and '{b}' is given twice, r = {} and \
                             r = {}{before}: give it once",
                            super::error::Num(r0),
                            super::error::Num(c.r)
                        ),
                    )));
                }
            }
            self.set_correlation(a, b, c.r).map_err(|e| {
                let key = match e {
                    AnalysisError::BadCorrelation { .. } => "r",
                    _ => "between",
                };
                place("correlation", k, Some(key))(e)
            })?;
        }
        Ok(())
    }

    /// Indices (model order) of the random parameters.
    pub fn random_indices(&self) -> Vec<usize> {
        (0..self.params.len())
            .filter(|&i| self.params[i].random)
            .collect()
    }

    /// Names of the random parameters.
    pub fn random_names(&self) -> Vec<String> {
        self.params
            .iter()
            .filter(|p| p.random)
            .map(|p| p.name.clone())
            .collect()
    }

    /// Every parameter's mean, in model order.
    pub fn means(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.mean).collect()
    }

    /// The marginal distributions of the random parameters.
    pub fn random_dists(&self) -> Vec<Dist> {
        self.params
            .iter()
            .filter(|p| p.random)
            .map(ParamSetting::distribution)
            .collect()
    }

    /// The correlation matrix of the random parameters, `None` if they are independent.
    pub fn correlation_matrix(&self) -> Result<Option<DMatrix<f64>>, AnalysisError> {
        if self.correlations.is_empty() {
            return Ok(None);
        }
        let rnd = self.random_indices();
        let mut m = DMatrix::identity(rnd.len(), rnd.len());
        for c in &self.correlations {
            let pos = |i: usize| {
                rnd.iter().position(|&k| k == i).ok_or_else(|| {
                    AnalysisError::CorrelationNotRandom {
                        a: self.params[c.a].name.clone(),
                        b: self.params[c.b].name.clone(),
                        name: self.params[i].name.clone(),
                    }
                })
            };
            let (a, b) = (pos(c.a)?, pos(c.b)?);
            m[(a, b)] = c.r;
            m[(b, a)] = c.r;
        }
        Ok(Some(m))
    }

    /// The covariance matrix of the random parameters (their order as in
    /// [`Scenario::random_indices`]).
    pub fn covariance(&self) -> Result<DMatrix<f64>, AnalysisError> {
        self.validate()?;
        let sd: Vec<f64> = self.random_dists().iter().map(Dist::sd).collect();
        let corr = self.correlation_matrix()?;
        stats::covariance(&sd, corr.as_ref()).map_err(|e| self.name_stats_error(e))
    }

    /// Checks every parameter: finite means; for the random ones a finite, positive standard
    /// deviation and, for a lognormal, a positive mean; correlations only between random
    /// parameters, forming a positive definite matrix.
    pub fn validate(&self) -> Result<(), AnalysisError> {
        for p in &self.params {
            check_value(&p.name, "mean", p.mean)?;
            if !p.random {
                continue;
            }
            match p.spread {
                Spread::Cov(c) => check_spread(&p.name, "COV", c)?,
                Spread::Sd(s) => check_spread(&p.name, "standard deviation", s)?,
            }
            p.distribution().validate(&p.name)?;
            if p.sd() == 0.0 {
                return Err(AnalysisError::ZeroSpread {
                    name: p.name.clone(),
                });
            }
        }
        if let Some(r) = self.correlation_matrix()? {
            stats::moments::correlation_cholesky(&r, r.nrows())
                .map_err(|e| self.name_stats_error(e))?;
        }
        Ok(())
    }

    /// Replaces matrix indices in a correlation error by parameter names.
    fn name_stats_error(&self, e: stats::StatsError) -> AnalysisError {
        let rnd = self.random_indices();
        let name = |i: usize| {
            rnd.get(i)
                .map(|&k| self.params[k].name.clone())
                .unwrap_or_else(|| format!("#{i}"))
        };
        match e {
            stats::StatsError::NotPositiveDefinite => AnalysisError::NotPositiveDefinite {
                names: self.random_names().join(", "),
            },
            stats::StatsError::CorrelationOutOfRange { i, j, value } => {
                AnalysisError::BadCorrelation {
                    a: name(i),
                    b: name(j),
                    r: value,
                }
            }
            other => AnalysisError::Stats(other),
        }
    }

    /// One line per random parameter: `name: dist, mean, sd (COV)`.
    pub fn describe_random(&self) -> Vec<String> {
        self.params
            .iter()
            .filter(|p| p.random)
            .map(|p| {
                format!(
                    "{} = {} {} ({}, sd {}, COV {})",
                    p.name,
                    p.mean,
                    p.unit,
                    p.dist.as_str(),
                    p.sd(),
                    p.cov()
                )
            })
            .collect()
    }
}

#[cfg(test)]
mod road_table_tests {
    use super::{RoadSpec, ScenarioSpec};

    fn parse(text: &str) -> Result<ScenarioSpec, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn road_table_parses_every_key() {
        let spec = parse(
            "[road]\nkind = \"rough\"\nclass = \"C\"\na_r = 2e-6\nharmonics = 240\n\
             phases = \"fixed\"\nseed = 3\nsensitivity = true\n",
        )
        .expect("valid");
        let road = spec.road.expect("road table");
        assert_eq!(
            road,
            RoadSpec {
                kind: Some("rough".into()),
                class: Some("C".into()),
                a_r: Some(2e-6),
                harmonics: Some(240),
                phases: Some("fixed".into()),
                seed: Some(3),
                sensitivity: Some(true),
            }
        );
        assert!(road.has_rough_settings());
        // an integer A_r, a negative harmonics count and NaN are left to the caller to check
        let road = parse("[road]\na_r = 0\nharmonics = -2\n")
            .expect("valid")
            .road
            .expect("road");
        assert_eq!((road.a_r, road.harmonics), (Some(0.0), Some(-2)));
        let road = parse("[road]\na_r = nan\n")
            .expect("valid")
            .road
            .expect("road");
        assert!(road.a_r.is_some_and(f64::is_nan));
        let road = parse("[road]\nkind = \"smooth\"\n")
            .expect("valid")
            .road
            .expect("road");
        assert!(!road.has_rough_settings());
        assert!(parse("cov = 0.1\n").expect("valid").road.is_none());
    }

    #[test]
    fn unknown_road_keys_are_rejected_with_a_suggestion() {
        for (key, hint) in [
            ("clas", Some("class")),
            ("harmonic", Some("harmonics")),
            ("a-r", Some("a_r")),
            ("road-seed", Some("seed")),
            ("road", Some("kind")),
            ("speed_limit", None),
        ] {
            let err = parse(&format!("[road]\n{key} = 1\n")).expect_err(key);
            assert!(
                err.contains(&format!("unknown key `{key}` in [road]")),
                "{err}"
            );
            match hint {
                Some(h) => assert!(err.contains(&format!("did you mean `{h}`?")), "{err}"),
                None => assert!(!err.contains("did you mean"), "{err}"),
            }
            assert!(err.contains("`sensitivity`"), "{err}");
        }
        // a value of the wrong type names the key's line
        let err = parse("[road]\nharmonics = \"many\"\n").expect_err("string");
        assert!(err.contains("harmonics = \"many\""), "{err}");
    }
}
