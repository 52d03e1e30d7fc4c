//! A test double of the lowering: the quarter car of `model/quarter_car.vbi` as a hand-written
//! [`Coupled`], its rows written once, generically, and their parameter derivatives taken by
//! `num_dual` (`f64` for the value, `DualSVec64` for the gradient, `Dual2SVec64` for the
//! Hessian): no hand derivative.
//!
//! Columns: own `[q, q']`, globals `[ys, ys', yu, yu']`, sums `[sum phi q, sum (phi q' + v dphi
//! q), sum sin(j pi x / L) q]`, roads `[r(v t), rdot(v t)]`, constant. Responses `[W, F_c]`.

use std::borrow::Cow;

use num_dual::{Dual2SVec64, DualNum, DualSVec64};

use crate::lower::plan::{ModeContext, Order};
use crate::lower::system::{Coupled, Rate, RoadInput, RoadKind, StateMeta, SystemPlan};

/// Parameters, in the model file's order.
pub(super) const NP: usize = 12;
/// Their names.
pub(super) const NAMES: [&str; NP] = [
    "L", "I", "zeta", "E", "rho", "m_s", "m_u", "k_s", "c_s", "k_t", "C_t", "v",
];
/// The model file's means (the paper's Tables 1 and 2).
pub(super) const PAPER: [f64; NP] = [
    40.0, 0.15, 0.05, 3.2e10, 5200.0, 1600.0, 160.0, 1.8e7, 960.0, 7.2e7, 960.0, 5.0,
];
const G: f64 = 9.81;
const NCOL: usize = 12;

/// The quarter car (see the module docs).
pub(super) struct QuarterCar {
    plan: SystemPlan,
}

fn meta(name: &'static str, unit: &'static str) -> StateMeta {
    StateMeta {
        name: Cow::Borrowed(name),
        unit: Cow::Borrowed(unit),
    }
}

impl QuarterCar {
    pub(super) fn new() -> Self {
        QuarterCar {
            plan: SystemPlan {
                globals: Cow::Owned(vec![
                    meta("ys", "m"),
                    meta("ys'", "m/s"),
                    meta("yu", "m"),
                    meta("yu'", "m/s"),
                ]),
                global_rates: Cow::Owned(vec![
                    Rate::Next,
                    Rate::Equation(0),
                    Rate::Next,
                    Rate::Equation(1),
                ]),
                members: Cow::Owned(vec![meta("q[j]", "m"), meta("q[j]'", "m/s")]),
                member_rates: Cow::Owned(vec![Rate::Next, Rate::Equation(0)]),
                n_global_eqs: 2,
                n_member_eqs: 1,
                n_sums: 3,
                roads: Cow::Owned(vec![
                    RoadInput {
                        kind: RoadKind::Elevation,
                        arg: 0,
                    },
                    RoadInput {
                        kind: RoadKind::Rate,
                        arg: 0,
                    },
                ]),
                n_road_args: 1,
                switch_params: std::borrow::Cow::Borrowed(&[]),
                late_sums: std::borrow::Cow::Borrowed(&[]),
                // its mode shapes computed directly, in its member rows
                n_angles: 0,
                // its zeros not known: every entry may be nonzero
                member_nonzero: Cow::Borrowed(&[]),
                responses: Cow::Owned(vec![Cow::Borrowed("W"), Cow::Borrowed("F_c")]),
            },
        }
    }
}

// column indices
const Q: usize = 0;
const QD: usize = 1;
const YS: usize = 2;
const YSD: usize = 3;
const YU: usize = 4;
const YUD: usize = 5;
const S0: usize = 6;
const S1: usize = 7;
const S2: usize = 8;
const R: usize = 9;
const RD: usize = 10;
const ONE: usize = 11;

/// `within(v t, 0, L)`: 1 while the wheel is on the span.
fn on<D: DualNum<Primitive = f64> + Copy>(p: &[D], t: f64) -> f64 {
    let vt = p[11].re() * t;
    if (0.0..=p[0].re()).contains(&vt) {
        1.0
    } else {
        0.0
    }
}

