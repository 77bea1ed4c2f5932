//! Fuzzing the two inputs users write, bounded for CI: random token
//! mutations of every small committed model file (through `generate`) and of
//! the committed URDFs (through `import-urdf`). The oracle holds in every
//! case: the result is a module that parses as Rust (or an arm file that
//! generates), or bad input with a `file:line:col:` location inside the
//! input; never a panic, an internal error, or a file written on failure.
//! (An abort, e.g. a stack overflow, ends the test binary: that fails too.)
//! The regression corpus in `tests/corpus` holds the samples that once
//! crashed, hung or passed silently, each with the message it must give.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use xtask::{commit, generate_source, TaskError};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("xtask-fuzz-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Tokens of a source text: identifier/number runs, single punctuation
/// characters and whitespace runs (so that joining them gives the text back).
fn tokens(text: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut cur = String::new();
    let kind = |c: char| {
        if c.is_alphanumeric() || c == '_' || c == '.' {
            0
        } else if c.is_whitespace() {
            1
        } else {
            2
        }
    };
    for c in text.chars() {
        let k = kind(c);
        if let Some(p) = cur.chars().last() {
            if kind(p) != k || k == 2 {
                out.push(std::mem::take(&mut cur));
            }
        }
        cur.push(c);
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// What a careless or hostile user types.
const NASTY: &[&str] = &[
    "_",
    "0",
    "-1",
    "1e400",
    "NaN",
    "inf",
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    "ln",
    "sqrt",
    "q1",
    "fn",
    "\"x\"",
    "\u{a0}",
    "^",
    "/",
    "-",
    "*",
    "99999999999999999999999999999999",
    "1e-320",
    "pi",
    "v",
    "\n",
    "//",
    "/*",
    "'",
    "#",
    "\u{202e}",
    "mass",
    "joints",
    "sin(",
    "0.5",
    "^64",
];

#[derive(Clone, Debug)]
enum Edit {
    Delete(usize),
    Duplicate(usize),
    Swap(usize, usize),
    Replace(usize, usize),
    Insert(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<usize>().prop_map(Edit::Delete),
        any::<usize>().prop_map(Edit::Duplicate),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::Swap(a, b)),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::Replace(a, b)),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::Insert(a, b)),
    ]
}

fn mutate(text: &str, edits: &[Edit]) -> String {
    let mut t = tokens(text);
    for e in edits {
        if t.is_empty() {
            break;
        }
        let n = t.len();
        match *e {
            Edit::Delete(i) => {
                t.remove(i % n);
            }
            Edit::Duplicate(i) => {
                let x = t[i % n].clone();
                t.insert(i % n, x);
            }
            Edit::Swap(a, b) => t.swap(a % n, b % n),
            Edit::Replace(i, k) => t[i % n] = NASTY[k % NASTY.len()].to_string(),
            Edit::Insert(i, k) => t.insert(i % n, NASTY[k % NASTY.len()].to_string()),
        }
    }
    t.concat()
}

/// `label:line:col: ` with a line inside `text`.
fn located(msg: &str, label: &str, text: &str) -> bool {
    let lines = text.lines().count().max(1) + 1;
    msg.lines().all(|l| {
        let Some(rest) = l.strip_prefix(label).and_then(|r| r.strip_prefix(':')) else {
            return false;
        };
        let mut parts = rest.splitn(3, ':');
        let line: Option<usize> = parts.next().and_then(|x| x.parse().ok());
        let col: Option<usize> = parts.next().and_then(|x| x.parse().ok());
        matches!((line, col), (Some(l), Some(c)) if l >= 1 && l <= lines && c >= 1)
    })
}

