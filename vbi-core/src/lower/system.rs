//! The interface between a lowered *coupled* model (a vehicle interacting with the bridge: state
//! variables and equations of motion) and its time integration: a static [`SystemPlan`] and the
//! [`Coupled`] kernels that evaluate its coefficients.
//!
//! A coupled model is **affine in its states, its mode sums and its road inputs**. Its state, in
//! first-order form, is the *globals* (the vehicle: `ys, ys', yu, yu'`) followed by one block of
//! *member* states per mode `j = 1..N` (`q[j], q[j]'`). Every equation row, response and summand
//! is written over the same columns:
//!
//! ```text
//! columns = [ own member states (w) | globals (nv) | sums (k) | road inputs (nr) | 1 ]
//! ```
//!
//! - a *sum* `S_m = sum_j summand_m(j)` is a mode sum of the model file (`sum(j, phi*q[j])`),
//!   the only way members couple to each other; its summand is a member row;
//! - a *road input* is one call `r(u)` or `rdot(u)` (`rdot(u) = du/dt * r'(u)`), with `u` a
//!   function of the parameters and `t` ([`Coupled::road_args`]);
//! - an *equation row* is the right-hand side of one highest derivative (`ys'' = ...`); the lower
//!   derivatives' rates are kinematic ([`Rate::Next`]).
//!
//! Coefficients are functions of `(p, x, t, j)` only. Each function fills, for an [`Order`], the
//! values and their derivatives with respect to the parameters, **derivative-major**:
//! `out[d * n_slots + slot]`, `d = 0` the value, `d = 1..=n` the gradient, then the Hessian's
//! lower triangle ([`crate::symbolic::build::hess_index`]); `slot = row * n_cols + col`.

use std::borrow::Cow;

use super::plan::{ModeContext, Order};

/// One scalar state of the first-order form, e.g. `ys`, `ys'`, `q[j]`, `q[j]'`.
#[derive(Clone, Debug, PartialEq)]
pub struct StateMeta {
    /// The state as written in the model file, primes included (`yu'`, `q[j]'`).
    pub name: Cow<'static, str>,
    /// The unit of the state variable's `state` declaration (primes add `/s`), empty if none.
    pub unit: Cow<'static, str>,
}

/// What the time derivative of one scalar state is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rate {
    /// The next state of the same block (`d/dt ys = ys'`): kinematic, no coefficients.
    Next,
    /// An equation row: index into the block's equation rows.
    Equation(u32),
}

/// Which function of the road profile a road input is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoadKind {
    /// `r(u)`: the elevation at `u`.
    Elevation,
    /// `rdot(u) = du/dt * r'(u)`: the elevation's rate along the vehicle's path.
    Rate,
}

/// One road input of a coupled model: `r(u_a)` or `rdot(u_a)`, `a` the argument's index into
/// [`Coupled::road_args`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RoadInput {
    /// Elevation or rate.
    pub kind: RoadKind,
    /// The argument's index.
    pub arg: u32,
}

/// The static structure of a coupled model.
#[derive(Clone, Debug, PartialEq)]
pub struct SystemPlan {
    /// The global (vehicle) states, first-order form, in file order (`ys, ys', yu, yu'`).
    pub globals: Cow<'static, [StateMeta]>,
    /// The rate of each global state.
    pub global_rates: Cow<'static, [Rate]>,
    /// One member's states (`q[j], q[j]'`): the block repeated for every mode `j = 1..N`.
    pub members: Cow<'static, [StateMeta]>,
    /// The rate of each member state.
    pub member_rates: Cow<'static, [Rate]>,
    /// Equation rows of the globals (rows `0..n_global_eqs` of [`Coupled::global_rows`]).
    pub n_global_eqs: usize,
    /// Equation rows of a member (rows `0..n_member_eqs` of [`Coupled::member_rows`]).
    pub n_member_eqs: usize,
    /// Mode sums; summand `m` is member row `n_member_eqs + m`.
    pub n_sums: usize,
    /// The road inputs, in column order.
    pub roads: Cow<'static, [RoadInput]>,
    /// The number of distinct road arguments `u_a`.
    pub n_road_args: usize,
    /// The responses' names, file order (`W`, then any other `response`); response `i` is
    /// global row `n_global_eqs + i`.
    pub responses: Cow<'static, [Cow<'static, str>]>,
    /// The parameters (indices, increasing) that a `within(u, lo, hi)` condition reads: changing
    /// one moves a switch in time (the vehicle's exit at `t = L/v`), which the integrator's
    /// sensitivities do not follow (docs/vehicles.md, "Sensitivities and the exit").
    pub switch_params: Cow<'static, [u32]>,
    /// The *late* sums (indices, increasing): those whose summand reads other sums, as a
    /// coupled model's acceleration `d(W, t, 2)` does (each mode's `q[j]''` holds the contact's
    /// sums). No equation reads them; the integrator sums them at the output times only, in
    /// this order, from the state and the sums before them.
    pub late_sums: Cow<'static, [u32]>,
    /// The mode shapes' angles: the member rows read `sin(j a_i)` and `cos(j a_i)` of
    /// [`Coupled::angles`]' `n_angles` angles `a_i` (free of `j`, reading `t`: the contact
    /// point's `j pi v t / L`) as inputs, [`mode_shapes`]' values, not computing them.
    pub n_angles: usize,
    /// Which value coefficients of the member rows are not identically zero (the symbolic
    /// row's partial derivative by the column is not the constant 0), `[row][column]`:
    /// [`n_member_rows`](Self::n_member_rows) times [`n_cols`](Self::n_cols) flags, or empty
    /// (not known: every entry may be nonzero). The integrator's fixed-shape value step leaves
    /// out the products with the others (the bridge equation's sprung-mass columns, the
    /// summands' vehicle columns).
    pub member_nonzero: Cow<'static, [bool]>,
}

