//! MCAP adapter of `fuse`: reads the IMU channels, the rig and the pose of a recording, and
//! writes a copy of it with `/co/acceleration`, `/co/fusion` (each IMU's residual) and a
//! `fusion.json` attachment (what was done and how well it fitted).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use super::align::{ClockPlan, ImuScan, ImuSeries};
use super::blocks::{BlockFusion, DEFAULT_BLOCK};
use super::stream::Stream;
use super::{
    attitude_source, fuse_offline, CausalFuser, FuseConfig, FuseError, FuseReport, FusedSample, FusedSeries,
    Mounting, PoseTrack,
};
use crate::messages::{
    BodyAcceleration, FusionDiagnostics, Imu, ImuResidual, MessageType, PoseInFrame, Time, Vector3 as V3,
};
use crate::recording::{
    copy_recording_with, ChannelHandle, Messages, RawMessage, Recording, RecordingError, RecordingWriter,
    Selection, WriterOptions,
};
use crate::simulate::imu::Rig;

/// Topics this stage writes (replaced when the input already has them).
pub const CO_ACCELERATION: &str = "/co/acceleration";
/// Each IMU's residual per sample and the `filled` flag (`seastate.FusionDiagnostics`); written,
/// and replaced, as [`CO_ACCELERATION`].
pub const CO_FUSION: &str = "/co/fusion";
/// The vessel's pose, read for roll and pitch when the attitude comes from it.
pub const POSE: &str = "/vessel/pose";

/// Why fusing a file failed.
#[derive(Debug, thiserror::Error)]
pub enum FuseFileError {
    /// Reading the input or writing the output failed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// Fusion of the recording's IMUs failed.
    #[error("{path}: {source}")]
    Fuse {
        /// The input recording.
        path: PathBuf,
        /// Why fusion failed.
        #[source]
        source: FuseError,
    },
    /// The recording's `rig.json` attachment does not parse as a rig (a rig that parses but
    /// fails its checks is [`FuseFileError::InvalidRig`]).
    #[error("{path}: {problem}")]
    Rig {
        /// The input recording.
        path: PathBuf,
        /// What is wrong with the rig.
        problem: String,
    },
    /// The rig (the recording's or the one given) has a value fusion cannot use.
    #[error("{path}: {source}")]
    InvalidRig {
        /// The recording.
        path: PathBuf,
        /// The field and its problem.
        #[source]
        source: crate::text::FieldError,
    },
    /// The recording says nowhere where its IMUs are.
    #[error("{path}: no rig.json attachment saying where the IMUs are")]
    NoRig {
        /// The input recording.
        path: PathBuf,
    },
    /// A failure of a recording with damaged chunks, which may be why.
    #[error("{source} (the input is damaged: {damage})")]
    Damaged {
        /// The failure.
        source: Box<FuseFileError>,
        /// The damaged chunks, as the recording describes them.
        damage: String,
    },
}

impl FuseFileError {
    /// Whether the output could not be written because the disk is full (or the quota spent):
    /// every later recording of a batch would fail the same way.
    pub fn exhausts_storage(&self) -> bool {
        match self {
            Self::Recording(e) => e.exhausts_storage(),
            Self::Damaged { source, .. } => source.exhausts_storage(),
            _ => false,
        }
    }

    /// `self`, naming the damaged chunks of `rec` when it has any.
    pub fn with_damage(self, rec: &Recording) -> Self {
        match rec.damage_note() {
            Some(damage) => Self::Damaged {
                source: Box::new(self),
                damage,
            },
            None => self,
        }
    }
}

/// What fusing one file did.
#[derive(Debug, Clone)]
pub struct FuseSummary {
    /// The file written.
    pub output: PathBuf,
    /// Fused samples written to `/co/acceleration`.
    pub samples: usize,
    /// What fusion did, as attached to the output as `fusion.json`.
    pub report: FuseReport,
}

