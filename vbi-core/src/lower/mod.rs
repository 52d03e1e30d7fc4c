//! Lowering: from the derived expressions to what the numerics evaluate over a time grid.
//!
//! Each output (the response, each gradient entry, each Hessian entry) is a sum over modes. Its
//! per-mode body is split into
//! - **integrals**, each written in closed-form-ready shape: a sum of terms
//!   `coef * t^k * tau^p * prod_i osc_i(rate_t_i * t + rate_tau_i * tau + phase_i)` with
//!   `osc in {exp, cos, sin}` and every `coef`, `rate`, `phase` free of `t` and `tau`; the numerics
//!   expand the oscillators into complex exponentials and integrate exactly
//!   ([`crate::eval::expint`]), so a time history costs O(number of time points);
//! - **coefficient slots**: every expression free of `t` and of the integrals (term coefficients,
//!   rates, phases, and the loop-invariant parts of the outer expressions), evaluated once per mode
//!   and parameter point;
//! - **limit slots**: the integration limits (functions of the parameters and `t`);
//! - **outer expressions**: the per-mode bodies with each integral replaced by a symbol for its
//!   value, evaluated at every time point.
//!
//! Everything is ordered by derivative order (value, then gradient, then Hessian), so that the
//! slots an order needs are a prefix of the slots of the next one.

pub mod cache;
pub mod coupled;
pub mod plan;
pub mod system;

use std::collections::HashMap;

use crate::symbolic::build::{Derived, ModelIr};
use crate::symbolic::graph::{Func, Graph, Node, NodeId, SymId, SymKind};

/// The kind of an oscillating factor of an integrand term.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum OscKind {
    /// `exp(arg)`.
    Exp,
    /// `cos(arg)`.
    Cos,
    /// `sin(arg)`.
    Sin,
    /// The n-th derivative of the road profile, a bank of cosines given at run time.
    Road(u8),
}

/// `kind(rate_t * t + rate_tau * tau + phase)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Osc {
    pub kind: OscKind,
    pub rate_t: NodeId,
    pub rate_tau: NodeId,
    pub phase: NodeId,
}

/// `coef * t^t_pow * tau^tau_pow * prod(osc)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    pub coef: NodeId,
    pub t_pow: u32,
    pub tau_pow: u32,
    pub osc: Vec<Osc>,
}

/// One integral in closed-form-ready shape.
#[derive(Clone, Debug, PartialEq)]
pub struct LoweredIntegral {
    /// The integral node it came from.
    pub node: NodeId,
    pub var: SymId,
    pub lo: NodeId,
    pub hi: NodeId,
    pub terms: Vec<Term>,
}

