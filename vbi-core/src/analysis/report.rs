//! [`StudyReport`]: everything a [`super::Study`] computed, serialisable (the JSON of
//! `vbi run --format json`, documented in `docs/cli.md`), and the [`Warning`]s about its inputs
//! and results.

use std::collections::BTreeMap;

use serde::Serialize;

use super::methods::{Estimate, McEstimate, SdParts};
use super::scenario::{ParamSetting, Scenario};
use super::study::{design_name, Phases, RoughRoad};
use crate::stats::DistKind;

/// A correlation between two random parameters, by name.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Correlated {
    /// The two parameters.
    pub between: [String; 2],
    /// The coefficient.
    pub r: f64,
}

/// Something the user should know about a study's inputs or results, that does not stop it
/// (printed on stderr by the command line, and in the JSON report's `warnings`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(transparent)]
pub struct Warning {
    /// One line.
    pub message: String,
}

/// The share of rejected Monte Carlo samples above which a run warns.
pub const REJECTION_WARNING_SHARE: f64 = 0.01;

impl Warning {
    /// A coupled vehicle's response that reads the vehicle's own states (a contact force), on
    /// a rough road at the default step: it converges slowly with the step.
    pub fn vehicle_response_on_a_rough_road(response: &str, step: f64) -> Self {
        Warning {
            message: format!(
                "{response} reads the vehicle's states: on a rough road it converges slowly with \
                 the integration step (on the paper's road the quarter car's contact force is \
                 about 7% off at the default step there, 3.2 ms, and 0.5% at 5e-4 s; this run's \
                 default step is {step} s; docs/vehicles.md, \"The integration step\"): give \
                 --step 2e-4 for a result to a fraction of a percent"
            ),
        }
    }

    /// A coupled model's random parameters that move a switch in time (the exit, for `L` and
    /// `v`), at output times after the first switch: the sensitivities there do not follow the
    /// switch (first order carries an error of the order of the integration step, second order
    /// misses the moving switch's boundary term).
    pub fn moving_switch(names: &[&str]) -> Option<Self> {
        if names.is_empty() {
            return None;
        }
        Some(Warning {
            message: format!(
                "{} random: {} the time the vehicle leaves the span; after it the first- and \
                 second-order moments of a coupled vehicle do not follow that move (first order \
                 to about the integration step, second order misses a term): trust Monte Carlo \
                 there (docs/vehicles.md, \"Sensitivities and the exit\")",
                names.join(", "),
                if names.len() == 1 {
                    "it moves"
                } else {
                    "they move"
                }
            ),
        })
    }

    /// A Sobol run that rejected more than [`REJECTION_WARNING_SHARE`] of its rows.
    pub fn sobol_rejections(s: &super::sobol::SobolIndices) -> Option<Self> {
        let n = s.options.base_samples.max(1);
        let share = s.rejected as f64 / n as f64;
        if share <= REJECTION_WARNING_SHARE {
            return None;
        }
        let first = s
            .rejections
            .first()
            .map_or(String::new(), |(j, why)| format!(" (row {j}: {why})"));
        Some(Warning {
            message: format!(
                "Sobol indices rejected {} of {n} rows ({:.1}%){first}: a row is rejected when \
                 any of its evaluations is; the indices are over the accepted rows only",
                s.rejected,
                100.0 * share
            ),
        })
    }

    /// A COV above 1 (`written` is how it was given, say `--cov 30`): probably a percentage.
    pub fn large_cov(cov: f64, written: &str) -> Option<Self> {
        if !(cov > 1.0 && cov.is_finite()) {
            return None;
        }
        let fraction = cov / 100.0;
        let meant = if cov.fract() == 0.0 {
            format!("{fraction:.2}")
        } else {
            format!("{fraction}")
        };
        Some(Warning {
            message: format!(
                "{written} is a coefficient of variation of {}%; did you mean {meant}? (a COV is \
                 sd / |mean|, a fraction)",
                cov * 100.0
            ),
        })
    }