/// The rig of the recording (its `rig.json` attachment) unless `rig` overrides it.
pub fn recording_rig(rec: &Recording, rig: Option<&Rig>) -> Result<Rig, FuseFileError> {
    let path = rec.path().to_path_buf();
    let rig = match rig {
        Some(r) => r.clone(),
        None => {
            let value = rec
                .attachment_json("rig.json")?
                .ok_or_else(|| FuseFileError::NoRig { path: path.clone() })?;
            serde_json::from_value(value).map_err(|e| FuseFileError::Rig {
                path: path.clone(),
                problem: format!("attachment rig.json: {e}"),
            })?
        }
    };
    rig.validate()
        .map_err(|source| FuseFileError::InvalidRig { path, source })?;
    Ok(rig)
}

/// Local gravity from the `vessel.json` attachment when it has one.
fn recording_gravity(rec: &Recording) -> Result<Option<f64>, FuseFileError> {
    Ok(rec
        .attachment_json("vessel.json")?
        .and_then(|v| v.get("g").and_then(|g| g.as_f64()))
        .filter(|g| g.is_finite() && *g > 0.0))
}

fn imu_topic(id: &str) -> String {
    format!("/imu/{id}")
}

/// The topic of each IMU of the rig, and its place in the rig.
fn imu_topics(rig: &Rig) -> HashMap<String, usize> {
    rig.imus
        .iter()
        .enumerate()
        .map(|(i, s)| (imu_topic(&s.id), i))
        .collect()
}

/// Every sample of the rig's IMUs, decoded into compact arrays in one pass.
pub fn read_imu_series(rec: &Recording, rig: &Rig) -> Result<Vec<ImuSeries>, FuseFileError> {
    let topics: Vec<String> = rig.imus.iter().map(|i| imu_topic(&i.id)).collect();
    for t in &topics {
        rec.expect_schema::<Imu>(t)?;
    }
    let index: HashMap<&str, usize> = topics.iter().enumerate().map(|(i, t)| (t.as_str(), i)).collect();
    // Sized from the file's statistics: no doubling slack on records of hours.
    let mut series: Vec<ImuSeries> = rig
        .imus
        .iter()
        .zip(&topics)
        .map(|(i, t)| {
            let n = topic_count(rec, t) as usize;
            ImuSeries {
                id: i.id.clone(),
                t_ns: Vec::with_capacity(n),
                gyro: Vec::with_capacity(n),
                accel: Vec::with_capacity(n),
            }
        })
        .collect();
    let mut counts = vec![0u64; topics.len()];
    for m in rec.messages(&Selection::topics(topics.clone()))? {
        let m = m?;
        let i = index[m.channel.topic.as_str()];
        let (t, g, a) = decode_imu(rec, &m, counts[i])?;
        counts[i] += 1;
        let s = &mut series[i];
        s.t_ns.push(t);
        s.gyro.push(g);
        s.accel.push(a);
    }
    Ok(series)
}

/// One IMU sample: time [ns], angular velocity, specific force. A component written as `null`
/// (how JSON writers encode a NaN) reads as NaN, so fusion can flag the sample rather than
/// refuse the file; anything else that does not fit `seastate.Imu` is an error.
fn decode_imu(
    rec: &Recording,
    m: &RawMessage,
    index: u64,
) -> Result<(i64, [f64; 3], [f64; 3]), RecordingError> {
    match rec.decode::<Imu>(m, index) {
        Ok(imu) => Ok((
            imu.timestamp.nanos() as i64,
            imu.angular_velocity.to_array(),
            imu.linear_acceleration.to_array(),
        )),
        Err(e) => lenient_imu(&m.data).ok_or(e),
    }
}

fn lenient_imu(data: &[u8]) -> Option<(i64, [f64; 3], [f64; 3])> {
    let v: serde_json::Value = serde_json::from_slice(data).ok()?;
    let t: Time = serde_json::from_value(v.get("timestamp")?.clone()).ok()?;
    let vector = |name: &str| -> Option<[f64; 3]> {
        let o = v.get(name)?;
        let c = |k: &str| match o.get(k)? {
            serde_json::Value::Null => Some(f64::NAN),
            x => x.as_f64(),
        };
        Some([c("x")?, c("y")?, c("z")?])
    };
    Some((
        t.nanos() as i64,
        vector("angular_velocity")?,
        vector("linear_acceleration")?,
    ))
}

