//! Plots as PNG and SVG, drawn with plotters and an embedded DejaVu Sans (no system font or
//! library needed at build or run time).

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::validate::BoxStats;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold, FontStyle::Italic] {
            plotters::style::register_font("sans-serif", style, FONT)
                .unwrap_or_else(|_| panic!("the embedded DejaVu Sans is a valid font"));
        }
    });
}

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing failed.
    #[error("{path}: drawing failed: {message}")]
    Draw {
        /// The output file.
        path: String,
        /// The backend's message.
        message: String,
    },
    /// Saving the PNG failed.
    #[error("{path}: {message}")]
    Save {
        /// The output file.
        path: String,
        /// The encoder's message.
        message: String,
    },
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A polyline (NaN samples break the line).
    Line,
    /// Circles at the samples.
    Points,
}

/// One labelled series of a line or scatter plot.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (NaN = missing).
    pub y: Vec<f64>,
    /// Line or points.
    pub mark: Mark,
}

/// Axis titles and the plot's title.
#[derive(Debug, Clone, Default)]
pub struct Labels {
    /// Title above the plot.
    pub title: String,
    /// X axis title (with unit).
    pub x: String,
    /// Y axis title (with unit).
    pub y: String,
}

/// The palette (colour-blind safe, Okabe-Ito).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(240, 228, 66),
];

const SIZE: (u32, u32) = (1200, 700);

/// Height of one legend row, pixels.
const LEGEND_ROW_PX: f64 = 24.0;

/// The most series whose legend is drawn inside the plot.
const LEGEND_INSIDE_MAX: usize = 2;

/// Width of the legend strip beside a plot of more than [`LEGEND_INSIDE_MAX`] series, pixels.
const LEGEND_STRIP_PX: u32 = 280;

/// M4 aggregation (Jugel et al., "M4: a visualization-oriented time series data aggregation",
/// PVLDB 7(10), 2014) of a line whose abscissae never decrease: of the points that fall in
/// each pixel column (`column(x)`, the chart's own mapping), it keeps the first, the last, the
/// lowest and the highest, in their order. A line through them spans the same rows in every
/// column as one through every point, so a figure of a 10-minute series costs what one of a
/// minute does (the SVG keeps at most four points per column). A line whose abscissae go back
/// (a trajectory) is returned as it is.
pub fn m4(points: &[(f64, f64)], column: impl Fn(f64) -> i64) -> Vec<(f64, f64)> {
    if !points.windows(2).all(|w| w[1].0 >= w[0].0) {
        return points.to_vec();
    }
    let mut out = Vec::new();
    let mut start = 0;
    while start < points.len() {
        let c = column(points[start].0);
        let mut end = start + 1;
        while end < points.len() && column(points[end].0) == c {
            end += 1;
        }
        let run = &points[start..end];
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in run.iter().enumerate() {
            if p.1 < run[lo].1 {
                lo = i;
            }
            if p.1 > run[hi].1 {
                hi = i;
            }
        }
        let mut keep = [0, lo, hi, run.len() - 1];
        keep.sort_unstable();
        for (k, &i) in keep.iter().enumerate() {
            if k == 0 || i != keep[k - 1] {
                out.push(run[i]);
            }
        }
        start = end;
    }
    out
}

fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Something that draws itself on any plotters backend.
trait Figure {
    fn on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Renders a figure to `stem.png` and `stem.svg`.
fn render_both(stem: &Path, figure: &impl Figure) -> Result<(), PlotError> {
    render_sized(stem, figure, SIZE)
}

/// Renders a figure of `size` pixels to `stem.png` and `stem.svg`.
fn render_sized(stem: &Path, figure: &impl Figure, size: (u32, u32)) -> Result<(), PlotError> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&png, e))?;
        figure.on(&root).map_err(|e| draw_err(&png, e))?;
        root.present().map_err(|e| draw_err(&png, e))?;
    }
    image::RgbImage::from_raw(size.0, size.1, buf)
        .expect("buffer size")
        .save(&png)
        .map_err(|e| PlotError::Save {
            path: png.display().to_string(),
            message: e.to_string(),
        })?;
    let root = SVGBackend::new(&svg, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(&svg, e))?;
    figure.on(&root).map_err(|e| draw_err(&svg, e))?;
    root.present().map_err(|e| draw_err(&svg, e))?;
    Ok(())
}

