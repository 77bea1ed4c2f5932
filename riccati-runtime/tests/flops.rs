//! Floating-point operations per tick of the tracker's own numerics
//! (feature `flops`; run by `cargo xtask test`). Deterministic: same states,
//! same counts. The bound that matters: a tick costs less than one dense
//! solve of the n(2n+1) packed Lyapunov unknowns, (2n² + n)³/3 flops, the
//! reference an unstructured implementation pays per Newton step.
#![cfg(feature = "flops")]
// Index loops over small matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

#[path = "../examples/common/mod.rs"]
mod common;
mod linear;

use linear::{Lin, LinParams};
use riccati_runtime::{flops, Arm, Mode, Options, Reference, Tracker, MAX_DOUBLINGS, MAX_NEWTON};

riccati_runtime::arm!(Cylindrical = generated::cylindrical);
riccati_runtime::arm!(Panda = generated::panda);

fn per_tick<A: Arm<N, NS, NR, Real = f64>, const N: usize, const NS: usize, const NR: usize>(
    arm: A,
    params: A::Params,
    mode: Mode,
) -> u64 {
    let x_at = common::state_at::<N, NS>;
    let r = Reference {
        x: [0.0; NS],
        qdd: [0.0; N],
    };
    let mut t = Tracker::new(
        arm,
        params,
        &x_at(0),
        Options {
            mode,
            ..Options::default()
        },
    )
    .unwrap();
    let ticks = 50;
    let before = flops();
    for k in 1..=ticks {
        t.step(&x_at(k), &r, 1e-3).unwrap();
    }
    (flops() - before) / ticks as u64
}

#[test]
fn panda_ticks_cost_less_than_one_dense_lyapunov_solve() {
    let n = 7u64;
    let dense = (2 * n * n + n).pow(3) / 3;
    // one test, so no other test's ticks run on the shared counter meanwhile
    let mut counts = vec![];
    for mode in [Mode::Discrete, Mode::Flow, Mode::Sdre] {
        counts.push((mode, per_tick(Panda, Default::default(), mode)));
    }
    let cyl: Vec<u64> = [Mode::Discrete, Mode::Flow, Mode::Sdre]
        .iter()
        .map(|&m| per_tick(Cylindrical, Default::default(), m))
        .collect();
    eprintln!("Panda discrete / flow / sdre {counts:?}, cylindrical {cyl:?}, dense {dense}");
    // every mode below one dense solve (the extrapolated warm start ends
    // most of these 50 ticks after one Newton step)
    for (mode, count) in &counts {
        assert!(*count < dense, "{} {count} vs dense {dense}", mode.name());
    }
    assert!(cyl.iter().all(|&c| c < 20_000), "cylindrical {cyl:?}");
    // deterministic
    assert_eq!(per_tick(Panda, Default::default(), Mode::Flow), counts[1].1);
}

/// Ticks of `t` at the states `x_at(k)`; panics if one counts more than the
/// tracker's stated bound. Returns the largest count.
fn worst_tick<A: Arm<N, NS, NR, Real = f64>, const N: usize, const NS: usize, const NR: usize>(
    t: &mut Tracker<A, N, NS, NR>,
    x_at: impl Fn(usize) -> [f64; NS],
    ticks: usize,
    dt: f64,
) -> u64 {
    let r = Reference {
        x: [0.0; NS],
        qdd: [0.0; N],
    };
    let bound = t.flop_bound();
    let mut worst = 0;
    for k in 0..ticks {
        let before = flops();
        let _ = t.step(&x_at(k), &r, dt);
        let n = flops() - before;
        assert!(
            n <= bound,
            "{:?}: tick {k} took {n} > {bound} flops",
            t.options().mode
        );
        worst = worst.max(n);
    }
    worst
}

