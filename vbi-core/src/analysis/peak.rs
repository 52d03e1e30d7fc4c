//! The peak of a response over a time history, its static counterpart and the dynamic
//! amplification factor (DAF).
//!
//! * [`peak_of`] — the largest `|W|` over a [`History`]'s times, its time, and the largest other
//!   peak of `|W|` (the *rival*: a local maximum separated from the peak by a dip). With a
//!   gradient history the peak carries `d|W|/dθ` at the peak time: by the envelope theorem the
//!   derivative of `max_t |W(θ, t)|` is the partial derivative at the maximising time, as long as
//!   the maximum is interior and unique. Where a rival is nearly as high, a small change of the
//!   parameters can make it the maximum: the peak is then not differentiable and first-order
//!   moments of the peak fail (the caller compares the gap with its SD).
//! * [`static_peak`] — the same vehicle's response as it crosses at a crawl
//!   ([`CRAWL`] times its speed), sampled at [`STATIC_POINTS`] load positions over the span:
//!   the quasi-static influence line at `x`, whose largest magnitude is the static peak.
//! * [`Daf::new`] — `DAF = peak dynamic / peak static` and its gradient.
//!
//! The crawl's error is of the order of its speed parameter `α_c = CRAWL · α` (the free
//! vibration it excites, relative to the static response): below 1e-3 for every speed whose
//! `α = v / (2 f_1 L)` is below 1. A coupled vehicle in static equilibrium presses on the
//! bridge with its weight, so its static response is the moving force's of the same weight;
//! integrating a coupled model at a crawl would take millions of steps, so [`static_peak`]
//! refuses coupled kernels and the caller passes the moving-force model's.

use nalgebra::DMatrix;
use serde::Serialize;

use super::methods::{prepare, Estimate, Grid, McOptions, Method, Surface};
use super::reliability::{self, Verdicts};
use super::scenario::Scenario;
use super::AnalysisError;
use crate::eval::{self, check_requirements, evaluate_into, History, Request, Workspace};
use crate::lower::plan::{Kernels, Order};
use crate::stats::{self, Sampler};

/// The crawling speed of [`static_peak`], as a fraction of the vehicle's speed.
pub const CRAWL: f64 = 1e-3;

/// The number of load positions (evenly spaced over the span, ends included) at which
/// [`static_peak`] samples the influence line.
pub const STATIC_POINTS: usize = 2001;

/// One peak of `|W|`: where on the grid, its value and (for a gradient history) the gradient of
/// `|W|` with respect to every parameter at that time.
#[derive(Clone, Debug, PartialEq)]
pub struct PeakPoint {
    /// Index into the history's times.
    pub index: usize,
    /// Its time, in s.
    pub time: f64,
    /// The response there (signed).
    pub value: f64,
    /// `|value|`.
    pub magnitude: f64,
    /// `d|W|/dθ` for every parameter (plan order) at this time: `sign(W) ∂W/∂θ`; empty for a
    /// value-only history.
    pub gradient: Vec<f64>,
}

/// The largest `|W|` of a history and its nearest competitor.
#[derive(Clone, Debug, PartialEq)]
pub struct Peak {
    /// The largest `|W|` over the times (the first, if several are equal).
    pub at: PeakPoint,
    /// The largest other local maximum of `|W|` separated from the peak by a lower value
    /// between them (`None`: `|W|` rises to the peak and falls from it without another peak).
    pub rival: Option<PeakPoint>,
}

/// The peak of `|W|` over `hist` (any order: a gradient history gives the peaks' gradients).
/// A non-finite response is an error naming its time; so is an empty history.
pub fn peak_of(hist: &History) -> Result<Peak, AnalysisError> {
    let n = hist.times.len();
    if n == 0 {
        return Err(AnalysisError::NoTimes);
    }
    let mag: Vec<f64> = (0..n).map(|k| hist.row(k)[0].abs()).collect();
    if let Some(k) = mag.iter().position(|m| !m.is_finite()) {
        return Err(AnalysisError::Setting(format!(
            "the response at t = {} s is {}: no peak can be taken",
            hist.times[k],
            hist.row(k)[0]
        )));
    }
    let top = (0..n).fold(0, |best, k| if mag[k] > mag[best] { k } else { best });
    let is_local_max =
        |k: usize| (k == 0 || mag[k] >= mag[k - 1]) && (k + 1 == n || mag[k] >= mag[k + 1]);
    // Walk away from the peak on each side, keeping the lowest |W| passed: a local maximum
    // above that dip is a separate peak.
    let mut rival: Option<usize> = None;
    let mut consider = |k: usize, dip: f64| {
        if is_local_max(k) && dip < mag[k] && rival.is_none_or(|r| mag[k] > mag[r]) {
            rival = Some(k);
        }
    };
    let mut dip = mag[top];
    for k in (0..top).rev() {
        dip = dip.min(mag[k + 1]);
        consider(k, dip);
    }
    dip = mag[top];
    for k in top + 1..n {
        dip = dip.min(mag[k - 1]);
        consider(k, dip);
    }
    Ok(Peak {
        at: point(hist, top),
        rival: rival.map(|k| point(hist, k)),
    })
}

/// The [`PeakPoint`] of `hist` at index `k`.
fn point(hist: &History, k: usize) -> PeakPoint {
    let row = hist.row(k);
    let value = row[0];
    let sign = if value < 0.0 { -1.0 } else { 1.0 };
    let n_params = match hist.order {
        Order::Value => 0,
        _ => n_params_of(hist.n_out, hist.order),
    };
    PeakPoint {
        index: k,
        time: hist.times[k],
        value,
        magnitude: value.abs(),
        gradient: row[1..1 + n_params].iter().map(|g| sign * g).collect(),
    }
}

/// The number of parameters of a history row of `n_out` outputs of `order`.
fn n_params_of(n_out: usize, order: Order) -> usize {
    (0..=n_out)
        .find(|&n| order.n_outputs(n) == n_out)
        .unwrap_or(0)
}

