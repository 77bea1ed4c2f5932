//! Figures (SVG and PNG, plotters), the metrics table (markdown and JSON)
//! and the verdict paragraph of the Section 5 reproduction. Every number in
//! the text is computed from the runs; nothing is written in advance.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{Metrics, Trajectory};

/// Fonts tried for the figures' text, in order (or `$REPRODUCE_FONT`).
pub const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Registers a TrueType font for plotters' text; a clear error when none is found.
pub fn register_font() -> Result<PathBuf, String> {
    let env = std::env::var("REPRODUCE_FONT").ok();
    let candidates: Vec<String> = env
        .into_iter()
        .chain(FONT_CANDIDATES.iter().map(|s| s.to_string()))
        .collect();
    for c in &candidates {
        if let Ok(bytes) = std::fs::read(c) {
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                .map_err(|_| format!("{c}: not a usable TrueType font"))?;
            return Ok(PathBuf::from(c));
        }
    }
    Err(format!(
        "no font for the figures: tried {}; install one (Debian: fonts-dejavu-core) or set REPRODUCE_FONT",
        candidates.join(", ")
    ))
}

/// Line styles: (colour, width, dash (on, off) or solid). Index 0 is the
/// reference ("desired"); run k of a figure set is drawn with style k + 1 in
/// every figure, so a controller keeps its colour and line throughout. Later
/// runs are drawn thinner and dashed, so a curve lying on an earlier one
/// (`flow` under `sdre`) stays visible.
/// (colour, width, dash (on, off) or solid).
type LineStyle = (RGBColor, u32, Option<(u32, u32)>);

const STYLES: [LineStyle; 13] = [
    (RGBColor(0, 0, 0), 1, Some((6, 4))),
    (RGBColor(214, 39, 40), 3, None),
    (RGBColor(255, 127, 14), 3, None),
    (RGBColor(31, 119, 180), 4, None),
    (RGBColor(44, 160, 44), 2, Some((10, 5))),
    (RGBColor(148, 103, 189), 2, None),
    (RGBColor(140, 86, 75), 3, None),
    (RGBColor(227, 119, 194), 2, Some((4, 3))),
    (RGBColor(127, 127, 127), 2, Some((12, 4))),
    (RGBColor(188, 189, 34), 2, None),
    (RGBColor(23, 190, 207), 2, Some((8, 3))),
    (RGBColor(31, 60, 90), 1, None),
    (RGBColor(120, 20, 20), 1, Some((3, 3))),
];

/// One curve: label and points.
pub struct Series {
    /// legend label
    pub label: String,
    /// (t, y) points, finite
    pub points: Vec<(f64, f64)>,
    /// index into the style table: 0 for the reference, k + 1 for run k
    pub style: usize,
}

/// A line chart with a y range that keeps the non-diverged curves readable.
pub struct Chart {
    /// title
    pub title: String,
    /// y-axis label
    pub y_label: String,
    /// curves
    pub series: Vec<Series>,
    /// explicit y range
    pub y_range: Option<(f64, f64)>,
}

fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    chart: &Chart,
    t_end: f64,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    area.fill(&WHITE).map_err(|e| e.to_string())?;
    let (lo, hi) = chart.y_range.unwrap_or_else(|| {
        let ys = chart
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1));
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        if lo.is_finite() {
            let pad = 0.05 * (hi - lo).max(1e-9);
            (lo - pad, hi + pad)
        } else {
            (-1.0, 1.0)
        }
    });
    // The legend has its own column at the right, so it never covers data.
    let (w, _) = area.dim_in_pixel();
    let (plot, legend) = area.split_horizontally(w.saturating_sub(LEGEND_WIDTH));
    let mut c = ChartBuilder::on(&plot)
        .caption(&chart.title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, lo..hi)
        .map_err(|e| e.to_string())?;
    c.configure_mesh()
        .x_desc("t [s]")
        .y_desc(&chart.y_label)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())?;
    // The reference (style 0) is drawn last, thin, on top of the runs that
    // follow it closely; the legend keeps the series order.
    let order = chart
        .series
        .iter()
        .enumerate()
        .filter(|(_, s)| s.style != 0)
        .chain(
            chart
                .series
                .iter()
                .enumerate()
                .filter(|(_, s)| s.style == 0),
        );
    for (k, s) in order {
        let (color, width, dash) = STYLES[s.style % STYLES.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .map(|&(t, y)| (t, y.clamp(lo, hi)))
            .collect();
        let style = color.stroke_width(width);
        match dash {
            Some((on, off)) => c.draw_series(DashedLineSeries::new(pts, on, off, style)),
            None => c.draw_series(LineSeries::new(pts, style)),
        }
        .map_err(|e| e.to_string())?;
        let y = 40 + 22 * k as i32;
        legend
            .draw(&PathElement::new(vec![(8, y), (40, y)], style))
            .map_err(|e| e.to_string())?;
        legend
            .draw(&Text::new(
                s.label.clone(),
                (46, y - 7),
                ("sans-serif", 13).into_font().color(&BLACK),
            ))
            .map_err(|e| e.to_string())?;
    }
    area.present().map_err(|e| e.to_string())
}