/// The global rows (ys'', yu'', W, F_c) over the columns.
fn global_rows<D: DualNum<Primitive = f64> + Copy>(p: &[D], t: f64, out: &mut [D]) {
    let (m_s, m_u, k_s, c_s, k_t, c_t) = (p[5], p[6], p[7], p[8], p[9], p[10]);
    out.iter_mut().for_each(|o| *o = D::from(0.0));
    let mut set = |r: usize, c: usize, v: D| out[r * NCOL + c] = v;
    // ys'' = -(k_s (ys - yu) + c_s (ys' - yu')) / m_s
    set(0, YS, -k_s / m_s);
    set(0, YSD, -c_s / m_s);
    set(0, YU, k_s / m_s);
    set(0, YUD, c_s / m_s);
    // yu'' = (F_s + F_t) / m_u, F_t = k_t (S0 + r - yu) + C_t (S1 + rdot - yu')
    set(1, YS, k_s / m_u);
    set(1, YSD, c_s / m_u);
    set(1, YU, -(k_s + k_t) / m_u);
    set(1, YUD, -(c_s + c_t) / m_u);
    set(1, S0, k_t / m_u);
    set(1, S1, c_t / m_u);
    set(1, R, k_t / m_u);
    set(1, RD, c_t / m_u);
    // W = S2
    set(2, S2, D::from(1.0));
    // F_c = on ((m_s + m_u) g + F_t)
    let o = on(p, t);
    set(3, ONE, (m_s + m_u) * (G * o));
    set(3, YU, -k_t * o);
    set(3, YUD, -c_t * o);
    set(3, S0, k_t * o);
    set(3, S1, c_t * o);
    set(3, R, k_t * o);
    set(3, RD, c_t * o);
}

/// Mode `j`'s rows (q'', then the summands) over the columns.
fn member_rows<D: DualNum<Primitive = f64> + Copy>(p: &[D], x: f64, t: f64, j: f64, out: &mut [D]) {
    let (l, i, zeta, e, rho) = (p[0], p[1], p[2], p[3], p[4]);
    let (m_s, m_u, k_t, c_t, v) = (p[5], p[6], p[9], p[10], p[11]);
    out.iter_mut().for_each(|o| *o = D::from(0.0));
    let pi = std::f64::consts::PI;
    let omega = (l.recip() * (j * pi)).powi(2) * (e * i / rho).sqrt();
    let o = on(p, t);
    let arg = v * t * (j * pi) / l;
    let phi = arg.sin() * o;
    let dphi = l.recip() * (j * pi) * arg.cos() * o;
    let kappa = -(phi * 2.0) / (rho * l);
    let mut set = |r: usize, c: usize, val: D| out[r * NCOL + c] = val;
    // q'' = -2 zeta omega q' - omega^2 q + kappa ((m_s + m_u) g + F_t)
    set(0, Q, -omega * omega);
    set(0, QD, -zeta * omega * 2.0);
    set(0, S0, kappa * k_t);
    set(0, S1, kappa * c_t);
    set(0, R, kappa * k_t);
    set(0, RD, kappa * c_t);
    set(0, YU, -kappa * k_t);
    set(0, YUD, -kappa * c_t);
    set(0, ONE, kappa * (m_s + m_u) * G);
    // summands
    set(1, Q, phi);
    set(2, Q, v * dphi);
    set(2, QD, phi);
    set(3, Q, (l.recip() * (j * pi * x)).sin());
}

/// `u = v t`, `du/dt = v`.
fn road_args<D: DualNum<Primitive = f64> + Copy>(p: &[D], t: f64, out: &mut [D]) {
    out[0] = p[11] * t;
    out[1] = p[11];
}

/// A number type whose derivatives with respect to the parameters are written derivative-major.
trait Seed: DualNum<Primitive = f64> + Copy {
    fn seed(v: f64, i: usize) -> Self;
    /// Writes entry `[value, grad, hess lower]` of this slot at `out[d * n_slots + slot]`.
    fn write(&self, n_slots: usize, slot: usize, out: &mut [f64]);
}

