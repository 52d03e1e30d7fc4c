//! The reliability verdicts (`vbi_core::analysis::reliability`) on the generated smooth-road
//! kernels: exact where the response is linear in the random inputs, silent where first order is
//! known to be right, flagged (with a warning at the table's times) where a random speed moves the
//! free vibration after the exit. The calibration against Monte Carlo is an example
//! (`cargo run --release --example reliability_calibration`), not a test.

use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::reliability::{self, Reliability};
use vbi_core::analysis::{StudyReport, StudySpec};

fn run(random: &[&str], cov: f64, times: &[f64]) -> StudyReport {
    let spec = StudySpec {
        random: Some(random.iter().map(|s| s.to_string()).collect()),
        cov: Some(cov),
        times: Some(times.to_vec()),
        samples: Some(0),
        ..StudySpec::default()
    };
    spec.resolve(&MODEL)
        .expect("resolves")
        .run(None)
        .expect("runs")
}

fn verdicts(r: &StudyReport) -> &Reliability {
    r.reliability
        .as_ref()
        .expect("random parameters give verdicts")
}

#[test]
fn a_response_linear_in_the_random_inputs_has_the_check_of_first_order_and_no_flag() {
    // W is proportional to the weight (m_s + m_u) g: linear in the masses
    let r = run(&["m_s", "m_u"], 0.2, &[1.6, 4.4, 8.5]);
    let v = verdicts(&r);
    let check = v.check.as_ref().expect("check");
    for (i, s) in r.first.sd.iter().enumerate() {
        assert!(
            (check.sd[i] - s).abs() <= 1e-9 * s,
            "{} vs {s}",
            check.sd[i]
        );
        assert!((check.sd3[i] - s).abs() <= 1e-9 * s);
        assert!((check.mean[i] - r.first.mean[i]).abs() <= 1e-9 * s);
    }
    let first = v.first_order.as_ref().expect("first order");
    assert!(first.indicator.iter().all(|e| *e < 1e-6), "{first:?}");
    assert!(!first.flagged.iter().any(|f| *f));
    // second order (zero Hessian) is the same
    assert!(v
        .second_order
        .as_ref()
        .is_some_and(|s| !s.any_at(&[0, 1, 2])));
    assert!(r.warnings.iter().all(|w| !w.message.contains("flagged")));
    // 2n + 1 values per rule (3- and 5-point, the centre shared) and 2n gradients
    assert_eq!(check.evaluations, 1 + 2 * 2 + 4 * 2 + 2 * 2);
}

#[test]
fn a_random_speed_is_flagged_after_the_exit_not_before() {
    // the vehicle leaves at 8 s: after it, the free vibration's phase depends on the exit time
    let r = run(&["v"], 0.05, &[1.6, 8.5]);
    let first = verdicts(&r).first_order.as_ref().expect("first order");
    assert!(!first.flagged[0], "{first:?}");
    assert!(first.flagged[1], "{first:?}");
    assert!(first.indicator[1] > 0.5, "{first:?}");
    let w: Vec<&str> = r.warnings.iter().map(|w| w.message.as_str()).collect();
    assert!(
        w.iter()
            .any(|m| m.contains("first order is flagged as unreliable at t = 8.5 s")),
        "{w:?}"
    );
    assert!(w.iter().all(|m| !m.contains("1.6 s")), "{w:?}");
}

#[test]
fn the_papers_case_at_the_first_table_time_is_not_flagged() {
    let r = run(&["m_s", "m_u", "rho", "E", "I"], 0.05, &[1.6]);
    let first = verdicts(&r).first_order.as_ref().expect("first order");
    assert!(
        first.indicator[0] < reliability::FLAG_THRESHOLD,
        "{first:?}"
    );
}

#[test]
fn a_quadrature_point_outside_the_model_gives_no_verdict_not_an_error() {
    // COV 0.6: the 3-point nodes at ±1.73 sd give a negative E
    let r = run(&["E"], 0.6, &[1.6]);
    let v = verdicts(&r);
    assert!(v.check.is_none() && v.first_order.is_none());
    let why = v.unavailable.as_deref().unwrap_or("");
    assert!(why.contains("E = -"), "{why}");
}
