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

use std::ops::Range;

use nalgebra::Vector3;
use serde::Serialize;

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
        .filter(|&k| s.gyro[k].iter().chain(&s.accel[k]).all(|v| v.is_finite()))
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
    let mut diffs: Vec<i64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    diffs.sort_unstable();
    let dt_ns = diffs[diffs.len() / 2].max(1);
    timing.rate_hz = 1e9 / dt_ns as f64;
    Ok(Clean {
        gyro: idx.iter().map(|&k| Vector3::from(s.gyro[k])).collect(),
        accel: idx.iter().map(|&k| Vector3::from(s.accel[k])).collect(),
        t,
        dt_ns,
        timing,
    })
}

/// Aligns the IMUs; `max_gap_s` is the longest gap bridged by interpolation.
pub fn align(series: &[ImuSeries], max_gap_s: f64) -> Result<Aligned, AlignError> {
    if series.is_empty() {
        return Err(AlignError::NoImus);
    }
    let mut imus = series.iter().map(clean).collect::<Result<Vec<_>, _>>()?;
    let max_gap_ns = (max_gap_s * 1e9).round() as i64;
    let matched = imus.iter().all(|c| c.t == imus[0].t);
    let dt_ns = imus.iter().map(|c| c.dt_ns).min().unwrap_or(1);
    let clock = if matched {
        clock_from_shared(&imus[0].t, dt_ns, max_gap_ns)
    } else {
        let start = imus.iter().map(|c| c.t[0]).max().unwrap_or(0);
        let end = imus.iter().map(|c| *c.t.last().unwrap_or(&0)).min().unwrap_or(0);
        if end <= start {
            let a = imus
                .iter()
                .min_by_key(|c| c.t.last().copied())
                .map(|c| c.timing.id.clone());
            let b = imus.iter().max_by_key(|c| c.t[0]).map(|c| c.timing.id.clone());
            return Err(AlignError::NoOverlap {
                a: a.unwrap_or_default(),
                b: b.unwrap_or_default(),
            });
        }
        let n = ((end - start) / dt_ns) as usize + 1;
        (0..n).map(|k| start + k as i64 * dt_ns).collect()
    };
    let n = clock.len();
    let mut out = Aligned {
        t_ns: clock,
        filled: vec![false; n],
        ..Default::default()
    };
    let mut usable = vec![true; n];
    let mut max_skew_ns = 0i64;
    for c in &mut imus {
        let (g, a, skew) = resample(c, &out.t_ns, max_gap_ns, &mut out.filled, &mut usable);
        max_skew_ns = max_skew_ns.max(skew);
        out.gyro.push(g);
        out.accel.push(a);
    }
    out.segments = segments(&usable, &out.t_ns, dt_ns);
    let t0 = out.t_ns.first().copied().unwrap_or(0);
    out.report = AlignReport {
        matched,
        rate_hz: 1e9 / dt_ns as f64,
        max_skew_s: max_skew_ns as f64 * 1e-9,
        imus: imus.into_iter().map(|c| c.timing).collect(),
        segments: out
            .segments
            .iter()
            .map(|r| {
                (
                    (out.t_ns[r.start] - t0) as f64 * 1e-9,
                    (out.t_ns[r.end - 1] - t0) as f64 * 1e-9,
                )
            })
            .collect(),
    };
    Ok(out)
}

/// Whether a gap of `gap` between two samples is bridged: up to `max_gap` with half a nominal
/// interval `dt` of tolerance for jittering timestamps.
fn bridgeable(gap: i64, dt_ns: i64, max_gap_ns: i64) -> bool {
    gap <= max_gap_ns + dt_ns / 2
}

/// The shared timestamps, with instants at the nominal interval added inside bridgeable gaps.
fn clock_from_shared(t: &[i64], dt_ns: i64, max_gap_ns: i64) -> Vec<i64> {
    let mut clock = Vec::with_capacity(t.len());
    for w in t.windows(2) {
        clock.push(w[0]);
        let gap = w[1] - w[0];
        if gap * 2 > dt_ns * 3 && bridgeable(gap, dt_ns, max_gap_ns) {
            let steps = (gap as f64 / dt_ns as f64).round() as i64;
            for k in 1..steps {
                clock.push(w[0] + gap * k / steps);
            }
        }
    }
    clock.push(*t.last().expect("two samples"));
    clock
}

/// Linear interpolation of one IMU onto `clock`; marks instants that fall in a bridged gap as
/// filled and instants in a gap too long (or outside the IMU's span) as unusable. Returns the
/// resampled values and the largest distance to a real sample.
fn resample(
    c: &mut Clean,
    clock: &[i64],
    max_gap_ns: i64,
    filled: &mut [bool],
    usable: &mut [bool],
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>, i64) {
    let mut g = Vec::with_capacity(clock.len());
    let mut a = Vec::with_capacity(clock.len());
    let mut j = 0usize; // c.t[j] <= t < c.t[j + 1]
    let mut max_skew = 0i64;
    for (k, &t) in clock.iter().enumerate() {
        while j + 2 < c.t.len() && c.t[j + 1] <= t {
            j += 1;
        }
        let (t0, t1) = (c.t[j], c.t[j + 1]);
        if t < t0 || t > t1 {
            usable[k] = false;
            g.push(Vector3::zeros());
            a.push(Vector3::zeros());
            continue;
        }
        let gap = t1 - t0;
        if gap * 2 > c.dt_ns * 3 {
            if !bridgeable(gap, c.dt_ns, max_gap_ns) {
                usable[k] = false;
            } else if t != t0 && t != t1 {
                filled[k] = true;
            }
        } else {
            max_skew = max_skew.max((t - t0).min(t1 - t));
        }
        let w = (t - t0) as f64 / gap as f64;
        g.push(c.gyro[j] * (1.0 - w) + c.gyro[j + 1] * w);
        a.push(c.accel[j] * (1.0 - w) + c.accel[j + 1] * w);
    }
    for w in c.t.windows(2) {
        let gap = w[1] - w[0];
        if gap * 2 > c.dt_ns * 3 {
            c.timing.longest_gap_s = c.timing.longest_gap_s.max(gap as f64 * 1e-9);
            if !bridgeable(gap, c.dt_ns, max_gap_ns) {
                c.timing.gaps_split += 1;
            } else {
                c.timing.gaps_bridged += 1;
                c.timing.samples_filled += clock.iter().filter(|&&t| t > w[0] && t < w[1]).count();
            }
        }
    }
    (g, a, max_skew)
}

/// Maximal runs of usable instants without a break of the clock (a gap left unbridged).
fn segments(usable: &[bool], clock: &[i64], dt_ns: i64) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for (k, &u) in usable.iter().enumerate() {
        if let Some(s) = start {
            if k > 0 && (clock[k] - clock[k - 1]) * 2 > dt_ns * 3 {
                out.push(s..k);
                start = None;
            }
        }
        match (u, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                out.push(s..k);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(s..usable.len());
    }
    out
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
