//! The trapezoidal rule on a coupled model's first-order form, each step solved in O(modes),
//! its forward sensitivities, and the static equilibrium it starts from.
//!
//! # State and columns
//!
//! The state is `X = [globals (nv) | member 1 (w) | ... | member N (w)]`, plus the mode sums
//! `S` (k) carried alongside. Every scalar of the run is stored with `nc` *columns*
//! (`x[var * nc + col]`):
//!
//! - derivatives ([`Columns::Derivatives`]): column 0 the value, `1..=n` the gradient, then the
//!   Hessian's lower triangle ([`hess_index`]), the layout of the coefficient rows; for a
//!   request restricted to some parameters ([`Request::with_wrt`]) only its wanted outputs, the
//!   same layout over those parameters (column `c` the rows' entry [`Work::ent`]`[c]`), each
//!   column the same arithmetic as in the full run;
//! - harmonics ([`Columns::Harmonics`]): columns `2h, 2h + 1` the real and imaginary parts of the
//!   response to the unit road harmonic `exp(i w_h u)`; the rows are real, so each part is a
//!   real right-hand side of its own.
//!
//! Every rate, sum and response is `row . cols` over `cols = [own | globals | S | roads | 1]`, and
//! for the derivative columns the product rule of hyper-dual numbers: column `d` of
//! `row . cols` is `sum over splits (a, b, c) of d` of `c * row^(a) . cols^(b)` (value: `(0, 0)`;
//! `d/dp_i`: `(i, 0), (0, i)`; `d2/dp_i dp_k`: `(ik, 0), (i, k), (k, i), (0, ik)`).
//!
//! # One step
//!
//! The system is affine in the state, `X' = J(t) X + c(t)`; the trapezoidal rule
//!
//! ```text
//! (I - h/2 J_{n+1}) X_{n+1} = X_n + h/2 F_n + h/2 c_{n+1},     F_n = J_n X_n + c_n
//! ```
//!
//! is one linear solve. Differentiated with respect to the parameters it is the same solve for
//! the sensitivities with `c` replaced by the explicit part of the differentiated rate
//! (`dJ X + dc`, and for second order the cross terms `dJ_i s_k + dJ_k s_i`), which is the part
//! of `row . cols` that does not multiply the unknown column itself. Columns are solved level
//! by level (value, gradient, Hessian), each level's explicit part computed with its own
//! unknowns set to zero.
//!
//! The solve is structured: member `j` couples to the rest only through the globals `g` and
//! the sums `S`, so with `P_j = I - h/2 A_j` (its own block, `w x w`) and `B_j, C_j` its
//! global and sum columns,
//!
//! ```text
//! m_j = y_j + Q_j [g; S],   y_j = P_j^-1 rhs_j,   Q_j = h/2 P_j^-1 [B_j C_j]
//! S   = sum_j (a_j m_j + b_j g) + e                (a_j, b_j: the summands' own and global columns)
//! ```
//!
//! and `[g; S]` solve a dense system of size `nv + k`; then `m_j` follow. O(N) per step and per
//! column, no allocation.

use crate::eval::{Request, ResponseError};
use crate::lower::plan::{ModeContext, Order};
use crate::lower::system::{mode_shapes, Coupled, Rate, RoadKind, SystemPlan};
use crate::road::Profile;
use crate::symbolic::build::hess_index;

use super::linalg::{
    gauss_solve, gauss_solve_fixed, gauss_solve_fixed_from, gauss_solve_sized, lu_factor, lu_solve,
    max_abs,
};

/// What the columns of the state are.
#[derive(Clone, Copy, Debug)]
pub(super) enum Columns<'a> {
    /// The value and the parameter derivatives of `order`, on the road `road`.
    Derivatives {
        /// The derivatives.
        order: Order,
        /// The road profile (`None`: smooth).
        road: Option<&'a Profile>,
        /// The outputs integrated ([`crate::eval::wrt_outputs`] of a restricted request,
        /// increasing; `None`: all of `order`): column `c` is output `outputs[c]`.
        outputs: Option<&'a [usize]>,
    },
    /// The real and imaginary parts of the responses to the unit harmonics `exp(i w u)`, no
    /// constant forcing, value only.
    Harmonics {
        /// The angular spatial frequencies (rad/m).
        w: &'a [f64],
    },
}

/// The sizes of one run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Dims {
    /// Global states.
    pub nv: usize,
    /// States of one member.
    pub w: usize,
    /// Mode sums.
    pub k: usize,
    /// Road inputs.
    pub nr: usize,
    /// Road arguments.
    pub na: usize,
    /// Columns of a row.
    pub ncol: usize,
    /// Global rows (equations, then responses) and global equations.
    pub ngr: usize,
    pub nge: usize,
    /// Member rows (equations, then summands) and member equations.
    pub nmr: usize,
    pub nme: usize,
    /// Modes.
    pub modes: usize,
    /// Scalar states, `nv + w * modes`.
    pub ns: usize,
    /// Derivative entries of the coefficient rows (`order.n_outputs(np)`).
    pub ndr: usize,
    /// Columns of every state, sum and road input (see the module docs).
    pub nc: usize,
    /// Parameters (of the rows' derivative entries).
    pub np: usize,
    /// The mode shapes' angles ([`SystemPlan::n_angles`]).
    pub nang: usize,
}

impl Dims {
    fn new(plan: &SystemPlan, modes: usize, np: usize, columns: &Columns<'_>) -> Dims {
        let (ndr, nc) = match columns {
            Columns::Derivatives {
                order,
                outputs: Some(sel),
                ..
            } => (order.n_outputs(np), sel.len()),
            Columns::Derivatives { order, .. } => (order.n_outputs(np), order.n_outputs(np)),
            Columns::Harmonics { w } => (1, 2 * w.len()),
        };
        let (nv, w) = (plan.globals.len(), plan.members.len());
        Dims {
            nv,
            w,
            k: plan.n_sums,
            nr: plan.roads.len(),
            na: plan.n_road_args,
            ncol: plan.n_cols(),
            ngr: plan.n_global_rows(),
            nge: plan.n_global_eqs,
            nmr: plan.n_member_rows(),
            nme: plan.n_member_eqs,
            modes,
            ns: nv + w * modes,
            ndr,
            nc,
            np,
            nang: plan.n_angles,
        }
    }

    /// Slots of one derivative entry of the global rows.
    fn sg(&self) -> usize {
        self.ngr * self.ncol
    }

    /// Slots of one derivative entry of one mode's member rows.
    fn sm(&self) -> usize {
        self.nmr * self.ncol
    }

    /// Size of the dense system in `[g; S]`.
    fn nb(&self) -> usize {
        self.nv + self.k
    }

    /// The first road column.
    fn c_road(&self) -> usize {
        self.w + self.nv + self.k
    }

    /// The state index of member `j` (0-based), state `r`.
    fn mvar(&self, j: usize, r: usize) -> usize {
        self.nv + j * self.w + r
    }
}

/// Everything known at one time point of the run.
#[derive(Clone, Debug, Default)]
pub(super) struct Point {
    /// The time.
    pub t: f64,
    /// Global rows, derivative-major (`ndr * sg`).
    glob: Vec<f64>,
    /// Member rows of every mode, `[mode][derivative][slot]`.
    mem: Vec<f64>,
    /// Road arguments, derivative-major (`ndr * 2 na`).
    args: Vec<f64>,
    /// Road inputs, `[input][col]`.
    road: Vec<f64>,
    /// The state, `[var][col]`.
    pub x: Vec<f64>,
    /// The mode sums, `[sum][col]`.
    pub s: Vec<f64>,
    /// The rates `X'`, `[var][col]`.
    f: Vec<f64>,
}

impl Point {
    fn size(&mut self, d: &Dims) {
        resize(&mut self.glob, d.ndr * d.sg());
        resize(&mut self.mem, d.modes * d.ndr * d.sm());
        resize(&mut self.args, d.ndr * 2 * d.na);
        resize(&mut self.road, d.nr * d.nc);
        resize(&mut self.x, d.ns * d.nc);
        resize(&mut self.s, d.k * d.nc);
        resize(&mut self.f, d.ns * d.nc);
    }

    /// Mode `j`'s member rows (every derivative entry).
    fn mem_rows(&self, d: &Dims, j: usize) -> &[f64] {
        let n = d.ndr * d.sm();
        &self.mem[j * n..(j + 1) * n]
    }
}

/// Sets `v` to `n` zeros, reusing its allocation.
fn resize(v: &mut Vec<f64>, n: usize) {
    v.clear();
    v.resize(n, 0.0);
}

/// The factors of one step's matrix `I - h/2 J_{n+1}` (see the module docs).
#[derive(Clone, Debug, Default)]
struct Factor {
    /// `P_j^-1`, `[mode][w][w]`.
    pinv: Vec<f64>,
    /// `Q_j = h/2 P_j^-1 [B_j C_j]`, `[mode][w][nb]`.
    hq: Vec<f64>,
    /// The summands' own columns `a_j`, `[mode][k][w]`.
    a: Vec<f64>,
    /// The dense system in `[g; S]`, LU-factored, and its pivots.
    m: Vec<f64>,
    piv: Vec<usize>,
    /// The nonzero columns of each `[B_j C_j]` (`[mode][nb]`, the first `n_nz[j]` valid):
    /// the only columns of `Q_j` that are set.
    nz: Vec<usize>,
    n_nz: Vec<usize>,
    /// Scratch: one member block and its pivots (the block, then two vectors of `w`: see
    /// [`step_value_fused`]).
    p: Vec<f64>,
    ppiv: Vec<usize>,
    /// [`step_value_fused`]: the sums that are unknowns of the dense system at this step (an
    /// equation reads them), each sum's unknown (`usize::MAX`: none), and the solution in the
    /// coupling columns' order (`nb`).
    act: Vec<usize>,
    slot: Vec<usize>,
    zf: Vec<f64>,
    /// [`active_sums`]' scratch: each sum's column bits in the equation rows, or-ed.
    read: Vec<u64>,
    /// [`step_value_fused`]: the dense system without its kinematic rows, its right-hand
    /// side and the unknowns it keeps.
    red: Vec<f64>,
    zr: Vec<f64>,
    rest: Vec<usize>,
    /// [`step_value_fused`] on the common block structure: the sums no equation reads that
    /// the reported response reads, at a step that ends on a requested time (the others are
    /// not summed: nothing reads them).
    want: Vec<usize>,
    /// [`step_value_fused`] on the common block structure: each unknown of the dense system's
    /// coupling column at this step (the first `nv + active sums` valid, increasing).
    ucol: Vec<usize>,
    /// [`active_sums`]: the active sums of the last step of the run, as bits (`None`: none yet
    /// or more than 64 sums), and the [`Shape`] of the step with the index of its specialised
    /// form (`usize::MAX`: none).
    mask: Option<u64>,
    shape: Option<(Shape, usize)>,
    /// [`step_value_fused`] on the common block structure: the members' inverted blocks
    /// `P_j^-1` of the last step lengths, [`BLOCK_SLOTS`] slots chosen by the bits of `hh`
    /// ([`block_slot`]), `[slot][mode][BLOCK_LEN]`: `hh`, the two own columns the block was
    /// formed from, a pad, `P_j^-1`. A block is taken from its slot only where `hh` and the
    /// own columns are the same bits (the same inputs: the same inverse); the runs' step
    /// lengths take a few values each (the step ends are rounded times), so most steps find
    /// every block.
    blocks: Vec<f64>,
    /// [`step_value_fused`]'s fixed shapes in pairs: the vehicle's part of the dense system of
    /// the last step lengths, [`BLOCK_SLOTS`] slots as [`Factor::blocks`]' ([`Vehicle`]).
    vehicle: Vec<Vehicle>,
    /// The steps that took the members' blocks and the vehicle's part from their slots
    /// (tests: the paths the bit-for-bit tests must cover; not reset by [`Work::setup`]).
    #[cfg(test)]
    hits: [usize; 2],
}

/// The most vehicle rows (odd globals) of the reduced dense system, its size, kinematic rows
/// and coupling entries of the vehicle's equations a [`Vehicle`] holds.
const VEH_ROWS: usize = 2;
const VEH_RED: usize = 4;
const VEH_KIN: usize = 2;
const VEH_KEY: usize = 16;

/// The vehicle's rows of the dense system of [`step_value_fused`] (the fixed shapes, in
/// pairs), from the inputs they are formed from: the step half-length `hh`, the number of
/// unknowns and the coupling columns of the vehicle's equation rows (as bits: the same bits,
/// the same rows). They are the same at every step with those inputs, and so is the part of
/// the elimination that only they enter: the kinematic rows' multipliers in them, and the
/// first steps of the Gaussian elimination while the sums' rows are zero in the pivot column
/// (every sum row's multiplier zero: the rows and the pivots the vehicle's alone).
#[derive(Clone, Copy, Debug, Default)]
struct Vehicle {
    /// `hh`'s bits (0: an empty slot; `hh > 0`), the unknowns, the coupling entries.
    hh: u64,
    na: usize,
    key: [u64; VEH_KEY],
    /// Each vehicle row's entry in each kinematic column (its multiplier there).
    kl: [[f64; VEH_KIN]; VEH_ROWS],
    /// The vehicle rows of the reduced system after `s` elimination steps, `pre[s]`.
    pre: [[[f64; VEH_RED]; VEH_ROWS]; VEH_ROWS + 1],
    /// The largest magnitude of their entries before the first step ([`max_abs`]).
    scale: f64,
    /// The steps recorded (each pivot finite, its inverse too): step `i`'s pivot row, the
    /// pivot's magnitude and each later vehicle row's multiplier.
    steps: usize,
    piv: [usize; VEH_ROWS],
    best: [f64; VEH_ROWS],
    l: [[f64; VEH_ROWS]; VEH_ROWS],
}

impl Vehicle {
    /// The elimination steps of the `nv` vehicle rows `rows` (`n` columns each, `pre[0]`)
    /// alone, recorded as far as each pivot and its inverse are finite and nonzero (the
    /// operations of [`gauss_solve_fixed`] on those rows, the sums' rows zero in the pivot
    /// columns).
    fn record(&mut self, nv: usize, n: usize) {
        let mut a = self.pre[0];
        self.scale = a[..nv].iter().fold(0.0, |m, row| max_abs(m, &row[..n]));
        self.steps = 0;
        for i in 0..nv {
            let mut p = i;
            let mut best = a[i][i].abs();
            for (r, row) in a.iter().enumerate().take(nv).skip(i + 1) {
                let x = row[i].abs();
                if x > best {
                    best = x;
                    p = r;
                }
            }
            if best.is_nan() || best <= 0.0 {
                return;
            }
            if p != i {
                a.swap(i, p);
            }
            let inv = 1.0 / a[i][i];
            if !inv.is_finite() {
                return;
            }
            let (upper, lower) = a.split_at_mut(i + 1);
            let piv = &upper[i];
            for (r, row) in lower.iter_mut().enumerate().take(nv - i - 1) {
                let l = row[i] * inv;
                self.l[i][i + 1 + r] = l;
                if l != 0.0 {
                    for c in i + 1..n {
                        row[c] -= l * piv[c];
                    }
                }
            }
            self.piv[i] = p;
            self.best[i] = best;
            self.pre[i + 1] = a;
            self.steps = i + 1;
        }
    }
}

/// The slots of [`Factor::blocks`].
const BLOCK_SLOTS: usize = 32;
/// The numbers of one member's entry in [`Factor::blocks`].
const BLOCK_LEN: usize = 8;

/// The slot of [`Factor::blocks`] for the step half-length `hh` (its bits mixed, so that
/// lengths that differ in the last bits spread over the slots).
#[inline(always)]
fn block_slot(hh: f64) -> usize {
    (hh.to_bits().wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - BLOCK_SLOTS.trailing_zeros()))
        as usize
}

