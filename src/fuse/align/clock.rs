//! The common clock as a stream: what one pass over a recording's IMU samples says about their
//! timing ([`ImuScan`]), the clock it implies ([`ClockPlan`]), and the IMUs put on that clock
//! sample by sample as they are read ([`Aligner`]), in memory that does not grow with the
//! record's length. [`super::align`] runs the same aligner over a whole record held in memory,
//! so both give the same instants to the bit.

use std::collections::{BTreeMap, VecDeque};
use std::hash::Hasher;

use nalgebra::Vector3;

use super::{AlignError, AlignReport, ImuTiming};

/// The samples of a channel are not in strictly increasing time order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the samples are not in strictly increasing time order")]
pub struct NotIncreasing;

/// The median interval between a channel's samples, from one pass over their times.
#[derive(Debug, Clone, Default)]
pub struct SampleClock {
    last: Option<i64>,
    /// Count of each interval \[ns\]: the exact median in memory of the distinct intervals only.
    intervals: BTreeMap<i64, u64>,
    count: u64,
}

impl SampleClock {
    /// Takes the next sample time \[ns\]; times must increase strictly.
    pub fn push(&mut self, t_ns: i64) -> Result<(), NotIncreasing> {
        if let Some(last) = self.last {
            if t_ns <= last {
                return Err(NotIncreasing);
            }
            // Saturating: a damaged file may hold any 64-bit time.
            *self.intervals.entry(t_ns.saturating_sub(last)).or_insert(0) += 1;
            self.count += 1;
        }
        self.last = Some(t_ns);
        Ok(())
    }

    /// The median interval \[ns\] (the upper one of an even count), or `None` below two samples.
    pub fn median_ns(&self) -> Option<i64> {
        let mid = self.count / 2;
        let mut seen = 0;
        for (&d, &n) in &self.intervals {
            seen += n;
            if seen > mid {
                return Some(d);
            }
        }
        None
    }
}

/// Whether an IMU sample's values are all finite (a NaN or infinite one is taken out).
pub(crate) fn finite_sample(gyro: &[f64; 3], accel: &[f64; 3]) -> bool {
    gyro.iter().chain(accel).all(|v| v.is_finite())
}

/// Two samples further apart than 1.5 nominal intervals `dt_ns` are the two sides of a gap.
pub(crate) fn is_gap(interval_ns: i64, dt_ns: i64) -> bool {
    interval_ns.saturating_mul(2) > dt_ns.saturating_mul(3)
}

/// Whether a gap of `gap_ns` between two samples is bridged: up to `max_gap_ns` with half a
/// nominal interval `dt_ns` of tolerance for jittering timestamps.
pub(crate) fn bridgeable(gap_ns: i64, dt_ns: i64, max_gap_ns: i64) -> bool {
    gap_ns <= max_gap_ns.saturating_add(dt_ns / 2)
}

/// What one pass over an IMU's samples as read says about their timing: the counts cleaning
/// reports, the nominal interval, the span, and a hash of the cleaned times (IMUs with equal
/// hashes and counts were sampled together).
#[derive(Debug, Clone)]
pub struct ImuScan {
    /// The IMU's id in the rig.
    pub id: String,
    /// Samples as read.
    pub samples: usize,
    /// Samples with a NaN or infinite value.
    pub non_finite: usize,
    /// Finite samples with an earlier time than the finite sample before them.
    pub out_of_order: usize,
    /// Finite samples repeating the latest time so far (the first is kept).
    pub duplicate_times: usize,
    /// Samples kept: finite, each later than the one before.
    pub kept: usize,
    /// Time of the first and the last sample kept \[ns\].
    pub span: Option<(i64, i64)>,
    clock: SampleClock,
    previous: Option<i64>,
    hash: std::collections::hash_map::DefaultHasher,
}

impl ImuScan {
    /// A scan of IMU `id`, before its first sample.
    pub fn new(id: &str) -> Self {
        Self {
            id: id.to_string(),
            samples: 0,
            non_finite: 0,
            out_of_order: 0,
            duplicate_times: 0,
            kept: 0,
            span: None,
            clock: SampleClock::default(),
            previous: None,
            hash: Default::default(),
        }
    }

