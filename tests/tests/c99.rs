//! The C99 rendering (`cargo xtask generate --lang c`) of every shipped
//! arm: it compiles with `cc -std=c99 -Wall -Wextra -Werror -pedantic`, and
//! every function agrees with the Rust module at sample states (three
//! states, q = 0 first) to 1e-14 relative to the function's largest
//! output. Built with `-ffp-contract=off`, the C evaluates the operations of
//! the Rust module (built without FMA) in the same order.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use generated::arm::{Function, Inputs};
use riccati_core::emit::functions::{ArgKind, FUNCTIONS};

/// The sample inputs: a state, a reference, an input (also the vector v)
/// and a symmetric S, packed.
fn samples(n: usize) -> Vec<[Vec<f64>; 4]> {
    let ns = 2 * n;
    let nr = ns * (ns + 1) / 2;
    (0..3)
        .map(|k| {
            let x: Vec<f64> = (0..ns)
                .map(|i| {
                    if k == 0 && i < n {
                        0.0
                    } else {
                        0.3 + 0.17 * i as f64 - 0.4 * k as f64
                    }
                })
                .collect();
            let x_ref: Vec<f64> = (0..ns).map(|i| 0.1 * i as f64 - 0.2 * k as f64).collect();
            let u: Vec<f64> = (0..n)
                .map(|i| 1.0 - 0.2 * i as f64 + 0.3 * k as f64)
                .collect();
            let mut s = Vec::with_capacity(nr);
            for i in 0..ns {
                for j in i..ns {
                    s.push(if i == j {
                        2.0 + 0.1 * k as f64
                    } else {
                        0.1 / (1.0 + (i + j) as f64)
                    });
                }
            }
            [x, x_ref, u, s]
        })
        .collect()
}

/// The direction ds of `riccati_jacobian_s_times` at a sample: S's packed
/// entries reversed and shifted (not symmetric in any sense S is).
fn direction(s: &[f64]) -> Vec<f64> {
    s.iter().rev().map(|v| v - 0.5).collect()
}

fn c_array(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("{{{}}}", items.join(", "))
}