/// Roll and pitch of `/vessel/pose`, when the recording has it.
pub fn read_pose(rec: &Recording) -> Result<Option<PoseTrack>, FuseFileError> {
    if !rec.has_topic(POSE) {
        return Ok(None);
    }
    let mut track = PoseTrack::default();
    for p in rec.read_typed::<PoseInFrame>(POSE, (None, None))? {
        let [phi, theta, _] = p.message.pose.orientation.to_euler_zyx();
        track.t_ns.push(p.message.timestamp.nanos() as i64);
        track.angles.push((phi, theta));
    }
    Ok(Some(track))
}

/// Options of [`fuse_file`].
#[derive(Debug, Clone, Default)]
pub struct FuseFileOptions {
    /// Fusion settings, with `g` taken from the recording's `vessel.json` when it gives one;
    /// default [`FuseConfig::default`].
    pub config: FuseConfig,
    /// Streaming (causal) fusion instead of zero phase.
    pub causal: bool,
    /// Overrides the recording's rig.
    pub rig: Option<Rig>,
    /// How the output is written; default [`WriterOptions::default`] (the command sets the
    /// stage `fuse` and `force` from `--force`).
    pub writer: WriterOptions,
    /// IMU samples (all IMUs together) up to which the zero-phase path holds the record in
    /// memory; a longer record is fused in blocks over several passes, in memory that does not
    /// grow with its length. Default [`IN_MEMORY_SAMPLES`].
    pub in_memory_samples: Option<u64>,
}

/// Default of [`FuseFileOptions::in_memory_samples`]: 100 minutes of four IMUs at 100 Hz,
/// about 190 MB held (79 bytes an IMU sample).
pub const IN_MEMORY_SAMPLES: u64 = 2_400_000;

/// Furthest a message may lag behind the latest one before it in the file for the record to
/// be fused in blocks \[ns\]: what the passes hold of one IMU (or the poses) while waiting
/// for the others.
const MAX_LAG_NS: i64 = 60_000_000_000;

/// Fuses one recording into `output`.
pub fn fuse_file(input: &Path, output: &Path, opts: &FuseFileOptions) -> Result<FuseSummary, FuseFileError> {
    let rec = Recording::open(input)?;
    fuse_recording(&rec, input, output, opts).map_err(|e| e.with_damage(&rec))
}

/// A recording's IMUs fused offline, in memory, with the rig they were fused with.
#[derive(Debug, Clone)]
pub struct FusedRecording {
    /// The acceleration of CO and each IMU's residual, at the output rate.
    pub series: FusedSeries,
    /// The rig the IMUs were placed with (the recording's, or the override).
    pub rig: Rig,
}

/// Fuses the IMUs of `rec` offline (zero phase) in memory, as [`fuse_file`] does without
/// `causal`: the rig of `opts` or the recording's, gravity from its `vessel.json`.
pub fn fuse_in_memory(rec: &Recording, opts: &FuseFileOptions) -> Result<FusedRecording, FuseFileError> {
    let (rig, cfg, mounting) = fusion_setup(rec, opts)?;
    let series = read_imu_series(rec, &rig)?;
    let pose = read_pose(rec)?;
    let fused =
        fuse_offline(series, &mounting, pose.as_ref(), &cfg).map_err(|source| FuseFileError::Fuse {
            path: rec.path().to_path_buf(),
            source,
        })?;
    Ok(FusedRecording { series: fused, rig })
}

/// Gives `each` every fused sample of `rec`, offline (zero phase) as [`fuse_file`] fuses it:
/// held in memory, or in blocks over several reads for a record too long to hold; returns what
/// fusion did (without the note on how the input was read, which the caller gives).
pub fn for_each_fused_sample(
    rec: &Recording,
    opts: &FuseFileOptions,
    mut each: impl FnMut(&FusedSample),
) -> Result<FuseReport, FuseFileError> {
    if let Some(mut blocks) = FusionInBlocks::prepare(rec, opts)? {
        let mut pass = blocks.output()?;
        pass.take_until(i64::MAX, |f| {
            each(f);
            Ok::<(), RecordingError>(())
        })?;
        return pass.finish();
    }
    let mut f = fuse_in_memory(rec, opts)?.series;
    for (k, residual) in std::mem::take(&mut f.residual).into_iter().enumerate() {
        each(&FusedSample {
            t_ns: f.t_ns[k],
            a: f.a[k],
            alpha: f.alpha[k],
            omega: f.omega[k],
            residual,
            filled: f.filled[k],
        });
    }
    Ok(f.report)
}

