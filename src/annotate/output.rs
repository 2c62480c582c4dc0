//! MCAP adapter of `annotate`: reads `/co/acceleration` (fusing the IMUs first when asked),
//! runs the model over sliding windows and writes a copy of the recording with
//! `/sea_state/estimate` (one per window), `/sea_state/estimate_smoothed` (over the horizon)
//! and a `model.json` attachment (the model's card).

use std::path::{Path, PathBuf};

use super::domain::{features, Flag};
use super::onnx::OnnxModel;
use super::stream::{SampleClock, Window, WindowStream};
use super::{interval_90, smooth, AnnotateError, Estimate, CHANNELS};
use crate::fuse::output::{
    fuse_in_memory, FuseFileError, FuseFileOptions, FusedChannels, FusedRecording, FusionInBlocks,
    CO_ACCELERATION, CO_FUSION,
};
use crate::fuse::FuseReport;
use crate::messages::{BodyAcceleration, ModelId, SeaState, SeaStateEstimate, Time};
use crate::recording::{
    copy_recording_with, Recording, RecordingError, RecordingWriter, Selection, WriterOptions,
};

/// Topic of the estimates of single windows (`seastate.SeaStateEstimate`, at each window's end).
pub const ESTIMATE: &str = "/sea_state/estimate";
/// Topic of the estimates smoothed over the horizon, one per window.
pub const SMOOTHED: &str = "/sea_state/estimate_smoothed";
const CO: &str = "/co/acceleration";

