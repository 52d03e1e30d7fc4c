//! Time integration of coupled models ([`Coupled`]): the vehicle and the bridge's modes as one
//! linear system `X' = J(t, p) X + c(t, p)`, advanced by the trapezoidal rule with forward
//! sensitivities.
//!
//! - **Integrator**: the trapezoidal rule (implicit, A-stable, second order; on the bridge's
//!   modal equations it is Newmark's average acceleration) with steps no larger than
//!   `req.step` ([`DEFAULT_STEP`] by default) that land on every requested time. The system is
//!   affine in the state, so each step is one linear solve, done in O(modes) by eliminating
//!   each member's own block ([`step`]'s docs).
//! - **Start**: the bridge at rest, the vehicle in static equilibrium on the road at `t = 0`
//!   (rates of the road zero).
//! - **Sensitivities**: the exact derivatives of the discrete map (not of the continuous
//!   solution), first and second order, so they agree with finite differences of this
//!   integrator to the differences' own accuracy; every right-hand side reuses the step's
//!   factorisation.
//! - **Road harmonics** ([`harmonic_responses`]): the complex responses to unit harmonics
//!   `exp(i w u)`, from which any profile's response is a superposition
//!   (`response = smooth + Re sum_k a_k exp(-i phi_k) Z_k` for
//!   `r(u) = sum_k a_k cos(w_k u - phi_k)`).
//!
//! A discontinuity of the coefficients inside a step (say the vehicle leaving the span at
//! `t = L/v` when that is not a step's end) costs the rule its second order locally; the times
//! asked for are steps' ends, so asking for `L/v` among them keeps it.

mod linalg;
mod step;

#[cfg(test)]
mod double;
#[cfg(test)]
mod tests;

use std::sync::atomic::{AtomicUsize, Ordering};

use num_complex::Complex64;
use rayon::prelude::*;

use crate::eval::{Request, ResponseError};
use crate::lower::system::Coupled;

use step::{Columns, Reporting, Reuse, Work};

/// The default largest integration step (s) on a smooth road: the extrapolated trapezoidal
/// rule ([`INTEGRATOR`]) at this step computes the quarter car's midspan displacement at the
/// paper's parameters to a relative error of about `1e-5` (9.5e-6 of its peak, 10 modes over
/// 0-8 s; docs/vehicles.md, "The integration step"). On a rough road the default is [`ROUGH_STEP_FACTOR`]` / (w_max |du/dt|)` if smaller:
/// a fixed share of the period of the fastest road harmonic the wheel meets.
pub const DEFAULT_STEP: f64 = 1e-2;

/// On a rough road the default step is at most `ROUGH_STEP_FACTOR / (w_max |du/dt|)`, `w_max`
/// the profile's largest angular spatial frequency and `du/dt` the contact point's speed: for
/// the paper's road at 5 m/s (`w_max v = 94 rad/s`) a step of 3.2 ms.
pub const ROUGH_STEP_FACTOR: f64 = 0.3;

/// The integrator's name, for reports.
pub const INTEGRATOR: &str = "trapezoidal rule, extrapolated (steps h and h/2)";

/// How a run combines trapezoidal integrations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Scheme {
    /// One trapezoidal integration at the step: second order (the tests study it and check
    /// the discrete map's sensitivities on it; the entry points always extrapolate).
    #[cfg_attr(not(test), allow(dead_code))]
    Trapezoid,
    /// Richardson's extrapolation of the trapezoidal rule at `h` and `h/2`,
    /// `(4 y_{h/2} - y_h) / 3`: the `h^2` term of the rule's error cancels (the rule's error is
    /// an expansion in even powers of `h` where the solution is smooth), fourth order; its
    /// sensitivities are the same combination of the two runs' (each exact for its discrete
    /// map).
    Extrapolated,
}

/// Harmonics per chunk of [`harmonic_responses`] (each chunk one pass of the integration, the
/// chunks spread over threads; the results do not depend on it).
const HARMONIC_CHUNK: usize = 24;

