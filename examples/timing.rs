//! Rough timings of the response evaluation (the criterion benches are the reference):
//! `cargo run --release --example timing [order]`.
use std::time::Instant;
use vbi::models::smooth_road as sr;
fn main() {
    let only: Option<usize> = std::env::args().nth(1).and_then(|a| a.parse().ok());
    let p = sr::Params::default().to_array();
    let times: Vec<f64> = (0..=800).map(|k| k as f64 * 0.01).collect();
    for order in 0..3 {
        if only.is_some_and(|o| o != order) {
            continue;
        }
        let n = if order == 2 { 20 } else { 100 };
        let t0 = Instant::now();
        for _ in 0..n {
            std::hint::black_box(
                vbi_core::eval::evaluate(&sr::MODEL, order, &p, 20.0, &times, 10).unwrap(),
            );
        }
        println!(
            "order {order}: {:.3} ms",
            t0.elapsed().as_secs_f64() * 1e3 / n as f64
        );
    }
}
