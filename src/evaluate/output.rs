//! Gathering (estimate, label) pairs from annotated recordings, and writing the report.

use std::path::Path;

use super::Pair;
use crate::messages::{SeaState, SeaStateEstimate};
use crate::recording::{Recording, RecordingError};

/// What was left out of an evaluation, and why.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Skipped {
    pub no_label: usize,
    pub label_changes_in_window: usize,
}

/// The pairs of one annotated recording: each estimate (per window, or smoothed) with the label
/// whose validity covers its window.
pub fn recording_pairs(
    path: &Path,
    smoothed: bool,
    skipped: &mut Skipped,
) -> Result<Vec<Pair>, RecordingError> {
    let rec = Recording::open(path)?;
    let topic = if smoothed {
        crate::annotate::output::SMOOTHED
    } else {
        crate::annotate::output::ESTIMATE
    };
    let estimates = rec.read_typed::<SeaStateEstimate>(topic, (None, None))?;
    let labels: Vec<SeaState> = if rec.has_topic("/sea_state/truth") {
        rec.read_typed::<SeaState>("/sea_state/truth", (None, None))?
            .into_iter()
            .map(|s| s.message)
            .collect()
    } else {
        Vec::new()
    };
    let mut out = Vec::new();
    for e in estimates {
        let e = e.message;
        let (from, to) = (e.window_start.nanos(), e.window_end.nanos());
        let covering = labels
            .iter()
            .find(|l| l.valid_from.nanos() <= from && to <= l.valid_to.nanos());
        match covering {
            Some(l) => out.push(Pair {
                hs_true: l.hs,
                tp_true: l.tp,
                sector_true: l.sector,
                direction_true: l.direction_deg,
                sea_state: l.sea_state,
                hs: e.hs,
                tp: e.tp,
                sector: e.sector,
            }),
            None if labels
                .iter()
                .any(|l| l.valid_from.nanos() <= to && from <= l.valid_to.nanos()) =>
            {
                skipped.label_changes_in_window += 1
            }
            None => skipped.no_label += 1,
        }
    }
    Ok(out)
}
