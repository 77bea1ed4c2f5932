//! The extrapolated warm start ([`WarmStart::Extrapolated`]) against the
//! previous-solution one and against the fully converged solution of the
//! same equation by the tracker's other algorithm (the doubling algorithm,
//! `max_newton: 0`, which ignores every warm start), tick by tick along the
//! path of `examples/tick_bench.rs`, with and without noise on the state.
//!
//! What it holds: on the smooth path the extrapolated start ends nearly
//! every tick after one Newton step, with gains no further from the
//! converged ones than the previous-solution start's (or within 1e-10);
//! on a noisy path (where the extrapolation is worse than the previous
//! solution) every tick still succeeds and the gains stay within the
//! stopping rule's error. The measured table is docs/generated-api.md's
//! `warm-start-table`.

use riccati_runtime::{Arm, Mode, Options, Reference, Tracker, WarmStart};

#[path = "../../riccati-runtime/examples/common/mod.rs"]
mod common;

riccati_runtime::arm!(Cylindrical = generated::cylindrical);
riccati_runtime::arm!(Panda = generated::panda);
riccati_runtime::arm!(Ur5 = generated::ur5);

/// max |a − b| / max |b|.
fn rel<const N: usize, const NS: usize>(a: &[[f64; NS]; N], b: &[[f64; NS]; N]) -> f64 {
    let d = a
        .iter()
        .flatten()
        .zip(b.iter().flatten())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    d / b.iter().flatten().fold(0.0f64, |m, y| m.max(y.abs()))
}

/// The path, with uniform noise of width `noise` on every component
/// (a fixed linear congruential sequence, so the test is deterministic).
fn path<const N: usize, const NS: usize>(ticks: usize, noise: f64) -> Vec<[f64; NS]> {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    (0..=ticks)
        .map(|k| {
            let mut x = common::state_at::<N, NS>(k);
            for v in x.iter_mut() {
                seed = seed
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                *v += noise * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
            }
            x
        })
        .collect()
}

/// Per warm start (previous, extrapolated): the largest relative gain
/// error against the converged solution from tick 4 on, and the mean
/// Newton and chord steps per tick from tick 4 on.
struct Run {
    error: [f64; 2],
    steps: [f64; 2],
    chord: [f64; 2],
}

fn run<A, const N: usize, const NS: usize, const NR: usize>(
    arm: A,
    mode: Mode,
    noise: f64,
    ticks: usize,
) -> Run
where
    A: Arm<N, NS, NR, Real = f64> + Copy,
    A::Params: Default,
{
    let xs = path::<N, NS>(ticks, noise);
    let r = Reference {
        x: [0.0; NS],
        qdd: [0.0; N],
    };
    let make = |warm_start, max_newton| {
        let options = Options {
            mode,
            warm_start,
            max_newton,
            ..Options::default()
        };
        Tracker::new(arm, Default::default(), &xs[0], options).unwrap()
    };
    let mut trackers = [
        make(WarmStart::Previous, 6),
        make(WarmStart::Extrapolated, 6),
    ];
    let mut converged = make(WarmStart::Previous, 0);
    let mut out = Run {
        error: [0.0; 2],
        steps: [0.0; 2],
        chord: [0.0; 2],
    };
    for (k, x) in xs.iter().enumerate().skip(1) {
        converged.step(x, &r, 1e-3).unwrap();
        for (i, t) in trackers.iter_mut().enumerate() {
            let step = t.step(x, &r, 1e-3).unwrap();
            assert!(step.degraded.is_none(), "tick {k}: {:?}", step.degraded);
            if k >= 4 {
                out.error[i] = out.error[i].max(rel(&t.gain(), &converged.gain()));
                out.steps[i] += f64::from(step.newton_steps) / (ticks - 3) as f64;
                out.chord[i] += f64::from(step.chord_steps) / (ticks - 3) as f64;
            }
        }
    }
    out
}

/// One table row: arm, mode, path, then per warm start the gain error and
/// the Newton and chord steps per tick.
fn row(name: &str, mode: Mode, path: &str, r: &Run) -> String {
    format!(
        "| {name} | `{}` | {path} | {:.1e} | {:.2} | {:.2} | {:.1e} | {:.2} | {:.2} |\n",
        mode.name(),
        r.error[0],
        r.steps[0],
        r.chord[0],
        r.error[1],
        r.steps[1],
        r.chord[1]
    )
}

/// The rows of `arm`, after checking them.
fn check<A, const N: usize, const NS: usize, const NR: usize>(arm: A, name: &str) -> String
where
    A: Arm<N, NS, NR, Real = f64> + Copy,
    A::Params: Default,
{
    let mut rows = String::new();
    for mode in [Mode::Discrete, Mode::Sdre] {
        let smooth = run(arm, mode, 0.0, 300);
        let [previous, extrapolated] = smooth.error;
        rows += &row(name, mode, "smooth", &smooth);
        assert!(
            extrapolated <= previous.max(1e-10),
            "{name} {}: extrapolated {extrapolated:e} vs previous {previous:e}",
            mode.name()
        );
        assert!(
            smooth.steps[1] <= 1.02,
            "{name} {}: {} Newton steps per tick",
            mode.name(),
            smooth.steps[1]
        );
        // a 3-joint arm's warm ticks end by chord steps from the kept
        // factorization, with hardly a Newton step (the first ticks, and
        // those where the kept operator has aged too far, take one)
        if N <= 3 {
            assert!(
                smooth.chord[1] >= 1.0 && smooth.steps[1] <= 0.2,
                "{name}: {} chord and {} Newton steps per tick",
                smooth.chord[1],
                smooth.steps[1]
            );
        }
        // 1e-4 of noise on every state component changes K by about 1e-4
        // from tick to tick; the extrapolation amplifies it (by up to 7),
        // so ticks take more steps, and the stopping rule (relative change
        // below 1e-5 in `discrete`, 1e-7 in `sdre`) leaves more behind
        let noisy = run(arm, mode, 1e-4, 150);
        rows += &row(name, mode, "noise 1e-4", &noisy);
        assert!(
            noisy.error[1] <= 1e-6,
            "{name} {} with noise: {:e}",
            mode.name(),
            noisy.error[1]
        );
    }
    rows
}

#[test]
fn the_extrapolated_start_saves_steps_without_losing_accuracy() {
    let mut table = String::from(
        "| arm | mode | path | previous: gain error | previous: Newton steps/tick | previous: chord steps/tick | extrapolated: gain error | extrapolated: Newton steps/tick | extrapolated: chord steps/tick |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    table += &check(Cylindrical, "cylindrical");
    table += &check(Panda, "panda");
    table += &check(Ur5, "ur5");
    tests::docs_block("generated-api.md", "warm-start-table", &table, true);
}
