//! Scoring a model on a dataset's split (`evaluate --dataset`): the windows exactly as the
//! training recipe saw them, so the figures are the ones a trained model is judged by.

use std::path::Path;
use std::time::Instant;

use super::Pair;
use crate::annotate::onnx::OnnxModel;
use crate::annotate::{AnnotateError, Estimate};
use crate::dataset::table::read_split;
use crate::dataset::DatasetError;

/// Why a model could not be scored on a dataset's split.
#[derive(Debug, thiserror::Error)]
pub enum DatasetEvalError {
    /// The table's split cannot be read.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The model fails to run on a batch of windows.
    #[error(transparent)]
    Model(#[from] AnnotateError),
    /// The table's sample rate is not the model's, the split has no labelled window, or a
    /// window holds a non-finite sample.
    #[error("{path}: {problem}")]
    Mismatch {
        /// The table's path.
        path: String,
        /// What is wrong, naming the window where one is.
        problem: String,
    },
}

/// The pairs of a split and how long inference took.
#[derive(Debug, Clone)]
pub struct DatasetScore {
    /// One pair per labelled window of the split, in the table's order.
    pub pairs: Vec<Pair>,
    /// Seconds spent in the model alone (batches through ONNX Runtime), not reading the table.
    pub inference_s: f64,
}

/// Runs `model` on every labelled window of `split` in batches of `batch`; the table's rate and
/// window length must be the model's.
pub fn dataset_pairs(
    path: &Path,
    split: &str,
    model: &mut OnnxModel,
    batch: usize,
) -> Result<DatasetScore, DatasetEvalError> {
    let card = model.card.clone();
    let channels = card.channel_names();
    let w = read_split(path, split, &channels, card.window_samples)?;
    let mismatch = |problem: String| DatasetEvalError::Mismatch {
        path: path.display().to_string(),
        problem,
    };
    if let Some(rate) = w.metadata.as_ref().and_then(|m| m["sample_rate_hz"].as_f64()) {
        if (rate - card.sample_rate_hz).abs() > 1e-9 * rate {
            return Err(mismatch(format!(
                "sample_rate_hz {rate} in its metadata; the model {} wants {} Hz",
                card.name, card.sample_rate_hz
            )));
        }
    }
    if w.is_empty() {
        return Err(mismatch(format!("no labelled {split} window")));
    }
    let per = channels.len() * card.window_samples;
    if w.signals.iter().any(|v| !v.is_finite()) {
        let r = w.signals.iter().position(|v| !v.is_finite()).expect("found") / per;
        return Err(mismatch(format!(
            "window {} has a non-finite sample",
            w.window_ids[r]
        )));
    }
    let started = Instant::now();
    let mut pairs = Vec::with_capacity(w.len());
    for (chunk, labels) in w.signals.chunks(batch * per).zip(w.labels.chunks(batch)) {
        let out = model.infer(chunk.to_vec(), labels.len())?;
        for (o, l) in out.iter().zip(labels) {
            let e = Estimate::from_raw(o, 0, 0);
            pairs.push(Pair {
                hs_true: l.hs_m,
                tp_true: l.tp_s,
                sector_true: l.sector,
                direction_true: l.direction_deg,
                sea_state: l.sea_state,
                hs: e.hs,
                tp: e.tp,
                sector: e.sector,
                hs_log_std: e.hs_log_std,
                tp_log_std: e.tp_log_std,
                confidence: Some(e.probabilities[usize::from(e.sector) - 1]),
                in_domain: None,
            });
        }
    }
    Ok(DatasetScore {
        pairs,
        inference_s: started.elapsed().as_secs_f64(),
    })
}