/// What cannot be lowered, with the offending subexpression printed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LowerError {
    /// An output (the response or a derivative) that is not a sum of mode sums `sum(j, ...)`
    /// times factors free of the mode index.
    #[error("the response must be a sum over modes, sum({index}, ...): cannot lower `{expr}`")]
    NotAModeSum {
        /// The mode index's name.
        index: String,
        /// The subexpression that is not a mode sum.
        expr: String,
    },
    /// An integrand that is not a sum of terms `coef * t^k * tau^p` times exponentials, cosines,
    /// sines and road-profile factors whose arguments are linear in `t` and `tau`.
    #[error(
        "the integrand is not an exponential-trigonometric polynomial in (t, {var}), so it has no \
         closed form here: `{expr}`"
    )]
    NotClosedForm {
        /// The integration variable's name.
        var: String,
        /// The integrand.
        expr: String,
    },
    /// An integral whose integrand or limits contain another integral or a mode sum.
    #[error("an integral may not be nested inside another one or inside its limits: `{expr}`")]
    Nested {
        /// The outer integral.
        expr: String,
    },
    /// A row of a coupled model (equation, response or summand) that is not affine in the
    /// states, the mode sums and the road inputs.
    #[error("{row}: not linear in the states, mode sums and road inputs: `{expr}`")]
    NotLinear {
        /// The row: `the equation of ys''`, `the response W`, `the summand of sum(j, ...)`.
        row: String,
        /// The smallest subexpression that is not affine.
        expr: String,
    },
    /// A mode sum over another index, or one with a sum inside read by an equation (only a
    /// response may read one: [`SystemPlan::late_sums`](system::SystemPlan::late_sums)).
    #[error(
        "{row}: a mode sum inside a mode sum is not supported here (only a response may read \
         one): `{expr}`"
    )]
    NestedSum {
        /// The row it is found in.
        row: String,
        /// The sums.
        expr: String,
    },
    /// A family's member (`q[j]`) outside a mode sum in a global row, where no mode is given.
    #[error(
        "{row}: `{state}` is one mode's state; outside that mode's own equation it may only be \
         used inside a mode sum sum({index}, ...)"
    )]
    MemberOutsideSum {
        /// The row.
        row: String,
        /// The member state, e.g. `q[j]`.
        state: String,
        /// The mode index's name.
        index: String,
    },
    /// A global row that depends on the mode index outside a mode sum.
    #[error("{row}: depends on the mode index '{index}' outside a mode sum: `{expr}`")]
    IndexOutsideSum {
        /// The row.
        row: String,
        /// The mode index's name.
        index: String,
        /// The row as built.
        expr: String,
    },
    /// A road input whose argument depends on something other than the parameters, `x` and `t`.
    #[error("{row}: the road's argument may depend only on the parameters, x and t: `{expr}`")]
    RoadArgument {
        /// The row.
        row: String,
        /// The road call.
        expr: String,
    },
    /// An integrand whose expansion exceeds `MAX_TERMS` terms.
    #[error(
        "the integrand expands into more than {max} terms of closed-form shape; simplify it: `{expr}`"
    )]
    TooManyTerms {
        /// The limit, `MAX_TERMS`.
        max: usize,
        /// The integrand.
        expr: String,
    },
}

/// The lowered model: integrals, slots and outer expressions for orders 0 (value), 1 (value and
/// gradient) and 2 (value, gradient and Hessian).
#[derive(Clone, Debug)]
pub struct Lowered {
    /// The integrals of the per-mode bodies, those the value uses first, then the gradient's,
    /// then the Hessian's.
    pub integrals: Vec<LoweredIntegral>,
    /// The symbol standing for each integral's value in the outer expressions.
    pub int_syms: Vec<SymId>,
    /// Coefficient slots: expressions of the parameters, `x` and `j`.
    pub coefs: Vec<NodeId>,
    /// Limit slots: expressions of the parameters, `x`, `t` and `j`.
    pub limits: Vec<NodeId>,
    /// Outer per-mode expressions: `[value, grad..., hess...]`.
    pub outer: Vec<NodeId>,
    /// For each order 0, 1, 2: how many integrals, coefficient slots, limit slots and outer
    /// expressions it needs (prefixes of the lists above).
    pub n_integrals: [usize; 3],
    /// For each order 0, 1, 2: how many coefficient slots it needs (a prefix of `coefs`).
    pub n_coefs: [usize; 3],
    /// For each order 0, 1, 2: how many limit slots it needs (a prefix of `limits`).
    pub n_limits: [usize; 3],
    /// For each order 0, 1, 2: how many outer expressions it needs (a prefix of `outer`).
    pub n_outer: [usize; 3],
    /// Coefficient slot of each hoisted (loop-invariant) node of the outer expressions.
    pub hoisted: HashMap<NodeId, usize>,
    /// Sums and products of the outer expressions with several loop-invariant operands: the
    /// slot holding the sum or product of those operands, and the remaining (varying) operands.
    /// Code generation emits `c[slot] * v1 * ...` for them; the value is the node's own.
    pub split: HashMap<NodeId, (usize, Vec<NodeId>)>,
}

impl Lowered {
    /// For each outer expression (`[value, grad..., hess...]`), whether it does not depend on
    /// the time `t` (the model's time symbol): the per-output metadata
    /// [`Kernels::output_time_free`](plan::Kernels::output_time_free) that code generation
    /// emits and the run-time engine answers, from the same expressions. An expression that
    /// does not depend on `t` is computed without reading it; the Leibniz terms of a limit
    /// `min(t, L/v)` make the derivatives by `L` and `v` depend on it.
    pub fn outputs_time_free(&self, g: &Graph, t: SymId) -> Vec<bool> {
        self.outer.iter().map(|&n| !g.depends_on(n, t)).collect()
    }
}