/// `inv = P^-1` for a small `w x w` block `p` (destroyed): closed forms for `w <= 2`, else an
/// LU factorisation. `false` if `P` is singular to working precision.
#[inline(always)]
fn invert_small(p: &mut [f64], w: usize, piv: &mut [usize], inv: &mut [f64]) -> bool {
    match w {
        1 => {
            let ok = p[0].abs() > 0.0 && p[0].is_finite();
            inv[0] = 1.0 / p[0];
            ok
        }
        2 => {
            let det = p[0] * p[3] - p[1] * p[2];
            // the largest entry (a NaN entry makes `det` NaN, refused first, so the plain
            // comparison gives what `f64::max` would)
            let big = |a: f64, b: f64| if a > b { a } else { b };
            let scale = big(big(p[0].abs(), p[1].abs()), big(p[2].abs(), p[3].abs()));
            // also rejects NaN
            if det.is_nan() || det.abs() <= 1e-13 * scale * scale {
                return false;
            }
            let r = 1.0 / det;
            inv.copy_from_slice(&[p[3] * r, -p[1] * r, -p[2] * r, p[0] * r]);
            true
        }
        _ => {
            if !lu_factor(p, w, piv) {
                return false;
            }
            inv.fill(0.0);
            for r in 0..w {
                inv[r * w + r] = 1.0;
            }
            lu_solve(p, w, piv, inv, w, (0, w));
            true
        }
    }
}

/// How a run shares its coefficient rows with another run over the same request
/// ([`Scheme::Extrapolated`](super::Scheme)'s two runs: every second step point of the run at
/// `h/2` is a step point of the run at `h`, bit for bit).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Reuse {
    /// Evaluates every step point's rows.
    Off,
    /// Evaluates them and keeps them in [`Work`] (value-order rows only, up to
    /// [`CACHE_LIMIT`] numbers).
    Record,
    /// Takes the rows of a step point at exactly the time of a kept one from the previous
    /// `Record` run on the same `Work` and request; evaluates the others.
    Replay,
}

/// The most numbers a [`Reuse::Record`] run keeps (16 MB); past it the later step points are
/// evaluated again.
pub(super) const CACHE_LIMIT: usize = 1 << 21;

/// The coefficient rows of the step points of a [`Reuse::Record`] run: step `i`'s time
/// `t[i]` and its global rows, member rows and road arguments (value entries only) at
/// `rows[i * len..(i + 1) * len]`.
#[derive(Clone, Debug, Default)]
struct RowCache {
    t: Vec<f64>,
    rows: Vec<f64>,
    /// Numbers per step point (0: nothing kept).
    len: usize,
}

impl RowCache {
    /// The numbers of one point's rows, value-order rows only (`0` otherwise).
    fn len_of(d: &Dims) -> usize {
        if d.ndr == 1 {
            d.sg() + d.modes * d.sm() + 2 * d.na
        } else {
            0
        }
    }

    /// Empties the cache for a run of sizes `d`.
    fn start(&mut self, d: &Dims) {
        self.t.clear();
        self.rows.clear();
        self.len = RowCache::len_of(d);
    }

    /// Keeps the rows of `pt`, while under [`CACHE_LIMIT`].
    fn push(&mut self, pt: &Point) {
        if self.len == 0 || self.rows.len() + self.len > CACHE_LIMIT {
            return;
        }
        self.t.push(pt.t);
        self.rows.extend_from_slice(&pt.glob);
        self.rows.extend_from_slice(&pt.mem);
        self.rows.extend_from_slice(&pt.args);
    }

    /// Copies the kept rows at exactly time `t` into `pt` if there are some (`at`: the first
    /// kept point not yet passed, advanced; the times asked for increase).
    fn fetch(&self, d: &Dims, t: f64, at: &mut usize, pt: &mut Point) -> bool {
        if self.len == 0 || self.len != RowCache::len_of(d) {
            return false;
        }
        while *at < self.t.len() && self.t[*at] < t {
            *at += 1;
        }
        if *at >= self.t.len() || self.t[*at] != t {
            return false;
        }
        let src = &self.rows[*at * self.len..(*at + 1) * self.len];
        let (glob, rest) = src.split_at(pt.glob.len());
        let (mem, args) = rest.split_at(pt.mem.len());
        pt.glob.copy_from_slice(glob);
        pt.mem.copy_from_slice(mem);
        pt.args.copy_from_slice(args);
        pt.t = t;
        true
    }
}

/// Reusable buffers of the integration.
#[derive(Clone, Debug, Default)]
pub(super) struct Work {
    d: Dims,
    /// The equation row of each global / member state (`None`: [`Rate::Next`]).
    glob_eq: Vec<Option<usize>>,
    mem_eq: Vec<Option<usize>>,
    /// The member states with an equation: `(state, equation row)`.
    mem_eqs: Vec<(usize, usize)>,
    /// The global states that are no other state's derivative (the static unknowns).
    heads: Vec<usize>,
    /// The late sums ([`SystemPlan::late_sums`]), summed by [`response`] only.
    late: Vec<usize>,
    /// The globals whose rate is the next global ([`Rate::Next`]), increasing, and for each
    /// global whether it is one of them (then `false` once more, for the sums).
    kin: Vec<usize>,
    is_kin: Vec<bool>,
    /// Product-rule splits `(row entry, column, factor)` of every column, column `d`'s at
    /// `splits[split_at[d]..split_at[d + 1]]`.
    splits: Vec<(usize, usize, f64)>,
    split_at: Vec<usize>,
    /// The derivative entry of the rows each column is (`[col]`: the identity but for a
    /// restricted request, [`Columns::Derivatives`]' `outputs`).
    ent: Vec<usize>,
    /// Gradient columns (`np`, or the restricted request's parameters; not in [`Dims`], which
    /// is copied at every step and stays small).
    ng: usize,
    /// The columns of each member row that may be nonzero ([`SystemPlan::member_may_read`];
    /// every column if not known), row `r`'s at `mem_nz[mem_nz_at[r]..mem_nz_at[r + 1]]`,
    /// increasing: the derivative levels' products with the others are `+-0`, left out
    /// ([`Rows::dot_nz`]).
    mem_nz: Vec<usize>,
    mem_nz_at: Vec<usize>,
    /// The constant column's value in each column (1 for the value, else 0).
    konst: Vec<f64>,
    /// The column ranges solved one after the other.
    levels: Vec<(usize, usize)>,
    /// The current and the next time point.
    pts: [Point; 2],
    fac: Factor,
    /// One row set's columns, `[col][column]` ([`gather`]).
    cols: Vec<f64>,
    /// Explicit part of each equation state's rate at the new time, `[var][col]`.
    e: Vec<f64>,
    /// Explicit part of each sum, `[sum][col]`.
    esum: Vec<f64>,
    /// The dense system's right-hand sides, `[nb][col]`.
    z: Vec<f64>,
    /// One member's `y_j`, `[w][col]`.
    y: Vec<f64>,
    /// The equilibrium's matrix and pivots.
    keq: Vec<f64>,
    kpiv: Vec<usize>,
    /// Road composition scratch (`2 nc`).
    tmp: Vec<f64>,
    /// The response at an output time, `[col]`.
    pub out: Vec<f64>,
    /// Request time indices sorted by time.
    sorted: Vec<usize>,
    /// The member rows' time-free parts, `[mode][part]` ([`fill_member_cache`], at the start
    /// of every run).
    mcache: Vec<f64>,
    /// The mode shapes at the point [`eval_rows`] evaluates.
    shapes: Shapes,
    /// The rows kept by a [`Reuse::Record`] run (not reset by [`Work::setup`]).
    cache: RowCache,
    /// The coarse run's current and next state in [`integrate_extrapolated_value`].
    coarse: [State; 2],
    /// Whether the members have the common block structure: two states `[q, q']` and one
    /// equation, the rate of `q'` ([`Work::setup`] detects it from the plan); then
    /// [`step_value_fused`] takes its specialised form.
    pub(super) block2: bool,
    /// Whether the globals are pairs `[y, y']` with `y`'s rate `y'` and `y_q'`'s equation `q`
    /// (the vehicles' displacements and velocities: [`Shape::pairs`]; from the plan).
    pairs: bool,
    /// Always take the generic [`step_value_fused`] (tests: the oracle of the specialised
    /// one; not reset by [`Work::setup`]).
    pub(super) generic: bool,
    /// The mode shapes by `sin_cos(j a)` for every mode instead of [`mode_shapes`]' angle
    /// addition (tests: the oracle of the recurrence's rounding; not reset by
    /// [`Work::setup`]).
    pub(super) direct_shapes: bool,
    /// The response the run reports (its sums are the only ones the specialised step forms
    /// besides those an equation reads).
    resp: usize,
    /// Whether the next [`step_value_fused`] is at the point of the last one, its rows the
    /// same ([`integrate_extrapolated_value`]'s coarse step after the fine one): then the
    /// active sums are those found then ([`active_sums`]).
    same_rows: bool,
    /// The coupling columns (`0..nb`, bit `c`; past 64 always) some member equation may read
    /// and whether some summand may read a global ([`SystemPlan::member_nonzero`]: the
    /// others are identically zero; [`Shape::cpl`], [`Shape::sum_glob`]).
    cpl: u64,
    sum_glob: bool,
    /// Whether some summand may read a road input or the constant column (else the summands'
    /// forcing is identically zero: [`Shape::sum_forcing`]).
    sum_forcing: bool,
    /// The sums whose summand may read the member's second own column (bit `m`; past 64
    /// always; [`Shape::sum_vel`]).
    sum_vel: u64,
}

/// `name = value, ...` of the parameters by index (the coupled kernels do not name them).
pub(super) fn describe(p: &[f64]) -> String {
    p.iter()
        .enumerate()
        .map(|(i, v)| format!("p[{i}] = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The name of derivative column `d` for `np` parameters: `value`, `d/dp[i]`, `d2/dp[i] dp[k]`.
fn column_name(d: usize, np: usize) -> String {
    if d == 0 {
        return "value".into();
    }
    if d <= np {
        return format!("d/dp[{}]", d - 1);
    }
    let (i, k) = hess_pair(d - 1 - np);
    format!("d2/dp[{i}] dp[{k}]")
}

impl Work {
    /// Whether the last fixed-shape value step was one of the built-in vehicles' (every size a
    /// constant: [`step_value_fused`]'s kinds; tests).
    #[cfg(test)]
    pub(super) fn took_fixed_shape(&self) -> bool {
        matches!(self.fac.shape, Some((_, kind)) if kind < 4)
    }

    /// The value steps that took the members' inverted blocks and the vehicle's part of the
    /// dense system from their slots (tests).
    #[cfg(test)]
    pub(super) fn slot_hits(&self) -> [usize; 2] {
        self.fac.hits
    }

    /// Sizes the buffers for a run of `plan` with `columns` (reusing the allocations).
    fn setup(&mut self, plan: &SystemPlan, modes: usize, np: usize, columns: &Columns<'_>) {
        let d = Dims::new(plan, modes, np, columns);
        self.d = d;
        self.ng = match columns {
            Columns::Derivatives {
                outputs: Some(sel), ..
            } => sel.iter().filter(|&&o| (1..=np).contains(&o)).count(),
            Columns::Derivatives { .. } => np,
            Columns::Harmonics { .. } => 0,
        };
        self.same_rows = false;
        let eq = |r: &Rate| match *r {
            Rate::Next => None,
            Rate::Equation(e) => Some(e as usize),
        };
        self.glob_eq.clear();
        self.glob_eq.extend(plan.global_rates.iter().map(eq));
        self.mem_eq.clear();
        self.mem_eq.extend(plan.member_rates.iter().map(eq));
        self.mem_eqs.clear();
        self.mem_eqs.extend(
            self.mem_eq
                .iter()
                .enumerate()
                .filter_map(|(r, e)| e.map(|e| (r, e))),
        );
        self.heads.clear();
        self.heads
            .extend((0..d.nv).filter(|&i| i == 0 || plan.global_rates[i - 1] != Rate::Next));
        self.late.clear();
        self.late.extend(plan.late_sums.iter().map(|&m| m as usize));
        self.splits.clear();
        self.split_at.clear();
        self.ent.clear();
        match columns {
            Columns::Derivatives {
                outputs: Some(sel), ..
            } => self.ent.extend_from_slice(sel),
            _ => self.ent.extend(0..d.nc),
        }
        match columns {
            Columns::Derivatives { .. } => {
                // the columns' own parameters `0..ng`, each the rows' parameter
                // `ent[1 + i] - 1`: the splits' row entries by `ent`, their columns as they are
                let n = self.ng;
                let ent = &self.ent;
                for c in 0..d.nc {
                    self.split_at.push(self.splits.len());
                    if c == 0 {
                        self.splits.push((0, 0, 1.0));
                    } else if c <= n {
                        self.splits.extend([(ent[c], 0, 1.0), (0, c, 1.0)]);
                    } else {
                        let (i, k) = hess_pair(c - 1 - n);
                        self.splits.push((ent[c], 0, 1.0));
                        if i == k {
                            self.splits.push((ent[1 + i], 1 + i, 2.0));
                        } else {
                            self.splits
                                .extend([(ent[1 + i], 1 + k, 1.0), (ent[1 + k], 1 + i, 1.0)]);
                        }
                        self.splits.push((0, c, 1.0));
                    }
                }
            }
            Columns::Harmonics { .. } => {
                for c in 0..d.nc {
                    self.split_at.push(self.splits.len());
                    self.splits.push((0, c, 1.0));
                }
            }
        }
        self.split_at.push(self.splits.len());
        self.mem_nz.clear();
        self.mem_nz_at.clear();
        for r in 0..d.nmr {
            self.mem_nz_at.push(self.mem_nz.len());
            self.mem_nz
                .extend((0..d.ncol).filter(|&c| plan.member_may_read(r, c)));
        }
        self.mem_nz_at.push(self.mem_nz.len());
        resize(&mut self.konst, d.nc);
        self.levels.clear();
        match columns {
            Columns::Derivatives { order, .. } => {
                self.konst[0] = 1.0;
                self.levels.push((0, 1));
                if *order >= Order::Gradient && self.ng > 0 {
                    self.levels.push((1, 1 + self.ng));
                }
                if *order >= Order::Hessian && self.ng > 0 {
                    self.levels.push((1 + self.ng, d.nc));
                }
            }
            Columns::Harmonics { .. } => self.levels.push((0, d.nc)),
        }
        for p in &mut self.pts {
            p.size(&d);
        }
        let nb = d.nb();
        resize(&mut self.fac.pinv, d.modes * d.w * d.w);
        resize(&mut self.fac.hq, d.modes * d.w * nb);
        resize(&mut self.fac.a, d.modes * d.k * d.w);
        resize(&mut self.fac.m, nb * nb);
        self.fac.piv.clear();
        self.fac.piv.resize(nb, 0);
        self.fac.nz.clear();
        self.fac.nz.resize(d.modes * nb, 0);
        self.fac.n_nz.clear();
        self.fac.n_nz.resize(d.modes, 0);
        resize(&mut self.fac.p, d.w * d.w + 2 * d.w);
        // every entry's `hh` zero: no step has it (`hh > 0`), so every slot starts empty
        resize(&mut self.fac.blocks, BLOCK_SLOTS * d.modes * BLOCK_LEN);
        self.fac.vehicle.clear();
        self.fac.vehicle.resize(BLOCK_SLOTS, Vehicle::default());
        self.fac.ppiv.clear();
        self.fac.ppiv.resize(d.w, 0);
        self.fac.act.clear();
        self.fac.mask = None;
        self.fac.shape = None;
        self.fac.slot.clear();
        self.fac.slot.resize(d.k, usize::MAX);
        resize(&mut self.fac.zf, nb);
        resize(&mut self.fac.red, nb * nb);
        resize(&mut self.fac.zr, nb);
        self.fac.rest.clear();
        // the globals whose rate is the next global (the dense system's kinematic rows);
        // `is_kin[nv]` false for the sums
        self.is_kin.clear();
        self.is_kin
            .extend((0..d.nv).map(|i| self.glob_eq[i].is_none() && i + 1 < d.nv));
        self.is_kin.push(false);
        self.kin.clear();
        self.kin.extend((0..d.nv).filter(|&i| self.is_kin[i]));
        self.pairs = d.nv.is_multiple_of(2)
            && (0..d.nv).all(|i| {
                let eq = (i % 2 == 1).then_some(i / 2);
                self.glob_eq[i] == eq && self.is_kin[i] == (i % 2 == 0)
            });
        self.block2 =
            d.w == 2 && d.nme == 1 && plan.member_rates[..] == [Rate::Next, Rate::Equation(0)];
        // the couplings the lowering knows to be identically zero
        let mem_eqs = &self.mem_eqs;
        self.cpl = (0..nb.min(64))
            .filter(|&c| {
                mem_eqs
                    .iter()
                    .any(|&(_, q)| plan.member_may_read(q, d.w + c))
            })
            .fold(0, |m, c| m | 1 << c);
        self.sum_glob =
            (0..d.k).any(|m| (0..d.nv).any(|c| plan.member_may_read(d.nme + m, d.w + c)));
        self.sum_forcing =
            (0..d.k).any(|m| (d.c_road()..d.ncol).any(|c| plan.member_may_read(d.nme + m, c)));
        self.sum_vel = (0..d.k.min(64))
            .filter(|&m| d.w < 2 || plan.member_may_read(d.nme + m, 1))
            .fold(0, |b, m| b | 1 << m);
        self.fac.want.clear();
        self.fac.ucol.clear();
        self.fac.ucol.resize(nb, 0);
        resize(&mut self.cols, d.ncol * d.nc);
        resize(&mut self.e, d.ns * d.nc);
        resize(&mut self.esum, d.k * d.nc);
        resize(&mut self.z, nb * d.nc);
        resize(&mut self.y, d.w * d.nc);
        resize(&mut self.keq, d.nge * d.nge);
        self.kpiv.clear();
        self.kpiv.resize(d.nge, 0);
        resize(&mut self.tmp, (2 * d.nc).max(d.ncol));
        resize(&mut self.out, d.nc);
    }
}

/// The pair `(i, k)`, `i >= k`, of Hessian entry `h` ([`hess_index`]`(i, k) == h`).
fn hess_pair(h: usize) -> (usize, usize) {
    let mut i = 0;
    while (i + 1) * (i + 2) / 2 <= h {
        i += 1;
    }
    (i, h - i * (i + 1) / 2)
}

/// A set of coefficient rows, derivative-major: entry `a` of row `r`, column `c` at
/// `rows[a * stride + r * ncol + c]`.
#[derive(Clone, Copy)]
struct Rows<'a> {
    rows: &'a [f64],
    stride: usize,
    ncol: usize,
}

impl Rows<'_> {
    /// Column `c` of `row_r . cols` by the product rule: the sum over `c`'s splits `(a, b, f)`
    /// of `f * row_r^(a) . cols^(b)` (`cols[b * ncol + column]`, see [`gather`]).
    #[inline]
    fn dot(&self, r: usize, cols: &[f64], _nc: usize, splits: &[(usize, usize, f64)]) -> f64 {
        let n = self.ncol;
        let mut acc = 0.0;
        for &(a, b, f) in splits {
            let start = a * self.stride + r * n;
            let row = &self.rows[start..start + n];
            let col = &cols[b * n..(b + 1) * n];
            let s: f64 = row.iter().zip(col).map(|(v, c)| v * c).sum();
            acc += f * s;
        }
        acc
    }

    /// [`Rows::dot`] over the columns `nz` only, the others' entries zero in every derivative
    /// (identically zero coefficients, [`Work::mem_nz`]): their products are `+-0`, so each
    /// partial sum is the same but for the sign of a zero, and the result, added to the `+0`
    /// the sum starts from, the same bits (the state finite: an infinite or NaN state is
    /// reported at the next output time all the same).
    #[inline]
    fn dot_nz(&self, r: usize, cols: &[f64], nz: &[usize], splits: &[(usize, usize, f64)]) -> f64 {
        let n = self.ncol;
        let mut acc = 0.0;
        for &(a, b, f) in splits {
            let start = a * self.stride + r * n;
            let row = &self.rows[start..start + n];
            let col = &cols[b * n..(b + 1) * n];
            debug_assert!((0..n).all(|c| nz.contains(&c) || row[c] == 0.0));
            let s: f64 = nz.iter().map(|&c| row[c] * col[c]).sum();
            acc += f * s;
        }
        acc
    }

    /// The value of row `r`'s column `c`.
    #[inline]
    fn val(&self, r: usize, c: usize) -> f64 {
        self.rows[r * self.ncol + c]
    }
}

/// The global rows of `pt`.
fn glob_rows<'a>(d: &Dims, pt: &'a Point) -> Rows<'a> {
    Rows {
        rows: &pt.glob,
        stride: d.sg(),
        ncol: d.ncol,
    }
}

