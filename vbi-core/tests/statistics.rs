//! Tests across the statistics modules: moment methods against Monte Carlo, reproducibility
//! across thread counts, and the statistical behaviour of the sampler and of the intervals.

use nalgebra::DMatrix;

use vbi_core::stats::*;

/// Runs `f` in a fresh rayon pool of `threads` threads.
fn in_pool<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

/// Sample correlation of two columns.
fn correlation(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let syy: f64 = y.iter().map(|b| (b - my) * (b - my)).sum();
    sxy / (sxx * syy).sqrt()
}

#[test]
fn second_order_matches_monte_carlo_for_a_quadratic_in_correlated_gaussians() {
    // y = x1 x2 + 0.5 x1^2 - 2 x2 x3 + x3, three correlated Gaussian inputs
    let mu = [1.0, 2.0, -0.5];
    let sd = [0.3, 0.5, 0.4];
    let r = DMatrix::from_row_slice(3, 3, &[1.0, 0.5, -0.3, 0.5, 1.0, 0.2, -0.3, 0.2, 1.0]);
    let y = |x: &[f64]| x[0] * x[1] + 0.5 * x[0] * x[0] - 2.0 * x[1] * x[2] + x[2];
    let grad = [mu[1] + mu[0], mu[0] - 2.0 * mu[2], -2.0 * mu[1] + 1.0];
    let hess = DMatrix::from_row_slice(3, 3, &[1.0, 1.0, 0.0, 1.0, 0.0, -2.0, 0.0, -2.0, 0.0]);
    let cov = covariance(&sd, Some(&r)).expect("valid");
    let m = second_order(y(&mu), &grad, &hess, &cov);

    let dists = mu
        .iter()
        .zip(&sd)
        .map(|(&mean, &sd)| Dist::Normal { mean, sd })
        .collect();
    let s = Sampler::new(dists, Some(r), Design::Plain, 200_000, 2024).expect("valid");
    let mc = run(
        &s,
        1,
        |x, out| {
            out[0] = y(x);
            Ok(())
        },
        None,
    )
    .expect("run");
    assert_eq!(mc.accepted, 200_000);
    // A single fixed-seed run is checked against the 99.9% interval (the 95% one is widened by
    // 3.29/1.96), so that it fails for a wrong formula rather than one time in twenty; the
    // calibration of the 95% intervals is checked by the coverage test below.
    let widen = std_normal_quantile(0.9995) / mc::Z95;
    let diff = mc.mean[0] - m.mean;
    assert!(
        diff.abs() <= widen * mc.mean_ci95[0],
        "mean: second order {}, MC {} ± {}",
        m.mean,
        mc.mean[0],
        mc.mean_ci95[0]
    );
    let (lo95, hi95) = mc.sd_ci95[0];
    let half = widen * 0.5 * (hi95 - lo95);
    let (lo, hi) = (mc.sd[0] - half, mc.sd[0] + half);
    assert!(
        lo <= m.sd() && m.sd() <= hi,
        "sd: second order {}, MC {} in ({lo}, {hi})",
        m.sd(),
        mc.sd[0]
    );
    // the first-order variance alone is outside the interval: the Hessian term matters here
    let first = first_order(y(&mu), &grad, &cov);
    assert!(
        first.sd() < lo,
        "first-order sd {} vs ({lo}, {hi})",
        first.sd()
    );
}

#[test]
fn monte_carlo_is_bit_identical_across_thread_counts() {
    let r = DMatrix::from_row_slice(2, 2, &[1.0, 0.4, 0.4, 1.0]);
    let dists = vec![
        Dist::LogNormal {
            mean: 1600.0,
            sd: 160.0,
        },
        Dist::Normal {
            mean: 0.05,
            sd: 0.02,
        },
    ];
    for design in [Design::Plain, Design::LatinHypercube] {
        let s = Sampler::new(dists.clone(), Some(r.clone()), design, 10_001, 77).expect("valid");
        let model = |x: &[f64], out: &mut [f64]| {
            if x[1] <= 0.0 {
                return Err(format!("zeta = {} <= 0", x[1]));
            }
            out[0] = (x[0] * x[1]).sin() / x[1];
            out[1] = x[0].ln() * x[1].sqrt();
            out[2] = x[0] * 1e-3 + x[1];
            Ok(())
        };
        let one = in_pool(1, || run(&s, 3, model, None)).expect("run");
        let two = in_pool(2, || run(&s, 3, model, None)).expect("run");
        let four = in_pool(4, || run(&s, 3, model, None)).expect("run");
        assert!(one.rejected > 0);
        for other in [&two, &four] {
            assert_eq!(one.accepted, other.accepted);
            assert_eq!(one.rejections, other.rejections);
            let bits = |v: &McResult| -> Vec<u64> {
                v.mean
                    .iter()
                    .chain(&v.sd)
                    .chain(&v.mean_ci95)
                    .chain(v.sd_ci95.iter().flat_map(|(a, b)| [a, b]))
                    .map(|x| x.to_bits())
                    .collect()
            };
            assert_eq!(bits(&one), bits(other));
        }
        // and the samples themselves, drawn in any order on any thread
        let collect = |threads: usize| -> Vec<u64> {
            in_pool(threads, || {
                use rayon::prelude::*;
                (0..s.n_samples())
                    .into_par_iter()
                    .rev()
                    .flat_map_iter(|i| {
                        let mut x = [0.0; 2];
                        s.sample(i, &mut x);
                        x.map(f64::to_bits)
                    })
                    .collect()
            })
        };
        assert_eq!(collect(1), collect(2));
    }
}