/// The static peak of the response at `x`: the model crossing at [`CRAWL`] times the speed `v`
/// of `p`, sampled at [`STATIC_POINTS`] load positions `s = v_c t` over the span `[0, L]`.
/// `order` is [`Order::Value`] or [`Order::Gradient`]; the static response does not depend on
/// the speed, so the gradient's `v` entry is 0. The model needs parameters `v` and `L` and must
/// be a closed-form one (a coupled vehicle's static response is the moving force's of the same
/// weight: pass that model).
pub fn static_peak(
    k: &dyn Kernels,
    p: &[f64],
    x: f64,
    modes: u32,
    order: Order,
) -> Result<Peak, AnalysisError> {
    if k.coupled().is_some() {
        return Err(AnalysisError::Unsupported {
            method: "the static response by a crawling crossing",
            context: "for a coupled vehicle (its static response is the moving force's of the \
                      same weight: use the moving-force model)",
        });
    }
    let plan = k.plan();
    let index = |name: &str| {
        plan.param_index(name).ok_or_else(|| {
            AnalysisError::Setting(format!(
                "model '{}' has no parameter '{name}': the static response needs the speed 'v' \
                 and the span 'L'",
                plan.name
            ))
        })
    };
    let (iv, il) = (index("v")?, index("L")?);
    let order = order.min(Order::Gradient);
    let mut crawl = p.to_vec();
    crawl[iv] = p[iv] * CRAWL;
    let (span, speed) = (p[il], crawl[iv]);
    let last = (STATIC_POINTS - 1) as f64;
    let times: Vec<f64> = (0..STATIC_POINTS)
        .map(|i| span * (i as f64 / last) / speed)
        .collect();
    let req = Request::new(&crawl, x, &times, modes).with_order(order);
    let hist = eval::evaluate(k, &req)?;
    let mut peak = peak_of(&hist)?;
    for pt in std::iter::once(&mut peak.at).chain(peak.rival.as_mut()) {
        if let Some(g) = pt.gradient.get_mut(iv) {
            *g = 0.0;
        }
    }
    Ok(peak)
}

/// The dynamic amplification factor `peak dynamic / peak static` and its gradient.
#[derive(Clone, Debug, PartialEq)]
pub struct Daf {
    /// `|W|_max,dyn / |W|_max,static`.
    pub value: f64,
    /// `dDAF/dθ = (g_dyn - DAF g_static) / |W|_max,static` (empty unless both peaks have
    /// gradients).
    pub gradient: Vec<f64>,
}

impl Daf {
    /// The DAF of `dynamic` over `statik`; a static peak of 0 (a point on a support) is an
    /// error.
    pub fn new(dynamic: &PeakPoint, statik: &PeakPoint) -> Result<Daf, AnalysisError> {
        let s = statik.magnitude;
        if s <= 0.0 {
            return Err(AnalysisError::Setting(
                "the static response is 0 at this point (a support?): the dynamic \
                 amplification factor is undefined there"
                    .to_string(),
            ));
        }
        let value = dynamic.magnitude / s;
        let gradient = if dynamic.gradient.len() == statik.gradient.len() {
            dynamic
                .gradient
                .iter()
                .zip(&statik.gradient)
                .map(|(gd, gs)| (gd - value * gs) / s)
                .collect()
        } else {
            Vec::new()
        };
        Ok(Daf { value, gradient })
    }
}

/// The vertex of the parabola through `(t[i], y[i])` (any spacing) and the Lagrange weights of
/// the three points there: `None` unless the parabola is strictly concave with its vertex in
/// `[t[0], t[2]]`.
fn vertex(t: [f64; 3], y: [f64; 3]) -> Option<(f64, [f64; 3])> {
    let (h0, h1) = (t[1] - t[0], t[2] - t[1]);
    if !(h0 > 0.0 && h1 > 0.0) {
        return None;
    }
    // Newton form: p(t) = y0 + d0 (t - t0) + a (t - t0)(t - t1)
    let d0 = (y[1] - y[0]) / h0;
    let d1 = (y[2] - y[1]) / h1;
    let a = (d1 - d0) / (h0 + h1);
    if a.is_nan() || a >= 0.0 {
        return None;
    }
    let ts = 0.5 * (t[0] + t[1]) - d0 / (2.0 * a);
    if !(ts >= t[0] && ts <= t[2]) {
        return None;
    }
    let l =
        |i: usize, j: usize, k: usize| (ts - t[j]) * (ts - t[k]) / ((t[i] - t[j]) * (t[i] - t[k]));
    Some((ts, [l(0, 1, 2), l(1, 0, 2), l(2, 0, 1)]))
}

/// The refined time, magnitude and weights of the grid maximum `k` of `|values|`: the vertex of
/// the parabola through `|W|` at `k` and its two neighbours, or the grid point itself at an end
/// of the window or where the parabola does not bend down.
fn refine_values(times: &[f64], values: &[f64], k: usize) -> (f64, f64, Option<[f64; 3]>) {
    let grid = (times[k], values[k].abs(), None);
    if k == 0 || k + 1 >= values.len() {
        return grid;
    }
    let sign = if values[k] < 0.0 { -1.0 } else { 1.0 };
    let y = [sign * values[k - 1], sign * values[k], sign * values[k + 1]];
    match vertex([times[k - 1], times[k], times[k + 1]], y) {
        Some((ts, l)) => {
            let m = l[0] * y[0] + l[1] * y[1] + l[2] * y[2];
            if m >= grid.1 {
                (ts, m, Some(l))
            } else {
                grid
            }
        }
        None => grid,
    }
}

/// `point` of `hist` refined between the grid points: the vertex of the parabola through `|W|`
/// at its grid index and the two neighbours. The grid maximum underestimates the true one by up
/// to about `(ω dt)² / 8` of it (`ω` the fastest frequency that matters, `dt` the spacing); the
/// vertex's error is of order `(ω dt)⁴`. Its gradient is the parabola's at the vertex,
/// `Σ L_i(t*) ∇|W|(t_i)` with `L_i` the Lagrange weights (the vertex value's derivative with
/// respect to the vertex time is 0). At an end of the window, or where the three values do not
/// bend down, the grid point is returned unchanged.
pub fn refined(hist: &History, point: &PeakPoint) -> PeakPoint {
    let k = point.index;
    let n = hist.times.len();
    if k == 0 || k + 1 >= n {
        return point.clone();
    }
    let values = [hist.row(k - 1)[0], hist.row(k)[0], hist.row(k + 1)[0]];
    let (time, magnitude, weights) = refine_values(&hist.times[k - 1..=k + 1], &values, 1);
    let Some(l) = weights else {
        return point.clone();
    };
    let sign = if point.value < 0.0 { -1.0 } else { 1.0 };
    let gradient = (0..point.gradient.len())
        .map(|i| {
            (0..3)
                .map(|m| l[m] * sign * hist.row(k - 1 + m)[1 + i])
                .sum()
        })
        .collect();
    PeakPoint {
        index: k,
        time,
        value: sign * magnitude,
        magnitude,
        gradient,
    }
}

