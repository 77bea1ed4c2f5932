//! The C ABI from C: `include/riccati_tracker.h` is what cbindgen writes
//! from `src/lib.rs` (`UPDATE_HEADER=1` rewrites it; otherwise the test
//! fails when it is stale), and `tests/loop.c` — the tracker through the
//! header, the plant the generated C99 module of the cylindrical arm —
//! compiled with `cc -std=c99 -Wall -Wextra -Werror -pedantic`, linked to
//! the crate's static library, runs the 2 s loop in every mode and
//! matches the same loop in Rust (the Rust module's dynamics, the Rust
//! tracker) to 1e-12 relative.

use std::path::{Path, PathBuf};
use std::process::Command;

use riccati_runtime::{Mode, Options, Reference, Tracker};

fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn header() -> String {
    let mut out = Vec::new();
    // the enums the functions take as plain integers (so that any value
    // from C is checked, not undefined behaviour)
    let config = cbindgen::Config {
        usize_is_size_t: true,
        export: cbindgen::ExportConfig {
            include: vec!["drc_arm".into(), "drc_mode".into()],
            ..Default::default()
        },
        ..Default::default()
    };
    cbindgen::Builder::new()
        .with_config(config)
        .with_src(crate_dir().join("src/lib.rs"))
        .with_language(cbindgen::Language::C)
        .with_include_guard("RICCATI_TRACKER_H")
        .with_header("/* The tracker of riccati-runtime for C and C++, written by cbindgen from\n   riccati-runtime-c/src/lib.rs (the crate's tests check it is fresh). */")
        .with_sys_include("stddef.h")
        .with_sys_include("stdint.h")
        .with_cpp_compat(true)
        .with_no_includes()
        .generate()
        .expect("cbindgen reads src/lib.rs")
        .write(&mut out);
    String::from_utf8(out).unwrap()
}

#[test]
fn the_header_is_fresh() {
    let path = crate_dir().join("include/riccati_tracker.h");
    let want = header();
    if std::env::var_os("UPDATE_HEADER").is_some() {
        std::fs::write(&path, &want).unwrap();
    }
    let have = std::fs::read_to_string(&path).unwrap_or_default();
    assert_eq!(
        have, want,
        "include/riccati_tracker.h is stale: run with UPDATE_HEADER=1"
    );
}

#[test]
fn every_generated_arm_is_in_the_enum() {
    let mut names: Vec<&str> = Vec::new();
    macro_rules! collect {
        ($($t:ident = $m:ident),*) => { $( names.push(stringify!($m)); )* };
    }
    generated::for_each_arm!(collect);
    assert_eq!(riccati_runtime_c::ARM_MODULES, names.as_slice());
}

/// The Rust run of tests/loop.c: the printed torques and the final state.
fn rust_loop(mode: Mode) -> Vec<f64> {
    use generated::cylindrical as cyl;
    riccati_runtime::arm!(Cyl = generated::cylindrical);
    let p = cyl::Params::default();
    let mut x = [0.5, 2.25, 0.75, 0.0, 0.0, 0.0];
    let options = Options {
        mode,
        ..Options::default()
    };
    let mut t = Tracker::new(Cyl, p, &x, options).unwrap();
    let mut out = Vec::new();
    let dt = 1e-3;
    for k in 0..2000 {
        let tt = k as f64 * 1e-3;
        let (s, c) = (tt.sin(), tt.cos());
        let r = Reference {
            x: [s, 1.0 + c, 1.0 + s, c, -s, c],
            qdd: [-s, -c, -s],
        };
        let u = t.step(&x, &r, dt).unwrap().u;
        if [0, 1, 10, 100, 1000, 1999].contains(&k) {
            out.extend(u);
        }
        let at = |x: &[f64; 6], k: &[f64; 6], h: f64| -> [f64; 6] {
            core::array::from_fn(|i| x[i] + h * k[i])
        };
        let k1 = cyl::dynamics(&p, &x, &u);
        let k2 = cyl::dynamics(&p, &at(&x, &k1, 0.5 * dt), &u);
        let k3 = cyl::dynamics(&p, &at(&x, &k2, 0.5 * dt), &u);
        let k4 = cyl::dynamics(&p, &at(&x, &k3, dt), &u);
        x = core::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    out.extend(x);
    out
}

/// The crate's static library, as `cargo test` built it beside the rlib
/// this test links (in the profile's `deps`, named with its hash: the
/// newest one).
fn static_lib() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    let newest = std::fs::read_dir(deps)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name().to_string_lossy().to_string();
            n.starts_with("libriccati_runtime_c-") && n.ends_with(".a")
        })
        .max_by_key(|e| e.metadata().and_then(|m| m.modified()).ok());
    newest.map(|e| e.path()).unwrap_or_else(|| {
        panic!(
            "no libriccati_runtime_c-*.a in {}: the crate's staticlib is built with its tests",
            deps.display()
        )
    })
}

#[test]
fn a_c_program_runs_the_tracker_as_rust_does() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("c-abi");
    std::fs::create_dir_all(&dir).unwrap();
    let text =
        std::fs::read_to_string(crate_dir().join("../arm-models/src/cylindrical.rs")).unwrap();
    let mut model = riccati_core::models_from_file(&text).unwrap().remove(0);
    let (h, c) = riccati_core::generate_c(&mut model, "arm-models/src/cylindrical.rs").unwrap();
    std::fs::write(dir.join("cylindrical.h"), h).unwrap();
    std::fs::write(dir.join("cylindrical.c"), c).unwrap();
    let lib = static_lib();
    let exe = dir.join("loop");
    let out = Command::new("cc")
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-O2",
            "-ffp-contract=off",
        ])
        .arg("-I")
        .arg(crate_dir().join("include"))
        .arg("-I")
        .arg(&dir)
        .arg(crate_dir().join("tests/loop.c"))
        .arg(dir.join("cylindrical.c"))
        .arg(&lib)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&exe)
        .output()
        .expect("a C compiler (`cc`)");
    assert!(
        out.status.success(),
        "cc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (code, mode) in [(0, Mode::Discrete), (1, Mode::Sdre), (2, Mode::Flow)] {
        let run = Command::new(&exe).arg(code.to_string()).output().unwrap();
        assert!(
            run.status.success(),
            "{mode:?}: the C loop failed ({}): {}",
            run.status,
            String::from_utf8_lossy(&run.stderr)
        );
        let c: Vec<f64> = String::from_utf8_lossy(&run.stdout)
            .lines()
            .map(|l| l.parse().unwrap())
            .collect();
        let rust = rust_loop(mode);
        assert_eq!(c.len(), rust.len());
        let worst = c
            .iter()
            .zip(&rust)
            .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
            .fold(0.0, f64::max);
        println!("{mode:?}: C vs Rust, worst relative difference {worst:e}");
        assert!(worst <= 1e-12, "{mode:?}: C and Rust differ by {worst:e}");
    }
}
