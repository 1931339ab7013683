//! Plots like the paper's figures, as SVG and PNG (the font is bundled: a fresh machine has
//! none). `auv-stack plot RUN_DIR` and, unless `--no-plots`, the end of every `run`:
//!
//! * `map` — waypoints, task edges (width by weight), every planned route, the executed
//!   trajectory, the a-priori obstacles of the flown edges (a large mission's map numbers
//!   only the route's waypoints and draws the unflown task edges faint);
//! * `depth` — depth profile of the trajectory;
//! * `path_calls` — violation, path time and path cost against PSO iteration for every
//!   path-planner call (paper Fig. 7–9 b–d);
//! * `time_budget` — T_available and T_route at every route-planner call (paper Fig. 10).
//!
//! `batch` adds `fig10_mission_time`, `fig11_cost_weight`, `fig12_cpu` over its missions.

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::report::Report;
use super::summary::{RunRow, Summary};

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn fonts() -> anyhow::Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    anyhow::ensure!(ok, "the bundled font could not be loaded");
    Ok(())
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// Something that draws itself on any backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// Draw `fig` into `<base>.svg` and `<base>.png`.
fn both(base: &Path, size: (u32, u32), fig: &impl Figure) -> anyhow::Result<()> {
    fonts()?;
    let svg = base.with_extension("svg");
    let png = base.with_extension("png");
    let run = |r: DrawResult, p: &Path| r.map_err(|e| anyhow::anyhow!("{}: {e}", p.display()));
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        run(root.fill(&WHITE).map_err(Into::into), &svg)?;
        run(fig.draw(&root), &svg)?;
        run(root.present().map_err(Into::into), &svg)?;
    }
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        run(root.fill(&WHITE).map_err(Into::into), &png)?;
        run(fig.draw(&root), &png)?;
        run(root.present().map_err(Into::into), &png)?;
    }
    Ok(())
}

/// A named series of (x, y) points in a colour.
type Series = (String, Vec<(f64, f64)>, RGBColor);
/// A path-planner call's label and its (violation, T_path, cost) per iteration.
type History = (String, Vec<(f64, f64, f64)>);

/// A line chart: named series of (x, y) points.
struct Lines {
    title: String,
    x_label: String,
    y_label: String,
    series: Vec<Series>,
    /// Draw points instead of lines.
    points: bool,
    /// The quantity cannot be negative: the axis starts at 0.
    non_negative: bool,
}

fn bounds(series: &[Series]) -> (f64, f64, f64, f64) {
    let mut b = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (_, pts, _) in series {
        for &(x, y) in pts {
            if x.is_finite() && y.is_finite() {
                b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
            }
        }
    }
    if !b.0.is_finite() {
        return (0.0, 1.0, 0.0, 1.0);
    }
    let pad = |lo: f64, hi: f64| {
        if hi - lo < 1e-9 {
            // A flat series: centre it in a unit range rather than zooming into rounding.
            return (lo - 0.5, hi + 0.5);
        }
        let d = (hi - lo) * 0.05;
        (lo - d, hi + d)
    };
    let (x0, x1) = pad(b.0, b.1);
    let (y0, y1) = pad(b.2, b.3);
    (x0, x1, y0, y1)
}

impl Figure for Lines {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let (x0, x1, mut y0, mut y1) = bounds(&self.series);
        if self.non_negative {
            y0 = y0.max(0.0);
            y1 = y1.max(y0 + 1e-3);
        }
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .label_style(("sans-serif", 14))
            .draw()?;
        for (name, pts, color) in &self.series {
            let c = *color;
            if self.points {
                chart
                    .draw_series(pts.iter().map(|&(x, y)| Circle::new((x, y), 3, c.filled())))?
                    .label(name.as_str())
                    .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
            } else {
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?
                    .label(name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
        Ok(())
    }
}

fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    C[i % C.len()]
}

fn lines(base: &Path, size: (u32, u32), l: &Lines) -> anyhow::Result<()> {
    both(base, size, l)
}

struct MapFigure<'a>(&'a RunData);

impl Figure for MapFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        map(root, self.0)
    }
}

/// Three stacked panels.
struct Stack(Vec<Lines>);

impl Figure for Stack {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let parts = root.split_evenly((self.0.len(), 1));
        for (l, part) in self.0.iter().zip(parts.iter()) {
            l.draw(part)?;
        }
        Ok(())
    }
}

/// Everything a run's plots need, read from its directory.
struct RunData {
    report: Report,
    mission: shared_types::Mission,
    scenario: shared_types::Scenario,
    trajectory: Vec<[f64; 4]>,
    histories: Vec<History>,
}

