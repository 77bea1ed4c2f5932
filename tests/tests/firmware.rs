//! The firmware (`firmware/`) on an emulated Cortex-M4F against the host.
//!
//! Builds it for `thumbv7em-none-eabihf` (release, LTO), which proves that
//! no panic path survives in what it reaches (its panic handler references
//! an undefined symbol), runs it under `qemu-system-arm -machine
//! mps2-an386 -icount shift=0` with semihosting, and compares every value
//! it prints (the bits of the states and torques of the closed loop in
//! every mode, of the final states, and of the f32 and f64 modules) with
//! the same code run on the host: IEEE arithmetic in the same order, the
//! same `libm`, so the values must be bit for bit the same.
//!
//! `cargo xtask test` installs the target and QEMU when they are missing.
//! The instruction counts per tick are written to
//! `target/firmware/report.md`; `UPDATE_DOCS=1` puts the table into
//! docs/benchmarks.md, which the test then holds when run with the same
//! rustc (the counts depend on the compiler).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use no_std_check::demo::{self, MODES};

const TICKS: usize = 2000;
const PRINTED: [usize; 6] = [0, 1, 10, 100, 1000, TICKS - 1];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn hex64(v: &[f64]) -> String {
    v.iter().map(|x| format!(" {:016x}", x.to_bits())).collect()
}
fn hex32(v: &[f32]) -> String {
    v.iter().map(|x| format!(" {:08x}", x.to_bits())).collect()
}

/// The lines the firmware prints, computed on the host (everything but
/// `calibrate` and `cost`).
fn host_lines() -> Vec<String> {
    let mut out = Vec::new();
    let v = demo::module_values();
    out.push(format!(
        "f64 cylindrical_riccati_rhs{}",
        hex64(&v.cylindrical_rhs)
    ));
    out.push(format!(
        "f32 cylindrical_riccati_rhs{}",
        hex32(&v.cylindrical_rhs_f32)
    ));
    out.push(format!(
        "f32 cylindrical_control{}",
        hex32(&v.cylindrical_control_f32)
    ));
    out.push(format!(
        "f64 planar2_dynamics{}",
        hex64(&v.planar2_dynamics)
    ));
    out.push(format!(
        "f32 planar2_dynamics{}",
        hex32(&v.planar2_dynamics_f32)
    ));
    arm_lines(demo::Cylindrical32, "f32", hex32, &mut out);
    arm_lines(demo::Cylindrical, "f64", hex64, &mut out);
    out
}

/// The closed loop's lines of one arm (precision `tag`) in every mode.
fn arm_lines<A: demo::Plant>(
    arm: A,
    tag: &str,
    hex: fn(&[A::Real]) -> String,
    out: &mut Vec<String>,
) {
    for mode in MODES {
        let name = mode.name();
        let mut lines = Vec::new();
        let result = demo::closed_loop(
            arm,
            mode,
            TICKS,
            |step| step(),
            |k, x, st| {
                if PRINTED.contains(&k) {
                    lines.push(format!(
                        "state {tag} {name} {k:04x}{}{}",
                        hex(x),
                        hex(&st.u)
                    ));
                }
            },
        );
        out.extend(lines);
        match result {
            Ok(x) => out.push(format!("final {tag} {name}{}", hex(&x))),
            Err(e) => out.push(format!("failed {tag} {name} ({e})")),
        }
    }
}

/// The parts a firmware build can hold alone (`FIRMWARE_VARIANT`).
const VARIANTS: [&str; 7] = [
    "modules",
    "f32-discrete",
    "f32-sdre",
    "f32-flow",
    "f64-discrete",
    "f64-sdre",
    "f64-flow",
];

/// Builds the firmware holding `variant`; the path of its ELF.
fn build_firmware(variant: &str) -> PathBuf {
    let dir = root().join("firmware");
    let mut build = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    build
        .current_dir(&dir)
        .args(["build", "--release", "--quiet"])
        .env("FIRMWARE_VARIANT", variant);
    // the outer test build's settings are not the firmware's
    for v in [
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_BUILD_TARGET",
        "CARGO_TARGET_DIR",
    ] {
        build.env_remove(v);
    }
    let status = build.status().expect("cargo runs");
    assert!(
        status.success(),
        "the firmware ({variant}) did not build for thumbv7em-none-eabihf: an undefined `rust_panicked_link_error` means a panic path is reachable (`rustup target add thumbv7em-none-eabihf` if the target is missing)"
    );
    dir.join("target/thumbv7em-none-eabihf/release/firmware")
}

