//! Workspace tasks behind `cargo xtask`: `generate` writes (or, with
//! `--check`, compares) the generated controller modules.
//!
//! The one entry point for the checked-in code is [`generate_workspace`]; a
//! test calls it with `check = true`, so a plain `cargo test` fails when
//! `generated/` is stale.

use riccati_core::model::Scalar;
pub use riccati_core::Overrides;
use std::ffi::OsString;
use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use riccati_core::Module;

pub mod bench;
pub mod compare;
pub mod corpus;
pub mod urdf;
pub mod userarm;

/// Why a task failed, and the exit code it maps to.
#[derive(Debug)]
pub enum TaskError {
    /// The model text is invalid (`file:line:col: message` lines); exit 2.
    BadInput(String),
    /// `--check` found files that differ; exit 1.
    Stale(Vec<PathBuf>),
    /// I/O or usage problem; exit 1.
    Other(String),
}

impl TaskError {
    /// Process exit code.
    pub fn exit_code(&self) -> i32 {
        match self {
            TaskError::BadInput(_) => 2,
            TaskError::Stale(_) | TaskError::Other(_) => 1,
        }
    }
}

impl fmt::Display for TaskError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TaskError::BadInput(s) | TaskError::Other(s) => f.write_str(s),
            TaskError::Stale(files) => {
                writeln!(
                    f,
                    "generated code is stale; run `cargo xtask generate` and commit the result:"
                )?;
                for p in files {
                    writeln!(f, "  {}", p.display())?;
                }
                Ok(())
            }
        }
    }
}

/// The workspace root (the parent of the xtask crate).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

/// One generated module and what it took.
pub struct Generated {
    /// The module.
    pub module: Module,
    /// The file text.
    pub text: String,
    /// Where it goes.
    pub path: PathBuf,
    /// Generation time of its file divided by the file's arms, in seconds
    /// (the arms of one file are generated together).
    pub mean_seconds: f64,
}

impl Generated {
    /// A generated file that is not a model's module (the registry, the
    /// function view, the API docs).
    pub fn file(path: PathBuf, text: String) -> Generated {
        Generated {
            module: Module::empty(),
            text,
            path,
            mean_seconds: 0.0,
        }
    }

    /// The per-model summary line(s) printed by `generate`.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{}: {} Riccati entries, generated in {:.1} ms -> {}\n",
            self.module.name,
            self.module.riccati_len,
            self.mean_seconds * 1e3,
            self.path.display()
        );
        for (name, ops) in &self.module.stats {
            s.push_str(&format!("    {name:<20} {ops}\n"));
        }
        s
    }
}

/// Writes `text` to `path` atomically (a temporary file in the same
/// directory, see [`stage`], then a rename).
pub fn write_atomic(path: &Path, text: &str) -> Result<(), TaskError> {
    let tmp = stage(path, text).map_err(TaskError::Other)?;
    fs::rename(&tmp, path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        TaskError::Other(format!("{}: {e}", path.display()))
    })
}

/// Generates every arm of one source file in memory. `label` is the path
/// written in error messages and in the generated files' header.
pub fn generate_source(
    source: &Path,
    label: &str,
    out_dir: &Path,
) -> Result<Vec<Generated>, TaskError> {
    generate_source_with(source, label, out_dir, Overrides::default())
}

/// [`generate_source`] with `over` overriding the blocks' `math:` and
/// `scalar:` fields.
pub fn generate_source_with(
    source: &Path,
    label: &str,
    out_dir: &Path,
    over: Overrides,
) -> Result<Vec<Generated>, TaskError> {
    let text = read_text(source, label)?;
    let start = Instant::now();
    let modules = riccati_core::generate_from_file_with(&text, over)
        .map_err(|e| TaskError::BadInput(e.render(label)))?;
    let mean_seconds = start.elapsed().as_secs_f64() / modules.len().max(1) as f64;
    Ok(modules
        .into_iter()
        .map(|module| {
            let text = module.to_file_text(label);
            let path = out_dir.join(format!("{}.rs", module.name));
            Generated {
                module,
                text,
                path,
                mean_seconds,
            }
        })
        .collect())
}