/// Draws one line / scatter chart of `series` on `area`, with the x range `xr`.
fn draw_xy<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    labels: &Labels,
    series: &[Series],
    xr: (f64, f64),
    title_size: u32,
) -> Result<(), String> {
    const MARGIN: u32 = 20;
    const X_LABELS: u32 = 50;
    let mut yr = range_of(series.iter().flat_map(|s| s.y.iter().copied()));
    let (width, height) = area.dim_in_pixel();
    let plot_px =
        f64::from(height) - f64::from(2 * MARGIN + X_LABELS) - 1.5 * f64::from(title_size);
    let legend_px = LEGEND_ROW_PX * series.len() as f64 + 16.0;
    // A legend of three or more series goes into a strip on the right, where it hides nothing
    // (a count, not a size, so that the panels of one figure, each with three or more, keep
    // their axes aligned); a shorter one sits in the upper right, with headroom so that no
    // point hides behind it.
    let outside = series.len() > LEGEND_INSIDE_MAX && width > 3 * LEGEND_STRIP_PX;
    let (area, strip) = if outside {
        let (a, b) = area.split_horizontally(width - LEGEND_STRIP_PX);
        (a, Some(b))
    } else {
        (area.clone(), None)
    };
    if !outside {
        let keep = (1.0 - legend_px / plot_px.max(1.0)).clamp(0.4, 1.0);
        yr.1 = yr.0 + (yr.1 - yr.0) / keep;
    }
    let area = &area;
    // An axis of whole numbers only (scene indices, counts): ticks at the whole numbers.
    let xs = || {
        series
            .iter()
            .flat_map(|s| s.x.iter().copied())
            .filter(|x| x.is_finite())
    };
    let whole = xs().next().is_some() && xs().all(|x| x.fract() == 0.0) && xr.1 - xr.0 <= 40.0;
    let mut chart = ChartBuilder::on(area)
        .caption(&labels.title, ("sans-serif", title_size))
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(90)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(|e| e.to_string())?;
    let whole_ticks = |x: &f64| {
        if (x - x.round()).abs() < 1e-6 {
            format!("{:.0}", x.round())
        } else {
            String::new()
        }
    };
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(&labels.x)
        .y_desc(&labels.y)
        .label_style(("sans-serif", 18));
    if whole {
        mesh.x_labels((xr.1 - xr.0).ceil() as usize + 1)
            .x_label_formatter(&whole_ticks);
    }
    mesh.draw().map_err(|e| e.to_string())?;
    for (i, s) in series.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = s.x.iter().copied().zip(s.y.iter().copied()).collect();
        match s.mark {
            Mark::Line => {
                // Break the line at missing samples.
                let mut first = true;
                // Lines of more than four points per pixel column are drawn through their M4
                // points (a short test's figure is drawn as it always was).
                let coord = chart.as_coord_spec().clone();
                let columns = chart.plotting_area().dim_in_pixel().0 as usize;
                for run in pts.split(|p| !p.0.is_finite() || !p.1.is_finite()) {
                    if run.len() < 2 {
                        continue;
                    }
                    let run = if run.len() > 4 * columns {
                        m4(run, |x| i64::from(coord.translate(&(x, yr.0)).0))
                    } else {
                        run.to_vec()
                    };
                    let a = chart
                        .draw_series(LineSeries::new(run, colour.stroke_width(2)))
                        .map_err(|e| e.to_string())?;
                    if first {
                        a.label(&s.label).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                        });
                        first = false;
                    }
                }
            }
            Mark::Points => {
                chart
                    .draw_series(
                        pts.iter()
                            .filter(|p| p.0.is_finite() && p.1.is_finite())
                            .map(|p| Circle::new(*p, 4, colour.filled())),
                    )
                    .map_err(|e| e.to_string())?
                    .label(&s.label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
            }
        }
    }
    match strip {
        Some(strip) => {
            // The series in order, level with the top of the plot.
            let top = (MARGIN as f64 + 1.5 * f64::from(title_size)) as i32;
            let draw =
                |e: Result<(), DrawingAreaErrorKind<DB::ErrorType>>| e.map_err(|e| e.to_string());
            for (i, s) in series.iter().enumerate() {
                let colour = PALETTE[i % PALETTE.len()];
                let y = top + (LEGEND_ROW_PX as i32) * i as i32 + 12;
                match s.mark {
                    Mark::Line => draw(strip.draw(&PathElement::new(
                        vec![(8, y), (32, y)],
                        colour.stroke_width(2),
                    )))?,
                    Mark::Points => draw(strip.draw(&Circle::new((20, y), 4, colour.filled())))?,
                }
                draw(strip.draw(&Text::new(
                    s.label.clone(),
                    (40, y - 9),
                    ("sans-serif", 18).into_font().color(&BLACK),
                )))?;
            }
        }
        None => chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 18))
            .draw()
            .map_err(|e| e.to_string())?,
    }
    Ok(())
}

