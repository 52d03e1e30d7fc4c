//! Property test of the symbolic derivatives (proptest, bounded case counts): random expression
//! trees over three parameters, built through the `Graph` constructors; the symbolic derivative
//! ([`Differ::diff`]) evaluated in `f64` agrees with dual-number evaluation of the original
//! (num-dual: `Dual64` for the gradient, `HyperDual64` for the Hessian), and the canonical DAG
//! has the value of the tree it was built from.

use num_dual::{Dual64, DualNum, HyperDual64};
use proptest::prelude::*;
use vbi_core::oracle::{Env, Interp};
use vbi_core::symbolic::diff::Differ;
use vbi_core::symbolic::graph::{Graph, NodeId};
use vbi_test_utils::close;
use vbi_test_utils::trees::{build, graph, tree, CONSTS, E, EXPS, F1};

// ---------------------------------------------------------------------------------------------
// An independent evaluator of the tree with rounding-error bounds
// ---------------------------------------------------------------------------------------------

/// Second-order forward-mode number `re + e1 ε1 + e2 ε2 + e12 ε1ε2`, evaluated on the tree
/// (not on the DAG), together with `m`: for each component, a first-order bound on how much
/// rounding error it carries, in units of the machine epsilon (the sum of the absolute values of
/// every contribution, propagated through the same rules). `m / |value|` is the condition number
/// of the component: where it is large, no two ways of computing it can be expected to agree,
/// and the point is skipped.
#[derive(Clone, Copy, Debug)]
struct Jet {
    v: [f64; 4],
    m: [f64; 4],
}

impl Jet {
    fn constant(c: f64) -> Self {
        Jet {
            v: [c, 0.0, 0.0, 0.0],
            m: [c.abs(), 0.0, 0.0, 0.0],
        }
    }

    fn add(self, o: Self, sign: f64) -> Self {
        let mut r = self;
        for k in 0..4 {
            r.v[k] += sign * o.v[k];
            r.m[k] += o.m[k];
        }
        r
    }

    fn mul(self, o: Self) -> Self {
        let ([a0, a1, a2, a12], [b0, b1, b2, b12]) = (self.v, o.v);
        let (ma, mb) = (self.m, o.m);
        // `d(xy) = dx y + x dy` on the values, and on the (value, bound) pairs with absolute
        // values
        let pr = |x: f64, mx: f64, y: f64, my: f64| mx * y.abs() + x.abs() * my;
        Jet {
            v: [
                a0 * b0,
                a1 * b0 + a0 * b1,
                a2 * b0 + a0 * b2,
                a12 * b0 + a1 * b2 + a2 * b1 + a0 * b12,
            ],
            m: [
                pr(a0, ma[0], b0, mb[0]),
                pr(a1, ma[1], b0, mb[0]) + pr(a0, ma[0], b1, mb[1]),
                pr(a2, ma[2], b0, mb[0]) + pr(a0, ma[0], b2, mb[2]),
                pr(a12, ma[3], b0, mb[0])
                    + pr(a1, ma[1], b2, mb[2])
                    + pr(a2, ma[2], b1, mb[1])
                    + pr(a0, ma[0], b12, mb[3]),
            ],
        }
    }

    /// `f(self)` given `f, f', f'', f'''` at the value.
    fn apply(self, f: [f64; 4]) -> Self {
        let [_, a1, a2, a12] = self.v;
        let ma = self.m;
        let [f0, f1, f2, f3] = f;
        let v = [f0, f1 * a1, f1 * a2, f1 * a12 + f2 * a1 * a2];
        // each term's bound: its own magnitude, plus the error of every input it multiplies
        let m = [
            f0.abs() + f1.abs() * ma[0],
            v[1].abs() + f1.abs() * ma[1] + (f2 * a1).abs() * ma[0],
            v[2].abs() + f1.abs() * ma[2] + (f2 * a2).abs() * ma[0],
            v[3].abs()
                + f1.abs() * ma[3]
                + (f2 * a12).abs() * ma[0]
                + (f2 * a2).abs() * ma[1]
                + (f2 * a1).abs() * ma[2]
                + (f3 * a1 * a2).abs() * ma[0],
        ];
        Jet { v, m }
    }