/// An unstable joint that no input reaches (a tick's solve runs to its
/// bounds and fails), for N = 2.
fn unreachable() -> LinParams<2, 4> {
    let mut a = [[0.0; 4]; 4];
    a[0][2] = 1.0;
    a[1][3] = 1.0;
    a[3][1] = 4.0;
    let mut q = [[0.0; 4]; 4];
    for i in 0..4 {
        q[i][i] = 1.0;
    }
    LinParams {
        a,
        b: [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 0.0]],
        q,
        r: [[1.0, 0.0], [0.0, 1.0]],
    }
}

#[test]
fn no_tick_exceeds_its_stated_bound() {
    // the caps: any larger bound counts as the cap
    let huge = Options::<7> {
        max_doublings: usize::MAX,
        max_newton: usize::MAX,
        ..Options::default()
    };
    assert_eq!(huge.doublings(), MAX_DOUBLINGS);
    assert_eq!(huge.newton(), MAX_NEWTON);
    for mode in [Mode::Discrete, Mode::Flow, Mode::Sdre] {
        let o = Options { mode, ..huge };
        // on the arms, along a moving path, with the largest bounds
        let mut t =
            Tracker::new(Panda, Default::default(), &common::state_at::<7, 14>(0), o).unwrap();
        let panda = worst_tick(&mut t, common::state_at::<7, 14>, 30, 1e-3);
        let mut t = Tracker::new(
            Cylindrical,
            Default::default(),
            &common::state_at::<3, 6>(0),
            Options {
                mode,
                max_doublings: usize::MAX,
                max_newton: usize::MAX,
                ..Options::default()
            },
        )
        .unwrap();
        let cyl = worst_tick(&mut t, common::state_at::<3, 6>, 30, 1e-3);
        // chord steps that fail, then Newton: warm ticks with a kept
        // factorization, then jumps along the path (of 10 ticks: much
        // longer ones change the balancing, and then no chord is tried)
        if mode != Mode::Flow {
            let r = Reference {
                x: [0.0; 6],
                qdd: [0.0; 3],
            };
            let x_at = |k: usize| common::state_at::<3, 6>(if k < 10 { k } else { 10 * k });
            let bound = t.flop_bound();
            let o3 = Options::<3> {
                mode,
                max_doublings: usize::MAX,
                max_newton: usize::MAX,
                ..Options::default()
            };
            let mut t = Tracker::new(Cylindrical, Default::default(), &x_at(0), o3).unwrap();
            let mut failed_chord = 0;
            for k in 1..20 {
                let before = flops();
                let step = t.step(&x_at(k), &r, 1e-3).unwrap();
                let n = flops() - before;
                assert!(n <= bound, "{mode:?}: tick {k} took {n} > {bound} flops");
                failed_chord += (step.chord_steps > 0 && step.newton_steps > 0) as usize;
            }
            assert!(failed_chord > 0, "{mode:?}: no chord failed on the jumps");
        }
        // down the failing paths: a tracker whose model becomes
        // unstabilizable (every solve runs to its bounds, then the tick
        // degrades), at several rates
        let mut good = unreachable();
        good.b[3][1] = 1.0;
        let lo = Options::<2> {
            mode,
            max_doublings: usize::MAX,
            max_newton: usize::MAX,
            ..Options::default()
        };
        let mut t = Tracker::new(Lin::<2, 4, 10>, good, &[0.0; 4], lo).unwrap();
        t.set_params(unreachable()).unwrap();
        let failing: u64 = [1e-6, 1e-3, 0.1]
            .iter()
            .map(|&dt| worst_tick(&mut t, |k| [0.1 * k as f64, 0.0, 0.0, 0.0], 5, dt))
            .max()
            .unwrap();
        let bound = Tracker::<Lin<2, 4, 10>, 2, 4, 10>::tick_flop_bound(&lo);
        eprintln!(
            "{mode:?}: Panda worst {panda} of {}, cylindrical {cyl}, failing 2-DOF {failing} of {bound}",
            Tracker::<Panda, 7, 14, 105>::tick_flop_bound(&o)
        );
    }
}