    /// Takes the next sample as read: its time \[ns\], angular velocity and specific force.
    /// Returns whether the sample is kept (finite and later than every sample before it).
    pub fn push(&mut self, t_ns: i64, gyro: &[f64; 3], accel: &[f64; 3]) -> bool {
        self.samples += 1;
        if !finite_sample(gyro, accel) {
            self.non_finite += 1;
            return false;
        }
        if self.previous.is_some_and(|p| t_ns < p) {
            self.out_of_order += 1;
        }
        self.previous = Some(t_ns);
        match self.span {
            Some((_, last)) if t_ns == last => {
                self.duplicate_times += 1;
                false
            }
            Some((_, last)) if t_ns < last => false,
            _ => {
                let _ = self.clock.push(t_ns);
                self.span = Some((self.span.map_or(t_ns, |s| s.0), t_ns));
                self.hash.write_i64(t_ns);
                self.kept += 1;
                true
            }
        }
    }

    /// The nominal interval: the median of the kept samples' intervals \[ns\].
    pub fn dt_ns(&self) -> Option<i64> {
        self.clock.median_ns().map(|d| d.max(1))
    }

    /// A hash of the kept samples' times.
    pub fn times_hash(&self) -> u64 {
        self.hash.finish()
    }

    /// Whether its samples can be aligned as they are read: in time order, so that the kept
    /// samples are all the finite ones but the repeated times.
    pub fn in_order(&self) -> bool {
        self.out_of_order == 0
    }

    /// The timing report's counts so far (gaps are counted by the aligner).
    pub fn timing(&self) -> Result<ImuTiming, AlignError> {
        let dt_ns = self
            .dt_ns()
            .filter(|_| self.kept >= 2)
            .ok_or(AlignError::TooShort {
                id: self.id.clone(),
                samples: self.samples,
                usable: self.kept,
            })?;
        Ok(ImuTiming {
            id: self.id.clone(),
            samples: self.samples,
            rate_hz: 1e9 / dt_ns as f64,
            non_finite: self.non_finite,
            out_of_order: self.out_of_order,
            duplicate_times: self.duplicate_times,
            ..Default::default()
        })
    }
}

/// The common clock the IMUs go on, decided from what a pass over their timestamps found.
#[derive(Debug, Clone, PartialEq)]
pub struct ClockPlan {
    /// Sampled together (the same timestamps): the clock is the shared timestamps, with
    /// instants at the nominal interval added inside bridgeable gaps. Otherwise a uniform clock
    /// at the fastest IMU's rate over the span all IMUs share.
    pub matched: bool,
    /// Interval of the clock: the fastest IMU's nominal interval \[ns\].
    pub dt_ns: i64,
    /// First and last instant of the uniform clock \[ns\] (unused when matched).
    pub span: (i64, i64),
    /// Longest gap bridged by interpolation \[ns\].
    pub max_gap_ns: i64,
    /// Each IMU's timing so far, in rig order: its nominal interval and cleaning counts.
    pub imus: Vec<(i64, ImuTiming)>,
}

impl ClockPlan {
    /// The clock for IMUs with the nominal intervals, spans and cleaning counts of `imus`
    /// (each `(dt_ns, first, last, timing)`); `matched` when they were sampled together.
    pub fn new(
        imus: Vec<(i64, (i64, i64), ImuTiming)>,
        matched: bool,
        max_gap_s: f64,
    ) -> Result<Self, AlignError> {
        if imus.is_empty() {
            return Err(AlignError::NoImus);
        }
        let dt_ns = imus.iter().map(|c| c.0).min().unwrap_or(1);
        let start = imus.iter().map(|c| c.1 .0).max().unwrap_or(0);
        let end = imus.iter().map(|c| c.1 .1).min().unwrap_or(0);
        if !matched && end <= start {
            let a = imus.iter().min_by_key(|c| c.1 .1).map(|c| c.2.id.clone());
            let b = imus.iter().max_by_key(|c| c.1 .0).map(|c| c.2.id.clone());
            return Err(AlignError::NoOverlap {
                a: a.unwrap_or_default(),
                b: b.unwrap_or_default(),
            });
        }
        Ok(Self {
            matched,
            dt_ns,
            span: (start, end),
            max_gap_ns: (max_gap_s * 1e9).round() as i64,
            imus: imus.into_iter().map(|(dt, _, t)| (dt, t)).collect(),
        })
    }

