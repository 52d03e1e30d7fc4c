//! The yardstick: the smooth-road moving-force model (`model/smooth_road.vbi`, paper eq 15)
//! written by hand in closed form, the way one would write it for speed for this one model,
//! sharing no code with the generated kernels or `vbi-core`'s evaluation. The speed figures of
//! the benches are ratios to it; `tests/suite/yardstick.rs` checks it against the generated kernels.
//!
//! Per mode `j`, with `omega = (j pi / L)^2 sqrt(E I / rho)`, `lambda = omega (-zeta + i
//! sqrt(1 - zeta^2))`, `Omega = j pi v / L` and `T = L / v`, the Duhamel integral is `Im Z(t)`
//! with the complex state `Z(t) = e^{lambda t} int_0^min(t,T) e^{-lambda tau} sin(Omega tau)
//! dtau`:
//!
//! * on the span (`t <= T`): `Z = A e^{i Omega t} - B e^{-i Omega t} - (A - B) e^{lambda t}`,
//!   `A = 1 / (2i (i Omega - lambda))`, `B = 1 / (2i (-i Omega - lambda))`;
//! * after the exit: free vibration, `Z(t) = e^{lambda (t - T)} Z(T)`;
//!
//! and `W(x, t) = sum_j c_j Im Z_j(t)`, `c_j = -2 P sin(j pi x / L) / (rho L omega_d)`. On the
//! uniform grid `t_n = n dt` the exponentials advance by one complex multiplication per step
//! (re-anchored by a direct evaluation every 64 steps).
//!
//! The gradient in `I`, `E`, `rho`, `m_s`, `m_u`: these enter through `omega` (as `sqrt(E I /
//! rho)`), through `1 / rho` and through `P`, so with `G = sum_j omega_j dW_j/domega_j =
//! sum_j c_j (Im(lambda_j Z_j') - Im Z_j)` (`Z' = dZ/dlambda`; `c_j` is proportional to
//! `1 / omega_j`):
//! `dW/dI = G / (2 I)`, `dW/dE = G / (2 E)`, `dW/drho = -G / (2 rho) - W / rho`,
//! `dW/dm_s = dW/dm_u = W / (m_s + m_u)`.

#![allow(dead_code)]

/// Gravitational acceleration, as in the model file.
pub const G: f64 = 9.81;

/// Steps between two direct evaluations of the rotating exponentials.
const REANCHOR: usize = 64;

/// The model's parameters (the model file's order: `L, I, zeta, E, rho, m_s, m_u, v`).
#[derive(Clone, Copy, Debug)]
pub struct Params {
    pub l: f64,
    pub i: f64,
    pub zeta: f64,
    pub e: f64,
    pub rho: f64,
    pub m_s: f64,
    pub m_u: f64,
    pub v: f64,
}

impl Params {
    /// From the eight values in the model file's order.
    pub fn from_slice(p: &[f64]) -> Self {
        Params {
            l: p[0],
            i: p[1],
            zeta: p[2],
            e: p[3],
            rho: p[4],
            m_s: p[5],
            m_u: p[6],
            v: p[7],
        }
    }

    /// With the five random parameters of the paper, `[I, E, rho, m_s, m_u]`, replaced.
    pub fn with_random(self, r: &[f64]) -> Self {
        Params {
            i: r[0],
            e: r[1],
            rho: r[2],
            m_s: r[3],
            m_u: r[4],
            ..self
        }
    }
}

/// A complex number as a pair, with the few operations needed.
#[derive(Clone, Copy, Debug)]
struct C(f64, f64);

impl C {
    #[inline(always)]
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    #[inline(always)]
    fn sub(self, o: C) -> C {
        C(self.0 - o.0, self.1 - o.1)
    }
    #[inline(always)]
    fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
    #[inline(always)]
    fn scale(self, s: f64) -> C {
        C(self.0 * s, self.1 * s)
    }
    #[inline(always)]
    fn conj(self) -> C {
        C(self.0, -self.1)
    }
    fn inv(self) -> C {
        let d = self.0 * self.0 + self.1 * self.1;
        C(self.0 / d, -self.1 / d)
    }
    /// `exp(self)`.
    fn exp(self) -> C {
        let m = self.0.exp();
        let (s, c) = self.1.sin_cos();
        C(m * c, m * s)
    }
}

/// What stays fixed over one mode.
struct Mode {
    /// The value's factor `c_j`.
    c: f64,
    lambda: C,
    omega_t: f64,
    a: C,
    b: C,
    /// `exp(i Omega dt)`, `exp(lambda dt)`.
    rot_u: C,
    rot_e: C,
}

