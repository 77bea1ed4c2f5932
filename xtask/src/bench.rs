//! `cargo xtask bench`: generated Rust vs dense nalgebra vs CasADi's C.
//!
//! Preparation (`bench-prepare`, run in a release build of xtask so that the
//! generation times are those of an optimised generator): writes the models
//! (the cylindrical arm and planar n-link arms, n = 2…7: unit lengths, unit
//! point masses at the link ends, gravity) in the arm language to
//! target/bench/models, generates each into target/bench/rust (timed),
//! exports it for CasADi, has `tests/casadi/codegen.py` generate C, and
//! times a release compile of each generated module with rustc. Then the
//! `bench` crate, built in release, times every function (see its docs),
//! twice: with the baseline flags, and with `-C target-cpu=native` and gcc
//! `-march=native` (where the generated `fma` helper fuses and gcc contracts
//! CasADi's C), in target/bench-native. The report goes to
//! target/bench/report.md and results.json, and is committed as
//! docs/benchmarks.md.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::{workspace_root, TaskError};

/// A generic spatial n-joint chain in standard DH: alternating α = ±π/2,
/// non-zero a and d, a full centre of mass and a diagonal inertia per link,
/// `jacobians: false` (the scale benchmark of the performance issue).
pub fn spatial_chain_model(n: usize) -> String {
    let mut params = vec!["g: 9.81".to_string()];
    let mut links = Vec::new();
    for i in 1..=n {
        let f = i as f64;
        let alpha = if i % 2 == 1 { "pi/2" } else { "-pi/2" };
        params.push(format!("a{i}: {:.3}", 0.1 + 0.01 * f));
        params.push(format!("d{i}: {:.3}", 0.05 + 0.02 * f));
        params.push(format!("m{i}: {:.3}", 2.0 - 0.05 * f));
        for (k, c) in ["x", "y", "z"].iter().enumerate() {
            params.push(format!(
                "c{i}{c}: {:.3}",
                0.01 * (k as f64 + 1.0) + 0.001 * f
            ));
        }
        for (k, c) in ["xx", "yy", "zz"].iter().enumerate() {
            params.push(format!(
                "i{i}{c}: {:.3}",
                0.01 + 0.002 * (k as f64) + 0.001 * f
            ));
        }
        links.push(format!(
            "            {{ joint: revolute, dh: [a{i}, {alpha}, d{i}, 0], mass: m{i}, com: [c{i}x, c{i}y, c{i}z], inertia: [i{i}xx, 0, 0, i{i}yy, 0, i{i}zz] }},"
        ));
    }
    let joints: Vec<String> = (1..=n).map(|i| format!("q{i}")).collect();
    let qw: Vec<&str> = (0..2 * n)
        .map(|k| if k < n { "100" } else { "1" })
        .collect();
    let rw: Vec<&str> = (0..n).map(|_| "0.01").collect();
    format!(
        "derive_riccati::arm! {{\n    /// A generic spatial {n}-joint chain (standard DH).\n    name: chain{n},\n    joints: [{}],\n    params: {{ {} }},\n    kinematics: {{\n        gravity: [0, 0, -g],\n        convention: dh_standard,\n        links: [\n{}\n        ],\n    }},\n    q_weight: [{}],\n    r_weight: [{}],\n    jacobians: false,\n}}\n",
        joints.join(", "),
        params.join(", "),
        links.join("\n"),
        qw.join(", "),
        rw.join(", "),
    )
}

/// Planar n-link arm in the arm language.
pub fn planar_model(n: usize) -> String {
    let cos_between = |a: usize, b: usize| -> String {
        let (lo, hi) = (a.min(b), a.max(b));
        if lo == hi {
            "1".into()
        } else {
            format!(
                "cos({})",
                (lo + 1..=hi)
                    .map(|r| format!("q{r}"))
                    .collect::<Vec<_>>()
                    .join(" + ")
            )
        }
    };
    let mut rows = Vec::new();
    for j in 1..=n {
        let mut row = Vec::new();
        for l in 1..=n {
            let terms: Vec<String> = (j.max(l)..=n)
                .map(|k| {
                    let inner: Vec<String> = (j..=k)
                        .flat_map(|i| (l..=k).map(move |i2| (i, i2)))
                        .map(|(i, i2)| cos_between(i, i2))
                        .collect();
                    format!("m{k}*({})", inner.join(" + "))
                })
                .collect();
            row.push(terms.join(" + "));
        }
        rows.push(format!("[{}]", row.join(", ")));
    }
    let potential: Vec<String> = (1..=n)
        .map(|k| {
            let ys: Vec<String> = (1..=k)
                .map(|i| {
                    format!(
                        "sin({})",
                        (1..=i)
                            .map(|r| format!("q{r}"))
                            .collect::<Vec<_>>()
                            .join(" + ")
                    )
                })
                .collect();
            format!("m{k}*g*({})", ys.join(" + "))
        })
        .collect();
    let joints: Vec<String> = (1..=n).map(|i| format!("q{i}")).collect();
    let mut params: Vec<String> = (1..=n).map(|i| format!("m{i}: 1.0")).collect();
    params.push("g: 9.81".into());
    let qw: Vec<&str> = (0..2 * n).map(|i| if i < n { "10" } else { "1" }).collect();
    let rw: Vec<&str> = (0..n).map(|_| "0.01").collect();
    format!(
        "// Planar {n}-link arm for the benchmark: unit lengths, unit point masses at the link ends, gravity.\n\
         derive_riccati::arm! {{\n    /// Planar {n}-link arm (benchmark model).\n    name: nlink{n},\n    joints: [{}],\n    params: {{ {} }},\n    mass: [\n        {}\n    ],\n    potential: {},\n    q_weight: [{}],\n    r_weight: [{}],\n}}\n",
        joints.join(", "),
        params.join(", "),
        rows.join(",\n        "),
        potential.join(" + "),
        qw.join(", "),
        rw.join(", ")
    )
}

fn io<T>(r: std::io::Result<T>, what: &Path) -> Result<T, TaskError> {
    r.map_err(|e| TaskError::Other(format!("{}: {e}", what.display())))
}

