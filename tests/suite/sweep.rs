//! `vbi sweep`: the sweep's peak against `vbi run`'s history at the same speed, the critical
//! speeds against their formulas (and the cancellation against the physics it claims), the DAF
//! near the first critical speed, the first-order band against a small Monte Carlo, a coupled
//! vehicle's static response, and the files.

use std::path::{Path, PathBuf};

use vbi::cli::sweep::{self, SweepArgs};
use vbi::cli::{self, Command, RunArgs};
use vbi::models::{smooth_road, sprung_mass};
use vbi_core::analysis::peak::{peak_of, refined, static_peak, Daf};
use vbi_core::analysis::sweep::{CriticalKind, SweepReport, SweepSpec};
use vbi_core::stats::{Design, Sampler};
use vbi_core::{evaluate, Kernels, Order, Request};

fn sweep_args(args: &[&str]) -> SweepArgs {
    let line = ["vbi", "sweep"].iter().chain(args).copied();
    match cli::parse(line).expect("parses").command {
        Command::Sweep(a) => a,
        _ => unreachable!("a sweep"),
    }
}

fn run_args(args: &[&str]) -> RunArgs {
    let line = ["vbi", "run"].iter().chain(args).copied();
    match cli::parse(line).expect("parses").command {
        Command::Run(a) => a,
        _ => unreachable!("a run"),
    }
}

fn spec(args: &[&str]) -> SweepSpec {
    sweep_args(args).sweep_spec().expect("valid options")
}

