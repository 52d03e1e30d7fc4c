//! Response quantities beyond the displacement, derived by the engine from `W`: the velocity
//! `V = d(W, t)`, the acceleration `A = d(W, t, 2)` and the bending moment
//! `M = -E*I*d(W, x, 2)` (docs/model.md, "Response quantities").
//!
//! - against central finite differences of the displacement, in time (V, A) and in x (M), for
//!   the smooth moving force, the rough road (one fixed profile) and the quarter car (V, M);
//!   a coupled vehicle's A (a late sum: each mode's `q[j]''` holds the contact's sums) against
//!   differences of its V, and its gradient against differences in every parameter;
//! - the moment against E I times the curvature computed here from the displacement's modal
//!   coordinates (recovered from W at the N points of the discrete sine transform);
//! - the generated kernels (`model!(FILE, response = "A")`) against the run-time Engine, value,
//!   gradient and Hessian;
//! - `vbi run --quantity velocity|acceleration` end to end: first order and Monte Carlo.

use vbi::models::{quarter_car, rough_road, smooth_road, sprung_mass};
use vbi_core::road::{Profile, Psd, SynthesisOptions};
use vbi_core::{evaluate, Engine, History, Kernels, Order, Request};

mod generated {
    vbi_macros::model!("model/smooth_road.vbi", response = "A");
    vbi_macros::model!("model/rough_road.vbi", response = "M");
}

fn engine(src: &str, file: &str, response: &str) -> Engine {
    let e = Engine::from_source_response(src, file, Some(response))
        .unwrap_or_else(|e| panic!("{file} {response}: {e}"));
    assert!(
        e.is_compiled(),
        "{file} {response}: every slot function compiles"
    );
    e
}

fn profile() -> Profile {
    Profile::synthesize(&Psd::paper(), &SynthesisOptions::for_span(40.0, 7)).expect("road")
}

/// The value history of `k` at `(x, times)` (index `response` of a coupled model).
fn values(k: &dyn Kernels, p: &[f64], x: f64, times: &[f64], road: Option<&Profile>) -> Vec<f64> {
    let req = Request::new(p, x, times, 10).with_road(road);
    let req = match k.coupled() {
        // a fine step, so that the integrator's error stays below the differences'
        Some(_) => req.with_step(2e-3),
        None => req,
    };
    evaluate(k, &req).expect("evaluates").values()
}

/// The same for a coupled model's response by name.
fn coupled_values(k: &dyn Kernels, name: &str, p: &[f64], x: f64, times: &[f64]) -> Vec<f64> {
    coupled_values_at(k, name, p, x, times, 2e-3)
}

/// [`coupled_values`] with the integrator's step `h`.
fn coupled_values_at(
    k: &dyn Kernels,
    name: &str,
    p: &[f64],
    x: f64,
    times: &[f64],
    h: f64,
) -> Vec<f64> {
    let sys = k.coupled().expect("coupled");
    let r = sys
        .system()
        .responses
        .iter()
        .position(|n| n == name)
        .expect("response");
    let req = Request::new(p, x, times, 10).with_response(r).with_step(h);
    evaluate(k, &req).expect("evaluates").values()
}

/// The largest |a - b| relative to the largest |b|.
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    assert!(scale > 0.0, "not trivially zero");
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            assert!(p.is_finite() && q.is_finite());
            (p - q).abs()
        })
        .fold(0.0, f64::max)
        / scale
}

/// Times on the crossing and after it, away from the exit at L/v = 8 s (where `min(t, L/v)`
/// switches and a difference across it would not be one).
fn times() -> Vec<f64> {
    (1..60)
        .map(|k| 0.15 * f64::from(k))
        .filter(|t| (t - 8.0).abs() > 0.05)
        .collect()
}