/// 1-based line and column (in bytes) just after `prefix`: where the byte
/// that follows it stands.
pub(crate) fn line_col_after(prefix: &[u8]) -> (usize, usize) {
    let line = prefix.iter().filter(|&&b| b == b'\n').count() + 1;
    let col = prefix.iter().rev().take_while(|&&b| b != b'\n').count() + 1;
    (line, col)
}

/// Largest input file read (an arm file or a URDF is kilobytes to a few
/// megabytes; `/dev/zero` would otherwise be read until memory runs out).
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// The bytes of an input file, or bad input: it cannot be read (missing, a
/// directory) or it is larger than [`MAX_INPUT_BYTES`].
pub fn read_bounded(path: &Path, label: &str) -> Result<Vec<u8>, TaskError> {
    use std::io::Read as _;
    let f = fs::File::open(path)
        .map_err(|e| TaskError::BadInput(format!("{label}: cannot read: {e}")))?;
    let mut bytes = Vec::new();
    f.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| TaskError::BadInput(format!("{label}: cannot read: {e}")))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(TaskError::BadInput(format!(
            "{label}: larger than {} MiB; an input file of this tool is far smaller",
            MAX_INPUT_BYTES >> 20
        )));
    }
    Ok(bytes)
}

/// A model file as text: a file that is not UTF-8 is bad input, located at
/// its first invalid byte.
pub fn read_text(path: &Path, label: &str) -> Result<String, TaskError> {
    let bytes = read_bounded(path, label)?;
    String::from_utf8(bytes).map_err(|e| {
        let (line, col) = line_col_after(&e.as_bytes()[..e.utf8_error().valid_up_to()]);
        TaskError::BadInput(format!(
            "{label}:{line}:{col}: the file is not UTF-8 text (invalid byte 0x{:02x}); save it as UTF-8",
            e.as_bytes()[e.utf8_error().valid_up_to()]
        ))
    })
}

/// Writes, or with `check` compares, a set of generated files. Nothing is
/// written unless every input was valid (the caller generated all first).
pub fn commit(all: &[Generated], check: bool) -> Result<(), TaskError> {
    if check {
        let stale: Vec<PathBuf> = all
            .iter()
            .filter(|g| fs::read_to_string(&g.path).ok().as_deref() != Some(g.text.as_str()))
            .map(|g| g.path.clone())
            .collect();
        if !stale.is_empty() {
            return Err(TaskError::Stale(stale));
        }
        return Ok(());
    }
    // All or nothing: stage every changed file as a temporary beside its
    // target (checking that the target can be replaced), and rename them
    // only when every one is staged.
    let changed: Vec<&Generated> = all
        .iter()
        .filter(|g| fs::read_to_string(&g.path).ok().as_deref() != Some(g.text.as_str()))
        .collect();
    let mut staged: Vec<(PathBuf, &Path)> = Vec::new();
    let unstage = |staged: &[(PathBuf, &Path)]| {
        for (tmp, _) in staged {
            let _ = fs::remove_file(tmp);
        }
    };
    for g in &changed {
        if g.path.is_dir() {
            unstage(&staged);
            return Err(TaskError::Other(format!(
                "{} is a directory; nothing was written",
                g.path.display()
            )));
        }
        match stage(&g.path, &g.text) {
            Ok(tmp) => staged.push((tmp, &g.path)),
            Err(e) => {
                unstage(&staged);
                return Err(TaskError::Other(format!("{e}; nothing was written")));
            }
        }
    }
    for (k, (tmp, path)) in staged.iter().enumerate() {
        if let Err(e) = fs::rename(tmp, path) {
            unstage(&staged[k..]);
            return Err(TaskError::Other(format!("{}: {e}", path.display())));
        }
    }
    Ok(())
}

/// Writes `text` to a fresh temporary file beside `path` (creating the
/// directory) and returns its path. The name is unique per process *and*
/// call: threads of one process (parallel tests) writing the same file must
/// not share a temporary file.
fn stage(path: &Path, text: &str) -> Result<PathBuf, String> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    static SEQ: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let seq = SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.tmp{}.{seq}", std::process::id()));
    fs::write(&tmp, text).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        format!("{}: {e}", tmp.display())
    })?;
    Ok(tmp)
}

