//! `cargo xtask generate --model FILE --out DIR` on bad input: exit code 2,
//! one `file:line:col: message` line at the same line, column and message as
//! the compiler reports for the macro route (the committed trybuild `.stderr`
//! files of derive-riccati/tests/ui), and nothing written. On good input:
//! one file per arm block, byte-identical on a second run, `--check` clean.

use std::path::{Path, PathBuf};
use std::process::Command;

fn xtask() -> Command {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
}

/// `cargo xtask generate FLAGS --model MODEL --out OUT`, run to its end.
fn generate(flags: &[&str], model: &Path, out: &Path) -> std::process::Output {
    xtask()
        .arg("generate")
        .args(flags)
        .arg("--model")
        .arg(model)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn ui_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../derive-riccati/tests/ui")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("xtask-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `(message, line, col)` of the first error in a trybuild `.stderr` file.
fn compiler_error(stderr: &str) -> (String, usize, usize) {
    let msg = stderr
        .lines()
        .next()
        .unwrap()
        .strip_prefix("error: ")
        .unwrap()
        .to_string();
    let loc = stderr
        .lines()
        .find_map(|l| l.trim_start().strip_prefix("--> "))
        .unwrap();
    let mut parts = loc.rsplitn(3, ':');
    let col = parts.next().unwrap().parse().unwrap();
    let line = parts.next().unwrap().parse().unwrap();
    (msg, line, col)
}

#[test]
fn bad_input_points_where_the_compiler_points_and_writes_nothing() {
    let mut cases: Vec<PathBuf> = std::fs::read_dir(ui_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .collect();
    cases.sort();
    assert!(
        cases.len() >= 20,
        "expected the ui fixtures, found {}",
        cases.len()
    );
    for case in cases {
        let stderr_file = case.with_extension("stderr");
        let expected = std::fs::read_to_string(&stderr_file).unwrap();
        let (msg, line, col) = compiler_error(&expected);
        let out_dir = scratch(case.file_stem().unwrap().to_str().unwrap());
        let out = generate(&[], &case, &out_dir);
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(2), "{}: {err}", case.display());
        let first = err.lines().next().unwrap_or_default();
        let loc = format!("{}:{line}:{col}: ", case.display());
        assert!(
            first.starts_with(&loc),
            "{}:\n  xtask:    {first}\n  compiler: {loc}{msg}",
            case.display()
        );
        let name = case.file_stem().unwrap().to_str().unwrap();
        if name == "unbalanced_parenthesis" {
            // rustc's lexer, not the macro, reports this one; same place.
            assert!(
                first.contains("mismatched closing delimiter: `]`"),
                "{first}"
            );
        } else {
            assert_eq!(first, format!("{loc}{msg}"), "{}", case.display());
            assert_eq!(
                err.lines().count(),
                1,
                "exactly one error for {}: {err}",
                case.display()
            );
        }
        assert!(
            !out_dir.exists(),
            "{}: something was written",
            case.display()
        );
    }
}

#[test]
fn one_bad_block_blocks_every_file() {
    let dir = scratch("mixed");
    std::fs::create_dir_all(&dir).unwrap();
    let good = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../arm-models/src/cylindrical.rs"),
    )
    .unwrap();
    let bad = std::fs::read_to_string(ui_dir().join("unknown_function.rs")).unwrap();
    let model = dir.join("two.rs");
    std::fs::write(
        &model,
        format!("{good}\n{}", bad.replace("fn main() {}", "")),
    )
    .unwrap();
    let out_dir = dir.join("out");
    let out = generate(&[], &model, &out_dir);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown function `cosh`"));
    assert!(!out_dir.exists());
}

#[test]
fn generates_each_block_deterministically_and_check_detects_staleness() {
    let dir = scratch("good");
    std::fs::create_dir_all(&dir).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let two = format!(
        "{}\n{}",
        std::fs::read_to_string(root.join("arm-models/src/cylindrical.rs")).unwrap(),
        std::fs::read_to_string(root.join("arm-models/src/planar2.rs")).unwrap()
    );
    let model = dir.join("arms.rs");
    std::fs::write(&model, two).unwrap();
    let out_dir = dir.join("out");
    let run = |extra: &[&str]| generate(extra, &model, &out_dir);
    let first = run(&[]);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let stdout = String::from_utf8(first.stdout).unwrap();
    assert!(
        stdout.contains("cylindrical: 21 Riccati entries"),
        "{stdout}"
    );
    assert!(stdout.contains("planar2: 10 Riccati entries"), "{stdout}");
    assert!(stdout.contains("riccati_rhs"), "{stdout}");
    let a = std::fs::read(out_dir.join("cylindrical.rs")).unwrap();
    let text = String::from_utf8(a.clone()).unwrap();
    assert!(text.lines().next().unwrap().contains("@generated"));
    assert!(text
        .lines()
        .next()
        .unwrap()
        .contains("cargo xtask generate"));
    assert!(text.lines().next().unwrap().contains("arms.rs"));
    assert!(run(&["--check"]).status.success());
    let second = run(&[]);
    assert!(second.status.success());
    assert_eq!(
        std::fs::read(out_dir.join("cylindrical.rs")).unwrap(),
        a,
        "same input, byte-identical output"
    );
    // A stale file makes --check fail, name the file, and leaves it alone.
    std::fs::write(out_dir.join("planar2.rs"), "stale").unwrap();
    let check = run(&["--check"]);
    assert_eq!(check.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&check.stderr).contains("planar2.rs"));
    assert_eq!(
        std::fs::read_to_string(out_dir.join("planar2.rs")).unwrap(),
        "stale"
    );
}

