//! Results as pictures and tables: plots (PNG and SVG with an embedded font), the
//! self-contained HTML report, and the report of a scored folder.

pub mod html;
pub mod plot;
pub mod validation;

pub use html::{Figure, Report, Section, Table};
pub use plot::{Labels, Mark, Panel, PlotError, Series, box_plot, xy_panels, xy_plot};
pub use validation::{ReportError, render_comparison, render_validation};
