//! The coupled vehicles against references that share no code with them: the hand-written
//! state-space solver of `vbi_test_utils::vehicles` (classical RK4 with step doubling, its own
//! right-hand sides), the closed-form moving-force model (`model/smooth_road.vbi`, the light
//! vehicle limit), a moving mass (the stiff-vehicle limit) and the static deflection (a parked
//! vehicle, `tests/models/parked_quarter_car.vbi`).
//!
//! Tolerances follow the integration-step study (docs/vehicles.md, "The integration step"): the
//! default step's error on the midspan displacement is below 1e-4 of the peak, on the contact
//! force below 1e-3.

use vbi::models::{quarter_car, smooth_road, sprung_mass};
use vbi_core::road::Profile;
use vbi_core::{evaluate, Engine, Kernels, Request};
use vbi_test_utils::vehicles::{
    self, Bridge, Harmonic, QuarterCar, Reference, Road, SprungMass, Vehicle,
};
use vbi_test_utils::{norm_rel, workspace_path};

/// The parameter vector of `k` with the named values replaced.
fn params(k: &dyn Kernels, set: &[(&str, f64)]) -> Vec<f64> {
    let plan = k.plan();
    let mut p = plan.means();
    for &(name, v) in set {
        let i = plan
            .param_index(name)
            .unwrap_or_else(|| panic!("no parameter {name}"));
        p[i] = v;
    }
    p
}

/// `0, dt, ..., t_end`.
fn grid(t_end: f64, dt: f64) -> Vec<f64> {
    let n = (t_end / dt).round() as usize;
    (0..=n).map(|k| k as f64 * dt).collect()
}

fn values(k: &dyn Kernels, req: &Request<'_>) -> Vec<f64> {
    evaluate(k, req).expect("evaluates").values()
}

/// The quarter car at the paper's parameters, smooth road, through the exit and 2 s of free
/// vibration: displacement and contact force against the reference.
#[test]
fn quarter_car_matches_the_independent_reference_on_a_smooth_road() {
    let times = grid(10.0, 0.01);
    let k: &dyn Kernels = &quarter_car::MODEL;
    let p = k.plan().means();
    let req = Request::new(&p, 20.0, &times, 10);
    let w = values(k, &req);
    let f = values(k, &req.with_response(1));
    let r = Reference::new(
        Bridge::paper(),
        Vehicle::QuarterCar(QuarterCar::paper()),
        Road::Smooth,
        5.0,
    )
    .solve_default(&times, 20.0)
    .expect("reference");
    let (ew, ef) = (norm_rel(&w, &r.w), norm_rel(&f, &r.force));
    assert!(ew < 1e-4, "displacement: relative error {ew:e}");
    assert!(ef < 1e-3, "contact force: relative error {ef:e}");
    // and it is a real response: the peak is millimetres, the force the weight
    let peak = r.w.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(peak > 4e-3 && peak < 6e-3, "peak {peak}");
}

