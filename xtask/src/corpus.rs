//! `cargo xtask corpus`: the real robots' URDFs of `arm-models/urdf/corpus`
//! imported, generated into one crate, built once, and checked against
//! Pinocchio (see that directory's README, whose table this reads).

use std::ffi::OsString;
use std::fs;
use std::path::PathBuf;

use crate::{userarm, workspace_root, TaskError};

/// One row of the corpus table.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    /// the arm's name
    pub name: String,
    /// the URDF file, relative to the corpus directory
    pub file: String,
    /// the import's flags (`--tip LINK`, ...)
    pub flags: Vec<String>,
}

/// The rows of the table between `<!-- corpus: begin -->` and
/// `<!-- corpus: end -->` of `readme` (header and rule skipped).
pub fn entries(readme: &str) -> Result<Vec<Entry>, TaskError> {
    let (begin, end) = ("<!-- corpus: begin -->", "<!-- corpus: end -->");
    let (Some(a), Some(b)) = (readme.find(begin), readme.find(end)) else {
        return Err(TaskError::Other(format!(
            "arm-models/urdf/corpus/README.md: the markers `{begin}` and `{end}` are missing"
        )));
    };
    let mut out = Vec::new();
    for (k, line) in readme[a + begin.len()..b].lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || k <= 2 && (line.starts_with("| name") || line.starts_with("|---")) {
            continue;
        }
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        if cells.len() < 3 || cells[0].is_empty() || cells[1].is_empty() {
            return Err(TaskError::Other(format!(
                "arm-models/urdf/corpus/README.md: the row `{line}` is not `| name | file | flags | …`"
            )));
        }
        out.push(Entry {
            name: cells[0].to_string(),
            file: cells[1].to_string(),
            flags: cells[2].split_whitespace().map(str::to_string).collect(),
        });
    }
    Ok(out)
}

/// Imports, generates and builds every chain (or the one named `only`),
/// then runs the Pinocchio check on them all: `target/corpus/pinocchio.md`.
pub fn corpus(only: Option<&str>) -> Result<(), TaskError> {
    let root = workspace_root();
    let dir = root.join("arm-models/urdf/corpus");
    let readme = fs::read_to_string(dir.join("README.md"))
        .map_err(|e| TaskError::Other(format!("{}: {e}", dir.join("README.md").display())))?;
    let mut all = entries(&readme)?;
    if let Some(n) = only {
        all.retain(|e| e.name == n);
        if all.is_empty() {
            return Err(TaskError::BadInput(format!(
                "no corpus arm named `{n}` (see arm-models/urdf/corpus/README.md)"
            )));
        }
    }
    let out = root.join("target/corpus");
    let arms = out.join("arms");
    fs::create_dir_all(&arms).map_err(|e| TaskError::Other(format!("{}: {e}", arms.display())))?;
    let mut sources = Vec::new();
    let mut pin: Vec<OsString> = Vec::new();
    for e in &all {
        let urdf = dir.join(&e.file);
        let arm: PathBuf = arms.join(format!("{}.rs", e.name));
        let mut args = vec![
            urdf.display().to_string(),
            "--name".into(),
            e.name.clone(),
            "--out".into(),
            arm.display().to_string(),
        ];
        args.extend(e.flags.iter().cloned());
        println!("corpus: importing {} ({})", e.name, e.file);
        crate::urdf::run(&args).map_err(|err| {
            TaskError::Other(format!("corpus arm `{}` ({}): {err}", e.name, e.file))
        })?;
        pin.push("--arm".into());
        pin.push(format!("{}={}", e.name, arm.display()).into());
        pin.push("--urdf".into());
        pin.push(format!("{}={}", e.name, urdf.display()).into());
        sources.push((arm.clone(), format!("target/corpus/arms/{}.rs", e.name)));
    }
    let (bin, _) = userarm::build(
        &sources,
        &root.join(".user-arms/corpus"),
        userarm::Tool::Verify,
    )?;
    let mut export = std::process::Command::new(bin);
    export.arg("export").arg("--out").arg(out.join("samples"));
    for (arm, _) in &sources {
        export.arg("--file").arg(arm);
    }
    crate::check_exports(&mut export, &out, &pin, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_table_reads() {
        let readme =
            fs::read_to_string(workspace_root().join("arm-models/urdf/corpus/README.md")).unwrap();
        let all = entries(&readme).unwrap();
        assert!(all.len() >= 10, "{} chains", all.len());
        for e in &all {
            assert!(
                workspace_root()
                    .join("arm-models/urdf/corpus")
                    .join(&e.file)
                    .is_file(),
                "{} names {}, which is not in the corpus directory",
                e.name,
                e.file
            );
        }
        let tiago = all.iter().find(|e| e.name == "tiago").unwrap();
        assert_eq!(tiago.flags, ["--tip", "arm_7_link"]);
    }

    #[test]
    fn a_row_without_a_file_is_refused() {
        let text = "<!-- corpus: begin -->\n| name | file | flags |\n|---|---|---|\n| x | | |\n<!-- corpus: end -->";
        assert!(entries(text).is_err());
    }
}