#[test]
fn usage_errors_are_reported() {
    let out = xtask()
        .args(["generate", "--model", "x.rs"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--out <DIR>"), "{err}");
    let out = xtask()
        .args(["generate", "--model", "/nonexistent.rs", "--out", "/tmp/x"])
        .output()
        .unwrap();
    // a file that cannot be read is the user's mistake, as for import-urdf
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent.rs"));
}

/// Bad URDFs of tests/urdf: the file, the line the error points at and its message.
const BAD_URDFS: &[(&str, usize, &str)] = &[
    (
        "negative_damping.urdf",
        10,
        "joint `j1`: its <dynamics> damping -1 is not a finite non-negative number",
    ),
    (
        "nan_friction.urdf",
        10,
        "joint `j1`: its <dynamics> friction NaN is not a finite non-negative number",
    ),
    ("branching.urdf", 4, "the chain branches at link `base`"),
    ("floating.urdf", 11, "joint `j2` is floating"),
    ("planar.urdf", 11, "joint `j2` is planar"),
    (
        "mimic.urdf",
        11,
        "joint `j2` on the chain mimics joint `j1` (<mimic>)",
    ),
    (
        "trailing.urdf",
        15,
        "`<robot>` after the root element ends: a URDF is one `<robot>` element",
    ),
    ("trailing_text.urdf", 14, "text after the root element ends"),
    (
        "second_decl.urdf",
        3,
        "an XML declaration after the start of the file",
    ),
    (
        "massless_body.urdf",
        6,
        "the body moved by joint `j2` (link `l2`) has no mass",
    ),
    ("malformed.urdf", 10, "the elements are not properly nested"),
    (
        "cycle.urdf",
        11,
        "the joints form a cycle through joint `ab`",
    ),
    (
        "self_parent.urdf",
        8,
        "its parent and child are the same link `l1`",
    ),
    (
        "two_parents.urdf",
        9,
        "link `l1` is the child of two joints, `j1` (line 7) and `j3`",
    ),
    (
        "duplicate_joint.urdf",
        8,
        "joint `j1` is declared twice (also on line 7)",
    ),
    (
        "injection.urdf",
        8,
        "joint name \"j2\\npub fn evil() {}\": names may hold only",
    ),
    (
        "bidi.urdf",
        6,
        "link name \"l2\\u{202e}\": names may hold only",
    ),
    (
        "nan_origin.urdf",
        8,
        "joint `j2`: its <origin> or <axis> has a number that is not finite",
    ),
    (
        "huge_mass.urdf",
        5,
        "link `l1`: its <inertial> has a number that is not finite",
    ),
    // located at the attribute, though written in single quotes with
    // space around `=`
    (
        "single_quotes.urdf",
        11,
        "joint `j2` refers to the unknown link \"nowhere\"",
    ),
    (
        "rpy_and_quat.urdf",
        11,
        "<origin> has both `rpy` and `quat_xyzw`",
    ),
    (
        "quat_zero.urdf",
        11,
        "`quat_xyzw=\"0 0 0 0\"` is not a rotation",
    ),
    (
        "quat_nan.urdf",
        11,
        "`quat_xyzw=\"NaN 0 0 1\"` is not a rotation",
    ),
    (
        "nul_reference.urdf",
        12,
        "`&#0;` is not a character XML allows",
    ),
    (
        "open_comment.urdf",
        12,
        "this comment is never closed by `-->`",
    ),
    ("open_cdata.urdf", 12, "this CDATA section is never closed"),
    // M singular at the second joint: located at that joint (from the
    // typed joint of the generator's error, no longer from its text)
    (
        "singular_joint.urdf",
        8,
        "(it shows at joint `j2`: its body may have no mass or inertia that the joint moves)",
    ),
    // its default R underflowed to 0 and the import failed as an
    // internal error pointing into the arm file it never wrote
    (
        "huge_inertia.urdf",
        4,
        "joint `j1`: the inertia it moves (Mᵢᵢ(0) = 1e160)",
    ),
];

/// `cargo xtask import-urdf` on bad URDFs: exit 2, `file:line:col: message`
/// pointing at the offending element, and no output file.
#[test]
fn import_urdf_rejects_bad_files_and_writes_nothing() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/urdf");
    for &(file, line, msg) in BAD_URDFS {
        let out_dir = scratch(file);
        let out = out_dir.join("arm.rs");
        let path = dir.join(file);
        let res = xtask()
            .args(["import-urdf"])
            .arg(&path)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&res.stderr);
        assert_eq!(res.status.code(), Some(2), "{file}: {stderr}");
        let prefix = format!("{}:{line}:", path.display());
        assert!(
            stderr.starts_with(&prefix),
            "{file}: expected `{prefix}..`, got {stderr}"
        );
        assert!(stderr.contains(msg), "{file}: expected `{msg}` in {stderr}");
        assert!(!out.exists(), "{file}: wrote {}", out.display());
    }
}

