//! What a study writes for its readers: `report.md` as a [`Document`] of sections, and the PNG
//! figures it shows (`plots`). An experiment's report (`experiment`, with its transfer metrics
//! section, `transfer_metrics`) and a sweep's (`sweep`) are written here from their results.

pub mod document;
pub mod experiment;
pub mod plots;
pub mod sweep;
pub mod transfer_metrics;

pub use document::{Document, Figure, Table};

/// The figures section, after everything else: each figure with its caption; nothing when
/// there is no figure.
fn figures_section(doc: &mut Document, figures: &[Figure]) {
    if figures.is_empty() {
        return;
    }
    doc.heading(2, "Figures");
    for figure in figures {
        doc.figure(figure);
    }
}