/// The model files of `arm-models/src` (every `.rs` but `lib.rs`), sorted.
pub fn model_files(root: &Path) -> Result<Vec<PathBuf>, TaskError> {
    let dir = root.join("arm-models/src");
    let mut files: Vec<PathBuf> = fs::read_dir(&dir)
        .map_err(|e| TaskError::Other(format!("{}: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|x| x == "rs") && p.file_name().is_some_and(|n| n != "lib.rs")
        })
        .collect();
    files.sort();
    Ok(files)
}

/// `cargo xtask generate [--check]`: every model of arm-models into
/// generated/src. Returns the generated modules (for the summary).
pub fn generate_workspace(check: bool) -> Result<Vec<Generated>, TaskError> {
    let root = workspace_root();
    let out_dir = root.join("generated/src");
    let mut all = Vec::new();
    let mut bad = Vec::new();
    for file in model_files(&root)? {
        let label = file
            .strip_prefix(&root)
            .unwrap_or(&file)
            .display()
            .to_string();
        match generate_source(&file, &label, &out_dir) {
            Ok(g) => all.extend(g),
            Err(TaskError::BadInput(s)) => bad.push(s),
            Err(e) => return Err(e),
        }
    }
    if !bad.is_empty() {
        return Err(TaskError::BadInput(bad.join("\n")));
    }
    all.push(registry(&all, &out_dir));
    all.push(Generated::file(
        out_dir.join("function.rs"),
        riccati_core::emit::functions::view_source(),
    ));
    all.push(api_docs(&root)?);
    // The `math: libm` modules of the crate that CI builds as `#![no_std]`
    // (and for a Cortex-M4F): f64 in src/, f32 in src/single/.
    // (and the Panda in f32 only, behind the crate's `panda` feature)
    for (arm, both) in [("cylindrical", true), ("planar2", true), ("panda", false)] {
        let label = format!("arm-models/src/{arm}.rs");
        let scalars = [
            (Scalar::F64, "no-std-check/src"),
            (Scalar::F32, "no-std-check/src/single"),
        ];
        for (scalar, dir) in scalars.into_iter().skip(usize::from(!both)) {
            all.extend(generate_source_with(
                &root.join(&label),
                &label,
                &root.join(dir),
                Overrides {
                    libm: Some(true),
                    scalar: Some(scalar),
                },
            )?);
        }
    }
    let lib = fs::read_to_string(out_dir.join("lib.rs")).unwrap_or_default();
    let missing: Vec<&str> = all
        .iter()
        .map(|g| g.module.name.as_str())
        .filter(|n| !n.is_empty() && !lib.contains(&format!("pub mod {n};")))
        .collect();
    // refused before anything is written: a module the crate does not
    // declare would be a file nothing compiles
    if !missing.is_empty() {
        return Err(TaskError::Other(format!(
            "generated/src/lib.rs does not declare {}; add `#[rustfmt::skip] pub mod NAME;` for each",
            missing.join(", ")
        )));
    }
    commit(&all, check)?;
    Ok(all)
}

/// docs/generated-api.md with its signature block written from the list of
/// generated functions.
fn api_docs(root: &Path) -> Result<Generated, TaskError> {
    let path = root.join("docs/generated-api.md");
    let text = fs::read_to_string(&path)
        .map_err(|e| TaskError::Other(format!("{}: {e}", path.display())))?;
    let (begin, end) = ("<!-- functions: begin -->\n", "<!-- functions: end -->");
    let (Some(a), Some(b)) = (text.find(begin), text.find(end)) else {
        return Err(TaskError::Other(format!(
            "{}: the markers `{}` and `{end}` are missing",
            path.display(),
            begin.trim_end()
        )));
    };
    let text = format!(
        "{}{}{}",
        &text[..a + begin.len()],
        riccati_core::emit::functions::signatures_markdown(),
        &text[b..]
    );
    Ok(Generated::file(path, text))
}

/// `generated/src/registry.rs`: an `Arm` implementation for every module.
pub(crate) fn registry(all: &[Generated], out_dir: &Path) -> Generated {
    let mut text = String::from(
        "// @generated by `cargo xtask generate` from the modules of arm-models/src. Do not edit by hand.\n\
         //! An [`Arm`](crate::arm::Arm) implementation for every generated module, and the list of them.\n\n",
    );
    let mut entries = String::new();
    for g in all {
        let m = &g.module.name;
        let ty = camel_case(m);
        let jac = g.module.jacobians;
        text.push_str(&format!("crate::impl_arm!({ty}, {m}, {jac});\n"));
        entries.push_str(&format!(
            "    crate::arm::ArmInfo {{\n        name: \"{m}\",\n        dof: crate::{m}::DOF,\n        eval_default: |f, i| <{ty} as crate::arm::Arm>::eval(&Default::default(), f, i),\n        weights_default: || {{\n            let p = crate::{m}::Params::default();\n            crate::arm::default_weights(&p.q_weight, &p.r_weight)\n        }},\n        weight_matrices: || {{\n            let (q, r) = crate::{m}::weight_matrices(&Default::default());\n            (crate::arm::flatten(&q), crate::arm::flatten(&r))\n        }},\n        jacobians: {jac},\n    }},\n"
        ));
    }
    text.push_str(&format!(
        "\n/// Every generated arm, in model-file order.\npub const ARMS: &[crate::arm::ArmInfo] = &[\n{entries}];\n"
    ));
    let list: Vec<String> = all
        .iter()
        .map(|g| format!("{} = {}", camel_case(&g.module.name), g.module.name))
        .collect();
    text.push_str(&format!(
        "\n/// `$m!(Type = module, ..)` over every generated arm: the tools that handle\n/// any arm build their per-arm code from this list.\n#[macro_export]\nmacro_rules! for_each_arm {{\n    ($m:ident) => {{\n        $m!({});\n    }};\n}}\n",
        list.join(", ")
    ));
    Generated::file(out_dir.join("registry.rs"), text)
}

/// `planar2` → `Planar2`, `my_arm` → `MyArm`.
fn camel_case(name: &str) -> String {
    name.split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            c.next()
                .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect()
}

/// `cargo xtask generate --model FILE --out DIR [--check]`.
pub fn generate_model_file(
    model: &Path,
    out: &Path,
    check: bool,
    over: Overrides,
) -> Result<Vec<Generated>, TaskError> {
    let label = model.display().to_string();
    let all = generate_source_with(model, &label, out, over)?;
    commit(&all, check)?;
    Ok(all)
}

/// `cargo xtask generate --lang c --model FILE --out DIR`: `NAME.h` and
/// `NAME.c` for every arm of the file (C99, see `riccati_core::emit::c`),
/// all or nothing.
pub fn generate_c_file(model: &Path, out: &Path, check: bool) -> Result<Vec<Generated>, TaskError> {
    let label = model.display().to_string();
    let text = read_text(model, &label)?;
    let models =
        riccati_core::models_from_file(&text).map_err(|e| TaskError::BadInput(e.render(&label)))?;
    let mut all = Vec::new();
    let mut bad = Vec::new();
    for mut m in models {
        let name = m.name.clone();
        match riccati_core::generate_c(&mut m, &label) {
            Ok((h, c)) => {
                all.push(Generated::file(out.join(format!("{name}.h")), h));
                all.push(Generated::file(out.join(format!("{name}.c")), c));
            }
            Err(e) => bad.push(e.render(&label)),
        }
    }
    if !bad.is_empty() {
        return Err(TaskError::BadInput(bad.join("\n")));
    }
    commit(&all, check)?;
    Ok(all)
}

/// `cargo` (the one running this task, when known) in the workspace root.
pub fn cargo_command() -> std::process::Command {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = std::process::Command::new(cargo);
    cmd.current_dir(workspace_root());
    cmd
}

/// Runs `cmd` to completion: `Err("{what}: {io error}")` when it cannot
/// start, `Err(failed)` when it exits unsuccessfully.
pub fn run_checked(
    cmd: &mut std::process::Command,
    what: &str,
    failed: String,
) -> Result<(), TaskError> {
    let status = cmd
        .status()
        .map_err(|e| TaskError::Other(format!("{what}: {e}")))?;
    if status.success() {
        Ok(())
    } else {
        Err(TaskError::Other(failed))
    }
}

/// What `tests/tests/firmware.rs` needs beside Rust: the Cortex-M4F target
/// (`rustup target add thumbv7em-none-eabihf`) and QEMU (Debian's
/// `qemu-system-arm`), each installed when missing.
fn firmware_tools() -> Result<(), TaskError> {
    const TARGET: &str = "thumbv7em-none-eabihf";
    let installed = std::process::Command::new("rustup")
        .args(["target", "list", "--installed"])
        .output()
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .any(|l| l.trim() == TARGET)
        })
        .unwrap_or(false);
    if !installed {
        run_checked(
            std::process::Command::new("rustup").args(["target", "add", TARGET]),
            "running `rustup target add`",
            format!("`rustup target add {TARGET}` failed: the firmware test needs it"),
        )?;
    }
    let has_qemu = std::process::Command::new("qemu-system-arm")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_qemu {
        eprintln!("installing qemu-system-arm (Debian) for the firmware test");
        let apt = |args: &[&str]| {
            std::process::Command::new("apt-get")
                .args(args)
                .stdout(std::process::Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        };
        let ok = apt(&["install", "-y", "-q", "qemu-system-arm"])
            || (apt(&["update", "-q"]) && apt(&["install", "-y", "-q", "qemu-system-arm"]));
        if !ok {
            return Err(TaskError::Other(
                "qemu-system-arm is missing and `apt-get install qemu-system-arm` failed: the firmware test runs the tracker under it".into(),
            ));
        }
    }
    Ok(())
}

