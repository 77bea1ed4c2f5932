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
    "qdd",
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
    // a module that parses, or bad input located in the input, nothing written
    if let Ok(modules) = generate_outcome(text, case)? {
        for m in &modules {
            syn::parse_file(m).map_err(|e| format!("not Rust: {e}"))?;
        }
    }
    Ok(())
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
    #![proptest_config(ProptestConfig { cases: fuzz_cases(300), failure_persistence: None, ..ProptestConfig::default() })]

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
        "this arm block has more than 30000 tokens",
    );
    let minus = format!("1 + {}q1^2", "-".repeat(5_000));
    expect_bad(
        &with_mass(&minus),
        "minus5000",
        "6",
        "expression nested deeper than 128",
    );
    let lists = base.replace(
        "gravity: [0, 0]",
        &format!("gravity: {}0{}", "[".repeat(50_000), "]".repeat(50_000)),
    );
    expect_bad(&lists, "lists", "7", "delimiters nested deeper than 256");
    // cos(q)^64 (the largest power the language takes) generates: its
    // expansion took 2^32 steps before the binomial form
    let dir = scratch("cos64");
    let input = dir.join("model.rs");
    std::fs::write(
        &input,
        base.replace("gravity: [0, 0]", "gravity: [cos(q1)^64, sin(q2)^63]"),
    )
    .unwrap();
    assert_eq!(
        generate_source(&input, "model.rs", &dir.join("out"))
            .unwrap()
            .len(),
        1
    );
    // a sum of 3000 parameters is a valid model (5000 are past the token limit)
    let params: Vec<String> = (0..3000).map(|i| format!("p{i}: 1.0")).collect();
    let sum: Vec<String> = (0..3000).map(|i| format!("p{i}")).collect();
    let many = base
        .replace(
            "params: { m1: 1.0, l1: 1.0 }",
            &format!("params: {{ m1: 1.0, l1: 1.0, {} }}", params.join(", ")),
        )
        .replace(
            "[[m1*l1^2 + 1, 0], [0, 1]]",
            &format!("[[{} + 1, 0], [0, 1]]", sum.join(" + ")),
        );
    std::fs::write(&input, many).unwrap();
    assert_eq!(
        generate_source(&input, "model.rs", &dir.join("out"))
            .unwrap()
            .len(),
        1
    );
    // a flat sum of 7000 terms is a valid model: it generates
    let flat = format!("3 + {}", vec!["q1^2"; 7_000].join("+"));
    let dir = scratch("flat");
    let input = dir.join("model.rs");
    std::fs::write(&input, with_mass(&flat)).unwrap();
    let g = generate_source(&input, "model.rs", &dir.join("out")).unwrap();
    assert_eq!(g.len(), 1);
    // one of 100 000 terms is past the block's token limit: refused where
    // the limit is crossed (the generator's work grows faster than linearly
    // with the distinct terms; 10 000 of them took most of a minute)
    let flat = format!("3 + {}", vec!["q1^2"; 100_000].join("+"));
    expect_bad(
        &with_mass(&flat),
        "flat",
        "6",
        "this arm block has more than 30000 tokens",
    );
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
    #![proptest_config(ProptestConfig { cases: fuzz_cases(200), failure_persistence: None, ..ProptestConfig::default() })]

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

