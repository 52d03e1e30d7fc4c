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
//! [`Program::run_modes`] runs a coupled model's member rows for many modes in one call: the
//! instructions that read neither `j` nor the cache nor the mode shapes once
//! ([`Scope::hoist_mode_free`]), the others for [`LANES`] modes side by side, in a register file
//! whose registers hold a value per mode.
//!
//! Registers are 16-bit indices into a per-thread file of [`N_REGS`] values, so that indexing
//! needs no bounds check; a function that would need more registers is not compiled (the
//! [`crate::Engine`] then interprets its DAG, as it does for anything the compiler does not
//! know).

use std::cell::RefCell;
use std::collections::{HashMap, HashSet};

use crate::lower::plan::Road;
use crate::symbolic::graph::{key, Func, Graph, Node, NodeId, SymKind};

/// The size of the register file (the registers are `u16`).
pub const N_REGS: usize = 1 << 16;

/// A register file, one per thread.
type Regs = [f64; N_REGS];

/// The modes [`Program::run_modes`] computes side by side: each register holds one value per
/// mode (a lane), each instruction is decoded once for them all.
const LANES: usize = 8;

/// One register of [`Program::run_modes`]: a value per mode.
type Lane = [f64; LANES];

/// A register file of lanes, one per thread.
type LaneRegs = [Lane; N_REGS];

/// What a register holds: one value ([`Program::run`]) or one per mode ([`Lane`]); every
/// operation is the scalar one, lane by lane (the same roundings).
trait Val: Copy {
    fn map(self, f: impl Fn(f64) -> f64) -> Self;
    fn zip(self, b: Self, f: impl Fn(f64, f64) -> f64) -> Self;
    fn zip3(self, b: Self, c: Self, f: impl Fn(f64, f64, f64) -> f64) -> Self;
    fn zip4(self, b: Self, x: Self, y: Self, f: impl Fn(f64, f64, f64, f64) -> f64) -> Self;
}

impl Val for f64 {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        f(self)
    }
    #[inline(always)]
    fn zip(self, b: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        f(self, b)
    }
    #[inline(always)]
    fn zip3(self, b: Self, c: Self, f: impl Fn(f64, f64, f64) -> f64) -> Self {
        f(self, b, c)
    }
    #[inline(always)]
    fn zip4(self, b: Self, x: Self, y: Self, f: impl Fn(f64, f64, f64, f64) -> f64) -> Self {
        f(self, b, x, y)
    }
}

