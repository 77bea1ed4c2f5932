//! Arms outside `arm-models/src` (a user's own arm file, the URDF corpus)
//! verified and simulated like the shipped ones.
//!
//! The tools that handle any arm (`verify`'s exporter, the `simulate`
//! binary) see the arms through the `generated` crate's registry. For other
//! arm files this module writes a small workspace under `.user-arms/` whose
//! `generated` crate holds those files' modules (and the shipped crate's
//! hand-written `arm.rs`, included by path), and whose `verify` and
//! `simulate` packages compile the workspace's own sources (by path) against
//! it. Its `[workspace.dependencies]` are the root workspace's, paths made
//! absolute; it starts from the root's `Cargo.lock` and builds into the
//! root's target directory, so nothing is resolved or downloaded again and
//! the dependencies built for the workspace are reused.

use std::fs;
use std::path::{Path, PathBuf};

use crate::{generate_source, workspace_root, write_atomic, Generated, TaskError};

/// The user workspace's packages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tool {
    /// `verify export` (the CasADi and Pinocchio checks' input)
    Verify,
    /// the `simulate` binary
    Simulate,
    /// riccati-runtime's `tick_bench` example (release build)
    Tick,
}

impl Tool {
    fn package(self) -> &'static str {
        match self {
            Tool::Verify => "user-verify",
            Tool::Simulate => "user-simulate",
            Tool::Tick => "user-tick",
        }
    }
    /// The binary's name.
    fn bin(self) -> &'static str {
        match self {
            Tool::Verify => "user-verify",
            Tool::Simulate => "user-simulate",
            Tool::Tick => "user-tick",
        }
    }
    /// Cargo's profile: the tick benchmark times code, so it is optimised.
    fn release(self) -> bool {
        self == Tool::Tick
    }
}