/// The most terms an integrand may expand into.
pub const MAX_TERMS: usize = 4096;

struct Lowerer<'a> {
    g: &'a mut Graph,
    t: SymId,
    j: SymId,
    /// Set when an expansion exceeded [`MAX_TERMS`].
    too_many: bool,
}

impl Lowerer<'_> {
    fn text(&self, n: NodeId) -> String {
        crate::symbolic::print::text(self.g, n)
    }

    /// The per-mode body `b` of `e = sum(j, b)`.
    fn mode_body(&mut self, e: NodeId) -> Result<NodeId, LowerError> {
        match self.g.node(e).clone() {
            Node::Const(_) if self.g.as_const(e) == Some(0.0) => Ok(e),
            Node::Sum { index, body } if index == self.j => Ok(body),
            Node::Add(xs) => {
                let mut v = Vec::with_capacity(xs.len());
                for &x in xs.iter() {
                    v.push(self.mode_body(x)?);
                }
                Ok(self.g.add(&v))
            }
            Node::Mul(xs) => {
                let (sums, rest): (Vec<NodeId>, Vec<NodeId>) =
                    xs.iter().partition(|&&x| contains_sum(self.g, x));
                if sums.len() == 1 && rest.iter().all(|&r| !self.g.depends_on(r, self.j)) {
                    let b = self.mode_body(sums[0])?;
                    let mut all = rest;
                    all.push(b);
                    Ok(self.g.mul(&all))
                } else {
                    Err(self.not_sum(e))
                }
            }
            _ => Err(self.not_sum(e)),
        }
    }

    fn not_sum(&self, e: NodeId) -> LowerError {
        LowerError::NotAModeSum {
            index: self.g.symbol(self.j).name.clone(),
            expr: self.text(e),
        }
    }

    /// `(rate_t, rate_tau, phase)` of an expression linear in `t` and `tau`.
    fn linear(&mut self, e: NodeId, tau: SymId) -> Option<(NodeId, NodeId, NodeId)> {
        let vars = [self.t, tau];
        if !self.g.depends_on_any(e, &vars) {
            let z = self.g.zero();
            return Some((z, z, e));
        }
        match self.g.node(e).clone() {
            Node::Sym(s) => {
                let (z, o) = (self.g.zero(), self.g.one());
                Some(if s == self.t { (o, z, z) } else { (z, o, z) })
            }
            Node::Add(xs) => {
                let (mut a, mut b, mut c) = (vec![], vec![], vec![]);
                for &x in xs.iter() {
                    let (p, q, r) = self.linear(x, tau)?;
                    a.push(p);
                    b.push(q);
                    c.push(r);
                }
                Some((self.g.add(&a), self.g.add(&b), self.g.add(&c)))
            }
            Node::Mul(xs) => {
                let (dep, free): (Vec<NodeId>, Vec<NodeId>) =
                    xs.iter().partition(|&&x| self.g.depends_on_any(x, &vars));
                if dep.len() != 1 {
                    return None;
                }
                let (p, q, r) = self.linear(dep[0], tau)?;
                let c = self.g.mul(&free);
                Some((self.g.mul2(c, p), self.g.mul2(c, q), self.g.mul2(c, r)))
            }
            _ => None,
        }
    }

    /// The integrand as a sum of terms.
    fn terms(&mut self, e: NodeId, tau: SymId) -> Option<Vec<Term>> {
        let vars = [self.t, tau];
        if !self.g.depends_on_any(e, &vars) {
            return Some(vec![Term {
                coef: e,
                t_pow: 0,
                tau_pow: 0,
                osc: vec![],
            }]);
        }
        let one = self.g.one();
        match self.g.node(e).clone() {
            Node::Sym(s) => Some(vec![Term {
                coef: one,
                t_pow: u32::from(s == self.t),
                tau_pow: u32::from(s == tau),
                osc: vec![],
            }]),
            Node::Add(xs) => {
                let mut all = Vec::new();
                for &x in xs.iter() {
                    all.extend(self.terms(x, tau)?);
                }
                Some(all)
            }
            Node::Mul(xs) => {
                let mut acc = vec![Term {
                    coef: one,
                    t_pow: 0,
                    tau_pow: 0,
                    osc: vec![],
                }];
                for &x in xs.iter() {
                    let ts = self.terms(x, tau)?;
                    acc = self.product(&acc, &ts)?;
                }
                Some(acc)
            }
            Node::Pow(b, ex) => {
                let n = self.g.as_const(ex)?;
                if n < 0.0 || n.fract() != 0.0 || n > 16.0 {
                    return None;
                }
                let base = self.terms(b, tau)?;
                let mut acc = vec![Term {
                    coef: one,
                    t_pow: 0,
                    tau_pow: 0,
                    osc: vec![],
                }];
                for _ in 0..n as u32 {
                    acc = self.product(&acc, &base)?;
                }
                Some(acc)
            }
            Node::Func(f, a) => {
                let kind = match f {
                    Func::Exp => OscKind::Exp,
                    Func::Cos => OscKind::Cos,
                    Func::Sin => OscKind::Sin,
                    Func::Road(n) => OscKind::Road(n),
                    Func::Ln => return None,
                };
                let (rate_t, rate_tau, phase) = self.linear(a, tau)?;
                Some(vec![Term {
                    coef: one,
                    t_pow: 0,
                    tau_pow: 0,
                    osc: vec![Osc {
                        kind,
                        rate_t,
                        rate_tau,
                        phase,
                    }],
                }])
            }
            _ => None,
        }
    }

    /// The product of two sums of terms, like terms merged; `None` past [`MAX_TERMS`] (and
    /// `self.too_many` set), so that no integrand can make the expansion explode.
    fn product(&mut self, a: &[Term], b: &[Term]) -> Option<Vec<Term>> {
        if a.len() * b.len() > MAX_TERMS {
            self.too_many = true;
            return None;
        }
        let mut out = Vec::with_capacity(a.len() * b.len());
        for x in a {
            for y in b {
                let mut osc = x.osc.clone();
                osc.extend_from_slice(&y.osc);
                osc.sort();
                out.push(Term {
                    coef: self.g.mul2(x.coef, y.coef),
                    t_pow: x.t_pow + y.t_pow,
                    tau_pow: x.tau_pow + y.tau_pow,
                    osc,
                });
            }
        }
        let merged = self.merge(out);
        if merged.len() > MAX_TERMS {
            self.too_many = true;
            return None;
        }
        Some(merged)
    }

    /// Merges terms of the same shape, keeping first-seen order; drops zero terms.
    fn merge(&mut self, terms: Vec<Term>) -> Vec<Term> {
        let mut out: Vec<Term> = Vec::new();
        for t in terms {
            match out
                .iter_mut()
                .find(|o| o.t_pow == t.t_pow && o.tau_pow == t.tau_pow && o.osc == t.osc)
            {
                Some(o) => o.coef = self.g.add2(o.coef, t.coef),
                None => out.push(t),
            }
        }
        out.retain(|t| self.g.as_const(t.coef) != Some(0.0));
        out
    }
}

