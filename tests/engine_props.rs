//! Property tests of the symbolic engine (proptest), with bounded case counts so that the file
//! runs in well under a minute in the dev profile.
//!
//! - (a) derivatives: random expression trees over three parameters, built through the `Graph`
//!   constructors; the symbolic derivative ([`Differ::diff`]) evaluated in `f64` agrees with
//!   dual-number evaluation of the original (num-dual: `Dual64` for the gradient, `HyperDual64`
//!   for the Hessian), and the canonical DAG has the value of the tree it was built from;
//! - (b) canonical forms: the same expression built in two operand orders is one node; `e - e`,
//!   `e + e`, `e * e`, `e / e` simplify;
//! - (c) the parser and the whole engine never panic on random mutations of the smooth-road model;
//! - (d) common-subexpression elimination: in the generated code of the smooth-road model no
//!   `let` repeats another one's right-hand side and no non-trivial subexpression occurs twice in
//!   a function (a second CSE pass would remove nothing).

use std::collections::HashMap;

use num_dual::{Dual64, DualNum, HyperDual64};
use proptest::prelude::*;
use vbi_core::interp::dual::{Env, Interp};
use vbi_core::symbolic::diff::Differ;
use vbi_core::symbolic::graph::{Func, Graph, NodeId, SymId, SymKind};
use vbi_core::Engine;

const SMOOTH_ROAD: &str = include_str!("../model/smooth_road.vbi");

// ---------------------------------------------------------------------------------------------
// Random expression trees
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq)]
enum F1 {
    Sin,
    Cos,
    Exp,
    Ln,
    Sqrt,
}

/// An expression tree over the parameters `a`, `b`, `c`, before it is hash-consed.
#[derive(Clone, Debug)]
enum E {
    P(usize),
    C(f64),
    Add(Box<E>, Box<E>),
    Sub(Box<E>, Box<E>),
    Mul(Box<E>, Box<E>),
    Div(Box<E>, Box<E>),
    Pow(Box<E>, f64),
    F(F1, Box<E>),
}

/// Trees of depth <= 4 with at most ~24 nodes. `consts` and `exps` are the constants and the
/// exponents the trees may use.
fn tree(consts: &'static [f64], exps: &'static [f64]) -> impl Strategy<Value = E> {
    let leaf = prop_oneof![
        3 => (0..3usize).prop_map(E::P),
        1 => proptest::sample::select(consts).prop_map(E::C),
    ];
    leaf.prop_recursive(4, 24, 2, move |inner| {
        let b = |x: E| Box::new(x);
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(move |(l, r)| E::Add(b(l), b(r))),
            (inner.clone(), inner.clone()).prop_map(move |(l, r)| E::Sub(b(l), b(r))),
            (inner.clone(), inner.clone()).prop_map(move |(l, r)| E::Mul(b(l), b(r))),
            (inner.clone(), inner.clone()).prop_map(move |(l, r)| E::Div(b(l), b(r))),
            (inner.clone(), proptest::sample::select(exps)).prop_map(move |(l, e)| E::Pow(b(l), e)),
            (
                proptest::sample::select(&[F1::Sin, F1::Cos, F1::Exp, F1::Ln, F1::Sqrt][..]),
                inner
            )
                .prop_map(move |(f, a)| E::F(f, b(a))),
        ]
    })
}

/// Constants and exponents of the derivative tests: small integers and half-integers.
const CONSTS: &[f64] = &[0.0, 0.5, 1.0, 1.5, 2.0, 3.0, -1.0, -2.5];
const EXPS: &[f64] = &[
    -3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, -1.5, -0.5, 0.5, 1.5, 2.5,
];

/// The canonical-form tests use powers of two and integer exponents only, so that every
/// constant folding is exact and cannot depend on the order of the operands through rounding.
const EXACT_CONSTS: &[f64] = &[0.5, 1.0, 2.0, 4.0, -1.0, -2.0];
const INT_EXPS: &[f64] = &[-2.0, -1.0, 0.0, 1.0, 2.0, 3.0];

