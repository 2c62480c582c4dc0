//! Time alignment of several IMUs onto one clock, and what is wrong with their timestamps.
//!
//! Each IMU's samples are cleaned first: samples with a non-finite value are taken out
//! (counted), samples are put in time order (counted), a repeated timestamp keeps its first
//! sample (counted). Then:
//! - IMUs sampled together (the same timestamps after cleaning) are matched sample by sample;
//! - otherwise every IMU is interpolated linearly onto a uniform clock at the fastest IMU's
//!   rate over the span they share, and the largest skew (distance from a clock instant to the
//!   nearest real sample of an IMU) is reported.
//!
//! A gap (no sample for more than 1.5 nominal intervals) up to `max_gap_s` long, give or take
//! half a nominal interval of timestamp jitter, is bridged by linear interpolation and the
//! samples in it are flagged (so one lost sample of a 20 Hz logger, a 0.1 s gap whose stamps
//! jitter by a few ms, is bridged at the default 0.1 s); a longer gap ends a segment, and
//! nothing is produced inside it. Nothing is dropped silently: every change is in the report.

pub mod clock;

use std::ops::Range;

use nalgebra::Vector3;
use serde::Serialize;

pub use clock::{Aligner, ClockPlan, ImuScan, Instant, NotIncreasing, SampleClock};

/// The samples of one IMU as read: time \[ns\], angular velocity [rad/s] and specific force
/// [m/s²] in its sensor frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImuSeries {
    /// The IMU's id in the rig; its channel is `/imu/<id>`.
    pub id: String,
    /// Time of each sample \[ns\], as read (possibly out of order, repeated or with gaps).
    pub t_ns: Vec<i64>,
    /// Angular velocity of each sample in {s} \[rad/s\].
    pub gyro: Vec<[f64; 3]>,
    /// Specific force of each sample in {s} \[m/s²\].
    pub accel: Vec<[f64; 3]>,
}

/// What cleaning and aligning did to one IMU.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ImuTiming {
    /// The IMU's id in the rig.
    pub id: String,
    /// Samples as read, before cleaning.
    pub samples: usize,
    /// Nominal rate, from the median interval of the cleaned samples \[Hz\].
    pub rate_hz: f64,
    /// Samples taken out for a NaN or infinite value.
    pub non_finite: usize,
    /// Samples with an earlier time than the sample before them, sorted into place.
    pub out_of_order: usize,
    /// Samples taken out for repeating an earlier timestamp (the first is kept).
    pub duplicate_times: usize,
    /// Gaps bridged by interpolation, and the samples filled in them.
    pub gaps_bridged: usize,
    /// Clock instants inside the bridged gaps, filled by interpolation and flagged.
    pub samples_filled: usize,
    /// Gaps too long to bridge (each ends a segment).
    pub gaps_split: usize,
    /// Longest gap, bridged or not \[s\]; 0 when no interval exceeds 1.5 nominal ones.
    pub longest_gap_s: f64,
}

/// How the IMUs were put on one clock.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct AlignReport {
    /// Matched sample by sample (true) or resampled onto one clock (false).
    pub matched: bool,
    /// Rate of the common clock, the fastest IMU's nominal rate \[Hz\].
    pub rate_hz: f64,
    /// Largest distance from a clock instant to the nearest real sample of any IMU \[s\].
    pub max_skew_s: f64,
    /// What cleaning and aligning did to each IMU, in rig order.
    pub imus: Vec<ImuTiming>,
    /// Contiguous stretches of the clock, as (start, end) times \[s\] from the first sample.
    pub segments: Vec<(f64, f64)>,
}

impl AlignReport {
    /// One line per thing a person should know about (empty when all was clean).
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        for t in &self.imus {
            let mut parts = Vec::new();
            if t.non_finite > 0 {
                parts.push(format!(
                    "{} samples with NaN or infinite values taken out",
                    t.non_finite
                ));
            }
            if t.out_of_order > 0 {
                parts.push(format!("{} samples out of time order, sorted", t.out_of_order));
            }
            if t.duplicate_times > 0 {
                parts.push(format!(
                    "{} repeated timestamps, first sample kept",
                    t.duplicate_times
                ));
            }
            if t.gaps_bridged > 0 {
                parts.push(format!(
                    "{} gaps bridged by interpolation ({} samples filled, flagged)",
                    t.gaps_bridged, t.samples_filled
                ));
            }
            if t.gaps_split > 0 {
                parts.push(format!(
                    "{} gaps too long to bridge (longest {:.3} s): output split there",
                    t.gaps_split, t.longest_gap_s
                ));
            }
            if !parts.is_empty() {
                out.push(format!("/imu/{}: {}", t.id, parts.join("; ")));
            }
        }
        out
    }
}

