//! Zero-phase fusion of a record too long to hold, in memory that does not grow with its
//! length: [`fuse_offline`](super::fuse_offline)'s result, read in passes.
//!
//! Each pass puts the IMUs on the clock as they are read ([`Aligner`]) and runs the steps of
//! `Chain` over blocks of each segment, with margins of `Chain::reach` samples on both
//! sides: 40 time constants of the low-pass (what is left there of a block edge's start-up
//! transient, e⁻⁴⁰, is below rounding), the bias windows and the attitude's drift removal.
//! What the steps need of a whole segment (the bias means, the trends of the gyro-integrated
//! attitude and of the velocity, the mean of ω × v) is gathered by one pass each, in the order
//! the steps need them; the integrals go on from block to block; the last pass gives the fused
//! samples. A segment shorter than a block and its margin is fused whole in the last pass, as
//! `fuse_offline` fuses it.

use std::collections::VecDeque;

use nalgebra::Vector3;

use super::align::{AlignReport, Aligner, ClockPlan, ImuScan, Instant};
use super::offline::{Afterwards, Carry, Chain, Gather, Sums, Totals, Window};
use super::{FuseConfig, FuseError, FuseReport, FusedSample, Mounting};

/// Samples in a block's core by default (before its margins): 5.5 minutes at 100 Hz.
pub const DEFAULT_BLOCK: usize = 1 << 15;

/// A segment's samples held for its next blocks.
struct Held {
    /// The segment's number in the record.
    number: usize,
    /// Index in the segment of the first sample held.
    start: usize,
    t_ns: Vec<i64>,
    gyro: Vec<Vec<Vector3<f64>>>,
    accel: Vec<Vec<Vector3<f64>>>,
    filled: Vec<bool>,
    /// Index in the segment of the next block's first sample.
    next_core: usize,
    carry: Carry,
}

impl Held {
    fn new(number: usize, n_imu: usize) -> Self {
        Self {
            number,
            start: 0,
            t_ns: Vec::new(),
            gyro: vec![Vec::new(); n_imu],
            accel: vec![Vec::new(); n_imu],
            filled: Vec::new(),
            next_core: 0,
            carry: Carry::default(),
        }
    }

    /// Samples of the segment received so far.
    fn len(&self) -> usize {
        self.start + self.t_ns.len()
    }

    fn push(&mut self, i: &Instant<'_>) {
        self.t_ns.push(i.t_ns);
        for (k, (g, a)) in i.gyro.iter().zip(i.accel).enumerate() {
            self.gyro[k].push(*g);
            self.accel[k].push(*a);
        }
        self.filled.push(i.filled);
    }

    /// Lets go of the samples before segment index `from`.
    fn drop_before(&mut self, from: usize) {
        let n = from.saturating_sub(self.start).min(self.t_ns.len());
        self.t_ns.drain(..n);
        for v in self.gyro.iter_mut().chain(self.accel.iter_mut()) {
            v.drain(..n);
        }
        self.filled.drain(..n);
        self.start += n;
    }
}

/// The roll and pitch of the pose track around the samples being fused.
#[derive(Default)]
struct Poses {
    t_ns: VecDeque<i64>,
    angles: VecDeque<(f64, f64)>,
    /// Poses in the track, and those read so far in this pass.
    total: usize,
    read: usize,
    ended: bool,
}

impl Poses {
    /// Whether the poses a stretch ending at `t_last` needs are in: two at or after it (the
    /// cubic's last tangent), or the track has ended.
    fn ready(&self, t_last: i64) -> bool {
        let n = self.t_ns.len();
        self.ended || self.read >= self.total || (n >= 2 && self.t_ns[n - 2] >= t_last)
    }