/// Width in pixels of the legend column.
const LEGEND_WIDTH: u32 = 300;

/// Writes `dir/name.svg` and `dir/name.png`.
pub fn save(chart: &Chart, dir: &Path, name: &str, t_end: f64) -> Result<(), String> {
    let svg = dir.join(format!("{name}.svg"));
    let png = dir.join(format!("{name}.png"));
    {
        let area = SVGBackend::new(&svg, (900 + LEGEND_WIDTH, 500)).into_drawing_area();
        draw(&area, chart, t_end)?;
    }
    {
        let area = BitMapBackend::new(&png, (900 + LEGEND_WIDTH, 500)).into_drawing_area();
        draw(&area, chart, t_end)?;
    }
    Ok(())
}

/// The y range that shows every run that did not diverge, with margin; runs
/// that diverged leave it (their values are clamped to the frame).
fn stable_range(
    runs: &[Trajectory],
    value: impl Fn(&Trajectory, usize) -> f64,
    extra: &[f64],
) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for r in runs.iter().filter(|r| r.divergence.is_none()) {
        for k in 0..r.t.len() {
            let v = value(r, k);
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    for &v in extra {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return None;
    }
    let pad = 0.1 * (hi - lo).max(1e-9);
    Some((lo - pad, hi + pad))
}

fn label(r: &Trajectory) -> String {
    match &r.divergence {
        Some((t, _)) => format!("{} (diverged at t = {t:.2e} s)", r.controller),
        None => r.controller.clone(),
    }
}

/// All figures of the reproduction; returns (file stem, caption) pairs.
pub fn figures(
    runs: &[Trajectory],
    dir: &Path,
    t_end: f64,
    joints: &[String],
) -> Result<Vec<(String, String)>, String> {
    let mut f = Figures {
        runs,
        dir,
        t_end,
        out: Vec::new(),
    };
    f.links(joints)?;
    f.controls(joints.len())?;
    f.errors(joints)?;
    f.error_log(joints.len())?;
    Ok(f.out)
}

/// The figures of a set of runs as they are drawn and saved.
struct Figures<'a> {
    runs: &'a [Trajectory],
    dir: &'a Path,
    t_end: f64,
    /// (file stem, caption) of each figure saved so far
    out: Vec<(String, String)>,
}

impl Figures<'_> {
    /// One series per run (style k + 1 for run k), its points from `points`.
    fn per_run(&self, points: impl Fn(&Trajectory) -> Vec<(f64, f64)>) -> Vec<Series> {
        self.runs
            .iter()
            .enumerate()
            .map(|(k, r)| Series {
                label: label(r),
                points: points(r),
                style: k + 1,
            })
            .collect()
    }

    /// Saves `chart` as `stem` (PNG and SVG) and records it.
    fn add(&mut self, chart: Chart, stem: String) -> Result<(), String> {
        save(&chart, self.dir, &stem, self.t_end)?;
        self.out.push((stem, chart.title));
        Ok(())
    }

    /// Figures 2–4: each link's trajectory against the reference.
    fn links(&mut self, joints: &[String]) -> Result<(), String> {
        let runs = self.runs;
        let reference = runs.iter().max_by_key(|r| r.t.len());
        for (i, joint) in joints.iter().enumerate() {
            let mut series = Vec::new();
            if let Some(r) = reference {
                series.push(Series {
                    label: "desired".into(),
                    points: r.t.iter().zip(&r.x_ref).map(|(t, x)| (*t, x[i])).collect(),
                    style: 0,
                });
            }
            series
                .extend(self.per_run(|r| r.t.iter().zip(&r.x).map(|(t, x)| (*t, x[i])).collect()));
            let extra: Vec<f64> = reference
                .map(|r| r.x_ref.iter().map(|x| x[i]).collect())
                .unwrap_or_default();
            let chart = Chart {
                title: format!(
                    "Figure {}: trajectory tracking of link {} ({joint})",
                    2 + i,
                    i + 1
                ),
                y_label: joint.clone(),
                y_range: stable_range(runs, |r, k| r.x[k][i], &extra),
                series,
            };
            self.add(chart, format!("fig{}_link{}", 2 + i, i + 1))?;
        }
        Ok(())
    }

    /// Figures 5–7: each link's control function.
    fn controls(&mut self, n: usize) -> Result<(), String> {
        for i in 0..n {
            let chart = Chart {
                title: format!(
                    "Figure {}: control function of link {} (u{})",
                    2 + n + i,
                    i + 1,
                    i + 1
                ),
                y_label: format!("u{}", i + 1),
                y_range: stable_range(self.runs, |r, k| r.u[k][i], &[]),
                series: self.per_run(|r| r.t.iter().zip(&r.u).map(|(t, u)| (*t, u[i])).collect()),
            };
            self.add(chart, format!("fig{}_u{}", 2 + n + i, i + 1))?;
        }
        Ok(())
    }

    /// Each link's tracking error.
    fn errors(&mut self, joints: &[String]) -> Result<(), String> {
        for (i, joint) in joints.iter().enumerate() {
            let chart = Chart {
                title: format!("Tracking error of link {} ({joint} − {joint}_d)", i + 1),
                y_label: "error".into(),
                y_range: stable_range(self.runs, |r, k| r.x[k][i] - r.x_ref[k][i], &[]),
                series: self.per_run(|r| {
                    r.t.iter()
                        .zip(r.x.iter().zip(&r.x_ref))
                        .map(|(t, (x, d))| (*t, x[i] - d[i]))
                        .collect()
                }),
            };
            self.add(chart, format!("error_link{}", i + 1))?;
        }
        Ok(())
    }

    /// The tracking error on a log scale: decay to zero and plateaus show.
    fn error_log(&mut self, n: usize) -> Result<(), String> {
        let series = self.per_run(|r| {
            r.t.iter()
                .zip(r.x.iter().zip(&r.x_ref))
                .filter_map(|(t, (x, d))| {
                    let e = (0..n).map(|i| (x[i] - d[i]).abs()).fold(0.0, f64::max);
                    (e > 0.0).then(|| (*t, e.log10()))
                })
                .collect()
        });
        let chart = Chart {
            title: "Tracking error max_i |q_i − q_d,i| (log scale)".into(),
            y_label: "log10 error".into(),
            y_range: log_range(&series),
            series,
        };
        self.add(chart, "error_log".into())
    }
}

