//! `cargo xtask`: the workspace's task runner (see `xtask::` for the tasks).

use std::path::PathBuf;
use std::process::ExitCode;

use xtask::{generate_model_file, generate_workspace, TaskError};

const USAGE: &str = "\
usage:
  cargo xtask bench                                     generated Rust vs nalgebra vs CasADi C -> target/bench/report.md
  cargo xtask reproduce                                 the paper's Section 5 experiment -> target/reproduce/report.md
  cargo xtask simulate --model NAME --controller NAME [--t-end T] [--s0 care|identity] [--x0 ..] [--ref 'e1; e2; ..']
  cargo xtask simulate --model NAME --rate HZ [--mode flow|sdre|discrete] [--feedforward on|off] [--torque-limit a,b,..]
                                                        the fixed-rate tracker, sampled with zero-order hold
  cargo xtask test                                      run every test (what CI runs)
  cargo xtask verify [--model NAME]                     CasADi cross-check of the generated code
  cargo xtask compare NAME [--hand FILE]                generated equations vs a hand derivation
  cargo xtask import-urdf FILE [--tip LINK] [--name NAME] --out arm-models/src/NAME.rs
                                                        an arm file (kinematics block) from a URDF's serial chain
  cargo xtask generate [--check]                        regenerate generated/src from arm-models/src
  cargo xtask generate --model FILE --out DIR [--check] [--math libm|std]
                                                        generate DIR/<name>.rs for each arm! block in FILE
                                                        (--math libm: libm::sin(x) instead of x.sin(), for no_std)

--check writes nothing and fails (exit 1), naming the stale files, when the output would differ.
Invalid model text exits with code 2 and `file:line:col: message` lines.";

fn run(args: &[String]) -> Result<(), TaskError> {
    let Some(cmd) = args.first() else {
        return Err(TaskError::Other(USAGE.into()));
    };
    match cmd.as_str() {
        "generate" => {
            let mut check = false;
            let mut model = None;
            let mut out = None;
            let mut libm = None;
            let mut it = args[1..].iter();
            while let Some(a) = it.next() {
                match a.as_str() {
                    "--check" => check = true,
                    "--model" => model = it.next().map(PathBuf::from),
                    "--out" => out = it.next().map(PathBuf::from),
                    "--math" => {
                        libm = match it.next().map(String::as_str) {
                            Some("libm") => Some(true),
                            Some("std") => Some(false),
                            _ => {
                                return Err(TaskError::BadInput(
                                    "--math: expected `libm` or `std`".into(),
                                ))
                            }
                        }
                    }
                    other => {
                        return Err(TaskError::Other(format!(
                            "unknown argument `{other}`\n{USAGE}"
                        )))
                    }
                }
            }
            let generated = match (model, out) {
                (None, None) if libm.is_some() => {
                    return Err(TaskError::BadInput(
                        "--math applies with --model FILE --out DIR (the workspace's models set `math:` in their blocks)".into(),
                    ))
                }
                (None, None) => generate_workspace(check)?,
                (Some(m), Some(o)) => generate_model_file(&m, &o, check, libm)?,
                _ => {
                    return Err(TaskError::Other(format!(
                        "--model and --out go together\n{USAGE}"
                    )))
                }
            };
            for g in generated.iter().filter(|g| !g.module.name.is_empty()) {
                print!("{}", g.summary());
            }
            if check {
                println!("{} generated file(s) up to date", generated.len());
            }
            Ok(())
        }
        "test" => xtask::run_tests(),
        "import-urdf" => xtask::urdf::run(&args[1..]),
        "reproduce" => xtask::reproduce(),
        "bench" => xtask::bench::bench(),
        "bench-prepare" => xtask::bench::prepare(),
        "simulate" => xtask::simulate(&args[1..]),
        "compare" => {
            let (name, hand) = match args.get(1..).unwrap_or_default() {
                [name] => (name, None),
                [name, flag, file] if flag == "--hand" => (name, Some(PathBuf::from(file))),
                _ => {
                    return Err(TaskError::Other(format!(
                        "usage: cargo xtask compare NAME [--hand FILE]\n{USAGE}"
                    )))
                }
            };
            let cmp = xtask::compare::compare_model(name, hand.as_deref())?;
            print!("{}", cmp.render());
            println!("\n(written to target/compare/{name}.md)");
            Ok(())
        }
        "verify" => match args.get(1..).unwrap_or_default() {
            [] => xtask::verify(None),
            [flag, name] if flag == "--model" => xtask::verify(Some(name)),
            _ => Err(TaskError::Other(format!(
                "usage: cargo xtask verify [--model NAME]\n{USAGE}"
            ))),
        },
        "help" | "--help" | "-h" => {
            println!("{USAGE}");
            Ok(())
        }
        other => Err(TaskError::Other(format!("unknown task `{other}`\n{USAGE}"))),
    }
}

/// Prints a stage on stderr when the previous one (of the same model) ran
/// longer than two seconds, so a long generation shows where it is.
fn report_stage(model: &str, stage: &str) {
    use std::sync::Mutex;
    use std::time::Instant;
    static LAST: Mutex<Option<(String, String, Instant)>> = Mutex::new(None);
    let Ok(mut last) = LAST.lock() else { return };
    let now = Instant::now();
    if let Some((m, s, t)) = last.as_ref() {
        let secs = now.duration_since(*t).as_secs_f64();
        if m == model && secs > 2.0 {
            eprintln!("{m}: {s}: {secs:.1} s");
        }
    }
    *last = Some((model.to_string(), stage.to_string(), now));
}

fn main() -> ExitCode {
    riccati_core::progress::set_reporter(report_stage);
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
