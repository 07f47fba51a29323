//! The paper's figures as SVG text: Figure 1 (trajectories over the
//! disturbance field), learning curves, and strip plots (one dot per held-out
//! field, a column per method).
//!
//! All are drawn with `plotters`' SVG backend, which writes text as SVG
//! `<text>` elements (no font files are read) and every coordinate as a whole
//! pixel. To keep trajectories smooth the figures are drawn on a canvas
//! [`SCALE`] times larger than they are shown, and the `<svg>` element's
//! `width` and `height` are set back to the display size (its `viewBox` keeps
//! the fine grid).
//!
//! The functions are deterministic: the same input gives the same bytes. They
//! return the SVG text; the caller writes it (with `write_atomic`).

use std::ops::Range;

use disturbances::Field;
use dynamics::State;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// How many canvas pixels make one displayed pixel.
const SCALE: i32 = 4;

/// The half-width of Figure 1's view, in metres: [−10, 10]² with room for the
/// dots of starts at its edge.
const VIEW: f64 = 10.5;
/// The field's arrows sit at the centres of a `ARROW_CELLS × ARROW_CELLS` grid
/// over [−10, 10]².
const ARROW_CELLS: usize = 12;
/// The strongest arrow's length, in grid cells.
const ARROW_LENGTH: f64 = 0.8;
/// Arrows shorter than this share of the strongest one are not drawn (they
/// would be dots).
const ARROW_MIN_SHARE: f64 = 0.2;
/// The radius of the goal disc, in metres (the environment's default).
const GOAL_RADIUS: f64 = 1.0;

/// The field's arrows.
const ARROW_GREY: RGBColor = RGBColor(0xA6, 0xA6, 0xA6);
/// The goal disc's fill and outline.
const GOAL_FILL: RGBColor = RGBColor(0xFF, 0xEE, 0xB0);
const GOAL_EDGE: RGBColor = RGBColor(0xB8, 0x86, 0x0B);
/// Light grid lines of the learning curves.
const GRID_GREY: RGBColor = RGBColor(0xE4, 0xE4, 0xE4);
/// One colour per method or curve, in order of first appearance: the
/// Okabe–Ito palette (safe for colour-blind readers), without its yellow and
/// black, then Tableau's brown, grey and olive.
const PALETTE: [RGBColor; 9] = [
    RGBColor(0x00, 0x72, 0xB2),
    RGBColor(0xD5, 0x5E, 0x00),
    RGBColor(0x00, 0x9E, 0x73),
    RGBColor(0xCC, 0x79, 0xA7),
    RGBColor(0xE6, 0x9F, 0x00),
    RGBColor(0x56, 0xB4, 0xE9),
    RGBColor(0x8C, 0x56, 0x4B),
    RGBColor(0x59, 0x59, 0x59),
    RGBColor(0xA8, 0xA8, 0x20),
];

/// The font of every text.
const FONT: &str = "sans-serif";

/// The largest magnitude a learning curve or strip plot places on its axis:
/// far beyond any return or step count the task can make (an episode lasts
/// a bounded number of steps, each worth −1), and small enough that the
/// axis' span stays finite and plotters' ticks are found. A value beyond it
/// (a hand-edited result) has no place on the axis and is skipped, as NaN
/// and infinities are: otherwise an axis spanning more than `f64::MAX` sent
/// plotters' tick search into an endless loop.
const PLOT_LIMIT: f64 = 1e15;

/// Whether `value` has a place on a plot's axis: finite, within
/// ±[`PLOT_LIMIT`].
fn plottable(value: f64) -> bool {
    value.is_finite() && value.abs() <= PLOT_LIMIT
}

/// One method's trajectories for a figure panel.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodTrajectories {
    /// The method's name, as the legend shows it; it also picks the colour,
    /// so a method keeps its colour across panels.
    pub method: String,
    /// The trajectories, each the states `s_0 ..= s_T` of one episode (an
    /// [`Episode`](crate::Episode)'s `trajectory`).
    pub trajectories: Vec<Vec<State>>,
    /// Whether its lines are dashed (solid otherwise).
    pub dashed: bool,
}

/// One panel of Figure 1: a disturbance and the trajectories under it.
///
/// [`figure1_svg`] sets the panels side by side, or 2 × 2 for four.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure1Panel {
    /// The panel's title (the disturbance's name, say).
    pub title: String,
    /// The disturbance, drawn as grey arrows.
    pub field: Field,
    /// The methods, drawn in this order (later ones on top).
    pub methods: Vec<MethodTrajectories>,
}

/// One learning curve: the mean over seeds of a per-iteration series, with
/// the band between the seeds' min and max (see [`band`]).
///
/// The four vectors have one length; NaN entries leave gaps, as do
/// infinite ones and any beyond ±10¹⁵ (no return is near it).
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// The legend's label; it also picks the colour, so a label keeps its
    /// colour across panels.
    pub label: String,
    /// The iterations (x), ascending.
    pub iterations: Vec<u32>,
    /// The mean over seeds at each iteration.
    pub mean: Vec<f64>,
    /// The lower edge of the band at each iteration.
    pub min: Vec<f64>,
    /// The upper edge of the band at each iteration.
    pub max: Vec<f64>,
}

/// One panel of learning curves (one method under one disturbance, say).
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePanel {
    /// The panel's title.
    pub title: String,
    /// The y axis' label (x is the iteration).
    pub y_label: String,
    /// The curves, drawn in this order (later ones on top).
    pub curves: Vec<Curve>,
}

/// One column of a strip plot: a method and one point per held-out field.
#[derive(Debug, Clone, PartialEq)]
pub struct StripColumn {
    /// The column's label under the x axis (short, e.g. "PPO: swirl", "Robust, memory", "Baseline").
    pub label: String,
    /// One point per field: the field's family (the colour, e.g. "swirl", "current_h", "current_v", "constant", "sum") and its value.
    pub points: Vec<(String, f64)>,
}

/// One panel of a strip plot.
#[derive(Debug, Clone, PartialEq)]
pub struct StripPanel {
    /// The panel's title.
    pub title: String,
    /// The y axis label, e.g. "steps behind the oracle".
    pub y_label: String,
    /// The columns, left to right.
    pub columns: Vec<StripColumn>,
}

/// The mean, min and max across seeds of per-iteration series, at each of
/// `iterations`' indices: entry `i` of each output summarises `per_seed[s][i]`
/// over the seeds `s` whose series is long enough and not NaN there, and is NaN
/// where there is none. The outputs have the length of `iterations`; entries
/// of a series beyond it are ignored.
///
/// ```
/// let (mean, min, max) = experiments::band(&[1, 2], &[vec![1.0, 4.0], vec![3.0]]);
/// assert_eq!((mean, min, max), (vec![2.0, 4.0], vec![1.0, 4.0], vec![3.0, 4.0]));
/// ```
pub fn band(iterations: &[u32], per_seed: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = iterations.len();
    let (mut mean, mut min, mut max) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for i in 0..n {
        let (mut count, mut sum) = (0usize, 0.0);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for value in per_seed.iter().filter_map(|series| series.get(i).copied()) {
            if value.is_nan() {
                continue;
            }
            count += 1;
            sum += value;
            lo = lo.min(value);
            hi = hi.max(value);
        }
        if count == 0 {
            mean.push(f64::NAN);
            min.push(f64::NAN);
            max.push(f64::NAN);
        } else {
            mean.push(sum / count as f64);
            min.push(lo);
            max.push(hi);
        }
    }
    (mean, min, max)
}

