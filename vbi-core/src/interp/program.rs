//! The run-time compilation of a lowered model: each slot function of [`crate::Kernels`] (and of
//! [`crate::Coupled`]) becomes a [`Program`], a straight-line register bytecode over the same
//! roots, presets (hoisted coefficient slots) and splits as the generated Rust of
//! `crate::codegen::emit`, operation for operation:
//!
//! - nodes are visited in the generator's order with the generator's operands (a hoisted node is
//!   read from its coefficient slot, a split sum or product is `c[k] op v1 op ...`, `x^-k` is the
//!   reciprocal of `x^k` where both are in the graph, `c*X` is `c` times `X`), so every node is
//!   computed once per call (common-subexpression elimination over all the roots together);
//! - products are written as the generator writes them, `coef * a * b / (c * d^2)` (negative
//!   integer powers in one denominator) and sums as `a + b - 2.0 * c` (negative multiples
//!   subtracted), so the floating-point operations are the same, in the same order, and the
//!   results are those of the generated kernels (the compiler's own rewriting aside, such as
//!   `powi` by repeated squaring);
//! - instructions whose value nobody reads are dropped, and registers are reused after their last
//!   read, so a program's register file stays small (in cache).
//!
//! Piecewise nodes (`if a <= b {x} else {y}`, `min`, `within`) compute both branches and select
//! one: the generated code evaluates a branch used once only when it is taken, which saves
//! work but gives the same value.
//!
//! Registers are 16-bit indices into a per-thread file of [`N_REGS`] values, so that indexing
//! needs no bounds check; a function that would need more registers is not compiled (the
//! [`crate::Engine`] then interprets its DAG, as it does for anything the compiler does not
//! know).

use std::cell::RefCell;
use std::collections::{HashMap, HashSet};

use crate::lower::plan::Road;
use crate::symbolic::graph::{Func, Graph, Node, NodeId, SymKind};

/// The size of the register file (the registers are `u16`).
pub const N_REGS: usize = 1 << 16;

/// A register file, one per thread.
type Regs = [f64; N_REGS];

/// One instruction over registers `R` (`u32` virtual registers while compiling, `u16` after
/// register allocation). `d` is the destination; loads read the call's inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Ins<R> {
    /// `d = p[i]`.
    Param(R, u32),
    /// `d = x`.
    X(R),
    /// `d = t`.
    T(R),
    /// `d = j`.
    J(R),
    /// `d = c[k]` (a hoisted coefficient slot).
    Coef(R, u32),
    /// `d = ints[k]` (an integral's value).
    Int(R, u32),
    /// `d = a + b`.
    Add(R, R, R),
    /// `d = a - b`.
    Sub(R, R, R),
    /// `d = a * b`.
    Mul(R, R, R),
    /// `d = a / b`.
    Div(R, R, R),
    /// `d = -a`.
    Neg(R, R),
    /// `d = 1 / a`.
    Recip(R, R),
    /// `d = sqrt(a)`.
    Sqrt(R, R),
    /// `d = a^n`, `n` an integer.
    Powi(R, R, i32),
    /// `d = a^b`.
    Powf(R, R, R),
    /// `d = sin(a)`.
    Sin(R, R),
    /// `d = cos(a)`.
    Cos(R, R),
    /// `d = exp(a)`.
    Exp(R, R),
    /// `d = ln(a)`.
    Ln(R, R),
    /// `d = r^(n)(a)` on the call's road (0 on a smooth road).
    Road(R, u32, R),
    /// `d = if a <= b { x } else { y }`.
    Select(R, R, R, R, R),
    /// `d = if lo <= u && u <= hi { 1 } else { 0 }`.
    Within(R, R, R, R),
    /// `out[k] = a` (no destination register).
    Store(u32, R),
}

impl<R: Copy> Ins<R> {
    /// The destination register (`None` for a store).
    fn dest(&self) -> Option<R> {
        use Ins::*;
        match *self {
            Param(d, _) | X(d) | T(d) | J(d) | Coef(d, _) | Int(d, _) => Some(d),
            Add(d, ..) | Sub(d, ..) | Mul(d, ..) | Div(d, ..) | Powf(d, ..) => Some(d),
            Neg(d, _) | Recip(d, _) | Sqrt(d, _) | Powi(d, ..) => Some(d),
            Sin(d, _) | Cos(d, _) | Exp(d, _) | Ln(d, _) | Road(d, ..) => Some(d),
            Select(d, ..) | Within(d, ..) => Some(d),
            Store(..) => None,
        }
    }