/// Mode `j`'s member rows of `pt`.
fn mem_rows<'a>(d: &Dims, pt: &'a Point, j: usize) -> Rows<'a> {
    Rows {
        rows: pt.mem_rows(d, j),
        stride: d.sm(),
        ncol: d.ncol,
    }
}

/// The kernels' context of mode `j` (1-based) for the request.
fn ctx<'a>(req: &Request<'a>, j: usize) -> ModeContext<'a> {
    ModeContext {
        p: req.params,
        x: req.x,
        j: j as f64,
        road: req.road,
    }
}

/// The member rows' time-free parts of every mode for `order` ([`Coupled::member_cache`]) into
/// `cache`, `[mode][part]`: once per run.
fn fill_member_cache(
    sys: &dyn Coupled,
    req: &Request<'_>,
    order: Order,
    d: &Dims,
    cache: &mut Vec<f64>,
) {
    let len = sys.member_cache_len(order);
    resize(cache, len * d.modes);
    for (j, c) in cache.chunks_exact_mut(len.max(1)).enumerate().take(d.modes) {
        sys.member_cache(order, &ctx(req, j + 1), &mut c[..len]);
    }
}

/// The mode shapes of one point: the angles and every mode's `sin(j a_i)`, `cos(j a_i)`.
#[derive(Clone, Debug, Default)]
struct Shapes {
    /// `a_i` ([`Coupled::angles`]).
    angles: Vec<f64>,
    /// `[mode][2 i + {0: sin, 1: cos}]` ([`mode_shapes`]).
    rows: Vec<f64>,
    /// [`Work::direct_shapes`].
    direct: bool,
}

impl Shapes {
    /// The shapes of every mode at `t`.
    fn fill(&mut self, sys: &dyn Coupled, req: &Request<'_>, order: Order, d: &Dims, t: f64) {
        let n = 2 * d.nang;
        if n == 0 {
            return;
        }
        self.angles.resize(d.nang, 0.0);
        self.rows.resize(n * d.modes, 0.0);
        sys.angles(order, &ctx(req, 1), t, &mut self.angles);
        if self.direct {
            for (j, row) in self.rows.chunks_exact_mut(n).enumerate() {
                for (i, &a) in self.angles.iter().enumerate() {
                    let (s, c) = ((j + 1) as f64 * a).sin_cos();
                    row[2 * i] = s;
                    row[2 * i + 1] = c;
                }
            }
        } else {
            mode_shapes(&self.angles, d.modes, &mut self.rows);
        }
    }
}

/// Evaluates the rows and road arguments at `t` into `pt`, the member rows from their
/// time-free parts `cache` ([`fill_member_cache`] for the same `order`) and the mode shapes
/// (into `shapes`).
#[allow(clippy::too_many_arguments)]
fn eval_rows(
    sys: &dyn Coupled,
    req: &Request<'_>,
    order: Order,
    d: &Dims,
    t: f64,
    cache: &[f64],
    shapes: &mut Shapes,
    pt: &mut Point,
) {
    pt.t = t;
    let first = ctx(req, 1);
    sys.global_rows(order, &first, t, &mut pt.glob);
    shapes.fill(sys, req, order, d, t);
    // every mode at once, its number counted up from the first's (exact: small integers)
    let n = d.ndr * d.sm();
    sys.member_rows_cached_modes(
        order,
        &first,
        t,
        d.modes,
        cache,
        &shapes.rows[..2 * d.nang * d.modes],
        &mut pt.mem[..d.modes * n],
    );
    sys.road_args(order, &first, t, &mut pt.args);
}

/// `r, r', r'', r'''` of the profile at `u`: `r^(n)(u) = sum_k a_k w_k^n cos(w_k u - phi_k +
/// n pi/2)` (the convention of [`Profile::derivative`]), one `sin_cos` per harmonic.
pub(super) fn profile_derivatives(road: &Profile, u: f64) -> [f64; 4] {
    let mut r = [0.0; 4];
    for (w, a, p) in road.harmonics() {
        let (s, c) = (w * u - p).sin_cos();
        let aw = a * w;
        r[0] += a * c;
        r[1] -= aw * s;
        r[2] -= aw * w * c;
        r[3] += aw * w * w * s;
    }
    r
}

/// The columns of `f(u)` from the derivative entries of `u` (`u(b)`) and `[f, f', f'']` at
/// `u`'s value: value `f`, gradient `f' u_i`, Hessian `f'' u_i u_k + f' u_ik`, for the `ng`
/// parameters of the columns, column `c` the entry `ent[c]` ([`Work::ent`]).
fn compose(f: [f64; 3], u: impl Fn(usize) -> f64, ent: &[usize], ng: usize, out: &mut [f64]) {
    let nc = out.len();
    out[0] = f[0];
    if nc > 1 {
        for i in 0..ng {
            out[1 + i] = f[1] * u(ent[1 + i]);
        }
    }
    if nc > 1 + ng {
        for i in 0..ng {
            for k in 0..=i {
                let h = 1 + ng + hess_index(i, k);
                out[h] = f[2] * u(ent[1 + i]) * u(ent[1 + k]) + f[1] * u(ent[h]);
            }
        }
    }
}

/// Fills the road inputs of point `next` (`[input][col]`) from its road arguments: `r(u_a)`
/// and `rdot(u_a) = du_a/dt r'(u_a)` with their parameter derivatives by the chain rule through
/// `u_a` and `du_a/dt`, or the unit harmonics `exp(i w u_a)`, `i w du_a/dt exp(i w u_a)`.
/// `rates_zero`: every [`RoadKind::Rate`] input set to zero (the static equilibrium).
fn road_inputs(
    plan: &SystemPlan,
    ws: &mut Work,
    columns: &Columns<'_>,
    next: bool,
    rates_zero: bool,
) {
    let d = ws.d;
    let nc = d.nc;
    let stride = 2 * d.na;
    let pt = &mut ws.pts[usize::from(next)];
    for (i, input) in plan.roads.iter().enumerate() {
        let a = input.arg as usize;
        let out = &mut pt.road[i * nc..(i + 1) * nc];
        if rates_zero && input.kind == RoadKind::Rate {
            out.fill(0.0);
            continue;
        }
        match columns {
            Columns::Derivatives { road: None, .. } => out.fill(0.0),
            Columns::Derivatives {
                road: Some(prof), ..
            } => {
                let args = &pt.args;
                let u = |b: usize| args[b * stride + 2 * a];
                let ud = |b: usize| args[b * stride + 2 * a + 1];
                let r = profile_derivatives(prof, u(0));
                match input.kind {
                    RoadKind::Elevation => compose([r[0], r[1], r[2]], u, &ws.ent, ws.ng, out),
                    RoadKind::Rate => {
                        let q = &mut ws.tmp[..nc];
                        compose([r[1], r[2], r[3]], u, &ws.ent, ws.ng, q);
                        for (c, o) in out.iter_mut().enumerate() {
                            *o = ws.splits[ws.split_at[c]..ws.split_at[c + 1]]
                                .iter()
                                .map(|&(sa, sb, f)| f * ud(sa) * q[sb])
                                .sum();
                        }
                    }
                }
            }
            Columns::Harmonics { w } => {
                let (u, ud) = (pt.args[2 * a], pt.args[2 * a + 1]);
                for (h, &wh) in w.iter().enumerate() {
                    let (s, c) = (wh * u).sin_cos();
                    let (re, im) = match input.kind {
                        RoadKind::Elevation => (c, s),
                        RoadKind::Rate => (-wh * ud * s, wh * ud * c),
                    };
                    out[2 * h] = re;
                    out[2 * h + 1] = im;
                }
            }
        }
    }
}

/// Copies the columns of member `j`'s rows (`None`: the globals', own columns zero) at `pt`
/// into `cols`, `[col][column]`: each state column's entries contiguous, for the dot products
/// of [`Rows::dot`].
fn gather(d: &Dims, pt: &Point, konst: &[f64], j: Option<usize>, cols: &mut [f64]) {
    let (nc, ncol) = (d.nc, d.ncol);
    // column `c` of the rows from `src[q * nc + b]`, for every `b`
    let mut put = |c: usize, src: &[f64], q: usize| {
        for (b, &v) in src[q * nc..(q + 1) * nc].iter().enumerate() {
            cols[b * ncol + c] = v;
        }
    };
    if let Some(j) = j {
        for r in 0..d.w {
            put(r, &pt.x, d.mvar(j, r));
        }
    }
    for i in 0..d.nv {
        put(d.w + i, &pt.x, i);
    }
    for m in 0..d.k {
        put(d.w + d.nv + m, &pt.s, m);
    }
    let cr = d.c_road();
    for i in 0..d.nr {
        put(cr + i, &pt.road, i);
    }
    put(ncol - 1, konst, 0);
    if j.is_none() {
        // the global rows' own columns are zero
        for b in 0..nc {
            cols[b * ncol..b * ncol + d.w].fill(0.0);
        }
    }
}

/// The sums of point `next` for the columns `lo..hi`, into its `s`: `S_m = sum_j summand_m(j)
/// . cols_j` with the state as it stands.
fn sums(ws: &mut Work, next: bool, (lo, hi): (usize, usize)) {
    let d = ws.d;
    let nc = d.nc;
    let pt = &mut ws.pts[usize::from(next)];
    for m in 0..d.k {
        pt.s[m * nc + lo..m * nc + hi].fill(0.0);
    }
    let acc = &mut ws.esum;
    acc.fill(0.0);
    for j in 0..d.modes {
        gather(&d, pt, &ws.konst, Some(j), &mut ws.cols);
        let rows = mem_rows(&d, pt, j);
        for m in 0..d.k {
            for c in lo..hi {
                let sp = &ws.splits[ws.split_at[c]..ws.split_at[c + 1]];
                acc[m * nc + c] += rows.dot(d.nme + m, &ws.cols, nc, sp);
            }
        }
    }
    for m in 0..d.k {
        pt.s[m * nc + lo..m * nc + hi].copy_from_slice(&acc[m * nc + lo..m * nc + hi]);
    }
}

/// The full rates `X'` of point `next`, every column (its sums already computed).
fn rates(ws: &mut Work, next: bool) {
    let d = ws.d;
    let nc = d.nc;
    let pt = &mut ws.pts[usize::from(next)];
    let mut f = std::mem::take(&mut pt.f);
    for j in 0..d.modes {
        gather(&d, pt, &ws.konst, Some(j), &mut ws.cols);
        let rows = mem_rows(&d, pt, j);
        for (r, eq) in ws.mem_eq.iter().enumerate() {
            let v = d.mvar(j, r);
            for c in 0..nc {
                f[v * nc + c] = match eq {
                    Some(e) => {
                        let sp = &ws.splits[ws.split_at[c]..ws.split_at[c + 1]];
                        rows.dot(*e, &ws.cols, nc, sp)
                    }
                    None => pt.x[(v + 1) * nc + c],
                };
            }
        }
    }
    gather(&d, pt, &ws.konst, None, &mut ws.cols);
    let rows = glob_rows(&d, pt);
    for (i, eq) in ws.glob_eq.iter().enumerate() {
        for c in 0..nc {
            f[i * nc + c] = match eq {
                Some(e) => {
                    let sp = &ws.splits[ws.split_at[c]..ws.split_at[c + 1]];
                    rows.dot(*e, &ws.cols, nc, sp)
                }
                None => pt.x[(i + 1) * nc + c],
            };
        }
    }
    pt.f = f;
}

