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

#[test]
fn bad_arguments_exit_2_with_a_reason() {
    let cases: &[(&[&str], &str)] = &[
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
    for (args, needle) in cases {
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
