//! `reproduce [--out DIR] [--rtol R]`: the paper's Section 5 experiment.
//! Simulates the cylindrical arm from x0 = (0.5, 2.25, 0.75, 0, 0, 0) along
//! x_d(t) = (sin t, 1 + cos t, 1 + sin t, cos t, −sin t, cos t), t ∈ [0, 20] s,
//! under `paper` (S0 = ARE solution at x0, and S0 = I), `flow`, `sdre` and
//! `pid`, and writes DIR/report.md, DIR/metrics.json and the figures.
//! Run by `cargo xtask reproduce`.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use simulate::controllers::{by_name, care_at};
use simulate::report::{figures, metrics_json, metrics_table, register_font, s_norm_figure};
use simulate::sampled::{
    mode_by_name, paper_reference_with_accel, simulate_sampled, tracker_by_name, SampledSettings,
    TrackerSettings,
};
use simulate::{paper_reference, simulate, Metrics, Plant, Settings, Trajectory, PAPER_X0};

const WINDOW: f64 = 5.0;

fn progress_bar(name: &str) -> (ProgressBar, Instant) {
    let pb = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::hidden());
    pb.set_style(
        ProgressStyle::with_template("{prefix:>16} [{bar:40}] {percent:>3}% {elapsed}")
            .expect("template")
            .progress_chars("=> "),
    );
    pb.set_prefix(name.to_string());
    (pb, Instant::now())
}

fn run(plant: Plant, name: &str, settings: &Settings) -> Result<Trajectory, String> {
    let mut ctl = by_name(name, None).ok_or_else(|| format!("unknown controller {name}"))?;
    let (pb, start) = progress_bar(&ctl.name());
    let mut shown = false;
    let tr = simulate(
        plant,
        ctl.as_mut(),
        &paper_reference,
        &PAPER_X0,
        settings,
        |f| {
            // Only runs that take longer than a second get a visible bar.
            if !shown && start.elapsed() > Duration::from_secs(1) {
                pb.set_draw_target(ProgressDrawTarget::stderr());
                shown = true;
            }
            pb.set_position((f * 1000.0) as u64);
        },
    );
    pb.finish_and_clear();
    Ok(tr)
}