fn contains_sum(g: &Graph, e: NodeId) -> bool {
    g.topo(&[e])
        .iter()
        .any(|&n| matches!(g.node(n), Node::Sum { .. }))
}

/// Rebuilds `e` with the nodes of `map` replaced (memoised).
fn replace(
    g: &mut Graph,
    e: NodeId,
    map: &HashMap<NodeId, NodeId>,
    memo: &mut HashMap<NodeId, NodeId>,
) -> NodeId {
    if let Some(&r) = map.get(&e) {
        return r;
    }
    if let Some(&r) = memo.get(&e) {
        return r;
    }
    let r = match g.node(e).clone() {
        Node::Const(_) | Node::Sym(_) => e,
        Node::Add(xs) => {
            let v: Vec<NodeId> = xs.iter().map(|&x| replace(g, x, map, memo)).collect();
            g.add(&v)
        }
        Node::Mul(xs) => {
            let v: Vec<NodeId> = xs.iter().map(|&x| replace(g, x, map, memo)).collect();
            g.mul(&v)
        }
        Node::Pow(a, b) => {
            let a = replace(g, a, map, memo);
            let b = replace(g, b, map, memo);
            g.pow(a, b)
        }
        Node::Func(f, a) => {
            let a = replace(g, a, map, memo);
            g.func(f, a)
        }
        Node::IfLe { a, b, then, other } => {
            let a = replace(g, a, map, memo);
            let b = replace(g, b, map, memo);
            let then = replace(g, then, map, memo);
            let other = replace(g, other, map, memo);
            g.if_le(a, b, then, other)
        }
        Node::Sum { index, body } => {
            let body = replace(g, body, map, memo);
            g.sum(index, body)
        }
        Node::Integral { var, lo, hi, body } => {
            let lo = replace(g, lo, map, memo);
            let hi = replace(g, hi, map, memo);
            let body = replace(g, body, map, memo);
            g.integral(var, lo, hi, body)
        }
    };
    memo.insert(e, r);
    r
}

