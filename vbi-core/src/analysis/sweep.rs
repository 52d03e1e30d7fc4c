//! Speed sweeps: the peak of `|W|` and the dynamic amplification factor (DAF) against the
//! vehicle's speed, with their first-order mean and SD, and the critical speeds of the bridge
//! (`docs/sweep.md` derives them).
//!
//! A [`SweepSpec`] is a [`StudySpec`] (the model, scenario, random parameters, COVs, modes,
//! position, road and vehicle options of `vbi run`) plus a speed range. [`SweepSpec::resolve`]
//! checks everything before any work and gives a [`Sweep`]; [`Sweep::study_at`] is the study of
//! one speed, resolved from the same [`StudySpec`] with `v` and `t_end` set, exactly as `vbi run
//! --v V --t-end T` resolves it; [`Sweep::run`] computes every speed (in parallel) into a
//! [`SweepReport`].
//!
//! * **The window** of a speed `v` is the crossing and a fixed duration of free vibration after
//!   the exit: `t = 0 .. L/v + after` on the study's output step (`--dt`, default 0.01 s), with
//!   `after` one natural period of the first mode, `2 pi / omega_1`, by default: the free
//!   vibration's largest value comes within half a period of the exit (a damped one's first
//!   swing is its largest).
//! * **The peak** is [`peak_of`] on the gradient history at the means, [`refined`] between the
//!   grid points as `vbi run --peak` refines it: its magnitude is the
//!   first-order mean, and `d|W|/dθ` at the peak time (the envelope theorem) gives the
//!   first-order SD `sqrt(g' C g)` with `C` the covariance of the study's random parameters.
//!   Where the nearest separate peak (the rival) lies within [`GAP_SDS`] SDs of their
//!   difference, a small change of the parameters can swap them: the point's `envelope` is
//!   false and the report warns.
//! * **The DAF** is the peak over the static peak ([`static_peak`], computed once: the static
//!   response does not depend on the speed), with the gradient of [`Daf::new`]. The static
//!   response of a coupled vehicle is the moving force's of the same weight, so a coupled
//!   model's sweep takes that moving-force model (`statik`); its parameters are taken from the
//!   vehicle's by name, and one the vehicle lacks is 0 (the sprung mass's `m_s` is its whole
//!   mass: the moving force's `m_u` is 0). On a rough road the static response is the weight's,
//!   on the smooth road (the usual definition of the DAF).
//! * **Critical speeds** ([`critical_speeds`]): resonance where the driving frequency
//!   `j pi v / L` of mode `j` meets `omega_k`, `v = omega_k L / (j pi)` (the main ones `j = k`
//!   for `k = 1..3`), and the cancellation speeds of a single moving load on mode 1,
//!   `v = omega_1 L / ((2i - 1) pi)`, `i = 2, 3, ...` (the crossing lasts an odd number, at
//!   least 3, of the natural period's halves: the free vibration after the exit vanishes).
//!
//! A road with random phases is refused (the sweep's moments are over the parameters for one
//! road: `--phases fixed`).

use rayon::prelude::*;
use serde::Serialize;

use super::error::{AnalysisError, Num};
use super::limits::{self, Size, Workload};
use super::methods::Surface;
use super::peak::{gap_sd, peak_of, refined, static_peak, Daf, Peak, PeakPoint, GAP_SDS};
use super::report::Warning;
use super::scenario::Scenario;
use super::study::{mean_of, Study, StudySpec, DEFAULT_DT, MAX_POINTS};
use crate::eval::{self, Request};
use crate::lower::plan::{Kernels, Order};
use crate::stats;

/// The most speeds a sweep may have.
pub const MAX_SPEEDS: usize = 100_000;

/// The bridge modes whose resonance speeds are listed (`k = 1..=CRITICAL_MODES`).
pub const CRITICAL_MODES: u32 = 3;

/// The most cancellation speeds listed (the fastest ones in the range: they accumulate at 0).
pub const MAX_CANCELLATIONS: u32 = 8;

