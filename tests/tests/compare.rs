//! The hand-derivation comparison: pinned verdicts on the paper's printed
//! equations (snapshot), `exact` everywhere on an exact hand derivation, a
//! planted wrong term found and named, and bad hand files rejected with
//! `file:line:col`.

use xtask::compare::{compare_model, Verdict};
use xtask::TaskError;

fn fixture(name: &str) -> std::path::PathBuf {
    xtask::workspace_root()
        .join("tests/fixtures/hand")
        .join(name)
}

#[test]
fn verdicts_on_the_paper_are_pinned() {
    let cmp = compare_model("cylindrical", None).unwrap();
    let got = cmp.verdicts();
    let path = xtask::workspace_root().join("tests/snapshots/compare_cylindrical.txt");
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::write(&path, &got).unwrap();
    }
    let want =
        std::fs::read_to_string(&path).expect("snapshot (run with UPDATE_SNAPSHOTS=1 to create)");
    assert_eq!(
        got, want,
        "verdicts changed; if intended, rerun with UPDATE_SNAPSHOTS=1 and review the diff"
    );
    // The paper's dS44 has x22·x21 where the derivation gives x12·x21 (q2·q̇1).
    let row = cmp.rows.iter().find(|r| r.entry == "dS44").unwrap();
    assert_eq!(row.verdict, Verdict::Mismatch);
    assert_eq!(row.monomials.len(), 1);
    assert_eq!(row.monomials[0].monomial, "S45");
}

#[test]
fn an_exact_derivation_is_exact_everywhere() {
    let cmp = compare_model("cylindrical", Some(&fixture("cylindrical_exact.hand"))).unwrap();
    assert_eq!(cmp.rows.len(), 9 + 9 + 3 + 36 + 18 + 21 + 3);
    for r in &cmp.rows {
        assert_eq!(
            r.verdict,
            Verdict::Exact,
            "{}: {:e}\n gen  {}\n hand {}",
            r.entry,
            r.term_error,
            r.generated,
            r.hand
        );
    }
}

#[test]
fn a_planted_wrong_term_is_found_and_named() {
    let cmp = compare_model("cylindrical", Some(&fixture("cylindrical_planted.hand"))).unwrap();
    let bad: Vec<_> = cmp
        .rows
        .iter()
        .filter(|r| r.verdict != Verdict::Exact)
        .collect();
    assert_eq!(
        bad.len(),
        1,
        "{:?}",
        bad.iter().map(|r| &r.entry).collect::<Vec<_>>()
    );
    assert_eq!(bad[0].entry, "dS25");
    assert_eq!(bad[0].verdict, Verdict::Mismatch);
    assert_eq!(bad[0].monomials.len(), 1);
    let m = &bad[0].monomials[0];
    assert_eq!(m.monomial, "S24");
    assert!(
        m.generated.contains("dq1") && m.hand.contains("dq2"),
        "{m:?}"
    );
    assert!(cmp.render().contains("| S24 |"));
}

fn bad_input(name: &str) -> String {
    match compare_model("cylindrical", Some(&fixture(name))) {
        Err(TaskError::BadInput(s)) => s,
        Err(e) => panic!("{name}: expected a bad-input error, got {e}"),
        Ok(_) => panic!("{name}: expected an error"),
    }
}

#[test]
fn bad_hand_files_get_file_line_col_errors() {
    let e = bad_input("bad_unknown_symbol.hand");
    assert_eq!(
        e,
        "tests/fixtures/hand/bad_unknown_symbol.hand:31:50: unknown symbol `ε`: expected a joint, a velocity, a parameter, Sij, t or a `let` name"
    );
    let e = bad_input("bad_no_such_entry.hand");
    assert_eq!(
        e,
        "tests/fixtures/hand/bad_no_such_entry.hand:48:14: there is no entry `S77`: S is 6×6 for this model (indices 1..=6)"
    );
    let e = bad_input("bad_missing_entry.hand");
    assert!(
        e.starts_with("tests/fixtures/hand/bad_missing_entry.hand:"),
        "{e}"
    );
    assert!(e.ends_with("missing entry: no equation for dS23"), "{e}");
}