/// How many standard deviations of the gap between the peak and its rival (first order) the
/// gap must exceed for the first-order moments of the peak to be trusted: below 2 the rival
/// becomes the maximum with a probability above `Φ(-2) ≈ 2.3%` (a normal gap), and the peak
/// is then the larger of two competing values, not one smooth function of the parameters.
pub const GAP_SDS: f64 = 2.0;

/// The probabilities of the quantiles reported from Monte Carlo.
pub const QUANTILES: [f64; 4] = [0.05, 0.5, 0.95, 0.99];

/// The number of bins of the Monte Carlo histograms.
pub const HISTOGRAM_BINS: usize = 40;

/// Half the number of crawl positions per Monte Carlo sample around the static peak at the
/// means (spaced as [`static_peak`]'s: 40 of them is 2% of the span each side).
const LOCAL_HALF: usize = 40;

/// The model a static response is computed with: the run's model itself (closed form), or for
/// a coupled vehicle the moving-force model of the same weight.
#[derive(Clone)]
pub struct StaticModel<'a> {
    /// The closed-form kernels crawled by [`static_peak`].
    pub kernels: &'a dyn Kernels,
    /// Parameters of the static model the run's model lacks, with their values (say `m_u = 0`
    /// for a sprung mass, whose `m_s` is its whole mass); every other parameter takes the run's
    /// value of the same name.
    pub fixed: Vec<(String, f64)>,
    /// What it is, for the output.
    pub label: String,
}

/// Where each parameter of a static model comes from.
#[derive(Clone, Copy, Debug)]
enum Source {
    Run(usize),
    Value(f64),
}

impl StaticModel<'_> {
    /// The source of each of this model's parameters from the run model `run`.
    fn sources(&self, run: &dyn Kernels) -> Result<Vec<Source>, AnalysisError> {
        let rp = run.plan();
        self.kernels
            .plan()
            .params
            .iter()
            .map(|p| {
                if let Some((_, v)) = self.fixed.iter().find(|(n, _)| *n == p.name) {
                    return Ok(Source::Value(*v));
                }
                rp.param_index(&p.name).map(Source::Run).ok_or_else(|| {
                    AnalysisError::Setting(format!(
                        "the static model '{}' has a parameter '{}' that model '{}' lacks",
                        self.kernels.plan().name,
                        p.name,
                        rp.name
                    ))
                })
            })
            .collect()
    }
}

/// The static model's parameters from the run's `p`.
fn static_params(sources: &[Source], p: &[f64], out: &mut Vec<f64>) {
    out.clear();
    out.extend(sources.iter().map(|s| match *s {
        Source::Run(i) => p[i],
        Source::Value(v) => v,
    }));
}

/// The static peak's value at one parameter point by crawl positions within 2% of the span
/// around `center` (an index of [`static_peak`]'s positions), the full crawl where the maximum
/// sits at that window's edge.
fn static_value(
    k: &dyn Kernels,
    q: &[f64],
    (iv, il): (usize, usize),
    x: f64,
    modes: u32,
    center: usize,
    buf: &mut StaticBuf,
) -> Result<f64, String> {
    let last = STATIC_POINTS - 1;
    let lo = center.saturating_sub(LOCAL_HALF);
    let hi = (center + LOCAL_HALF).min(last);
    buf.crawl.clear();
    buf.crawl.extend_from_slice(q);
    buf.crawl[iv] = q[iv] * CRAWL;
    let (span, speed) = (q[il], buf.crawl[iv]);
    buf.times.clear();
    buf.times
        .extend((lo..=hi).map(|i| span * (i as f64 / last as f64) / speed));
    buf.values.resize(buf.times.len(), 0.0);
    let req = Request::new(&buf.crawl, x, &buf.times, modes);
    evaluate_into(k, &req, &mut buf.ws, &mut buf.values).map_err(|e| e.to_string())?;
    let top = argmax_abs(&buf.values);
    let edge = (top == 0 && lo > 0) || (top + 1 == buf.values.len() && hi < last);
    if edge {
        let full = static_peak(k, q, x, modes, Order::Value).map_err(|e| e.to_string())?;
        return Ok(full.at.magnitude);
    }
    Ok(buf.values[top].abs())
}

/// Scratch of [`static_value`].
#[derive(Default, Clone)]
struct StaticBuf {
    ws: Workspace,
    crawl: Vec<f64>,
    times: Vec<f64>,
    values: Vec<f64>,
}

/// The index of the largest `|v|` (the first of equal ones).
fn argmax_abs(v: &[f64]) -> usize {
    (0..v.len()).fold(
        0,
        |best, k| if v[k].abs() > v[best].abs() { k } else { best },
    )
}

/// A mean and a standard deviation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MeanSd {
    /// The mean.
    pub mean: f64,
    /// The standard deviation.
    pub sd: f64,
}

/// The first-order moments of the peak quantities: the value at the means and `sqrt(g' C g)`
/// with `g` the gradient at the peak time (envelope theorem).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeakFirstOrder {
    /// The peak of `|response|`.
    pub peak: MeanSd,
    /// The static peak (`None` without a static response).
    pub static_peak: Option<MeanSd>,
    /// The DAF.
    pub daf: Option<MeanSd>,
}

/// The peak and its static counterpart at the mean parameters.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeakAtMeans {
    /// The refined peak of `|response|`.
    pub peak: f64,
    /// The signed response there.
    pub value: f64,
    /// Its (refined) time, in s.
    pub time: f64,
    /// The largest `|response|` on the output grid, before refinement.
    pub grid_peak: f64,
    /// Its time, in s.
    pub grid_time: f64,
    /// The static peak (`None`: see [`PeakReport::static_unavailable`]).
    pub static_peak: Option<f64>,
    /// The load position of the static peak, in m.
    pub static_position: Option<f64>,
    /// `peak / static_peak`.
    pub daf: Option<f64>,
}

