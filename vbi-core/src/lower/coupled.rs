//! Lowering of a coupled model (states and equations of motion) to the rows of its
//! [`SystemPlan`]: every equation, response and mode-sum summand written as an affine function of
//! the columns `[own member states | globals | sums | road inputs | 1]`, each coefficient with
//! its derivatives with respect to the parameters.
//!
//! 1. Each distinct mode sum `sum(j, s)` of an equation or a response becomes a *sum column*; its
//!    summand `s` (over the summed member's own states) is a member row. A sum whose summand
//!    holds sums is *late* ([`SystemPlan::late_sums`]): its summand reads their columns, and no
//!    equation may read it (it is summed at the output times only).
//! 2. Each distinct road call `r(u)` / `rdot(u)` becomes a *road input* column; the distinct
//!    arguments `u` are the road arguments, with `du/dt` the symbolic derivative in `t`
//!    ([`Coupled::road_args`](super::system::Coupled::road_args)).
//! 3. With every column a symbol, a row `e` must be affine in them: the coefficient of column
//!    `c` is `∂e/∂c` (the symbolic partial derivative), which must not depend on any column, and
//!    the constant column is `e` with every column set to 0.
//! 4. Every coefficient is differentiated with respect to every parameter (gradient, then the
//!    Hessian's lower triangle in [`hess_index`](crate::symbolic::build::hess_index) order), so
//!    each function's roots are in the derivative-major output layout `out[d * n_slots + slot]`.
//!
//! Rates: a state's lower derivatives are kinematic ([`Rate::Next`]); its highest one is an
//! equation row, equations in file order (globals and members separately).

use std::borrow::Cow;
use std::collections::HashMap;

use super::plan::Order;
use super::system::{Rate, RoadInput, RoadKind, StateMeta, SystemPlan};
use super::LowerError;
use crate::symbolic::build::ModelIr;
use crate::symbolic::diff::Differ;
use crate::symbolic::graph::{Func, Graph, Node, NodeId, SymId, SymKind};
use crate::syntax::ast::Span;

/// One of the three coefficient functions of a coupled model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SystemFn {
    /// [`Coupled::global_rows`](super::system::Coupled::global_rows): the global equations,
    /// then the responses.
    GlobalRows,
    /// [`Coupled::member_rows`](super::system::Coupled::member_rows): the member equations,
    /// then the summands.
    MemberRows,
    /// [`Coupled::road_args`](super::system::Coupled::road_args): `u_a` and `du_a/dt`.
    RoadArgs,
    /// [`Coupled::angles`](super::system::Coupled::angles): the mode shapes' angles `a_i`
    /// (values only, for every order).
    Angles,
}

impl SystemFn {
    /// Every function, in the order of the [`Coupled`](super::system::Coupled) trait.
    pub const ALL: [SystemFn; 4] = [
        SystemFn::GlobalRows,
        SystemFn::MemberRows,
        SystemFn::RoadArgs,
        SystemFn::Angles,
    ];
}

/// A coupled model lowered to the rows of its [`SystemPlan`].
#[derive(Clone, Debug)]
pub struct LoweredSystem {
    /// The static structure.
    pub plan: SystemPlan,
    /// The number of parameters (derivatives are taken with respect to each).
    pub n_params: usize,
    /// Per function ([`SystemFn`] order): the roots of the Hessian order in output layout
    /// (`out[d * n_slots + slot]`); those of a lower order are a prefix ([`LoweredSystem::roots`]).
    /// The member rows' read the mode shapes `sin(j a_i)`, `cos(j a_i)` as the symbols
    /// [`LoweredSystem::shapes`]; [`SystemFn::Angles`] has the angles' values only.
    pub roots: [Vec<NodeId>; 4],
    /// The symbols the member rows' roots read the mode shapes by, `[sin(j a_0), cos(j a_0),
    /// sin(j a_1), ...]`: `SymKind::IntegralValue(k)` for shape `k` (a coupled model has no
    /// integrals; code generation and the run-time compiler read them as `ints[k]`, the mode's
    /// row of [`mode_shapes`](super::system::mode_shapes)).
    pub shapes: Vec<SymId>,
    /// The global rows with the sums and road inputs as column symbols, one node per row.
    pub global_exprs: Vec<NodeId>,
    /// The member rows (equations, then summands) with column symbols, one node per row.
    pub member_exprs: Vec<NodeId>,
    /// The column symbols, in column order (own member states, globals, sums, road inputs).
    pub columns: Vec<SymId>,
    /// The mode sums of the model, in column order (the nodes of the built model).
    pub sums: Vec<NodeId>,
    /// The road arguments `u_a`, in index order.
    pub road_args: Vec<NodeId>,
}

