//! `cargo xtask bench` times today's tracker tick against the baseline's
//! (`bench/tick-baseline`, its own workspace over riccati-runtime's
//! sources at the bench's `BASELINE_COMMIT`, extracted from git). The
//! bench runs for minutes and is not part of the test command, so this
//! test keeps the harness from falling behind today's runtime: it
//! extracts the baseline as the bench does and type-checks the harness
//! against both: an API change that breaks the comparison fails here, a
//! change of what it measures does not. A clone without that commit (a
//! shallow one) cannot extract it; the test then passes having checked
//! nothing, and says so in its captured output.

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
        .args(["check", "--quiet", "--locked", "--manifest-path"])
        .arg(root.join("bench/tick-baseline/Cargo.toml"))
        .env("CARGO_TARGET_DIR", root.join("target"))
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "bench/tick-baseline does not check:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