fn load(dir: &Path) -> anyhow::Result<RunData> {
    let report: Report = serde_json::from_slice(&std::fs::read(dir.join("report.json"))?)?;
    let mission = shared_types::Mission::load(Some(&dir.join("mission.toml")))?;
    let scenario = shared_types::Scenario::generate(&mission)?;
    let mut trajectory = Vec::new();
    if let Ok(text) = std::fs::read_to_string(dir.join("trajectory.csv")) {
        for l in text.lines().skip(1) {
            let v: Vec<f64> = l.split(',').filter_map(|x| x.parse().ok()).collect();
            if v.len() == 4 {
                trajectory.push([v[0], v[1], v[2], v[3]]);
            }
        }
    }
    let mut histories = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    if let Ok(text) = std::fs::read_to_string(dir.join("path-history.jsonl")) {
        for l in text.lines() {
            let Ok(v) = serde_json::from_str::<serde_json::Value>(l) else {
                continue;
            };
            let key = (
                v["route_version"].as_u64(),
                v["edge_index"].as_u64(),
                v["path_id"].as_u64(),
            );
            if !seen.insert(key) {
                continue;
            }
            let h: Vec<(f64, f64, f64)> = v["history"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .map(|r| {
                            (
                                r["violation"].as_f64().unwrap_or(0.0),
                                r["t_path"].as_f64().unwrap_or(0.0),
                                r["cost"].as_f64().unwrap_or(0.0),
                            )
                        })
                        .collect()
                })
                .unwrap_or_default();
            let label = format!(
                "call {} ({}{})",
                v["call_no"].as_u64().unwrap_or(0),
                v["edge"].as_str().unwrap_or("?"),
                if v["path_id"].as_u64().unwrap_or(0) > 0 {
                    ", re-plan"
                } else {
                    ""
                }
            );
            histories.push((label, h));
        }
    }
    Ok(RunData {
        report,
        mission,
        scenario,
        trajectory,
        histories,
    })
}

fn map<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &RunData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let s = &d.scenario;
    let f = &s.field;
    let (main, depth) = root.split_vertically(root.dim_in_pixel().1 * 3 / 4);
    let mut chart = ChartBuilder::on(&main)
        .caption(
            format!(
                "Mission map — {}, seed {}: weight {}, {:.0} s of {:.0} s, {} re-plans",
                d.mission.name,
                s.seed,
                d.report.total_weight,
                d.report.mission_time_s,
                d.report.t_available_s,
                d.report.replans
            ),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(f.x_min_m..f.x_min_m + f.x_m, f.y_min_m..f.y_min_m + f.y_m)?;
    chart
        .configure_mesh()
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 13))
        .draw()?;
    let pos = |id: u32| s.waypoint(id).map(|w| (w.x, w.y));
    // Task edges, width by weight.
    let max_w = s.tasks.iter().map(|t| t.weight).fold(1.0, f64::max);
    let task_colour = RGBColor(255, 170, 60);
    let mut labelled = false;
    // A large mission's map would be all task edges: the ones not flown are drawn faint.
    let flown: std::collections::BTreeSet<(u32, u32)> = d
        .report
        .final_route
        .windows(2)
        .map(|p| (p[0].min(p[1]), p[0].max(p[1])))
        .collect();
    let thin = s.tasks.len() > LARGE_TASKS;
    for t in &s.tasks {
        if let (Some(a), Some(b)) = (pos(t.from), pos(t.to)) {
            let w = 1 + (5.0 * t.weight / max_w) as u32;
            let style = if thin && !flown.contains(&(t.from, t.to)) {
                task_colour.mix(0.35).stroke_width(1)
            } else {
                task_colour.stroke_width(w)
            };
            let drawn = chart.draw_series(LineSeries::new(vec![a, b], style))?;
            if !std::mem::replace(&mut labelled, true) {
                drawn
                    .label(format!("task edge (width by weight, up to {max_w})"))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], task_colour.stroke_width(4))
                    });
            }
        }
    }
    draw_obstacles(&mut chart, d)?;
    // Each planned route.
    for (i, c) in d.report.route_calls.iter().enumerate() {
        let pts: Vec<(f64, f64)> = c.sequence.iter().filter_map(|w| pos(*w)).collect();
        let color = palette(i + 2);
        chart
            .draw_series(LineSeries::new(pts, color.mix(0.6).stroke_width(2)))?
            .label(format!("route v{} ({:?})", c.version, c.reason))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    // The executed trajectory.
    chart
        .draw_series(LineSeries::new(
            d.trajectory.iter().map(|p| (p[1], p[2])),
            BLACK.stroke_width(2),
        ))?
        .label("executed trajectory")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    draw_waypoints(&mut chart, s, &d.report.final_route)?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()?;
    depth_profile(&depth, d)
}