/// A line / scatter plot of several series, written as `stem.png` and `stem.svg`.
pub fn xy_plot(stem: &Path, labels: &Labels, series: &[Series]) -> Result<(), PlotError> {
    let xr = range_of(series.iter().flat_map(|s| s.x.iter().copied()));
    struct Draw<'a> {
        labels: &'a Labels,
        series: &'a [Series],
        xr: (f64, f64),
    }
    impl Figure for Draw<'_> {
        fn on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
            draw_xy(root, self.labels, self.series, self.xr, 28)
        }
    }
    render_both(stem, &Draw { labels, series, xr })
}

/// One panel of [`xy_panels`].
#[derive(Debug, Clone)]
pub struct Panel {
    /// Panel title and axis titles.
    pub labels: Labels,
    /// Its series.
    pub series: Vec<Series>,
}

/// Panels stacked vertically under one title, each with its own ranges (each 420 px high),
/// written as `stem.png` and `stem.svg`.
pub fn xy_panels(stem: &Path, title: &str, panels: &[Panel]) -> Result<(), PlotError> {
    struct Draw<'a> {
        title: &'a str,
        panels: &'a [Panel],
    }
    impl Figure for Draw<'_> {
        fn on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
            let root = root
                .titled(self.title, ("sans-serif", 28))
                .map_err(|e| e.to_string())?;
            let areas = root.split_evenly((self.panels.len().max(1), 1));
            for (p, a) in self.panels.iter().zip(&areas) {
                let xr = range_of(p.series.iter().flat_map(|s| s.x.iter().copied()));
                draw_xy(a, &p.labels, &p.series, xr, 22)?;
            }
            Ok(())
        }
    }
    let size = (SIZE.0, 60 + 420 * panels.len().max(1) as u32);
    render_sized(stem, &Draw { title, panels }, size)
}