impl LoweredSystem {
    /// The slots of one function's output: `rows * n_cols`, or `2 * n_road_args`.
    pub fn n_slots(&self, f: SystemFn) -> usize {
        let p = &self.plan;
        match f {
            SystemFn::GlobalRows => p.n_global_rows() * p.n_cols(),
            SystemFn::MemberRows => p.n_member_rows() * p.n_cols(),
            SystemFn::RoadArgs => 2 * p.n_road_args,
            SystemFn::Angles => p.n_angles,
        }
    }

    /// The roots `f` fills for `order`, in output layout: `order.n_outputs(n_params)` blocks of
    /// [`n_slots`](LoweredSystem::n_slots).
    pub fn roots(&self, f: SystemFn, order: Order) -> &[NodeId] {
        let n = order.n_outputs(self.n_params) * self.n_slots(f);
        let all = &self.roots[f as usize];
        &all[..n.min(all.len())]
    }
}

/// A lowering error with the place of the statement it is about.
#[derive(Clone, Debug, PartialEq)]
pub struct RowError {
    /// The statement (equation or response) the row comes from.
    pub span: Span,
    /// What is wrong.
    pub error: LowerError,
}

/// One row before it is split into columns.
struct Row {
    label: String,
    span: Span,
    node: NodeId,
}

struct Cx<'a> {
    g: &'a mut Graph,
    d: Differ,
    j: SymId,
    t: SymId,
}

impl Cx<'_> {
    fn text(&self, n: NodeId) -> String {
        crate::symbolic::print::text(self.g, n)
    }

    fn is_state_or_column(&self, s: SymId) -> bool {
        matches!(
            self.g.symbol(s).kind,
            SymKind::State { .. } | SymKind::Column(_)
        )
    }
}

/// The smallest subexpression of `e` that is not affine in `cols` (for messages).
fn nonlinear(g: &Graph, e: NodeId, cols: &[SymId]) -> Option<NodeId> {
    if !g.depends_on_any(e, cols) {
        return None;
    }
    match g.node(e) {
        Node::Sym(_) => None,
        Node::Add(xs) => xs.iter().find_map(|&x| nonlinear(g, x, cols)),
        Node::Mul(xs) => {
            if let Some(n) = xs.iter().find_map(|&x| nonlinear(g, x, cols)) {
                return Some(n);
            }
            let dep = xs.iter().filter(|&&x| g.depends_on_any(x, cols)).count();
            (dep > 1).then_some(e)
        }
        _ => Some(e),
    }
}

/// `name/s^level` for a state's unit (empty stays empty).
fn unit_at(unit: &str, level: usize) -> String {
    match (unit.is_empty(), level) {
        (true, _) | (_, 0) => unit.to_string(),
        (false, 1) => format!("{unit}/s"),
        (false, k) => format!("{unit}/s^{k}"),
    }
}