/// `cargo xtask test`: the whole test suite (the README's test command).
/// Runs `cargo test --workspace`; later stages (CasADi verification) are
/// added here so CI and users run exactly one command.
pub fn run_tests() -> Result<(), TaskError> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    firmware_tools()?;
    run_checked(
        crate::cargo_command().args(["test", "--workspace", "--all-targets"]),
        &format!("running `{cargo} test`"),
        "`cargo test --workspace --all-targets` failed".to_string(),
    )?;
    run_checked(
        crate::cargo_command().args(["test", "--workspace", "--doc"]),
        &format!("running `{cargo} test --doc`"),
        "`cargo test --workspace --doc` failed".to_string(),
    )?;
    // the tracker's operation counts (deterministic, behind a feature)
    run_checked(
        crate::cargo_command().args([
            "test",
            "-p",
            "riccati-runtime",
            "--features",
            "flops",
            "--lib",
            "--test",
            "flops",
            "--",
            // the counter is one global: no other test may count meanwhile
            "--test-threads=1",
        ]),
        &format!("running `{cargo} test -p riccati-runtime --features flops`"),
        "`cargo test -p riccati-runtime --features flops` failed".to_string(),
    )?;
    verify(None, None)?;
    // a user's own arm file and its URDF (the route of `cargo xtask verify
    // --model my_arm.rs --urdf my_arm.urdf`): CasADi and Pinocchio against
    // the module generated from the file
    verify(
        Some("arm-models/src/tilted2.rs"),
        Some(Path::new("arm-models/urdf/tilted2.urdf")),
    )?;
    // the real robots' URDFs (arm-models/urdf/corpus) against Pinocchio
    corpus::corpus(None)?;
    // a user's own arm file through the simulator (the route of `cargo
    // xtask simulate --model my_arm.rs`): a shipped arm's file taken as a
    // user's must give the shipped arm's numbers
    // (the shipped arm in the dev profile, whose dependencies the tests
    // built, rather than `simulate`'s release build: a release build of
    // them all would add minutes to the test command)
    let run = |model: &str, dir: &str| -> Result<String, TaskError> {
        let out = workspace_root().join("target").join(dir);
        let args: Vec<String> = vec![
            "--model".into(),
            model.into(),
            "--rate".into(),
            "500".into(),
            "--t-end".into(),
            "1".into(),
            "--out".into(),
            out.display().to_string(),
        ];
        if is_model_file(model) {
            simulate(&args)?;
        } else {
            cargo_run_profile("simulate", &args, false)?;
        }
        let path = out.join("metrics.json");
        let text = fs::read_to_string(&path)
            .map_err(|e| TaskError::Other(format!("{}: {e}", path.display())))?;
        // everything but the wall time
        Ok(text
            .split(", ")
            .filter(|f| !f.starts_with("\"wall_seconds\""))
            .collect::<Vec<_>>()
            .join(", "))
    };
    let as_file = run("arm-models/src/tilted2.rs", "simulate-user")?;
    let shipped = run("tilted2", "simulate-shipped")?;
    if as_file != shipped {
        return Err(TaskError::Other(format!(
            "simulate --model arm-models/src/tilted2.rs differs from --model tilted2:\n{as_file}\n{shipped}"
        )));
    }
    Ok(())
}

