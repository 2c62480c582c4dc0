#[cfg(test)]
#[allow(dead_code, clippy::all)]
mod old {
    use crate::fuse::align::{AlignError, AlignReport, Aligned, ImuSeries, ImuTiming};
    use nalgebra::Vector3;
    use std::ops::Range;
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
pub fn old_align(series: &[ImuSeries], max_gap_s: f64) -> Result<Aligned, AlignError> {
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


}

#[cfg(test)]
mod compare_old {
    use crate::fuse::align::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_streaming_aligner_gives_the_old_alignment_exactly() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for case in 0..400 {
            let n_imu = rng.random_range(1..4);
            let shared = rng.random_bool(0.5);
            let base: i64 = rng.random_range(0..1_000_000_000);
            let dt: i64 = [10_000_000, 50_000_000, 20_000_000][rng.random_range(0..3)];
            let make = |rng: &mut rand_chacha::ChaCha8Rng, off: i64| -> ImuSeries {
                let n = rng.random_range(2..400);
                let mut t: Vec<i64> = (0..n).map(|k| base + off + k as i64 * dt + if rng.random_bool(0.3) { rng.random_range(-dt/4..dt/4) } else { 0 }).collect();
                // drop runs
                for _ in 0..rng.random_range(0..4) {
                    if t.len() < 10 { break; }
                    let a = rng.random_range(0..t.len()-5);
                    let l = rng.random_range(1..(t.len()-a).min(80));
                    t.drain(a..a+l);
                }
                t.sort();
                if rng.random_bool(0.2) && t.len() > 3 { let k = rng.random_range(1..t.len()); t[k] = t[k-1]; }
                let mut s = ImuSeries { id: format!("i{off}"), gyro: t.iter().map(|&x| [ (x as f64*1e-9).sin(), rng.random::<f64>(), -0.0]).collect(), accel: t.iter().map(|&x| [(x as f64*1e-8).cos(), 0.0, rng.random::<f64>()]).collect(), t_ns: t };
                if rng.random_bool(0.1) && s.t_ns.len() > 3 { s.accel[1][0] = f64::NAN; }
                s
            };
            let first = make(&mut rng, 0);
            let mut series = vec![first.clone()];
            for i in 1..n_imu {
                if shared { let mut s = first.clone(); s.id = format!("s{i}"); series.push(s); }
                else { let off = rng.random_range(0..dt); series.push(make(&mut rng, off)); }
            }
            let gap = [0.1, 0.05, 0.3][rng.random_range(0..3)];
            let old = super::old::old_align(&series, gap);
            let new = align(&series, gap);
            match (old, new) {
                (Ok(o), Ok(n)) => {
                    eprintln!("ok matched={} segs={} filled={} n={} gaps={:?}", o.report.matched, o.segments.len(), o.filled.iter().filter(|f| **f).count(), o.t_ns.len(), o.report.imus.iter().map(|t| (t.gaps_bridged, t.gaps_split, t.duplicate_times)).collect::<Vec<_>>());
                    assert_eq!(o.t_ns, n.t_ns, "case {case}");
                    assert_eq!(o.filled, n.filled, "case {case}");
                    assert_eq!(o.segments, n.segments, "case {case}");
                    assert_eq!(o.report, n.report, "case {case}");
                    for i in 0..n_imu {
                        for k in 0..o.t_ns.len() {
                            for c in 0..3 {
                                assert_eq!(o.gyro[i][k][c].to_bits(), n.gyro[i][k][c].to_bits(), "case {case}");
                                assert_eq!(o.accel[i][k][c].to_bits(), n.accel[i][k][c].to_bits(), "case {case}");
                            }
                        }
                    }
                }
                (Err(a), Err(b)) => { eprintln!("err {a}"); assert_eq!(a, b) }
                (a, b) => panic!("case {case}: {:?} vs {:?}", a.map(|_| ()), b.map(|_| ())),
            }
        }
    }
}
