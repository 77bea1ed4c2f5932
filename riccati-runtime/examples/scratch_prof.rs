#![allow(missing_docs)]
mod common;
use riccati_runtime::{Mode, Options, Reference, Tracker};
riccati_runtime::arm!(Panda = generated::panda);
riccati_runtime::arm!(Cyl = generated::cylindrical);
riccati_runtime::arm!(Planar2 = generated::planar2);
fn run<
    A: riccati_runtime::Arm<N, NS, NR, Real = f64> + Copy,
    const N: usize,
    const NS: usize,
    const NR: usize,
>(
    arm: A,
    mode: Mode,
    ticks: usize,
) where
    A::Params: Default,
{
    let r = Reference {
        x: [0.0; NS],
        qdd: [0.0; N],
    };
    let mut t = Tracker::new(
        arm,
        Default::default(),
        &common::state_at::<N, NS>(0),
        Options {
            mode,
            // OBS=0: without the disturbance observer (its cost apart)
            observer: if std::env::var_os("OBS").is_some_and(|v| v == "0") {
                None
            } else {
                Options::<N, f64>::default().observer
            },
            ..Options::default()
        },
    )
    .unwrap();
    // how often each (chord steps, Newton steps) ended a tick
    let mut seen = std::collections::BTreeMap::new();
    // a checksum of every tick's torque bits (HASH=1 prints it): two
    // builds that compute the same bits print the same sum
    let mut sum = 0u64;
    // DUMP=path writes every tick's torque and gain, one line a tick, for
    // comparing two builds' values (not only their bits)
    let mut dump = std::env::var_os("DUMP")
        .map(|p| std::io::BufWriter::new(std::fs::File::create(p).expect("DUMP file")));
    for k in 1..ticks {
        let step = t
            .step(&common::state_at::<N, NS>(k % 5000), &r, 1e-3)
            .unwrap();
        *seen
            .entry((step.chord_steps, step.newton_steps))
            .or_insert(0u32) += 1;
        for u in step.u {
            sum = sum.rotate_left(7) ^ u.to_bits();
        }
        if let Some(w) = dump.as_mut() {
            use std::io::Write;
            let k = t.gain();
            let line: Vec<String> = step
                .u
                .iter()
                .chain(k.iter().flatten())
                .map(|v| format!("{v:e}"))
                .collect();
            writeln!(w, "{}", line.join(" ")).expect("DUMP write");
        }
        std::hint::black_box(step);
    }
    if std::env::var_os("HASH").is_some() {
        eprintln!("torque checksum {sum:016x}");
    }
    if std::env::var_os("STEPS").is_some() {
        eprintln!("(chord, newton) steps: ticks {seen:?}");
    }
}
fn main() {
    let which = std::env::args().nth(1).unwrap();
    let mode = match std::env::args().nth(2).unwrap().as_str() {
        "d" => Mode::Discrete,
        "f" => Mode::Flow,
        _ => Mode::Sdre,
    };
    if which == "cyl" {
        run(Cyl, mode, 100000)
    } else if which == "planar2" {
        run(Planar2, mode, 100000)
    } else {
        run(Panda, mode, 10000)
    }
}