/// A box-and-whisker plot, one box per named group, written as `stem.png` and `stem.svg`.
pub fn box_plot(
    stem: &Path,
    labels: &Labels,
    groups: &[(String, BoxStats)],
) -> Result<(), PlotError> {
    let (y0, y1) = range_of(
        groups
            .iter()
            .flat_map(|(_, b)| [b.whisker_low, b.whisker_high].into_iter()),
    );
    let n = groups.len().max(1);
    struct Draw<'a> {
        labels: &'a Labels,
        groups: &'a [(String, BoxStats)],
        yr: (f64, f64),
        n: usize,
    }
    impl Figure for Draw<'_> {
        fn on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
            let names: Vec<String> = self.groups.iter().map(|g| g.0.clone()).collect();
            let mut chart = ChartBuilder::on(root)
                .caption(&self.labels.title, ("sans-serif", 28))
                .margin(20)
                .x_label_area_size(60)
                .y_label_area_size(80)
                .build_cartesian_2d(-0.5..self.n as f64 - 0.5, self.yr.0..self.yr.1)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(self.n)
                .x_label_formatter(&|x| {
                    let i = x.round();
                    if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                        names[i as usize].clone()
                    } else {
                        String::new()
                    }
                })
                .x_desc(&self.labels.x)
                .y_desc(&self.labels.y)
                .label_style(("sans-serif", 18))
                .draw()
                .map_err(|e| e.to_string())?;
            for (i, (_, b)) in self.groups.iter().enumerate() {
                let x = i as f64;
                let colour = PALETTE[i % PALETTE.len()];
                let w = 0.3;
                chart
                    .draw_series([
                        Rectangle::new([(x - w, b.q1), (x + w, b.q3)], colour.mix(0.35).filled()),
                        Rectangle::new([(x - w, b.q1), (x + w, b.q3)], colour.stroke_width(2)),
                    ])
                    .map_err(|e| e.to_string())?;
                chart
                    .draw_series([
                        PathElement::new(
                            vec![(x - w, b.median), (x + w, b.median)],
                            BLACK.stroke_width(3),
                        ),
                        PathElement::new(
                            vec![(x, b.q3), (x, b.whisker_high)],
                            colour.stroke_width(2),
                        ),
                        PathElement::new(
                            vec![(x, b.q1), (x, b.whisker_low)],
                            colour.stroke_width(2),
                        ),
                        PathElement::new(
                            vec![(x - w / 2.0, b.whisker_high), (x + w / 2.0, b.whisker_high)],
                            colour.stroke_width(2),
                        ),
                        PathElement::new(
                            vec![(x - w / 2.0, b.whisker_low), (x + w / 2.0, b.whisker_low)],
                            colour.stroke_width(2),
                        ),
                    ])
                    .map_err(|e| e.to_string())?;
                chart
                    .draw_series([Text::new(
                        format!("n={}", b.n),
                        (x - 0.1, self.yr.1 - 0.03 * (self.yr.1 - self.yr.0)),
                        ("sans-serif", 16).into_font().color(&BLACK),
                    )])
                    .map_err(|e| e.to_string())?;
            }
            Ok(())
        }
    }
    let d = Draw {
        labels,
        groups,
        yr: (y0.min(0.0), y1 + 0.1 * (y1 - y0.min(0.0))),
        n,
    };
    render_both(stem, &d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::validate::box_stats;

    #[test]
    fn m4_keeps_first_last_lowest_highest_of_each_column() {
        // Two columns over [0, 2): x in [0, 1) and [1, 2).
        let p = [
            (0.0, 5.0),
            (0.2, 1.0), // lowest of column 0
            (0.4, 9.0), // highest
            (0.6, 4.0),
            (0.8, 3.0), // last
            (1.0, 2.0), // first of column 1, also its lowest
            (1.3, 2.5),
            (1.5, 8.0), // highest
            (1.9, 6.0), // last
        ];
        let two = |x: f64| x.floor() as i64;
        assert_eq!(
            m4(&p, two),
            [
                (0.0, 5.0),
                (0.2, 1.0),
                (0.4, 9.0),
                (0.8, 3.0),
                (1.0, 2.0),
                (1.5, 8.0),
                (1.9, 6.0)
            ]
        );
        // One point per column, and lines that go back, are left alone.
        assert_eq!(m4(&p, |x| (x * 10.0).round() as i64), p);
        let back = [
            (0.0, 0.0),
            (1.0, 1.0),
            (0.5, 2.0),
            (1.5, 0.0),
            (0.2, 1.0),
            (1.8, 3.0),
        ];
        assert_eq!(m4(&back, |_| 0), back);
    }

    /// The rasterised line spans the same rows in every pixel column with M4's points as with
    /// all of them: a 40 000-point random walk (eleven minutes at 60 fps) drawn by plotters both
    /// ways on the same chart, as a 1-pixel line. (Plotters draws a wider line as one polygon
    /// per segment, and with thousands of sub-pixel segments those differ by a few rows either
    /// way from the M4 line's; the figures use 2 pixels.)
    #[test]
    fn an_m4_line_draws_the_pixels_of_the_whole_line() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let mut y = 0.0;
        let pts: Vec<(f64, f64)> = (0..40_000)
            .map(|i| {
                y += rng.random_range(-1.0..1.0);
                (i as f64 / 60.0, y)
            })
            .collect();
        let xr = (0.0, pts.last().unwrap().0);
        let yr = range_of(pts.iter().map(|p| p.1));
        let draw = |reduce: bool| -> (Vec<u8>, usize) {
            let (w, h) = (900u32, 400u32);
            let mut buf = vec![0u8; (w * h * 3) as usize];
            let kept;
            {
                let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                root.fill(&WHITE).unwrap();
                let mut chart = ChartBuilder::on(&root)
                    .margin(10)
                    .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                    .unwrap();
                let coord = chart.as_coord_spec().clone();
                let line = if reduce {
                    m4(&pts, |x| i64::from(coord.translate(&(x, yr.0)).0))
                } else {
                    pts.clone()
                };
                kept = line.len();
                chart
                    .draw_series(LineSeries::new(line, BLUE.stroke_width(1)))
                    .unwrap();
                root.present().unwrap();
            }
            (buf, kept)
        };
        let (all, n_all) = draw(false);
        let (reduced, n_reduced) = draw(true);
        assert_eq!(n_all, 40_000);
        assert!(n_reduced < 4 * 900, "{n_reduced} points kept");
        // Per pixel column, the rows the line covers (red below half: the line's own colour,
        // not its anti-aliased fringe).
        let extent = |buf: &[u8]| -> Vec<Option<(usize, usize)>> {
            (0..900)
                .map(|x| {
                    let dark: Vec<usize> =
                        (0..400).filter(|&y| buf[(y * 900 + x) * 3] < 128).collect();
                    Some((*dark.first()?, *dark.last()?))
                })
                .collect()
        };
        let (ea, er) = (extent(&all), extent(&reduced));
        let drawn = ea.iter().filter(|e| e.is_some()).count();
        assert!(drawn > 850, "{drawn} columns drawn");
        let off = ea.iter().zip(&er).filter(|(a, b)| a != b).count();
        assert_eq!(off, 0, "{off} of {drawn} columns span other rows");
    }

    #[test]
    fn plots_are_written_as_png_and_svg_with_text() {
        let dir = tempfile::tempdir().unwrap();
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.05).collect();
        let stem = dir.path().join("series");
        xy_plot(
            &stem,
            &Labels {
                title: "Roof displacement".into(),
                x: "time [s]".into(),
                y: "X [mm]".into(),
            },
            &[
                Series {
                    label: "truth".into(),
                    x: t.clone(),
                    y: t.iter().map(|v| v.sin()).collect(),
                    mark: Mark::Line,
                },
                Series {
                    label: "vision".into(),
                    x: t.clone(),
                    y: t.iter()
                        .map(|v| {
                            if *v > 3.0 && *v < 4.0 {
                                f64::NAN
                            } else {
                                v.sin() * 1.05
                            }
                        })
                        .collect(),
                    mark: Mark::Points,
                },
            ],
        )
        .unwrap();
        let png = image::open(stem.with_extension("png")).unwrap().to_rgb8();
        assert_eq!(png.dimensions(), SIZE);
        // Something other than white was drawn, in the series' colour.
        let blue = png.pixels().filter(|p| p.0 == [0, 114, 178]).count();
        assert!(blue > 500, "{blue} series pixels");
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert!(svg.contains("Roof displacement") && svg.contains("vision"));

        let stem = dir.path().join("box");
        let a = box_stats(&[1.0, 2.0, 3.0, 4.0, 10.0]).unwrap();
        let b = box_stats(&[2.0, 2.5, 3.5]).unwrap();
        box_plot(
            &stem,
            &Labels {
                title: "RMSE by pattern".into(),
                x: "pattern".into(),
                y: "RMSE [mm]".into(),
            },
            &[("Type 1".into(), a), ("Type 4".into(), b)],
        )
        .unwrap();
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert!(svg.contains("Type 4") && svg.contains("n=5"));
    }
}