impl Val for Lane {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        self.map(f)
    }
    #[inline(always)]
    fn zip(self, b: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        std::array::from_fn(|l| f(self[l], b[l]))
    }
    #[inline(always)]
    fn zip3(self, b: Self, c: Self, f: impl Fn(f64, f64, f64) -> f64) -> Self {
        std::array::from_fn(|l| f(self[l], b[l], c[l]))
    }
    #[inline(always)]
    fn zip4(self, b: Self, x: Self, y: Self, f: impl Fn(f64, f64, f64, f64) -> f64) -> Self {
        std::array::from_fn(|l| f(self[l], b[l], x[l], y[l]))
    }
}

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
    /// `d = a + b * c` (the product rounded, then the sum: a fused `Mul` and `Add`).
    AddMul(R, R, R, R),
    /// `d = a - b * c` (a fused `Mul` and `Sub`).
    SubMul(R, R, R, R),
    /// `d = (a * b) * c` (two fused `Mul`s).
    Mul3(R, R, R, R),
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
            AddMul(d, ..) | SubMul(d, ..) | Mul3(d, ..) => Some(d),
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
            Within(_, u, lo, hi) | AddMul(_, u, lo, hi) | SubMul(_, u, lo, hi) => {
                f(u);
                f(lo);
                f(hi)
            }
            Mul3(_, a, b, c) => {
                f(a);
                f(b);
                f(c)
            }
            Store(_, a) => f(a),
        }
    }

    /// The same instruction with every register renamed by `f`.
    fn map<S>(self, mut f: impl FnMut(R) -> S) -> Ins<S> {
        use Ins::*;
        match self {
            Param(d, i) => Param(f(d), i),
            X(d) => X(f(d)),
            T(d) => T(f(d)),
            J(d) => J(f(d)),
            Coef(d, k) => Coef(f(d), k),
            Int(d, k) => Int(f(d), k),
            Add(d, a, b) => Add(f(d), f(a), f(b)),
            Sub(d, a, b) => Sub(f(d), f(a), f(b)),
            Mul(d, a, b) => Mul(f(d), f(a), f(b)),
            Div(d, a, b) => Div(f(d), f(a), f(b)),
            AddMul(d, a, b, c) => AddMul(f(d), f(a), f(b), f(c)),
            SubMul(d, a, b, c) => SubMul(f(d), f(a), f(b), f(c)),
            Mul3(d, a, b, c) => Mul3(f(d), f(a), f(b), f(c)),
            Powf(d, a, b) => Powf(f(d), f(a), f(b)),
            Neg(d, a) => Neg(f(d), f(a)),
            Recip(d, a) => Recip(f(d), f(a)),
            Sqrt(d, a) => Sqrt(f(d), f(a)),
            Powi(d, a, n) => Powi(f(d), f(a), n),
            Sin(d, a) => Sin(f(d), f(a)),
            Cos(d, a) => Cos(f(d), f(a)),
            Exp(d, a) => Exp(f(d), f(a)),
            Ln(d, a) => Ln(f(d), f(a)),
            Road(d, n, a) => Road(f(d), n, f(a)),
            Select(d, a, b, x, y) => Select(f(d), f(a), f(b), f(x), f(y)),
            Within(d, u, lo, hi) => Within(f(d), f(u), f(lo), f(hi)),
            Store(k, a) => Store(k, f(a)),
        }
    }

    /// Whether it reads a call's input (and nothing else).
    fn is_load(&self) -> bool {
        use Ins::*;
        matches!(self, Param(..) | X(_) | T(_) | J(_) | Coef(..) | Int(..))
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
    /// The arithmetic, in order (no loads or stores).
    code: Vec<Ins<u16>>,
    consts: Vec<f64>,
    /// Loads before the code: `r[d] = p[i]`, `c[k]`, `ints[k]`.
    params: Vec<(u16, u32)>,
    coefs: Vec<(u16, u32)>,
    ints: Vec<(u16, u32)>,
    /// `r[d] = x`, `t`, `j`.
    xtj: Vec<(u16, Scalar)>,
    /// Stores after the code: `out[k] = r[a]`.
    stores: Vec<(u32, u16)>,
    /// The number of roots (the prefix of `out` the program is responsible for).
    n_out: usize,
    /// Whether some roots are identically zero and left to a fill rather than stored.
    zero_fill: bool,
    /// The registers used (constants included).
    n_regs: usize,
    /// The number of instructions at the start of `code` that read neither `j` nor `c` nor
    /// `ints` (only with [`Scope::hoist_mode_free`]; 0 otherwise): [`Program::run_modes`]
    /// computes them once for every mode.
    n_fixed: usize,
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
    /// Store only the roots that are not the constant 0 and leave the others as they are (the
    /// caller's zeros: [`crate::Coupled::member_rows_cached`]).
    pub skip_zeros: bool,
    /// Compute first what reads neither `j` nor `c` nor `ints` (the parameters, `x`, `t` and
    /// constants only) and keep those registers, so that [`Program::run_modes`] computes them
    /// once for all modes (the same operations on the same values).
    pub hoist_mode_free: bool,
}

/// An input scalar of a call.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    X,
    T,
    J,
}

/// Why a function could not be compiled (the engine interprets it instead).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Uncompiled(pub String);

thread_local! {
    static REGS: RefCell<Option<Box<Regs>>> = const { RefCell::new(None) };
    static LANE_REGS: RefCell<Option<Box<LaneRegs>>> = const { RefCell::new(None) };
}