/// A speed sweep's settings: the study's (everything `vbi run` takes) and the speeds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SweepSpec {
    /// The study settings; its `v`, `t_end`, `times` and `samples` are the sweep's to set (the
    /// scenario file's `[run] v`, `t_end`, `times` and `samples` are not used, with a warning).
    pub study: StudySpec,
    /// The slowest speed, m/s.
    pub v_min: f64,
    /// The fastest speed, m/s.
    pub v_max: f64,
    /// The number of speeds, evenly spaced from `v_min` to `v_max` (1: `v_min` alone, which
    /// must then equal `v_max`).
    pub steps: usize,
    /// The free vibration after the exit, in s (`None`: one natural period of mode 1).
    pub after: Option<f64>,
}

/// First-order moments of one quantity and its bands.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Moments {
    /// Mean (the value at the means).
    pub mean: f64,
    /// First-order standard deviation.
    pub sd: f64,
    /// `mean - 2 sd`.
    pub minus_2sd: f64,
    /// `mean - sd`.
    pub minus_1sd: f64,
    /// `mean + sd`.
    pub plus_1sd: f64,
    /// `mean + 2 sd`.
    pub plus_2sd: f64,
}

impl Moments {
    /// The moments of a value with gradient `g` (random parameters only) and covariance `cov`.
    fn first_order(value: f64, g: &[f64], cov: &nalgebra::DMatrix<f64>) -> Self {
        let sd = stats::first_order(value, g, cov).sd();
        Moments {
            mean: value,
            sd,
            minus_2sd: value - 2.0 * sd,
            minus_1sd: value - sd,
            plus_1sd: value + sd,
            plus_2sd: value + 2.0 * sd,
        }
    }
}

/// The rival of a peak: the largest other separate peak of `|W|`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rival {
    /// Its time, s.
    pub time: f64,
    /// Its `|W|`, m.
    pub magnitude: f64,
    /// `|W|_peak - |W|_rival` over the first-order SD of that difference (infinite when the
    /// difference does not vary).
    pub gap_in_sd: f64,
}

/// One speed of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepPoint {
    /// The speed, m/s.
    pub v: f64,
    /// The speed parameter `alpha = v / (2 f_1 L) = pi v / (omega_1 L)`.
    pub alpha: f64,
    /// The window's end, `L/v + after`, s.
    pub t_end: f64,
    /// Its time points.
    pub points: usize,
    /// The peak of `|W|`, m: first-order mean and SD.
    pub peak: Moments,
    /// `W` at the peak (signed), m.
    pub peak_value: f64,
    /// The peak's time, s.
    pub peak_time: f64,
    /// Whether the peak comes after the vehicle has left the span (`t > L/v`).
    pub after_exit: bool,
    /// The DAF: first-order mean and SD.
    pub daf: Moments,
    /// The nearest separate peak, if any.
    pub rival: Option<Rival>,
    /// Whether the envelope argument holds: no rival within [`GAP_SDS`] SDs.
    pub envelope: bool,
}

/// The kind of a critical speed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CriticalKind {
    /// `j pi v / L = omega_k`.
    Resonance,
    /// The free vibration of mode 1 after a single load's exit vanishes.
    Cancellation,
}

/// One critical speed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CriticalSpeed {
    /// Resonance or cancellation.
    pub kind: CriticalKind,
    /// The bridge mode `k` (1 for a cancellation).
    pub mode: u32,
    /// Resonance: the driving harmonic `j`; cancellation: `i`, the crossing lasting `2i - 1`
    /// half periods of mode 1.
    pub order: u32,
    /// The speed, m/s.
    pub v: f64,
    /// Its speed parameter `pi v / (omega_1 L)`.
    pub alpha: f64,
    /// Whether it lies in the sweep's range.
    pub in_range: bool,
}