/// Figure 1 as SVG: one square panel per disturbance (in one row, or 2 × 2 for
/// four, or rows of three for more), each with the field as grey arrows, the
/// goal disc, every method's trajectories in its colour (dashed where asked)
/// and a black dot at each start; one legend below the panels lists the
/// methods. The view is [−10, 10]² (with a little room) at equal scale;
/// trajectories are clipped to it.
pub fn figure1_svg(panels: &[Figure1Panel]) -> String {
    // Display sizes in pixels; the canvas is SCALE times larger.
    const PLOT: i32 = 330;
    const PAD: i32 = 6;
    const LEFT: i32 = 56;
    const RIGHT: i32 = 14;
    const TITLE: i32 = 30;
    const BOTTOM: i32 = 44;
    const PANEL_W: i32 = LEFT + PLOT + RIGHT;
    const PANEL_H: i32 = TITLE + PLOT + BOTTOM;

    let methods = names_in_order(
        panels
            .iter()
            .flat_map(|panel| panel.methods.iter())
            .map(|m| (m.method.as_str(), m.dashed)),
    );
    let (rows, cols) = grid(panels.len(), 3, if panels.len() == 4 { 2 } else { 3 });
    let width = cols as i32 * PANEL_W;
    let mut entries: Vec<LegendEntry> = methods
        .iter()
        .enumerate()
        .map(|(i, (name, dashed))| LegendEntry {
            label: name.clone(),
            symbol: Symbol::Line {
                color: palette(i),
                dashed: *dashed,
            },
        })
        .collect();
    entries.push(LegendEntry {
        label: "start".into(),
        symbol: Symbol::Dot,
    });
    entries.push(LegendEntry {
        label: "goal".into(),
        symbol: Symbol::Disc,
    });
    entries.push(LegendEntry {
        label: "disturbance".into(),
        symbol: Symbol::Arrow,
    });
    let legend_rows = legend_layout(&entries, width - 40);
    let legend_h = 16 + LEGEND_ROW * legend_rows.len() as i32;
    let height = rows as i32 * PANEL_H + legend_h;

    render(width, height, |root| {
        let (panel_area, legend_area) = root.split_vertically(rows as i32 * PANEL_H * SCALE);
        let areas = panel_area.split_evenly((rows, cols));
        for (panel, area) in panels.iter().zip(&areas) {
            draw_title(area, &panel.title, LEFT + PLOT / 2, TITLE);
            let body = area.margin(TITLE * SCALE, 0, 0, 0);
            let mut chart = ChartBuilder::on(&body)
                .margin_left(PAD * SCALE)
                .margin_right(RIGHT * SCALE)
                .x_label_area_size(BOTTOM * SCALE)
                .y_label_area_size((LEFT - PAD) * SCALE)
                .build_cartesian_2d(-VIEW..VIEW, -VIEW..VIEW)
                .expect("drawing to memory");
            debug_assert_eq!(
                chart.plotting_area().dim_in_pixel(),
                ((PLOT * SCALE) as u32, (PLOT * SCALE) as u32),
                "figure 1: the plotting area must be square"
            );
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(5)
                .y_labels(5)
                .x_label_formatter(&|v| format_tick(*v))
                .y_label_formatter(&|v| format_tick(*v))
                .x_desc("x (m)")
                .y_desc("y (m)")
                .label_style(font(11))
                .axis_desc_style(font(12))
                .axis_style(BLACK.stroke_width(px(1)))
                .set_all_tick_mark_size(px(4))
                .draw()
                .expect("drawing to memory");
            let plot = chart.plotting_area();

            // The field, under everything.
            for arrow in field_arrows(&panel.field) {
                plot.draw(&PathElement::new(
                    vec![arrow.tail, arrow.head_base],
                    ARROW_GREY.stroke_width(px(1)),
                ))
                .expect("drawing to memory");
                plot.draw(&Polygon::new(arrow.head.to_vec(), ARROW_GREY.filled()))
                    .expect("drawing to memory");
            }

            // The goal.
            let disc = circle_points(GOAL_RADIUS, 72);
            plot.draw(&Polygon::new(disc.clone(), GOAL_FILL.filled()))
                .expect("drawing to memory");
            let mut outline = disc;
            outline.push(outline[0]);
            plot.draw(&PathElement::new(outline, GOAL_EDGE.stroke_width(px(1))))
                .expect("drawing to memory");

            // The trajectories, then every start on top.
            for method in &panel.methods {
                let index = methods
                    .iter()
                    .position(|(name, _)| *name == method.method)
                    .expect("every method was listed");
                let style = palette(index).mix(0.9).stroke_width(px(3) / 2);
                for trajectory in &method.trajectories {
                    let points: Vec<(f64, f64)> = trajectory.iter().map(|s| (s.x, s.y)).collect();
                    for piece in clip_polyline(&points, VIEW) {
                        if method.dashed {
                            plot.draw(&DashedPathElement::new(piece, px(6), px(4), style))
                        } else {
                            plot.draw(&PathElement::new(piece, style))
                        }
                        .expect("drawing to memory");
                    }
                }
            }
            for method in &panel.methods {
                for start in method.trajectories.iter().filter_map(|t| t.first()) {
                    if start.x.abs() <= VIEW && start.y.abs() <= VIEW {
                        plot.draw(&Circle::new((start.x, start.y), px(3), BLACK.filled()))
                            .expect("drawing to memory");
                    }
                }
            }
            plot.draw(&Rectangle::new(
                [(-VIEW, -VIEW), (VIEW, VIEW)],
                BLACK.stroke_width(px(1)),
            ))
            .expect("drawing to memory");
        }
        draw_legend(&legend_area, &entries, &legend_rows, width / 2, 8);
    })
}

/// Learning curves as SVG: one panel per [`CurvePanel`] (in rows of up to
/// ⌈√n⌉), each with every curve's mean as a line over a translucent band
/// between its min and max, a legend under the title, and axis labels
/// (x: iteration, y: the panel's `y_label`). Values that are not finite or
/// lie beyond ±10¹⁵ have no place on the axis and leave gaps; whatever the
/// values, the drawing ends.
///
/// # Panics
/// If a curve's four vectors differ in length.
pub fn learning_curves_svg(panels: &[CurvePanel]) -> String {
    const PLOT_W: i32 = 300;
    const PLOT_H: i32 = 190;
    const PAD: i32 = 8;
    const LEFT: i32 = 70;
    const RIGHT: i32 = 16;
    const TITLE: i32 = 28;
    const BOTTOM: i32 = 44;
    const PANEL_W: i32 = LEFT + PLOT_W + RIGHT;
    // The legend is centred over the plot and must stay inside the panel.
    const LEGEND_W: i32 = 2 * (PANEL_W - (LEFT + PLOT_W / 2)) - 8;

    for curve in panels.iter().flat_map(|p| p.curves.iter()) {
        let n = curve.iterations.len();
        assert!(
            curve.mean.len() == n && curve.min.len() == n && curve.max.len() == n,
            "learning_curves_svg: curve `{}` has {} iterations but {} means, {} mins, {} maxes",
            curve.label,
            n,
            curve.mean.len(),
            curve.min.len(),
            curve.max.len()
        );
    }
    if panels.is_empty() {
        // Said, where a blank image was linked as the curves.
        return render(PANEL_W, 40, |root| {
            draw_title(
                root,
                "No learned method, so no learning curves",
                PANEL_W / 2,
                40,
            );
        });
    }
    let labels = names_in_order(
        panels
            .iter()
            .flat_map(|p| p.curves.iter())
            .map(|c| (c.label.as_str(), false)),
    );
    let legend_of = |panel: &CurvePanel| -> Vec<LegendEntry> {
        let mut entries: Vec<LegendEntry> = Vec::new();
        for curve in &panel.curves {
            if entries.iter().any(|e| e.label == curve.label) {
                continue;
            }
            entries.push(LegendEntry {
                label: curve.label.clone(),
                symbol: Symbol::Band {
                    color: palette(color_index(&labels, &curve.label)),
                },
            });
        }
        entries
    };
    let legend_rows = panels
        .iter()
        .map(|p| legend_layout(&legend_of(p), LEGEND_W).len())
        .max()
        .unwrap_or(0) as i32;
    let legend_h = LEGEND_ROW * legend_rows;
    let panel_h = TITLE + legend_h + 6 + PLOT_H + BOTTOM + PAD;
    let cols = (panels.len() as f64).sqrt().ceil().max(1.0) as usize;
    let (rows, cols) = grid(panels.len(), cols, cols);
    let (width, height) = (cols as i32 * PANEL_W, rows as i32 * panel_h);

    render(width, height, |root| {
        let areas = root.split_evenly((rows, cols));
        for (panel, area) in panels.iter().zip(&areas) {
            draw_title(area, &panel.title, LEFT + PLOT_W / 2, TITLE);
            let entries = legend_of(panel);
            let layout = legend_layout(&entries, LEGEND_W);
            let legend_area = area.margin(TITLE * SCALE, 0, 0, 0);
            draw_legend(&legend_area, &entries, &layout, LEFT + PLOT_W / 2, 0);

            let (x_range, y_range) = curve_ranges(&panel.curves);
            let body = area.margin((TITLE + legend_h + 6) * SCALE, PAD * SCALE, 0, 0);
            let mut chart = ChartBuilder::on(&body)
                .margin_left(PAD * SCALE)
                .margin_right(RIGHT * SCALE)
                .x_label_area_size(BOTTOM * SCALE)
                .y_label_area_size((LEFT - PAD) * SCALE)
                .build_cartesian_2d(x_range, y_range)
                .expect("drawing to memory");
            chart
                .configure_mesh()
                // (`max_light_lines(0)` overflows in plotters' integer ticks.)
                .light_line_style(TRANSPARENT)
                .bold_line_style(GRID_GREY.stroke_width(px(1)))
                .x_labels(6)
                .y_labels(6)
                .y_label_formatter(&|v| format_tick(*v))
                .x_desc("iteration")
                .y_desc(panel.y_label.as_str())
                .label_style(font(11))
                .axis_desc_style(font(12))
                .axis_style(BLACK.stroke_width(px(1)))
                .set_all_tick_mark_size(px(4))
                .draw()
                .expect("drawing to memory");
            let plot = chart.plotting_area();
            let nothing = panel
                .curves
                .iter()
                .all(|c| !c.mean.iter().copied().any(plottable));
            if nothing {
                // Empty axes are not a curve at 0..1.
                let (xs, ys) = plot.get_pixel_range();
                let style = font(12).pos(Pos::new(HPos::Center, VPos::Center));
                root.draw_text(
                    "no training episode ended",
                    &style,
                    ((xs.start + xs.end) / 2, (ys.start + ys.end) / 2),
                )
                .expect("drawing to memory");
            }
            for curve in &panel.curves {
                let color = palette(color_index(&labels, &curve.label));
                let band_runs = runs(&curve.iterations, |i| {
                    (plottable(curve.min[i]) && plottable(curve.max[i]))
                        .then_some((curve.min[i], curve.max[i]))
                });
                for run in band_runs {
                    let mut outline: Vec<(u32, f64)> =
                        run.iter().map(|&(x, (_, hi))| (x, hi)).collect();
                    outline.extend(run.iter().rev().map(|&(x, (lo, _))| (x, lo)));
                    plot.draw(&Polygon::new(outline, color.mix(0.2).filled()))
                        .expect("drawing to memory");
                }
            }
            for curve in &panel.curves {
                let color = palette(color_index(&labels, &curve.label));
                let mean_runs = runs(&curve.iterations, |i| {
                    plottable(curve.mean[i]).then_some(curve.mean[i])
                });
                for run in mean_runs {
                    if run.len() == 1 {
                        plot.draw(&Circle::new(run[0], px(2), color.filled()))
                    } else {
                        plot.draw(&PathElement::new(run, color.stroke_width(px(3) / 2)))
                    }
                    .expect("drawing to memory");
                }
            }
        }
    })
}