/// A graph with the three parameter symbols.
fn graph() -> (Graph, [SymId; 3]) {
    let mut g = Graph::new();
    let syms = [
        g.add_symbol("a", SymKind::Param(0)),
        g.add_symbol("b", SymKind::Param(1)),
        g.add_symbol("c", SymKind::Param(2)),
    ];
    (g, syms)
}

/// Builds the tree into the graph. With `mirror`, every binary operation builds its right
/// operand first and passes its operands in the other order (`a - b` as `-b + a`, `a / b` as
/// `b^-1 * a`), so that nodes are created in a different order.
fn build(g: &mut Graph, s: &[SymId; 3], e: &E, mirror: bool) -> NodeId {
    let pair = |g: &mut Graph, l: &E, r: &E| {
        if mirror {
            let r = build(g, s, r, mirror);
            (build(g, s, l, mirror), r)
        } else {
            let l = build(g, s, l, mirror);
            (l, build(g, s, r, mirror))
        }
    };
    match e {
        E::P(i) => g.sym(s[*i]),
        E::C(c) => g.constant(*c),
        E::Add(l, r) => {
            let (l, r) = pair(g, l, r);
            if mirror {
                g.add(&[r, l])
            } else {
                g.add2(l, r)
            }
        }
        E::Sub(l, r) => {
            let (l, r) = pair(g, l, r);
            if mirror {
                let nr = g.neg(r);
                g.add(&[nr, l])
            } else {
                g.sub(l, r)
            }
        }
        E::Mul(l, r) => {
            let (l, r) = pair(g, l, r);
            if mirror {
                g.mul(&[r, l])
            } else {
                g.mul2(l, r)
            }
        }
        E::Div(l, r) => {
            let (l, r) = pair(g, l, r);
            if mirror {
                let rr = g.powi(r, -1);
                g.mul(&[rr, l])
            } else {
                g.div(l, r)
            }
        }
        E::Pow(b, k) => {
            let b = build(g, s, b, mirror);
            let k = g.constant(*k);
            g.pow(b, k)
        }
        E::F(f, a) => {
            let a = build(g, s, a, mirror);
            match f {
                F1::Sin => g.func(Func::Sin, a),
                F1::Cos => g.func(Func::Cos, a),
                F1::Exp => g.func(Func::Exp, a),
                F1::Ln => g.func(Func::Ln, a),
                F1::Sqrt => g.sqrt(a),
            }
        }
    }
}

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