/// Writes the user workspace for `sources` (arm files, each with the label
/// its errors and headers name) into `dir`, builds `tool` in it and returns
/// the binary and the generated modules. Only files whose text changed are
/// rewritten, so a second run compiles nothing.
pub fn build(
    sources: &[(PathBuf, String)],
    dir: &Path,
    tool: Tool,
) -> Result<(PathBuf, Vec<Generated>), TaskError> {
    let root = workspace_root();
    let src = dir.join("generated/src");
    let (modules, labels) = generate_all(sources, &src)?;
    check_names(&modules, &labels, tool)?;
    let files = workspace_files(&root, dir, &src, &modules, tool)?;
    write_changed(files, &src, &modules)?;
    // The root's target directory, so the dependencies built for the
    // workspace are reused (the packages are named apart, so nothing
    // collides). The workspace itself lies outside it, in `.user-arms/`:
    // cargo does not fingerprint sources inside the target directory it
    // builds into, so a changed arm there would never be recompiled.
    let target = root.join("target");
    let mut cargo = crate::cargo_command();
    cargo.current_dir(dir).arg("build");
    if tool.release() {
        cargo.arg("--release");
    }
    let status = cargo
        .args(["--package", tool.package(), "--bin", tool.bin()])
        .arg("--target-dir")
        .arg(&target)
        // rustc's default stack overflows on a crate of many large
        // generated modules (seen with the 13 arms of the URDF corpus)
        .env("RUST_MIN_STACK", (256usize << 20).to_string())
        .status()
        .map_err(|e| TaskError::Other(format!("running cargo in {}: {e}", dir.display())))?;
    if !status.success() {
        return Err(TaskError::Other(format!(
            "building the generated modules of {} failed (see above)",
            sources
                .iter()
                .map(|(_, l)| l.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let profile = if tool.release() { "release" } else { "debug" };
    Ok((target.join(profile).join(tool.bin()), modules))
}

/// The modules of every source (each with its source's label), every
/// source's errors together.
fn generate_all<'a>(
    sources: &'a [(PathBuf, String)],
    src: &Path,
) -> Result<(Vec<Generated>, Vec<&'a str>), TaskError> {
    let mut modules = Vec::new();
    let mut labels = Vec::new();
    let mut bad = Vec::new();
    for (path, label) in sources {
        match generate_source(path, label, src) {
            Ok(g) => {
                labels.extend(g.iter().map(|_| label.as_str()));
                modules.extend(g);
            }
            Err(TaskError::BadInput(s)) => bad.push(s),
            Err(e) => return Err(e),
        }
    }
    if !bad.is_empty() {
        return Err(TaskError::BadInput(bad.join("\n")));
    }
    if modules.is_empty() {
        return Err(TaskError::BadInput(format!(
            "no `arm! {{ .. }}` block in {}",
            sources
                .iter()
                .map(|(_, l)| l.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    Ok((modules, labels))
}

/// Refuses arm names that would clash with the generated crate's own
/// modules, with the simulator's paper arm, or with each other.
fn check_names(modules: &[Generated], labels: &[&str], tool: Tool) -> Result<(), TaskError> {
    let mut seen: Vec<(&str, &str)> = Vec::new();
    for (g, &label) in modules.iter().zip(labels) {
        let name = g.module.name.as_str();
        if ["arm", "function", "registry"].contains(&name) {
            return Err(TaskError::BadInput(format!(
                "{label}: an arm named `{name}` would replace the `{name}` module of the generated crate; rename it"
            )));
        }
        if tool == Tool::Simulate && name == "cylindrical" {
            return Err(TaskError::BadInput(format!(
                "{label}: the simulator's robustness study uses the paper's arm as `generated::cylindrical`; give this arm another name"
            )));
        }
        if let Some((_, other)) = seen.iter().find(|(n, _)| *n == name) {
            return Err(TaskError::BadInput(format!(
                "two arms are named `{name}` ({other} and {label}); names must differ"
            )));
        }
        seen.push((name, label));
    }
    Ok(())
}

/// Every file of the user workspace and its text.
fn workspace_files(
    root: &Path,
    dir: &Path,
    src: &Path,
    modules: &[Generated],
    tool: Tool,
) -> Result<Vec<(PathBuf, String)>, TaskError> {
    let mut files: Vec<(PathBuf, String)> = modules
        .iter()
        .map(|g| (g.path.clone(), g.text.clone()))
        .collect();
    let reg = crate::registry(modules, src);
    files.push((reg.path, reg.text));
    files.push((
        src.join("function.rs"),
        riccati_core::emit::functions::view_source(),
    ));
    let abs = |p: &str| root.join(p).display().to_string();
    let mut lib = format!(
        "//! The generated modules of arm files outside arm-models (written by `cargo xtask`).\n\n\
         #[path = {:?}]\npub mod arm;\npub mod function;\n#[rustfmt::skip]\npub mod registry;\n",
        abs("generated/src/arm.rs")
    );
    for g in modules {
        lib.push_str(&format!("#[rustfmt::skip]\npub mod {};\n", g.module.name));
    }
    if tool == Tool::Simulate {
        // the simulator's model-error study runs on the paper's arm by name
        // (not registered here: the tools list only the file's arms)
        lib.push_str(&format!(
            "#[path = {:?}]\n#[rustfmt::skip]\npub mod cylindrical;\n",
            abs("generated/src/cylindrical.rs")
        ));
    }
    files.push((src.join("lib.rs"), lib));
    files.push((
        dir.join("generated/Cargo.toml"),
        package_toml("user-generated", "", ""),
    ));
    files.push((
        dir.join("verify/Cargo.toml"),
        package_toml(
            "user-verify",
            &manifest_dependencies(&root.join("verify/Cargo.toml"))?,
            &format!(
                "[[bin]]\nname = \"user-verify\"\npath = {:?}\n",
                abs("verify/src/main.rs")
            ),
        ),
    ));
    files.push((
        dir.join("simulate/Cargo.toml"),
        package_toml(
            "user-simulate",
            &manifest_dependencies(&root.join("simulate/Cargo.toml"))?,
            &format!(
                "[lib]\nname = \"simulate\"\npath = {:?}\n\n[[bin]]\nname = \"user-simulate\"\npath = {:?}\n",
                abs("simulate/src/lib.rs"),
                abs("simulate/src/bin/simulate.rs")
            ),
        ),
    ));
    files.push((
        dir.join("tick/Cargo.toml"),
        package_toml(
            "user-tick",
            "[dependencies]\nriccati-runtime.workspace = true\ngenerated.workspace = true\n\n[features]\nflops = [\"riccati-runtime/flops\"]\n",
            &format!(
                "[[bin]]\nname = \"user-tick\"\npath = {:?}\n",
                abs("riccati-runtime/examples/tick_bench.rs")
            ),
        ),
    ));
    files.push((dir.join("Cargo.toml"), workspace_toml(root, tool)?));
    let lock = fs::read_to_string(root.join("Cargo.lock")).unwrap_or_default();
    if !dir.join("Cargo.lock").exists() && !lock.is_empty() {
        files.push((dir.join("Cargo.lock"), lock));
    }
    Ok(files)
}

/// Writes the files whose text changed, and removes the modules of arms no
/// longer asked for.
fn write_changed(
    files: Vec<(PathBuf, String)>,
    src: &Path,
    modules: &[Generated],
) -> Result<(), TaskError> {
    for (path, text) in files {
        if fs::read_to_string(&path).ok().as_deref() == Some(text.as_str()) {
            continue;
        }
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent)
                .map_err(|e| TaskError::Other(format!("{}: {e}", parent.display())))?;
        }
        write_atomic(&path, &text)?;
    }
    // Every module must be declared, and nothing else: remove the modules
    // of arms no longer asked for.
    if let Ok(rd) = fs::read_dir(src) {
        for e in rd.flatten() {
            let p = e.path();
            let stem = p.file_stem().map(|s| s.to_string_lossy().to_string());
            let keep = stem.as_deref().is_some_and(|s| {
                ["lib", "arm", "function", "registry"].contains(&s)
                    || modules.iter().any(|g| g.module.name == s)
            });
            if !keep {
                let _ = fs::remove_file(&p);
            }
        }
    }
    Ok(())
}

/// A member package's manifest.
fn package_toml(name: &str, dependencies: &str, targets: &str) -> String {
    format!(
        "# @generated by `cargo xtask`: see xtask/src/userarm.rs\n[package]\nname = \"{name}\"\nversion.workspace = true\nedition.workspace = true\nrust-version.workspace = true\npublish = false\nautobins = false\nautoexamples = false\nautotests = false\nautobenches = false\n\n{targets}\n{dependencies}"
    )
}

/// The `[dependencies]` table of a workspace package's manifest (its
/// entries are `x.workspace = true` or plain versions).
fn manifest_dependencies(path: &Path) -> Result<String, TaskError> {
    let text = fs::read_to_string(path)
        .map_err(|e| TaskError::Other(format!("{}: {e}", path.display())))?;
    let start = text
        .find("[dependencies]")
        .ok_or_else(|| TaskError::Other(format!("{}: no [dependencies] table", path.display())))?;
    let rest = &text[start..];
    let end = rest[1..].find("\n[").map_or(rest.len(), |k| k + 2);
    Ok(rest[..end].to_string())
}

/// The user workspace's root manifest: the root's, with its own members,
/// absolute paths, and `generated` meaning the user crate.
/// The verify exporter evaluates each function a few thousand times: its
/// generated crate is compiled without optimisation (half a minute for the
/// 13 corpus arms, against minutes at `opt-level = 2`); the simulator
/// integrates through it and keeps the root's setting.
fn workspace_toml(root: &Path, tool: Tool) -> Result<String, TaskError> {
    let path = root.join("Cargo.toml");
    let text = fs::read_to_string(&path)
        .map_err(|e| TaskError::Other(format!("{}: {e}", path.display())))?;
    let mut out = String::from("# @generated by `cargo xtask`: see xtask/src/userarm.rs\n");
    let mut in_generated_profile = false;
    for line in text.lines() {
        if line.starts_with('[') {
            in_generated_profile = line == "[profile.dev.package.generated]";
        }
        let line = if in_generated_profile && tool == Tool::Verify && line.starts_with("opt-level")
        {
            "opt-level = 0".to_string()
        } else if let Some(pkg) = line
            .strip_prefix("[profile.dev.package.")
            .and_then(|r| r.strip_suffix(']'))
            .filter(|p| ["simulate", "generated", "verify"].contains(p))
        {
            format!("[profile.dev.package.user-{pkg}]")
        } else if line.starts_with("members = ") {
            "members = [\"generated\", \"verify\", \"simulate\", \"tick\"]".to_string()
        } else if line.starts_with("generated = ") {
            "generated = { package = \"user-generated\", path = \"generated\" }".to_string()
        } else if let Some(k) = line.find("{ path = \"") {
            let rest = &line[k + 10..];
            let end = rest.find('"').unwrap_or(rest.len());
            format!(
                "{}{{ path = {:?}{}",
                &line[..k],
                root.join(&rest[..end]).display().to_string(),
                &rest[end + 1..]
            )
        } else {
            line.to_string()
        };
        out.push_str(&line);
        out.push('\n');
    }
    Ok(out)
}
