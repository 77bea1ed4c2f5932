//! Cost per tick: `Tracker::step` of every arm of `generated` in every mode
//! with the default options and both warm starts, each of 10 000 ticks timed
//! on its own along a moving path (so warm starts see realistic changes),
//! sleeping 2 ms every 50 ticks: median, p99 and max in µs, the Newton steps
//! per tick, beside the tick's stated worst case (`Tracker::flop_bound`, in
//! kflop), the number of degraded ticks, and the arm's generated
//! `riccati_rhs` (best of 5 batches, ns). Run by `cargo xtask bench`, or
//! `cargo run --release -p riccati-runtime --example tick_bench`. Built with
//! `--features flops`, it prints instead the floating-point operations per
//! tick of the tracker's own numerics, mean and max over 200 ticks, beside
//! the bound (deterministic; the generated functions it calls add the
//! operations of `state_matrices`, `gravity`, `mass_times`,
//! `coriolis_times` and, for `flow`/`sdre`, `riccati_rhs`/`control`, which
//! the op-count snapshot lists).

use std::hint::black_box;
use std::time::Instant;

mod common;

use riccati_runtime::{Arm, Mode, Options, Reference, Tracker, WarmStart};

fn time_ns(mut f: impl FnMut(usize), calls: usize) -> f64 {
    for k in 0..calls / 10 + 1 {
        f(k);
    }
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = Instant::now();
        for k in 0..calls {
            f(k);
        }
        best = best.min(start.elapsed().as_secs_f64() * 1e9 / calls as f64);
    }
    best
}

/// Ticks timed one by one along the path.
#[cfg(not(feature = "flops"))]
const TICKS: usize = 10_000;

/// (median, p99, max) of each tick's time in µs over [`TICKS`] ticks after
/// 500 warm-up ticks, the state moving along the path throughout.
#[cfg(not(feature = "flops"))]
fn tick_percentiles(mut f: impl FnMut(usize)) -> (f64, f64, f64) {
    for k in 0..500 {
        f(k);
    }
    let mut times: Vec<f64> = (500..500 + TICKS)
        .map(|k| {
            if k % 50 == 0 {
                // as a control loop sleeps between ticks (and under the
                // kernel's real-time throttling when run at that priority)
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
            let start = Instant::now();
            f(k);
            start.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(f64::total_cmp);
    (times[TICKS / 2], times[TICKS * 99 / 100], times[TICKS - 1])
}

fn bench<A, const N: usize, const NS: usize, const NR: usize>(
    arm: A,
    name: &str,
    params: A::Params,
    calls: usize,
) where
    A: Arm<N, NS, NR, Real = f64> + Copy,
{
    let x_at = common::state_at::<N, NS>;
    let r = Reference {
        x: [0.0; NS],
        qdd: [0.0; N],
    };
    let s = Tracker::new(arm, params, &x_at(0), Options::default())
        .expect("tracker")
        .riccati_packed();
    let rhs = time_ns(
        |k| {
            black_box(A::riccati_rhs(&params, &x_at(k % 1000), black_box(&s)));
        },
        calls * 20,
    );
    let runs = [
        (Mode::Discrete, WarmStart::Previous),
        (Mode::Discrete, WarmStart::Extrapolated),
        (Mode::Flow, WarmStart::Extrapolated),
        (Mode::Sdre, WarmStart::Previous),
        (Mode::Sdre, WarmStart::Extrapolated),
    ];
    for (mode, warm_start) in runs {
        let options = Options {
            mode,
            warm_start,
            ..Options::default()
        };
        // Flow has no Newton iteration, so no warm start to name
        let start = match (mode, warm_start) {
            (Mode::Flow, _) => "–",
            (_, WarmStart::Previous) => "previous",
            (_, WarmStart::Extrapolated) => "extrapolated",
        };
        let mut t = Tracker::new(arm, params, &x_at(0), options).expect("tracker");
        let bound = Tracker::<A, N, NS, NR>::tick_flop_bound(&options) as f64 / 1e3;
        #[cfg(not(feature = "flops"))]
        {
            let _ = calls;
            let mut degraded = 0usize;
            let mut newton = 0u64;
            let mut one_step = 0usize;
            let (median, p99, max) = tick_percentiles(|k| {
                let step = t.step(&x_at(k), &r, 1e-3).expect("step");
                if k >= 500 {
                    degraded += step.degraded.is_some() as usize;
                    newton += u64::from(step.newton_steps);
                    one_step += (step.newton_steps == 1) as usize;
                }
                black_box(step);
            });
            let (steps, single) = if mode == Mode::Flow {
                ("–".to_string(), "–".to_string())
            } else {
                (
                    format!("{:.2}", newton as f64 / TICKS as f64),
                    format!("{:.1}", 100.0 * one_step as f64 / TICKS as f64),
                )
            };
            println!(
                "| {name} | {N} | {} | {start} | {median:.1} | {p99:.1} | {max:.1} | {bound:.0} | {degraded} | {steps} | {single} | {rhs:.0} |",
                mode.name()
            );
        }
        #[cfg(feature = "flops")]
        {
            let _ = (calls, rhs);
            let mut worst = 0u64;
            let mut total = 0u64;
            let ticks = 200;
            for k in 1..=ticks {
                let before = riccati_runtime::flops();
                t.step(&x_at(k), &r, 1e-3).expect("step");
                let n = riccati_runtime::flops() - before;
                worst = worst.max(n);
                total += n;
            }
            println!(
                "| {name} | {N} | {} | {start} | {:.0} | {worst} | {bound:.0} |",
                mode.name(),
                total as f64 / ticks as f64
            );
        }
    }
}

/// Calls per batch of the `riccati_rhs` timing, by the arm's size.
fn calls_for(dof: usize) -> usize {
    match dof {
        0..=4 => 2000,
        5..=6 => 100,
        _ => 50,
    }
}

/// Every arm of the `generated` crate (the shipped ones here; a user's arm
/// file in the workspace `cargo xtask bench --model FILE` builds).
macro_rules! ticks {
    ($($t:ident = $m:ident),* $(,)?) => {
        $(riccati_runtime::arm!($t = generated::$m);)*
        fn bench_all() {
            $(bench($t, stringify!($m), Default::default(), calls_for(generated::$m::DOF));)*
        }
    };
}
generated::for_each_arm!(ticks);

fn main() {
    #[cfg(feature = "flops")]
    {
        println!("| arm | DOF | mode | warm start | flops/tick, mean | flops/tick, max | bound (kflop) |");
        println!("|---|---|---|---|---|---|---|");
    }
    #[cfg(not(feature = "flops"))]
    {
        println!("| arm | DOF | mode | warm start | median (µs) | p99 (µs) | max (µs) | bound (kflop) | degraded ticks | Newton steps/tick | one-step ticks (%) | riccati_rhs (ns) |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    }
    bench_all();
}
