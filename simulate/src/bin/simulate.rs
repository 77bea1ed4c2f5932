//! `simulate --model NAME --controller NAME [--t-end T] [--s0 care|identity]
//! [--x0 v,v,..] [--ref "e1; e2; .."] [--rtol R] [--out DIR]`: one closed-loop
//! run of any generated arm. With `--rate HZ`, `--mode flow|sdre|discrete`,
//! `--feedforward on|off` or `--torque-limit a,b,..|module` (or `--controller
//! tracker`) the controller is the fixed-rate tracker of `riccati-runtime`,
//! sampled at HZ (default 1000) with zero-order hold; q̈_d for its
//! feedforward is exact for the default references and by central
//! differences of the velocity entries for `--ref`. The reference x_d(t) is given as one expression
//! of `t` per state in the arm language (`sin(t)`, `1 + cos(t)`, `t^2/2`, …);
//! by default it is the paper's for the cylindrical arm and
//! q_d,i = 0.5 sin(t + i), q̇_d,i = 0.5 cos(t + i) otherwise. Writes the
//! metrics table to stdout and the figures and `metrics.json` to DIR
//! (default target/simulate/<model>-<controller>).

use std::path::PathBuf;

use proc_macro2::{Span, TokenStream, TokenTree};
use riccati_core::expr::{Ctx, Evaluator, Id};
use riccati_core::resolve::{self, Names};
use riccati_core::syntax::parse_expr;
use riccati_core::Error;
use simulate::controllers::{by_name, InitialS};
use simulate::report::{figures, metrics_json, metrics_table, register_font};
use simulate::sampled::{
    default_reference_with_accel, mode_by_name, paper_reference_with_accel, simulate_sampled,
    tracker_by_name, with_accel, ReferenceWithAccel, SampledSettings, TrackerSettings,
};
use simulate::{default_reference, paper_reference, simulate, Plant, Settings, PAPER_X0};

/// The names of a reference trajectory: only the time `t`.
struct TimeOnly;

impl Names for TimeOnly {
    fn resolve(&mut self, ctx: &mut Ctx, id: &proc_macro2::Ident) -> Result<Id, Error> {
        if id == "t" {
            Ok(ctx.named("t"))
        } else {
            Err(Error::new(
                id.span(),
                format!("unknown symbol `{id}` in the reference: only `t` is allowed"),
            ))
        }
    }
}

/// Most ticks of one fixed-rate run (`--rate` × `--t-end`): about a minute
/// for the 3-DOF arm, under an hour for the Panda.
const MAX_TICKS: f64 = 1e7;

/// Most tokens of one `--ref` entry.
const REF_TOKENS: usize = 2_000;

/// A reference from `;`-separated expressions of t.
fn reference_from(
    text: &str,
    ns: usize,
    t_end: f64,
) -> Result<Box<dyn Fn(f64) -> Vec<f64>>, String> {
    let mut ctx = Ctx::new();
    let t = ctx.symbol("t");
    let mut ids = Vec::new();
    for (k, part) in text.split(';').enumerate() {
        let ts: TokenStream = part
            .parse()
            .map_err(|e| format!("reference entry {}: {e}", k + 1))?;
        // a reference is a few terms; setting up thousands of distinct
        // transcendental terms took half a minute
        riccati_core::syntax::check_size(
            &ts,
            REF_TOKENS,
            "the entry",
            "a reference is a few terms of t",
        )
        .map_err(|e| format!("reference entry {}: {}", k + 1, e.message))?;
        let toks: Vec<TokenTree> = ts.into_iter().collect();
        let e = parse_expr(&toks, Span::call_site())
            .map_err(|e| format!("reference entry {}: {}", k + 1, e.message))?;
        ids.push(
            resolve::lower(&mut ctx, &e, &mut TimeOnly)
                .map_err(|e| format!("reference entry {}: {}", k + 1, e.message))?,
        );
    }
    if ids.len() != ns {
        return Err(format!(
            "the reference needs {ns} expressions (one per state), found {}",
            ids.len()
        ));
    }
    if let Some(f) = ctx.take_fault() {
        return Err(format!("the reference: {f}"));
    }
    let ev = Evaluator::new(&ctx, &ids);
    let slot = t.index();
    // a reference that is not finite somewhere on a fine grid of the run's
    // time span is refused before it reaches a solver
    for k in 0..=10_000 {
        let tv = k as f64 * t_end / 10_000.0;
        let mut env = vec![0.0; slot + 1];
        env[slot] = tv;
        if let Some(i) = ev.eval(&env).iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "reference entry {} is not finite at t = {tv} s",
                i + 1
            ));
        }
    }
    Ok(Box::new(move |tv| {
        let mut env = vec![0.0; slot + 1];
        env[slot] = tv;
        ev.eval(&env)
    }))
}

fn main() {
    if let Err(e) = real_main() {
        eprintln!("simulate: {e}");
        std::process::exit(2);
    }
}

