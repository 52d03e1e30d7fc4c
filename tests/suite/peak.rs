//! The peak block (`vbi_core::analysis::peak`, `vbi run --peak`): the DAF of a constant moving
//! force on an undamped simply supported beam against the classical series solution (written
//! here, independently of the model file and the kernels) and the published values; first-order
//! moments of the peak against Monte Carlo in the paper's case; the envelope check's flag where
//! two peaks are near-equal, and not in the paper's case.

use std::f64::consts::PI;
use std::path::Path;

use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::peak::{self, PeakReport, StaticModel};
use vbi_core::analysis::study::parse_scenario;
use vbi_core::analysis::{Study, StudySpec};
use vbi_core::Kernels;

/// The modes of the classical check.
const MODES: u32 = 50;

/// `w(L/2, t) / w_0`, `w_0 = P L^3 / (48 E I)`, of a constant force crossing an undamped simply
/// supported beam at the speed parameter `alpha = v / (2 f_1 L)`, at `tau = v t / L` (the
/// crossing is `0 <= tau <= 1`, free vibration after it): Frýba (1972), "Vibration of solids and
/// structures under moving loads", chapter 1 (eq. 1.30 for the crossing, the case without
/// damping), summed over the first `modes` modes. Mode `j` has `omega_j = j^2 omega_1` and the
/// driving frequency `Omega_j = j pi v / L = (alpha / j) omega_j`; from rest
/// `q_j = C_j (sin(Omega_j t) - (Omega_j / omega_j) sin(omega_j t))`,
/// `C_j = 96 / (pi^4 j^4 (1 - (alpha/j)^2))` in units of `w_0`, with the resonant limit
/// `C_j (sin(omega t) - omega t cos(omega t)) / 2` (`alpha = j`, `C_j = 96 / (pi^4 j^4)`); after
/// the exit each mode vibrates freely from its state at `tau = 1`.
fn fryba(alpha: f64, tau: f64, modes: u32) -> f64 {
    // a mode's q and q'/omega at omega t = theta, a = Omega/omega, c = 96/(pi^4 j^4)
    let modal = |a: f64, c: f64, th: f64| {
        if (1.0 - a).abs() < 1e-12 {
            (
                c / 2.0 * (th.sin() - th * th.cos()),
                c / 2.0 * th * th.sin(),
            )
        } else {
            let cj = c / (1.0 - a * a);
            (
                cj * ((a * th).sin() - a * th.sin()),
                cj * (a * (a * th).cos() - a * th.cos()),
            )
        }
    };
    let mut w = 0.0;
    for j in (1..=modes).step_by(2) {
        let jf = f64::from(j);
        let shape = (jf * PI / 2.0).sin();
        let a = alpha / jf;
        let c = 96.0 / (PI.powi(4) * jf.powi(4));
        let theta = jf * jf * PI * tau / alpha;
        let exit = jf * jf * PI / alpha;
        w += shape
            * if tau <= 1.0 {
                modal(a, c, theta).0
            } else {
                let (q, qd) = modal(a, c, exit);
                q * (theta - exit).cos() + qd * (theta - exit).sin()
            };
    }
    w
}