/// URDFs made at run time: 100 000 nested elements, and UTF-16 text.
#[test]
fn import_urdf_refuses_deep_and_utf16_files() {
    let gen_dir = scratch("generated-urdf");
    std::fs::create_dir_all(&gen_dir).unwrap();
    let deep = gen_dir.join("deep.urdf");
    std::fs::write(
        &deep,
        format!(
            "<robot name=\"r\">\n{}{}</robot>\n",
            "<a>".repeat(100_000),
            "</a>".repeat(100_000)
        ),
    )
    .unwrap();
    let utf16 = gen_dir.join("utf16.urdf");
    let mut bytes = vec![0xff, 0xfe];
    for u in "<robot name=\"r\"/>".encode_utf16() {
        bytes.extend(u.to_le_bytes());
    }
    std::fs::write(&utf16, bytes).unwrap();
    for (path, line, msg) in [
        (&deep, 2, "XML elements nested deeper than 64 levels"),
        (
            &utf16,
            1,
            "the URDF is not UTF-8 text (it looks like UTF-16)",
        ),
    ] {
        let out = gen_dir.join("arm.rs");
        let res = xtask()
            .args(["import-urdf"])
            .arg(path)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&res.stderr);
        assert_eq!(res.status.code(), Some(2), "{}: {stderr}", path.display());
        assert!(
            stderr.starts_with(&format!("{}:{line}:", path.display())),
            "{stderr}"
        );
        assert!(stderr.contains(msg), "{stderr}");
        assert!(!out.exists());
    }
}

/// A link without `<inertial>` is zero mass when its body has mass; a
/// `--tip` that is not a link is refused.
#[test]
fn import_urdf_takes_tool_frames_and_refuses_a_wrong_tip() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/urdf");
    // A link without <inertial> (an empty tool or flange frame) is zero mass,
    // not an error, when the body it belongs to has mass.
    let out = scratch("tool-frame").join("arm.rs");
    let res = xtask()
        .args(["import-urdf"])
        .arg(dir.join("missing_inertial.urdf"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    assert!(out.exists());
    // A tip that is not a link.
    let out = scratch("tip").join("arm.rs");
    let res = xtask()
        .args(["import-urdf"])
        .arg(dir.join("branching.urdf"))
        .args(["--tip", "nowhere", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(res.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&res.stderr).contains("--tip `nowhere` is not a link"));
    assert!(!out.exists());
}

/// Every committed arm file that came from a URDF is what the importer makes
/// of the committed URDF today (the import's staleness test).
#[test]
fn imported_arm_files_are_fresh() {
    let root = xtask::workspace_root();
    let mut checked = 0;
    for entry in std::fs::read_dir(root.join("arm-models/src")).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let Some(cmd) = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("// Imported by `cargo xtask import-urdf "))
        else {
            continue;
        };
        let cmd = cmd.split('`').next().unwrap();
        let parts: Vec<&str> = cmd.split_whitespace().collect();
        let urdf = parts[0];
        let mut options = xtask::urdf::ImportOptions::default();
        for pair in parts[1..].chunks(2) {
            match pair {
                ["--tip", t] => options.tip = Some(t.to_string()),
                ["--snap-tol", t] => options.snap_tol = t.parse().unwrap(),
                ["--armature", a] => {
                    options.armature = Some(a.split(',').map(|v| v.parse().unwrap()).collect())
                }
                ["--payload", l] => options.payload = Some(l.to_string()),
                ["--gravity", g] => {
                    let v: Vec<f64> = g.split(',').map(|v| v.parse().unwrap()).collect();
                    options.gravity = Some([v[0], v[1], v[2]]);
                }
                other => panic!("{}: unknown header flags {other:?}", path.display()),
            }
        }
        let name = path.file_stem().unwrap().to_str().unwrap();
        let imp =
            xtask::urdf::import_with(&root.join("arm-models/urdf").join(urdf), name, &options)
                .unwrap();
        assert_eq!(
            imp.text,
            text,
            "{}: stale; re-run `cargo xtask import-urdf arm-models/urdf/{urdf}{} --out {}`",
            path.display(),
            parts[1..]
                .iter()
                .map(|p| format!(" {p}"))
                .collect::<String>(),
            path.display()
        );
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} imported arm files");
}