fn check_model(text: &str, case: &str) -> Result<(), String> {
    let dir = scratch(&format!("model-{case}"));
    let input = dir.join("model.rs");
    std::fs::write(&input, text).unwrap();
    let out = dir.join("out");
    let res = std::panic::catch_unwind(|| {
        generate_source(&input, "model.rs", &out).and_then(|g| commit(&g, false).map(|_| g))
    });
    let verdict = match res {
        Err(_) => Err("panicked".to_string()),
        Ok(Ok(g)) => {
            for m in &g {
                syn::parse_file(&m.text)
                    .map_err(|e| format!("{}: not Rust: {e}", m.module.name))?;
            }
            Ok(())
        }
        Ok(Err(TaskError::BadInput(msg))) => {
            if !located(&msg, "model.rs", text) {
                Err(format!("bad input without a location in the input: {msg}"))
            } else if out.exists() && std::fs::read_dir(&out).unwrap().next().is_some() {
                Err("files written on failure".into())
            } else {
                Ok(())
            }
        }
        Ok(Err(e)) => Err(format!("not bad input: {e}")),
    };
    let _ = std::fs::remove_dir_all(&dir);
    verdict
}

fn small_models() -> Vec<(String, String)> {
    ["cylindrical", "planar2", "scara", "tilted2"]
        .iter()
        .map(|n| {
            let p = root().join(format!("arm-models/src/{n}.rs"));
            (n.to_string(), std::fs::read_to_string(p).unwrap())
        })
        .collect()
}

fn urdfs() -> Vec<(String, String)> {
    let mut v = vec![(
        "tilted2".to_string(),
        std::fs::read_to_string(root().join("arm-models/urdf/tilted2.urdf")).unwrap(),
    )];
    for f in ["missing_inertial", "branching", "two_parents"] {
        let p = root().join(format!("xtask/tests/urdf/{f}.urdf"));
        v.push((f.to_string(), std::fs::read_to_string(p).unwrap()));
    }
    v
}

fn check_urdf(text: &str, case: &str) -> Result<(), String> {
    let dir = scratch(&format!("urdf-{case}"));
    let input = dir.join("arm.urdf");
    std::fs::write(&input, text).unwrap();
    let label = input.display().to_string();
    let res = std::panic::catch_unwind(|| xtask::urdf::import(&input, None, "fuzzed"));
    let verdict = match res {
        Err(_) => Err("panicked".into()),
        Ok(Ok(imp)) => riccati_core::generate_from_file(&imp.text)
            .map(|_| ())
            .map_err(|e| format!("the imported arm does not generate: {}", e.render("import"))),
        Ok(Err(TaskError::BadInput(msg))) => {
            if located(&msg, &label, text) {
                Ok(())
            } else {
                Err(format!("bad input without a location in the URDF: {msg}"))
            }
        }
        Ok(Err(e)) => Err(format!("not bad input: {e}")),
    };
    let _ = std::fs::remove_dir_all(&dir);
    verdict
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_models_generate_or_are_located_bad_input(
        which in 0usize..4,
        edits in proptest::collection::vec(edit(), 1..6),
    ) {
        let (name, text) = &small_models()[which];
        let mutated = mutate(text, &edits);
        if let Err(why) = check_model(&mutated, name) {
            prop_assert!(false, "{name} with {edits:?}: {why}\n--- input ---\n{mutated}");
        }
    }

    #[test]
    fn mutated_urdfs_import_or_are_located_bad_input(
        which in 0usize..4,
        edits in proptest::collection::vec(edit(), 1..6),
    ) {
        let (name, text) = &urdfs()[which];
        let mutated = mutate(text, &edits);
        if let Err(why) = check_urdf(&mutated, name) {
            prop_assert!(false, "{name} with {edits:?}: {why}\n--- input ---\n{mutated}");
        }
    }
}

#[test]
fn the_token_split_is_lossless() {
    for (_, t) in small_models().iter().chain(&urdfs()) {
        assert_eq!(tokens(t).concat(), *t);
    }
}

/// `line_col` is `LINE:COL`, or `LINE` alone where the column is long to state.
fn expect_bad(text: &str, case: &str, line_col: &str, needle: &str) {
    let dir = scratch(&format!("corpus-{case}"));
    let input = dir.join("model.rs");
    std::fs::write(&input, text).unwrap();
    let out = dir.join("out");
    match generate_source(&input, "model.rs", &out) {
        Err(TaskError::BadInput(msg)) => {
            assert!(
                msg.starts_with(&format!("model.rs:{line_col}:")),
                "{case}: {msg}"
            );
            assert!(msg.contains(needle), "{case}: {msg}");
        }
        Err(e) => panic!("{case}: not bad input: {e}"),
        Ok(_) => panic!("{case}: accepted"),
    }
    assert!(!out.exists(), "{case}: wrote files");
}

