//! Results as pictures and tables: plots (PNG and SVG with an embedded font) and the
//! self-contained HTML report.

pub mod html;
pub mod plot;

pub use html::{Figure, Report, Section, Table};
pub use plot::{Labels, Mark, PlotError, Series, box_plot, xy_plot};