/// Strip plots (one panel per row, stacked vertically, one legend of
/// families shared by all panels): per column, a dot per point at a
/// deterministic horizontal jitter, coloured by family, a short thick
/// horizontal bar at the column's mean, and a dashed horizontal line at
/// y = 0 (the reference, e.g. the oracle). Deterministic: same input, same
/// bytes.
///
/// Each panel's y axis runs from min(0, its smallest value) to its largest
/// (and at least to 0), with a little room. Points whose value is NaN,
/// infinite or beyond ±10¹⁵ are skipped: they have no place on the
/// axis, and the mean bar is the mean of the other points.
///
/// A column is labelled under its strip where every label of its panel
/// fits its column whole (wrapped at a space, at a smaller size if need
/// be); where one would not, the panel's columns are numbered and a key
/// under the panel names them, whole (the figure is widened for the
/// numbers and the key's longest entry): a label cut short ("current…")
/// could name two columns, or none.
pub fn strip_plot_svg(panels: &[StripPanel]) -> String {
    // Display sizes in pixels; the canvas is SCALE times larger.
    const MIN_WIDTH: i32 = 900;
    const PLOT_H: i32 = 240;
    const PAD: i32 = 8;
    const LEFT: i32 = 70;
    const RIGHT: i32 = 16;
    const TITLE: i32 = 28;
    const BOTTOM: i32 = 44;
    // A column's dots spread over at most this width and its mean bar is at
    // most this long: wide enough to show the spread, and capped so that a
    // panel of few columns keeps them compact instead of smearing the dots.
    const JITTER_W: f64 = 56.0;
    const BAR_W: f64 = 72.0;

    if panels.is_empty() {
        return render(MIN_WIDTH, 40, |_| {});
    }
    // Which panels are numbered, and what that needs: a slot wide enough
    // for the largest number, a key as wide as its longest entry.
    let fits = |panel: &StripPanel, width: i32| {
        let slot = f64::from(width - LEFT - RIGHT) / panel.columns.len().max(1) as f64;
        let labels: Vec<&str> = panel.columns.iter().map(|c| c.label.as_str()).collect();
        fit_labels(&labels, slot.floor() as i32 - 8).is_some()
    };
    let numbered: Vec<bool> = panels.iter().map(|p| !fits(p, MIN_WIDTH)).collect();
    let mut width = MIN_WIDTH;
    for (panel, _) in panels.iter().zip(&numbered).filter(|(_, n)| **n) {
        let n = panel.columns.len() as i32;
        width = width.max(LEFT + RIGHT + n * (text_width(&n.to_string(), COLUMN_LABEL_SIZE) + 8));
        let longest = key_entries(panel)
            .iter()
            .map(|e| text_width(e, KEY_SIZE))
            .max();
        width = width.max(LEFT + RIGHT + longest.unwrap_or(0));
    }
    let plot_w = width - LEFT - RIGHT;
    let key_rows = |panel: &StripPanel| key_layout(&key_entries(panel), plot_w).1;
    let key_h = panels
        .iter()
        .zip(&numbered)
        .map(|(panel, n)| {
            if *n {
                KEY_ROW * key_rows(panel) + PAD
            } else {
                0
            }
        })
        .max()
        .unwrap_or(0);
    let panel_h = TITLE + PLOT_H + BOTTOM + PAD + key_h;
    // Only plottable points count: a family whose every value was skipped
    // would be a legend entry with nothing to point at.
    let families = names_in_order(
        panels
            .iter()
            .flat_map(|p| p.columns.iter())
            .flat_map(|c| c.points.iter())
            .filter(|(_, value)| plottable(*value))
            .map(|(family, _)| (family.as_str(), false)),
    );
    let mut entries: Vec<LegendEntry> = families
        .iter()
        .enumerate()
        .map(|(i, (name, _))| LegendEntry {
            label: name.clone(),
            symbol: Symbol::Point { color: palette(i) },
        })
        .collect();
    entries.push(LegendEntry {
        label: "mean".into(),
        symbol: Symbol::Line {
            color: BLACK,
            dashed: false,
        },
    });
    entries.push(LegendEntry {
        label: "y = 0".into(),
        symbol: Symbol::Line {
            color: BLACK,
            dashed: true,
        },
    });
    let legend_rows = legend_layout(&entries, width - 40);
    let legend_h = 16 + LEGEND_ROW * legend_rows.len() as i32;
    let height = panels.len() as i32 * panel_h + legend_h;

    render(width, height, |root| {
        let (panel_area, legend_area) =
            root.split_vertically(panels.len() as i32 * panel_h * SCALE);
        let areas = panel_area.split_evenly((panels.len(), 1));
        for ((panel, area), numbered) in panels.iter().zip(&areas).zip(&numbered) {
            draw_title(area, &panel.title, LEFT + plot_w / 2, TITLE);
            let n = panel.columns.len().max(1);
            // One column's share of the plot's width, in display pixels.
            let slot = f64::from(plot_w) / n as f64;
            let body = area.margin(TITLE * SCALE, (PAD + key_h) * SCALE, 0, 0);
            let mut chart = ChartBuilder::on(&body)
                .margin_left(PAD * SCALE)
                .margin_right(RIGHT * SCALE)
                .x_label_area_size(BOTTOM * SCALE)
                .y_label_area_size((LEFT - PAD) * SCALE)
                .build_cartesian_2d(0.0..n as f64, strip_range(&panel.columns))
                .expect("drawing to memory");
            chart
                .configure_mesh()
                // (`max_light_lines(0)` overflows in plotters' integer ticks.)
                .light_line_style(TRANSPARENT)
                .bold_line_style(GRID_GREY.stroke_width(px(1)))
                // The columns are categories: their axis, ticks and wrapped
                // labels are drawn by hand below.
                .disable_x_mesh()
                .disable_x_axis()
                .y_labels(6)
                .y_label_formatter(&|v| format_tick(*v))
                .y_desc(panel.y_label.as_str())
                .label_style(font(11))
                .axis_desc_style(font(12))
                .axis_style(BLACK.stroke_width(px(1)))
                .set_all_tick_mark_size(px(4))
                .draw()
                .expect("drawing to memory");
            let plot = chart.plotting_area();

            // The reference under everything.
            plot.draw(&DashedPathElement::new(
                vec![(0.0, 0.0), (n as f64, 0.0)],
                px(6),
                px(4),
                BLACK.mix(0.7).stroke_width(px(1)),
            ))
            .expect("drawing to memory");

            // In column units (a column is 1 wide, centred on i + 0.5).
            let jitter = JITTER_W.min(0.55 * slot) / slot;
            let bar = BAR_W.min(0.75 * slot) / slot;
            for (i, column) in panel.columns.iter().enumerate() {
                let centre = i as f64 + 0.5;
                for (k, (family, value)) in column.points.iter().enumerate() {
                    if !plottable(*value) {
                        continue;
                    }
                    let color = palette(color_index(&families, family));
                    let x = centre + jitter * (strip_jitter(k) - 0.5);
                    plot.draw(&Circle::new((x, *value), px(3), color.mix(0.75).filled()))
                        .expect("drawing to memory");
                }
            }
            // The means on top of every dot, with a white edge so that they
            // stand out of a dense column.
            for (i, column) in panel.columns.iter().enumerate() {
                if let Some(mean) = finite_mean(column) {
                    let centre = i as f64 + 0.5;
                    let ends = vec![(centre - bar / 2.0, mean), (centre + bar / 2.0, mean)];
                    plot.draw(&PathElement::new(ends.clone(), WHITE.stroke_width(px(6))))
                        .expect("drawing to memory");
                    plot.draw(&PathElement::new(ends, BLACK.stroke_width(px(3))))
                        .expect("drawing to memory");
                }
            }

            // The x axis, a tick at each column and its label, in canvas
            // pixels of the root (the plotting area's range is absolute).
            let (xs, ys) = plot.get_pixel_range();
            // plotters draws the y axis on the column left of the area and
            // stops it at the area's last row: meet it there, corner covered.
            let axis_y = ys.end - 1;
            root.draw(&PathElement::new(
                vec![(xs.start - 1 - SCALE / 2, axis_y), (xs.end, axis_y)],
                BLACK.stroke_width(px(1)),
            ))
            .expect("drawing to memory");
            let numbers: Vec<String> = (1..=panel.columns.len()).map(|i| i.to_string()).collect();
            let labels: Vec<&str> = if *numbered {
                numbers.iter().map(String::as_str).collect()
            } else {
                panel.columns.iter().map(|c| c.label.as_str()).collect()
            };
            // A little gap between neighbouring labels.
            let (size, lines) = fit_labels(&labels, slot.floor() as i32 - 8).unwrap_or_else(|| {
                (
                    COLUMN_LABEL_MIN_SIZE,
                    labels.iter().map(|l| vec![(*l).to_owned()]).collect(),
                )
            });
            for (i, label_lines) in lines.iter().enumerate() {
                let cx = xs.start + ((i as f64 + 0.5) * slot * f64::from(SCALE)).round() as i32;
                root.draw(&PathElement::new(
                    vec![(cx, axis_y), (cx, axis_y + 4 * SCALE)],
                    BLACK.stroke_width(px(1)),
                ))
                .expect("drawing to memory");
                let style = font(size).pos(Pos::new(HPos::Center, VPos::Top));
                for (l, line) in label_lines.iter().enumerate() {
                    let y = axis_y + (8 + l as i32 * (size + 2)) * SCALE;
                    root.draw_text(line, &style, (cx, y))
                        .expect("drawing to memory");
                }
            }
            if *numbered {
                // The key, under the column numbers, column by column.
                let keys = key_entries(panel);
                let (columns, rows) = key_layout(&keys, plot_w);
                let column_w = plot_w / columns.max(1) as i32;
                let style = font(KEY_SIZE).pos(Pos::new(HPos::Left, VPos::Top));
                let top = axis_y + (BOTTOM + PAD / 2) * SCALE;
                for (k, key) in keys.iter().enumerate() {
                    let (c, r) = ((k / rows as usize) as i32, (k % rows as usize) as i32);
                    let at = (xs.start + c * column_w * SCALE, top + r * KEY_ROW * SCALE);
                    root.draw_text(key, &style, at).expect("drawing to memory");
                }
            }
        }
        draw_legend(&legend_area, &entries, &legend_rows, width / 2, 8);
    })
}

