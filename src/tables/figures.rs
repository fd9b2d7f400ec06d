//! The paper's figures from the pipeline's own tables, as SVG and PNG (plotters; the PNG text is drawn
//! with the DejaVu Sans font embedded from `viz/fonts/`, so no system font is needed):
//!
//! | file | analogue of | what |
//! |---|---|---|
//! | `fig3_sigma_t_vs_dp_by_v0` | Fig. 3 | σ_t against D_p, one line per v0, at the (σ_c, η) with the most v0 |
//! | `fig4_sigma_t_vs_dp_by_sigma_c` | Fig. 4 | the same per σ_c, at the (v0, η) with the most σ_c |
//! | `fig5_sigma_t_vs_dp_by_eta` | Fig. 5 | the same per η, at the (v0, σ_c) with the most η |
//! | `fig6_strength_vs_v_i` | Fig. 6 | σ_t^p/σ_c against v_i, one marker per impact |
//! | `fig7_strength_vs_i_n` | Fig. 7 | σ_t^p/σ_c against I_n (α = 0.113), the fit of eq. 7 and the paper's curve |
//! | `fig8_strength_vs_i_n_loglog` | Fig. 8 | the same on log-log axes |
//! | `fig_damage_vs_i_n` | beyond the paper | each impact's final damage ratio against I_n, one series per η (impacts that booked their budget; [`super::budget`]) |
//! | `fig_energy_budget` | beyond the paper | where the energy of the impact that dissipated the largest share of it goes, as stacked areas against D_p ([`super::budget`]) |
//! | `fig2_tensile_network` | Fig. 2(c,d) | the tensile bridges of one impact seen from the side (x–z), early in the impact and on its last frame, line width and colour ∝ force (from the MCAP raw frames) |
//!
//! A figure whose sweep has fewer than two values (no v0 varied, say) is not drawn.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

/// Width and height of every figure \[px\].
pub const SIZE: (u32, u32) = (800, 560);

/// The height of a row of a legend drawn in the plot (15-point text) \[px\].
const LEGEND_ROW_PX: f64 = 19.0;

/// One curve or cloud of a figure.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
    /// How the points are drawn.
    pub mark: Mark,
}

/// How a series is drawn.
#[derive(Clone, Debug, PartialEq)]
pub enum Mark {
    /// A line through the points.
    Line,
    /// A marker at each point.
    Markers,
    /// A band filled with `fill` (RGB) from `base` up (or down) to the points' `y`, point by point: a
    /// layer of a stacked-area figure.
    Band {
        /// The band's other edge, one value per point.
        base: Vec<f64>,
        /// Its colour.
        fill: (u8, u8, u8),
    },
}

/// A figure: axes, series, scales.
#[derive(Clone, Debug)]
pub struct Figure {
    /// File stem (`.svg` and `.png` are written).
    pub name: String,
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Log-log axes.
    pub log: bool,
    /// Where the legend goes.
    pub legend: Legend,
    /// The series, drawn in order.
    pub series: Vec<Series>,
}

/// Where a figure's legend goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Legend {
    /// In the plot's upper left corner.
    Inside,
    /// In a column right of the plot (the figure half as wide again): for plots the data fill.
    Right,
}

/// The colour of series `k` of the figure's `n`: a band's own, else [`series_colour`].
fn colour_of(s: &Series, k: usize, n: usize) -> RGBColor {
    match s.mark {
        Mark::Band { fill, .. } => RGBColor(fill.0, fill.1, fill.2),
        _ => series_colour(k, n),
    }
}

/// The colour of series `k` of `n`: Tableau's for up to eight, ColorBrewer's Paired for up to twelve,
/// else `n` hues evenly around the Sinebow, so that no two series of a figure share one.
fn series_colour(k: usize, n: usize) -> RGBColor {
    let rgb = |c: colorous::Color| RGBColor(c.r, c.g, c.b);
    match n {
        0..=8 => PALETTE[k],
        9..=12 => rgb(colorous::PAIRED[k]),
        _ => rgb(colorous::SINEBOW.eval_rational(k, n)),
    }
}