/// `(d/dt, d2/dt2)` of `w` by central differences with step `h`: `w` is evaluated at `t - h`,
/// `t`, `t + h`.
fn time_differences(w: impl Fn(&[f64]) -> Vec<f64>, ts: &[f64], h: f64) -> (Vec<f64>, Vec<f64>) {
    let shifted = |d: f64| w(&ts.iter().map(|t| t + d).collect::<Vec<_>>());
    let (lo, mid, hi) = (shifted(-h), w(ts), shifted(h));
    let d1 = lo
        .iter()
        .zip(&hi)
        .map(|(a, b)| (b - a) / (2.0 * h))
        .collect();
    let d2 = lo
        .iter()
        .zip(&mid)
        .zip(&hi)
        .map(|((a, m), b)| (b - 2.0 * m + a) / (h * h))
        .collect();
    (d1, d2)
}

/// `d2/dt2` of `w` by Richardson's extrapolation of central second differences with steps
/// 2e-3 and 1e-3 s (error O(h^4)).
fn second_differences(w: impl Fn(&[f64]) -> Vec<f64>, ts: &[f64]) -> Vec<f64> {
    let (_, coarse) = time_differences(&w, ts, 2e-3);
    let (_, fine) = time_differences(&w, ts, 1e-3);
    fine.iter()
        .zip(&coarse)
        .map(|(a, b)| (4.0 * a - b) / 3.0)
        .collect()
}

fn param(k: &dyn Kernels, name: &str) -> usize {
    k.plan()
        .params
        .iter()
        .position(|p| p.name == name)
        .expect("parameter")
}

/// `-E I (W(x+h) - 2 W(x) + W(x-h)) / h^2` at every time.
fn moment_by_differences(w: impl Fn(f64) -> Vec<f64>, x: f64, h: f64, ei: f64) -> Vec<f64> {
    let (lo, mid, hi) = (w(x - h), w(x), w(x + h));
    lo.iter()
        .zip(&mid)
        .zip(&hi)
        .map(|((a, m), b)| -ei * (b - 2.0 * m + a) / (h * h))
        .collect()
}

/// `-E I d2W/dx2 = E I sum_j (j pi / L)^2 sin(j pi x / L) q_j(t)`, the modal coordinates `q_j`
/// recovered from `W` at the `n` points `x_i = i L / (n + 1)` (the discrete sine transform,
/// exact for an `n`-mode sum).
fn moment_from_modes(w: impl Fn(f64) -> Vec<f64>, x: f64, l: f64, n: u32, ei: f64) -> Vec<f64> {
    let m = f64::from(n + 1);
    let at: Vec<Vec<f64>> = (1..=n).map(|i| w(f64::from(i) * l / m)).collect();
    let nt = at[0].len();
    (0..nt)
        .map(|k| {
            (1..=n)
                .map(|j| {
                    let jf = f64::from(j);
                    let q: f64 = at
                        .iter()
                        .enumerate()
                        .map(|(i, wi)| {
                            (jf * std::f64::consts::PI * (i + 1) as f64 / m).sin() * wi[k]
                        })
                        .sum::<f64>()
                        * 2.0
                        / m;
                    let kj = jf * std::f64::consts::PI / l;
                    ei * kj * kj * (kj * x).sin() * q
                })
                .sum()
        })
        .collect()
}

/// V and A of a closed-form model against central differences of its displacement kernels.
fn closed_form_time_derivatives(w: &dyn Kernels, src: &str, file: &str, road: Option<&Profile>) {
    let p = w.plan().means();
    let ts = times();
    let x = 17.0;
    let v = values(&engine(src, file, "V"), &p, x, &ts, road);
    let a = values(&engine(src, file, "A"), &p, x, &ts, road);
    let wt = |t: &[f64]| values(w, &p, x, t, road);
    let (d1, _) = time_differences(wt, &ts, 1e-5);
    let d2 = second_differences(wt, &ts);
    let (ev, ea) = (rel_err(&v, &d1), rel_err(&a, &d2));
    eprintln!("{file}: V vs FD {ev:.2e}, A vs FD {ea:.2e}");
    assert!(ev < 1e-6, "{file}: velocity {ev:e}");
    assert!(ea < 1e-4, "{file}: acceleration {ea:e}");
}

