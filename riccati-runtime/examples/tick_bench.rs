//! Cost per tick: `Tracker::step` of every committed arm in every mode, in
//! ns per call, beside the arm's generated `riccati_rhs`, measured in one
//! run (run by `cargo xtask bench`; `cargo run --release -p riccati-runtime
//! --example tick_bench`). Each tick is at a state moving along a smooth
//! path, so warm starts see realistic changes. Prints a markdown table with,
//! for scale, the flops of one dense solve of the n(2n+1) packed Lyapunov
//! unknowns ((2n² + n)³/3). Built with `--features flops`, it prints
//! instead the floating-point operations per tick of the tracker's own
//! numerics (deterministic; the generated functions it calls add the
//! operations of `state_matrices`, `gravity`, `mass_matrix`,
//! `coriolis_matrix` and, for `flow`/`sdre`, `riccati_rhs`/`control`,
//! which the op-count snapshot lists).

use std::hint::black_box;
use std::time::Instant;

mod common;

use riccati_runtime::{Arm, Mode, Options, Reference, Tracker};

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

fn bench<A, const N: usize, const NS: usize, const NR: usize>(
    arm: A,
    name: &str,
    params: A::Params,
    calls: usize,
) where
    A: Arm<N, NS, NR> + Copy,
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
    let n = N as f64;
    let dense = (2.0 * n * n + n).powi(3) / 3.0;
    let mut cells = Vec::new();
    for mode in [Mode::Discrete, Mode::Flow, Mode::Sdre] {
        let mut t = Tracker::new(
            arm,
            params,
            &x_at(0),
            Options {
                mode,
                ..Options::default()
            },
        )
        .expect("tracker");
        #[cfg(not(feature = "flops"))]
        let ns = time_ns(
            |k| {
                black_box(t.step(&x_at(k % 1000), &r, 1e-3).expect("step"));
            },
            calls,
        );
        #[cfg(feature = "flops")]
        let ns = {
            let _ = calls;
            let ticks = 200;
            let before = riccati_runtime::flops();
            for k in 1..=ticks {
                t.step(&x_at(k), &r, 1e-3).expect("step");
            }
            (riccati_runtime::flops() - before) as f64 / ticks as f64
        };
        cells.push(format!("{:.0}", ns));
    }
    println!(
        "| {name} | {N} | {} | {} | {} | {rhs:.0} | {:.1} |",
        cells[0],
        cells[1],
        cells[2],
        dense / 1e3
    );
}

riccati_runtime::arm!(Cylindrical = generated::cylindrical);
riccati_runtime::arm!(Planar2 = generated::planar2);
riccati_runtime::arm!(Scara = generated::scara);
riccati_runtime::arm!(Tilted2 = generated::tilted2);
riccati_runtime::arm!(Puma560 = generated::puma560);
riccati_runtime::arm!(Ur5 = generated::ur5);
riccati_runtime::arm!(Z1 = generated::z1);
riccati_runtime::arm!(Panda = generated::panda);

fn main() {
    #[cfg(feature = "flops")]
    println!("| arm | DOF | flops/tick, discrete | flops/tick, flow | flops/tick, sdre | riccati_rhs (ns) | dense Lyapunov solve (kflop) |");
    #[cfg(not(feature = "flops"))]
    println!("| arm | DOF | step, discrete (ns) | step, flow (ns) | step, sdre (ns) | riccati_rhs (ns) | dense Lyapunov solve (kflop) |");
    println!("|---|---|---|---|---|---|---|");
    bench(Cylindrical, "cylindrical", Default::default(), 2000);
    bench(Planar2, "planar2", Default::default(), 2000);
    bench(Scara, "scara", Default::default(), 2000);
    bench(Tilted2, "tilted2", Default::default(), 2000);
    bench(Puma560, "puma560", Default::default(), 100);
    bench(Ur5, "ur5", Default::default(), 100);
    bench(Z1, "z1", Default::default(), 100);
    bench(Panda, "panda", Default::default(), 50);
}
