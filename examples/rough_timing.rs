//! Rough timings of the rough-road evaluations (the criterion benches are the reference):
//! `cargo run --release --example rough_timing`.
use std::time::Instant;
use vbi::models::rough_road as rr;
use vbi_core::oracle::evaluate_expanded;
use vbi_core::road::{Profile, Psd, SynthesisOptions};
use vbi_core::{evaluate, Order, Request};
fn ms(t0: Instant, n: usize) -> f64 {
    t0.elapsed().as_secs_f64() * 1e3 / n as f64
}
fn main() {
    let p = rr::PLAN.means();
    let times: Vec<f64> = (0..=800).map(|k| k as f64 * 0.01).collect();
    let road = Profile::synthesize(&Psd::paper(), &SynthesisOptions::for_span(40.0, 1)).unwrap();
    let max_order = if std::env::args().any(|a| a == "--order0") {
        1
    } else {
        2
    };
    for order in Order::ALL.into_iter().take(max_order) {
        let n = 5;
        let t0 = Instant::now();
        let mut h = None;
        for _ in 0..n {
            h = Some(
                evaluate(
                    &rr::MODEL,
                    &Request::new(&p, 20.0, &times, 10)
                        .with_order(order)
                        .with_road(Some(&road)),
                )
                .unwrap(),
            );
        }
        println!(
            "bank, full road, order {}: {:.3} ms",
            order.index(),
            ms(t0, n)
        );
        if std::env::args().any(|a| a == "--check") {
            let e = evaluate_expanded(
                &rr::MODEL,
                &Request::new(&p, 20.0, &times, 10)
                    .with_order(order)
                    .with_road(Some(&road)),
            )
            .unwrap();
            let h = h.unwrap();
            let scale = e.data.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let err = h
                .data
                .iter()
                .zip(&e.data)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            println!("  vs expanded: max abs diff {err:e}, scale {scale:e}");
        }
    }
    if std::env::args().any(|a| a == "--sample") {
        // one Monte Carlo sample: the fast sums (FFT on the comb of rates) and the exact path
        let req = Request::new(&p, 20.0, &times, 10).with_road(Some(&road));
        let mut outs = Vec::new();
        for (name, mut ws) in [
            ("fast", vbi_core::Workspace::default()),
            (
                "exact",
                vbi_core::Workspace::default().with_exact_road_sums(),
            ),
        ]
        .into_iter()
        .take(if std::env::args().any(|a| a == "--fast") {
            1
        } else {
            2
        }) {
            let mut out = vec![0.0; times.len()];
            let n = 40;
            let t0 = Instant::now();
            for _ in 0..n {
                vbi_core::evaluate_into(&rr::MODEL, &req, &mut ws, &mut out).unwrap();
            }
            println!(
                "one Monte Carlo sample (sequential, {name}): {:.3} ms",
                ms(t0, n)
            );
            outs.push(out);
        }
        if outs.len() < 2 {
            return;
        }
        let scale = outs[1].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = outs[0]
            .iter()
            .zip(&outs[1])
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        println!(
            "  fast vs exact: max abs diff {err:e}, relative to the largest {:e}",
            err / scale
        );
        return;
    }
    let n = 10;
    let t0 = Instant::now();
    let mut pm = None;
    for _ in 0..n {
        pm = Some(
            vbi_core::road::phase::phase_moments(
                &rr::MODEL,
                &Request::new(&p, 20.0, &times, 10),
                &road,
            )
            .unwrap(),
        );
    }
    println!(
        "phase_moments: {:.3} ms  sd(400)={}",
        ms(t0, n),
        pm.unwrap().var[400].sqrt()
    );
}