/// The y range of a strip panel: from min(0, the smallest plottable value) to
/// max(0, the largest), with room below so that dots at 0 (the oracle's) are
/// not cut by the axis and room above for the highest dot (a unit range where
/// there is nothing but zeros).
fn strip_range(columns: &[StripColumn]) -> Range<f64> {
    let (lo, hi) = columns
        .iter()
        .flat_map(|c| c.points.iter())
        .map(|&(_, v)| v)
        .filter(|&v| plottable(v))
        .fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    // Both are 0 when they are equal (the range always holds 0).
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let span = hi - lo;
    (lo - 0.04 * span)..(hi + 0.06 * span)
}

/// The mean of a column's plottable values, if it has any.
fn finite_mean(column: &StripColumn) -> Option<f64> {
    let (count, sum) = column
        .points
        .iter()
        .filter(|(_, v)| plottable(*v))
        .fold((0usize, 0.0), |(count, sum), (_, v)| (count + 1, sum + v));
    (count > 0).then(|| sum / count as f64)
}

/// Where the `k`-th point of a column sits across its strip, in [0, 1): the
/// golden-ratio sequence, which spreads any number of points evenly without
/// following their order (sorted input would otherwise draw a slope) and
/// needs no random numbers.
fn strip_jitter(k: usize) -> f64 {
    const GOLDEN: f64 = 0.618_033_988_749_894_9;
    (0.5 + k as f64 * GOLDEN).fract()
}

/// The font size of a numbered panel's key.
const KEY_SIZE: i32 = 10;
/// The height of one of its rows.
const KEY_ROW: i32 = 14;

/// A numbered panel's key: "1  its first column's label", ...
fn key_entries(panel: &StripPanel) -> Vec<String> {
    panel
        .columns
        .iter()
        .enumerate()
        .map(|(i, c)| format!("{}  {}", i + 1, c.label))
        .collect()
}

/// How a key's entries are laid out in `width` display pixels: as many
/// columns as its longest entry allows (a gap between them), filled column
/// by column; returns the columns and the rows.
fn key_layout(entries: &[String], width: i32) -> (usize, i32) {
    let longest = entries
        .iter()
        .map(|e| text_width(e, KEY_SIZE))
        .max()
        .unwrap_or(0)
        + 16;
    let columns = (width / longest.max(1)).max(1) as usize;
    let rows = entries.len().div_ceil(columns).max(1);
    (columns, rows as i32)
}

/// The largest tick-label size the column labels are drawn at.
const COLUMN_LABEL_SIZE: i32 = 11;
/// The smallest.
const COLUMN_LABEL_MIN_SIZE: i32 = 8;

/// The font size and the lines of each column label so that every line fits
/// `width` display pixels: the largest size at which each label fits on one
/// line or, wrapped at a space, on two; `None` if at the smallest size one
/// still does not (the panel's columns are numbered then, and keyed).
fn fit_labels(labels: &[&str], width: i32) -> Option<(i32, Vec<Vec<String>>)> {
    (COLUMN_LABEL_MIN_SIZE..=COLUMN_LABEL_SIZE)
        .rev()
        .find_map(|size| {
            let lines: Vec<Vec<String>> =
                labels.iter().map(|l| wrap_label(l, size, width)).collect();
            lines
                .iter()
                .flatten()
                .all(|l| text_width(l, size) <= width)
                .then_some((size, lines))
        })
}

/// `label` on one line if it fits `width` at `size`, else split at the space
/// that makes the longer of the two lines shortest (one line if it has no
/// space).
fn wrap_label(label: &str, size: i32, width: i32) -> Vec<String> {
    if text_width(label, size) <= width {
        return vec![label.to_owned()];
    }
    label
        .match_indices(' ')
        .map(|(i, _)| (label[..i].trim_end(), label[i + 1..].trim_start()))
        .filter(|(a, b)| !a.is_empty() && !b.is_empty())
        .min_by_key(|(a, b)| text_width(a, size).max(text_width(b, size)))
        .map_or_else(
            || vec![label.to_owned()],
            |(a, b)| vec![a.to_owned(), b.to_owned()],
        )
}

/// Draws on a fresh white canvas of `width × height` display pixels and
/// returns the SVG, shown at the display size.
fn render(width: i32, height: i32, draw: impl FnOnce(&DrawingArea<SVGBackend, Shift>)) -> String {
    let (canvas_w, canvas_h) = ((width * SCALE) as u32, (height * SCALE) as u32);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (canvas_w, canvas_h)).into_drawing_area();
        root.fill(&WHITE).expect("drawing to memory");
        draw(&root);
        root.present().expect("drawing to memory");
    }
    let canvas = format!("<svg width=\"{canvas_w}\" height=\"{canvas_h}\"");
    let display = format!("<svg width=\"{width}\" height=\"{height}\"");
    assert!(
        svg.starts_with(&canvas),
        "plotters' SVG header changed: {}",
        &svg[..svg.len().min(80)]
    );
    svg.replacen(&canvas, &display, 1)
}

/// `display` pixels on the canvas.
fn px(display: i32) -> u32 {
    (display * SCALE) as u32
}

/// The font at `size` display pixels (plotters writes `font-size` as the
/// size it is given divided by 1.24).
fn font(size: i32) -> TextStyle<'static> {
    TextStyle::from((FONT, f64::from(size * SCALE) * 1.24).into_font()).color(&BLACK)
}

/// The rough width of `text` in `size`-pixel sans-serif, in display pixels.
fn text_width(text: &str, size: i32) -> i32 {
    (0.58 * f64::from(size) * text.chars().count() as f64).ceil() as i32
}

/// A tick label: at most two decimals, trailing zeros dropped, a real minus.
fn format_tick(value: f64) -> String {
    let digits = if value.abs() >= 100.0 {
        0
    } else if value.abs() >= 10.0 {
        1
    } else {
        2
    };
    let mut text = format!("{value:.digits$}");
    if text.contains('.') {
        text = text.trim_end_matches('0').trim_end_matches('.').to_owned();
    }
    if text == "-0" {
        text = "0".into();
    }
    text.replace('-', "\u{2212}")
}

/// Rows and columns for `n` panels: one row if `n ≤ single_row`, else rows of
/// `cols`.
fn grid(n: usize, single_row: usize, cols: usize) -> (usize, usize) {
    let n = n.max(1);
    if n <= single_row {
        (1, n)
    } else {
        (n.div_ceil(cols), cols)
    }
}

/// The distinct names in order of first appearance, each with the first flag
/// it came with.
fn names_in_order<'a>(names: impl Iterator<Item = (&'a str, bool)>) -> Vec<(String, bool)> {
    let mut out: Vec<(String, bool)> = Vec::new();
    for (name, flag) in names {
        if !out.iter().any(|(n, _)| n == name) {
            out.push((name.to_owned(), flag));
        }
    }
    out
}

fn color_index(names: &[(String, bool)], name: &str) -> usize {
    names
        .iter()
        .position(|(n, _)| n == name)
        .expect("every name was listed")
}

