//! The pieces of the offline `report.html`: turnable 3D views of grasps ([`view3d`], on
//! meshes from [`tessellate`]), SVG line plots ([`plot`]), a page builder ([`html`]), and
//! a run's tables and page put together from its folder ([`run_page`]).
//! Everything is plain text with inline CSS, SVG and script: the report opens from disk
//! in a browser without network.
pub mod html;
pub mod plot;
pub mod run_page;
pub mod tessellate;
pub mod view3d;

pub use html::Page;
pub use plot::{energy_history_plot, energy_history_series, line_plot, Series};
pub use run_page::write_report;
pub use view3d::{grasp_view3d, grasps_view3d, view3d, Frame, PointSet, Scene, ViewOptions};

/// `text` with the five XML/HTML special characters escaped, safe in element text and
/// in quoted attributes.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}
