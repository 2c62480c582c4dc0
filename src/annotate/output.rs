//! MCAP adapter of `annotate`: reads `/co/acceleration` (fusing the IMUs first when asked),
//! runs the model over sliding windows and writes a copy of the recording with
//! `/sea_state/estimate` (one per window), `/sea_state/estimate_smoothed` (over the horizon)
//! and a `model.json` attachment (the model's card).

use std::path::{Path, PathBuf};

use super::domain::{features, Flag};
use super::onnx::OnnxModel;
use super::{interval_90, resample, smooth, window_starts, AnnotateError, Estimate, CHANNELS};
use crate::fuse::output::{fuse_file, FuseFileError, FuseFileOptions};
use crate::messages::{BodyAcceleration, ModelId, SeaState, SeaStateEstimate, Time};
use crate::recording::{copy_recording_with, Recording, RecordingError, RecordingWriter, WriterOptions};

pub const ESTIMATE: &str = "/sea_state/estimate";
pub const SMOOTHED: &str = "/sea_state/estimate_smoothed";
const CO: &str = "/co/acceleration";

#[derive(Debug, thiserror::Error)]
pub enum AnnotateFileError {
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error(transparent)]
    Fuse(#[from] FuseFileError),
    #[error("{path}: {source}")]
    Annotate {
        path: PathBuf,
        #[source]
        source: AnnotateError,
    },
    /// A failure of a recording with damaged chunks, which may be why.
    #[error("{source} (the input is damaged: {damage})")]
    Damaged {
        source: Box<AnnotateFileError>,
        damage: String,
    },
}

impl AnnotateFileError {
    /// `self`, naming the damaged chunks of `rec` when it has any.
    fn with_damage(self, rec: &Recording) -> Self {
        match rec.damage_note() {
            Some(damage) => Self::Damaged {
                source: Box::new(self),
                damage,
            },
            None => self,
        }
    }
}

/// Options of [`annotate_file`].
#[derive(Debug, Clone)]
pub struct AnnotateOptions {
    /// Window stride [s].
    pub stride_s: f64,
    /// Smoothing horizon [s].
    pub horizon_s: f64,
    /// Windows per inference call.
    pub batch: usize,
    /// Fuse the IMUs first when the recording has no `/co/acceleration`.
    pub fuse: bool,
    pub writer: WriterOptions,
}

impl Default for AnnotateOptions {
    fn default() -> Self {
        Self {
            stride_s: 10.0,
            horizon_s: 1200.0,
            batch: 64,
            fuse: false,
            writer: WriterOptions::stage("annotate"),
        }
    }
}

/// What annotating one file gave.
#[derive(Debug, Clone)]
pub struct AnnotateSummary {
    pub output: PathBuf,
    pub estimates: Vec<Estimate>,
    pub smoothed: Vec<Estimate>,
    /// The recording's label, if it has one (for printing truth against estimate).
    pub truth: Option<SeaState>,
    /// Whether the model describes its domain (else no window is flagged, for want of one).
    pub has_domain: bool,
    /// What a person should know about the input (a truncated recording read up to its cut).
    pub warnings: Vec<String>,
}

impl AnnotateSummary {
    /// Windows outside the model's domain.
    pub fn flagged(&self) -> usize {
        self.estimates.iter().filter(|e| !e.in_domain()).count()
    }

    /// How many windows carry each flag, most frequent first.
    pub fn flag_counts(&self) -> Vec<(Flag, usize)> {
        let mut counts = std::collections::BTreeMap::new();
        for f in self.estimates.iter().flat_map(|e| &e.flags) {
            *counts.entry(*f).or_insert(0usize) += 1;
        }
        let mut v: Vec<(Flag, usize)> = counts.into_iter().collect();
        v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        v
    }
}

/// Whether fusion flagged an IMU of the recording as failed or mis-mounted (its `fusion.json`).
fn has_flagged_imu(rec: &Recording) -> bool {
    let Ok(Some(report)) = rec.attachment_json("fusion.json") else {
        return false;
    };
    report["imus"]
        .as_array()
        .is_some_and(|imus| imus.iter().any(|i| i["flagged"].as_bool() == Some(true)))
}