    /// The poses from two before `t_first` to two after `t_last`: what the cubic Hermite
    /// interpolation between them uses, so that it gives what it gives on the whole track.
    fn around(&mut self, t_first: i64, t_last: i64) -> (&[i64], &[(f64, f64)]) {
        let t = self.t_ns.make_contiguous();
        let before = t.partition_point(|&x| x < t_first);
        let upto = t.partition_point(|&x| x < t_last);
        let (s0, s1) = (before.saturating_sub(2), (upto + 2).min(t.len()));
        let a = self.angles.make_contiguous();
        (&t[s0..s1], &a[s0..s1])
    }

    /// Lets go of the poses a stretch starting at `t_first` or later does not need.
    fn drop_before(&mut self, t_first: i64) {
        while self.t_ns.len() > 2 && self.t_ns[2] < t_first {
            self.t_ns.pop_front();
            self.angles.pop_front();
        }
    }
}

/// An instant of the clock waiting for the poses around it.
struct Waiting {
    t_ns: i64,
    gyro: Vec<Vector3<f64>>,
    accel: Vec<Vector3<f64>>,
    filled: bool,
    usable: bool,
    starts_segment: bool,
}

/// Zero-phase fusion over passes of a record, block by block.
///
/// Make it from the clock a first pass found; then, while [`Self::gathering`], replay the
/// record into it ([`Self::begin_pass`]); the passes after that give the fused samples
/// ([`Self::pop`]) and the report ([`Self::report`]).
pub struct BlockFusion {
    chain: Chain,
    plan: ClockPlan,
    reach: usize,
    core: usize,
    /// What the passes still to come gather; the first is this pass's.
    gathers: Vec<Gather>,
    totals: Vec<Totals>,
    sums: Sums,
    held: Option<Held>,
    segments: usize,
    blocked_any: bool,
    poses: Poses,
    waiting: VecDeque<Waiting>,
    after: Afterwards,
    ready: VecDeque<FusedSample>,
    warnings: Vec<String>,
    /// Passes ended.
    passes: usize,
    /// This pass's scans (which samples are kept) and aligner.
    scans: Vec<ImuScan>,
    aligner: Option<Box<Aligner>>,
}

impl BlockFusion {
    /// Fusion of IMUs mounted as `mounting` on the clock of `plan`, in blocks of `block`
    /// samples (at least the steps' reach); `poses` the number of poses in the recording. Fails
    /// where [`fuse_offline`](super::fuse_offline) fails before fusing anything.
    pub fn new(
        mounting: &[Mounting],
        cfg: &FuseConfig,
        plan: ClockPlan,
        poses: usize,
        block: usize,
    ) -> Result<Self, FuseError> {
        let chain = Chain::new(mounting, cfg, 1e9 / plan.dt_ns as f64, poses > 0)?;
        let reach = chain.reach();
        Ok(Self {
            gathers: chain.gathers(),
            after: Afterwards::new(&chain),
            core: block.max(reach).max(1),
            reach,
            chain,
            plan,
            totals: Vec::new(),
            sums: Sums::default(),
            held: None,
            segments: 0,
            blocked_any: false,
            poses: Poses {
                total: poses,
                ..Default::default()
            },
            waiting: VecDeque::new(),
            ready: VecDeque::new(),
            warnings: Vec::new(),
            passes: 0,
            scans: Vec::new(),
            aligner: None,
        })
    }

    /// Whether this pass gathers sums (the output pass is the one after the last such).
    pub fn gathering(&self) -> bool {
        !self.gathers.is_empty()
    }

    /// Whether the poses are read (the attitude comes from them).
    pub fn wants_pose(&self) -> bool {
        self.chain.attitude_from_pose()
    }

    /// Starts a pass over the record: then give it the IMUs' samples ([`Self::imu`]) and the
    /// poses ([`Self::pose`]) as read, in file order, and end it ([`Self::end_pass`]). Output
    /// passes may be repeated; each gives the same samples.
    pub fn begin_pass(&mut self) {
        self.scans = self.plan.imus.iter().map(|(_, t)| ImuScan::new(&t.id)).collect();
        self.aligner = Some(Box::new(Aligner::new(self.plan.clone())));
        if !self.gathering() {
            self.after = Afterwards::new(&self.chain);
            self.ready.clear();
            self.warnings.clear();
        }
    }