/// Six harmonics of the paper's spectrum (long and short wavelengths): the road's part through
/// the coupled model against the reference, and the superposition of unit-harmonic responses
/// against the direct integration with the profile.
#[test]
fn quarter_car_matches_the_independent_reference_on_a_rough_road() {
    let times = grid(8.0, 0.01);
    let hs = [
        (0.0785, 7.1e-3, 0.3),
        (0.39, 1.4e-3, 1.9),
        (1.57, 3.6e-4, 4.0),
        (3.93, 1.4e-4, 2.2),
        (9.42, 6e-5, 5.5),
        (18.8, 3e-5, 0.7),
    ];
    let profile = Profile::new(
        hs.iter().map(|h| h.0).collect(),
        hs.iter().map(|h| h.1).collect(),
        hs.iter().map(|h| h.2).collect(),
    )
    .expect("profile");
    let road = Road::Harmonics(
        hs.iter()
            .map(|&(w, a, phi)| Harmonic { a, w, phi })
            .collect(),
    );
    let k: &dyn Kernels = &quarter_car::MODEL;
    let p = k.plan().means();
    let req = Request::new(&p, 20.0, &times, 10).with_road(Some(&profile));
    let w = values(k, &req);
    let f = values(k, &req.with_response(1));
    let r = Reference::new(
        Bridge::paper(),
        Vehicle::QuarterCar(QuarterCar::paper()),
        road,
        5.0,
    )
    .solve_default(&times, 20.0)
    .expect("reference");
    // the default step: the displacement to 1e-3 of its peak (measured 5.5e-4); the contact
    // force, whose body mode (94.7 rad/s) the 18.8 rad/m harmonic excites near resonance at
    // 94 rad/s, needs a finer step for the same (5% at the default, docs/vehicles.md)
    let ew = norm_rel(&w, &r.w);
    assert!(ew < 1e-3, "displacement: relative error {ew:e}");
    let fine = req.with_step(5e-4);
    let (ew, ef) = (
        norm_rel(&values(k, &fine), &r.w),
        norm_rel(&values(k, &fine.with_response(1)), &r.force),
    );
    assert!(ew < 6e-5, "displacement at h = 5e-4: relative error {ew:e}");
    assert!(
        ef < 6e-3,
        "contact force at h = 5e-4: relative error {ef:e}"
    );
    let coarse = norm_rel(&f, &r.force);
    assert!(
        coarse > 4.0 * ef,
        "second order: {coarse:e} at 2e-3 vs {ef:e} at 5e-4"
    );
}

/// The sprung mass at the paper's bridge and the Yang & Yau (1997) case (25 m span, undamped,
/// 100 km/h, 20 modes): displacement against the reference, and the case's peak and DAF.
#[test]
fn sprung_mass_matches_the_reference_and_the_yang_yau_case() {
    let k: &dyn Kernels = &sprung_mass::MODEL;
    let times = grid(8.0, 0.01);
    let p = k.plan().means();
    let w = values(k, &Request::new(&p, 20.0, &times, 10));
    let r = Reference::new(
        Bridge::paper(),
        Vehicle::SprungMass(SprungMass::paper()),
        Road::Smooth,
        5.0,
    )
    .solve_default(&times, 20.0)
    .expect("reference");
    let e = norm_rel(&w, &r.w);
    assert!(e < 1e-4, "paper's bridge: relative error {e:e}");

    let v = 100.0 / 3.6;
    let p = params(
        k,
        &[
            ("L", 25.0),
            ("I", 2.9),
            ("E", 2.943e10),
            ("rho", 2303.0),
            ("zeta", 0.0),
            ("m_s", 5750.0),
            ("k_s", 1.595e6),
            ("c_s", 0.0),
            ("v", v),
        ],
    );
    let times = grid(0.9, 0.00025);
    let w = values(k, &Request::new(&p, 12.5, &times, 20).with_step(1e-4));
    let r = vehicles::yang_yau(20)
        .solve_default(&times, 12.5)
        .expect("reference");
    let e = norm_rel(&w, &r.w);
    assert!(e < 1e-4, "Yang & Yau: relative error {e:e}");
    let (peak, at) = vehicles::peak_abs(&w);
    let static_w = 5750.0 * vehicles::G * 25.0f64.powi(3) / (48.0 * 2.943e10 * 2.9);
    let (ref_peak, _) = vehicles::peak_abs(&r.w);
    assert!(
        (peak - ref_peak).abs() < 1e-4 * ref_peak,
        "peak {peak:e} at t = {}, reference {ref_peak:e}",
        times[at]
    );
    let daf = peak / static_w;
    assert!(daf > 1.0 && daf < 1.1, "DAF {daf}");
}

