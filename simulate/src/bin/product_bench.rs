//! `product_bench [--rounds N]`: the reproduction's `paper` and `flow` runs
//! (the cylindrical arm, the paper's x0 and x_d, the implicit solver with
//! the generated Jacobians) with the solver's products (∂Ṡ/∂s)·v formed
//! both ways, `riccati_jacobian_s_times` and the dense `riccati_jacobian_s`
//! times v, in interleaved rounds (the order alternating). Prints a
//! markdown section: the median wall time of a run per form and the median
//! of the per-round ratios, the solver steps, and where the two runs part
//! (the largest difference of their sampled states, and the escape time
//! of `paper`, which rounding seeds). Run by `cargo xtask bench`.

use std::fmt::Write as _;

use simulate::controllers::{Direction, InitialS, SProduct};
use simulate::{paper_reference, simulate, Plant, RiccatiOde, Settings, Trajectory, PAPER_X0};

fn run(plant: Plant, direction: Direction, product: SProduct) -> Trajectory {
    let mut ctl = RiccatiOde {
        direction,
        s0: InitialS::Care,
        product,
    };
    simulate(
        plant,
        &mut ctl,
        &paper_reference,
        &PAPER_X0,
        &Settings::default(),
        |_| {},
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The largest |a − b| over the samples both runs have.
fn parting(a: &Trajectory, b: &Trajectory) -> f64 {
    a.x.iter()
        .zip(&b.x)
        .flat_map(|(p, q)| p.iter().zip(q).map(|(u, v)| (u - v).abs()))
        .fold(0.0, f64::max)
}

fn main() {
    let mut rounds = 31usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match (a.as_str(), args.next().map(|v| v.parse::<usize>())) {
            ("--rounds", Some(Ok(n))) if n > 0 => rounds = n,
            _ => {
                eprintln!("usage: product_bench [--rounds N]  (N ≥ 1)");
                std::process::exit(2);
            }
        }
    }
    let plant = Plant::by_name("cylindrical").expect("the cylindrical arm is generated");
    let mut md = String::from(
        "| run | `riccati_jacobian_s_times` ms | dense `riccati_jacobian_s` · v ms | ratio | solver steps (times / dense) | max \\|x_times − x_dense\\| | diverged at (times / dense) |\n|---|---|---|---|---|---|---|\n",
    );
    for (name, direction) in [("paper", Direction::Paper), ("flow", Direction::Flow)] {
        let mut times = Vec::new();
        let mut dense = Vec::new();
        let mut ratios = Vec::new();
        let mut last = None;
        for k in 0..rounds {
            let (t, d) = if k % 2 == 0 {
                let t = run(plant, direction, SProduct::Times);
                (t, run(plant, direction, SProduct::Dense))
            } else {
                let d = run(plant, direction, SProduct::Dense);
                (run(plant, direction, SProduct::Times), d)
            };
            times.push(t.wall_seconds * 1e3);
            dense.push(d.wall_seconds * 1e3);
            ratios.push(t.wall_seconds / d.wall_seconds);
            last = Some((t, d));
        }
        let (t, d) = last.expect("at least one round");
        let escape = |tr: &Trajectory| {
            tr.divergence
                .as_ref()
                .map_or("—".to_string(), |(at, _)| format!("{at:.4} s"))
        };
        let _ = writeln!(
            md,
            "| {name} | {:.3} | {:.3} | {:.2} | {} / {} | {:.1e} | {} / {} |",
            median(times),
            median(dense),
            median(ratios),
            t.steps,
            d.steps,
            parting(&t, &d),
            escape(&t),
            escape(&d)
        );
    }
    print!("{md}");
}
