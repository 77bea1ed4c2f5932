//! The README's main command end to end (its simulation part): the
//! `reproduce` binary writes the report with the tracker's rows, the verdict
//! on asymptotic tracking, the escape-time range and every figure.

use std::process::Command;

#[test]
fn the_reproduction_reports_the_tracker_and_the_escape_range() {
    let dir = std::env::temp_dir().join(format!("reproduce-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_reproduce"))
        .args(["--sweep-cases", "6", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for row in [
        "| tracker discrete @ 1000 Hz |",
        "| tracker discrete, no ff @ 1000 Hz |",
        "| tracker flow @ 100 Hz |",
        "| tracker sdre @ 100 Hz |",
    ] {
        assert!(report.contains(row), "missing {row}");
    }
    assert!(report.contains("**With reference feedforward the error does decay.**"));
    assert!(
        report.contains("## Robustness: a sweep over model errors and initial states\n\n6 cases")
    );
    for law in [
        "tracker + observer",
        "tracker, no observer",
        "computed torque, matched",
    ] {
        assert!(report.contains(&format!("| {law} | ")), "sweep row {law}");
    }
    assert!(
        report.contains("over the tolerances tried (0."),
        "escape-time range"
    );
    for stem in [
        "fig2_link1",
        "fig7_u3",
        "error_link3",
        "error_log",
        "s_norm",
    ] {
        assert!(dir.join(format!("{stem}.png")).exists(), "{stem}.png");
        assert!(dir.join(format!("{stem}.svg")).exists(), "{stem}.svg");
    }
}