/// The check of the envelope argument behind the first-order moments of the peak.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Envelope {
    /// The time of the largest other separate peak of `|response|` (refined), if any.
    pub rival_time: Option<f64>,
    /// Its magnitude.
    pub rival_peak: Option<f64>,
    /// `peak - rival` at the means.
    pub gap: Option<f64>,
    /// The first-order SD of the gap, `sqrt((g_peak - g_rival)' C (g_peak - g_rival))`.
    pub gap_sd: Option<f64>,
    /// `gap / gap_sd` (`null` in JSON for a gap with no spread).
    pub gap_in_sds: Option<f64>,
    /// [`GAP_SDS`].
    pub threshold: f64,
    /// The gap is within `threshold` SDs: two near-equal peaks.
    pub two_near_equal_peaks: bool,
    /// The peak is at the first or the last time of the window (not an interior maximum).
    pub at_window_edge: bool,
    /// Whether the first-order moments of the peak are to be trusted (neither of the above, and
    /// a first order exists: not over random phases).
    pub first_order_reliable: bool,
}

/// A quantile with its distribution-free 95% confidence interval.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Quantile {
    /// The probability.
    pub p: f64,
    /// The sample quantile, the order statistic `x_(ceil(n p))`.
    pub value: f64,
    /// The interval `[x_(l), x_(u)]` of order statistics with `P(l <= B <= u - 1) >= 95%`
    /// approximately, `B ~ Binomial(n, p)` (normal approximation, ranks rounded outward);
    /// `None` at an end the sample cannot bound.
    pub ci95: [Option<f64>; 2],
}

/// Equal-width bins over the samples' range.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Histogram {
    /// The bin edges (`counts.len() + 1` of them).
    pub edges: Vec<f64>,
    /// The samples in each bin (the last one closed).
    pub counts: Vec<usize>,
}

/// Monte Carlo statistics of one peak quantity.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct McStat {
    /// Sample mean.
    pub mean: f64,
    /// Half-width of its 95% confidence interval.
    pub mean_ci95: f64,
    /// Sample SD.
    pub sd: f64,
    /// Its 95% confidence interval.
    pub sd_ci95: [f64; 2],
    /// The quantiles of [`QUANTILES`].
    pub quantiles: Vec<Quantile>,
    /// The histogram.
    pub histogram: Histogram,
}

/// The Monte Carlo reference of the peak: every sample's history, its peak (refined as at the
/// means) and static peak.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeakMc {
    /// Samples drawn (the same draws as the moments' Monte Carlo: same seed and design).
    pub samples: usize,
    /// Accepted.
    pub accepted: usize,
    /// Rejected (a `require` failed or the response was not finite).
    pub rejected: usize,
    /// The peak of `|response|`.
    pub peak: McStat,
    /// The time of the peak.
    pub time: McStat,
    /// The static peak.
    pub static_peak: Option<McStat>,
    /// The DAF.
    pub daf: Option<McStat>,
    /// Each accepted sample's `(index, peak, time, static peak, DAF)` (NaN: no static), in
    /// index order; not in the JSON.
    #[serde(skip)]
    pub values: Vec<(usize, [f64; 4])>,
}

/// The peak block of a study: over which window, at the means, first order, the envelope check
/// and Monte Carlo.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeakReport {
    /// The window the peak is taken over: the first and last output time, in s.
    pub window: [f64; 2],
    /// When the vehicle leaves the span at the mean parameters (`L / v`), if the model has both.
    pub exit_time: Option<f64>,
    /// Whether the window reaches past the exit (free vibration included).
    pub free_vibration: bool,
    /// How the peak between grid points is found.
    pub refinement: &'static str,
    /// How the static peak was computed (`None` without one).
    pub static_model: Option<String>,
    /// Why there is no static peak or DAF, if there is none.
    pub static_unavailable: Option<String>,
    /// At the mean parameters.
    pub at_means: PeakAtMeans,
    /// First order (`None`: see `first_order_unavailable`).
    pub first_order: Option<PeakFirstOrder>,
    /// Why there is no first order, if there is none.
    pub first_order_unavailable: Option<String>,
    /// The envelope check.
    pub envelope: Envelope,
    /// The reliability verdict on the first-order SDs of the peak, the static peak and the DAF
    /// (`None` without a first order).
    pub reliability: Option<PeakReliability>,
    /// Monte Carlo (`None` when skipped).
    pub mc: Option<PeakMc>,
}

/// The verdict on one first-order SD of the peak block.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PeakVerdict {
    /// The check's SD (the dimension reduction of the quantity).
    pub check_sd: f64,
    /// The indicator, as for the moments' SDs ([`Verdicts::of`]).
    pub indicator: f64,
    /// Whether it exceeds the threshold.
    pub flagged: bool,
}

/// The reliability verdicts of the peak block's first-order SDs: the moments' check
/// ([`reliability::check_quantities`], the same cuts, curvature term and threshold) applied to
/// the peak, the static peak and the DAF as functions of the parameters. The envelope check
/// asks whether the peak is one smooth function; this one whether first order is right for
/// that function (the DAF near a stationary point, say).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeakReliability {
    /// The threshold of the flags ([`reliability::FLAG_THRESHOLD`]).
    pub threshold: f64,
    /// Model evaluations the check took (`None` when unavailable).
    pub evaluations: Option<usize>,
    /// Why there is no verdict, if there is none.
    pub unavailable: Option<String>,
    /// The peak's.
    pub peak: Option<PeakVerdict>,
    /// The static peak's.
    pub static_peak: Option<PeakVerdict>,
    /// The DAF's.
    pub daf: Option<PeakVerdict>,
}

impl PeakReliability {
    /// The names of the flagged quantities.
    pub fn flagged(&self) -> Vec<&'static str> {
        [
            ("peak", self.peak),
            ("static peak", self.static_peak),
            ("DAF", self.daf),
        ]
        .into_iter()
        .filter(|(_, v)| v.is_some_and(|v| v.flagged))
        .map(|(n, _)| n)
        .collect()
    }
}

/// The refinement's description in the output.
pub const REFINEMENT: &str = "the vertex of the parabola through |response| at the largest grid \
                              value and its two neighbours (error of order (omega dt)^4 instead \
                              of (omega dt)^2)";

