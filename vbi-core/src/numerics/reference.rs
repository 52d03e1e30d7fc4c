//! Reference solutions, independent of the symbolic engine: the response of a simply supported,
//! modally damped Euler–Bernoulli beam to a constant force moving at constant speed (Frýba's
//! closed form), and the static deflection under a point load.
//!
//! Conventions are those of `docs/model.md`: `rho` is the mass per unit length,
//! `ω_j = (jπ/L)² √(EI/ρ)`, `ω_dj = ω_j √(1 - ζ²)`, `Ω_j = jπv/L`, the force acts for
//! `0 <= t <= L/v`, and a downward deflection is negative.
//!
//! Everything is generic over `D: DualNum<Primitive = f64> + Copy`, so `f64` gives values and
//! `Dual64`, `HyperDual64`, ... give exact derivatives with respect to any parameter (including
//! `L` and `v`, which move the instant `L/v` at which the force leaves the span).

use std::f64::consts::PI;

use num_dual::DualNum;

/// Beam and load parameters: span `l` (m), Young's modulus `e` (N/m²), second moment of area
/// `i` (m⁴), mass per unit length `rho` (kg/m), modal damping ratio `zeta` (the same for every
/// mode, `0 <= zeta < 1`), speed `v` (m/s) (`> 0`) and force `p` (N) (the magnitude of the
/// downward load).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeamParams<D> {
    /// Span `L` (m).
    pub l: D,
    /// Young's modulus `E` (N/m²).
    pub e: D,
    /// Second moment of area `I` (m⁴).
    pub i: D,
    /// Mass per unit length `ρ` (kg/m).
    pub rho: D,
    /// Modal damping ratio `ζ`, the same for every mode.
    pub zeta: D,
    /// Speed `v` (m/s).
    pub v: D,
    /// Magnitude `P` of the downward force (N).
    pub p: D,
}

impl BeamParams<f64> {
    /// The paper's mean values (Tables 1 and 2): `L = 40`, `E = 3.2e10`, `I = 0.15`,
    /// `rho = 5200`, `zeta = 0.05`, `v = 5`, `P = (m_s + m_u) g = (1600 + 160) · 9.81`.
    pub fn paper_means() -> Self {
        Self {
            l: 40.0,
            e: 3.2e10,
            i: 0.15,
            rho: 5200.0,
            zeta: 0.05,
            v: 5.0,
            p: (1600.0 + 160.0) * 9.81,
        }
    }
}

/// The closed-form modal solution of one mode while the force is on the span, as the
/// coefficients of `q(s) = A sin Ωs + B cos Ωs + e^{-σs} (C₁ cos ω_d s + C₂ sin ω_d s)`.
struct ForcedMode<D> {
    sigma: D,
    omega_d: D,
    big_omega: D,
    a: D,
    b: D,
    c1: D,
    c2: D,
}

impl<D: DualNum<Primitive = f64> + Copy> ForcedMode<D> {
    fn new(b: &BeamParams<D>, j: u32) -> Self {
        let wavenumber = b.l.recip() * (f64::from(j) * PI);
        let omega = wavenumber * wavenumber * (b.e * b.i / b.rho).sqrt();
        let omega_d = omega * (D::from(1.0) - b.zeta * b.zeta).sqrt();
        let big_omega = wavenumber * b.v;
        let sigma = b.zeta * omega;
        // Modal force amplitude F₀ = -2P/(ρL): q'' + 2ζω q' + ω² q = F₀ sin Ωt.
        let f0 = -(b.p * 2.0) / (b.rho * b.l);
        let detuning = omega * omega - big_omega * big_omega;
        let coupling = sigma * big_omega * 2.0;
        let den = detuning * detuning + coupling * coupling;
        let a = f0 * detuning / den;
        let bb = -(f0 * coupling / den);
        let c1 = -bb;
        let c2 = -(sigma * bb + a * big_omega) / omega_d;
        Self {
            sigma,
            omega_d,
            big_omega,
            a,
            b: bb,
            c1,
            c2,
        }
    }

    /// `(q(s), q'(s))`.
    fn state(&self, s: D) -> (D, D) {
        let (sin_f, cos_f) = (self.big_omega * s).sin_cos();
        let (sin_d, cos_d) = (self.omega_d * s).sin_cos();
        let decay = (-(self.sigma * s)).exp();
        let q = self.a * sin_f + self.b * cos_f + decay * (self.c1 * cos_d + self.c2 * sin_d);
        let dq = (self.a * cos_f - self.b * sin_f) * self.big_omega
            + decay
                * ((self.omega_d * self.c2 - self.sigma * self.c1) * cos_d
                    - (self.sigma * self.c2 + self.omega_d * self.c1) * sin_d);
        (q, dq)
    }
}

