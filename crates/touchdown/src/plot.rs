//! SVG plots (plotters' SVG backend): line and scatter series with axis labels and a legend, one
//! or several panels stacked vertically in one figure, and a ready-made top view of trajectories
//! (East to the right, North up, equal scale on both axes).
//!
//! ```
//! use touchdown::plot::{Figure, Panel, Series};
//! let panel = Panel::new("altitude", "t (s)", "height (m)")
//!     .with(Series::line("true", vec![(0.0, 0.0), (1.0, 2.0), (2.0, 3.0)]))
//!     .with(Series::points("estimate", vec![(0.5, 1.1), (1.5, 2.4)]));
//! let svg = Figure::new(vec![panel]).to_svg().unwrap();
//! assert!(svg.starts_with("<svg"));
//! ```
//!
//! Non-finite points are skipped (a gap in the data is not an error); a panel with no finite point
//! is drawn empty on a unit range. Colours cycle through a fixed palette in series order unless a
//! series sets its own, so a figure is the same bytes for the same data.

use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;

/// How a series is drawn.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum SeriesKind {
    /// A polyline through the points in order.
    Line,
    /// A small filled circle at every point.
    Points,
    /// A large cross at every point (for a few landmarks: targets, the helipad).
    Markers,
}

/// One data series of a panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// Data points (x, y) in the panel's units.
    pub points: Vec<(f64, f64)>,
    /// How it is drawn.
    pub kind: SeriesKind,
    /// Colour (RGB); `None` takes the next colour of the palette.
    pub color: Option<[u8; 3]>,
    /// Line width or point radius (px). Default 2 for lines, 2 for points, 6 for markers.
    pub size: u32,
}

impl Series {
    /// A line series.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self { label: label.into(), points, kind: SeriesKind::Line, color: None, size: 2 }
    }
    /// A scatter series.
    pub fn points(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self { label: label.into(), points, kind: SeriesKind::Points, color: None, size: 2 }
    }
    /// Landmark crosses.
    pub fn markers(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self { label: label.into(), points, kind: SeriesKind::Markers, color: None, size: 6 }
    }
    /// Sets the colour.
    pub fn color(mut self, rgb: [u8; 3]) -> Self {
        self.color = Some(rgb);
        self
    }
    /// Sets the line width / point size (px).
    pub fn size(mut self, px: u32) -> Self {
        self.size = px.max(1);
        self
    }
}

/// One chart: title, axis labels, series.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// X axis label (with its unit).
    pub x_label: String,
    /// Y axis label (with its unit).
    pub y_label: String,
    /// The series, drawn in order.
    pub series: Vec<Series>,
    /// Same scale on both axes (maps, top views). Default false.
    pub equal_aspect: bool,
    /// Fixed x range; `None` fits the data with a 5 % margin.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; `None` fits the data with a 5 % margin.
    pub y_range: Option<(f64, f64)>,
}

impl Panel {
    /// An empty panel.
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            equal_aspect: false,
            x_range: None,
            y_range: None,
        }
    }
    /// Adds a series.
    pub fn with(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }
    /// Same scale on both axes.
    pub fn equal_aspect(mut self) -> Self {
        self.equal_aspect = true;
        self
    }
    /// Fixes the y range.
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }
}

/// Several panels stacked vertically in one SVG.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
    /// Width (px). Default 900.
    pub width_px: u32,
    /// Height of each panel (px). Default 420 (a single equal-aspect panel: 800).
    pub panel_height_px: u32,
}

/// The palette (Okabe–Ito, colour-blind safe), in series order.
pub const PALETTE: [[u8; 3]; 8] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [204, 121, 167],
    [230, 159, 0],
    [86, 180, 233],
    [0, 0, 0],
    [240, 228, 66],
];

const LABEL_AREA_X_PX: u32 = 45;
const LABEL_AREA_Y_PX: u32 = 65;
const MARGIN_PX: u32 = 15;
const CAPTION_PX: u32 = 30;

impl Figure {
    /// A figure of the panels with default sizes.
    pub fn new(panels: Vec<Panel>) -> Self {
        let single_map = panels.len() == 1 && panels[0].equal_aspect;
        Self { panels, width_px: 900, panel_height_px: if single_map { 800 } else { 420 } }
    }

    /// Renders the SVG document.
    pub fn to_svg(&self) -> Result<String> {
        if self.panels.is_empty() {
            return Err(anyhow!("a figure needs at least one panel"));
        }
        let n = self.panels.len() as u32;
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (self.width_px, self.panel_height_px * n)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| anyhow!("plot: {e}"))?;
            let areas = root.split_evenly((n as usize, 1));
            for (panel, area) in self.panels.iter().zip(areas.iter()) {
                draw_panel(panel, area, self.width_px, self.panel_height_px)?;
            }
            root.present().map_err(|e| anyhow!("plot: {e}"))?;
        }
        Ok(svg)
    }

    /// Renders and writes the SVG atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        let svg = self.to_svg()?;
        crate::io::write_atomic(path, svg.as_bytes())
    }
}

fn finite_points(s: &Series) -> impl Iterator<Item = (f64, f64)> + '_ {
    s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite())
}