/// The static equilibrium at the current point (`t = 0`, rows and road inputs evaluated, rate
/// inputs zero): members at rest, every global that is another's derivative zero, and the
/// displacement-level globals (`heads`) solving the global equations, level by level of
/// columns. `Err` names the singular system.
fn equilibrium(ws: &mut Work) -> Result<(), String> {
    let d = ws.d;
    let nc = d.nc;
    let nh = ws.heads.len();
    if nh != d.nge {
        return Err(format!(
            "static equilibrium ({nh} displacement-level vehicle states for {} equations)",
            d.nge
        ));
    }
    {
        let pt = &ws.pts[0];
        let g = glob_rows(&d, pt);
        for e in 0..d.nge {
            for (hc, &h) in ws.heads.iter().enumerate() {
                let mut v = g.val(e, d.w + h);
                for m in 0..d.k {
                    let b: f64 = (0..d.modes)
                        .map(|j| mem_rows(&d, pt, j).val(d.nme + m, d.w + h))
                        .sum();
                    v += g.val(e, d.w + d.nv + m) * b;
                }
                ws.keq[e * nh + hc] = v;
            }
        }
    }
    if !lu_factor(&mut ws.keq, nh, &mut ws.kpiv) {
        return Err("static equilibrium of the vehicle".into());
    }
    ws.pts[0].x.fill(0.0);
    ws.pts[0].s.fill(0.0);
    for li in 0..ws.levels.len() {
        let (lo, hi) = ws.levels[li];
        sums(ws, false, (lo, hi));
        let pt = &ws.pts[0];
        gather(&d, pt, &ws.konst, None, &mut ws.cols);
        let g = glob_rows(&d, pt);
        for e in 0..d.nge {
            for c in lo..hi {
                let sp = &ws.splits[ws.split_at[c]..ws.split_at[c + 1]];
                ws.z[e * nc + c] = -g.dot(e, &ws.cols, nc, sp);
            }
        }
        lu_solve(&ws.keq, nh, &ws.kpiv, &mut ws.z, nc, (lo, hi));
        let pt = &mut ws.pts[0];
        for (hc, &h) in ws.heads.iter().enumerate() {
            pt.x[h * nc + lo..h * nc + hi].copy_from_slice(&ws.z[hc * nc + lo..hc * nc + hi]);
        }
        sums(ws, false, (lo, hi));
    }
    Ok(())
}

/// Factors the next point's step matrix `I - hh J` (`hh = h/2`); `Err` names the singular
/// block.
fn factor(ws: &mut Work, hh: f64) -> Result<(), String> {
    match ws.d.w {
        1 => factor_sized(ws, hh, 1),
        2 => factor_sized(ws, hh, 2),
        w => factor_sized(ws, hh, w),
    }
}

/// [`factor`] for members of `w` states (`w == ws.d.w`): inlined into each call with a constant
/// `w` for the common sizes, so that the loops over one member's block unroll.
#[inline(always)]
fn factor_sized(ws: &mut Work, hh: f64, w: usize) -> Result<(), String> {
    let d = ws.d;
    debug_assert_eq!(w, d.w);
    let (nv, k, nb) = (d.nv, d.k, d.nb());
    let pt = &ws.pts[1];
    let fac = &mut ws.fac;
    let g = glob_rows(&d, pt);
    fac.m.fill(0.0);
    for (i, eq) in ws.glob_eq.iter().enumerate() {
        fac.m[i * nb + i] = 1.0;
        match eq {
            None => fac.m[i * nb + i + 1] -= hh,
            Some(e) => {
                for c in 0..nb {
                    fac.m[i * nb + c] -= hh * g.val(*e, w + c);
                }
            }
        }
    }
    for m in 0..k {
        fac.m[(nv + m) * nb + nv + m] = 1.0;
    }
    for j in 0..d.modes {
        let rows = mem_rows(&d, pt, j);
        // P_j = I - hh A_j
        fac.p.fill(0.0);
        for (r, eq) in ws.mem_eq.iter().enumerate() {
            fac.p[r * w + r] = 1.0;
            match eq {
                None => fac.p[r * w + r + 1] -= hh,
                Some(e) => {
                    for c in 0..w {
                        fac.p[r * w + c] -= hh * rows.val(*e, c);
                    }
                }
            }
        }
        let pinv = &mut fac.pinv[j * w * w..(j + 1) * w * w];
        if !invert_small(&mut fac.p, w, &mut fac.ppiv, pinv) {
            return Err(format!("step matrix of mode {}", j + 1));
        }
        // the columns of [B_j C_j] that are not zero (the members' equations read few)
        let nz = &mut fac.nz[j * nb..(j + 1) * nb];
        let mut n_nz = 0;
        for c in 0..nb {
            if ws.mem_eqs.iter().any(|&(_, e)| rows.val(e, w + c) != 0.0) {
                nz[n_nz] = c;
                n_nz += 1;
            }
        }
        fac.n_nz[j] = n_nz;
        let nz = &nz[..n_nz];
        // Q_j = hh P_j^-1 [B_j C_j], only its `nz` columns (the others are zero)
        let hq = &mut fac.hq[j * w * nb..(j + 1) * w * nb];
        for r in 0..w {
            for &c in nz {
                let v: f64 = ws
                    .mem_eqs
                    .iter()
                    .map(|&(q, e)| pinv[r * w + q] * rows.val(e, w + c))
                    .sum();
                hq[r * nb + c] = hh * v;
            }
        }
        let a = &mut fac.a[j * k * w..(j + 1) * k * w];
        for m in 0..k {
            for r in 0..w {
                a[m * w + r] = rows.val(d.nme + m, r);
            }
            let mrow = &mut fac.m[(nv + m) * nb..(nv + m + 1) * nb];
            for &c in nz {
                let v: f64 = (0..w).map(|r| a[m * w + r] * hq[r * nb + c]).sum();
                mrow[c] -= v;
            }
            for (c, mc) in mrow[..nv].iter_mut().enumerate() {
                *mc -= rows.val(d.nme + m, w + c);
            }
        }
    }
    if !lu_factor(&mut fac.m, nb, &mut fac.piv) {
        return Err("step matrix of the vehicle and the mode sums".into());
    }
    Ok(())
}

/// `out += coef * src`, skipped for a zero `coef`.
#[inline]
fn axpy(out: &mut [f64], coef: f64, src: &[f64]) {
    if coef != 0.0 {
        out.iter_mut().zip(src).for_each(|(o, s)| *o += coef * s);
    }
}

/// The explicit part at the next point of the columns `lo..hi`: of each equation state's rate
/// into `ws.e`, of each sum into `ws.esum`; the level's unknowns (`x`, `s` of these columns)
/// are zeroed first.
fn explicit(ws: &mut Work, harmonics: bool, (lo, hi): (usize, usize)) {
    debug_assert!(harmonics || lo == 0 || ws.konst[lo..hi].iter().all(|&v| v == 0.0));
    let d = ws.d;
    let nc = d.nc;
    let pt = &mut ws.pts[1];
    for v in 0..d.ns {
        pt.x[v * nc + lo..v * nc + hi].fill(0.0);
    }
    for m in 0..d.k {
        pt.s[m * nc + lo..m * nc + hi].fill(0.0);
        ws.esum[m * nc + lo..m * nc + hi].fill(0.0);
    }
    let pt = &ws.pts[1];
    let cr = d.c_road();
    let konst = &ws.konst[lo..hi];
    if harmonics || lo == 0 {
        // the first level: the unknowns are all there is of the state, so only the road and
        // constant columns remain
        let road = |rows: Rows<'_>, r: usize, out: &mut [f64]| {
            out.fill(0.0);
            for i in 0..d.nr {
                axpy(out, rows.val(r, cr + i), &pt.road[i * nc + lo..i * nc + hi]);
            }
            axpy(out, rows.val(r, d.ncol - 1), konst);
        };
        for j in 0..d.modes {
            let rows = mem_rows(&d, pt, j);
            for (r, eq) in ws.mem_eq.iter().enumerate() {
                let v = d.mvar(j, r);
                let out = &mut ws.e[v * nc + lo..v * nc + hi];
                match eq {
                    Some(e) => road(rows, *e, out),
                    None => out.fill(0.0),
                }
            }
            for m in 0..d.k {
                let out = &mut ws.esum[m * nc + lo..m * nc + hi];
                for i in 0..d.nr {
                    axpy(
                        out,
                        rows.val(d.nme + m, cr + i),
                        &pt.road[i * nc + lo..i * nc + hi],
                    );
                }
                axpy(out, rows.val(d.nme + m, d.ncol - 1), konst);
            }
        }
        let rows = glob_rows(&d, pt);
        for (i, eq) in ws.glob_eq.iter().enumerate() {
            let out = &mut ws.e[i * nc + lo..i * nc + hi];
            match eq {
                Some(e) => road(rows, *e, out),
                None => out.fill(0.0),
            }
        }
        return;
    }
    if lo == 1 && hi == 1 + ws.ng {
        gradient_explicit(ws);
        return;
    }
    for j in 0..d.modes {
        gather(&d, pt, &ws.konst, Some(j), &mut ws.cols);
        let rows = mem_rows(&d, pt, j);
        let nz = |r: usize| &ws.mem_nz[ws.mem_nz_at[r]..ws.mem_nz_at[r + 1]];
        for (r, eq) in ws.mem_eq.iter().enumerate() {
            let v = d.mvar(j, r);
            for c in lo..hi {
                ws.e[v * nc + c] = match eq {
                    Some(e) => {
                        let sp = &ws.splits[ws.split_at[c]..ws.split_at[c + 1]];
                        rows.dot_nz(*e, &ws.cols, nz(*e), sp)
                    }
                    None => 0.0,
                };
            }
        }
        for m in 0..d.k {
            for c in lo..hi {
                let sp = &ws.splits[ws.split_at[c]..ws.split_at[c + 1]];
                ws.esum[m * nc + c] += rows.dot_nz(d.nme + m, &ws.cols, nz(d.nme + m), sp);
            }
        }
    }
    gather(&d, pt, &ws.konst, None, &mut ws.cols);
    let rows = glob_rows(&d, pt);
    for (i, eq) in ws.glob_eq.iter().enumerate() {
        for c in lo..hi {
            ws.e[i * nc + c] = match eq {
                Some(e) => {
                    let sp = &ws.splits[ws.split_at[c]..ws.split_at[c + 1]];
                    rows.dot(*e, &ws.cols, nc, sp)
                }
                None => 0.0,
            };
        }
    }
}

/// One step's value column (column 0 of every state, the first level): [`explicit`] (its
/// road and constant columns), the right-hand sides, [`solve`] and [`new_rates`] in scalar
/// form; the whole step of a value-only run (Monte Carlo's path).
fn step_value(ws: &mut Work, hh: f64) {
    match ws.d.w {
        1 => step_value_sized(ws, hh, 1),
        2 => step_value_sized(ws, hh, 2),
        w => step_value_sized(ws, hh, w),
    }
}

/// [`step_value`] for members of `w` states (`w == ws.d.w`), inlined with a constant `w` for
/// the common sizes (see [`factor_sized`]).
#[inline(always)]
fn step_value_sized(ws: &mut Work, hh: f64, w: usize) {
    let d = ws.d;
    debug_assert_eq!(w, d.w);
    let (nv, k, nb, ncol, cr, nc) = (d.nv, d.k, d.nb(), d.ncol, d.c_road(), d.nc);
    let konst = ws.konst[0];
    let [cur, next] = &mut ws.pts;
    let fac = &ws.fac;
    let (e, z, y) = (&mut ws.e, &mut ws.z, &mut ws.y);
    let road = &next.road;
    let forcing = |row: &[f64]| -> f64 {
        let mut v = row[ncol - 1] * konst;
        for (i, c) in row[cr..cr + d.nr].iter().enumerate() {
            v += c * road[i * nc];
        }
        v
    };
    // the value entries of mode j's rows start at j * mstride
    let (sm, mstride) = (d.sm(), d.ndr * d.sm());
    for m in 0..k {
        z[(nv + m) * nc] = 0.0;
    }
    for j in 0..d.modes {
        let rows = &next.mem[j * mstride..j * mstride + sm];
        for (r, eq) in ws.mem_eq.iter().enumerate() {
            e[(nv + j * w + r) * nc] = match eq {
                Some(q) => forcing(&rows[q * ncol..(q + 1) * ncol]),
                None => 0.0,
            };
        }
        for m in 0..k {
            let q = d.nme + m;
            z[(nv + m) * nc] += forcing(&rows[q * ncol..(q + 1) * ncol]);
        }
    }
    for (i, eq) in ws.glob_eq.iter().enumerate() {
        e[i * nc] = match eq {
            Some(q) => forcing(&next.glob[q * ncol..(q + 1) * ncol]),
            None => 0.0,
        };
    }
    let x = &mut next.x;
    for v in 0..d.ns {
        let q = v * nc;
        x[q] = cur.x[q] + hh * (cur.f[q] + e[q]);
    }
    // the structured solve
    for i in 0..nv {
        z[i * nc] = x[i * nc];
    }
    for j in 0..d.modes {
        let pinv = &fac.pinv[j * w * w..(j + 1) * w * w];
        let base = nv + j * w;
        for r in 0..w {
            y[r] = (0..w).map(|q| pinv[r * w + q] * x[(base + q) * nc]).sum();
        }
        for r in 0..w {
            x[(base + r) * nc] = y[r];
        }
        let a = &fac.a[j * k * w..(j + 1) * k * w];
        for m in 0..k {
            z[(nv + m) * nc] += (0..w).map(|r| a[m * w + r] * y[r]).sum::<f64>();
        }
    }
    lu_solve(&fac.m, nb, &fac.piv, z, nc, (0, 1));
    for i in 0..nv {
        x[i * nc] = z[i * nc];
    }
    for m in 0..k {
        next.s[m * nc] = z[(nv + m) * nc];
    }
    for j in 0..d.modes {
        let hq = &fac.hq[j * w * nb..(j + 1) * w * nb];
        let nz = &fac.nz[j * nb..j * nb + fac.n_nz[j]];
        let base = nv + j * w;
        for r in 0..w {
            x[(base + r) * nc] += nz.iter().map(|&q| hq[r * nb + q] * z[q * nc]).sum::<f64>();
        }
    }
    // the new rates
    let (x, s, f) = (&next.x, &next.s, &mut next.f);
    let implicit = |row: &[f64], own: Option<usize>| -> f64 {
        let mut v = 0.0;
        if let Some(base) = own {
            for (c, coef) in row[..w].iter().enumerate() {
                v += coef * x[(base + c) * nc];
            }
        }
        for (i, coef) in row[w..w + nv].iter().enumerate() {
            v += coef * x[i * nc];
        }
        for (m, coef) in row[w + nv..w + nv + k].iter().enumerate() {
            v += coef * s[m * nc];
        }
        v
    };
    for j in 0..d.modes {
        let rows = &next.mem[j * mstride..j * mstride + sm];
        let base = nv + j * w;
        for (r, eq) in ws.mem_eq.iter().enumerate() {
            let v = base + r;
            f[v * nc] = match eq {
                Some(q) => e[v * nc] + implicit(&rows[q * ncol..(q + 1) * ncol], Some(base)),
                None => x[(v + 1) * nc],
            };
        }
    }
    for (i, eq) in ws.glob_eq.iter().enumerate() {
        f[i * nc] = match eq {
            Some(q) => e[i * nc] + implicit(&next.glob[q * ncol..(q + 1) * ncol], None),
            None => x[(i + 1) * nc],
        };
    }
}