#[test]
fn a_file_that_is_not_utf8_is_bad_input_at_its_first_invalid_byte() {
    let dir = scratch("utf8");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("bad.rs");
    std::fs::write(&model, b"derive_riccati::arm! {\n    name: a\xff\xfe,\n}\n").unwrap();
    let out = generate(&[], &model, &dir.join("out"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.rs:2:12: the file is not UTF-8"), "{err}");
    assert!(!dir.join("out").exists());
}

#[test]
fn a_target_that_cannot_be_replaced_leaves_every_file_unwritten() {
    let dir = scratch("staged");
    let out_dir = dir.join("out");
    std::fs::create_dir_all(out_dir.join("cylindrical.rs")).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let two = format!(
        "{}\n{}",
        std::fs::read_to_string(root.join("arm-models/src/planar2.rs")).unwrap(),
        std::fs::read_to_string(root.join("arm-models/src/cylindrical.rs")).unwrap()
    );
    let model = dir.join("two.rs");
    std::fs::write(&model, two).unwrap();
    let out = generate(&[], &model, &out_dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("is a directory; nothing was written"), "{err}");
    let left: Vec<_> = std::fs::read_dir(&out_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        left,
        vec!["cylindrical.rs".to_string()],
        "written: {left:?}"
    );
}

/// A URDF that rounds π/2 (1.5708): by default the angles stay parameters
/// and the import says how many were near misses; `--snap-tol 1e-4` writes
/// them exactly and prints the largest change it made.
#[test]
fn snap_tolerance_is_an_option_with_its_error_reported() {
    let dir = scratch("snap");
    std::fs::create_dir_all(&dir).unwrap();
    let src = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/urdf/missing_inertial.urdf"),
    )
    .unwrap()
    .replace("rpy=\"1.5707963267948966 0 0\"", "rpy=\"1.5708 0 0\"");
    let urdf = dir.join("rounded.urdf");
    std::fs::write(&urdf, src).unwrap();
    let run = |extra: &[&str], out: &Path| {
        let res = xtask()
            .args(["import-urdf"])
            .arg(&urdf)
            .args(extra)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap();
        assert!(
            res.status.success(),
            "{}",
            String::from_utf8_lossy(&res.stderr)
        );
        (
            String::from_utf8_lossy(&res.stderr).into_owned(),
            std::fs::read_to_string(out).unwrap(),
        )
    };
    let (err, text) = run(&[], &dir.join("a.rs"));
    assert!(err.contains("2 angle(s) lie within 1e-3 rad"), "{err}");
    assert!(text.contains("roll"), "the rounded angles stay parameters");
    let (err, text) = run(&["--snap-tol", "1e-4"], &dir.join("b.rs"));
    assert!(
        err.contains("2 angle(s) written as exact multiples of π/2"),
        "{err}"
    );
    assert!(err.contains("3.600e-6 rad"), "{err}");
    assert!(!text.contains("roll"));
    let bad = xtask()
        .args(["import-urdf"])
        .arg(&urdf)
        .args(["--snap-tol", "1", "--out"])
        .arg(dir.join("c.rs"))
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
}

/// Names reach the arm file's comments and docs: every payload that could
/// end a comment, a string or an item is refused at the joint's line.
#[test]
fn urdf_names_with_code_payloads_are_refused() {
    let dir = scratch("payloads");
    std::fs::create_dir_all(&dir).unwrap();
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/urdf/two_parents.urdf"),
    )
    .unwrap()
    .replace(
        "  <joint name=\"j3\" type=\"fixed\"><parent link=\"l2\"/><child link=\"l1\"/></joint>\n",
        "",
    );
    for (k, payload) in [
        "j2 */ pub fn evil() {} /*",
        "j2}",
        "j2&quot;",
        "#[no_mangle]",
        "j2&#10;fn x(){}",
        "j2&#x202e;",
    ]
    .iter()
    .enumerate()
    {
        let urdf = dir.join(format!("p{k}.urdf"));
        std::fs::write(
            &urdf,
            base.replace("name=\"j2\"", &format!("name=\"{payload}\"")),
        )
        .unwrap();
        let out = dir.join(format!("p{k}.rs"));
        let res = xtask()
            .args(["import-urdf"])
            .arg(&urdf)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&res.stderr);
        assert_eq!(res.status.code(), Some(2), "{payload}: {err}");
        assert!(err.contains(":8:3: joint name"), "{payload}: {err}");
        assert!(err.contains("names may hold only"), "{payload}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{payload}: {err}");
        assert!(!out.exists());
    }
}

const TASKS: [&str; 8] = [
    "generate",
    "test",
    "verify",
    "compare",
    "import-urdf",
    "reproduce",
    "simulate",
    "bench",
];

/// Every task answers `--help` with its options and an example, exit 0.
#[test]
fn every_task_has_help() {
    for task in TASKS {
        let out = xtask().args([task, "--help"]).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(0), "{task}: {text}");
        assert!(text.contains("Usage: cargo xtask"), "{task}: {text}");
        assert!(text.contains("Example"), "{task}: {text}");
        assert!(
            text.contains(&format!("cargo xtask {task}")),
            "{task}: {text}"
        );
    }
    let out = xtask().arg("--help").output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    for task in TASKS {
        assert!(
            String::from_utf8_lossy(&out.stdout).contains(task),
            "{task}"
        );
    }
}

/// An unknown flag is one line naming it and the help to read, exit 2.
#[test]
fn an_unknown_flag_is_one_line_and_exit_2() {
    for task in TASKS {
        let out = xtask().args([task, "--no-such-flag"]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{task}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{task}: {err}");
        assert!(
            err.contains("--no-such-flag") && err.contains(&format!("cargo xtask {task} --help")),
            "{task}: {err}"
        );
    }
    let out = xtask().arg("no-such-task").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr)
            .trim_end()
            .lines()
            .count(),
        1
    );
}

