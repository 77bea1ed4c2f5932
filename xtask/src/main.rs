//! `cargo xtask`: the workspace's task runner (see `xtask::` for the tasks).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand, ValueEnum};
use xtask::{generate_model_file, generate_workspace, TaskError};

/// The workspace's tasks. Invalid model text exits with code 2 and
/// `file:line:col: message` lines; a stale `--check` exits with code 1.
#[derive(Parser)]
#[command(name = "cargo xtask", bin_name = "cargo xtask")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Lang {
    /// The Rust module (`NAME.rs`).
    Rust,
    /// C99 (`NAME.h`, `NAME.c`).
    C,
}

#[derive(Clone, Copy, ValueEnum)]
enum Math {
    /// `x.sin()`: std's methods
    Std,
    /// `libm::sin(x)`: for `#![no_std]` crates
    Libm,
}

#[derive(Clone, Copy, ValueEnum)]
enum ScalarArg {
    /// `f64`: the default
    F64,
    /// `f32`: for a single-precision FPU (Cortex-M4F, M7)
    F32,
}

#[derive(Subcommand)]
enum Task {
    /// Regenerate generated/src from arm-models/src, or one file's arms into a directory.
    #[command(
        after_help = "Examples:\n  cargo xtask generate\n  cargo xtask generate --check\n  cargo xtask generate --model my_arm.rs --out src/ --math libm"
    )]
    Generate {
        /// Write nothing; fail (exit 1) naming the stale files when the output would differ.
        #[arg(long)]
        check: bool,
        /// A file of `arm! { .. }` blocks to generate (with --out) instead of the workspace's.
        #[arg(long, value_name = "FILE", requires = "out")]
        model: Option<PathBuf>,
        /// The directory that receives `<name>.rs` for each block of --model.
        #[arg(long, value_name = "DIR", requires = "model")]
        out: Option<PathBuf>,
        /// Elementary functions as std methods or libm calls (with --model; overrides `math:`).
        #[arg(long, value_enum, requires = "model")]
        math: Option<Math>,
        /// The module's floating-point type (with --model; overrides `scalar:`).
        #[arg(long, value_enum, requires = "model")]
        scalar: Option<ScalarArg>,
        /// The language of the output (with --model): rust (`NAME.rs`) or c
        /// (C99: `NAME.h` and `NAME.c`).
        #[arg(long, value_enum, requires = "model", conflicts_with_all = ["math", "scalar"])]
        lang: Option<Lang>,
    },
    /// Run every test: what CI runs.
    #[command(after_help = "Example:\n  cargo xtask test")]
    Test,
    /// CasADi cross-check of the generated code (and the Pinocchio oracle).
    #[command(
        after_help = "Examples:\n  cargo xtask verify\n  cargo xtask verify --model cylindrical\n  cargo xtask verify --model my_arm.rs --urdf my_arm.urdf"
    )]
    Verify {
        /// One model of arm-models/src (a NAME), or an arm file of your own
        /// (a path: it has a `/` or ends in `.rs`).
        #[arg(long, value_name = "NAME|FILE")]
        model: Option<String>,
        /// With --model FILE: the URDF it was imported from, for the
        /// Pinocchio check against Pinocchio's own parse of it.
        #[arg(long, value_name = "FILE", requires = "model")]
        urdf: Option<PathBuf>,
    },
    /// The real robots' URDFs of arm-models/urdf/corpus: imported, generated,
    /// built once and checked against Pinocchio -> target/corpus/pinocchio.md.
    #[command(after_help = "Examples:\n  cargo xtask corpus\n  cargo xtask corpus --only xarm7")]
    Corpus {
        /// Check one arm of the corpus table only.
        #[arg(long, value_name = "NAME")]
        only: Option<String>,
    },
    /// Generated equations against a hand derivation (`.hand` file).
    #[command(
        after_help = "Examples:\n  cargo xtask compare cylindrical\n  cargo xtask compare --model my_arm.rs --hand my_arm.hand"
    )]
    Compare {
        /// A model of arm-models/src (its hand file is arm-models/hand/NAME.hand).
        #[arg(required_unless_present = "model", conflicts_with = "model")]
        name: Option<String>,
        /// A model file outside the workspace (its one arm is compared; needs --hand).
        #[arg(long, value_name = "FILE", requires = "hand")]
        model: Option<PathBuf>,
        /// The hand derivation to compare against.
        #[arg(long, value_name = "FILE")]
        hand: Option<PathBuf>,
    },
    /// An arm file (kinematics block) from a URDF's serial chain.
    #[command(
        name = "import-urdf",
        after_help = "Examples:\n  cargo xtask import-urdf panda.urdf --tip panda_link8 --out arm-models/src/panda.rs\n  cargo xtask import-urdf ur10_robot.urdf --gravity -9.81,0,0 --out wall_ur10.rs"
    )]
    ImportUrdf {
        /// The URDF file.
        file: String,
        /// The last link of the chain (default: the unique tip).
        #[arg(long, value_name = "LINK")]
        tip: Option<String>,
        /// The arm's name (default: the --out file's stem).
        #[arg(long)]
        name: Option<String>,
        /// Angles within this many radians of a multiple of π/2 are written exactly.
        #[arg(long, value_name = "RAD")]
        snap_tol: Option<String>,
        /// Rotor inertia reflected to each joint (URDF has no field for it):
        /// one value for all joints, or one per joint, comma-separated.
        #[arg(long, value_name = "A[,A..]")]
        armature: Option<String>,
        /// The gravity vector in the root frame, m/s² (default 0,0,-9.81):
        /// -9.81,0,0 for a wall-mounted arm, 0,0,9.81 for a ceiling. Written as
        /// the run-time parameters gx, gy, gz.
        #[arg(long, value_name = "GX,GY,GZ", allow_hyphen_values = true)]
        gravity: Option<String>,
        /// The link whose body carries the payload (default: the tip's): its
        /// mass, centre of mass and inertia stay parameters, zeros included,
        /// so a payload is a `Params` change at run time.
        #[arg(long, value_name = "LINK")]
        payload: Option<String>,
        /// The arm file to write.
        #[arg(long, value_name = "FILE")]
        out: String,
    },
    /// The paper's Section 5 experiment -> target/reproduce/report.md.
    #[command(after_help = "Example:\n  cargo xtask reproduce")]
    Reproduce,
    /// The cylindrical arm's closed loop over random model errors and initial
    /// states (in parallel) -> target/sweep/report.md and sweep.svg/.png.
    #[command(after_help = "Example:\n  cargo xtask sweep --cases 500 --seed 7")]
    Sweep {
        /// Number of random cases.
        #[arg(long, value_name = "N")]
        cases: Option<String>,
        /// Seed of the draw.
        #[arg(long)]
        seed: Option<String>,
        /// Duration of each run in seconds.
        #[arg(long, value_name = "T")]
        t_end: Option<String>,
        /// Output directory.
        #[arg(long, value_name = "DIR")]
        out: Option<String>,
    },
    /// One closed-loop run of any model (the fixed-rate tracker with --rate).
    #[command(
        after_help = "Examples:\n  cargo xtask simulate --model cylindrical --controller sdre --t-end 5\n  cargo xtask simulate --model my_arm.rs --rate 1000\n  cargo xtask simulate --model panda --rate 1000 --mode discrete --torque-limit 87,87,87,87,12,12,12"
    )]
    Simulate {
        /// A shipped arm by name, or an arm file of your own (a path: it has a `/` or ends in `.rs`).
        #[arg(long)]
        model: String,
        /// paper, paper-identity, flow, sdre, pid or tracker.
        #[arg(long)]
        controller: Option<String>,
        /// End time in seconds.
        #[arg(long, value_name = "T")]
        t_end: Option<String>,
        /// The integrator's relative tolerance.
        #[arg(long)]
        rtol: Option<String>,
        /// Initial S: care, identity or packed numbers a,b,...
        #[arg(long)]
        s0: Option<String>,
        /// Initial state, comma-separated.
        #[arg(long)]
        x0: Option<String>,
        /// Reference: one expression of t per state, `;`-separated.
        #[arg(long = "ref", value_name = "EXPRS")]
        reference: Option<String>,
        /// Tracker ticks per second (runs the sampled-data tracker).
        #[arg(long, value_name = "HZ")]
        rate: Option<String>,
        /// Tracker mode: flow, sdre or discrete.
        #[arg(long)]
        mode: Option<String>,
        /// Reference feedforward of the tracker: on or off.
        #[arg(long)]
        feedforward: Option<String>,
        /// Symmetric torque limits, one per joint, comma-separated.
        #[arg(long, value_name = "A,B,..")]
        torque_limit: Option<String>,
        /// Output directory.
        #[arg(long, value_name = "DIR")]
        out: Option<String>,
    },
    /// Generated Rust vs nalgebra vs CasADi C -> target/bench/report.md and docs/benchmarks.md.
    ///
    /// Runs the benchmark twice: with the baseline flags, and with
    /// `-C target-cpu=native` against gcc `-march=native` (FMA where the CPU
    /// has it), and times Pinocchio where the venv has it.
    /// With `--model FILE`, benchmarks that arm alone (baseline flags, and
    /// its tracker's tick) into target/bench-user/report.md, docs untouched.
    #[command(
        after_help = "Examples:\n  cargo xtask bench\n  cargo xtask bench --model my_arm.rs --urdf my_arm.urdf"
    )]
    Bench {
        /// An arm file of your own (one arm), benchmarked alone.
        #[arg(long, value_name = "FILE")]
        model: Option<PathBuf>,
        /// The URDF the arm file was imported from: adds Pinocchio's column.
        #[arg(long, value_name = "FILE", requires = "model")]
        urdf: Option<PathBuf>,
    },
    /// Prepare the benchmark's models (run by `bench` in a release build).
    #[command(name = "bench-prepare", hide = true)]
    BenchPrepare {
        #[arg(long)]
        model: Option<PathBuf>,
        #[arg(long)]
        urdf: Option<PathBuf>,
    },
}