/// One whole step of a value-only run (Monte Carlo's path; one column, `nc == 1`): the work
/// of [`factor`] and [`step_value`] fused into two passes over the modes. `Err` names the
/// singular block.
///
/// With `P_j = I - hh A_j` and `rhs_j` member `j`'s right-hand side, the first pass forms
/// `y_j = P_j^-1 rhs_j` (into the next state) and adds member `j`'s part of the sums' rows of
/// the dense system, `S_m - sum_j a_mj (y_j + hh P_j^-1 [B_j C_j] [g; S]) - b_mj g = e_m`:
/// the matrix entries `-hh (a_mj P_j^-1)_q row_q[B C]` for each member equation `q` and
/// `-b_mj`, the right-hand side `e_m + a_mj y_j`. After the dense solve for `z = [g; S]` the
/// second pass adds `hh P_j^-1 (row_q[B C] . z)` to each member and forms the new rates,
/// `e + row_q[own] . m_j + row_q[B C] . z` for an equation state, the next state for
/// [`Rate::Next`]; `P_j^-1` is the only per-mode storage between the passes.
///
/// Only the sums some equation row reads at the step (*active*) are unknowns of the dense
/// system, and only the coupling columns a member's equations read (not zero at the step)
/// enter its part; a sum no equation reads (the displacement's `sum sin(j pi x / L) q_j`) is
/// summed in the second pass from the members' new states.
///
/// On the common block structure ([`Work::block2`]: members `[q, q']`, one equation, the
/// rate of `q'`) the passes over the modes are written out for it, with the same
/// floating-point operations in the same order as the generic form (which stays the
/// fallback and, in the tests, the oracle: the results are equal bit for bit), and of the sums
/// no equation reads only those the reported response reads are formed, and only at a step
/// that ends on a requested time (`report`); nothing else reads them.
fn step_value_fused(ws: &mut Work, hh: f64, report: bool) -> Result<(), String> {
    let d = ws.d;
    let block2 = ws.block2 && !ws.generic;
    // the shape and its step decided again only where the active sums changed (the wheel
    // entering or leaving the span)
    let (n_act, fresh) = active_sums(ws, block2);
    let (shape, kind) = match ws.fac.shape {
        Some(known) if !fresh => known,
        _ => {
            let shape = Shape::of(ws, d.nv + n_act);
            let kind = [QUARTER_CAR, QUARTER_CAR_OFF, SPRUNG_MASS, SPRUNG_MASS_OFF]
                .iter()
                .position(|&s| block2 && s == shape)
                .unwrap_or(usize::MAX);
            ws.fac.shape = Some((shape, kind));
            (shape, kind)
        }
    };
    if block2 {
        return match kind {
            0 => step_quarter_car(ws, hh, report),
            1 => step_quarter_car_off(ws, hh, report),
            2 => step_sprung_mass(ws, hh, report),
            3 => step_sprung_mass_off(ws, hh, report),
            _ => step_value_fused_sized(ws, hh, Shape { w: 2, ..shape }, true, false, report),
        };
    }
    match d.w {
        1 => step_value_fused_sized(ws, hh, Shape { w: 1, ..shape }, false, false, report),
        2 => step_value_fused_sized(ws, hh, Shape { w: 2, ..shape }, false, false, report),
        _ => step_value_fused_sized(ws, hh, shape, false, false, report),
    }
}

/// The shapes of the built-in vehicles, the quarter car's and the sprung mass's, the wheel on
/// the span and off it (no sum active), for [`step_value_fused_sized`] with every size a
/// constant, so that the loops over them unroll: one function each (inlined into one, they
/// would share its inlining budget and lose more than they gain).
const QUARTER_CAR: Shape = Shape {
    w: 2,
    nv: 4,
    k: 3,
    nr: 2,
    nme: 1,
    na: 6,
    nk: 2,
    prefix: true,
    pairs: true,
    // the bridge equation reads `yu, yu'` and the first two sums, no summand the vehicle
    cpl: 0b11_1100,
    sum_glob: false,
    sum_forcing: false,
    // the first and third summands (`phi_j q_j`, the response's `sin(j pi x / L) q_j`) do not
    // read `q_j'`
    sum_vel: 0b010,
};
const QUARTER_CAR_OFF: Shape = Shape {
    na: 4,
    ..QUARTER_CAR
};
const SPRUNG_MASS: Shape = Shape {
    nv: 2,
    na: 4,
    nk: 1,
    cpl: 0b1111,
    ..QUARTER_CAR
};
const SPRUNG_MASS_OFF: Shape = Shape {
    na: 2,
    ..SPRUNG_MASS
};

#[inline(never)]
fn step_quarter_car(ws: &mut Work, hh: f64, report: bool) -> Result<(), String> {
    step_value_fused_sized(ws, hh, QUARTER_CAR, true, true, report)
}

#[inline(never)]
fn step_quarter_car_off(ws: &mut Work, hh: f64, report: bool) -> Result<(), String> {
    step_value_fused_sized(ws, hh, QUARTER_CAR_OFF, true, true, report)
}

#[inline(never)]
fn step_sprung_mass(ws: &mut Work, hh: f64, report: bool) -> Result<(), String> {
    step_value_fused_sized(ws, hh, SPRUNG_MASS, true, true, report)
}

#[inline(never)]
fn step_sprung_mass_off(ws: &mut Work, hh: f64, report: bool) -> Result<(), String> {
    step_value_fused_sized(ws, hh, SPRUNG_MASS_OFF, true, true, report)
}

/// The sums some equation row reads at the next point ("active": unknowns of the dense system
/// of [`step_value_fused`]) into `fac.act`, and each sum's unknown into `fac.slot`
/// (`usize::MAX`: not one); the others only feed the responses and are summed once the
/// members are known. Returns their count and whether they changed since the last call of
/// the run (`fac.mask`: which sums are active, for up to 64 sums; more are always new).
fn active_sums(ws: &mut Work, block2: bool) -> (usize, bool) {
    if ws.same_rows {
        // the rows of the last call: the same sums, known
        return (ws.fac.act.len(), false);
    }
    if block2 && ws.d.k == 3 {
        active_sums_sized::<3>(ws, true)
    } else {
        active_sums_sized::<0>(ws, block2)
    }
}

/// [`active_sums`] for `K == k` sums (a constant: the or-ed bits in registers), or any `k`
/// (`K == 0`: in [`Factor::read`]).
#[inline(always)]
fn active_sums_sized<const K: usize>(ws: &mut Work, block2: bool) -> (usize, bool) {
    let d = ws.d;
    debug_assert!(K == 0 || K == d.k);
    let k = if K > 0 { K } else { d.k };
    let (ncol, mstride) = (d.ncol, d.sm());
    let cs = d.w + d.nv;
    let g = &ws.pts[1].glob[..d.sg()];
    let mem = &ws.pts[1].mem[..d.modes * mstride];
    let fac = &mut ws.fac;
    // `read[m]`: the bits, sign shifted out, of sum m's column in every equation row, or-ed:
    // not zero exactly when some entry `!= 0.0` (a NaN too; `-0.0` is zero), without a branch
    // per entry
    let mut acc = [0u64; K];
    let read: &mut [u64] = if K > 0 {
        &mut acc
    } else {
        fac.read.clear();
        fac.read.resize(k, 0);
        &mut fac.read
    };
    for &q in ws.glob_eq.iter().flatten() {
        or_bits(read, &g[q * ncol + cs..q * ncol + cs + k]);
    }
    if block2 {
        // the one equation is row 0
        for rows in mem.chunks_exact(mstride) {
            or_bits(read, &rows[cs..cs + k]);
        }
    } else {
        for rows in mem.chunks_exact(mstride) {
            for &(_, q) in &ws.mem_eqs {
                or_bits(read, &rows[q * ncol + cs..q * ncol + cs + k]);
            }
        }
    }
    let mask = (k <= 64).then(|| {
        read.iter()
            .enumerate()
            .fold(0u64, |b, (m, &r)| b | (u64::from(r != 0) << m))
    });
    if mask.is_some() && mask == fac.mask {
        return (fac.act.len(), false);
    }
    fac.mask = mask;
    let (act, slot) = (&mut fac.act, &mut fac.slot);
    act.clear();
    for (m, (&r, s)) in read.iter().zip(slot.iter_mut()).enumerate() {
        // the dense system's unknown of sum m (`usize::MAX`: not one)
        *s = if r != 0 { d.nv + act.len() } else { usize::MAX };
        if r != 0 {
            act.push(m);
        }
    }
    (act.len(), true)
}

/// `read[i] |= cols[i]`'s bits with the sign shifted out (not zero exactly when some `cols[i]`
/// seen is `!= 0.0`).
#[inline(always)]
pub(super) fn or_bits(read: &mut [u64], cols: &[f64]) {
    for (r, &v) in read.iter_mut().zip(cols) {
        *r |= v.to_bits() << 1;
    }
}

/// The sizes [`step_value_fused_sized`] loops over, given as constants where the caller knows
/// them (the same values as [`Dims`]'; only the code generated differs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Shape {
    /// States of one member.
    w: usize,
    /// Global states.
    nv: usize,
    /// Mode sums.
    k: usize,
    /// Road inputs.
    nr: usize,
    /// Member equations.
    nme: usize,
    /// Unknowns of the dense system (`nv` and the active sums) and its kinematic rows.
    na: usize,
    nk: usize,
    /// Whether the active sums are the first ones (`0..na - nv`): then each unknown's
    /// coupling column is the unknown itself.
    prefix: bool,
    /// Whether the globals come in pairs `[y, y']`, `y`'s rate the next global ([`Rate::Next`],
    /// a kinematic row) and `y'`'s an equation ([`Work::pairs`]): then the kinematic rows are
    /// `0, 2, ...` and the others the odd globals and the sums.
    pairs: bool,
    /// The coupling columns (`0..nb`) the member equation may read (bit `c`, [`Work::cpl`]):
    /// the products with the others (identically zero) are left out.
    cpl: u64,
    /// Whether some summand may read a global: if not, the summands' global columns are left
    /// out.
    sum_glob: bool,
    /// Whether some summand may read a road input or the constant column: if not, the
    /// summands' forcing (identically `+0`) is left out.
    sum_forcing: bool,
    /// The sums whose summand may read the member's second own column (bit `m`,
    /// [`Work::sum_vel`]): the others' products with it (identically zero) are left out.
    sum_vel: u64,
}

impl Shape {
    fn of(ws: &Work, na: usize) -> Shape {
        let (d, act) = (&ws.d, &ws.fac.act);
        Shape {
            pairs: ws.pairs,
            cpl: ws.cpl,
            sum_glob: ws.sum_glob,
            sum_forcing: ws.sum_forcing,
            sum_vel: ws.sum_vel,
            nk: ws.kin.len(),
            prefix: act.iter().enumerate().all(|(i, &m)| i == m),
            w: d.w,
            nv: d.nv,
            k: d.k,
            nr: d.nr,
            nme: d.nme,
            na,
        }
    }

    /// Whether summand `m` may read the member's second own column ([`Shape::sum_vel`]).
    #[inline(always)]
    fn sum_reads_vel(&self, m: usize) -> bool {
        m >= 64 || self.sum_vel >> m & 1 != 0
    }

    /// Whether the member equation may read coupling column `c` ([`Shape::cpl`]).
    #[inline(always)]
    fn reads(&self, c: usize) -> bool {
        c >= 64 || self.cpl >> c & 1 != 0
    }
}