/// M of a closed-form model against differences in x and the modal curvature sum.
fn closed_form_moment(w: &dyn Kernels, src: &str, file: &str, road: Option<&Profile>) {
    let p = w.plan().means();
    let ts = times();
    let ei = p[param(w, "E")] * p[param(w, "I")];
    let l = p[param(w, "L")];
    let x = 17.0;
    let m = values(&engine(src, file, "M"), &p, x, &ts, road);
    let wx = |x: f64| values(w, &p, x, &ts, road);
    let fd = moment_by_differences(wx, x, 1e-2, ei);
    let modal = moment_from_modes(wx, x, l, 10, ei);
    let (ef, em) = (rel_err(&m, &fd), rel_err(&m, &modal));
    eprintln!("{file}: M vs FD in x {ef:.2e}, M vs modal curvature {em:.2e}");
    assert!(ef < 1e-4, "{file}: moment vs differences {ef:e}");
    assert!(em < 1e-9, "{file}: moment vs modal curvature {em:e}");
}

#[test]
fn smooth_road_velocity_and_acceleration_are_the_time_derivatives_of_w() {
    closed_form_time_derivatives(
        &smooth_road::MODEL,
        smooth_road::SOURCE,
        "model/smooth_road.vbi",
        None,
    );
}

#[test]
fn rough_road_velocity_and_acceleration_are_the_time_derivatives_of_w() {
    let road = profile();
    closed_form_time_derivatives(
        &rough_road::MODEL,
        rough_road::SOURCE,
        "model/rough_road.vbi",
        Some(&road),
    );
}

#[test]
fn smooth_and_rough_road_moments_are_minus_ei_times_the_curvature() {
    closed_form_moment(
        &smooth_road::MODEL,
        smooth_road::SOURCE,
        "model/smooth_road.vbi",
        None,
    );
    let road = profile();
    closed_form_moment(
        &rough_road::MODEL,
        rough_road::SOURCE,
        "model/rough_road.vbi",
        Some(&road),
    );
}

#[test]
fn quarter_car_velocity_and_moment_are_derived_from_w() {
    // the generated kernels hold W and F_c; a derived response joins the system where chosen
    assert_eq!(
        quarter_car::MODEL
            .coupled()
            .map(|s| s.system().responses.len()),
        Some(2)
    );
    let (ev, ek) = (
        engine(quarter_car::SOURCE, "model/quarter_car.vbi", "V"),
        engine(quarter_car::SOURCE, "model/quarter_car.vbi", "M"),
    );
    let k = &quarter_car::MODEL;
    let p = k.plan().means();
    let ts: Vec<f64> = (1..40).map(|i| 0.2 * f64::from(i)).collect();
    let x = 17.0;
    let v = coupled_values(&ev, "V", &p, x, &ts);
    let (d1, _) = time_differences(|t| coupled_values(k, "W", &p, x, t), &ts, 1e-4);
    let ev = rel_err(&v, &d1);
    let ei = p[param(k, "E")] * p[param(k, "I")];
    let m = coupled_values(&ek, "M", &p, x, &ts);
    let wx = |x: f64| coupled_values(k, "W", &p, x, &ts);
    let fd = moment_by_differences(wx, x, 1e-2, ei);
    let modal = moment_from_modes(wx, x, p[param(k, "L")], 10, ei);
    let (ef, em) = (rel_err(&m, &fd), rel_err(&m, &modal));
    eprintln!("quarter car: V vs FD {ev:.2e}, M vs FD in x {ef:.2e}, M vs modal {em:.2e}");
    // the integrator's states q' are consistent with the differences of its q to its order
    assert!(ev < 1e-3, "velocity {ev:e}");
    assert!(ef < 1e-4, "moment vs differences {ef:e}");
    assert!(em < 1e-9, "moment vs modal curvature {em:e}");
}