fn palette(index: usize) -> RGBColor {
    PALETTE[index % PALETTE.len()]
}

/// The panel's title, centred on `centre` (display pixels from the left) in
/// its top `title_h` display pixels.
fn draw_title(area: &DrawingArea<SVGBackend, Shift>, title: &str, centre: i32, title_h: i32) {
    let style = font(14).pos(Pos::new(HPos::Center, VPos::Center));
    area.draw_text(title, &style, (centre * SCALE, (title_h / 2 + 2) * SCALE))
        .expect("drawing to memory");
}

/// The height of one legend row, in display pixels.
const LEGEND_ROW: i32 = 20;
/// The width of a legend's symbol, in display pixels.
const LEGEND_SYMBOL: i32 = 26;

struct LegendEntry {
    label: String,
    symbol: Symbol,
}

enum Symbol {
    Line {
        color: RGBColor,
        dashed: bool,
    },
    Band {
        color: RGBColor,
    },
    /// A dot of the colour (a strip plot's family).
    Point {
        color: RGBColor,
    },
    Dot,
    Disc,
    Arrow,
}

fn legend_entry_width(entry: &LegendEntry) -> i32 {
    LEGEND_SYMBOL + 6 + text_width(&entry.label, 12) + 18
}

/// Splits the entries into rows that fit `width` display pixels: the index
/// ranges of each row.
fn legend_layout(entries: &[LegendEntry], width: i32) -> Vec<Range<usize>> {
    let mut rows = Vec::new();
    let (mut start, mut used) = (0, 0);
    for (i, entry) in entries.iter().enumerate() {
        let w = legend_entry_width(entry);
        if i > start && used + w > width {
            rows.push(start..i);
            start = i;
            used = 0;
        }
        used += w;
    }
    if start < entries.len() {
        rows.push(start..entries.len());
    }
    rows
}

/// Draws the legend's rows, each centred on `centre` (display pixels from the
/// left), the first `top` display pixels down `area`.
fn draw_legend(
    area: &DrawingArea<SVGBackend, Shift>,
    entries: &[LegendEntry],
    rows: &[Range<usize>],
    centre: i32,
    top: i32,
) {
    let s = SCALE;
    let label_style = font(12).pos(Pos::new(HPos::Left, VPos::Center));
    for (r, row) in rows.iter().enumerate() {
        let row_w: i32 = entries[row.clone()]
            .iter()
            .map(legend_entry_width)
            .sum::<i32>()
            - 18;
        let mut x = centre - row_w / 2;
        let y = top + LEGEND_ROW * r as i32 + LEGEND_ROW / 2;
        for entry in &entries[row.clone()] {
            let (x0, x1) = (x * s, (x + LEGEND_SYMBOL) * s);
            let yc = y * s;
            let drawn = match entry.symbol {
                Symbol::Line { color, dashed } => {
                    let style = color.stroke_width(px(2));
                    let line = vec![(x0, yc), (x1, yc)];
                    if dashed {
                        area.draw(&DashedPathElement::new(line, px(6), px(4), style))
                    } else {
                        area.draw(&PathElement::new(line, style))
                    }
                }
                Symbol::Band { color } => area
                    .draw(&Rectangle::new(
                        [(x0, yc - 5 * s), (x1, yc + 5 * s)],
                        color.mix(0.2).filled(),
                    ))
                    .and_then(|()| {
                        area.draw(&PathElement::new(
                            vec![(x0, yc), (x1, yc)],
                            color.stroke_width(px(2)),
                        ))
                    }),
                Symbol::Point { color } => area.draw(&Circle::new(
                    ((x0 + x1) / 2, yc),
                    px(4),
                    color.mix(0.75).filled(),
                )),
                Symbol::Dot => area.draw(&Circle::new(((x0 + x1) / 2, yc), px(3), BLACK.filled())),
                Symbol::Disc => {
                    let centre = ((x0 + x1) / 2, yc);
                    area.draw(&Circle::new(centre, px(7), GOAL_FILL.filled()))
                        .and_then(|()| {
                            area.draw(&Circle::new(centre, px(7), GOAL_EDGE.stroke_width(px(1))))
                        })
                }
                Symbol::Arrow => {
                    let (tip, base) = (x1 - 2 * s, x1 - 9 * s);
                    area.draw(&PathElement::new(
                        vec![(x0 + 2 * s, yc), (base, yc)],
                        ARROW_GREY.stroke_width(px(1)),
                    ))
                    .and_then(|()| {
                        area.draw(&Polygon::new(
                            vec![(tip, yc), (base, yc - 4 * s), (base, yc + 4 * s)],
                            ARROW_GREY.filled(),
                        ))
                    })
                }
            };
            drawn.expect("drawing to memory");
            area.draw_text(
                &entry.label,
                &label_style,
                ((x + LEGEND_SYMBOL + 6) * s, yc),
            )
            .expect("drawing to memory");
            x += legend_entry_width(entry);
        }
    }
}

/// One arrow of the field, in metres.
struct Arrow {
    tail: (f64, f64),
    head_base: (f64, f64),
    head: [(f64, f64); 3],
}

/// The field on a regular grid over [−10, 10]², as arrows centred on the grid
/// points and scaled so that the strongest is [`ARROW_LENGTH`] cells long; none for a field
/// that is zero on the grid.
fn field_arrows(field: &Field) -> Vec<Arrow> {
    let cell = 20.0 / ARROW_CELLS as f64;
    let centres: Vec<f64> = (0..ARROW_CELLS)
        .map(|i| -10.0 + (i as f64 + 0.5) * cell)
        .collect();
    let mut samples = Vec::with_capacity(ARROW_CELLS * ARROW_CELLS);
    for &y in &centres {
        for &x in &centres {
            let [dx, dy] = field.at(x, y);
            samples.push((x, y, dx, dy, dx.hypot(dy)));
        }
    }
    let strongest = samples
        .iter()
        .map(|s| s.4)
        .filter(|m| m.is_finite())
        .fold(0.0, f64::max);
    if strongest <= 0.0 {
        return Vec::new();
    }
    let scale = ARROW_LENGTH * cell / strongest;
    samples
        .into_iter()
        .filter(|s| s.4.is_finite() && s.4 >= ARROW_MIN_SHARE * strongest)
        .map(|(x, y, dx, dy, magnitude)| {
            let (vx, vy) = (dx * scale, dy * scale);
            let length = magnitude * scale;
            let (ux, uy) = (vx / length, vy / length);
            let tail = (x - vx / 2.0, y - vy / 2.0);
            let tip = (x + vx / 2.0, y + vy / 2.0);
            let head_length = (0.6 * length).min(0.28 * cell);
            let half_width = 0.5 * head_length;
            let base = (tip.0 - ux * head_length, tip.1 - uy * head_length);
            Arrow {
                tail,
                head_base: base,
                head: [
                    tip,
                    (base.0 - uy * half_width, base.1 + ux * half_width),
                    (base.0 + uy * half_width, base.1 - ux * half_width),
                ],
            }
        })
        .collect()
}

/// `n` points on the circle of radius `r` about the origin.
fn circle_points(r: f64, n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let angle = std::f64::consts::TAU * i as f64 / n as f64;
            (r * angle.cos(), r * angle.sin())
        })
        .collect()
}

/// The parts of the polyline inside the square [−h, h]², each a polyline of
/// at least two points (segments are cut where they cross the edge; points
/// that are not finite break the line).
fn clip_polyline(points: &[(f64, f64)], h: f64) -> Vec<Vec<(f64, f64)>> {
    let mut pieces = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for pair in points.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        match clip_segment(a, b, h) {
            Some((t0, t1)) => {
                let at = |t: f64| (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
                let continues = t0 == 0.0 && !current.is_empty();
                if !continues {
                    flush(&mut current, &mut pieces);
                    current.push(if t0 == 0.0 { a } else { at(t0) });
                }
                current.push(if t1 == 1.0 { b } else { at(t1) });
                if t1 < 1.0 {
                    flush(&mut current, &mut pieces);
                }
            }
            None => flush(&mut current, &mut pieces),
        }
    }
    flush(&mut current, &mut pieces);
    pieces
}

fn flush(current: &mut Vec<(f64, f64)>, pieces: &mut Vec<Vec<(f64, f64)>>) {
    if current.len() >= 2 {
        pieces.push(std::mem::take(current));
    } else {
        current.clear();
    }
}