/// (flash, static RAM) bytes of an ELF32 image: its allocated sections,
/// read-only and initialized ones in flash, `.data` in both, `.bss` in RAM.
fn elf_sizes(path: &Path) -> (u64, u64) {
    let b = std::fs::read(path).unwrap();
    let u16_at = |o: usize| u64::from(u16::from_le_bytes([b[o], b[o + 1]]));
    let u32_at = |o: usize| u64::from(u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]));
    assert_eq!(&b[..5], b"\x7fELF\x01", "a 32-bit ELF");
    let (shoff, shentsize, shnum) = (
        u32_at(0x20) as usize,
        u16_at(0x2e) as usize,
        u16_at(0x30) as usize,
    );
    let (mut flash, mut ram) = (0, 0);
    const ALLOC: u64 = 2;
    const WRITE: u64 = 1;
    const NOBITS: u64 = 8;
    for i in 0..shnum {
        let h = shoff + i * shentsize;
        let (kind, flags, size) = (u32_at(h + 4), u32_at(h + 8), u32_at(h + 20));
        if flags & ALLOC == 0 {
            continue;
        }
        if kind == NOBITS {
            ram += size;
        } else {
            flash += size;
            if flags & WRITE != 0 {
                ram += size;
            }
        }
    }
    (flash, ram)
}

