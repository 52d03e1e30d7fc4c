//! The expression DAG: hash-consed nodes in canonical form.
//!
//! Every node is stored once. Constructors ([`Graph::add`], [`Graph::mul`], [`Graph::pow`], ...)
//! bring their result into canonical form before interning it, so that structurally equal
//! expressions are the same [`NodeId`]:
//! - sums and products are flattened and their operands sorted (by node id, which is
//!   deterministic because construction order is);
//! - numeric constants are folded, `x + 0`, `x * 1`, `x * 0`, `x ^ 1`, `x ^ 0` disappear;
//! - like terms are combined (`2*x + 3*x = 5*x`) and so are powers of a base (`x^2 * x^-1 = x`);
//! - `a - b` is `a + (-1)*b` and `a / b` is `a * b^-1`;
//! - `integral(tau, lo, hi, ...)` is linear: sums are split and factors free of `tau` pulled out.

use std::collections::HashMap;
use std::fmt;

/// Index of a node in its [`Graph`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

/// Index of a symbol in its [`Graph`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SymId(pub u32);

/// What a symbol stands for.
#[derive(Clone, Debug, PartialEq)]
pub enum SymKind {
    /// A model parameter, by its position in the parameter list.
    Param(usize),
    /// A named constant with a fixed value (`pi`, `g`).
    Const(f64),
    /// An evaluation input (`x`, `t`).
    Input,
    /// The mode index of a `sum`.
    Index,
    /// The variable of an `integral`.
    Bound,
    /// The value of the k-th lowered integral (see [`crate::Lowered`]).
    IntegralValue(usize),
    /// A state of a coupled model at one derivative level: `ys` (level 0), `ys'` (level 1),
    /// `q[j]`, `q[j]'` (a family's member: inside `sum(j, ...)` and in the family's own
    /// equation, the member of the mode being summed or solved for).
    State {
        /// The state's position among the model's `state` declarations.
        state: usize,
        /// The number of primes (time derivatives).
        level: u32,
    },
    /// A placeholder of the lowering of a coupled model: the column `k` of its rows (a mode
    /// sum or a road input), named by the expression it stands for.
    Column(usize),
}

/// An entry of a graph's symbol table.
#[derive(Clone, Debug, PartialEq)]
pub struct Symbol {
    /// The name as written in the model (not necessarily unique).
    pub name: String,
    /// What the symbol stands for.
    pub kind: SymKind,
}

/// Elementary functions of one argument. `sqrt` is `x^(1/2)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    /// `sin(x)`.
    Sin,
    /// `cos(x)`.
    Cos,
    /// `exp(x)`.
    Exp,
    /// `ln(x)`, the natural logarithm.
    Ln,
    /// The n-th derivative of the road profile `r(y)` (run-time data, see
    /// [`crate::road::Profile`]); `Road(0)` is the elevation.
    Road(u8),
}

impl Func {
    /// The function's name as printed (`sin`, `cos`, `exp`, `ln`, `r`, `r'`, `r''`, `r^(n)`).
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Road(0) => "r",
            Func::Road(1) => "r'",
            Func::Road(2) => "r''",
            Func::Road(_) => "r^(n)",
        }
    }
}

/// One node of the DAG.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A numeric constant, stored by its bits (`-0.0` is normalised to `0.0`).
    Const(u64),
    /// A symbol: parameter, constant, input, index, bound variable or integral value.
    Sym(SymId),
    /// At least two terms, sorted, none of them a sum, at most one constant (the first).
    Add(Box<[NodeId]>),
    /// At least two factors, sorted, none of them a product, at most one constant (the first).
    Mul(Box<[NodeId]>),
    /// `base ^ exponent`; division `a / b` is `a * b^-1` and `sqrt(x)` is `x^(1/2)`.
    Pow(NodeId, NodeId),
    /// An elementary function applied to its argument, `f(x)`.
    Func(Func, NodeId),
    /// `if a <= b { then } else { other }`; `min(a, b)` is `IfLe(a, b, a, b)`.
    IfLe {
        /// The left side of the comparison `a <= b`.
        a: NodeId,
        /// The right side of the comparison `a <= b`.
        b: NodeId,
        /// The value when `a <= b`.
        then: NodeId,
        /// The value when `a > b` (or the comparison is false, as with NaN).
        other: NodeId,
    },
    /// `sum(index, body)` over modes `1..=N`, `N` chosen at run time.
    Sum {
        /// The mode index symbol bound by the sum.
        index: SymId,
        /// The summand, in terms of `index`.
        body: NodeId,
    },
    /// `integral(var, lo, hi, body)`.
    Integral {
        /// The integration variable bound by the integral.
        var: SymId,
        /// The lower limit.
        lo: NodeId,
        /// The upper limit.
        hi: NodeId,
        /// The integrand, in terms of `var`.
        body: NodeId,
    },
}