/// Liang–Barsky: the parameters `t0 ≤ t1` in [0, 1] of the part of segment
/// `a → b` inside [−h, h]², or `None` if it misses (or is not finite).
fn clip_segment(a: (f64, f64), b: (f64, f64), h: f64) -> Option<(f64, f64)> {
    if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
        return None;
    }
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 + h), (dx, h - a.0), (-dy, a.1 + h), (dy, h - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

/// The runs of consecutive indices where `value` gives something, as
/// `(iteration, value)` lists.
fn runs<T: Copy>(iterations: &[u32], value: impl Fn(usize) -> Option<T>) -> Vec<Vec<(u32, T)>> {
    let mut out = Vec::new();
    let mut current = Vec::new();
    for (i, &iteration) in iterations.iter().enumerate() {
        match value(i) {
            Some(v) => current.push((iteration, v)),
            None => {
                if !current.is_empty() {
                    out.push(std::mem::take(&mut current));
                }
            }
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// The axes' ranges for a panel's curves: the iterations, and every
/// plottable mean, min and max with 5 % room (a unit range where there is
/// nothing): a finite span whatever the values, as plotters needs.
fn curve_ranges(curves: &[Curve]) -> (Range<u32>, Range<f64>) {
    let (mut x_lo, mut x_hi) = (u32::MAX, 0);
    let (mut y_lo, mut y_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for curve in curves {
        for (i, &iteration) in curve.iterations.iter().enumerate() {
            x_lo = x_lo.min(iteration);
            x_hi = x_hi.max(iteration);
            for v in [curve.mean[i], curve.min[i], curve.max[i]] {
                if plottable(v) {
                    y_lo = y_lo.min(v);
                    y_hi = y_hi.max(v);
                }
            }
        }
    }
    if x_lo > x_hi {
        (x_lo, x_hi) = (0, 1);
    } else if x_lo == x_hi {
        x_hi = x_lo.saturating_add(1);
        x_lo = x_hi - 1;
    }
    if y_lo > y_hi {
        (y_lo, y_hi) = (0.0, 1.0);
    } else if y_lo == y_hi {
        let room = if y_lo == 0.0 { 1.0 } else { 0.1 * y_lo.abs() };
        (y_lo, y_hi) = (y_lo - room, y_hi + room);
    } else {
        let room = 0.05 * (y_hi - y_lo);
        (y_lo, y_hi) = (y_lo - room, y_hi + room);
    }
    (x_lo..x_hi, y_lo..y_hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(x: f64, y: f64) -> State {
        State {
            x,
            y,
            vx: 0.0,
            vy: 0.0,
        }
    }

    /// A straight trajectory from `(x, y)` to near the origin.
    fn line_to_goal(x: f64, y: f64, steps: usize) -> Vec<State> {
        (0..=steps)
            .map(|i| {
                let f = 1.0 - 0.95 * i as f64 / steps as f64;
                state(f * x, f * y)
            })
            .collect()
    }

    fn panel(title: &str, field: Field) -> Figure1Panel {
        Figure1Panel {
            title: title.into(),
            field,
            methods: vec![
                MethodTrajectories {
                    method: "PPO".into(),
                    trajectories: vec![
                        line_to_goal(8.0, 3.0, 20),
                        line_to_goal(-6.0, 7.0, 25),
                        line_to_goal(-2.0, -9.0, 30),
                    ],
                    dashed: false,
                },
                MethodTrajectories {
                    method: "baseline & co".into(),
                    trajectories: vec![line_to_goal(5.0, -5.0, 20), line_to_goal(-9.0, -1.0, 40)],
                    dashed: true,
                },
            ],
        }
    }

    /// The opening tags named `name` (`<name ` or `<name>`).
    fn tags<'a>(svg: &'a str, name: &str) -> Vec<&'a str> {
        let open = format!("<{name} ");
        svg.match_indices(&open)
            .map(|(i, _)| &svg[i..i + svg[i..].find('>').unwrap() + 1])
            .collect()
    }

    /// The tags open and close in order and every attribute value is quoted.
    fn assert_well_formed(svg: &str) {
        assert!(svg.starts_with("<svg "), "{}", &svg[..40]);
        let mut stack: Vec<&str> = Vec::new();
        let mut rest = svg;
        while let Some(start) = rest.find('<') {
            let end = start + rest[start..].find('>').expect("an unclosed tag");
            let tag = &rest[start + 1..end];
            assert!(!tag.contains('<'), "a `<` inside a tag: {tag}");
            assert_eq!(tag.matches('"').count() % 2, 0, "unbalanced quotes: {tag}");
            if let Some(name) = tag.strip_prefix('/') {
                assert_eq!(stack.pop(), Some(name), "mismatched </{name}>");
            } else if !tag.ends_with('/') {
                stack.push(tag.split_whitespace().next().unwrap());
            }
            rest = &rest[end + 1..];
        }
        assert!(stack.is_empty(), "unclosed: {stack:?}");
    }

    fn hex(color: RGBColor) -> String {
        format!("#{:02X}{:02X}{:02X}", color.0, color.1, color.2)
    }

    #[test]
    fn figure1_has_one_path_and_dot_per_trajectory_and_a_legend() {
        let panels = [
            panel("swirl", Field::named("swirl").unwrap()),
            panel("none", Field::Zero),
        ];
        let svg = figure1_svg(&panels);
        assert_well_formed(&svg);
        let polylines = tags(&svg, "polyline");
        let solid = polylines
            .iter()
            .filter(|t| t.contains(&format!("stroke=\"{}\"", hex(PALETTE[0]))))
            .count();
        // Three trajectories per panel, plus the legend's line.
        assert_eq!(solid, 2 * 3 + 1);
        let dashed = polylines
            .iter()
            .filter(|t| t.contains(&format!("stroke=\"{}\"", hex(PALETTE[1]))))
            .count();
        assert!(dashed > 2 * 2, "dashes are drawn piece by piece: {dashed}");
        // Five starts per panel and the legend's dot.
        let dots = tags(&svg, "circle")
            .iter()
            .filter(|t| t.contains("fill=\"#000000\""))
            .count();
        assert_eq!(dots, 2 * 5 + 1);
        // The legend names each method once (escaped), and the titles show.
        assert_eq!(
            svg.matches(">\nPPO\n<").count() + svg.matches(">PPO<").count(),
            1,
            "{svg}"
        );
        assert_eq!(svg.matches("baseline &amp; co").count(), 1);
        assert!(svg.contains("swirl") && svg.contains("none"));
        assert!(svg.contains("x (m)") && svg.contains("y (m)"));
        // Shown at display size, drawn on a finer grid.
        assert!(
            svg.starts_with("<svg width=\"800\" height=\""),
            "{}",
            &svg[..80]
        );
        assert!(svg.contains("viewBox=\"0 0 3200 "));
    }

    #[test]
    fn zero_field_draws_no_arrows() {
        let arrow_heads = |svg: &str| {
            tags(svg, "polygon")
                .iter()
                .filter(|t| t.contains(&format!("fill=\"{}\"", hex(ARROW_GREY))))
                .count()
        };
        let legend_arrow = 1;
        let zero = figure1_svg(&[panel("none", Field::Zero)]);
        assert_eq!(arrow_heads(&zero), legend_arrow);
        let constant = figure1_svg(&[panel("constant", Field::named("constant").unwrap())]);
        assert_eq!(
            arrow_heads(&constant),
            ARROW_CELLS * ARROW_CELLS + legend_arrow
        );
        // A current fades away from its axis: the faint arrows are left out.
        let current = figure1_svg(&[panel("current", Field::named("current_h").unwrap())]);
        let n = arrow_heads(&current) - legend_arrow;
        assert!(n > 0 && n < ARROW_CELLS * ARROW_CELLS, "{n}");
    }

    #[test]
    fn arrows_are_scaled_to_one_cell() {
        let arrows = field_arrows(&Field::named("swirl").unwrap());
        let cell = 20.0 / ARROW_CELLS as f64;
        let longest = arrows
            .iter()
            .map(|a| (a.head[0].0 - a.tail.0).hypot(a.head[0].1 - a.tail.1))
            .fold(0.0, f64::max);
        assert!((longest - ARROW_LENGTH * cell).abs() < 1e-12, "{longest}");
        assert!(field_arrows(&Field::Zero).is_empty());
    }

    #[test]
    fn clipping_cuts_at_the_edge() {
        // In, out through x = 10, back in through y = 10... and a NaN.
        let points = [
            (0.0, 0.0),
            (20.0, 0.0),
            (5.0, 20.0),
            (5.0, 5.0),
            (4.0, 4.0),
            (f64::NAN, 0.0),
            (1.0, 1.0),
            (2.0, 2.0),
        ];
        let pieces = clip_polyline(&points, 10.0);
        assert_eq!(
            pieces,
            vec![
                vec![(0.0, 0.0), (10.0, 0.0)],
                vec![(5.0, 10.0), (5.0, 5.0), (4.0, 4.0)],
                vec![(1.0, 1.0), (2.0, 2.0)],
            ]
        );
        // A segment that lies wholly outside gives nothing; one point, nothing.
        assert!(clip_polyline(&[(11.0, 0.0), (12.0, 5.0)], 10.0).is_empty());
        assert!(clip_polyline(&[(1.0, 0.0)], 10.0).is_empty());
        // Passing through the corner region: cut on both sides.
        let pieces = clip_polyline(&[(-20.0, 0.0), (20.0, 0.0)], 10.0);
        assert_eq!(pieces, vec![vec![(-10.0, 0.0), (10.0, 0.0)]]);
    }

    #[test]
    fn band_skips_nan_and_short_series() {
        let iterations = [10, 20, 30, 40];
        let per_seed = vec![
            vec![1.0, 2.0, f64::NAN, 7.0, 99.0],
            vec![3.0, f64::NAN, f64::NAN],
            vec![-1.0, 5.0],
        ];
        let (mean, min, max) = band(&iterations, &per_seed);
        assert_eq!(mean.len(), 4);
        assert_eq!(mean[0], 1.0);
        assert_eq!((min[0], max[0]), (-1.0, 3.0));
        assert_eq!((mean[1], min[1], max[1]), (3.5, 2.0, 5.0));
        assert!(mean[2].is_nan() && min[2].is_nan() && max[2].is_nan());
        assert_eq!((mean[3], min[3], max[3]), (7.0, 7.0, 7.0));
        let (mean, min, max) = band(&[], &per_seed);
        assert!(mean.is_empty() && min.is_empty() && max.is_empty());
        let (mean, _, _) = band(&[1, 2], &[]);
        assert!(mean.iter().all(|m| m.is_nan()));
    }

    fn curve(label: &str, n: u32, offset: f64) -> Curve {
        let iterations: Vec<u32> = (0..n).map(|i| 5 * i).collect();
        let per_seed: Vec<Vec<f64>> = (0..3)
            .map(|s| {
                iterations
                    .iter()
                    .map(|&i| offset - 100.0 * (-f64::from(i) / 40.0).exp() + f64::from(s))
                    .collect()
            })
            .collect();
        let (mean, min, max) = band(&iterations, &per_seed);
        Curve {
            label: label.into(),
            iterations,
            mean,
            min,
            max,
        }
    }

    #[test]
    fn learning_curves_draw_a_band_and_a_line_per_curve() {
        let mut gappy = curve("robust", 30, -20.0);
        gappy.mean[10] = f64::NAN;
        gappy.min[10] = f64::NAN;
        gappy.max[10] = f64::NAN;
        let panels = [
            CurvePanel {
                title: "PPO, swirl".into(),
                y_label: "discounted return".into(),
                curves: vec![curve("train", 30, -40.0), gappy],
            },
            CurvePanel {
                title: "PPO, constant".into(),
                y_label: "discounted return".into(),
                curves: vec![curve("robust", 12, -30.0)],
            },
        ];
        let svg = learning_curves_svg(&panels);
        assert_well_formed(&svg);
        let with_colour = |tag: &str, attr: &str, color: RGBColor| {
            tags(&svg, tag)
                .iter()
                .filter(|t| t.contains(&format!("{attr}=\"{}\"", hex(color))))
                .count()
        };
        // "train": one band and one line, and its legend's line; "robust": two
        // of each in the first panel (split by the NaN), one in the second,
        // and two legend lines.
        assert_eq!(with_colour("polygon", "fill", PALETTE[0]), 1);
        assert_eq!(with_colour("polyline", "stroke", PALETTE[0]), 1 + 1);
        assert_eq!(with_colour("polygon", "fill", PALETTE[1]), 3);
        assert_eq!(with_colour("polyline", "stroke", PALETTE[1]), 3 + 2);
        assert!(svg.contains("iteration") && svg.contains("discounted return"));
        assert!(svg.contains("PPO, swirl") && svg.contains("PPO, constant"));
        assert_eq!(svg.matches("robust").count(), 2, "one legend per panel");
    }

    #[test]
    #[should_panic(expected = "curve `bad` has 2 iterations but 1 means")]
    fn mismatched_curve_panics() {
        let panels = [CurvePanel {
            title: "t".into(),
            y_label: "y".into(),
            curves: vec![Curve {
                label: "bad".into(),
                iterations: vec![1, 2],
                mean: vec![1.0],
                min: vec![1.0, 2.0],
                max: vec![1.0, 2.0],
            }],
        }];
        learning_curves_svg(&panels);
    }

    #[test]
    fn same_input_same_bytes() {
        let panels = [
            panel("swirl", Field::named("swirl").unwrap()),
            panel("current_v", Field::named("current_v").unwrap()),
            panel("current_h", Field::named("current_h").unwrap()),
            panel("constant", Field::named("constant").unwrap()),
        ];
        let curves = [CurvePanel {
            title: "t".into(),
            y_label: "y".into(),
            curves: vec![curve("a", 20, 0.0), curve("b", 20, 5.0)],
        }];
        // Drawn again on another thread (its own hash seeds and thread
        // locals): nothing but the input decides a byte. `table --check`
        // holds the committed figures to what the committed jobs draw.
        let (figure, learning) = (figure1_svg(&panels), learning_curves_svg(&curves));
        let elsewhere = std::thread::scope(|scope| {
            scope
                .spawn(|| (figure1_svg(&panels), learning_curves_svg(&curves)))
                .join()
                .unwrap()
        });
        assert_eq!((figure, learning), elsewhere);
        // Empty inputs still give a valid picture.
        assert_well_formed(&figure1_svg(&[]));
        assert_well_formed(&learning_curves_svg(&[]));
    }

    /// Eight columns of forty points from five families, like the held-out
    /// suite's: the oracle's all zeros, the others spread up to 25 steps.
    fn strip_panels() -> Vec<StripPanel> {
        let labels = [
            "PPO: swirl",
            "PPO: current_v",
            "PPO: current_h",
            "PPO: constant",
            "Robust, memory",
            "Robust",
            "Baseline",
            "Oracle",
        ];
        let families = ["swirl", "current_h", "current_v", "constant", "sum"];
        let column = |c: usize, label: &str, shift: f64| StripColumn {
            label: label.into(),
            points: (0..40)
                .map(|k| {
                    let family = families[k % families.len()].to_owned();
                    if label == "Oracle" {
                        return (family, 0.0);
                    }
                    // A deterministic spread in [0, 1), different per column
                    // and unrelated to the point's index (a hash of both).
                    let h = ((c * 40 + k) as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                    let u = ((h ^ (h >> 29)) % 1000) as f64 / 1000.0;
                    let scale = 4.0 + 3.0 * c as f64;
                    (family, (shift + scale * u * u - 0.5).min(25.0))
                })
                .collect(),
        };
        ["Mean actions", "Sampled actions"]
            .iter()
            .enumerate()
            .map(|(p, title)| StripPanel {
                title: (*title).into(),
                y_label: "steps behind the oracle".into(),
                columns: labels
                    .iter()
                    .enumerate()
                    .map(|(c, label)| column(c, label, p as f64 * 1.5))
                    .collect(),
            })
            .collect()
    }

    #[test]
    fn strip_plot_shows_every_label_and_family() {
        let panels = strip_panels();
        let svg = strip_plot_svg(&panels);
        assert_eq!(svg, strip_plot_svg(&panels), "same input, same bytes");
        assert_well_formed(&svg);
        assert!(svg.starts_with("<svg width=\"900\" height=\""));
        let shown = |text: &str| {
            svg.contains(&format!(">{text}<")) || svg.contains(&format!(">\n{text}\n<"))
        };
        // Labels too wide for their column are wrapped at a space: each line
        // is a text of its own, and none is wider than the column.
        let slot = (900 - 70 - 16) / 8;
        let labels: Vec<&str> = panels[0].columns.iter().map(|c| c.label.as_str()).collect();
        let (size, lines) = fit_labels(&labels, slot - 8).expect("they fit, wrapped");
        assert!(size >= 10, "{size}");
        for (label, lines) in labels.iter().zip(&lines) {
            assert!(lines.len() <= 2, "{lines:?}");
            assert_eq!(lines.join(" "), *label, "wrapped, not cut");
            for line in lines {
                assert!(text_width(line, size) <= slot - 8, "{line}");
                assert_eq!(
                    svg.matches(&format!(">{line}<")).count()
                        + svg.matches(&format!(">\n{line}\n<")).count(),
                    2,
                    "{line}: once per panel"
                );
            }
        }
        for family in ["swirl", "current_h", "current_v", "constant", "sum", "mean"] {
            assert!(shown(family), "{family}");
        }
        assert!(shown("Mean actions") && shown("Sampled actions"));
        assert!(svg.contains("steps behind the oracle"));
        // A dot per point, coloured by family in order of first appearance,
        // and the legend's five dots.
        for (i, color) in PALETTE.iter().take(5).enumerate() {
            let dots = tags(&svg, "circle")
                .iter()
                .filter(|t| t.contains(&format!("fill=\"{}\"", hex(*color))))
                .count();
            assert_eq!(dots, 2 * 8 * 8 + 1, "family {i}");
        }
    }

    #[test]
    fn strip_plot_skips_non_finite_points() {
        let mut panels = strip_panels();
        panels[0].columns[0].points[0].1 = f64::NAN;
        panels[0].columns[1].points[3].1 = f64::INFINITY;
        panels[1].columns[2].points = vec![("sum".into(), f64::NEG_INFINITY)];
        panels[1].columns[3].points.clear();
        let svg = strip_plot_svg(&panels);
        assert_well_formed(&svg);
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        let dots = tags(&svg, "circle").len();
        assert_eq!(dots, 2 * 8 * 40 - 2 - 2 * 40 + 5);
        // A panel of no columns, or of nothing finite, and no panels at all.
        let empty = [
            StripPanel {
                title: "nothing".into(),
                y_label: "y".into(),
                columns: vec![StripColumn {
                    label: "only NaN".into(),
                    points: vec![("swirl".into(), f64::NAN)],
                }],
            },
            StripPanel {
                title: "no columns".into(),
                y_label: "y".into(),
                columns: Vec::new(),
            },
        ];
        assert_well_formed(&strip_plot_svg(&empty));
        assert_well_formed(&strip_plot_svg(&[]));
        assert_eq!(strip_plot_svg(&[]), strip_plot_svg(&[]));
    }

    #[test]
    fn strip_range_starts_at_zero_or_below() {
        let column = |values: &[f64]| StripColumn {
            label: "c".into(),
            points: values.iter().map(|&v| ("f".to_owned(), v)).collect(),
        };
        let r = strip_range(&[column(&[3.0, 10.0, f64::NAN])]);
        assert!(
            r.start < 0.0 && r.start > -1.0 && r.end > 10.0 && r.end < 11.0,
            "{r:?}"
        );
        let r = strip_range(&[column(&[-2.0, 8.0])]);
        assert!(r.start < -2.0 && r.end > 8.0, "{r:?}");
        let r = strip_range(&[column(&[-3.0, -1.0])]);
        assert!(
            r.start < -3.0 && r.end > 0.0,
            "the reference stays in view: {r:?}"
        );
        let r = strip_range(&[column(&[0.0, 0.0])]);
        assert!(r.start < 0.0 && r.end >= 1.0, "{r:?}");
        assert_eq!(finite_mean(&column(&[1.0, f64::NAN, 3.0])), Some(2.0));
        assert_eq!(finite_mean(&column(&[f64::INFINITY])), None);
    }

    #[test]
    fn strip_jitter_is_spread_and_fixed() {
        let xs: Vec<f64> = (0..40).map(strip_jitter).collect();
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        assert_eq!(xs[0], 0.5);
        // Every tenth of the strip gets some of the forty points.
        for tenth in 0..10 {
            let lo = f64::from(tenth) / 10.0;
            assert!(xs.iter().any(|x| (lo..lo + 0.1).contains(x)), "{tenth}");
        }
    }

    #[test]
    fn column_labels_wrap_then_shrink_or_do_not_fit() {
        assert_eq!(wrap_label("Baseline", 11, 100), vec!["Baseline"]);
        assert_eq!(
            wrap_label("Robust, memory and more", 11, 100),
            vec!["Robust, memory", "and more"]
        );
        assert_eq!(fit_labels(&["a rather long label indeed"], 60), None);
        let (size, lines) = fit_labels(&["a long label", "b"], 30).unwrap();
        assert!(
            size < COLUMN_LABEL_SIZE && lines[0].len() == 2,
            "{size} {lines:?}"
        );
        let (size, lines) = fit_labels(&["short", "PPO: swirl"], 100).unwrap();
        assert_eq!(
            (size, lines),
            (
                COLUMN_LABEL_SIZE,
                vec![vec!["short".to_owned()], vec!["PPO: swirl".to_owned()]]
            )
        );
    }

    #[test]
    fn columns_whose_labels_do_not_fit_are_numbered_and_keyed_whole() {
        // 40 long labels, two sharing their first 20 characters: cut short
        // ("PPO trained on curr…") they named two columns alike.
        let labels: Vec<String> = (0..40)
            .map(|i| {
                format!(
                    "PPO trained on current_{} with a long descriptive tail {i}",
                    if i % 2 == 0 { "v" } else { "h" }
                )
            })
            .collect();
        let panels: Vec<StripPanel> = (0..2)
            .map(|p| StripPanel {
                title: format!("panel {p}"),
                y_label: "steps".into(),
                columns: labels
                    .iter()
                    .map(|label| StripColumn {
                        label: label.clone(),
                        points: vec![("swirl".into(), 1.0 + p as f64)],
                    })
                    .collect(),
            })
            .collect();
        let svg = strip_plot_svg(&panels);
        assert_well_formed(&svg);
        assert!(!svg.contains('…'), "nothing cut short");
        for (i, label) in labels.iter().enumerate() {
            let entry = format!("{}  {label}", i + 1);
            assert_eq!(
                svg.matches(&format!(">{entry}<")).count()
                    + svg.matches(&format!(">\n{entry}\n<")).count(),
                2,
                "{entry}: in each panel's key"
            );
        }
        // Wide enough for the longest entry.
        let longest = labels
            .iter()
            .map(|l| text_width(&format!("40  {l}"), KEY_SIZE))
            .max()
            .unwrap();
        let width: i32 = svg["<svg width=\"".len()..]
            .split('"')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(width >= longest + 70 + 16, "{width} {longest}");
        assert_eq!(svg, strip_plot_svg(&panels), "same input, same bytes");
    }

    #[test]
    fn ticks_are_short_with_a_real_minus() {
        assert_eq!(format_tick(-10.0), "\u{2212}10");
        assert_eq!(format_tick(0.0), "0");
        assert_eq!(format_tick(-0.0001), "0");
        assert_eq!(format_tick(2.5), "2.5");
        assert_eq!(format_tick(-120.0), "\u{2212}120");
        assert_eq!(format_tick(0.25), "0.25");
    }

    /// Runs `draw` on a thread of its own and fails if it has not finished
    /// within a minute (a plot that never ends would hang the suite).
    fn finishes<T: Send + 'static>(what: &str, draw: impl FnOnce() -> T + Send + 'static) -> T {
        let (send, receive) = std::sync::mpsc::channel();
        std::thread::spawn(move || send.send(draw()));
        receive
            .recv_timeout(std::time::Duration::from_secs(60))
            .unwrap_or_else(|_| panic!("{what}: still drawing after a minute"))
    }

    /// A curve of one seed through `values` at iterations 1, 2, ...
    fn curve_through(values: &[f64]) -> Curve {
        let iterations: Vec<u32> = (1..=values.len() as u32).collect();
        let (mean, min, max) = band(&iterations, &[values.to_vec()]);
        Curve {
            label: "c".into(),
            iterations,
            mean,
            min,
            max,
        }
    }

    #[test]
    fn learning_curves_say_when_there_are_none() {
        // A blank image was linked as the curves.
        let none = learning_curves_svg(&[]);
        assert_well_formed(&none);
        assert!(
            none.contains("No learned method, so no learning curves"),
            "{none}"
        );
        // Axes with nothing on them were read as curves at 0..1.
        let empty = learning_curves_svg(&[CurvePanel {
            title: "PPO on swirl".into(),
            y_label: "training return".into(),
            curves: vec![curve_through(&[f64::NAN, f64::NAN])],
        }]);
        assert_well_formed(&empty);
        assert!(empty.contains("no training episode ended"), "{empty}");
        let drawn = learning_curves_svg(&[CurvePanel {
            title: "PPO on swirl".into(),
            y_label: "training return".into(),
            curves: vec![curve_through(&[-90.0, -80.0])],
        }]);
        assert!(!drawn.contains("no training episode ended"));
    }

    #[test]
    fn learning_curves_end_whatever_the_values() {
        // A job result's curve spread beyond f64 (−9e307 to 9e307: a span
        // of infinity) sent plotters' tick search into an endless loop.
        let next = |v: f64| f64::from_bits(v.to_bits() + 1);
        let cases: [(&str, Vec<f64>); 9] = [
            ("spread beyond f64", vec![-9e307, 9e307, -90.0]),
            ("the largest finite", vec![-f64::MAX, f64::MAX]),
            ("infinite", vec![f64::NEG_INFINITY, f64::INFINITY, -50.0]),
            ("beyond the limit only", vec![1e300, -1e300]),
            ("at the limit", vec![-PLOT_LIMIT, PLOT_LIMIT]),
            ("one ulp apart, large", vec![1e14, next(1e14)]),
            ("one ulp apart", vec![-97.2, next(-97.2)]),
            ("subnormal", vec![0.0, 5e-324]),
            ("nothing plottable", vec![f64::NAN, 1e16]),
        ];
        for (what, values) in cases {
            let curve = curve_through(&values);
            let (x, y) = curve_ranges(std::slice::from_ref(&curve));
            assert!(x.start < x.end, "{what}: {x:?}");
            assert!(
                y.start.is_finite() && y.end.is_finite() && y.start <= y.end,
                "{what}: {y:?}"
            );
            assert!((y.end - y.start).is_finite(), "{what}: {y:?}");
            for v in values.iter().filter(|v| plottable(**v)) {
                assert!(y.contains(v) || *v == y.end, "{what}: {v} outside {y:?}");
            }
            let panels = vec![CurvePanel {
                title: what.into(),
                y_label: "training return".into(),
                curves: vec![curve],
            }];
            let svg = finishes(what, move || learning_curves_svg(&panels));
            assert_well_formed(&svg);
            assert!(
                !svg.contains("NaN") && !svg.contains("\"inf") && !svg.contains("\"-inf"),
                "{what}"
            );
        }
    }

    #[test]
    fn strip_plots_end_whatever_the_values() {
        let mut panels = strip_panels();
        panels[0].columns[0].points[0].1 = -f64::MAX;
        panels[0].columns[0].points[1].1 = f64::MAX;
        panels[0].columns[1].points[0].1 = 1e300;
        let r = strip_range(&panels[0].columns);
        assert!((r.end - r.start).is_finite() && r.end < 100.0, "{r:?}");
        let svg = finishes("strip plot", move || strip_plot_svg(&panels));
        assert_well_formed(&svg);
        let dots = tags(&svg, "circle").len();
        assert_eq!(dots, 2 * 8 * 40 - 3 + 5, "the three absurd points skipped");
    }
}