/// Reusable buffers of [`evaluate_into`], so that repeated evaluations (Monte Carlo) do not
/// allocate.
#[derive(Default, Clone, Debug)]
pub(crate) struct OdeWorkspace {
    work: Work,
    /// The coarse run of [`Scheme::Extrapolated`].
    coarse: Vec<f64>,
    /// The outputs a restricted request wants ([`crate::eval::wrt_outputs`]).
    sel: Vec<usize>,
}

/// The largest step of a request, checked, after the times, the response and the modes.
fn checked_step(sys: &dyn Coupled, req: &Request<'_>) -> Result<f64, ResponseError> {
    if req.modes == 0 {
        return Err(ResponseError::NoModes);
    }
    for &t in req.times {
        if !t.is_finite() {
            return Err(ResponseError::BadTime(t));
        }
        if t < 0.0 {
            return Err(ResponseError::NegativeTime(t));
        }
    }
    let count = sys.system().responses.len();
    if req.response >= count {
        return Err(ResponseError::NoSuchResponse {
            index: req.response,
            count,
        });
    }
    let h = match req.step {
        Some(h) => h,
        None => default_step(sys, req),
    };
    if !(h.is_finite() && h > 0.0) {
        return Err(ResponseError::BadStep(h));
    }
    Ok(h)
}

/// [`DEFAULT_STEP`], or on a rough road [`ROUGH_STEP_FACTOR`]` / (w_max |du/dt|)` if smaller
/// (the contact point's speed at `t = 0`, the fastest of the road arguments).
pub(crate) fn default_step(sys: &dyn Coupled, req: &Request<'_>) -> f64 {
    let w_max = req
        .road
        .map_or(0.0, |r| r.w().iter().fold(0.0f64, |m, w| m.max(w.abs())));
    default_step_for(sys, req, w_max)
}

/// [`default_step`] for road harmonics up to `w_max` (rad/m; 0 for a smooth road).
fn default_step_for(sys: &dyn Coupled, req: &Request<'_>, w_max: f64) -> f64 {
    let plan = sys.system();
    if !(w_max > 0.0 && w_max.is_finite()) || plan.n_road_args == 0 {
        return DEFAULT_STEP;
    }
    let mut args = vec![0.0; 2 * plan.n_road_args];
    let m = crate::lower::plan::ModeContext {
        p: req.params,
        x: req.x,
        j: 1.0,
        road: req.road,
    };
    sys.road_args(crate::lower::plan::Order::Value, &m, 0.0, &mut args);
    let speed = args
        .chunks(2)
        .fold(0.0f64, |s, a| s.max(a.get(1).copied().unwrap_or(0.0).abs()));
    if speed > 0.0 && speed.is_finite() {
        DEFAULT_STEP.min(ROUGH_STEP_FACTOR / (w_max * speed))
    } else {
        DEFAULT_STEP
    }
}

/// The largest step `req` integrates with (its own, or the default for its road).
pub(crate) fn step_of(sys: &dyn Coupled, req: &Request<'_>) -> f64 {
    req.step.unwrap_or_else(|| default_step(sys, req))
}

/// The response `req.response` of a coupled model and the derivatives `req.order` asks for, at
/// every one of `req.times`, into `data` (`times.len() * order.n_outputs(params.len())`
/// entries, row by time in the request's order: value, gradient, Hessian lower triangle, the
/// layout of [`crate::History`]), on the road `req.road`. Integrated from `t = 0` (bridge at
/// rest, vehicle in static equilibrium) with steps no larger than `req.step` (default
/// [`DEFAULT_STEP`]) that land on every requested time; `req.progress` gets
/// `(steps done, total)`. Times in any order, each finite and non-negative. Reuses `ws`: no
/// allocation once it has the sizes.
pub(crate) fn evaluate_into(
    sys: &dyn Coupled,
    req: &Request<'_>,
    ws: &mut OdeWorkspace,
    data: &mut [f64],
) -> Result<(), ResponseError> {
    evaluate_scheme_into(sys, req, Scheme::Extrapolated, ws, data)
}