fn peak_memory_kib() -> Option<u64> {
    let status = fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// A user's arm for `bench --model FILE [--urdf FILE]`: benchmarked alone,
/// in target/bench-user.
#[derive(Clone, Debug)]
pub struct UserArm {
    /// The arm file (one arm).
    pub file: PathBuf,
    /// The URDF it was imported from (Pinocchio's column), if given.
    pub urdf: Option<PathBuf>,
}

/// Names the benchmark crate defines beside the arms' modules.
const BENCH_ITEMS: [&str; 6] = ["pin", "dense", "bench_model", "main", "time_set", "median"];

/// The directory a benchmark prepares into and reports in.
fn bench_dir(user: Option<&UserArm>) -> PathBuf {
    workspace_root().join(if user.is_some() {
        "target/bench-user"
    } else {
        "target/bench"
    })
}

/// The user's file as the benchmark's one source: (name, text, label),
/// refused with a reason when it is not one arm the bench crate can hold.
fn user_source(user: &UserArm) -> Result<(String, String, String), TaskError> {
    let label = user.file.display().to_string();
    let text = fs::read_to_string(&user.file)
        .map_err(|e| TaskError::BadInput(format!("--model {label}: {e}")))?;
    if let Some(u) = user.urdf.as_ref().filter(|u| !u.is_file()) {
        return Err(TaskError::BadInput(format!(
            "--urdf {}: no such file",
            u.display()
        )));
    }
    let models =
        riccati_core::models_from_file(&text).map_err(|e| TaskError::BadInput(e.render(&label)))?;
    let name = match models.as_slice() {
        [one] => one.name.clone(),
        many => {
            return Err(TaskError::BadInput(format!(
                "{label} holds {} arms; bench takes a file with one",
                many.len()
            )))
        }
    };
    if BENCH_ITEMS.contains(&name.as_str()) || name.ends_with("_casadi") {
        return Err(TaskError::BadInput(format!(
            "{label}: an arm named `{name}` collides with the benchmark crate's own `{name}`; rename it"
        )));
    }
    Ok((name, text, label))
}

/// Writes, generates, exports and compiles every benchmark model (or the
/// user's one arm).
pub fn prepare(user: Option<&UserArm>) -> Result<(), TaskError> {
    let root = workspace_root();
    let dir = bench_dir(user);
    let sources = bench_sources(&root, user)?;
    for sub in ["models", "rust", "json", "casadi", "params", "compile", "c"] {
        io(fs::create_dir_all(dir.join(sub)), &dir.join(sub))?;
    }
    let mut manifest = String::new();
    let mut stats = String::new();
    let mut jsons = Vec::new();
    let mut joint_names = Vec::new();
    let mut urdfs = Vec::new();
    for (name, text, label) in &sources {
        let model_path = dir.join("models").join(format!("{name}.rs"));
        io(fs::write(&model_path, text), &model_path)?;
        let (model, module, file, gen_seconds) = generate_timed(text, label, label)?;
        let export = riccati_core::export::model_fields(&model, &model_path.display().to_string());
        let rs = dir.join("rust").join(format!("{name}.rs"));
        io(fs::write(&rs, &file), &rs)?;
        write_c_rendering(&dir, name, text, label)?;
        let json = dir.join("json").join(format!("{name}.json"));
        io(fs::write(&json, format!("{{\n{export}\n}}\n")), &json)?;
        jsons.push(json.display().to_string());
        let urdf = match user {
            Some(u) => u.urdf.clone(),
            None => PINOCCHIO_URDFS
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, f)| root.join("arm-models/urdf").join(f)),
        };
        if let Some(u) = urdf {
            urdfs.push((name.clone(), u, json.clone()));
        }
        let pfile = dir.join("params").join(format!("{name}.txt"));
        io(fs::write(&pfile, casadi_params(&model)), &pfile)?;
        let compile_seconds = release_compile(&dir, name, &rs)?;
        stats_line(
            &mut stats,
            name,
            &model,
            &module,
            file.len(),
            gen_seconds,
            compile_seconds,
        );
        // the functions timed against CasADi, from the one list of emitted functions
        let timed: Vec<&str> = riccati_core::emit::functions::FUNCTIONS
            .iter()
            .filter(|f| f.benchmarked && (model.jacobians || !f.jacobian))
            .map(|f| f.name)
            .collect();
        let _ = writeln!(
            manifest,
            "{name} {} {} {} {}",
            model.dof(),
            model.jacobians,
            timed.join(","),
            dir.join("pinocchio")
                .join(format!("{name}.pinbin"))
                .display()
        );
        joint_names.push((name.clone(), model.joint_names.clone()));
    }
    if user.is_none() {
        scale_chains(&dir, &mut stats)?;
    }
    let peak = peak_memory_kib().map_or("null".into(), |k| k.to_string());
    let _ = writeln!(stats, "{{\"generator_peak_memory_kib\": {peak}}}");
    let casadi_counts = casadi_codegen(&root, &dir, &jsons)?;
    io(
        fs::write(dir.join("casadi_instructions.txt"), casadi_counts),
        &dir,
    )?;
    io(fs::write(dir.join("prepare.jsonl"), stats), &dir)?;
    let pinocchio = match prepare_pinocchio(&root, &dir, &joint_names, &urdfs) {
        Ok(terms) => format!("used\njoint_terms: {terms}"),
        Err(why) => {
            eprintln!("bench: the Pinocchio comparison is skipped: {why}");
            format!("skipped: {why}")
        }
    };
    io(fs::write(dir.join("pinocchio.txt"), pinocchio), &dir)?;
    io(fs::write(dir.join("manifest.txt"), manifest), &dir)?;
    Ok(())
}

/// The benchmark's models as (name, arm-language text, the label its errors
/// and header name): the user's arm, or the cylindrical arm, the planar
/// n-link arms and the dense 6- and 7-DOF arms imported from URDFs (no
/// Jacobian functions).
fn bench_sources(
    root: &Path,
    user: Option<&UserArm>,
) -> Result<Vec<(String, String, String)>, TaskError> {
    if let Some(u) = user {
        return Ok(vec![user_source(u)?]);
    }
    let shipped = |name: &str| -> Result<(String, String, String), TaskError> {
        let path = root.join(format!("arm-models/src/{name}.rs"));
        Ok((
            name.to_string(),
            io(fs::read_to_string(&path), &path)?,
            format!("target/bench/models/{name}.rs"),
        ))
    };
    let mut sources = vec![shipped("cylindrical")?];
    for n in 2..=7 {
        sources.push((
            format!("nlink{n}"),
            planar_model(n),
            format!("target/bench/models/nlink{n}.rs"),
        ));
    }
    for name in ["ur5", "panda"] {
        sources.push(shipped(name)?);
    }
    Ok(sources)
}

/// Our C rendering of a benchmark model, compiled by the bench crate with
/// CasADi's flags: `dir/c/NAME.{h,c}`, its names prefixed `ours_` (CasADi's
/// C of the same model defines `NAME_riccati_rhs` too).
fn write_c_rendering(dir: &Path, name: &str, text: &str, label: &str) -> Result<(), TaskError> {
    let mut c_model = riccati_core::models_from_file(text)
        .map_err(|e| TaskError::BadInput(e.render(label)))?
        .remove(0);
    let (ch, cc) = riccati_core::generate_c(&mut c_model, label)
        .map_err(|e| TaskError::BadInput(e.render(label)))?;
    let upper = name.to_uppercase();
    for (ext, body) in [("h", ch), ("c", cc)] {
        let body = body
            .replace(&format!("{name}_"), &format!("ours_{name}_"))
            .replace(&format!("{upper}_"), &format!("OURS_{upper}_"));
        let path = dir.join("c").join(format!("{name}.{ext}"));
        io(fs::write(&path, body), &path)?;
    }
    Ok(())
}

/// Joints of the generic spatial chains of the scale targets.
const SCALE_CHAINS: [usize; 3] = [7, 10, 14];

