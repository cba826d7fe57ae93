//! Drawing a [`Plot`] as a PNG (plotters' bitmap backend, encoded by the
//! `png` crate and written atomically).
//!
//! Text uses DejaVu Sans, built into the binary (`assets/fonts/`, with its
//! licence), so plots draw the same on a machine with no fonts installed.
//! A logarithmic axis is drawn as a linear axis over `log10` of the values,
//! labelled with the values themselves; points that a log axis cannot show
//! (zero, negative or not finite) are left out, and the caption says how
//! many.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::bench::report::Plot;
use crate::error::{Error, Result};

/// The plot's size in pixels.
pub const WIDTH: u32 = 900;
/// See [`WIDTH`].
pub const HEIGHT: u32 = 560;

/// The font family every plot's text is drawn in.
const FAMILY: &str = "sans-serif";
/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The curves' colours, in order (colour-blind safe: Okabe and Ito).
const COLOURS: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(240, 228, 66),
];

fn font() -> Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok { Ok(()) } else { Err(Error::Usage("the built-in plot font cannot be read".into())) }
}

/// An axis value as drawn: `log10` on a log axis, `None` when it cannot be shown.
fn axis(v: f64, log: bool) -> Option<f64> {
    if !v.is_finite() {
        return None;
    }
    if log { (v > 0.0).then(|| v.log10()) } else { Some(v) }
}

/// A tick's label: the value itself (a log axis's ticks are powers of ten).
fn tick_label(v: f64, log: bool) -> String {
    let x = if log { 10f64.powf(v) } else { v };
    if log && (v - v.round()).abs() < 1e-9 {
        let e = v.round() as i32;
        return match e {
            0 => "1".into(),
            1 => "10".into(),
            2 => "100".into(),
            3 => "1000".into(),
            -1 => "0.1".into(),
            -2 => "0.01".into(),
            _ => format!("1e{e}"),
        };
    }
    let a = x.abs();
    if x == 0.0 {
        "0".into()
    } else if (1e-3..1e5).contains(&a) {
        let s = format!("{x:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        format!("{x:.1e}")
    }
}

/// The range drawn for values `lo..hi`: a little margin, and whole decades on a log axis.
fn span(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if log {
        let (a, b) = (lo.floor(), hi.ceil());
        if a == b { (a - 0.5, b + 0.5) } else { (a, b) }
    } else if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
        (lo - 0.5 * lo.abs().max(1.0), hi + 0.5 * hi.abs().max(1.0))
    } else {
        let m = 0.05 * (hi - lo);
        (if lo >= 0.0 && lo - m < 0.0 { 0.0 } else { lo - m }, hi + m)
    }
}