/// Lowers a built coupled model ([`ModelIr::is_coupled`]).
pub fn lower_system(ir: &mut ModelIr) -> Result<LoweredSystem, RowError> {
    let n_params = ir.params.len();
    let params: Vec<SymId> = ir.params.iter().map(|p| p.sym).collect();
    let index = ir.graph.symbol(ir.j).name.clone();
    let mut cx = Cx {
        g: &mut ir.graph,
        d: Differ::new(),
        j: ir.j,
        t: ir.t,
    };

    // states: globals (scalar) and one member's (a family's), declaration order, every level
    let mut globals = Vec::new();
    let mut members = Vec::new();
    let (mut global_meta, mut member_meta) = (Vec::new(), Vec::new());
    for st in &ir.states {
        let unit = st.unit.clone().unwrap_or_default();
        for (level, &s) in st.syms.iter().enumerate() {
            let meta = StateMeta {
                name: st.label(level).into(),
                unit: unit_at(&unit, level).into(),
            };
            if st.index.is_some() {
                members.push(s);
                member_meta.push(meta);
            } else {
                globals.push(s);
                global_meta.push(meta);
            }
        }
    }
    // rates and equation rows, file order of the equations
    let mut global_rates = vec![Rate::Next; globals.len()];
    let mut member_rates = vec![Rate::Next; members.len()];
    let mut in_file_order: Vec<(bool, Row)> = Vec::new();
    let (mut n_global_eqs, mut n_member_eqs) = (0, 0);
    for eq in &ir.equations {
        let st = &ir.states[eq.state];
        let Some(&top) = st.syms.last() else {
            continue;
        };
        let member = st.index.is_some();
        let (list, rates, count) = if member {
            (&members, &mut member_rates, &mut n_member_eqs)
        } else {
            (&globals, &mut global_rates, &mut n_global_eqs)
        };
        if let Some(k) = list.iter().position(|&s| s == top) {
            rates[k] = Rate::Equation(*count as u32);
        }
        *count += 1;
        let label = format!("the equation of {}", st.label(st.syms.len()));
        in_file_order.push((
            member,
            Row {
                label,
                span: eq.span,
                node: eq.rhs,
            },
        ));
    }
    for r in &ir.responses {
        let label = format!("the response {}", r.name);
        in_file_order.push((
            false,
            Row {
                label,
                span: r.span,
                node: r.node,
            },
        ));
    }
    let global_rows: Vec<&Row> = in_file_order
        .iter()
        .filter(|(m, _)| !m)
        .map(|(_, r)| r)
        .collect();
    let member_rows: Vec<&Row> = in_file_order
        .iter()
        .filter(|(m, _)| *m)
        .map(|(_, r)| r)
        .collect();

    // sums and road inputs, in order of first appearance (equations in file order, then
    // responses)
    let mut sums: Vec<(NodeId, Span)> = Vec::new();
    // per sum: `Some((its index, a sum inside its summand))` if it is late
    let mut late: Vec<Option<(usize, NodeId)>> = Vec::new();
    let mut roads: Vec<(RoadKind, NodeId, NodeId)> = Vec::new();
    let mut road_args: Vec<NodeId> = Vec::new();
    for (_, row) in &in_file_order {
        for n in cx.g.topo(&[row.node]) {
            match cx.g.node(n).clone() {
                Node::Sum { index, body } => {
                    if index != cx.j {
                        return Err(RowError {
                            span: row.span,
                            error: LowerError::NestedSum {
                                row: row.label.clone(),
                                expr: cx.text(n),
                            },
                        });
                    }
                    if !sums.iter().any(|&(s, _)| s == n) {
                        // a sum inside the summand (its own, post-order, comes first) makes
                        // this one late
                        let inner =
                            cx.g.topo(&[body])
                                .into_iter()
                                .find(|&m| matches!(cx.g.node(m), Node::Sum { .. }));
                        late.push(inner.map(|m| (sums.len(), m)));
                        sums.push((n, row.span));
                    }
                }
                Node::Func(Func::Road(k), u) => {
                    let kind = match k {
                        0 => RoadKind::Elevation,
                        1 => RoadKind::Rate,
                        _ => {
                            return Err(RowError {
                                span: row.span,
                                error: LowerError::RoadArgument {
                                    row: row.label.clone(),
                                    expr: cx.text(n),
                                },
                            })
                        }
                    };
                    let bad = cx.g.free(u).iter().any(|&s| {
                        s == cx.j
                            || cx.is_state_or_column(s)
                            || matches!(cx.g.symbol(s).kind, SymKind::Bound)
                    });
                    if bad {
                        return Err(RowError {
                            span: row.span,
                            error: LowerError::RoadArgument {
                                row: row.label.clone(),
                                expr: cx.text(n),
                            },
                        });
                    }
                    if !road_args.contains(&u) {
                        road_args.push(u);
                    }
                    if !roads.iter().any(|&(_, m, _)| m == n) {
                        roads.push((kind, n, u));
                    }
                }
                _ => {}
            }
        }
    }

    // column symbols: sums and road inputs named by what they stand for
    let mut map: HashMap<NodeId, NodeId> = HashMap::new();
    let mut sum_cols = Vec::new();
    let n_state_cols = members.len() + globals.len();
    for (k, &(n, _)) in sums.iter().enumerate() {
        let name = cx.text(n);
        let s = cx.g.add_symbol(name, SymKind::Column(n_state_cols + k));
        sum_cols.push(s);
        let sn = cx.g.sym(s);
        map.insert(n, sn);
    }
    let mut road_cols = Vec::new();
    let mut road_inputs = Vec::new();
    for (k, &(kind, n, u)) in roads.iter().enumerate() {
        let u_text = cx.text(u);
        let name = match kind {
            RoadKind::Elevation => format!("r({u_text})"),
            RoadKind::Rate => format!("rdot({u_text})"),
        };
        let s =
            cx.g.add_symbol(name, SymKind::Column(n_state_cols + sums.len() + k));
        road_cols.push(s);
        let sn = cx.g.sym(s);
        let by = match kind {
            RoadKind::Elevation => sn,
            // the model's rdot(u) is r'(u) * du/dt: r'(u) stands for rdot(u) / (du/dt)
            RoadKind::Rate => {
                let du = cx.d.diff(cx.g, u, cx.t);
                cx.g.div(sn, du)
            }
        };
        map.insert(n, by);
        let arg = road_args.iter().position(|&a| a == u).unwrap_or(0) as u32;
        road_inputs.push(RoadInput { kind, arg });
    }
    let mut columns: Vec<SymId> = members.clone();
    columns.extend_from_slice(&globals);
    columns.extend_from_slice(&sum_cols);
    columns.extend_from_slice(&road_cols);

    // the rows over the columns
    let mut memo = HashMap::new();
    let mut global_exprs = Vec::new();
    for row in global_rows.iter().copied() {
        let e = super::replace(cx.g, row.node, &map, &mut memo);
        if let Some(&s) = members.iter().find(|&&s| cx.g.depends_on(e, s)) {
            return Err(RowError {
                span: row.span,
                error: LowerError::MemberOutsideSum {
                    row: row.label.clone(),
                    state: cx.g.symbol(s).name.clone(),
                    index: index.clone(),
                },
            });
        }
        if cx.g.depends_on(e, cx.j) {
            return Err(RowError {
                span: row.span,
                error: LowerError::IndexOutsideSum {
                    row: row.label.clone(),
                    index: index.clone(),
                    expr: cx.text(e),
                },
            });
        }
        global_exprs.push(e);
    }
    let mut member_exprs = Vec::new();
    let mut member_spans = Vec::new();
    for row in member_rows.iter().copied() {
        member_exprs.push(super::replace(cx.g, row.node, &map, &mut memo));
        member_spans.push((row.label.clone(), row.span));
    }
    for &(n, span) in &sums {
        let Node::Sum { body, .. } = *cx.g.node(n) else {
            continue;
        };
        member_exprs.push(super::replace(cx.g, body, &map, &mut memo));
        member_spans.push((format!("the summand of {}", cx.text(n)), span));
    }
    // a late sum is summed at the output times only: no equation may read it
    let late: Vec<(usize, NodeId)> = late.into_iter().flatten().collect();
    let equations = global_exprs[..n_global_eqs]
        .iter()
        .zip(&global_rows)
        .chain(member_exprs[..n_member_eqs].iter().zip(&member_rows));
    for (&e, row) in equations {
        if let Some(&(m, inner)) = late.iter().find(|&&(m, _)| cx.g.depends_on(e, sum_cols[m])) {
            return Err(RowError {
                span: row.span,
                error: LowerError::NestedSum {
                    row: row.label.clone(),
                    expr: format!("{} inside {}", cx.text(inner), cx.text(sums[m].0)),
                },
            });
        }
    }
    let global_spans: Vec<(String, Span)> = global_rows
        .iter()
        .map(|r| (r.label.clone(), r.span))
        .collect();

    // coefficients: the partial derivative per column, the row at 0 for the constant column
    let mut values = [Vec::new(), Vec::new(), Vec::new()];
    for (f, exprs, spans) in [
        (0, &global_exprs, &global_spans),
        (1, &member_exprs, &member_spans),
    ] {
        for (&e, (label, span)) in exprs.iter().zip(spans.iter()) {
            let mut konst = e;
            for &c in &columns {
                let coef = cx.d.diff(cx.g, e, c);
                if cx.g.depends_on_any(coef, &columns) {
                    let bad = nonlinear(cx.g, e, &columns).unwrap_or(e);
                    return Err(RowError {
                        span: *span,
                        error: LowerError::NotLinear {
                            row: label.clone(),
                            expr: cx.text(bad),
                        },
                    });
                }
                values[f].push(coef);
                let zero = cx.g.zero();
                konst = cx.d.subst(cx.g, konst, c, zero);
            }
            values[f].push(konst);
        }
    }
    for &u in &road_args {
        let du = cx.d.diff(cx.g, u, cx.t);
        values[2].push(u);
        values[2].push(du);
    }

    // the parameters the switches read
    let mut switch_params: Vec<u32> = vec![];
    for n in cx.g.topo(&values.concat()) {
        if let Some((u, lo, hi)) = cx.g.as_within(n) {
            for part in [u, lo, hi] {
                for s in cx.g.free(part) {
                    if let Some(i) = params.iter().position(|p| p == s) {
                        switch_params.push(i as u32);
                    }
                }
            }
        }
    }
    switch_params.sort_unstable();
    switch_params.dedup();

    // the member rows' value coefficients that are identically zero (their derivatives are
    // too): the fixed-shape step leaves their products out
    let member_nonzero: Vec<bool> = values[1]
        .iter()
        .map(|&n| cx.g.as_const(n) != Some(0.0))
        .collect();

    // derivatives with respect to the parameters, derivative-major
    let roots = values.map(|v| {
        let mut all = v.clone();
        let grads: Vec<Vec<NodeId>> = params
            .iter()
            .map(|&p| v.iter().map(|&n| cx.d.diff(cx.g, n, p)).collect())
            .collect();
        for gr in &grads {
            all.extend_from_slice(gr);
        }
        for (a, ga) in grads.iter().enumerate() {
            for &pb in &params[..=a] {
                for &n in ga {
                    let h = cx.d.diff(cx.g, n, pb);
                    all.push(h);
                }
            }
        }
        all
    });
    let [global_roots, member_roots, road_roots] = roots;
    let (angles, shapes, member_roots) = mode_shape_inputs(cx.g, cx.j, cx.t, &index, &member_roots);
    let roots = [global_roots, member_roots, road_roots, angles];

    let plan = SystemPlan {
        n_angles: shapes.len() / 2,
        member_nonzero: member_nonzero.into(),
        switch_params: switch_params.into(),
        late_sums: late
            .iter()
            .map(|&(m, _)| m as u32)
            .collect::<Vec<_>>()
            .into(),
        globals: global_meta.into(),
        global_rates: global_rates.into(),
        members: member_meta.into(),
        member_rates: member_rates.into(),
        n_global_eqs,
        n_member_eqs,
        n_sums: sums.len(),
        roads: road_inputs.into(),
        n_road_args: road_args.len(),
        responses: ir
            .responses
            .iter()
            .map(|r| Cow::Owned(r.name.clone()))
            .collect::<Vec<_>>()
            .into(),
    };
    Ok(LoweredSystem {
        plan,
        n_params,
        roots,
        global_exprs,
        member_exprs,
        columns,
        sums: sums.iter().map(|&(n, _)| n).collect(),
        road_args,
        shapes,
    })
}