/// A C program printing every function's outputs at the samples, one
/// number per line (`%.17g`).
fn driver(name: &str, n: usize, jacobians: bool, samples: &[[Vec<f64>; 4]]) -> String {
    let upper = name.to_uppercase();
    let mut d = format!(
        "#include <stdio.h>\n#include \"{name}.h\"\nstatic void put(const double *v, int len) {{ for (int i = 0; i < len; i++) printf(\"%.17g\\n\", v[i]); }}\nint main(void) {{\n    const {name}_params *p = &{upper}_DEFAULT_PARAMS;\n"
    );
    for (k, [x, xr, u, s]) in samples.iter().enumerate() {
        let _ = writeln!(
            d,
            "    {{\n    const double x{k}[] = {};\n    const double xr{k}[] = {};\n    const double u{k}[] = {};\n    const double s{k}[] = {};",
            c_array(x),
            c_array(xr),
            c_array(u),
            c_array(s)
        );
        if jacobians {
            let _ = writeln!(d, "    const double d{k}[] = {};", c_array(&direction(s)));
        }
        for def in FUNCTIONS.iter().filter(|f| jacobians || !f.jacobian) {
            let mut args = vec!["p".to_string()];
            for a in def.args {
                args.push(match a.kind {
                    ArgKind::Q | ArgKind::X => format!("x{k}"),
                    ArgKind::Dq => format!("x{k} + {n}"),
                    ArgKind::V | ArgKind::U => format!("u{k}"),
                    ArgKind::XRef => format!("xr{k}"),
                    ArgKind::S => format!("s{k}"),
                    ArgKind::Ds => format!("d{k}"),
                });
            }
            let _ = writeln!(d, "    {{");
            let mut puts = String::new();
            for (o, out) in def.outputs.iter().enumerate() {
                let dim = |dd: riccati_core::emit::functions::Dim| match dd {
                    riccati_core::emit::functions::Dim::Dof => n,
                    riccati_core::emit::functions::Dim::State => 2 * n,
                    riccati_core::emit::functions::Dim::Riccati => 2 * n * (2 * n + 1) / 2,
                };
                let (rows, cols) = (dim(out.rows), out.cols.map(dim));
                let _ = match cols {
                    Some(c) => writeln!(d, "        static double o{o}[{rows}][{c}];"),
                    None => writeln!(d, "        static double o{o}[{rows}];"),
                };
                args.push(format!("o{o}"));
                let _ = writeln!(
                    puts,
                    "        put((const double *)o{o}, {});",
                    rows * cols.unwrap_or(1)
                );
            }
            let _ = writeln!(
                d,
                "        {name}_{}({});\n{puts}    }}",
                def.name,
                args.join(", ")
            );
        }
        let _ = writeln!(d, "    }}");
    }
    d.push_str("    return 0;\n}\n");
    d
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn the_c_rendering_compiles_cleanly_and_agrees_with_the_rust_module() {
    let dir = std::env::temp_dir().join(format!("c99-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut checked = 0;
    for arm in generated::registry::ARMS {
        let file = root().join(format!("arm-models/src/{}.rs", arm.name));
        let text = std::fs::read_to_string(&file).unwrap();
        let mut model = riccati_core::models_from_file(&text)
            .unwrap()
            .into_iter()
            .find(|m| m.name == arm.name)
            .unwrap();
        let (h, c) = riccati_core::generate_c(&mut model, "test").unwrap();
        std::fs::write(dir.join(format!("{}.h", arm.name)), h).unwrap();
        std::fs::write(dir.join(format!("{}.c", arm.name)), c).unwrap();
        let samples = samples(arm.dof);
        let drv = dir.join(format!("{}_driver.c", arm.name));
        std::fs::write(&drv, driver(arm.name, arm.dof, arm.jacobians, &samples)).unwrap();
        let exe = dir.join(format!("{}_driver", arm.name));
        let out = Command::new("cc")
            .args([
                "-std=c99",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                "-O1",
                "-ffp-contract=off",
            ])
            .arg(dir.join(format!("{}.c", arm.name)))
            .arg(&drv)
            .arg("-lm")
            .arg("-o")
            .arg(&exe)
            .output()
            .expect("a C compiler (`cc`)");
        assert!(
            out.status.success(),
            "{}: cc failed:\n{}",
            arm.name,
            String::from_utf8_lossy(&out.stderr)
        );
        let run = Command::new(&exe).output().unwrap();
        assert!(run.status.success(), "{}", arm.name);
        let got: Vec<f64> = String::from_utf8_lossy(&run.stdout)
            .lines()
            .map(|l| l.parse().unwrap())
            .collect();
        // the Rust module's values, in the driver's order
        let mut want = Vec::new();
        let mut spans = Vec::new();
        for [x, xr, u, s] in &samples {
            let ds = direction(s);
            let inputs = Inputs {
                x,
                x_ref: xr,
                u,
                s,
                ds: &ds,
            };
            for f in Function::ALL
                .iter()
                .filter(|f| arm.jacobians || !f.is_jacobian())
            {
                let v = (arm.eval_default)(*f, &inputs).unwrap();
                spans.push((f.name(), want.len(), v.len()));
                want.extend(v);
            }
        }
        assert_eq!(got.len(), want.len(), "{}: number of outputs", arm.name);
        for (f, at, len) in spans {
            let (w, g) = (&want[at..at + len], &got[at..at + len]);
            let scale = w.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
            let worst = w
                .iter()
                .zip(g)
                .map(|(a, b)| (a - b).abs() / scale)
                .fold(0.0f64, f64::max);
            assert!(
                worst <= 1e-14,
                "{} {f}: C differs from Rust by {worst:e} (relative)",
                arm.name
            );
        }
        checked += 1;
    }
    assert!(checked >= 8, "{checked} arms");
    let _ = std::fs::remove_dir_all(&dir);
}
