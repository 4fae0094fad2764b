//! Pictures of a run (SVG, `plotters`): top view (x–y), side views (x–z,
//! y–z) and space-time views (t–x, t–y).
//!
//! Spatial views draw buildings (grey), no-fly zones (red), the region each
//! moving obstacle sweeps while it exists (orange: the convex hull of its
//! box at start and end, as the box moves in a straight line), tasks
//! (dots; moving tasks as arrows from their position at the start of the
//! window to the end), and each agent's committed trajectory with its start
//! (square) and arrivals (cross, labelled with the time). Space-time views
//! project onto one axis against time: static obstacles are full-length
//! bands, a moving obstacle a slanted band over its lifetime, a moving task
//! a slanted line over its window, a static task a flat line; the
//! trajectories are x(t) or y(t). Projections lose one or two coordinates,
//! so a crossing in a picture is not a collision (the verifier decides
//! that).

use crate::summary::Summary;
use crate::traj::Trajectory;
use crate::{ReportError, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use scenario::{ObstacleKind, Scenario};
use std::path::{Path, PathBuf};

const BUILDING: RGBColor = RGBColor(140, 140, 140);
const NO_FLY: RGBColor = RGBColor(220, 50, 50);
const MOVING: RGBColor = RGBColor(255, 140, 0);
const TASK: RGBColor = RGBColor(0, 0, 0);

/// Colour of agent `id` in every picture.
pub fn agent_colour(id: usize) -> RGBColor {
    let [r, g, b] = viewer::AGENT_COLOURS[id % viewer::AGENT_COLOURS.len()];
    RGBColor(r, g, b)
}

/// Draws every picture into `dir`; returns the files written.
pub fn draw_all(
    scenario: &Scenario,
    summary: &Summary,
    trajs: &[Trajectory],
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for (file, a, b, title) in [
        ("top-view.svg", 0, 1, "top view (x-y)"),
        ("side-view-xz.svg", 0, 2, "side view (x-z)"),
        ("side-view-yz.svg", 1, 2, "side view (y-z)"),
    ] {
        let path = dir.join(file);
        draw_projection(scenario, summary, trajs, &path, a, b, title)?;
        out.push(path);
    }
    for (file, k, title) in [
        ("space-time-x.svg", 0, "space-time (t-x)"),
        ("space-time-y.svg", 1, "space-time (t-y)"),
    ] {
        let path = dir.join(file);
        draw_space_time(scenario, summary, trajs, &path, k, title)?;
        out.push(path);
    }
    Ok(out)
}

fn perr<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// The legend box of every chart of the report, at `pos`.
pub(crate) fn legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    pos: SeriesLabelPosition,
) -> std::result::Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(pos)
        .draw()
        .map_err(|x| x.to_string())
}

/// Semi-transparent dots, one per run (sweep and scale plots).
pub(crate) fn dots<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    points: Vec<(f64, f64)>,
    colour: RGBColor,
) -> std::result::Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate<From = (f64, f64)>,
{
    chart
        .draw_series(
            points
                .into_iter()
                .map(|p| Circle::new(p, 3, colour.mix(0.6).filled())),
        )
        .map(|_| ())
        .map_err(|x| x.to_string())
}

/// A line two pixels wide with its legend entry (every chart's series).
pub(crate) fn labelled_line<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    points: Vec<(f64, f64)>,
    colour: RGBColor,
    label: impl Into<String>,
) -> std::result::Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate<From = (f64, f64)>,
{
    chart
        .draw_series(LineSeries::new(points, colour.stroke_width(2)))
        .map_err(|x| x.to_string())?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    Ok(())
}

/// Red crosses for failed runs, with a legend entry (nothing if none).
pub(crate) fn failures<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    points: Vec<(f64, f64)>,
    label: &str,
) -> std::result::Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate<From = (f64, f64)>,
{
    if points.is_empty() {
        return Ok(());
    }
    chart
        .draw_series(
            points
                .into_iter()
                .map(|p| Cross::new(p, 6, RED.stroke_width(2))),
        )
        .map_err(|x| x.to_string())?
        .label(label)
        .legend(|(x, y)| Cross::new((x + 10, y), 5, RED.stroke_width(2)));
    Ok(())
}

/// Agent `id`'s name in the legends (empty for an id the scenario lacks).
fn agent_name(s: &Scenario, id: usize) -> String {
    s.agents.get(id).map_or(String::new(), |x| x.name.clone())
}

const AXIS: [&str; 3] = ["x (m)", "y (m)", "z (m)"];

/// Size in pixels with the aspect of the two ranges (clamped).
fn canvas(w: f64, h: f64) -> (u32, u32) {
    let aspect = (h / w).clamp(0.3, 1.5);
    let width = 900.0;
    (width as u32, (width * aspect + 120.0) as u32)
}