/// The mode shapes of the member rows' `roots` made inputs: every `sin(j a)` and `cos(j a)`
/// whose argument is a product of `j` (to the first power) and factors `a` free of `j`, `a`
/// reading `t` (the time-free ones are computed once per mode anyway), is replaced by a
/// symbol, so that the integrator computes them for all modes at once by angle addition
/// ([`mode_shapes`](super::system::mode_shapes)) instead of one `sin_cos` per mode. Returns
/// the distinct angles `a_i` (first use order), the symbols (`sin(j a_i)`, `cos(j a_i)` for
/// each: `SymKind::IntegralValue(2 i)`, `(2 i + 1)`) and the roots with them.
fn mode_shape_inputs(
    g: &mut Graph,
    j: SymId,
    t: SymId,
    index: &str,
    roots: &[NodeId],
) -> (Vec<NodeId>, Vec<SymId>, Vec<NodeId>) {
    let jn = g.sym(j);
    let (mut angles, mut syms) = (Vec::new(), Vec::new());
    let mut map = HashMap::new();
    for n in g.topo(roots) {
        let Node::Func(f @ (Func::Sin | Func::Cos), arg) = *g.node(n) else {
            continue;
        };
        if !g.depends_on(arg, t) {
            continue;
        }
        let Node::Mul(xs) = g.node(arg).clone() else {
            continue;
        };
        let rest: Vec<NodeId> = xs.iter().copied().filter(|&x| x != jn).collect();
        if rest.len() + 1 != xs.len() || rest.iter().any(|&x| g.depends_on(x, j)) {
            continue;
        }
        let a = g.mul(&rest);
        let i = match angles.iter().position(|&b| b == a) {
            Some(i) => i,
            None => {
                let text = crate::symbolic::print::text(g, a);
                let k = syms.len();
                syms.push(
                    g.add_symbol(format!("sin({index}*({text}))"), SymKind::IntegralValue(k)),
                );
                syms.push(g.add_symbol(
                    format!("cos({index}*({text}))"),
                    SymKind::IntegralValue(k + 1),
                ));
                angles.push(a);
                angles.len() - 1
            }
        };
        let s = syms[2 * i + usize::from(f == Func::Cos)];
        let sn = g.sym(s);
        map.insert(n, sn);
    }
    if angles.is_empty() {
        return (angles, syms, roots.to_vec());
    }
    let mut memo = HashMap::new();
    let roots = roots
        .iter()
        .map(|&r| super::replace(g, r, &map, &mut memo))
        .collect();
    (angles, syms, roots)
}

