//! Workspace tasks behind `cargo xtask`: `generate` writes (or, with
//! `--check`, compares) the generated controller modules.
//!
//! The one entry point for the checked-in code is [`generate_workspace`]; a
//! test calls it with `check = true`, so a plain `cargo test` fails when
//! `generated/` is stale.

use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use riccati_core::Module;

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
    /// Generation time in seconds.
    pub seconds: f64,
}

impl Generated {
    /// The per-model summary line(s) printed by `generate`.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{}: {} Riccati entries, generated in {:.1} ms -> {}\n",
            self.module.name,
            self.module.riccati_len,
            self.seconds * 1e3,
            self.path.display()
        );
        for (name, ops) in &self.module.stats {
            s.push_str(&format!("    {name:<20} {ops}\n"));
        }
        s
    }
}

/// Writes `text` to `path` atomically (temporary file in the same directory, then rename).
pub fn write_atomic(path: &Path, text: &str) -> Result<(), TaskError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir).map_err(|e| TaskError::Other(format!("{}: {e}", dir.display())))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    fs::write(&tmp, text).map_err(|e| TaskError::Other(format!("{}: {e}", tmp.display())))?;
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
    let text = fs::read_to_string(source)
        .map_err(|e| TaskError::Other(format!("{}: {e}", source.display())))?;
    let start = Instant::now();
    let modules = riccati_core::generate_from_file(&text)
        .map_err(|e| TaskError::BadInput(e.render(label)))?;
    let seconds = start.elapsed().as_secs_f64() / modules.len().max(1) as f64;
    Ok(modules
        .into_iter()
        .map(|module| {
            let text = module.to_file_text(label);
            let path = out_dir.join(format!("{}.rs", module.name));
            Generated {
                module,
                text,
                path,
                seconds,
            }
        })
        .collect())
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
    for g in all {
        if fs::read_to_string(&g.path).ok().as_deref() != Some(g.text.as_str()) {
            write_atomic(&g.path, &g.text)?;
        }
    }
    Ok(())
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
    let lib = fs::read_to_string(out_dir.join("lib.rs")).unwrap_or_default();
    let missing: Vec<&str> = all
        .iter()
        .map(|g| g.module.name.as_str())
        .filter(|n| !lib.contains(&format!("pub mod {n};")))
        .collect();
    commit(&all, check)?;
    if !missing.is_empty() {
        return Err(TaskError::Other(format!(
            "generated/src/lib.rs does not declare {}; add `#[rustfmt::skip] pub mod NAME;` for each",
            missing.join(", ")
        )));
    }
    Ok(all)
}

/// `cargo xtask generate --model FILE --out DIR [--check]`.
pub fn generate_model_file(
    model: &Path,
    out: &Path,
    check: bool,
) -> Result<Vec<Generated>, TaskError> {
    let label = model.display().to_string();
    let all = generate_source(model, &label, out)?;
    commit(&all, check)?;
    Ok(all)
}

/// `cargo xtask test`: the whole test suite (the README's test command).
/// Runs `cargo test --workspace`; later stages (CasADi verification) are
/// added here so CI and users run exactly one command.
pub fn run_tests() -> Result<(), TaskError> {
    let root = workspace_root();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = std::process::Command::new(&cargo)
        .args(["test", "--workspace", "--all-targets"])
        .current_dir(&root)
        .status()
        .map_err(|e| TaskError::Other(format!("running `{cargo} test`: {e}")))?;
    if !status.success() {
        return Err(TaskError::Other(
            "`cargo test --workspace --all-targets` failed".into(),
        ));
    }
    let status = std::process::Command::new(&cargo)
        .args(["test", "--workspace", "--doc"])
        .current_dir(&root)
        .status()
        .map_err(|e| TaskError::Other(format!("running `{cargo} test --doc`: {e}")))?;
    if !status.success() {
        return Err(TaskError::Other(
            "`cargo test --workspace --doc` failed".into(),
        ));
    }
    Ok(())
}
