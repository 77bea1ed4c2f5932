//! Puts memory.x where cortex-m-rt's link.x finds it.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    fs::write(out.join("memory.x"), include_bytes!("memory.x")).expect("memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    // What the firmware holds: `all` (the default, what QEMU runs), or
    // one part alone, for its flash and RAM (tests/tests/firmware.rs):
    // `modules`, or `f32-discrete`, `f64-flow`, … (the modules and one
    // tracker mode).
    let variant = env::var("FIRMWARE_VARIANT").unwrap_or_else(|_| "all".into());
    println!("cargo:rustc-env=FIRMWARE_VARIANT={variant}");
    println!("cargo:rerun-if-env-changed=FIRMWARE_VARIANT");
}