/// What fusing `rec` takes, offline or causal: the rig (the recording's unless `opts` gives
/// one), the configuration with the recording's local gravity when its `vessel.json` has one,
/// and each IMU's mounting.
fn fusion_setup(
    rec: &Recording,
    opts: &FuseFileOptions,
) -> Result<(Rig, FuseConfig, Vec<Mounting>), FuseFileError> {
    setup_with_rig(rec, recording_rig(rec, opts.rig.as_ref())?, opts)
}

/// `fusion_setup` for a rig already resolved.
fn setup_with_rig(
    rec: &Recording,
    rig: Rig,
    opts: &FuseFileOptions,
) -> Result<(Rig, FuseConfig, Vec<Mounting>), FuseFileError> {
    let mut cfg = opts.config.clone();
    if let Some(g) = recording_gravity(rec)? {
        cfg.g = g;
    }
    let mounting = rig.imus.iter().map(Mounting::from).collect();
    Ok((rig, cfg, mounting))
}

fn fuse_recording(
    rec: &Recording,
    input: &Path,
    output: &Path,
    opts: &FuseFileOptions,
) -> Result<FuseSummary, FuseFileError> {
    if opts.causal {
        let (rig, cfg, mounting) = fusion_setup(rec, opts)?;
        return fuse_file_causal(rec, &rig, &mounting, &cfg, output, &opts.writer).map_err(|e| match e {
            Either::File(e) => e,
            Either::Fuse(source) => FuseFileError::Fuse {
                path: input.to_path_buf(),
                source,
            },
        });
    }
    if let Some(blocks) = FusionInBlocks::prepare(rec, opts)? {
        return fuse_file_in_blocks(blocks, output, &opts.writer);
    }
    let mut fused = fuse_in_memory(rec, opts)?;
    fused.series.report.warnings.extend(rec.recovery_note());
    let mut w = RecordingWriter::create(output, &opts.writer)?;
    let ch = FusedChannels::declare(&mut w)?;
    w.attach_json("fusion.json", 0, &fused.series.report)?;
    let mut next = 0usize;
    copy_recording_with(rec, &mut w, &[CO_ACCELERATION, CO_FUSION], |w, m| {
        let until = m.map_or(i64::MAX, |m| m.log_time as i64);
        next = ch.write_until(w, &fused, next, until)?;
        Ok(())
    })?;
    let path = w.finish()?;
    Ok(FuseSummary {
        output: path,
        samples: fused.series.t_ns.len(),
        report: fused.series.report,
    })
}

/// The channels fusion writes: `/co/acceleration` and `/co/fusion`.
pub struct FusedChannels {
    acc: ChannelHandle,
    diag: ChannelHandle,
}