/// `compare --model FILE --hand FILE` compares an arm outside the workspace.
#[test]
fn compare_takes_a_model_file_from_anywhere() {
    let dir = std::env::temp_dir().join(format!("xtask-compare-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let model = dir.join("my_arm.rs");
    let hand = dir.join("my_arm.hand");
    std::fs::copy(root.join("arm-models/src/cylindrical.rs"), &model).unwrap();
    std::fs::copy(root.join("arm-models/hand/cylindrical.hand"), &hand).unwrap();
    let out = xtask()
        .args(["compare", "--model"])
        .arg(&model)
        .arg("--hand")
        .arg(&hand)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let shipped = xtask().args(["compare", "cylindrical"]).output().unwrap();
    let shipped = String::from_utf8_lossy(&shipped.stdout);
    // the same verdicts as the workspace's copy of the model
    let verdicts = |t: &str| -> Vec<String> {
        t.lines()
            .filter(|l| l.starts_with('|'))
            .map(str::to_string)
            .collect()
    };
    assert!(!verdicts(&text).is_empty(), "{text}");
    assert_eq!(verdicts(&text), verdicts(&shipped));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A URDF as robots ship it: the UR5 with a `<ros2_control>` block (whose
/// `<joint>` elements have no parent or child), `<gazebo>` and
/// `<transmission>` extensions, and an antenna fixed to the base whose
/// inertia is not physical. The import skips the extensions, ignores the
/// antenna (it never moves with the chain) saying so, and writes exactly
/// the arm file of the plain UR5; a wrong `--tip` lists the chain ends.
#[test]
fn urdfs_as_they_ship_import_like_the_plain_file() {
    let root = xtask::workspace_root();
    let plain = std::fs::read_to_string(root.join("arm-models/urdf/ur5_robot.urdf")).unwrap();
    let extras = r#"
  <ros2_control name="ur5_hw" type="system">
    <hardware><plugin>mock_components/GenericSystem</plugin></hardware>
    <joint name="shoulder_pan_joint">
      <command_interface name="position"><param name="min">-6.28</param></command_interface>
      <state_interface name="position"/>
    </joint>
    <joint name="elbow_joint"><state_interface name="velocity"/></joint>
  </ros2_control>
  <gazebo reference="base_link"><material>Gazebo/Grey</material><link name="fake"/></gazebo>
  <transmission name="t1"><joint name="wrist_1_joint"><hardwareInterface>x</hardwareInterface></joint></transmission>
  <vendor:extension xmlns:vendor="urn:x"><joint>no attributes at all</joint></vendor:extension>
  <link name="antenna_link">
    <inertial><mass value="0.01"/><origin xyz="0 0 0.1"/>
      <inertia ixx="-3.5e-8" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <joint name="antenna_joint" type="fixed">
    <parent link="base_link"/><child link="antenna_link"/><origin xyz="0 0 0.2"/>
  </joint>
</robot>"#;
    let shipped = plain.replacen("</robot>", extras, 1);
    let run = |text: &str, dir: &str, tip: Option<&str>| {
        let d = scratch(dir);
        std::fs::create_dir_all(&d).unwrap();
        let urdf = d.join("ur5_robot.urdf");
        std::fs::write(&urdf, text).unwrap();
        let out = d.join("arm.rs");
        let mut cmd = xtask();
        cmd.args(["import-urdf"]).arg(&urdf).arg("--out").arg(&out);
        if let Some(t) = tip {
            cmd.args(["--tip", t]);
        }
        let res = cmd.output().unwrap();
        (
            res.status.code(),
            String::from_utf8_lossy(&res.stderr).into_owned(),
            std::fs::read_to_string(&out).ok(),
        )
    };
    let (code, _, want) = run(&plain, "plain-ur5", None);
    assert_eq!(code, Some(0));
    let (code, stderr, got) = run(&shipped, "shipped-ur5", None);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(got, want, "the extensions or the antenna changed the arm");
    // (the stock UR5 file has its own <gazebo> and <transmission> elements)
    assert!(
        stderr.contains("<ros2_control> ×1")
            && stderr.contains("<gazebo> ×")
            && stderr.contains("<transmission> ×")
            && stderr.contains("<vendor:extension> ×1"),
        "{stderr}"
    );
    assert!(stderr.contains("antenna_link"), "{stderr}");
    // no --tip given: the header does not claim one
    assert!(!want.unwrap().lines().next().unwrap().contains("--tip"));
    // a wrong tip names the ends of the moving chains
    let (code, stderr, got) = run(&shipped, "wrong-tip", Some("wrist_3"));
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("`wrist_3_link`"), "{stderr}");
    assert!(got.is_none());
    // an unphysical inertia on a link that moves, merged into a valid body,
    // is named (see looks_and_merged_components_do_not_refuse_a_file for
    // the lone link, which is refused)
    let bad = plain.replacen(
        "</robot>",
        &extras.replace(
            "<parent link=\"base_link\"/>",
            "<parent link=\"wrist_3_link\"/>",
        ),
        1,
    );
    let (code, stderr, _) = run(&bad, "moving-antenna", None);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stderr.contains("link `antenna_link`")
            && stderr.contains("positive semi-definite")
            && stderr.contains("which is a valid rigid body"),
        "{stderr}"
    );
}

/// A `--model` path is user input that reaches the generated file's first
/// line: a newline in it must not start a line of code there.
#[test]
fn a_model_path_cannot_inject_code_into_the_generated_file() {
    let root = xtask::workspace_root();
    let base = scratch("path-injection");
    let dir = base.join("x\n#![doc = include_str!(\"/etc/hostname\")]\n\u{202e}");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("arm.rs");
    std::fs::copy(root.join("arm-models/src/planar2.rs"), &model).unwrap();
    let out_dir = base.join("out");
    let res = generate(&[], &model, &out_dir);
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let text = std::fs::read_to_string(out_dir.join("planar2.rs")).unwrap();
    let first = text.lines().next().unwrap();
    assert!(first.starts_with("// @generated"), "{first}");
    assert!(first.contains("\\u{a}#![doc = include_str!"), "{first}");
    assert!(!text.contains("\u{202e}"));
    assert!(
        !text.lines().any(|l| l.starts_with("#![doc = include_str!")),
        "the path became code"
    );
    let _ = std::fs::remove_dir_all(&base);
}

/// What real files carry that does not touch the dynamics: a `<texture/>`
/// without a file name in a `<visual>` (iCub), an unknown geometry in a
/// `<collision>`, and a sensor mount whose own rounded inertia breaks the
/// triangle inequality but is merged into a valid body (PR2, Romeo). The
/// arm is the same as without them; a lone link with that inertia is
/// still refused, at the link.
#[test]
fn looks_and_merged_components_do_not_refuse_a_file() {
    let root = xtask::workspace_root();
    let plain = std::fs::read_to_string(root.join("arm-models/urdf/ur5_robot.urdf")).unwrap();
    let run_tip = |text: &str, dir: &str, tip: &str| {
        let d = scratch(dir);
        std::fs::create_dir_all(&d).unwrap();
        let urdf = d.join("ur5_robot.urdf");
        std::fs::write(&urdf, text).unwrap();
        let out = d.join("arm.rs");
        let res = xtask()
            .args(["import-urdf"])
            .arg(&urdf)
            .arg("--out")
            .arg(&out)
            .args(["--tip", tip])
            .output()
            .unwrap();
        (
            res.status.code(),
            String::from_utf8_lossy(&res.stderr).into_owned(),
            std::fs::read_to_string(&out).ok(),
        )
    };
    let run = |text: &str, dir: &str| run_tip(text, dir, "wrist_3_link");
    let (code, _, want) = run(&plain, "looks-plain");
    assert_eq!(code, Some(0));
    let looks = plain.replacen(
        "<link name=\"shoulder_link\">",
        "<link name=\"shoulder_link\">\n    <visual><geometry><mesh filename=\"x.dae\"/></geometry>\
         <material name=\"m\"><texture /><color rgba=\"0 0 0 1\"/></material></visual>\n    \
         <collision><geometry><capsule radius=\"0.1\"/></geometry></collision>",
        1,
    );
    let mount = r#"
  <link name="sensor_mount_link">
    <inertial><mass value="0.05"/><origin xyz="0 0 0"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-2"/></inertial>
  </link>
  <joint name="sensor_mount_joint" type="fixed">
    <parent link="forearm_link"/><child link="sensor_mount_link"/><origin xyz="0 0 0.1"/>
  </joint>
</robot>"#;
    let (code, stderr, got) = run(&looks, "looks");
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(got, want, "a <visual> or <collision> changed the arm");
    let (code, stderr, got) = run(&plain.replacen("</robot>", mount, 1), "mount");
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stderr.contains("link `sensor_mount_link`")
            && stderr.contains("triangle inequality")
            && stderr.contains("which is a valid rigid body"),
        "{stderr}"
    );
    assert_ne!(
        got, want,
        "the mount's mass must be merged into the forearm"
    );
    // the same inertia alone on a moving body is refused, at its link
    let alone = plain.replacen(
        "</robot>",
        &mount
            .replace("type=\"fixed\"", "type=\"revolute\"")
            .replace(
                "<origin xyz=\"0 0 0.1\"/>",
                "<origin xyz=\"0 0 0.1\"/><axis xyz=\"0 0 1\"/><limit effort=\"1\" velocity=\"1\" lower=\"-1\" upper=\"1\"/>",
            ),
        1,
    );
    let (code, stderr, got) = run_tip(&alone, "mount-alone", "sensor_mount_link");
    // (the text before the tag ends in the tag's own line)
    let line = alone[..alone.find("<link name=\"sensor_mount_link\"").unwrap()]
        .lines()
        .count();
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("ur5_robot.urdf:{line}:"))
            && stderr.contains("triangle inequality"),
        "{stderr}"
    );
    assert!(got.is_none());
}

