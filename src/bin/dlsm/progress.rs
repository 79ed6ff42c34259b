//! Progress of long runs, on stderr only (stdout carries the tables, and no file sees it).
//!
//! On a terminal each run gets a progress bar (the `indicatif` crate) with its simulated time,
//! its crack tip and an estimate of the time left; runs going at once (`dlsm pmma --jobs`) get
//! one bar each. Where stderr is not a terminal (a log file, a pipe) a run prints a plain line
//! at every tenth of its progress instead; with `--quiet`, nothing.
//!
//! A run ends when its tip nears the far edge, when it arrests, or at its longest simulated
//! time, so its progress is the larger of its share of that time and of the tip's way from the
//! pre-crack to the far edge. The runs feed it from their observer's `Event::Progress`, which
//! comes about every 2 s of wall time.

use dlsm::pmma::PmmaConfig;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Instant;

/// Where progress goes, for one subcommand.
pub enum Progress {
    /// `--quiet`: no progress, no notes.
    Quiet,
    /// Plain lines on stderr.
    Plain,
    /// Bars on the terminal.
    Bars(MultiProgress),
}

impl Progress {
    /// Bars when stderr is a terminal, plain lines when not, nothing with `quiet`.
    pub fn new(quiet: bool) -> Self {
        if quiet {
            Progress::Quiet
        } else if std::io::stderr().is_terminal() {
            Progress::Bars(MultiProgress::new())
        } else {
            Progress::Plain
        }
    }

    /// A note on stderr (not with `--quiet`), above the bars.
    pub fn note(&self, line: &str) {
        match self {
            Progress::Quiet => {}
            Progress::Plain => eprintln!("{line}"),
            Progress::Bars(m) => m.suspend(|| eprintln!("{line}")),
        }
    }

    /// A warning or error on stderr, with `--quiet` too, above the bars.
    pub fn warn(&self, line: &str) {
        self.suspend(|| eprintln!("{line}"));
    }

    /// Run `f` (which prints to stdout or stderr) with the bars cleared, then redraw them.
    pub fn suspend<T>(&self, f: impl FnOnce() -> T) -> T {
        match self {
            Progress::Bars(m) => m.suspend(f),
            _ => f(),
        }
    }

    /// The progress of one run of `cfg`, labelled `tag`.
    pub fn run(&self, tag: &str, cfg: &PmmaConfig) -> RunProgress {
        let bar = match self {
            Progress::Bars(m) => {
                let style = ProgressStyle::with_template(
                    "{prefix} [{bar:30}] {percent:>3}%  {msg}  (about {eta} left)",
                )
                .expect("a valid template")
                .progress_chars("=> ");
                let bar = ProgressBar::new(STEPS)
                    .with_style(style)
                    .with_prefix(format!("[{tag}]"))
                    .with_message("static preload");
                Some(m.add(bar))
            }
            _ => None,
        };
        RunProgress {
            plain: matches!(self, Progress::Plain),
            bar,
            tag: tag.to_string(),
            max_time: cfg.max_time,
            crack: cfg.crack_length,
            // Where the run stops: the far edge, less the 1.5 d margin (`pmma::run`).
            far: cfg.length - 2.5 * cfg.spacing,
            start: Instant::now(),
            printed: 0,
        }
    }
}

/// Bar positions per run.
const STEPS: u64 = 1000;

/// The progress of one run (see `Progress::run`).
pub struct RunProgress {
    plain: bool,
    bar: Option<ProgressBar>,
    tag: String,
    max_time: f64,
    crack: f64,
    far: f64,
    start: Instant,
    /// Tenths printed so far (plain lines).
    printed: u32,
}

impl RunProgress {
    /// The run's share done at simulated time `t` (s) with its tip at `tip` (m).
    fn fraction(&self, t: f64, tip: f64) -> f64 {
        let by_time = t / self.max_time;
        let by_tip = (tip - self.crack) / (self.far - self.crack);
        by_time.max(by_tip).clamp(0.0, 1.0)
    }

    /// A progress report of the run (`Event::Progress`).
    pub fn update(&mut self, t: f64, tip: f64, steps_per_s: f64) {
        let f = self.fraction(t, tip);
        let state = format!("t = {:7.2} us  tip = {:6.2} mm", t * 1e6, tip * 1e3);
        if let Some(bar) = &self.bar {
            bar.set_message(state);
            bar.set_position((f * STEPS as f64).round() as u64);
        } else if self.plain {
            let tenths = (10.0 * f).floor() as u32;
            if tenths > self.printed {
                self.printed = tenths;
                let wall = self.start.elapsed().as_secs_f64();
                let left = if f > 0.0 {
                    wall * (1.0 - f) / f
                } else {
                    f64::NAN
                };
                eprintln!(
                    "[{}] {:3} %  {state}  {steps_per_s:8.0} steps/s  about {} left",
                    self.tag,
                    10 * tenths,
                    duration(left)
                );
            }
        }
    }

    /// The run is over: its bar goes.
    pub fn finish(self) {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
    }
}

/// `1 h 02 min`, `3 min 20 s`, `12 s`.
fn duration(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    let s = s.round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_as_words() {
        assert_eq!(duration(12.4), "12 s");
        assert_eq!(duration(200.0), "3 min 20 s");
        assert_eq!(duration(3720.0), "1 h 02 min");
        assert_eq!(duration(f64::NAN), "?");
    }

    #[test]
    fn progress_is_the_larger_of_time_and_tip() {
        let cfg = PmmaConfig::paper(dlsm::LawKind::RdF, 1e-4);
        let p = Progress::Quiet.run("x", &cfg);
        // 25 us of 250 is a tenth; the tip half way from 4 mm to the far edge is a half.
        assert!((p.fraction(25e-6, 4e-3) - 0.1).abs() < 1e-12);
        let half = 0.5 * (4e-3 + cfg.length - 2.5 * cfg.spacing);
        assert!((p.fraction(25e-6, half) - 0.5).abs() < 1e-12);
        assert_eq!(p.fraction(1.0, 0.0), 1.0);
    }
}