/// Maps of more waypoints or tasks than these are thinned (labels, unflown task edges).
const LARGE_WAYPOINTS: usize = 100;
const LARGE_TASKS: usize = 50;

type MapChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The a-priori obstacles of the flown edges, one legend entry per kind.
fn draw_obstacles<DB: DrawingBackend>(chart: &mut MapChart<'_, DB>, d: &RunData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let s = &d.scenario;
    let mut kinds_labelled = [false; 3];
    for pair in d.report.final_route.windows(2) {
        for o in s.edge_obstacles(&d.mission, pair[0], pair[1]) {
            use shared_types::obstacle::ObstacleKind;
            let (c, k, name) = match o.kind {
                ObstacleKind::Static => (RGBColor(120, 120, 120), 0, "static obstacle"),
                ObstacleKind::Uncertain => (
                    RGBColor(230, 140, 30),
                    1,
                    "uncertain obstacle (bound r + 3σ)",
                ),
                ObstacleKind::Moving => (RGBColor(220, 40, 40), 2, "moving obstacle (at entry)"),
            };
            let pts: Vec<(f64, f64)> = (0..=24)
                .map(|k| {
                    let a = k as f64 / 24.0 * std::f64::consts::TAU;
                    (
                        o.center[0] + o.radius_bound * a.cos(),
                        o.center[1] + o.radius_bound * a.sin(),
                    )
                })
                .collect();
            let drawn = chart.draw_series(LineSeries::new(pts, c.stroke_width(1)))?;
            if !std::mem::replace(&mut kinds_labelled[k], true) {
                drawn
                    .label(name)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.stroke_width(1)));
            }
        }
    }
    Ok(())
}

/// The waypoints, numbered; start and destination in green. Above [`LARGE_WAYPOINTS`]
/// only the final route's waypoints carry their numbers, and the dots are smaller.
fn draw_waypoints<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    s: &shared_types::Scenario,
    route: &[u32],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let large = s.waypoints.len() > LARGE_WAYPOINTS;
    let on_route: std::collections::BTreeSet<u32> = route.iter().copied().collect();
    let dot = if large { 2 } else { 4 };
    let mut ends_labelled = [false; 2];
    for w in &s.waypoints {
        let end = w.id == s.start || w.id == s.destination;
        let c = if end {
            RGBColor(30, 160, 60)
        } else {
            RGBColor(40, 80, 220)
        };
        let drawn = chart.draw_series(std::iter::once(Circle::new((w.x, w.y), dot, c.filled())))?;
        if !std::mem::replace(&mut ends_labelled[usize::from(end)], true) {
            drawn
                .label(if end {
                    "start / destination"
                } else {
                    "waypoint"
                })
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        }
        if large && !on_route.contains(&w.id) && !end {
            continue;
        }
        chart.draw_series(std::iter::once(Text::new(
            format!("{}", w.id),
            (w.x + 60.0, w.y + 60.0),
            ("sans-serif", 12),
        )))?;
    }
    Ok(())
}

/// The depth of the executed trajectory over time (the map's lower panel).
fn depth_profile<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, d: &RunData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let f = &d.scenario.field;
    let t_max = d.trajectory.last().map_or(1.0, |p| p[0]).max(1.0);
    let mut dc = ChartBuilder::on(area)
        .caption("Depth profile", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max, f.depth_m..0.0)?;
    dc.configure_mesh()
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .x_desc("time (s)")
        .y_desc("depth (m)")
        .label_style(("sans-serif", 12))
        .draw()?;
    dc.draw_series(LineSeries::new(
        d.trajectory.iter().map(|p| (p[0], p[3])),
        RGBColor(31, 119, 180).stroke_width(2),
    ))?;
    Ok(())
}

