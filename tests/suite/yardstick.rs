//! The benches' hand-written yardstick (`benches/yardstick/mod.rs`) against the generated
//! smooth-road kernels: value and gradient histories to 1e-12 (relative to each history's
//! largest magnitude), on and after the span, on grids whose exit time is and is not a grid
//! point, and its Monte Carlo against the library's on the same samples.

// the benches' module under its own name, inside this file's module of the same name
#[allow(clippy::module_inception)]
#[path = "../../benches/yardstick/mod.rs"]
mod yardstick;

use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::{
    first_order, monte_carlo, second_order, Grid, McOptions, Scenario, Surface,
};
use vbi_core::stats::{Design, Sampler};
use vbi_core::{evaluate, Kernels, Order, Request};
use vbi_test_utils::norm_rel;

/// The paper's five random parameters, by their place in the model's parameter list.
const RANDOM: [usize; 5] = [1, 3, 4, 5, 6];

fn times(dt: f64, n: usize) -> Vec<f64> {
    (0..n).map(|k| k as f64 * dt).collect()
}

/// Parameter points: the means and two others (different span, speed, damping and masses).
fn points() -> Vec<Vec<f64>> {
    let means = MODEL.plan().means();
    let mut a = means.clone();
    a[0] = 31.0; // L
    a[2] = 0.02; // zeta
    a[7] = 7.5; // v
    a[5] = 2100.0;
    let mut b = means.clone();
    b[1] = 0.11;
    b[3] = 3.9e10;
    b[4] = 4700.0;
    b[6] = 0.0;
    vec![means, a, b]
}

/// (x, dt, time points, modes): midspan on the paper's grid (the exit at a grid point), a
/// quarter point on a grid whose exit falls between points and that runs past it, many modes.
const CASES: [(f64, f64, usize, u32); 3] = [
    (20.0, 0.01, 801, 10),
    (9.3, 0.013, 900, 7),
    (13.0, 0.02, 500, 60),
];

#[test]
fn the_yardstick_value_history_matches_the_generated_kernels() {
    for p in points() {
        for (x, dt, n, modes) in CASES {
            let x = x.min(p[0]);
            let t = times(dt, n);
            let generated = evaluate(&MODEL, &Request::new(&p, x, &t, modes)).expect("evaluates");
            let mut w = vec![0.0; n];
            yardstick::history(&yardstick::Params::from_slice(&p), x, dt, modes, &mut w);
            let err = norm_rel(&w, &generated.values());
            assert!(err <= 1e-12, "value at {p:?}, x = {x}, dt = {dt}: {err:e}");
            // the history leaves the span within the grid and is not trivially small
            assert!(generated.values().iter().any(|v| v.abs() > 1e-5));
        }
    }
}

#[test]
fn the_yardstick_gradient_matches_the_generated_kernels() {
    for p in points() {
        for (x, dt, n, modes) in CASES {
            let x = x.min(p[0]);
            let t = times(dt, n);
            let req = Request::new(&p, x, &t, modes).with_order(Order::Gradient);
            let generated = evaluate(&MODEL, &req).expect("evaluates");
            let mut out = vec![0.0; n * yardstick::N_GRAD];
            let mut scratch = Vec::new();
            let ys = yardstick::Params::from_slice(&p);
            yardstick::history_grad(&ys, x, dt, modes, &mut scratch, &mut out);
            // the value, then each derivative's history
            for (k, column) in std::iter::once(0).chain(RANDOM.map(|i| 1 + i)).enumerate() {
                let theirs: Vec<f64> = (0..n).map(|ti| generated.row(ti)[column]).collect();
                let ours: Vec<f64> = out.chunks_exact(yardstick::N_GRAD).map(|r| r[k]).collect();
                let err = norm_rel(&ours, &theirs);
                assert!(
                    err <= 1e-12,
                    "output {column} at {p:?}, x = {x}, dt = {dt}: {err:e}"
                );
                assert!(theirs.iter().any(|v| *v != 0.0), "output {column} is zero");
            }
        }
    }
}

#[test]
fn the_yardstick_monte_carlo_matches_the_library_on_the_same_samples() {
    let mut sc = Scenario::from_plan(MODEL.plan());
    sc.set_random(&["I", "E", "rho", "m_s", "m_u"])
        .expect("known");
    sc.set_cov_all(0.05).expect("valid");
    let grid = Grid {
        x: 20.0,
        times: Grid::uniform_times(8.0, 0.01).expect("grid"),
        modes: 10,
        road: Surface::Smooth,
        response: 0,
        step: None,
    };
    let samples = 300;
    let options = McOptions {
        samples,
        seed: 7,
        design: Design::Plain,
    };
    let lib = monte_carlo(&MODEL, &sc, &grid, options, None).expect("runs");
    let sampler = Sampler::new(sc.random_dists(), None, Design::Plain, samples, 7).expect("valid");
    let draw = |i: usize, out: &mut [f64]| sampler.sample(i, out);
    let base = yardstick::Params::from_slice(&MODEL.plan().means());
    let n_t = grid.times.len();
    let ys = yardstick::monte_carlo(&base, &draw, samples, 20.0, 0.01, n_t, 10, 2);
    assert_eq!(ys.count as usize, lib.accepted);
    assert!(norm_rel(&ys.mean, &lib.estimate.mean) <= 1e-12);
    // the SD from a different order of summation: to 1e-9 of its largest value
    let sd = ys.sd();
    assert!(norm_rel(&sd, &lib.estimate.sd) <= 1e-9);
    assert!(lib.estimate.sd.iter().any(|s| *s > 1e-5));
}