/// Pushes `n` onto `list` unless present; returns its position.
fn slot(list: &mut Vec<NodeId>, pos: &mut HashMap<NodeId, usize>, n: NodeId) -> usize {
    *pos.entry(n).or_insert_with(|| {
        list.push(n);
        list.len() - 1
    })
}

/// Lowers the derived outputs of a model.
pub fn lower(ir: &mut ModelIr, d: &Derived) -> Result<Lowered, LowerError> {
    let (t, j) = (ir.t, ir.j);
    let mut lw = Lowerer {
        g: &mut ir.graph,
        t,
        j,
        too_many: false,
    };
    // Per-mode bodies of every output, by order.
    let mut outputs: Vec<NodeId> = vec![d.value];
    outputs.extend_from_slice(&d.grad);
    outputs.extend_from_slice(&d.hess);
    let n_outer = [1, 1 + d.grad.len(), outputs.len()];
    let mut bodies = Vec::with_capacity(outputs.len());
    for &o in &outputs {
        bodies.push(lw.mode_body(o)?);
    }
    // Integrals, in order of first use.
    let mut integrals: Vec<LoweredIntegral> = Vec::new();
    let mut int_pos: HashMap<NodeId, usize> = HashMap::new();
    let mut n_integrals = [0; 3];
    for (k, &b) in bodies.iter().enumerate() {
        for n in lw.g.topo(&[b]) {
            if let Node::Integral { var, lo, hi, body } = lw.g.node(n).clone() {
                if int_pos.contains_key(&n) {
                    continue;
                }
                let nested = [lo, hi, body].iter().any(|&x| {
                    lw.g.topo(&[x])
                        .iter()
                        .any(|&m| matches!(lw.g.node(m), Node::Integral { .. } | Node::Sum { .. }))
                });
                if nested {
                    return Err(LowerError::Nested { expr: lw.text(n) });
                }
                let Some(terms) = lw.terms(body, var) else {
                    if lw.too_many {
                        return Err(LowerError::TooManyTerms {
                            max: MAX_TERMS,
                            expr: lw.text(body),
                        });
                    }
                    return Err(LowerError::NotClosedForm {
                        var: lw.g.symbol(var).name.clone(),
                        expr: lw.text(body),
                    });
                };
                let terms = lw.merge(terms);
                int_pos.insert(n, integrals.len());
                integrals.push(LoweredIntegral {
                    node: n,
                    var,
                    lo,
                    hi,
                    terms,
                });
            }
        }
        let order = order_of(k, &n_outer);
        for n in &mut n_integrals[order..] {
            *n = integrals.len();
        }
    }
    // Outer expressions: integrals replaced by symbols.
    let int_syms: Vec<SymId> = (0..integrals.len())
        .map(|k| lw.g.add_symbol(format!("I{k}"), SymKind::IntegralValue(k)))
        .collect();
    let mut map = HashMap::new();
    for (k, i) in integrals.iter().enumerate() {
        let s = lw.g.sym(int_syms[k]);
        map.insert(i.node, s);
    }
    let mut memo = HashMap::new();
    let outer: Vec<NodeId> = bodies
        .iter()
        .map(|&b| replace(lw.g, b, &map, &mut memo))
        .collect();
    // Slots, order by order.
    let mut coefs = Vec::new();
    let mut coef_pos = HashMap::new();
    let mut limits = Vec::new();
    let mut limit_pos = HashMap::new();
    let mut hoisted = HashMap::new();
    let mut split = HashMap::new();
    let (mut n_coefs, mut n_limits) = ([0; 3], [0; 3]);
    let g = &mut *lw.g;
    let mut ints_done = 0;
    for order in 0..3 {
        for i in &integrals[ints_done..n_integrals[order]] {
            slot(&mut limits, &mut limit_pos, i.lo);
            slot(&mut limits, &mut limit_pos, i.hi);
            for term in &i.terms {
                slot(&mut coefs, &mut coef_pos, term.coef);
                for o in &term.osc {
                    slot(&mut coefs, &mut coef_pos, o.rate_t);
                    slot(&mut coefs, &mut coef_pos, o.rate_tau);
                    slot(&mut coefs, &mut coef_pos, o.phase);
                }
            }
        }
        ints_done = n_integrals[order];
        let first = if order == 0 { 0 } else { n_outer[order - 1] };
        for &o in &outer[first..n_outer[order]] {
            let mut h = Hoist {
                t,
                int_syms: &int_syms,
                coefs: &mut coefs,
                pos: &mut coef_pos,
                hoisted: &mut hoisted,
                split: &mut split,
            };
            h.run(g, o);
        }
        n_coefs[order] = coefs.len();
        n_limits[order] = limits.len();
    }
    Ok(Lowered {
        integrals,
        int_syms,
        coefs,
        limits,
        outer,
        n_integrals,
        n_coefs,
        n_limits,
        n_outer,
        hoisted,
        split,
    })
}