impl FusedChannels {
    /// Declares both channels on `w`.
    pub fn declare(w: &mut RecordingWriter) -> Result<Self, RecordingError> {
        Ok(Self {
            acc: w.channel::<BodyAcceleration>(CO_ACCELERATION)?,
            diag: w.channel::<FusionDiagnostics>(CO_FUSION)?,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn write_sample(
        &self,
        w: &mut RecordingWriter,
        t_ns: i64,
        a: &Vector3<f64>,
        alpha: &Vector3<f64>,
        omega: &Vector3<f64>,
        residual: &[Vector3<f64>],
        filled: bool,
        rig: &Rig,
        method: &str,
    ) -> Result<(), RecordingError> {
        let t = t_ns.max(0) as u64;
        let v = |x: &Vector3<f64>| V3::new(x.x, x.y, x.z);
        w.write(
            self.acc,
            t,
            &BodyAcceleration {
                timestamp: Time::from_nanos(t),
                frame_id: "body".into(),
                linear: v(a),
                angular: v(alpha),
                angular_velocity: Some(v(omega)),
                method: method.into(),
            },
        )?;
        w.write(
            self.diag,
            t,
            &FusionDiagnostics {
                timestamp: Time::from_nanos(t),
                method: method.into(),
                residuals: rig
                    .imus
                    .iter()
                    .zip(residual)
                    .map(|(i, r)| ImuResidual {
                        imu: i.id.clone(),
                        residual: v(r),
                        norm: r.norm(),
                    })
                    .collect(),
                filled,
            },
        )
    }

    /// Writes one fused sample.
    fn write_fused(
        &self,
        w: &mut RecordingWriter,
        f: &FusedSample,
        rig: &Rig,
        method: &str,
    ) -> Result<(), RecordingError> {
        self.write_sample(
            w,
            f.t_ns,
            &f.a,
            &f.alpha,
            &f.omega,
            &f.residual,
            f.filled,
            rig,
            method,
        )
    }

    /// Writes the samples of `fused` from `next` on whose time is at most `until` \[ns\], and
    /// returns the next sample to write: how a copy interleaves them with the input's messages.
    pub fn write_until(
        &self,
        w: &mut RecordingWriter,
        fused: &FusedRecording,
        mut next: usize,
        until: i64,
    ) -> Result<usize, RecordingError> {
        let f = &fused.series;
        while next < f.t_ns.len() && f.t_ns[next] <= until {
            self.write_sample(
                w,
                f.t_ns[next],
                &f.a[next],
                &f.alpha[next],
                &f.omega[next],
                &f.residual[next],
                f.filled[next],
                &fused.rig,
                f.report.method,
            )?;
            next += 1;
        }
        Ok(next)
    }
}

/// Messages of a topic, from the file's statistics (or its scan).
fn topic_count(rec: &Recording, topic: &str) -> u64 {
    rec.channels()
        .filter(|c| c.topic == topic)
        .map(|c| rec.channel_message_count(c.id))
        .sum()
}

/// The zero-phase fusion of a recording too long to hold, in blocks ([`BlockFusion`]): made
/// by a pass for the clock and the passes that gather what the blocks need of whole segments;
/// then each output pass ([`Self::output`]) reads the record once more and gives the fused
/// samples in time order, the same each time.
pub struct FusionInBlocks<'a> {
    rec: &'a Recording,
    rig: Rig,
    method: &'static str,
    with_pose: bool,
    fusion: BlockFusion,
}

impl<'a> FusionInBlocks<'a> {
    /// The fusion of `rec` as `opts` say, in blocks when it holds more IMU samples than
    /// `opts.in_memory_samples`; `None` when it holds fewer, or cannot be read in passes (its
    /// samples out of time order, or one channel far behind the others in the file): then it
    /// is fused in memory.
    pub fn prepare(rec: &'a Recording, opts: &FuseFileOptions) -> Result<Option<Self>, FuseFileError> {
        // The count first: a short record (most are) needs no more than its rig to say so.
        let rig = recording_rig(rec, opts.rig.as_ref())?;
        let samples: u64 = rig.imus.iter().map(|i| topic_count(rec, &imu_topic(&i.id))).sum();
        if samples <= opts.in_memory_samples.unwrap_or(IN_MEMORY_SAMPLES) {
            return Ok(None);
        }
        let (rig, cfg, mounting) = setup_with_rig(rec, rig, opts)?;
        let fail = |source| FuseFileError::Fuse {
            path: rec.path().to_path_buf(),
            source,
        };
        let poses = topic_count(rec, POSE) as usize;
        let with_pose = attitude_source(cfg.attitude, poses > 0).map_err(fail)? == "pose";
        let Some(plan) = clock(rec, &rig, cfg.max_gap_s, with_pose)? else {
            return Ok(None);
        };
        let fusion = BlockFusion::new(&mounting, &cfg, plan, poses, DEFAULT_BLOCK).map_err(fail)?;
        let mut this = Self {
            rec,
            method: cfg.method.name(),
            rig,
            with_pose,
            fusion,
        };
        while this.fusion.gathering() {
            let mut replay = Replay::new(rec, &this.rig, with_pose)?;
            this.fusion.begin_pass();
            while replay.step(&mut this.fusion)? {}
            this.fusion.end_pass();
        }
        Ok(Some(this))
    }

    /// The rig the IMUs are fused with.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// An output pass.
    pub fn output(&mut self) -> Result<OutputPass<'_, 'a>, RecordingError> {
        let replay = Replay::new(self.rec, &self.rig, self.with_pose)?;
        self.fusion.begin_pass();
        Ok(OutputPass {
            blocks: self,
            replay,
            alignment: None,
        })
    }
}

/// One output pass of a [`FusionInBlocks`].
pub struct OutputPass<'p, 'a> {
    blocks: &'p mut FusionInBlocks<'a>,
    replay: Replay<'a>,
    alignment: Option<super::align::AlignReport>,
}

impl OutputPass<'_, '_> {
    /// Gives `each` the fused samples whose time is at most `until` \[ns\], reading the record
    /// as far ahead as it takes.
    pub fn take_until<E: From<RecordingError>>(
        &mut self,
        until: i64,
        each: impl FnMut(&FusedSample) -> Result<(), E>,
    ) -> Result<(), E> {
        let Self {
            blocks,
            replay,
            alignment,
        } = self;
        take_fused_until(&mut blocks.fusion, replay, alignment, until, each)
    }

    /// Ends the pass (any fused samples not yet taken are let go), and returns what fusion did.
    pub fn finish(mut self) -> Result<FuseReport, FuseFileError> {
        self.take_until(i64::MAX, |_| Ok::<(), RecordingError>(()))?;
        let fusion = &self.blocks.fusion;
        let mut report = fusion
            .report(self.alignment.take().unwrap_or_default())
            .map_err(|source| FuseFileError::Fuse {
                path: self.blocks.rec.path().to_path_buf(),
                source,
            })?;
        report.passes += 1; // the clock's
        Ok(report)
    }

    /// Writes the fused samples up to `until` \[ns\] on `ch`.
    pub fn write_until(
        &mut self,
        w: &mut RecordingWriter,
        ch: &FusedChannels,
        until: i64,
    ) -> Result<usize, RecordingError> {
        let Self {
            blocks,
            replay,
            alignment,
        } = self;
        let FusionInBlocks {
            fusion, rig, method, ..
        } = &mut **blocks;
        let mut n = 0;
        take_fused_until(fusion, replay, alignment, until, |f| {
            n += 1;
            ch.write_fused(w, f, rig, method)
        })?;
        Ok(n)
    }
}

/// Gives `each` the fused samples of `fusion`'s output pass whose time is at most `until`
/// \[ns\], reading on from `replay` as far as it takes; `alignment` is set when the record ends.
fn take_fused_until<E: From<RecordingError>>(
    fusion: &mut BlockFusion,
    replay: &mut Replay<'_>,
    alignment: &mut Option<super::align::AlignReport>,
    until: i64,
    mut each: impl FnMut(&FusedSample) -> Result<(), E>,
) -> Result<(), E> {
    loop {
        while fusion.next_time().is_some_and(|t| t <= until) {
            each(&fusion.pop().expect("a sample ready"))?;
        }
        if fusion.next_time().is_some() || alignment.is_some() {
            return Ok(());
        }
        if !replay.step(fusion)? {
            *alignment = Some(fusion.end_pass());
        }
    }
}

/// Fuses `rec` in blocks into `output`, the fused samples among the copied messages.
fn fuse_file_in_blocks(
    mut blocks: FusionInBlocks<'_>,
    output: &Path,
    writer: &WriterOptions,
) -> Result<FuseSummary, FuseFileError> {
    let rec = blocks.rec;
    let mut w = RecordingWriter::create(output, writer)?;
    let ch = FusedChannels::declare(&mut w)?;
    let mut pass = blocks.output()?;
    let mut samples = 0usize;
    copy_recording_with(rec, &mut w, &[CO_ACCELERATION, CO_FUSION], |w, m| {
        let until = m.map_or(i64::MAX, |m| m.log_time as i64);
        samples += pass.write_until(w, &ch, until)?;
        Ok(())
    })?;
    let mut report = pass.finish()?;
    report.warnings.extend(rec.recovery_note());
    Ok(finish_with_report(w, samples, report)?)
}

/// Attaches what fusion did (`fusion.json`) after the messages, and finishes the file.
fn finish_with_report(
    mut w: RecordingWriter,
    samples: usize,
    report: FuseReport,
) -> Result<FuseSummary, RecordingError> {
    w.attach_json("fusion.json", 0, &report)?;
    Ok(FuseSummary {
        output: w.finish()?,
        samples,
        report,
    })
}

/// The first pass of a fusion in blocks: each IMU's timing and the clock, or `None` when the
/// record cannot be read in passes.
fn clock(
    rec: &Recording,
    rig: &Rig,
    max_gap_s: f64,
    with_pose: bool,
) -> Result<Option<ClockPlan>, FuseFileError> {
    let mut scans: Vec<ImuScan> = rig.imus.iter().map(|i| ImuScan::new(&i.id)).collect();
    let (mut latest, mut lag, mut last_pose) = (i64::MIN, 0i64, None::<i64>);
    let mut in_order = true;
    let mut replay = Replay::new(rec, rig, with_pose)?;
    while let Some(event) = replay.next_event()? {
        let t = match event {
            Event::Imu(i, t, g, a) => {
                if !scans[i].push(t, &g, &a) {
                    continue;
                }
                t
            }
            Event::Pose(t, _) => {
                in_order &= last_pose.is_none_or(|p| t > p);
                last_pose = Some(t);
                t
            }
        };
        latest = latest.max(t);
        lag = lag.max(latest.saturating_sub(t));
    }
    if !in_order || lag > MAX_LAG_NS {
        return Ok(None);
    }
    ClockPlan::from_scans(&scans, max_gap_s).map_err(|e| FuseFileError::Fuse {
        path: rec.path().to_path_buf(),
        source: e.into(),
    })
}

/// A message of a pass: IMU `i`'s sample (time, gyro, accel) or a pose (time, roll and pitch).
enum Event {
    Imu(usize, i64, [f64; 3], [f64; 3]),
    Pose(i64, (f64, f64)),
}

/// A pass over a recording's IMU messages and, when asked, its poses, decoded one at a time.
struct Replay<'r> {
    rec: &'r Recording,
    messages: Messages<'r>,
    topics: HashMap<String, usize>,
    counts: Vec<u64>,
}

impl<'r> Replay<'r> {
    fn new(rec: &'r Recording, rig: &Rig, with_pose: bool) -> Result<Self, RecordingError> {
        let topics = imu_topics(rig);
        let mut wanted: Vec<String> = topics.keys().cloned().collect();
        if with_pose {
            wanted.push(POSE.to_string());
        }
        Ok(Self {
            rec,
            messages: rec.messages(&Selection::topics(wanted))?,
            counts: vec![0; topics.len()],
            topics,
        })
    }

