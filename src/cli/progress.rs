//! Progress bars on stderr (Monte Carlo samples, the moment methods' modes): drawn only when
//! stderr is a terminal, and only once the run has lasted more than a second (short runs stay
//! silent).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use vbi_core::analysis::Method;

/// Delay before the bar appears.
const DELAY: Duration = Duration::from_secs(1);

/// A progress bar that stays hidden unless the run is long and stderr is a terminal.
pub struct Progress {
    bar: ProgressBar,
    start: Instant,
    enabled: bool,
    shown: AtomicBool,
}

impl Progress {
    /// A bar for `total` samples labelled `message`.
    pub fn new(total: usize, message: &str) -> Self {
        Self::counting(total, "samples", message)
    }

    /// A bar for `total` of `unit` (`"speeds"`) labelled `message`.
    pub fn counting(total: usize, unit: &str, message: &str) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::hidden());
        set_style(&bar, unit);
        bar.set_message(message.to_string());
        Progress {
            bar,
            start: Instant::now(),
            enabled: std::io::stderr().is_terminal(),
            shown: AtomicBool::new(false),
        }
    }

    /// Reports `done` samples.
    pub fn update(&self, done: usize) {
        if !self.enabled {
            return;
        }
        if !self.shown.load(Ordering::Relaxed) && self.start.elapsed() > DELAY {
            self.shown.store(true, Ordering::Relaxed);
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        self.bar.set_position(done as u64);
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }

    /// Starts over for `total` units (`"modes"`, `"samples"`) labelled `message`: the next stage
    /// of a run (the delay before the bar appears still counts from the run's start).
    fn restart(&self, total: usize, unit: &str, message: &str) {
        set_style(&self.bar, unit);
        self.bar.set_message(message.to_string());
        self.bar.set_length(total as u64);
        self.bar.reset();
    }
}

/// `message [bar] done/total unit, time left`.
fn set_style(bar: &ProgressBar, unit: &str) {
    let template = format!("{{msg}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{eta}} left");
    if let Ok(style) = ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("=> "));
    }
}

/// One bar for a study's methods run one after the other: each method restarts it with its own
/// label and total (modes for the moment methods, samples for Monte Carlo).
struct Stages {
    bar: Progress,
    current: Mutex<Option<Method>>,
}

impl Stages {
    /// Reports `done` out of `total` for `method`.
    fn update(&self, method: Method, done: usize, total: usize) {
        if !self.bar.enabled {
            return;
        }
        if let Ok(mut current) = self.current.lock() {
            if *current != Some(method) {
                *current = Some(method);
                let unit = match method {
                    Method::MonteCarlo => "samples",
                    Method::Sobol => "rows",
                    _ => "modes",
                };
                self.bar.restart(total, unit, method.label());
            }
        }
        self.bar.update(done);
    }
}

/// Runs `f` with a progress callback `(method, done, total)` for a study's methods (one bar,
/// labelled with the running method, removed afterwards), or with none when `enabled` is false.
pub fn with_stages<T>(
    enabled: bool,
    f: impl FnOnce(Option<&(dyn Fn(Method, usize, usize) + Sync)>) -> T,
) -> T {
    if !enabled {
        return f(None);
    }
    let stages = Stages {
        bar: Progress::new(0, ""),
        current: Mutex::new(None),
    };
    let update = |m: Method, done: usize, total: usize| stages.update(m, done, total);
    let out = f(Some(&update));
    stages.bar.finish();
    out
}

/// Runs `f` with a progress callback for `total` samples labelled `message` (a [`Progress`] bar,
/// removed afterwards), or with none when `enabled` is false.
pub fn with_progress<T>(
    enabled: bool,
    total: usize,
    message: &str,
    f: impl FnOnce(Option<&(dyn Fn(usize) + Sync)>) -> T,
) -> T {
    with_progress_of(enabled, total, "samples", message, f)
}

/// [`with_progress`] counting `unit` (`"speeds"`) instead of samples.
pub fn with_progress_of<T>(
    enabled: bool,
    total: usize,
    unit: &str,
    message: &str,
    f: impl FnOnce(Option<&(dyn Fn(usize) + Sync)>) -> T,
) -> T {
    if !enabled {
        return f(None);
    }
    let bar = Progress::counting(total, unit, message);
    let update = |n: usize| bar.update(n);
    let out = f(Some(&update));
    bar.finish();
    out
}