#[allow(clippy::too_many_arguments)]
fn draw_projection(
    s: &Scenario,
    summary: &Summary,
    trajs: &[Trajectory],
    path: &Path,
    a: usize,
    b: usize,
    title: &str,
) -> Result<()> {
    let e = perr(path);
    let (lo, hi) = (s.world.min, s.world.max);
    let (xr, yr) = (lo[a]..hi[a], lo[b]..hi[b]);
    let size = canvas(hi[a] - lo[a], hi[b] - lo[b]);
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let caption = format!("{}: {title}", s.mission.name);
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(xr, yr)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc(AXIS[a])
        .y_desc(AXIS[b])
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(&e)?;
    let clip = |pts: Vec<(f64, f64)>| clip_rect(pts, (lo[a], lo[b]), (hi[a], hi[b]));

    // Static obstacles.
    for o in &s.world.obstacles {
        let colour = match o.kind {
            ObstacleKind::Building => BUILDING,
            _ => NO_FLY,
        };
        let alpha = if o.kind == ObstacleKind::Building {
            0.55
        } else {
            0.18
        };
        let r = [(o.min[a], o.min[b]), (o.max[a], o.max[b])];
        chart
            .draw_series([
                Rectangle::new(r, colour.mix(alpha).filled()),
                Rectangle::new(r, colour.stroke_width(1)),
            ])
            .map_err(&e)?;
        chart
            .draw_series([Text::new(
                o.name.clone(),
                (o.min[a], o.max[b]),
                ("sans-serif", 11).into_font().color(&colour.mix(0.9)),
            )])
            .map_err(&e)?;
    }
    // Moving obstacles: swept extent, box at its start, direction.
    for (i, m) in s.world.moving_obstacles.iter().enumerate() {
        let t0 = m.start;
        let t1 = m.end_time().min(s.mission.horizon);
        let (Some((l0, h0)), Some((l1, h1))) = (m.box_at(t0), m.box_at(t1)) else {
            continue;
        };
        let mut corners = Vec::new();
        for (l, h) in [(l0, h0), (l1, h1)] {
            corners.extend([(l[a], l[b]), (h[a], l[b]), (h[a], h[b]), (l[a], h[b])]);
        }
        let hull = clip(convex_hull(corners));
        if hull.len() >= 3 {
            let drawn = chart
                .draw_series([Polygon::new(hull.clone(), MOVING.mix(0.15).filled())])
                .map_err(&e)?;
            if i == 0 {
                drawn.label("moving obstacle (swept)").legend(|(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 15, y + 5)], MOVING.mix(0.3).filled())
                });
            }
            let mut ring = hull.clone();
            ring.push(hull[0]);
            chart
                .draw_series([PathElement::new(ring, MOVING.mix(0.6).stroke_width(1))])
                .map_err(&e)?;
        }
        let start_box = clip(vec![
            (l0[a], l0[b]),
            (h0[a], l0[b]),
            (h0[a], h0[b]),
            (l0[a], h0[b]),
        ]);
        if start_box.len() >= 3 {
            chart
                .draw_series([Polygon::new(start_box, MOVING.mix(0.45).filled())])
                .map_err(&e)?;
        }
        let c0 = (0.5 * (l0[a] + h0[a]), 0.5 * (l0[b] + h0[b]));
        let c1 = (0.5 * (l1[a] + h1[a]), 0.5 * (l1[b] + h1[b]));
        if let Some((p, q)) = clip_segment(c0, c1, (lo[a], lo[b]), (hi[a], hi[b])) {
            draw_arrow(&mut chart, p, q, MOVING.mix(0.9), path)?;
            chart
                .draw_series([Text::new(
                    m.name.clone(),
                    p,
                    ("sans-serif", 10).into_font().color(&MOVING),
                )])
                .map_err(&e)?;
        }
    }
    // Tasks.
    for t in &s.tasks {
        let [w0, w1] = t.window();
        let w1 = w1.min(s.mission.horizon);
        let p0 = t.position_at(w0);
        let label_at = (p0[a], p0[b]);
        if t.is_moving() && (t.velocity[a] != 0.0 || t.velocity[b] != 0.0) {
            let p1 = t.position_at(w1);
            if let Some((p, q)) = clip_segment(
                (p0[a], p0[b]),
                (p1[a], p1[b]),
                (lo[a], lo[b]),
                (hi[a], hi[b]),
            ) {
                draw_arrow(&mut chart, p, q, TASK.mix(0.8), path)?;
            }
        }
        chart
            .draw_series([Circle::new(label_at, 4, TASK.filled())])
            .map_err(&e)?;
        let who = summary
            .tasks
            .iter()
            .find(|x| x.name == t.name)
            .map(|x| match (&x.winner_name, x.arrival) {
                (Some(w), Some(at)) => format!("{w} @ {at:.2} s"),
                (Some(w), None) => w.clone(),
                _ => "unassigned".into(),
            })
            .unwrap_or_else(|| "unassigned".into());
        // Labels point away from the world's centre, so tasks that sit
        // close together (a street intersection) keep readable labels.
        let (ca, cb) = (0.5 * (lo[a] + hi[a]), 0.5 * (lo[b] + hi[b]));
        // (Near the left edge the label goes right, or it would be cut off.)
        let left = label_at.0 < ca && label_at.0 > lo[a] + 0.3 * (hi[a] - lo[a]);
        let up = label_at.1 > cb;
        let pos = Pos::new(
            if left { HPos::Right } else { HPos::Left },
            if up { VPos::Bottom } else { VPos::Top },
        );
        let offset = (if left { -6 } else { 6 }, if up { -6 } else { 6 });
        chart
            .draw_series([EmptyElement::at(label_at)
                + Text::new(
                    format!("{} [{who}]", t.name),
                    offset,
                    ("sans-serif", 12).into_font().color(&TASK).pos(pos),
                )])
            .map_err(&e)?;
    }
    // Trajectories.
    for tr in trajs {
        let colour = agent_colour(tr.agent);
        let mut pts: Vec<(f64, f64)> = vec![(tr.start[a], tr.start[b])];
        pts.extend(tr.polyline(40).iter().map(|p| (p[a], p[b])));
        labelled_line(&mut chart, pts, colour, agent_name(s, tr.agent)).map_err(perr(path))?;
        chart
            .draw_series(PointSeries::of_element(
                [(tr.start[a], tr.start[b])],
                6,
                colour.filled(),
                &|c, s, st| EmptyElement::at(c) + Rectangle::new([(-s, -s), (s, s)], st),
            ))
            .map_err(&e)?;
        if let Some(a_sum) = summary.agents.get(tr.agent) {
            for at in &a_sum.arrivals {
                let p = tr.position_at(*at);
                // The task's label carries the arrival time.
                chart
                    .draw_series([EmptyElement::at((p[a], p[b]))
                        + Cross::new((0, 0), 5, colour.stroke_width(2))])
                    .map_err(&e)?;
            }
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight).map_err(perr(path))?;
    root.present().map_err(&e)?;
    Ok(())
}