/// A variant and its (flash, static RAM) bytes.
type Size = (&'static str, (u64, u64));

/// Builds every variant for its size, then the whole firmware, and runs
/// that under QEMU: (its stdout, the sizes per variant).
fn run_firmware() -> (String, Vec<Size>) {
    let sizes = VARIANTS
        .iter()
        .map(|v| (*v, elf_sizes(&build_firmware(v))))
        .collect();
    let elf = build_firmware("all");
    let start = Instant::now();
    let mut child = Command::new("qemu-system-arm")
        .args([
            "-machine",
            "mps2-an386",
            "-nographic",
            "-semihosting-config",
            "enable=on,target=native",
            "-icount",
            "shift=0",
            "-kernel",
        ])
        .arg(&elf)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("qemu-system-arm runs (`cargo xtask test` installs it; or apt-get install qemu-system-arm)");
    // a firmware that hangs is stopped after 5 minutes
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let out = child.wait_with_output().unwrap();
            let text = String::from_utf8_lossy(&out.stdout).to_string();
            assert!(
                status.success(),
                "the firmware's verdict is failure ({status}):\n{text}"
            );
            println!(
                "QEMU ran the firmware in {:.1} s",
                start.elapsed().as_secs_f64()
            );
            return (text, sizes);
        }
        if start.elapsed() > Duration::from_secs(300) {
            let _ = child.kill();
            panic!("the firmware did not finish within 300 s under QEMU");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn the_cortex_m4f_run_matches_the_host_bit_for_bit() {
    let (text, sizes) = run_firmware();
    let lines: Vec<&str> = text.lines().map(str::trim_end).collect();
    assert_eq!(
        lines.last(),
        Some(&"done"),
        "the firmware stopped early:\n{text}"
    );
    let target: Vec<&str> = lines
        .iter()
        .copied()
        .filter(|l| {
            !l.starts_with("calibrate")
                && !l.starts_with("cost")
                && !l.starts_with("stack")
                && *l != "done"
        })
        .collect();
    let host = host_lines();
    assert_eq!(target.len(), host.len(), "lines:\n{text}");
    for (t, h) in target.iter().zip(&host) {
        assert_eq!(t, h, "the Cortex-M4F and the host differ");
    }

    // instructions per tick: SysTick counts × the calibrated instructions per count
    let calib = lines
        .iter()
        .find_map(|l| l.strip_prefix("calibrate "))
        .map(|h| u64::from_str_radix(h, 16).unwrap())
        .expect("a calibration line");
    let per_count = 2_000_002.0 / calib as f64;
    // the board's SysTick runs at 25 MHz of a 1 GHz (one instruction per
    // ns) virtual clock: 40 instructions a count
    assert!(
        (per_count - 40.0f64).abs() < 0.1,
        "{per_count} instructions per SysTick count"
    );
    let mut costs = BTreeMap::new();
    for l in &lines {
        if let Some(rest) = l.strip_prefix("cost ") {
            let f: Vec<&str> = rest.split(' ').collect();
            let c = |h: &str| u64::from_str_radix(h, 16).unwrap() as f64 * per_count;
            costs.insert((f[0].to_string(), f[1].to_string()), (c(f[2]), c(f[3])));
        }
    }
    assert_eq!(costs.len(), 6);
    let mut stacks = BTreeMap::new();
    for l in &lines {
        if let Some(rest) = l.strip_prefix("stack ") {
            let f: Vec<&str> = rest.split(' ').collect();
            stacks.insert(
                (f[0].to_string(), f[1].to_string()),
                u64::from_str_radix(f[2], 16).unwrap(),
            );
        }
    }
    assert_eq!(stacks.len(), 6);
    // the target of the embedded issue: an f32 tick within 1 ms on a
    // 168 MHz Cortex-M4F (CPI 1.5) in at least one mode
    let best = MODES
        .iter()
        .map(|m| costs[&("f32".to_string(), m.name().to_string())].0 * CORES[0].2 / CORES[0].1)
        .fold(f64::INFINITY, f64::min);
    assert!(
        best < 1e-3,
        "the fastest f32 tick takes {:.2} ms at 168 MHz",
        best * 1e3
    );
    let report = report(&costs) + &memory(&sizes, &stacks);
    let out = root().join("target/firmware");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("report.md"), &report).unwrap();
    println!("{report}");
    // The counts depend on the compiler: held when measured with this one.
    // They also move a little with the checkout's path: cargo hashes a path
    // dependency outside the firmware's own workspace (riccati-runtime,
    // no-std-check) by its absolute path into the symbol names, and the
    // order those give LLVM changes its inlining (docs/benchmarks.md has
    // the figures at two paths). So the table is held to within 1 % of each
    // figure.
    let doc = std::fs::read_to_string(root().join("docs/benchmarks.md")).unwrap();
    tests::docs_block_near(
        "benchmarks.md",
        "firmware-table",
        &report,
        doc.contains(&rustc_version()),
        0.01,
    );
}

/// The estimate's assumptions: cycles per instruction on each core.
const CORES: [(&str, f64, f64); 2] = [
    ("Cortex-M4F at 168 MHz", 168e6, 1.5),
    ("Cortex-M7 at 480 MHz", 480e6, 1.0),
];

fn report(costs: &BTreeMap<(String, String), (f64, f64)>) -> String {
    let rustc = rustc_version();
    let mut t = format!(
        "Tracker on the cylindrical arm (the paper's x0 and x_d, default options), 2 000 ticks at 1 kHz under QEMU `-icount shift=0`, in f32 (the FPU's precision) and in f64 (software double precision); {rustc}.\n\n| scalar | mode | instructions per tick, median | max |"
    );
    for (name, _, cpi) in CORES {
        t.push_str(&format!(" {name} (CPI {cpi}): tick, median | max rate |"));
    }
    t.push_str("\n|---|---|---|---|");
    for _ in CORES {
        t.push_str("---|---|");
    }
    t.push('\n');
    for tag in ["f32", "f64"] {
        for mode in MODES {
            let name = mode.name();
            let (median, max) = costs[&(tag.to_string(), name.to_string())];
            t.push_str(&format!(
                "| {tag} | `{name}` | {:.0} k | {:.0} k |",
                median / 1e3,
                max / 1e3
            ));
            for (_, hz, cpi) in CORES {
                let tick = median * cpi / hz;
                t.push_str(&format!(
                    " {:.2} ms | {:.0} Hz |",
                    tick * 1e3,
                    hz / (max * cpi)
                ));
            }
            t.push('\n');
        }
    }
    t
}

/// The memory table: flash and static RAM of each variant's build, and
/// the stack's high-water mark in the whole firmware's run.
fn memory(sizes: &[Size], stacks: &BTreeMap<(String, String), u64>) -> String {
    let mut t = String::from(
        "\nMemory: flash and static RAM of a firmware holding only that part (the f32 and f64 modules of the cylindrical and planar arms, and for a tracker row its tracker beside them: the mode is a run-time option, so each build holds the code of all three), and the stack's high-water mark while that tracker ran (by painting; the whole firmware's stack, its own 8 KiB timing buffer included). The tracker allocates nothing: its RAM is its stack.\n\n| part | flash (KiB) | static RAM (B) | stack (KiB) |\n|---|---|---|---|\n",
    );
    for (v, (flash, ram)) in sizes {
        let stack = v
            .split_once('-')
            .and_then(|(p, m)| stacks.get(&(p.to_string(), m.to_string())))
            .map_or("–".to_string(), |s| format!("{:.1}", *s as f64 / 1024.0));
        t.push_str(&format!(
            "| {v} | {:.1} | {ram} | {stack} |\n",
            *flash as f64 / 1024.0
        ));
    }
    t
}

fn rustc_version() -> String {
    let out = Command::new(std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into()))
        .arg("--version")
        .output()
        .expect("rustc --version");
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}
