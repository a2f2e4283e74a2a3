//! The terminal's side of [`dualgrasp::progress`]: bars (with ETA) when standard error is
//! a terminal, plain lines every half minute when it is not (a Slurm log, `nohup`), nothing
//! with `--quiet`.
use std::sync::Mutex;
use std::time::Duration;

use dualgrasp::progress::{LogLines, Progress, Update};
use indicatif::{MultiProgress, ProgressBar};

use super::common::bar_style;

/// Seconds between two plain progress lines when standard error is not a terminal
/// (default 30); `DUALGRASP_PROGRESS_SECONDS` sets it.
pub const INTERVAL_VARIABLE: &str = "DUALGRASP_PROGRESS_SECONDS";

/// How a command shows its progress.
pub enum Terminal {
    /// Two bars: the outer stage (cells, objects, files) and the current inner one.
    Bars {
        multi: MultiProgress,
        outer: ProgressBar,
        inner: ProgressBar,
        current: Mutex<String>,
    },
    /// Plain lines, for logs.
    Lines(LogLines<fn(&str)>),
    /// Nothing but the lines a command prints itself.
    Quiet,
}

impl Terminal {
    /// Bars on a terminal, lines in a log, nothing when `quiet`; `outer` names the outer
    /// stage's units on its bar (`object×variant`, `objects`).
    pub fn new(quiet: bool, outer: &str) -> Self {
        use std::io::IsTerminal as _;
        if quiet {
            return Terminal::Quiet;
        }
        if !std::io::stderr().is_terminal() {
            let seconds = std::env::var(INTERVAL_VARIABLE)
                .ok()
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|s| *s >= 0.0)
                .unwrap_or(30.0);
            return Terminal::Lines(LogLines::stderr(Duration::from_secs_f64(seconds)));
        }
        let multi = MultiProgress::new();
        let outer = multi.add(ProgressBar::new(1).with_style(bar_style(&format!(
            "run      {{msg:32}} [{{bar:30}}] {{pos}}/{{len}} {outer}  {{elapsed_precise}} ETA {{eta}}"
        ))));
        let inner = multi.add(
            ProgressBar::new(1)
                .with_style(bar_style("  {msg:39} [{bar:30}] {percent:>3}%  ETA {eta}")),
        );
        Terminal::Bars {
            multi,
            outer,
            inner,
            current: Mutex::new(String::new()),
        }
    }

    /// Clears the bars.
    pub fn finish(&self) {
        if let Terminal::Bars { outer, inner, .. } = self {
            inner.finish_and_clear();
            outer.finish_and_clear();
        }
    }
}

impl Progress for Terminal {
    fn update(&self, u: &Update<'_>) {
        match self {
            Terminal::Bars {
                outer,
                inner,
                current,
                ..
            } => {
                if u.stage.is_outer() {
                    outer.set_length(u.total);
                    outer.set_position(u.done);
                    outer.set_message(u.message.to_string());
                } else {
                    let name = format!("{} {}", u.stage.name(), u.message);
                    let mut current = current.lock().unwrap_or_else(|e| e.into_inner());
                    if *current != name {
                        // A new piece of work: a fresh bar, so its ETA is its own.
                        inner.reset();
                        inner.set_message(name.clone());
                        *current = name;
                    }
                    inner.set_length(u.total.max(1));
                    inner.set_position(u.done);
                }
            }
            Terminal::Lines(lines) => lines.update(u),
            Terminal::Quiet => {}
        }
    }

    fn println(&self, line: &str) {
        match self {
            Terminal::Bars { multi, outer, .. } if !outer.is_hidden() => {
                let _ = multi.println(line);
            }
            _ => eprintln!("{line}"),
        }
    }
}