/// The colours of successive series (Tableau 10).
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// The range of `values` with a margin (a positive range on log axes).
fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (if log { 0.1 } else { 0.0 }, 1.0);
    }
    if log {
        (lo / 1.3, hi * 1.3)
    } else {
        let pad = 0.05 * (hi - lo).max(hi.abs() * 1e-3).max(1e-300);
        (lo - pad, hi + pad)
    }
}

/// The ticks of a log axis over `[lo, hi]` (`0 < lo < hi`): the labelled ones at 1, 2 and 5 times the
/// powers of ten (at the decades alone when that would label more than eight; at every integer
/// mantissa when fewer than two; at a linear 1-2-5 step when still fewer), and the unlabelled grid
/// lines at the other integer mantissas.
fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let decades = (lo.log10().floor() as i32)..=(hi.log10().ceil() as i32);
    let on_axis = |mantissas: &[f64]| -> Vec<f64> {
        let mut v: Vec<f64> = decades
            .clone()
            .flat_map(|k| mantissas.iter().map(move |m| m * 10f64.powi(k)))
            .filter(|v| (lo..=hi).contains(v))
            .collect();
        v.sort_by(f64::total_cmp);
        v
    };
    const ALL: [f64; 9] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
    let mut labelled = on_axis(&[1.0, 2.0, 5.0]);
    if labelled.len() > 8 {
        labelled = on_axis(&[1.0]);
    } else if labelled.len() < 2 {
        labelled = on_axis(&ALL);
    }
    if labelled.len() < 2 {
        // Less than a factor 2 wide (one point, say): about five ticks at a 1-2-5 step, as on a
        // linear axis.
        let raw = (hi - lo) / 5.0;
        let p = 10f64.powf(raw.log10().floor());
        let step = [1.0, 2.0, 5.0]
            .into_iter()
            .map(|m| m * p)
            .find(|s| *s >= raw)
            .unwrap_or(10.0 * p);
        labelled = ((lo / step).ceil() as i64..=(hi / step).floor() as i64)
            .map(|i| i as f64 * step)
            .collect();
    }
    let light = on_axis(&ALL)
        .into_iter()
        .filter(|v| !labelled.contains(v))
        .collect();
    (labelled, light)
}