/// The generic spatial chains (generated here, not committed, not timed
/// per call): generation time, file size, operations of `riccati_rhs` and
/// a release compile of each module, for the scale targets.
fn scale_chains(dir: &Path, stats: &mut String) -> Result<(), TaskError> {
    let sdir = dir.join("scale");
    io(fs::create_dir_all(&sdir), &sdir)?;
    for n in SCALE_CHAINS {
        let name = format!("chain{n}");
        let source = format!("bench::spatial_chain_model({n})");
        let (model, module, file, gen_seconds) =
            generate_timed(&spatial_chain_model(n), &name, &source)?;
        let rs = sdir.join(format!("{name}.rs"));
        io(fs::write(&rs, &file), &rs)?;
        let compile_seconds = release_compile(dir, &name, &rs)?;
        stats_line(
            stats,
            &name,
            &model,
            &module,
            file.len(),
            gen_seconds,
            compile_seconds,
        );
    }
    Ok(())
}

/// The one arm of `text` generated (its file text rendered as from
/// `source`), with the seconds that took.
fn generate_timed(
    text: &str,
    name: &str,
    source: &str,
) -> Result<(riccati_core::Model, riccati_core::Module, String, f64), TaskError> {
    let start = Instant::now();
    let mut model = riccati_core::models_from_file(text)
        .map_err(|e| TaskError::BadInput(e.render(name)))?
        .remove(0);
    let module = riccati_core::generate_model(&mut model)
        .map_err(|e| TaskError::BadInput(e.render(name)))?;
    let file = module.to_file_text(source);
    Ok((model, module, file, start.elapsed().as_secs_f64()))
}

/// One line of prepare.jsonl (generation, size, compile time and the
/// operations of every function), and the same on stderr.
fn stats_line(
    stats: &mut String,
    name: &str,
    model: &riccati_core::Model,
    module: &riccati_core::Module,
    file_bytes: usize,
    gen_seconds: f64,
    compile_seconds: f64,
) {
    let ops: Vec<String> = module
        .stats
        .iter()
        .map(|(f, o)| format!("\"{f}\": {}", o.total()))
        .collect();
    let _ = writeln!(
        stats,
        "{{\"model\": \"{name}\", \"dof\": {}, \"generation_seconds\": {gen_seconds:.4}, \"file_bytes\": {file_bytes}, \"compile_seconds\": {compile_seconds:.3}, \"ops\": {{{}}}}}",
        model.dof(),
        ops.join(", ")
    );
    eprintln!(
        "{name}: generated in {gen_seconds:.3} s, {file_bytes} bytes, release compile {compile_seconds:.2} s"
    );
}

/// The arms of the benchmark that have a URDF, for Pinocchio.
const PINOCCHIO_URDFS: [(&str, &str); 2] = [("ur5", "ur5_robot.urdf"), ("panda", "panda.urdf")];

/// Prepares the Pinocchio column: the arms' models saved by Pinocchio's
/// Python parser (joints off the imported chain locked), and
/// bench/pinocchio/harness.cpp compiled against the `pin` wheel's headers
/// and Eigen into target/bench/pinocchio/libbench_pin.a. `Err` says why it
/// cannot be done here (the benchmark then runs without it).
fn prepare_pinocchio(
    root: &Path,
    dir: &Path,
    joint_names: &[(String, Vec<String>)],
    urdfs: &[(String, PathBuf, PathBuf)],
) -> Result<String, String> {
    let pdir = dir.join("pinocchio");
    let _ = fs::remove_file(pdir.join("link.txt"));
    fs::create_dir_all(&pdir).map_err(|e| format!("{}: {e}", pdir.display()))?;
    let python = crate::ensure_venv().map_err(|e| e.to_string())?;
    let run_py = |code: &str, args: &[String]| -> Result<String, String> {
        let out = std::process::Command::new(&python)
            .arg("-c")
            .arg(code)
            .args(args)
            .output()
            .map_err(|e| format!("python: {e}"))?;
        if out.status.success() {
            Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
        } else {
            Err(String::from_utf8_lossy(&out.stderr).trim().to_string())
        }
    };
    let prefix = PathBuf::from(run_py(
        "import sysconfig, os; print(os.path.join(sysconfig.get_paths()['purelib'], 'cmeel.prefix'))",
        &[],
    )?);
    if !prefix.join("include/pinocchio/algorithm/crba.hpp").exists() {
        return Err(format!("no Pinocchio headers under {}", prefix.display()));
    }
    // Eigen: the cmeel prefix's, the system's, or the copy (3.4.0) the
    // pinned casadi wheel ships with its headers
    let casadi_eigen = prefix
        .parent()
        .map(|site| site.join("casadi/include/eigen3"));
    let eigen = [
        Some(prefix.join("include/eigen3")),
        Some(PathBuf::from("/usr/include/eigen3")),
        casadi_eigen,
    ]
    .into_iter()
    .flatten()
    .find(|p| p.join("Eigen/Dense").exists())
    .ok_or("no Eigen headers (install Debian's libeigen3-dev)")?;
    // The arm's gravity (a URDF has none: `--gravity` of the import) and
    // armature, evaluated from its exported model by the Pinocchio check's
    // own expression reader.
    // the arms with joint damping or friction, which Pinocchio's
    // rigid-body algorithms leave out
    let mut joint_terms = Vec::new();
    let save = "import sys, json\n\
        sys.path.insert(0, sys.argv[1])\n\
        import numpy as np, pinocchio as pin\n\
        from check import value\n\
        full = pin.buildModelFromUrdf(sys.argv[2])\n\
        keep = sys.argv[5:]\n\
        lock = [j for j in range(1, full.njoints) if full.names[j] not in keep]\n\
        red = pin.buildReducedModel(full, lock, pin.neutral(full))\n\
        assert [red.names[j] for j in range(1, red.njoints)] == keep, 'joint order differs'\n\
        model = json.load(open(sys.argv[4]))\n\
        env = {n: v for n, v in model['params']}\n\
        k = model.get('kinematics')\n\
        if k is not None:\n\
        \x20   red.gravity.linear = np.array([value(t, env) for t in k['gravity']])\n\
        \x20   red.armature = np.array([value(l.get('armature', '0'), env) for l in k['links']])\n\
        \x20   terms = [value(l.get(f, '0'), env) for l in k['links'] for f in ('damping', 'friction')]\n\
        \x20   print('joint_terms' if any(t != 0 for t in terms) else '')\n\
        red.saveToBinary(sys.argv[3])";
    for (name, urdf, json) in urdfs {
        let Some((_, joints)) = joint_names.iter().find(|(n, _)| n == name) else {
            continue;
        };
        let mut args = vec![
            root.join("tests/pinocchio").display().to_string(),
            urdf.display().to_string(),
            pdir.join(format!("{name}.pinbin")).display().to_string(),
            json.display().to_string(),
        ];
        args.extend(joints.iter().cloned());
        if run_py(save, &args).map_err(|e| format!("{name}: {e}"))? == "joint_terms" {
            joint_terms.push(name.as_str());
        }
    }
    compile_harness(root, &pdir, &prefix, &eigen)?;
    fs::write(
        pdir.join("link.txt"),
        prefix.join("lib").display().to_string(),
    )
    .map_err(|e| format!("{}: {e}", pdir.display()))?;
    Ok(joint_terms.join(","))
}