/// Frýba's closed form of the modal coordinate `q_j(t)` of a simply supported beam under a
/// constant force `P` moving at speed `v` (L. Frýba, *Vibration of Solids and Structures under
/// Moving Loads*, 3rd ed., 1999, ch. 1, written here in terms of the modal frequencies).
///
/// It is the Duhamel integral of `docs/model.md` done analytically:
///
/// ```text
/// q_j(t) = -(2P/(ρLω_d)) ∫_0^{min(t, L/v)} e^{-ζω(t-τ)} sin(ω_d (t-τ)) sin(Ωτ) dτ,
/// ```
///
/// i.e. the solution of `q'' + 2ζω q' + ω² q = F₀ sin(Ωt) 1[0 <= t <= L/v]`,
/// `F₀ = -2P/(ρL)`, `q(0) = q'(0) = 0` (ω, ω_d, Ω of mode `j`).
///
/// **Forced part**, `0 <= t <= L/v` (steady state plus the transient that cancels its initial
/// state), with `σ = ζω`, `Δ = ω² - Ω²`, `κ = 2ζωΩ`:
///
/// ```text
/// q(t) = A sin Ωt + B cos Ωt + e^{-σt} (C₁ cos ω_d t + C₂ sin ω_d t),
/// A = F₀ Δ/(Δ² + κ²),  B = -F₀ κ/(Δ² + κ²),  C₁ = -B,  C₂ = -(σB + ΩA)/ω_d.
/// ```
///
/// **Free vibration**, `t > T = L/v`, from the state `q_T = q(T)`, `q'_T = q'(T)` of the forced
/// part (so `q` and `q'` are continuous at `T`), `s = t - T`:
///
/// ```text
/// q(t) = e^{-σs} (q_T cos ω_d s + ((q'_T + σ q_T)/ω_d) sin ω_d s).
/// ```
///
/// Returns 0 for `t < 0` (the force has not arrived) and for `j = 0` (no such mode). Requires
/// `0 <= ζ < 1`; at `ζ = 0` and exact resonance `Ω = ω` the forced amplitudes are infinite
/// (this closed form does not take the secular limit).
pub fn fryba_modal<D: DualNum<Primitive = f64> + Copy>(b: &BeamParams<D>, t: D, j: u32) -> D {
    if j == 0 || t < 0.0 {
        return D::from(0.0);
    }
    let mode = ForcedMode::new(b, j);
    let exit = b.l / b.v;
    if t <= exit {
        return mode.state(t).0;
    }
    let (q_exit, dq_exit) = mode.state(exit);
    let s = t - exit;
    let (sin_d, cos_d) = (mode.omega_d * s).sin_cos();
    let decay = (-(mode.sigma * s)).exp();
    decay * (q_exit * cos_d + (dq_exit + mode.sigma * q_exit) / mode.omega_d * sin_d)
}

/// Deflection `W(x, t) = Σ_{j=1}^{modes} sin(jπx/L) q_j(t)` with `q_j` from [`fryba_modal`]
/// (downward negative).
pub fn fryba_response<D: DualNum<Primitive = f64> + Copy>(
    b: &BeamParams<D>,
    x: D,
    t: D,
    modes: u32,
) -> D {
    (1..=modes).fold(D::from(0.0), |acc, j| {
        let shape = (x / b.l * (f64::from(j) * PI)).sin();
        acc + shape * fryba_modal(b, t, j)
    })
}