/// The model's channels from `/co/acceleration`: times and [channel][sample].
fn read_channels(
    rec: &Recording,
    channels: &[usize],
) -> Result<(Vec<i64>, Vec<Vec<f64>>), AnnotateFileError> {
    let msgs = rec.read_typed::<BodyAcceleration>(CO, (None, None))?;
    let mut t = Vec::with_capacity(msgs.len());
    let mut x = vec![Vec::with_capacity(msgs.len()); channels.len()];
    for m in &msgs {
        let a = &m.message;
        let all = [
            a.linear.x,
            a.linear.y,
            a.linear.z,
            a.angular.x,
            a.angular.y,
            a.angular.z,
        ];
        for (c, &i) in channels.iter().enumerate() {
            if !all[i].is_finite() {
                return Err(AnnotateFileError::Annotate {
                    path: rec.path().to_path_buf(),
                    source: AnnotateError::Input(format!(
                        "{CO}: {} is not a finite number at {:.3} s: nothing written",
                        CHANNELS[i],
                        m.message.timestamp.seconds()
                    )),
                });
            }
            x[c].push(all[i]);
        }
        t.push(a.timestamp.nanos() as i64);
    }
    Ok((t, x))
}

/// Annotates `input` into `output` with `model`.
pub fn annotate_file(
    input: &Path,
    output: &Path,
    model: &mut OnnxModel,
    opts: &AnnotateOptions,
) -> Result<AnnotateSummary, AnnotateFileError> {
    let fail = |source: AnnotateError| AnnotateFileError::Annotate {
        path: input.to_path_buf(),
        source,
    };
    let rec = Recording::open(input)?;
    if !rec.has_topic(CO) {
        if !opts.fuse {
            return Err(fail(AnnotateError::NotFused(CO.to_string())).with_damage(&rec));
        }
        // Fuse into a scratch file beside the output, then annotate that.
        let tmp = output.with_file_name(format!(
            ".{}.{}.fused.tmp",
            output
                .file_name()
                .map_or_else(|| "annotate".into(), |n| n.to_string_lossy().into_owned()),
            std::process::id()
        ));
        let scratch = crate::output::Scratch::new(tmp.clone()).map_err(RecordingError::from)?;
        let fopts = FuseFileOptions {
            writer: WriterOptions {
                force: true,
                sync: false,
                ..WriterOptions::stage("fuse")
            },
            ..Default::default()
        };
        let r = fuse_file(input, &tmp, &fopts).map(|fused| {
            annotate_fused(&tmp, input, output, model, opts).map(|mut s| {
                // What fusion says about the input (a cut, damaged chunks) is about this file.
                s.warnings.extend(
                    fused
                        .report
                        .warnings
                        .iter()
                        .map(|w| format!("{}: fusion: {w}", input.display())),
                );
                s
            })
        });
        drop(scratch);
        return r?;
    }
    annotate_fused(input, input, output, model, opts)
}

/// A warning when the recording was simulated with another vessel than the model was trained
/// for (both name their vessel file's SHA-256): its estimates are of a vessel it never saw.
fn other_vessel(rec: &Recording, card: &super::ModelCard) -> Option<String> {
    let want = card.vessel_sha256.as_deref()?;
    let got = crate::simulate::output::recorded_vessel(rec).ok()??;
    let sha = got.sha256.as_deref()?;
    (sha != want).then(|| {
        format!(
            "simulated with vessel '{}' (vessel file {}…), but the model was trained for '{}' ({}…): train or fine-tune a model for this vessel (docs/vessels.md)",
            got.name,
            &sha[..sha.len().min(12)],
            card.vessel.as_deref().unwrap_or("?"),
            &want[..want.len().min(12)]
        )
    })
}

fn annotate_fused(
    path: &Path,
    shown: &Path,
    output: &Path,
    model: &mut OnnxModel,
    opts: &AnnotateOptions,
) -> Result<AnnotateSummary, AnnotateFileError> {
    let rec = Recording::open(path)?;
    annotate_recording(&rec, shown, output, model, opts).map_err(|e| e.with_damage(&rec))
}

