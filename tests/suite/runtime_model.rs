//! `vbi run --model FILE`'s path: the run-time [`Engine`] runs its slot functions compiled to
//! register bytecode. Here they are held against the generated kernels (`vbi::models`, the
//! compiled path) for the smooth road, the rough road and the coupled quarter car: every output
//! of value, gradient and Hessian histories and of Monte Carlo within 1e-12; and, function by
//! function at random points, against the engine's node-by-node walk of the same DAG
//! ([`Engine::interpreted`], which shares no code with the bytecode).

use vbi::models::{quarter_car, rough_road, smooth_road, sprung_mass};
use vbi_core::analysis::{monte_carlo, Grid, McOptions, RandomRoad, Scenario, Surface};
use vbi_core::road::{Profile, Psd, SynthesisOptions};
use vbi_core::stats::Design;
use vbi_core::{
    evaluate, Coupled, Engine, History, Kernels, ModeContext, Order, Plan, Request, SystemFn,
};

/// The agreement asked of the run-time path.
const TOL: f64 = 1e-12;

fn engine(src: &str, file: &str) -> Engine {
    let e = Engine::from_source(src, file).unwrap_or_else(|e| panic!("{e}"));
    assert!(e.is_compiled(), "{file}: every slot function compiles");
    e
}

fn smooth() -> Engine {
    engine(smooth_road::SOURCE, "model/smooth_road.vbi")
}

fn rough() -> Engine {
    engine(rough_road::SOURCE, "model/rough_road.vbi")
}

fn car() -> Engine {
    engine(quarter_car::SOURCE, "model/quarter_car.vbi")
}

fn profile(seed: u64) -> Profile {
    Profile::synthesize(&Psd::paper(), &SynthesisOptions::for_span(40.0, seed)).expect("road")
}

/// The largest difference of two histories, output by output, relative to the largest |value|
/// of that output over the times (so that zero crossings do not blow it up).
fn worst_by_output(a: &History, b: &History) -> f64 {
    assert_eq!((a.n_out, a.times.len()), (b.n_out, b.times.len()));
    let n = a.n_out;
    (0..n)
        .map(|m| {
            let col =
                |h: &History| -> Vec<f64> { h.data.iter().skip(m).step_by(n).copied().collect() };
            let (x, y) = (col(a), col(b));
            let scale = y.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            let err = x.iter().zip(&y).fold(0.0f64, |e, (p, q)| {
                assert!(p.is_finite() && q.is_finite(), "output {m}: {p} vs {q}");
                e.max((p - q).abs())
            });
            if scale == 0.0 {
                err
            } else {
                err / scale
            }
        })
        .fold(0.0, f64::max)
}

/// Every order's history of `runtime` against `compiled` for one request.
fn histories_agree(compiled: &dyn Kernels, runtime: &Engine, req: Request<'_>, what: &str) {
    for order in Order::ALL {
        let req = req.with_order(order);
        let a = evaluate(runtime, &req).unwrap_or_else(|e| panic!("{what}: {e}"));
        let b = evaluate(compiled, &req).unwrap_or_else(|e| panic!("{what}: {e}"));
        let w = worst_by_output(&a, &b);
        eprintln!("{what}, {order:?}: worst difference {w:.2e}");
        assert!(w <= TOL, "{what}, {order:?}: {w:e}");
        assert!(
            b.data.iter().any(|v| *v != 0.0),
            "{what}: not trivially zero"
        );
    }
}

fn midspan_times() -> Vec<f64> {
    (0..=800).map(|k| f64::from(k) * 0.01).collect()
}

#[test]
fn smooth_road_histories_equal_the_generated_ones() {
    let e = smooth();
    assert_eq!(e.plan(), smooth_road::MODEL.plan());
    let times = midspan_times();
    let p = smooth_road::Params::default().to_array();
    histories_agree(
        &smooth_road::MODEL,
        &e,
        Request::new(&p, 20.0, &times, 10),
        "smooth road, midspan",
    );
    // elsewhere on the span, other parameters, more modes
    let q: Vec<f64> = p.iter().map(|v| v * 1.07).collect();
    histories_agree(
        &smooth_road::MODEL,
        &e,
        Request::new(&q, 7.5, &times[..400], 25),
        "smooth road, x = 7.5",
    );
}