    fn next_event(&mut self) -> Result<Option<Event>, RecordingError> {
        let Some(m) = self.messages.next() else {
            return Ok(None);
        };
        let m = m?;
        if let Some(&i) = self.topics.get(&m.channel.topic) {
            let (t, gyro, accel) = decode_imu(self.rec, &m, self.counts[i])?;
            self.counts[i] += 1;
            return Ok(Some(Event::Imu(i, t, gyro, accel)));
        }
        let p: PoseInFrame = decode_any(self.rec, &m)?;
        let [phi, theta, _] = p.pose.orientation.to_euler_zyx();
        Ok(Some(Event::Pose(p.timestamp.nanos() as i64, (phi, theta))))
    }

    /// Gives the next message to `pass`; false when there are no more.
    fn step(&mut self, pass: &mut BlockFusion) -> Result<bool, RecordingError> {
        match self.next_event()? {
            Some(Event::Imu(i, t, g, a)) => pass.imu(i, t, g, a),
            Some(Event::Pose(t, angles)) => pass.pose(t, angles),
            None => return Ok(false),
        }
        Ok(true)
    }
}

enum Either {
    File(FuseFileError),
    Fuse(FuseError),
}

impl From<RecordingError> for Either {
    fn from(e: RecordingError) -> Self {
        Either::File(e.into())
    }
}

/// The sample interval of the first IMU from its first samples [Hz].
fn first_imu_rate(rec: &Recording, rig: &Rig) -> Result<f64, FuseFileError> {
    let topic = imu_topic(&rig.imus[0].id);
    rec.expect_schema::<Imu>(&topic)?;
    let mut t = Vec::new();
    for (k, m) in rec.messages(&Selection::topics([topic]))?.take(65).enumerate() {
        let imu: Imu = rec.decode(&m?, k as u64)?;
        t.push(imu.timestamp.nanos() as i64);
    }
    let mut d: Vec<i64> = t.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0).collect();
    d.sort_unstable();
    match d.get(d.len() / 2) {
        Some(&dt) => Ok(1e9 / dt as f64),
        None => Err(FuseFileError::Fuse {
            path: rec.path().to_path_buf(),
            source: FuseError::Config(format!("/imu/{}: fewer than two samples", rig.imus[0].id)),
        }),
    }
}