/// Static deflection at `x` of a simply supported Euler–Bernoulli beam of span `l` and bending
/// stiffness `e i` under a downward point load of magnitude `p` at `a`, with the project's sign
/// (downward negative):
///
/// ```text
/// W(x) = -P b x (L² - b² - x²) / (6 E I L),         b = L - a,  0 <= x <= a,
/// W(x) = -P a x' (L² - a² - x'²) / (6 E I L),       x' = L - x,  a < x <= L (mirror image).
/// ```
///
/// At midspan with `a <= L/2` this is `-P a (3L² - 4a²) / (48 E I)`.
pub fn static_deflection<D: DualNum<Primitive = f64> + Copy>(
    p: D,
    e: D,
    i: D,
    l: D,
    a: D,
    x: D,
) -> D {
    let (near, far) = if x <= a { (x, l - a) } else { (l - x, a) };
    -(p * far * near * (l * l - far * far - near * near)) / (e * i * l * 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numerics::quad::GaussLegendre;
    use num_dual::{Dual64, HyperDual64};

    /// The Duhamel integral of `docs/model.md` by composite Gauss–Legendre quadrature, with about
    /// one panel per radian of the fastest oscillation. Returns the value and the same integral of
    /// the absolute value of the integrand (a scale for relative errors).
    fn duhamel_quadrature(b: &BeamParams<f64>, t: f64, j: u32) -> (f64, f64) {
        let wavenumber = f64::from(j) * PI / b.l;
        let omega = wavenumber * wavenumber * (b.e * b.i / b.rho).sqrt();
        let omega_d = omega * (1.0 - b.zeta * b.zeta).sqrt();
        let big_omega = wavenumber * b.v;
        let sigma = b.zeta * omega;
        let upper = t.min(b.l / b.v);
        let factor = -2.0 * b.p / (b.rho * b.l * omega_d);
        let integrand = |tau: f64| {
            (-sigma * (t - tau)).exp() * (omega_d * (t - tau)).sin() * (big_omega * tau).sin()
        };
        let panels = ((omega_d + big_omega) * upper).ceil() as usize + 8;
        let rule = GaussLegendre::new(20);
        let value = rule.integrate(integrand, 0.0, upper, panels);
        let scale = rule.integrate(|tau| integrand(tau).abs(), 0.0, upper, panels);
        (factor * value, factor.abs() * scale)
    }

    #[test]
    fn modal_closed_form_matches_quadrature() {
        let b = BeamParams::paper_means();
        let mut worst = 0.0f64;
        for j in [1, 5, 10] {
            for t in [0.3, 1.6, 4.4, 7.99, 8.0, 8.01, 12.0] {
                let closed = fryba_modal(&b, t, j);
                let (quad, _) = duhamel_quadrature(&b, t, j);
                let rel = (closed - quad).abs() / quad.abs();
                worst = worst.max(rel);
                assert!(
                    rel < 1e-11,
                    "j={j} t={t}: closed {closed:e}, quadrature {quad:e}, rel {rel:e}"
                );
            }
        }
        assert!(worst < 1e-11, "{worst:e}");
    }

    #[test]
    fn modal_closed_form_matches_exponential_integrals() {
        // The same Duhamel integral through `exp_poly_integral`, in the lag u = t - τ (so that the
        // large phase ω_d u is formed inside it, in double-double):
        // e^{-σu} sin(ω_d u) sin(Ω(t-u)) = ½ Re[e^{-iΩt + a₊u} - e^{iΩt + a₋u}],
        // a± = -σ + i(ω_d ± Ω), u in [t - min(t, L/v), t].
        use crate::eval::expint::exp_poly_integral;
        use num_complex::Complex64;
        let b = BeamParams::paper_means();
        for j in [1, 2, 5, 10, 20] {
            let jf = f64::from(j);
            let k = jf * PI / b.l;
            let omega = k * k * (b.e * b.i / b.rho).sqrt();
            let omega_d = omega * (1.0 - b.zeta * b.zeta).sqrt();
            let big_omega = k * b.v;
            let sigma = b.zeta * omega;
            let amp = 2.0 * b.p / (b.rho * b.l * omega * omega);
            for t in [0.3, 1.6, 2.8, 3.6, 4.4, 7.99, 8.0, 8.01, 12.0] {
                let lo = t - f64::min(t, b.l / b.v);
                let plus = Complex64::new(-sigma, omega_d + big_omega);
                let minus = Complex64::new(-sigma, omega_d - big_omega);
                let phase = Complex64::new(0.0, big_omega * t);
                let integral = 0.5
                    * (exp_poly_integral(0, plus, -phase, lo, t)
                        - exp_poly_integral(0, minus, phase, lo, t))
                    .re;
                let via_expint = -2.0 * b.p / (b.rho * b.l * omega_d) * integral;
                let closed = fryba_modal(&b, t, j);
                assert!(
                    (closed - via_expint).abs() < 1e-14 * amp,
                    "j={j} t={t}: {closed:e} vs {via_expint:e}"
                );
            }
        }
    }

    #[test]
    fn modal_closed_form_matches_quadrature_at_other_speeds() {
        // v = 20 m/s (the paper's second speed) and a speed near the first critical speed
        // (Ω₁ = ω₁ at v = ω₁ L / π ≈ 75.5 m/s), where the damping term dominates.
        for v in [20.0, 75.5] {
            let b = BeamParams {
                v,
                ..BeamParams::paper_means()
            };
            let exit = b.l / v;
            for j in [1, 2, 7] {
                for t in [0.1 * exit, 0.5 * exit, exit, 1.3 * exit, 3.0 * exit] {
                    let closed = fryba_modal(&b, t, j);
                    let (quad, scale) = duhamel_quadrature(&b, t, j);
                    let rel = (closed - quad).abs() / scale;
                    assert!(rel < 1e-11, "v={v} j={j} t={t}: {closed:e} vs {quad:e}");
                }
            }
        }
    }

    #[test]
    fn modal_is_zero_before_and_at_arrival_and_continuous_at_exit() {
        let b = BeamParams::paper_means();
        let exit = b.l / b.v;
        for j in [1, 3, 10] {
            // Amplitude and frequency scales of the mode: the static modal deflection
            // 2 P L³ / (E I j⁴ π⁴) and ω_j.
            let jf = f64::from(j);
            let amp = 2.0 * b.p * b.l.powi(3) / (b.e * b.i * (jf * PI).powi(4));
            let omega = (jf * PI / b.l).powi(2) * (b.e * b.i / b.rho).sqrt();
            assert_eq!(fryba_modal(&b, -1.0, j), 0.0);
            assert!(fryba_modal(&b, 0.0, j).abs() < 1e-14 * amp);
            // Value: the limit from above is the value at the exit.
            let at = fryba_modal(&b, exit, j);
            let after = fryba_modal(&b, exit * (1.0 + f64::EPSILON), j);
            assert!((after - at).abs() < 1e-12 * amp, "j={j}");
            // Slope: the one-sided difference quotients agree to O(q'' dt).
            let dt = 1e-6;
            let slope_before = (at - fryba_modal(&b, exit - dt, j)) / dt;
            let slope_after = (fryba_modal(&b, exit + dt, j) - at) / dt;
            let tol = 10.0 * omega * omega * amp * dt;
            assert!(
                (slope_after - slope_before).abs() < tol,
                "j={j}: {slope_before} vs {slope_after}"
            );
        }
        assert_eq!(fryba_modal(&b, 1.0, 0), 0.0);
    }

    #[test]
    fn static_deflection_formulas() {
        let BeamParams { l, e, i, p, .. } = BeamParams::paper_means();
        for a in [0.0, 3.0, 10.0, 17.5, 20.0] {
            let mid = static_deflection(p, e, i, l, a, l / 2.0);
            let formula = -p * a * (3.0 * l * l - 4.0 * a * a) / (48.0 * e * i);
            assert!(
                (mid - formula).abs() <= 1e-14 * formula.abs().max(1e-300),
                "a={a}"
            );
        }
        // Load at midspan: the classical P L³ / (48 E I).
        let centre = static_deflection(p, e, i, l, l / 2.0, l / 2.0);
        assert!((centre + p * l.powi(3) / (48.0 * e * i)).abs() < 1e-15 * centre.abs());
        for (a, x) in [(10.0, 20.0), (5.0, 33.0), (31.0, 2.0)] {
            // Maxwell reciprocity, mirror symmetry, zero at the supports.
            let w = static_deflection(p, e, i, l, a, x);
            let swapped = static_deflection(p, e, i, l, x, a);
            let mirrored = static_deflection(p, e, i, l, l - a, l - x);
            assert!(w < 0.0);
            assert!((w - swapped).abs() < 1e-14 * w.abs());
            assert!((w - mirrored).abs() < 1e-14 * w.abs());
            assert_eq!(static_deflection(p, e, i, l, a, 0.0), 0.0);
            assert!(static_deflection(p, e, i, l, a, l).abs() < 1e-30);
        }
        // Continuous across the load.
        let a = 13.0;
        let left = static_deflection(p, e, i, l, a, a - 1e-9);
        let right = static_deflection(p, e, i, l, a, a + 1e-9);
        assert!((left - right).abs() < 1e-9 * left.abs());
    }

    #[test]
    fn quasi_static_limit() {
        let b = BeamParams {
            v: 0.001,
            ..BeamParams::paper_means()
        };
        for a in [10.0, 20.0, 27.0] {
            let t = a / b.v;
            for x in [20.0, 8.0] {
                let dynamic = fryba_response(&b, x, t, 50);
                let stat = static_deflection(b.p, b.e, b.i, b.l, a, x);
                let rel = (dynamic - stat).abs() / stat.abs();
                assert!(rel < 1e-5, "a={a} x={x}: {dynamic:e} vs {stat:e} ({rel:e})");
            }
        }
        let t = 10.0 / b.v;
        let dynamic = fryba_response(&b, 20.0, t, 50);
        let midspan = -b.p * 10.0 * (3.0 * b.l * b.l - 400.0) / (48.0 * b.e * b.i);
        assert!((dynamic - midspan).abs() < 1e-5 * midspan.abs());
    }

    fn with_dual<F: Fn(&mut BeamParams<Dual64>)>(
        b: &BeamParams<f64>,
        seed: F,
    ) -> BeamParams<Dual64> {
        let c = Dual64::from;
        let mut d = BeamParams {
            l: c(b.l),
            e: c(b.e),
            i: c(b.i),
            rho: c(b.rho),
            zeta: c(b.zeta),
            v: c(b.v),
            p: c(b.p),
        };
        seed(&mut d);
        d
    }

    #[test]
    fn dual_derivative_matches_central_difference() {
        let b = BeamParams::paper_means();
        type Seed = fn(&mut BeamParams<Dual64>);
        type Bump = fn(&mut BeamParams<f64>, f64);
        let cases: [(&str, Seed, Bump, f64); 4] = [
            ("E", |d| d.e = d.e.derivative(), |b, h| b.e += h, b.e),
            ("L", |d| d.l = d.l.derivative(), |b, h| b.l += h, b.l),
            ("v", |d| d.v = d.v.derivative(), |b, h| b.v += h, b.v),
            (
                "rho",
                |d| d.rho = d.rho.derivative(),
                |b, h| b.rho += h,
                b.rho,
            ),
        ];
        for (name, seed, bump, x0) in cases {
            for j in [1, 2, 5] {
                for t in [1.6, 4.4, 7.99, 8.01, 12.0] {
                    let dual = fryba_modal(&with_dual(&b, seed), Dual64::from(t), j);
                    assert!((dual.re - fryba_modal(&b, t, j)).abs() <= 1e-15 * dual.re.abs());
                    let central = |h: f64| {
                        let (mut up, mut down) = (b, b);
                        bump(&mut up, h);
                        bump(&mut down, -h);
                        (fryba_modal(&up, t, j) - fryba_modal(&down, t, j)) / (2.0 * h)
                    };
                    // Richardson extrapolation: O(h⁴).
                    let h = 1e-5 * x0;
                    let fd = (4.0 * central(h / 2.0) - central(h)) / 3.0;
                    let tol = 1e-7 * fd.abs().max(dual.eps.abs());
                    assert!(
                        (dual.eps - fd).abs() < tol,
                        "d/d{name} j={j} t={t}: {} vs {fd}",
                        dual.eps
                    );
                }
            }
        }
    }

    #[test]
    fn hyperdual_second_derivative_and_time_derivative() {
        let b = BeamParams::paper_means();
        // d²q/dE² at t = 12 s (free vibration) against a central second difference.
        let c = HyperDual64::from;
        let e = HyperDual64::from_re(b.e).derivative1().derivative2();
        let d = BeamParams {
            l: c(b.l),
            e,
            i: c(b.i),
            rho: c(b.rho),
            zeta: c(b.zeta),
            v: c(b.v),
            p: c(b.p),
        };
        let q = fryba_modal(&d, c(12.0), 1);
        let f = |de: f64| fryba_modal(&BeamParams { e: b.e + de, ..b }, 12.0, 1);
        let second = |h: f64| (f(h) - 2.0 * f(0.0) + f(-h)) / (h * h);
        let h = 1e-3 * b.e;
        let fd2 = (4.0 * second(h / 2.0) - second(h)) / 3.0;
        assert!(
            (q.eps1eps2 - fd2).abs() < 1e-6 * fd2.abs(),
            "{} vs {fd2}",
            q.eps1eps2
        );
        // dW/dt through the time argument, across the exit instant.
        for t in [3.0, 8.0 + 1e-3, 10.0] {
            let w = fryba_response(
                &with_dual(&b, |_| ()),
                Dual64::from(20.0),
                Dual64::from(t).derivative(),
                10,
            );
            let h = 1e-6;
            let fd = (fryba_response(&b, 20.0, t + h, 10) - fryba_response(&b, 20.0, t - h, 10))
                / (2.0 * h);
            assert!(
                (w.eps - fd).abs() < 1e-5 * fd.abs(),
                "t={t}: {} vs {fd}",
                w.eps
            );
        }
    }
}
