//! Today's `Tracker::step` against the baseline tracker, riccati-runtime's
//! sources at the last commit before the extrapolated warm start
//! (`BASELINE_COMMIT` of xtask/src/bench.rs, extracted from git into
//! target/bench/baseline by `cargo xtask bench`), in one run: both over the same generated module, the same path, default
//! options, their ticks interleaved tick by tick by
//! `riccati-runtime/examples/common/timing.rs` (the tick benchmark's own
//! timing). Prints one markdown row per arm and mode: each side's median,
//! p99 and max in µs, the median of the per-tick ratios today/baseline
//! beside the ratio of the medians, each side's median over [`PASSES`]
//! back-to-back passes (as a range), the degraded ticks, and how far the
//! gains are apart along the path: today's from the baseline's, and each
//! from the converged solution of the same equation. Then, per target of
//! the tick-cost issue, in how many of the passes today's median met it.

use std::hint::black_box;

#[path = "../../../riccati-runtime/examples/common/mod.rs"]
mod common;
#[path = "../../../riccati-runtime/examples/common/timing.rs"]
mod timing;

use riccati_runtime::{Mode, Options, Reference, Tracker, WarmStart};
use timing::{back_to_back_times, percentiles, tick_times, LOOP_TICKS, TICKS, WARM_UP};

/// max |a − b| / max |b| over the entries of two gains.
fn rel_diff<const N: usize, const NS: usize>(a: &[[f64; NS]; N], b: &[[f64; NS]; N]) -> f64 {
    let (mut d, mut m) = (0.0f64, 0.0f64);
    for (ra, rb) in a.iter().zip(b) {
        for (x, y) in ra.iter().zip(rb) {
            d = d.max((x - y).abs());
            m = m.max(y.abs());
        }
    }
    d / m.max(f64::MIN_POSITIVE)
}

fn baseline_mode(mode: Mode) -> baseline::Mode {
    match mode {
        Mode::Discrete => baseline::Mode::Discrete,
        Mode::Flow => baseline::Mode::Flow,
        Mode::Sdre => baseline::Mode::Sdre,
    }
}

/// Back-to-back passes timed per arm and mode (the first is the table's).
const PASSES: usize = 3;

/// The tick-cost issue's target for today's median, µs: the Panda's
/// `discrete` ≤ 30 and `flow` ≤ 10, the cylindrical arm's ≤ 2 in every mode.
fn target(name: &str, mode: Mode) -> Option<f64> {
    match (name, mode) {
        ("cylindrical", _) => Some(2.0),
        ("panda", Mode::Discrete) => Some(30.0),
        ("panda", Mode::Flow) => Some(10.0),
        _ => None,
    }
}

/// The table's cells of the medians' ranges over the passes (`passes`:
/// [baseline, today] per pass), baseline's then today's; pushes the line
/// of the target of `name` and `mode`, if it has one, onto `targets`.
fn pass_ranges(name: &str, mode: Mode, passes: &[[f64; 2]], targets: &mut Vec<String>) -> String {
    let range = |side: usize| {
        passes.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| (lo.min(p[side]), hi.max(p[side])))
    };
    let ((olo, ohi), (nlo, nhi)) = (range(0), range(1));
    if let Some(target) = target(name, mode) {
        let met = passes.iter().filter(|p| p[1] <= target).count();
        targets.push(format!(
            "- {name} `{}` ≤ {target} µs: today's median {nlo:.1}–{nhi:.1} µs over {PASSES} passes, met in {met} of them (the baseline's {olo:.1}–{ohi:.1} µs in the same passes)",
            mode.name()
        ));
    }
    format!("{olo:.1}–{ohi:.1} | {nlo:.1}–{nhi:.1}")
}