impl SystemPlan {
    /// `w + nv + k + nr + 1`: the columns of every row.
    pub fn n_cols(&self) -> usize {
        self.members.len() + self.globals.len() + self.n_sums + self.roads.len() + 1
    }

    /// Rows of [`Coupled::global_rows`]: the global equations, then the responses.
    pub fn n_global_rows(&self) -> usize {
        self.n_global_eqs + self.responses.len()
    }

    /// Rows of [`Coupled::member_rows`]: the member equations, then one summand per sum.
    pub fn n_member_rows(&self) -> usize {
        self.n_member_eqs + self.n_sums
    }

    /// Whether member row `r`'s value coefficient of column `c` may be nonzero (`false`:
    /// identically zero, [`member_nonzero`](Self::member_nonzero)).
    pub fn member_may_read(&self, r: usize, c: usize) -> bool {
        let n = self.n_cols();
        self.member_nonzero.len() != self.n_member_rows() * n || self.member_nonzero[r * n + c]
    }

    /// The first column of each group: `[own, globals, sums, roads, constant]`.
    pub fn col_starts(&self) -> [usize; 5] {
        let w = self.members.len();
        let nv = self.globals.len();
        let k = self.n_sums;
        let nr = self.roads.len();
        [0, w, w + nv, w + nv + k, w + nv + k + nr]
    }

    /// The number of scalar states for `modes` modes: `nv + w * modes`.
    pub fn n_states(&self, modes: u32) -> usize {
        self.globals.len() + self.members.len() * modes as usize
    }

    /// The mode shapes one mode's member rows read: `2 * n_angles` (see [`mode_shapes`]).
    pub fn n_shapes(&self) -> usize {
        2 * self.n_angles
    }
}

/// The mode shapes of modes `1..=modes` for the angles `a_i` into `out`, `[mode][2 i + {0:
/// sin, 1: cos}]`: `sin(j a_i)`, `cos(j a_i)` by angle addition from one `sin_cos` of each
/// angle, `sin((j + 1) a) = sin(j a) cos a + cos(j a) sin a`, `cos((j + 1) a) = cos(j a) cos a -
/// sin(j a) sin a`. The one routine both the generated kernels and the run-time engine are fed
/// by (the integrator fills them once per point for every mode; [`Coupled::member_rows`] for
/// one mode), so that the two compute alike to the bit. The rounding grows linearly with `j`:
/// within `j * 2.2e-16` (absolute) of `sin(j a)` and `cos(j a)` taken directly, which
/// themselves carry the rounding of `j a`, `|j a| * 1.1e-16` (the tests check the bound for
/// 64 modes).
pub fn mode_shapes(angles: &[f64], modes: usize, out: &mut [f64]) {
    let n = 2 * angles.len();
    debug_assert!(out.len() >= n * modes);
    for (i, &a) in angles.iter().enumerate() {
        let (s1, c1) = a.sin_cos();
        let (mut s, mut c) = (s1, c1);
        for row in out.chunks_exact_mut(n.max(1)).take(modes) {
            row[2 * i] = s;
            row[2 * i + 1] = c;
            (s, c) = (s * c1 + c * s1, c * c1 - s * s1);
        }
    }
}

