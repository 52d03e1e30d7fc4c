//! Symbolic differentiation on the DAG, memoised per (node, symbol) so that shared
//! subexpressions are differentiated once and the result stays a DAG (no expression swell).
//!
//! Rules beyond the elementary ones:
//! - `sum(j, body)`: the derivative goes inside.
//! - `integral(tau, lo, hi, f)` (Leibniz):
//!   `d/dp = integral(tau, lo, hi, df/dp) + f(hi) * dhi/dp - f(lo) * dlo/dp`, with `f(hi)` the
//!   body with `tau` replaced by `hi`. The boundary terms are always formed; they vanish only when
//!   the algebra makes them vanish.
//! - `if a <= b {x} else {y}` (so `min`, `max`): piecewise, `if a <= b {dx} else {dy}`: exact
//!   everywhere except on the switching surface `a = b`, where the left branch is taken.
//! - Total derivatives ([`Differ::with_rates`]): symbols that are functions of the variable
//!   (a coupled model's states, functions of time) differentiate to their given rates
//!   (`d ys/dt = ys'`, `d ys'/dt` = the right-hand side of the equation of `ys''`).

use std::collections::HashMap;

use super::graph::{Func, Graph, Node, NodeId, SymId};

/// Differentiates with memo tables that persist across calls (one per graph).
#[derive(Default)]
pub struct Differ {
    memo: HashMap<(NodeId, SymId), NodeId>,
    subst_memo: HashMap<(NodeId, SymId, NodeId), NodeId>,
    /// Symbols that depend on the variable of differentiation, with their derivatives (empty:
    /// every symbol other than the variable is independent of it).
    rates: Vec<(SymId, NodeId)>,
}

impl Differ {
    /// A differentiator with empty memo tables.
    pub fn new() -> Self {
        Self::default()
    }

    /// A differentiator of total derivatives: `d s / d wrt = rate` for each `(s, rate)` of
    /// `rates` (say a state and its time derivative), whatever `wrt` is. Use one such
    /// differentiator for one variable only (its memo table assumes the rates belong to it).
    pub fn with_rates(rates: Vec<(SymId, NodeId)>) -> Self {
        Differ {
            rates,
            ..Self::default()
        }
    }

    /// Whether `node` depends on `wrt`, directly or through a symbol with a rate.
    fn depends(&self, g: &Graph, node: NodeId, wrt: SymId) -> bool {
        g.depends_on(node, wrt) || self.rates.iter().any(|&(s, _)| g.depends_on(node, s))
    }

    /// `d node / d wrt`.
    pub fn diff(&mut self, g: &mut Graph, node: NodeId, wrt: SymId) -> NodeId {
        if !self.depends(g, node, wrt) {
            return g.zero();
        }
        if let Some(&d) = self.memo.get(&(node, wrt)) {
            return d;
        }
        let d = match g.node(node).clone() {
            Node::Const(_) => g.zero(),
            Node::Sym(s) => {
                if s == wrt {
                    g.one()
                } else if let Some(&(_, rate)) = self.rates.iter().find(|&&(r, _)| r == s) {
                    rate
                } else {
                    g.zero()
                }
            }
            Node::Add(xs) => {
                let ds: Vec<NodeId> = xs.iter().map(|&x| self.diff(g, x, wrt)).collect();
                g.add(&ds)
            }
            Node::Mul(xs) => {
                let mut terms = Vec::with_capacity(xs.len());
                for i in 0..xs.len() {
                    let di = self.diff(g, xs[i], wrt);
                    if g.as_const(di) == Some(0.0) {
                        continue;
                    }
                    let mut fs: Vec<NodeId> = Vec::with_capacity(xs.len());
                    fs.extend(
                        xs.iter()
                            .enumerate()
                            .filter(|&(k, _)| k != i)
                            .map(|(_, &x)| x),
                    );
                    fs.push(di);
                    terms.push(g.mul(&fs));
                }
                g.add(&terms)
            }
            Node::Pow(b, e) => {
                let db = self.diff(g, b, wrt);
                if !self.depends(g, e, wrt) {
                    // e * b^(e-1) * db
                    let m1 = g.constant(-1.0);
                    let em1 = g.add2(e, m1);
                    let p = g.pow(b, em1);
                    g.mul(&[e, p, db])
                } else {
                    // b^e * (de * ln b + e * db / b)
                    let de = self.diff(g, e, wrt);
                    let ln_b = g.func(Func::Ln, b);
                    let t1 = g.mul2(de, ln_b);
                    let q = g.div(db, b);
                    let t2 = g.mul2(e, q);
                    let s = g.add2(t1, t2);
                    g.mul2(node, s)
                }
            }
            Node::Func(f, a) => {
                let da = self.diff(g, a, wrt);
                let outer = match f {
                    Func::Sin => g.func(Func::Cos, a),
                    Func::Cos => {
                        let s = g.func(Func::Sin, a);
                        g.neg(s)
                    }
                    Func::Exp => node,
                    Func::Ln => g.recip(a),
                    Func::Road(n) => g.func(Func::Road(n.saturating_add(1)), a),
                };
                g.mul2(outer, da)
            }
            Node::IfLe { a, b, then, other } => {
                let dt = self.diff(g, then, wrt);
                let de = self.diff(g, other, wrt);
                g.if_le(a, b, dt, de)
            }
            Node::Sum { index, body } => {
                let db = self.diff(g, body, wrt);
                g.sum(index, db)
            }
            Node::Integral { var, lo, hi, body } => {
                let db = self.diff(g, body, wrt);
                let inner = g.integral(var, lo, hi, db);
                let dhi = self.diff(g, hi, wrt);
                let dlo = self.diff(g, lo, wrt);
                let f_hi = self.subst(g, body, var, hi);
                let f_lo = self.subst(g, body, var, lo);
                let up = g.mul2(f_hi, dhi);
                let down = g.mul2(f_lo, dlo);
                let down = g.neg(down);
                g.add(&[inner, up, down])
            }
        };
        self.memo.insert((node, wrt), d);
        d
    }

