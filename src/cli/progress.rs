//! A one-line progress bar on stderr, drawn only when stderr is a terminal (logs and tests
//! stay clean): a study's cases, a virtual run's rig seconds. Workers call `tick` (one more)
//! or `set` (so many done) from any thread; redraws are throttled.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const WIDTH: usize = 30;
const REDRAW: Duration = Duration::from_millis(100);

#[derive(Debug)]
pub struct Progress {
    label: String,
    total: usize,
    /// What is counted, after the count ("cases", "s of rig time").
    unit: String,
    start: Instant,
    /// `None` when quiet; (cases done, last redraw).
    state: Option<Mutex<(usize, Option<Instant>)>>,
}

impl Progress {
    pub fn new(label: &str, total: usize, unit: &str) -> Self {
        Self {
            label: label.into(),
            total,
            unit: unit.into(),
            start: Instant::now(),
            state: std::io::stderr()
                .is_terminal()
                .then(|| Mutex::new((0, None))),
        }
    }

    pub fn tick(&self) {
        self.advance(|done| done + 1);
    }

    pub fn set(&self, done: usize) {
        self.advance(|_| done);
    }

    fn advance(&self, to: impl FnOnce(usize) -> usize) {
        let Some(m) = &self.state else { return };
        let Ok(mut s) = m.lock() else { return };
        s.0 = to(s.0).min(self.total);
        let now = Instant::now();
        if s.0 < self.total && s.1.is_some_and(|t| now - t < REDRAW) {
            return;
        }
        s.1 = Some(now);
        let done = s.0;
        let elapsed = (now - self.start).as_secs_f64();
        let filled = WIDTH * done / self.total.max(1);
        let left = if done > 0 {
            elapsed * (self.total - done) as f64 / done as f64
        } else {
            0.0
        };
        let mut err = std::io::stderr();
        let _ = write!(
            err,
            "\r{} [{}{}] {done}/{} {}, {elapsed:.1} s, ~{left:.1} s left ",
            self.label,
            "#".repeat(filled),
            "-".repeat(WIDTH - filled),
            self.total,
            self.unit
        );
        let _ = err.flush();
    }

    pub fn finish(&self) {
        if self.state.is_some() {
            eprintln!();
        }
    }
}