fn rms_window(tr: &Trajectory, i: usize, from: f64, to: f64) -> f64 {
    let v: Vec<f64> =
        tr.t.iter()
            .zip(tr.x.iter().zip(&tr.x_ref))
            .filter(|(t, _)| **t >= from && **t <= to)
            .map(|(_, (x, d))| (x[i] - d[i]).powi(2))
            .collect();
    (v.iter().sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn main() {
    if let Err(e) = real_main() {
        eprintln!("reproduce: {e}");
        std::process::exit(1);
    }
}

fn real_main() -> Result<(), String> {
    let (out, settings, sweep_cases) = parse_args()?;
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let font = register_font()?;
    let plant = Plant::by_name("cylindrical").ok_or("no generated cylindrical arm")?;
    let mut runs = continuous_runs(plant, &settings)?;
    let sampled = sampled_runs(plant, &settings)?;
    let n_continuous = runs.len();
    // figures: the continuous runs and the 1 kHz tracker with and without feedforward
    let mut fig_runs = runs.clone();
    fig_runs.push(sampled[0].3.clone());
    fig_runs.push(sampled[1].3.clone());
    runs.extend(sampled.iter().map(|s| s.3.clone()));
    let metrics: Vec<Metrics> = runs.iter().map(|r| r.metrics(WINDOW)).collect();
    let joints: Vec<String> = ["q1", "q2", "q3"].iter().map(|s| s.to_string()).collect();
    let mut figs = figures(&fig_runs, &out, settings.t_end, &joints)?;
    // ‖S‖ over the first 0.2 s, sampled densely (same styles as above)
    let early = |name: &str, dt_out: f64| -> Result<Trajectory, String> {
        let s = Settings {
            t_end: 0.2,
            dt_out,
            ..settings.clone()
        };
        run(plant, name, &s)
    };
    let early_runs = [
        (early("paper", 1e-3)?, 1),
        (early("paper-identity", 1e-6)?, 2),
        (early("flow", 1e-3)?, 3),
    ];
    let mut s_norm_runs: Vec<(&Trajectory, usize)> =
        early_runs.iter().map(|(r, k)| (r, *k)).collect();
    s_norm_runs.push((&sampled[0].3, n_continuous + 1));
    figs.push(s_norm_figure(&s_norm_runs, &out, 0.2)?);
    let escapes = escape_times(plant, &settings)?;
    std::fs::write(out.join("metrics.json"), metrics_json(&metrics, WINDOW))
        .map_err(|e| e.to_string())?;

    // Evidence for the verdict, all computed here.
    let by = |n: &str| runs.iter().position(|r| r.controller == n).expect("run");
    let (paper, paper_i, flow, sdre, pid) = (
        by("paper"),
        by("paper (S0 = I)"),
        by("flow"),
        by("sdre"),
        by("pid"),
    );
    let mut s = header(&settings, &font, &metrics);
    let evidence = Evidence {
        runs: &runs,
        metrics: &metrics,
        escapes: &escapes,
        eigenvalue_range: closed_loop_range(plant)?,
    };
    s += &paper_verdict(&evidence, paper, paper_i);
    s += &flow_verdict(plant, &evidence, flow, sdre, pid);
    s += &tracker_verdict(&sampled);
    s.push_str(&simulate::robust::report_section()?);
    s.push('\n');
    s += &sweep_section(sweep_cases);
    let root = out
        .parent()
        .and_then(|p| p.parent())
        .map(PathBuf::from)
        .unwrap_or_default();
    s += &checks_section(&root);
    s += &figures_section(&figs);
    std::fs::write(out.join("report.md"), &s).map_err(|e| e.to_string())?;
    println!("{}", metrics_table(&metrics, WINDOW));
    println!("report: {}", out.join("report.md").display());
    Ok(())
}

/// Cases of the report's robustness sweep (`--sweep-cases N`).
const SWEEP_CASES: usize = 32;

/// The report's robustness sweep: [`SWEEP_CASES`] random model errors and
/// initial states under the tracker with and without its observer and
/// matched computed torque (`simulate::robust::sweep`), 10 s each.
fn sweep_section(cases: usize) -> String {
    use simulate::robust::{sweep, sweep_lead, sweep_table};
    let (seed, t_end) = (0x5eed_u64, 10.0);
    let results = sweep(cases, seed, t_end);
    format!(
        "## Robustness: a sweep over model errors and initial states\n\n{} The controllers of \
         the section above. `cargo xtask sweep --cases 200` runs a larger set and plots each \
         case's tail error against its payload.\n\n{}\n",
        sweep_lead(cases, seed, t_end),
        sweep_table(&results)
    )
}

/// `--out DIR`, `--rtol R` and `--sweep-cases N`.
fn parse_args() -> Result<(PathBuf, Settings, usize), String> {
    let mut out = PathBuf::from("target/reproduce");
    let mut settings = Settings::default();
    let mut sweep_cases = SWEEP_CASES;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => {
                out = it
                    .next()
                    .map(PathBuf::from)
                    .ok_or("--out needs a directory")?
            }
            "--rtol" => {
                settings.rtol = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .ok_or("--rtol needs a number")?
            }
            "--sweep-cases" => {
                sweep_cases = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .filter(|&n: &usize| n > 0)
                    .ok_or("--sweep-cases needs a positive integer")?
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok((out, settings, sweep_cases))
}

/// The continuous-time runs: the paper's scheme (from the algebraic
/// solution and from I), `flow`, `sdre`, `pid`.
fn continuous_runs(plant: Plant, settings: &Settings) -> Result<Vec<Trajectory>, String> {
    let mut runs: Vec<Trajectory> = Vec::new();
    let names = ["paper", "paper-identity", "flow", "sdre", "pid"];
    for name in names {
        let tr = run(plant, name, settings)?;
        eprintln!(
            "{:>16}: {} samples, {} solver steps, {:.2} s{}",
            tr.controller,
            tr.t.len(),
            tr.steps,
            tr.wall_seconds,
            tr.divergence
                .as_ref()
                .map_or(String::new(), |(t, why)| format!(
                    ", DIVERGED at t = {t:.4} s: {why}"
                ))
        );
        runs.push(tr);
    }
    Ok(runs)
}

/// A run of the fixed-rate tracker: its mode, feedforward, rate and trajectory.
type Sampled = (&'static str, bool, f64, Trajectory);

/// The fixed-rate tracker (riccati-runtime) sampled with zero-order hold,
/// in every mode at 1 kHz and 100 Hz.
fn sampled_runs(plant: Plant, settings: &Settings) -> Result<Vec<Sampled>, String> {
    let sampled_cases: [(&str, bool, f64); 7] = [
        ("discrete", true, 1000.0),
        ("discrete", false, 1000.0),
        ("flow", true, 1000.0),
        ("sdre", true, 1000.0),
        ("discrete", true, 100.0),
        ("flow", true, 100.0),
        ("sdre", true, 100.0),
    ];
    let mut sampled = Vec::new();
    for (mode, ff, rate) in sampled_cases {
        let ts = TrackerSettings {
            mode: mode_by_name(mode),
            feedforward: Some(ff),
            torque_limit: None,
            observer: None,
            module_limits: false,
        };
        let mut c = tracker_by_name("cylindrical", &PAPER_X0, &ts)?;
        let ss = SampledSettings {
            t_end: settings.t_end,
            rate_hz: rate,
            ..SampledSettings::default()
        };
        let mut tr = simulate_sampled(
            plant,
            c.as_mut(),
            &paper_reference_with_accel,
            &PAPER_X0,
            &ss,
        );
        tr.controller = format!("{} @ {rate} Hz", tr.controller);
        eprintln!(
            "{:>16}: {} ticks, {:.2} s{}",
            tr.controller,
            (ss.t_end * rate) as usize,
            tr.wall_seconds,
            tr.divergence
                .as_ref()
                .map_or(String::new(), |(t, why)| format!(
                    ", DIVERGED at t = {t:.4} s: {why}"
                ))
        );
        sampled.push((mode, ff, rate, tr));
    }
    Ok(sampled)
}

/// The escape time of the paper's scheme over integration tolerances.
fn escape_times(plant: Plant, settings: &Settings) -> Result<Vec<(f64, Option<f64>)>, String> {
    let mut escapes = Vec::new();
    for rtol in [1e-7, 1e-9, 1e-11] {
        let s = Settings {
            t_end: 1.0,
            rtol,
            ..settings.clone()
        };
        let tr = run(plant, "paper", &s)?;
        escapes.push((rtol, tr.divergence.map(|d| d.0)));
    }
    Ok(escapes)
}

/// min and max Re λ(A_cl) of the LQR closed loop A − BR⁻¹BᵀP at x0, P
/// the stabilizing algebraic solution there.
fn closed_loop_range(plant: Plant) -> Result<(f64, f64), String> {
    let p0 = care_at(&plant, &PAPER_X0, None).map_err(|e| e.to_string())?;
    let (a, b) = plant.state_matrices(&PAPER_X0);
    let (_, r) = (plant.arm.weights_default)();
    let rinv = nalgebra::DMatrix::from_row_slice(3, 3, &r)
        .try_inverse()
        .ok_or("R singular")?;
    let acl = &a - &b * &rinv * b.transpose() * &p0;
    let eig = acl.complex_eigenvalues();
    let slowest = eig.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max);
    let fastest = eig.iter().map(|l| l.re).fold(f64::INFINITY, f64::min);
    Ok((fastest, slowest))
}

/// What the verdicts are computed from.
struct Evidence<'a> {
    runs: &'a [Trajectory],
    metrics: &'a [Metrics],
    escapes: &'a [(f64, Option<f64>)],
    /// min and max Re λ(A_cl) at x0
    eigenvalue_range: (f64, f64),
}

/// The report's title, setup and metrics table.
fn header(settings: &Settings, font: &std::path::Path, metrics: &[Metrics]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Reproduction of Section 5: the cylindrical arm under the paper's optimal controller and PID\n");
    let _ = writeln!(
        s,
        "Plant: the generated `cylindrical` model (eq. 28, Table 1). x0 = (0.5, 2.25, 0.75, 0, 0, 0); \
         x_d(t) = (sin t, 1 + cos t, 1 + sin t, cos t, −sin t, cos t); t ∈ [0, {}] s; Q = I, R = 0.0002·I. \
         Plant, controller state and control law integrated together (Remark 5) by diffsol: BDF with the \
         generated Jacobians for `paper`, `flow` and `pid`, Tsit5(4) for `sdre`; rtol = atol = {:e}; \
         samples every {} s. Divergence: non-finite state, |S_ij| > 1e8, |u| > 1e6 or |x| > 1e4. \
         Figures use the font {}.\n",
        settings.t_end,
        settings.rtol,
        settings.dt_out,
        font.display()
    );
    let _ = writeln!(s, "Controllers:\n");
    let _ = writeln!(s, "- `paper`: eq. 21 exactly as printed, Ṡ = −(Q − SBR⁻¹BᵀS + SA + AᵀS), integrated forward from S(0) = the stabilizing solution of the algebraic Riccati equation at x0; u by eq. 33.");
    let _ = writeln!(s, "- `paper (S0 = I)`: the same from S(0) = I.");
    let _ = writeln!(s, "- `flow`: time reversed, Ṡ = +(Q − SBR⁻¹BᵀS + SA + AᵀS), from the same S(0) (not the paper's method).");
    let _ = writeln!(s, "- `sdre`: the algebraic Riccati equation solved for A(x), B(x) at every evaluation (not the paper's method).");
    let _ = writeln!(s, "- `tracker MODE @ RATE Hz`: the fixed-rate tracker of `riccati-runtime` called once per tick with zero-order hold (the plant integrated between ticks by Tsit5(4), rtol = 1e-9), u = G + M q̈_d + C q̇_d − K(x − x_d) (`no ff`: without the feedforward terms, i.e. eq. 33); `discrete`: K the discrete LQR gain of the zero-order-hold discretization of A(x), B(x) over the tick, with weights Q·dt, R·dt; `flow`: S advanced by one linearly implicit Euler step of the flow per tick; `sdre`: the algebraic equation solved per tick.");
    let _ = writeln!(s, "- `pid`: Kp = 50, Kd = 5, Ki = 0.1 on every joint, e = q_d − q, ė = q̇_d − q̇, no gravity compensation (the paper states only the gains).\n");
    let _ = writeln!(s, "## Metrics\n");
    s.push_str(&metrics_table(metrics, WINDOW));
    let _ = writeln!(s, "\n(also in `metrics.json`)\n");

    s
}

/// The verdict on the scheme as printed.
fn paper_verdict(e: &Evidence, paper: usize, paper_i: usize) -> String {
    let (runs, escapes) = (e.runs, e.escapes);
    let (fastest, slowest) = e.eigenvalue_range;
    let mut s = String::new();
    // Verdict.
    let _ = writeln!(s, "## Verdict on the paper's claims\n");
    let pt = runs[paper].divergence.as_ref();
    let pit = runs[paper_i].divergence.as_ref();
    let last_eig = |k: usize| {
        runs[k]
            .s_eig
            .last()
            .copied()
            .unwrap_or((f64::NAN, f64::NAN))
    };
    let escape_text = {
        let times: Vec<f64> = escapes.iter().filter_map(|e| e.1).collect();
        let each: Vec<String> = escapes
            .iter()
            .map(|(r, t)| match t {
                Some(t) => format!("{t:.3} s at rtol = {r:e}"),
                None => format!("no escape before 1 s at rtol = {r:e}"),
            })
            .collect();
        let lo = times.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = times.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        format!(
            "between {lo:.2} and {hi:.2} s over the tolerances tried ({}); the robust quantity is the growth \
             rate of the linearisation at the algebraic solution, −2·min Re λ(A_cl) = {:.0} s⁻¹ (below)",
            each.join(", "),
            -2.0 * fastest
        )
    };
    match (pt, pit) {
        (Some((t1, why1)), Some((t2, why2))) => {
            let _ = writeln!(
                s,
                "**The proposed controller, implemented as printed, does not track: it diverges.** With S(0) the \
                 stabilizing algebraic solution at x0 the forward Riccati integration blows up ({why1} at t = {t1:.2} s in \
                 the run above; the last recorded eigenvalues of S lie in [{:.3e}, {:.3e}]). That time is seeded by \
                 rounding and by the integrator, so it is a range, not a number: {escape_text}. With S(0) = I it \
                 blows up at t ≈ {t2:.0e} s ({why2}). \
                 The reason is structural, not numerical: eq. 21 is the Riccati equation of a finite-horizon problem, \
                 which is stable only when integrated backwards from a final condition (Remark 4 contrasts this \
                 correctly but draws the wrong conclusion). Forward in time, its linearisation about the stabilizing \
                 solution P is δṠ = −(δS A_cl + A_clᵀ δS) with A_cl = A − BR⁻¹BᵀP; at x0 the eigenvalues of A_cl have \
                 real parts in [{fastest:.1}, {slowest:.2}], so perturbations grow like e^(−(λᵢ+λⱼ)t), up to e^({:.0}·t): \
                 any rounding drives S away, and from S = I the quadratic term SBR⁻¹BᵀS (R⁻¹ = 5000) produces a \
                 finite-time escape almost at once. The proof of Theorem 1 (which also drops a B, writing SR⁻¹BᵀS \
                 for SBR⁻¹BᵀS) takes for granted that S(t) exists, stays bounded and positive definite (Remark 3); \
                 that is exactly what fails.\n",
                last_eig(paper).0,
                last_eig(paper).1,
                -2.0 * fastest
            );
        }
        _ => {
            let _ = writeln!(
                s,
                "The `paper` scheme did not diverge in this run (see the metrics table).\n"
            );
        }
    }
    s
}

/// The verdicts on tracking against PID and on asymptotic stability.
fn flow_verdict(plant: Plant, e: &Evidence, flow: usize, sdre: usize, pid: usize) -> String {
    let (runs, metrics) = (e.runs, e.metrics);
    let mut s = String::new();
    let mf = &metrics[flow];
    let ms = &metrics[sdre];
    let mp = &metrics[pid];
    if runs[flow].divergence.is_none() && runs[pid].divergence.is_none() {
        let ratio: Vec<f64> = (0..3).map(|i| mp.rms_error[i] / mf.rms_error[i]).collect();
        let u_ratio: Vec<f64> = (0..3).map(|i| mf.max_u[i] / mp.max_u[i]).collect();
        let e_ratio: Vec<f64> = (0..3).map(|i| mf.energy[i] / mp.energy[i]).collect();
        let better = ratio.iter().all(|r| *r > 1.0);
        let peak_smaller = u_ratio.iter().all(|r| *r < 1.0);
        let energy_smaller = e_ratio.iter().all(|r| *r < 1.0);
        let links = |v: &[f64]| -> String {
            let l: Vec<String> = (0..v.len())
                .filter(|&i| v[i] < 1.0)
                .map(|i| (i + 1).to_string())
                .collect();
            if l.is_empty() {
                "no link".into()
            } else {
                format!("link(s) {}", l.join(", "))
            }
        };
        let conclusion = if peak_smaller && energy_smaller {
            "holds for these runs".to_string()
        } else {
            format!(
                "does not hold as stated: the inputs are smaller in peak on {} and in energy on {}",
                links(&u_ratio),
                links(&e_ratio)
            )
        };
        let _ = writeln!(
            s,
            "**Better tracking than PID with smaller inputs?** The scheme as printed cannot be compared (it \
             diverges); a corrected Riccati scheme can. `flow` (and `sdre`, which agrees with it to {:.1e} in RMS \
             error) {} PID: its RMS error over t ∈ [5, 20] s is {} times smaller per link. Its max |u| is {} times \
             PID's per link, and its ∫u² dt {} times. So the claim \"the input functions for the first are smaller \
             than for the second\" {}.\n",
            (0..3).map(|i| (ms.rms_error[i] - mf.rms_error[i]).abs()).fold(0.0, f64::max),
            if better { "tracks better than" } else { "does not uniformly track better than" },
            fmt(&ratio),
            fmt(&u_ratio),
            fmt(&e_ratio),
            conclusion
        );
        // How far the paper's reference is from satisfying eq. 11, ẋ_d = A(x_d) x_d.
        let mut eq11 = 0.0f64;
        for k in 0..=2000 {
            let t = k as f64 * 0.01;
            let h = 1e-5;
            let xd = paper_reference(t);
            let xdot: Vec<f64> = paper_reference(t + h)
                .iter()
                .zip(paper_reference(t - h))
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect();
            let (a, _) = plant.state_matrices(&xd);
            let axd = &a * nalgebra::DVector::from_column_slice(&xd);
            let res = (0..6).map(|i| (xdot[i] - axd[i]).abs()).fold(0.0, f64::max);
            eq11 = eq11.max(res);
        }
        let halves: Vec<(f64, f64)> = (0..3)
            .map(|i| {
                (
                    rms_window(&runs[flow], i, 5.0, 12.5),
                    rms_window(&runs[flow], i, 12.5, 20.0),
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "**Is the tracking error asymptotically stable?** Not even for the corrected schemes: the `flow` \
             error does not decay — RMS over [5, 12.5] s vs [12.5, 20] s per link: {}. The error equation (12), \
             on which Theorem 1 rests, assumes the reference obeys ẋ_d = A x_d (eq. 11); the paper's x_d(t) does not: \
             max over t ∈ [0, 20] of |ẋ_d − A(x_d)x_d|∞ is {eq11:.3} (the accelerations −sin t, −cos t, −sin t of \
             x_d are not produced by A). The error dynamics are therefore forced, and the law \
             u = G − R⁻¹BᵀS(x − x_d), which has no feedforward of ẍ_d, leaves a persistent error of the size \
             above: bounded, not asymptotically zero.\n",
            halves
                .iter()
                .map(|(a, b)| format!("{a:.4} vs {b:.4}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    s
}

/// The verdict on the fixed-rate tracker with feedforward.
fn tracker_verdict(sampled: &[Sampled]) -> String {
    let mut s = String::new();
    {
        let find = |mode: &str, ff: bool, rate: f64| {
            sampled
                .iter()
                .find(|s| s.0 == mode && s.1 == ff && s.2 == rate)
                .map(|s| &s.3)
                .expect("sampled run")
        };
        let late = |tr: &Trajectory| tr.metrics(15.0).max_error;
        let with = late(find("discrete", true, 1000.0));
        let without = late(find("discrete", false, 1000.0));
        let mut at100 = Vec::new();
        for mode in ["discrete", "flow", "sdre"] {
            let tr = find(mode, true, 100.0);
            at100.push(match &tr.divergence {
                Some((t, why)) => format!("`{mode}` is unstable (diverges at t = {t:.2} s: {why})"),
                None => format!(
                    "`{mode}` is stable (max error over [15, 20] s: {})",
                    fmt_e(&late(tr))
                ),
            });
        }
        let modes_1k: Vec<String> = ["flow", "sdre"]
            .iter()
            .map(|m| format!("`{m}` {}", fmt_e(&late(find(m, true, 1000.0)))))
            .collect();
        let _ = writeln!(
            s,
            "**With reference feedforward the error does decay.** The fixed-rate tracker (`riccati-runtime`, \
             zero-order hold, plant integrated between ticks) adds M(q)q̈_d + C(q, q̇)q̇_d to the paper's law, \
             which makes the error dynamics exactly x̃̇ = (A − BK)x̃ whatever the reference. At 1 kHz in its \
             default `discrete` mode the max error over t ∈ [15, 20] s is {} per link with the feedforward and \
             {} without it (the plateau of eq. 33); {} with the other modes. What remains with the feedforward \
             is the sampling: q̈_d and q̇_d are held over each 1 ms tick. At 100 Hz: {}. The `discrete` mode \
             designs the gain for the zero-order-hold discretization over the actual dt; the continuous-time \
             designs `flow` and `sdre` assume continuous application of u, and at this rate the closed loop of \
             the sampled continuous gain is unstable.\n",
            fmt_e(&with),
            fmt_e(&without),
            modes_1k.join(", "),
            at100.join("; ")
        );
    }
    s
}

/// The checks run before the simulation, from the summaries `cargo xtask
/// compare` and `cargo xtask verify` write beside their reports.
fn checks_section(root: &std::path::Path) -> String {
    let mut s = String::new();
    let summary = |file: &str| -> Option<serde_json::Value> {
        serde_json::from_str(&std::fs::read_to_string(root.join(file)).ok()?).ok()
    };
    let _ = writeln!(s, "## Checks run before the simulation\n");
    let count = |v: &serde_json::Value, k: &str| v.get(k).and_then(serde_json::Value::as_u64);
    match summary("target/compare/cylindrical.json") {
        Some(c) => {
            let _ = writeln!(
                s,
                "- Hand-derived equations (`cargo xtask compare cylindrical`, `target/compare/cylindrical.md`): {} entries: {} exact, {} rounding, {} MISMATCH.",
                count(&c, "entries").unwrap_or(0),
                count(&c, "exact").unwrap_or(0),
                count(&c, "rounding").unwrap_or(0),
                count(&c, "mismatch").unwrap_or(0)
            );
        }
        None => {
            let _ = writeln!(s, "- Hand-derived comparison: not run.");
        }
    }
    match summary("target/verify/summary.json")
        .as_ref()
        .and_then(|v| v.get("casadi"))
        .and_then(serde_json::Value::as_str)
    {
        Some("agree") => {
            let _ = writeln!(s, "- CasADi verification (`target/verify/report.md`): every generated function agrees (relative error ≤ 1e-10).");
        }
        Some(_) => {
            let _ = writeln!(
                s,
                "- CasADi verification: FAILURES, see `target/verify/report.md`."
            );
        }
        None => {
            let _ = writeln!(s, "- CasADi verification: not run.");
        }
    }
    s
}

/// The figures, each as PNG with a link to its SVG.
fn figures_section(figs: &[(String, String)]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\n## Figures\n");
    for (stem, caption) in figs {
        let _ = writeln!(
            s,
            "### {caption}\n\n![{caption}]({stem}.png)\n\n([SVG]({stem}.svg))\n"
        );
    }
    let _ = writeln!(
        s,
        "Runs that diverged are drawn until their divergence time; the axes are scaled to the runs that did \
         not diverge, and curves leaving that range are clipped at its edge.\n"
    );
    s
}

fn fmt_e(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.1e}"))
        .collect::<Vec<_>>()
        .join(" / ")
}

fn fmt(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.2}"))
        .collect::<Vec<_>>()
        .join(" / ")
}
