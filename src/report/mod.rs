//! Results as pictures and tables: plots (PNG and SVG with an embedded font) and the HTML report.

pub mod plot;

pub use plot::{Labels, Mark, PlotError, Series, box_plot, xy_plot};
