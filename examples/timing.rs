//! Rough timings of the response evaluation (the criterion benches are the reference):
//! `cargo run --release --example timing [order]`.
use std::time::Instant;
use vbi::models::smooth_road as sr;
use vbi_core::{Order, Request};
fn main() {
    let only: Option<usize> = std::env::args().nth(1).and_then(|a| a.parse().ok());
    let p = sr::Params::default().to_array();
    let times: Vec<f64> = (0..=800).map(|k| k as f64 * 0.01).collect();
    for order in Order::ALL {
        if only.is_some_and(|o| o != order.index()) {
            continue;
        }
        let n = if order == Order::Hessian { 20 } else { 100 };
        let t0 = Instant::now();
        for _ in 0..n {
            std::hint::black_box(
                vbi_core::evaluate(
                    &sr::MODEL,
                    &Request::new(&p, 20.0, &times, 10).with_order(order),
                )
                .unwrap(),
            );
        }
        println!(
            "order {}: {:.3} ms",
            order.index(),
            t0.elapsed().as_secs_f64() * 1e3 / n as f64
        );
    }
}