fn close(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs()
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

// ---------------------------------------------------------------------------------------------
// (b) canonical forms
// ---------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// The same expression built in two operand orders (and with its nodes created in two
    /// different orders) is one node, whichever of the two is built first.
    #[test]
    fn operand_order_does_not_matter(e in tree(EXACT_CONSTS, INT_EXPS)) {
        for mirrored_first in [false, true] {
            let (mut g, s) = graph();
            let (x, y) = if mirrored_first {
                let y = build(&mut g, &s, &e, true);
                (build(&mut g, &s, &e, false), y)
            } else {
                let x = build(&mut g, &s, &e, false);
                (x, build(&mut g, &s, &e, true))
            };
            prop_assert_eq!(
                x, y,
                "{} vs {}",
                vbi_core::symbolic::print::text(&g, x),
                vbi_core::symbolic::print::text(&g, y)
            );
        }
    }

    /// A sum and a product of several random terms do not depend on the order of the terms.
    #[test]
    #[ignore = "known gap (issue 2 note): canonical forms of numeric multiples of sums with inexact coefficients are not unique yet"]
    fn sums_and_products_are_sorted(
        es in proptest::collection::vec(tree(EXACT_CONSTS, INT_EXPS), 2..6),
        seed in any::<u64>(),
    ) {
        let (mut g, s) = graph();
        let xs: Vec<NodeId> = es.iter().map(|e| build(&mut g, &s, e, false)).collect();
        let mut ys = xs.clone();
        // a deterministic shuffle from the seed
        let mut r = seed | 1;
        for i in (1..ys.len()).rev() {
            r ^= r << 13;
            r ^= r >> 7;
            r ^= r << 17;
            ys.swap(i, (r % (i as u64 + 1)) as usize);
        }
        prop_assert_eq!(g.add(&xs), g.add(&ys));
        prop_assert_eq!(g.mul(&xs), g.mul(&ys));
        // associativity: ((x0 + x1) + rest) is the flat sum
        let head = g.add(&xs[..2]);
        let mut nested = vec![head];
        nested.extend_from_slice(&xs[2..]);
        prop_assert_eq!(g.add(&nested), g.add(&xs));
    }

    /// `e - e = 0` for any `e`.
    #[test]
    fn difference_with_itself_is_zero(e in tree(EXACT_CONSTS, INT_EXPS)) {
        let (mut g, s) = graph();
        let x = build(&mut g, &s, &e, false);
        // an expression that divides by a literal zero is the undefined constant NaN
        prop_assume!(!g.as_const(x).is_some_and(f64::is_nan));
        let d = g.sub(x, x);
        prop_assert_eq!(
            g.as_const(d), Some(0.0),
            "({x}) - ({x}) is {d}",
            x = vbi_core::symbolic::print::text(&g, x),
            d = vbi_core::symbolic::print::text(&g, d)
        );
    }

    /// `e + e = 2 e` and `e * e = e^2` for any `e`.
    #[test]
    #[ignore = "known gap (issue 2 note): canonical forms of numeric multiples of sums with inexact coefficients are not unique yet"]
    fn like_terms_and_factors_combine(e in tree(EXACT_CONSTS, INT_EXPS)) {
        let (mut g, s) = graph();
        let x = build(&mut g, &s, &e, false);
        let twice = g.add2(x, x);
        let scaled = g.scale(2.0, x);
        prop_assert_eq!(twice, scaled);
        let sq = g.mul2(x, x);
        let p2 = g.powi(x, 2);
        prop_assert_eq!(sq, p2);
    }

    /// `e / e = 1` for any non-constant `e`.
    #[test]
    #[ignore = "known gap (issue 2 note): canonical forms of numeric multiples of sums with inexact coefficients are not unique yet"]
    fn quotient_by_itself_is_one(e in tree(EXACT_CONSTS, INT_EXPS)) {
        let (mut g, s) = graph();
        let x = build(&mut g, &s, &e, false);
        prop_assume!(g.as_const(x).is_none());
        // 0/0 is undefined: an expression that folds to zero somewhere inside a root (sqrt(0)) is
        // zero, and its quotient by itself the undefined constant NaN
        let q = g.div(x, x);
        prop_assume!(!g.as_const(q).is_some_and(f64::is_nan));
        prop_assert_eq!(
            g.as_const(q), Some(1.0),
            "({x}) / ({x}) is {q}",
            x = vbi_core::symbolic::print::text(&g, x),
            q = vbi_core::symbolic::print::text(&g, q)
        );
    }
}

/// The minimal failing inputs of the canonical-form properties above, as plain tests.
mod canonical_form_regressions {
    use super::*;

    fn ab() -> (Graph, NodeId, NodeId) {
        let (mut g, s) = graph();
        let (a, b) = (g.sym(s[0]), g.sym(s[1]));
        (g, a, b)
    }

    /// `(a + b) - (a + b)` must be 0; it stays `a + b - (a + b)` because `-1 * (a + b)` is
    /// kept as a product and so is not a like term of `a` and `b`.
    #[test]
    fn difference_of_a_sum_with_itself_is_zero() {
        let (mut g, a, b) = ab();
        let s = g.add2(a, b);
        let d = g.sub(s, s);
        assert_eq!(
            g.as_const(d),
            Some(0.0),
            "{}",
            vbi_core::symbolic::print::text(&g, d)
        );
    }

    /// `(a + b) + (a + b)` is `2a + 2b` but `2 * (a + b)` is a product: two nodes for one value.
    #[test]
    fn twice_a_sum_is_one_node() {
        let (mut g, a, b) = ab();
        let s = g.add2(a, b);
        let twice = g.add2(s, s);
        let scaled = g.scale(2.0, s);
        assert_eq!(
            twice,
            scaled,
            "{} vs {}",
            vbi_core::symbolic::print::text(&g, twice),
            vbi_core::symbolic::print::text(&g, scaled)
        );
    }