    /// `node` with the symbol `s` replaced by `by`, rebuilt in canonical form.
    pub fn subst(&mut self, g: &mut Graph, node: NodeId, s: SymId, by: NodeId) -> NodeId {
        if !g.depends_on(node, s) {
            return node;
        }
        if let Some(&r) = self.subst_memo.get(&(node, s, by)) {
            return r;
        }
        let r = match g.node(node).clone() {
            Node::Const(_) => node,
            Node::Sym(x) => {
                if x == s {
                    by
                } else {
                    node
                }
            }
            Node::Add(xs) => {
                let v: Vec<NodeId> = xs.iter().map(|&x| self.subst(g, x, s, by)).collect();
                g.add(&v)
            }
            Node::Mul(xs) => {
                let v: Vec<NodeId> = xs.iter().map(|&x| self.subst(g, x, s, by)).collect();
                g.mul(&v)
            }
            Node::Pow(b, e) => {
                let b = self.subst(g, b, s, by);
                let e = self.subst(g, e, s, by);
                g.pow(b, e)
            }
            Node::Func(f, a) => {
                let a = self.subst(g, a, s, by);
                g.func(f, a)
            }
            Node::IfLe { a, b, then, other } => {
                let a = self.subst(g, a, s, by);
                let b = self.subst(g, b, s, by);
                let then = self.subst(g, then, s, by);
                let other = self.subst(g, other, s, by);
                g.if_le(a, b, then, other)
            }
            Node::Sum { index, body } => {
                let body = self.subst(g, body, s, by);
                g.sum(index, body)
            }
            Node::Integral { var, lo, hi, body } => {
                let lo = self.subst(g, lo, s, by);
                let hi = self.subst(g, hi, s, by);
                let body = self.subst(g, body, s, by);
                g.integral(var, lo, hi, body)
            }
        };
        self.subst_memo.insert((node, s, by), r);
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::symbolic::graph::SymKind;

    #[test]
    fn product_and_chain_rule() {
        let mut g = Graph::new();
        let xs = g.add_symbol("x", SymKind::Param(0));
        let x = g.sym(xs);
        let x2 = g.powi(x, 2);
        let s = g.func(Func::Sin, x2);
        let mut d = Differ::new();
        let ds = d.diff(&mut g, s, xs);
        // d sin(x^2) = 2 x cos(x^2)
        let c = g.func(Func::Cos, x2);
        let two = g.constant(2.0);
        let expect = g.mul(&[two, x, c]);
        assert_eq!(ds, expect);
    }

    #[test]
    fn leibniz_term_appears_when_limit_depends_on_parameter() {
        let mut g = Graph::new();
        let ps = g.add_symbol("a", SymKind::Param(0));
        let tau = g.add_symbol("tau", SymKind::Bound);
        let a = g.sym(ps);
        let t = g.sym(tau);
        let zero = g.zero();
        let body = g.func(Func::Exp, t);
        let int = g.integral(tau, zero, a, body);
        let mut d = Differ::new();
        let di = d.diff(&mut g, int, ps);
        // d/da int_0^a e^tau dtau = e^a
        let ea = g.func(Func::Exp, a);
        assert_eq!(di, ea);
    }
}