#[test]
fn lognormal_samples_have_the_requested_mean_and_sd() {
    for (design, seed) in [(Design::Plain, 1), (Design::LatinHypercube, 2)] {
        let d = Dist::LogNormal {
            mean: 1600.0,
            sd: 320.0,
        };
        let s = Sampler::new(vec![d], None, design, 100_000, seed).expect("valid");
        let mc = run(
            &s,
            1,
            |x, out| {
                out[0] = x[0];
                Ok(())
            },
            None,
        )
        .expect("run");
        assert!(
            (mc.mean[0] - 1600.0).abs() <= mc.mean_ci95[0],
            "{design:?}: mean {} ± {}",
            mc.mean[0],
            mc.mean_ci95[0]
        );
        let (lo, hi) = mc.sd_ci95[0];
        assert!(
            lo <= 320.0 && 320.0 <= hi,
            "{design:?}: sd {} in ({lo}, {hi})",
            mc.sd[0]
        );
        // a lognormal is positive
        assert!(mc.accepted == 100_000);
    }
}

#[test]
fn correlated_samples_reproduce_the_correlation() {
    let r = DMatrix::from_row_slice(3, 3, &[1.0, 0.7, -0.4, 0.7, 1.0, -0.1, -0.4, -0.1, 1.0]);
    let n = 50_000;
    // normal marginals: the inputs' correlation; lognormal marginals: that of their logarithms
    let cases = [
        (Design::Plain, false),
        (Design::LatinHypercube, false),
        (Design::Plain, true),
    ];
    for (case, (design, lognormal)) in cases.into_iter().enumerate() {
        let dists: Vec<Dist> = (0..3)
            .map(|k| {
                let mean = 10.0 * (k + 1) as f64;
                if lognormal {
                    Dist::LogNormal { mean, sd: 3.0 }
                } else {
                    Dist::Normal { mean, sd: 3.0 }
                }
            })
            .collect();
        let s = Sampler::new(dists, Some(r.clone()), design, n, 10 + case as u64).expect("valid");
        let mut cols: Vec<Vec<f64>> = (0..3).map(|_| Vec::with_capacity(n)).collect();
        let mut x = [0.0; 3];
        for i in 0..n {
            s.sample(i, &mut x);
            for (c, &v) in cols.iter_mut().zip(&x) {
                c.push(if lognormal { v.ln() } else { v });
            }
        }
        // Fisher z interval, Bonferroni-adjusted for the three pairs (familywise 95%)
        let half = std_normal_quantile(1.0 - 0.05 / 6.0) / ((n - 3) as f64).sqrt();
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            let rho = correlation(&cols[i], &cols[j]);
            assert!(
                (rho.atanh() - r[(i, j)].atanh()).abs() <= half,
                "case {case}: r({i},{j}) = {rho}, expected {}",
                r[(i, j)]
            );
        }
    }
}

#[test]
fn confidence_intervals_cover_the_truth_about_95_percent_of_the_time() {
    // y = 2 x1 + x2 with x1 ~ N(1, 0.5), x2 ~ N(-3, 2): mean -1, sd sqrt(1 + 4) = sqrt(5)
    let dists = vec![
        Dist::Normal { mean: 1.0, sd: 0.5 },
        Dist::Normal {
            mean: -3.0,
            sd: 2.0,
        },
    ];
    let (true_mean, true_sd) = (-1.0, 5f64.sqrt());
    let runs = 200;
    let (mut mean_hits, mut sd_hits) = (0, 0);
    for seed in 0..runs {
        let s = Sampler::new(dists.clone(), None, Design::Plain, 200, seed).expect("valid");
        let mc = run(
            &s,
            1,
            |x, out| {
                out[0] = 2.0 * x[0] + x[1];
                Ok(())
            },
            None,
        )
        .expect("run");
        if (mc.mean[0] - true_mean).abs() <= mc.mean_ci95[0] {
            mean_hits += 1;
        }
        let (lo, hi) = mc.sd_ci95[0];
        if lo <= true_sd && true_sd <= hi {
            sd_hits += 1;
        }
    }
    let share = |hits: i32| f64::from(hits) / runs as f64;
    assert!(
        (0.85..=0.99).contains(&share(mean_hits)),
        "mean CI coverage {}",
        share(mean_hits)
    );
    assert!(
        (0.85..=0.99).contains(&share(sd_hits)),
        "sd CI coverage {}",
        share(sd_hits)
    );
}
