//! `sweep [--cases N] [--seed S] [--t-end T] [--out DIR]`: the cylindrical
//! arm's closed loop over random model errors and initial states, in
//! parallel (rayon): every inertial parameter scaled by a factor in
//! [0.7, 1.5], a tip payload in [0, 0.5] kg, and an offset in [−0.3, 0.3]
//! on each joint of the paper's x0 (`simulate::robust::sweep_cases`), under
//! the tracker with and without its observer and matched computed torque
//! (`simulate::robust`), 1 kHz, T s (default 10). Writes DIR/report.md
//! (default target/sweep) with, per controller, the fraction that converge
//! (tail error, max |q − q_d| over the last quarter, below 1e-2) and the
//! worst and median tail error, and DIR/sweep.svg/.png, the tail error of
//! every case against its payload. Run by `cargo xtask sweep`.

use std::path::PathBuf;

use plotters::prelude::*;
use simulate::robust::{sweep, sweep_lead, sweep_table, Outcome, SweepCase, SWEEP_LAWS};

fn main() {
    let settings = match parse_args() {
        Ok(Some(s)) => s,
        Ok(None) => return,
        Err(e) => {
            eprintln!("sweep: {e}");
            std::process::exit(2);
        }
    };
    if let Err(e) = real_main(settings) {
        eprintln!("sweep: {e}");
        std::process::exit(1);
    }
}

struct Settings {
    cases: usize,
    seed: u64,
    t_end: f64,
    out: PathBuf,
}

fn parse<T: std::str::FromStr>(v: Option<&String>, what: &str) -> Result<T, String> {
    v.and_then(|v| v.parse().ok())
        .ok_or_else(|| format!("{what} needs a number"))
}

/// The settings, or `None` after `--help`.
fn parse_args() -> Result<Option<Settings>, String> {
    let mut cases = 200usize;
    let mut seed = 0x5eed_u64;
    let mut t_end = 10.0f64;
    let mut out = PathBuf::from("target/sweep");
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--cases" => cases = parse(it.next(), "--cases")?,
            "--seed" => seed = parse(it.next(), "--seed")?,
            "--t-end" => t_end = parse(it.next(), "--t-end")?,
            "--out" => {
                out = it
                    .next()
                    .map(PathBuf::from)
                    .ok_or("--out needs a directory")?
            }
            "--help" | "-h" => {
                println!(
                    "sweep [--cases N (200)] [--seed S] [--t-end T (10 s)] [--out DIR (target/sweep)]\n\
                     Example:\n  cargo xtask sweep --cases 500"
                );
                return Ok(None);
            }
            other => return Err(format!("unknown argument `{other}` (see --help)")),
        }
    }
    if !(1..=100_000).contains(&cases) {
        return Err(format!("--cases {cases}: between 1 and 100000"));
    }
    if !(t_end.is_finite() && (0.1..=1000.0).contains(&t_end)) {
        return Err(format!("--t-end {t_end}: between 0.1 and 1000 s"));
    }
    Ok(Some(Settings {
        cases,
        seed,
        t_end,
        out,
    }))
}

fn real_main(s: Settings) -> Result<(), String> {
    let Settings {
        cases,
        seed,
        t_end,
        out,
    } = s;
    let results = sweep(cases, seed, t_end);
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut md = format!(
        "# Robustness sweep: the cylindrical arm\n\n{} Controllers as in the reproduction report (`simulate::robust`).\n\n",
        sweep_lead(cases, seed, t_end)
    );
    md.push_str(&sweep_table(&results));
    md.push_str("\n![tail error against payload](sweep.svg)\n");
    let report = out.join("report.md");
    let tmp = out.join(".report.md.tmp");
    std::fs::write(&tmp, &md).map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, &report).map_err(|e| format!("{}: {e}", report.display()))?;
    if let Err(e) = plot(&out, &results) {
        eprintln!("sweep: no figure ({e})");
    }
    print!("{md}");
    println!("report: {}", report.display());
    Ok(())
}

fn plot(out: &std::path::Path, results: &[(SweepCase, Vec<Outcome>)]) -> Result<(), String> {
    simulate::report::register_font()?;
    let svg = out.join("sweep.svg");
    let png = out.join("sweep.png");
    draw(
        &SVGBackend::new(&svg, (900, 500)).into_drawing_area(),
        results,
    )?;
    draw(
        &BitMapBackend::new(&png, (900, 500)).into_drawing_area(),
        results,
    )?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    results: &[(SweepCase, Vec<Outcome>)],
) -> Result<(), String> {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    area.fill(&WHITE).map_err(|x| e(&x))?;
    let clamp = |v: f64| v.clamp(1e-7, 10.0);
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .caption("tail error against payload", ("sans-serif", 20))
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0f64..0.5f64, (1e-7f64..10.0f64).log_scale())
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("payload (kg)")
        .y_desc("max |q - q_d|, last quarter")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()
        .map_err(|x| e(&x))?;
    let colors = [
        RGBColor(0, 90, 200),
        RGBColor(220, 120, 0),
        RGBColor(0, 150, 60),
    ];
    for (k, law) in SWEEP_LAWS.iter().enumerate() {
        let c = colors[k];
        chart
            .draw_series(
                results.iter().map(|r| {
                    Circle::new((r.0.error.payload, clamp(r.1[k].tail_error)), 3, c.filled())
                }),
            )
            .map_err(|x| e(&x))?
            .label(law.name())
            .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()
        .map_err(|x| e(&x))?;
    area.present().map_err(|x| e(&x))?;
    Ok(())
}
