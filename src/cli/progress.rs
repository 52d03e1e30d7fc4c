//! A Monte Carlo progress bar on stderr: drawn only when stderr is a terminal, and only once the
//! run has lasted more than a second (short runs stay silent).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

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
        let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::hidden());
        if let Ok(style) =
            ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} samples, {eta} left")
        {
            bar.set_style(style.progress_chars("=> "));
        }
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
}

/// Runs `f` with a progress callback for `total` samples labelled `message` (a [`Progress`] bar,
/// removed afterwards), or with none when `enabled` is false.
pub fn with_progress<T>(
    enabled: bool,
    total: usize,
    message: &str,
    f: impl FnOnce(Option<&(dyn Fn(usize) + Sync)>) -> T,
) -> T {
    if !enabled {
        return f(None);
    }
    let bar = Progress::new(total, message);
    let update = |n: usize| bar.update(n);
    let out = f(Some(&update));
    bar.finish();
    out
}