    /// Takes sample `t_ns` of IMU `imu` (rig order) as read: angular velocity and specific
    /// force in its {s}.
    pub fn imu(&mut self, imu: usize, t_ns: i64, gyro: [f64; 3], accel: [f64; 3]) {
        if !self.scans[imu].push(t_ns, &gyro, &accel) {
            return;
        }
        if let Some(mut aligner) = self.aligner.take() {
            aligner.push(imu, t_ns, gyro.into(), accel.into(), &mut |i| self.instant(i));
            self.aligner = Some(aligner);
        }
    }

    /// Takes a pose: time \[ns\], roll and pitch \[rad\].
    pub fn pose(&mut self, t_ns: i64, angles: (f64, f64)) {
        if self.wants_pose() {
            self.take_pose(t_ns, angles);
        }
    }

    /// Ends the pass, and returns what aligning found; the output pass's last samples are
    /// ready after it.
    pub fn end_pass(&mut self) -> AlignReport {
        let Some(aligner) = self.aligner.take() else {
            return AlignReport::default();
        };
        let report = aligner.finish(&mut |i| self.instant(i));
        self.after_pass();
        report
    }

    /// The next fused sample of the output pass, if one is ready.
    pub fn pop(&mut self) -> Option<FusedSample> {
        self.ready.pop_front()
    }

    /// Time of the next fused sample ready \[ns\], if any.
    pub fn next_time(&self) -> Option<i64> {
        self.ready.front().map(|f| f.t_ns)
    }

    /// The report, after an output pass: what aligning found (`alignment`, as the pass gave
    /// it), the segments left out, each IMU's quality.
    pub fn report(&self, alignment: AlignReport) -> Result<FuseReport, FuseError> {
        if self.after.samples() == 0 {
            return Err(FuseError::Config("no segment long enough to fuse".into()));
        }
        let mut report = self.chain.report(alignment);
        report.warnings.extend(self.warnings.iter().cloned());
        report.passes = self.passes;
        self.after.finish(&self.chain, &mut report);
        Ok(report)
    }

    /// Takes the next instant of the clock; with the attitude from the poses, it waits until
    /// the poses around it are in.
    fn instant(&mut self, i: Instant<'_>) {
        if self.chain.attitude_from_pose() && (!self.waiting.is_empty() || !self.poses.ready(i.t_ns)) {
            self.waiting.push_back(Waiting {
                t_ns: i.t_ns,
                gyro: i.gyro.to_vec(),
                accel: i.accel.to_vec(),
                filled: i.filled,
                usable: i.usable,
                starts_segment: i.starts_segment,
            });
            return;
        }
        self.take(i);
    }

    /// Takes the instants waiting for poses that are in now.
    fn take_waiting(&mut self) {
        while let Some(w) = self.waiting.front() {
            if !self.poses.ready(w.t_ns) {
                return;
            }
            let w = self.waiting.pop_front().expect("a front");
            self.take(Instant {
                t_ns: w.t_ns,
                gyro: &w.gyro,
                accel: &w.accel,
                filled: w.filled,
                usable: w.usable,
                starts_segment: w.starts_segment,
            });
        }
    }

    fn take(&mut self, i: Instant<'_>) {
        if !i.usable || i.starts_segment {
            self.end_segment();
        }
        if i.starts_segment {
            self.held = Some(Held::new(self.segments, self.plan.imus.len()));
            self.segments += 1;
        }
        if let (true, Some(h)) = (i.usable, self.held.as_mut()) {
            h.push(&i);
        }
        self.run_due_blocks();
    }

    fn take_pose(&mut self, t_ns: i64, angles: (f64, f64)) {
        self.poses.t_ns.push_back(t_ns);
        self.poses.angles.push_back(angles);
        self.poses.read += 1;
        self.take_waiting();
    }