fn report(args: &[&str]) -> SweepReport {
    sweep::compute(&sweep_args(args), false).expect("the sweep runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("sweep_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

/// At every speed the sweep's peak is `peak_of` (refined between the grid points) on the
/// history `vbi run --v V --t-end T` evaluates (the same grid, the table times merged in), to the bit; its DAF is that peak over
/// the static peak of a crawl at that speed (the sweep's static peak is the slowest speed's: the
/// crawls differ by about 1e-3 alpha).
#[test]
fn the_sweep_s_peak_at_a_speed_is_vbi_run_s_peak_there() {
    let r = report(&["--v", "4..36", "--steps", "5"]);
    assert_eq!(r.points.len(), 5);
    let k: &dyn Kernels = &smooth_road::MODEL;
    for pt in &r.points {
        let (v, t) = (pt.v.to_string(), pt.t_end.to_string());
        let study = run_args(&["--v", &v, "--t-end", &t])
            .study_spec()
            .expect("valid")
            .resolve(k)
            .expect("resolves");
        let p = study.scenario.means();
        let req = study.grid.request(&p).with_order(Order::Gradient);
        let hist = evaluate(k, &req).expect("evaluates");
        assert_eq!(hist.times.len(), pt.points, "v = {v}");
        let at = refined(&hist, &peak_of(&hist).expect("a peak").at);
        assert_eq!(at.magnitude, pt.peak.mean, "v = {v}");
        assert_eq!(at.time, pt.peak_time, "v = {v}");
        assert_eq!(at.value, pt.peak_value, "v = {v}");
        let s = static_peak(k, &p, study.grid.x, study.grid.modes, Order::Gradient).unwrap();
        let daf = Daf::new(&at, &s.at).unwrap();
        assert!(
            (daf.value - pt.daf.mean).abs() < 2e-3 * pt.alpha * daf.value,
            "v = {v}: {} vs {}",
            daf.value,
            pt.daf.mean
        );
        // the peak of the crossing or of the free vibration, inside the window
        assert!(pt.peak_time <= pt.t_end);
        assert_eq!(pt.after_exit, pt.peak_time > 40.0 / pt.v);
    }
}

/// The listed speeds are the formulas of docs/sweep.md with `omega_k` computed here from the
/// model's means; and the cancellation is what it claims: one undamped mode crossed at a
/// cancellation speed is at rest after the exit, and at a speed between two of them it is not.
#[test]
fn the_critical_speeds_are_the_formulas_and_cancellation_cancels() {
    let r = report(&["--v", "5.5..80", "--steps", "2"]);
    let plan = smooth_road::MODEL.plan();
    let p = plan.means();
    let at = |n: &str| p[plan.param_index(n).unwrap()];
    let (l, e, i, rho) = (at("L"), at("E"), at("I"), at("rho"));
    let pi = std::f64::consts::PI;
    let w1 = (pi / l).powi(2) * (e * i / rho).sqrt();
    for (k, w) in (1..).zip(&r.frequencies) {
        let wk = (f64::from(k) * pi / l).powi(2) * (e * i / rho).sqrt();
        assert!((w - wk).abs() < 1e-12 * wk);
    }
    let res: Vec<_> = r
        .critical_speeds
        .iter()
        .filter(|c| c.kind == CriticalKind::Resonance)
        .collect();
    assert_eq!(res.len(), 3);
    for c in &res {
        let k = f64::from(c.mode);
        // j pi v / L = omega_k with j = k
        let v = (k * pi / l).powi(2) * (e * i / rho).sqrt() * l / (k * pi);
        assert!((c.v - v).abs() < 1e-12 * v, "{c:?}");
        assert_eq!(c.in_range, c.v <= 80.0);
    }
    assert!(
        (res[0].v - 75.46).abs() < 0.01,
        "the paper's bridge: {}",
        res[0].v
    );
    let can: Vec<_> = r
        .critical_speeds
        .iter()
        .filter(|c| c.kind == CriticalKind::Cancellation)
        .collect();
    let orders: Vec<u32> = can.iter().rev().map(|c| c.order).collect();
    assert_eq!(orders, vec![2, 3, 4, 5, 6, 7]); // 25.2, 15.1, 10.8, 8.38, 6.86, 5.80 m/s
                                                // one undamped mode: the free vibration after the exit, at the cancellation speeds and
                                                // halfway between them (in the crossing time)
    let mut q = p.clone();
    q[plan.param_index("zeta").unwrap()] = 0.0;
    let free = |v: f64| {
        let mut q = q.clone();
        q[plan.param_index("v").unwrap()] = v;
        let exit = l / v;
        let times: Vec<f64> = (0..=400).map(|n| exit + f64::from(n) * 0.01).collect();
        let h = evaluate(&smooth_road::MODEL, &Request::new(&q, l / 2.0, &times, 1)).unwrap();
        h.values().iter().fold(0.0f64, |m, w| m.max(w.abs()))
    };
    let s = r.static_peak.mean;
    for c in &can {
        assert!((c.v - w1 * l / (f64::from(2 * c.order - 1) * pi)).abs() < 1e-9);
        let rest = free(c.v);
        assert!(rest < 1e-9 * s, "v = {}: {rest}", c.v);
        // an even number of half periods: the largest free vibration
        let between = w1 * l / (f64::from(2 * c.order - 2) * pi);
        let moving = free(between);
        assert!(moving > 0.05 * s, "v = {between}: {moving}");
    }
}

/// The DAF grows from about 1 at a crawl to well above 1.5 as the speed approaches the first
/// critical speed `v = omega_1 L / pi` (alpha = 1), with its largest value between alpha 0.5
/// and 1 (docs/sweep.md: 1.613 at alpha 0.6 with the paper's 5% damping, 1.731 without).
#[test]
fn the_daf_rises_near_the_first_critical_speed() {
    let r = report(&["--v", "7.5..75", "--steps", "10", "--modes", "6"]);
    let daf: Vec<f64> = r.points.iter().map(|p| p.daf.mean).collect();
    assert!(daf[0] < 1.15, "{daf:?}");
    let top = r.max_daf().expect("points");
    assert!(top.daf.mean > 1.5, "{daf:?}");
    assert!(
        (0.5..=1.0).contains(&top.alpha),
        "{} at {}",
        top.daf.mean,
        top.alpha
    );
    // rising from alpha 0.3 to 0.6
    let rising: Vec<f64> = r
        .points
        .iter()
        .filter(|p| (0.3..=0.6).contains(&p.alpha))
        .map(|p| p.daf.mean)
        .collect();
    assert!(
        rising.len() >= 3 && rising.windows(2).all(|w| w[1] > w[0]),
        "{rising:?}"
    );
}

/// The first-order mean and SD of the peak and the DAF against Monte Carlo (600 samples of the
/// paper's five random parameters at COV 0.05) at three speeds where no rival peak is near.
/// Measured: the peak's SD within 0.5%, the DAF's within 10% (its SD is small, 1 to 3% of the
/// DAF, so the curvature matters more), the means within 0.8% (first order misses the
/// second-order term of the mean; Monte Carlo's standard error is 0.4%, the 95% interval of an
/// SD about +-6%). Asserted: 5%, 15% and 1.5%.
#[test]
fn the_first_order_band_agrees_with_a_small_monte_carlo() {
    let sw = spec(&["--v", "20..36", "--steps", "3", "--cov", "0.05"]);
    let k: &dyn Kernels = &smooth_road::MODEL;
    let sweep = sw.resolve(k, None).expect("resolves");
    let r = sweep.run(None).expect("runs");
    let n = 600;
    for pt in &r.points {
        assert!(pt.envelope, "v = {}", pt.v);
        let study = sweep.study_at(pt.v).expect("the speed's study");
        let sc = &study.scenario;
        let rnd = sc.random_indices();
        assert_eq!(rnd.len(), 5);
        let sampler = Sampler::new(
            sc.random_dists(),
            sc.correlation_matrix().unwrap(),
            Design::Plain,
            n,
            7,
        )
        .unwrap();
        let mut theta = vec![0.0; rnd.len()];
        let (mut peaks, mut dafs) = (vec![], vec![]);
        for s in 0..n {
            sampler.sample(s, &mut theta);
            let mut q = sc.means();
            for (&i, &t) in rnd.iter().zip(&theta) {
                q[i] = t;
            }
            let h = evaluate(k, &study.grid.request(&q)).unwrap();
            let peak = refined(&h, &peak_of(&h).unwrap().at).magnitude;
            let st = static_peak(k, &q, study.grid.x, study.grid.modes, Order::Value).unwrap();
            peaks.push(peak);
            dafs.push(peak / st.at.magnitude);
        }
        let moments = |x: &[f64]| {
            let m = x.iter().sum::<f64>() / x.len() as f64;
            let var = x.iter().map(|y| (y - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64;
            (m, var.sqrt())
        };
        let (pm, ps) = moments(&peaks);
        let (dm, ds) = moments(&dafs);
        eprintln!(
            "v = {} m/s: peak mean {:.4e} / MC {pm:.4e}, SD {:.4e} / MC {ps:.4e} ({:+.1}%); \
             DAF mean {:.4} / MC {dm:.4}, SD {:.3e} / MC {ds:.3e} ({:+.1}%)",
            pt.v,
            pt.peak.mean,
            pt.peak.sd,
            100.0 * (pt.peak.sd / ps - 1.0),
            pt.daf.mean,
            pt.daf.sd,
            100.0 * (pt.daf.sd / ds - 1.0)
        );
        assert!((pt.peak.mean / pm - 1.0).abs() < 0.015, "v = {}", pt.v);
        assert!((pt.peak.sd / ps - 1.0).abs() < 0.05, "v = {}", pt.v);
        assert!((pt.daf.mean / dm - 1.0).abs() < 0.015, "v = {}", pt.v);
        assert!((pt.daf.sd / ds - 1.0).abs() < 0.15, "v = {}", pt.v);
    }
}

/// A coupled vehicle's static response is the moving force of its weight (the sprung mass's
/// whole mass is its m_s; the moving force's m_u is 0), and at a walking pace its DAF is 1.
#[test]
fn a_coupled_vehicle_s_static_response_is_the_moving_force_of_its_weight() {
    let r = report(&[
        "--vehicle",
        "sprung-mass",
        "--v",
        "2..3",
        "--steps",
        "2",
        "--modes",
        "4",
    ]);
    assert_eq!(r.static_model, "smooth_road");
    let mp = smooth_road::MODEL.plan();
    let sp = sprung_mass::MODEL.plan();
    let mut q = mp.means();
    q[mp.param_index("m_s").unwrap()] = sp.means()[sp.param_index("m_s").unwrap()];
    q[mp.param_index("m_u").unwrap()] = 0.0;
    q[mp.param_index("v").unwrap()] = 2.0;
    let s = static_peak(&smooth_road::MODEL, &q, 20.0, 4, Order::Value).unwrap();
    // (a value history here, the gradient's in the sweep: the last bit may differ)
    let rel = (r.static_peak.mean / s.at.magnitude - 1.0).abs();
    assert!(rel < 1e-12, "{} vs {}", r.static_peak.mean, s.at.magnitude);
    for p in &r.points {
        assert!(
            (p.daf.mean - 1.0).abs() < 0.03,
            "v = {}: {}",
            p.v,
            p.daf.mean
        );
    }
}

/// `vbi sweep` writes its files, one CSV row per speed, the critical speeds, the JSON.
#[test]
fn the_command_writes_its_files() {
    let dir = scratch("files");
    let out = dir.join("out").display().to_string();
    let o = cli::run_in_process([
        "vbi", "sweep", "--v", "10..30", "--steps", "3", "--out", &out,
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let csv = std::fs::read_to_string(dir.join("out/sweep.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 4);
    assert!(lines[0].starts_with("v,alpha,t_end,points,peak_mean,peak_sd"));
    assert!(lines[1].starts_with("10,"));
    let crit = std::fs::read_to_string(dir.join("out/critical_speeds.csv")).unwrap();
    assert!(crit.starts_with("kind,mode,order,v,alpha,in_range\n"));
    assert!(crit.contains("cancellation,1,2,"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/sweep.json")).unwrap())
            .unwrap();
    assert_eq!(json["points"].as_array().map(Vec::len), Some(3));
    assert!(json["critical_speeds"][0]["v"].is_number());
    for f in ["sweep.png", "sweep.svg"] {
        assert!(dir.join("out").join(f).exists(), "{f}");
    }
}