/// Why annotating a file failed.
#[derive(Debug, thiserror::Error)]
pub enum AnnotateFileError {
    /// The input cannot be read, or the output cannot be written.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// Fusing the IMUs of a recording without `/co/acceleration` (with `fuse` set) failed.
    #[error(transparent)]
    Fuse(#[from] FuseFileError),
    /// The model, or the recording's acceleration, would not do.
    #[error("{path}: {source}")]
    Annotate {
        /// The input file.
        path: PathBuf,
        /// What went wrong.
        #[source]
        source: AnnotateError,
    },
    /// A failure of a recording with damaged chunks, which may be why.
    #[error("{source} (the input is damaged: {damage})")]
    Damaged {
        /// The failure.
        source: Box<AnnotateFileError>,
        /// The damaged chunks, as the reader describes them.
        damage: String,
    },
}

impl AnnotateFileError {
    /// Whether the output (or the fused copy made on the way) could not be written because the
    /// disk is full or the quota spent: every later recording of a batch would fail the same way.
    pub fn exhausts_storage(&self) -> bool {
        match self {
            Self::Recording(e) => e.exhausts_storage(),
            Self::Fuse(e) => e.exhausts_storage(),
            Self::Damaged { source, .. } => source.exhausts_storage(),
            Self::Annotate { .. } => false,
        }
    }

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

/// Default window stride \[s\]: a 40-s window every 10 s.
pub const DEFAULT_STRIDE_S: f64 = 10.0;
/// Default smoothing horizon \[s\]: a DP system takes the sea as stationary over 20 minutes.
pub const DEFAULT_HORIZON_S: f64 = 1200.0;
/// Default windows per inference call.
pub const DEFAULT_BATCH: usize = 64;

/// Options of [`annotate_file`].
#[derive(Debug, Clone)]
pub struct AnnotateOptions {
    /// Window stride \[s\], rounded to whole samples at the model's rate; default 10 s.
    pub stride_s: f64,
    /// Smoothing horizon \[s\] of `/sea_state/estimate_smoothed`; default 1200 s (20 minutes).
    pub horizon_s: f64,
    /// Windows per inference call (0 is taken as 1); default 64.
    pub batch: usize,
    /// Fuse the IMUs first (default fusion) when the recording has no `/co/acceleration`;
    /// default off (such a recording is an error).
    pub fuse: bool,
    /// With `fuse`: IMU samples up to which the record is fused in memory, a longer one in
    /// blocks over several passes; default [`crate::fuse::output::IN_MEMORY_SAMPLES`] (as
    /// [`FuseFileOptions::in_memory_samples`]).
    pub fuse_in_memory_samples: Option<u64>,
    /// How the output is written; default `WriterOptions::stage("annotate")`, which does not
    /// replace an existing file.
    pub writer: WriterOptions,
}

impl Default for AnnotateOptions {
    fn default() -> Self {
        Self {
            stride_s: DEFAULT_STRIDE_S,
            horizon_s: DEFAULT_HORIZON_S,
            batch: DEFAULT_BATCH,
            fuse: false,
            fuse_in_memory_samples: None,
            writer: WriterOptions::stage("annotate"),
        }
    }
}

/// What annotating one file gave.
#[derive(Debug, Clone)]
pub struct AnnotateSummary {
    /// The file written.
    pub output: PathBuf,
    /// The estimate of each window, in time order, with its flags.
    pub estimates: Vec<Estimate>,
    /// The smoothed estimate at each window's end, in the same order.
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

/// Where the model's channels come from: the recording's `/co/acceleration`, or its IMUs
/// fused in memory.
enum Source<'s, 'a> {
    Topic(&'s Recording),
    Fused(&'s mut Fused<'a>),
}

/// The fused samples `--fuse` reads: held in memory, or fused in blocks, pass after pass, for a
/// record too long to hold (its report known after the first pass).
pub(crate) enum Fused<'a> {
    Memory(FusedRecording),
    Blocks(Box<FusionInBlocks<'a>>, Option<FuseReport>),
}

impl Fused<'_> {
    /// What fusion did (for blocks, known after the first pass).
    fn report(&self) -> Option<&FuseReport> {
        match self {
            Fused::Memory(f) => Some(&f.series.report),
            Fused::Blocks(_, r) => r.as_ref(),
        }
    }
}

impl Source<'_, '_> {
    /// Calls `take` with each sample's time [ns] and the model's `channels` (indices into
    /// [`CHANNELS`]), in time order; a value that is not finite is an error naming it and the
    /// file `shown`.
    fn for_each(
        &mut self,
        channels: &[usize],
        shown: &Path,
        mut take: impl FnMut(i64, &[f64]) -> Result<(), AnnotateFileError>,
    ) -> Result<(), AnnotateFileError> {
        let mut x = vec![0.0; channels.len()];
        let mut pick = |t_ns: i64, all: [f64; 6]| {
            for (v, &i) in x.iter_mut().zip(channels) {
                if !all[i].is_finite() {
                    return Err(AnnotateFileError::Annotate {
                        path: shown.to_path_buf(),
                        source: AnnotateError::Input(format!(
                            "{CO}: {} is not a finite number at {:.3} s: nothing written",
                            CHANNELS[i],
                            Time::from_nanos(t_ns.max(0) as u64).seconds()
                        )),
                    });
                }
                *v = all[i];
            }
            take(t_ns, &x)
        };
        match self {
            Source::Topic(rec) => {
                rec.expect_schema::<BodyAcceleration>(CO)?;
                for (k, m) in rec.messages(&Selection::topics([CO]))?.enumerate() {
                    let a: BodyAcceleration = rec.decode(&m?, k as u64)?;
                    let (l, w) = (&a.linear, &a.angular);
                    pick(a.timestamp.nanos() as i64, [l.x, l.y, l.z, w.x, w.y, w.z])?;
                }
            }
            Source::Fused(Fused::Memory(f)) => {
                let s = &f.series;
                for k in 0..s.t_ns.len() {
                    let (l, w) = (&s.a[k], &s.alpha[k]);
                    pick(s.t_ns[k], [l.x, l.y, l.z, w.x, w.y, w.z])?;
                }
            }
            Source::Fused(Fused::Blocks(blocks, report)) => {
                let mut pass = blocks.output()?;
                pass.take_until(i64::MAX, |f| {
                    let (l, w) = (&f.a, &f.alpha);
                    pick(f.t_ns, [l.x, l.y, l.z, w.x, w.y, w.z])
                })?;
                *report = Some(pass.finish()?);
            }
        }
        Ok(())
    }
}

/// Windows waiting for one inference call: the model's input laid out [batch, channel, sample]
/// in single precision, and each window's times and domain features.
struct Batch {
    capacity: usize,
    x: Vec<f32>,
    windows: Vec<Pending>,
}

struct Pending {
    start_ns: i64,
    end_ns: i64,
    features: Option<Vec<f64>>,
}

impl Batch {
    fn new(capacity: usize, window_values: usize) -> Self {
        Self {
            capacity,
            x: Vec::with_capacity(capacity * window_values),
            windows: Vec::with_capacity(capacity),
        }
    }

