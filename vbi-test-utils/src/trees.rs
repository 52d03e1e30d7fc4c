//! Random expression trees over three parameters `a`, `b`, `c` (proptest strategies), and
//! their construction in a [`Graph`] in either operand order: the inputs of the property tests
//! of the symbolic engine (derivatives against dual numbers, canonical forms).

use proptest::prelude::*;
use vbi_core::symbolic::graph::{Func, Graph, NodeId, SymId, SymKind};

/// A function of one argument in a tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum F1 {
    Sin,
    Cos,
    Exp,
    Ln,
    Sqrt,
}

/// An expression tree over the parameters `a`, `b`, `c`, before it is hash-consed.
#[derive(Clone, Debug)]
pub enum E {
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
pub fn tree(consts: &'static [f64], exps: &'static [f64]) -> impl Strategy<Value = E> {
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
pub const CONSTS: &[f64] = &[0.0, 0.5, 1.0, 1.5, 2.0, 3.0, -1.0, -2.5];
pub const EXPS: &[f64] = &[
    -3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, -1.5, -0.5, 0.5, 1.5, 2.5,
];

/// The canonical-form tests use powers of two and integer exponents only, so that every
/// constant folding is exact and cannot depend on the order of the operands through rounding.
pub const EXACT_CONSTS: &[f64] = &[0.5, 1.0, 2.0, 4.0, -1.0, -2.0];
pub const INT_EXPS: &[f64] = &[-2.0, -1.0, 0.0, 1.0, 2.0, 3.0];

/// A graph with the three parameter symbols.
pub fn graph() -> (Graph, [SymId; 3]) {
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
pub fn build(g: &mut Graph, s: &[SymId; 3], e: &E, mirror: bool) -> NodeId {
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