#[test]
fn coupled_vehicles_acceleration_is_the_time_derivative_of_their_velocity() {
    let ts: Vec<f64> = (1..40).map(|i| 0.2 * f64::from(i)).collect();
    let x = 17.0;
    for (src, file) in [
        (quarter_car::SOURCE, "model/quarter_car.vbi"),
        (sprung_mass::SOURCE, "model/sprung_mass.vbi"),
    ] {
        let (ev, ea) = (engine(src, file, "V"), engine(src, file, "A"));
        let late = &ea.coupled().expect("coupled").system().late_sums;
        assert_eq!(late.len(), 1, "{file}: A's sum is late");
        let p = ea.plan().means();
        // the integrator's rates against the differences of its states: the two agree to the
        // integrator's error, which the tyre's 100 Hz makes large at the default-like 2e-3 s
        let error = |h: f64| {
            let a = coupled_values_at(&ea, "A", &p, x, &ts, h);
            let v = |t: &[f64]| coupled_values_at(&ev, "V", &p, x, t, h);
            let (d1, _) = time_differences(v, &ts, 1e-4);
            (rel_err(&a, &d1), a)
        };
        let ((coarse, _), (e, a)) = (error(2e-3), error(5e-4));
        let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        eprintln!(
            "{file}: A vs FD of V {coarse:.2e} (step 2e-3 s), {e:.2e} (5e-4 s); largest |A| \
             {scale:.3e} m/s^2"
        );
        assert!(e < 1e-4, "{file}: acceleration {e:e}");
        // and against the second differences of W (Richardson's, O(h^4)) at the fine step
        let wt = |t: &[f64]| coupled_values_at(&ev, "W", &p, x, t, 5e-4);
        let e2 = rel_err(&a, &second_differences(wt, &ts));
        eprintln!("{file}: A vs second differences of W {e2:.2e}");
        assert!(e2 < 1e-4, "{file}: acceleration vs W's differences {e2:e}");
        assert!(
            e < coarse / 10.0 || coarse < 1e-5,
            "{file}: {coarse:e} -> {e:e}"
        );
        assert!(scale > 1e-4 && scale < 1.0, "{file}: |A| {scale:e}");

        // the gradient of the late sum (the product rule through the contact's sums) against
        // central differences in every parameter
        let sys = ea.coupled().expect("coupled").system();
        let r = sys.responses.iter().position(|n| n == "A").expect("A");
        let req = Request::new(&p, x, &ts, 10)
            .with_response(r)
            .with_step(2e-3)
            .with_order(Order::Gradient);
        let h = evaluate(&ea, &req).expect("gradient");
        for (i, par) in ea.plan().params.iter().enumerate() {
            let step = 1e-4 * p[i].abs().max(1e-3);
            let at = |d: f64| {
                let mut q = p.clone();
                q[i] += d;
                coupled_values(&ea, "A", &q, x, &ts)
            };
            let (hi, lo) = (at(step), at(-step));
            let fd: Vec<f64> = hi
                .iter()
                .zip(&lo)
                .map(|(a, b)| (a - b) / (2.0 * step) * p[i].abs().max(1e-3))
                .collect();
            let g: Vec<f64> = (0..ts.len())
                .map(|k| h.row(k)[1 + i] * p[i].abs().max(1e-3))
                .collect();
            // relative to the larger of the derivative and 1e-3 of A (a parameter A hardly
            // depends on, C_t, leaves differences of rounding size)
            let big = fd.iter().fold(1e-3 * scale, |m, v| m.max(v.abs()));
            let e = g
                .iter()
                .zip(&fd)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                / big;
            eprintln!("  dA/d{}: {e:.1e}", par.name);
            assert!(e < 1e-4, "{file}: dA/d{} vs differences {e:e}", par.name);
        }
    }
}

/// The worst relative difference over every output of two histories.
fn worst(a: &History, b: &History) -> f64 {
    rel_err(&a.data, &b.data)
}