/// [`step_value_fused`] for members of `w` states (`w == ws.d.w`), inlined with a constant
/// `w` for the common sizes (see [`factor_sized`]) or every size of the `shape` a constant
/// (`fixed`: then the dense solve is inlined too), and with `block2` constant: the
/// specialised passes over the modes (`w == 2`) or the generic ones.
#[inline(always)]
fn step_value_fused_sized(
    ws: &mut Work,
    hh: f64,
    shape: Shape,
    block2: bool,
    fixed: bool,
    report: bool,
) -> Result<(), String> {
    let d = ws.d;
    let Shape {
        w, nv, k, nr, nme, ..
    } = shape;
    debug_assert_eq!(shape, Shape::of(ws, shape.na));
    debug_assert_eq!(d.nc, 1);
    debug_assert_eq!(d.ndr, 1);
    debug_assert!(!block2 || (w == 2 && ws.block2));
    // the sizes of `Dims` from the shape's (constants where the shape's are)
    let (nb, cr) = (nv + k, w + nv + k);
    let ncol = cr + nr + 1;
    let (sm, mstride) = ((nme + k) * ncol, (nme + k) * ncol);
    let konst = ws.konst[0];
    let [cur, next] = &mut ws.pts;
    let fac = &mut ws.fac;
    let (e, z, gq) = (&mut ws.e, &mut ws.z, &mut ws.y);
    let road = &next.road[..nr];
    // the explicit part of a row at the new time: its road and constant columns (the same
    // operations for every count of road inputs, written out for up to two)
    let forcing = |row: &[f64]| -> f64 {
        let mut v = row[ncol - 1] * konst;
        match (&row[cr..cr + road.len()], road) {
            ([], []) => {}
            ([c0], [r0]) => v += c0 * r0,
            ([c0, c1], [r0, r1]) => {
                v += c0 * r0;
                v += c1 * r1;
            }
            (cs, rs) => {
                for (c, r) in cs.iter().zip(rs) {
                    v += c * r;
                }
            }
        }
        v
    };
    let g = &next.glob[..d.ngr * ncol];
    let mem = &next.mem[..d.modes * mstride];
    let cs = w + nv;
    let (act, slot) = (&fac.act, &fac.slot);
    debug_assert_eq!(shape.na, nv + act.len());
    // the sums no equation reads that the response reads, when it is reported
    let want = &mut fac.want;
    want.clear();
    if block2 && report {
        let resp = &g[(d.nge + ws.resp) * ncol..(d.nge + ws.resp + 1) * ncol];
        want.extend((0..k).filter(|&m| slot[m] == usize::MAX && resp[cs + m] != 0.0));
    }
    // the dense system in `[g; active sums]`: its vehicle rows and right-hand sides; the sums'
    // rows start at zero and get their identity after the modes' parts (every entry is
    // written in one pass: a narrow store read back by a wide load would stall the pipeline)
    let na = shape.na;
    // the coupling column (`0..nb`, after the own columns) of each unknown
    let col = |u: usize| {
        if shape.prefix || u < nv {
            u
        } else {
            nv + act[u - nv]
        }
    };
    let m_mat = &mut fac.m[..na * na];
    m_mat[nv * na..].fill(0.0);
    let fac_vehicle = &mut fac.vehicle;
    let unit = |a: usize, b: usize| if a == b { 1.0 } else { 0.0 };
    // global `i`'s equation (in pairs, `y_q'`'s is equation `q`: constants where the shape is)
    let glob_eq = &ws.glob_eq[..nv];
    let eq_of = |i: usize| {
        if shape.pairs {
            (i % 2 == 1).then_some(i / 2)
        } else {
            glob_eq[i]
        }
    };
    // the vehicle's part of the dense system from the slot of this step's inputs where it is
    // there ([`Vehicle`]: the fixed shapes in pairs, their sizes within its arrays)
    let nred = na - shape.nk;
    let nveh = nv / 2;
    let vcache = fixed
        && shape.pairs
        && shape.prefix
        && hh > 0.0
        && hh.is_finite()
        && nveh <= VEH_ROWS
        && shape.nk <= VEH_KIN
        && (2..=VEH_RED).contains(&nred)
        && nveh * nb <= VEH_KEY;
    let mut vkey = [0u64; VEH_KEY];
    if vcache {
        for q in 0..nveh {
            for c in 0..nb {
                vkey[q * nb + c] = g[q * ncol + w + c].to_bits();
            }
        }
    }
    let vslot = block_slot(hh);
    let veh = &mut fac_vehicle[vslot];
    let hit = vcache && veh.hh == hh.to_bits() && veh.na == na && veh.key == vkey;
    #[cfg(test)]
    {
        fac.hits[1] += usize::from(hit);
    }
    if vcache && !hit {
        // emptied while it is formed again (its inputs set once it is)
        veh.hh = 0;
    }
    // (local slices: their pointers and lengths in registers)
    let (cxv, cfv) = (&cur.x[..nv], &cur.f[..nv]);
    let (ev, zv) = (&mut e[..nv], &mut z[..nv]);
    for i in 0..nv {
        let eq = eq_of(i);
        let mrow = &mut m_mat[i * na..(i + 1) * na];
        ev[i] = match eq {
            None => {
                if !hit {
                    for (c, mc) in mrow.iter_mut().enumerate() {
                        *mc = unit(c, i) - hh * unit(c, i + 1);
                    }
                }
                0.0
            }
            Some(q) => {
                let row = &g[q * ncol..(q + 1) * ncol];
                if !hit {
                    for (u, mc) in mrow.iter_mut().enumerate() {
                        *mc = unit(u, i) - hh * row[w + col(u)];
                    }
                }
                forcing(row)
            }
        };
        zv[i] = cxv[i] + hh * (cfv[i] + ev[i]);
    }
    z[nv..na].fill(0.0);
    // the members' blocks of this step length's slot ([`Factor::blocks`]; `hh > 0`, finite:
    // else every block formed again and none taken from the slot)
    let cacheable = hh > 0.0 && hh.is_finite();
    let at = block_slot(hh) * d.modes * BLOCK_LEN;
    // first pass: each member's block eliminated
    if block2 {
        // the buffers as local slices, so that their pointers stay in registers (a store
        // through a `Vec` may alias its header: it would be loaded again at every use)
        let ns = d.ns;
        let (cx, cf) = (&cur.x[..ns], &cur.f[..ns]);
        let nx = &mut next.x[..ns];
        let e = &mut e[..ns];
        let z = &mut z[..na];
        let blocks = &mut fac.blocks[at..at + d.modes * BLOCK_LEN];
        let slot = &slot[..k];
        let act = &act[..na - nv];
        // the active sums' rows of the dense system and their right-hand sides accumulated
        // over the modes on the stack where they fit (`local`; in registers once the shape is
        // a constant), then stored: the same operations as in place, from the same zeros
        const ACC_ROWS: usize = 3;
        const ACC_COLS: usize = 8;
        let local = act.len() <= ACC_ROWS && na <= ACC_COLS;
        let mut macc = [[0.0f64; ACC_COLS]; ACC_ROWS];
        let mut zacc = [0.0f64; ACC_ROWS];
        // each unknown's coupling column, once per step (increasing: the columns' order)
        let ucol = &mut fac.ucol[..na];
        for (u, c) in ucol.iter_mut().enumerate() {
            *c = col(u);
        }
        let ucol = &ucol[..];
        debug_assert!((0..nb).all(|c| c < nv
            || slot[c - nv] != usize::MAX
            || mem.chunks_exact(mstride).all(|rows| rows[2 + c] == 0.0)));
        // each member's rows, states, rates and block (zipped: no index to check)
        let members = mem
            .chunks_exact(mstride)
            .zip(nx[nv..].chunks_exact_mut(2))
            .zip(e[nv..].chunks_exact_mut(2))
            .zip(cx[nv..].chunks_exact(2).zip(cf[nv..].chunks_exact(2)))
            .zip(blocks.chunks_exact_mut(BLOCK_LEN));
        for (j, ((((rows, nxj), ej), (cxj, cfj)), entry)) in members.enumerate() {
            // the equation row (the rate of q') and its coupling columns `[B_j C_j]`
            let r0 = &rows[..ncol];
            let cpl = &r0[2..2 + nb];
            // P_j = [[1, -hh], [-hh a_0, 1 - hh a_1]], inverted, or its inverse of the same
            // inputs from the slot (kept there for the second pass too)
            let bits = |v: f64| v.to_bits();
            let pinv = if cacheable
                && bits(entry[0]) == bits(hh)
                && bits(entry[1]) == bits(r0[0])
                && bits(entry[2]) == bits(r0[1])
            {
                #[cfg(test)]
                {
                    fac.hits[0] += 1;
                }
                [entry[4], entry[5], entry[6], entry[7]]
            } else {
                let mut p = [
                    1.0 - hh * 0.0,
                    0.0 - hh * 1.0,
                    0.0 - hh * r0[0],
                    1.0 - hh * r0[1],
                ];
                let mut pinv = [0.0; 4];
                if !invert_small(&mut p, 2, &mut fac.ppiv, &mut pinv) {
                    return Err(format!("step matrix of mode {}", j + 1));
                }
                entry.copy_from_slice(&[
                    if cacheable { hh } else { 0.0 },
                    r0[0],
                    r0[1],
                    0.0,
                    pinv[0],
                    pinv[1],
                    pinv[2],
                    pinv[3],
                ]);
                pinv
            };
            ej[0] = 0.0;
            let f1 = forcing(r0);
            ej[1] = f1;
            let rhs = [cxj[0] + hh * (cfj[0] + 0.0), cxj[1] + hh * (cfj[1] + f1)];
            let y = [
                pinv[0] * rhs[0] + pinv[1] * rhs[1],
                pinv[2] * rhs[0] + pinv[3] * rhs[1],
            ];
            nxj[0] = y[0];
            nxj[1] = y[1];
            // the coupling columns of the unknowns (an inactive sum's column is zero: no
            // equation reads it), in column order; a zero coefficient among them leaves the
            // entry's bits as they are (`x - alpha 0 = x`: the entries are never `-0`)
            // (the active sums by index where they are the first ones: constants where the
            // shape is)
            for ia in 0..na - nv {
                let m = if shape.prefix { ia } else { act[ia] };
                let srow = &rows[(nme + m) * ncol..(nme + m + 1) * ncol];
                let zi = if local {
                    &mut zacc[ia]
                } else {
                    &mut z[nv + ia]
                };
                // (a summand's forcing left out where it is identically zero: `+0 + a` and `a`
                // differ only where `a` is `-0`, and adding either to `zi`, which starts at
                // `+0` and so is never `-0`, gives the same)
                debug_assert!(shape.sum_forcing || srow[cr..].iter().all(|&b| b == 0.0));
                // (and its product with `q_j'` where that is identically zero: `a + 0` and `a`
                // differ only where `a` is `-0`, which neither `zi` nor the matrix entries
                // the coefficient `alpha` enters ever are, so the same bits)
                let vel = shape.sum_reads_vel(m);
                debug_assert!(vel || srow[1] == 0.0);
                let own = if vel {
                    srow[0] * y[0] + srow[1] * y[1]
                } else {
                    srow[0] * y[0]
                };
                *zi += if shape.sum_forcing {
                    forcing(srow) + own
                } else {
                    own
                };
                let alpha = hh
                    * if vel {
                        srow[0] * pinv[1] + srow[1] * pinv[3]
                    } else {
                        srow[0] * pinv[1]
                    };
                let mrow = if local {
                    &mut macc[ia][..na]
                } else {
                    &mut m_mat[(nv + ia) * na..(nv + ia + 1) * na]
                };
                // (the identically zero columns left out: `x - 0 = x`, the entries never `-0`)
                debug_assert!(shape.sum_glob || srow[2..2 + nv].iter().all(|&b| b == 0.0));
                if shape.sum_glob {
                    for (mc, &b) in mrow[..nv].iter_mut().zip(&srow[2..2 + nv]) {
                        *mc -= b;
                    }
                }
                if shape.prefix {
                    for (u, (mc, &v)) in mrow.iter_mut().zip(&cpl[..na]).enumerate() {
                        debug_assert!(shape.reads(u) || v == 0.0);
                        if shape.reads(u) {
                            *mc -= alpha * v;
                        }
                    }
                } else {
                    for (mc, &c) in mrow.iter_mut().zip(ucol) {
                        debug_assert!(shape.reads(c) || cpl[c] == 0.0);
                        if shape.reads(c) {
                            *mc -= alpha * cpl[c];
                        }
                    }
                }
            }
        }
        if local {
            for (ia, (mrow, &zi)) in macc.iter().zip(&zacc).enumerate().take(act.len()) {
                m_mat[(nv + ia) * na..(nv + ia + 1) * na].copy_from_slice(&mrow[..na]);
                z[nv + ia] = zi;
            }
        }
    }
    for j in (0..d.modes).filter(|_| !block2) {
        let rows = &mem[j * mstride..j * mstride + sm];
        let base = nv + j * w;
        // P_j = I - hh A_j, inverted; a small block on the stack (in registers once `w` is
        // a constant), a larger one in the scratch
        // (with `y_j` and the sums' coefficients `alpha` after it; the loops over the block
        // run to `w`, so that they unroll and the block stays out of memory)
        let n_blk = w * w + 2 * w;
        let mut small = [0.0f64; 24];
        let blk = if n_blk <= small.len() {
            &mut small[..n_blk]
        } else {
            &mut fac.p[..n_blk]
        };
        let (p, rest) = blk.split_at_mut(w * w);
        let (y, alpha) = rest.split_at_mut(w);
        for r in 0..w {
            let eq = ws.mem_eq[r];
            for c in 0..w {
                let a = match eq {
                    None => unit(c, r + 1),
                    Some(q) => rows[q * ncol + c],
                };
                p[r * w + c] = unit(c, r) - hh * a;
            }
        }
        let pinv = &mut fac.pinv[j * w * w..(j + 1) * w * w];
        if !invert_small(p, w, &mut fac.ppiv, pinv) {
            return Err(format!("step matrix of mode {}", j + 1));
        }
        // the right-hand side (in the spent block), then y_j = P_j^-1 rhs_j into the next state
        let rhs = &mut p[..w];
        for (r, rr) in rhs.iter_mut().enumerate() {
            let v = base + r;
            e[v] = match ws.mem_eq[r] {
                Some(q) => forcing(&rows[q * ncol..(q + 1) * ncol]),
                None => 0.0,
            };
            *rr = cur.x[v] + hh * (cur.f[v] + e[v]);
        }
        for r in 0..w {
            y[r] = (0..w).map(|q| pinv[r * w + q] * rhs[q]).sum();
            next.x[base + r] = y[r];
        }
        // the coupling columns the member's equations read (the others of `Q_j` are zero)
        let nz = &mut fac.nz[j * nb..(j + 1) * nb];
        let mut n_nz = 0;
        for c in 0..nb {
            if ws
                .mem_eqs
                .iter()
                .any(|&(_, q)| rows[q * ncol + w + c] != 0.0)
            {
                nz[n_nz] = c;
                n_nz += 1;
            }
        }
        fac.n_nz[j] = n_nz;
        let nz = &nz[..n_nz];
        // the active sums' rows: -b_mj, -hh (a_mj P_j^-1)_q row_q[B C]; right-hand side
        // e_m + a_mj y_j
        for (ia, &m) in act.iter().enumerate() {
            let srow = &rows[(nme + m) * ncol..(nme + m + 1) * ncol];
            let a = &srow[..w];
            z[nv + ia] += forcing(srow) + (0..w).map(|r| a[r] * y[r]).sum::<f64>();
            // `hh (a_mj P_j^-1)_q` of each member state `q` with an equation
            for &(q, _) in &ws.mem_eqs {
                alpha[q] = hh * (0..w).map(|r| a[r] * pinv[r * w + q]).sum::<f64>();
            }
            let mrow = &mut m_mat[(nv + ia) * na..(nv + ia + 1) * na];
            for (mc, &b) in mrow[..nv].iter_mut().zip(&srow[w..w + nv]) {
                *mc -= b;
            }
            for &c in nz {
                let v: f64 = ws
                    .mem_eqs
                    .iter()
                    .map(|&(q, eq)| alpha[q] * rows[eq * ncol + w + c])
                    .sum();
                mrow[if c < nv { c } else { slot[c - nv] }] -= v;
            }
        }
    }
    for u in nv..na {
        m_mat[u * na + u] += 1.0;
    }
    // the kinematic rows `x_i - hh x_{i+1} = z_i` (Rate::Next) eliminated first, without
    // pivoting (their pivot is 1: Newmark's effective-stiffness form), then the rest by
    // Gaussian elimination with partial pivoting
    let kin = &ws.kin;
    let (red, zr, rest) = (&mut fac.red, &mut fac.zr, &mut fac.rest);
    // (in pairs, the kinematic rows and the others are known from the shape: constants where
    // it is)
    let is_kin = |r: usize| {
        if shape.pairs {
            r < nv && r.is_multiple_of(2)
        } else {
            ws.is_kin[r.min(nv)]
        }
    };
    let n_kin = if shape.pairs { nv / 2 } else { kin.len() };
    let z = &mut z[..na];
    let kin_at = |q: usize| if shape.pairs { 2 * q } else { kin[q] };
    for q in 0..n_kin {
        let i = kin_at(q);
        for r in 0..na {
            // (a vehicle row's multiplier from the slot, its entries not formed)
            let vrow = vcache && r < nv && !is_kin(r);
            let l = if hit && vrow {
                veh.kl[r / 2][q]
            } else {
                m_mat[r * na + i]
            };
            if vcache && !hit && vrow {
                veh.kl[r / 2][q] = l;
            }
            if l != 0.0 && !is_kin(r) {
                if !(hit && vrow) {
                    m_mat[r * na + i + 1] += hh * l;
                }
                z[r] -= l * z[i];
            }
        }
    }
    // (its size from the shape: a constant where the shape's are, and the solve inlined; in
    // pairs the kept unknowns known from the shape too)
    rest.clear();
    if !shape.pairs || cfg!(debug_assertions) {
        rest.extend((0..na).filter(|&u| !is_kin(u)));
        debug_assert_eq!(nred, rest.len());
    }
    let rest = &rest[..if shape.pairs { 0 } else { nred }];
    // the kept unknown `a`: in pairs the odd globals, then the sums
    let kept = |a: usize| {
        if shape.pairs {
            if a < nv / 2 {
                2 * a + 1
            } else {
                nv + a - nv / 2
            }
        } else {
            rest[a]
        }
    };
    debug_assert!((0..nred).all(|a| kept(a) == (0..na).filter(|&u| !is_kin(u)).nth(a).unwrap()));
    let (red, zr) = (&mut red[..nred * nred], &mut zr[..nred]);
    for a in 0..nred {
        let ra = kept(a);
        if !(hit && a < nveh) {
            for b in 0..nred {
                red[a * nred + b] = m_mat[ra * na + kept(b)];
            }
        }
        zr[a] = z[ra];
    }
    let solved = if hit {
        // the threshold of the whole matrix (the vehicle's entries' part kept), the steps the
        // vehicle's rows alone take (the sums' rows zero in their pivot columns), their
        // right-hand sides, then the rest of the elimination from the rows after them
        let scale = max_abs(veh.scale, &red[nveh * nred..]);
        let tiny = 1e-13 * scale;
        let mut from = 0;
        while from < veh.steps && (nveh..nred).all(|a| red[a * nred + from] == 0.0) {
            from += 1;
        }
        let mut singular = false;
        for i in 0..from {
            if veh.best[i] <= tiny {
                singular = true;
                break;
            }
            let p = veh.piv[i];
            if p != i {
                zr.swap(i, p);
            }
            for r in i + 1..nveh {
                let l = veh.l[i][r];
                if l != 0.0 {
                    zr[r] -= l * zr[i];
                }
            }
        }
        for (a, row) in veh.pre[from].iter().enumerate().take(nveh) {
            red[a * nred..(a + 1) * nred].copy_from_slice(&row[..nred]);
        }
        !singular
            && match (nred, from) {
                (2, 0) => gauss_solve_fixed_from::<2, 0>(red, zr, tiny),
                (2, 1) => gauss_solve_fixed_from::<2, 1>(red, zr, tiny),
                (2, _) => gauss_solve_fixed_from::<2, 2>(red, zr, tiny),
                (3, 0) => gauss_solve_fixed_from::<3, 0>(red, zr, tiny),
                (3, 1) => gauss_solve_fixed_from::<3, 1>(red, zr, tiny),
                (3, _) => gauss_solve_fixed_from::<3, 2>(red, zr, tiny),
                (_, 0) => gauss_solve_fixed_from::<4, 0>(red, zr, tiny),
                (_, 1) => gauss_solve_fixed_from::<4, 1>(red, zr, tiny),
                (_, _) => gauss_solve_fixed_from::<4, 2>(red, zr, tiny),
            }
    } else if fixed {
        if vcache {
            // this step's inputs' vehicle part into the slot
            veh.hh = hh.to_bits();
            veh.na = na;
            veh.key = vkey;
            for a in 0..nveh {
                veh.pre[0][a][..nred].copy_from_slice(&red[a * nred..(a + 1) * nred]);
                veh.pre[0][a][nred..].fill(0.0);
            }
            veh.record(nveh, nred);
        }
        match nred {
            2 => gauss_solve_fixed::<2>(red, zr),
            3 => gauss_solve_fixed::<3>(red, zr),
            4 => gauss_solve_fixed::<4>(red, zr),
            _ => gauss_solve_sized(red, nred, zr),
        }
    } else {
        gauss_solve(red, nred, zr)
    };
    if !solved {
        return Err("step matrix of the vehicle and the mode sums".into());
    }
    for (a, &zra) in zr.iter().enumerate() {
        z[kept(a)] = zra;
    }
    for q in (0..n_kin).rev() {
        let i = kin_at(q);
        z[i] += hh * z[i + 1];
    }
    // `[g; S]` in the coupling columns' order, the inactive sums zero for now (no equation
    // reads them)
    let zf = &mut fac.zf[..nb];
    zf.fill(0.0);
    for u in 0..na {
        zf[col(u)] = z[u];
    }
    let zf = &fac.zf[..nb];
    next.x[..nv].copy_from_slice(&zf[..nv]);
    next.s[..k].copy_from_slice(&zf[nv..]);
    let passive = act.len() < k;
    // second pass: m_j = y_j + hh P_j^-1 [B_j C_j] z, the new rates, and the inactive sums
    let dot = |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(a, b)| a * b).sum() };
    if block2 {
        let ns = d.ns;
        let (nx, nf) = (&mut next.x[..ns], &mut next.f[..ns]);
        let ns_sum = &mut next.s[..k];
        let e = &e[..ns];
        // the solution in the dense system's order (`zf` is it in the columns' order)
        let zu = &z[..na];
        let g_now = &zf[..nv];
        let members = mem
            .chunks_exact(mstride)
            .zip(nx[nv..].chunks_exact_mut(2))
            .zip(nf[nv..].chunks_exact_mut(2))
            .zip(e[nv..].chunks_exact(2))
            .zip(fac.blocks[at..at + d.modes * BLOCK_LEN].chunks_exact(BLOCK_LEN));
        for ((((rows, nxj), nfj), ej), entry) in members {
            let pinv = &entry[4..8];
            let r0 = &rows[..ncol];
            // `cpl[c] * zf[c]` over the unknowns' coupling columns `c`, in column order (a
            // zero coefficient adds a zero: the same value, at most the sign of a zero differs
            // from the sum over the nonzero ones alone)
            let cpl = &r0[2..2 + nb];
            // (the identically zero ones left out too)
            let mut g1 = -0.0;
            if shape.prefix {
                for (u, (&zu, &v)) in zu.iter().zip(&cpl[..na]).enumerate() {
                    if shape.reads(u) {
                        g1 += v * zu;
                    }
                }
            } else {
                for (&zu, &c) in zu.iter().zip(&fac.ucol[..na]) {
                    if shape.reads(c) {
                        g1 += cpl[c] * zu;
                    }
                }
            }
            let x0 = nxj[0] + hh * (pinv[1] * g1);
            let x1 = nxj[1] + hh * (pinv[3] * g1);
            nxj[0] = x0;
            nxj[1] = x1;
            nfj[0] = x1;
            nfj[1] = ej[1] + (r0[0] * x0 + r0[1] * x1) + g1;
            for &m in &fac.want {
                let srow = &rows[(nme + m) * ncol..(nme + m + 1) * ncol];
                // (the forcing left out where it is identically zero, as in the first pass: the
                // sum starts at `+0`)
                let own = if !shape.sum_reads_vel(m) {
                    debug_assert!(srow[1] == 0.0);
                    if shape.sum_forcing {
                        forcing(srow) + srow[0] * x0
                    } else {
                        srow[0] * x0
                    }
                } else if shape.sum_forcing {
                    forcing(srow) + (srow[0] * x0 + srow[1] * x1)
                } else {
                    srow[0] * x0 + srow[1] * x1
                };
                // (the summands' global columns left out where they are identically zero: a
                // sum of zeros added to `own` leaves it, and the sum, which is never `-0`,
                // as they are)
                ns_sum[m] += if shape.sum_glob {
                    own + dot(&srow[2..2 + nv], g_now)
                } else {
                    own
                };
            }
        }
    }
    for j in (0..d.modes).filter(|_| !block2) {
        let rows = &mem[j * mstride..j * mstride + sm];
        let base = nv + j * w;
        let pinv = &fac.pinv[j * w * w..(j + 1) * w * w];
        let nz = &fac.nz[j * nb..j * nb + fac.n_nz[j]];
        for &(q, eq) in &ws.mem_eqs {
            let r = &rows[eq * ncol + w..eq * ncol + w + nb];
            gq[q] = nz.iter().map(|&c| r[c] * zf[c]).sum();
        }
        // the member's new state, kept at hand for its rates (a small one on the stack)
        let mut small = [0.0f64; 4];
        let x = if w <= small.len() {
            &mut small[..w]
        } else {
            &mut fac.p[..w]
        };
        for (r, xr) in x.iter_mut().enumerate() {
            let corr: f64 = ws
                .mem_eqs
                .iter()
                .map(|&(q, _)| pinv[r * w + q] * gq[q])
                .sum();
            *xr = next.x[base + r] + hh * corr;
            next.x[base + r] = *xr;
        }
        for (r, eq) in ws.mem_eq.iter().enumerate() {
            let v = base + r;
            next.f[v] = match eq {
                Some(q) => e[v] + dot(&rows[q * ncol..q * ncol + w], x) + gq[r],
                None => x[r + 1],
            };
        }
        if passive {
            for m in (0..k).filter(|&m| slot[m] == usize::MAX) {
                let srow = &rows[(nme + m) * ncol..(nme + m + 1) * ncol];
                next.s[m] += forcing(srow) + dot(&srow[..w], x) + dot(&srow[w..w + nv], &zf[..nv]);
            }
        }
    }
    for (i, (f, &ei)) in next.f[..nv].iter_mut().zip(&e[..nv]).enumerate() {
        *f = match eq_of(i) {
            Some(q) => ei + dot(&g[q * ncol + w..q * ncol + w + nb], zf),
            None => next.x[i + 1],
        };
    }
    Ok(())
}