    /// The registers read, in operand order.
    fn reads(&self, f: &mut impl FnMut(R)) {
        use Ins::*;
        match *self {
            Param(..) | X(_) | T(_) | J(_) | Coef(..) | Int(..) => {}
            Add(_, a, b) | Sub(_, a, b) | Mul(_, a, b) | Div(_, a, b) | Powf(_, a, b) => {
                f(a);
                f(b)
            }
            Neg(_, a) | Recip(_, a) | Sqrt(_, a) | Powi(_, a, _) => f(a),
            Sin(_, a) | Cos(_, a) | Exp(_, a) | Ln(_, a) | Road(_, _, a) => f(a),
            Select(_, a, b, x, y) => {
                f(a);
                f(b);
                f(x);
                f(y)
            }
            Within(_, u, lo, hi) => {
                f(u);
                f(lo);
                f(hi)
            }
            Store(_, a) => f(a),
        }
    }

    /// The same instruction with every register renamed by `f` (the destination last).
    fn map<S>(self, mut f: impl FnMut(R, bool) -> S) -> Ins<S> {
        use Ins::*;
        match self {
            Param(d, i) => Param(f(d, true), i),
            X(d) => X(f(d, true)),
            T(d) => T(f(d, true)),
            J(d) => J(f(d, true)),
            Coef(d, k) => Coef(f(d, true), k),
            Int(d, k) => Int(f(d, true), k),
            Add(d, a, b) => {
                let (a, b) = (f(a, false), f(b, false));
                Add(f(d, true), a, b)
            }
            Sub(d, a, b) => {
                let (a, b) = (f(a, false), f(b, false));
                Sub(f(d, true), a, b)
            }
            Mul(d, a, b) => {
                let (a, b) = (f(a, false), f(b, false));
                Mul(f(d, true), a, b)
            }
            Div(d, a, b) => {
                let (a, b) = (f(a, false), f(b, false));
                Div(f(d, true), a, b)
            }
            Powf(d, a, b) => {
                let (a, b) = (f(a, false), f(b, false));
                Powf(f(d, true), a, b)
            }
            Neg(d, a) => {
                let a = f(a, false);
                Neg(f(d, true), a)
            }
            Recip(d, a) => {
                let a = f(a, false);
                Recip(f(d, true), a)
            }
            Sqrt(d, a) => {
                let a = f(a, false);
                Sqrt(f(d, true), a)
            }
            Powi(d, a, n) => {
                let a = f(a, false);
                Powi(f(d, true), a, n)
            }
            Sin(d, a) => {
                let a = f(a, false);
                Sin(f(d, true), a)
            }
            Cos(d, a) => {
                let a = f(a, false);
                Cos(f(d, true), a)
            }
            Exp(d, a) => {
                let a = f(a, false);
                Exp(f(d, true), a)
            }
            Ln(d, a) => {
                let a = f(a, false);
                Ln(f(d, true), a)
            }
            Road(d, n, a) => {
                let a = f(a, false);
                Road(f(d, true), n, a)
            }
            Select(d, a, b, x, y) => {
                let (a, b, x, y) = (f(a, false), f(b, false), f(x, false), f(y, false));
                Select(f(d, true), a, b, x, y)
            }
            Within(d, u, lo, hi) => {
                let (u, lo, hi) = (f(u, false), f(lo, false), f(hi, false));
                Within(f(d, true), u, lo, hi)
            }
            Store(k, a) => Store(k, f(a, false)),
        }
    }
}

/// What a program reads besides its constants.
#[derive(Clone, Copy, Debug)]
pub struct Inputs<'a> {
    /// The parameters, in plan order.
    pub p: &'a [f64],
    /// The position.
    pub x: f64,
    /// The time.
    pub t: f64,
    /// The mode number.
    pub j: f64,
    /// The coefficient slots (read by the outer expressions' hoisted nodes).
    pub c: &'a [f64],
    /// The integrals' values.
    pub ints: &'a [f64],
    /// The road profile.
    pub road: Road<'a>,
}