/// Draws `plot` into an RGB buffer of [`WIDTH`] × [`HEIGHT`].
///
/// # Errors
/// If the font cannot be read or plotters fails to draw.
pub fn draw(plot: &Plot) -> Result<Vec<u8>> {
    font()?;
    let fail = |e: String| Error::Usage(format!("cannot draw the plot `{}`: {e}", plot.file));
    let series: Vec<(String, Vec<(f64, f64)>)> = plot
        .series
        .iter()
        .map(|s| {
            let pts = s
                .points
                .iter()
                .filter_map(|&(x, y)| Some((axis(x, plot.log_x)?, axis(y, plot.log_y)?)))
                .collect();
            (s.name.clone(), pts)
        })
        .collect();
    let dropped: usize = plot.series.iter().map(|s| s.points.len()).sum::<usize>()
        - series.iter().map(|s| s.1.len()).sum::<usize>();
    let all = series.iter().flat_map(|s| s.1.iter().copied());
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in all {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let (x0, x1) = span(x0, x1, plot.log_x);
    let (y0, y1) = span(y0, y1, plot.log_y);

    let mut buf = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        let caption = if dropped > 0 {
            format!("{} ({dropped} points not shown: zero or missing)", plot.title)
        } else {
            plot.title.clone()
        };
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, (FAMILY, 22))
            .margin(14)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| fail(e.to_string()))?;
        let (lx, ly) = (plot.log_x, plot.log_y);
        let x_fmt = move |v: &f64| tick_label(*v, lx);
        let y_fmt = move |v: &f64| tick_label(*v, ly);
        let decades = |a: f64, b: f64| ((b - a).round() as usize + 1).clamp(2, 12);
        chart
            .configure_mesh()
            .x_desc(plot.x_label.as_str())
            .y_desc(plot.y_label.as_str())
            .x_labels(if lx { decades(x0, x1) } else { 8 })
            .y_labels(if ly { decades(y0, y1) } else { 8 })
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style((FAMILY, 15))
            .axis_desc_style((FAMILY, 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| fail(e.to_string()))?;
        for (k, (name, pts)) in series.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let line = ShapeStyle { color: colour.to_rgba(), filled: false, stroke_width: 2 };
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), line))
                .map_err(|e| fail(e.to_string()))?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], line));
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                .map_err(|e| fail(e.to_string()))?;
        }
        if series.iter().any(|s| !s.0.is_empty()) {
            // The legend goes in the corner with the fewest points under it.
            let under = |fx: f64, fy: f64| {
                let (cx, cy) = (x0 + fx * (x1 - x0), y0 + fy * (y1 - y0));
                series
                    .iter()
                    .flat_map(|s| s.1.iter())
                    .filter(|p| (p.0 - cx).abs() < 0.4 * (x1 - x0) && (p.1 - cy).abs() < 0.3 * (y1 - y0))
                    .count()
            };
            let corners = [
                (SeriesLabelPosition::UpperRight, under(1.0, 1.0)),
                (SeriesLabelPosition::UpperLeft, under(0.0, 1.0)),
                (SeriesLabelPosition::LowerLeft, under(0.0, 0.0)),
                (SeriesLabelPosition::LowerRight, under(1.0, 0.0)),
            ];
            let corner =
                corners.into_iter().min_by_key(|c| c.1).map_or(SeriesLabelPosition::UpperRight, |c| c.0);
            chart
                .configure_series_labels()
                .position(corner)
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .label_font((FAMILY, 15))
                .draw()
                .map_err(|e| fail(e.to_string()))?;
        }
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    Ok(buf)
}

/// Draws `plot` and writes it to `path` as a PNG, atomically.
///
/// # Errors
/// As [`draw`], and if the file cannot be written.
pub fn write_png(plot: &Plot, path: &Path) -> Result<()> {
    let rgb = draw(plot)?;
    crate::render::film::write_atomically(path, |w| {
        let mut enc = png::Encoder::new(w, WIDTH, HEIGHT);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(std::io::Error::other)?;
        writer.write_image_data(&rgb).map_err(std::io::Error::other)?;
        writer.finish().map_err(std::io::Error::other)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::report::Series;

    #[test]
    fn draws_log_and_linear_axes_and_skips_what_a_log_axis_cannot_show() {
        let plot = Plot {
            file: "t".into(),
            title: "test".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_x: true,
            log_y: false,
            series: vec![Series { name: "a".into(), points: vec![(1.0, 2.0), (10.0, 3.0), (0.0, 1.0)] }],
        };
        let rgb = draw(&plot).expect("draws");
        assert_eq!(rgb.len(), (WIDTH * HEIGHT * 3) as usize);
        assert!(rgb.iter().any(|&b| b != 255), "something was drawn");
        // An empty plot draws too.
        draw(&Plot { file: "e".into(), ..Plot::default() }).expect("an empty plot draws");
    }

    #[test]
    fn tick_labels() {
        assert_eq!(tick_label(-8.0, true), "1e-8");
        assert_eq!(tick_label(2.0, true), "100");
        assert_eq!(tick_label(0.25, false), "0.25");
    }
}