impl PeakReport {
    /// The warning lines of the envelope check (empty when first order is to be trusted).
    pub fn warnings(&self) -> Vec<String> {
        let e = &self.envelope;
        let mut w = Vec::new();
        if e.two_near_equal_peaks {
            w.push(format!(
                "two near-equal peaks: the largest |response| ({} at t = {} s) and the next \
                 separate peak ({} at t = {} s) differ by {:.2} first-order SDs of their gap \
                 (< {}): either can be the maximum, so the first-order moments of the peak and \
                 DAF are unreliable; trust Monte Carlo (docs/peak.md)",
                sig(self.at_means.peak),
                sig(self.at_means.time),
                e.rival_peak.map_or("-".into(), sig),
                e.rival_time.map_or("-".into(), sig),
                e.gap_in_sds.unwrap_or(f64::NAN),
                e.threshold
            ));
        }
        if let Some(r) = &self.reliability {
            let f = r.flagged();
            if !f.is_empty() {
                let pct: Vec<String> = [
                    ("peak", r.peak),
                    ("static peak", r.static_peak),
                    ("DAF", r.daf),
                ]
                .into_iter()
                .filter(|(_, v)| v.is_some_and(|v| v.flagged))
                .map(|(n, v)| format!("{n} {:.0}%", v.map_or(0.0, |v| v.indicator) * 100.0))
                .collect();
                w.push(format!(
                    "the first-order SD of the {} is flagged as unreliable ({}): it differs from \
                     a dimension-reduction check by more than {:.0}% (the quantity is far from \
                     linear in the parameters over their range); trust Monte Carlo \
                     (docs/peak.md)",
                    f.join(" and "),
                    pct.join(", "),
                    r.threshold * 100.0
                ));
            }
        }
        if e.at_window_edge {
            w.push(format!(
                "the peak of |response| is at the {} time of the window ({} s), not an interior \
                 maximum: the first-order moments of the peak are unreliable and the true peak \
                 may lie outside the window (give a longer --t-end)",
                if self.at_means.grid_time <= self.window[0] {
                    "first"
                } else {
                    "last"
                },
                sig(self.at_means.grid_time)
            ));
        }
        w
    }
}

fn sig(v: f64) -> String {
    format!("{v:.4e}")
}

/// The monte Carlo statistics of a quantity from its accepted values and the run's moments.
fn mc_stat(values: &mut [f64], mean: f64, mean_ci95: f64, sd: f64, sd_ci95: (f64, f64)) -> McStat {
    values.sort_by(f64::total_cmp);
    McStat {
        mean,
        mean_ci95,
        sd,
        sd_ci95: [sd_ci95.0, sd_ci95.1],
        quantiles: QUANTILES.iter().map(|&p| quantile(values, p)).collect(),
        histogram: histogram(values, HISTOGRAM_BINS),
    }
}

/// The quantile `p` of the sorted `x` with its order-statistic interval (see [`Quantile`]).
pub fn quantile(x: &[f64], p: f64) -> Quantile {
    let n = x.len();
    if n == 0 {
        return Quantile {
            p,
            value: f64::NAN,
            ci95: [None, None],
        };
    }
    let nf = n as f64;
    let rank = ((nf * p).ceil() as usize).clamp(1, n);
    let half = stats::mc::Z95 * (nf * p * (1.0 - p)).sqrt();
    let lo = (nf * p - half).floor();
    let hi = (nf * p + half).ceil() + 1.0;
    let at = |r: f64| (r >= 1.0 && r <= nf).then(|| x[r as usize - 1]);
    Quantile {
        p,
        value: x[rank - 1],
        ci95: [at(lo), at(hi)],
    }
}

/// `bins` equal bins over the range of the sorted `x`.
pub fn histogram(x: &[f64], bins: usize) -> Histogram {
    let (Some(&lo), Some(&hi)) = (x.first(), x.last()) else {
        return Histogram {
            edges: vec![],
            counts: vec![],
        };
    };
    let bins = bins.max(1);
    let width = if hi > lo {
        (hi - lo) / bins as f64
    } else {
        1.0
    };
    let edges = (0..=bins).map(|i| lo + width * i as f64).collect();
    let mut counts = vec![0; bins];
    for &v in x {
        let b = (((v - lo) / width) as usize).min(bins - 1);
        counts[b] += 1;
    }
    Histogram { edges, counts }
}

/// The static response of the Monte Carlo samples: the static model, its parameters' sources
/// and the crawl position of the static peak at the means.
struct Crawl<'a> {
    kernels: &'a dyn Kernels,
    sources: &'a [Source],
    center: usize,
}

/// Monte Carlo of the peak: the samples of [`super::monte_carlo`] (same sampler, seed, phases,
/// rejections), each sample's value history reduced to its refined peak and time, its static
/// peak by [`static_value`] and the DAF; the accepted values kept for the quantiles.
fn peak_monte_carlo(
    k: &dyn Kernels,
    crawl: Option<Crawl<'_>>,
    sc: &Scenario,
    grid: &Grid,
    options: McOptions,
) -> Result<PeakMc, AnalysisError> {
    let (p, rnd, _) = prepare(k, sc, grid)?;
    let harmonics = match &grid.road {
        Surface::RandomPhases { road, .. } => Some(road.harmonics()?),
        _ => None,
    };
    let sampler = Sampler::new(
        sc.random_dists(),
        sc.correlation_matrix()?,
        options.design,
        options.samples,
        options.seed,
    )?;
    let crawl_index = match &crawl {
        Some(c) => {
            let sp = c.kernels.plan();
            let index = |n: &str| sp.param_index(n).unwrap_or(0);
            Some((index("v"), index("L")))
        }
        None => None,
    };
    let n_out = if crawl.is_some() { 4 } else { 2 };
    let fixed = grid.road.profile();
    let (x, times) = (grid.x, &grid.times);
    let base = grid.request(&p);
    let (r, kept) = stats::mc::run_keeping(
        &sampler,
        n_out,
        || {
            (
                Workspace::default(),
                p.clone(),
                harmonics.clone(),
                vec![0.0; times.len()],
                StaticBuf::default(),
                Vec::new(),
            )
        },
        |(ws, q, phased, hist, sbuf, sq), i, theta, out| {
            super::methods::set_sample(q, &rnd, theta, phased.as_mut(), options.seed, i)?;
            check_requirements(k, q, x).map_err(|e| e.to_string())?;
            let road = phased.as_ref().or(fixed);
            let req = Request {
                params: q,
                ..base.with_road(road)
            };
            evaluate_into(k, &req, ws, hist).map_err(|e| e.to_string())?;
            let top = argmax_abs(hist);
            let (t, m, _) = refine_values(times, hist, top);
            out[0] = m;
            out[1] = t;
            if let (Some(c), Some(ix)) = (&crawl, crawl_index) {
                static_params(c.sources, q, sq);
                let s = static_value(c.kernels, sq, ix, x, grid.modes, c.center, sbuf)?;
                out[2] = s;
                out[3] = m / s;
            }
            Ok(())
        },
        None,
    )?;
    let values: Vec<(usize, [f64; 4])> = kept
        .iter()
        .map(|(i, o)| {
            let mut v = [f64::NAN; 4];
            v[..o.len()].copy_from_slice(o);
            (*i, v)
        })
        .collect();
    let stat = |c: usize| {
        let mut col: Vec<f64> = kept.iter().map(|(_, o)| o[c]).collect();
        mc_stat(&mut col, r.mean[c], r.mean_ci95[c], r.sd[c], r.sd_ci95[c])
    };
    Ok(PeakMc {
        samples: r.samples,
        accepted: r.accepted,
        rejected: r.rejected,
        peak: stat(0),
        time: stat(1),
        static_peak: (n_out == 4).then(|| stat(2)),
        daf: (n_out == 4).then(|| stat(3)),
        values,
    })
}