/// The run-time engine says for every output what the generated kernels say (whether it reads
/// the time), and its restricted derivative histories (`with_wrt`, the paper's random
/// parameters) agree with theirs and with its own full ones.
#[test]
fn restricted_histories_equal_the_generated_ones() {
    let wrt = [1, 3, 4, 5, 6];
    let times = midspan_times();
    for (e, compiled) in [
        (smooth(), &smooth_road::MODEL as &dyn Kernels),
        (rough(), &rough_road::MODEL as &dyn Kernels),
    ] {
        let name = compiled.plan().name.to_string();
        let n_out = compiled.plan().n_outputs(Order::Hessian);
        for o in 0..=n_out {
            assert_eq!(
                e.output_time_free(o),
                compiled.output_time_free(o),
                "{name}: output_time_free({o})"
            );
            assert_eq!(
                e.interpreted().output_time_free(o),
                e.output_time_free(o),
                "{name}: interpreted output_time_free({o})"
            );
        }
        assert!(
            !compiled.output_time_free(n_out),
            "{name}: past the outputs"
        );
        let p = compiled.plan().means();
        for order in [Order::Gradient, Order::Hessian] {
            let req = Request::new(&p, 20.0, &times, 10).with_order(order);
            let a = evaluate(&e, &req.with_wrt(&wrt)).expect("evaluates");
            let b = evaluate(compiled, &req.with_wrt(&wrt)).expect("evaluates");
            let w = worst_by_output(&a, &b);
            assert!(w <= TOL, "{name}, {order:?}: {w:e}");
            let full = evaluate(&e, &req).expect("evaluates");
            let w = (0..times.len())
                .flat_map(|k| {
                    let (x, y) = (a.row(k), full.row(k));
                    (0..a.n_out).map(move |m| (m, x[m], y[m]))
                })
                .filter(|&(_, x, _)| x != 0.0)
                .fold(0.0f64, |acc, (_, x, y)| acc.max((x - y).abs()));
            let scale = full.data.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            assert!(w <= 1e-12 * scale, "{name}, {order:?}: {w:e} of {scale:e}");
        }
    }
    // on a road profile: the smooth part restricted, the road's part superposed, the entries
    // not wanted 0
    let (e, road) = (rough(), profile(3));
    let p = e.plan().means();
    let req = Request::new(&p, 20.0, &times[..300], 6)
        .with_order(Order::Gradient)
        .with_road(Some(&road));
    let (a, full) = (
        evaluate(&e, &req.with_wrt(&wrt)).expect("evaluates"),
        evaluate(&e, &req).expect("evaluates"),
    );
    let n = e.plan().n_params();
    for k in 0..a.times.len() {
        for m in 0..a.n_out {
            let (x, y) = (a.row(k)[m], full.row(k)[m]);
            if m == 0 || wrt.contains(&(m - 1)) {
                let scale = full
                    .data
                    .iter()
                    .skip(m)
                    .step_by(1 + n)
                    .fold(0.0f64, |s, v| s.max(v.abs()));
                assert!(
                    (x - y).abs() <= 1e-12 * scale,
                    "road, output {m} at {k}: {x} vs {y}"
                );
            } else {
                assert_eq!(x, 0.0, "road, output {m} not wanted");
            }
        }
    }
}

#[test]
fn rough_road_histories_equal_the_generated_ones() {
    let e = rough();
    assert_eq!(e.plan(), rough_road::MODEL.plan());
    let times = midspan_times();
    let p = rough_road::MODEL.plan().means();
    let road = profile(3);
    histories_agree(
        &rough_road::MODEL,
        &e,
        Request::new(&p, 20.0, &times, 10).with_road(Some(&road)),
        "rough road, one profile",
    );
    histories_agree(
        &rough_road::MODEL,
        &e,
        Request::new(&p, 20.0, &times, 10),
        "rough-road model, smooth road",
    );
}