/// (lo, hi) with a 5 % margin, or a unit range around a single value.
fn fit(lo: f64, hi: f64) -> (f64, f64) {
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(1.0) {
        return (lo - 0.5, hi + 0.5);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// The x and y ranges of a panel, after the equal-aspect adjustment for a plotting area of
/// `w_px × h_px`.
pub fn panel_ranges(panel: &Panel, w_px: f64, h_px: f64) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &panel.series {
        for (px, py) in finite_points(s) {
            x = (x.0.min(px), x.1.max(px));
            y = (y.0.min(py), y.1.max(py));
        }
    }
    let mut xr = panel.x_range.unwrap_or_else(|| fit(x.0, x.1));
    let mut yr = panel.y_range.unwrap_or_else(|| fit(y.0, y.1));
    if panel.equal_aspect && w_px > 0.0 && h_px > 0.0 {
        // metres per pixel must agree: widen the tighter axis about its centre
        let sx = (xr.1 - xr.0) / w_px;
        let sy = (yr.1 - yr.0) / h_px;
        if sx > sy {
            let c = 0.5 * (yr.0 + yr.1);
            let half = 0.5 * sx * h_px;
            yr = (c - half, c + half);
        } else {
            let c = 0.5 * (xr.0 + xr.1);
            let half = 0.5 * sy * w_px;
            xr = (c - half, c + half);
        }
    }
    (xr, yr)
}

fn draw_panel<DB: DrawingBackend>(
    panel: &Panel,
    area: &DrawingArea<DB, plotters::coord::Shift>,
    w: u32,
    h: u32,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let plot_w = w.saturating_sub(LABEL_AREA_Y_PX + 2 * MARGIN_PX) as f64;
    let plot_h = h.saturating_sub(LABEL_AREA_X_PX + 2 * MARGIN_PX + CAPTION_PX) as f64;
    let (xr, yr) = panel_ranges(panel, plot_w, plot_h);
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plot {}: {e}", panel.title);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 20))
        .margin(MARGIN_PX)
        .x_label_area_size(LABEL_AREA_X_PX)
        .y_label_area_size(LABEL_AREA_Y_PX)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    let mut any_label = false;
    let mut next = 0usize;
    for s in &panel.series {
        let rgb = s.color.unwrap_or_else(|| {
            let c = PALETTE[next % PALETTE.len()];
            next += 1;
            c
        });
        let color = RGBColor(rgb[0], rgb[1], rgb[2]);
        let size = s.size;
        let pts: Vec<(f64, f64)> = finite_points(s).collect();
        let anno = match s.kind {
            SeriesKind::Line => chart.draw_series(LineSeries::new(pts, color.stroke_width(size))).map_err(err)?,
            SeriesKind::Points => {
                chart.draw_series(pts.into_iter().map(|p| Circle::new(p, size, color.filled()))).map_err(err)?
            }
            SeriesKind::Markers => {
                chart.draw_series(pts.into_iter().map(|p| Cross::new(p, size, color.stroke_width(2)))).map_err(err)?
            }
        };
        if !s.label.is_empty() {
            any_label = true;
            anno.label(s.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(size.max(2))));
        }
    }
    if any_label {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// A top view: each track is a list of (North, East) points (m), drawn with East to the right and
/// North up at equal scale; `landmarks` are (label, (North, East)) crosses.
pub fn trajectory_ne(
    title: &str,
    tracks: Vec<(String, Vec<(f64, f64)>)>,
    landmarks: Vec<(String, (f64, f64))>,
) -> Panel {
    let mut panel = Panel::new(title, "East (m)", "North (m)").equal_aspect();
    for (label, pts) in tracks {
        panel = panel.with(Series::line(label, pts.into_iter().map(|(n, e)| (e, n)).collect()));
    }
    for (i, (label, (n, e))) in landmarks.into_iter().enumerate() {
        let c = PALETTE[(PALETTE.len() - 2 + i) % PALETTE.len()];
        panel = panel.with(Series::markers(label, vec![(e, n)]).color(c));
    }
    panel
}

/// A time-series panel: each entry is (label, values) sampled at `t_s`.
pub fn time_series(title: &str, y_label: &str, t_s: &[f64], series: Vec<(String, Vec<f64>)>) -> Panel {
    let mut panel = Panel::new(title, "t (s)", y_label);
    for (label, ys) in series {
        panel = panel.with(Series::line(label, t_s.iter().copied().zip(ys).collect()));
    }
    panel
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn equal_aspect_widens_the_tight_axis() {
        let p = Panel::new("t", "x", "y").equal_aspect().with(Series::line("a", vec![(0.0, 0.0), (10.0, 1.0)]));
        let ((x0, x1), (y0, y1)) = panel_ranges(&p, 400.0, 400.0);
        assert!(((x1 - x0) - (y1 - y0)).abs() < 1e-9);
        assert!(x0 <= 0.0 && x1 >= 10.0);
    }

    #[test]
    fn svg_has_labels_and_legend_and_is_deterministic() {
        let fig = Figure::new(vec![
            time_series("alt", "height (m)", &[0.0, 1.0, 2.0], vec![("true".into(), vec![0.0, 1.0, f64::NAN])]),
            trajectory_ne("top", vec![("path".into(), vec![(0.0, 0.0), (3.0, 4.0)])], vec![("pad".into(), (0.0, 0.0))]),
        ]);
        let a = fig.to_svg().expect("svg");
        assert!(a.contains("height (m)") && a.contains("North (m)") && a.contains("pad") && a.contains("true"));
        assert_eq!(a, fig.to_svg().expect("svg"));
    }

    #[test]
    fn empty_panel_draws() {
        let svg = Figure::new(vec![Panel::new("empty", "x", "y")]).to_svg().expect("svg");
        assert!(svg.contains("empty"));
        assert!(Figure::new(vec![]).to_svg().is_err());
    }
}