/// [`evaluate_into`] by one `scheme`.
pub(crate) fn evaluate_scheme_into(
    sys: &dyn Coupled,
    req: &Request<'_>,
    scheme: Scheme,
    ws: &mut OdeWorkspace,
    data: &mut [f64],
) -> Result<(), ResponseError> {
    let h = checked_step(sys, req)?;
    let n_out = req.order.n_outputs(req.params.len());
    let need = req.times.len() * n_out;
    assert!(
        data.len() >= need,
        "evaluate_into: a buffer of {} for {need} outputs",
        data.len()
    );
    let OdeWorkspace { work, coarse, sel } = ws;
    // a request restricted to some parameters integrates its wanted outputs only (each the
    // same arithmetic as in the full run: the same bits), the others 0
    let restricted = match req.wrt {
        Some(wrt) if req.order != crate::lower::plan::Order::Value => {
            crate::eval::wrt_outputs(req.params.len(), req.order, wrt, sel);
            data[..need].fill(0.0);
            true
        }
        _ => false,
    };
    let sel: &[usize] = sel;
    let columns = Columns::Derivatives {
        order: req.order,
        road: req.road,
        outputs: restricted.then_some(sel),
    };
    // the run's columns of request time `i` into its row of `data`
    let put = |data: &mut [f64], i: usize, out: &[f64]| {
        let row = &mut data[i * n_out..(i + 1) * n_out];
        if restricted {
            sel.iter().zip(out).for_each(|(&o, &v)| row[o] = v);
        } else {
            row.copy_from_slice(out);
        }
    };
    let nk = if restricted { sel.len() } else { n_out };
    // one trapezoidal run at step `h` into `sink`
    let mut run = |h: f64,
                   sink: &mut dyn FnMut(usize, &[f64]),
                   progress: Option<&dyn Fn(usize, usize)>,
                   reuse: Reuse| {
        step::integrate(
            sys,
            req,
            columns,
            h,
            work,
            Reporting { sink, progress },
            reuse,
        )
    };
    match scheme {
        Scheme::Trapezoid => run(
            h,
            &mut |i, out| put(data, i, out),
            req.progress.map(|p| p as &dyn Fn(usize, usize)),
            Reuse::Off,
        ),
        Scheme::Extrapolated if req.order == crate::lower::plan::Order::Value => {
            step::integrate_extrapolated_value(
                sys,
                req,
                req.road,
                h,
                work,
                Reporting {
                    sink: &mut |i, out| data[i * n_out..(i + 1) * n_out].copy_from_slice(out),
                    progress: req.progress.map(|p| p as &dyn Fn(usize, usize)),
                },
            )
        }
        Scheme::Extrapolated => {
            coarse.resize(req.times.len() * nk, 0.0);
            // the coarse run is a third of the steps: report both as one count
            let (first, second) = (
                |d: usize, n: usize| report(req, d, 3 * n),
                |d: usize, n: usize| report(req, n / 2 + d, 3 * n / 2),
            );
            run(
                h,
                &mut |i, out| coarse[i * nk..(i + 1) * nk].copy_from_slice(out),
                req.progress.map(|_| &first as &dyn Fn(usize, usize)),
                Reuse::Record,
            )?;
            run(
                h / 2.0,
                &mut |i, out| {
                    let row = &mut data[i * n_out..(i + 1) * n_out];
                    let c = &coarse[i * nk..(i + 1) * nk];
                    if restricted {
                        for ((&o, &fine), &c) in sel.iter().zip(out).zip(c) {
                            row[o] = (4.0 * fine - c) / 3.0;
                        }
                    } else {
                        for ((d, &fine), &c) in row.iter_mut().zip(out).zip(c) {
                            *d = (4.0 * fine - c) / 3.0;
                        }
                    }
                },
                req.progress.map(|_| &second as &dyn Fn(usize, usize)),
                Reuse::Replay,
            )
        }
    }
}

/// Passes `(done, total)` to the request's progress callback, if any.
fn report(req: &Request<'_>, done: usize, total: usize) {
    if let Some(p) = req.progress {
        p(done.min(total), total);
    }
}