/// `base` followed by `--flag value` for every option that was given.
fn forward<const K: usize>(
    mut base: Vec<String>,
    options: [(&str, Option<String>); K],
) -> Vec<String> {
    for (flag, v) in options {
        if let Some(v) = v {
            base.extend([flag.to_string(), v]);
        }
    }
    base
}

/// `cargo xtask generate`: the workspace's modules, or one arm file's
/// (`--model FILE --out FILE`) in Rust or C.
fn generate(
    check: bool,
    file: Option<(PathBuf, PathBuf)>,
    (math, scalar, lang): (Option<Math>, Option<ScalarArg>, Option<Lang>),
) -> Result<(), TaskError> {
    let over = xtask::Overrides {
        libm: math.map(|m| matches!(m, Math::Libm)),
        scalar: scalar.map(|s| match s {
            ScalarArg::F64 => riccati_core::model::Scalar::F64,
            ScalarArg::F32 => riccati_core::model::Scalar::F32,
        }),
    };
    if let (Some(Lang::C), Some((m, o))) = (lang, &file) {
        let files = xtask::generate_c_file(m, o, check)?;
        for f in &files {
            println!("-> {}", f.path.display());
        }
        return Ok(());
    }
    let generated = match file {
        Some((m, o)) => generate_model_file(&m, &o, check, over)?,
        None => generate_workspace(check)?,
    };
    for g in generated.iter().filter(|g| !g.module.name.is_empty()) {
        print!("{}", g.summary());
    }
    if check {
        println!("{} generated file(s) up to date", generated.len());
    }
    Ok(())
}