/// A tick label: `v` to six significant digits (which drops the rounding noise of a computed tick,
/// 0.23000000000000001, and keeps every digit of a chosen one), without trailing zeros, in plain
/// notation from 1e-3 to 1e5 and as `2e-5` outside: `0.2`, `5`, `10.25`, `1e6`.
fn short_number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let rounded: f64 = format!("{v:.5e}").parse().unwrap_or(v);
    if (1e-3..1e5).contains(&rounded.abs()) {
        let decimals = (5 - rounded.abs().log10().floor() as i32).max(0) as usize;
        let text = format!("{rounded:.decimals$}");
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_owned()
        } else {
            text
        }
    } else {
        format!("{rounded:e}")
    }
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &Figure) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("figure {}: {e:?}", f.name);
    root.fill(&WHITE).map_err(e)?;
    let root = match f.legend {
        Legend::Inside => root,
        Legend::Right => {
            let width = root.dim_in_pixel().0;
            let (plot, side) = root.split_horizontally(width * 2 / 3);
            legend_column(&side, f).map_err(e)?;
            plot
        }
    };
    let (x0, x1) = range(
        f.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)),
        f.log,
    );
    let bottoms = f.series.iter().flat_map(|s| match &s.mark {
        Mark::Band { base, .. } => base.as_slice(),
        _ => &[],
    });
    let (y0, y1) = range(
        f.series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(bottoms.copied()),
        f.log,
    );
    // A legend inside the plot gets a band of its own above the data, so that it covers none.
    let (y0, y1) = match f.legend {
        Legend::Inside if !f.series.is_empty() => {
            let plot_px = (f64::from(root.dim_in_pixel().1) - 130.0).max(100.0);
            let legend_px = LEGEND_ROW_PX * f.series.len() as f64 + 24.0;
            let data = (1.0 - legend_px / plot_px).max(0.3);
            if f.log {
                (y0, y0 * (y1 / y0).powf(1.0 / data))
            } else {
                (y0, y0 + (y1 - y0) / data)
            }
        }
        _ => (y0, y1),
    };
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(&f.title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72);
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(f.x_label.as_str())
                .y_desc(f.y_label.as_str())
                .label_style(("sans-serif", 15))
                .x_label_formatter(&|v| short_number(*v))
                .y_label_formatter(&|v| short_number(*v))
                .axis_desc_style(("sans-serif", 17))
                .draw()
                .map_err(e)?;
            let n = f.series.len();
            for (k, s) in f.series.iter().enumerate() {
                let colour = colour_of(s, k, n);
                let pts = s.points.iter().copied().filter(|&(x, y)| {
                    x.is_finite() && y.is_finite() && (!f.log || (x > 0.0 && y > 0.0))
                });
                let legend = move |(x, y): (i32, i32)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
                };
                match &s.mark {
                    Mark::Line => {
                        chart
                            .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                            .map_err(e)?
                            .label(s.label.as_str())
                            .legend(legend);
                    }
                    Mark::Markers => {
                        chart
                            .draw_series(pts.map(|p| Circle::new(p, 4, colour.filled())))
                            .map_err(e)?
                            .label(s.label.as_str())
                            .legend(legend);
                    }
                    Mark::Band { base, .. } => {
                        // The top from left to right, then the bottom back.
                        let outline: Vec<(f64, f64)> = s
                            .points
                            .iter()
                            .copied()
                            .chain(s.points.iter().zip(base).rev().map(|(p, &b)| (p.0, b)))
                            .filter(|&(x, y)| x.is_finite() && y.is_finite())
                            .collect();
                        let fill = colour.mix(0.8).filled();
                        chart
                            .draw_series(std::iter::once(Polygon::new(outline, fill)))
                            .map_err(e)?
                            .label(s.label.as_str())
                            .legend(move |(x, y): (i32, i32)| {
                                Rectangle::new([(x, y - 5), (x + 18, y + 5)], fill)
                            });
                    }
                }
            }
            if f.legend == Legend::Inside {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperLeft)
                    .label_font(("sans-serif", 15))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.4))
                    .draw()
                    .map_err(e)?;
            }
        }};
    }
    if f.log {
        let axis = |lo: f64, hi: f64| {
            let (labelled, light) = log_ticks(lo, hi);
            (lo..hi)
                .log_scale()
                .with_key_points(labelled)
                .with_light_points(light)
        };
        body!(
            builder
                .build_cartesian_2d(axis(x0, x1), axis(y0, y1))
                .map_err(e)?
        );
    } else {
        body!(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(e)?);
    }
    root.present().map_err(e)?;
    Ok(())
}

/// The legend of `f` down the area `side`: a swatch (a band's fill, a line, a marker) and the label
/// of each series, the last drawn first (as a stack of bands is seen, top down). A label too wide for
/// the column goes on two lines, cut after its `": "` (a reading's name, then its fit).
fn legend_column<DB: DrawingBackend>(
    side: &DrawingArea<DB, Shift>,
    f: &Figure,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let n = f.series.len();
    let font = ("sans-serif", 15).into_font();
    let room = i64::from(side.dim_in_pixel().0) - 46;
    let mut y = 70;
    for (k, s) in f.series.iter().enumerate().rev() {
        let colour = colour_of(s, k, n);
        match s.mark {
            Mark::Band { .. } => {
                side.draw(&Rectangle::new([(8, y - 7), (30, y + 7)], colour.filled()))?
            }
            Mark::Line => side.draw(&PathElement::new(
                vec![(8, y), (30, y)],
                colour.stroke_width(3),
            ))?,
            Mark::Markers => side.draw(&Circle::new((19, y), 4, colour.filled()))?,
        }
        let wide = side
            .estimate_text_size(&s.label, &TextStyle::from(font.clone()))
            .is_ok_and(|(w, _)| i64::from(w) > room);
        let lines: Vec<&str> = match s.label.split_once(": ") {
            Some((name, rest)) if wide => vec![name, rest],
            _ => vec![s.label.as_str()],
        };
        for (i, line) in lines.iter().enumerate() {
            let indent = if i == 0 { 38 } else { 50 };
            side.draw(&Text::new(
                *line,
                (indent, y - 8 + 18 * i as i32),
                font.clone(),
            ))?;
        }
        y += 26 + 18 * (lines.len() as i32 - 1);
    }
    Ok(())
}