/// The critical speeds of a simply supported beam of span `l` and natural frequencies
/// `omega[k-1]` (rad/s) for a sweep over `[v_min, v_max]`: the resonances `j = k` for every mode
/// given, and the cancellation speeds of mode 1, `i = 2, 3, ...`, in the range (at most
/// [`MAX_CANCELLATIONS`], the fastest), sorted by speed.
pub fn critical_speeds(l: f64, omega: &[f64], v_min: f64, v_max: f64) -> Vec<CriticalSpeed> {
    let Some(&w1) = omega.first() else {
        return vec![];
    };
    let alpha = |v: f64| std::f64::consts::PI * v / (w1 * l);
    let in_range = |v: f64| v >= v_min * (1.0 - 1e-12) && v <= v_max * (1.0 + 1e-12);
    let mut out: Vec<CriticalSpeed> = omega
        .iter()
        .zip(1u32..)
        .map(|(&w, k)| {
            let v = w * l / (f64::from(k) * std::f64::consts::PI);
            CriticalSpeed {
                kind: CriticalKind::Resonance,
                mode: k,
                order: k,
                v,
                alpha: alpha(v),
                in_range: in_range(v),
            }
        })
        .collect();
    let mut listed = 0;
    for i in 2u32.. {
        let v = w1 * l / (f64::from(2 * i - 1) * std::f64::consts::PI);
        if v < v_min * (1.0 - 1e-12) || listed == MAX_CANCELLATIONS {
            break;
        }
        if in_range(v) {
            listed += 1;
            out.push(CriticalSpeed {
                kind: CriticalKind::Cancellation,
                mode: 1,
                order: i,
                v,
                alpha: alpha(v),
                in_range: true,
            });
        }
    }
    out.sort_by(|a, b| a.v.total_cmp(&b.v));
    out
}

/// The natural frequencies `omega_k = (k pi / L)^2 sqrt(E I / rho)`, `k = 1..=n`, at the
/// scenario's means (the beam of every built-in model); an error names a missing parameter.
pub fn beam_frequencies(sc: &Scenario, n: u32) -> Result<Vec<f64>, AnalysisError> {
    let get = |name: &str| {
        mean_of(sc, name).ok_or_else(|| {
            AnalysisError::Setting(format!(
                "model '{}' has no parameter '{name}': a sweep's critical speeds and window need \
                 the beam's span L, Young's modulus E, second moment of area I and mass per unit \
                 length rho",
                sc.model
            ))
        })
    };
    let (l, e, i, rho) = (get("L")?, get("E")?, get("I")?, get("rho")?);
    let w = (e * i / rho).sqrt();
    let out: Vec<f64> = (1..=n)
        .map(|k| (f64::from(k) * std::f64::consts::PI / l).powi(2) * w)
        .collect();
    match out.first() {
        Some(w1) if w1.is_finite() && *w1 > 0.0 => Ok(out),
        _ => Err(AnalysisError::Setting(format!(
            "the first natural frequency (pi/L)^2 sqrt(E I / rho) is {} rad/s at L = {}, E = {}, \
             I = {}, rho = {}: the beam needs positive finite parameters",
            Num(out.first().copied().unwrap_or(f64::NAN)),
            Num(l),
            Num(e),
            Num(i),
            Num(rho)
        ))),
    }
}

/// The speeds of a sweep: `steps` speeds evenly spaced from `v_min` to `v_max`, both included.
pub fn speeds(v_min: f64, v_max: f64, steps: usize) -> Result<Vec<f64>, AnalysisError> {
    let range = format!("--v {}..{}", Num(v_min), Num(v_max));
    for v in [v_min, v_max] {
        if !(v.is_finite() && v > 0.0) {
            return Err(AnalysisError::Setting(format!(
                "{range}: the speed {} is {}: speeds are finite numbers > 0 m/s",
                Num(v),
                if v.is_nan() || v.is_infinite() {
                    "not a finite number"
                } else {
                    "not positive"
                }
            )));
        }
    }
    if v_min > v_max {
        return Err(AnalysisError::Setting(format!(
            "{range}: an empty range (the first speed is above the last): give the slower one \
             first, e.g. --v {}..{}",
            Num(v_max),
            Num(v_min)
        )));
    }
    if steps == 0 {
        return Err(AnalysisError::Setting(
            "--steps 0: a sweep needs at least one speed".into(),
        ));
    }
    if steps > MAX_SPEEDS {
        return Err(AnalysisError::Setting(format!(
            "--steps {steps}: at most {MAX_SPEEDS} speeds (200 resolve a sweep's resonance \
             peaks); use fewer steps"
        )));
    }
    if steps == 1 && v_min != v_max {
        return Err(AnalysisError::Setting(format!(
            "--steps 1 with {range}: one step is one speed; give --v {} alone, or at least 2 steps",
            Num(v_min)
        )));
    }
    if steps > 1 && v_min == v_max {
        return Err(AnalysisError::Setting(format!(
            "{range} with --steps {steps}: an empty range (both ends are {} m/s); give two \
             different speeds, or --steps 1",
            Num(v_min)
        )));
    }
    if steps == 1 {
        return Ok(vec![v_min]);
    }
    let last = (steps - 1) as f64;
    let mut v: Vec<f64> = (0..steps)
        .map(|i| v_min + (v_max - v_min) * (i as f64 / last))
        .collect();
    v[steps - 1] = v_max;
    Ok(v)
}

