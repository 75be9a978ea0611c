//! Progress reporting: an indicatif bar on a terminal, plain periodic lines otherwise.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// How often a non-terminal run logs a line.
const LOG_EVERY: Duration = Duration::from_secs(5);

pub struct Progress {
    label: &'static str,
    unit: &'static str,
    total: u64,
    done: AtomicU64,
    start: Instant,
    bar: Option<ProgressBar>,
    last_log: Mutex<Instant>,
    quiet: bool,
}

impl Progress {
    /// `quiet` silences everything (used by tests and `--quiet`).
    pub fn new(label: &'static str, unit: &'static str, total: u64, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar = ProgressBar::new(total);
            let style = ProgressStyle::with_template(&format!(
                "{label} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}} {unit} ({{per_sec}}, eta {{eta}})"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style);
            bar
        });
        Progress { label, unit, total, done: AtomicU64::new(0), start: Instant::now(), bar, last_log: Mutex::new(Instant::now()), quiet }
    }

    pub fn inc(&self, n: u64) {
        let done = self.done.fetch_add(n, Ordering::Relaxed) + n;
        if let Some(bar) = &self.bar {
            bar.inc(n);
            return;
        }
        if self.quiet {
            return;
        }
        let Ok(mut last) = self.last_log.lock() else { return };
        if last.elapsed() >= LOG_EVERY {
            *last = Instant::now();
            let secs = self.start.elapsed().as_secs_f64();
            eprintln!(
                "[{}] {done}/{} {} ({:.1}%), {:.0} {}/s",
                self.label,
                self.total,
                self.unit,
                100.0 * done as f64 / self.total.max(1) as f64,
                done as f64 / secs.max(1e-9),
                self.unit
            );
        }
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