/// A compiled function: straight-line code over a register file whose first registers hold the
/// constants; it writes its roots to `out` (after zeroing `out[..n_out]` if `zero_fill`).
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    code: Vec<Ins<u16>>,
    consts: Vec<f64>,
    /// The number of roots (the prefix of `out` the program is responsible for).
    n_out: usize,
    /// Whether some roots are identically zero and left to a fill rather than stored.
    zero_fill: bool,
    /// The registers used (constants included).
    n_regs: usize,
}

/// How a function's roots are evaluated: which nodes are read from coefficient slots, which sums
/// and products are split (`c[k] op remaining`), and whether identically zero roots are filled
/// rather than stored.
#[derive(Clone, Copy, Default)]
pub struct Scope<'a> {
    /// Nodes standing for a coefficient slot (the outer expressions' hoisted nodes).
    pub preset: Option<&'a HashMap<NodeId, usize>>,
    /// Sums and products emitted as `c[slot] op remaining operands`.
    pub split: Option<&'a HashMap<NodeId, (usize, Vec<NodeId>)>>,
    /// Zero `out[..roots.len()]` once and store only the roots that are not the constant 0.
    pub zero_fill: bool,
}

/// Why a function could not be compiled (the engine interprets it instead).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Uncompiled(pub String);

thread_local! {
    static REGS: RefCell<Option<Box<Regs>>> = const { RefCell::new(None) };
}

/// A zeroed register file on the heap (built without a large value on the stack).
fn new_regs() -> Box<Regs> {
    vec![0.0; N_REGS]
        .into_boxed_slice()
        .try_into()
        .unwrap_or_else(|_| unreachable!("a boxed slice of N_REGS values"))
}

impl Program {
    /// Compiles the evaluation of `roots` in `g`.
    pub fn compile(g: &Graph, roots: &[NodeId], scope: Scope<'_>) -> Result<Self, Uncompiled> {
        Gen::new(g, scope).program(roots)
    }

    /// The number of instructions (stores included).
    pub fn len(&self) -> usize {
        self.code.len()
    }

    /// The registers it uses (constants included).
    pub fn n_regs(&self) -> usize {
        self.n_regs
    }

    /// Evaluates the roots into `out` (roots past `out.len()` are not written).
    pub fn run(&self, io: &Inputs<'_>, out: &mut [f64]) {
        if self.zero_fill {
            let n = self.n_out.min(out.len());
            out[..n].fill(0.0);
        }
        if self.code.is_empty() {
            return;
        }
        REGS.with(|cell| match cell.try_borrow_mut() {
            Ok(mut slot) => {
                let regs = slot.get_or_insert_with(new_regs);
                self.exec(io, regs, out);
            }
            // not reentrant in practice; a fresh file keeps it correct if it ever were
            Err(_) => self.exec(io, &mut new_regs(), out),
        });
    }

