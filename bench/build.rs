//! Includes the models `cargo xtask bench` prepared in target/bench: the
//! generated Rust modules and CasADi's generated C (compiled here at -O3).
//! Without them (a fresh clone) the benchmark builds with no models.

use std::fmt::Write as _;
use std::path::PathBuf;

/// One line of the manifest: name, DOF, whether it has the Jacobians, the
/// functions to time against CasADi, where Pinocchio's model of it would be.
type Line = (String, usize, bool, Vec<String>, String);

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("..");
    // `cargo xtask bench --model FILE` prepares a user's arm in its own directory
    println!("cargo:rerun-if-env-changed=BENCH_DIR");
    let dir =
        std::env::var_os("BENCH_DIR").map_or_else(|| root.join("target/bench"), PathBuf::from);
    let manifest = dir.join("manifest.txt");
    println!("cargo:rerun-if-changed={}", manifest.display());
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("models.rs");
    let mut code = String::new();
    // one line per model: name, DOF, whether it has the Jacobians, and the
    // functions to time against CasADi (from riccati_core's list of emitted
    // functions, written by `cargo xtask bench-prepare`)
    // and where Pinocchio's model of it would be
    let names: Vec<Line> = std::fs::read_to_string(&manifest)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            Some((
                it.next()?.to_string(),
                it.next()?.parse().ok()?,
                it.next()? == "true",
                it.next()?.split(',').map(str::to_string).collect(),
                it.next()?.to_string(),
            ))
        })
        .collect();
    // Pinocchio's harness, when bench-prepare built it
    println!("cargo::rustc-check-cfg=cfg(pinocchio)");
    let link = dir.join("pinocchio/link.txt");
    println!("cargo:rerun-if-changed={}", link.display());
    if let Ok(lib) = std::fs::read_to_string(&link) {
        let lib = lib.trim();
        println!(
            "cargo:rerun-if-changed={}",
            dir.join("pinocchio/libbench_pin.a").display()
        );
        println!(
            "cargo:rustc-link-search=native={}",
            dir.join("pinocchio").display()
        );
        println!("cargo:rustc-link-search=native={lib}");
        println!("cargo:rustc-link-lib=static=bench_pin");
        println!("cargo:rustc-link-lib=dylib=pinocchio_default");
        println!("cargo:rustc-link-lib=dylib=boost_serialization");
        println!("cargo:rustc-link-lib=dylib=stdc++");
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
        println!("cargo:rustc-cfg=pinocchio");
    }
    let mut build = cc::Build::new();
    build.opt_level(3).warnings(false);
    // The native flag set of `cargo xtask bench` (with RUSTFLAGS="-C target-cpu=native").
    println!("cargo:rerun-if-env-changed=BENCH_NATIVE");
    if std::env::var_os("BENCH_NATIVE").is_some() {
        build.flag("-march=native");
    }
    for line in &names {
        model_code(&mut code, &mut build, &dir, line);
    }
    let list: Vec<String> = names
        .iter()
        .map(|(n, ..)| format!("{n}::Params::bench"))
        .collect();
    let _ = writeln!(code, "/// Every prepared model's benchmark.\npub const MODELS: &[fn(&mut crate::Report)] = &[{}];", list.join(", "));
    if !names.is_empty() {
        build.compile("casadi_bench");
    }
    std::fs::write(out, code).unwrap();
}

/// The modules of one prepared model (the generated Rust, CasADi's C and
/// our C rendering, when prepared) and its `bench_model!` call; its C files
/// are added to `build`.
fn model_code(code: &mut String, build: &mut cc::Build, dir: &std::path::Path, line: &Line) {
    let (name, dof, jac, funcs, pinbin) = line;
    let rs = dir.join("rust").join(format!("{name}.rs"));
    println!("cargo:rerun-if-changed={}", rs.display());
    for c in [format!("{name}_casadi.c"), format!("{name}_wrap.c")] {
        let p = dir.join("casadi").join(c);
        println!("cargo:rerun-if-changed={}", p.display());
        build.file(p);
    }
    let _ = writeln!(
        code,
        "#[path = {:?}]\npub mod {name};",
        rs.display().to_string()
    );
    let params =
        std::fs::read_to_string(dir.join("params").join(format!("{name}.txt"))).unwrap_or_default();
    let _ = writeln!(
        code,
        "/// CasADi's generated C for `{name}`.\npub mod {name}_casadi {{"
    );
    let _ = writeln!(code, "    /// params = [model parameters, Q weights, R weights], as the CasADi functions take them.");
    let _ = writeln!(code, "    pub const PARAMS: &[f64] = &[{}];", params.trim());
    let pin = if std::path::Path::new(pinbin).exists() {
        format!("Some({pinbin:?})")
    } else {
        "None".into()
    };
    let _ = writeln!(code, "    /// Pinocchio's model of the arm (saved by bench-prepare), if any.\n    pub const PINOCCHIO: Option<&str> = {pin};");
    let _ = writeln!(code, "    extern \"C\" {{");
    for f in funcs {
        let _ = writeln!(code, "        #[link_name = \"bench_{name}_{f}\"]\n        pub fn {f}(arg: *const *const f64, out: *mut f64);");
    }
    let _ = writeln!(code, "    }}\n}}");
    // our C rendering, when bench-prepare wrote it: compiled with the
    // same flags as CasADi's C
    let c_file = dir.join("c").join(format!("{name}.c"));
    println!("cargo:rerun-if-changed={}", c_file.display());
    let upper = name.to_uppercase();
    if c_file.exists() {
        build.file(&c_file);
        build.include(dir.join("c"));
        let _ = writeln!(
            code,
            "/// Our C rendering of `{name}`.\npub mod {name}_c {{\n    extern \"C\" {{\n        #[link_name = \"OURS_{upper}_DEFAULT_PARAMS\"]\n        static PARAMS: u8;\n        #[link_name = \"ours_{name}_riccati_rhs\"]\n        /// `{name}_riccati_rhs(p, x, s, out)`.\n        pub fn riccati_rhs(p: *const u8, x: *const f64, s: *const f64, out: *mut f64);\n    }}\n    /// The C module's default parameters.\n    pub fn params() -> Option<*const u8> {{\n        // SAFETY: only the address of the C static is taken.\n        Some(unsafe {{ core::ptr::addr_of!(PARAMS) }})\n    }}\n}}"
        );
    } else {
        let _ = writeln!(
            code,
            "/// No C rendering of `{name}` was prepared.\npub mod {name}_c {{\n    /// None.\n    pub fn params() -> Option<*const u8> {{ None }}\n    /// Never called.\n    pub unsafe fn riccati_rhs(_: *const u8, _: *const f64, _: *const f64, _: *mut f64) {{}}\n}}"
        );
    }
    let _ = writeln!(
        code,
        "crate::bench_model!({name}, {name}_casadi, {name}_c, {dof}, {jac});"
    );
}
