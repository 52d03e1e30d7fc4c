//! The parser and the whole engine never panic on damaged models (proptest: random mutations of
//! the smooth-road model and of the quarter car; 128 and 64 cases a run, fresh ones each run,
//! `VBI_FUZZ_CASES=N` for N of each in a longer session), and pathological models (a 10 000-deep `let`
//! chain, a high power of a long sum) neither crash the process nor hang it (each run in a child
//! process with a time limit).

use proptest::prelude::*;
use vbi_core::Engine;
use vbi_test_utils::SMOOTH_ROAD;

/// Fragments a mutation may insert: the language's tokens, pieces of valid syntax, extreme
/// numbers and odd characters.
const FRAGMENTS: &[&str] = &[
    "tau",
    "t",
    "j",
    "x",
    "L",
    "v",
    "pi",
    "g",
    "omega",
    "P",
    "^",
    "^2",
    "^-1",
    "^0.5",
    "*",
    "/",
    "+",
    "-",
    "(",
    ")",
    ",",
    "=",
    "<",
    "<=",
    "min(t, ",
    "max(",
    "integral(tau, 0, t, ",
    "sum(j, ",
    "exp(",
    "ln(",
    "sqrt(",
    "sin(",
    "cos(",
    "0",
    "1",
    "1e308",
    "1e-320",
    "-0",
    "param q = 1 cov 0.1\n",
    "let",
    "response",
    "require x > 0\n",
    "const",
    "input",
    "index k\n",
    "cov",
    "sd -1",
    "lognormal",
    "normal",
    "[m]",
    "#",
    "\n",
    "\t",
    " ",
    "é",
    "\u{0}",
    "🙂",
    "\"",
    "..",
    "e",
    "1.",
    ".5",
    "'",
    "''",
    "q[j]",
    "[j]",
    "ys'",
    "state ys [m]\n",
    "state q[j]\n",
    "equation ys'' = ",
    "equation q[j]'' = ",
    "within(v*t, 0, ",
    "response F = ys\n",
];

/// The quarter car coupled to the bridge: states, equations, primes, `q[j]`, `within`.
const QUARTER_CAR: &str = include_str!("../../model/quarter_car.vbi");