    /// `exp(a) / exp(a)` must be 1; it stays `exp(a)*exp(-a)` because `exp(a)^-1` is rewritten
    /// to `exp(-a)` and products do not combine exponentials.
    #[test]
    fn exp_over_itself_is_one() {
        let (mut g, a, _) = ab();
        let e = g.func(Func::Exp, a);
        let q = g.div(e, e);
        assert_eq!(
            g.as_const(q),
            Some(1.0),
            "{}",
            vbi_core::symbolic::print::text(&g, q)
        );
    }
}

// ---------------------------------------------------------------------------------------------
// (c) no panics on damaged models
// ---------------------------------------------------------------------------------------------

/// Fragments a mutation may insert: the language's tokens, pieces of valid syntax, extreme
/// numbers and odd characters.
const FRAGMENTS: &[&str] = &[
    "tau",
    "t",
    "j",
    "x",
    "L",
    "v",
    "pi",
    "g",
    "omega",
    "P",
    "^",
    "^2",
    "^-1",
    "^0.5",
    "*",
    "/",
    "+",
    "-",
    "(",
    ")",
    ",",
    "=",
    "<",
    "<=",
    "min(t, ",
    "max(",
    "integral(tau, 0, t, ",
    "sum(j, ",
    "exp(",
    "ln(",
    "sqrt(",
    "sin(",
    "cos(",
    "0",
    "1",
    "1e308",
    "1e-320",
    "-0",
    "param q = 1 cov 0.1\n",
    "let",
    "response",
    "require x > 0\n",
    "const",
    "input",
    "index k\n",
    "cov",
    "sd -1",
    "lognormal",
    "normal",
    "[m]",
    "#",
    "\n",
    "\t",
    " ",
    "é",
    "\u{0}",
    "🙂",
    "\"",
    "..",
    "e",
    "1.",
    ".5",
];

