//! The floor no motion-based estimator can beat: Hs and Tp from a perfect record of the wave
//! elevation itself over the same window (design notes, "Peers to measure against").
//!
//! Hs = 4 √m0 with m0 the record's variance (the spectral definition, DNV-RP-C205 §3.5.5);
//! Tp = 1/fp with fp the peak of the record's periodogram (Hann window, smoothed over three
//! bins, the peak refined by a parabola through the three highest bins). From 40 s of a sea
//! of 100+ components both scatter by several percent: the record is a finite sample of a
//! random process, which is the point.

use crate::fuse::filter::{hann, power_spectrum};

/// (Hs \[m\], Tp \[s\]) of an elevation record sampled at `rate_hz`, looking for the peak between
/// `f_lo` and `f_hi` \[Hz\]. `None` for a record too short or flat.
pub fn hs_tp_from_elevation(zeta: &[f64], rate_hz: f64, f_lo: f64, f_hi: f64) -> Option<(f64, f64)> {
    let n = zeta.len();
    if n < 16 {
        return None;
    }
    let mean = zeta.iter().sum::<f64>() / n as f64;
    let m0 = zeta.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n as f64;
    if m0 <= 0.0 {
        return None;
    }
    let hs = 4.0 * m0.sqrt();
    let df = rate_hz / n as f64;
    let k_lo = ((f_lo / df).floor() as usize).max(1);
    let k_hi = ((f_hi / df).ceil() as usize).min(n / 2 - 1);
    if k_hi <= k_lo + 2 {
        return None;
    }
    // Periodogram of the Hann-windowed record at bins k_lo − 1 ..= k_hi + 1.
    let w: Vec<f64> = (0..n).map(|j| (zeta[j] - mean) * hann(j, n)).collect();
    let p = power_spectrum(&w)[k_lo - 1..=k_hi + 1].to_vec();
    let smooth: Vec<f64> = (1..p.len() - 1)
        .map(|i| (p[i - 1] + p[i] + p[i + 1]) / 3.0)
        .collect();
    let (i, _) = smooth.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    let k_peak = (k_lo + i) as f64;
    let offset = if i > 0 && i + 1 < smooth.len() {
        let (a, b, c) = (smooth[i - 1], smooth[i], smooth[i + 1]);
        let d = a - 2.0 * b + c;
        if d < 0.0 {
            0.5 * (a - c) / d
        } else {
            0.0
        }
    } else {
        0.0
    };
    let fp = (k_peak + offset) * df;
    (fp > 0.0).then(|| (hs, 1.0 / fp))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_regular_wave_gives_its_height_and_period() {
        // A sine of amplitude a has m0 = a²/2, so 4√m0 = 2√2·a (the spectral Hs of a regular
        // wave of height 2a is √2 times its height).
        let (rate, tp, a) = (20.0, 1.1, 0.02);
        let z: Vec<f64> = (0..800)
            .map(|j| a * (2.0 * PI * j as f64 / rate / tp).sin())
            .collect();
        let (hs, t) = hs_tp_from_elevation(&z, rate, 0.3, 3.0).unwrap();
        assert!((hs - 2.0 * 2f64.sqrt() * a).abs() < 0.01 * hs, "{hs}");
        // Off-bin frequency: the parabola refines the 0.025 Hz bins to better than 1 %.
        assert!((t - tp).abs() < 0.01 * tp, "{t}");
    }

    #[test]
    fn flat_or_short_records_have_no_estimate() {
        assert!(hs_tp_from_elevation(&[0.0; 100], 20.0, 0.3, 3.0).is_none());
        assert!(hs_tp_from_elevation(&[1.0, 2.0], 20.0, 0.3, 3.0).is_none());
    }
}