fn run(task: Task) -> Result<(), TaskError> {
    match task {
        Task::Generate {
            check,
            model,
            out,
            math,
            scalar,
            lang,
        } => generate(check, model.zip(out), (math, scalar, lang)),
        Task::Test => xtask::run_tests(),
        Task::Corpus { only } => xtask::corpus::corpus(only.as_deref()),
        Task::ImportUrdf {
            file,
            tip,
            name,
            snap_tol,
            armature,
            gravity,
            payload,
            out,
        } => {
            let args = forward(
                vec![file, "--out".into(), out],
                [
                    ("--tip", tip),
                    ("--name", name),
                    ("--snap-tol", snap_tol),
                    ("--armature", armature),
                    ("--gravity", gravity),
                    ("--payload", payload),
                ],
            );
            xtask::urdf::run(&args)
        }
        Task::Reproduce => xtask::reproduce(),
        Task::Sweep {
            cases,
            seed,
            t_end,
            out,
        } => {
            let args = forward(
                Vec::new(),
                [
                    ("--cases", cases),
                    ("--seed", seed),
                    ("--t-end", t_end),
                    ("--out", out),
                ],
            );
            xtask::sweep(&args)
        }
        Task::Bench { model, urdf } => xtask::bench::bench(
            model
                .map(|file| xtask::bench::UserArm { file, urdf })
                .as_ref(),
        ),
        Task::BenchPrepare { model, urdf } => xtask::bench::prepare(
            model
                .map(|file| xtask::bench::UserArm { file, urdf })
                .as_ref(),
        ),
        Task::Simulate {
            model,
            controller,
            t_end,
            rtol,
            s0,
            x0,
            reference,
            rate,
            mode,
            feedforward,
            torque_limit,
            out,
        } => {
            let args = forward(
                vec!["--model".to_string(), model],
                [
                    ("--controller", controller),
                    ("--t-end", t_end),
                    ("--rtol", rtol),
                    ("--s0", s0),
                    ("--x0", x0),
                    ("--ref", reference),
                    ("--rate", rate),
                    ("--mode", mode),
                    ("--feedforward", feedforward),
                    ("--torque-limit", torque_limit),
                    ("--out", out),
                ],
            );
            xtask::simulate(&args)
        }
        Task::Compare { name, model, hand } => {
            let cmp = match (name, model) {
                (Some(name), _) => xtask::compare::compare_model(&name, hand.as_deref())?,
                (None, Some(file)) => {
                    let hand = hand.expect("clap requires --hand with --model");
                    xtask::compare::compare_file(&file, &hand)?
                }
                (None, None) => unreachable!("clap requires NAME or --model"),
            };
            print!("{}", cmp.render());
            println!("\n(written to target/compare/{}.md)", cmp.model);
            Ok(())
        }
        Task::Verify { model, urdf } => xtask::verify(model.as_deref(), urdf.as_deref()),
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

/// clap's error as one line: what was wrong, and where the options are listed.
fn one_line(e: &clap::Error, args: &[String]) -> String {
    let text = e.to_string();
    // the message is the first paragraph (clap lists missing arguments on
    // the lines after the first); usage and tips follow an empty line
    let first: Vec<&str> = text
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    let first = first.join(" ");
    let first = first.trim_start_matches("error: ");
    let tasks = Cli::command();
    let task = args
        .iter()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .filter(|a| tasks.find_subcommand(a.as_str()).is_some());
    match task {
        Some(t) => format!("{first}; see `cargo xtask {t} --help`"),
        None => format!("{first}; see `cargo xtask --help`"),
    }
}

fn main() -> ExitCode {
    riccati_core::progress::set_reporter(report_stage);
    let args: Vec<String> = std::env::args().collect();
    let cli = match Cli::try_parse_from(&args) {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                print!("{e}");
                return ExitCode::SUCCESS;
            }
            if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                eprint!("{e}");
                return ExitCode::from(2);
            }
            eprintln!("{}", one_line(&e, &args));
            return ExitCode::from(2);
        }
    };
    match run(cli.task) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