/// The first-order SD `sqrt(g_r' C g_r)` of a gradient over every parameter.
fn sd_of(gradient: &[f64], rnd: &[usize], cov: &DMatrix<f64>) -> f64 {
    let g: Vec<f64> = rnd.iter().map(|&i| gradient[i]).collect();
    stats::first_order(0.0, &g, cov).sd()
}

/// The first-order SD of the gap `|W|_a - |W|_b` between two peaks of one history,
/// `sqrt((g_a - g_b)' C (g_a - g_b))` over the random parameters `rnd` (indices into the
/// gradients) with covariance `cov`: the yardstick of the two-near-equal-peaks check
/// ([`GAP_SDS`]).
pub fn gap_sd(a: &PeakPoint, b: &PeakPoint, rnd: &[usize], cov: &DMatrix<f64>) -> f64 {
    let d: Vec<f64> = a
        .gradient
        .iter()
        .zip(&b.gradient)
        .map(|(x, y)| x - y)
        .collect();
    sd_of(&d, rnd, cov)
}

/// The peak block of a study of `k` over `grid` (see [`PeakReport`]): the peak at the means with
/// its gradient (refined), the static peak of `statik` (`None`: no DAF; `unavailable` says why),
/// first order, the envelope check, and Monte Carlo with `mc` (the study's options; `None`
/// skips it).
pub fn analyse(
    k: &dyn Kernels,
    statik: Result<StaticModel<'_>, String>,
    sc: &Scenario,
    grid: &Grid,
    mc: Option<McOptions>,
) -> Result<PeakReport, AnalysisError> {
    let (p, rnd, cov) = prepare(k, sc, grid)?;
    let plan = k.plan();
    let random_phases = matches!(grid.road, Surface::RandomPhases { .. });
    let order = if random_phases {
        Order::Value
    } else {
        Order::Gradient
    };
    let req = grid
        .request(&p)
        .with_order(order)
        .with_road(grid.road.profile());
    let hist = eval::evaluate(k, &req)?;
    let raw = peak_of(&hist)?;
    let at = refined(&hist, &raw.at);
    let rival = raw.rival.as_ref().map(|r| refined(&hist, r));
    // the static peak at the means, with its gradient in the run model's parameters
    let mut static_unavailable = None;
    let mut static_label = None;
    let mut static_at: Option<(PeakPoint, Vec<Source>, f64)> = None;
    let on_support = plan
        .param_index("L")
        .is_some_and(|il| grid.x <= 1e-9 * p[il] || grid.x >= p[il] * (1.0 - 1e-9));
    match &statik {
        Err(why) => static_unavailable = Some(why.clone()),
        Ok(_) if on_support => {
            static_unavailable = Some(format!(
                "x = {} m is a support: the static response is 0 there and the DAF undefined",
                grid.x
            ))
        }
        Ok(sm) => {
            let found = sm.sources(k).and_then(|src| {
                let mut q = Vec::new();
                static_params(&src, &p, &mut q);
                let s = static_peak(sm.kernels, &q, grid.x, grid.modes, Order::Gradient)?;
                let il = sm.kernels.plan().param_index("L").unwrap_or(0);
                let position = q[il] * s.at.index as f64 / (STATIC_POINTS - 1) as f64;
                // the gradient in the run model's parameters
                let mut g = vec![0.0; p.len()];
                for (j, s_) in src.iter().enumerate() {
                    if let Source::Run(i) = *s_ {
                        g[i] += s.at.gradient.get(j).copied().unwrap_or(0.0);
                    }
                }
                let mut pt = s.at.clone();
                pt.gradient = g;
                Ok((pt, src, position))
            });
            match found {
                Ok(f) => {
                    static_label = Some(sm.label.clone());
                    static_at = Some(f);
                }
                Err(e) => static_unavailable = Some(e.to_string()),
            }
        }
    }
    if let Some((s, _, _)) = &static_at {
        if s.magnitude.is_nan() || s.magnitude <= 0.0 {
            static_unavailable = Some(
                "the static response is 0 at this point (a support?): the DAF is undefined".into(),
            );
            static_at = None;
            static_label = None;
        }
    }
    let daf = match &static_at {
        Some((s, _, _)) => Some(Daf::new(&at, s)?),
        None => None,
    };
    let at_means = PeakAtMeans {
        peak: at.magnitude,
        value: at.value,
        time: at.time,
        grid_peak: raw.at.magnitude,
        grid_time: raw.at.time,
        static_peak: static_at.as_ref().map(|s| s.0.magnitude),
        static_position: static_at.as_ref().map(|s| s.2),
        daf: daf.as_ref().map(|d| d.value),
    };
    // the envelope check
    let n = hist.times.len();
    let at_window_edge = raw.at.index == 0 || raw.at.index + 1 == n;
    let (gap, gap_sd) = match &rival {
        Some(r) if !random_phases => (
            Some(at.magnitude - r.magnitude),
            Some(gap_sd(&at, r, &rnd, &cov)),
        ),
        Some(r) => (Some(at.magnitude - r.magnitude), None),
        None => (None, None),
    };
    let gap_in_sds = match (gap, gap_sd) {
        (Some(g), Some(s)) if s > 0.0 => Some(g / s),
        _ => None,
    };
    let two_near_equal_peaks = gap_in_sds.is_some_and(|r| r < GAP_SDS);
    let envelope = Envelope {
        rival_time: rival.as_ref().map(|r| r.time),
        rival_peak: rival.as_ref().map(|r| r.magnitude),
        gap,
        gap_sd,
        gap_in_sds,
        threshold: GAP_SDS,
        two_near_equal_peaks,
        at_window_edge,
        first_order_reliable: !(two_near_equal_peaks || at_window_edge || random_phases),
    };
    let (first_order, first_order_unavailable) = if random_phases {
        (
            None,
            Some(
                "over a road with random phases the peak is not a smooth function of the \
                 parameters at one road (Monte Carlo draws the phases too)"
                    .to_string(),
            ),
        )
    } else {
        let moments = |value: f64, g: &[f64]| MeanSd {
            mean: value,
            sd: sd_of(g, &rnd, &cov),
        };
        (
            Some(PeakFirstOrder {
                peak: moments(at.magnitude, &at.gradient),
                static_peak: static_at
                    .as_ref()
                    .map(|s| moments(s.0.magnitude, &s.0.gradient)),
                daf: daf.as_ref().map(|d| moments(d.value, &d.gradient)),
            }),
            None,
        )
    };
    let reliability = first_order
        .as_ref()
        .map(|fo| peak_reliability(k, &statik, static_at.is_some(), sc, grid, fo));
    let exit_time = match (plan.param_index("L"), plan.param_index("v")) {
        (Some(il), Some(iv)) if p[iv] > 0.0 => Some(p[il] / p[iv]),
        _ => None,
    };
    let window = [
        grid.times.iter().copied().fold(f64::INFINITY, f64::min),
        grid.times.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    ];
    let mc = match (mc, &statik) {
        (Some(o), sm) if o.samples > 0 => {
            let crawl = match (sm, &static_at) {
                (Ok(sm), Some((pt, src, _))) => Some(Crawl {
                    kernels: sm.kernels,
                    sources: src.as_slice(),
                    center: pt.index,
                }),
                _ => None,
            };
            Some(peak_monte_carlo(k, crawl, sc, grid, o)?)
        }
        _ => None,
    };
    Ok(PeakReport {
        window,
        exit_time,
        free_vibration: exit_time.is_some_and(|t| window[1] > t * (1.0 + 1e-9)),
        refinement: REFINEMENT,
        static_model: static_label,
        static_unavailable,
        at_means,
        first_order,
        first_order_unavailable,
        envelope,
        reliability,
        mc,
    })
}