#[test]
fn quarter_car_histories_equal_the_generated_ones() {
    let e = car();
    assert_eq!(e.plan(), quarter_car::MODEL.plan());
    let (a, b) = (
        e.coupled().expect("coupled").system(),
        quarter_car::MODEL.coupled().expect("coupled").system(),
    );
    assert_eq!(a, b);
    let times: Vec<f64> = (0..=90).map(|k| f64::from(k) * 0.1).collect();
    let p = quarter_car::MODEL.plan().means();
    histories_agree(
        &quarter_car::MODEL,
        &e,
        Request::new(&p, 20.0, &times, 4),
        "quarter car, smooth road",
    );
    let road = profile(5);
    histories_agree(
        &quarter_car::MODEL,
        &e,
        Request::new(&p, 12.0, &times, 4).with_road(Some(&road)),
        "quarter car, one profile",
    );
}

/// Monte Carlo's mean and SD at every time, the run-time path against the compiled one (the same
/// samples: the same seed).
fn monte_carlo_agrees(
    compiled: &dyn Kernels,
    runtime: &Engine,
    random: &[&str],
    grid: &Grid,
    n: usize,
) {
    // the same paths: the lean value path where the outer map does not read the time, the
    // limits once for all modes where they do not read the mode number
    assert_eq!(
        runtime.limits_mode_free(),
        compiled.limits_mode_free(),
        "{}: limits_mode_free",
        compiled.plan().name
    );
    for o in Order::ALL {
        assert_eq!(
            runtime.outer_time_free(o),
            compiled.outer_time_free(o),
            "{}: outer_time_free({o:?})",
            compiled.plan().name
        );
    }
    let mut sc = Scenario::from_plan(compiled.plan());
    sc.set_random(random).expect("known parameters");
    sc.set_cov_all(0.05).expect("valid COV");
    let opts = McOptions {
        samples: n,
        seed: 11,
        design: Design::Plain,
    };
    let a = monte_carlo(runtime, &sc, grid, opts, None).expect("runtime");
    let b = monte_carlo(compiled, &sc, grid, opts, None).expect("compiled");
    assert_eq!((a.accepted, a.rejected), (b.accepted, b.rejected));
    assert_eq!(b.accepted, n);
    for (what, x, y) in [
        ("mean", &a.estimate.mean, &b.estimate.mean),
        ("sd", &a.estimate.sd, &b.estimate.sd),
    ] {
        let scale = y.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        assert!(scale > 0.0);
        let w = x
            .iter()
            .zip(y)
            .fold(0.0f64, |e, (p, q)| e.max((p - q).abs()))
            / scale;
        eprintln!(
            "{}: Monte Carlo {what}, worst difference {w:.2e}",
            compiled.plan().name
        );
        assert!(w <= TOL, "{what}: {w:e}");
    }
}

fn grid(times: Vec<f64>, modes: u32, road: Surface) -> Grid {
    Grid {
        x: 20.0,
        times,
        modes,
        road,
        response: 0,
        step: None,
    }
}

#[test]
fn monte_carlo_equals_the_generated_kernels() {
    let random = ["I", "E", "rho", "m_s", "m_u"];
    monte_carlo_agrees(
        &smooth_road::MODEL,
        &smooth(),
        &random,
        &grid(midspan_times(), 10, Surface::Smooth),
        200,
    );
    let phases = Surface::RandomPhases {
        road: RandomRoad {
            psd: Psd::paper(),
            synthesis: SynthesisOptions::for_span(40.0, 0),
        },
        sensitivity: false,
    };
    let rough_random = ["m_s", "m_u", "rho", "E", "I", "k_t", "C_t"];
    monte_carlo_agrees(
        &rough_road::MODEL,
        &rough(),
        &rough_random,
        &grid(midspan_times(), 10, phases.clone()),
        16,
    );
    let times: Vec<f64> = (0..=80).map(|k| f64::from(k) * 0.1).collect();
    monte_carlo_agrees(
        &quarter_car::MODEL,
        &car(),
        &rough_random,
        &grid(times.clone(), 4, Surface::Smooth),
        16,
    );
    monte_carlo_agrees(
        &quarter_car::MODEL,
        &car(),
        &rough_random,
        &grid(times, 4, phases),
        8,
    );
}

