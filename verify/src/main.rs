//! `verify export [--model NAME] [--file ARM_FILE].. --out DIR`: for every
//! generated arm (of arm-models/src, or of the given arm files, which must be
//! the ones the `generated` crate it is built against was generated from), writes
//! `DIR/<name>.json` with the model exactly as written (joint names,
//! parameters and defaults, every entry of M, C or V, G as source text, Q, R)
//! and the values of every generated function at ≥ 200 sample states, for
//! `tests/casadi/verify.py` to recompute independently. Run by
//! `cargo xtask verify`.
//!
//! Sample states: a per-model box (see [`sample_box`]) sampled uniformly by a
//! fixed-seed generator, plus, for the cylindrical arm, the paper's initial
//! condition x0 = (0.5, 2.25, 0.75, 0, 0, 0) and points x_d(t) of its
//! reference trajectory. S is a random symmetric matrix (entries in [-1, 1]),
//! u is in [-10, 10]ᵈᵒᶠ, x_ref is x_d(t) for the cylindrical arm and a box
//! sample otherwise. Parameters and weights are the model's defaults.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use generated::arm::{Function, Inputs};
use generated::registry::ARMS;
use riccati_core::rng::Rng;

/// Number of sample states per model.
pub const SAMPLES: usize = 240;

/// The sampling box of each state coordinate, `(lo, hi)`, and its description.
fn sample_box(name: &str, dof: usize) -> (Vec<(f64, f64)>, String) {
    match name {
        "cylindrical" => (
            vec![(-3.2, 3.2), (0.05, 3.0), (0.0, 2.0), (-2.0, 2.0), (-2.0, 2.0), (-2.0, 2.0)],
            "q1 ∈ [-3.2, 3.2] rad, q2 ∈ [0.05, 3] m, q3 ∈ [0, 2] m, q̇ ∈ [-2, 2]³; plus x0 and x_d(t), t = 0..20 s".into(),
        ),
        _ => (
            (0..2 * dof).map(|i| if i < dof { (-3.2, 3.2) } else { (-3.0, 3.0) }).collect(),
            format!("q ∈ [-3.2, 3.2]^{dof}, q̇ ∈ [-3, 3]^{dof}"),
        ),
    }
}

/// The paper's reference trajectory x_d(t) (Section 5).
fn paper_reference(t: f64) -> Vec<f64> {
    vec![
        t.sin(),
        1.0 + t.cos(),
        1.0 + t.sin(),
        t.cos(),
        -t.sin(),
        t.cos(),
    ]
}

use riccati_core::export::{nums as json_nums, string as json_str};

