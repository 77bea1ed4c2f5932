//! The per-tick timing shared by `examples/tick_bench.rs` and the
//! baseline comparison (`bench/tick-baseline`): the same ticks, warm-up,
//! rests and emulated 1 kHz loop for both.

use std::time::Instant;

/// Ticks run before any is timed.
pub const WARM_UP: usize = 500;

/// Ticks timed one by one along the path, back to back.
pub const TICKS: usize = 10_000;

/// Ticks timed in the emulated 1 kHz loop.
pub const LOOP_TICKS: usize = 2_000;

/// (median, p99, max) of sorted times.
pub fn percentiles(mut times: Vec<f64>) -> (f64, f64, f64) {
    times.sort_by(f64::total_cmp);
    let n = times.len();
    (times[n / 2], times[n * 99 / 100], times[n - 1])
}

/// Each tick's time in µs, for every variant in `fs` (a tick `f(k)` at
/// path index k), the variants interleaved tick by tick so that a change of
/// the machine's speed during the run reaches them alike: [`WARM_UP`] warm-up ticks,
/// then [`TICKS`] ticks back to back (resting 10 ms after each 100 ms of
/// work, which keeps a run at real-time priority under the kernel's
/// real-time throttling: 950 ms of every second, after which a busy loop is
/// stopped for 50 ms), then [`LOOP_TICKS`] ticks as a 1 kHz control loop
/// runs them, each at the start of its own 1 ms period after sleeping
/// through the rest of the last one (so each starts with whatever the sleep
/// left of the caches and the clock; the variants take turns by period).
/// The state moves along the path throughout. Returns, per variant, the
/// back-to-back times and the loop's.
pub fn tick_times(fs: &mut [&mut dyn FnMut(usize)]) -> Vec<(Vec<f64>, Vec<f64>)> {
    use std::time::Duration;
    let mut out: Vec<(Vec<f64>, Vec<f64>)> = back_to_back_times(fs)
        .into_iter()
        .map(|hot| (hot, Vec::new()))
        .collect();
    let period = Duration::from_millis(1);
    let mut next = Instant::now() + period;
    for k in WARM_UP + TICKS..WARM_UP + TICKS + LOOP_TICKS {
        for (i, f) in fs.iter_mut().enumerate() {
            if let Some(rest) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(rest);
            }
            next += period;
            let start = Instant::now();
            f(k);
            out[i].1.push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    out
}

/// The first two parts of [`tick_times`] alone: [`WARM_UP`] ticks, then
/// [`TICKS`] timed back to back with its rests, the variants interleaved
/// tick by tick. Returns each variant's times in µs.
pub fn back_to_back_times(fs: &mut [&mut dyn FnMut(usize)]) -> Vec<Vec<f64>> {
    use std::time::Duration;
    let v = fs.len();
    let mut out = vec![Vec::new(); v];
    for k in 0..WARM_UP {
        for f in fs.iter_mut() {
            f(k);
        }
    }
    let mut busy = Instant::now();
    for k in WARM_UP..WARM_UP + TICKS {
        if busy.elapsed() > Duration::from_millis(100) {
            std::thread::sleep(Duration::from_millis(10));
            busy = Instant::now();
        }
        for j in 0..v {
            // the order rotates, so neither variant always runs second
            let i = (j + k) % v;
            let start = Instant::now();
            (fs[i])(k);
            out[i].push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    out
}