/// The coefficient kernels of a coupled model (interpreted by [`crate::Engine`], or generated by
/// `vbi_macros::model!`). Every function fills the derivative-major layout of the module docs for
/// `order`, with `n_outputs = order.n_outputs(n_params)` derivative entries per slot.
pub trait Coupled: Sync {
    /// The static structure.
    fn system(&self) -> &SystemPlan;
    /// The global rows (equations, then responses) at time `t`: `n_global_rows * n_cols` slots.
    /// Their own-member columns are zero. `m.j` is not read.
    fn global_rows(&self, order: Order, m: &ModeContext<'_>, t: f64, out: &mut [f64]);
    /// Mode `m.j`'s member rows (equations, then summands) at time `t`:
    /// `n_member_rows * n_cols` slots. Summands' sum columns are zero, except for the
    /// [late sums](SystemPlan::late_sums)'. The mode shapes from [`mode_shapes`] for this one
    /// mode (the angles of [`Coupled::angles`]), then [`Coupled::member_rows_with`]: the
    /// integrator's values, bit for bit.
    fn member_rows(&self, order: Order, m: &ModeContext<'_>, t: f64, out: &mut [f64]) {
        let n = self.system().n_angles;
        let modes = (m.j.max(1.0) as usize).max(1);
        let mut angles = vec![0.0; n];
        self.angles(order, m, t, &mut angles);
        let mut shapes = vec![0.0; 2 * n * modes];
        mode_shapes(&angles, modes, &mut shapes);
        self.member_rows_with(order, m, t, &shapes[2 * n * (modes - 1)..], out);
    }
    /// [`Coupled::member_rows`] given mode `m.j`'s shapes, `shapes[2 i] = sin(j a_i)`,
    /// `shapes[2 i + 1] = cos(j a_i)` ([`SystemPlan::n_shapes`] values, [`mode_shapes`]' row
    /// of the mode).
    fn member_rows_with(
        &self,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        shapes: &[f64],
        out: &mut [f64],
    );
    /// The angles `a_i` of the mode shapes at time `t` ([`SystemPlan::n_angles`] values, the
    /// same for every order). `m.j` is not read.
    fn angles(&self, order: Order, m: &ModeContext<'_>, t: f64, out: &mut [f64]);
    /// The number of time-free values [`Coupled::member_cache`] computes for `order` (the
    /// default: none, [`Coupled::member_rows_cached`] is [`Coupled::member_rows_with`]).
    fn member_cache_len(&self, _order: Order) -> usize {
        0
    }
    /// The parts of mode `m.j`'s member rows that do not depend on `t` (`omega_j`, `2 zeta
    /// omega_j`, the displacement's `sin(j pi x / L)`, ...) for `order`:
    /// [`Coupled::member_cache_len`] values into `cache`, computed once per mode and run.
    fn member_cache(&self, _order: Order, _m: &ModeContext<'_>, _cache: &mut [f64]) {}
    /// [`Coupled::member_rows_with`] reading the time-free parts from `cache`, filled by
    /// [`Coupled::member_cache`] for the same `order` and mode context: the same values, bit
    /// for bit (generated code: the same floating-point operations, the time-free ones done
    /// once). The entries that are identically zero need not be written: `out` must hold
    /// zeros there already (the integrator's buffers are zeroed when sized, and every call
    /// writes the same entries).
    fn member_rows_cached(
        &self,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        _cache: &[f64],
        shapes: &[f64],
        out: &mut [f64],
    ) {
        self.member_rows_with(order, m, t, shapes, out);
    }
    /// [`Coupled::member_rows_cached`] of `modes` modes at once, the first `m`'s and each next
    /// one's number `m.j` one more (`+ 1.0`): mode `i`'s (0-based) time-free parts at
    /// `cache[i * len..(i + 1) * len]` (`len = cache.len() / modes`), its mode shapes at
    /// `shapes[i * 2 n_angles..]` ([`mode_shapes`]' layout; empty without angles), its rows at
    /// `out[i * n..(i + 1) * n]` (`n = out.len() / modes`): the same values, bit for bit (the
    /// generated kernels run one loop, without a call through the trait per mode).
    #[allow(clippy::too_many_arguments)]
    fn member_rows_cached_modes(
        &self,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        modes: usize,
        cache: &[f64],
        shapes: &[f64],
        out: &mut [f64],
    ) {
        member_rows_mode_by_mode(self, order, m, t, modes, cache, shapes, out);
    }
    /// For each road argument `a`: `u_a` (slot `2a`) and `du_a/dt` (slot `2a + 1`) at time `t`.
    fn road_args(&self, order: Order, m: &ModeContext<'_>, t: f64, out: &mut [f64]);
}

/// [`Coupled::member_rows_cached_modes`] by one [`Coupled::member_rows_cached`] call per mode
/// (the trait's default, and the fallback of an implementation whose own form does not apply).
#[allow(clippy::too_many_arguments)]
pub fn member_rows_mode_by_mode<C: Coupled + ?Sized>(
    sys: &C,
    order: Order,
    m: &ModeContext<'_>,
    t: f64,
    modes: usize,
    cache: &[f64],
    shapes: &[f64],
    out: &mut [f64],
) {
    if modes == 0 {
        return;
    }
    let (len, n) = (cache.len() / modes, out.len() / modes);
    let ns = 2 * sys.system().n_angles;
    let mut mj = *m;
    for i in 0..modes {
        let sh = shapes.get(i * ns..(i + 1) * ns).unwrap_or(&[]);
        let o = &mut out[i * n..(i + 1) * n];
        sys.member_rows_cached(order, &mj, t, &cache[i * len..(i + 1) * len], sh, o);
        mj.j += 1.0;
    }
}