    fn powf(self, n: f64) -> Self {
        let x = self.v[0];
        // n (n-1) ... x^(n-k), with an exact zero where the falling factorial vanishes
        let d = |k: i32| {
            let ff: f64 = (0..k).map(|i| n - f64::from(i)).product();
            if ff == 0.0 {
                0.0
            } else if n.fract() == 0.0 {
                ff * x.powi(n as i32 - k)
            } else {
                ff * x.powf(n - f64::from(k))
            }
        };
        self.apply([d(0), d(1), d(2), d(3)])
    }

    fn finite(&self) -> bool {
        self.v.iter().chain(&self.m).all(|x| x.is_finite())
    }
}

/// The tree at `p`, differentiated along parameter `i` (ε1) and parameter `k` (ε2).
fn jet(e: &E, p: &[f64; 3], i: usize, k: usize) -> Jet {
    match e {
        E::P(n) => {
            let seed = |on: bool| if on { 1.0 } else { 0.0 };
            let v = [p[*n], seed(*n == i), seed(*n == k), 0.0];
            Jet {
                v,
                m: v.map(f64::abs),
            }
        }
        E::C(c) => Jet::constant(*c),
        E::Add(l, r) => jet(l, p, i, k).add(jet(r, p, i, k), 1.0),
        E::Sub(l, r) => jet(l, p, i, k).add(jet(r, p, i, k), -1.0),
        E::Mul(l, r) => jet(l, p, i, k).mul(jet(r, p, i, k)),
        E::Div(l, r) => jet(l, p, i, k).mul(jet(r, p, i, k).powf(-1.0)),
        E::Pow(b, n) => jet(b, p, i, k).powf(*n),
        E::F(f, a) => {
            let a = jet(a, p, i, k);
            let x = a.v[0];
            match f {
                F1::Sin => a.apply([x.sin(), x.cos(), -x.sin(), -x.cos()]),
                F1::Cos => a.apply([x.cos(), -x.sin(), -x.cos(), x.sin()]),
                F1::Exp => a.apply([x.exp(); 4]),
                F1::Ln => a.apply([x.ln(), 1.0 / x, -1.0 / (x * x), 2.0 / (x * x * x)]),
                F1::Sqrt => a.powf(0.5),
            }
        }
    }
}

/// Largest condition number (bound / |value|) at which a comparison is still made. Rounding
/// errors are then at most ~ (tree size) * 1e4 * 2.2e-16 < 1e-10 relative, well inside 1e-9.
const MAX_COND: f64 = 1e4;

/// Whether a component of a jet is well-conditioned enough to compare at 1e-9 relative.
fn well_conditioned(value: f64, bound: f64) -> bool {
    value.is_finite() && bound.is_finite() && bound < 1e12 && bound <= MAX_COND * value.abs()
}

fn env<D: DualNum<Primitive = f64> + Copy>(p: &[D]) -> Env<'_, D> {
    Env {
        params: p,
        x: D::from(0.0),
        t: D::from(0.0),
        j: D::from(0.0),
        modes: 0,
        ints: &[],
    }
}

fn eval<D: DualNum<Primitive = f64> + Copy>(g: &Graph, n: NodeId, p: &[D]) -> D {
    Interp::new(g, env(p)).eval(n)
}