/// The Python virtual environment of the CasADi scripts (`.venv` at the
/// workspace root), created and filled from `tests/casadi/requirements.txt`
/// when missing or when the requirements changed. Returns its interpreter.
pub fn ensure_venv() -> Result<PathBuf, TaskError> {
    let root = workspace_root();
    let venv = root.join(".venv");
    let python = venv.join("bin/python");
    let req_path = root.join("tests/casadi/requirements.txt");
    let req = fs::read_to_string(&req_path)
        .map_err(|e| TaskError::Other(format!("{}: {e}", req_path.display())))?;
    let stamp = venv.join(".derive-riccati-requirements");
    if python.exists() && fs::read_to_string(&stamp).ok().as_deref() == Some(req.as_str()) {
        return Ok(python);
    }
    let system_python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    eprintln!(
        "setting up {} with {system_python} ({})",
        venv.display(),
        req.lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let status = std::process::Command::new(&system_python)
        .args(["-m", "venv"])
        .arg(&venv)
        .status()
        .map_err(|e| {
            TaskError::Other(format!(
                "the CasADi verification needs Python 3 with the venv module: cannot run `{system_python}`: {e}"
            ))
        })?;
    if !status.success() {
        return Err(TaskError::Other(format!(
            "`{system_python} -m venv {}` failed: the CasADi verification needs Python 3 with venv (Debian: python3-venv)",
            venv.display()
        )));
    }
    let status = std::process::Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "-r",
        ])
        .arg(&req_path)
        .status()
        .map_err(|e| TaskError::Other(format!("running pip in {}: {e}", venv.display())))?;
    if !status.success() {
        return Err(TaskError::Other(format!(
            "installing {} into {} failed; the CasADi and Pinocchio checks cannot run without them",
            req_path.display(),
            venv.display()
        )));
    }
    fs::write(&stamp, &req).map_err(|e| TaskError::Other(format!("{}: {e}", stamp.display())))?;
    Ok(python)
}

