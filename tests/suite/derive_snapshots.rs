//! insta snapshots of everything the engine derives from the smooth-road model: every derived
//! expression as text and as LaTeX, the lowered plan with its slot expressions, and the
//! generated Rust formatted with prettyplease.
//!
//! The snapshots live in `tests/suite/snapshots/`. After a deliberate change to the engine, review and
//! accept new ones with `INSTA_UPDATE=always cargo test --test suite derive_snapshots::` (or
//! `cargo insta review`); CI runs with `INSTA_UPDATE=no`, so any difference fails.

use vbi_core::symbolic::graph::NodeId;
use vbi_core::symbolic::print::listing;
use vbi_test_utils::engine;

/// Every derived expression (`W`, `dW/dp`, `d2W/dp dq`) with shared subexpressions bound once.
#[test]
fn derived_expressions_text() {
    let e = engine("model/smooth_road.vbi");
    let outputs = e.outputs();
    // 8 parameters: value, 8 gradient entries, 36 Hessian entries
    assert_eq!(outputs.len(), 1 + 8 + 36);
    insta::assert_snapshot!("derived_text", listing(&e.ir().graph, &outputs, false));
}

#[test]
fn derived_expressions_latex() {
    let e = engine("model/smooth_road.vbi");
    let tex = listing(&e.ir().graph, &e.outputs(), true);
    assert!(tex.starts_with("\\begin{aligned}\n") && tex.ends_with("\\end{aligned}\n"));
    insta::assert_snapshot!("derived_latex", tex);
}

/// `name = expression` for each of a list of slot nodes, as one listing.
fn slots(prefix: &str, nodes: &[NodeId]) -> Vec<(String, NodeId)> {
    nodes
        .iter()
        .enumerate()
        .map(|(k, &n)| (format!("{prefix}[{k}]"), n))
        .collect()
}

/// The lowered form: the plan (integrals as terms over coefficient and limit slots, with the
/// per-order prefixes), then the expressions of the coefficient slots, the limit slots and the
/// outer per-mode expressions.
#[test]
fn lowered_plan() {
    let e = engine("model/smooth_road.vbi");
    let lw = e.lowered();
    let mut out = format!("{:#?}\n\n", e.plan());
    let mut named = slots("c", &lw.coefs);
    named.extend(slots("l", &lw.limits));
    named.extend(slots("outer", &lw.outer));
    out.push_str(&listing(&e.ir().graph, &named, false));
    assert_eq!(lw.outer.len(), 1 + 8 + 36);
    assert!(
        e.plan().n_coefs[0] <= e.plan().n_coefs[1] && e.plan().n_coefs[1] <= e.plan().n_coefs[2]
    );
    insta::assert_snapshot!("lowered_plan", out);
}

/// The module `model!("model/smooth_road.vbi")` expands to (without the `include_str!` of the
/// file, whose absolute path differs between machines).
#[test]
fn generated_rust() {
    let e = engine("model/smooth_road.vbi");
    let code = vbi_core::codegen::module::pretty(&e).expect("code generation");
    assert!(code.starts_with("pub mod smooth_road {"));
    insta::assert_snapshot!("generated_rust", code);
}

/// Two derivations in one process (so with differently seeded hash maps) print the same: the
/// snapshots cannot depend on hashing.
#[test]
fn derivation_is_deterministic() {
    let (a, b) = (
        engine("model/smooth_road.vbi"),
        engine("model/smooth_road.vbi"),
    );
    assert_eq!(
        listing(&a.ir().graph, &a.outputs(), false),
        listing(&b.ir().graph, &b.outputs(), false)
    );
    assert_eq!(
        vbi_core::codegen::module::pretty(&a),
        vbi_core::codegen::module::pretty(&b)
    );
    assert_eq!(format!("{:?}", a.plan()), format!("{:?}", b.plan()));
}

/// The rough-road model's value and gradient (the derivatives with respect to `k_t` and `C_t`
/// among them) as text, and its lowered plan: the road factors `r` and `r'` appear as
/// oscillators whose harmonics are run-time data.
#[test]
fn rough_road_derived_gradient_and_plan() {
    let e = engine("model/rough_road.vbi");
    let n = e.plan().n_params();
    assert_eq!(n, 10);
    let outputs = e.outputs();
    // value and gradient (the Hessian is in the generated code, not in this snapshot)
    let first: Vec<_> = outputs[..1 + n].to_vec();
    let names: Vec<&str> = first.iter().map(|(name, _)| name.as_str()).collect();
    assert!(names.iter().any(|s| s.contains("k_t")) && names.iter().any(|s| s.contains("C_t")));
    let mut out = listing(&e.ir().graph, &first, false);
    out.push_str("\n\n");
    out.push_str(&format!(
        "{:#?}",
        e.plan().integrals[..e.plan().n_integrals[1]].to_vec()
    ));
    insta::assert_snapshot!("rough_road_gradient", out);
}

/// The quarter car's equations of motion and responses as the engine builds them (the
/// right-hand sides with the mode sums, contact terms and the window), text.
#[test]
fn quarter_car_equations_text() {
    let e = engine("model/quarter_car.vbi");
    let outputs = e.outputs();
    // ys'', yu'', q[j]'' and the responses W, F_c
    assert_eq!(outputs.len(), 5);
    insta::assert_snapshot!(
        "quarter_car_equations",
        listing(&e.ir().graph, &outputs, false)
    );
}