fn fuse_file_causal(
    rec: &Recording,
    rig: &Rig,
    mounting: &[Mounting],
    cfg: &FuseConfig,
    output: &Path,
    writer: &WriterOptions,
) -> Result<FuseSummary, Either> {
    let rate = first_imu_rate(rec, rig).map_err(Either::File)?;
    let mut fuser = CausalFuser::new(mounting, rate, cfg).map_err(Either::Fuse)?;
    fuser.report.attitude = attitude_source(cfg.attitude, rec.has_topic(POSE)).map_err(Either::Fuse)?;
    let use_pose = fuser.report.attitude == "pose";
    let topics = imu_topics(rig);
    for t in topics.keys() {
        rec.expect_schema::<Imu>(t)?;
    }
    let mut w = RecordingWriter::create(output, writer)?;
    let ch = FusedChannels::declare(&mut w)?;
    let mut st = Stream::new(rig.imus.len());
    let mut samples = 0usize;
    let mut counts = vec![0u64; rig.imus.len()];
    let method = cfg.method.name();
    copy_recording_with(rec, &mut w, &[CO_ACCELERATION, CO_FUSION], |w, m| {
        // A message later than the pending clock instant: all samples at that instant are in.
        let now = m.map_or(i64::MAX, |m| m.log_time as i64);
        if let Some(i) = st.due(now) {
            let s = fuser.push(i.t_ns, &i.gyro, &i.accel, i.roll_pitch);
            ch.write_fused(w, &s, rig, method)?;
            samples += 1;
        }
        let Some(m) = m else { return Ok(()) };
        if let Some(&i) = topics.get(&m.channel.topic) {
            let (t, gyro, accel) = decode_imu(rec, m, counts[i])?;
            counts[i] += 1;
            st.take_imu(i, t, Vector3::from(gyro), Vector3::from(accel));
        } else if use_pose && m.channel.topic == POSE {
            let p: PoseInFrame = decode_any(rec, m)?;
            let [phi, theta, _] = p.pose.orientation.to_euler_zyx();
            st.take_pose(p.timestamp.nanos() as i64, (phi, theta));
        }
        Ok(())
    })?;
    let mut report = fuser.report.clone();
    if cfg.output_rate_hz.is_some_and(|r| (r - rate).abs() > rate * 1e-9) {
        report.warnings.push(format!(
            "the output rate asked for was left aside: the causal path writes at the IMU rate ({rate:.1} Hz)"
        ));
    }
    report.alignment.matched = st.max_skew_ns == 0;
    report.alignment.rate_hz = rate;
    report.alignment.max_skew_s = st.max_skew_ns as f64 * 1e-9;
    if st.dropped_out_of_order > 0 {
        report.warnings.push(format!(
            "{} IMU samples older than the streaming clock were left out (out of order)",
            st.dropped_out_of_order
        ));
    }
    report.warnings.extend(rec.recovery_note());
    if st.non_finite > 0 {
        report.warnings.push(format!(
            "{} IMU samples with NaN or infinite values: the previous sample was held",
            st.non_finite
        ));
    }
    Ok(finish_with_report(w, samples, report)?)
}

fn decode_any<T: MessageType>(rec: &Recording, m: &RawMessage) -> Result<T, RecordingError> {
    rec.decode(m, m.sequence as u64)
}