/// The committed corpus: each file's first line is `// expect: LINE:COL: message`.
#[test]
fn the_corpus_gives_its_expected_errors() {
    let dir = root().join("xtask/tests/corpus");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let first = text.lines().next().unwrap();
        let want = first.strip_prefix("// expect: ").expect("an expect line");
        let (line_col, needle) = {
            let mut parts = want.splitn(3, ':');
            let (l, c) = (parts.next().unwrap(), parts.next().unwrap());
            (format!("{l}:{c}"), parts.next().unwrap().trim().to_string())
        };
        let case = path.file_stem().unwrap().to_string_lossy().into_owned();
        expect_bad(&text, &case, &line_col, &needle);
        n += 1;
    }
    assert!(n >= 8, "{n} corpus files");
}

/// Samples too large to commit, made here: they once aborted the process
/// with a stack overflow (or, on the macro route, the compiler).
#[test]
fn deep_and_long_inputs_are_errors_or_work() {
    let base = std::fs::read_to_string(root().join("xtask/tests/corpus/denormal_r.rs"))
        .unwrap()
        .replace("[1e-320, 0.1]", "[0.1, 0.1]");
    let with_mass =
        |m: &str| base.replace("[[m1*l1^2 + 1, 0], [0, 1]]", &format!("[[{m}, 0], [0, 1]]"));
    let parens = format!("{}m1 + 1{}", "(".repeat(5000), ")".repeat(5000));
    expect_bad(
        &with_mass(&parens),
        "parens",
        "6",
        "delimiters nested deeper than 256",
    );
    let parens = format!("{}m1 + 1{}", "(".repeat(200), ")".repeat(200));
    expect_bad(
        &with_mass(&parens),
        "parens200",
        "6",
        "expression nested deeper than 128",
    );
    let sins = format!("1 + {}q1{}", "sin(".repeat(5000), ")".repeat(5000));
    expect_bad(
        &with_mass(&sins),
        "sins",
        "6",
        "delimiters nested deeper than 256",
    );
    let minus = format!("1 + {}q1^2", "-".repeat(50_000));
    expect_bad(
        &with_mass(&minus),
        "minus",
        "6",
        "expression nested deeper than 128",
    );
    let lists = base.replace(
        "gravity: [0, 0]",
        &format!("gravity: {}0{}", "[".repeat(50_000), "]".repeat(50_000)),
    );
    expect_bad(&lists, "lists", "7", "delimiters nested deeper than 256");
    // a flat sum of 100 000 terms is a valid model: it generates
    let flat = format!("3 + {}", vec!["q1^2"; 100_000].join("+"));
    let dir = scratch("flat");
    let input = dir.join("model.rs");
    std::fs::write(&input, with_mass(&flat)).unwrap();
    let g = generate_source(&input, "model.rs", &dir.join("out")).unwrap();
    assert_eq!(g.len(), 1);
}

