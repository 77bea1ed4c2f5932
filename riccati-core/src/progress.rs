//! Progress of long generations: the generator names each stage as it
//! starts; a tool that wants to show it (the xtask prints stages that run
//! longer than two seconds) installs a reporter once. Without one, nothing
//! is reported and nothing is printed (the proc macro installs none).

use std::sync::OnceLock;

static REPORTER: OnceLock<fn(&str, &str)> = OnceLock::new();

/// Installs `f(model, stage)`, called as each stage of a model starts
/// (first call wins).
pub fn set_reporter(f: fn(&str, &str)) {
    let _ = REPORTER.set(f);
}

/// Reports that `stage` of `model` starts.
pub(crate) fn stage(model: &str, stage: &str) {
    if let Some(f) = REPORTER.get() {
        f(model, stage);
    }
}
