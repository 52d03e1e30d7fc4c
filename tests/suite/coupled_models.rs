//! The generated kernels of the coupled vehicles (`sprung_mass`, `quarter_car`) against the
//! engine interpreting the same lowered rows: every entry of every function, at every derivative
//! order, at random parameter points, times and modes.

use vbi::models::{quarter_car as qc, sprung_mass as sm};
use vbi_core::{Coupled, Engine, Kernels, ModeContext, Order, SystemFn};

/// A deterministic pseudo-random number in [0, 1) (xorshift).
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// The worst relative difference between the generated and the interpreted functions.
fn worst_difference(generated: &dyn Kernels, engine: &Engine, seed: u64) -> f64 {
    let gen = generated.coupled().expect("the generated model is coupled");
    let int: &dyn Coupled = engine;
    assert_eq!(gen.system(), int.system());
    assert_eq!(generated.plan(), engine.plan());
    let sys = engine.lowered_system().expect("coupled");
    let means = engine.plan().means();
    let mut state = seed;
    let mut worst: f64 = 0.0;
    for _ in 0..4 {
        let p: Vec<f64> = means
            .iter()
            .map(|m| m * (0.8 + 0.4 * uniform(&mut state)))
            .collect();
        let l = p[0];
        let v = p[engine.plan().param_index("v").expect("v")];
        // on the span and after it
        let t = (0.1 + 1.1 * uniform(&mut state)) * l / v;
        let j = (1.0 + 9.0 * uniform(&mut state)).floor();
        let m = ModeContext {
            p: &p,
            x: l * uniform(&mut state),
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
                let (mut a, mut b) = (vec![f64::NAN; n], vec![f64::NAN; n]);
                match f {
                    SystemFn::GlobalRows => {
                        gen.global_rows(order, &m, t, &mut a);
                        int.global_rows(order, &m, t, &mut b);
                    }
                    SystemFn::MemberRows => {
                        gen.member_rows(order, &m, t, &mut a);
                        int.member_rows(order, &m, t, &mut b);
                    }
                    SystemFn::RoadArgs => {
                        gen.road_args(order, &m, t, &mut a);
                        int.road_args(order, &m, t, &mut b);
                    }
                    SystemFn::Angles => {
                        gen.angles(order, &m, t, &mut a);
                        int.angles(order, &m, t, &mut b);
                    }
                }
                let scale = b.iter().fold(0.0f64, |s, x| s.max(x.abs()));
                for (x, y) in a.iter().zip(&b) {
                    assert!(
                        x.is_finite() && y.is_finite(),
                        "{f:?} {order:?}: {x} vs {y}"
                    );
                    worst = worst.max((x - y).abs() / y.abs().max(1e-12 * scale).max(1e-300));
                }
            }
        }
    }
    worst
}

#[test]
fn generated_coupled_kernels_equal_the_interpreted_ones_at_random_points() {
    let qc_engine = Engine::from_source(
        include_str!("../../model/quarter_car.vbi"),
        "model/quarter_car.vbi",
    )
    .expect("the quarter car compiles");
    let sm_engine = Engine::from_source(
        include_str!("../../model/sprung_mass.vbi"),
        "model/sprung_mass.vbi",
    )
    .expect("the sprung mass compiles");
    let w_qc = worst_difference(&qc::MODEL, &qc_engine, 0x9e37_79b9_7f4a_7c15);
    let w_sm = worst_difference(&sm::MODEL, &sm_engine, 0x2545_f491_4f6c_dd1d);
    eprintln!("worst relative difference: quarter car {w_qc:e}, sprung mass {w_sm:e}");
    assert!(w_qc <= 1e-12 && w_sm <= 1e-12, "{w_qc:e} {w_sm:e}");
}

#[test]
fn the_generated_quarter_car_checks_its_requirements_and_has_no_integrals() {
    let p = qc::Params::default().to_array();
    assert_eq!(qc::check(&p, 20.0), None);
    let mut bad = p;
    bad[2] = 1.5; // zeta
    let zeta_lt_1 = qc::PLAN.requires.iter().position(|r| r.text == "zeta < 1");
    assert_eq!(qc::check(&bad, 20.0), zeta_lt_1);
    assert_eq!(
        qc::check(&p, 41.0),
        qc::PLAN.requires.iter().position(|r| r.text == "x <= L")
    );
    assert!(qc::PLAN.integrals.is_empty() && qc::PLAN.uses_road);
    assert_eq!(qc::SYSTEM.n_cols(), 12);
    assert_eq!(sm::SYSTEM.n_cols(), 2 + 2 + 3 + 2 + 1);
}