impl Mode {
    fn new(p: &Params, x: f64, j: f64, dt: f64) -> Mode {
        let pi = std::f64::consts::PI;
        let k = j * pi / p.l;
        let omega = k * k * (p.e * p.i / p.rho).sqrt();
        let s = (1.0 - p.zeta * p.zeta).sqrt();
        let omega_d = omega * s;
        let lambda = C(-p.zeta * omega, omega_d);
        let omega_t = k * p.v;
        let weight = (p.m_s + p.m_u) * G;
        let c = -2.0 * weight * (k * x).sin() / (p.rho * p.l * omega_d);
        // A = 1/(2i (i Omega - lambda)), B = 1/(2i (-i Omega - lambda)); 2i z = (-2 z.im, 2 z.re)
        let two_i = |z: C| C(-2.0 * z.1, 2.0 * z.0);
        let a = two_i(C(-lambda.0, omega_t - lambda.1)).inv();
        let b = two_i(C(-lambda.0, -omega_t - lambda.1)).inv();
        Mode {
            c,
            lambda,
            omega_t,
            a,
            b,
            rot_u: C(0.0, omega_t * dt).exp(),
            rot_e: lambda.scale(dt).exp(),
        }
    }

    /// `Z` on the span at `t` from `u = e^{i Omega t}`, `e = e^{lambda t}`.
    #[inline(always)]
    fn on_span(&self, u: C, e: C) -> C {
        self.a
            .mul(u)
            .sub(self.b.mul(u.conj()))
            .sub(self.a.sub(self.b).mul(e))
    }

    /// `Z(T)` at the exit time `T`.
    fn at_exit(&self, t_exit: f64) -> C {
        self.on_span(
            C(0.0, self.omega_t * t_exit).exp(),
            self.lambda.scale(t_exit).exp(),
        )
    }
}

/// The value history `W(x, n dt)`, `n = 0..out.len()`, summed over modes `1..=modes`, into
/// `out`.
pub fn history(p: &Params, x: f64, dt: f64, modes: u32, out: &mut [f64]) {
    out.fill(0.0);
    let t_exit = p.l / p.v;
    let n_t = out.len();
    // the first grid point after the exit
    let n_exit = (0..n_t).find(|&n| n as f64 * dt > t_exit).unwrap_or(n_t);
    for j in 1..=modes {
        let m = Mode::new(p, x, f64::from(j), dt);
        let (mut u, mut e) = (C(1.0, 0.0), C(1.0, 0.0));
        for (n, w) in out[..n_exit].iter_mut().enumerate() {
            if n % REANCHOR == 0 {
                let t = n as f64 * dt;
                u = C(0.0, m.omega_t * t).exp();
                e = m.lambda.scale(t).exp();
            }
            *w += m.c * m.on_span(u, e).1;
            u = u.mul(m.rot_u);
            e = e.mul(m.rot_e);
        }
        let z_exit = m.at_exit(t_exit);
        let mut f = C(1.0, 0.0);
        for (k, w) in out[n_exit..].iter_mut().enumerate() {
            if k % REANCHOR == 0 {
                f = m.lambda.scale((n_exit + k) as f64 * dt - t_exit).exp();
            }
            *w += m.c * f.mul(z_exit).1;
            f = f.mul(m.rot_e);
        }
    }
}

/// The number of outputs per time of [`history_grad`]: the value and the derivatives in `I`,
/// `E`, `rho`, `m_s`, `m_u`.
pub const N_GRAD: usize = 6;

/// The value and gradient history into `out` (`[n][0]` the value, `[n][1..6]` the derivatives
/// in `I, E, rho, m_s, m_u`), `n = 0..out.len() / 6`. `scratch` holds two entries per time.
pub fn history_grad(
    p: &Params,
    x: f64,
    dt: f64,
    modes: u32,
    scratch: &mut Vec<f64>,
    out: &mut [f64],
) {
    let n_t = out.len() / N_GRAD;
    // W and G at every time
    scratch.clear();
    scratch.resize(2 * n_t, 0.0);
    let t_exit = p.l / p.v;
    let n_exit = (0..n_t).find(|&n| n as f64 * dt > t_exit).unwrap_or(n_t);
    for j in 1..=modes {
        let m = Mode::new(p, x, f64::from(j), dt);
        // dA/dlambda = 2i A^2, dB/dlambda = 2i B^2
        let two_i = |z: C| C(-2.0 * z.1, 2.0 * z.0);
        let da = two_i(m.a.mul(m.a));
        let db = two_i(m.b.mul(m.b));
        let amb = m.a.sub(m.b);
        let damb = da.sub(db);
        let deriv = |u: C, e: C, t: f64| {
            da.mul(u)
                .sub(db.mul(u.conj()))
                .sub(damb.mul(e))
                .sub(amb.mul(e).scale(t))
        };
        let (mut u, mut e) = (C(1.0, 0.0), C(1.0, 0.0));
        for (n, wg) in scratch[..2 * n_exit].chunks_exact_mut(2).enumerate() {
            let t = n as f64 * dt;
            if n % REANCHOR == 0 {
                u = C(0.0, m.omega_t * t).exp();
                e = m.lambda.scale(t).exp();
            }
            let z = m.on_span(u, e);
            let dz = deriv(u, e, t);
            wg[0] += m.c * z.1;
            wg[1] += m.c * (m.lambda.mul(dz).1 - z.1);
            u = u.mul(m.rot_u);
            e = e.mul(m.rot_e);
        }
        let ue = C(0.0, m.omega_t * t_exit).exp();
        let ee = m.lambda.scale(t_exit).exp();
        let z_exit = m.on_span(ue, ee);
        let dz_exit = deriv(ue, ee, t_exit);
        let mut f = C(1.0, 0.0);
        for (k, wg) in scratch[2 * n_exit..].chunks_exact_mut(2).enumerate() {
            let s = (n_exit + k) as f64 * dt - t_exit;
            if k % REANCHOR == 0 {
                f = m.lambda.scale(s).exp();
            }
            // Z = f Z(T), dZ/dlambda = s Z + f Z'(T)
            let z = f.mul(z_exit);
            let dz = z.scale(s).add(f.mul(dz_exit));
            wg[0] += m.c * z.1;
            wg[1] += m.c * (m.lambda.mul(dz).1 - z.1);
            f = f.mul(m.rot_e);
        }
    }
    let mass = p.m_s + p.m_u;
    for (row, wg) in out.chunks_exact_mut(N_GRAD).zip(scratch.chunks_exact(2)) {
        let (w, g) = (wg[0], wg[1]);
        row[0] = w;
        row[1] = g / (2.0 * p.i);
        row[2] = g / (2.0 * p.e);
        row[3] = -g / (2.0 * p.rho) - w / p.rho;
        row[4] = w / mass;
        row[5] = w / mass;
    }
}