/// Compiles `bench/pinocchio/harness.cpp` against Pinocchio's headers
/// (under `prefix`) and Eigen's into `pdir/libbench_pin.a`, unless the
/// library is newer than the source.
fn compile_harness(root: &Path, pdir: &Path, prefix: &Path, eigen: &Path) -> Result<(), String> {
    let src = root.join("bench/pinocchio/harness.cpp");
    let lib = pdir.join("libbench_pin.a");
    let stale = |a: &Path, b: &Path| {
        let t = |p: &Path| fs::metadata(p).and_then(|m| m.modified()).ok();
        t(a).zip(t(b)).is_none_or(|(a, b)| a <= b)
    };
    if stale(&lib, &src) {
        eprintln!("bench: compiling the Pinocchio harness (a few minutes)");
        let obj = pdir.join("harness.o");
        let status = std::process::Command::new("g++")
            .args(["-std=c++17", "-O3", "-DNDEBUG", "-fPIC", "-w", "-c"])
            .args([
                "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
                "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
                "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
                "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
                "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
            ])
            .arg(format!("-I{}", prefix.join("include").display()))
            .arg(format!("-I{}", eigen.display()))
            .arg(&src)
            .arg("-o")
            .arg(&obj)
            .status()
            .map_err(|e| format!("g++: {e}"))?;
        if !status.success() {
            return Err(format!("g++ failed on {}", src.display()));
        }
        let status = std::process::Command::new("ar")
            .arg("rcs")
            .arg(&lib)
            .arg(&obj)
            .status()
            .map_err(|e| format!("ar: {e}"))?;
        if !status.success() {
            return Err("ar failed".into());
        }
    }
    Ok(())
}

/// The parameters CasADi's functions take: the model's, then Q's and R's
/// (a full weight by its upper triangle), comma-separated.
fn casadi_params(model: &riccati_core::Model) -> String {
    let mut params: Vec<f64> = model.params.iter().map(|(_, v)| *v).collect();
    for w in [&model.q_weight, &model.r_weight] {
        match w {
            riccati_core::model::Weight::Diag(d) => params.extend(d),
            riccati_core::model::Weight::Full(m) => {
                for (i, row) in m.iter().enumerate() {
                    params.extend(&row[i..]);
                }
            }
        }
    }
    let text: Vec<String> = params.iter().map(|v| format!("{v:?}")).collect();
    text.join(", ")
}

/// Seconds for a release compile (opt-level 3) of one generated module on its own.
fn release_compile(dir: &Path, name: &str, rs: &Path) -> Result<f64, TaskError> {
    let rlib = dir.join("compile").join(format!("lib{name}.rlib"));
    let start = Instant::now();
    let status = std::process::Command::new("rustc")
        .args([
            "--edition",
            "2021",
            "--crate-type",
            "lib",
            "-C",
            "opt-level=3",
            "--crate-name",
            name,
            "-o",
        ])
        .arg(&rlib)
        .arg(rs)
        .status()
        .map_err(|e| TaskError::Other(format!("rustc: {e}")))?;
    let seconds = start.elapsed().as_secs_f64();
    if !status.success() {
        return Err(TaskError::Other(format!(
            "rustc failed on {}",
            rs.display()
        )));
    }
    Ok(seconds)
}

