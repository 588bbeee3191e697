//! Progress on stderr: a bar on a terminal, and for logs of unattended runs
//! (stderr a file or a pipe) a plain line every few seconds, so that a run
//! can be followed without a terminal's control codes.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressState, ProgressStyle};

/// How often a line is written when stderr is not a terminal, seconds;
/// `SEADOCK_PROGRESS_S` overrides it (0: at every step).
const LINE_EVERY_S: f64 = 10.0;

/// The progress of one command: `done` of `total` units.
pub struct Progress {
    bar: Option<ProgressBar>,
    lines: Option<Mutex<Lines>>,
}

/// The state of line-based progress.
struct Lines {
    what: &'static str,
    unit: &'static str,
    done: u64,
    total: u64,
    start: Instant,
    last: Instant,
    every: Duration,
}

impl Progress {
    /// Progress of `what` ("tracking") over `total` `unit`s ("frames").
    pub fn new(what: &'static str, unit: &'static str, total: u64) -> Self {
        if std::io::stderr().is_terminal() {
            let template = format!(
                "{{spinner}} {what} [{{bar:30}}] {{pos}}/{{len}} {unit}, {{rate}}, eta {{eta}}"
            );
            let style = ProgressStyle::with_template(&template)
                .expect("valid template")
                .with_key(
                    "rate",
                    move |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                        let _ = write!(w, "{:.1} {unit}/s", s.per_sec());
                    },
                )
                .progress_chars("=> ");
            return Progress {
                bar: Some(ProgressBar::new(total).with_style(style)),
                lines: None,
            };
        }
        let every = std::env::var("SEADOCK_PROGRESS_S")
            .ok()
            .and_then(|s| s.trim().parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0)
            .unwrap_or(LINE_EVERY_S);
        let now = Instant::now();
        Progress {
            bar: None,
            lines: Some(Mutex::new(Lines {
                what,
                unit,
                done: 0,
                total,
                start: now,
                last: now,
                every: Duration::from_secs_f64(every),
            })),
        }
    }

    /// One more unit done.
    pub fn inc(&self) {
        if let Some(bar) = &self.bar {
            bar.inc(1);
        }
        self.lines(|l| l.done += 1);
    }

    /// `done` of `total` units done.
    pub fn set(&self, done: u64, total: u64) {
        if let Some(bar) = &self.bar {
            bar.set_length(total);
            bar.set_position(done);
        }
        self.lines(|l| (l.done, l.total) = (done, total));
    }

    /// Updates the line state and writes a line when one is due: every
    /// interval, and at the end when lines are asked at every step.
    fn lines(&self, update: impl FnOnce(&mut Lines)) {
        let Some(lines) = &self.lines else {
            return;
        };
        let mut l = lines
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        update(&mut l);
        let now = Instant::now();
        if now.duration_since(l.last) >= l.every {
            l.last = now;
            eprintln!("seadock: {}", l.line(now));
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Lines {
    /// `tracking 120/900 frames, 11.8 frames/s, eta 66 s`.
    fn line(&self, now: Instant) -> String {
        let elapsed = now.duration_since(self.start).as_secs_f64();
        let rate = if elapsed > 0.0 {
            self.done as f64 / elapsed
        } else {
            0.0
        };
        let eta = if rate > 0.0 {
            format!(
                "{:.0} s",
                self.total.saturating_sub(self.done) as f64 / rate
            )
        } else {
            "unknown".into()
        };
        format!(
            "{} {}/{} {}, {rate:.1} {}/s, eta {eta}",
            self.what, self.done, self.total, self.unit, self.unit
        )
    }
}