/// A zeroed register file of lanes on the heap (the pages are touched only where used).
fn new_lane_regs() -> Box<LaneRegs> {
    vec![[0.0; LANES]; N_REGS]
        .into_boxed_slice()
        .try_into()
        .unwrap_or_else(|_| unreachable!("a boxed slice of N_REGS lanes"))
}

/// Runs `f` on this thread's register file of lanes.
fn with_lane_regs(f: impl FnOnce(&mut LaneRegs)) {
    LANE_REGS.with(|cell| match cell.try_borrow_mut() {
        Ok(mut slot) => f(slot.get_or_insert_with(new_lane_regs)),
        Err(_) => f(&mut new_lane_regs()),
    });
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

    /// The number of instructions (loads and stores included).
    pub fn len(&self) -> usize {
        self.code.len()
            + self.params.len()
            + self.coefs.len()
            + self.ints.len()
            + self.xtj.len()
            + self.stores.len()
    }

    /// Whether it reads the time `t` (a program loads only the inputs its roots depend on).
    pub fn reads_t(&self) -> bool {
        self.xtj.iter().any(|&(_, s)| s == Scalar::T)
    }

    /// Whether it reads the mode number `j`.
    pub fn reads_j(&self) -> bool {
        self.xtj.iter().any(|&(_, s)| s == Scalar::J)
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
        if self.stores.is_empty() {
            return;
        }
        with_regs(|r| {
            // every load first: those of `j`, `c` and `ints` have registers of their own
            // (allocated after the mode-free instructions, which free none)
            r[..self.consts.len()].copy_from_slice(&self.consts);
            for &(d, i) in &self.params {
                r[usize::from(d)] = io.p[i as usize];
            }
            for &(d, k) in &self.coefs {
                r[usize::from(d)] = io.c[k as usize];
            }
            for &(d, k) in &self.ints {
                r[usize::from(d)] = io.ints[k as usize];
            }
            for &(d, s) in &self.xtj {
                r[usize::from(d)] = match s {
                    Scalar::X => io.x,
                    Scalar::T => io.t,
                    Scalar::J => io.j,
                };
            }
            exec_code(&self.code, io.road, r);
            for &(k, a) in &self.stores {
                if let Some(o) = out.get_mut(k as usize) {
                    *o = r[usize::from(a)];
                }
            }
        });
    }

    /// [`Program::run`] for `modes` modes at once, the inputs of the first `first` and each
    /// next one's `j` one more (`+ 1.0`): mode `i`'s `c` at `c[i * len..(i + 1) * len]` (`len =
    /// c.len() / modes`), its `ints` at `ints[i * n_ints..(i + 1) * n_ints]` (empty where there
    /// are not so many), its roots at `out[i * n..(i + 1) * n]` (`n = out.len() / modes`). The
    /// modes are computed [`LANES`] side by side (each instruction decoded once for them, every
    /// lane the scalar operation), and the instructions reading none of `j`, `c`, `ints`
    /// ([`Scope::hoist_mode_free`]) once for all: the values are those of `modes` calls of
    /// [`Program::run`], bit for bit.
    pub fn run_modes(
        &self,
        first: &Inputs<'_>,
        modes: usize,
        c: &[f64],
        ints: &[f64],
        n_ints: usize,
        out: &mut [f64],
    ) {
        if modes == 0 {
            return;
        }
        let (len, n) = (c.len() / modes, out.len() / modes);
        if self.zero_fill {
            let k = self.n_out.min(n);
            for i in 0..modes {
                out[i * n..i * n + k].fill(0.0);
            }
        }
        if self.stores.is_empty() {
            return;
        }
        with_lane_regs(|r| {
            self.start(first, r);
            let mut j = first.j;
            for block in (0..modes).step_by(LANES) {
                let lanes = LANES.min(modes - block);
                let mut js = [j; LANES];
                for jl in js.iter_mut().take(lanes) {
                    *jl = j;
                    j += 1.0;
                }
                for &(d, s) in &self.xtj {
                    if s == Scalar::J {
                        r[usize::from(d)] = js;
                    }
                }
                // lane by lane: one slice of each mode's cache and shapes
                for (l, m) in (block..block + lanes).enumerate() {
                    let cm = &c[m * len..(m + 1) * len];
                    for &(d, k) in &self.coefs {
                        r[usize::from(d)][l] = cm[k as usize];
                    }
                    let im = ints.get(m * n_ints..(m + 1) * n_ints).unwrap_or(&[]);
                    for &(d, k) in &self.ints {
                        r[usize::from(d)][l] = im[k as usize];
                    }
                }
                exec_code(&self.code[self.n_fixed..], first.road, r);
                for (l, o) in out[block * n..(block + lanes) * n]
                    .chunks_exact_mut(n.max(1))
                    .enumerate()
                {
                    for &(k, a) in &self.stores {
                        if let Some(o) = o.get_mut(k as usize) {
                            *o = r[usize::from(a)][l];
                        }
                    }
                }
            }
        });
    }

    /// The constants, the loads of `p`, `x` and `t`, and the instructions reading nothing else
    /// (the first [`Program::n_fixed`]).
    fn start(&self, io: &Inputs<'_>, r: &mut LaneRegs) {
        for (reg, &c) in r.iter_mut().zip(&self.consts) {
            *reg = [c; LANES];
        }
        for &(d, i) in &self.params {
            r[usize::from(d)] = [io.p[i as usize]; LANES];
        }
        for &(d, s) in &self.xtj {
            match s {
                Scalar::X => r[usize::from(d)] = [io.x; LANES],
                Scalar::T => r[usize::from(d)] = [io.t; LANES],
                Scalar::J => {}
            }
        }
        exec_code(&self.code[..self.n_fixed], io.road, r);
    }
}