    /// A Monte Carlo run that rejected more than [`REJECTION_WARNING_SHARE`] of its samples:
    /// the share, the requirement that failed most, and what to do about it.
    pub fn rejections(mc: &McEstimate, sc: &Scenario) -> Option<Self> {
        let n = mc.options.samples.max(1);
        let share = mc.rejected as f64 / n as f64;
        if share <= REJECTION_WARNING_SHARE {
            return None;
        }
        let head = format!(
            "Monte Carlo rejected {} of {} samples ({:.1}%)",
            mc.rejected,
            mc.options.samples,
            100.0 * share
        );
        let Some((text, count)) = mc.failed_requirements.first() else {
            return Some(Warning {
                message: format!(
                    "{head}: the response was not finite; the statistics are over the accepted \
                     samples only"
                ),
            });
        };
        // the random parameters the requirement names
        let named: Vec<&ParamSetting> = text
            .split(|c: char| !(c.is_alphanumeric() || c == '_'))
            .filter_map(|w| sc.params.iter().find(|p| p.random && p.name == w))
            .collect();
        let normal: Vec<&str> = named
            .iter()
            .filter(|p| p.dist == DistKind::Normal)
            .map(|p| p.name.as_str())
            .collect();
        let advice = if let Some(name) = normal.first() {
            format!(
                "{name} is normal, so it can be drawn out of `{text}`: make it lognormal \
                 (`dist = \"lognormal\"` in [param.{name}] of a scenario file) or lower its spread"
            )
        } else if !named.is_empty() {
            let names: Vec<&str> = named.iter().map(|p| p.name.as_str()).collect();
            format!("lower the spread of {}", names.join(", "))
        } else {
            "check the means and spreads of the random parameters".to_string()
        };
        Some(Warning {
            message: format!(
                "{head}; the requirement that failed most is `{text}` ({count} samples): {advice}; \
                 the statistics are over the accepted samples only"
            ),
        })
    }
}

/// Everything a study computed.
#[derive(Clone, Debug)]
pub struct StudyReport {
    /// The model's name.
    pub model: String,
    /// The model file.
    pub model_file: String,
    /// Position along the span.
    pub x: f64,
    /// Mean of the speed parameter `v`, if the model has one.
    pub v: Option<f64>,
    /// Number of modes.
    pub modes: u32,
    /// Evaluation times.
    pub times: Vec<f64>,
    /// Indices into `times` of the table's times.
    pub table_idx: Vec<usize>,
    /// Whether the times were given explicitly.
    pub explicit_times: bool,
    /// The random parameters.
    pub random: Vec<ParamSetting>,
    /// Correlations by name.
    pub correlations: Vec<Correlated>,
    /// The rough road, `None` for a smooth one.
    pub road: Option<RoughRoad>,
    /// First order (generated gradient); over parameters and phases with random phases, then
    /// with [`Estimate::parts`].
    pub first: Estimate,
    /// Second order (generated gradient and Hessian); not with random phases.
    pub second: Option<Estimate>,
    /// First order with finite differences; not with random phases.
    pub fd_first: Option<Estimate>,
    /// Second order with finite differences; not with random phases.
    pub fd_second: Option<Estimate>,
    /// Monte Carlo, unless skipped (over parameters and phases with random phases).
    pub mc: Option<McEstimate>,
    /// Why Monte Carlo was skipped (`--samples 0`), if it was.
    pub mc_skipped: Option<String>,
    /// Polynomial chaos, when asked for (`--pce`).
    pub pce: Option<super::pce::PceEstimate>,
    /// Warnings about the inputs and the results.
    pub warnings: Vec<Warning>,
    /// A coupled vehicle's time integration: the response reported and the step used (`None`
    /// for a closed-form moving-force model).
    pub coupled: Option<CoupledRun>,
    /// The reliability verdicts of the Taylor moments (`None` with no random parameter).
    pub reliability: Option<super::reliability::Reliability>,
    /// The peak block (`vbi run --peak`; `None` without it).
    pub peak: Option<super::peak::PeakReport>,
    /// Sobol indices by Monte Carlo, if asked for (`--sobol N`).
    pub sobol: Option<super::sobol::SobolIndices>,
    /// The quantity reported when it is not the displacement (`--quantity`).
    pub quantity: Option<super::study::Quantity>,
}

/// How a coupled vehicle's response was computed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CoupledRun {
    /// The `response` of the model file reported (say `W`, or `F_c` the contact force).
    pub response: String,
    /// The largest integration step, in s.
    pub step: f64,
    /// The integrator.
    pub integrator: &'static str,
}

impl StudyReport {
    /// The quantity reported: the coupled model's chosen response, else `W` (or the response
    /// of [`StudyReport::quantity`](field@StudyReport::quantity), say `A`).
    pub fn quantity(&self) -> &str {
        match &self.coupled {
            Some(c) => c.response.as_str(),
            None => self.quantity.map_or("W", |q| q.response()),
        }
    }

    /// `" [m]"` for the displacement `W`, the unit of another [`Quantity`](super::study::Quantity)
    /// (`" [m/s^2]"`), empty for another response (whose unit the model file's comment states).
    pub fn unit_suffix(&self) -> &'static str {
        match self.quantity {
            Some(super::study::Quantity::Velocity) => " [m/s]",
            Some(super::study::Quantity::Acceleration) => " [m/s^2]",
            Some(super::study::Quantity::Moment) => " [N m]",
            _ if self.quantity() == "W" => " [m]",
            _ => "",
        }
    }

    /// Whether the road is rough with random phases.
    pub fn random_phases(&self) -> bool {
        self.road
            .as_ref()
            .is_some_and(|r| r.phases == Phases::Random)
    }

    /// The parts of the first-order SD (random phases only).
    pub fn parts(&self) -> Option<&SdParts> {
        self.first.parts.as_ref()
    }
}