/// A resolved sweep: ready to [`Sweep::run`].
pub struct Sweep<'m> {
    model: &'m dyn Kernels,
    /// The study settings of every speed (`v` and `t_end` set per speed).
    spec: StudySpec,
    /// The speeds, m/s.
    pub speeds: Vec<f64>,
    /// The free vibration after the exit, s.
    pub after: f64,
    /// Whether `after` is the default (one period of mode 1).
    pub after_default: bool,
    /// The output step, s.
    pub dt: f64,
    /// The span at the means, m.
    pub span: f64,
    /// `omega_k`, `k = 1..=CRITICAL_MODES`, at the means, rad/s.
    pub frequencies: Vec<f64>,
    /// The critical speeds.
    pub critical: Vec<CriticalSpeed>,
    /// The static peak at the means, its gradient in the model's parameter order.
    pub statik: PeakPoint,
    /// The model the static peak came from.
    pub static_model: String,
    /// The study at the slowest speed (its scenario, grid settings, road and warnings).
    pub base: Study<'m>,
    /// Warnings of the resolution.
    pub warnings: Vec<Warning>,
}

impl SweepSpec {
    /// The sweep on `model`; `statik` is the closed-form model of the static response (`None`:
    /// `model` itself, which must then be closed-form). Checks the speeds, the window of the
    /// slowest speed, the road (one profile), the response (`W`), and the sweep's cost (the
    /// time estimate of [`limits`], over every speed) before any evaluation but the static one.
    pub fn resolve<'m>(
        &self,
        model: &'m dyn Kernels,
        statik: Option<&dyn Kernels>,
    ) -> Result<Sweep<'m>, AnalysisError> {
        let speeds = speeds(self.v_min, self.v_max, self.steps)?;
        let mut warnings = Vec::new();
        let mut spec = self.study.clone();
        spec.times = None;
        spec.t_end = None;
        spec.samples = Some(0);
        if let Some(run) = spec.scenario.run.as_mut() {
            let mut unused = vec![];
            for (key, given) in [
                ("t_end", run.t_end.take().is_some()),
                ("times", run.times.take().is_some()),
                ("samples", run.samples.take().is_some()),
            ] {
                if given {
                    unused.push(key);
                }
            }
            if !unused.is_empty() {
                let file = spec
                    .scenario_path
                    .as_ref()
                    .map_or("the scenario file".to_string(), |p| p.display().to_string());
                warnings.push(Warning {
                    message: format!(
                        "{file}: [run] {} not used: a sweep sets the speed and each speed's \
                         times (the crossing and the free vibration after it)",
                        unused.join(", ")
                    ),
                });
            }
        }
        let dt = spec
            .dt
            .or(spec.scenario.run.as_ref().and_then(|r| r.dt))
            .unwrap_or(DEFAULT_DT);
        if !(dt.is_finite() && dt > 0.0) {
            return Err(AnalysisError::Setting(format!(
                "--dt {}: the time step of the output grid must be a positive number of seconds",
                Num(dt)
            )));
        }
        if let Some(a) = self.after {
            if !(a.is_finite() && a >= 0.0) {
                return Err(AnalysisError::Setting(format!(
                    "--after {}: the free vibration after the exit must be a finite number of \
                     seconds >= 0",
                    Num(a)
                )));
            }
        }
        // the slowest speed first: the longest window
        let (v0, v_last) = (speeds[0], speeds[speeds.len() - 1]);
        let mut probe = spec.clone();
        probe.v = Some(v0);
        probe.t_end = Some(0.0);
        let sc = probe.resolve(model)?.scenario;
        let frequencies = beam_frequencies(&sc, CRITICAL_MODES)?;
        let span = mean_of(&sc, "L").unwrap_or(f64::NAN);
        let after_default = self.after.is_none();
        let after = self.after.unwrap_or(std::f64::consts::TAU / frequencies[0]);
        let window = |v: f64| span / v + after;
        let points = |v: f64| (window(v) / dt).floor() + 1.0;
        if points(v0) > MAX_POINTS {
            return Err(AnalysisError::Setting(format!(
                "--v {}..{} with --dt {}: the slowest speed's window, L/v + after = {} s, has {} \
                 time points, more than the {} allowed; give faster speeds or a larger --dt",
                Num(self.v_min),
                Num(self.v_max),
                Num(dt),
                Num(window(v0)),
                Num(points(v0)),
                Num(MAX_POINTS)
            )));
        }
        let base = self.study_of(&spec, model, v0, window(v0))?;
        if base.grid.response != 0 {
            return Err(AnalysisError::Setting(format!(
                "a sweep reports the displacement, the model's first response, not '{}'",
                model
                    .coupled()
                    .and_then(|s| s.system().responses.get(base.grid.response).cloned())
                    .map_or_else(|| base.grid.response.to_string(), |r| r.to_string())
            )));
        }
        if let Surface::RandomPhases { .. } = base.grid.road {
            return Err(AnalysisError::Unsupported {
                method: "a speed sweep",
                context: "over a road with random phases (its moments are over the parameters \
                          for one road: --phases fixed, with --road-seed)",
            });
        }
        warnings.extend(base.warnings.iter().cloned());
        self.check_cost(&base, model, &speeds, &window, &points)?;
        let (statik, static_model) = static_of(model, statik, &base)?;
        let critical = critical_speeds(span, &frequencies, v0, v_last);
        Ok(Sweep {
            model,
            spec,
            speeds,
            after,
            after_default,
            dt,
            span,
            frequencies,
            critical,
            statik,
            static_model,
            base,
            warnings,
        })
    }

    /// The study at speed `v` with the window `0..t_end`.
    fn study_of<'m>(
        &self,
        spec: &StudySpec,
        model: &'m dyn Kernels,
        v: f64,
        t_end: f64,
    ) -> Result<Study<'m>, AnalysisError> {
        let mut s = spec.clone();
        s.v = Some(v);
        s.t_end = Some(t_end);
        s.resolve(model)
    }

    /// Refuses a sweep whose evaluations would take longer than [`limits::TIME_BUDGET_S`].
    fn check_cost(
        &self,
        base: &Study<'_>,
        model: &dyn Kernels,
        speeds: &[f64],
        window: &dyn Fn(f64) -> f64,
        points: &dyn Fn(f64) -> f64,
    ) -> Result<(), AnalysisError> {
        let total_points: f64 = speeds.iter().map(|&v| points(v)).sum();
        let harmonics = base.grid.road.profile().map_or(0.0, |p| p.len() as f64);
        let steps = match model.coupled() {
            Some(sys) => {
                let mut p = base.scenario.means();
                let iv = base.scenario.index("v")?;
                let profile = base.grid.road.profile();
                speeds
                    .iter()
                    .map(|&v| {
                        p[iv] = v;
                        let t = [window(v)];
                        let req = Request {
                            times: &t,
                            ..base.grid.request(&p).with_road(profile)
                        };
                        let h = crate::ode::step_of(sys, &req);
                        3.0 * (window(v) / h).ceil() + points(v)
                    })
                    .sum()
            }
            None => 0.0,
        };
        let n = base.scenario.random_indices().len() as f64;
        let w = Workload {
            points: total_points,
            modes: f64::from(base.grid.modes),
            steps,
            harmonics,
            random: 0.0,
            value_evaluations: 0.0,
            derivative_evaluations: 1.0 + n,
            stored_samples: 0.0,
            sizes: vec![Size {
                label: format!("--steps {}", self.steps),
                value: self.steps as f64,
                default: 200.0,
                fix: "use fewer speeds (--steps) or modes (--modes)".into(),
            }],
        };
        let cpu = w.cpu_seconds();
        if cpu.is_nan() || cpu > limits::TIME_BUDGET_S {
            return Err(AnalysisError::Setting(format!(
                "--steps {} with --v {}..{}: the sweep would take about {} of CPU ({} speeds, {} \
                 time points in all, {} modes), more than the {} allowed; use fewer speeds \
                 (--steps), fewer modes (--modes) or a larger --dt",
                self.steps,
                Num(self.v_min),
                Num(self.v_max),
                limits::duration(cpu),
                speeds.len(),
                Num(total_points),
                base.grid.modes,
                limits::duration(limits::TIME_BUDGET_S)
            )));
        }
        Ok(())
    }
}

