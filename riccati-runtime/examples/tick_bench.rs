//! Cost per tick: `Tracker::step` of every arm of `generated` in every mode
//! with the default options and both warm starts, each of 10 000 ticks timed
//! on its own along a moving path (so warm starts see realistic changes)
//! back to back, then 2 000 more in an emulated 1 kHz loop (sleeping to the
//! start of each period): median, p99 and max in µs, the Newton steps per
//! tick, beside the tick's stated worst case (`Tracker::flop_bound`, in
//! kflop), the number of degraded ticks, and the arm's generated
//! `riccati_rhs` (best of 5 batches, ns). Run by `cargo xtask bench`, or
//! `cargo run --release -p riccati-runtime --example tick_bench`. Built with
//! `--features flops`, it prints instead the floating-point operations per
//! tick of the tracker's own numerics, mean and max over 200 ticks, beside
//! the bound (deterministic; the generated functions it calls add the
//! operations of `state_matrices`, `gravity` and `mass_times`, which the
//! op-count snapshot lists; with the observer on, `inverse_dynamics`).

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

#[cfg(not(feature = "flops"))]
#[path = "common/timing.rs"]
mod timing;
#[cfg(not(feature = "flops"))]
use timing::{percentiles, tick_times, LOOP_TICKS, TICKS, WARM_UP};

/// What one tracker's ticks did: degraded ticks, Newton steps, one-step
/// ticks, chord steps.
#[cfg(not(feature = "flops"))]
#[derive(Default)]
struct Work {
    degraded: usize,
    newton: u64,
    one_step: usize,
    chord: u64,
}

#[cfg(not(feature = "flops"))]
impl Work {
    fn count<const N: usize>(&mut self, step: &riccati_runtime::Step<N>) {
        self.degraded += step.degraded.is_some() as usize;
        self.newton += u64::from(step.newton_steps);
        self.one_step += (step.newton_steps == 1) as usize;
        self.chord += u64::from(step.chord_steps);
    }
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
    // the states are computed before any call is timed
    let states: Vec<[f64; NS]> = (0..1000).map(x_at).collect();
    let rhs = time_ns(
        |k| {
            black_box(A::riccati_rhs(&params, &states[k % 1000], black_box(&s)));
        },
        calls * 20,
    );
    let _ = (calls, rhs);
    // Flow has no Newton iteration, so no warm start to compare
    let runs: [(Mode, &[WarmStart]); 3] = [
        (
            Mode::Discrete,
            &[WarmStart::Previous, WarmStart::Extrapolated],
        ),
        (Mode::Flow, &[WarmStart::Extrapolated]),
        (Mode::Sdre, &[WarmStart::Previous, WarmStart::Extrapolated]),
    ];
    for (mode, starts) in runs {
        let options: Vec<Options<N>> = starts
            .iter()
            .map(|&warm_start| Options {
                mode,
                warm_start,
                ..Options::default()
            })
            .collect();
        let label = |w: WarmStart| match (mode, w) {
            (Mode::Flow, _) => "–",
            (_, WarmStart::Previous) => "previous",
            (_, WarmStart::Extrapolated) => "extrapolated",
        };
        let mut trackers: Vec<Tracker<A, N, NS, NR>> = options
            .iter()
            .map(|o| Tracker::new(arm, params, &x_at(0), *o).expect("tracker"))
            .collect();
        #[cfg(not(feature = "flops"))]
        {
            let path: Vec<[f64; NS]> = (0..WARM_UP + TICKS + LOOP_TICKS).map(x_at).collect();
            let path = &path;
            let mut work: Vec<Work> = trackers.iter().map(|_| Work::default()).collect();
            let mut closures: Vec<Box<dyn FnMut(usize) + '_>> = trackers
                .iter_mut()
                .zip(work.iter_mut())
                .map(|(t, w)| {
                    Box::new(move |k: usize| {
                        let step = t.step(&path[k], &r, 1e-3).expect("step");
                        if k >= WARM_UP {
                            w.count(&step);
                        }
                        black_box(step);
                    }) as Box<dyn FnMut(usize)>
                })
                .collect();
            let mut refs: Vec<&mut dyn FnMut(usize)> = closures
                .iter_mut()
                .map(|c| c.as_mut() as &mut dyn FnMut(usize))
                .collect();
            let times = tick_times(&mut refs);
            drop(refs);
            drop(closures);
            let timed = (TICKS + LOOP_TICKS) as f64;
            for (((hot, looped), w), o) in times.into_iter().zip(&work).zip(&options) {
                let (median, p99, max) = percentiles(hot);
                let (loop_median, loop_p99, _) = percentiles(looped);
                let bound = Tracker::<A, N, NS, NR>::tick_flop_bound(o) as f64 / 1e3;
                // Flow takes neither Newton nor chord steps
                let per = |v: f64, d: usize| match mode {
                    Mode::Flow => "–".to_string(),
                    _ => format!("{:.d$}", v / timed),
                };
                let (steps, chord) = (per(w.newton as f64, 2), per(w.chord as f64, 2));
                let single = per(100.0 * w.one_step as f64, 1);
                println!(
                    "| {name} | {N} | {} | {} | {median:.1} | {p99:.1} | {max:.1} | {loop_median:.1} | {loop_p99:.1} | {bound:.0} | {} | {steps} | {single} | {chord} | {rhs:.0} |",
                    mode.name(),
                    label(o.warm_start),
                    w.degraded
                );
            }
        }
        #[cfg(feature = "flops")]
        for (t, o) in trackers.iter_mut().zip(&options) {
            let bound = Tracker::<A, N, NS, NR>::tick_flop_bound(o) as f64 / 1e3;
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
                "| {name} | {N} | {} | {} | {:.0} | {worst} | {bound:.0} |",
                mode.name(),
                label(o.warm_start),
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
        println!("| arm | DOF | mode | warm start | median (µs) | p99 (µs) | max (µs) | 1 kHz loop: median (µs) | 1 kHz loop: p99 (µs) | bound (kflop) | degraded ticks | Newton steps/tick | one-step ticks (%) | chord steps/tick | riccati_rhs (ns) |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    }
    bench_all();
}