#[cfg(test)]
mod tests {
    use super::SystemFn;
    use crate::interp::engine::Engine;
    use crate::lower::plan::{Kernels, ModeContext, Order};
    use crate::lower::system::{Coupled, Rate, RoadInput, RoadKind};
    use crate::symbolic::build::hess_index;

    fn quarter_car() -> Engine {
        Engine::from_source(
            include_str!("../../../model/quarter_car.vbi"),
            "quarter_car.vbi",
        )
        .expect("the quarter car lowers")
    }

    fn sprung_mass() -> Engine {
        Engine::from_source(
            include_str!("../../../model/sprung_mass.vbi"),
            "sprung_mass.vbi",
        )
        .expect("the sprung mass lowers")
    }

    #[test]
    fn the_quarter_car_lowers_to_four_globals_two_member_states_three_sums_and_two_road_inputs() {
        let e = quarter_car();
        assert!(e.is_coupled());
        let k: &dyn Kernels = &e;
        let c = k.coupled().expect("a coupled model");
        let p = c.system();
        let names =
            |ms: &[crate::StateMeta]| ms.iter().map(|m| m.name.to_string()).collect::<Vec<_>>();
        assert_eq!(names(&p.globals), ["ys", "ys'", "yu", "yu'"]);
        assert_eq!(names(&p.members), ["q[j]", "q[j]'"]);
        assert_eq!(p.globals[1].unit, "m/s");
        assert_eq!(
            p.global_rates.as_ref(),
            [Rate::Next, Rate::Equation(0), Rate::Next, Rate::Equation(1)]
        );
        assert_eq!(p.member_rates.as_ref(), [Rate::Next, Rate::Equation(0)]);
        assert_eq!((p.n_global_eqs, p.n_member_eqs, p.n_sums), (2, 1, 3));
        assert_eq!(
            p.roads.as_ref(),
            [
                RoadInput {
                    kind: RoadKind::Elevation,
                    arg: 0
                },
                RoadInput {
                    kind: RoadKind::Rate,
                    arg: 0
                }
            ]
        );
        assert_eq!(p.n_road_args, 1);
        assert_eq!(p.responses.as_ref(), ["W", "F_c"]);
        assert_eq!(p.n_cols(), 2 + 4 + 3 + 2 + 1);
        let plan = k.plan();
        assert!(plan.integrals.is_empty() && plan.n_coefs == [0; 3] && plan.uses_road);
        assert_eq!(plan.n_params(), 12);
    }