impl Seed for f64 {
    fn seed(v: f64, _: usize) -> Self {
        v
    }
    fn write(&self, _: usize, slot: usize, out: &mut [f64]) {
        out[slot] = *self;
    }
}

impl Seed for DualSVec64<NP> {
    fn seed(v: f64, i: usize) -> Self {
        DualSVec64::from_re(v).derivative(i)
    }
    fn write(&self, n_slots: usize, slot: usize, out: &mut [f64]) {
        out[slot] = self.re;
        for i in 0..NP {
            out[(1 + i) * n_slots + slot] = self.eps.0.map_or(0.0, |g| g[i]);
        }
    }
}

impl Seed for Dual2SVec64<NP> {
    fn seed(v: f64, i: usize) -> Self {
        Dual2SVec64::from_re(v).derivative(i)
    }
    fn write(&self, n_slots: usize, slot: usize, out: &mut [f64]) {
        out[slot] = self.re;
        for i in 0..NP {
            out[(1 + i) * n_slots + slot] = self.v1.0.map_or(0.0, |g| g[i]);
        }
        for i in 0..NP {
            for k in 0..=i {
                let h = 1 + NP + crate::symbolic::build::hess_index(i, k);
                out[h * n_slots + slot] = self.v2.0.map_or(0.0, |m| m[(i, k)]);
            }
        }
    }
}

/// Evaluates `f` on seeded parameters and writes `n_slots` slots derivative-major.
fn fill<D: Seed>(p: &[f64], n_slots: usize, out: &mut [f64], f: impl Fn(&[D], &mut [D])) {
    let mut ps = [D::from(0.0); NP];
    for (i, (s, &v)) in ps.iter_mut().zip(p).enumerate() {
        *s = D::seed(v, i);
    }
    let mut vals = [D::from(0.0); 4 * NCOL];
    f(&ps, &mut vals[..n_slots]);
    for (slot, v) in vals[..n_slots].iter().enumerate() {
        v.write(n_slots, slot, out);
    }
}

impl Coupled for QuarterCar {
    fn system(&self) -> &SystemPlan {
        &self.plan
    }

    fn global_rows(&self, order: Order, m: &ModeContext<'_>, t: f64, out: &mut [f64]) {
        let n = self.plan.n_global_rows() * NCOL;
        match order {
            Order::Value => fill::<f64>(m.p, n, out, |p, o| global_rows(p, t, o)),
            Order::Gradient => fill::<DualSVec64<NP>>(m.p, n, out, |p, o| global_rows(p, t, o)),
            Order::Hessian => fill::<Dual2SVec64<NP>>(m.p, n, out, |p, o| global_rows(p, t, o)),
        }
    }

    fn member_rows_with(
        &self,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        _shapes: &[f64],
        out: &mut [f64],
    ) {
        let n = self.plan.n_member_rows() * NCOL;
        let (x, j) = (m.x, m.j);
        match order {
            Order::Value => fill::<f64>(m.p, n, out, |p, o| member_rows(p, x, t, j, o)),
            Order::Gradient => {
                fill::<DualSVec64<NP>>(m.p, n, out, |p, o| member_rows(p, x, t, j, o))
            }
            Order::Hessian => {
                fill::<Dual2SVec64<NP>>(m.p, n, out, |p, o| member_rows(p, x, t, j, o))
            }
        }
    }

    fn angles(&self, _order: Order, _m: &ModeContext<'_>, _t: f64, _out: &mut [f64]) {}

    fn road_args(&self, order: Order, m: &ModeContext<'_>, t: f64, out: &mut [f64]) {
        match order {
            Order::Value => fill::<f64>(m.p, 2, out, |p, o| road_args(p, t, o)),
            Order::Gradient => fill::<DualSVec64<NP>>(m.p, 2, out, |p, o| road_args(p, t, o)),
            Order::Hessian => fill::<Dual2SVec64<NP>>(m.p, 2, out, |p, o| road_args(p, t, o)),
        }
    }
}