    fn exec(&self, io: &Inputs<'_>, r: &mut Regs, out: &mut [f64]) {
        r[..self.consts.len()].copy_from_slice(&self.consts);
        for ins in &self.code {
            match *ins {
                Ins::Param(d, i) => r[usize::from(d)] = io.p[i as usize],
                Ins::X(d) => r[usize::from(d)] = io.x,
                Ins::T(d) => r[usize::from(d)] = io.t,
                Ins::J(d) => r[usize::from(d)] = io.j,
                Ins::Coef(d, k) => r[usize::from(d)] = io.c[k as usize],
                Ins::Int(d, k) => r[usize::from(d)] = io.ints[k as usize],
                Ins::Add(d, a, b) => r[usize::from(d)] = r[usize::from(a)] + r[usize::from(b)],
                Ins::Sub(d, a, b) => r[usize::from(d)] = r[usize::from(a)] - r[usize::from(b)],
                Ins::Mul(d, a, b) => r[usize::from(d)] = r[usize::from(a)] * r[usize::from(b)],
                Ins::Div(d, a, b) => r[usize::from(d)] = r[usize::from(a)] / r[usize::from(b)],
                Ins::Neg(d, a) => r[usize::from(d)] = -r[usize::from(a)],
                Ins::Recip(d, a) => r[usize::from(d)] = r[usize::from(a)].recip(),
                Ins::Sqrt(d, a) => r[usize::from(d)] = r[usize::from(a)].sqrt(),
                Ins::Powi(d, a, n) => r[usize::from(d)] = powi(r[usize::from(a)], n),
                Ins::Powf(d, a, b) => r[usize::from(d)] = r[usize::from(a)].powf(r[usize::from(b)]),
                Ins::Sin(d, a) => r[usize::from(d)] = r[usize::from(a)].sin(),
                Ins::Cos(d, a) => r[usize::from(d)] = r[usize::from(a)].cos(),
                Ins::Exp(d, a) => r[usize::from(d)] = r[usize::from(a)].exp(),
                Ins::Ln(d, a) => r[usize::from(d)] = r[usize::from(a)].ln(),
                Ins::Road(d, n, a) => {
                    r[usize::from(d)] = crate::road::derivative(io.road, n, r[usize::from(a)])
                }
                Ins::Select(d, a, b, x, y) => {
                    r[usize::from(d)] = if r[usize::from(a)] <= r[usize::from(b)] {
                        r[usize::from(x)]
                    } else {
                        r[usize::from(y)]
                    }
                }
                Ins::Within(d, u, lo, hi) => {
                    let u = r[usize::from(u)];
                    r[usize::from(d)] = if r[usize::from(lo)] <= u && u <= r[usize::from(hi)] {
                        1.0
                    } else {
                        0.0
                    }
                }
                Ins::Store(k, a) => {
                    if let Some(o) = out.get_mut(k as usize) {
                        *o = r[usize::from(a)];
                    }
                }
            }
        }
    }
}

/// `x^n` as the generated code computes it: small powers as the products a compiler expands
/// `powi` with a constant exponent into, the others by `f64::powi`.
#[inline]
fn powi(x: f64, n: i32) -> f64 {
    match n {
        2 => x * x,
        -2 => 1.0 / (x * x),
        3 => x * (x * x),
        _ => x.powi(n),
    }
}

/// The constant `c`'s key (`-0.0` as `0.0`, one NaN).
fn key(c: f64) -> u64 {
    if c.is_nan() {
        f64::NAN.to_bits()
    } else if c == 0.0 {
        0.0f64.to_bits()
    } else {
        c.to_bits()
    }
}

/// A node this one is computed from when both are in the graph: `x^k` for `x^-k` (`k != 1`),
/// and the product `X` for a numeric multiple `c*X` (the generator's rule).
fn counterpart(g: &Graph, n: NodeId) -> Option<NodeId> {
    match g.node(n) {
        Node::Pow(b, e) => {
            let k = g.as_const(*e)?;
            if k >= 0.0 || k == -1.0 {
                return None;
            }
            let pos = g.find(&Node::Const(key(-k)))?;
            g.find(&Node::Pow(*b, pos))
        }
        Node::Mul(xs) if g.as_const(xs[0]).is_some() => {
            let rest = &xs[1..];
            let plain = if rest.len() == 1 {
                Some(rest[0])
            } else {
                g.find(&Node::Mul(rest.to_vec().into_boxed_slice()))
            };
            let c = g.as_const(xs[0])?;
            plain.or_else(|| {
                if c >= 0.0 {
                    return None;
                }
                let pos = g.find(&Node::Const(key(-c)))?;
                let mut v = vec![pos];
                v.extend_from_slice(rest);
                g.find(&Node::Mul(v.into_boxed_slice()))
            })
        }
        _ => None,
    }
}

/// The code generator: virtual registers, one per value.
struct Gen<'g, 's> {
    g: &'g Graph,
    scope: Scope<'s>,
    code: Vec<Ins<u32>>,
    /// The value of each constant virtual register.
    consts: HashMap<u32, f64>,
    const_of: HashMap<u64, u32>,
    next: u32,
    val: HashMap<NodeId, u32>,
    /// Nodes the generator binds to a name (used more than once, or preset): never absorbed
    /// into their user's expression.
    named: HashSet<NodeId>,
}

impl<'g, 's> Gen<'g, 's> {
    fn new(g: &'g Graph, scope: Scope<'s>) -> Self {
        Gen {
            g,
            scope,
            code: Vec::new(),
            consts: HashMap::new(),
            const_of: HashMap::new(),
            next: 0,
            val: HashMap::new(),
            named: HashSet::new(),
        }
    }

