//! `cargo xtask bench` times today's tracker tick against the baseline's
//! (`bench/tick-baseline`, its own workspace over riccati-runtime's
//! sources at the bench's `BASELINE_COMMIT`, extracted from git). The
//! bench runs for minutes and is not part of the test command, so this
//! test keeps the harness from falling behind today's runtime: it
//! extracts the baseline as the bench does and type-checks the harness
//! against both. A clone without that commit (a shallow one) cannot
//! extract it, and the test says so and checks nothing else.

use std::process::Command;

#[test]
fn the_tick_baseline_harness_checks_against_todays_runtime() {
    let root = xtask::workspace_root();
    let commit = format!("{}^{{commit}}", xtask::bench::BASELINE_COMMIT);
    let have = Command::new("git")
        .current_dir(&root)
        .args(["cat-file", "-e", &commit])
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        eprintln!("this clone has no commit {commit} (shallow?): the harness is not checked");
        return;
    }
    xtask::bench::extract_baseline().expect("the baseline's sources from git");
    let out = Command::new(env!("CARGO"))
        .current_dir(&root)
        .args(["check", "--quiet", "--manifest-path"])
        .arg(root.join("bench/tick-baseline/Cargo.toml"))
        .env("CARGO_TARGET_DIR", root.join("target/tick-baseline-check"))
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "bench/tick-baseline does not check:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let manifest = root.join("target/bench/baseline/riccati-runtime/Cargo.toml");
    assert!(
        std::fs::read_to_string(&manifest)
            .expect("the baseline's manifest")
            .contains("name = \"riccati-runtime-baseline\""),
        "{}",
        manifest.display()
    );
}