/// Whether a `--model` argument names an arm file rather than an arm of
/// arm-models/src: it has a path separator or an `.rs` extension.
pub fn is_model_file(arg: &str) -> bool {
    arg.contains('/') || arg.contains('\\') || arg.ends_with(".rs")
}

/// `cargo xtask verify [--model NAME|FILE] [--urdf FILE]`: exports each
/// model as written and the generated functions' values at sample states
/// (`verify` crate), then has CasADi rebuild everything from the model text
/// and compare (`tests/casadi/verify.py`), and Pinocchio recompute M, C, G
/// and the inverse dynamics (`tests/pinocchio/check.py`). An arm file
/// (`--model FILE`) is generated and built in a workspace of its own
/// ([`userarm`]); `--urdf` adds the Pinocchio check against that URDF
/// (the arm file must be its import). Reports: `target/verify/` for the
/// shipped arms, `target/verify-user/` for a file.
pub fn verify(model: Option<&str>, urdf: Option<&Path>) -> Result<(), TaskError> {
    let root = workspace_root();
    if let Some(file) = model.filter(|m| is_model_file(m)) {
        let arm = PathBuf::from(file);
        if !arm.is_file() {
            return Err(TaskError::BadInput(format!(
                "--model {file}: no such file (a name without `/` or `.rs` is an arm of arm-models/src)"
            )));
        }
        if let Some(u) = urdf.filter(|u| !u.is_file()) {
            return Err(TaskError::BadInput(format!(
                "--urdf {}: no such file",
                u.display()
            )));
        }
        let out = root.join("target/verify-user");
        let (bin, modules) = userarm::build(
            &[(arm.clone(), file.to_string())],
            &root.join(".user-arms/verify"),
            userarm::Tool::Verify,
        )?;
        let mut pin = Vec::new();
        for g in &modules {
            pin.push(OsString::from("--arm"));
            pin.push(OsString::from(format!(
                "{}={}",
                g.module.name,
                arm.display()
            )));
            if let Some(u) = urdf {
                pin.push(OsString::from("--urdf"));
                pin.push(OsString::from(format!("{}={}", g.module.name, u.display())));
            }
        }
        let mut export = std::process::Command::new(bin);
        export
            .arg("export")
            .arg("--out")
            .arg(&out)
            .arg("--file")
            .arg(&arm);
        return check_exports(&mut export, &out, &pin, true);
    }
    if urdf.is_some() {
        return Err(TaskError::BadInput(
            "--urdf needs --model FILE (a shipped arm is checked against its own URDF in arm-models/urdf)".into(),
        ));
    }
    let out = root.join("target/verify");
    let mut cmd = crate::cargo_command();
    cmd.args([
        "run",
        "--quiet",
        "--package",
        "verify",
        "--bin",
        "verify",
        "--",
        "export",
        "--out",
    ])
    .arg(&out)
    .current_dir(&root);
    if let Some(m) = model {
        cmd.args(["--model", m]);
    }
    let mut pin = vec![
        OsString::from("--models"),
        root.join("arm-models/src").into_os_string(),
    ];
    if model.is_none_or(|m| m == "ur5") {
        // a payload set at run time (Params only) against Pinocchio with
        // the same mass attached to the URDF's flange (verify/src/bin/payload.rs)
        let payload = crate::cargo_command()
            .args([
                "run",
                "--quiet",
                "--package",
                "verify",
                "--bin",
                "payload",
                "--",
                "--out",
            ])
            .arg(out.join("payload"))
            .output()
            .map_err(|e| TaskError::Other(format!("running the payload exporter: {e}")))?;
        if !payload.status.success() {
            return Err(TaskError::Other(format!(
                "the payload export failed:\n{}",
                String::from_utf8_lossy(&payload.stderr)
            )));
        }
        for line in String::from_utf8_lossy(&payload.stdout).lines() {
            pin.push(OsString::from(line));
        }
    }
    check_exports(&mut cmd, &out, &pin, true)
}