/// The static peak at the means of `base` (the gradient in `model`'s parameter order) and the
/// name of the model it came from.
fn static_of(
    model: &dyn Kernels,
    statik: Option<&dyn Kernels>,
    base: &Study<'_>,
) -> Result<(PeakPoint, String), AnalysisError> {
    let p = base.scenario.means();
    let (x, modes) = (base.grid.x, base.grid.modes);
    let Some(s) = statik else {
        let peak = static_peak(model, &p, x, modes, Order::Gradient)?;
        return Ok((peak.at, model.plan().name.to_string()));
    };
    let (mp, sp) = (model.plan(), s.plan());
    // the static model's parameters from the vehicle's by name; one the vehicle lacks is 0
    let from: Vec<Option<usize>> = sp.params.iter().map(|q| mp.param_index(&q.name)).collect();
    let q: Vec<f64> = from.iter().map(|i| i.map_or(0.0, |i| p[i])).collect();
    let peak: Peak = static_peak(s, &q, x, modes, Order::Gradient)?;
    let mut at = peak.at;
    let mut g = vec![0.0; mp.n_params()];
    for (gs, i) in at.gradient.iter().zip(&from) {
        if let Some(i) = i {
            g[*i] = *gs;
        }
    }
    at.gradient = g;
    Ok((at, sp.name.to_string()))
}