/// Runs `code` on the register file `r` (of values or of lanes).
fn exec_code<V: Val>(code: &[Ins<u16>], road: Road<'_>, r: &mut [V; N_REGS]) {
    let g = |r: &[V; N_REGS], a: u16| r[usize::from(a)];
    for ins in code {
        match *ins {
            // loads and stores are taken out of the code
            Ins::Param(..) | Ins::X(_) | Ins::T(_) | Ins::J(_) | Ins::Coef(..) => {}
            Ins::Int(..) | Ins::Store(..) => {}
            Ins::AddMul(d, a, b, c) => {
                r[usize::from(d)] = g(r, a).zip3(g(r, b), g(r, c), |a, b, c| a + b * c)
            }
            Ins::SubMul(d, a, b, c) => {
                r[usize::from(d)] = g(r, a).zip3(g(r, b), g(r, c), |a, b, c| a - b * c)
            }
            Ins::Mul3(d, a, b, c) => {
                r[usize::from(d)] = g(r, a).zip3(g(r, b), g(r, c), |a, b, c| a * b * c)
            }
            Ins::Add(d, a, b) => r[usize::from(d)] = g(r, a).zip(g(r, b), |a, b| a + b),
            Ins::Sub(d, a, b) => r[usize::from(d)] = g(r, a).zip(g(r, b), |a, b| a - b),
            Ins::Mul(d, a, b) => r[usize::from(d)] = g(r, a).zip(g(r, b), |a, b| a * b),
            Ins::Div(d, a, b) => r[usize::from(d)] = g(r, a).zip(g(r, b), |a, b| a / b),
            Ins::Neg(d, a) => r[usize::from(d)] = g(r, a).map(|a| -a),
            Ins::Recip(d, a) => r[usize::from(d)] = g(r, a).map(f64::recip),
            Ins::Sqrt(d, a) => r[usize::from(d)] = g(r, a).map(f64::sqrt),
            Ins::Powi(d, a, n) => r[usize::from(d)] = g(r, a).map(|a| powi(a, n)),
            Ins::Powf(d, a, b) => r[usize::from(d)] = g(r, a).zip(g(r, b), f64::powf),
            Ins::Sin(d, a) => r[usize::from(d)] = g(r, a).map(f64::sin),
            Ins::Cos(d, a) => r[usize::from(d)] = g(r, a).map(f64::cos),
            Ins::Exp(d, a) => r[usize::from(d)] = g(r, a).map(f64::exp),
            Ins::Ln(d, a) => r[usize::from(d)] = g(r, a).map(f64::ln),
            Ins::Road(d, n, a) => {
                r[usize::from(d)] = g(r, a).map(|a| crate::road::derivative(road, n, a))
            }
            Ins::Select(d, a, b, x, y) => {
                r[usize::from(d)] =
                    g(r, a).zip4(
                        g(r, b),
                        g(r, x),
                        g(r, y),
                        |a, b, x, y| {
                            if a <= b {
                                x
                            } else {
                                y
                            }
                        },
                    )
            }
            Ins::Within(d, u, lo, hi) => {
                r[usize::from(d)] = g(r, u).zip3(g(r, lo), g(r, hi), |u, lo, hi| {
                    if lo <= u && u <= hi {
                        1.0
                    } else {
                        0.0
                    }
                })
            }
        }
    }
}