/// Runs the exporter `export` (it prints the JSON files it wrote), then the
/// CasADi check (when `casadi`) and the Pinocchio check (with `pin_args`)
/// on its files; reports go to `out`.
pub(crate) fn check_exports(
    export: &mut std::process::Command,
    out: &Path,
    pin_args: &[OsString],
    casadi: bool,
) -> Result<(), TaskError> {
    let root = workspace_root();
    let python = ensure_venv()?;
    let export = export
        .output()
        .map_err(|e| TaskError::Other(format!("running the verify exporter: {e}")))?;
    if !export.status.success() {
        return Err(TaskError::Other(format!(
            "exporting samples failed:\n{}",
            String::from_utf8_lossy(&export.stderr)
        )));
    }
    let files: Vec<String> = String::from_utf8_lossy(&export.stdout)
        .lines()
        .map(str::to_string)
        .collect();
    let script_dir = root.join("tests/casadi");
    let Some(first) = files.first() else {
        return Err(TaskError::Other(
            "the verify export wrote no model files (nothing to check)".into(),
        ));
    };
    if casadi {
        run_checked(
            std::process::Command::new(&python)
                .arg(script_dir.join("test_verify.py"))
                .arg(first)
                .current_dir(&script_dir),
            "running test_verify.py",
            "the CasADi script's self-test failed".to_string(),
        )?;
        let checked = run_checked(
            std::process::Command::new(&python)
                .arg(script_dir.join("verify.py"))
                .arg("--report")
                .arg(out.join("report.md"))
                .args(&files)
                .current_dir(&script_dir),
            "running verify.py",
            format!(
                "CasADi verification failed; see {}",
                out.join("report.md").display()
            ),
        );
        // the outcome for other tools (the reproduction's report) to read
        let verdict = if checked.is_ok() { "agree" } else { "fail" };
        write_atomic(
            &out.join("summary.json"),
            &format!(
                "{{\"casadi\": \"{verdict}\", \"models\": {}, \"report\": \"report.md\"}}\n",
                files.len()
            ),
        )?;
        checked?;
    }
    let pin_dir = root.join("tests/pinocchio");
    run_checked(
        std::process::Command::new(&python)
            .arg(pin_dir.join("check.py"))
            .arg("--report")
            .arg(out.join("pinocchio.md"))
            .args(pin_args)
            .args(&files)
            .current_dir(&root),
        "running tests/pinocchio/check.py",
        format!(
            "Pinocchio verification failed; see {}",
            out.join("pinocchio.md").display()
        ),
    )?;
    Ok(())
}