    fn push(&mut self, w: &Window<'_>, features: Option<Vec<f64>>) {
        for c in &w.x {
            self.x.extend(c.iter().map(|v| *v as f32));
        }
        self.windows.push(Pending {
            start_ns: w.start_ns,
            end_ns: w.end_ns,
            features,
        });
    }

    fn len(&self) -> usize {
        self.windows.len()
    }

    fn is_full(&self) -> bool {
        self.len() >= self.capacity
    }

    fn clear(&mut self) {
        self.x.clear();
        self.windows.clear();
    }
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
    let mut fused = if rec.has_topic(CO) {
        None
    } else if opts.fuse {
        let damaged = |e: FuseFileError| e.with_damage(&rec);
        let fuse = FuseFileOptions {
            in_memory_samples: opts.fuse_in_memory_samples,
            ..FuseFileOptions::default()
        };
        Some(match FusionInBlocks::prepare(&rec, &fuse).map_err(damaged)? {
            Some(blocks) => Fused::Blocks(Box::new(blocks), None),
            None => {
                let mut f = fuse_in_memory(&rec, &fuse).map_err(damaged)?;
                // fusion.json says how its input was read, as `fuse`'s does.
                f.series.report.warnings.extend(rec.recovery_note());
                Fused::Memory(f)
            }
        })
    } else {
        return Err(fail(AnnotateError::NotFused(CO.to_string())).with_damage(&rec));
    };
    let mut s = annotate_recording(&rec, fused.as_mut(), input, output, model, opts)
        .map_err(|e| e.with_damage(&rec))?;
    if let Some(report) = fused.as_ref().and_then(|f| f.report()) {
        // The summary says how the input was read once, as the input's own warning, so
        // fusion's warnings there are its own.
        let own = report.warnings.len() - rec.recovery_note().iter().count();
        s.warnings.extend(
            report.warnings[..own]
                .iter()
                .map(|w| format!("{}: fusion: {w}", input.display())),
        );
    }
    Ok(s)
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

fn annotate_recording(
    rec: &Recording,
    mut fused: Option<&mut Fused<'_>>,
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
    let mut source = match fused.as_deref_mut() {
        Some(f) => Source::Fused(f),
        None => Source::Topic(rec),
    };
    // First pass: the channel's clock.
    let mut clock = SampleClock::default();
    source.for_each(&card.channels, shown, |t, _| {
        clock.push(t).map_err(|e| fail(e.into()))
    })?;
    if let Source::Fused(Fused::Blocks(_, Some(report))) = &mut source {
        // fusion.json says how its input was read, as `fuse`'s does.
        report.warnings.extend(rec.recovery_note());
    }
    let windows_in = |longest: usize| {
        fail(AnnotateError::Input(format!(
            "{CO} spans {:.1} s without a gap, shorter than the model's {} s window: nothing written",
            longest as f64 / card.sample_rate_hz,
            card.window_s
        )))
    };
    let Some(dt_ns) = clock.median_ns() else {
        return Err(windows_in(0));
    };
    // Second pass: windows, run through the model a batch at a time.
    let n = card.window_samples;
    let stride = ((opts.stride_s * card.sample_rate_hz).round() as usize).max(1);
    let mut stream =
        WindowStream::new(card.channels.len(), dt_ns, card.sample_rate_hz, n, stride).map_err(fail)?;
    let sensor_fault = match &source {
        Source::Fused(f) => f.report().is_some_and(|r| r.imus.iter().any(|q| q.flagged)),
        Source::Topic(_) => has_flagged_imu(rec),
    };
    let mut batch = Batch::new(opts.batch.max(1), card.channels.len() * n);
    let mut estimates: Vec<Estimate> = Vec::new();
    let mut failed: Option<AnnotateError> = None;
    let mut run = |batch: &mut Batch, model: &mut OnnxModel, estimates: &mut Vec<Estimate>| {
        if batch.len() == 0 || failed.is_some() {
            return;
        }
        match model.infer(std::mem::take(&mut batch.x), batch.len()) {
            Ok(raw) => {
                for (o, w) in raw.iter().zip(batch.windows.drain(..)) {
                    let mut e = Estimate::from_raw(o, w.start_ns, w.end_ns);
                    if let (Some(d), Some(f)) = (&card.domain, &w.features) {
                        e.flags = d.check(f, e.hs, e.tp);
                    }
                    // A failed IMU is the recording's fault, whatever the model says of its domain.
                    if sensor_fault {
                        e.flags.push(Flag::SensorFault);
                    }
                    estimates.push(e);
                }
            }
            Err(e) => failed = Some(e),
        }
        batch.clear();
    };
    let mut take = |w: Window<'_>| {
        batch.push(
            &w,
            card.domain
                .as_ref()
                .map(|d| features(&w.x, card.sample_rate_hz, d.band_hz)),
        );
        if batch.is_full() {
            run(&mut batch, model, &mut estimates);
        }
    };
    source.for_each(&card.channels, shown, |t, x| {
        stream.push(t, x, &mut take);
        Ok(())
    })?;
    stream.finish(&mut take);
    run(&mut batch, model, &mut estimates);
    if let Some(e) = failed {
        return Err(fail(e));
    }
    if estimates.is_empty() {
        return Err(windows_in(stream.longest()));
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
    let fused_channels = match fused.as_deref().and_then(|f| f.report()) {
        Some(report) => {
            w.attach_json("fusion.json", 0, report)?;
            Some(FusedChannels::declare(&mut w)?)
        }
        None => None,
    };
    let skip: &[&str] = match fused {
        Some(_) => &[ESTIMATE, SMOOTHED, CO_ACCELERATION, CO_FUSION],
        None => &[ESTIMATE, SMOOTHED],
    };
    // The fused channels are written as they were read: from memory, or by one more pass.
    let (mut memory, mut pass) = (None, None);
    match fused.as_deref_mut() {
        Some(Fused::Memory(f)) => memory = Some(&*f),
        Some(Fused::Blocks(b, _)) => pass = Some(b.output()?),
        None => {}
    }
    let (mut next, mut next_fused) = (0usize, 0usize);
    copy_recording_with(rec, &mut w, skip, |w, m| {
        let until = m.map_or(i64::MAX, |m| m.log_time as i64);
        if let (Some(ch), Some(f)) = (&fused_channels, memory) {
            next_fused = ch.write_until(w, f, next_fused, until)?;
        }
        if let (Some(ch), Some(p)) = (&fused_channels, pass.as_mut()) {
            p.write_until(w, ch, until)?;
        }
        while next < estimates.len() && estimates[next].window_end_ns <= until {
            let t = estimates[next].window_end_ns.max(0) as u64;
            w.write(est_ch, t, &message(&estimates[next]))?;
            w.write(smooth_ch, t, &message(&smoothed[next]))?;
            next += 1;
        }
        Ok(())
    })?;
    if let Some(p) = pass {
        p.finish()?;
    }
    if fused.is_some() {
        w.record_stage("fuse")?;
    }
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