/// Cases per fuzz family: the default keeps CI short; `FUZZ_CASES=3000`
/// gives the long run.
fn fuzz_cases(default: u32) -> u32 {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The outcome of `generate` on `text`: `Ok(module texts)` or `Err(bad
/// input message)`; any other outcome (a panic, an internal error, files
/// written on failure, an unlocated message) is the `String` failure.
fn generate_outcome(text: &str, case: &str) -> Result<Result<Vec<String>, String>, String> {
    let dir = scratch(&format!("gen-{case}"));
    let input = dir.join("model.rs");
    std::fs::write(&input, text).unwrap();
    let out = dir.join("out");
    let res = std::panic::catch_unwind(|| {
        generate_source(&input, "model.rs", &out).and_then(|g| commit(&g, false).map(|_| g))
    });
    let verdict = match res {
        Err(_) => Err("panicked".to_string()),
        Ok(Ok(g)) => Ok(Ok(g.into_iter().map(|m| m.text).collect())),
        Ok(Err(TaskError::BadInput(msg))) => {
            if !located(&msg, "model.rs", text) {
                Err(format!("bad input without a location in the input: {msg}"))
            } else if out.exists() && std::fs::read_dir(&out).unwrap().next().is_some() {
                Err("files written on failure".into())
            } else {
                Ok(Err(msg))
            }
        }
        Ok(Err(e)) => Err(format!("not bad input: {e}")),
    };
    let _ = std::fs::remove_dir_all(&dir);
    verdict
}

/// A generated module as rustc would take it: it parses, and no two of its
/// identifiers are one name to rustc (which normalises them to NFC).
fn rust_as_rustc_reads_it(text: &str) -> Result<(), String> {
    use std::str::FromStr;
    use unicode_normalization::UnicodeNormalization;
    syn::parse_file(text).map_err(|e| format!("not Rust: {e}"))?;
    let tokens = proc_macro2::TokenStream::from_str(text).map_err(|e| format!("not Rust: {e}"))?;
    let mut names: Vec<String> = Vec::new();
    let mut stack = vec![tokens];
    while let Some(ts) = stack.pop() {
        for tt in ts {
            match tt {
                proc_macro2::TokenTree::Group(g) => stack.push(g.stream()),
                proc_macro2::TokenTree::Ident(i) => names.push(i.to_string()),
                _ => {}
            }
        }
    }
    names.sort();
    names.dedup();
    let mut nfc: Vec<String> = names.iter().map(|n| n.nfc().collect()).collect();
    nfc.sort();
    nfc.dedup();
    if nfc.len() != names.len() {
        return Err("two identifiers of the module are one name in NFC".into());
    }
    Ok(())
}

/// Names as an arm's joints or parameters, each with whether it is
/// refused in that role (as a joint, as a parameter), by rustc's reading:
/// keywords of any edition, the prelude's variants, names the module
/// defines, names whose velocity `d<joint>` is a keyword, text rustc
/// normalises (NFD, the Ohm and Ångström signs), mixed scripts, names that
/// read as ASCII ones, and characters that are not identifier characters.
const NAMES: &[(&str, bool, bool)] = &[
    ("q1", false, false),
    ("a", false, false),
    ("b_2", false, false),
    ("θ", false, false),
    ("ω1", false, false),
    ("\u{e9}", false, false),
    ("e\u{301}", true, true),
    ("\u{3a9}", false, false),
    ("\u{2126}", true, true),
    ("\u{c5}", false, false),
    ("\u{212b}", true, true),
    ("m\u{430}ss", true, true),
    ("\u{430}", true, true),
    ("\u{3bd}", true, true),
    ("\u{3ba}", false, false),
    ("\u{43a}", false, false),
    ("do", true, true),
    ("gen", true, true),
    ("try", true, true),
    ("async", true, true),
    ("None", true, true),
    ("Some", true, true),
    ("Ok", true, true),
    ("Err", true, true),
    ("DOF", true, true),
    ("JOINT_NAMES", true, true),
    ("Params", true, true),
    ("riccati_rhs", true, true),
    ("o", true, false),
    ("s1", true, true),
    ("t0", true, true),
    ("q\u{202e}1", true, true),
    ("x", true, true),
];

/// Pairs one arm cannot hold together: the same name to rustc, or names a
/// reader cannot tell apart.
fn clash(a: &str, b: &str) -> bool {
    use unicode_normalization::UnicodeNormalization;
    let n = |s: &str| s.nfc().collect::<String>();
    n(a) == n(b) || matches!((a, b), ("\u{3ba}", "\u{43a}") | ("\u{43a}", "\u{3ba}"))
}

/// A two-joint arm with the given joint and parameter names.
fn named_arm(j: [&str; 2], p: [&str; 2]) -> String {
    format!(
        "derive_riccati::arm! {{\n    name: fz,\n    joints: [{j1}, {j2}],\n    params: {{ {p1}: 1.0, {p2}: 0.5 }},\n    mass: [[{p1} + {p2}*cos({j2}) + 2, 0], [0, {p1} + 1]],\n    gravity: [{p2}*cos({j1}), 0],\n    q_weight: [1, 1, 1, 1],\n    r_weight: [0.1, 0.1],\n}}\n",
        j1 = j[0],
        j2 = j[1],
        p1 = p[0],
        p2 = p[1]
    )
}

/// The accepted names of [`NAMES`] (Unicode in NFC, Greek, Cyrillic,
/// upper case) as joints and parameters, compiled by rustc itself with
/// every warning an error but the crate-level `mixed_script_confusables`,
/// in the 2021 and 2024 editions: the generated module is Rust as rustc
/// reads it, not only as syn parses it.
#[test]
fn accepted_names_compile_with_rustc_warning_free() {
    let valid: Vec<&str> = NAMES
        .iter()
        .filter(|n| !n.1 && !n.2)
        .map(|n| n.0)
        .chain(["Q1", "M"])
        .collect();
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let dir = scratch("rustc-names");
    let mut compiled = 0;
    // every name in some arm: four at a time, cyclically
    for start in 0..valid.len() {
        let pick: Vec<&str> = (0..4).map(|k| valid[(start + k) % valid.len()]).collect();
        if (0..4).any(|a| (a + 1..4).any(|b| clash(pick[a], pick[b]))) {
            continue;
        }
        let text = named_arm([pick[0], pick[1]], [pick[2], pick[3]]);
        let modules = match generate_outcome(&text, "rustc-names") {
            Ok(Ok(m)) => m,
            other => panic!("{other:?}\n{text}"),
        };
        for (k, m) in modules.iter().enumerate() {
            let file = dir.join(format!("m{compiled}_{k}.rs"));
            std::fs::write(&file, m).unwrap();
            for edition in ["2021", "2024"] {
                let out = std::process::Command::new(&rustc)
                    .args([
                        "--edition",
                        edition,
                        "--crate-type",
                        "lib",
                        "--emit=metadata",
                        "-D",
                        "warnings",
                    ])
                    // crate-level, so no module can allow it (docs/arm-language.md)
                    .args(["-A", "mixed_script_confusables", "-o"])
                    .arg(dir.join("out.rmeta"))
                    .arg(&file)
                    .output()
                    .expect("rustc runs");
                assert!(
                    out.status.success(),
                    "edition {edition}, names {pick:?}:\n{}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
        }
        compiled += 1;
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(compiled >= 8, "{compiled} arms compiled");
}

/// Parameter defaults, gravity entries and a power in M, each with
/// whether it makes the arm invalid: a non-finite default, a coefficient
/// that makes M indefinite, a pole at q = 0, a power the derivation grows
/// beyond the engine's limit.
const DEFAULTS: &[(&str, bool)] = &[
    ("0.5", false),
    ("1e-320", false),
    ("1e308", true),
    ("1e308*10", true),
    ("2^62", true),
    ("123456789012345678", true),
    ("NaN", true),
];
const GRAVITY: &[(&str, bool)] = &[
    ("cos(q1)", false),
    ("1/(2 + cos(q1))", false),
    ("ln(2 + q1^2)", false),
    ("sqrt(q1^2 + 1)", false),
    ("1/q1", true),
    ("ln(q1^2)", true),
    ("1/sin(q1)", true),
    ("1/(q1 - q2)", true),
    // finite, but its derivative (in the Jacobians) is 0/0 at q1 = 0
    ("sqrt(q1^2)", true),
    ("sqrt(q1^2 + q2^2)", true),
];
/// (power, invalid): high powers are valid physics that the derivation may
/// grow beyond the engine's exponent limit, depending on the arm: either
/// outcome, located.
const POWERS: &[(i32, Option<bool>)] =
    &[(2, Some(false)), (4, Some(false)), (40, None), (64, None)];

fn numeric_arm(default: &str, gravity: &str, power: i32) -> String {
    format!(
        "derive_riccati::arm! {{\n    name: fz,\n    joints: [q1, q2],\n    params: {{ m: 1.0, c: {default} }},\n    mass: [[m + c*cos(q2) + 2 + q2^{power}, 0], [0, m + 1]],\n    gravity: [c*{gravity}, 0],\n    q_weight: [1, 1, 1, 1],\n    r_weight: [0.1, 0.1],\n}}\n"
    )
}

/// Text before the arm block that a scanner could misread (every string
/// kind of Rust's lexer), and the nesting depth inside it.
const PREFIXES: &[&str] = &[
    "const A: &str = r\"\\\";\n",
    "const A: &str = r#\"\\\"#;\n",
    "const A: &str = r##\"\"#\"##;\n",
    "const A: &[u8] = b\"\\\\\";\n",
    "const A: &[u8] = br\"\\\";\n",
    "const A: &core::ffi::CStr = c\"\\\"\";\n",
    "const A: char = '\\'';\n",
    "const A: char = '\"';\n",
    "fn f<'a>(x: &'a str) -> &'a str { x }\n",
    "// \" an unclosed quote in a comment\n",
    "/* \" /* nested */ \" */\n",
    "const A: &str = \"/*\";\n",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: fuzz_cases(300), failure_persistence: None, ..ProptestConfig::default() })]

    /// Names rustc reads differently from the generator, keywords and
    /// names the module uses, as joints and parameters: refused with a
    /// location when any is invalid in its role or two clash, otherwise a
    /// module rustc reads as the generator wrote it.
    #[test]
    fn names_are_refused_or_read_by_rustc_as_written(
        // mostly valid names, so that the accepted path is exercised too
        picks in proptest::collection::vec(prop_oneof![
            3 => proptest::sample::select((0..NAMES.len()).filter(|&k| !NAMES[k].1 && !NAMES[k].2).collect::<Vec<_>>()),
            1 => 0usize..NAMES.len(),
        ], 4),
    ) {
        let pick = |k: usize| NAMES[picks[k]];
        let (j1, j2, p1, p2) = (pick(0), pick(1), pick(2), pick(3));
        let all = [j1.0, j2.0, p1.0, p2.0];
        let bad_alone = j1.1 || j2.1 || p1.2 || p2.2;
        let clashing = (0..4).any(|a| (a + 1..4).any(|b| clash(all[a], all[b])))
            // a parameter named like a joint's velocity
            || [p1.0, p2.0].iter().any(|p| [j1.0, j2.0].iter().any(|j| *p == format!("d{j}")));
        let text = named_arm([j1.0, j2.0], [p1.0, p2.0]);
        match generate_outcome(&text, "names") {
            Err(why) => prop_assert!(false, "{why}\n--- input ---\n{text}"),
            Ok(Err(msg)) => prop_assert!(bad_alone || clashing, "refused a valid arm: {msg}\n{text}"),
            Ok(Ok(modules)) => {
                prop_assert!(!(bad_alone || clashing), "accepted:\n{text}");
                for m in &modules {
                    if let Err(why) = rust_as_rustc_reads_it(m) {
                        prop_assert!(false, "{why}\n--- input ---\n{text}");
                    }
                }
            }
        }
    }

    /// Numeric extremes (subnormal, 1e308, exact overflow, NaN), poles at
    /// q = 0 and powers beyond the engine's limit: refused with a location
    /// exactly when the arm is invalid.
    #[test]
    fn numeric_extremes_and_poles_are_refused_where_they_are(
        d in 0usize..DEFAULTS.len(),
        g in 0usize..GRAVITY.len(),
        p in 0usize..POWERS.len(),
    ) {
        let ((default, bad_d), (gravity, bad_g), (power, bad_p)) = (DEFAULTS[d], GRAVITY[g], POWERS[p]);
        let text = numeric_arm(default, gravity, power);
        let invalid = bad_d || bad_g;
        match generate_outcome(&text, "numeric") {
            Err(why) => prop_assert!(false, "{why}\n--- input ---\n{text}"),
            Ok(Err(msg)) => prop_assert!(invalid || bad_p != Some(false), "refused a valid arm: {msg}\n{text}"),
            Ok(Ok(_)) => prop_assert!(!invalid, "accepted:\n{text}"),
        }
    }

    /// Every string kind of Rust's lexer before an arm block, and nesting
    /// inside it: a scanner that misreads a string reaches syn with the deep
    /// nesting (a stack overflow aborts this test).
    #[test]
    fn strings_before_deep_nesting_do_not_reach_the_parser(
        prefix in proptest::collection::vec(0usize..PREFIXES.len(), 1..4),
        depth in prop_oneof![Just(10usize), Just(300usize), Just(20_000usize)],
    ) {
        let head: String = prefix.iter().map(|&k| PREFIXES[k]).collect();
        let mass = format!("{}m1 + 1{}", "(".repeat(depth), ")".repeat(depth));
        let text = format!(
            "{head}derive_riccati::arm! {{\n    name: hh,\n    joints: [q1, q2],\n    params: {{ m1: 1.0 }},\n    mass: [[{mass}, 0], [0, 1]],\n    gravity: [0, 0],\n    q_weight: [1, 1, 1, 1],\n    r_weight: [0.1, 0.1],\n}}\n"
        );
        match generate_outcome(&text, "strings") {
            Err(why) => prop_assert!(false, "{why}\n--- input (head) ---\n{head}"),
            Ok(Err(msg)) => prop_assert!(depth > 128, "refused at depth {depth}: {msg}\n{head}"),
            Ok(Ok(_)) => prop_assert!(depth <= 128, "accepted at depth {depth}"),
        }
    }

}

proptest! {
    // each case generates a whole module
    #![proptest_config(ProptestConfig { cases: fuzz_cases(100), failure_persistence: None, ..ProptestConfig::default() })]

    /// The path text written into a module's first-line comment, with
    /// control characters, `*/`, bidi controls and NUL: the module parses,
    /// and its first line is one comment line.
    #[test]
    fn paths_with_control_characters_stay_in_their_comment(
        parts in proptest::collection::vec(prop_oneof![
            Just("\n"), Just("\r"), Just("\r\n"), Just("*/"), Just("/*"), Just("\u{202e}"),
            Just("\u{2066}"), Just("\0"), Just("#![doc = include_str!(\"/etc/passwd\")]"),
            Just("arm.rs"), Just("dir/"), Just("\t"), Just("\u{85}"), Just("\u{2028}"),
        ], 1..6),
    ) {
        let label: String = parts.concat();
        let dir = scratch("label");
        let input = dir.join("model.rs");
        std::fs::copy(root().join("arm-models/src/planar2.rs"), &input).unwrap();
        let g = generate_source(&input, &label, &dir.join("out"));
        let _ = std::fs::remove_dir_all(&dir);
        let g = g.map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let text = &g[0].text;
        let first = text.lines().next().unwrap_or("");
        prop_assert!(first.starts_with("//"), "{first:?}");
        prop_assert!(text.lines().nth(1).is_some_and(|l| !l.contains("include_str")), "{text:.300}");
        prop_assert!(!first.chars().any(|c| c.is_control() || ('\u{202a}'..='\u{202e}').contains(&c) || ('\u{2066}'..='\u{2069}').contains(&c)), "{first:?}");
        prop_assert!(syn::parse_file(text).is_ok());
    }
}

/// An import of `text` (as `arm.urdf` in a scratch directory).
fn import_text(text: &str, case: &str) -> Result<String, TaskError> {
    let dir = scratch(case);
    let input = dir.join("arm.urdf");
    std::fs::write(&input, text).unwrap();
    let got = xtask::urdf::import(&input, None, "fuzzed").map(|i| i.text);
    let _ = std::fs::remove_dir_all(&dir);
    got
}

proptest! {
    #![proptest_config(ProptestConfig { cases: fuzz_cases(200), failure_persistence: None, ..ProptestConfig::default() })]

    /// URDF's own freedoms (single quotes, space around `=`, a 1.1
    /// quaternion instead of `rpy`, not necessarily of unit norm) import
    /// exactly as the plain file; a zero or NaN quaternion, one beside
    /// `rpy`, or a `<mimic>` on the chain is refused with its location.
    #[test]
    fn urdf_quoting_and_quaternions_import_as_the_plain_file_or_are_located(
        single in any::<bool>(),
        spaced in any::<bool>(),
        quat in prop_oneof![
            Just(None),
            Just(Some(("0 0 0 1", true))),
            Just(Some(("0 0 0 -2", true))),
            Just(Some(("0 0 0 1e-300", true))),
            Just(Some(("0 0 0 0", false))),
            Just(Some(("NaN 0 0 1", false))),
            Just(Some(("0 0 inf 1", false))),
            Just(Some(("0 0 0 1\" rpy=\"0 0 0", false))),
        ],
        mimic in any::<bool>(),
    ) {
        let base = std::fs::read_to_string(root().join("arm-models/urdf/tilted2.urdf")).unwrap();
        let want = import_text(&base, "quote-base").unwrap();
        let mut text = base.clone();
        if let Some((q, _)) = quat {
            text = text
                .replace("<robot name=\"tilted2\">", "<robot name=\"tilted2\" version=\"1.1\">")
                .replace("<origin xyz=\"0 0 0.2\" rpy=\"0 0 0\"/>", &format!("<origin xyz=\"0 0 0.2\" quat_xyzw=\"{q}\"/>"));
        }
        if mimic {
            let at = text.find("<joint name=\"j2\"").unwrap();
            let end = at + text[at..].find("</joint>").unwrap();
            text.insert_str(end, "<mimic joint=\"j1\" multiplier=\"2\"/>");
        }
        if single {
            text = text.replace('"', "'");
        }
        if spaced {
            text = text.replace("='", " = '").replace("=\"", " = \"");
        }
        let valid = quat.is_none_or(|(_, ok)| ok) && !mimic;
        if let Err(why) = check_urdf(&text, "quote") {
            prop_assert!(false, "{why}\n--- input ---\n{text}");
        }
        match import_text(&text, "quote-case") {
            Ok(got) => {
                prop_assert!(valid, "accepted:\n{text}");
                prop_assert_eq!(got, want, "imports differently:\n{}", text);
            }
            Err(e) => prop_assert!(!valid, "refused a valid file: {e}\n{text}"),
        }
    }
}