/// The generated kernels' value on these grids goes by the lean value-only path: it is the exact
/// path's to rounding (1e-12 of the history's largest magnitude), at every parameter point and
/// grid above, and on a grid that starts before the vehicle enters.
#[test]
fn the_lean_value_path_is_the_exact_one_to_rounding() {
    // what routes a value history on a uniform grid to the lean path
    assert!(MODEL.outer_time_free(Order::Value) && !MODEL.outer_time_free(Order::Gradient));
    let mut cases: Vec<(f64, Vec<f64>, u32)> = CASES
        .iter()
        .map(|&(x, dt, n, modes)| (x, times(dt, n), modes))
        .collect();
    cases.push((20.0, (0..500).map(|k| -1.0 + k as f64 * 0.02).collect(), 12));
    for p in points() {
        for (x, t, modes) in &cases {
            let req = Request::new(&p, *x, t, *modes);
            let lean = evaluate(&MODEL, &req).expect("evaluates");
            let exact = vbi_core::oracle::evaluate_exact(&MODEL, &req).expect("evaluates");
            let e = norm_rel(&lean.data, &exact.data);
            assert!(e < 1e-12, "x = {x}, {modes} modes: {e:e}");
        }
    }
}

/// The generated kernels' gradient and Hessian histories restricted to the paper's five random
/// parameters (`Request::with_wrt`: their outputs do not read the time, so one linear map of
/// the integrals per mode, and only the integrals it reads) are the exact path's full
/// histories to rounding, output by output (1e-12 of each output's largest magnitude), and
/// the other entries are 0.
#[test]
fn the_restricted_derivative_histories_are_the_exact_ones_to_rounding() {
    let n = MODEL.plan().n_params();
    for o in 0..Order::Hessian.n_outputs(n) {
        let name = vbi_core::output_name(MODEL.plan(), o);
        let by_l_or_v = name.contains("dL") || name.contains("dv");
        assert_eq!(MODEL.output_time_free(o), !by_l_or_v, "{name}");
    }
    for p in points() {
        for (x, dt, n_t, modes) in CASES {
            let x = x.min(p[0]);
            let t = times(dt, n_t);
            for order in [Order::Gradient, Order::Hessian] {
                let req = Request::new(&p, x, &t, modes).with_order(order);
                let full = vbi_core::oracle::evaluate_exact(&MODEL, &req).expect("evaluates");
                let got = evaluate(&MODEL, &req.with_wrt(&RANDOM)).expect("evaluates");
                let n_out = full.n_out;
                for m in 0..n_out {
                    let col = |d: &[f64]| -> Vec<f64> {
                        d.iter().skip(m).step_by(n_out).copied().collect()
                    };
                    let (w, g) = (col(&full.data), col(&got.data));
                    let name = vbi_core::output_name(MODEL.plan(), m);
                    let wanted =
                        !(name.contains("dL") || name.contains("dv") || name.contains("dzeta"));
                    if !wanted {
                        assert!(g.iter().all(|&v| v == 0.0), "{name} not wanted");
                        continue;
                    }
                    let scale = w.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    let worst = w
                        .iter()
                        .zip(&g)
                        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
                    assert!(
                        worst <= 1e-12 * scale,
                        "{order:?} {name} at x = {x}, dt = {dt}: {worst:e} of {scale:e}"
                    );
                }
            }
        }
    }
}

/// First and second order, which ask for the random parameters' derivatives only, give the
/// moments of the full exact histories to rounding (1e-12 of each estimate's largest value;
/// printed: the largest differences relative to it), on the paper's case.
#[test]
fn first_and_second_order_are_the_full_histories_moments_to_rounding() {
    let mut sc = Scenario::from_plan(MODEL.plan());
    sc.set_random(&["I", "E", "rho", "m_s", "m_u"])
        .expect("known parameters");
    sc.set_cov_all(0.05).expect("valid COV");
    assert_eq!(sc.random_indices(), RANDOM);
    let grid = Grid {
        x: 20.0,
        times: Grid::uniform_times(8.0, 0.01).expect("grid"),
        modes: 10,
        road: Surface::Smooth,
        response: 0,
        step: None,
    };
    let p = sc.means();
    let n = p.len();
    let cov = sc.covariance().expect("valid");
    for order in [Order::Gradient, Order::Hessian] {
        let est = match order {
            Order::Gradient => first_order(&MODEL, &sc, &grid),
            _ => second_order(&MODEL, &sc, &grid),
        }
        .expect("runs");
        let req = Request::new(&p, grid.x, &grid.times, grid.modes).with_order(order);
        let full = vbi_core::oracle::evaluate_exact(&MODEL, &req).expect("evaluates");
        let mut h = cov.clone();
        let (mut mean, mut sd) = (Vec::new(), Vec::new());
        for ti in 0..grid.times.len() {
            let row = full.row(ti);
            let g: Vec<f64> = RANDOM.iter().map(|&i| row[1 + i]).collect();
            let m = if order == Order::Gradient {
                vbi_core::stats::first_order(row[0], &g, &cov)
            } else {
                for (a, &ia) in RANDOM.iter().enumerate() {
                    for (b, &ib) in RANDOM.iter().enumerate() {
                        h[(a, b)] = row[1 + n + vbi_core::symbolic::build::hess_index(ia, ib)];
                    }
                }
                vbi_core::stats::second_order(row[0], &g, &h, &cov)
            };
            mean.push(m.mean);
            sd.push(m.sd());
        }
        let (dm, ds) = (norm_rel(&est.mean, &mean), norm_rel(&est.sd, &sd));
        eprintln!("{order:?}: mean {dm:.2e}, sd {ds:.2e}");
        assert!(
            dm <= 1e-12 && ds <= 1e-12,
            "{order:?}: mean {dm:e}, sd {ds:e}"
        );
        assert!(sd.iter().any(|s| *s > 1e-5));
    }
}