#[test]
fn generated_kernels_of_a_derived_response_match_the_engine() {
    let ts = times();
    let road = profile();
    let cases: [(&dyn Kernels, Engine, Option<&Profile>); 2] = [
        (
            &generated::smooth_road_a::MODEL,
            engine(smooth_road::SOURCE, "model/smooth_road.vbi", "A"),
            None,
        ),
        (
            &generated::rough_road_m::MODEL,
            engine(rough_road::SOURCE, "model/rough_road.vbi", "M"),
            Some(&road),
        ),
    ];
    for (gen, eng, road) in &cases {
        assert_eq!(gen.response(), eng.response());
        assert!(gen.response().is_some());
        let p = gen.plan().means();
        for order in Order::ALL {
            let req = Request::new(&p, 13.0, &ts, 10)
                .with_road(*road)
                .with_order(order);
            let a = evaluate(*gen, &req).expect("generated");
            let b = evaluate(eng, &req).expect("engine");
            let w = worst(&a, &b);
            eprintln!(
                "{:?} {order:?}: generated vs engine {w:.2e}",
                gen.response()
            );
            assert!(w <= 1e-12, "{order:?}: {w:e}");
        }
    }
}

fn run(args: &[&str]) -> vbi::cli::run::RunReport {
    let cli = vbi::cli::parse(args.iter().copied()).expect("parses");
    let vbi::cli::Command::Run(a) = cli.command else {
        panic!("not a run")
    };
    vbi::cli::run::compute(&a, false).expect("runs")
}

#[test]
fn vbi_run_quantity_velocity_and_acceleration_end_to_end() {
    let ts = "1.6,2.8,3.6,4.4";
    for (q, resp, unit) in [
        ("velocity", "V", " [m/s]"),
        ("acceleration", "A", " [m/s^2]"),
    ] {
        let r = run(&[
            "vbi",
            "run",
            "--quantity",
            q,
            "--times",
            ts,
            "--samples",
            "4000",
            "--no-timings",
        ]);
        assert_eq!(r.quantity(), resp);
        assert_eq!(r.unit_suffix(), unit);
        // first order's mean is the derived response at the means
        let e = engine(smooth_road::SOURCE, "model/smooth_road.vbi", resp);
        let p = e.plan().means();
        let at_means = values(&e, &p, 20.0, &r.times, None);
        let e_means = rel_err(&r.first.mean, &at_means);
        eprintln!("{q}: first-order mean vs the engine at the means {e_means:.2e}");
        assert!(e_means < 1e-12, "{q}: {e_means:e}");
        // and Monte Carlo agrees with the Taylor moments (the mean's bias is second order)
        let mc = r.mc.as_ref().expect("monte carlo");
        let second = r.second.as_ref().expect("second order");
        let scale = r.first.mean.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        for (i, t) in r.times.iter().enumerate() {
            let (m2, mm) = (second.mean[i], mc.estimate.mean[i]);
            let (s1, sm) = (r.first.sd[i], mc.estimate.sd[i]);
            eprintln!("{q} t={t}: mean 2nd {m2:.4e} / MC {mm:.4e}, SD 1st {s1:.4e} / MC {sm:.4e}");
            // within a quarter of an SD (the acceleration's mean is small beside its SD)
            assert!(
                (m2 - mm).abs() < 3.0 * mc.mean_ci95[i] + 0.25 * sm,
                "{q} mean at {t}"
            );
            assert!(scale > 0.0);
            // first order is only that for a response this nonlinear in the frequencies (the
            // velocity at 4.4 s: 4.9e-4 against 3.3e-4; the reliability verdict flags such)
            assert!(sm > 0.0 && s1 > 0.5 * sm && s1 < 2.0 * sm, "{q} SD at {t}");
        }
    }
}

#[test]
fn vbi_run_quantity_on_the_coupled_vehicles_reports_velocity_and_acceleration() {
    for (vehicle, quantity, name, unit) in [
        ("quarter-car", "velocity", "V", " [m/s]"),
        ("quarter-car", "acceleration", "A", " [m/s^2]"),
        ("sprung-mass", "acceleration", "A", " [m/s^2]"),
    ] {
        let r = run(&[
            "vbi",
            "run",
            "--vehicle",
            vehicle,
            "--quantity",
            quantity,
            "--times",
            "2,4",
            "--samples",
            "50",
            "--no-timings",
        ]);
        assert_eq!(r.quantity(), name);
        assert_eq!(r.unit_suffix(), unit);
        assert!(r.first.mean.iter().all(|v| v.is_finite() && *v != 0.0));
        assert!(r.first.sd.iter().all(|v| v.is_finite() && *v > 0.0));
    }
}