/// Same input, byte-identical output, whatever the working directory.
#[test]
fn generation_does_not_depend_on_the_working_directory() {
    let model = root().join("arm-models/src/planar2.rs");
    let text = |cwd: &Path| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_xtask"))
            .current_dir(cwd)
            .args(["generate", "--model"])
            .arg(&model)
            .arg("--out")
            .arg(cwd.join("out"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::read(cwd.join("out/planar2.rs")).unwrap()
    };
    let (a, b) = (scratch("cwd-a"), scratch("cwd-b").join("deeper/still"));
    std::fs::create_dir_all(&b).unwrap();
    assert_eq!(text(&a), text(&b));
}

/// What can follow a URDF's root element: comments and processing
/// instructions may; an element (a second `<robot>`), text or an XML
/// declaration may not.
fn after_root() -> impl Strategy<Value = (&'static str, bool)> {
    prop_oneof![
        Just(("<!-- a comment -->", true)),
        Just(("<?pi data?>", true)),
        Just(("\n  \t", true)),
        Just(("<robot name=\"second\"/>", false)),
        Just(("<link name=\"stray\"/>", false)),
        Just(("stray text", false)),
        Just(("<?xml version=\"1.0\"?>", false)),
        Just(("&amp;", false)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, failure_persistence: None, ..ProptestConfig::default() })]

    /// Content after the root element, and a `<mimic>` on a chain joint:
    /// refused with a location (the file is then never imported), or, for
    /// comments and processing instructions only, imported as without them.
    #[test]
    fn content_after_the_root_and_mimic_joints_are_located_or_harmless(
        tail in proptest::collection::vec(after_root(), 1..5),
        mimic in any::<bool>(),
    ) {
        let base = std::fs::read_to_string(root().join("arm-models/urdf/tilted2.urdf")).unwrap();
        let mut text = base.clone();
        if mimic {
            let at = text.find("<joint name=\"j2\"").unwrap();
            let end = at + text[at..].find("</joint>").unwrap();
            text.insert_str(end, "<mimic joint=\"j1\" multiplier=\"2\"/>");
        }
        let harmless = !mimic && tail.iter().all(|(_, ok)| *ok);
        text.push_str(&tail.iter().map(|(t, _)| *t).collect::<Vec<_>>().join("\n"));
        if let Err(why) = check_urdf(&text, "tail") {
            prop_assert!(false, "{why}\n--- input ---\n{text}");
        }
        let dir = scratch("tail-import");
        let input = dir.join("arm.urdf");
        std::fs::write(&input, &text).unwrap();
        let got = xtask::urdf::import(&input, None, "fuzzed").map(|i| i.text);
        let _ = std::fs::remove_dir_all(&dir);
        if harmless {
            let dir = scratch("tail-base");
            let plain = dir.join("arm.urdf");
            std::fs::write(&plain, &base).unwrap();
            let want = xtask::urdf::import(&plain, None, "fuzzed").map(|i| i.text).ok();
            let _ = std::fs::remove_dir_all(&dir);
            prop_assert_eq!(got.ok(), want);
        } else {
            prop_assert!(got.is_err(), "accepted:\n{text}");
        }
    }
}

/// A diagonal-M arm of `n` joints.
fn big_arm(n: usize, jacobians: bool) -> String {
    let joints: Vec<String> = (1..=n).map(|i| format!("q{i}")).collect();
    let rows: Vec<String> = (0..n)
        .map(|i| {
            let r: Vec<String> = (0..n)
                .map(|k| {
                    if k == i {
                        format!("1 + q{}^2", (i + 1) % n + 1)
                    } else {
                        "0".into()
                    }
                })
                .collect();
            format!("[{}]", r.join(", "))
        })
        .collect();
    format!(
        "derive_riccati::arm! {{\n    name: big,\n    joints: [{}],\n    mass: [{}],\n    gravity: [{}],\n    q_weight: [{}],\n    r_weight: [{}],\n    jacobians: {jacobians},\n}}\n",
        joints.join(", "),
        rows.join(", "),
        vec!["0"; n].join(", "),
        vec!["1"; 2 * n].join(", "),
        vec!["0.1"; n].join(", "),
    )
}

/// Arms too large to generate in reasonable time and space are refused up
/// front with the reason and the way out (they used to run for minutes);
/// 20 joints without Jacobians generate.
#[test]
fn oversized_arms_are_refused_with_the_reason() {
    expect_bad(
        &big_arm(60, false),
        "dof60",
        "3",
        "60 joints: at most 24 are supported",
    );
    expect_bad(&big_arm(13, true), "jac13", "8", "set `jacobians: false`");
    let dir = scratch("dof20");
    let input = dir.join("model.rs");
    std::fs::write(&input, big_arm(20, false)).unwrap();
    let g = generate_source(&input, "model.rs", &dir.join("out")).unwrap();
    assert_eq!(g[0].module.riccati_len, 820);
}