/// All IMUs on one clock. Vectors are indexed \[imu\]\[sample\].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Aligned {
    /// The common clock \[ns\].
    pub t_ns: Vec<i64>,
    /// Angular velocity of each IMU on the clock, still in its {s} \[rad/s\] (zero where unusable).
    pub gyro: Vec<Vec<Vector3<f64>>>,
    /// Specific force of each IMU on the clock, still in its {s} \[m/s²\] (zero where unusable).
    pub accel: Vec<Vec<Vector3<f64>>>,
    /// Whether any IMU's value at that instant was interpolated across a gap.
    pub filled: Vec<bool>,
    /// Index ranges of the contiguous segments of `t_ns`.
    pub segments: Vec<Range<usize>>,
    /// What cleaning and aligning did.
    pub report: AlignReport,
}

/// Why the IMUs cannot be put on one clock.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AlignError {
    /// An IMU has fewer than two samples left after cleaning.
    #[error("/imu/{id}: {samples} samples, {usable} of them usable; fusion needs at least two")]
    TooShort {
        /// The IMU's id.
        id: String,
        /// Its samples as read.
        samples: usize,
        /// Its samples left after cleaning.
        usable: usize,
    },
    /// One IMU's samples end before another's begin, so there is no span to resample over.
    #[error("the IMUs share no time span (imu {a} ends before imu {b} starts)")]
    NoOverlap {
        /// The IMU whose samples end first.
        a: String,
        /// The IMU whose samples start last.
        b: String,
    },
    /// No IMU series was given.
    #[error("no IMU channels to fuse")]
    NoImus,
}

/// A cleaned IMU: strictly increasing times, finite values.
struct Clean {
    t: Vec<i64>,
    gyro: Vec<Vector3<f64>>,
    accel: Vec<Vector3<f64>>,
    dt_ns: i64,
    timing: ImuTiming,
}

fn clean(s: &ImuSeries) -> Result<Clean, AlignError> {
    let mut timing = ImuTiming {
        id: s.id.clone(),
        samples: s.t_ns.len(),
        ..Default::default()
    };
    let mut idx: Vec<usize> = (0..s.t_ns.len())
        .filter(|&k| clock::finite_sample(&s.gyro[k], &s.accel[k]))
        .collect();
    timing.non_finite = s.t_ns.len() - idx.len();
    timing.out_of_order = idx.windows(2).filter(|w| s.t_ns[w[1]] < s.t_ns[w[0]]).count();
    idx.sort_by_key(|&k| s.t_ns[k]); // stable: the first of equal times stays first
    let before = idx.len();
    idx.dedup_by_key(|k| s.t_ns[*k]);
    timing.duplicate_times = before - idx.len();
    if idx.len() < 2 {
        return Err(AlignError::TooShort {
            id: s.id.clone(),
            samples: s.t_ns.len(),
            usable: idx.len(),
        });
    }
    let t: Vec<i64> = idx.iter().map(|&k| s.t_ns[k]).collect();
    let mut clock = SampleClock::default();
    for &v in &t {
        clock.push(v).expect("sorted without repeats");
    }
    let dt_ns = clock.median_ns().expect("two samples").max(1);
    timing.rate_hz = 1e9 / dt_ns as f64;
    Ok(Clean {
        gyro: idx.iter().map(|&k| Vector3::from(s.gyro[k])).collect(),
        accel: idx.iter().map(|&k| Vector3::from(s.accel[k])).collect(),
        t,
        dt_ns,
        timing,
    })
}