/// For each angular spatial frequency `w[k]` (rad/m), the complex response `Z_k(t)` (response
/// `req.response`, at every one of `req.times` in the request's order, at `req.params`, value
/// only) to the unit profile `r(u) = exp(i w_k u)` (`rdot = i w_k du/dt exp(i w_k u)`), without
/// the model's constant forcing and from the static equilibrium on that profile. On a profile
/// `r(u) = sum_k a_k cos(w_k u - phi_k)` the response is the smooth road's plus
/// `Re sum_k a_k exp(-i phi_k) Z_k`. The harmonics are integrated in chunks spread over threads
/// (the results do not depend on the thread count); `req.progress` gets
/// `(steps done, total)` summed over the chunks, from the threads that did them.
pub(crate) fn harmonic_responses(
    sys: &dyn Coupled,
    req: &Request<'_>,
    w: &[f64],
) -> Result<Vec<Vec<Complex64>>, ResponseError> {
    if let Some(&bad) = w.iter().find(|v| !v.is_finite()) {
        return Err(ResponseError::NotFinite {
            name: "road harmonic frequency".into(),
            value: bad,
        });
    }
    // the default step resolves the fastest of these harmonics
    let w_max = w.iter().fold(0.0f64, |m, w| m.max(w.abs()));
    let h = checked_step(
        sys,
        &Request {
            step: Some(
                req.step
                    .unwrap_or_else(|| default_step_for(sys, req, w_max)),
            ),
            ..*req
        },
    )?;
    let n_times = req.times.len();
    let chunks: Vec<&[f64]> = w.chunks(HARMONIC_CHUNK).collect();
    let steps = {
        let mut sorted: Vec<usize> = (0..n_times).collect();
        sorted.sort_unstable_by(|&a, &b| req.times[a].total_cmp(&req.times[b]));
        step::count_steps(req.times, &sorted, h) + step::count_steps(req.times, &sorted, h / 2.0)
    };
    // each chunk: the coarse run and the fine one, extrapolated
    let total = steps * chunks.len();
    let done = AtomicUsize::new(0);
    let parts: Vec<Result<Vec<Vec<Complex64>>, ResponseError>> = chunks
        .par_iter()
        .map(|ws_chunk| {
            let mut work = Work::default();
            let mut z = [
                vec![vec![Complex64::new(0.0, 0.0); n_times]; ws_chunk.len()],
                vec![vec![Complex64::new(0.0, 0.0); n_times]; ws_chunk.len()],
            ];
            for (run, step_h) in [h, h / 2.0].into_iter().enumerate() {
                let zr = &mut z[run];
                let mut sink = |i: usize, out: &[f64]| {
                    for (k, zk) in zr.iter_mut().enumerate() {
                        zk[i] = Complex64::new(out[2 * k], out[2 * k + 1]);
                    }
                };
                // this run's steps reported so far, added to the count of all chunks
                let mine = AtomicUsize::new(0);
                let progress = |d: usize, _: usize| {
                    let delta = d.saturating_sub(mine.swap(d, Ordering::Relaxed));
                    let before = done.fetch_add(delta, Ordering::Relaxed);
                    let now = (before + delta).min(total);
                    if let Some(p) = req.progress {
                        if now * 100 / total > before * 100 / total || now == total {
                            p(now, total);
                        }
                    }
                };
                step::integrate(
                    sys,
                    req,
                    Columns::Harmonics { w: ws_chunk },
                    step_h,
                    &mut work,
                    Reporting {
                        sink: &mut sink,
                        progress: Some(&progress),
                    },
                    if run == 0 {
                        Reuse::Record
                    } else {
                        Reuse::Replay
                    },
                )?;
            }
            let [coarse, fine] = z;
            Ok(fine
                .into_iter()
                .zip(coarse)
                .map(|(f, c)| f.iter().zip(&c).map(|(f, c)| (4.0 * f - c) / 3.0).collect())
                .collect())
        })
        .collect();
    let mut out = Vec::with_capacity(w.len());
    for p in parts {
        out.extend(p?);
    }
    Ok(out)
}