/// Plots of one run directory.
pub fn run_plots(dir: &Path) -> anyhow::Result<Vec<String>> {
    let d = load(dir)?;
    let mut written = Vec::new();
    both(&dir.join("map"), (1200, 1400), &MapFigure(&d))?;
    written.push("map".to_string());
    // Fig. 7–9 (b–d): violation, path time, cost per iteration.
    let series = |k: usize| -> Vec<Series> {
        d.histories
            .iter()
            .enumerate()
            .map(|(i, (name, h))| {
                let pts = h
                    .iter()
                    .enumerate()
                    .map(|(it, r)| (it as f64, [r.0, r.1, r.2][k]))
                    .collect();
                (name.clone(), pts, palette(i))
            })
            .collect()
    };
    let of_run = format!("{}, seed {}", d.mission.name, d.scenario.seed);
    let panels: Vec<Lines> = [
        (
            "(b) collision violation of the best path per PSO iteration",
            "violation (0 = clear)",
        ),
        (
            "(c) path time of the best path per PSO iteration",
            "T_path (s)",
        ),
        ("(d) path cost of the best path per PSO iteration", "cost"),
    ]
    .iter()
    .enumerate()
    .map(|(k, (title, y))| Lines {
        title: format!("{title} — {of_run}"),
        x_label: "iteration".into(),
        y_label: y.to_string(),
        series: series(k),
        points: false,
        non_negative: true,
    })
    .collect();
    both(&dir.join("path_calls"), (1200, 1500), &Stack(panels))?;
    written.push("path_calls".to_string());
    let calls = &d.report.route_calls;
    lines(
        &dir.join("time_budget"),
        (1000, 600),
        &Lines {
            title: format!("Time budget at every route-planner call (paper Fig. 10) — {of_run}"),
            x_label: "route-planner call".into(),
            y_label: "seconds".into(),
            series: vec![
                (
                    "T_available".into(),
                    calls
                        .iter()
                        .map(|c| (f64::from(c.call_no), c.t_available_s))
                        .collect(),
                    palette(0),
                ),
                (
                    "T_route".into(),
                    calls
                        .iter()
                        .map(|c| (f64::from(c.call_no), c.t_route_s))
                        .collect(),
                    palette(1),
                ),
            ],
            points: true,
            non_negative: true,
        },
    )?;
    written.push("time_budget".to_string());
    Ok(written)
}

/// The batch's figures (paper Fig. 10–12 over many missions).
pub fn batch_plots(s: &Summary, dir: &Path) -> anyhow::Result<()> {
    let x = |r: &RunRow| r.seed as f64;
    let seeds = match (s.per_run.first(), s.per_run.last()) {
        (Some(a), Some(b)) => format!("seeds {}..{}, {} missions", a.seed, b.seed, s.runs),
        _ => "no missions".to_string(),
    };
    lines(
        &dir.join("fig10_mission_time"),
        (1000, 600),
        &Lines {
            title: format!("Mission time vs T_available (Fig. 10) — {seeds}"),
            x_label: "seed".into(),
            y_label: "seconds".into(),
            series: vec![
                (
                    "mission time".into(),
                    s.per_run.iter().map(|r| (x(r), r.mission_time_s)).collect(),
                    palette(0),
                ),
                (
                    "T_available".into(),
                    s.per_run.iter().map(|r| (x(r), r.t_available_s)).collect(),
                    palette(3),
                ),
            ],
            points: true,
            non_negative: true,
        },
    )?;
    lines(
        &dir.join("fig11_cost_weight"),
        (1000, 600),
        &Lines {
            title: format!("Route cost and collected weight per mission (Fig. 11) — {seeds}"),
            x_label: "seed".into(),
            y_label: "cost / weight".into(),
            series: vec![
                (
                    "mean route cost".into(),
                    s.per_run
                        .iter()
                        .map(|r| (x(r), r.mean_route_cost))
                        .collect(),
                    palette(0),
                ),
                (
                    "final route cost".into(),
                    s.per_run
                        .iter()
                        .map(|r| (x(r), r.final_route_cost))
                        .collect(),
                    palette(1),
                ),
                (
                    "total weight".into(),
                    s.per_run.iter().map(|r| (x(r), r.total_weight)).collect(),
                    palette(2),
                ),
            ],
            points: true,
            non_negative: true,
        },
    )?;
    let med = |v: &[f64]| super::stats::percentile(v, 0.5);
    lines(
        &dir.join("fig12_cpu"),
        (1000, 600),
        &Lines {
            title: format!("CPU time per planner call (median per mission, Fig. 12) — {seeds}"),
            x_label: "seed".into(),
            y_label: "ms".into(),
            series: vec![
                (
                    "route planner".into(),
                    s.per_run
                        .iter()
                        .map(|r| (x(r), med(&r.route_cpu_ms)))
                        .collect(),
                    palette(0),
                ),
                (
                    "path planner".into(),
                    s.per_run
                        .iter()
                        .map(|r| (x(r), med(&r.path_cpu_ms)))
                        .collect(),
                    palette(1),
                ),
            ],
            points: true,
            non_negative: true,
        },
    )?;
    Ok(())
}

/// Axis tick text: whole numbers without a decimal point, others to 3 decimals at most.
fn tick(v: &f64) -> String {
    if v.fract() == 0.0 || v.abs() >= 100.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    }
}