/// Aligns the IMUs of a whole record; `max_gap_s` is the longest gap bridged by
/// interpolation. The samples are cleaned (sorted, repeated times and non-finite values taken
/// out), then put on the clock by the same [`Aligner`] that aligns a record as it is read.
pub fn align(series: &[ImuSeries], max_gap_s: f64) -> Result<Aligned, AlignError> {
    if series.is_empty() {
        return Err(AlignError::NoImus);
    }
    let imus = series.iter().map(clean).collect::<Result<Vec<_>, _>>()?;
    let matched = imus.iter().all(|c| c.t == imus[0].t);
    let plan = ClockPlan::new(
        imus.iter()
            .map(|c| (c.dt_ns, (c.t[0], c.t[c.t.len() - 1]), c.timing.clone()))
            .collect(),
        matched,
        max_gap_s,
    )?;
    let mut aligner = Aligner::new(plan);
    let mut out = Aligned {
        gyro: vec![Vec::new(); imus.len()],
        accel: vec![Vec::new(); imus.len()],
        ..Default::default()
    };
    let mut open: Option<usize> = None;
    let mut collect = |i: Instant<'_>| {
        let k = out.t_ns.len();
        if let (true, Some(s)) = (!i.usable || i.starts_segment, open) {
            out.segments.push(s..k);
            open = None;
        }
        if i.starts_segment {
            open = Some(k);
        }
        out.t_ns.push(i.t_ns);
        for (j, (g, a)) in i.gyro.iter().zip(i.accel).enumerate() {
            out.gyro[j].push(*g);
            out.accel[j].push(*a);
        }
        out.filled.push(i.filled);
    };
    // The IMUs' samples merged in time order, as a recording interleaves them.
    let mut next = vec![0usize; imus.len()];
    while let Some(j) = (0..imus.len())
        .filter(|&j| next[j] < imus[j].t.len())
        .min_by_key(|&j| imus[j].t[next[j]])
    {
        let (c, k) = (&imus[j], next[j]);
        aligner.push(j, c.t[k], c.gyro[k], c.accel[k], &mut collect);
        next[j] += 1;
    }
    let report = aligner.finish(&mut collect);
    if let Some(s) = open {
        out.segments.push(s..out.t_ns.len());
    }
    out.report = report;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(id: &str, t_ns: Vec<i64>) -> ImuSeries {
        let f = |t: i64| {
            let s = t as f64 * 1e-9;
            [s.sin(), 2.0 * s, -s]
        };
        ImuSeries {
            id: id.into(),
            gyro: t_ns.iter().map(|&t| f(t)).collect(),
            accel: t_ns.iter().map(|&t| f(t)).collect(),
            t_ns,
        }
    }

    const MS: i64 = 1_000_000;

    #[test]
    fn imus_sampled_together_are_matched_exactly() {
        let t: Vec<i64> = (0..100).map(|k| k * 10 * MS).collect();
        let a = align(&[series("a", t.clone()), series("b", t.clone())], 0.1).unwrap();
        assert!(a.report.matched);
        assert_eq!(a.t_ns, t);
        assert_eq!(a.report.max_skew_s, 0.0);
        assert_eq!(a.segments, vec![0..100]);
        assert!(a.report.warnings().is_empty());
    }

    #[test]
    fn offset_clocks_are_resampled_and_the_skew_reported() {
        let t: Vec<i64> = (0..100).map(|k| k * 10 * MS).collect();
        let shifted: Vec<i64> = t.iter().map(|v| v + 3 * MS).collect();
        let a = align(&[series("a", t), series("b", shifted)], 0.1).unwrap();
        assert!(!a.report.matched);
        assert!(
            (a.report.max_skew_s - 0.003).abs() < 1e-9,
            "{}",
            a.report.max_skew_s
        );
        // Linear in time channels (2s, −s) are interpolated exactly.
        for (k, &t) in a.t_ns.iter().enumerate() {
            let s = t as f64 * 1e-9;
            assert!((a.gyro[1][k].y - 2.0 * s).abs() < 1e-12);
        }
    }

    #[test]
    fn faults_are_counted_never_dropped_silently() {
        let mut t: Vec<i64> = (0..200).map(|k| k * 10 * MS).collect();
        t.swap(10, 11); // out of order
        t[20] = t[19]; // repeated timestamp (sample 20's own time is then missing: a short gap)
        t.drain(50..55); // a 60-ms gap: bridged
        t.drain(100..150); // a 0.5 s gap: split
        let mut s = series("a", t);
        s.accel[5][1] = f64::NAN;
        let a = align(&[s], 0.1).unwrap();
        let timing = &a.report.imus[0];
        assert_eq!(timing.non_finite, 1);
        assert_eq!(timing.out_of_order, 1);
        assert_eq!(timing.duplicate_times, 1);
        assert_eq!(timing.gaps_split, 1);
        assert!(timing.gaps_bridged >= 2, "{timing:?}");
        assert_eq!(a.segments.len(), 2);
        assert!(a.filled.iter().filter(|f| **f).count() >= 5);
        assert_eq!(a.report.warnings().len(), 1);
        // Filled values are the linear interpolation of their neighbours.
        let k = a.t_ns.iter().position(|&t| t == 52 * 10 * MS).unwrap();
        assert!(a.filled[k]);
        assert!((a.gyro[0][k].y - 2.0 * 0.52).abs() < 1e-12);
    }

    #[test]
    fn no_overlap_is_an_error() {
        let t: Vec<i64> = (0..10).map(|k| k * 10 * MS).collect();
        let later: Vec<i64> = t.iter().map(|v| v + 1_000 * MS).collect();
        assert!(matches!(
            align(&[series("a", t), series("b", later)], 0.1),
            Err(AlignError::NoOverlap { .. })
        ));
        assert!(align(&[series("a", vec![0])], 0.1).is_err());
    }
}