/// Everything a sweep computed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepReport {
    /// The model's name.
    pub model: String,
    /// Its file.
    pub model_file: String,
    /// The position, m.
    pub x: f64,
    /// Modes.
    pub modes: u32,
    /// The output step, s.
    pub dt: f64,
    /// The free vibration after the exit, s.
    pub after: f64,
    /// Whether `after` is the default (one natural period of mode 1).
    pub after_default: bool,
    /// The span at the means, m.
    pub span: f64,
    /// The random parameters: name, mean, SD.
    pub random: Vec<RandomParam>,
    /// The road realisation (`None`: smooth): `A_r` in m^3/rad, harmonics, seed.
    pub road: Option<SweepRoad>,
    /// `omega_k` at the means, rad/s, `k = 1..=CRITICAL_MODES`.
    pub frequencies: Vec<f64>,
    /// The static peak: first-order mean and SD of `|W|_static`, m.
    pub static_peak: Moments,
    /// The load position of the static peak, m.
    pub static_position: f64,
    /// The model of the static response.
    pub static_model: String,
    /// The critical speeds.
    pub critical_speeds: Vec<CriticalSpeed>,
    /// One entry per speed.
    pub points: Vec<SweepPoint>,
    /// Warnings.
    pub warnings: Vec<Warning>,
}

/// A random parameter of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RandomParam {
    /// Its name.
    pub name: String,
    /// Its mean (for `v`: at the slowest speed).
    pub mean: f64,
    /// Its SD.
    pub sd: f64,
}