/// The command line as given.
#[derive(Default)]
struct Args {
    model: Option<String>,
    controller: Option<String>,
    s0: Option<InitialS>,
    x0: Option<Vec<f64>>,
    reference: Option<String>,
    out: Option<PathBuf>,
    settings: Settings,
    tracker: Option<TrackerSettings>,
    rate: Option<f64>,
}

fn real_main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let a = parse(&args)?;
    check_bounds(&a.settings, a.rate)?;
    let Args {
        model,
        controller,
        s0,
        x0,
        reference,
        out,
        settings,
        tracker,
        rate,
    } = a;
    let model = model.ok_or("--model NAME is required")?;
    let controller = match (controller, &tracker) {
        (Some(c), Some(_)) if c != "tracker" => {
            return Err(format!(
                "--rate, --mode, --feedforward and --torque-limit run the fixed-rate tracker; \
                 `--controller {c}` is a continuous-time controller (leave it out, or say `--controller tracker`)"
            ))
        }
        (Some(c), _) => c,
        (None, Some(_)) => "tracker".to_string(),
        (None, None) => {
            return Err("--controller NAME is required (paper, paper-identity, flow, sdre, pid, tracker)".into())
        }
    };
    let plant = Plant::by_name(&model).ok_or_else(|| {
        let names: Vec<&str> = generated::registry::ARMS.iter().map(|a| a.name).collect();
        format!("no generated arm `{model}`; have {}", names.join(", "))
    })?;
    let ns = plant.state();
    let n = plant.dof();
    let reference_text = reference.clone();
    let reference: Box<dyn Fn(f64) -> Vec<f64>> = match reference {
        Some(text) => reference_from(&text, ns, settings.t_end)?,
        None if model == "cylindrical" => Box::new(paper_reference),
        None => Box::new(default_reference(n)),
    };
    if !plant.arm.jacobians && (controller == "flow" || controller.starts_with("paper")) {
        return Err(format!(
            "`{model}` was generated with `jacobians: false`, and `--controller {controller}` integrates S with the Riccati Jacobians; use sdre, pid or tracker (--rate HZ) for this arm"
        ));
    }
    if let Some(InitialS::Given(v)) = &s0 {
        if v.len() != plant.riccati() {
            return Err(format!(
                "--s0 needs {} packed entries for `{model}` (its upper triangle, row by row), found {}",
                plant.riccati(),
                v.len()
            ));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err("--s0: every entry must be a finite number".into());
        }
    }
    let x0 = initial_state(x0, &model, ns)?;
    let tr = if controller == "tracker" {
        let ts = tracker.unwrap_or_default();
        let mut c = tracker_by_name(&model, &x0, &ts)?;
        let with_acc: Box<ReferenceWithAccel> = match reference_text {
            Some(text) => with_accel(reference_from(&text, ns, settings.t_end)?, n),
            None if model == "cylindrical" => Box::new(paper_reference_with_accel),
            None => Box::new(default_reference_with_accel(n)),
        };
        let ss = SampledSettings {
            t_end: settings.t_end,
            rate_hz: rate.unwrap_or(1000.0),
            rtol: settings.rtol.min(1e-9),
            ..SampledSettings::default()
        };
        let mut tr = simulate_sampled(plant, c.as_mut(), with_acc.as_ref(), &x0, &ss);
        tr.controller = format!("{} @ {} Hz", tr.controller, ss.rate_hz);
        tr
    } else {
        let mut ctl =
            by_name(&controller, s0).ok_or(format!("unknown controller `{controller}`"))?;
        simulate(
            plant,
            ctl.as_mut(),
            reference.as_ref(),
            &x0,
            &settings,
            |_| {},
        )
    };
    write_outputs(&tr, &settings, out, &model, &controller, n)
}