/// Runs `f` on this thread's register file.
fn with_regs(f: impl FnOnce(&mut Regs)) {
    REGS.with(|cell| match cell.try_borrow_mut() {
        Ok(mut slot) => f(slot.get_or_insert_with(new_regs)),
        // not reentrant in practice; a fresh file keeps it correct if it ever were
        Err(_) => f(&mut new_regs()),
    });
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

/// Fuses each product read once into its reader: `a + b * c` (`AddMul`), `a - b * c`
/// (`SubMul`), `(a * b) * c` (`Mul3`), the same operations in the same order. The code is in
/// single assignment (every register written once), so a product's operands still hold their
/// values where its reader stands.
fn fuse(code: Vec<Ins<u32>>) -> Vec<Ins<u32>> {
    let mut reads: HashMap<u32, usize> = HashMap::new();
    for ins in &code {
        ins.reads(&mut |r| *reads.entry(r).or_default() += 1);
    }
    // the products read once, by their destination
    let mut product: HashMap<u32, (usize, u32, u32)> = HashMap::new();
    for (i, ins) in code.iter().enumerate() {
        if let Ins::Mul(d, a, b) = *ins {
            if reads.get(&d) == Some(&1) {
                product.insert(d, (i, a, b));
            }
        }
    }
    let mut gone = vec![false; code.len()];
    let mut out = code.clone();
    for (i, ins) in code.iter().enumerate() {
        let take = |r: u32, gone: &mut Vec<bool>| -> Option<(u32, u32)> {
            let &(k, a, b) = product.get(&r)?;
            if gone[k] || k >= i {
                return None;
            }
            gone[k] = true;
            Some((a, b))
        };
        out[i] = match *ins {
            Ins::Add(d, x, y) => match take(y, &mut gone) {
                Some((a, b)) => Ins::AddMul(d, x, a, b),
                // addition commutes exactly
                None => match take(x, &mut gone) {
                    Some((a, b)) => Ins::AddMul(d, y, a, b),
                    None => *ins,
                },
            },
            Ins::Sub(d, x, y) => match take(y, &mut gone) {
                Some((a, b)) => Ins::SubMul(d, x, a, b),
                None => *ins,
            },
            // multiplication commutes exactly: x * (a * b) = (a * b) * x
            Ins::Mul(d, x, y) => match take(x, &mut gone) {
                Some((a, b)) => Ins::Mul3(d, a, b, y),
                None => match take(y, &mut gone) {
                    Some((a, b)) => Ins::Mul3(d, a, b, x),
                    None => *ins,
                },
            },
            _ => *ins,
        };
        // a product that became `Mul3` is no longer a plain product to fuse
        if let Ins::Mul3(d, ..) = out[i] {
            product.remove(&d);
        }
    }
    out.into_iter()
        .zip(gone)
        .filter_map(|(ins, g)| (!g).then_some(ins))
        .collect()
}

/// `code` with the instructions that read neither `j` nor `c` nor `ints` (loads of `p`, `x`,
/// `t`, and arithmetic on those and on constants) first, each part in its order, and the
/// registers they write. Single assignment: an instruction reads only registers written
/// before it, so the order stays valid and the values are the same.
fn mode_free_first(
    code: Vec<Ins<u32>>,
    consts: &HashMap<u32, f64>,
) -> (Vec<Ins<u32>>, HashSet<u32>) {
    let mut fixed: HashSet<u32> = HashSet::new();
    let (mut first, mut rest) = (Vec::new(), Vec::new());
    for ins in code {
        let free = match ins {
            Ins::Param(..) | Ins::X(_) | Ins::T(_) => true,
            Ins::J(_) | Ins::Coef(..) | Ins::Int(..) | Ins::Store(..) => false,
            _ => {
                let mut all = true;
                ins.reads(&mut |r| all &= fixed.contains(&r) || consts.contains_key(&r));
                all
            }
        };
        match (free, ins.dest()) {
            (true, Some(d)) => {
                fixed.insert(d);
                first.push(ins);
            }
            _ => rest.push(ins),
        }
    }
    first.extend(rest);
    (first, fixed)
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
    /// The register of each input loaded, by kind and index (each is loaded once).
    loads: HashMap<(u8, u32), u32>,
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
            loads: HashMap::new(),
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

    /// The register holding an input (`Param`, `X`, `T`, `J`, `Coef`, `Int`), loaded once.
    fn load(&mut self, f: impl Fn(u32) -> Ins<u32>) -> u32 {
        let key = match f(0) {
            Ins::Param(_, i) => (0, i),
            Ins::X(_) => (1, 0),
            Ins::T(_) => (2, 0),
            Ins::J(_) => (3, 0),
            Ins::Coef(_, k) => (4, k),
            Ins::Int(_, k) => (5, k),
            _ => return self.push(f),
        };
        if let Some(&r) = self.loads.get(&key) {
            return r;
        }
        let r = self.push(f);
        self.loads.insert(key, r);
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
            Ins::AddMul(_, a, b, c) => k(a)? + k(b)? * k(c)?,
            Ins::SubMul(_, a, b, c) => k(a)? - k(b)? * k(c)?,
            Ins::Mul3(_, a, b, c) => k(a)? * k(b)? * k(c)?,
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
        match (self.g.as_within(n), self.g.counterpart(n)) {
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
            .filter(|&(_, n)| {
                let skip = self.scope.zero_fill || self.scope.skip_zeros;
                !(skip && g.as_const(n) == Some(0.0))
            })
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
        // the loads first, the arithmetic, then every root's store
        let (loads, arith): (Vec<Ins<u32>>, Vec<Ins<u32>>) = std::mem::take(&mut self.code)
            .into_iter()
            .partition(Ins::is_load);
        let mut code = loads;
        code.extend(arith);
        for &(k, n) in &live {
            code.push(Ins::Store(k as u32, self.get(n)?));
        }
        self.assemble(code, roots.len())
    }

    /// Dead-code elimination, the fusion of products into their single user, and register
    /// allocation (constants in the first registers, the others reused after their last read);
    /// the loads and stores are taken out into the program's lists.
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
        let code = fuse(code);
        // what reads neither `j` nor `c` nor `ints` first (single assignment: such an
        // instruction reads only what is computed before it), those registers kept to the end
        let (code, fixed) = if self.scope.hoist_mode_free {
            mode_free_first(code, &self.consts)
        } else {
            (code, HashSet::new())
        };
        // constants actually read, in increasing register order
        let mut read: HashSet<u32> = HashSet::new();
        for ins in &code {
            ins.reads(&mut |r| {
                read.insert(r);
            });
        }
        let mut const_regs: Vec<u32> = self
            .consts
            .keys()
            .copied()
            .filter(|r| read.contains(r))
            .collect();
        const_regs.sort_unstable();
        if const_regs.len() >= N_REGS {
            return Err(Uncompiled(format!("{} constants", const_regs.len())));
        }
        let mut phys: HashMap<u32, u16> = HashMap::new();
        let mut consts = Vec::with_capacity(const_regs.len());
        for (i, &r) in const_regs.iter().enumerate() {
            phys.insert(r, i as u16);
            consts.push(self.consts[&r]);
        }
        let mut last: HashMap<u32, usize> = HashMap::new();
        for (i, ins) in code.iter().enumerate() {
            ins.reads(&mut |r| {
                last.insert(r, i);
            });
        }
        let mut free: Vec<u16> = Vec::new();
        let mut top = consts.len();
        let mut prog = Program {
            code: Vec::with_capacity(code.len()),
            consts,
            params: Vec::new(),
            coefs: Vec::new(),
            ints: Vec::new(),
            xtj: Vec::new(),
            stores: Vec::new(),
            n_out,
            zero_fill: self.scope.zero_fill,
            n_regs: 0,
            n_fixed: 0,
        };
        for (i, ins) in code.iter().enumerate() {
            // operands read for the last time free their registers before the destination is
            // allocated (the machine reads every operand before it writes)
            let mut reads: Vec<u32> = Vec::new();
            ins.reads(&mut |r| {
                if !reads.contains(&r) {
                    reads.push(r)
                }
            });
            for r in reads {
                let p = *phys
                    .get(&r)
                    .ok_or_else(|| Uncompiled(format!("register {r} read before written")))?;
                if last.get(&r) == Some(&i) && !self.consts.contains_key(&r) && !fixed.contains(&r)
                {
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
            match ins.map(|r| phys.get(&r).copied().unwrap_or(0)) {
                Ins::Param(d, i) => prog.params.push((d, i)),
                Ins::Coef(d, k) => prog.coefs.push((d, k)),
                Ins::Int(d, k) => prog.ints.push((d, k)),
                Ins::X(d) => prog.xtj.push((d, Scalar::X)),
                Ins::T(d) => prog.xtj.push((d, Scalar::T)),
                Ins::J(d) => prog.xtj.push((d, Scalar::J)),
                Ins::Store(k, a) => prog.stores.push((k, a)),
                other => {
                    if ins.dest().is_some_and(|d| fixed.contains(&d)) {
                        prog.n_fixed += 1;
                    }
                    prog.code.push(other)
                }
            }
        }
        prog.n_regs = top;
        Ok(prog)
    }

    /// The register holding node `n`'s value, with the instructions computing it.
    fn node(&mut self, n: NodeId) -> Result<u32, Uncompiled> {
        let g = self.g;
        if let Some(k) = self.preset(n) {
            return Ok(self.load(|d| Ins::Coef(d, k as u32)));
        }
        if let Some((k, var)) = self.split(n) {
            let sum = matches!(g.node(n), Node::Add(_));
            let k = *k as u32;
            let mut acc = self.load(|d| Ins::Coef(d, k));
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
        if let Some(c) = g.counterpart(n) {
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
                    SymKind::Param(i) => self.load(|d| Ins::Param(d, i as u32)),
                    SymKind::Const(c) => self.constant(c),
                    SymKind::Input if sym.name == "x" => self.load(Ins::X),
                    SymKind::Input => self.load(Ins::T),
                    SymKind::Index => self.load(Ins::J),
                    SymKind::IntegralValue(k) => self.load(|d| Ins::Int(d, k as u32)),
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
                            let shared = g.counterpart(x).and_then(|p| self.val.get(&p).copied());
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