fn log_range(series: &[Series]) -> Option<(f64, f64)> {
    let ys = series.iter().flat_map(|s| s.points.iter().map(|p| p.1));
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    lo.is_finite().then(|| (lo.floor(), hi.ceil()))
}

/// ‖S(t)‖₂ (the largest |eigenvalue|) on a log scale over [0, `t_window`]:
/// `runs` are the Riccati runs sampled densely enough for the window. Writes
/// `dir/s_norm.{svg,png}`; `styles` gives each run's style index (k + 1 of
/// the figure set it belongs to).
pub fn s_norm_figure(
    runs: &[(&Trajectory, usize)],
    dir: &Path,
    t_window: f64,
) -> Result<(String, String), String> {
    let series: Vec<Series> = runs
        .iter()
        .map(|(r, style)| Series {
            label: label(r),
            points: r
                .t
                .iter()
                .zip(&r.s_eig)
                .filter(|(t, _)| **t <= t_window)
                .filter_map(|(t, e)| {
                    let v = e.0.abs().max(e.1.abs());
                    (v > 0.0 && v.is_finite()).then(|| (*t, v.log10()))
                })
                .collect(),
            style: *style,
        })
        .collect();
    let chart = Chart {
        title: format!("‖S(t)‖ over the first {t_window} s (log scale)"),
        y_label: "log10 ‖S‖₂".into(),
        y_range: log_range(&series),
        series,
    };
    save(&chart, dir, "s_norm", t_window)?;
    Ok(("s_norm".into(), chart.title))
}

fn fmt_vec(v: &[f64]) -> String {
    v.iter()
        .map(|x| {
            if *x != 0.0 && x.abs() < 1e-3 {
                format!("{x:.2e}")
            } else {
                format!("{x:.4}")
            }
        })
        .collect::<Vec<_>>()
        .join(" / ")
}

/// The metrics table in markdown.
pub fn metrics_table(metrics: &[Metrics], t_from: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| controller | RMS error t∈[{t_from}, end] (per link) | max error (per link) | max \\|u\\| (per link) | ∫u² dt (per link) | diverged at | wall time |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for m in metrics {
        let div = m
            .divergence_time
            .map_or("—".into(), |t| format!("{t:.1e} s"));
        let (rms, maxe) = if m.rms_error.iter().all(|v| v.is_nan()) {
            ("(diverged before the window)".to_string(), "—".to_string())
        } else {
            (fmt_vec(&m.rms_error), fmt_vec(&m.max_error))
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:.3} s |",
            m.controller,
            rms,
            maxe,
            fmt_vec(&m.max_u),
            fmt_vec(&m.energy),
            div,
            m.wall_seconds
        );
    }
    s
}

fn json_num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:?}")
    } else {
        "null".into()
    }
}

fn json_vec(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter()
            .map(|x| json_num(*x))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// The metrics as JSON.
pub fn metrics_json(metrics: &[Metrics], t_from: f64) -> String {
    let rows: Vec<String> = metrics
        .iter()
        .map(|m| {
            format!(
                "  {{\"controller\": \"{}\", \"rms_error\": {}, \"max_error\": {}, \"max_abs_u\": {}, \"control_energy\": {}, \"divergence_time\": {}, \"wall_seconds\": {}}}",
                m.controller,
                json_vec(&m.rms_error),
                json_vec(&m.max_error),
                json_vec(&m.max_u),
                json_vec(&m.energy),
                m.divergence_time.map_or("null".into(), json_num),
                json_num(m.wall_seconds)
            )
        })
        .collect();
    format!(
        "{{\"error_window_start\": {t_from}, \"runs\": [\n{}\n]}}\n",
        rows.join(",\n")
    )
}