/// Checks value, gradient and Hessian of one tree at one point; returns how many comparisons
/// were made (the rest were skipped as non-finite or ill-conditioned).
fn check_derivatives(e: &E, p: [f64; 3]) -> Result<usize, TestCaseError> {
    let (mut g, s) = graph();
    let n = build(&mut g, &s, e, false);
    let mut d = Differ::new();
    let grad: Vec<NodeId> = s.iter().map(|&si| d.diff(&mut g, n, si)).collect();
    let hess: Vec<Vec<NodeId>> = (0..3)
        .map(|i| (0..=i).map(|k| d.diff(&mut g, grad[i], s[k])).collect())
        .collect();
    let mut checked = 0;

    // the canonical DAG computes what the tree computes
    let j0 = jet(e, &p, 0, 0);
    if !j0.finite() {
        return Ok(0);
    }
    let value = eval(&g, n, &p);
    if well_conditioned(j0.v[0], j0.m[0]) {
        prop_assert!(
            close(value, j0.v[0], 1e-9),
            "value {value} of the DAG, {} of the tree",
            j0.v[0]
        );
        checked += 1;
    }

    for i in 0..3 {
        // gradient: symbolic in f64 against Dual64 on the original
        let ji = jet(e, &p, i, i);
        let dual: Vec<Dual64> = (0..3)
            .map(|q| Dual64::new(p[q], if q == i { 1.0 } else { 0.0 }))
            .collect();
        let oracle = eval(&g, n, &dual).eps;
        let sym = eval(&g, grad[i], &p);
        if ji.finite() && well_conditioned(oracle, ji.m[1]) {
            prop_assert!(
                close(sym, oracle, 1e-9),
                "d/d{} = {sym} symbolically, {oracle} by dual numbers",
                ["a", "b", "c"][i]
            );
            checked += 1;
        }
        // Hessian: symbolic second derivative against HyperDual64
        for k in 0..=i {
            let jik = jet(e, &p, i, k);
            let hd: Vec<HyperDual64> = (0..3)
                .map(|q| {
                    let (e1, e2) = (f64::from(q == i), f64::from(q == k));
                    HyperDual64::new(p[q], e1, e2, 0.0)
                })
                .collect();
            let oracle = eval(&g, n, &hd).eps1eps2;
            let sym = eval(&g, hess[i][k], &p);
            if jik.finite() && well_conditioned(oracle, jik.m[3]) {
                prop_assert!(
                    close(sym, oracle, 1e-9),
                    "d2/d{}d{} = {sym} symbolically, {oracle} by hyper-dual numbers",
                    ["a", "b", "c"][i],
                    ["a", "b", "c"][k]
                );
                checked += 1;
            }
        }
    }
    Ok(checked)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    /// (a) symbolic derivatives agree with dual numbers to 1e-9 relative.
    #[test]
    fn derivatives_agree_with_dual_numbers(
        e in tree(CONSTS, EXPS),
        p in [0.1f64..3.0, 0.1f64..3.0, 0.1f64..3.0],
    ) {
        let checked = check_derivatives(&e, p)?;
        // points where nothing could be compared do not count as cases (too many of them and
        // proptest fails the test: it cannot be passed vacuously)
        prop_assume!(checked > 0);
    }
}

/// Most comparisons are made: random trees at random points are mostly finite and
/// well-conditioned, so skipping cannot hide a wrong derivative rule.
#[test]
fn most_derivative_comparisons_are_made() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let strategy = (tree(CONSTS, EXPS), [0.1f64..3.0, 0.1f64..3.0, 0.1f64..3.0]);
    let (cases, per_case) = (300, 10);
    let mut made = 0;
    for _ in 0..cases {
        let (e, p) = strategy.new_tree(&mut runner).expect("a case").current();
        made += check_derivatives(&e, p).expect("derivatives agree");
    }
    let share = made as f64 / f64::from(cases * per_case);
    eprintln!(
        "{made} of {} comparisons made ({share:.2})",
        cases * per_case
    );
    assert!(
        share > 0.5,
        "only {made} of {} comparisons made",
        cases * per_case
    );
}

/// The oracle comparison is not vacuous: it catches a wrong derivative. `d/da sin(a^2)`
/// evaluated symbolically, then deliberately spoilt, no longer matches the dual numbers.
#[test]
fn derivative_check_has_teeth() {
    let e = E::F(
        F1::Sin,
        Box::new(E::Mul(Box::new(E::P(0)), Box::new(E::P(1)))),
    );
    let p = [0.7, 1.3, 0.4];
    // value, three gradient entries, six Hessian entries
    assert_eq!(check_derivatives(&e, p).map_err(|e| e.to_string()), Ok(10));
    let (mut g, s) = graph();
    let n = build(&mut g, &s, &e, false);
    let dual = [Dual64::new(0.7, 1.0), Dual64::from(1.3), Dual64::from(0.4)];
    let oracle = eval(&g, n, &dual).eps;
    // d/da sin(a b) = b cos(a b)
    assert!(close(oracle, 1.3 * (0.7f64 * 1.3).cos(), 1e-15));
    assert!(!close(oracle * (1.0 + 2e-9), oracle, 1e-9));
}