/// A deterministic pseudo-random number in [0, 1) (xorshift).
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// The worst entry-by-entry difference of `a` against the reference `b`, relative to the entry,
/// with a floor of 1e-9 of the largest entry for entries that vanish to rounding.
fn worst(a: &[f64], b: &[f64], what: &str) -> f64 {
    let scale = b.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    a.iter().zip(b).fold(0.0, |w: f64, (x, y)| {
        assert!(x.is_finite() && y.is_finite(), "{what}: {x} vs {y}");
        w.max((x - y).abs() / y.abs().max(1e-9 * scale).max(1e-300))
    })
}

/// The closed-form slot functions of three kernels (generated, compiled at run time,
/// interpreted) at random parameters, positions, times and modes; returns the worst difference
/// of the run-time programs from the generated code and from the interpreter.
/// A random point of the slot functions' domain: the parameters within 20% of their means, a
/// time from the entry to past the exit, a position on the span and a mode from 1 to 12 (drawn
/// in this order from `state`).
fn random_point(plan: &Plan, state: &mut u64) -> (Vec<f64>, f64, f64, f64) {
    let (il, iv) = (
        plan.param_index("L").expect("L"),
        plan.param_index("v").expect("v"),
    );
    let p: Vec<f64> = plan
        .means()
        .iter()
        .map(|m| m * (0.8 + 0.4 * uniform(state)))
        .collect();
    let t = (0.05 + 1.3 * uniform(state)) * p[il] / p[iv];
    let x = p[il] * uniform(state);
    let j = (1.0 + 12.0 * uniform(state)).floor();
    (p, t, x, j)
}

fn slots_agree(
    generated: &dyn Kernels,
    e: &Engine,
    road: Option<&Profile>,
    seed: u64,
) -> (f64, f64) {
    let walk = e.interpreted();
    let plan = generated.plan();
    let mut state = seed;
    let (mut w_gen, mut w_walk) = (0.0f64, 0.0f64);
    for _ in 0..6 {
        let (p, t, x, j) = random_point(plan, &mut state);
        let m = ModeContext { p: &p, x, j, road };
        for order in Order::ALL {
            let o = order.index();
            let run = |k: &dyn Kernels| {
                let mut c = vec![f64::NAN; plan.n_coefs[o]];
                let mut l = vec![f64::NAN; plan.n_limits[o]];
                k.coefficients(order, &m, &mut c);
                k.limits(order, &m, t, &mut l);
                // integral values of the right size (the outer expressions are linear in them)
                let ints: Vec<f64> = (0..plan.n_integrals[o])
                    .map(|i| 1e-3 / (i as f64 + 1.0))
                    .collect();
                let mut out = vec![f64::NAN; plan.n_outputs(order)];
                // the same coefficient slots for all three, so that only `outer` is compared
                let mut c_gen = vec![f64::NAN; plan.n_coefs[o]];
                generated.coefficients(order, &m, &mut c_gen);
                k.outer(order, &m, t, &c_gen, &ints, &mut out);
                [c, l, out]
            };
            let (a, b, w) = (run(e), run(generated), run(&walk));
            for (k, what) in ["coefficients", "limits", "outer"].iter().enumerate() {
                let what = format!("{} {what} {order:?}", plan.name);
                w_gen = w_gen.max(worst(&a[k], &b[k], &what));
                w_walk = w_walk.max(worst(&a[k], &w[k], &what));
            }
        }
        assert_eq!(e.check(&p, m.x), generated.check(&p, m.x));
        assert_eq!(e.check(&p, m.x), walk.check(&p, m.x));
    }
    (w_gen, w_walk)
}