/// CasADi's C of every exported model (tests/casadi/codegen.py), and its
/// instruction counts.
fn casadi_codegen(root: &Path, dir: &Path, jsons: &[String]) -> Result<String, TaskError> {
    let python = crate::ensure_venv()?;
    let script_dir = root.join("tests/casadi");
    let out = std::process::Command::new(&python)
        .arg(script_dir.join("codegen.py"))
        .arg(dir.join("casadi"))
        .args(jsons)
        .current_dir(&script_dir)
        .output()
        .map_err(|e| TaskError::Other(format!("codegen.py: {e}")))?;
    if !out.status.success() {
        return Err(TaskError::Other(format!(
            "codegen.py failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).to_string())
}

fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let at = line.find(&format!("\"{key}\": "))? + key.len() + 4;
    let rest = &line[at..];
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    Some(rest[..end].trim().trim_matches('"'))
}

fn machine() -> String {
    let cpu = fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {cores} cores")
}

/// `cargo xtask bench [--model FILE [--urdf FILE]]`.
pub fn bench(user: Option<&UserArm>) -> Result<(), TaskError> {
    // refused here, before any build, when the file is not one arm; the
    // paths made absolute for the builds that run elsewhere
    let user = match user {
        Some(u) => {
            user_source(u)?;
            let abs = |p: &Path| fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
            Some(UserArm {
                file: abs(&u.file),
                urdf: u.urdf.as_deref().map(abs),
            })
        }
        None => None,
    };
    let user = user.as_ref();
    let dir = bench_dir(user);
    let mut prepare_args = vec![
        "run".to_string(),
        "--quiet".into(),
        "--release".into(),
        "--package".into(),
        "xtask".into(),
        "--".into(),
        "bench-prepare".into(),
    ];
    if let Some(u) = user {
        prepare_args.extend(["--model".into(), u.file.display().to_string()]);
        if let Some(urdf) = &u.urdf {
            prepare_args.extend(["--urdf".into(), urdf.display().to_string()]);
        }
    }
    crate::run_checked(
        crate::cargo_command().args(&prepare_args),
        "bench-prepare",
        "preparing the benchmark models failed".to_string(),
    )?;
    let results = run_bench_crate(&dir, false)?;
    let prepare = io(fs::read_to_string(dir.join("prepare.jsonl")), &dir)?;
    let casadi = io(
        fs::read_to_string(dir.join("casadi_instructions.txt")),
        &dir,
    )?;
    let mut md = String::new();
    let mut misses = Vec::new();
    let _ = writeln!(
        md,
        "# Benchmark: generated Rust vs dense nalgebra vs CasADi C\n"
    );
    if let Some(u) = user {
        let _ = writeln!(md, "Arm file: `{}`.\n", u.file.display());
    }
    let _ = writeln!(
        md,
        "Machine: {}. Median ns per call over 31 interleaved rounds of ≈ 5 ms batches per variant (after 0.2 s warm-up each); ratios are medians of the per-round ratios. One run.\n",
        machine()
    );
    let _ = writeln!(
        md,
        "Baseline flags (what `cargo build --release` and `cc` give: x86-64 without FMA): rustc opt-level 3, gcc -O3.\n"
    );
    timing_table(&mut md, &mut misses, &results, &prepare, &casadi, "");
    times_table(&mut md, &mut misses, &results, "");
    c_table(&mut md, &mut misses, &results);
    let pinocchio = fs::read_to_string(dir.join("pinocchio.txt")).unwrap_or_default();
    pinocchio_table(&mut md, &mut misses, &results, &pinocchio);
    if user.is_none() {
        let native = run_bench_crate(&dir, true)?;
        let _ = writeln!(
            md,
            "\n## Native flags\n\n`RUSTFLAGS=\"-C target-cpu=native\"` against gcc `-O3 -march=native`, which contracts CasADi's a·b + c into FMA; the generated modules' `fma` helper becomes `f64::mul_add`. nalgebra is as above but rebuilt for this CPU; Pinocchio is compared at the baseline flags only (its harness is compiled once, at `-O3`).\n"
        );
        timing_table(&mut md, &mut misses, &native, &prepare, &casadi, "native: ");
        times_table(&mut md, &mut misses, &native, "native: ");
    }
    generation_table(&mut md, &mut misses, &prepare);
    let _ = writeln!(md, "\n## Targets\n");
    if user.is_some() {
        let _ = writeln!(
            md,
            "The shipped benchmark's targets that apply to any arm: `riccati_rhs` ≤ 0.6× CasADi's, and the generated functions equal to Pinocchio's within 1e-9 (relative).\n"
        );
    }
    if misses.is_empty() {
        let _ = writeln!(md, "All targets are met in this run.");
    } else {
        let _ = writeln!(md, "Missed in this run:\n");
        for m in &misses {
            let _ = writeln!(md, "- {m}");
        }
    }
    tick_table(&mut md, user)?;
    if user.is_none() {
        baseline_table(&mut md)?;
        product_table(&mut md)?;
    }
    io(fs::write(dir.join("report.md"), &md), &dir)?;
    io(fs::write(dir.join("results.jsonl"), &results), &dir)?;
    if user.is_none() {
        // The committed copy: every benchmark number of the docs comes from here.
        let path = crate::workspace_root().join("docs/benchmarks.md");
        let docs = format!(
            "<!-- written by `cargo xtask bench`; do not edit by hand -->\n{}{}",
            md.replacen("# Benchmark: ", "# Benchmarks: ", 1),
            firmware_section(&fs::read_to_string(&path).unwrap_or_default())
        );
        crate::write_atomic(&path, &docs)?;
    }
    print!("{md}");
    println!("\nreport: {}", dir.join("report.md").display());
    Ok(())
}

/// The bench crate's results (JSON lines), built with the baseline flags
/// or, when `native`, with `-C target-cpu=native` and gcc `-march=native`
/// (in its own target directory, so neither build invalidates the other).
fn run_bench_crate(dir: &Path, native: bool) -> Result<String, TaskError> {
    let mut cmd = crate::cargo_command();
    cmd.args(["run", "--quiet", "--release", "--package", "bench"])
        .env("BENCH_DIR", dir);
    if native {
        cmd.env("RUSTFLAGS", "-C target-cpu=native")
            .env("BENCH_NATIVE", "1")
            .env(
                "CARGO_TARGET_DIR",
                workspace_root().join("target/bench-native"),
            );
    }
    let out = cmd
        .output()
        .map_err(|e| TaskError::Other(format!("bench: {e}")))?;
    if !out.status.success() {
        return Err(TaskError::Other(format!(
            "the benchmark failed{}:\n{}",
            if native { " (native flags)" } else { "" },
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).to_string())
}

/// The per-function table: ours, nalgebra, CasADi's C, their ratios, and
/// the targets each ratio misses (prefixed with `flags` in the list).
fn timing_table(
    md: &mut String,
    misses: &mut Vec<String>,
    results: &str,
    prepare: &str,
    casadi: &str,
    flags: &str,
) {
    let _ = writeln!(
        *md,
        "| model | function | ours ns | nalgebra ns | CasADi C ns | ours/CasADi | ours/nalgebra | our ops | CasADi instr. (arith.) |"
    );
    let _ = writeln!(*md, "|---|---|---|---|---|---|---|---|---|");
    for line in results.lines() {
        let (Some(m), Some(f)) = (field(line, "model"), field(line, "function")) else {
            continue;
        };
        let ours: f64 = field(line, "ours_ns")
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN);
        let nal: Option<f64> = field(line, "nalgebra_ns").and_then(|v| v.parse().ok());
        let cas: f64 = field(line, "casadi_ns")
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN);
        let ops = prepare
            .lines()
            .find(|l| field(l, "model") == Some(m))
            .and_then(|l| field(l, f))
            .unwrap_or("?");
        let ci = casadi
            .lines()
            .find(|l| l.starts_with(&format!("{m} {f} ")))
            .map(|l| {
                let p: Vec<&str> = l.split_whitespace().collect();
                format!("{} ({})", p[2], p[3])
            })
            .unwrap_or_default();
        // Medians of per-round ratios (interleaved rounds), not ratios of medians.
        let rc: f64 = field(line, "ours_over_casadi")
            .and_then(|v| v.parse().ok())
            .unwrap_or(ours / cas);
        let rn: Option<f64> = field(line, "ours_over_nalgebra").and_then(|v| v.parse().ok());
        let _ = writeln!(
            *md,
            "| {m} | {f} | {ours:.1} | {} | {cas:.1} | {rc:.2} | {} | {ops} | {ci} |",
            nal.map_or("—".into(), |v| format!("{v:.1}")),
            rn.map_or("—".into(), |v| format!("{v:.3}"))
        );
        if f == "riccati_jacobian_s_times" && rc > 0.6 {
            misses.push(format!(
                "{flags}{m} riccati_jacobian_s_times: ours/CasADi jtimes = {rc:.2} > 0.6"
            ));
        }
        if f == "riccati_rhs" {
            if rc > 0.6 {
                misses.push(format!(
                    "{flags}{m} riccati_rhs: ours/CasADi = {rc:.2} > 0.6"
                ));
            }
            let target_n = match m {
                "cylindrical" => Some(0.1),
                _ if m.starts_with("nlink") => Some(0.3),
                _ => None,
            };
            if let (Some(r), Some(t)) = (rn, target_n) {
                if r > t {
                    misses.push(format!(
                        "{flags}{m} riccati_rhs: ours/nalgebra = {r:.3} > {t}"
                    ));
                }
            }
        }
    }
}

/// What the implicit integrators call, `riccati_jacobian_s_times`, against
/// the dense ∂Ṡ/∂s CasADi's `jacobian` forms (the function the product
/// replaces), from the same interleaved rounds as its row above.
fn times_table(md: &mut String, misses: &mut Vec<String>, results: &str, flags: &str) {
    let rows: Vec<&str> = results
        .lines()
        .filter(|l| field(l, "times_function").is_some())
        .collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        *md,
        "
The implicit integrators' product (∂Ṡ/∂s)·v, `riccati_jacobian_s_times`, against the \
         dense ∂Ṡ/∂s of CasADi's `jacobian` that it replaces (the row above compares it with \
         CasADi's own product, `jtimes`), the same interleaved rounds:\n\n\
         | model | ours ns | CasADi jacobian ns | ours/CasADi jacobian |\n|---|---|---|---|"
    );
    for l in rows {
        let num = |k: &str| field(l, k).unwrap_or("?");
        let m = num("model");
        let ratio: f64 = num("ours_over_casadi_jacobian").parse().unwrap_or(f64::NAN);
        if ratio.is_nan() || ratio > 0.6 {
            misses.push(format!(
                "{flags}{m} riccati_jacobian_s_times: ours/CasADi jacobian = {ratio:.2} > 0.6"
            ));
        }
        let _ = writeln!(
            *md,
            "| {m} | {} | {} | {ratio:.2} |",
            num("ours_ns"),
            num("casadi_jacobian_ns")
        );
    }
}

/// Our C rendering (`generate --lang c`) against CasADi's C, both compiled
/// by the bench crate's `cc` with the same flags, with the largest relative
/// difference of our C's result from the Rust module's.
fn c_table(md: &mut String, misses: &mut Vec<String>, results: &str) {
    let rows: Vec<&str> = results
        .lines()
        .filter(|l| field(l, "c_function").is_some())
        .collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        *md,
        "\nOur C rendering (`cargo xtask generate --lang c`) against CasADi's C, the same compiler and flags, interleaved rounds:\n\n\
         | model | function | our C ns | CasADi C ns | our C/CasADi | C vs Rust (rel.) |\n|---|---|---|---|---|---|"
    );
    for l in rows {
        let num = |k: &str| field(l, k).unwrap_or("?");
        if num("c_vs_rust_rel_diff")
            .parse::<f64>()
            .is_ok_and(|d| d > 1e-12)
        {
            misses.push(format!(
                "{} {}: our C differs from the Rust module by {}",
                num("model"),
                num("c_function"),
                num("c_vs_rust_rel_diff")
            ));
        }
        let ratio: f64 = num("ours_c_over_casadi").parse().unwrap_or(f64::NAN);
        let _ = writeln!(
            *md,
            "| {} | {} | {} | {} | {ratio:.2} | {} |",
            num("model"),
            num("c_function"),
            num("ours_c_ns"),
            num("casadi_ns"),
            num("c_vs_rust_rel_diff")
        );
    }
}

/// The generated functions against Pinocchio's algorithms on the same
/// state, interleaved in one run, with the largest relative difference of
/// the results (a comparison only counts when they agree).
fn pinocchio_table(md: &mut String, misses: &mut Vec<String>, results: &str, status: &str) {
    let rows: Vec<&str> = results
        .lines()
        .filter(|l| field(l, "pinocchio_function").is_some())
        .collect();
    let with_joint_terms: Vec<&str> = status
        .lines()
        .find_map(|l| l.strip_prefix("joint_terms: "))
        .map_or(Vec::new(), |t| {
            t.split(',').filter(|n| !n.is_empty()).collect()
        });
    if rows.is_empty() {
        let why = status
            .strip_prefix("skipped: ")
            .unwrap_or("Pinocchio was not found");
        let _ = writeln!(*md, "\nAgainst Pinocchio: skipped in this run ({why}).");
        return;
    }
    let _ = writeln!(
        *md,
        "\nAgainst Pinocchio (the `pin` wheel's headers, its algorithms instantiated in \
         `bench/pinocchio/harness.cpp` at `-O3`, interleaved rounds). As a user's loop calls \
         them: the state changes from call to call (64 states cycled through, q in [−π, π], q̇ in \
         [−1, 1]), each side is called through a function pointer (no inlining into the timing \
         loop) and its output is consumed. `ns` and `ours/Pinocchio` are at those varying \
         states; `fixed state` is the ratio when every call is at one state, as this table was \
         measured before (a fixed state lets every data-dependent branch, the trigonometric \
         functions' among them, be predicted perfectly, which helps the two sides unequally). \
         `aba` runs in Pinocchio's default LOCAL convention and in its WORLD convention.\n\n\
         | model | ours / Pinocchio | ours ns | Pinocchio ns | ours/Pinocchio | fixed state | max rel. difference |\n|---|---|---|---|---|---|---|"
    );
    for &l in &rows {
        let num = |k: &str| field(l, k).unwrap_or("?");
        let ratio: f64 = num("ours_over_pinocchio").parse().unwrap_or(f64::NAN);
        let (model, function) = (num("model"), num("pinocchio_function"));
        // C, the dynamics and Ṡ of an arm with joint damping or friction
        // hold terms Pinocchio's algorithms leave out
        let rigid_only = !function.starts_with("mass_matrix") && !function.starts_with("gravity");
        let joint_terms = rigid_only && with_joint_terms.contains(&model);
        if !joint_terms && num("max_rel_diff").parse::<f64>().is_ok_and(|d| d > 1e-9) {
            misses.push(format!(
                "{model} {function}: the results differ by {} (relative)",
                num("max_rel_diff")
            ));
        }
        // the performance issue's targets against Pinocchio
        let target = match (model, function.split(' ').next()) {
            (_, Some("riccati_rhs")) => Some(0.5),
            ("panda", Some("mass_matrix")) => Some(0.5),
            _ => None,
        };
        if let Some(t) = target.filter(|&t| ratio > t) {
            misses.push(format!(
                "{model} {function}: ours/Pinocchio = {ratio:.2} > {t}"
            ));
        }
        let fixed: f64 = num("fixed_state_ratio").parse().unwrap_or(f64::NAN);
        let _ = writeln!(
            *md,
            "| {} | {} | {} | {} | {ratio:.2} | {fixed:.2} | {}{} |",
            num("model"),
            num("pinocchio_function"),
            num("ours_ns"),
            num("pinocchio_ns"),
            num("max_rel_diff"),
            if joint_terms {
                " (ours has the joint damping/friction, Pinocchio's algorithm not)"
            } else {
                ""
            }
        );
    }
    reconciliation(md, &rows);
}

/// An independent C++ harness's Panda figures (ours/Pinocchio, two runs),
/// by the function of the table: the generated Rust linked as a static
/// library, rustc and g++ at `-O3` with the baseline flags, both sides
/// called from one loop on random states, the median of 31 interleaved
/// rounds of ≈ 3 ms batches.
const HARNESS_PANDA: [(&str, [f64; 2]); 4] = [
    ("mass_matrix / crba", [0.55, 0.62]),
    ("coriolis_matrix / computeCoriolisMatrix", [0.41, 0.56]),
    ("dynamics / aba", [0.52, 0.66]),
    (
        "riccati_rhs / Eigen on crba + computeCoriolisMatrix",
        [0.41, 0.48],
    ),
];

/// This run's Panda ratios beside the independent harness's, and what
/// the table measured before it called both sides alike.
fn reconciliation(md: &mut String, rows: &[&str]) {
    let panda: Vec<(&str, &str)> = rows
        .iter()
        .filter(|l| field(l, "model") == Some("panda"))
        .filter_map(|l| {
            Some((
                field(l, "pinocchio_function")?,
                field(l, "ours_over_pinocchio")?,
            ))
        })
        .collect();
    if panda.is_empty() {
        return;
    }
    let _ = writeln!(
        *md,
        "\nThe Panda rows against an independent measurement: a separate C++ harness (the \
         generated Rust linked as a static library, rustc and g++ at `-O3` with the baseline \
         flags, both sides called from one loop on random states, the median of 31 interleaved \
         rounds of ≈ 3 ms batches), two runs. This table had once given 0.38, 0.20, 0.25 and \
         0.41 for these four: it called our function inlined into its own timing loop and at \
         one fixed state, and Pinocchio's through the FFI. Calling both through a function \
         pointer at varying states, outputs consumed, is what a user's loop sees and what the \
         rows above measure; the two harness runs show how far one measurement of the same \
         code moves from run to run on this virtual machine.\n\n\
         | ours / Pinocchio | this run | the harness, two runs |\n|---|---|---|"
    );
    for (function, [a, b]) in HARNESS_PANDA {
        let here = panda
            .iter()
            .find(|(f, _)| *f == function)
            .and_then(|(_, r)| r.parse::<f64>().ok())
            .map_or("–".to_string(), |r| format!("{r:.2}"));
        let _ = writeln!(*md, "| {function} | {here} | {a:.2}, {b:.2} |");
    }
}

/// Generation time, file size and compile time of each module, and the
/// generator's peak memory.
fn generation_table(md: &mut String, misses: &mut Vec<String>, prepare: &str) {
    let _ = writeln!(
        *md,
        "\n| model | DOF | generation | file size | release compile of the module |"
    );
    let _ = writeln!(*md, "|---|---|---|---|---|");
    for l in prepare.lines().filter(|l| field(l, "model").is_some()) {
        let gen: f64 = field(l, "generation_seconds")
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN);
        let comp: f64 = field(l, "compile_seconds")
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN);
        let bytes: f64 = field(l, "file_bytes")
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN);
        let m = field(l, "model").unwrap_or("?");
        let ops =
            field(l, "riccati_rhs").map_or(String::new(), |o| format!(" (riccati_rhs {o} ops)"));
        let _ = writeln!(
            *md,
            "| {m}{ops} | {} | {gen:.3} s | {:.0} KiB | {comp:.2} s |",
            field(l, "dof").unwrap_or("?"),
            bytes / 1024.0
        );
        scale_targets(misses, m, gen, comp, field(l, "riccati_rhs"));
        if m == "nlink7" {
            if gen > 5.0 {
                misses.push(format!("nlink7 generation {gen:.2} s > 5 s"));
            }
            if comp > 30.0 {
                misses.push(format!("nlink7 release compile {comp:.1} s > 30 s"));
            }
        }
    }
    if let Some(p) = prepare
        .lines()
        .find_map(|l| field(l, "generator_peak_memory_kib"))
    {
        let _ = writeln!(
            *md,
            "\nGenerator peak memory (all models, one process): {p} KiB."
        );
        if p.parse::<f64>().is_ok_and(|k| k > 1024.0 * 1024.0) {
            misses.push(format!("generator memory {p} KiB > 1 GiB"));
        }
    }
}

