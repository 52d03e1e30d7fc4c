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

use super::AnalysisError;
use crate::eval::{self, History, Request};
use crate::lower::plan::{Kernels, Order};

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