    /// The plan for the IMUs a pass found in `scans`; `Ok(None)` when one of them is out of
    /// time order (then only sorting the whole record aligns it).
    pub fn from_scans(scans: &[ImuScan], max_gap_s: f64) -> Result<Option<Self>, AlignError> {
        if scans.iter().any(|s| !s.in_order()) {
            return Ok(None);
        }
        let imus = scans
            .iter()
            .map(|s| Ok((s.dt_ns().unwrap_or(1), s.span.unwrap_or_default(), s.timing()?)))
            .collect::<Result<Vec<_>, AlignError>>()?;
        let matched = scans
            .iter()
            .all(|s| s.kept == scans[0].kept && s.times_hash() == scans[0].times_hash());
        Self::new(imus, matched, max_gap_s).map(Some)
    }
}

/// One instant of the common clock with every IMU's value at it.
#[derive(Debug)]
pub struct Instant<'a> {
    /// Time \[ns\].
    pub t_ns: i64,
    /// Each IMU's angular velocity in its {s} \[rad/s\] (zero where unusable).
    pub gyro: &'a [Vector3<f64>],
    /// Each IMU's specific force in its {s} \[m/s²\] (zero where unusable).
    pub accel: &'a [Vector3<f64>],
    /// An IMU's value here was interpolated across a bridged gap.
    pub filled: bool,
    /// Every IMU has a value here.
    pub usable: bool,
    /// The first instant of a segment: usable, after an unusable instant, a break of the clock
    /// (a gap left unbridged) or the record's start.
    pub starts_segment: bool,
}

/// One IMU's samples on their way onto the clock.
#[derive(Debug, Clone)]
struct Cursor {
    dt_ns: i64,
    timing: ImuTiming,
    /// Samples not yet behind the clock: (time, gyro, accel).
    pending: VecDeque<(i64, Vector3<f64>, Vector3<f64>)>,
    last: Option<i64>,
    ended: bool,
    max_skew_ns: i64,
}

impl Cursor {
    /// Whether the value at `t` is decided: a later sample is in, or the IMU has no more.
    fn ready(&self, t: i64) -> bool {
        self.ended || self.pending.back().is_some_and(|s| s.0 > t)
    }

    /// The IMU's value at clock instant `t`, linear between the samples around it (the last two
    /// at the IMU's end), and whether it is usable and filled across a gap.
    fn value_at(&mut self, t: i64, max_gap_ns: i64) -> (Vector3<f64>, Vector3<f64>, bool, bool) {
        while self.pending.len() > 2 && self.pending[1].0 <= t {
            self.pending.pop_front();
        }
        let zero = (Vector3::zeros(), Vector3::zeros(), false, false);
        if self.pending.len() < 2 {
            return zero;
        }
        let ((t0, g0, a0), (t1, g1, a1)) = (self.pending[0], self.pending[1]);
        if t < t0 || t > t1 {
            return zero;
        }
        let gap = t1 - t0;
        let (mut usable, mut filled) = (true, false);
        if is_gap(gap, self.dt_ns) {
            if !bridgeable(gap, self.dt_ns, max_gap_ns) {
                usable = false;
            } else if t != t0 && t != t1 {
                filled = true;
                self.timing.samples_filled += 1;
            }
        } else {
            self.max_skew_ns = self.max_skew_ns.max((t - t0).min(t1 - t));
        }
        let w = (t - t0) as f64 / gap as f64;
        (g0 * (1.0 - w) + g1 * w, a0 * (1.0 - w) + a1 * w, usable, filled)
    }