/// The scale targets of the performance issue on the generic chains:
/// `riccati_rhs` ≤ 12 k operations at 7 joints and ≤ 80 k at 14 (growth no
/// worse than n³ between them), a 14-joint module generated in ≤ 10 s and
/// compiled in ≤ 60 s at opt-level 3.
fn scale_targets(misses: &mut Vec<String>, m: &str, gen: f64, comp: f64, ops: Option<&str>) {
    let ops: Option<f64> = ops.and_then(|o| o.parse().ok());
    let limit = match m {
        "chain7" => Some(12_000.0),
        "chain14" => Some(80_000.0),
        _ => None,
    };
    if let (Some(o), Some(l)) = (ops, limit) {
        if o > l {
            misses.push(format!("{m} riccati_rhs: {o} ops > {l}"));
        }
    }
    if m == "chain14" {
        if gen > 10.0 {
            misses.push(format!("chain14 generation {gen:.1} s > 10 s"));
        }
        if comp > 60.0 {
            misses.push(format!("chain14 release compile {comp:.0} s > 60 s"));
        }
    }
}

/// The tracker's cost per control tick (`riccati-runtime`'s `tick_bench`,
/// over the shipped arms or, built in the user workspace, the user's arm),
/// run pinned to one core at real-time priority when this machine allows.
fn tick_table(md: &mut String, user: Option<&UserArm>) -> Result<(), TaskError> {
    let bin = match user {
        None => release_target("riccati-runtime", "--example", "tick_bench")?,
        Some(u) => {
            crate::userarm::build(
                &[(u.file.clone(), u.file.display().to_string())],
                &workspace_root().join(".user-arms/tick"),
                crate::userarm::Tool::Tick,
            )?
            .0
        }
    };
    let (mut command, how) = realtime_command(&bin);
    let load = fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "unknown".into());
    let tick = stdout_of(&mut command, "tick_bench")?;
    let _ = writeln!(
        *md,
        "\n## Cost per control tick (`riccati_runtime::Tracker::step`)\n\n\
         Default options but the warm start, which is shown both ways: `previous` (each tick's \
         Newton iteration starts from the last solution, the tracker's only start before \
         `WarmStart::Extrapolated`) and `extrapolated` (the default, from the parabola through \
         the last three solutions), the two trackers ticking in turn so that the machine's \
         changes of speed reach both alike. The state moves along a smooth path (dt = 1 ms); \
         after 500 warm-up ticks, 10 000 ticks are timed one by one back to back (median, p99, max in µs; \
         resting 10 ms after each 100 ms of work, which keeps a run at real-time priority under \
         the kernel's real-time throttling, 950 ms of every second, whose 50 ms stop would \
         otherwise be the max), then 2 000 more as a 1 kHz control loop runs them, each at the \
         start of its own 1 ms period after sleeping through the rest of the last (`1 kHz loop`: \
         what the sleep leaves of the caches and the clock shows here; this is a virtual \
         machine, and such numbers vary from run to run by tens of percent). Run {how}; \
         1-minute load average before the run: {load}. `bound` is the tick's stated \
         worst case, `Tracker::flop_bound` (the tracker's own arithmetic from its capped \
         iteration bounds, in kflop; the generated functions add their operation counts), \
         `degraded` the ticks that fell back to the last good gain, `Newton steps/tick` and \
         `one-step ticks` how much work the warm start left (from `Step::newton_steps`), \
         `chord steps/tick` the steps from the factorization kept from an earlier tick \
         (`Step::chord_steps`; arms of up to 3 joints in `discrete`), and \
         `riccati_rhs` the arm's generated function (best of 5 batches, ns).\n"
    );
    md.push_str(&tick);
    Ok(())
}