/// [`explicit`] for the gradient level (columns `1..=n`, after the value): the split `(c, 0)`
/// is `row^(c) . cols^(0)`, the split `(0, c)` only the road columns (the state's are the
/// unknowns, the constant's derivative zero): `e_c = row^(c) . v + row^(0)_roads . R^(c)`.
fn gradient_explicit(ws: &mut Work) {
    let d = ws.d;
    let (nc, ncol, cr) = (d.nc, d.ncol, d.c_road());
    let pt = &ws.pts[1];
    // the value column of each row set: `v[column]`
    let v = &mut ws.tmp[..ncol];
    let value_cols = |v: &mut [f64], own: Option<usize>| {
        for (r, vr) in v[..d.w].iter_mut().enumerate() {
            *vr = own.map_or(0.0, |j| pt.x[d.mvar(j, r) * nc]);
        }
        for i in 0..d.nv {
            v[d.w + i] = pt.x[i * nc];
        }
        for m in 0..d.k {
            v[d.w + d.nv + m] = pt.s[m * nc];
        }
        for i in 0..d.nr {
            v[cr + i] = pt.road[i * nc];
        }
        v[ncol - 1] = 1.0;
    };
    let (ent, ng) = (&ws.ent, ws.ng);
    // `nz`: the columns of row `r` that may be nonzero (the others' products `+-0`, left out
    // as in [`Rows::dot_nz`]: `out` starts from `+0`, so the same bits)
    let one = |rows: &Rows<'_>, r: usize, nz: Option<&[usize]>, v: &[f64], out: &mut [f64]| {
        for (c, o) in (1..=ng).zip(out.iter_mut()) {
            let start = ent[c] * rows.stride + r * ncol;
            let row = &rows.rows[start..start + ncol];
            let mut s: f64 = match nz {
                Some(nz) => {
                    debug_assert!((0..ncol).all(|c| nz.contains(&c) || row[c] == 0.0));
                    nz.iter().map(|&c| row[c] * v[c]).sum()
                }
                None => row.iter().zip(v).map(|(a, b)| a * b).sum(),
            };
            for i in 0..d.nr {
                let coef = rows.val(r, cr + i);
                if coef != 0.0 {
                    s += coef * pt.road[i * nc + c];
                }
            }
            *o += s;
        }
    };
    let (mem_nz, mem_nz_at) = (&ws.mem_nz, &ws.mem_nz_at);
    let nz = |r: usize| &mem_nz[mem_nz_at[r]..mem_nz_at[r + 1]];
    for j in 0..d.modes {
        value_cols(v, Some(j));
        let rows = mem_rows(&d, pt, j);
        for (r, eq) in ws.mem_eq.iter().enumerate() {
            let q = d.mvar(j, r) * nc;
            let out = &mut ws.e[q + 1..q + 1 + ng];
            out.fill(0.0);
            if let Some(e) = eq {
                one(&rows, *e, Some(nz(*e)), v, out);
            }
        }
        for m in 0..d.k {
            one(
                &rows,
                d.nme + m,
                Some(nz(d.nme + m)),
                v,
                &mut ws.esum[m * nc + 1..m * nc + 1 + ng],
            );
        }
    }
    value_cols(v, None);
    let rows = glob_rows(&d, pt);
    for (i, eq) in ws.glob_eq.iter().enumerate() {
        let out = &mut ws.e[i * nc + 1..i * nc + 1 + ng];
        out.fill(0.0);
        if let Some(e) = eq {
            one(&rows, *e, None, v, out);
        }
    }
}

/// The structured solve of the next point's columns `lo..hi`: its `x` holds the right-hand
/// sides on entry and the new state on exit, its `s` the new sums.
fn solve(ws: &mut Work, (lo, hi): (usize, usize)) {
    let d = ws.d;
    let (nc, w, nv, k, nb) = (d.nc, d.w, d.nv, d.k, d.nb());
    let fac = &ws.fac;
    let pt = &mut ws.pts[1];
    let z = &mut ws.z;
    let y = &mut ws.y;
    let n = hi - lo;
    for i in 0..nv {
        z[i * nc + lo..i * nc + hi].copy_from_slice(&pt.x[i * nc + lo..i * nc + hi]);
    }
    for m in 0..k {
        z[(nv + m) * nc + lo..(nv + m) * nc + hi]
            .copy_from_slice(&ws.esum[m * nc + lo..m * nc + hi]);
    }
    for j in 0..d.modes {
        let pinv = &fac.pinv[j * w * w..(j + 1) * w * w];
        let base = d.mvar(j, 0) * nc;
        for r in 0..w {
            let yr = &mut y[r * nc..r * nc + n];
            yr.fill(0.0);
            for q in 0..w {
                axpy(
                    yr,
                    pinv[r * w + q],
                    &pt.x[base + q * nc + lo..base + q * nc + hi],
                );
            }
        }
        for r in 0..w {
            pt.x[base + r * nc + lo..base + r * nc + hi].copy_from_slice(&y[r * nc..r * nc + n]);
        }
        let a = &fac.a[j * k * w..(j + 1) * k * w];
        for m in 0..k {
            let zm = &mut z[(nv + m) * nc + lo..(nv + m) * nc + hi];
            for r in 0..w {
                axpy(zm, a[m * w + r], &y[r * nc..r * nc + n]);
            }
        }
    }
    lu_solve(&fac.m, nb, &fac.piv, z, nc, (lo, hi));
    for i in 0..nv {
        pt.x[i * nc + lo..i * nc + hi].copy_from_slice(&z[i * nc + lo..i * nc + hi]);
    }
    for m in 0..k {
        pt.s[m * nc + lo..m * nc + hi].copy_from_slice(&z[(nv + m) * nc + lo..(nv + m) * nc + hi]);
    }
    for j in 0..d.modes {
        let hq = &fac.hq[j * w * nb..(j + 1) * w * nb];
        let nz = &fac.nz[j * nb..j * nb + fac.n_nz[j]];
        let base = d.mvar(j, 0) * nc;
        for r in 0..w {
            let xr = &mut pt.x[base + r * nc + lo..base + r * nc + hi];
            for &q in nz {
                axpy(xr, hq[r * nb + q], &z[q * nc + lo..q * nc + hi]);
            }
        }
    }
}

/// The next point's rates of the columns `lo..hi` from the explicit parts and the solved
/// state: `F = e + row^(0) . [own | globals | S]` for an equation state, the next state for
/// [`Rate::Next`].
fn new_rates(ws: &mut Work, (lo, hi): (usize, usize)) {
    let d = ws.d;
    let (nc, w, nv) = (d.nc, d.w, d.nv);
    let pt = &mut ws.pts[1];
    let mut f = std::mem::take(&mut pt.f);
    for j in 0..d.modes {
        let rows = mem_rows(&d, pt, j);
        for (r, eq) in ws.mem_eq.iter().enumerate() {
            let v = d.mvar(j, r);
            let fv = &mut f[v * nc + lo..v * nc + hi];
            match eq {
                None => fv.copy_from_slice(&pt.x[(v + 1) * nc + lo..(v + 1) * nc + hi]),
                Some(e) => {
                    fv.copy_from_slice(&ws.e[v * nc + lo..v * nc + hi]);
                    for q in 0..w {
                        let s = d.mvar(j, q) * nc;
                        axpy(fv, rows.val(*e, q), &pt.x[s + lo..s + hi]);
                    }
                    for i in 0..nv {
                        axpy(fv, rows.val(*e, w + i), &pt.x[i * nc + lo..i * nc + hi]);
                    }
                    for m in 0..d.k {
                        axpy(
                            fv,
                            rows.val(*e, w + nv + m),
                            &pt.s[m * nc + lo..m * nc + hi],
                        );
                    }
                }
            }
        }
    }
    let rows = glob_rows(&d, pt);
    for (i, eq) in ws.glob_eq.iter().enumerate() {
        let fv = &mut f[i * nc + lo..i * nc + hi];
        match eq {
            None => fv.copy_from_slice(&pt.x[(i + 1) * nc + lo..(i + 1) * nc + hi]),
            Some(e) => {
                fv.copy_from_slice(&ws.e[i * nc + lo..i * nc + hi]);
                for q in 0..nv {
                    axpy(fv, rows.val(*e, w + q), &pt.x[q * nc + lo..q * nc + hi]);
                }
                for m in 0..d.k {
                    axpy(
                        fv,
                        rows.val(*e, w + nv + m),
                        &pt.s[m * nc + lo..m * nc + hi],
                    );
                }
            }
        }
    }
    pt.f = f;
}