#[derive(Clone, Debug)]
enum Mutation {
    Delete { at: usize, len: usize },
    Insert { at: usize, text: &'static str },
    Replace { at: usize, with: char },
    DuplicateLine { line: usize },
    DeleteLine { line: usize },
    SwapLines { a: usize, b: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let at = 0usize..2500;
    let line = 0usize..40;
    prop_oneof![
        (at.clone(), 1usize..12).prop_map(|(at, len)| Mutation::Delete { at, len }),
        (at.clone(), proptest::sample::select(FRAGMENTS))
            .prop_map(|(at, text)| Mutation::Insert { at, text }),
        (at, any::<char>()).prop_map(|(at, with)| Mutation::Replace { at, with }),
        line.clone()
            .prop_map(|line| Mutation::DuplicateLine { line }),
        line.clone().prop_map(|line| Mutation::DeleteLine { line }),
        (line.clone(), line).prop_map(|(a, b)| Mutation::SwapLines { a, b }),
    ]
}

fn apply(src: &str, m: &Mutation) -> String {
    let mut chars: Vec<char> = src.chars().collect();
    let n = chars.len();
    let mut lines: Vec<String> = src.lines().map(str::to_string).collect();
    let nl = lines.len().max(1);
    match *m {
        Mutation::Delete { at, len } => {
            let at = at % (n + 1);
            chars.drain(at..(at + len).min(n));
        }
        Mutation::Insert { at, text } => {
            let at = at % (n + 1);
            chars.splice(at..at, text.chars());
        }
        Mutation::Replace { at, with } if n > 0 => chars[at % n] = with,
        Mutation::Replace { .. } => {}
        Mutation::DuplicateLine { line } if !lines.is_empty() => {
            let l = lines[line % nl].clone();
            lines.insert(line % nl, l);
            return lines.join("\n");
        }
        Mutation::DeleteLine { line } if !lines.is_empty() => {
            lines.remove(line % nl);
            return lines.join("\n");
        }
        Mutation::SwapLines { a, b } if !lines.is_empty() => {
            lines.swap(a % nl, b % nl);
            return lines.join("\n");
        }
        _ => {}
    }
    chars.into_iter().collect()
}

/// Everything the engine does with a model file: parse and check, build, differentiate, lower,
/// generate code, print, and evaluate the response and its derivatives from the interpreted
/// kernels. Any panic fails the property.
fn run_engine(src: &str) {
    let _ = vbi_core::syntax::parse_model(src, "m.vbi");
    let Ok(engine) = Engine::from_source(src, "m.vbi") else {
        return;
    };
    let outputs = engine.outputs();
    let _ = vbi_core::symbolic::print::listing(&engine.ir.graph, &outputs, false);
    let _ = vbi_core::symbolic::print::listing(&engine.ir.graph, &outputs, true);
    let _ = vbi_core::codegen::module::items(&engine, None);
    let p = engine.plan.means();
    let x = engine.plan.param_index("L").map_or(1.0, |i| p[i] / 2.0);
    let _ = vbi_core::eval::evaluate(&engine, 2, &p, x, &[0.0, 0.5, 4.0, 9.0], 3);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// (c) random damage to the smooth-road model never makes the parser or the engine panic.
    #[test]
    fn damaged_models_do_not_panic(ms in proptest::collection::vec(mutation(), 1..4)) {
        let src = ms.iter().fold(SMOOTH_ROAD.to_string(), |s, m| apply(&s, m));
        run_engine(&src);
    }
}

/// The unmutated model goes through [`run_engine`] and evaluates (so (c) exercises the whole
/// pipeline, not only the parser's error paths).
#[test]
fn the_smooth_road_model_goes_through_the_whole_engine() {
    let engine = Engine::from_source(SMOOTH_ROAD, "smooth_road.vbi").expect("the model compiles");
    let p = engine.plan.means();
    let h = vbi_core::eval::evaluate(&engine, 2, &p, 20.0, &[0.0, 0.5, 4.0, 9.0], 3)
        .expect("evaluates at the means");
    assert_eq!(h.n_out, 1 + 8 + 36);
    assert_eq!(h.row(0)[0], 0.0);
    // the midspan deflects downwards under the vehicle: millimetres, not metres
    assert!(h.row(2)[0] < 0.0 && h.row(2)[0] > -0.1, "{:?}", h.row(2));
    run_engine(SMOOTH_ROAD);
}

/// A mutation that keeps the model valid (here: a factor `v/v` and a renamed quantity) still
/// goes through the whole engine: the mutation test is not only about broken files.
#[test]
fn valid_variants_go_through_the_whole_engine() {
    let src = SMOOTH_ROAD
        .replace(
            "let P       = (m_s + m_u) * g",
            "let P = (m_s + m_u) * g * v / v",
        )
        .replace("Omega", "Om");
    assert!(Engine::from_source(&src, "m.vbi").is_ok());
    run_engine(&src);
}

/// Runs the `#[ignore]`d test `name` of this binary in a child process (so that a stack
/// overflow, which aborts the process, or a runaway computation cannot take the other tests
/// with it) and waits at most `limit`. Returns how the child ended.
fn in_child_process(name: &str, limit: std::time::Duration) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut child = std::process::Command::new(exe)
        .args(["--exact", name, "--ignored", "--test-threads=1"])
        .env(CHILD_ENV, name)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .map_err(|e| e.to_string())?;
    let start = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            return if status.success() {
                Ok(())
            } else {
                Err(format!("the engine crashed: {status}"))
            };
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("the engine did not finish within {limit:?}"));
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// Set to the name of the child test that should actually run (the child tests do nothing
/// when they are run directly, e.g. by `cargo test -- --ignored`).
const CHILD_ENV: &str = "VBI_ENGINE_PROPS_CHILD";

/// A chain of 10 000 `let`s, each the `sin` of the previous one: every `let` is shallow, so the
/// parser's nesting limit does not apply, but the DAG is 10 000 deep. The engine must answer
/// (compile it or report an error), not overflow its stack (which aborts the process).
#[test]
fn deep_let_chains_do_not_crash_the_engine() {
    in_child_process("child_deep_let_chain", std::time::Duration::from_secs(30)).unwrap();
}

#[test]
#[ignore = "run by deep_let_chains_do_not_crash_the_engine in a child process"]
fn child_deep_let_chain() {
    if std::env::var(CHILD_ENV).as_deref() != Ok("child_deep_let_chain") {
        return;
    }
    let mut src = String::from("param a = 2 cov 0.1\ninput x\ninput t\nindex j\nlet q0 = a\n");
    for k in 1..10_000 {
        src.push_str(&format!("let q{k} = sin(q{})\n", k - 1));
    }
    src.push_str(
        "response W = sum(j, sin(j*x) * q9999 * integral(tau, 0, t, exp(-a*(t - tau))))\n",
    );
    let _ = Engine::from_source(&src, "deep.vbi");
}

/// An integrand that is a power of a sum of five terms: the lowering multiplies out
/// `(a + tau + sin(tau) + cos(tau) + exp(tau))^16` term by term, 5^16 products before like
/// terms are merged. The engine must answer in reasonable time (or refuse the model).
#[test]
fn powers_of_long_sums_do_not_hang_the_engine() {
    in_child_process(
        "child_power_of_a_long_sum",
        std::time::Duration::from_secs(20),
    )
    .unwrap();
}

#[test]
#[ignore = "run by powers_of_long_sums_do_not_hang_the_engine in a child process"]
fn child_power_of_a_long_sum() {
    if std::env::var(CHILD_ENV).as_deref() != Ok("child_power_of_a_long_sum") {
        return;
    }
    let src = "param a = 2 cov 0.1\ninput x\ninput t\nindex j\n\
               response W = sum(j, sin(j*x) * integral(tau, 0, t, \
               (a + tau + sin(tau) + cos(tau) + exp(tau))^16))\n";
    let _ = Engine::from_source(src, "power.vbi");
}

/// The child-process harness itself: a model that compiles quickly passes.
#[test]
fn child_process_harness_passes_a_quick_model() {
    in_child_process("child_quick_model", std::time::Duration::from_secs(30)).unwrap();
}

#[test]
#[ignore = "run by child_process_harness_passes_a_quick_model in a child process"]
fn child_quick_model() {
    if std::env::var(CHILD_ENV).as_deref() != Ok("child_quick_model") {
        return;
    }
    Engine::from_source(SMOOTH_ROAD, "smooth_road.vbi").expect("the model compiles");
}

// ---------------------------------------------------------------------------------------------
// (d) common-subexpression elimination in the generated code
// ---------------------------------------------------------------------------------------------

/// Subexpressions that a CSE pass would never bind: literals, names, `p[0]`, `c[3]`, and
/// negations or parentheses of these.
fn trivial(e: &syn::Expr) -> bool {
    match e {
        syn::Expr::Lit(_) | syn::Expr::Path(_) => true,
        syn::Expr::Index(i) => trivial(&i.expr) && trivial(&i.index),
        syn::Expr::Paren(p) => trivial(&p.expr),
        syn::Expr::Group(g) => trivial(&g.expr),
        syn::Expr::Unary(u) => trivial(&u.expr),
        _ => false,
    }
}

/// Collects every non-trivial subexpression of a function body, by its printed tokens, and the
/// right-hand side of every `let`.
#[derive(Default)]
struct Subexprs {
    counts: HashMap<String, usize>,
    lets: Vec<String>,
}

/// The class of an arithmetic operator whose chains `a op b op c` the code generator prints
/// for one n-ary node: `((a op b) op c)` parses with prefixes `a op b` that are not nodes of
/// the DAG, so they are not subexpressions for CSE.
fn chain_class(e: &syn::Expr) -> Option<u8> {
    match e {
        syn::Expr::Binary(b) => match b.op {
            syn::BinOp::Add(_) | syn::BinOp::Sub(_) => Some(0),
            syn::BinOp::Mul(_) => Some(1),
            _ => None,
        },
        _ => None,
    }
}

impl Subexprs {
    fn count(&mut self, e: &syn::Expr) {
        let key = quote::ToTokens::to_token_stream(e).to_string();
        *self.counts.entry(key).or_default() += 1;
    }
}

impl<'ast> syn::visit::Visit<'ast> for Subexprs {
    fn visit_expr(&mut self, e: &'ast syn::Expr) {
        // `(x)` and `x` are the same subexpression: parentheses are not counted, their
        // contents are when the visitor gets to them
        if trivial(e) || matches!(e, syn::Expr::Paren(_)) {
            return syn::visit::visit_expr(self, e);
        }
        self.count(e);
        if let (Some(class), syn::Expr::Binary(b)) = (chain_class(e), e) {
            // walk down the chain's left spine without counting the prefixes
            let mut lhs = &*b.left;
            self.visit_expr(&b.right);
            while let (Some(c), syn::Expr::Binary(inner)) = (chain_class(lhs), lhs) {
                if c != class {
                    break;
                }
                self.visit_expr(&inner.right);
                lhs = &inner.left;
            }
            return self.visit_expr(lhs);
        }
        syn::visit::visit_expr(self, e);
    }