fn export(
    model_file: &Path,
    label: &str,
    out: &Path,
    only: Option<&str>,
) -> Result<Vec<PathBuf>, String> {
    let text = std::fs::read_to_string(model_file)
        .map_err(|e| format!("{}: {e}", model_file.display()))?;
    let models = riccati_core::models_from_file(&text).map_err(|e| e.render(label))?;
    let mut written = Vec::new();
    for mut model in models {
        if only.is_some_and(|n| n != model.name) {
            continue;
        }
        let info = ARMS.iter().find(|a| a.name == model.name).ok_or_else(|| {
            format!(
                "`{}` has no generated module; run `cargo xtask generate`",
                model.name
            )
        })?;
        let n = model.dof();
        let ns = 2 * n;
        let nr = ns * (ns + 1) / 2;
        let (bounds, box_text) = sample_box(&model.name, n);
        let module = riccati_core::generate_model(&mut model).map_err(|e| e.render(label))?;
        let mut rng = Rng::new(model.name.len() as u64);
        // the directions of riccati_jacobian_s_times, from their own stream
        // (the other inputs stay those of the earlier exports)
        let mut rng_ds = Rng::new(0xd5 ^ model.name.len() as u64);
        let mut samples = Vec::new();
        for k in 0..SAMPLES {
            let paper = model.name == "cylindrical";
            let x: Vec<f64> = if paper && k == 0 {
                vec![0.5, 2.25, 0.75, 0.0, 0.0, 0.0]
            } else if paper && (1..=21).contains(&k) {
                paper_reference((k - 1) as f64)
            } else {
                bounds
                    .iter()
                    .map(|(lo, hi)| rng.uniform(*lo, *hi))
                    .collect()
            };
            let x_ref: Vec<f64> = if paper {
                paper_reference(rng.uniform(0.0, 20.0))
            } else {
                bounds
                    .iter()
                    .map(|(lo, hi)| rng.uniform(*lo, *hi))
                    .collect()
            };
            let u: Vec<f64> = (0..n).map(|_| rng.uniform(-10.0, 10.0)).collect();
            let s: Vec<f64> = (0..nr).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let ds: Vec<f64> = (0..nr).map(|_| rng_ds.uniform(-1.0, 1.0)).collect();
            let inputs = Inputs {
                x: &x,
                x_ref: &x_ref,
                u: &u,
                s: &s,
                ds: &ds,
            };
            let mut values = Vec::new();
            for f in Function::ALL {
                if !info.jacobians && f.is_jacobian() {
                    continue;
                }
                let v = (info.eval_default)(f, &inputs)
                    .ok_or_else(|| format!("{}: wrong input sizes", f.name()))?;
                values.push(format!("{}: {}", json_str(f.name()), json_nums(&v)));
            }
            samples.push(format!(
                "{{\"x\": {}, \"x_ref\": {}, \"u\": {}, \"s\": {}, \"ds\": {}, \"values\": {{{}}}}}",
                json_nums(&x),
                json_nums(&x_ref),
                json_nums(&u),
                json_nums(&s),
                json_nums(&ds),
                values.join(", ")
            ));
        }
        let ops: Vec<String> = module
            .stats
            .iter()
            .map(|(name, ops)| format!("{}: {}", json_str(name), ops.total()))
            .collect();
        let json = format!(
            "{{\n{},\n\"op_counts\": {{{}}},\n\"box\": {},\n\"samples\": [\n{}\n]\n}}\n",
            riccati_core::export::model_fields(&model, label),
            ops.join(", "),
            json_str(&box_text),
            samples.join(",\n")
        );
        std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
        let path = out.join(format!("{}.json", model.name));
        std::fs::write(&path, json).map_err(|e| format!("{}: {e}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut model = None;
    let mut out = None;
    let mut given: Vec<PathBuf> = Vec::new();
    let mut it = args.iter();
    if it.next().map(String::as_str) != Some("export") {
        eprintln!("usage: verify export [--model NAME] [--file ARM_FILE].. --out DIR");
        return ExitCode::from(2);
    }
    while let Some(a) = it.next() {
        match a.as_str() {
            "--model" => model = it.next().cloned(),
            "--out" => out = it.next().map(PathBuf::from),
            "--file" => match it.next() {
                Some(f) => given.push(PathBuf::from(f)),
                None => {
                    eprintln!("--file needs an arm file");
                    return ExitCode::from(2);
                }
            },
            other => {
                eprintln!("unknown argument `{other}`");
                return ExitCode::from(2);
            }
        }
    }
    let Some(out) = out else {
        eprintln!("usage: verify export [--model NAME] [--file ARM_FILE].. --out DIR");
        return ExitCode::from(2);
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let files: Vec<(PathBuf, String)> = if given.is_empty() {
        let dir = root.join("arm-models/src");
        let mut files: Vec<PathBuf> = match std::fs::read_dir(&dir) {
            Ok(rd) => rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.extension().is_some_and(|x| x == "rs")
                        && p.file_name().is_some_and(|n| n != "lib.rs")
                })
                .collect(),
            Err(e) => {
                eprintln!("{}: {e}", dir.display());
                return ExitCode::from(1);
            }
        };
        files.sort();
        files
            .into_iter()
            .map(|f| {
                let label = format!(
                    "arm-models/src/{}",
                    f.file_name().unwrap_or_default().to_string_lossy()
                );
                (f, label)
            })
            .collect()
    } else {
        given
            .into_iter()
            .map(|f| {
                let label = f.display().to_string();
                (f, label)
            })
            .collect()
    };
    let mut written = Vec::new();
    for (f, label) in files {
        match export(&f, &label, &out, model.as_deref()) {
            Ok(w) => written.extend(w),
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::from(1);
            }
        }
    }
    if written.is_empty() {
        eprintln!("no model named `{}`", model.unwrap_or_default());
        return ExitCode::from(2);
    }
    for w in written {
        println!("{}", w.display());
    }
    ExitCode::SUCCESS
}