#[test]
fn closed_form_slot_functions_equal_the_generated_and_the_interpreted_ones() {
    let road = profile(9);
    for (generated, e, road) in [
        (&smooth_road::MODEL as &dyn Kernels, smooth(), None),
        (&rough_road::MODEL, rough(), Some(&road)),
        (&rough_road::MODEL, rough(), None),
    ] {
        let (g, w) = slots_agree(generated, &e, road, 0x9e37_79b9);
        eprintln!(
            "{}: from the generated code {g:.2e}, from the DAG walk {w:.2e}",
            e.plan().name
        );
        assert!(g <= TOL, "{}: {g:e} from the generated code", e.plan().name);
        assert!(w <= 1e-10, "{}: {w:e} from the DAG walk", e.plan().name);
    }
}

/// Which entries of the rows one call writes.
type Written = Vec<bool>;

/// The generated member rows from their time-free cache (`member_cache` once per mode, then
/// `member_rows_cached` at each time: the integrator's path) equal the uncached rows bit for
/// bit, for both coupled models, every order, at random points, generated and run-time Engine
/// alike; and the Engine caches the generated kernels' parts (within 1e-12) and leaves the same
/// identically zero entries unwritten; all modes' rows in one call
/// (`member_rows_cached_modes`) are each mode's alone.
#[test]
fn cached_member_rows_equal_the_uncached_ones_bit_for_bit() {
    let (car_e, sprung_e) = (car(), engine(sprung_mass::SOURCE, "model/sprung_mass.vbi"));
    let models: [(&dyn Kernels, &str); 4] = [
        (&quarter_car::MODEL, "quarter car"),
        (&car_e, "quarter car, Engine"),
        (&sprung_mass::MODEL, "sprung mass"),
        (&sprung_e, "sprung mass, Engine"),
    ];
    // per model: the cache's values and which entries the cached rows write, point by point
    let mut seen: Vec<(Vec<Vec<f64>>, Vec<Written>)> = Vec::new();
    for (model, name) in models {
        let sys = model.coupled().expect("coupled");
        let plan = sys.system();
        let (mut caches, mut written) = (Vec::new(), Vec::new());
        let mut state = 0x2545_f491_4f6c_dd1d;
        for _ in 0..20 {
            let (p, t, x, j) = random_point(model.plan(), &mut state);
            let m = ModeContext {
                p: &p,
                x,
                j,
                road: None,
            };
            for order in Order::ALL {
                let len = sys.member_cache_len(order);
                assert!(len > 0, "{name}, {order:?}: the rows have time-free parts");
                let mut cache = vec![f64::NAN; len];
                sys.member_cache(order, &m, &mut cache);
                assert!(cache.iter().all(|c| c.is_finite()), "{name}: {cache:?}");
                let n = order.n_outputs(p.len()) * plan.n_member_rows() * plan.n_cols();
                // the cached rows leave the identically zero entries to the caller: zeros
                let (mut a, mut b) = (vec![f64::NAN; n], vec![0.0; n]);
                sys.member_rows(order, &m, t, &mut a);
                // mode j's shapes, as the integrator computes them for every mode
                let mut angles = vec![0.0; plan.n_angles];
                sys.angles(order, &m, t, &mut angles);
                let n_sh = plan.n_shapes();
                let mut shapes = vec![0.0; n_sh * j as usize];
                vbi_core::mode_shapes(&angles, j as usize, &mut shapes);
                let shapes = &shapes[n_sh * (j as usize - 1)..];
                sys.member_rows_cached(order, &m, t, &cache, shapes, &mut b);
                for (k, (u, v)) in a.iter().zip(&b).enumerate() {
                    assert_eq!(
                        u.to_bits(),
                        v.to_bits(),
                        "{name}, {order:?}, entry {k}: {u:e} uncached, {v:e} cached (t = {t}, j = {j})"
                    );
                }
                // which entries are written: NaN left where the rows write nothing, and those
                // are zero uncached
                let mut c = vec![f64::NAN; n];
                sys.member_rows_cached(order, &m, t, &cache, shapes, &mut c);
                for (k, (u, v)) in a.iter().zip(&c).enumerate() {
                    assert!(
                        !v.is_nan() || *u == 0.0,
                        "{name}, {order:?}, entry {k}: {u:e} not written"
                    );
                }
                // modes 1..=j in one call, as the integrator asks: each mode's rows as alone
                let modes = j as usize;
                let all_shapes = {
                    let mut v = vec![0.0; n_sh * modes];
                    vbi_core::mode_shapes(&angles, modes, &mut v);
                    v
                };
                let (mut all_cache, mut one_by_one) =
                    (vec![0.0; len * modes], vec![0.0; n * modes]);
                for i in 0..modes {
                    let mi = ModeContext {
                        j: (i + 1) as f64,
                        ..m
                    };
                    let ci = &mut all_cache[i * len..(i + 1) * len];
                    sys.member_cache(order, &mi, ci);
                    let sh = &all_shapes[i * n_sh..(i + 1) * n_sh];
                    let o = &mut one_by_one[i * n..(i + 1) * n];
                    sys.member_rows_cached(
                        order,
                        &mi,
                        t,
                        &all_cache[i * len..(i + 1) * len],
                        sh,
                        o,
                    );
                }
                let mut at_once = vec![0.0; n * modes];
                let m1 = ModeContext { j: 1.0, ..m };
                sys.member_rows_cached_modes(
                    order,
                    &m1,
                    t,
                    modes,
                    &all_cache,
                    &all_shapes,
                    &mut at_once,
                );
                for (k, (u, v)) in one_by_one.iter().zip(&at_once).enumerate() {
                    assert_eq!(
                        u.to_bits(),
                        v.to_bits(),
                        "{name}, {order:?}, mode {}, entry {}: {u:e} alone, {v:e} with the others",
                        k / n + 1,
                        k % n
                    );
                }
                assert_eq!(
                    &at_once[(modes - 1) * n..],
                    &b[..],
                    "{name}: mode {j} as alone"
                );
                caches.push(cache);
                written.push(c.iter().map(|v| !v.is_nan()).collect::<Written>());
            }
        }
        seen.push((caches, written));
    }
    // the Engine caches what the generated kernels cache (the same parts, `lower::cache`),
    // and leaves the same identically zero entries unwritten
    for (k, name) in [(0, "quarter car"), (2, "sprung mass")] {
        let ((gc, gw), (ec, ew)) = (&seen[k], &seen[k + 1]);
        assert_eq!(
            gw, ew,
            "{name}: the Engine writes the generated kernels' entries"
        );
        for (a, b) in gc.iter().zip(ec) {
            assert_eq!(a.len(), b.len(), "{name}: the cache's length");
            let w = a
                .iter()
                .zip(b)
                .map(|(u, v)| (u - v).abs() / u.abs().max(1e-300))
                .fold(0.0, f64::max);
            assert!(
                w <= TOL,
                "{name}: the Engine's cache {b:?} vs the generated {a:?}"
            );
        }
    }
}