fn draw_space_time(
    s: &Scenario,
    summary: &Summary,
    trajs: &[Trajectory],
    path: &Path,
    k: usize,
    title: &str,
) -> Result<()> {
    let e = perr(path);
    let horizon = s.mission.horizon;
    let (lo, hi) = (s.world.min[k], s.world.max[k]);
    let root = SVGBackend::new(path, (1000, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{}: {title}", s.mission.name), ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..horizon, lo..hi)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(AXIS[k])
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(&e)?;
    let clip = |pts: Vec<(f64, f64)>| clip_rect(pts, (0.0, lo), (horizon, hi));
    for o in &s.world.obstacles {
        let colour = if o.kind == ObstacleKind::Building {
            BUILDING
        } else {
            NO_FLY
        };
        chart
            .draw_series([Rectangle::new(
                [(0.0, o.min[k]), (horizon, o.max[k])],
                colour.mix(0.12).filled(),
            )])
            .map_err(&e)?;
        chart
            .draw_series([Text::new(
                o.name.clone(),
                (0.5, o.max[k]),
                ("sans-serif", 10).into_font().color(&colour),
            )])
            .map_err(&e)?;
    }
    for m in &s.world.moving_obstacles {
        let t0 = m.start;
        let t1 = m.end_time().min(horizon);
        if t1 < t0 {
            continue;
        }
        let at = |t: f64| (m.min[k] + m.velocity[k] * t, m.max[k] + m.velocity[k] * t);
        let (l0, h0) = at(t0);
        let (l1, h1) = at(t1);
        let band = clip(vec![(t0, l0), (t1, l1), (t1, h1), (t0, h0)]);
        if band.len() >= 3 {
            chart
                .draw_series([Polygon::new(band.clone(), MOVING.mix(0.3).filled())])
                .map_err(&e)?;
            let label = band[0];
            chart
                .draw_series([Text::new(
                    m.name.clone(),
                    label,
                    ("sans-serif", 10).into_font().color(&MOVING),
                )])
                .map_err(&e)?;
        }
    }
    for t in &s.tasks {
        let [w0, w1] = t.window();
        let w1 = w1.min(horizon);
        let (p0, p1) = (t.position_at(w0)[k], t.position_at(w1)[k]);
        let style = if t.is_moving() {
            TASK.stroke_width(2)
        } else {
            TASK.mix(0.5).stroke_width(1)
        };
        if let Some((p, q)) = clip_segment((w0, p0), (w1, p1), (0.0, lo), (horizon, hi)) {
            chart
                .draw_series([PathElement::new(vec![p, q], style)])
                .map_err(&e)?;
            chart
                .draw_series([Text::new(
                    t.name.clone(),
                    p,
                    ("sans-serif", 11).into_font().color(&TASK),
                )])
                .map_err(&e)?;
        }
    }
    for tr in trajs {
        let colour = agent_colour(tr.agent);
        let mut pts: Vec<(f64, f64)> = vec![(0.0, tr.start[k])];
        pts.extend(tr.polyline(40).iter().map(|p| (p[3], p[k])));
        if let Some(&(t, x)) = pts.last() {
            if t < horizon {
                // Hovering after the last task.
                pts.push((horizon, x));
            }
        }
        labelled_line(&mut chart, pts, colour, agent_name(s, tr.agent)).map_err(perr(path))?;
        if let Some(a_sum) = summary.agents.get(tr.agent) {
            for (task, at) in a_sum.path.iter().zip(&a_sum.arrivals) {
                let p = tr.position_at(*at);
                chart
                    .draw_series([EmptyElement::at((*at, p[k]))
                        + Cross::new((0, 0), 5, colour.stroke_width(2))
                        + Text::new(
                            format!("{task} {at:.2} s"),
                            (6, 6),
                            ("sans-serif", 11).into_font().color(&colour),
                        )])
                    .map_err(&e)?;
            }
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight).map_err(perr(path))?;
    root.present().map_err(&e)?;
    Ok(())
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A line with a head at `q`; the head is sized in data units from the
/// chart's smaller extent.
fn draw_arrow(
    chart: &mut Chart<'_, '_>,
    p: (f64, f64),
    q: (f64, f64),
    colour: RGBAColor,
    path: &Path,
) -> Result<()> {
    let e = perr(path);
    chart
        .draw_series([PathElement::new(vec![p, q], colour.stroke_width(2))])
        .map_err(&e)?;
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let len = (dx * dx + dy * dy).sqrt();
    if len <= 0.0 {
        return Ok(());
    }
    let xr = chart.x_range();
    let yr = chart.y_range();
    let head = 0.025 * (xr.end - xr.start).abs().min((yr.end - yr.start).abs());
    let (ux, uy) = (dx / len, dy / len);
    let back = (q.0 - ux * head, q.1 - uy * head);
    let side = (-uy * head * 0.5, ux * head * 0.5);
    chart
        .draw_series([Polygon::new(
            vec![
                q,
                (back.0 + side.0, back.1 + side.1),
                (back.0 - side.0, back.1 - side.1),
            ],
            colour.filled(),
        )])
        .map_err(&e)?;
    Ok(())
}

/// Monotone-chain convex hull (counter-clockwise).
pub fn convex_hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Sutherland–Hodgman clip of a convex polygon to an axis-aligned rectangle.
pub fn clip_rect(poly: Vec<(f64, f64)>, lo: (f64, f64), hi: (f64, f64)) -> Vec<(f64, f64)> {
    let mut out = poly;
    // (axis, bound, keep-if-greater)
    for (axis, bound, greater) in [
        (0, lo.0, true),
        (0, hi.0, false),
        (1, lo.1, true),
        (1, hi.1, false),
    ] {
        if out.is_empty() {
            break;
        }
        let get = |p: &(f64, f64)| if axis == 0 { p.0 } else { p.1 };
        let inside = |p: &(f64, f64)| {
            if greater {
                get(p) >= bound
            } else {
                get(p) <= bound
            }
        };
        let input = std::mem::take(&mut out);
        for i in 0..input.len() {
            let cur = input[i];
            let prev = input[(i + input.len() - 1) % input.len()];
            let cross = |a: (f64, f64), b: (f64, f64)| {
                let (ga, gb) = (get(&a), get(&b));
                let u = (bound - ga) / (gb - ga);
                (a.0 + u * (b.0 - a.0), a.1 + u * (b.1 - a.1))
            };
            match (inside(&cur), inside(&prev)) {
                (true, true) => out.push(cur),
                (true, false) => {
                    out.push(cross(prev, cur));
                    out.push(cur);
                }
                (false, true) => out.push(cross(prev, cur)),
                (false, false) => {}
            }
        }
    }
    out
}

/// Liang–Barsky clip of a segment to a rectangle.
pub fn clip_segment(
    p: (f64, f64),
    q: (f64, f64),
    lo: (f64, f64),
    hi: (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (pk, qk) in [
        (-dx, p.0 - lo.0),
        (dx, hi.0 - p.0),
        (-dy, p.1 - lo.1),
        (dy, hi.1 - p.1),
    ] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let r = qk / pk;
            if pk < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    Some((
        (p.0 + t0 * dx, p.1 + t0 * dy),
        (p.0 + t1 * dx, p.1 + t1 * dy),
    ))
}