    /// Takes a kept sample, counting the gap before it.
    fn take(&mut self, t: i64, gyro: Vector3<f64>, accel: Vector3<f64>, max_gap_ns: i64) {
        if let Some(last) = self.last {
            let gap = t - last;
            if is_gap(gap, self.dt_ns) {
                self.timing.longest_gap_s = self.timing.longest_gap_s.max(gap as f64 * 1e-9);
                if bridgeable(gap, self.dt_ns, max_gap_ns) {
                    self.timing.gaps_bridged += 1;
                } else {
                    self.timing.gaps_split += 1;
                }
            }
        }
        self.last = Some(t);
        self.pending.push_back((t, gyro, accel));
    }
}

/// The IMUs put on one clock as their samples are read.
///
/// Give it each IMU's kept samples in time order ([`ImuScan::push`] says which are kept);
/// the IMUs may be interleaved in any way, the aligner holds what one has read ahead of the
/// others. Each clock instant goes to the sink once every IMU's value at it is decided.
#[derive(Debug, Clone)]
pub struct Aligner {
    plan: ClockPlan,
    imus: Vec<Cursor>,
    /// Clock instants not yet given out.
    clock: VecDeque<i64>,
    /// The uniform clock's next instant (not matched).
    next_k: i64,
    previous_instant: Option<i64>,
    in_segment: bool,
    first_instant: Option<i64>,
    segment_start: Option<i64>,
    segment_last: Option<i64>,
    segments: Vec<(f64, f64)>,
    gyro: Vec<Vector3<f64>>,
    accel: Vec<Vector3<f64>>,
}

impl Aligner {
    /// An aligner onto the clock of `plan`.
    pub fn new(plan: ClockPlan) -> Self {
        let n = plan.imus.len();
        let imus = plan
            .imus
            .iter()
            .map(|(dt, timing)| Cursor {
                dt_ns: *dt,
                timing: timing.clone(),
                pending: VecDeque::new(),
                last: None,
                ended: false,
                max_skew_ns: 0,
            })
            .collect();
        Self {
            plan,
            imus,
            clock: VecDeque::new(),
            next_k: 0,
            previous_instant: None,
            in_segment: false,
            first_instant: None,
            segment_start: None,
            segment_last: None,
            segments: Vec::new(),
            gyro: vec![Vector3::zeros(); n],
            accel: vec![Vector3::zeros(); n],
        }
    }

