//! What a command writes for its readers: markdown as a [`Document`] of sections, and PNG
//! figures (`plots`). An experiment's `report.md` (`experiment`, with its transfer metrics
//! section, `transfer_metrics`), a sweep's (`sweep`) and the bench's tables and figure (`bench`)
//! are written here from their results, a function per section.

pub mod bench;
pub mod document;
pub mod experiment;
pub mod plots;
pub mod sweep;
pub mod transfer_metrics;

pub use document::{Align, Document, Figure, Table};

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