/// The road of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepRoad {
    /// `A_r`, m^3/rad.
    pub a_r: f64,
    /// Harmonics.
    pub harmonics: usize,
    /// The realisation's seed.
    pub seed: u64,
}

impl SweepReport {
    /// The speed of the largest mean DAF and that point.
    pub fn max_daf(&self) -> Option<&SweepPoint> {
        self.points
            .iter()
            .fold(None, |best: Option<&SweepPoint>, p| {
                if best.is_none_or(|b| p.daf.mean > b.daf.mean) {
                    Some(p)
                } else {
                    best
                }
            })
    }
}

impl Sweep<'_> {
    /// The study of speed `v`: the sweep's [`StudySpec`] with `v` and `t_end = L/v + after`
    /// (what `vbi run --v V --t-end T` with the same options resolves).
    pub fn study_at(&self, v: f64) -> Result<Study<'_>, AnalysisError> {
        let mut s = self.spec.clone();
        s.v = Some(v);
        s.t_end = Some(self.span / v + self.after);
        s.resolve(self.model)
    }

    /// The sweep's point at speed `v` (any speed, not only the sweep's).
    pub fn point(&self, v: f64) -> Result<SweepPoint, AnalysisError> {
        let study = self.study_at(v)?;
        let (sc, grid) = (&study.scenario, &study.grid);
        let p = sc.means();
        let req = grid
            .request(&p)
            .with_order(Order::Gradient)
            .with_road(grid.road.profile());
        let hist = eval::evaluate(self.model, &req)?;
        let peak = peak_of(&hist)?;
        let rnd = sc.random_indices();
        let cov = sc.covariance()?;
        let pick = |g: &[f64]| -> Vec<f64> { rnd.iter().map(|&i| g[i]).collect() };
        let at = &refined(&hist, &peak.at);
        let daf = Daf::new(at, &self.statik)?;
        let rival = peak.rival.as_ref().map(|r| {
            let sd = gap_sd(at, r, &rnd, &cov);
            let gap = at.magnitude - r.magnitude;
            Rival {
                time: r.time,
                magnitude: r.magnitude,
                gap_in_sd: if sd > 0.0 { gap / sd } else { f64::INFINITY },
            }
        });
        let l = mean_of(sc, "L").unwrap_or(self.span);
        Ok(SweepPoint {
            v,
            alpha: std::f64::consts::PI * v / (self.frequencies[0] * self.span),
            t_end: grid.times.last().copied().unwrap_or(0.0),
            points: grid.times.len(),
            peak: Moments::first_order(at.magnitude, &pick(&at.gradient), &cov),
            peak_value: at.value,
            peak_time: at.time,
            after_exit: at.time > l / v,
            daf: Moments::first_order(daf.value, &pick(&daf.gradient), &cov),
            rival,
            envelope: rival.is_none_or(|r| r.gap_in_sd >= GAP_SDS),
        })
    }

    /// Every speed, in parallel; `progress(done, total)` after each speed.
    pub fn run(
        &self,
        progress: Option<&(dyn Fn(usize, usize) + Sync)>,
    ) -> Result<SweepReport, AnalysisError> {
        let done = std::sync::atomic::AtomicUsize::new(0);
        let total = self.speeds.len();
        let points: Vec<SweepPoint> = self
            .speeds
            .par_iter()
            .map(|&v| {
                let pt = self.point(v).map_err(|e| AnalysisError::Given {
                    given: format!("at v = {} m/s", Num(v)),
                    source: Box::new(e),
                });
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                if let Some(report) = progress {
                    report(n, total);
                }
                pt
            })
            .collect::<Result<_, _>>()?;
        let sc = &self.base.scenario;
        let rnd = sc.random_indices();
        let cov = sc.covariance()?;
        let g: Vec<f64> = rnd.iter().map(|&i| self.statik.gradient[i]).collect();
        let mut warnings = self.warnings.clone();
        let loose: Vec<String> = points
            .iter()
            .filter(|p| !p.envelope)
            .map(|p| format!("{:.2}", p.v))
            .collect();
        if !loose.is_empty() {
            let shown = loose.iter().take(8).cloned().collect::<Vec<_>>().join(", ");
            warnings.push(Warning {
                message: format!(
                    "at {} speed{} ({}{} m/s) a second peak of |W| lies within {GAP_SDS} \
                     SDs of the peak: the first-order moments of the peak and the DAF (the \
                     envelope theorem) are unreliable there (`envelope` false in the JSON and CSV)",
                    loose.len(),
                    if loose.len() == 1 { "" } else { "s" },
                    shown,
                    if loose.len() > 8 { ", ..." } else { "" }
                ),
            });
        }
        Ok(SweepReport {
            model: self.model.plan().name.to_string(),
            model_file: self.model.plan().file.to_string(),
            x: self.base.grid.x,
            modes: self.base.grid.modes,
            dt: self.dt,
            after: self.after,
            after_default: self.after_default,
            span: self.span,
            random: rnd
                .iter()
                .map(|&i| RandomParam {
                    name: sc.params[i].name.clone(),
                    mean: sc.params[i].mean,
                    sd: sc.params[i].sd(),
                })
                .collect(),
            road: self.base.road.as_ref().map(|r| SweepRoad {
                a_r: r.a_r(),
                harmonics: r.road.synthesis.n_harmonics,
                seed: r.seed,
            }),
            frequencies: self.frequencies.clone(),
            static_peak: Moments::first_order(self.statik.magnitude, &g, &cov),
            static_position: self.statik.time
                * self.base.scenario.means()[self.base.scenario.index("v")?]
                * super::peak::CRAWL,
            static_model: self.static_model.clone(),
            critical_speeds: self.critical.clone(),
            points,
            warnings,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_are_even_and_bad_ranges_are_named() {
        let v = speeds(1.0, 40.0, 40).unwrap();
        assert_eq!((v.len(), v[0], v[39]), (40, 1.0, 40.0));
        assert!((v[1] - 2.0).abs() < 1e-12);
        assert_eq!(speeds(5.0, 5.0, 1).unwrap(), vec![5.0]);
        for (lo, hi, n, needle) in [
            (40.0, 1.0, 10, "empty range"),
            (5.0, 5.0, 3, "empty range"),
            (0.0, 1.0, 10, "not positive"),
            (-1.0, 1.0, 10, "not positive"),
            (f64::NAN, 1.0, 10, "not a finite"),
            (1.0, f64::INFINITY, 10, "not a finite"),
            (1.0, 2.0, 0, "--steps 0"),
            (1.0, 2.0, 1, "--steps 1"),
            (1.0, 2.0, MAX_SPEEDS + 1, "at most"),
        ] {
            let e = speeds(lo, hi, n).unwrap_err().to_string();
            assert!(e.contains(needle), "{lo}..{hi} x {n}: {e}");
        }
    }

    #[test]
    fn critical_speeds_follow_the_formulas() {
        // omega_k = k^2 omega_1 (a beam): resonances at k v_cr, cancellations at v_cr / (2i-1)
        let (l, w1) = (40.0, 5.0);
        let omega = [w1, 4.0 * w1, 9.0 * w1];
        let vcr = w1 * l / std::f64::consts::PI;
        let c = critical_speeds(l, &omega, 1.0, 2.5 * vcr);
        let res: Vec<&CriticalSpeed> = c
            .iter()
            .filter(|c| c.kind == CriticalKind::Resonance)
            .collect();
        assert_eq!(res.len(), 3);
        for (r, k) in res.iter().zip(1..) {
            assert!((r.v - f64::from(k) * vcr).abs() < 1e-9 * vcr);
            assert!((r.alpha - f64::from(k)).abs() < 1e-12);
            assert_eq!(r.in_range, k < 3);
        }
        let can: Vec<&CriticalSpeed> = c
            .iter()
            .filter(|c| c.kind == CriticalKind::Cancellation)
            .collect();
        assert_eq!(can.len() as u32, MAX_CANCELLATIONS);
        assert!((can.last().unwrap().v - vcr / 3.0).abs() < 1e-9);
        assert!(c.windows(2).all(|w| w[0].v <= w[1].v));
    }
}
