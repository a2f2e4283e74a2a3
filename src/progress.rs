//! The one progress interface of long work: the run loop, the optimiser and the validator
//! report through [`Progress`] (which stage, how far, a message), and whoever draws it
//! decides how: the CLI's bars on a terminal, [`LogLines`] in a log file, nothing in a
//! library call ([`Silent`]).
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// What is being worked on. `Run` is the outer loop (cells of an experiment, objects of a
/// batch); `Optimize` and `Validate` are the inner work on one of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Run,
    Optimize,
    Validate,
    Train,
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Run => "run",
            Stage::Optimize => "optimize",
            Stage::Validate => "validate",
            Stage::Train => "train",
        }
    }

    /// Whether this is the outer loop's stage.
    pub fn is_outer(self) -> bool {
        self == Stage::Run
    }
}

/// One report: `done` of `total` units of `stage` finished, on what `message` names.
#[derive(Debug, Clone, Copy)]
pub struct Update<'a> {
    pub stage: Stage,
    pub done: u64,
    pub total: u64,
    pub message: &'a str,
}

impl Update<'_> {
    /// Fraction done, in [0, 1] (1 for an empty stage).
    pub fn fraction(&self) -> f64 {
        if self.total == 0 {
            1.0
        } else {
            (self.done as f64 / self.total as f64).clamp(0.0, 1.0)
        }
    }
}

/// Where long work reports how far it is. Both methods may be called from worker threads.
pub trait Progress: Sync {
    /// A stage moved on.
    fn update(&self, _update: &Update<'_>) {}
    /// A line for the user (an error on one object of many, a note) that must not be
    /// lost under the bars.
    fn println(&self, line: &str) {
        eprintln!("{line}");
    }
}

/// Reports nothing but the lines (to standard error).
pub struct Silent;

impl Progress for Silent {}

/// Progress as plain lines for a log (a Slurm job's output, `nohup`): the outer stage's
/// fraction and estimated time left, and the inner stage's fraction, at most once every
/// `every` (and at the first report), each line through `sink`.
pub struct LogLines<F: Fn(&str) + Sync> {
    every: Duration,
    sink: F,
    state: Mutex<LogState>,
}

struct LogState {
    started: Instant,
    last: Option<Instant>,
    outer: Option<(u64, u64, String)>,
    inner: Option<(Stage, u64, u64, String)>,
}

impl LogLines<fn(&str)> {
    /// Lines to standard error every `every`.
    pub fn stderr(every: Duration) -> Self {
        LogLines::new(every, |line| eprintln!("{line}"))
    }
}

impl<F: Fn(&str) + Sync> LogLines<F> {
    pub fn new(every: Duration, sink: F) -> Self {
        LogLines {
            every,
            sink,
            state: Mutex::new(LogState {
                started: Instant::now(),
                last: None,
                outer: None,
                inner: None,
            }),
        }
    }

    /// The line describing `state` now.
    fn line(state: &LogState, now: Instant) -> String {
        let elapsed = now.duration_since(state.started).as_secs_f64();
        let mut parts = Vec::new();
        if let Some((done, total, message)) = &state.outer {
            let f = if *total == 0 {
                1.0
            } else {
                *done as f64 / *total as f64
            };
            let eta = if f > 0.0 && f < 1.0 {
                format!(", about {} left", duration_text(elapsed * (1.0 - f) / f))
            } else {
                String::new()
            };
            parts.push(format!(
                "run {done}/{total} ({:.0} %){eta}, {} elapsed{}",
                100.0 * f,
                duration_text(elapsed),
                suffix(message)
            ));
        }
        if let Some((stage, done, total, message)) = &state.inner {
            let f = if *total == 0 {
                1.0
            } else {
                *done as f64 / *total as f64
            };
            parts.push(format!(
                "{} {:.0} %{}",
                stage.name(),
                100.0 * f,
                suffix(message)
            ));
        }
        if parts.is_empty() {
            format!("progress: {} elapsed", duration_text(elapsed))
        } else {
            format!("progress: {}", parts.join("; "))
        }
    }
}

fn suffix(message: &str) -> String {
    if message.is_empty() {
        String::new()
    } else {
        format!(" ({message})")
    }
}

/// `42 s`, `3 min 5 s`, `2 h 10 min`.
pub fn duration_text(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    if s < 60 {
        format!("{s} s")
    } else if s < 3600 {
        format!("{} min {} s", s / 60, s % 60)
    } else {
        format!("{} h {} min", s / 3600, (s % 3600) / 60)
    }
}

impl<F: Fn(&str) + Sync> Progress for LogLines<F> {
    fn update(&self, u: &Update<'_>) {
        let mut state = self.state.lock().unwrap_or_else(|e| e.into_inner());
        if u.stage.is_outer() {
            state.outer = Some((u.done, u.total, u.message.to_string()));
        } else {
            state.inner = Some((u.stage, u.done, u.total, u.message.to_string()));
        }
        let now = Instant::now();
        let due = state
            .last
            .is_none_or(|last| now.duration_since(last) >= self.every);
        if due {
            state.last = Some(now);
            let line = Self::line(&state, now);
            drop(state);
            (self.sink)(&line);
        }
    }

    fn println(&self, line: &str) {
        (self.sink)(line);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn collect(
        every: Duration,
    ) -> (
        LogLines<impl Fn(&str) + Sync>,
        std::sync::Arc<Mutex<Vec<String>>>,
    ) {
        let lines = std::sync::Arc::new(Mutex::new(Vec::new()));
        let sink = lines.clone();
        (
            LogLines::new(every, move |l: &str| {
                sink.lock().unwrap().push(l.to_string())
            }),
            lines,
        )
    }

    #[test]
    fn log_lines_give_the_outer_fraction_the_inner_stage_and_the_time_left() {
        let (log, lines) = collect(Duration::ZERO);
        log.update(&Update {
            stage: Stage::Run,
            done: 1,
            total: 4,
            message: "can / baseline",
        });
        log.update(&Update {
            stage: Stage::Optimize,
            done: 50,
            total: 200,
            message: "can / baseline",
        });
        let lines = lines.lock().unwrap();
        assert_eq!(lines.len(), 2);
        assert!(
            lines[0].starts_with("progress: run 1/4 (25 %), about "),
            "{}",
            lines[0]
        );
        assert!(
            lines[0].contains("left") && lines[0].contains("(can / baseline)"),
            "{}",
            lines[0]
        );
        assert!(
            lines[1].contains("; optimize 25 % (can / baseline)"),
            "{}",
            lines[1]
        );
    }

    #[test]
    fn log_lines_are_spaced_by_the_interval() {
        let (log, lines) = collect(Duration::from_secs(3600));
        for k in 0..100 {
            log.update(&Update {
                stage: Stage::Validate,
                done: k,
                total: 100,
                message: "",
            });
        }
        log.println("run: box: error: bad mesh");
        let lines = lines.lock().unwrap();
        // The first report, then nothing for an hour; the note always gets through.
        assert_eq!(
            lines.as_slice(),
            ["progress: validate 0 %", "run: box: error: bad mesh"]
        );
    }

    #[test]
    fn durations_read_as_a_person_would() {
        assert_eq!(duration_text(42.4), "42 s");
        assert_eq!(duration_text(185.0), "3 min 5 s");
        assert_eq!(duration_text(7800.0), "2 h 10 min");
        assert_eq!(
            Update {
                stage: Stage::Run,
                done: 0,
                total: 0,
                message: ""
            }
            .fraction(),
            1.0
        );
    }
}