/// The font plotters draws PNG text with.
static FONT: &[u8] = include_bytes!("../../viz/fonts/DejaVuSans.ttf");

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is valid (it is part of the build); a failure would only lose the PNG's text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Draws `$draw(area, args…)` (generic over the plotters backend) into `<dir>/<name>.svg` and, through an
/// RGB buffer, `<dir>/<name>.png`, both of `size` pixels.
macro_rules! write_svg_and_png {
    ($dir:expr, $name:expr, $size:expr, $draw:ident($($arg:expr),*)) => {{
        register_font();
        let (dir, name, size): (&Path, &str, (u32, u32)) = ($dir, $name, $size);
        $draw(
            SVGBackend::new(&dir.join(format!("{name}.svg")), size).into_drawing_area(),
            $($arg),*
        )?;
        let mut rgb = vec![0u8; (size.0 * size.1 * 3) as usize];
        $draw(
            BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area(),
            $($arg),*
        )?;
        write_png(&dir.join(format!("{name}.png")), size, &rgb)
    }};
}

/// Writes `f` as `<dir>/<name>.svg` and `<dir>/<name>.png`.
pub fn write(dir: &Path, f: &Figure) -> anyhow::Result<()> {
    let size = match f.legend {
        Legend::Inside => SIZE,
        Legend::Right => (SIZE.0 * 3 / 2, SIZE.1),
    };
    write_svg_and_png!(dir, &f.name, size, draw(f))
}

fn draw_row<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    figures: &[Figure],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    for (area, f) in root
        .split_evenly((1, figures.len()))
        .into_iter()
        .zip(figures)
    {
        draw(area, f)?;
    }
    Ok(())
}

/// Writes `figures` side by side as `<dir>/<name>.svg` and `<dir>/<name>.png`, each panel of [`SIZE`].
pub fn write_row(dir: &Path, name: &str, figures: &[Figure]) -> anyhow::Result<()> {
    let size = (SIZE.0 * figures.len().max(1) as u32, SIZE.1);
    write_svg_and_png!(dir, name, size, draw_row(figures))
}

/// One panel of the tensile network: a title and the frame.
pub struct NetworkPanel<'a> {
    /// Panel title.
    pub title: String,
    /// The frame.
    pub frame: &'a crate::record::mcap::RawFrame,
}

/// Widest line of a network panel \[px\] (the panel's strongest bridge).
const NETWORK_MAX_WIDTH_PX: f64 = 5.0;

