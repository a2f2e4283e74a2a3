//! MuJoCo's own messages, routed through the `log` crate to standard error.
//!
//! One known message is dropped: MuJoCo warns on every attachment with an empty name
//! prefix that the model "may not be saved correctly". Our hand files carry their own
//! `rh_`/`lh_` prefixes, and [`crate::scene::Scene::to_xml`] repairs the one thing that
//! warning is about (a test checks the saved scene reloads to the same model).
use log::{Level, LevelFilter, Log, Metadata, Record};

struct StderrLogger;

const DROPPED: &str = "Attaching a spec with an empty prefix";

impl Log for StderrLogger {
    fn enabled(&self, metadata: &Metadata) -> bool {
        metadata.level() <= Level::Warn
    }

    fn log(&self, record: &Record) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let text = record.args().to_string();
        if text.contains(DROPPED) {
            return;
        }
        let level = if record.level() == Level::Error {
            "error"
        } else {
            "warning"
        };
        eprintln!("{}: {level}: {}", record.target(), text.trim());
    }

    fn flush(&self) {}
}

static LOGGER: StderrLogger = StderrLogger;

/// Installs the hook once, before any other thread uses MuJoCo (call it first in `main`).
pub fn install() {
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(LevelFilter::Warn);
        // SAFETY: called at start-up, before any other thread calls into MuJoCo.
        unsafe { mujoco_rs::prelude::install_logging_hook() };
    }
}