/// The arguments, each checked on its own.
fn parse(args: &[String]) -> Result<Args, String> {
    let mut parsed = Args::default();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut val = || it.next().cloned().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--model" => parsed.model = Some(val()?),
            "--controller" => parsed.controller = Some(val()?),
            "--t-end" => {
                parsed.settings.t_end = val()?.parse().map_err(|_| "--t-end needs a number")?
            }
            "--rtol" => {
                parsed.settings.rtol = val()?.parse().map_err(|_| "--rtol needs a number")?
            }
            "--s0" => {
                parsed.s0 = Some(match val()?.as_str() {
                    "care" => InitialS::Care,
                    "identity" => InitialS::Identity,
                    other => {
                        let v: Result<Vec<f64>, _> =
                            other.split(',').map(|x| x.trim().parse::<f64>()).collect();
                        InitialS::Given(
                            v.map_err(|_| "--s0 is care, identity or packed numbers a,b,..")?,
                        )
                    }
                })
            }
            "--x0" => {
                let v: Result<Vec<f64>, _> =
                    val()?.split(',').map(|x| x.trim().parse::<f64>()).collect();
                parsed.x0 = Some(v.map_err(|_| "--x0 needs comma-separated numbers")?);
            }
            "--ref" => parsed.reference = Some(val()?),
            "--rate" => {
                let r: f64 = val()?
                    .parse()
                    .map_err(|_| "--rate needs a number of ticks per second")?;
                if !(r.is_finite() && r > 0.0) {
                    return Err(format!(
                        "--rate {r}: needs a positive number of ticks per second"
                    ));
                }
                parsed.tracker.get_or_insert(TrackerSettings::default());
                parsed.rate = Some(r);
            }
            "--mode" => {
                let v = val()?;
                let m = mode_by_name(&v)
                    .ok_or_else(|| format!("--mode `{v}`: expected flow, sdre or discrete"))?;
                parsed
                    .tracker
                    .get_or_insert(TrackerSettings::default())
                    .mode = Some(m);
            }
            "--feedforward" => {
                let f = match val()?.as_str() {
                    "on" => true,
                    "off" => false,
                    other => return Err(format!("--feedforward `{other}`: expected on or off")),
                };
                parsed
                    .tracker
                    .get_or_insert(TrackerSettings::default())
                    .feedforward = Some(f);
            }
            "--torque-limit" => {
                let text = val()?;
                let t = parsed.tracker.get_or_insert(TrackerSettings::default());
                if text == "module" {
                    t.module_limits = true;
                } else {
                    let v: Result<Vec<f64>, _> =
                        text.split(',').map(|x| x.trim().parse::<f64>()).collect();
                    t.torque_limit = Some(v.map_err(|_| {
                        "--torque-limit needs comma-separated numbers, one per joint, or `module` (the arm's effort_limit)"
                    })?);
                }
            }
            "--out" => parsed.out = Some(PathBuf::from(val()?)),
            other => return Err(format!("unknown argument `{other}`")),
        }
    }
    Ok(parsed)
}

/// The end time, the work of a fixed-rate run and the tolerance, bounded.
fn check_bounds(settings: &Settings, rate: Option<f64>) -> Result<(), String> {
    if !(settings.t_end.is_finite() && settings.t_end > 0.0 && settings.t_end <= 1e6) {
        return Err(format!(
            "--t-end {}: needs a finite end time in (0, 1e6] s",
            settings.t_end
        ));
    }
    // the work of a fixed-rate run is its number of ticks: bound that, not
    // only the end time (--rate 1e9 --t-end 10 is 1e10 ticks, half a day)
    if let Some(r) = rate {
        let ticks = r * settings.t_end;
        if ticks.is_nan() || ticks > MAX_TICKS {
            return Err(format!(
                "--rate {r} × --t-end {} = {ticks:e} ticks; at most {MAX_TICKS:e} (lower the rate or the end time)",
                settings.t_end
            ));
        }
    }
    if !(settings.rtol.is_finite() && settings.rtol >= 1e-14 && settings.rtol <= 0.1) {
        return Err(format!(
            "--rtol {}: needs a tolerance in [1e-14, 0.1]",
            settings.rtol
        ));
    }
    Ok(())
}

/// `--x0` checked against the arm, or the default start.
fn initial_state(x0: Option<Vec<f64>>, model: &str, ns: usize) -> Result<Vec<f64>, String> {
    Ok(match x0 {
        Some(v)
            if v.iter()
                .any(|x| !x.is_finite() || x.abs() > simulate::X_BOUND) =>
        {
            return Err(format!(
                "--x0: every entry must be a finite number of magnitude at most {:e}",
                simulate::X_BOUND
            ))
        }
        Some(v) if v.len() == ns => v,
        Some(v) => return Err(format!("--x0 needs {ns} numbers, found {}", v.len())),
        None if model == "cylindrical" => PAPER_X0.to_vec(),
        None => vec![0.0; ns],
    })
}

/// The figures and metrics.json of the run, and its metrics on stdout.
fn write_outputs(
    tr: &simulate::Trajectory,
    settings: &Settings,
    out: Option<PathBuf>,
    model: &str,
    controller: &str,
    n: usize,
) -> Result<(), String> {
    let from = (settings.t_end / 4.0).min(5.0);
    let m = tr.metrics(from);
    let out = out.unwrap_or_else(|| PathBuf::from(format!("target/simulate/{model}-{controller}")));
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    register_font()?;
    let joints: Vec<String> = (1..=n).map(|i| format!("q{i}")).collect();
    figures(std::slice::from_ref(tr), &out, settings.t_end, &joints)?;
    std::fs::write(
        out.join("metrics.json"),
        metrics_json(std::slice::from_ref(&m), from),
    )
    .map_err(|e| e.to_string())?;
    print!("{}", metrics_table(std::slice::from_ref(&m), from));
    if let Some((t, why)) = &tr.divergence {
        if why.starts_with(simulate::STEP_LIMIT) || why.contains("step limit") {
            println!("STOPPED at t = {t:.6} s: {why}");
        } else {
            println!("DIVERGED at t = {t:.6} s: {why}");
        }
    }
    println!("figures and metrics.json in {}", out.display());
    Ok(())
}