/// The verdicts on the first-order SDs of `fo` ([`PeakReliability`]): the peak, and with a
/// static model (`with_static`) the static peak and the DAF, at each point of the check.
fn peak_reliability(
    k: &dyn Kernels,
    statik: &Result<StaticModel<'_>, String>,
    with_static: bool,
    sc: &Scenario,
    grid: &Grid,
    fo: &PeakFirstOrder,
) -> PeakReliability {
    let sm = statik.as_ref().ok().filter(|_| with_static);
    let sources = sm.map(|sm| sm.sources(k));
    let quantities = |q: &[f64], gradient: bool| {
        check_requirements(k, q, grid.x)
            .map_err(|e| format!("a point of the check violates the model: {e}"))?;
        let order = if gradient {
            Order::Gradient
        } else {
            Order::Value
        };
        let req = grid
            .request(q)
            .with_order(order)
            .with_road(grid.road.profile());
        let hist = eval::evaluate(k, &req).map_err(|e| e.to_string())?;
        let raw = peak_of(&hist).map_err(|e| e.to_string())?;
        let at = refined(&hist, &raw.at);
        let mut values = vec![at.magnitude];
        let mut grads = vec![at.gradient.clone()];
        if let (Some(sm), Some(src)) = (sm, &sources) {
            let src = src.as_ref().map_err(|e| e.to_string())?;
            let mut qs = Vec::new();
            static_params(src, q, &mut qs);
            let s = static_peak(sm.kernels, &qs, grid.x, grid.modes, order)
                .map_err(|e| e.to_string())?;
            let mut g = vec![0.0; q.len()];
            if gradient {
                for (j, s_) in src.iter().enumerate() {
                    if let Source::Run(i) = *s_ {
                        g[i] += s.at.gradient.get(j).copied().unwrap_or(0.0);
                    }
                }
            }
            let mut pt = s.at.clone();
            pt.gradient = if gradient { g } else { Vec::new() };
            let daf = Daf::new(&at, &pt).map_err(|e| e.to_string())?;
            values.extend([pt.magnitude, daf.value]);
            grads.extend([pt.gradient, daf.gradient]);
        }
        Ok((values, gradient.then_some(grads)))
    };
    let threshold = reliability::FLAG_THRESHOLD;
    match reliability::check_quantities(sc, &quantities) {
        Ok(check) => {
            let mut sd = vec![fo.peak.sd];
            if let (Some(s), Some(d)) = (fo.static_peak, fo.daf) {
                sd.extend([s.sd, d.sd]);
            }
            let est = Estimate {
                method: Method::FirstOrder,
                mean: vec![0.0; sd.len()],
                sd,
                sd_by_parameter: Vec::new(),
                parts: None,
                wall: std::time::Duration::ZERO,
            };
            let v = Verdicts::of(&est, &check, threshold, true);
            let at = |i: usize| {
                (i < v.indicator.len() && i < check.sd.len()).then(|| PeakVerdict {
                    check_sd: check.sd[i],
                    indicator: v.indicator[i],
                    flagged: v.flagged[i],
                })
            };
            PeakReliability {
                threshold,
                evaluations: Some(check.evaluations),
                unavailable: None,
                peak: at(0),
                static_peak: at(1),
                daf: at(2),
            }
        }
        Err(why) => PeakReliability {
            threshold,
            evaluations: None,
            unavailable: Some(why),
            peak: None,
            static_peak: None,
            daf: None,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Engine;

    fn history(values: &[f64]) -> History {
        History {
            times: (0..values.len()).map(|k| k as f64 * 0.1).collect(),
            order: Order::Value,
            n_out: 1,
            data: values.to_vec(),
        }
    }

    #[test]
    fn the_peak_is_the_largest_magnitude_and_the_rival_the_next_separate_one() {
        let p = peak_of(&history(&[0.0, -1.0, -3.0, -1.0, 0.5, 2.5, 2.0, 2.2, 0.0])).unwrap();
        assert_eq!((p.at.index, p.at.value, p.at.magnitude), (2, -3.0, 3.0));
        let r = p.rival.unwrap();
        assert_eq!((r.index, r.value), (5, 2.5));
        // one hump: no rival; a plateau next to the peak is not one either
        let p = peak_of(&history(&[0.0, 1.0, 2.0, 2.0, 1.0])).unwrap();
        assert_eq!(p.at.index, 2);
        assert!(p.rival.is_none());
        // the rival may lie before the peak, and the ends count
        let p = peak_of(&history(&[1.5, 1.0, 2.0])).unwrap();
        assert_eq!((p.at.index, p.rival.unwrap().index), (2, 0));
    }

    #[test]
    fn a_non_finite_response_or_no_times_is_an_error() {
        let e = peak_of(&history(&[0.0, f64::NAN])).unwrap_err();
        assert!(e.to_string().contains("t = 0.1 s"), "{e}");
        assert_eq!(peak_of(&history(&[])).unwrap_err(), AnalysisError::NoTimes);
    }

    #[test]
    fn the_gradient_of_the_magnitude_follows_the_sign_of_the_response() {
        // two parameters: rows [value, d/da, d/db]
        let hist = History {
            times: vec![0.0, 1.0, 2.0],
            order: Order::Gradient,
            n_out: 3,
            data: vec![0.0, 0.0, 0.0, -2.0, 1.0, -4.0, 1.0, 7.0, 7.0],
        };
        let p = peak_of(&hist).unwrap();
        assert_eq!(p.at.gradient, vec![-1.0, 4.0]);
    }

    #[test]
    fn the_static_peak_at_midspan_is_the_beam_formula_and_the_daf_at_a_crawl_is_one() {
        let k = Engine::from_source(
            include_str!("../../../model/smooth_road.vbi"),
            "smooth_road.vbi",
        )
        .unwrap();
        let plan = k.plan();
        let p = plan.means();
        let val = |n: &str| p[plan.param_index(n).unwrap()];
        let (l, e, i) = (val("L"), val("E"), val("I"));
        let weight = (val("m_s") + val("m_u")) * plan.constant("g").unwrap();
        let s = static_peak(&k, &p, l / 2.0, 50, Order::Gradient).unwrap();
        // P L^3 / (48 E I), downward; 50 modes truncate it by about 3e-6, the crawl adds
        // about CRAWL * alpha
        let exact = weight * l.powi(3) / (48.0 * e * i);
        assert!(
            (s.at.value + exact).abs() < 1e-4 * exact,
            "{} vs {exact}",
            s.at.value
        );
        assert!((s.at.time * val("v") * CRAWL - l / 2.0).abs() < l * 1e-3);
        // d|w|/dE = -|w|/E, and nothing from the speed
        let ie = plan.param_index("E").unwrap();
        let ge = s.at.gradient[ie];
        assert!((ge + exact / e).abs() < 1e-3 * exact / e, "{ge}");
        assert_eq!(s.at.gradient[plan.param_index("v").unwrap()], 0.0);
        let d = Daf::new(&s.at, &s.at).unwrap();
        assert_eq!(d.value, 1.0);
        assert!(d.gradient.iter().all(|g| g.abs() < 1e-12 * 1e3));
    }

    #[test]
    fn the_refined_peak_of_a_parabola_is_its_vertex_with_the_vertex_gradient() {
        // W = a (3 - (t - 0.37)^2) at a = 1, with dW/da: the grid's largest value is at 0.25
        let times = [0.0, 0.25, 0.5, 0.75];
        let w = |t: f64| 3.0 - (t - 0.37) * (t - 0.37);
        let hist = History {
            times: times.to_vec(),
            order: Order::Gradient,
            n_out: 2,
            data: times.iter().flat_map(|&t| [-w(t), -w(t)]).collect(),
        };
        let raw = peak_of(&hist).unwrap();
        assert_eq!(raw.at.index, 1);
        let r = refined(&hist, &raw.at);
        assert!(
            (r.time - 0.37).abs() < 1e-12 && (r.magnitude - 3.0).abs() < 1e-12,
            "{r:?}"
        );
        assert_eq!(r.value, -r.magnitude);
        // d max|W| / da = 3 (the gradient of |W| = -W is -dW/da)
        assert!((r.gradient[0] - 3.0).abs() < 1e-12, "{:?}", r.gradient);
        // at the end of the window the grid point stays
        let end = History {
            times: vec![0.0, 1.0],
            order: Order::Value,
            n_out: 1,
            data: vec![1.0, 2.0],
        };
        let p = peak_of(&end).unwrap();
        assert_eq!(refined(&end, &p.at), p.at);
    }

    #[test]
    fn quantiles_are_order_statistics_with_binomial_intervals() {
        let x: Vec<f64> = (1..=1000).map(f64::from).collect();
        let q = quantile(&x, 0.5);
        // n p = 500 +- 1.96 sqrt(250) = 30.99: ranks 469 and 532
        assert_eq!((q.value, q.ci95), (500.0, [Some(469.0), Some(532.0)]));
        // the 99% quantile of 100 samples: no sample bounds it from above
        let q = quantile(&x[..100], 0.99);
        assert_eq!(q.value, 99.0);
        assert_eq!(q.ci95[1], None);
        assert!(q.ci95[0].is_some());
        let h = histogram(&x, 7);
        assert_eq!(h.counts.iter().sum::<usize>(), 1000);
        assert_eq!(h.edges.len(), 8);
        assert_eq!((h.edges[0], h.edges[7]), (1.0, 1000.0));
    }

    #[test]
    fn the_daf_at_a_support_is_an_error() {
        let zero = PeakPoint {
            index: 0,
            time: 0.0,
            value: 0.0,
            magnitude: 0.0,
            gradient: vec![],
        };
        let e = Daf::new(&zero, &zero).unwrap_err();
        assert!(e.to_string().contains("support"), "{e}");
    }
}