/// A negative parameter default reaches the comparison with its sign (it
/// used to become 0 silently, so G = k·q1 compared as G = 0).
#[test]
fn negative_defaults_keep_their_sign() {
    let model_text = "derive_riccati::arm! {
        name: spring,
        joints: [q1],
        params: { k: -3.0, m: 2.0 },
        mass: [[m]],
        potential: k*q1^2/2,
        q_weight: [[1, -0.5], [-0.5, 1]],
        r_weight: [0.1],
    }";
    let model = || {
        riccati_core::models_from_file(model_text)
            .unwrap()
            .remove(0)
    };
    // worked by hand: A = [[0, 1], [0, 0]], B = [0; 1/m], BR⁻¹Bᵀ = diag(0, 2.5)
    let rest = "reference: [sin(t), cos(t)]
dS11 = -(1 - 2.5*S12^2)
dS12 = -(-0.5 - 2.5*S12*S22 + S11)
dS22 = -(1 - 2.5*S22^2 + 2*S12)
u1 = -3*q1 - 5*(S12*(q1 - sin(t)) + S22*(dq1 - cos(t)))
";
    let right = xtask::compare::compare(
        model(),
        "spring.rs",
        &format!("model: spring\n{rest}G = [-3*q1]\n"),
        "right.hand",
    )
    .unwrap();
    let g = right
        .rows
        .iter()
        .find(|r| r.entry == "G1")
        .expect("a G1 row");
    assert_eq!(g.verdict, Verdict::Exact, "{g:?}");
    assert!(
        right.rows.iter().all(|r| r.verdict == Verdict::Exact),
        "{:?}",
        right.verdicts()
    );
    let wrong = xtask::compare::compare(
        model(),
        "spring.rs",
        &format!("model: spring\n{rest}G = [0]\n"),
        "wrong.hand",
    )
    .unwrap();
    let g = wrong
        .rows
        .iter()
        .find(|r| r.entry == "G1")
        .expect("a G1 row");
    assert_eq!(g.verdict, Verdict::Mismatch, "{g:?}");
}

/// Every kind of line mistake beyond the names: each is reported at its
/// line and column, after the paper's hand file (64 lines) plus that line.
#[test]
fn line_mistakes_are_located() {
    let paper =
        std::fs::read_to_string(xtask::workspace_root().join("arm-models/hand/cylindrical.hand"))
            .unwrap();
    let dir = std::env::temp_dir().join(format!("compare-lines-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let line = paper.lines().count() + 1;
    let cases = [
        ("u7 = 1", 1, "there is no input u7: this model has u1..u3"),
        ("u1 = 1", 1, "u1 is given twice"),
        ("M = [[1, 2], [3, 4]]", 1, "M must be 3×3 for this model"),
        ("G = [0, 0, 0]", 1, "G is given twice"),
        ("dS11 * dS11 = 0", 1, "dSij must appear linearly with a constant coefficient"),
        ("q1 = 0", 1, "an equation must define u1.., M, C, G, A, B or contain one dSij"),
        ("let w = qq + 1", 9, "unknown symbol `qq`: expected a joint, a velocity, a parameter, Sij, t or a `let` name"),
    ];
    for (k, (extra, col, message)) in cases.into_iter().enumerate() {
        let file = dir.join(format!("case{k}.hand"));
        std::fs::write(&file, format!("{paper}{extra}\n")).unwrap();
        let e = match compare_model("cylindrical", Some(&file)) {
            Err(TaskError::BadInput(s)) => s,
            other => panic!(
                "{extra}: expected a bad-input error, got {:?}",
                other.map(|_| ())
            ),
        };
        let want = format!("{}:{line}:{col}: {message}", file.display());
        assert!(e.lines().any(|l| l == want), "{extra}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Lines that hold only a `//` or `/* */` comment are skipped like `#`
/// lines (they used to index an empty token list and panic).
#[test]
fn comment_only_lines_are_skipped() {
    let exact = std::fs::read_to_string(fixture("cylindrical_exact.hand")).unwrap();
    let dir = std::env::temp_dir().join(format!("compare-comments-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("commented.hand");
    let commented: String = exact
        .lines()
        .flat_map(|l| {
            [
                l.to_string(),
                "// a note".into(),
                "  /* and a block */  ".into(),
            ]
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&path, commented).unwrap();
    let cmp = compare_model("cylindrical", Some(&path)).unwrap();
    assert_eq!(cmp.rows.len(), 9 + 9 + 3 + 36 + 18 + 21 + 3);
    assert!(cmp.rows.iter().all(|r| r.verdict == Verdict::Exact));
    let _ = std::fs::remove_dir_all(&dir);
}
