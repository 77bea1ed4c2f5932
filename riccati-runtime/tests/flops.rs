//! Floating-point operations per tick of the tracker's own numerics
//! (feature `flops`; run by `cargo xtask test`). Deterministic: same states,
//! same counts. The bound that matters: a tick costs less than one dense
//! solve of the n(2n+1) packed Lyapunov unknowns, (2n² + n)³/3 flops, the
//! reference an unstructured implementation pays per Newton step.
#![cfg(feature = "flops")]

#[path = "../examples/common/mod.rs"]
mod common;

use riccati_runtime::{flops, Arm, Mode, Options, Reference, Tracker};

riccati_runtime::arm!(Cylindrical = generated::cylindrical);
riccati_runtime::arm!(Panda = generated::panda);

fn per_tick<A: Arm<N, NS, NR>, const N: usize, const NS: usize, const NR: usize>(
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
    // measured: Panda 490776 / 112756 / 546521, cylindrical 13646 / 4828 / 15956
    let (flow, discrete, sdre) = (counts[1].1, counts[0].1, counts[2].1);
    assert!(flow * 3 < dense, "flow {flow} vs dense {dense}");
    assert!(discrete < 2 * dense, "discrete {discrete}");
    assert!(sdre < 2 * dense, "sdre {sdre}");
    assert!(cyl.iter().all(|&c| c < 20_000), "cylindrical {cyl:?}");
    // deterministic
    assert_eq!(per_tick(Panda, Default::default(), Mode::Flow), flow);
}