fn draw_network<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[NetworkPanel],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("network figure: {e:?}");
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 20)).map_err(e)?;
    // The same axes in every panel (mm): the extent of all frames' centres.
    let all = || panels.iter().flat_map(|p| p.frame.pos_m.iter());
    let (x0, x1) = range(all().map(|p| 1e3 * f64::from(p[0])), false);
    let (z0, z1) = range(all().map(|p| 1e3 * f64::from(p[2])), false);
    let (z0, z1) = (z0.min(0.0), z1);
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (area, panel) in areas.iter().zip(panels) {
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(x0..x1, z0..z1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (mm)")
            .y_desc("z (mm)")
            .label_style(("sans-serif", 13))
            .x_label_formatter(&|v| short_number(*v))
            .y_label_formatter(&|v| short_number(*v))
            .draw()
            .map_err(e)?;
        let f = panel.frame;
        let mut tensile: Vec<_> = f.bridges.iter().filter(|b| b.tension_n > 0.0).collect();
        // Weak first, so the strong chains are drawn on top.
        tensile.sort_by(|a, b| a.tension_n.total_cmp(&b.tension_n));
        let f_max = tensile.last().map_or(1.0, |b| f64::from(b.tension_n));
        chart
            .draw_series(tensile.iter().map(|b| {
                let x = f64::from(b.tension_n) / f_max;
                let at = |k: u32| {
                    let p = f.pos_m[k as usize];
                    (1e3 * f64::from(p[0]), 1e3 * f64::from(p[2]))
                };
                let c = colorous::YELLOW_ORANGE_RED.eval_continuous(0.2 + 0.8 * x);
                PathElement::new(
                    vec![at(b.i), at(b.j)],
                    RGBColor(c.r, c.g, c.b)
                        .stroke_width((0.5 + NETWORK_MAX_WIDTH_PX * x).round() as u32),
                )
            }))
            .map_err(e)?;
        // The plane.
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x0, 0.0), (x1, 0.0)],
                BLACK.stroke_width(2),
            )))
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Writes the tensile network of `panels` as `<dir>/fig2_tensile_network.{svg,png}`.
pub fn write_network(dir: &Path, title: &str, panels: &[NetworkPanel]) -> anyhow::Result<()> {
    let size = (SIZE.0 * 3 / 2, SIZE.1);
    write_svg_and_png!(
        dir,
        "fig2_tensile_network",
        size,
        draw_network(title, panels)
    )
}

fn write_png(path: &Path, (w, h): (u32, u32), rgb: &[u8]) -> anyhow::Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut png = png::Encoder::new(file, w, h);
    png.set_color(png::ColorType::Rgb);
    png.set_depth(png::BitDepth::Eight);
    png.write_header()?.write_image_data(rgb)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_axes_are_labelled_at_1_2_5_with_short_labels() {
        // Fig. 8's axes: I_n from 0.09 to 5, the strength from 0.45 to 13.
        let (labelled, light) = log_ticks(0.09, 5.0);
        let text: Vec<String> = labelled.iter().map(|&v| short_number(v)).collect();
        assert_eq!(text, ["0.1", "0.2", "0.5", "1", "2", "5"]);
        assert!(light.iter().any(|&v| (v - 0.3).abs() < 1e-12), "{light:?}");
        assert!(light.iter().all(|v| !labelled.contains(v)));
        let (labelled, _) = log_ticks(0.45, 13.0);
        let text: Vec<String> = labelled.iter().map(|&v| short_number(v)).collect();
        assert_eq!(text, ["0.5", "1", "2", "5", "10"]);
        // Ten decades: the decades alone.
        let (labelled, _) = log_ticks(0.9e-4, 2e6);
        let text: Vec<String> = labelled.iter().map(|&v| short_number(v)).collect();
        assert_eq!(
            text,
            [
                "1e-4", "0.001", "0.01", "0.1", "1", "10", "100", "1000", "10000", "1e5", "1e6"
            ]
        );
        // Less than a 1-2-5 step: every integer mantissa.
        let (labelled, _) = log_ticks(2.5, 4.5);
        assert_eq!(labelled.len(), 2, "{labelled:?}");
        assert_eq!(short_number(labelled[0]), "3");
        // One point's range (a factor 1.7): a linear 1-2-5 step.
        let (labelled, _) = log_ticks(0.92, 1.56);
        let text: Vec<String> = labelled.iter().map(|&v| short_number(v)).collect();
        assert_eq!(text, ["1", "1.2", "1.4"]);
    }

    #[test]
    fn tick_labels_drop_rounding_noise_and_keep_chosen_digits() {
        assert_eq!(short_number(0.1 * 2.3), "0.23"); // 0.22999999999999998
        assert_eq!(short_number(0.1 + 0.2), "0.3");
        assert_eq!(short_number(10.25), "10.25");
        assert_eq!(short_number(-0.0125), "-0.0125");
        assert_eq!(short_number(2e-5), "2e-5");
        assert_eq!(short_number(150_000.0), "1.5e5");
        assert_eq!(short_number(0.0), "0");
    }
}
