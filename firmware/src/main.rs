//! The tracker on a Cortex-M4F, under QEMU (`mps2-an386`) with
//! semihosting: the closed loop of `no_std_check::demo` in every mode, in
//! f32 (the FPU's precision) and in f64 (software double), and the f32 and
//! f64 generated modules, each printed as the bits of its
//! values so that the host test (`xtask/tests/firmware.rs`) compares them
//! with the host's run of the same code.
//!
//! Its `unsafe`: the panic handler below, and the stack painting's
//! volatile accesses to free RAM.
//!
//! No panic path survives: the panic handler calls a function that does
//! not exist, so a bounds check or an unwrap left anywhere in what the
//! firmware reaches fails the link (the `no-panic` technique).
//!
//! Each tracker step is timed by SysTick, clocked at the board's 25 MHz
//! SYSCLK. Under `-icount shift=0` QEMU retires exactly one instruction
//! per nanosecond of virtual time, so one SysTick count is 40
//! instructions: the instruction counts are deterministic.
//!
//! Output lines (all numbers hexadecimal bits):
//! `calibrate COUNTS` (SysTick counts of 2 000 002 instructions),
//! `f32 NAME v..` and `f64 NAME v..` (module values), then per precision
//! (f32, f64) and mode `state P MODE K x0..x5 u0..u2`, `final P MODE
//! x0..x5`, `stack P MODE bytes` (the stack's high-water mark, by
//! painting), `cost P MODE median max` (SysTick counts per step), then
//! `done`. Exit status 0 when every run completed.

#![no_std]
#![no_main]

use core::panic::PanicInfo;

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug::{self, EXIT_FAILURE, EXIT_SUCCESS};
use cortex_m_semihosting::hio;
use no_std_check::demo::{self, Cylindrical, Cylindrical32, Plant, MODES};

/// What this build holds (build.rs): `all`, `modules`, or one
/// `PRECISION-MODE` beside the modules.
const VARIANT: &str = env!("FIRMWARE_VARIANT");

/// Whether this build runs the tracker of `precision` in `mode`.
fn selected(precision: &str, mode: &str) -> bool {
    if VARIANT == "all" {
        return true;
    }
    let v = VARIANT.as_bytes();
    let (p, m) = (precision.as_bytes(), mode.as_bytes());
    v.len() == p.len() + 1 + m.len()
        && v.starts_with(p)
        && v.ends_with(m)
        && v.get(p.len()) == Some(&b'-')
}

/// Ticks of each closed loop: 2 s at 1 kHz.
const TICKS: usize = 2000;

/// The ticks whose state and torque are printed.
const PRINTED: [usize; 6] = [0, 1, 10, 100, 1000, TICKS - 1];

extern "Rust" {
    /// Defined nowhere: referencing it from the panic handler makes any
    /// reachable panic a link error.
    fn rust_panicked_link_error() -> !;
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    // SAFETY: never called in a firmware that links (the symbol does not
    // exist, so one that can reach this handler does not link).
    unsafe { rust_panicked_link_error() }
}

/// The word the free stack is painted with.
const PAINT: u32 = 0x5a5a_c3c3;

/// How far below the stack pointer the painting reaches (the tracker of a
/// 3-joint arm uses a few KiB; a 7-joint one tens).
const PAINTED: usize = 256 * 1024;