/// The tracker's commit when the tick-cost work began: the last before
/// the extrapolated warm start, whose tick the tick-cost issue measured
/// (Panda `discrete` 491 kflop and about 100 µs a tick on this machine
/// then). `baseline_table` times today's tick against it.
pub const BASELINE_COMMIT: &str = "dd283d30b28e875623ff662f7d37de2e72a40c04";

/// riccati-runtime's sources at [`BASELINE_COMMIT`] into
/// target/bench/baseline/riccati-runtime with a manifest of their own (the
/// package `riccati-runtime-baseline`, library `baseline`), which
/// `bench/tick-baseline` depends on; the reason when git cannot (no git, or
/// a clone without that commit).
pub fn extract_baseline() -> Result<(), String> {
    let root = workspace_root();
    let dir = root.join("target/bench/baseline");
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let tar = dir.join("src.tar");
    let extracted = std::process::Command::new("git")
        .current_dir(&root)
        .args(["archive", "--output"])
        .arg(&tar)
        .args([BASELINE_COMMIT, "riccati-runtime/src"])
        .status()
        .is_ok_and(|s| s.success())
        && std::process::Command::new("tar")
            .current_dir(&dir)
            // -m: the files get the extraction's time, not the commit's, so
            // that cargo rebuilds a baseline built before from other sources
            .args(["-xmf", "src.tar"])
            .status()
            .is_ok_and(|s| s.success());
    if !extracted {
        return Err(format!(
            "`git archive {BASELINE_COMMIT}` failed here (no git, or a clone without that commit)"
        ));
    }
    let manifest = dir.join("riccati-runtime/Cargo.toml");
    fs::write(
        &manifest,
        "[package]\nname = \"riccati-runtime-baseline\"\nversion = \"0.1.0\"\nedition = \"2021\"\npublish = false\n\n[lib]\nname = \"baseline\"\n\n[features]\nflops = []\n",
    )
    .map_err(|e| format!("{}: {e}", manifest.display()))
}