#[derive(Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
enum JsonRoad {
    Smooth,
    Rough {
        a_r: f64,
        class: Option<String>,
        harmonics: usize,
        l_c: f64,
        phases: &'static str,
        seed: Option<u64>,
        sensitivity: bool,
    },
}

#[derive(Serialize)]
struct JsonParam<'a> {
    name: &'a str,
    unit: &'a str,
    mean: f64,
    sd: f64,
    cov: f64,
    dist: DistKind,
}

#[derive(Serialize)]
struct ByMethod<'a> {
    first_order: &'a [f64],
    second_order: Option<&'a [f64]>,
    fd_first_order: Option<&'a [f64]>,
    fd_second_order: Option<&'a [f64]>,
    mc: Option<&'a [f64]>,
}

#[derive(Serialize)]
struct Rejection<'a> {
    sample: usize,
    reason: &'a str,
}

#[derive(Serialize)]
struct JsonMc<'a> {
    samples: usize,
    seed: u64,
    design: &'static str,
    accepted: usize,
    rejected: usize,
    rejections: Vec<Rejection<'a>>,
    mean_ci95: &'a [f64],
    sd_ci95: Vec<[f64; 2]>,
}

#[derive(Serialize)]
struct RelPair {
    first_order: Vec<Option<f64>>,
    second_order: Option<Vec<Option<f64>>>,
}

#[derive(Serialize)]
struct RelErrors {
    mean: RelPair,
    sd: RelPair,
}

#[derive(Serialize)]
struct Timing {
    first_order: f64,
    second_order: Option<f64>,
    finite_difference: Option<f64>,
    mc: Option<f64>,
}

#[derive(Serialize)]
struct Json<'a> {
    model: &'a str,
    model_file: &'a str,
    x: f64,
    v: Option<f64>,
    modes: u32,
    road: JsonRoad,
    t: &'a [f64],
    table_times: Vec<f64>,
    random: Vec<JsonParam<'a>>,
    correlations: &'a [Correlated],
    mean: ByMethod<'a>,
    sd: ByMethod<'a>,
    sd_parts: Option<&'a SdParts>,
    sd_by_parameter: BTreeMap<&'a str, &'a [f64]>,
    mc: Option<JsonMc<'a>>,
    mc_skipped: Option<&'a str>,
    rel_error_vs_mc: Option<RelErrors>,
    timing_ms: Timing,
    warnings: &'a [Warning],
    #[serde(skip_serializing_if = "Option::is_none")]
    coupled: Option<&'a CoupledRun>,
    reliability: Option<&'a super::reliability::Reliability>,
    #[serde(skip_serializing_if = "Option::is_none")]
    peak: Option<&'a super::peak::PeakReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    sobol: Option<&'a super::sobol::SobolIndices>,
    /// `{"name": "acceleration", "response": "A", "unit": "m/s^2"}`; absent for the
    /// displacement.
    #[serde(skip_serializing_if = "Option::is_none")]
    quantity: Option<JsonQuantity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pce: Option<JsonPce<'a>>,
}

#[derive(Serialize)]
struct JsonQuantity {
    name: &'static str,
    response: &'static str,
    unit: &'static str,
}

/// The chaos's part of the JSON (only with `--pce`).
#[derive(Serialize)]
struct JsonPce<'a> {
    degree: u32,
    design: &'static str,
    gradient: bool,
    evaluations: usize,
    terms: usize,
    loo_error: Option<f64>,
    /// The chaos's own error estimate at every time (`null` for Smolyak).
    error: Option<&'a [f64]>,
    error_threshold: f64,
    /// Where the estimate exceeds the threshold.
    flagged: &'a [bool],
    /// The tensor design's Gauss nodes per random parameter (empty otherwise).
    counts: &'a [usize],
    mean: &'a [f64],
    sd: &'a [f64],
    rel_error_vs_mc: Option<RelErrorsPce>,
    sobol_first: &'a [Vec<f64>],
    sobol_total: &'a [Vec<f64>],
    wall_ms: f64,
}

#[derive(Serialize)]
struct RelErrorsPce {
    mean: Vec<Option<f64>>,
    sd: Vec<Option<f64>>,
}

/// `(a - b) / |b|` at every time, `None` where `b` is 0 or either is not finite.
fn rel_all(a: &[f64], b: &[f64]) -> Vec<Option<f64>> {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (y != 0.0 && x.is_finite() && y.is_finite()).then(|| (x - y) / y.abs()))
        .collect()
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