/// The mode shapes `[sin(j a_i), cos(j a_i)]` the member rows read, in the dual numbers of
/// `env` (its `j`; the angles' roots evaluated in them).
fn dual_shapes<D: num_dual::DualNum<Primitive = f64> + Copy>(
    graph: &vbi_core::symbolic::graph::Graph,
    sys: &vbi_core::LoweredSystem,
    env: vbi_core::oracle::Env<'_, D>,
) -> Vec<D> {
    let j = env.j;
    let mut it = vbi_core::oracle::Interp::new(graph, env);
    sys.roots(SystemFn::Angles, Order::Value)
        .iter()
        .flat_map(|&a| {
            let ja = j * it.eval(a);
            [ja.sin(), ja.cos()]
        })
        .collect()
}

/// The generated gradient and Hessian of every coefficient of the quarter car against dual
/// numbers: the value rows of the lowered system evaluated by the interpreter in hyper-dual
/// arithmetic (no symbolic derivative involved), at a point on the span and one after the exit.
#[test]
fn generated_coefficient_derivatives_equal_dual_numbers() {
    use num_dual::{Dual64, HyperDual64};
    use vbi_core::oracle::{Env, Interp};
    let engine = Engine::from_source(
        include_str!("../../model/quarter_car.vbi"),
        "model/quarter_car.vbi",
    )
    .expect("the quarter car compiles");
    let sys = engine.lowered_system().expect("coupled");
    let graph = &engine.ir().graph;
    let gen = qc::MODEL.coupled().expect("coupled");
    let p: Vec<f64> = engine
        .plan()
        .means()
        .iter()
        .enumerate()
        .map(|(i, m)| m * (1.0 + 0.01 * i as f64))
        .collect();
    let n = p.len();
    let mut worst: f64 = 0.0;
    let mut nonzero = 0;
    for (t, j) in [(3.3, 2.0), (8.6, 3.0)] {
        let m = ModeContext {
            p: &p,
            x: 17.0,
            j,
            road: None,
        };
        // the angles have values only (the member rows hold their derivatives)
        for f in [
            SystemFn::GlobalRows,
            SystemFn::MemberRows,
            SystemFn::RoadArgs,
        ] {
            let slots = sys.n_slots(f);
            let mut out = vec![0.0; Order::Hessian.n_outputs(n) * slots];
            match f {
                SystemFn::GlobalRows => gen.global_rows(Order::Hessian, &m, t, &mut out),
                SystemFn::MemberRows => gen.member_rows(Order::Hessian, &m, t, &mut out),
                _ => gen.road_args(Order::Hessian, &m, t, &mut out),
            }
            let roots = &sys.roots(f, Order::Value)[..slots];
            let scale = out.iter().fold(0.0f64, |s, v| s.max(v.abs())).max(1e-300);
            for a in 0..n {
                let pd: Vec<Dual64> = (0..n)
                    .map(|i| {
                        let d = Dual64::from(p[i]);
                        if i == a {
                            d.derivative()
                        } else {
                            d
                        }
                    })
                    .collect();
                let env = Env {
                    params: &pd,
                    x: Dual64::from(17.0),
                    t: Dual64::from(t),
                    j: Dual64::from(j),
                    modes: 1,
                    ints: &[],
                };
                // the member rows' mode shapes sin(j a), cos(j a) in dual numbers too
                let ints = dual_shapes(graph, sys, env.clone());
                let mut it = Interp::new(graph, Env { ints: &ints, ..env });
                for (s, &r) in roots.iter().enumerate() {
                    let d = it.eval(r).eps;
                    let g = out[(1 + a) * slots + s];
                    worst = worst.max((d - g).abs() / d.abs().max(g.abs()).max(1e-9 * scale));
                }
                for b in 0..=a {
                    let ph: Vec<HyperDual64> = (0..n)
                        .map(|i| {
                            let mut h = HyperDual64::from(p[i]);
                            if i == a {
                                h.eps1 = 1.0;
                            }
                            if i == b {
                                h.eps2 = 1.0;
                            }
                            h
                        })
                        .collect();
                    let env = Env {
                        params: &ph,
                        x: HyperDual64::from(17.0),
                        t: HyperDual64::from(t),
                        j: HyperDual64::from(j),
                        modes: 1,
                        ints: &[],
                    };
                    let ints = dual_shapes(graph, sys, env.clone());
                    let mut it = Interp::new(graph, Env { ints: &ints, ..env });
                    let k = 1 + n + a * (a + 1) / 2 + b;
                    for (s, &r) in roots.iter().enumerate() {
                        let d = it.eval(r).eps1eps2;
                        let g = out[k * slots + s];
                        nonzero += usize::from(g != 0.0);
                        worst = worst.max((d - g).abs() / d.abs().max(g.abs()).max(1e-9 * scale));
                    }
                }
            }
        }
    }
    eprintln!("worst relative difference against dual numbers: {worst:e}, {nonzero} non-zero Hessian entries");
    assert!(
        nonzero > 100,
        "the Hessian entries are not trivially zero: {nonzero}"
    );
    assert!(worst < 1e-10, "{worst:e}");
}