fn order_of(k: usize, n_outer: &[usize; 3]) -> usize {
    n_outer.iter().position(|&n| k < n).unwrap_or(2)
}

/// Loop-invariant code motion for the outer expressions: the maximal subexpressions free of
/// `t` and of the integral values (and not trivial leaves) become coefficient slots, computed
/// once per mode; so do the invariant parts of sums and products that also have varying
/// operands.
struct Hoist<'a> {
    t: SymId,
    int_syms: &'a [SymId],
    coefs: &'a mut Vec<NodeId>,
    pos: &'a mut HashMap<NodeId, usize>,
    hoisted: &'a mut HashMap<NodeId, usize>,
    split: &'a mut HashMap<NodeId, (usize, Vec<NodeId>)>,
}

impl Hoist<'_> {
    fn varying(&self, g: &Graph, e: NodeId) -> bool {
        g.depends_on(e, self.t) || g.depends_on_any(e, self.int_syms)
    }

    fn run(&mut self, g: &mut Graph, e: NodeId) {
        if self.hoisted.contains_key(&e) || self.split.contains_key(&e) {
            return;
        }
        if !self.varying(g, e) {
            if !matches!(g.node(e), Node::Const(_) | Node::Sym(_)) {
                let k = slot(self.coefs, self.pos, e);
                self.hoisted.insert(e, k);
            }
            return;
        }
        let kids = g.children(e);
        if let Node::Add(_) | Node::Mul(_) = g.node(e) {
            let (inv, var): (Vec<NodeId>, Vec<NodeId>) =
                kids.iter().partition(|&&k| !self.varying(g, k));
            if inv.len() >= 2 {
                let part = if matches!(g.node(e), Node::Add(_)) {
                    g.add(&inv)
                } else {
                    g.mul(&inv)
                };
                let k = slot(self.coefs, self.pos, part);
                self.hoisted.insert(part, k);
                self.split.insert(e, (k, var.clone()));
                for v in var {
                    self.run(g, v);
                }
                return;
            }
        }
        for c in kids {
            self.run(g, c);
        }
    }
}
