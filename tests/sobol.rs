//! Sobol indices (vbi-core/src/analysis/sobol.rs, docs/sobol.md): the estimators on models with
//! known indices, the bootstrap's coverage, and the bridge.

use std::f64::consts::PI;

use vbi_core::analysis::sobol::{saltelli, SobolIndices, SobolOptions};

const A: f64 = 7.0;
const B: f64 = 0.1;

/// The Ishigami function of three inputs uniform on `(-pi, pi)`, from uniforms on `(0, 1)`.
fn ishigami(u: &[f64]) -> f64 {
    let x = |i: usize| PI * (2.0 * u[i] - 1.0);
    let s1 = x(0).sin();
    s1 + A * x(1).sin().powi(2) + B * x(2).powi(4) * s1
}

/// Its analytic first-order and total indices.
fn ishigami_truth() -> ([f64; 3], [f64; 3]) {
    let pi4 = PI.powi(4);
    let v1 = 0.5 * (1.0 + B * pi4 / 5.0).powi(2);
    let v2 = A * A / 8.0;
    let v13 = B * B * PI.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
    let v = v1 + v2 + v13;
    ([v1 / v, v2 / v, 0.0], [(v1 + v13) / v, v2 / v, v13 / v])
}

fn run_ishigami(n: usize, seed: u64, bootstrap: usize) -> SobolIndices {
    let names = ["x1", "x2", "x3"].map(String::from).to_vec();
    let options = SobolOptions {
        base_samples: n,
        seed,
        bootstrap,
    };
    saltelli(
        names,
        1,
        options,
        &[0],
        || (),
        |_, u, out| {
            out[0] = ishigami(u);
            Ok(())
        },
        None,
    )
    .expect("runs")
}

#[test]
fn explore() {
    let (s, st) = ishigami_truth();
    let r = run_ishigami(1 << 23, 1, 0);
    eprintln!("truth {s:?} {st:?}");
    eprintln!("est {:?} {:?}", r.first[0], r.total[0]);

}
