//! The time-free parts of a coupled model's member rows: the subexpressions computed once per
//! mode ([`crate::Coupled::member_cache`]) rather than at every point, chosen once here for
//! both the generated kernels (`codegen/coupled.rs`) and the run-time [`crate::Engine`]
//! (`interp/engine.rs`), so that the two cache the same nodes.

use std::collections::{BTreeSet, HashMap};

use super::coupled::{LoweredSystem, SystemFn};
use super::plan::Order;
use crate::symbolic::graph::{Graph, Node, NodeId, SymId, SymKind};

/// The operands the generator computes node `n` from (a `within` from its three, `x^-k` and
/// `c*X` from their counterparts, anything else from its children): those of
/// `codegen/emit.rs` and of the run-time compiler alike.
fn emit_kids(g: &Graph, n: NodeId) -> Vec<NodeId> {
    match (g.as_within(n), g.counterpart(n)) {
        (Some((u, lo, hi)), _) => vec![u, lo, hi],
        (None, Some(c)) => vec![c],
        (None, None) => g.children(n),
    }
}

/// How many times the generator counts each node used when it computes `roots` with nothing
/// preset (a node used more than once is bound by a `let`, a named register).
fn use_counts(g: &Graph, roots: &[NodeId]) -> HashMap<NodeId, usize> {
    let mut uses: HashMap<NodeId, usize> = HashMap::new();
    for &r in roots {
        *uses.entry(r).or_default() += 1;
    }
    let mut seen = BTreeSet::new();
    let mut stack = roots.to_vec();
    while let Some(n) = stack.pop() {
        if !seen.insert(n) {
            continue;
        }
        for k in emit_kids(g, n) {
            *uses.entry(k).or_default() += 1;
            stack.push(k);
        }
    }
    uses
}

/// `x^k` for a negative integer `k >= -64`: the generator divides by `x^-k` where such a factor
/// of a product is not bound, and multiplies by its binding where it is.
fn neg_power(g: &Graph, n: NodeId) -> bool {
    matches!(g.node(n), Node::Pow(_, e)
        if g.as_const(*e).is_some_and(|c| c < 0.0 && c.fract() == 0.0 && c >= -64.0))
}

/// The input `t`, if the model has one.
pub fn time_symbol(g: &Graph) -> Option<SymId> {
    g.symbols()
        .iter()
        .position(|s| matches!(s.kind, SymKind::Input) && s.name == "t")
        .map(|i| SymId(i as u32))
}

/// The time-free parts of a member-rows function (its live `roots`): the nodes the cached
/// form reads from its cache, in the order of their slots. They are the maximal subexpressions
/// free of `t` and of the mode shapes `shapes` (not leaves), so that each is computed once per
/// mode instead of at every point, with the same floating-point operations, bit for bit: the
/// generator writes a node alike wherever it is, except a negative power inside a product,
/// divided by where it is not bound, multiplied by its binding where it is. So such a power used
/// once stays in the function (its base may be cached), and one used more than once (bound in
/// the uncached function) is a cache slot of its own wherever it appears, so that it is bound
/// in both functions; the counterpart `x^-k` a power that stays is computed from stays as well
/// (the power's base is read from it).
pub fn time_free_parts(
    g: &Graph,
    t: Option<SymId>,
    shapes: &[SymId],
    roots: &[NodeId],
) -> Vec<NodeId> {
    let uses = use_counts(g, roots);
    let used = |n: NodeId| uses.get(&n).copied().unwrap_or(0);
    // the mode shapes are inputs at each time
    let free = |n: NodeId| t.is_none_or(|t| !g.depends_on(n, t)) && !g.depends_on_any(n, shapes);
    let leaf = |n: NodeId| matches!(g.node(n), Node::Const(_) | Node::Sym(_));
    // a power that stays: computed from its counterpart `x^-k` (then its base is read from
    // the counterpart's operands), which stays too
    let stays = |n: NodeId| neg_power(g, n) && used(n) <= 1;
    let kept: BTreeSet<NodeId> = uses
        .keys()
        .filter(|&&n| stays(n))
        .filter_map(|&n| g.counterpart(n))
        .collect();
    let mut parts = Vec::new();
    let mut chosen = BTreeSet::new();
    let mut seen = BTreeSet::new();
    let mut stack: Vec<NodeId> = roots.iter().rev().copied().collect();
    while let Some(n) = stack.pop() {
        if leaf(n) || !seen.insert(n) {
            continue;
        }
        if free(n) && !stays(n) && !kept.contains(&n) {
            if chosen.insert(n) {
                parts.push(n);
            }
            continue;
        }
        stack.extend(emit_kids(g, n).into_iter().rev());
    }
    // the shared negative powers inside the cached parts: slots too, so that the cache
    // function binds them as the uncached one does
    let mut inner = BTreeSet::new();
    let mut stack: Vec<NodeId> = parts.iter().flat_map(|&n| emit_kids(g, n)).collect();
    while let Some(n) = stack.pop() {
        if leaf(n) || !inner.insert(n) {
            continue;
        }
        if neg_power(g, n) && used(n) > 1 && chosen.insert(n) {
            parts.push(n);
        }
        stack.extend(emit_kids(g, n));
    }
    parts
}

/// The member rows' roots of `order` that are not identically zero, with their output slots.
pub fn live_member_roots(g: &Graph, sys: &LoweredSystem, order: Order) -> Vec<(usize, NodeId)> {
    sys.roots(SystemFn::MemberRows, order)
        .iter()
        .copied()
        .enumerate()
        .filter(|&(_, n)| g.as_const(n) != Some(0.0))
        .collect()
}

/// The time-free parts ([`time_free_parts`]) of `sys`'s member rows of `order` in `g`: the
/// values of [`crate::Coupled::member_cache`], in its order.
pub fn member_time_free_parts(g: &Graph, sys: &LoweredSystem, order: Order) -> Vec<NodeId> {
    let live: Vec<NodeId> = live_member_roots(g, sys, order)
        .into_iter()
        .map(|(_, n)| n)
        .collect();
    time_free_parts(g, time_symbol(g), &sys.shapes, &live)
}
