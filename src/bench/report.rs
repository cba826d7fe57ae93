//! The pieces of a measured report (`raycsg bench accuracy`): sections of
//! prose and tables, and the data of their plots. Producing the numbers and
//! drawing or writing them are kept apart, so every section is measured the
//! same way and rendered the same way.

/// One part of a report.
#[derive(Clone, Debug, Default)]
pub struct Section {
    /// The heading.
    pub title: String,
    /// Markdown: what was measured, how, the tables, and what they show.
    pub text: String,
    /// Plots to draw and link under the text.
    pub plots: Vec<Plot>,
}

/// The data of one plot.
#[derive(Clone, Debug, Default)]
pub struct Plot {
    /// File stem of the PNG (no directory, no extension), unique in a report.
    pub file: String,
    /// The caption.
    pub title: String,
    /// Label of the horizontal axis, with units.
    pub x_label: String,
    /// Label of the vertical axis, with units.
    pub y_label: String,
    /// Whether the horizontal axis is logarithmic.
    pub log_x: bool,
    /// Whether the vertical axis is logarithmic.
    pub log_y: bool,
    /// The curves.
    pub series: Vec<Series>,
}

/// One curve of a plot.
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// The legend entry.
    pub name: String,
    /// The points, in drawing order.
    pub points: Vec<(f64, f64)>,
}