    #[test]
    fn the_sprung_mass_lowers_to_two_globals_and_three_sums() {
        let e = sprung_mass();
        let p = e.coupled().expect("a coupled model").system().clone();
        assert_eq!(p.globals.len(), 2);
        assert_eq!(p.members.len(), 2);
        assert_eq!(
            (p.n_global_eqs, p.n_member_eqs, p.n_sums, p.roads.len()),
            (1, 1, 3, 2)
        );
    }

    #[test]
    fn the_member_row_of_the_quarter_car_has_the_modal_stiffness_and_damping_by_hand() {
        let e = quarter_car();
        let c = e.coupled().expect("coupled");
        let p = c.system();
        let mut params = e.plan().means();
        // a point off the means: every parameter scaled
        for (k, v) in params.iter_mut().enumerate() {
            *v *= 1.0 + 0.01 * k as f64;
        }
        let names: Vec<&str> = e.plan().params.iter().map(|q| q.name.as_ref()).collect();
        let at = |n: &str| params[names.iter().position(|m| *m == n).expect("param")];
        let (l, ei, rho, zeta, v) = (at("L"), at("E") * at("I"), at("rho"), at("zeta"), at("v"));
        let (m_s, m_u, k_t, c_t) = (at("m_s"), at("m_u"), at("k_t"), at("C_t"));
        let (j, t) = (3.0, 2.5);
        let m = ModeContext {
            p: &params,
            x: 0.4 * l,
            j,
            road: None,
        };
        let n_cols = p.n_cols();
        let mut out = vec![0.0; p.n_member_rows() * n_cols];
        c.member_rows(Order::Value, &m, t, &mut out);
        let pi = std::f64::consts::PI;
        let omega = (j * pi / l).powi(2) * (ei / rho).sqrt();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-300);
        assert!(
            close(out[0], -omega * omega),
            "{} vs {}",
            out[0],
            -omega * omega
        );
        assert!(close(out[1], -2.0 * zeta * omega), "{}", out[1]);
        let phi = (j * pi * v * t / l).sin();
        let dphi = (j * pi / l) * (j * pi * v * t / l).cos();
        let [_, globals, sums, roads, one] = p.col_starts();
        // the q equation: -2/(rho L) phi ((m_s + m_u) g + F_t), F_t = k_t (S1 + r - yu) + C_t (S2 + rdot - yu')
        let f = -2.0 / (rho * l) * phi;
        assert!(
            close(out[globals + 2], -f * k_t),
            "yu: {}",
            out[globals + 2]
        );
        assert!(
            close(out[globals + 3], -f * c_t),
            "yu': {}",
            out[globals + 3]
        );
        assert!(close(out[sums], f * k_t), "S1: {}", out[sums]);
        assert!(close(out[sums + 1], f * c_t), "S2: {}", out[sums + 1]);
        assert!(close(out[roads], f * k_t) && close(out[roads + 1], f * c_t));
        assert!(close(out[one], f * (m_s + m_u) * 9.81), "1: {}", out[one]);
        // summands: phi q, phi q' + v dphi q, sin(j pi x / L) q
        let row = |r: usize, col: usize| out[(p.n_member_eqs + r) * n_cols + col];
        assert!(close(row(0, 0), phi) && row(0, 1) == 0.0);
        assert!(close(row(1, 0), v * dphi) && close(row(1, 1), phi));
        assert!(close(row(2, 0), (j * pi * 0.4).sin()));
        // after the wheel left the span every contact term vanishes
        c.member_rows(Order::Value, &m, 1.01 * l / v, &mut out);
        assert_eq!(out[sums], 0.0);
        assert!(close(out[0], -omega * omega));
    }

    /// `f` of the engine at `(p, t)` for `order`, as a vector.
    fn eval(e: &Engine, f: SystemFn, order: Order, p: &[f64], t: f64) -> Vec<f64> {
        let sys = e.lowered_system().expect("coupled");
        let m = ModeContext {
            p,
            x: 12.0,
            j: 2.0,
            road: None,
        };
        let mut out = vec![f64::NAN; order.n_outputs(p.len()) * sys.n_slots(f)];
        match f {
            SystemFn::GlobalRows => e.global_rows(order, &m, t, &mut out),
            SystemFn::MemberRows => e.member_rows(order, &m, t, &mut out),
            SystemFn::RoadArgs => e.road_args(order, &m, t, &mut out),
            SystemFn::Angles => e.angles(order, &m, t, &mut out),
        }
        out
    }

    /// Gradient entries against central differences of the values, Hessian entries against
    /// central differences of the gradient, every slot of every function, scaled by the
    /// parameters (sensitivities `p_a dV/dp_a`); returns the worst relative error.
    fn worst_fd_error(e: &Engine, p: &[f64], t: f64) -> f64 {
        let n = p.len();
        let mut worst: f64 = 0.0;
        // the angles have values only (their derivatives are the member rows')
        for f in [
            SystemFn::GlobalRows,
            SystemFn::MemberRows,
            SystemFn::RoadArgs,
        ] {
            let slots = e.lowered_system().expect("coupled").n_slots(f);
            let full = eval(e, f, Order::Hessian, p, t);
            assert!(
                full.iter().all(|v| v.is_finite()),
                "{f:?}: every entry is finite"
            );
            let value = &full[..slots];
            let grad = |a: usize, s: usize| full[(1 + a) * slots + s];
            let hess = |a: usize, b: usize, s: usize| full[(1 + n + hess_index(a, b)) * slots + s];
            for b in 0..n {
                let h = 1e-5 * p[b].abs();
                let (mut up, mut down) = (p.to_vec(), p.to_vec());
                up[b] += h;
                down[b] -= h;
                let (gu, gd) = (
                    eval(e, f, Order::Gradient, &up, t),
                    eval(e, f, Order::Gradient, &down, t),
                );
                for s in 0..slots {
                    let fd = (gu[s] - gd[s]) / (2.0 * h) * p[b];
                    let scale = value[s].abs().max((grad(b, s) * p[b]).abs()).max(1e-300);
                    worst = worst.max((grad(b, s) * p[b] - fd).abs() / scale);
                    for a in 0..n {
                        let fd = (gu[(1 + a) * slots + s] - gd[(1 + a) * slots + s]) / (2.0 * h)
                            * p[a]
                            * p[b];
                        let exact = hess(a, b, s) * p[a] * p[b];
                        let scale = value[s]
                            .abs()
                            .max((grad(a, s) * p[a]).abs())
                            .max(exact.abs())
                            .max(1e-300);
                        worst = worst.max((exact - fd).abs() / scale);
                    }
                }
            }
        }
        worst
    }

    #[test]
    fn gradients_and_hessians_of_every_coefficient_match_central_differences() {
        for e in [quarter_car(), sprung_mass()] {
            let mut p = e.plan().means();
            for (k, v) in p.iter_mut().enumerate() {
                *v *= 1.0 + 0.03 * ((k * 7 % 5) as f64 - 2.0);
            }
            let worst = worst_fd_error(&e, &p, 1.7);
            eprintln!("{}: worst relative error {worst:e}", e.plan().name);
            assert!(
                worst < 1e-7,
                "{}: worst relative error {worst:e}",
                e.plan().name
            );
        }
    }

    /// A small coupled model that uses every declared name, with the statements `eqs`.
    fn tiny(eqs: &str) -> String {
        format!(
            "model tiny\nparam k = 2 [N/m] cov 0.1\nparam L = 10 [m] cov 0\ninput x [m]\n\
             input t [s]\nindex j\nstate ys [m]\nstate q[j] [m]\n\
             let f = sin(t) * x / L\n{eqs}\n"
        )
    }

    /// The message of the engine's error for `src`.
    fn engine_error(src: &str) -> String {
        match Engine::from_source(src, "tiny.vbi") {
            Ok(_) => panic!("expected an error for\n{src}"),
            Err(e) => e.to_string(),
        }
    }

    /// The lowering's own error for `src`, parsed but not checked (the checker refuses some of
    /// these first: the lowering's checks are the backstop).
    fn lowering_error(src: &str) -> String {
        let model = crate::syntax::parse::parse_file(src, "tiny.vbi").model;
        let mut ir = crate::symbolic::build::build(&model).expect("builds");
        match super::lower_system(&mut ir) {
            Ok(_) => panic!("expected a lowering error for\n{src}"),
            Err(e) => format!("{}:{}: {}", e.span.line, e.span.col, e.error),
        }
    }

    #[test]
    fn an_equation_not_linear_in_the_states_is_refused_naming_the_row_and_the_term() {
        let msg = engine_error(&tiny(
            "equation ys'' = -k*ys^2 + f\nequation q[j]'' = -k*q[j]\n\
             response W = sum(j, q[j])",
        ));
        assert_eq!(
            msg,
            "tiny.vbi:10:1: the equation of ys'': not linear in the states, mode sums and road \
             inputs: `ys^2`"
        );
        let msg = engine_error(&tiny(
            "equation ys'' = -k*ys + f\nequation q[j]'' = -k*q[j]*q[j]'\n\
             response W = sum(j, q[j])",
        ));
        assert!(
            msg.ends_with(
                "the equation of q[j]'': not linear in the states, mode sums and \
             road inputs: `-k*q[j]*q[j]'`"
            ),
            "{msg}"
        );
        let msg = engine_error(&tiny(
            "equation ys'' = -k*ys + f\nequation q[j]'' = -k*q[j]\n\
             response W = sum(j, sin(q[j]))",
        ));
        assert!(
            msg.ends_with(
                "the summand of sum(j, sin(q[j])): not linear in the states, mode \
             sums and road inputs: `sin(q[j])`"
            ),
            "{msg}"
        );
        let msg = engine_error(&tiny(
            "equation ys'' = -k*ys*sum(j, q[j]) + f\nequation q[j]'' = -k*q[j]\n\
             response W = ys",
        ));
        assert!(
            msg.ends_with(
                "not linear in the states, mode sums and road inputs: \
             `-k*ys*sum(j, q[j])`"
            ),
            "{msg}"
        );
    }

    #[test]
    fn a_nested_sum_and_a_member_outside_a_sum_are_refused_by_the_checker_and_the_lowering() {
        let nested = tiny(
            "equation ys'' = -k*ys + f\nequation q[j]'' = -k*q[j] + sum(j, q[j]*sum(j, q[j]))\n\
             response W = sum(j, q[j])",
        );
        assert_eq!(
            engine_error(&nested),
            "tiny.vbi:11:45: error: 'j' is already bound by an enclosing sum"
        );
        assert_eq!(
            lowering_error(&nested),
            "11:1: the equation of q[j]'': a mode sum inside a mode sum is not supported here \
             (only a response may read one): `sum(j, q[j]) inside sum(j, q[j]*sum(j, q[j]))`"
        );
        let outside = tiny(
            "let a = q[j]\nequation ys'' = -k*ys + a + f\nequation q[j]'' = -k*q[j]\n\
             response W = sum(j, q[j])",
        );
        assert_eq!(
            engine_error(&outside),
            "tiny.vbi:11:25: error: 'a' depends on index 'j' and is used outside sum(j, ...)"
        );
        assert_eq!(
            lowering_error(&outside),
            "11:1: the equation of ys'': `q[j]` is one mode's state; outside that mode's own \
             equation it may only be used inside a mode sum sum(j, ...)"
        );
        let road =
            tiny("equation ys'' = -k*ys + r(ys) + f\nequation q[j]'' = -k*q[j]\nresponse W = ys");
        assert_eq!(
            lowering_error(&road),
            "10:1: the equation of ys'': the road's argument may depend only on the parameters, \
             x and t: `r(ys)`"
        );
    }
}