#[derive(Clone, Debug)]
enum Mutation {
    Delete { at: usize, len: usize },
    Insert { at: usize, text: &'static str },
    Replace { at: usize, with: char },
    DuplicateLine { line: usize },
    DeleteLine { line: usize },
    SwapLines { a: usize, b: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let at = 0usize..4000;
    let line = 0usize..70;
    prop_oneof![
        (at.clone(), 1usize..12).prop_map(|(at, len)| Mutation::Delete { at, len }),
        (at.clone(), proptest::sample::select(FRAGMENTS))
            .prop_map(|(at, text)| Mutation::Insert { at, text }),
        (at, any::<char>()).prop_map(|(at, with)| Mutation::Replace { at, with }),
        line.clone()
            .prop_map(|line| Mutation::DuplicateLine { line }),
        line.clone().prop_map(|line| Mutation::DeleteLine { line }),
        (line.clone(), line).prop_map(|(a, b)| Mutation::SwapLines { a, b }),
    ]
}

fn apply(src: &str, m: &Mutation) -> String {
    let mut chars: Vec<char> = src.chars().collect();
    let n = chars.len();
    let mut lines: Vec<String> = src.lines().map(str::to_string).collect();
    let nl = lines.len().max(1);
    match *m {
        Mutation::Delete { at, len } => {
            let at = at % (n + 1);
            chars.drain(at..(at + len).min(n));
        }
        Mutation::Insert { at, text } => {
            let at = at % (n + 1);
            chars.splice(at..at, text.chars());
        }
        Mutation::Replace { at, with } if n > 0 => chars[at % n] = with,
        Mutation::Replace { .. } => {}
        Mutation::DuplicateLine { line } if !lines.is_empty() => {
            let l = lines[line % nl].clone();
            lines.insert(line % nl, l);
            return lines.join("\n");
        }
        Mutation::DeleteLine { line } if !lines.is_empty() => {
            lines.remove(line % nl);
            return lines.join("\n");
        }
        Mutation::SwapLines { a, b } if !lines.is_empty() => {
            lines.swap(a % nl, b % nl);
            return lines.join("\n");
        }
        _ => {}
    }
    chars.into_iter().collect()
}

/// Everything the engine does with a model file: parse and check, build, differentiate, lower,
/// generate code (with the `codegen` feature), print, and evaluate the response and its derivatives from the interpreted
/// kernels. Any panic fails the property.
fn run_engine(src: &str) {
    let _ = vbi_core::syntax::parse_model(src, "m.vbi");
    let Ok(engine) = Engine::from_source(src, "m.vbi") else {
        return;
    };
    let outputs = engine.outputs();
    let _ = vbi_core::symbolic::print::listing(&engine.ir().graph, &outputs, false);
    let _ = vbi_core::symbolic::print::listing(&engine.ir().graph, &outputs, true);
    #[cfg(feature = "codegen")]
    let _ = vbi_core::codegen::module::items(&engine, None);
    let p = engine.plan().means();
    let x = engine.plan().param_index("L").map_or(1.0, |i| p[i] / 2.0);
    let _ = vbi_core::evaluate(
        &engine,
        &vbi_core::Request::new(&p, x, &[0.0, 0.5, 4.0, 9.0], 3)
            .with_order(vbi_core::Order::Hessian),
    );
}

/// The number of cases of a fuzz property: `VBI_FUZZ_CASES` if set, else `default` (each case
/// takes the model through the whole engine, code generation and a Hessian evaluation, so the
/// default keeps the test suite's run short; every run draws new cases).
fn fuzz_cases(default: u32) -> u32 {
    std::env::var("VBI_FUZZ_CASES")
        .ok()
        .and_then(|n| n.parse().ok())
        .unwrap_or(default)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: fuzz_cases(128), ..ProptestConfig::default() })]

    /// (c) random damage to the smooth-road model never makes the parser or the engine panic.
    #[test]
    fn damaged_models_do_not_panic(ms in proptest::collection::vec(mutation(), 1..4)) {
        let src = ms.iter().fold(SMOOTH_ROAD.to_string(), |s, m| apply(&s, m));
        run_engine(&src);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: fuzz_cases(64), ..ProptestConfig::default() })]

    /// Random damage to a coupled model (the quarter car) never makes the parser or the engine
    /// panic.
    #[test]
    fn damaged_coupled_models_do_not_panic(ms in proptest::collection::vec(mutation(), 1..4)) {
        let src = ms.iter().fold(QUARTER_CAR.to_string(), |s, m| apply(&s, m));
        run_engine(&src);
    }
}

/// The unmutated model goes through [`run_engine`] and evaluates (so (c) exercises the whole
/// pipeline, not only the parser's error paths).
#[test]
fn the_smooth_road_model_goes_through_the_whole_engine() {
    let engine = Engine::from_source(SMOOTH_ROAD, "smooth_road.vbi").expect("the model compiles");
    let p = engine.plan().means();
    let h = vbi_core::evaluate(
        &engine,
        &vbi_core::Request::new(&p, 20.0, &[0.0, 0.5, 4.0, 9.0], 3)
            .with_order(vbi_core::Order::Hessian),
    )
    .expect("evaluates at the means");
    assert_eq!(h.n_out, 1 + 8 + 36);
    assert_eq!(h.row(0)[0], 0.0);
    // the midspan deflects downwards under the vehicle: millimetres, not metres
    assert!(h.row(2)[0] < 0.0 && h.row(2)[0] > -0.1, "{:?}", h.row(2));
    run_engine(SMOOTH_ROAD);
}

