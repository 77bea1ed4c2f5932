//! The state path every per-tick measurement follows (the timing in
//! `examples/tick_bench.rs` and the flop counts in `tests/flops.rs`), so the
//! two describe the same ticks.

/// The state at tick `k` (1 ms apart): a smooth path, so warm starts see
/// realistic changes from tick to tick.
pub fn state_at<const N: usize, const NS: usize>(k: usize) -> [f64; NS] {
    let t = k as f64 * 1e-3;
    core::array::from_fn(|i| {
        if i < N {
            0.3 + 0.5 * (t + i as f64).sin()
        } else {
            0.5 * (t + (i - N) as f64).cos()
        }
    })
}