fn compare<A, B, const N: usize, const NS: usize, const NR: usize>(
    today: A,
    before: B,
    name: &str,
    targets: &mut Vec<String>,
) where
    A: riccati_runtime::Arm<N, NS, NR, Real = f64> + Copy,
    B: baseline::Arm<N, NS, NR, Real = f64, Params = A::Params> + Copy,
    A::Params: Default + Copy,
{
    let x_at = common::state_at::<N, NS>;
    let r = Reference {
        x: [0.0; NS],
        qdd: [0.0; N],
    };
    let rb = baseline::Reference {
        x: [0.0; NS],
        qdd: [0.0; N],
    };
    let p = A::Params::default();
    // the states of every tick, computed before any is timed
    let path: Vec<[f64; NS]> = (0..WARM_UP + TICKS + LOOP_TICKS).map(x_at).collect();
    for mode in [Mode::Discrete, Mode::Flow, Mode::Sdre] {
        let new_tracker = |warm_start| {
            let o = Options {
                mode,
                warm_start,
                ..Options::default()
            };
            Tracker::new(today, p, &x_at(0), o).expect("tracker")
        };
        let old_tracker = || {
            let o = baseline::Options {
                mode: baseline_mode(mode),
                ..baseline::Options::default()
            };
            baseline::Tracker::new(before, p, &x_at(0), o).expect("baseline tracker")
        };
        // the gains, untimed, tick by tick: today's default against the
        // baseline, and both against the converged solution of the same
        // equation (today's tracker by doubling alone, `max_newton: 0`;
        // flow integrates an ODE and has no other solution to compare)
        let (mut t_default, mut t_old) = (new_tracker(WarmStart::Extrapolated), old_tracker());
        let mut t_converged = (mode != Mode::Flow).then(|| {
            let o = Options {
                mode,
                max_newton: 0,
                ..Options::default()
            };
            Tracker::new(today, p, &x_at(0), o).expect("doubling tracker")
        });
        // [today vs baseline, today vs converged, baseline vs converged]
        // over the ticks the timing times (from the WARM_UP-th on), and
        // today vs converged over the ticks before (before the warm start
        // has its history); the degraded ticks of [baseline, today]
        let (mut d, mut d_early) = ([0.0f64; 3], 0.0f64);
        let mut degraded = [0usize; 2];
        for (k, x) in path.iter().enumerate().skip(1) {
            let today_step = t_default.step(x, &r, 1e-3).expect("step");
            let old_step = t_old.step(x, &rb, 1e-3).expect("baseline step");
            degraded[0] += old_step.degraded.is_some() as usize;
            degraded[1] += today_step.degraded.is_some() as usize;
            let mut here = [rel_diff(&t_default.gain(), &t_old.gain()), 0.0, 0.0];
            if let Some(t) = t_converged.as_mut() {
                t.step(x, &r, 1e-3).expect("doubling step");
                here[1] = rel_diff(&t_default.gain(), &t.gain());
                here[2] = rel_diff(&t_old.gain(), &t.gain());
            }
            if k < WARM_UP {
                d_early = d_early.max(here[1]);
            } else {
                for (m, h) in d.iter_mut().zip(here) {
                    *m = m.max(h);
                }
            }
        }
        let conv = |d: f64| match t_converged {
            Some(_) => format!("{d:.1e}"),
            None => "–".into(),
        };
        // the timing: both defaults, interleaved, in PASSES passes with
        // fresh trackers (the first with the 1 kHz loop too, the table's):
        // the medians' spread from pass to pass is the machine's
        let (mut times, mut passes) = (Vec::new(), Vec::new());
        for pass in 0..PASSES {
            let (mut t_new, mut t_old) = (new_tracker(WarmStart::Extrapolated), old_tracker());
            let mut tick_new = |k: usize| {
                black_box(t_new.step(&path[k], &r, 1e-3).expect("step"));
            };
            let mut tick_old = |k: usize| {
                black_box(t_old.step(&path[k], &rb, 1e-3).expect("baseline step"));
            };
            let fs: &mut [&mut dyn FnMut(usize)] = &mut [&mut tick_old, &mut tick_new];
            let hot = if pass == 0 {
                times = tick_times(fs);
                vec![times[0].0.clone(), times[1].0.clone()]
            } else {
                back_to_back_times(fs)
            };
            passes.push([percentiles(hot[0].clone()).0, percentiles(hot[1].clone()).0]);
        }
        let ranges = pass_ranges(name, mode, &passes, targets);
        let (old_hot, new_hot) = (&times[0].0, &times[1].0);
        let ratio = percentiles(new_hot.iter().zip(old_hot).map(|(n, o)| n / o).collect()).0;
        let (om, op, ox) = percentiles(old_hot.clone());
        let (nm, np, nx) = percentiles(new_hot.clone());
        let of_medians = nm / om;
        let [olm, nlm] = [0, 1].map(|i| percentiles(times[i].1.clone()).0);
        println!(
            "| {name} | {N} | {} | {om:.1} | {op:.1} | {ox:.1} | {nm:.1} | {np:.1} | {nx:.1} | {ratio:.2} | {of_medians:.2} | {ranges} | {olm:.1} | {nlm:.1} | {} / {} | {:.1e} | {} | {} | {} |",
            mode.name(),
            degraded[0],
            degraded[1],
            d[0],
            conv(d[1]),
            conv(d[2]),
            conv(d_early)
        );
    }
}

riccati_runtime::arm!(Panda = generated::panda);
riccati_runtime::arm!(Cylindrical = generated::cylindrical);
baseline::arm!(PandaBaseline = generated::panda);
baseline::arm!(CylindricalBaseline = generated::cylindrical);

fn main() {
    println!(
        "The gains are compared tick by tick in an untimed pass along the same {} ticks \
         (max |ΔK| / max |K|): today's against the baseline's, and each against the converged \
         solution of the same equation (today's tracker by doubling alone, `max_newton: 0`; \
         `flow` integrates an ODE and has none), over the ticks the timing times (from tick \
         {WARM_UP} on) and, for today's, over the ticks before (before the extrapolated warm \
         start has its history). `degraded ticks` are counted in that pass.\n",
        WARM_UP + TICKS + LOOP_TICKS
    );
    println!("| arm | DOF | mode | baseline median (µs) | baseline p99 | baseline max | today median (µs) | today p99 | today max | today / baseline (median of per-tick ratios) | today median / baseline median | baseline median, {PASSES} passes (µs) | today median, {PASSES} passes (µs) | 1 kHz loop: baseline median | 1 kHz loop: today median | degraded ticks (baseline / today) | gain: today vs baseline | gain: today vs converged | gain: baseline vs converged | gain: today vs converged, ticks 1 to {} |", WARM_UP - 1);
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    // an arm's name as the argument: that arm alone
    let only = std::env::args().nth(1);
    let run = |name: &str| only.as_deref().is_none_or(|o| o == name);
    let mut targets = Vec::new();
    if run("cylindrical") {
        compare(Cylindrical, CylindricalBaseline, "cylindrical", &mut targets);
    }
    if run("panda") {
        compare(Panda, PandaBaseline, "panda", &mut targets);
    }
    println!(
        "\nThe targets, against today's median in each of the {PASSES} back-to-back passes (fresh trackers each; \
         the first pass is the table's):\n"
    );
    for t in targets {
        println!("{t}");
    }
}