/// The response row `resp` at the current point into `ws.out`, every column, after the late
/// sums (in order: a late sum's summand reads the sums before it, the step's and the late ones
/// already summed; the step's own values of a late sum are never read, since no equation
/// reads one).
fn response(ws: &mut Work, resp: usize) {
    let d = ws.d;
    let nc = d.nc;
    for li in 0..ws.late.len() {
        let m = ws.late[li];
        let acc = &mut ws.out;
        acc.fill(0.0);
        let pt = &ws.pts[0];
        for j in 0..d.modes {
            gather(&d, pt, &ws.konst, Some(j), &mut ws.cols);
            let rows = mem_rows(&d, pt, j);
            for (c, a) in acc.iter_mut().enumerate() {
                let sp = &ws.splits[ws.split_at[c]..ws.split_at[c + 1]];
                *a += rows.dot(d.nme + m, &ws.cols, nc, sp);
            }
        }
        ws.pts[0].s[m * nc..(m + 1) * nc].copy_from_slice(acc);
    }
    let pt = &ws.pts[0];
    if d.nc == 1 {
        // the value alone (a value-only run): the row times the columns as [`gather`] lays
        // them out (the own columns zero), the same products summed in the same order as
        // [`Rows::dot`] with column 0's one split `(0, 0, 1)`, without the copy
        let row = &pt.glob[(d.nge + resp) * d.ncol..(d.nge + resp + 1) * d.ncol];
        let (cg, cs, cr) = (d.w, d.w + d.nv, d.c_road());
        // the columns laid out on the stack where they fit (the same values: the products and
        // their sum unchanged), without a branch per column
        const FEW: usize = 32;
        let s: f64 = if d.ncol <= FEW {
            let mut cols = [0.0f64; FEW];
            cols[cg..cs].copy_from_slice(&pt.x[..d.nv]);
            cols[cs..cr].copy_from_slice(&pt.s[..d.k]);
            cols[cr..d.ncol - 1].copy_from_slice(&pt.road[..d.nr]);
            cols[d.ncol - 1] = ws.konst[0];
            row.iter().zip(&cols[..d.ncol]).map(|(v, c)| v * c).sum()
        } else {
            let col = |c: usize| -> f64 {
                if c < cg {
                    0.0
                } else if c < cs {
                    pt.x[c - cg]
                } else if c < cr {
                    pt.s[c - cs]
                } else if c + 1 < d.ncol {
                    pt.road[c - cr]
                } else {
                    ws.konst[0]
                }
            };
            row.iter().enumerate().map(|(c, v)| v * col(c)).sum()
        };
        let mut acc = 0.0;
        acc += 1.0 * s;
        ws.out[0] = acc;
        #[cfg(debug_assertions)]
        {
            // the same bits as by the columns gathered
            gather(&d, &ws.pts[0], &ws.konst, None, &mut ws.cols);
            let rows = glob_rows(&d, &ws.pts[0]);
            let sp = &ws.splits[ws.split_at[0]..ws.split_at[1]];
            let by_gather = rows.dot(d.nge + resp, &ws.cols, 1, sp);
            debug_assert_eq!(by_gather.to_bits(), acc.to_bits());
        }
        return;
    }
    gather(&d, pt, &ws.konst, None, &mut ws.cols);
    let rows = glob_rows(&d, pt);
    for c in 0..d.nc {
        let sp = &ws.splits[ws.split_at[c]..ws.split_at[c + 1]];
        ws.out[c] = rows.dot(d.nge + resp, &ws.cols, d.nc, sp);
    }
}

/// How a run reports: the outputs at each request time, and its progress.
pub(super) struct Reporting<'a> {
    /// Called with `(request time index, outputs [col])` for every requested time.
    pub sink: &'a mut dyn FnMut(usize, &[f64]),
    /// Called with `(steps done, total)` at most every 1% of the steps and at the end.
    pub progress: Option<&'a dyn Fn(usize, usize)>,
}

impl Reporting<'_> {
    /// Reports `done` of `total` steps when it passes a whole percent since `reported` (the
    /// last count reported), and at the end.
    fn step_done(&self, done: usize, total: usize, reported: &mut usize) {
        if let Some(p) = self.progress {
            if done * 100 / total > *reported * 100 / total || done == total {
                *reported = done;
                p(done, total);
            }
        }
    }
}

/// The substeps of `(t0, t1]` for a largest step `h`: `ceil((t1 - t0) / h)` (a ratio within
/// `1e-9` above an integer rounds down), at least 1.
fn substeps(t0: f64, t1: f64, h: f64) -> usize {
    let r = (t1 - t0) / h;
    ((r - 1e-9).ceil() as usize).max(1)
}

/// The number of steps of a run over `times` with a largest step `h`.
pub(super) fn count_steps(times: &[f64], sorted: &[usize], h: f64) -> usize {
    let mut t0 = 0.0;
    let mut n = 0;
    for &i in sorted {
        if times[i] > t0 {
            n += substeps(t0, times[i], h);
            t0 = times[i];
        }
    }
    n
}

/// The start of a run (after [`Work::setup`]): the request's times sorted into `ws.sorted` (by
/// time, then index), and the state at `t = 0`: the rows there, the static equilibrium (rate
/// inputs zero), then the true road inputs, the sums and the rates.
fn start(
    sys: &dyn Coupled,
    req: &Request<'_>,
    columns: &Columns<'_>,
    order: Order,
    ws: &mut Work,
) -> Result<(), ResponseError> {
    let plan = sys.system();
    let d = ws.d;
    let times = req.times;
    ws.sorted.clear();
    ws.sorted.extend(0..times.len());
    ws.sorted
        .sort_unstable_by(|&a, &b| times[a].total_cmp(&times[b]).then(a.cmp(&b)));
    fill_member_cache(sys, req, order, &d, &mut ws.mcache);
    ws.shapes.direct = ws.direct_shapes;
    eval_rows(
        sys,
        req,
        order,
        &d,
        0.0,
        &ws.mcache,
        &mut ws.shapes,
        &mut ws.pts[0],
    );
    road_inputs(plan, ws, columns, false, true);
    equilibrium(ws).map_err(|what| ResponseError::Singular {
        what,
        t: 0.0,
        params: describe(req.params),
    })?;
    road_inputs(plan, ws, columns, false, false);
    sums(ws, false, (0, d.nc));
    rates(ws, false);
    Ok(())
}

/// Integrates `sys` from `t = 0` over the request's sorted unique times (validated by the
/// caller: finite, non-negative; `h > 0` finite; the response exists), reporting the
/// response's columns at each request time.
pub(super) fn integrate(
    sys: &dyn Coupled,
    req: &Request<'_>,
    columns: Columns<'_>,
    h: f64,
    ws: &mut Work,
    rep: Reporting<'_>,
    reuse: Reuse,
) -> Result<(), ResponseError> {
    let plan = sys.system();
    ws.setup(plan, req.modes as usize, req.params.len(), &columns);
    ws.resp = req.response;
    let d = ws.d;
    if reuse == Reuse::Record {
        ws.cache.start(&d);
    }
    let mut replay_at = 0;
    let order = match columns {
        Columns::Derivatives { order, .. } => order,
        Columns::Harmonics { .. } => Order::Value,
    };
    let harmonics = matches!(columns, Columns::Harmonics { .. });
    // a value-only run takes the fused step; the others factor once for every level
    let value_only = !harmonics && d.nc == 1 && d.ndr == 1;
    let singular = |what: String, t: f64| ResponseError::Singular {
        what,
        t,
        params: describe(req.params),
    };
    let times = req.times;
    start(sys, req, &columns, order, ws)?;
    let total = count_steps(times, &ws.sorted, h);
    let mut done = 0;
    let mut reported = 0;
    let mut t0 = 0.0;
    let mut i = 0;
    while i < ws.sorted.len() {
        let u = times[ws.sorted[i]];
        if u > t0 {
            let n = substeps(t0, u, h);
            let mut ta = t0;
            for s in 1..=n {
                let tb = if s == n {
                    u
                } else {
                    t0 + (u - t0) * (s as f64 / n as f64)
                };
                let hh = 0.5 * (tb - ta);
                let kept = reuse == Reuse::Replay
                    && ws.cache.fetch(&d, tb, &mut replay_at, &mut ws.pts[1]);
                if !kept {
                    eval_rows(
                        sys,
                        req,
                        order,
                        &d,
                        tb,
                        &ws.mcache,
                        &mut ws.shapes,
                        &mut ws.pts[1],
                    );
                    if reuse == Reuse::Record {
                        ws.cache.push(&ws.pts[1]);
                    }
                }
                road_inputs(plan, ws, &columns, true, false);
                if value_only {
                    step_value_fused(ws, hh, s == n).map_err(|w| singular(w, tb))?;
                } else {
                    factor(ws, hh).map_err(|w| singular(w, tb))?;
                    if !harmonics {
                        step_value(ws, hh);
                    }
                }
                // the value is the first level (done); the harmonics are one level
                for li in usize::from(!harmonics)..ws.levels.len() {
                    let (lo, hi) = ws.levels[li];
                    explicit(ws, harmonics, (lo, hi));
                    let nc = d.nc;
                    let [cur, next] = &mut ws.pts;
                    for v in 0..d.ns {
                        for c in lo..hi {
                            let q = v * nc + c;
                            next.x[q] = cur.x[q] + hh * (cur.f[q] + ws.e[q]);
                        }
                    }
                    solve(ws, (lo, hi));
                    new_rates(ws, (lo, hi));
                }
                ws.pts.swap(0, 1);
                ta = tb;
                done += 1;
                rep.step_done(done, total, &mut reported);
            }
            t0 = u;
        }
        response(ws, req.response);
        check_finite(plan, &d, &columns, ws, u, req.params)?;
        while i < ws.sorted.len() && times[ws.sorted[i]] == u {
            (rep.sink)(ws.sorted[i], &ws.out);
            i += 1;
        }
    }
    Ok(())
}

/// One run's state at one time (`x`, `s`, `f` of a [`Point`], without its rows).
#[derive(Clone, Debug, Default)]
pub(super) struct State {
    x: Vec<f64>,
    s: Vec<f64>,
    f: Vec<f64>,
}

impl State {
    /// Exchanges this state with `pt`'s (the vectors, not their entries).
    fn swap_with(&mut self, pt: &mut Point) {
        std::mem::swap(&mut self.x, &mut pt.x);
        std::mem::swap(&mut self.s, &mut pt.s);
        std::mem::swap(&mut self.f, &mut pt.f);
    }
}

/// The value-only run of [`Scheme::Extrapolated`](super::Scheme) (a smooth road or a
/// profile, value only): the trapezoidal runs at `h` and `h/2` in one pass over the union of
/// their step points, each point's rows evaluated once for both runs (the coarse run's state
/// kept in [`Work::coarse`]); `(4 y_{h/2} - y_h) / 3` at each request time into the sink.
/// The same arithmetic as the two runs one after the other, bit for bit; the caller
/// validated the request as for [`integrate`].
pub(super) fn integrate_extrapolated_value(
    sys: &dyn Coupled,
    req: &Request<'_>,
    road: Option<&Profile>,
    h: f64,
    ws: &mut Work,
    rep: Reporting<'_>,
) -> Result<(), ResponseError> {
    let plan = sys.system();
    let columns = Columns::Derivatives {
        order: Order::Value,
        road,
        outputs: None,
    };
    ws.setup(plan, req.modes as usize, req.params.len(), &columns);
    ws.resp = req.response;
    let d = ws.d;
    debug_assert_eq!(d.nc, 1);
    let singular = |what: String, t: f64| ResponseError::Singular {
        what,
        t,
        params: describe(req.params),
    };
    let times = req.times;
    start(sys, req, &columns, Order::Value, ws)?;
    let total = count_steps(times, &ws.sorted, h) + count_steps(times, &ws.sorted, h / 2.0);
    // both runs start from the same state; `coarse[0]` is the coarse run's current state,
    // `coarse[1]` its next
    for c in &mut ws.coarse {
        c.x.clone_from(&ws.pts[0].x);
        c.s.clone_from(&ws.pts[0].s);
        c.f.clone_from(&ws.pts[0].f);
    }
    let mut done = 0;
    let mut reported = 0;
    let mut t0 = 0.0;
    let mut i = 0;
    while i < ws.sorted.len() {
        let u = times[ws.sorted[i]];
        if u > t0 {
            let (nc, nf) = (substeps(t0, u, h), substeps(t0, u, h / 2.0));
            // the step ends of each run, as `integrate` computes them
            let end = |s: usize, n: usize| {
                if s == n {
                    u
                } else {
                    t0 + (u - t0) * (s as f64 / n as f64)
                }
            };
            let (mut sc, mut sf) = (1, 1);
            let (mut tc, mut tf) = (t0, t0);
            while sc <= nc || sf <= nf {
                let (ec, ef) = (
                    if sc <= nc { end(sc, nc) } else { f64::INFINITY },
                    if sf <= nf { end(sf, nf) } else { f64::INFINITY },
                );
                let tb = ec.min(ef);
                eval_rows(
                    sys,
                    req,
                    Order::Value,
                    &d,
                    tb,
                    &ws.mcache,
                    &mut ws.shapes,
                    &mut ws.pts[1],
                );
                road_inputs(plan, ws, &columns, true, false);
                if ef == tb {
                    step_value_fused(ws, 0.5 * (tb - tf), tb == u).map_err(|w| singular(w, tb))?;
                }
                if ec == tb {
                    // the coarse run's states in the points, the step, and back
                    let [c0, c1] = &mut ws.coarse;
                    c0.swap_with(&mut ws.pts[0]);
                    c1.swap_with(&mut ws.pts[1]);
                    // (at a point the fine run stepped to, its rows' active sums known)
                    ws.same_rows = ef == tb;
                    let stepped = step_value_fused(ws, 0.5 * (tb - tc), tb == u);
                    ws.same_rows = false;
                    let [c0, c1] = &mut ws.coarse;
                    c0.swap_with(&mut ws.pts[0]);
                    c1.swap_with(&mut ws.pts[1]);
                    stepped.map_err(|w| singular(w, tb))?;
                    ws.coarse.swap(0, 1);
                    tc = tb;
                    sc += 1;
                    done += 1;
                }
                if ef == tb {
                    ws.pts.swap(0, 1);
                    tf = tb;
                    sf += 1;
                    done += 1;
                }
                rep.step_done(done, total, &mut reported);
            }
            t0 = u;
        }
        // both runs are at `u`, the fine one's point holding the rows at `u`
        response(ws, req.response);
        check_finite(plan, &d, &columns, ws, u, req.params)?;
        let fine = ws.out[0];
        ws.coarse[0].swap_with(&mut ws.pts[0]);
        response(ws, req.response);
        let checked = check_finite(plan, &d, &columns, ws, u, req.params);
        ws.coarse[0].swap_with(&mut ws.pts[0]);
        checked?;
        ws.out[0] = (4.0 * fine - ws.out[0]) / 3.0;
        while i < ws.sorted.len() && times[ws.sorted[i]] == u {
            (rep.sink)(ws.sorted[i], &ws.out);
            i += 1;
        }
    }
    Ok(())
}

/// [`ResponseError::NotFiniteResult`] if the response or the state at the current point
/// (time `t`) has a NaN or infinite entry.
fn check_finite(
    plan: &SystemPlan,
    d: &Dims,
    columns: &Columns<'_>,
    ws: &Work,
    t: f64,
    p: &[f64],
) -> Result<(), ResponseError> {
    // all finite, the common case: the exponents' bits or-ed (no branch per entry)
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    let non_finite = |v: &[f64]| {
        v.iter()
            .fold(0u64, |b, x| b | u64::from(x.to_bits() & EXP == EXP))
    };
    if non_finite(&ws.out) | non_finite(&ws.pts[0].x) == 0 {
        return Ok(());
    }
    let bad_out = ws.out.iter().position(|v| !v.is_finite());
    let bad_state = ws.pts[0].x.iter().position(|v| !v.is_finite());
    let output = match (bad_out, bad_state) {
        (None, None) => return Ok(()),
        (Some(c), _) => name_of(columns, ws.ent[c], d.np),
        (None, Some(q)) => {
            let (v, c) = (q / d.nc, q % d.nc);
            let state = if v < d.nv {
                plan.globals[v].name.to_string()
            } else {
                let (j, r) = ((v - d.nv) / d.w, (v - d.nv) % d.w);
                format!("{} (mode {})", plan.members[r].name, j + 1)
            };
            format!("{} of the state {state}", name_of(columns, ws.ent[c], d.np))
        }
    };
    Err(ResponseError::NotFiniteResult {
        output,
        t,
        params: describe(p),
    })
}

/// The name of column `c`: a derivative's, or `harmonic h (re|im)`.
fn name_of(columns: &Columns<'_>, c: usize, np: usize) -> String {
    match columns {
        Columns::Derivatives { .. } => column_name(c, np),
        Columns::Harmonics { .. } => {
            format!(
                "harmonic {} ({})",
                c / 2,
                if c.is_multiple_of(2) { "re" } else { "im" }
            )
        }
    }
}
