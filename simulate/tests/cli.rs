//! `simulate` refuses bad arguments up front, with exit code 2 and one line
//! naming the argument, before any solver runs (some of these used to hang,
//! panic or run silently wrong).

use std::process::Command;

fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_simulate"))
        .args(args)
        .args([
            "--out",
            &std::env::temp_dir()
                .join("simulate-cli")
                .display()
                .to_string(),
        ])
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Bad command lines and a piece of the one-line reason each must print.
const BAD_ARGUMENTS: &[(&[&str], &str)] = &[
    (
        &["--model", "panda", "--controller", "flow"],
        "jacobians: false",
    ),
    (
        &["--model", "ur5", "--controller", "paper"],
        "jacobians: false",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--x0",
            "NaN,0,0,0",
        ],
        "--x0",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--x0",
            "inf,0,0,0",
        ],
        "--x0",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--x0",
            "1e308,0,0,0",
        ],
        "--x0",
    ),
    // the work of a fixed-rate run is bounded, not only its end time
    (
        &["--model", "planar2", "--rate", "1e9", "--t-end", "10"],
        "--rate 1000000000 × --t-end 10 = 1e10 ticks; at most 1e7",
    ),
    (
        &["--model", "planar2", "--rate", "1000", "--t-end", "1e5"],
        "= 1e8 ticks; at most 1e7",
    ),
    (
        &["--model", "planar2", "--rate", "1e300"],
        "ticks; at most 1e7",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--ref",
            "ln(0);0;0;0",
        ],
        "ln",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--ref",
            "sqrt(-1);0;0;0",
        ],
        "sqrt",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--ref",
            "(t^64)^64;0;0;0",
        ],
        "exponent",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--ref",
            "1/0;0;0;0",
        ],
        "division",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--ref",
            "0/0;0;0;0",
        ],
        "division",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--ref",
            "exp(t^4);0;0;0",
        ],
        "not finite",
    ),
    (
        &["--model", "planar2", "--controller", "sdre", "--rtol", "0"],
        "--rtol",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--rtol",
            "NaN",
        ],
        "--rtol",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--t-end",
            "inf",
        ],
        "--t-end",
    ),
    (
        &["--model", "planar2", "--controller", "sdre", "--t-end", "0"],
        "--t-end",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--t-end",
            "-1",
        ],
        "--t-end",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "sdre",
            "--t-end",
            "NaN",
        ],
        "--t-end",
    ),
    (
        &[
            "--model",
            "planar2",
            "--controller",
            "flow",
            "--s0",
            "1,2,3",
        ],
        "--s0",
    ),
    (
        &["--model", "planar2", "--controller", "pid", "--rate", "100"],
        "tracker",
    ),
    (&["--model", "planar2", "--rate", "0"], "--rate"),
    (&["--model", "planar2", "--mode", "fast"], "--mode"),
    (
        &["--model", "nope", "--controller", "sdre"],
        "no generated arm",
    ),
];

#[test]
fn bad_arguments_exit_2_with_a_reason() {
    for (args, needle) in BAD_ARGUMENTS {
        let (code, err) = run(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}

/// The fixed-rate tracker through the command line: a short sampled-data run
/// of the Panda at 100 Hz writes its metrics and reports no divergence.
#[test]
fn a_sampled_tracker_run_completes() {
    let out_dir = std::env::temp_dir().join(format!("simulate-cli-rate-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_simulate"))
        .args([
            "--model",
            "panda",
            "--rate",
            "100",
            "--t-end",
            "1",
            "--feedforward",
            "on",
        ])
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("| tracker discrete @ 100 Hz |"), "{stdout}");
    assert!(!stdout.contains("DIVERGED"), "{stdout}");
    assert!(out_dir.join("metrics.json").exists());
}

/// Cases of the CLI fuzz family (`FUZZ_CASES=3000` for the long run).
fn fuzz_cases(default: u32) -> u32 {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: fuzz_cases(48), failure_persistence: None, ..ProptestConfig::default() })]

    /// Extreme rates and end times: refused up front (exit 2, one line)
    /// when either is out of range or their product exceeds the tick limit,
    /// the message naming the product; valid pairs are not run here.
    #[test]
    fn extreme_rates_and_end_times_are_refused_naming_the_limit(
        rate in prop_oneof![
            Just("1e9"), Just("1e300"), Just("1e-300"), Just("0"), Just("-1"), Just("NaN"),
            Just("inf"), Just("1e400"), Just("1e"), Just("5e4"), Just("1e6"), Just("0x10"),
        ],
        t_end in prop_oneof![
            Just("10"), Just("1e5"), Just("1e6"), Just("1e7"), Just("0"), Just("-1"), Just("NaN"),
            Just("200"), Just("1e300"), Just("1e-300"),
        ],
    ) {
        let num = |s: &str| s.parse::<f64>().ok();
        let rate_ok = num(rate).is_some_and(|r| r.is_finite() && r > 0.0);
        let t_ok = num(t_end).is_some_and(|t| t.is_finite() && t > 0.0 && t <= 1e6);
        let too_many = rate_ok && t_ok && num(rate).unwrap() * num(t_end).unwrap() > 1e7;
        // a valid pair would start a run: not this test's business
        prop_assume!(!(rate_ok && t_ok && !too_many));
        let (code, stderr) = run(&["--model", "planar2", "--rate", rate, "--t-end", t_end]);
        prop_assert_eq!(code, Some(2), "--rate {} --t-end {}: {}", rate, t_end, stderr);
        prop_assert_eq!(stderr.trim_end().lines().count(), 1, "{}", stderr);
        if too_many {
            prop_assert!(stderr.contains("ticks; at most 1e7"), "{}", stderr);
        } else if !rate_ok {
            prop_assert!(stderr.contains("--rate"), "{}", stderr);
        } else {
            prop_assert!(stderr.contains("--t-end"), "{}", stderr);
        }
    }
}

/// A group right after a term, nested 60 000 deep, in `--ref`: one line and
/// exit 2 (printing the group in the message overflowed the stack).
#[test]
fn a_deep_group_after_a_term_in_the_reference_is_an_error() {
    let deep = format!("1 {}t{}", "(".repeat(60_000), ")".repeat(60_000));
    let reference = format!("{deep}; 0; 0; 0");
    let (code, stderr) = run(&[
        "--model", "planar2", "--rate", "100", "--t-end", "0.01", "--ref", &reference,
    ]);
    assert_eq!(code, Some(2), "{stderr:.300}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr:.300}");
    assert!(stderr.len() < 300, "{} bytes", stderr.len());
}

/// A reference entry of thousands of terms: refused in one line (setting
/// up 10 000 distinct transcendental terms took half a minute).
#[test]
fn a_reference_of_thousands_of_terms_is_refused() {
    let terms: Vec<String> = (0..3000).map(|k| format!("sin({k}*t)")).collect();
    let reference = format!("{}; 0; 0; 0", terms.join(" + "));
    let (code, stderr) = run(&[
        "--model", "planar2", "--rate", "100", "--t-end", "0.01", "--ref", &reference,
    ]);
    assert_eq!(code, Some(2), "{stderr:.300}");
    assert!(stderr.contains("more than 2000 tokens"), "{stderr:.300}");
}