/// The largest `|w| / w_0` of [`fryba`] over the crossing and one and a half periods of the
/// first mode after it (the free vibration is undamped: its largest value comes within one
/// period), on 40000 points, refined by golden-section search around the best one; and its `tau`.
fn fryba_daf(alpha: f64, modes: u32) -> (f64, f64) {
    let end = 1.0 + 3.0 * alpha; // the first mode's period is 2 alpha in tau
    let n = 40_000;
    let f = |tau: f64| fryba(alpha, tau, modes).abs();
    let (k, _) = (0..=n)
        .map(|i| (i, f(end * i as f64 / n as f64)))
        .fold((0, f64::MIN), |b, (i, v)| if v > b.1 { (i, v) } else { b });
    let (mut lo, mut hi) = (
        end * (k.max(1) - 1) as f64 / n as f64,
        end * (k + 1).min(n) as f64 / n as f64,
    );
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..60 {
        let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if f(a) > f(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let tau = 0.5 * (lo + hi);
    (f(tau), tau)
}

/// The peak block of the smooth-road model with `zeta = 0` at the speed parameter `alpha`, 50
/// modes, over the crossing and 1.1 periods of the first mode after it, 400 points per period.
fn model_daf(alpha: f64) -> PeakReport {
    let spec =
        parse_scenario("[param.zeta]\nmean = 0.0\n", Path::new("undamped.toml")).expect("scenario");
    let plan = MODEL.plan();
    let p = plan.means();
    let val = |n: &str| p[plan.param_index(n).expect("parameter")];
    let (l, e, i, rho) = (val("L"), val("E"), val("I"), val("rho"));
    let omega1 = (PI / l).powi(2) * (e * i / rho).sqrt();
    let period = 2.0 * PI / omega1;
    // alpha = v / (2 f_1 L) = pi v / (omega_1 L)
    let v = alpha * omega1 * l / PI;
    let study = StudySpec {
        scenario: spec,
        v: Some(v),
        modes: Some(MODES),
        dt: Some(period / 400.0),
        t_end: Some(l / v + 1.1 * period),
        random: Some(vec![]),
        samples: Some(0),
        ..StudySpec::default()
    }
    .resolve(&MODEL)
    .expect("resolves");
    let statik = StaticModel {
        kernels: &MODEL,
        fixed: vec![],
        label: "crawl".into(),
    };
    peak::analyse(&MODEL, Ok(statik), &study.scenario, &study.grid, None).expect("peak")
}

/// Published values of the dynamic coefficient. Frýba (1972), section 1.4.1 and its figure of
/// the dynamic coefficient against alpha: the largest, about 1.74, near alpha = 0.6 (1.743 at
/// alpha = 0.618 as commonly quoted from it; we could not check the printed page). Closed forms
/// of the first mode's term (the series' first term over the exact static deflection): at
/// alpha = 1 (resonance of mode 1, largest value in the free vibration) `48 / pi^3 = 1.5481`;
/// at alpha = 0.5 `sqrt(3) 96 / pi^4 = 1.7070`.
const ONE_TERM_ALPHA_1: f64 = 48.0 / (PI * PI * PI);

#[test]
fn the_daf_of_a_constant_moving_force_is_the_classical_series_to_half_a_percent() {
    let mut table = vec![];
    for alpha in [0.1, 0.2, 0.5, 1.0] {
        let r = model_daf(alpha);
        let ours = r.at_means.daf.expect("a DAF");
        let (reference, tau) = fryba_daf(alpha, MODES);
        let err = (ours - reference) / reference;
        table.push((alpha, ours, reference, tau, err));
        // the dynamic peak alone, over the exact static deflection P L^3 / (48 E I): the output
        // grid and its refinement, without the crawl's error
        let plan = MODEL.plan();
        let p = plan.means();
        let val = |n: &str| p[plan.param_index(n).expect("parameter")];
        let weight = (val("m_s") + val("m_u")) * plan.constant("g").expect("g");
        let w0 = weight * val("L").powi(3) / (48.0 * val("E") * val("I"));
        let dynamic = (r.at_means.peak / w0 - reference) / reference;
        let statik = r.at_means.static_peak.expect("static") / w0 - 1.0;
        eprintln!(
            "alpha {alpha}: dynamic peak / w0 {dynamic:.1e} off, static / w0 - 1 = {statik:.1e}"
        );
        assert!(dynamic.abs() < 2e-4, "alpha {alpha}: {dynamic:e}");
        assert!(
            statik.abs() < 1.1e-3 * alpha.max(0.1),
            "alpha {alpha}: {statik:e}"
        );
        assert!(
            err.abs() < 5e-3,
            "alpha {alpha}: ours {ours}, reference {reference} ({err:e})"
        );
        // the window takes in the free vibration and says so
        assert!(r.free_vibration, "alpha {alpha}");
        assert!(!r.envelope.at_window_edge, "alpha {alpha}");
    }
    // in fact far closer than the 0.5% asked: the refinement and the crawl (1e-3 alpha)
    for &(alpha, ours, reference, tau, err) in &table {
        eprintln!(
            "alpha {alpha}: ours {ours:.5}, reference {reference:.5} at tau {tau:.4} ({err:.1e})"
        );
        assert!(err.abs() < 1.5e-3, "alpha {alpha}: {err:e}");
    }
    // alpha = 1: the largest value is in the free vibration, where the first mode alone gives
    // 48/pi^3; the higher modes add less than 1e-4
    let (_, ours1, _, tau1, _) = table[3];
    assert!(tau1 > 1.0, "alpha = 1 peaks after the exit (tau {tau1})");
    assert!(
        (ours1 - ONE_TERM_ALPHA_1).abs() < 2e-3 * ONE_TERM_ALPHA_1,
        "{ours1}"
    );
    // alpha = 0.5: the first term's sqrt(3) 96/pi^4, less the higher modes' 0.1%
    let one_term = 3f64.sqrt() * 96.0 / PI.powi(4);
    assert!(
        (table[2].1 - one_term).abs() < 3e-3 * one_term,
        "{}",
        table[2].1
    );
}

#[test]
fn the_largest_daf_of_the_series_is_near_alpha_0_6_and_the_quoted_1_743_is_its_first_term() {
    // the reference alone (cheap): the maximum over alpha of the 50-mode series, and of its
    // first term, against the published "about 1.74 near alpha = 0.6"
    let scan = |modes: u32| {
        (50..=75)
            .map(|k| {
                let alpha = f64::from(k) / 100.0;
                (alpha, fryba_daf(alpha, modes).0)
            })
            .fold((0.0, 0.0), |b, x| if x.1 > b.1 { x } else { b })
    };
    let (a50, d50) = scan(MODES);
    let (a1, d1) = scan(1);
    assert!((0.58..=0.66).contains(&a50), "{a50}");
    assert!((d50 - 1.74).abs() < 0.015, "{d50}");
    // the first term alone: 1.743 at alpha about 0.62 (the commonly quoted value)
    assert!(
        (d1 - 1.743).abs() < 1e-3 && (0.6..=0.64).contains(&a1),
        "{a1} {d1}"
    );
}

/// The paper's case (5 random parameters at COV 0.05, x = L/2, v = 5 m/s, 0..8 s) or another
/// speed and end time, with the peak block and `samples` Monte Carlo samples.
fn study(v: Option<f64>, t_end: Option<f64>, samples: usize) -> StudySpec {
    StudySpec {
        v,
        t_end,
        samples: Some(samples),
        peak: Some(true),
        ..StudySpec::default()
    }
}

fn run_peak(study: &Study<'_>) -> PeakReport {
    let statik = StaticModel {
        kernels: &MODEL,
        fixed: vec![],
        label: "crawl".into(),
    };
    peak::analyse(
        &MODEL,
        Ok(statik),
        &study.scenario,
        &study.grid,
        Some(study.mc),
    )
    .expect("peak")
}

#[test]
fn first_order_moments_of_the_peak_agree_with_monte_carlo_in_the_papers_case() {
    let s = study(None, None, 4000).resolve(&MODEL).expect("resolves");
    assert_eq!(s.scenario.random_indices().len(), 5);
    let r = run_peak(&s);
    assert_eq!(r.window, [0.0, 8.0]);
    let fo = r.first_order.as_ref().expect("first order");
    let mc = r.mc.as_ref().expect("Monte Carlo");
    let rel = |a: f64, b: f64| (a - b) / b;
    // the peak: mean within 0.5% (first order misses the second-order bias of 1/(E I), about
    // +0.3%), SD within 3% (Monte Carlo's 95% CI on the SD is about +-2.2% here)
    let (m, sd) = (rel(fo.peak.mean, mc.peak.mean), rel(fo.peak.sd, mc.peak.sd));
    assert!(m.abs() < 5e-3, "mean {m:e}");
    assert!(sd.abs() < 3e-2, "SD {sd:e}");
    // the static peak and the DAF's mean
    let st = fo.static_peak.expect("static");
    let mst = mc.static_peak.as_ref().expect("static MC");
    assert!(rel(st.mean, mst.mean).abs() < 6e-3);
    assert!(rel(st.sd, mst.sd).abs() < 3e-2);
    let daf = fo.daf.expect("DAF");
    let mdaf = mc.daf.as_ref().expect("DAF MC");
    assert!(
        rel(daf.mean, mdaf.mean).abs() < 3e-3,
        "{} {}",
        daf.mean,
        mdaf.mean
    );
    // no flag: the next separate peak is several SDs of the gap below
    let e = &r.envelope;
    assert!(e.first_order_reliable && !e.two_near_equal_peaks && !e.at_window_edge);
    assert!(e.gap_in_sds.expect("a rival") > 2.0 * peak::GAP_SDS);
    // the reliability verdict: the DAF's first-order SD is flagged (it sits near a stationary
    // point of the parameters: first order misses ~40% of its SD), the peak's and the static
    // peak's are not; the flag is deserved (first order far outside Monte Carlo's CI)
    let rv = r.reliability.as_ref().expect("a verdict");
    let (vp, vs, vd) = (
        rv.peak.expect("peak"),
        rv.static_peak.expect("static"),
        rv.daf.expect("DAF"),
    );
    assert!(!vp.flagged && !vs.flagged, "{rv:?}");
    assert!(vd.flagged && vd.indicator > 0.3, "{rv:?}");
    assert!(
        daf.sd < 0.7 * mdaf.sd_ci95[0],
        "{} vs {:?}",
        daf.sd,
        mdaf.sd_ci95
    );
    // (the check is an indicator, not an estimate: its SD is nearer Monte Carlo's than first
    // order's, and its curvature term makes most of the indicator)
    assert!((vd.check_sd - mdaf.sd).abs() < (daf.sd - mdaf.sd).abs());
    assert_eq!(
        rv.evaluations,
        Some(42),
        "6n + 1 values and 2n + 1 gradients, n = 5"
    );
    let w = r.warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("first-order SD of the DAF is flagged as unreliable"),
        "{w:?}"
    );
    let json = serde_json::to_value(&r).expect("json");
    assert_eq!(json["reliability"]["daf"]["flagged"], true);
    assert_eq!(json["reliability"]["peak"]["flagged"], false);
    // the quantiles are ordered and their intervals hold them
    let q = &mc.peak.quantiles;
    assert!(q.windows(2).all(|w| w[0].value <= w[1].value));
    for x in q {
        let [lo, hi] = x.ci95;
        assert!(lo.expect("bounded") <= x.value && x.value <= hi.expect("bounded"));
    }
    assert_eq!(mc.peak.histogram.counts.iter().sum::<usize>(), mc.accepted);
}

#[test]
fn two_near_equal_peaks_raise_the_flag_and_a_warning_and_first_order_is_off_there() {
    // v = 15 m/s, to 3 s after the exit: two crests of the crossing within a fraction of an SD
    let l = 40.0;
    let s = study(Some(15.0), Some(l / 15.0 + 3.0), 2000)
        .resolve(&MODEL)
        .expect("resolves");
    let report = s.run(None).expect("runs");
    let r = report.peak.as_ref().expect("the peak block");
    let e = &r.envelope;
    assert!(e.two_near_equal_peaks && !e.first_order_reliable, "{e:?}");
    assert!(e.gap_in_sds.expect("a rival") < peak::GAP_SDS);
    assert!(r.free_vibration);
    assert!(
        report
            .warnings
            .iter()
            .any(|w| w.message.contains("two near-equal peaks")),
        "{:?}",
        report.warnings
    );
    // and the flag is deserved: first order's SD of the peak is well outside Monte Carlo's CI
    let fo = r.first_order.as_ref().expect("first order");
    let mc = r.mc.as_ref().expect("Monte Carlo");
    assert!(
        fo.peak.sd > mc.peak.sd_ci95[1] * 1.03,
        "{} vs {:?}",
        fo.peak.sd,
        mc.peak.sd_ci95
    );
    // the JSON carries the flag
    let json = serde_json::to_value(&report).expect("json");
    assert_eq!(json["peak"]["envelope"]["two_near_equal_peaks"], true);
}

#[test]
fn a_peak_at_the_end_of_the_window_is_flagged() {
    // up to 2 s only: |W| still rises as the vehicle nears midspan
    let s = study(None, Some(2.0), 0).resolve(&MODEL).expect("resolves");
    let r = run_peak(&s);
    assert!(r.envelope.at_window_edge && !r.envelope.first_order_reliable);
    assert!(r
        .warnings()
        .iter()
        .any(|w| w.contains("last time of the window")));
    assert!(!r.free_vibration);
}

#[test]
fn at_a_support_there_is_no_daf_and_one_time_is_no_interior_maximum() {
    let at = |x: f64| StudySpec {
        x: Some(x),
        samples: Some(0),
        times: Some(vec![1.6, 4.0]),
        peak: Some(true),
        ..StudySpec::default()
    };
    // x = L: rounding noise of sin(j pi), not a response; no DAF of it
    let s = at(40.0).resolve(&MODEL).expect("resolves");
    let r = run_peak(&s);
    assert!(r.at_means.daf.is_none() && r.at_means.static_peak.is_none());
    assert!(r.static_unavailable.expect("why").contains("support"));
    // a single time is the window's first and last: flagged
    let one = StudySpec {
        times: Some(vec![1.6]),
        ..at(20.0)
    };
    let r = run_peak(&one.resolve(&MODEL).expect("resolves"));
    assert!(r.envelope.at_window_edge && !r.envelope.first_order_reliable);
}