    /// Takes a kept sample of IMU `imu` (rig order) and gives out the instants it decides.
    pub fn push(
        &mut self,
        imu: usize,
        t_ns: i64,
        gyro: Vector3<f64>,
        accel: Vector3<f64>,
        sink: &mut impl FnMut(Instant<'_>),
    ) {
        if self.plan.matched && imu == 0 {
            if let Some(last) = self.imus[0].last {
                self.shared_instants(last, t_ns);
            }
        }
        self.imus[imu].take(t_ns, gyro, accel, self.plan.max_gap_ns);
        if !self.plan.matched {
            self.uniform_instants(t_ns);
        }
        self.give_out(sink);
    }

    /// Ends the samples of every IMU, gives out the remaining instants, and returns what
    /// aligning found.
    pub fn finish(mut self, sink: &mut impl FnMut(Instant<'_>)) -> AlignReport {
        for c in &mut self.imus {
            c.ended = true;
        }
        if self.plan.matched {
            if let Some(last) = self.imus[0].last {
                self.clock.push_back(last);
            }
        } else {
            self.uniform_instants(i64::MAX);
        }
        self.give_out(sink);
        self.close_segment();
        AlignReport {
            matched: self.plan.matched,
            rate_hz: 1e9 / self.plan.dt_ns as f64,
            max_skew_s: self.imus.iter().map(|c| c.max_skew_ns).max().unwrap_or(0) as f64 * 1e-9,
            imus: self.imus.into_iter().map(|c| c.timing).collect(),
            segments: self.segments,
        }
    }

    /// The shared timestamp `t0` of IMU 0, now that the next, `t1`, is known, and the instants
    /// at the nominal interval inside a bridgeable gap between them.
    fn shared_instants(&mut self, t0: i64, t1: i64) {
        let dt = self.plan.dt_ns;
        self.clock.push_back(t0);
        let gap = t1 - t0;
        if is_gap(gap, dt) && bridgeable(gap, dt, self.plan.max_gap_ns) {
            let steps = (gap as f64 / dt as f64).round() as i64;
            for k in 1..steps {
                self.clock.push_back(t0 + gap * k / steps);
            }
        }
    }

    /// The uniform clock's instants up to `until` \[ns\].
    fn uniform_instants(&mut self, until: i64) {
        let (start, end) = self.plan.span;
        let n = (end - start) / self.plan.dt_ns + 1;
        while self.next_k < n {
            let t = start + self.next_k * self.plan.dt_ns;
            if t > until {
                break;
            }
            self.clock.push_back(t);
            self.next_k += 1;
        }
    }

    fn give_out(&mut self, sink: &mut impl FnMut(Instant<'_>)) {
        while let Some(&t) = self.clock.front() {
            if !self.imus.iter().all(|c| c.ready(t)) {
                return;
            }
            self.clock.pop_front();
            let (mut usable, mut filled) = (true, false);
            for (i, c) in self.imus.iter_mut().enumerate() {
                let (g, a, u, f) = c.value_at(t, self.plan.max_gap_ns);
                self.gyro[i] = g;
                self.accel[i] = a;
                usable &= u;
                filled |= f;
            }
            let jump = self
                .previous_instant
                .is_some_and(|p| is_gap(t - p, self.plan.dt_ns));
            if self.in_segment && (jump || !usable) {
                self.close_segment();
            }
            let starts_segment = usable && !self.in_segment;
            if starts_segment {
                self.in_segment = true;
                self.segment_start = Some(t);
            }
            if usable {
                self.segment_last = Some(t);
            }
            self.first_instant.get_or_insert(t);
            self.previous_instant = Some(t);
            sink(Instant {
                t_ns: t,
                gyro: &self.gyro,
                accel: &self.accel,
                filled,
                usable,
                starts_segment,
            });
        }
    }

    fn close_segment(&mut self) {
        if let (true, Some(s), Some(e), Some(t0)) = (
            self.in_segment,
            self.segment_start,
            self.segment_last,
            self.first_instant,
        ) {
            self.segments
                .push(((s - t0) as f64 * 1e-9, (e - t0) as f64 * 1e-9));
        }
        self.in_segment = false;
    }
}

#[cfg(test)]
mod tests {
    use super::super::{align, ImuSeries};
    use super::*;

    const MS: i64 = 1_000_000;

    /// An IMU at `dt` from `start` with jitter, lost samples, a long gap, a repeated time and a
    /// NaN, in time order.
    fn series(id: &str, start: i64, dt: i64, n: i64) -> ImuSeries {
        let mut t: Vec<i64> = (0..n).map(|k| start + k * dt + (k * 37 % 3) * MS).collect();
        t.drain(40..43); // bridged at 0.1 s for 20-ms sampling
        t.drain(200..260); // split
        t[90] = t[89];
        let v = |x: i64| {
            let s = x as f64 * 1e-9;
            [s.sin(), (2.0 * s).cos(), -s]
        };
        let mut s = ImuSeries {
            id: id.into(),
            gyro: t.iter().map(|&x| v(x)).collect(),
            accel: t.iter().map(|&x| v(x + 1)).collect(),
            t_ns: t,
        };
        s.gyro[120][2] = f64::NAN;
        s
    }

    /// The IMUs' samples as read, interleaved with IMU `late` one second behind the others.
    fn as_read(series: &[ImuSeries], late: usize) -> Vec<(usize, usize)> {
        let mut order: Vec<(i64, usize, usize)> = series
            .iter()
            .enumerate()
            .flat_map(|(i, s)| {
                let shift = if i == late { 1_000 * MS } else { 0 };
                (0..s.t_ns.len()).map(move |k| (s.t_ns[k] + shift, i, k))
            })
            .collect();
        order.sort();
        order.into_iter().map(|(_, i, k)| (i, k)).collect()
    }

    fn streamed(series: &[ImuSeries], max_gap_s: f64) -> super::super::Aligned {
        let order = as_read(series, 1);
        let mut scans: Vec<ImuScan> = series.iter().map(|s| ImuScan::new(&s.id)).collect();
        for &(i, k) in &order {
            let s = &series[i];
            scans[i].push(s.t_ns[k], &s.gyro[k], &s.accel[k]);
        }
        let plan = ClockPlan::from_scans(&scans, max_gap_s)
            .unwrap()
            .expect("in order");
        let mut aligner = Aligner::new(plan);
        let mut scans: Vec<ImuScan> = series.iter().map(|s| ImuScan::new(&s.id)).collect();
        let mut out = super::super::Aligned {
            gyro: vec![Vec::new(); series.len()],
            accel: vec![Vec::new(); series.len()],
            ..Default::default()
        };
        let mut sink = |i: Instant<'_>| {
            out.t_ns.push(i.t_ns);
            for (j, g) in i.gyro.iter().enumerate() {
                out.gyro[j].push(*g);
                out.accel[j].push(i.accel[j]);
            }
            out.filled.push(i.filled);
        };
        for &(i, k) in &order {
            let s = &series[i];
            if scans[i].push(s.t_ns[k], &s.gyro[k], &s.accel[k]) {
                aligner.push(i, s.t_ns[k], s.gyro[k].into(), s.accel[k].into(), &mut sink);
            }
        }
        out.report = aligner.finish(&mut sink);
        out
    }

    #[test]
    fn aligning_as_read_gives_the_whole_record_alignment_to_the_bit() {
        // Sampled together (matched), and on offset clocks at two rates (resampled).
        let together = vec![series("a", 0, 20 * MS, 600), series("b", 0, 20 * MS, 600)];
        let apart = vec![
            series("a", 0, 20 * MS, 600),
            series("b", 7 * MS, 20 * MS, 600),
            series("c", 3 * MS, 10 * MS, 1200),
        ];
        for (imus, matched) in [(together, true), (apart, false)] {
            let whole = align(&imus, 0.1).unwrap();
            let got = streamed(&imus, 0.1);
            assert_eq!(whole.report.matched, matched);
            assert_eq!(got.report, whole.report);
            assert_eq!(got.t_ns, whole.t_ns);
            assert_eq!(got.filled, whole.filled);
            for (a, b) in got
                .gyro
                .iter()
                .chain(&got.accel)
                .zip(whole.gyro.iter().chain(&whole.accel))
            {
                let bits = |v: &Vec<Vector3<f64>>| {
                    v.iter()
                        .flat_map(|x| x.iter().map(|c| c.to_bits()))
                        .collect::<Vec<_>>()
                };
                assert_eq!(bits(a), bits(b));
            }
            assert!(whole
                .report
                .imus
                .iter()
                .all(|t| t.gaps_split == 1 && t.duplicate_times == 1));
        }
    }

    #[test]
    fn a_scan_finds_the_median_interval_and_what_keeps_a_record_from_being_read_in_passes() {
        let mut scan = ImuScan::new("a");
        let (ok, nan) = ([0.0; 3], [f64::NAN, 0.0, 0.0]);
        for t in [0, 10, 20, 20, 35, 45] {
            scan.push(t, &ok, &ok);
        }
        assert!(!scan.push(50, &nan, &ok));
        assert_eq!(
            (scan.dt_ns(), scan.duplicate_times, scan.non_finite, scan.kept),
            (Some(10), 1, 1, 5)
        );
        assert!(scan.in_order());
        assert!(!scan.push(30, &ok, &ok));
        assert!(!scan.in_order());
        assert_eq!(ClockPlan::from_scans(&[scan], 0.1).unwrap(), None);
        let mut short = ImuScan::new("b");
        short.push(5, &[0.0; 3], &[0.0; 3]);
        assert!(matches!(
            ClockPlan::from_scans(&[short], 0.1),
            Err(AlignError::TooShort { usable: 1, .. })
        ));
    }
}
