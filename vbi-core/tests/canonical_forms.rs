//! Property tests of the canonical forms of the symbolic graph (proptest, bounded case counts):
//! the same expression built in two operand orders is one node; `e - e`, `e + e`, `e * e`,
//! `e / e` simplify; and the minimal failing inputs of the known gaps as plain tests.

use proptest::prelude::*;
use vbi_core::symbolic::graph::{Func, Graph, NodeId};
use vbi_test_utils::trees::{build, graph, tree, EXACT_CONSTS, INT_EXPS};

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