/// Paints the free stack below the current stack pointer; returns the
/// painted range's lowest address.
fn paint_stack() -> usize {
    let sp = cortex_m::register::msp::read() as usize;
    // keep clear of this function's own frame
    let top = (sp - 512) & !3;
    let bottom = top - PAINTED;
    let mut p = bottom;
    while p < top {
        // SAFETY: [bottom, top) lies in the RAM below the stack pointer
        // (4 MiB at 0x2000_0000, static data 4 bytes), unused by any live
        // frame; u32-aligned
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
    bottom
}

/// The bytes of stack used since [`paint_stack`]: from the top of RAM
/// down to the lowest word no longer painted.
fn stack_used(bottom: usize) -> usize {
    let top_of_ram = 0x2000_0000usize + 4 * 1024 * 1024;
    let mut p = bottom;
    // SAFETY: reads of the same painted range, u32-aligned
    while p < top_of_ram && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    top_of_ram - p
}

/// A line buffer written to the host in one semihosting call.
struct Line {
    buf: [u8; 512],
    len: usize,
}

impl Line {
    fn new(tag: &str) -> Line {
        let mut l = Line {
            buf: [0; 512],
            len: 0,
        };
        l.text(tag);
        l
    }

    fn text(&mut self, s: &str) {
        for &b in s.as_bytes() {
            if self.len < self.buf.len() {
                self.buf[self.len] = b;
                self.len += 1;
            }
        }
    }

    fn values<T: Bits>(&mut self, v: &[T]) {
        for x in v {
            let (b, d) = x.bits();
            self.hex(b, d);
        }
    }

    fn hex(&mut self, v: u64, digits: usize) {
        self.text(" ");
        for k in (0..digits).rev() {
            let d = ((v >> (4 * k)) & 0xf) as u8;
            let c = if d < 10 { b'0' + d } else { b'a' + d - 10 };
            if self.len < self.buf.len() {
                self.buf[self.len] = c;
                self.len += 1;
            }
        }
    }

    fn send(mut self, out: &mut Option<hio::HostStream>) {
        self.text("\n");
        if let Some(o) = out {
            let n = self.len.min(self.buf.len());
            let _ = o.write_all(self.buf.get(..n).unwrap_or(&[]));
        }
    }
}

/// The SysTick counts elapsed since `start` (it counts down, 24 bits).
fn elapsed(start: u32) -> u32 {
    start.wrapping_sub(SYST::get_current()) & 0x00ff_ffff
}

/// The median (the lower one of an even count) and the largest of `c`,
/// by bisection on the value (core's sorts keep a panic path).
fn median_max(c: &[u32]) -> (u32, u32) {
    let max = c.iter().copied().max().unwrap_or(0);
    let want = c.len().div_ceil(2);
    let (mut lo, mut hi) = (0u32, max);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if c.iter().filter(|&&v| v <= mid).count() >= want {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    (lo, max)
}

/// The generated modules at one state: f32 and f64 cylindrical, planar2.
fn modules(out: &mut Option<hio::HostStream>) {
    let v = demo::module_values();
    put(out, "f64 cylindrical_riccati_rhs", &v.cylindrical_rhs);
    put(out, "f32 cylindrical_riccati_rhs", &v.cylindrical_rhs_f32);
    put(out, "f32 cylindrical_control", &v.cylindrical_control_f32);
    put(out, "f64 planar2_dynamics", &v.planar2_dynamics);
    put(out, "f32 planar2_dynamics", &v.planar2_dynamics_f32);
}

/// One line `TAG v..` of values' bits.
fn put<T: Bits>(out: &mut Option<hio::HostStream>, tag: &str, values: &[T]) {
    let mut l = Line::new(tag);
    l.values(values);
    l.send(out);
}

/// A scalar printed as the bits of its value.
trait Bits: Copy {
    /// `(bits, hex digits)`.
    fn bits(self) -> (u64, usize);
}
impl Bits for f64 {
    fn bits(self) -> (u64, usize) {
        (self.to_bits(), 16)
    }
}
impl Bits for f32 {
    fn bits(self) -> (u64, usize) {
        (u64::from(self.to_bits()), 8)
    }
}

/// The closed loop of `arm` in every mode: the printed ticks, the final
/// state and the cost per step; false when a run failed.
fn run_arm<A: Plant>(arm: A, precision: &str, out: &mut Option<hio::HostStream>) -> bool
where
    A::Real: Bits,
{
    let mut ok = true;
    for mode in MODES {
        let name = mode.name();
        if !selected(precision, name) {
            continue;
        }
        let mut costs = [0u32; TICKS];
        let mut k_step = 0usize;
        let painted = paint_stack();
        let result = demo::closed_loop(
            arm,
            mode,
            TICKS,
            |step| {
                let start = SYST::get_current();
                let r = step();
                if let Some(c) = costs.get_mut(k_step) {
                    *c = elapsed(start);
                }
                k_step += 1;
                r
            },
            |k, x, st| {
                if PRINTED.contains(&k) {
                    let mut l = Line::new("state ");
                    l.text(precision);
                    l.text(" ");
                    l.text(name);
                    l.hex(k as u64, 4);
                    l.values(x);
                    l.values(&st.u);
                    l.send(out);
                }
            },
        );
        let mut l = match result {
            Ok(x) => {
                let mut l = Line::new("final ");
                l.text(precision);
                l.text(" ");
                l.text(name);
                l.values(&x);
                l
            }
            Err(_) => {
                ok = false;
                let mut l = Line::new("failed ");
                l.text(precision);
                l.text(" ");
                l.text(name);
                l
            }
        };
        l.send(out);
        let mut s = Line::new("stack ");
        s.text(precision);
        s.text(" ");
        s.text(name);
        s.hex(stack_used(painted) as u64, 8);
        s.send(out);
        let (median, max) = median_max(&costs);
        l = Line::new("cost ");
        l.text(precision);
        l.text(" ");
        l.text(name);
        l.hex(u64::from(median), 8);
        l.hex(u64::from(max), 8);
        l.send(out);
    }
    ok
}

#[entry]
fn main() -> ! {
    let mut out = hio::hstdout().ok();
    let mut ok = false;
    if let Some(mut cp) = cortex_m::Peripherals::take() {
        cp.SYST.set_clock_source(SystClkSource::Core);
        cp.SYST.set_reload(0x00ff_ffff);
        cp.SYST.clear_current();
        cp.SYST.enable_counter();
        // 1 000 001 iterations of `subs; bne`: 2 000 002 instructions
        let start = SYST::get_current();
        cortex_m::asm::delay(1_000_000);
        let mut l = Line::new("calibrate");
        l.hex(u64::from(elapsed(start)), 8);
        l.send(&mut out);
        modules(&mut out);
        ok = run_arm(Cylindrical32, "f32", &mut out);
        ok &= run_arm(Cylindrical, "f64", &mut out);
    }
    Line::new("done").send(&mut out);
    debug::exit(if ok { EXIT_SUCCESS } else { EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}