    fn preset(&self, n: NodeId) -> Option<usize> {
        self.scope.preset.and_then(|p| p.get(&n).copied())
    }

    fn split(&self, n: NodeId) -> Option<&'s (usize, Vec<NodeId>)> {
        self.scope.split.and_then(|s| s.get(&n))
    }

    fn reg(&mut self) -> u32 {
        self.next += 1;
        self.next - 1
    }

    fn constant(&mut self, c: f64) -> u32 {
        if let Some(&r) = self.const_of.get(&key(c)) {
            return r;
        }
        let r = self.reg();
        self.consts.insert(r, c);
        self.const_of.insert(key(c), r);
        r
    }

    /// `d = op(d)`: a new register written by `f`, or the constant it folds to.
    fn push(&mut self, f: impl FnOnce(u32) -> Ins<u32>) -> u32 {
        let d = self.next;
        let ins = f(d);
        if let Some(c) = self.fold(&ins) {
            return self.constant(c);
        }
        self.next += 1;
        self.code.push(ins);
        d
    }

    /// The value of an instruction whose operands are all constants, as a compiler folds it
    /// (so `PI.powi(4)` in the generated code is `pow(pi, 4)`, not repeated squaring).
    fn fold(&self, ins: &Ins<u32>) -> Option<f64> {
        let k = |r: u32| self.consts.get(&r).copied();
        Some(match *ins {
            Ins::Add(_, a, b) => k(a)? + k(b)?,
            Ins::Sub(_, a, b) => k(a)? - k(b)?,
            Ins::Mul(_, a, b) => k(a)? * k(b)?,
            Ins::Div(_, a, b) => k(a)? / k(b)?,
            Ins::Neg(_, a) => -k(a)?,
            Ins::Recip(_, a) => k(a)?.recip(),
            Ins::Sqrt(_, a) => k(a)?.sqrt(),
            Ins::Powi(_, a, n) => match n {
                2 => k(a)? * k(a)?,
                -1 => k(a)?.recip(),
                n => k(a)?.powf(f64::from(n)),
            },
            Ins::Powf(_, a, b) => k(a)?.powf(k(b)?),
            Ins::Sin(_, a) => k(a)?.sin(),
            Ins::Cos(_, a) => k(a)?.cos(),
            Ins::Exp(_, a) => k(a)?.exp(),
            Ins::Ln(_, a) => k(a)?.ln(),
            Ins::Select(_, a, b, x, y) => {
                if k(a)? <= k(b)? {
                    k(x)?
                } else {
                    k(y)?
                }
            }
            Ins::Within(_, u, lo, hi) => {
                let u = k(u)?;
                if k(lo)? <= u && u <= k(hi)? {
                    1.0
                } else {
                    0.0
                }
            }
            // loads and the road read run-time data; stores are not values
            Ins::Param(..) | Ins::X(_) | Ins::T(_) | Ins::J(_) | Ins::Coef(..) | Ins::Int(..) => {
                return None
            }
            Ins::Road(..) | Ins::Store(..) => return None,
        })
    }

    fn get(&self, n: NodeId) -> Result<u32, Uncompiled> {
        self.val
            .get(&n)
            .copied()
            .ok_or_else(|| Uncompiled(format!("operand {n:?} used before it was computed")))
    }

    /// The operands the generator emits a node from.
    fn kids(&self, n: NodeId) -> Vec<NodeId> {
        if self.preset(n).is_some() {
            return Vec::new();
        }
        if let Some((_, var)) = self.split(n) {
            return var.clone();
        }
        match (self.g.as_within(n), counterpart(self.g, n)) {
            (Some((u, lo, hi)), _) => vec![u, lo, hi],
            (None, Some(c)) => vec![c],
            (None, None) => self.g.children(n),
        }
    }

    fn program(mut self, roots: &[NodeId]) -> Result<Program, Uncompiled> {
        let g = self.g;
        // the generator's order and use counts
        let mut order = Vec::new();
        let mut uses: HashMap<NodeId, usize> = HashMap::new();
        let mut seen: HashSet<NodeId> = HashSet::new();
        let live: Vec<(usize, NodeId)> = roots
            .iter()
            .copied()
            .enumerate()
            .filter(|&(_, n)| !(self.scope.zero_fill && g.as_const(n) == Some(0.0)))
            .collect();
        let mut stack: Vec<(NodeId, bool)> = live.iter().rev().map(|&(_, r)| (r, false)).collect();
        for &(_, r) in &live {
            *uses.entry(r).or_default() += 1;
        }
        while let Some((n, done)) = stack.pop() {
            if done {
                order.push(n);
                continue;
            }
            if !seen.insert(n) {
                continue;
            }
            stack.push((n, true));
            let kids = self.kids(n);
            for &k in &kids {
                *uses.entry(k).or_default() += 1;
            }
            for &k in kids.iter().rev() {
                if !seen.contains(&k) {
                    stack.push((k, false));
                }
            }
        }
        for &n in &order {
            let leaf = matches!(g.node(n), Node::Const(_) | Node::Sym(_));
            if self.preset(n).is_some() || (!leaf && uses.get(&n).copied().unwrap_or(0) > 1) {
                self.named.insert(n);
            }
        }
        for &n in &order {
            let r = self.node(n)?;
            self.val.insert(n, r);
        }
        // constants first (stored at the start), then each root stored after its definition
        let mut stores: HashMap<u32, Vec<u32>> = HashMap::new();
        for &(k, n) in &live {
            let r = self.get(n)?;
            stores.entry(r).or_default().push(k as u32);
        }
        let mut code = Vec::with_capacity(self.code.len() + live.len());
        let mut const_stores: Vec<(u32, u32)> = stores
            .iter()
            .filter(|(r, _)| self.consts.contains_key(r))
            .flat_map(|(&r, ks)| ks.iter().map(move |&k| (k, r)))
            .collect();
        const_stores.sort_unstable();
        code.extend(const_stores.iter().map(|&(k, r)| Ins::Store(k, r)));
        for ins in std::mem::take(&mut self.code) {
            code.push(ins);
            if let Some(d) = ins.dest() {
                if let Some(ks) = stores.get(&d) {
                    code.extend(ks.iter().map(|&k| Ins::Store(k, d)));
                }
            }
        }
        self.assemble(code, roots.len())
    }

    /// Dead-code elimination and register allocation (constants in the first registers, the
    /// others reused after their last read).
    fn assemble(self, code: Vec<Ins<u32>>, n_out: usize) -> Result<Program, Uncompiled> {
        // backwards: keep stores and whatever they need
        let mut needed: HashSet<u32> = HashSet::new();
        let mut keep = vec![false; code.len()];
        for (i, ins) in code.iter().enumerate().rev() {
            let live = match ins.dest() {
                None => true,
                Some(d) => needed.contains(&d),
            };
            if live {
                keep[i] = true;
                ins.reads(&mut |r| {
                    needed.insert(r);
                });
            }
        }
        let code: Vec<Ins<u32>> = code
            .into_iter()
            .zip(keep)
            .filter_map(|(ins, k)| k.then_some(ins))
            .collect();
        // constants actually read, in increasing register order
        let mut const_regs: Vec<u32> = self
            .consts
            .keys()
            .copied()
            .filter(|r| needed.contains(r))
            .collect();
        const_regs.sort_unstable();
        let mut phys: HashMap<u32, u16> = HashMap::new();
        let mut consts = Vec::with_capacity(const_regs.len());
        for (i, &r) in const_regs.iter().enumerate() {
            phys.insert(r, i as u16);
            consts.push(self.consts[&r]);
        }
        if consts.len() >= N_REGS {
            return Err(Uncompiled(format!("{} constants", consts.len())));
        }
        let mut last: HashMap<u32, usize> = HashMap::new();
        for (i, ins) in code.iter().enumerate() {
            ins.reads(&mut |r| {
                last.insert(r, i);
            });
        }
        let mut free: Vec<u16> = Vec::new();
        let mut top = consts.len();
        let mut out = Vec::with_capacity(code.len());
        for (i, ins) in code.iter().enumerate() {
            // operands read for the last time free their registers before the destination is
            // allocated (the machine reads every operand before it writes)
            let mut reads: Vec<u32> = Vec::new();
            ins.reads(&mut |r| reads.push(r));
            for r in reads {
                let p = *phys
                    .get(&r)
                    .ok_or_else(|| Uncompiled(format!("register {r} read before written")))?;
                if last.get(&r) == Some(&i) && !self.consts.contains_key(&r) && !free.contains(&p) {
                    free.push(p);
                }
            }
            if let Some(d) = ins.dest() {
                let p = match free.pop() {
                    Some(p) => p,
                    None if top < N_REGS => {
                        top += 1;
                        (top - 1) as u16
                    }
                    None => return Err(Uncompiled(format!("more than {N_REGS} registers"))),
                };
                phys.insert(d, p);
            }
            out.push(ins.map(|r, _| phys.get(&r).copied().unwrap_or(0)));
        }
        Ok(Program {
            code: out,
            consts,
            n_out,
            zero_fill: self.scope.zero_fill,
            n_regs: top,
        })
    }

    /// The register holding node `n`'s value, with the instructions computing it.
    fn node(&mut self, n: NodeId) -> Result<u32, Uncompiled> {
        let g = self.g;
        if let Some(k) = self.preset(n) {
            return Ok(self.push(|d| Ins::Coef(d, k as u32)));
        }
        if let Some((k, var)) = self.split(n) {
            let sum = matches!(g.node(n), Node::Add(_));
            let k = *k as u32;
            let mut acc = self.push(|d| Ins::Coef(d, k));
            for &v in var {
                let v = self.get(v)?;
                acc = self.push(|d| {
                    if sum {
                        Ins::Add(d, acc, v)
                    } else {
                        Ins::Mul(d, acc, v)
                    }
                });
            }
            return Ok(acc);
        }
        if let Some((u, lo, hi)) = g.as_within(n) {
            let (u, lo, hi) = (self.get(u)?, self.get(lo)?, self.get(hi)?);
            return Ok(self.push(|d| Ins::Within(d, u, lo, hi)));
        }
        if let Some(c) = counterpart(g, n) {
            let ct = self.get(c)?;
            match g.node(n) {
                Node::Pow(..) => return Ok(self.push(|d| Ins::Recip(d, ct))),
                Node::Mul(xs) => {
                    let mut k = g.as_const(xs[0]).unwrap_or(1.0);
                    if let Node::Mul(cs) = g.node(c) {
                        k /= g.as_const(cs[0]).unwrap_or(1.0);
                    }
                    if k == -1.0 {
                        return Ok(self.push(|d| Ins::Neg(d, ct)));
                    }
                    let k = self.constant(k);
                    return Ok(self.push(|d| Ins::Mul(d, k, ct)));
                }
                _ => {}
            }
        }
        match g.node(n) {
            Node::Const(b) => Ok(self.constant(f64::from_bits(*b))),
            Node::Sym(s) => {
                let sym = g.symbol(*s);
                Ok(match sym.kind {
                    SymKind::Param(i) => self.push(|d| Ins::Param(d, i as u32)),
                    SymKind::Const(c) => self.constant(c),
                    SymKind::Input if sym.name == "x" => self.push(Ins::X),
                    SymKind::Input => self.push(Ins::T),
                    SymKind::Index => self.push(Ins::J),
                    SymKind::IntegralValue(k) => self.push(|d| Ins::Int(d, k as u32)),
                    // as the interpreter: no value outside their integrals or systems
                    SymKind::Bound | SymKind::State { .. } | SymKind::Column(_) => {
                        self.constant(f64::NAN)
                    }
                })
            }
            Node::Add(xs) => {
                let (first, rest) = xs
                    .split_first()
                    .ok_or_else(|| Uncompiled("an empty sum".into()))?;
                let mut acc = self.get(*first)?;
                for &x in rest {
                    match self.neg_multiple(x).filter(|_| self.split(x).is_none()) {
                        Some(pos) => {
                            let p = self.product(x, pos)?;
                            acc = self.push(|d| Ins::Sub(d, acc, p));
                        }
                        None => {
                            let e = self.get(x)?;
                            acc = self.push(|d| Ins::Add(d, acc, e));
                        }
                    }
                }
                Ok(acc)
            }
            Node::Mul(xs) => {
                let coef = g.as_const(xs[0]).unwrap_or(1.0);
                let body = self.product(n, coef.abs())?;
                Ok(if coef < 0.0 {
                    self.push(|d| Ins::Neg(d, body))
                } else {
                    body
                })
            }
            Node::Pow(b, e) => {
                let base = self.get(*b)?;
                Ok(match g.as_const(*e) {
                    Some(0.5) => self.push(|d| Ins::Sqrt(d, base)),
                    Some(-0.5) => {
                        let s = self.push(|d| Ins::Sqrt(d, base));
                        self.push(|d| Ins::Recip(d, s))
                    }
                    Some(-1.0) => self.push(|d| Ins::Recip(d, base)),
                    Some(c) if c.fract() == 0.0 && c.abs() <= 64.0 => {
                        self.push(|d| Ins::Powi(d, base, c as i32))
                    }
                    Some(c) => {
                        let k = self.constant(c);
                        self.push(|d| Ins::Powf(d, base, k))
                    }
                    None => {
                        let ex = self.get(*e)?;
                        self.push(|d| Ins::Powf(d, base, ex))
                    }
                })
            }
            Node::Func(f, a) => {
                let a = self.get(*a)?;
                Ok(match f {
                    Func::Sin => self.push(|d| Ins::Sin(d, a)),
                    Func::Cos => self.push(|d| Ins::Cos(d, a)),
                    Func::Exp => self.push(|d| Ins::Exp(d, a)),
                    Func::Ln => self.push(|d| Ins::Ln(d, a)),
                    Func::Road(k) => {
                        let k = u32::from(*k);
                        self.push(|d| Ins::Road(d, k, a))
                    }
                })
            }
            Node::IfLe { a, b, then, other } => {
                let (a, b) = (self.get(*a)?, self.get(*b)?);
                let (x, y) = (self.get(*then)?, self.get(*other)?);
                Ok(self.push(|d| Ins::Select(d, a, b, x, y)))
            }
            Node::Sum { .. } | Node::Integral { .. } => {
                Err(Uncompiled("a sum or integral in a slot function".into()))
            }
        }
    }

    /// `Some(|c|)` when `n` is a product with a negative numeric coefficient `c` that the
    /// generator writes inside its user (`a - |c| * X`).
    fn neg_multiple(&self, n: NodeId) -> Option<f64> {
        if self.named.contains(&n) {
            return None;
        }
        match self.g.node(n) {
            Node::Mul(xs) => self.g.as_const(xs[0]).filter(|c| *c < 0.0).map(|c| -c),
            _ => None,
        }
    }

    /// A product with its numeric coefficient replaced by `coef`, factors of negative integer
    /// power in one denominator: `coef * a * b / (c * d^2)`, left to right.
    fn product(&mut self, n: NodeId, coef: f64) -> Result<u32, Uncompiled> {
        let g = self.g;
        let Node::Mul(xs) = g.node(n) else {
            return self.get(n);
        };
        let mut num: Vec<u32> = Vec::new();
        let mut den: Vec<u32> = Vec::new();
        let has_const = g.as_const(xs[0]).is_some();
        if coef != 1.0 || (has_const && xs.len() == 1) {
            num.push(self.constant(coef));
        }
        for &x in xs.iter().skip(usize::from(has_const)) {
            if !self.named.contains(&x) {
                if let Node::Pow(b, e) = g.node(x) {
                    if let Some(c) = g.as_const(*e) {
                        if c < 0.0 && c.fract() == 0.0 && c >= -64.0 {
                            let base = self.get(*b)?;
                            let shared = counterpart(g, x).and_then(|p| self.val.get(&p).copied());
                            den.push(match shared {
                                Some(pos) => pos,
                                None if c == -1.0 => base,
                                None => {
                                    let k = -c as i32;
                                    self.push(|d| Ins::Powi(d, base, k))
                                }
                            });
                            continue;
                        }
                    }
                }
            }
            num.push(self.get(x)?);
        }
        let top = match self.chain(&num) {
            Some(t) => t,
            None => self.constant(1.0),
        };
        Ok(match self.chain(&den) {
            None => top,
            Some(d) => self.push(|r| Ins::Div(r, top, d)),
        })
    }

    /// `a * b * c`, left to right (`None` for no factor).
    fn chain(&mut self, factors: &[u32]) -> Option<u32> {
        let (&first, rest) = factors.split_first()?;
        let mut acc = first;
        for &f in rest {
            acc = self.push(|d| Ins::Mul(d, acc, f));
        }
        Some(acc)
    }
}
