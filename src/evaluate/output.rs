//! Gathering (estimate, label) pairs from annotated recordings, and writing the report.

use std::path::Path;

use super::Pair;
use crate::messages::{SeaState, SeaStateEstimate, WaveElevation};
use crate::recording::{Recording, RecordingError};

/// What was left out of an evaluation, and why.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Skipped {
    /// Estimates whose window no label overlaps.
    pub no_label: usize,
    /// Estimates whose window overlaps a label but lies in none whole (the label changes in it).
    pub label_changes_in_window: usize,
    /// Estimates spanning less than the asked minimum (a smoothed one before its horizon filled).
    pub shorter_than_min_span: usize,
}

/// The pairs of one annotated recording: each estimate (per window, or smoothed) with the label
/// whose validity covers its window; and, where the recording has `/truth/wave_elevation`, the
/// floor: Hs and Tp from the elevation over the same window with the same label.
/// With `min_span_s`, only estimates whose window (for a smoothed one: the windows it averages)
/// spans at least that long are scored.
pub fn recording_pairs(
    path: &Path,
    smoothed: bool,
    min_span_s: Option<f64>,
    skipped: &mut Skipped,
) -> Result<(Vec<Pair>, Vec<Pair>), RecordingError> {
    let rec = Recording::open(path)?;
    scored_pairs(&rec, smoothed, min_span_s, skipped).map_err(|e| rec.explain(e))
}

fn scored_pairs(
    rec: &Recording,
    smoothed: bool,
    min_span_s: Option<f64>,
    skipped: &mut Skipped,
) -> Result<(Vec<Pair>, Vec<Pair>), RecordingError> {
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
    let elevation: Vec<(u64, f64)> = if rec.has_topic(ELEVATION) {
        rec.read_typed::<WaveElevation>(ELEVATION, (None, None))?
            .into_iter()
            .map(|m| (m.message.timestamp.nanos(), m.message.elevation))
            .collect()
    } else {
        Vec::new()
    };
    let mut out = Vec::new();
    let mut floor = Vec::new();
    for e in estimates {
        let e = e.message;
        let (from, to) = (e.window_start.nanos(), e.window_end.nanos());
        if min_span_s.is_some_and(|m| ((to - from) as f64) < m * 1e9 - 1e6) {
            skipped.shorter_than_min_span += 1;
            continue;
        }
        let covering = labels
            .iter()
            .find(|l| l.valid_from.nanos() <= from && to <= l.valid_to.nanos());
        match covering {
            Some(l) => {
                let pair = Pair {
                    hs_true: l.hs,
                    tp_true: l.tp,
                    sector_true: l.sector,
                    direction_true: l.direction_deg,
                    sea_state: l.sea_state,
                    hs: e.hs,
                    tp: e.tp,
                    sector: e.sector,
                    hs_log_std: e.hs_log_std,
                    tp_log_std: e.tp_log_std,
                    confidence: e
                        .sector_probabilities
                        .get(usize::from(e.sector.clamp(1, 12)) - 1)
                        .copied(),
                    in_domain: e.in_domain,
                };
                if let Some((hs, tp)) = elevation_estimate(&elevation, from, to) {
                    floor.push(Pair {
                        hs,
                        tp,
                        sector: l.sector,
                        ..pair.clone().bare()
                    });
                }
                out.push(pair);
            }
            None if labels
                .iter()
                .any(|l| l.valid_from.nanos() <= to && from <= l.valid_to.nanos()) =>
            {
                skipped.label_changes_in_window += 1
            }
            None => skipped.no_label += 1,
        }
    }
    Ok((out, floor))
}

const ELEVATION: &str = "/truth/wave_elevation";

/// Hs and Tp of the elevation samples within [from, to].
fn elevation_estimate(z: &[(u64, f64)], from: u64, to: u64) -> Option<(f64, f64)> {
    let lo = z.partition_point(|s| s.0 < from);
    let hi = z.partition_point(|s| s.0 <= to);
    let w: Vec<f64> = z.get(lo..hi)?.iter().map(|s| s.1).collect();
    if w.len() < 16 {
        return None;
    }
    let rate = (w.len() - 1) as f64 / ((z[hi - 1].0 - z[lo].0) as f64 * 1e-9);
    // Model-scale waves: periods 0.33–3 s.
    super::floor::hs_tp_from_elevation(&w, rate, 0.33, 3.0)
}
