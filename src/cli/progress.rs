//! Progress of long work on a terminal: a bar on stderr while it runs,
//! cleared when it ends; nothing at all when stderr is not a terminal (a
//! pipe, a log file, CI), so scripts read only the results.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Steps of a bar that follows a fraction.
const STEPS: u64 = 1000;

/// A progress bar, or nothing where no one watches.
pub struct Bar(Option<ProgressBar>);

impl Bar {
    /// A bar of `len` steps saying `what`, on a terminal's stderr only.
    pub fn new(len: u64, what: &str) -> Self {
        if !std::io::stderr().is_terminal() {
            return Self(None);
        }
        let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template(
            "{msg:>20} [{bar:30}] {percent:>3}% {elapsed_precise} (eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        bar.set_style(style);
        bar.set_message(what.to_owned());
        bar.enable_steady_tick(Duration::from_millis(200));
        Self(Some(bar))
    }

    /// Says what is being done now.
    pub fn say(&self, what: &str) {
        if let Some(b) = &self.0 {
            b.set_message(what.to_owned());
        }
    }

    pub fn inc(&self, n: u64) {
        if let Some(b) = &self.0 {
            b.inc(n);
        }
    }

    /// Prints a line above the bar (or plainly, with no bar).
    pub fn println(&self, line: &str) {
        match &self.0 {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.0 {
            b.finish_and_clear();
        }
    }
}

/// Runs `work` while a bar follows `fraction` (0–1), read every 100 ms.
pub fn follow<T>(what: &str, fraction: impl Fn() -> f64 + Sync, work: impl FnOnce() -> T) -> T {
    let bar = Bar::new(STEPS, what);
    if bar.0.is_none() {
        return work();
    }
    let done = std::sync::atomic::AtomicBool::new(false);
    let out = std::thread::scope(|scope| {
        scope.spawn(|| {
            let mut shown = 0;
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                let now = (fraction().clamp(0.0, 1.0) * STEPS as f64) as u64;
                if now > shown {
                    bar.inc(now - shown);
                    shown = now;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        });
        let out = work();
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        out
    });
    bar.finish();
    out
}