/// Today's tick against the baseline's in one run: riccati-runtime's
/// sources at [`BASELINE_COMMIT`] extracted from git into
/// target/bench/baseline (as the package `riccati-runtime-baseline`), and
/// `bench/tick-baseline` built over both and today's `generated`. Without
/// git or the commit (a shallow clone) the section says so instead.
fn baseline_table(md: &mut String) -> Result<(), TaskError> {
    let root = workspace_root();
    let _ = writeln!(
        *md,
        "\n## Today's tick against the baseline's, one run\n\n\
         The tracker as it was when the tick-cost work began (`riccati-runtime` at commit \
         `{}`, extracted from git by the bench) and today's, both over today's generated \
         modules with default options, ticking in turn on the same path with the timing of the \
         table above (`bench/tick-baseline`). `today / baseline` is the median of the per-tick \
         ratios; the gains are compared as the sentence before the table says. The ticks are also \
         timed in more back-to-back passes with fresh trackers: the medians' range over the \
         passes is how much the machine's speed moved during them, which the ratios cancel and \
         the absolute targets below the table do not.\n",
        &BASELINE_COMMIT[..10]
    );
    if let Err(why) = extract_baseline() {
        let _ = writeln!(*md, "Not run: {why}.\n");
        return Ok(());
    }
    crate::run_checked(
        crate::cargo_command()
            .args([
                "build",
                "--quiet",
                "--release",
                "--locked",
                "--manifest-path",
            ])
            .arg(root.join("bench/tick-baseline/Cargo.toml"))
            .env("CARGO_TARGET_DIR", root.join("target")),
        "building tick-baseline",
        "building tick-baseline failed".into(),
    )?;
    let (mut command, how) = realtime_command(&root.join("target/release/tick-baseline"));
    let table = stdout_of(&mut command, "tick-baseline")?;
    let _ = writeln!(*md, "Run {how}.\n");
    md.push_str(&table);
    Ok(())
}

/// Builds `name` (`kind`: `--bin` or `--example`) of `package` in release
/// and returns its path.
fn release_target(package: &str, kind: &str, name: &str) -> Result<PathBuf, TaskError> {
    crate::run_checked(
        crate::cargo_command().args(["build", "--quiet", "--release", "-p", package, kind, name]),
        &format!("building {name}"),
        format!("building {name} failed"),
    )?;
    let dir = if kind == "--example" {
        "target/release/examples"
    } else {
        "target/release"
    };
    Ok(workspace_root().join(dir).join(name))
}

/// The standard output of `command` (the program `name`), or its standard
/// error as the failure.
fn stdout_of(command: &mut std::process::Command, name: &str) -> Result<String, TaskError> {
    let out = command
        .output()
        .map_err(|e| TaskError::Other(format!("{name}: {e}")))?;
    if !out.status.success() {
        return Err(TaskError::Other(format!(
            "{name} failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).to_string())
}

/// The reproduction's `paper` and `flow` runs with the implicit solver's
/// (∂Ṡ/∂s)·v formed by `riccati_jacobian_s_times` and by the dense
/// `riccati_jacobian_s` times v, side by side (simulate's `product_bench`).
fn product_table(md: &mut String) -> Result<(), TaskError> {
    let bin = release_target("simulate", "--bin", "product_bench")?;
    let out = stdout_of(&mut std::process::Command::new(&bin), "product_bench")?;
    let _ = writeln!(
        *md,
        "\n## The reproduction's implicit runs: the product (∂Ṡ/∂s)·v\n\n\
         `cargo xtask reproduce`'s `paper` and `flow` runs (the cylindrical arm, the paper's x0 \
         and x_d, the implicit solver with the generated Jacobians) with the solver's \
         products (∂Ṡ/∂s)·v formed by `riccati_jacobian_s_times` (what the runs use) and by \
         the dense `riccati_jacobian_s` times v, in 31 interleaved rounds; median wall time of \
         one run, median of the per-round ratios. Where the two runs part shows what the \
         products' different rounding does (the escape time of `paper` is seeded by rounding).\n"
    );
    md.push_str(&out);
    Ok(())
}

/// `bin` pinned to the last core at real-time priority (`taskset`, `chrt -f
/// 50`) when both work here, else as it is; and how it is run, for the
/// report.
fn realtime_command(bin: &Path) -> (std::process::Command, String) {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let core = (cores - 1).to_string();
    let works = |program: &str, args: &[&str]| {
        std::process::Command::new(program)
            .args(args)
            .arg("true")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if works("taskset", &["-c", &core]) && works("chrt", &["-f", "50"]) {
        let mut c = std::process::Command::new("taskset");
        c.args(["-c", &core, "chrt", "-f", "50"]).arg(bin);
        (
            c,
            format!("pinned to core {core} at real-time priority (`taskset -c {core} chrt -f 50`)"),
        )
    } else if works("taskset", &["-c", &core]) {
        let mut c = std::process::Command::new("taskset");
        c.args(["-c", &core]).arg(bin);
        (
            c,
            format!(
                "pinned to core {core} (`taskset`) at normal priority: `chrt -f 50` is not permitted here"
            ),
        )
    } else {
        (
            std::process::Command::new(bin),
            "unpinned at normal priority: neither `taskset` nor `chrt` works here".into(),
        )
    }
}

/// The section of docs/benchmarks.md that the firmware test writes (its
/// table between the markers, carried over from `old`): the bench does not
/// run the emulator.
fn firmware_section(old: &str) -> String {
    const BEGIN: &str = "<!-- firmware-table: begin -->\n";
    const END: &str = "<!-- firmware-table: end -->";
    let table = old
        .find(BEGIN)
        .and_then(|a| old[a..].find(END).map(|b| &old[a + BEGIN.len()..a + b]))
        .unwrap_or("");
    format!(
        "\n## On a Cortex-M4F (`tests/tests/firmware.rs`)\n\n\
         The firmware of `firmware/` runs the tracker on QEMU's `mps2-an386` (a Cortex-M4F) with semihosting, its values equal to the host's bit for bit. \
         Each tick is timed by SysTick under `-icount shift=0` (one instruction per nanosecond of virtual time; the 25 MHz SysTick counts once per 40 instructions, calibrated against a loop of known length), so the counts are deterministic for a given compiler and checkout path. \
         The path enters because cargo hashes a path dependency outside the firmware's own workspace (riccati-runtime, no-std-check) by its absolute path into the symbol names, and the order those give LLVM changes its inlining: the f64 `discrete` firmware measured 168 712 bytes and 631 k instructions a tick at one path, 168 312 and 630 k at another. \
         The test therefore holds this table to within 1 % of each figure. \
         The rates are estimates from them, with the cycles per instruction (CPI) assumed: 1.5 on a Cortex-M4F at 168 MHz (flash wait states, loads, and the software double-precision routines' branches), 1.0 on a dual-issue Cortex-M7 at 480 MHz running from its tightly coupled memory; `max rate` is the rate the longest tick allows. \
         Written by the test with `UPDATE_DOCS=1`; `cargo xtask bench` carries it over.\n\n{BEGIN}{table}{END}\n"
    )
}
