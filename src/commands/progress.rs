//! A progress bar on stderr for long runs and sweeps: redrawn in place on a terminal, silent
//! otherwise (logs and pipes get the per-item lines their callers print instead).

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use xpdcs_runtime::Progress;

/// Counters of completed cycles, one per run, each at its run's rate (a network sweep's
/// cells run at different rates).
#[derive(Debug)]
pub struct Bar<'a> {
    pub counters: &'a [Progress],
    /// Each counter's run: its control rate (Hz) and simulated seconds.
    pub runs: Vec<(f64, f64)>,
}

impl Bar<'_> {
    fn line(&self, started: Instant) -> String {
        let (mut cycles, mut done) = (0u64, 0.0);
        for (c, (rate, _)) in self.counters.iter().zip(&self.runs) {
            let n = c.load(Ordering::Relaxed);
            cycles += n;
            done += n as f64 / rate;
        }
        let total_s: f64 = self.runs.iter().map(|(_, s)| s).sum();
        // Wall time goes with cycles, not simulated seconds: the fraction and its ETA count
        // cycles (a second at 25.6 kHz takes 32 times one at 800 Hz).
        let total_cycles: f64 = self.runs.iter().map(|(rate, s)| rate * s).sum();
        let fraction = (cycles as f64 / total_cycles.max(1.0)).min(1.0);
        let width = 30;
        let filled = (fraction * width as f64).round() as usize;
        let elapsed = started.elapsed().as_secs_f64();
        let eta = if fraction > 0.0 {
            format!("{:.0} s left", elapsed * (1.0 - fraction) / fraction)
        } else {
            "starting".to_string()
        };
        format!(
            "\r[{}{}] {:>3.0}%  {:.0}/{:.0} simulated s  {elapsed:.0} s  {eta}  ",
            "#".repeat(filled),
            ".".repeat(width - filled),
            fraction * 100.0,
            done,
            total_s,
        )
    }

    /// Redraw every 200 ms until `finished` is set; then clear the line.
    pub fn show_until(&self, finished: &AtomicBool) {
        let mut stderr = std::io::stderr();
        if !stderr.is_terminal() {
            return;
        }
        let started = Instant::now();
        while !finished.load(Ordering::Relaxed) {
            let _ = write!(stderr, "{}", self.line(started));
            let _ = stderr.flush();
            std::thread::sleep(Duration::from_millis(200));
        }
        let _ = write!(stderr, "\r{}\r", " ".repeat(90));
    }
}

/// Run `work` with a progress bar over `counters` beside it.
pub fn with_bar<T>(bar: Bar<'_>, work: impl FnOnce() -> T) -> T {
    let finished = AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| bar.show_until(&finished));
        let result = work();
        finished.store(true, Ordering::Relaxed);
        result
    })
}
