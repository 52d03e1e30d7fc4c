//! A valid model compiles, without warnings, into a module whose `Params`, `PLAN` and kernels
//! can be used from ordinary code (the macro's error cases are trybuild's:
//! `vbi-macros/ui/tests/macro_errors.rs`, whose model files this one shares).
#![deny(warnings)]

vbi_macros::model!("vbi-macros/ui/tests/ui/models/tiny.vbi");

#[test]
fn a_tiny_model_expands_into_a_usable_module() {
    let p = tiny::Params::default();
    assert_eq!(p.k, 2.0);
    assert_eq!(tiny::Params::from_array(&p.to_array()), p);
    assert_eq!(tiny::N_PARAMS, 1);
    assert_eq!(tiny::N_HESS, 1);

    let plan = &tiny::PLAN;
    assert_eq!(plan.name, "tiny");
    assert_eq!(plan.params.len(), 1);
    assert_eq!(plan.params[0].name, "k");
    assert_eq!(plan.params[0].unit, "1/s");
    assert_eq!(plan.params[0].doc, "decay rate");
    assert!((plan.params[0].sd - 0.2).abs() < 1e-15);
    assert_eq!(plan.integrals.len(), plan.n_integrals[2]);
    assert!(tiny::SOURCE.contains("model tiny"));

    // integrand = sin(j x) exp(-k (t - tau)) sin(j tau), and its k-derivatives
    let (x, t, tau, j): (f64, f64, f64, f64) = (0.7, 1.5, 0.25, 2.0);
    let k = p.k;
    let f = (j * x).sin() * (-k * (t - tau)).exp() * (j * tau).sin();
    let a = p.to_array();
    assert!((tiny::integrand(&a, x, t, tau, j) - f).abs() < 1e-15);
    let mut g = [0.0; 1];
    tiny::integrand_grad(&a, x, t, tau, j, &mut g);
    assert!((g[0] + (t - tau) * f).abs() < 1e-15);
    let mut h = [0.0; 1];
    tiny::integrand_hess(&a, x, t, tau, j, &mut h);
    assert!((h[0] - (t - tau).powi(2) * f).abs() < 1e-15);

    // the kernels drive the response evaluation
    let req = vbi_core::Request::new(&a, x, &[0.0, 1.0], 3).with_order(vbi_core::Order::Gradient);
    let hist = vbi_core::evaluate(&tiny::MODEL, &req).unwrap();
    assert_eq!(hist.n_out, 2);
    assert_eq!(hist.row(0), [0.0, 0.0]);
    assert!(hist.row(1)[0].is_finite() && hist.row(1)[0] != 0.0);
}