/// An arm name the generated code reserves is refused as a name, not
/// blamed on the URDF.
#[test]
fn a_reserved_arm_name_is_refused_as_a_name() {
    let root = xtask::workspace_root();
    let out = scratch("reserved-name").join("arm.rs");
    let res = xtask()
        .args(["import-urdf"])
        .arg(root.join("arm-models/urdf/ur5_robot.urdf"))
        .args(["--name", "x", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("the arm name `x` from --name cannot be a module name: `x` is used by the generated code"),
        "{stderr}"
    );
    assert!(!out.exists());
}

/// `verify --model` with a path that is not a file, and `--urdf` with a
/// shipped arm, are bad input (exit 2) before anything is built.
#[test]
fn verify_of_a_file_checks_its_arguments_first() {
    let res = xtask()
        .args(["verify", "--model", "no/such/arm.rs"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("no/such/arm.rs: no such file"), "{stderr}");
    let res = xtask()
        .args(["verify", "--model", "ur5", "--urdf", "x.urdf"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--urdf needs --model FILE"), "{stderr}");
}

#[test]
fn bench_of_a_file_checks_it_before_building() {
    let dir = scratch("bench-args");
    std::fs::create_dir_all(&dir).unwrap();
    let run = |args: &[&str]| {
        let res = xtask().arg("bench").args(args).output().unwrap();
        (
            res.status.code(),
            String::from_utf8_lossy(&res.stderr).to_string(),
        )
    };
    let (code, stderr) = run(&["--model", "no/such/arm.rs"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("--model no/such/arm.rs:"), "{stderr}");
    // --urdf without --model: clap's usage error
    let (code, stderr) = run(&["--urdf", "x.urdf"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("--model"), "{stderr}");
    let planar = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../arm-models/src/planar2.rs"),
    )
    .unwrap();
    // two arms in one file
    let two = dir.join("two.rs");
    std::fs::write(
        &two,
        format!(
            "{planar}\n{}",
            planar.replace("name: planar2", "name: other")
        ),
    )
    .unwrap();
    let (code, stderr) = run(&["--model", two.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("holds 2 arms; bench takes a file with one"),
        "{stderr}"
    );
    // a name the benchmark crate uses itself
    let pin = dir.join("pin.rs");
    std::fs::write(&pin, planar.replace("name: planar2", "name: pin")).unwrap();
    let (code, stderr) = run(&["--model", pin.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("collides with the benchmark crate's own `pin`"),
        "{stderr}"
    );
    // a missing URDF
    let one = dir.join("one.rs");
    std::fs::write(&one, &planar).unwrap();
    let (code, stderr) = run(&["--model", one.to_str().unwrap(), "--urdf", "no.urdf"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("--urdf no.urdf: no such file"), "{stderr}");
    // a bad arm file: its own error with its location
    let bad = dir.join("bad.rs");
    std::fs::write(&bad, planar.replace("name: planar2", "name: 2planar")).unwrap();
    let (code, stderr) = run(&["--model", bad.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains(&format!("{}:", bad.display())), "{stderr}");
}

#[test]
fn an_axis_near_the_largest_double_is_a_direction_not_zero() {
    // (0, 0, 1e308): its squared norm overflows; the direction is z
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/urdf/huge_axis.urdf");
    let out_dir = scratch("huge-axis");
    std::fs::create_dir_all(&out_dir).unwrap();
    let out = out_dir.join("arm.rs");
    let res = xtask()
        .arg("import-urdf")
        .arg(&path)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let j2 = text.lines().find(|l| l.contains("xyz: [o2x")).unwrap();
    assert!(j2.contains("axis: [0, 0, 1]"), "{j2}");
}

#[test]
fn compare_locates_a_default_it_cannot_make_exact() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let cyl = std::fs::read_to_string(root.join("arm-models/src/cylindrical.rs")).unwrap();
    let hand = root.join("arm-models/hand/cylindrical.hand");
    let dir = scratch("compare-exact");
    std::fs::create_dir_all(&dir).unwrap();
    for (case, from, to, needle) in [
        (
            "param",
            "g: 9.81",
            "g: 1e30",
            "parameter `g` = 1e30 has no exact rational form",
        ),
        (
            "weight",
            "r_weight: [0.0002,",
            "r_weight: [1e30,",
            "weight entry (1, 1) = 1e30 has no exact rational form",
        ),
    ] {
        assert!(cyl.contains(from), "{case}");
        let text = cyl.replace(from, to);
        let model = dir.join(format!("{case}.rs"));
        std::fs::write(&model, &text).unwrap();
        let res = xtask()
            .args(["compare", "--model"])
            .arg(&model)
            .arg("--hand")
            .arg(&hand)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&res.stderr);
        assert_eq!(res.status.code(), Some(2), "{case}: {stderr}");
        // at the line where the value is written
        let line = text.lines().position(|l| l.contains(to)).unwrap() + 1;
        let prefix = format!("{}:{line}:", model.display());
        assert!(stderr.starts_with(&prefix), "{case}: {stderr}");
        assert!(stderr.contains(needle), "{case}: {stderr}");
    }
}

#[test]
fn generate_lang_c_writes_a_header_and_a_source_or_refuses_with_the_reason() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = scratch("lang-c");
    let res = generate(
        &["--lang", "c"],
        &root.join("arm-models/src/planar2.rs"),
        &out,
    );
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let h = std::fs::read_to_string(out.join("planar2.h")).unwrap();
    let c = std::fs::read_to_string(out.join("planar2.c")).unwrap();
    assert!(
        h.contains("void planar2_riccati_rhs(const planar2_params *p"),
        "{h}"
    );
    assert!(c.contains("#include \"planar2.h\""));
    // a joint named like a C keyword: refused for C, nothing written
    let text = std::fs::read_to_string(root.join("arm-models/src/planar2.rs"))
        .unwrap()
        .replace("q1", "int");
    let dir = scratch("lang-c-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("arm.rs");
    std::fs::write(&model, text).unwrap();
    let res = generate(&["--lang", "c"], &model, &dir.join("out"));
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("`int` of `planar2` is a C keyword"),
        "{stderr}"
    );
    assert!(!dir.join("out").exists());
}

/// `--scalar f32` (the README's line for a Cortex-M4F): the module is in
/// f32 with libm's f32 functions, byte-identical to the workspace's own
/// f32 module of the same arm; an arm block's `scalar: f32` is refused for
/// C, and `--lang c` with `--scalar` is refused by the command line.
#[test]
fn generate_scalar_f32_writes_the_single_precision_module() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = scratch("scalar-f32");
    let res = generate(
        &["--math", "libm", "--scalar", "f32"],
        &root.join("arm-models/src/planar2.rs"),
        &out,
    );
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let text = std::fs::read_to_string(out.join("planar2.rs")).unwrap();
    assert!(text.contains("pub type Real = f32;"), "{text}");
    assert!(text.contains("libm::sinf(") || text.contains("libm::cosf("));
    let shipped = std::fs::read_to_string(root.join("no-std-check/src/single/planar2.rs")).unwrap();
    // the same but for the source path in the first line
    assert_eq!(
        text.split_once('\n').unwrap().1,
        shipped.split_once('\n').unwrap().1
    );
    let res = generate(
        &["--lang", "c", "--scalar", "f32"],
        &root.join("arm-models/src/cylindrical.rs"),
        &scratch("scalar-f32-c"),
    );
    assert_eq!(
        res.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let dir = scratch("scalar-f32-block");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("arm.rs");
    let block = std::fs::read_to_string(root.join("arm-models/src/planar2.rs"))
        .unwrap()
        .replacen("name: planar2,", "name: planar2,\n    scalar: f32,", 1);
    std::fs::write(&model, block).unwrap();
    let res = generate(&["--lang", "c"], &model, &dir.join("out"));
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("computes in `double` only"), "{stderr}");
    assert!(!dir.join("out").exists());
}

/// Sizes that were slow: a URDF of 1200 links fixed to a one-joint chain
/// imports (its attribute scan was quadratic: 18 s for 800 links), and one
/// beyond the link limit is refused at the first link past it.
#[test]
fn many_links_import_or_are_refused_at_the_limit() {
    let urdf = |n: usize| {
        let links: String = (0..n)
            .map(|i| format!("<link name=\"l{i}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n"))
            .collect();
        let joints: String = (1..n)
            .map(|i| format!("<joint name=\"f{i}\" type=\"fixed\"><parent link=\"l{}\"/><child link=\"l{i}\"/><origin xyz=\"0 0 0.1\" rpy=\"0 0 0\"/></joint>\n", i - 1))
            .collect();
        format!("<?xml version=\"1.0\"?>\n<robot name=\"big\">\n<link name=\"base\"/>\n<joint name=\"j1\" type=\"revolute\"><parent link=\"base\"/><child link=\"l0\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n{links}{joints}</robot>\n")
    };
    let dir = scratch("many-links");
    std::fs::create_dir_all(&dir).unwrap();
    for (n, ok) in [(1200, true), (2500, false)] {
        let path = dir.join(format!("l{n}.urdf"));
        std::fs::write(&path, urdf(n)).unwrap();
        let out = dir.join(format!("l{n}.rs"));
        let res = xtask()
            .arg("import-urdf")
            .arg(&path)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&res.stderr);
        if ok {
            assert!(res.status.success(), "{n}: {stderr}");
        } else {
            assert_eq!(res.status.code(), Some(2), "{n}: {stderr}");
            // link 2000 (0-based: `base` on line 3, then l0 on line 5, …)
            assert!(
                stderr.starts_with(&format!("{}:2004:1:", path.display())),
                "{stderr}"
            );
            assert!(stderr.contains("at most 2000 are read"), "{stderr}");
            assert!(!out.exists());
        }
    }
}

/// A group written right after a term, nested 50 000 deep, in a hand file
/// and in simulate's reference: a located error, not a stack overflow
/// (printing the group in the message recursed as deep as it nests).
#[test]
fn a_deep_group_after_a_term_is_an_error_not_a_crash() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = scratch("juxtaposed");
    std::fs::create_dir_all(&dir).unwrap();
    let hand = dir.join("deep.hand");
    let deep = format!("1 {}1{}", "(".repeat(50_000), ")".repeat(50_000));
    std::fs::write(&hand, format!("model: cylindrical\nM = {deep}\n")).unwrap();
    let res = xtask()
        .args(["compare", "--model"])
        .arg(root.join("arm-models/src/cylindrical.rs"))
        .arg("--hand")
        .arg(&hand)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{stderr:.300}");
    assert!(
        stderr.starts_with(&format!("{}:2:7:", hand.display())),
        "{stderr:.300}"
    );
    assert!(
        stderr.len() < 400,
        "the message echoes the input: {} bytes",
        stderr.len()
    );
}

/// `--payload LINK`: that link's body keeps every inertial value as a
/// parameter, its zeros included (so a payload can be set at run time
/// without regenerating), the last body's zeros fold as any other's, the
/// arm file records the flag, and a link that does not move with the chain
/// is refused with the ones that do.
#[test]
fn a_payload_link_keeps_its_inertial_data_as_parameters() {
    use xtask::urdf::{import_with, ImportOptions};
    let urdf = xtask::workspace_root().join("arm-models/urdf/ur5_robot.urdf");
    let with = |payload: Option<&str>| {
        let options = ImportOptions {
            tip: Some("wrist_3_link".into()),
            payload: payload.map(str::to_string),
            ..ImportOptions::default()
        };
        import_with(&urdf, "ur5p", &options)
    };
    let last = with(None).unwrap().text;
    assert!(last.contains("mass: m6, com: [c6x, c6y, c6z]"), "{last}");
    assert!(last.contains("mass: m3, com: [0, 0, c3z]"), "{last}");
    let third = with(Some("forearm_link")).unwrap().text;
    assert!(third.contains("--payload forearm_link"), "{third}");
    assert!(third.contains("mass: m3, com: [c3x, c3y, c3z]"), "{third}");
    assert!(
        third.contains("inertia: [i3xx, i3xy, i3xz, i3yy, i3yz, i3zz]"),
        "{third}"
    );
    assert!(third.contains("mass: m6, com: [0, 0, 0]"), "{third}");
    // the file generates, with the payload's entries in Params
    let dir = scratch("payload-link");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("ur5p.rs");
    std::fs::write(&file, &third).unwrap();
    let out = dir.join("out");
    let status = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["generate", "--model"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let module = std::fs::read_to_string(out.join("ur5p.rs")).unwrap();
    assert!(module.contains("pub c3x: f64"), "c3x in Params");
    match with(Some("base_link")) {
        Err(xtask::TaskError::BadInput(msg)) => {
            assert!(
                msg.contains("`base_link` is not a link that moves with the chain"),
                "{msg}"
            );
            assert!(msg.contains("forearm_link"), "{msg}");
        }
        other => panic!("{:?}", other.map(|i| i.text)),
    }
    let _ = std::fs::remove_dir_all(&dir);
}