fn cargo_run(bin: &str, args: &[String]) -> Result<(), TaskError> {
    cargo_run_profile(bin, args, true)
}

/// `cargo run` of a `simulate` binary, `--release` or in the dev profile.
fn cargo_run_profile(bin: &str, args: &[String], release: bool) -> Result<(), TaskError> {
    let status = crate::cargo_command()
        .args(["run", "--quiet"])
        .args(release.then_some("--release"))
        .args(["--package", "simulate", "--bin", bin, "--"])
        .args(args)
        .status()
        .map_err(|e| TaskError::Other(format!("running {bin}: {e}")))?;
    exit_status(bin, status)
}

/// A tool binary's exit: 0 is success, 2 bad arguments (it printed its
/// one-line reason), anything else a failure.
fn exit_status(bin: &str, status: std::process::ExitStatus) -> Result<(), TaskError> {
    match status.code() {
        Some(0) => Ok(()),
        Some(2) => Err(TaskError::BadInput(format!(
            "`{bin}`: invalid arguments (see above)"
        ))),
        _ => Err(TaskError::Other(format!("`{bin}` failed"))),
    }
}

/// `cargo xtask reproduce`: checks the generated code is fresh, runs the
/// hand-derived comparison and the CasADi verification, then the Section 5
/// simulation, which writes `target/reproduce/report.md`.
pub fn reproduce() -> Result<(), TaskError> {
    let root = workspace_root();
    generate_workspace(true)?;
    println!("generated code is fresh");
    let cmp = compare::compare_model("cylindrical", None)?;
    let [exact, rounding, mismatch] = cmp.counts();
    println!(
        "hand-derived comparison (target/compare/cylindrical.md): {} entries: {exact} exact, {rounding} rounding, {mismatch} MISMATCH",
        cmp.rows.len()
    );
    verify(None, None)?;
    let out = root.join("target/reproduce");
    cargo_run("reproduce", &["--out".into(), out.display().to_string()])
}

/// `cargo xtask sweep ARGS`: the robustness sweep (simulate's `sweep`).
pub fn sweep(args: &[String]) -> Result<(), TaskError> {
    cargo_run("sweep", args)
}

/// `cargo xtask simulate ARGS`: one run of any model and controller.
pub fn simulate(args: &[String]) -> Result<(), TaskError> {
    let file = args
        .windows(2)
        .find(|w| w[0] == "--model" && is_model_file(&w[1]))
        .map(|w| w[1].clone());
    let Some(file) = file else {
        return cargo_run("simulate", args);
    };
    // An arm file of the user's: generated and built in a workspace of its
    // own, then the same simulator runs with the arm's name.
    let arm = PathBuf::from(&file);
    if !arm.is_file() {
        return Err(TaskError::BadInput(format!(
            "--model {file}: no such file (a name without `/` or `.rs` is a shipped arm)"
        )));
    }
    let root = workspace_root();
    let (bin, modules) = userarm::build(
        &[(arm, file.clone())],
        &root.join(".user-arms/simulate"),
        userarm::Tool::Simulate,
    )?;
    let name = match modules.as_slice() {
        [one] => one.module.name.clone(),
        many => {
            return Err(TaskError::BadInput(format!(
                "{file} holds {} arms ({}); simulate takes a file with one",
                many.len(),
                many.iter()
                    .map(|g| g.module.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )))
        }
    };
    let args: Vec<String> = args
        .iter()
        .map(|a| if *a == file { name.clone() } else { a.clone() })
        .collect();
    let status = std::process::Command::new(&bin)
        .args(&args)
        .current_dir(&root)
        .status()
        .map_err(|e| TaskError::Other(format!("running {}: {e}", bin.display())))?;
    exit_status("simulate", status)
}