    /// Runs the blocks of the held segment whose samples are all in.
    fn run_due_blocks(&mut self) {
        while let Some(h) = &self.held {
            if h.len() < h.next_core + self.core + self.reach {
                return;
            }
            self.run_block(false);
        }
    }

    /// Runs the next block of the held segment: `last`, the rest of it.
    fn run_block(&mut self, last: bool) {
        let Some(h) = self.held.as_mut() else { return };
        let len = h.len();
        let a = h.next_core;
        let whole = last && a == 0;
        let b = if last { len } else { a + self.core };
        let (w0, w1) = (a.saturating_sub(self.reach), (b + self.reach).min(len));
        if self.totals.len() <= h.number {
            self.totals.resize(h.number + 1, Totals::default());
        }
        let gather = self.gathers.first().copied();
        let r = |x: usize| x - h.start;
        let pose = if self.chain.attitude_from_pose() {
            Some(self.poses.around(h.t_ns[r(w0)], h.t_ns[r(w1) - 1]))
        } else {
            None
        };
        let window = Window {
            t_ns: &h.t_ns[r(w0)..r(w1)],
            gyro: h.gyro.iter().map(|g| &g[r(w0)..r(w1)]).collect(),
            accel: h.accel.iter().map(|x| &x[r(w0)..r(w1)]).collect(),
            filled: &h.filled[r(w0)..r(w1)],
            offset: w0,
            whole,
            pose,
        };
        let core = a - w0..b - w0;
        let totals = &self.totals[h.number];
        match gather {
            // A segment fused whole waits for the output pass.
            Some(_) if whole => {}
            Some(g) => {
                self.chain
                    .run(&window, core, totals, &mut h.carry, Some((g, &mut self.sums)));
                self.blocked_any = true;
            }
            None => {
                if let Some(s) = self.chain.run(&window, core, totals, &mut h.carry, None) {
                    let ready = &mut self.ready;
                    self.after.take(&self.chain, s, |f| ready.push_back(f));
                }
            }
        }
        h.next_core = b;
        h.drop_before(b.saturating_sub(self.reach));
        if let Some(&t) = h.t_ns.first() {
            self.poses.drop_before(t);
        }
    }

    fn end_segment(&mut self) {
        let Some(h) = &self.held else { return };
        let (len, number) = (h.len(), h.number);
        match self.chain.too_short(len) {
            Some(w) if !self.gathering() => self.warnings.push(w),
            Some(_) => {}
            None => {
                let blocked = h.next_core > 0;
                self.run_block(true);
                if let (Some(g), true) = (self.gathers.first(), blocked) {
                    self.sums.settle(*g, &mut self.totals[number]);
                }
                if !self.gathering() {
                    let ready = &mut self.ready;
                    self.after.end_segment(|f| ready.push_back(f));
                }
            }
        }
        self.sums = Sums::default();
        self.held = None;
    }