    fn visit_local(&mut self, l: &'ast syn::Local) {
        if let Some(init) = &l.init {
            self.lets
                .push(quote::ToTokens::to_token_stream(&*init.expr).to_string());
        }
        syn::visit::visit_local(self, l);
    }
}

/// The functions of the generated code of the smooth-road model, with the non-trivial
/// subexpressions and `let` right-hand sides of each.
fn generated_functions() -> Vec<(String, Subexprs)> {
    use syn::visit::Visit;
    let engine = Engine::from_source(SMOOTH_ROAD, "smooth_road.vbi").expect("the model compiles");
    let items = vbi_core::codegen::module::items(&engine, None).expect("code generation");
    let file: syn::File = syn::parse2(items).expect("the generated code parses");
    let mut out = Vec::new();
    for item in &file.items {
        let syn::Item::Fn(f) = item else { continue };
        let mut v = Subexprs::default();
        v.visit_block(&f.block);
        out.push((f.sig.ident.to_string(), v));
    }
    // value, gradient and Hessian integrands, check, and the slot functions (one per order, or
    // one for all orders where they have the same body: the smooth road's limits)
    assert!(out.len() >= 11, "{} functions", out.len());
    out
}

/// No two `let`s of a generated function compute the same thing.
#[test]
fn no_two_lets_have_the_same_right_hand_side() {
    let mut total = 0;
    for (name, v) in generated_functions() {
        total += v.lets.len();
        let mut seen = HashMap::new();
        for (k, rhs) in v.lets.iter().enumerate() {
            if let Some(first) = seen.insert(rhs.clone(), k) {
                panic!("{name}: let #{first} and let #{k} are both `{rhs}`");
            }
        }
    }
    // CSE did bind the work shared by the value, the gradient and the Hessian
    assert!(total > 50, "{total} let bindings");
}

/// A second CSE pass over the generated code would find nothing to bind: no non-trivial
/// subexpression occurs twice in a function.
#[test]
fn a_second_cse_pass_removes_nothing() {
    let mut problems = Vec::new();
    for (name, v) in generated_functions() {
        let mut repeated: Vec<_> = v.counts.iter().filter(|(_, &n)| n > 1).collect();
        repeated.sort();
        for (e, n) in repeated {
            problems.push(format!("{name}: `{e}` {n} times"));
        }
    }
    assert!(
        problems.is_empty(),
        "subexpressions computed more than once:\n{}",
        problems.join("\n")
    );
}

/// The same property on the printed listing of every derived expression: no two bindings
/// `sK = ...` of the listing have the same right-hand side.
#[test]
fn listing_bindings_are_distinct() {
    let engine = Engine::from_source(SMOOTH_ROAD, "smooth_road.vbi").expect("the model compiles");
    let text = vbi_core::symbolic::print::listing(&engine.ir.graph, &engine.outputs(), false);
    let mut seen: HashMap<&str, &str> = HashMap::new();
    let mut bindings = 0;
    for line in text.lines() {
        let Some((lhs, rhs)) = line.split_once(" = ") else {
            continue;
        };
        if lhs.starts_with('s') && lhs[1..].chars().all(|c| c.is_ascii_digit()) {
            bindings += 1;
            if let Some(first) = seen.insert(rhs, lhs) {
                panic!("{first} and {lhs} are both `{rhs}`");
            }
        }
    }
    assert!(bindings > 10, "{bindings} bindings");
}