/// First-order moments of the history over independent random `I, E, rho, m_s, m_u` with
/// standard deviations `sd`: the mean (the value at the means) and the SD `sqrt(sum_a (dW/da
/// sd_a)^2)` at each time, from [`history_grad`].
pub fn first_order(
    p: &Params,
    sd: &[f64; 5],
    x: f64,
    dt: f64,
    n_t: usize,
    modes: u32,
) -> (Vec<f64>, Vec<f64>) {
    let mut out = vec![0.0; n_t * N_GRAD];
    let mut scratch = Vec::new();
    history_grad(p, x, dt, modes, &mut scratch, &mut out);
    let mean = out.chunks_exact(N_GRAD).map(|r| r[0]).collect();
    let sdev = out
        .chunks_exact(N_GRAD)
        .map(|r| {
            r[1..]
                .iter()
                .zip(sd)
                .map(|(g, s)| (g * s) * (g * s))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    (mean, sdev)
}

/// Streaming mean and sum of squared deviations (Welford), merged by Chan's formula.
#[derive(Clone, Debug)]
pub struct Welford {
    pub count: u64,
    pub mean: Vec<f64>,
    pub m2: Vec<f64>,
}

impl Welford {
    pub fn new(n: usize) -> Self {
        Welford {
            count: 0,
            mean: vec![0.0; n],
            m2: vec![0.0; n],
        }
    }

    pub fn push(&mut self, y: &[f64]) {
        self.count += 1;
        let inv = 1.0 / self.count as f64;
        for ((m, s), &x) in self.mean.iter_mut().zip(&mut self.m2).zip(y) {
            let d = x - *m;
            *m += d * inv;
            *s += d * (x - *m);
        }
    }

    pub fn merge(&mut self, o: &Welford) {
        let (na, nb) = (self.count as f64, o.count as f64);
        let n = na + nb;
        if nb == 0.0 {
            return;
        }
        let mine = self.mean.iter_mut().zip(&mut self.m2);
        for ((m, s), (om, os)) in mine.zip(o.mean.iter().zip(&o.m2)) {
            let d = om - *m;
            *m += d * nb / n;
            *s += os + d * d * na * nb / n;
        }
        self.count += o.count;
    }

    /// The sample standard deviations (divisor `n - 1`).
    pub fn sd(&self) -> Vec<f64> {
        let d = (self.count.max(2) - 1) as f64;
        self.m2.iter().map(|s| (s / d).sqrt()).collect()
    }
}

/// Monte Carlo over `samples` draws of `[I, E, rho, m_s, m_u]` (`draw(i, out)` writes sample
/// `i`), the others at `base`: the streaming mean and variance of the value history at `n_t`
/// times, on `threads` threads (each a contiguous share of the samples, merged in order).
#[allow(clippy::too_many_arguments)]
pub fn monte_carlo(
    base: &Params,
    draw: &(dyn Fn(usize, &mut [f64]) + Sync),
    samples: usize,
    x: f64,
    dt: f64,
    n_t: usize,
    modes: u32,
    threads: usize,
) -> Welford {
    let threads = threads.max(1);
    let share = samples.div_ceil(threads);
    let parts: Vec<Welford> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|k| {
                s.spawn(move || {
                    let mut acc = Welford::new(n_t);
                    let mut w = vec![0.0; n_t];
                    let mut r = [0.0; 5];
                    for i in (k * share)..((k + 1) * share).min(samples) {
                        draw(i, &mut r);
                        history(&base.with_random(&r), x, dt, modes, &mut w);
                        acc.push(&w);
                    }
                    acc
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("yardstick thread"))
            .collect()
    });
    let mut total = Welford::new(n_t);
    for p in &parts {
        total.merge(p);
    }
    total
}