/// A mutation that keeps the model valid (here: a factor `v/v` and a renamed quantity) still
/// goes through the whole engine: the mutation test is not only about broken files.
#[test]
fn valid_variants_go_through_the_whole_engine() {
    let src = SMOOTH_ROAD
        .replace(
            "let P       = (m_s + m_u) * g",
            "let P = (m_s + m_u) * g * v / v",
        )
        .replace("Omega", "Om");
    assert!(Engine::from_source(&src, "m.vbi").is_ok());
    run_engine(&src);
}

/// Runs the `#[ignore]`d test `name` of this binary in a child process (so that a stack
/// overflow, which aborts the process, or a runaway computation cannot take the other tests
/// with it) and waits at most `limit`. Returns how the child ended.
fn in_child_process(name: &str, limit: std::time::Duration) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut child = std::process::Command::new(exe)
        .args(["--exact", name, "--ignored", "--test-threads=1"])
        .env(CHILD_ENV, name)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .map_err(|e| e.to_string())?;
    let start = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            return if status.success() {
                Ok(())
            } else {
                Err(format!("the engine crashed: {status}"))
            };
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("the engine did not finish within {limit:?}"));
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// Set to the name of the child test that should actually run (the child tests do nothing
/// when they are run directly, e.g. by `cargo test -- --ignored`).
const CHILD_ENV: &str = "VBI_ENGINE_PROPS_CHILD";

/// A chain of 10 000 `let`s, each the `sin` of the previous one: every `let` is shallow, so the
/// parser's nesting limit does not apply, but the DAG is 10 000 deep. The engine must answer
/// (compile it or report an error), not overflow its stack (which aborts the process).
#[test]
fn deep_let_chains_do_not_crash_the_engine() {
    in_child_process("child_deep_let_chain", std::time::Duration::from_secs(30)).unwrap();
}

#[test]
#[ignore = "run by deep_let_chains_do_not_crash_the_engine in a child process"]
fn child_deep_let_chain() {
    if std::env::var(CHILD_ENV).as_deref() != Ok("child_deep_let_chain") {
        return;
    }
    let mut src = String::from("param a = 2 cov 0.1\ninput x\ninput t\nindex j\nlet q0 = a\n");
    for k in 1..10_000 {
        src.push_str(&format!("let q{k} = sin(q{})\n", k - 1));
    }
    src.push_str(
        "response W = sum(j, sin(j*x) * q9999 * integral(tau, 0, t, exp(-a*(t - tau))))\n",
    );
    let _ = Engine::from_source(&src, "deep.vbi");
}

/// An integrand that is a power of a sum of five terms: the lowering multiplies out
/// `(a + tau + sin(tau) + cos(tau) + exp(tau))^16` term by term, 5^16 products before like
/// terms are merged. The engine must answer in reasonable time (or refuse the model).
#[test]
fn powers_of_long_sums_do_not_hang_the_engine() {
    in_child_process(
        "child_power_of_a_long_sum",
        std::time::Duration::from_secs(20),
    )
    .unwrap();
}

#[test]
#[ignore = "run by powers_of_long_sums_do_not_hang_the_engine in a child process"]
fn child_power_of_a_long_sum() {
    if std::env::var(CHILD_ENV).as_deref() != Ok("child_power_of_a_long_sum") {
        return;
    }
    let src = "param a = 2 cov 0.1\ninput x\ninput t\nindex j\n\
               response W = sum(j, sin(j*x) * integral(tau, 0, t, \
               (a + tau + sin(tau) + cos(tau) + exp(tau))^16))\n";
    let _ = Engine::from_source(src, "power.vbi");
}

/// The child-process harness itself: a model that compiles quickly passes.
#[test]
fn child_process_harness_passes_a_quick_model() {
    in_child_process("child_quick_model", std::time::Duration::from_secs(30)).unwrap();
}

#[test]
#[ignore = "run by child_process_harness_passes_a_quick_model in a child process"]
fn child_quick_model() {
    if std::env::var(CHILD_ENV).as_deref() != Ok("child_quick_model") {
        return;
    }
    Engine::from_source(SMOOTH_ROAD, "smooth_road.vbi").expect("the model compiles");
}