/// A vehicle whose masses and springs shrink by `eps` loads the bridge like a moving force of
/// its weight: W / eps tends to the closed-form moving-force response (another code path: the
/// Duhamel integral in closed form) as eps -> 0, the difference shrinking with eps.
#[test]
fn a_light_quarter_car_is_a_moving_force() {
    let times = grid(8.0, 0.02);
    let k: &dyn Kernels = &quarter_car::MODEL;
    let mf: &dyn Kernels = &smooth_road::MODEL;
    let force = values(mf, &Request::new(&mf.plan().means(), 20.0, &times, 10));
    let mut errors = vec![];
    for eps in [1e-2, 1e-4] {
        let p = params(
            k,
            &[
                ("m_s", 1600.0 * eps),
                ("m_u", 160.0 * eps),
                ("k_s", 1.8e7 * eps),
                ("c_s", 960.0 * eps),
                ("k_t", 7.2e7 * eps),
                ("C_t", 960.0 * eps),
            ],
        );
        let w: Vec<f64> = values(k, &Request::new(&p, 20.0, &times, 10))
            .iter()
            .map(|w| w / eps)
            .collect();
        errors.push(norm_rel(&w, &force));
    }
    assert!(
        errors[1] < 1e-4,
        "eps = 1e-4: relative difference {:e}",
        errors[1]
    );
    // the difference shrinks with eps down to the integration error (about 5e-6)
    assert!(errors[1] < errors[0], "{errors:?}");
}

/// Very stiff suspension and tyre make the quarter car a moving mass: against the reference's
/// moving mass (the mass's inertia through the contact acceleration), for a heavy vehicle at
/// speed where the mass matters.
#[test]
fn a_stiff_quarter_car_is_a_moving_mass() {
    let v = 20.0;
    let times = grid(2.0, 0.005);
    let k: &dyn Kernels = &quarter_car::MODEL;
    let (m_s, m_u) = (60_000.0, 10_000.0);
    let p = params(
        k,
        &[
            ("m_s", m_s),
            ("m_u", m_u),
            ("k_s", 1e11),
            ("k_t", 1e11),
            ("v", v),
        ],
    );
    let w = values(k, &Request::new(&p, 20.0, &times, 10).with_step(2e-4));
    let mass = Reference::new(
        Bridge::paper(),
        Vehicle::MovingMass { m: m_s + m_u },
        Road::Smooth,
        v,
    )
    .solve_default(&times, 20.0)
    .expect("moving mass");
    let force = Reference::new(
        Bridge::paper(),
        Vehicle::MovingForce(vehicles::MovingForce {
            p: (m_s + m_u) * vehicles::G,
            k_t: 0.0,
            c_t: 0.0,
        }),
        Road::Smooth,
        v,
    )
    .solve_default(&times, 20.0)
    .expect("moving force");
    let to_mass = norm_rel(&w, &mass.w);
    let to_force = norm_rel(&w, &force.w);
    assert!(to_mass < 3e-3, "against the moving mass: {to_mass:e}");
    assert!(
        to_force > 10.0 * to_mass,
        "the mass matters here: {to_force:e}"
    );
}

/// A quarter car held at x = a (a model file whose contact point is a parameter) settles to the
/// static deflection `P a (3 L^2 - 4 a^2) / (48 E I)` at midspan.
#[test]
fn a_parked_quarter_car_settles_to_the_static_deflection() {
    let e = Engine::from_file(&workspace_path("tests/models/parked_quarter_car.vbi"))
        .expect("the parked model compiles");
    let p = params(&e, &[("zeta", 0.5)]);
    let times = [20.0];
    let w = values(&e, &Request::new(&p, 20.0, &times, 20).with_step(0.01));
    let (l, a, ei) = (40.0, 10.0, 3.2e10 * 0.15);
    let weight = 1760.0 * vehicles::G;
    let exact = -weight * a * (3.0 * l * l - 4.0 * a * a) / (48.0 * ei);
    assert!(
        (w[0] - exact).abs() < 1e-4 * exact.abs(),
        "settled {:e}, static {exact:e}",
        w[0]
    );
}