    fn after_pass(&mut self) {
        self.poses.ended = true;
        self.take_waiting();
        self.end_segment();
        if self.gathering() {
            self.gathers.remove(0);
            if !self.blocked_any {
                // Every segment fits one block: nothing to gather.
                self.gathers.clear();
            }
        }
        self.segments = 0;
        self.blocked_any = false;
        self.passes += 1;
        self.poses = Poses {
            total: self.poses.total,
            ..Default::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuse::filter::BiasRemoval;
    use crate::fuse::fusion::Method;
    use crate::fuse::{fuse_offline, AttitudeSource, ImuSeries, PoseTrack};
    use crate::simulate::imu::ImuNoise;
    use nalgebra::Matrix3;

    const MS: i64 = 1_000_000;

    /// Four IMUs on a rig in a moving vessel's motion (sums of sines in every axis), sampled at
    /// 20 Hz with a little timestamp jitter, a dropped sample, a bridged and an unbridged gap,
    /// and a pose track at 10 Hz.
    fn record(seconds: f64) -> (Vec<Mounting>, Vec<ImuSeries>, PoseTrack) {
        let levers = [
            Vector3::new(1.0, 0.2, -0.1),
            Vector3::new(-1.0, 0.3, 0.0),
            Vector3::new(0.1, -0.4, 0.2),
            Vector3::new(0.5, 0.5, -0.3),
        ];
        let mounting: Vec<Mounting> = levers
            .iter()
            .enumerate()
            .map(|(i, l)| Mounting {
                id: format!("{i}"),
                sensor_to_body: if i == 1 {
                    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
                } else {
                    Matrix3::identity()
                },
                lever: *l,
                noise: ImuNoise::thesis(),
            })
            .collect();
        let n = (seconds * 20.0) as i64;
        let mut t: Vec<i64> = (0..n)
            .map(|k| 5_000 * MS + k * 50 * MS + (k * 7919 % 5) * MS)
            .collect();
        t.remove(n as usize / 3); // one lost sample: bridged
        t.drain(n as usize / 2..n as usize / 2 + 40); // two seconds: a new segment
        let wave = |s: f64, c: usize, i: usize| {
            0.02 * (s * (0.7 + 0.1 * c as f64) + i as f64).sin()
                + 0.004 * (s * 2.9 + c as f64).cos()
                + 1e-3 * c as f64
        };
        let series = (0..4)
            .map(|i| ImuSeries {
                id: format!("{i}"),
                gyro: t
                    .iter()
                    .map(|&x| {
                        let s = x as f64 * 1e-9;
                        [wave(s, 0, i), wave(s, 1, i), wave(s, 2, i)]
                    })
                    .collect(),
                accel: t
                    .iter()
                    .map(|&x| {
                        let s = x as f64 * 1e-9;
                        [3.0 * wave(s, 1, i), 2.0 * wave(s, 2, i), -9.81 + wave(s, 0, i)]
                    })
                    .collect(),
                t_ns: t.clone(),
            })
            .collect();
        let m = (seconds * 10.0) as i64;
        let pose = PoseTrack {
            t_ns: (0..m).map(|k| 4_990 * MS + k * 100 * MS).collect(),
            angles: (0..m)
                .map(|k| (0.01 * (k as f64 * 0.07).sin(), 0.02 * (k as f64 * 0.05).cos()))
                .collect(),
        };
        (mounting, series, pose)
    }

    /// The record's samples as a file interleaves them: by time, poses among them.
    fn replay(fusion: &mut BlockFusion, series: &[ImuSeries], pose: &PoseTrack) -> AlignReport {
        fusion.begin_pass();
        let pass = fusion;
        let mut next = vec![0usize; series.len()];
        let mut p = 0usize;
        loop {
            let imu = (0..series.len())
                .filter(|&j| next[j] < series[j].t_ns.len())
                .min_by_key(|&j| series[j].t_ns[next[j]]);
            let t_imu = imu.map(|j| series[j].t_ns[next[j]]);
            match (imu, t_imu) {
                (_, Some(t)) if p < pose.t_ns.len() && pose.t_ns[p] <= t => {
                    pass.pose(pose.t_ns[p], pose.angles[p]);
                    p += 1;
                }
                (Some(j), Some(_)) => {
                    let k = next[j];
                    pass.imu(j, series[j].t_ns[k], series[j].gyro[k], series[j].accel[k]);
                    next[j] += 1;
                }
                _ if p < pose.t_ns.len() => {
                    pass.pose(pose.t_ns[p], pose.angles[p]);
                    p += 1;
                }
                _ => break,
            }
        }
        pass.end_pass()
    }

    fn plan_of(series: &[ImuSeries], max_gap_s: f64) -> ClockPlan {
        let scans: Vec<ImuScan> = series
            .iter()
            .map(|s| {
                let mut scan = ImuScan::new(&s.id);
                for k in 0..s.t_ns.len() {
                    scan.push(s.t_ns[k], &s.gyro[k], &s.accel[k]);
                }
                scan
            })
            .collect();
        ClockPlan::from_scans(&scans, max_gap_s)
            .unwrap()
            .expect("in order")
    }

    #[test]
    fn blocks_give_the_whole_record_fusion_within_rounding() {
        let (mounting, series, pose) = record(1500.0);
        // What each pass gathers: gyro means, attitude trend, y means, velocity trend, mean of
        // ω × v, as the settings need them.
        for (bias, attitude, method, out_rate, gathers) in [
            (
                BiasRemoval::Mean,
                AttitudeSource::Gyros,
                Method::GyroAided,
                None,
                5,
            ),
            (
                BiasRemoval::Mean,
                AttitudeSource::Pose,
                Method::GyroAided,
                Some(8.0),
                4,
            ),
            (
                BiasRemoval::Window(20.0),
                AttitudeSource::Gyros,
                Method::Thesis,
                None,
                2,
            ),
            (
                BiasRemoval::None,
                AttitudeSource::Pose,
                Method::GyroAided,
                None,
                0,
            ),
        ] {
            let cfg = FuseConfig {
                bias,
                attitude,
                method,
                output_rate_hz: out_rate,
                cutoff_hz: Some(3.0),
                ..Default::default()
            };
            let whole = fuse_offline(series.clone(), &mounting, Some(&pose), &cfg).unwrap();
            let plan = plan_of(&series, cfg.max_gap_s);
            let mut fusion = BlockFusion::new(&mounting, &cfg, plan, pose.t_ns.len(), 1).unwrap();
            let mut passes = 0;
            while fusion.gathering() {
                replay(&mut fusion, &series, &pose);
                passes += 1;
            }
            let alignment = replay(&mut fusion, &series, &pose);
            let mut got = Vec::new();
            while let Some(f) = fusion.pop() {
                got.push(f);
            }
            let report = fusion.report(alignment).unwrap();
            assert_eq!(passes, gathers, "{cfg:?}");
            // The residual statistics are sums over the record: equal to rounding (the thesis'
            // method fits exactly, its residuals are rounding themselves, ~1e-16 m/s²).
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs() + 1e-14;
            for (q, w) in report.imus.iter().zip(&whole.report.imus) {
                assert_eq!((q.flagged, &q.id), (w.flagged, &w.id));
                assert!(close(q.residual_rms, w.residual_rms), "{q:?} {w:?}");
                let (a, b) = (
                    q.others_without_rms.unwrap_or(0.0),
                    w.others_without_rms.unwrap_or(0.0),
                );
                assert!(close(a, b), "{q:?} {w:?}");
            }
            assert_eq!(report.passes, gathers + 1);
            let without_quality = |r: &FuseReport| FuseReport {
                imus: Vec::new(),
                passes: 1,
                ..r.clone()
            };
            assert_eq!(
                without_quality(&report),
                without_quality(&whole.report),
                "{cfg:?}"
            );
            assert_eq!(got.len(), whole.t_ns.len(), "{cfg:?}");
            let rms = (whole.a.iter().map(|a| a.norm_squared()).sum::<f64>() / whole.a.len() as f64).sqrt();
            let mut worst = 0.0f64;
            for (k, f) in got.iter().enumerate() {
                assert_eq!(f.t_ns, whole.t_ns[k]);
                assert_eq!(f.filled, whole.filled[k]);
                worst = worst
                    .max((f.a - whole.a[k]).norm())
                    .max((f.alpha - whole.alpha[k]).norm())
                    .max((f.omega - whole.omega[k]).norm());
            }
            eprintln!("{cfg:?}: {passes} passes, worst {worst:.2e}, rms {rms:.2e}");
            // Rounding: the whole-record computation's moving means difference running sums
            // over the segment (n samples), whose rounding grows as n·ε; the blocks' sums are
            // shorter. Everything else (the filters' edge transients, e⁻⁴⁰) is far below.
            let n = whole.t_ns.len() as f64 / 2.0;
            assert!(worst < 64.0 * n * f64::EPSILON * rms, "{cfg:?}: {worst:e}");
        }
    }
}