/// A hash-consed expression DAG with its symbol table.
#[derive(Clone, Default)]
pub struct Graph {
    nodes: Vec<Node>,
    /// Sorted free symbols of each node.
    free: Vec<Box<[SymId]>>,
    /// Longest path from each node to a leaf (leaves have depth 1).
    depth: Vec<u32>,
    index: HashMap<Node, NodeId>,
    symbols: Vec<Symbol>,
}

impl fmt::Debug for Graph {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "Graph({} nodes, {} symbols)",
            self.nodes.len(),
            self.symbols.len()
        )
    }
}

/// The sum of `xs` in increasing order (so independent of the order they came in).
fn sorted_sum(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs.iter().sum()
}

/// The key a constant is interned under: one NaN, one zero (`-0.0` is `0.0`).
pub(crate) fn key(c: f64) -> u64 {
    if c.is_nan() {
        f64::NAN.to_bits()
    } else if c == 0.0 {
        0.0f64.to_bits()
    } else {
        c.to_bits()
    }
}

impl Graph {
    /// An empty graph, without nodes or symbols.
    pub fn new() -> Self {
        Self::default()
    }

    /// The number of nodes in the graph.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the graph has no nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The node with id `id` (panics if `id` is not of this graph).
    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.0 as usize]
    }

    /// The symbol with id `s` (panics if `s` is not of this graph).
    pub fn symbol(&self, s: SymId) -> &Symbol {
        &self.symbols[s.0 as usize]
    }

    /// The symbol table, indexed by [`SymId`].
    pub fn symbols(&self) -> &[Symbol] {
        &self.symbols
    }

    /// The id of a node if it is in the graph (without adding it).
    pub fn find(&self, node: &Node) -> Option<NodeId> {
        self.index.get(node).copied()
    }

    /// A node `n` is computed from when both are in the graph: `x^k` for `x^-k` (`k != 1`), and
    /// the product `X` for a numeric multiple `c*X` (or `-c*X` when `X` alone is not in the
    /// graph), so that neither is computed twice. Code generation and the run-time compiler
    /// (`interp`) both follow this rule, which is why they compute alike to the last bit.
    pub(crate) fn counterpart(&self, n: NodeId) -> Option<NodeId> {
        match self.node(n) {
            Node::Pow(b, e) => {
                let k = self.as_const(*e)?;
                if k >= 0.0 || k == -1.0 {
                    return None;
                }
                let pos = self.find(&Node::Const(key(-k)))?;
                self.find(&Node::Pow(*b, pos))
            }
            Node::Mul(xs) if self.as_const(xs[0]).is_some() => {
                let rest = &xs[1..];
                let plain = if rest.len() == 1 {
                    Some(rest[0])
                } else {
                    self.find(&Node::Mul(rest.to_vec().into_boxed_slice()))
                };
                let c = self.as_const(xs[0])?;
                plain.or_else(|| {
                    if c >= 0.0 {
                        return None;
                    }
                    let pos = self.find(&Node::Const(key(-c)))?;
                    let mut v = vec![pos];
                    v.extend_from_slice(rest);
                    self.find(&Node::Mul(v.into_boxed_slice()))
                })
            }
            _ => None,
        }
    }

    /// Longest path from the node to a leaf (a leaf has depth 1). The recursive stages
    /// (differentiation, substitution, interpretation) need stack in proportion to it.
    pub fn depth(&self, id: NodeId) -> u32 {
        self.depth[id.0 as usize]
    }

    /// Free symbols of a node, sorted (without bound variables and without symbols of kind
    /// [`SymKind::Const`]).
    pub fn free(&self, id: NodeId) -> &[SymId] {
        &self.free[id.0 as usize]
    }

    /// Whether `s` is among the node's free symbols (symbols of kind [`SymKind::Const`] never
    /// are).
    pub fn depends_on(&self, id: NodeId, s: SymId) -> bool {
        self.free(id).binary_search(&s).is_ok()
    }

    /// Whether the node depends on any of the given symbols.
    pub fn depends_on_any(&self, id: NodeId, syms: &[SymId]) -> bool {
        syms.iter().any(|&s| self.depends_on(id, s))
    }

    /// Adds a symbol. Names need not be unique (bound variables of different integrals may share
    /// one), but each call makes a new symbol.
    pub fn add_symbol(&mut self, name: impl Into<String>, kind: SymKind) -> SymId {
        self.symbols.push(Symbol {
            name: name.into(),
            kind,
        });
        SymId(self.symbols.len() as u32 - 1)
    }

    /// The value of a constant node.
    pub fn as_const(&self, id: NodeId) -> Option<f64> {
        match self.node(id) {
            Node::Const(b) => Some(f64::from_bits(*b)),
            _ => None,
        }
    }

    fn intern(&mut self, node: Node) -> NodeId {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let free = self.free_of(&node);
        let id = NodeId(self.nodes.len() as u32);
        self.nodes.push(node.clone());
        self.free.push(free);
        let d = 1 + self
            .children(id)
            .iter()
            .map(|c| self.depth[c.0 as usize])
            .max()
            .unwrap_or(0);
        self.depth.push(d);
        self.index.insert(node, id);
        id
    }

    fn free_of(&self, node: &Node) -> Box<[SymId]> {
        let mut v: Vec<SymId> = Vec::new();
        let free = |id: NodeId| self.free(id);
        let mut take = |id: NodeId| v.extend_from_slice(free(id));
        match node {
            Node::Const(_) => {}
            Node::Sym(s) => {
                if !matches!(self.symbol(*s).kind, SymKind::Const(_)) {
                    v.push(*s)
                }
            }
            Node::Add(xs) | Node::Mul(xs) => xs.iter().for_each(|&x| take(x)),
            Node::Pow(a, b) => {
                take(*a);
                take(*b)
            }
            Node::Func(_, a) => take(*a),
            Node::IfLe { a, b, then, other } => {
                take(*a);
                take(*b);
                take(*then);
                take(*other)
            }
            Node::Sum { index, body } => {
                v.extend(self.free(*body).iter().filter(|s| *s != index));
            }
            Node::Integral { var, lo, hi, body } => {
                v.extend(self.free(*body).iter().filter(|s| *s != var));
                v.extend_from_slice(self.free(*lo));
                v.extend_from_slice(self.free(*hi));
            }
        }
        v.sort_unstable();
        v.dedup();
        v.into_boxed_slice()
    }

    // ----- leaves -----

    /// The numeric constant `c` (`-0.0` becomes `0.0`).
    pub fn constant(&mut self, c: f64) -> NodeId {
        self.intern(Node::Const(key(c)))
    }

    /// The constant `0`.
    pub fn zero(&mut self) -> NodeId {
        self.constant(0.0)
    }

    /// The constant `1`.
    pub fn one(&mut self) -> NodeId {
        self.constant(1.0)
    }

    /// The node standing for symbol `s`.
    pub fn sym(&mut self, s: SymId) -> NodeId {
        self.intern(Node::Sym(s))
    }

    // ----- sums -----

    /// Splits a term into its numeric coefficient and the rest (`3*x*y` -> `(3, x*y)`).
    fn split_coef(&mut self, id: NodeId) -> (f64, NodeId) {
        match self.node(id) {
            Node::Const(b) => (f64::from_bits(*b), self.one()),
            Node::Mul(xs) => match self.as_const(xs[0]) {
                Some(c) => {
                    let rest: Vec<NodeId> = xs[1..].to_vec();
                    (c, self.make_mul_sorted(rest))
                }
                None => (1.0, id),
            },
            _ => (1.0, id),
        }
    }

    fn make_mul_sorted(&mut self, xs: Vec<NodeId>) -> NodeId {
        match xs.len() {
            0 => self.one(),
            1 => xs[0],
            _ => self.intern(Node::Mul(xs.into_boxed_slice())),
        }
    }

    /// The canonical sum of the given terms.
    pub fn add(&mut self, terms: &[NodeId]) -> NodeId {
        let mut flat: Vec<NodeId> = Vec::with_capacity(terms.len());
        for &t in terms {
            match self.node(t).clone() {
                Node::Add(xs) => flat.extend_from_slice(&xs),
                // c * (a + b) enters a sum as c*a + c*b, so that like terms meet
                Node::Mul(xs) if xs.len() == 2 && self.as_const(xs[0]).is_some() => {
                    match self.node(xs[1]).clone() {
                        Node::Add(inner) => {
                            let c = self.as_const(xs[0]).unwrap_or(1.0);
                            for &x in inner.iter() {
                                let cx = self.scale(c, x);
                                flat.push(cx);
                            }
                        }
                        _ => flat.push(t),
                    }
                }
                _ => flat.push(t),
            }
        }
        // Numeric parts are collected and summed in sorted order, so that the result does not
        // depend on the order of the operands (floating-point addition is not associative).
        let mut constants: Vec<f64> = Vec::new();
        // Like terms: rest -> coefficients, in first-seen order.
        let mut order: Vec<NodeId> = Vec::new();
        let mut coefs: HashMap<NodeId, Vec<f64>> = HashMap::new();
        for t in flat {
            let (c, rest) = self.split_coef(t);
            if self.as_const(rest) == Some(1.0) {
                constants.push(c);
                continue;
            }
            match coefs.get_mut(&rest) {
                Some(acc) => acc.push(c),
                None => {
                    order.push(rest);
                    coefs.insert(rest, vec![c]);
                }
            }
        }
        let constant = sorted_sum(&mut constants);
        let mut summed: Vec<(NodeId, f64)> = Vec::with_capacity(order.len());
        for rest in order {
            let c = coefs.get_mut(&rest).map_or(0.0, |cs| sorted_sum(cs));
            if c != 0.0 {
                summed.push((rest, c));
            }
        }
        if constant.is_nan() || summed.iter().any(|(_, c)| c.is_nan()) {
            return self.constant(f64::NAN);
        }
        // Normal form of a multiple of a sum: the coefficient of the term of smallest id is
        // +-1 and the magnitude is pulled out, `2a + 0.5 = 2 (a + 0.25)`; `mul` sends
        // `c * (sum)` here too, so a sum and its multiples are one node each.
        if summed.len() + usize::from(constant != 0.0) >= 2 {
            let lead = summed
                .iter()
                .min_by_key(|(r, _)| *r)
                .map_or(constant, |(_, c)| *c);
            let c0 = lead.abs();
            if c0 != 1.0 && c0.is_finite() && c0 != 0.0 {
                let mut inner: Vec<NodeId> =
                    summed.iter().map(|&(r, c)| self.scale(c / c0, r)).collect();
                if constant != 0.0 {
                    inner.push(self.constant(constant / c0));
                }
                let s = self.add(&inner);
                let k = self.constant(c0);
                return match self.node(s) {
                    Node::Add(_) => self.intern(Node::Mul(vec![k, s].into_boxed_slice())),
                    _ => self.mul(&[k, s]),
                };
            }
        }
        let mut out: Vec<NodeId> = summed.iter().map(|&(r, c)| self.scale(c, r)).collect();
        out.sort_unstable();
        if constant != 0.0 || out.is_empty() {
            out.insert(0, self.constant(constant));
        }
        if out.len() == 1 {
            return out[0];
        }
        if self.as_const(out[0]) == Some(0.0) {
            out.remove(0);
            if out.len() == 1 {
                return out[0];
            }
        }
        self.intern(Node::Add(out.into_boxed_slice()))
    }

    /// `c * x` for a numeric `c`.
    pub fn scale(&mut self, c: f64, x: NodeId) -> NodeId {
        let k = self.constant(c);
        self.mul(&[k, x])
    }

    /// `a + b` in canonical form.
    pub fn add2(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.add(&[a, b])
    }

    /// `a - b`, as `a + (-1)*b`.
    pub fn sub(&mut self, a: NodeId, b: NodeId) -> NodeId {
        let nb = self.neg(b);
        self.add(&[a, nb])
    }

    /// `-a`, as `(-1)*a`.
    pub fn neg(&mut self, a: NodeId) -> NodeId {
        self.scale(-1.0, a)
    }

    // ----- products -----

    fn split_pow(&mut self, id: NodeId) -> (NodeId, NodeId) {
        match self.node(id) {
            Node::Pow(b, e) => (*b, *e),
            _ => (id, self.one()),
        }
    }

    /// The canonical product of the given factors.
    pub fn mul(&mut self, factors: &[NodeId]) -> NodeId {
        let mut flat: Vec<NodeId> = Vec::with_capacity(factors.len());
        for &f in factors {
            match self.node(f) {
                Node::Mul(xs) => flat.extend_from_slice(xs),
                _ => flat.push(f),
            }
        }
        // exp(a) * exp(b) = exp(a + b)
        let exp_args: Vec<NodeId> = flat
            .iter()
            .filter_map(|&f| match self.node(f) {
                Node::Func(Func::Exp, a) => Some(*a),
                _ => None,
            })
            .collect();
        if exp_args.len() >= 2 {
            flat.retain(|&f| !matches!(self.node(f), Node::Func(Func::Exp, _)));
            let arg = self.add(&exp_args);
            let e = self.func(Func::Exp, arg);
            if self.as_const(e) != Some(1.0) {
                flat.push(e);
            }
        }
        let mut constants: Vec<f64> = Vec::new();
        let mut order: Vec<NodeId> = Vec::new();
        let mut exps: HashMap<NodeId, Vec<NodeId>> = HashMap::new();
        for f in flat {
            if let Some(c) = self.as_const(f) {
                constants.push(c);
                continue;
            }
            let (base, e) = self.split_pow(f);
            match exps.get_mut(&base) {
                Some(v) => v.push(e),
                None => {
                    order.push(base);
                    exps.insert(base, vec![e]);
                }
            }
        }
        // multiplied in sorted order: independent of the order of the operands
        constants.sort_by(f64::total_cmp);
        let mut constant: f64 = constants.iter().product();
        if constant.is_nan() {
            return self.constant(f64::NAN);
        }
        if constant == 0.0 {
            return self.zero();
        }
        let mut out: Vec<NodeId> = Vec::with_capacity(order.len() + 1);
        for base in order {
            let es = exps.remove(&base).unwrap_or_default();
            let e = if es.len() == 1 { es[0] } else { self.add(&es) };
            let p = self.pow(base, e);
            match self.node(p) {
                Node::Const(b) => constant *= f64::from_bits(*b),
                Node::Mul(xs) => {
                    // pow may distribute an integer power over a product
                    let xs = xs.clone();
                    for &x in xs.iter() {
                        match self.as_const(x) {
                            Some(c) => constant *= c,
                            None => out.push(x),
                        }
                    }
                }
                _ => out.push(p),
            }
        }
        if constant == 0.0 {
            return self.zero();
        }
        out.sort_unstable();
        // merging may have produced repeated bases (from distributed powers): re-canonicalise
        if out.windows(2).any(|w| w[0] == w[1]) {
            let mut again = out;
            if constant != 1.0 {
                let c = self.constant(constant);
                again.push(c);
            }
            return self.mul(&again);
        }
        // c * (sum): the normal form of multiples of sums is made by `add`
        if out.len() == 1 && constant != 1.0 && matches!(self.node(out[0]), Node::Add(_)) {
            let k = self.constant(constant);
            let m = self.intern(Node::Mul(vec![k, out[0]].into_boxed_slice()));
            return self.add(&[m]);
        }
        if constant != 1.0 || out.is_empty() {
            out.insert(0, self.constant(constant));
        }
        if out.len() == 1 {
            return out[0];
        }
        self.intern(Node::Mul(out.into_boxed_slice()))
    }

    /// `a * b` in canonical form.
    pub fn mul2(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.mul(&[a, b])
    }

    /// `a / b`, as `a * b^-1`.
    pub fn div(&mut self, a: NodeId, b: NodeId) -> NodeId {
        let m1 = self.constant(-1.0);
        let rb = self.pow(b, m1);
        self.mul(&[a, rb])
    }

    /// `1 / a`, as `a^-1`.
    pub fn recip(&mut self, a: NodeId) -> NodeId {
        let one = self.one();
        self.div(one, a)
    }

    /// `base ^ exp` in canonical form. Integer powers distribute over products and multiply
    /// through powers; non-integer powers do neither (they need positive bases to be exact).
    pub fn pow(&mut self, base: NodeId, exp: NodeId) -> NodeId {
        let e = self.as_const(exp);
        if e == Some(0.0) {
            return self.one();
        }
        if e == Some(1.0) {
            return base;
        }
        if let (Some(b), Some(e)) = (self.as_const(base), e) {
            if b == 0.0 && e < 0.0 {
                // a division by a literal zero: undefined, and absorbing (see `mul`, `add`)
                return self.constant(f64::NAN);
            }
            if b == 0.0 && e > 0.0 {
                return self.zero();
            }
            let v = b.powf(e);
            if v.is_finite() && (e.fract() == 0.0 || b > 0.0) {
                return self.constant(v);
            }
        }
        if self.as_const(base) == Some(1.0) {
            return base;
        }
        let is_int = e.is_some_and(|e| e.fract() == 0.0 && e.abs() < 1e6);
        match self.node(base).clone() {
            Node::Pow(b, inner) if is_int => {
                let ne = self.mul2(inner, exp);
                return self.pow(b, ne);
            }
            Node::Pow(b, inner) => {
                // (b^k)^e with integer k >= ... only safe when k*e keeps the sign: require inner an
                // odd/even-agnostic case: (b^(1/2))^2 = b holds for b >= 0 only, so leave it.
                if let (Some(k), Some(e)) = (self.as_const(inner), e) {
                    // (b^k)^e = b^(k e) whenever k is not an even integer... keep it simple: only
                    // for k with |k| < 1 (roots), where b must be non-negative for b^k to exist.
                    if k.abs() < 1.0 {
                        let ne = self.constant(k * e);
                        return self.pow(b, ne);
                    }
                }
            }
            Node::Mul(xs) if is_int => {
                let parts: Vec<NodeId> = xs.iter().map(|&x| self.pow(x, exp)).collect();
                return self.mul(&parts);
            }
            Node::Func(Func::Exp, a) => {
                let na = self.mul2(a, exp);
                return self.func(Func::Exp, na);
            }
            _ => {}
        }
        self.intern(Node::Pow(base, exp))
    }

    /// `base ^ n` for an integer `n`.
    pub fn powi(&mut self, base: NodeId, n: i32) -> NodeId {
        let e = self.constant(n as f64);
        self.pow(base, e)
    }

    /// `sqrt(a)`, as `a^(1/2)`.
    pub fn sqrt(&mut self, a: NodeId) -> NodeId {
        let h = self.constant(0.5);
        self.pow(a, h)
    }

    // ----- functions, piecewise, binders -----

    /// `f(a)`, folded for `sin(0)`, `cos(0)`, `exp(0)`, `ln(1)` and `ln(exp(x))`.
    pub fn func(&mut self, f: Func, a: NodeId) -> NodeId {
        if let Some(c) = self.as_const(a) {
            let folded = match f {
                Func::Sin if c == 0.0 => Some(0.0),
                Func::Cos if c == 0.0 => Some(1.0),
                Func::Exp if c == 0.0 => Some(1.0),
                Func::Ln if c == 1.0 => Some(0.0),
                _ => None,
            };
            if let Some(v) = folded {
                return self.constant(v);
            }
        }
        if f == Func::Ln {
            if let Node::Func(Func::Exp, inner) = *self.node(a) {
                return inner;
            }
        }
        self.intern(Node::Func(f, a))
    }

    /// `if a <= b { then } else { other }`.
    pub fn if_le(&mut self, a: NodeId, b: NodeId, then: NodeId, other: NodeId) -> NodeId {
        if then == other {
            return then;
        }
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return if x <= y { then } else { other };
        }
        self.intern(Node::IfLe { a, b, then, other })
    }

    /// `min(a, b)`, as `if a <= b { a } else { b }`.
    pub fn min(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.if_le(a, b, a, b)
    }

    /// `within(u, lo, hi)`: 1 if `lo <= u <= hi`, else 0 (a NaN comparison gives 0), as
    /// `if lo <= u { if u <= hi { 1 } else { 0 } } else { 0 }`. Piecewise constant, so its
    /// derivative with respect to anything is 0 (the rule of [`Node::IfLe`]); printers and code
    /// generation recognise the shape ([`Graph::as_within`]).
    pub fn within(&mut self, u: NodeId, lo: NodeId, hi: NodeId) -> NodeId {
        let (one, zero) = (self.one(), self.zero());
        let upper = self.if_le(u, hi, one, zero);
        self.if_le(lo, u, upper, zero)
    }

    /// `Some((u, lo, hi))` if the node is `within(u, lo, hi)` (see [`Graph::within`]).
    pub fn as_within(&self, n: NodeId) -> Option<(NodeId, NodeId, NodeId)> {
        let Node::IfLe { a, b, then, other } = *self.node(n) else {
            return None;
        };
        if self.as_const(other) != Some(0.0) {
            return None;
        }
        match *self.node(then) {
            Node::IfLe {
                a: u,
                b: hi,
                then: one,
                other: zero,
            } if u == b && self.as_const(one) == Some(1.0) && self.as_const(zero) == Some(0.0) => {
                Some((u, a, hi))
            }
            _ => None,
        }
    }

    /// `max(a, b)`, as `if a <= b { b } else { a }`.
    pub fn max(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.if_le(a, b, b, a)
    }

    /// `sum(index, body)`.
    pub fn sum(&mut self, index: SymId, body: NodeId) -> NodeId {
        if self.as_const(body) == Some(0.0) {
            return body;
        }
        self.intern(Node::Sum { index, body })
    }

    /// `integral(var, lo, hi, body)`, split over sums, with factors free of `var` pulled out.
    pub fn integral(&mut self, var: SymId, lo: NodeId, hi: NodeId, body: NodeId) -> NodeId {
        if lo == hi {
            return self.zero();
        }
        if !self.depends_on(body, var) {
            let len = self.sub(hi, lo);
            return self.mul2(body, len);
        }
        match self.node(body).clone() {
            Node::Add(xs) => {
                let parts: Vec<NodeId> =
                    xs.iter().map(|&x| self.integral(var, lo, hi, x)).collect();
                self.add(&parts)
            }
            Node::Mul(xs) => {
                let (outside, inside): (Vec<NodeId>, Vec<NodeId>) =
                    xs.iter().partition(|&&x| !self.depends_on(x, var));
                if outside.is_empty() {
                    return self.intern(Node::Integral { var, lo, hi, body });
                }
                let inner = self.mul(&inside);
                let int = self.integral(var, lo, hi, inner);
                let mut all = outside;
                all.push(int);
                self.mul(&all)
            }
            _ => self.intern(Node::Integral { var, lo, hi, body }),
        }
    }

    /// Every node reachable from `roots`, children before parents, in a deterministic order
    /// (depth-first, operands in stored order). Binder bodies are included.
    pub fn topo(&self, roots: &[NodeId]) -> Vec<NodeId> {
        let mut seen = vec![false; self.nodes.len()];
        let mut out = Vec::new();
        let mut stack: Vec<(NodeId, bool)> = roots.iter().rev().map(|&r| (r, false)).collect();
        while let Some((id, expanded)) = stack.pop() {
            if seen[id.0 as usize] {
                continue;
            }
            if expanded {
                seen[id.0 as usize] = true;
                out.push(id);
                continue;
            }
            stack.push((id, true));
            let kids = self.children(id);
            for &k in kids.iter().rev() {
                if !seen[k.0 as usize] {
                    stack.push((k, false));
                }
            }
        }
        out
    }

    /// The operands of a node, in stored order.
    pub fn children(&self, id: NodeId) -> Vec<NodeId> {
        match self.node(id) {
            Node::Const(_) | Node::Sym(_) => vec![],
            Node::Add(xs) | Node::Mul(xs) => xs.to_vec(),
            Node::Pow(a, b) => vec![*a, *b],
            Node::Func(_, a) => vec![*a],
            Node::IfLe { a, b, then, other } => vec![*a, *b, *then, *other],
            Node::Sum { body, .. } => vec![*body],
            Node::Integral { lo, hi, body, .. } => vec![*lo, *hi, *body],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (Graph, NodeId, NodeId) {
        let mut g = Graph::new();
        let x = g.add_symbol("x", SymKind::Input);
        let y = g.add_symbol("y", SymKind::Input);
        let (x, y) = (g.sym(x), g.sym(y));
        (g, x, y)
    }

    #[test]
    fn equal_expressions_are_one_node() {
        let (mut g, x, y) = setup();
        let a = g.mul2(x, y);
        let b = g.mul2(y, x);
        assert_eq!(a, b);
        let s1 = g.add(&[x, y, a]);
        let s2 = g.add(&[a, y, x]);
        assert_eq!(s1, s2);
    }

    #[test]
    fn neutral_elements_vanish() {
        let (mut g, x, _) = setup();
        let zero = g.zero();
        let one = g.one();
        assert_eq!(g.add2(x, zero), x);
        assert_eq!(g.mul2(x, one), x);
        assert_eq!(g.mul2(x, zero), zero);
        assert_eq!(g.pow(x, one), x);
        assert_eq!(g.pow(x, zero), one);
    }

    #[test]
    fn like_terms_and_powers_combine() {
        let (mut g, x, y) = setup();
        let two_x = g.scale(2.0, x);
        let three_x = g.scale(3.0, x);
        let five_x = g.scale(5.0, x);
        assert_eq!(g.add2(two_x, three_x), five_x);
        let d = g.sub(x, x);
        assert_eq!(g.as_const(d), Some(0.0));
        let x2 = g.powi(x, 2);
        let q = g.div(x2, x);
        assert_eq!(q, x);
        let xy = g.mul2(x, y);
        let r = g.div(xy, xy);
        assert_eq!(g.as_const(r), Some(1.0));
        let xy2 = g.powi(xy, 2);
        let y2 = g.powi(y, 2);
        let prod = g.mul(&[x2, y2]);
        assert_eq!(xy2, prod);
    }

    #[test]
    fn sums_cancel_and_exponentials_merge() {
        let (mut g, x, y) = setup();
        let s = g.add2(x, y);
        let d = g.sub(s, s);
        assert_eq!(g.as_const(d), Some(0.0));
        let two = g.scale(2.0, s);
        assert_eq!(g.add2(s, s), two);
        let e = g.func(Func::Exp, x);
        let q = g.div(e, e);
        assert_eq!(g.as_const(q), Some(1.0));
        let ey = g.func(Func::Exp, y);
        let prod = g.mul2(e, ey);
        let sum = g.add2(x, y);
        let expect = g.func(Func::Exp, sum);
        assert_eq!(prod, expect);
    }

    #[test]
    fn constants_fold() {
        let mut g = Graph::new();
        let a = g.constant(2.0);
        let b = g.constant(3.0);
        let s = g.add2(a, b);
        let p = g.mul2(a, b);
        let e = g.pow(a, b);
        assert_eq!(g.as_const(s), Some(5.0));
        assert_eq!(g.as_const(p), Some(6.0));
        assert_eq!(g.as_const(e), Some(8.0));
    }

    #[test]
    fn within_is_recognised_and_folds_for_constant_arguments() {
        let (mut g, x, y) = setup();
        let (zero, two) = (g.zero(), g.constant(2.0));
        let w = g.within(x, zero, y);
        assert_eq!(g.as_within(w), Some((x, zero, y)));
        assert_eq!(g.as_within(x), None);
        let (one, three) = (g.one(), g.constant(3.0));
        let inside = g.within(one, zero, two);
        assert_eq!(g.as_const(inside), Some(1.0));
        let outside = g.within(three, zero, two);
        assert_eq!(g.as_const(outside), Some(0.0));
        let dw = crate::symbolic::diff::Differ::new().diff(&mut g, w, SymId(0));
        assert_eq!(g.as_const(dw), Some(0.0));
    }

    #[test]
    fn integral_is_linear() {
        let (mut g, x, _) = setup();
        let tau = g.add_symbol("tau", SymKind::Bound);
        let tn = g.sym(tau);
        let zero = g.zero();
        let body = g.mul(&[x, tn]);
        let int = g.integral(tau, zero, x, body);
        match g.node(int) {
            Node::Mul(xs) => assert!(xs.contains(&x)),
            other => panic!("expected x * integral, got {other:?}"),
        }
        assert!(!g.depends_on(int, tau));
    }
}
