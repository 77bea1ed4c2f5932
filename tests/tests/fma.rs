//! The generated modules' `fma` helper on a target with fused multiply-add.
//!
//! The test command builds without FMA, so every other test runs the plain
//! path of `fma` (bit for bit the sums the emitter wrote before it fused
//! them). Here one committed module is compiled by rustc twice into a small
//! driver, once plain and once with `-C target-feature=+fma`, and the two
//! are run on the same deterministic states: the FMA build must fuse (some
//! results differ in their last bits) and agree with the plain one to
//! 1e-12 relative to each output's largest entry. Skipped, saying so, where
//! the host cannot run FMA code.

use std::path::{Path, PathBuf};
use std::process::Command;

const DRIVER: &str = r#"
#[path = "MODULE"]
mod arm;
fn main() {
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut r = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0
    };
    let p = arm::Params::default();
    for _ in 0..200 {
        let x: [f64; arm::STATE] = std::array::from_fn(|_| r());
        let s: [f64; arm::RICCATI] = std::array::from_fn(|_| r());
        let u: [f64; arm::DOF] = std::array::from_fn(|_| r());
        let line = |v: &[f64]| v.iter().map(|x| format!("{:016x}", x.to_bits())).collect::<Vec<_>>().join(" ");
        println!("{}", line(&arm::riccati_rhs(&p, &x, &s)));
        println!("{}", line(&arm::dynamics(&p, &x, &u)));
        println!("{}", line(arm::mass_matrix(&p, &x[..arm::DOF].try_into().unwrap()).as_flattened()));
    }
}
"#;

fn build_and_run(dir: &Path, module: &Path, name: &str, flags: &[&str]) -> Vec<Vec<f64>> {
    let src = dir.join(format!("{name}.rs"));
    let driver = DRIVER.replace("MODULE", &module.display().to_string());
    std::fs::write(&src, driver).unwrap();
    let exe = dir.join(name);
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let status = Command::new(rustc)
        .args(["--edition", "2021", "-C", "opt-level=1", "-o"])
        .arg(&exe)
        .args(flags)
        .arg(&src)
        .status()
        .unwrap();
    assert!(
        status.success(),
        "rustc {flags:?} failed on {}",
        src.display()
    );
    let out = Command::new(&exe).output().unwrap();
    assert!(out.status.success());
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            l.split(' ')
                .map(|h| f64::from_bits(u64::from_str_radix(h, 16).unwrap()))
                .collect()
        })
        .collect()
}

#[test]
fn the_fma_build_fuses_and_agrees_with_the_plain_build() {
    #[cfg(target_arch = "x86_64")]
    if !std::arch::is_x86_feature_detected!("fma") {
        eprintln!("skipped: this x86-64 host has no FMA");
        return;
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        eprintln!("skipped: the +fma build is an x86-64 target feature");
        return;
    }
    let root = xtask::workspace_root();
    let module = root.join("generated/src/ur5.rs");
    let dir: PathBuf = root.join("target/fma-test");
    std::fs::create_dir_all(&dir).unwrap();
    let plain = build_and_run(&dir, &module, "plain", &[]);
    let fused = build_and_run(&dir, &module, "fused", &["-C", "target-feature=+fma"]);
    assert_eq!(plain.len(), fused.len());
    let (mut differ, mut worst) = (0, 0.0f64);
    for (a, b) in plain.iter().zip(&fused) {
        let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, y) in a.iter().zip(b) {
            differ += usize::from(x.to_bits() != y.to_bits());
            worst = worst.max((x - y).abs() / scale);
        }
    }
    assert!(
        differ > 0,
        "the +fma build computed the plain build's bits: nothing fused"
    );
    assert!(
        worst <= 1e-12,
        "the +fma build differs by {worst:e} (relative to the largest entry)"
    );
}