#[test]
fn coupled_rows_equal_the_generated_and_the_interpreted_ones() {
    let e = car();
    let walk = e.interpreted();
    let kinds: [&dyn Coupled; 3] = [
        e.coupled().expect("coupled"),
        quarter_car::MODEL.coupled().expect("coupled"),
        walk.coupled().expect("coupled"),
    ];
    let sys = e.lowered_system().expect("coupled");
    let mut state = 0x51_7cc1_b727_220a;
    let (mut w_gen, mut w_walk) = (0.0f64, 0.0f64);
    for _ in 0..6 {
        let (p, t, x, j) = random_point(e.plan(), &mut state);
        let m = ModeContext {
            p: &p,
            x,
            j,
            road: None,
        };
        for order in Order::ALL {
            for f in SystemFn::ALL {
                // the angles: values only
                let n = match f {
                    SystemFn::Angles => sys.n_slots(f),
                    _ => order.n_outputs(p.len()) * sys.n_slots(f),
                };
                let rows: Vec<Vec<f64>> = kinds
                    .iter()
                    .map(|k| {
                        // NaN first: every entry must be written (zeros included)
                        let mut out = vec![f64::NAN; n];
                        match f {
                            SystemFn::GlobalRows => k.global_rows(order, &m, t, &mut out),
                            SystemFn::MemberRows => k.member_rows(order, &m, t, &mut out),
                            SystemFn::RoadArgs => k.road_args(order, &m, t, &mut out),
                            SystemFn::Angles => k.angles(order, &m, t, &mut out),
                        }
                        out
                    })
                    .collect();
                let what = format!("{f:?} {order:?}");
                w_gen = w_gen.max(worst(&rows[0], &rows[1], &what));
                w_walk = w_walk.max(worst(&rows[0], &rows[2], &what));
            }
        }
        assert_eq!(e.check(&p, m.x), quarter_car::MODEL.check(&p, m.x));
    }
    eprintln!(
        "quarter car rows: from the generated code {w_gen:.2e}, from the DAG walk {w_walk:.2e}"
    );
    assert!(w_gen <= TOL, "{w_gen:e} from the generated code");
    assert!(w_walk <= 1e-10, "{w_walk:e} from the DAG walk");
}