fn annotate_recording(
    rec: &Recording,
    shown: &Path,
    output: &Path,
    model: &mut OnnxModel,
    opts: &AnnotateOptions,
) -> Result<AnnotateSummary, AnnotateFileError> {
    let fail = |source: AnnotateError| AnnotateFileError::Annotate {
        path: shown.to_path_buf(),
        source,
    };
    let card = model.card.clone();
    let (t, x) = read_channels(rec, &card.channels).map_err(|e| match e {
        AnnotateFileError::Annotate { source, .. } => fail(source),
        other => other,
    })?;
    let segments = resample(&t, &x, card.sample_rate_hz).map_err(fail)?;
    let n = card.window_samples;
    let stride = ((opts.stride_s * card.sample_rate_hz).round() as usize).max(1);
    let mut windows: Vec<(usize, usize)> = Vec::new();
    for (s, seg) in segments.iter().enumerate() {
        windows.extend(window_starts(seg.len(), n, stride).into_iter().map(|k| (s, k)));
    }
    if windows.is_empty() {
        let longest = segments.iter().map(|s| s.len()).max().unwrap_or(0) as f64 / card.sample_rate_hz;
        return Err(fail(AnnotateError::Input(format!(
            "{CO} spans {longest:.1} s without a gap, shorter than the model's {} s window: nothing written",
            card.window_s
        ))));
    }
    let sensor_fault = has_flagged_imu(rec);
    let mut estimates = Vec::with_capacity(windows.len());
    for chunk in windows.chunks(opts.batch.max(1)) {
        let mut batch = Vec::with_capacity(chunk.len() * card.channels.len() * n);
        for &(s, k) in chunk {
            for c in &segments[s].x {
                batch.extend(c[k..k + n].iter().map(|v| *v as f32));
            }
        }
        let raw = model.infer(batch, chunk.len()).map_err(fail)?;
        for (o, &(s, k)) in raw.iter().zip(chunk) {
            let seg = &segments[s];
            let mut e = Estimate::from_raw(o, seg.time(k), seg.time(k + n - 1));
            if let Some(d) = &card.domain {
                let x: Vec<&[f64]> = seg.x.iter().map(|c| &c[k..k + n]).collect();
                e.flags = d.check(&features(&x, card.sample_rate_hz, d.band_hz), e.hs, e.tp);
                if sensor_fault {
                    e.flags.push(Flag::SensorFault);
                }
            }
            estimates.push(e);
        }
    }
    let persistent = card
        .uncertainty
        .as_ref()
        .map(|u| [u.hs_persistent_share, u.tp_persistent_share]);
    let smoothed = smooth(&estimates, opts.horizon_s, persistent);
    let truth = if rec.has_topic("/sea_state/truth") {
        rec.read_typed::<SeaState>("/sea_state/truth", (None, None))?
            .into_iter()
            .next()
            .map(|s| s.message)
    } else {
        None
    };
    let mut w = RecordingWriter::create(output, &opts.writer)?;
    let est_ch = w.channel::<SeaStateEstimate>(ESTIMATE)?;
    let smooth_ch = w.channel::<SeaStateEstimate>(SMOOTHED)?;
    let id = ModelId {
        name: card.name.clone(),
        sha256: card.sha256.clone(),
    };
    let message = |e: &Estimate| SeaStateEstimate {
        timestamp: Time::from_nanos(e.window_end_ns.max(0) as u64),
        window_start: Time::from_nanos(e.window_start_ns.max(0) as u64),
        window_end: Time::from_nanos(e.window_end_ns.max(0) as u64),
        hs: e.hs,
        tp: e.tp,
        sector: e.sector,
        sector_probabilities: e.probabilities,
        direction_deg: e.direction_deg,
        horizon_s: e.horizon_s,
        hs_log_std: e.hs_log_std,
        hs_interval_90: e.hs_log_std.map(|s| interval_90(e.hs, s)),
        tp_log_std: e.tp_log_std,
        tp_interval_90: e.tp_log_std.map(|s| interval_90(e.tp, s)),
        in_domain: card.domain.is_some().then(|| e.in_domain()),
        flags: e.flags.iter().map(|f| f.code().to_string()).collect(),
        model: id.clone(),
    };
    w.attach_json("model.json", 0, &card)?;
    let mut next = 0usize;
    copy_recording_with(rec, &mut w, &[ESTIMATE, SMOOTHED], |w, m| {
        let until = m.map_or(i64::MAX, |m| m.log_time as i64);
        while next < estimates.len() && estimates[next].window_end_ns <= until {
            let t = estimates[next].window_end_ns.max(0) as u64;
            w.write(est_ch, t, &message(&estimates[next]))?;
            w.write(smooth_ch, t, &message(&smoothed[next]))?;
            next += 1;
        }
        Ok(())
    })?;
    let out = w.finish()?;
    Ok(AnnotateSummary {
        output: out,
        estimates,
        smoothed,
        truth,
        has_domain: card.domain.is_some(),
        warnings: rec
            .recovery_warning()
            .into_iter()
            .chain(other_vessel(rec, &card).map(|w| format!("{}: {w}", shown.display())))
            .collect(),
    })
}