impl<'a> Json<'a> {
    fn of(r: &'a StudyReport) -> Self {
        let mc = r.mc.as_ref();
        let by = |f: fn(&Estimate) -> &[f64]| ByMethod {
            first_order: f(&r.first),
            second_order: r.second.as_ref().map(f),
            fd_first_order: r.fd_first.as_ref().map(f),
            fd_second_order: r.fd_second.as_ref().map(f),
            mc: mc.map(|m| f(&m.estimate)),
        };
        let road = match &r.road {
            None => JsonRoad::Smooth,
            Some(road) => JsonRoad::Rough {
                a_r: road.a_r(),
                class: road.class().map(|c| c.to_string()),
                harmonics: road.road.synthesis.n_harmonics,
                l_c: road.road.synthesis.l_c,
                phases: road.phases.as_str(),
                seed: (road.phases == Phases::Fixed).then_some(road.seed),
                sensitivity: road.sensitivity,
            },
        };
        Json {
            model: &r.model,
            model_file: &r.model_file,
            x: r.x,
            v: r.v,
            modes: r.modes,
            road,
            t: &r.times,
            table_times: r.table_idx.iter().map(|&i| r.times[i]).collect(),
            random: r
                .random
                .iter()
                .map(|p| JsonParam {
                    name: &p.name,
                    unit: &p.unit,
                    mean: p.mean,
                    sd: p.sd(),
                    cov: p.cov(),
                    dist: p.dist,
                })
                .collect(),
            correlations: &r.correlations,
            mean: by(|e| &e.mean),
            sd: by(|e| &e.sd),
            sd_parts: r.first.parts.as_ref(),
            sd_by_parameter: r
                .random
                .iter()
                .zip(&r.first.sd_by_parameter)
                .map(|(p, s)| (p.name.as_str(), s.as_slice()))
                .collect(),
            mc: mc.map(|m| JsonMc {
                samples: m.options.samples,
                seed: m.options.seed,
                design: design_name(m.options.design),
                accepted: m.accepted,
                rejected: m.rejected,
                rejections: m
                    .rejections
                    .iter()
                    .map(|(i, why)| Rejection {
                        sample: *i,
                        reason: why,
                    })
                    .collect(),
                mean_ci95: &m.mean_ci95,
                sd_ci95: m.sd_ci95.iter().map(|&(a, b)| [a, b]).collect(),
            }),
            mc_skipped: r.mc_skipped.as_deref(),
            rel_error_vs_mc: mc.map(|m| RelErrors {
                mean: RelPair {
                    first_order: rel_all(&r.first.mean, &m.estimate.mean),
                    second_order: r
                        .second
                        .as_ref()
                        .map(|e| rel_all(&e.mean, &m.estimate.mean)),
                },
                sd: RelPair {
                    first_order: rel_all(&r.first.sd, &m.estimate.sd),
                    second_order: r.second.as_ref().map(|e| rel_all(&e.sd, &m.estimate.sd)),
                },
            }),
            timing_ms: Timing {
                first_order: ms(r.first.wall),
                second_order: r.second.as_ref().map(|e| ms(e.wall)),
                finite_difference: r
                    .fd_first
                    .as_ref()
                    .zip(r.fd_second.as_ref())
                    .map(|(a, b)| ms(a.wall) + ms(b.wall)),
                mc: mc.map(|m| ms(m.estimate.wall)),
            },
            warnings: &r.warnings,
            coupled: r.coupled.as_ref(),
            reliability: r.reliability.as_ref(),
            peak: r.peak.as_ref(),
            sobol: r.sobol.as_ref(),
            quantity: r.quantity.map(|q| JsonQuantity {
                name: q.name(),
                response: q.response(),
                unit: q.unit(),
            }),
            pce: r.pce.as_ref().map(|c| JsonPce {
                degree: c.options.degree,
                design: c.options.design.name(),
                gradient: c.options.gradient,
                evaluations: c.evaluations,
                terms: c.terms,
                loo_error: c.loo_error,
                error: c.error.as_deref(),
                error_threshold: super::pce::ERROR_THRESHOLD,
                flagged: &c.flagged,
                counts: &c.counts,
                mean: &c.estimate.mean,
                sd: &c.estimate.sd,
                rel_error_vs_mc: mc.map(|m| RelErrorsPce {
                    mean: rel_all(&c.estimate.mean, &m.estimate.mean),
                    sd: rel_all(&c.estimate.sd, &m.estimate.sd),
                }),
                sobol_first: &c.first,
                sobol_total: &c.total,
                wall_ms: ms(c.estimate.wall),
            }),
        }
    }
}

/// The JSON report: the keys of `docs/cli.md` (non-finite numbers become `null` in JSON).
impl Serialize for StudyReport {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        Json::of(self).serialize(s)
    }
}