#[test]
fn requirements_fail_at_the_same_statement() {
    let e = smooth();
    let plan = e.plan();
    let mut p = plan.means();
    assert_eq!(e.check(&p, 20.0), None);
    let cases: [(&str, f64, f64); 4] = [
        ("zeta", 1.0, 20.0),
        ("L", -40.0, 20.0),
        ("v", 0.0, 20.0),
        ("E", f64::NAN, 20.0),
    ];
    for (name, value, x) in cases {
        let i = plan.param_index(name).expect("known");
        let keep = p[i];
        p[i] = value;
        let got = e.check(&p, x);
        assert!(got.is_some(), "{name} = {value} passes");
        assert_eq!(got, smooth_road::MODEL.check(&p, x), "{name} = {value}");
        assert_eq!(got, e.interpreted().check(&p, x), "{name} = {value}");
        p[i] = keep;
    }
    // a point off the span
    assert_eq!(e.check(&p, -1.0), smooth_road::MODEL.check(&p, -1.0));
    assert!(e.check(&p, -1.0).is_some());
}

/// Every model file of the repository compiles to bytecode (none is left to the DAG walk), and
/// the sprung mass, the other coupled vehicle, gives the generated kernels' histories too.
#[test]
fn every_model_file_compiles_and_the_sprung_mass_agrees() {
    for file in [
        "model/smooth_road.vbi",
        "model/rough_road.vbi",
        "model/sprung_mass.vbi",
        "model/quarter_car.vbi",
        "tests/models/leibniz.vbi",
        "tests/models/parked_quarter_car.vbi",
    ] {
        let e = vbi_test_utils::engine(file);
        assert!(e.is_compiled(), "{file}");
        assert!(e
            .program_sizes()
            .iter()
            .all(|(_, n, regs)| *n == 0 || *regs > 0));
    }
    let e = engine(vbi::models::sprung_mass::SOURCE, "model/sprung_mass.vbi");
    let times: Vec<f64> = (0..=90).map(|k| f64::from(k) * 0.1).collect();
    let p = vbi::models::sprung_mass::MODEL.plan().means();
    histories_agree(
        &vbi::models::sprung_mass::MODEL,
        &e,
        Request::new(&p, 20.0, &times, 4),
        "sprung mass",
    );
}

/// `Engine::from_file` reads a model file as the CLI reads every input file: a file over the
/// size limit (or not text) is refused with its name, not read whole into memory.
#[test]
fn a_model_file_too_large_or_binary_is_refused_by_name() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("runtime_model_files");
    std::fs::create_dir_all(&dir).unwrap();
    let big = dir.join("big.vbi");
    std::fs::write(&big, "# padding\n".repeat(120_000)).unwrap();
    let e = Engine::from_file(&big).unwrap_err().to_string();
    assert!(e.contains("big.vbi") && e.contains("larger than"), "{e}");
    let binary = dir.join("binary.vbi");
    std::fs::write(&binary, b"model m\n\0\0\0").unwrap();
    let e = Engine::from_file(&binary).unwrap_err().to_string();
    assert!(e.contains("binary.vbi"), "{e}");
    let ok = Engine::from_file(&vbi_test_utils::workspace_path("model/smooth_road.vbi"));
    assert!(ok.is_ok());
}
