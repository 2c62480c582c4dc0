//! The model's domain: whether a window looks like what the model was trained on.
//!
//! The training recipe measures, over its training windows, 2C + 1 features of each window
//! (training/seastate_train/domain.py, the definitions this file follows to the letter) and
//! stores their ranges, mean and inverse covariance in the model's `seastate.domain` metadata:
//!
//! - `energy_c`: ln of the RMS of channel c (mean removed);
//! - `centroid_c`: ln of the spectral centroid \[Hz\] of channel c in the domain's band;
//! - `regularity`: over the channels, the least share of the band's power within ±2 bins of
//!   the channel's own periodogram peak (Hann window): near 1 for a regular wave, to which
//!   every channel responds at the one frequency.
//!
//! A window is outside the domain when a feature leaves its range or the Mahalanobis distance
//! of the whole vector from the training mean exceeds the limit (the training windows' 99.9 %
//! quantile); an estimate beyond the training labels' Hs or Tp range is an extrapolation.
//! Each reason is a [`Flag`].

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::fuse::filter::{hann, power_spectrum};

/// Bins either side of a periodogram peak counted as the peak (a Hann window's main lobe).
const PEAK_HALF_WIDTH: usize = 2;
const TINY: f64 = 1e-12;

/// Why an estimate is outside its model's domain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Flag {
    /// Every channel's energy below the training range: no sea to speak of. (One channel alone
    /// below it is no reason: roll vanishes in head and following seas, pitch in beam seas.)
    CalmWater,
    /// Some channel's energy above the training range.
    EnergyAboveTraining,
    /// One frequency in every channel, on a model trained on irregular seas.
    LooksRegular,
    /// A spread spectrum, on a model trained on regular waves.
    LooksIrregular,
    /// A spectral centroid outside the training range.
    SpectrumShape,
    /// Each feature in range, the combination unlike any training window.
    UnlikeTraining,
    /// The Hs estimate lies outside the training labels' range.
    HsBeyondTraining,
    /// The Tp estimate lies outside the training labels' range.
    TpBeyondTraining,
    /// Fusion flagged an IMU as failed or mis-mounted.
    SensorFault,
}

impl Flag {
    /// The flag's kebab-case name, as `flags` of `/sea_state/estimate` carry it.
    pub fn code(self) -> &'static str {
        match self {
            Self::CalmWater => "calm-water",
            Self::EnergyAboveTraining => "energy-above-training",
            Self::LooksRegular => "looks-regular",
            Self::LooksIrregular => "looks-irregular",
            Self::SpectrumShape => "spectrum-shape",
            Self::UnlikeTraining => "unlike-training",
            Self::HsBeyondTraining => "hs-beyond-training",
            Self::TpBeyondTraining => "tp-beyond-training",
            Self::SensorFault => "sensor-fault",
        }
    }
}

impl fmt::Display for Flag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.code())
    }
}

/// The `seastate.domain` metadata of a model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Domain {
    /// Version of the `seastate.domain` layout; 1, the one this build reads.
    pub format_version: u32,
    /// `irregular` or `regular`: the seas the model was trained on.
    pub kind: String,
    /// The band \[Hz\] of the centroid and regularity features: half the lowest and three times
    /// the highest peak frequency of the training labels (at most 0.45 × the sample rate).
    pub band_hz: [f64; 2],
    /// The features' names, in order: `energy_<channel>` each, `centroid_<channel>` each,
    /// `regularity`.
    pub features: Vec<String>,
    /// Lower end of each feature's training range: its 0.1 % quantile, less 5 % of the width.
    pub lo: Vec<f64>,
    /// Upper end of each feature's training range: its 99.9 % quantile, plus 5 % of the width.
    pub hi: Vec<f64>,
    /// Mean of each feature over the training windows.
    pub mean: Vec<f64>,
    /// Inverse of the features' covariance over the training windows, row by row.
    pub inverse_covariance: Vec<Vec<f64>>,
    /// Mahalanobis distance beyond which a window is unlike training: the training windows'
    /// 99.9 % quantile.
    pub mahalanobis_limit: f64,
    /// Least and greatest Hs \[m\] of the training labels (flagged 10 % beyond them).
    pub hs_m: [f64; 2],
    /// Least and greatest Tp \[s\] of the training labels (flagged 5 % beyond them).
    pub tp_s: [f64; 2],
    /// Number of training windows the domain was measured on; 0 when it does not say.
    #[serde(default)]
    pub windows: usize,
}

impl Domain {
    /// Parses and checks the metadata for `channels` input channels.
    pub fn parse(text: &str, channels: usize) -> Result<Self, String> {
        let d: Self = serde_json::from_str(text).map_err(|e| format!("seastate.domain: {e}"))?;
        let f = 2 * channels + 1;
        let sizes = [
            d.features.len(),
            d.lo.len(),
            d.hi.len(),
            d.mean.len(),
            d.inverse_covariance.len(),
        ];
        if d.format_version != 1 {
            return Err(format!(
                "seastate.domain: format_version {} is not 1",
                d.format_version
            ));
        }
        if sizes.iter().any(|&n| n != f) || d.inverse_covariance.iter().any(|r| r.len() != f) {
            return Err(format!(
                "seastate.domain: {f} features expected for {channels} channels (features, lo, hi, mean, inverse_covariance)"
            ));
        }
        if !(d.band_hz[0] > 0.0 && d.band_hz[1] > d.band_hz[0]) {
            return Err(format!("seastate.domain: band_hz {:?} is not a band", d.band_hz));
        }
        Ok(d)
    }

    /// The reasons a window with these features and estimates is outside the domain (none:
    /// inside).
    pub fn check(&self, features: &[f64], hs: f64, tp: f64) -> Vec<Flag> {
        let c = (features.len() - 1) / 2;
        let below = |i: usize| features[i] < self.lo[i];
        let above = |i: usize| features[i] > self.hi[i];
        let mut flags = Vec::new();
        if (0..c).filter(|&i| below(i)).count() >= calm_channels(c) {
            flags.push(Flag::CalmWater);
        }
        if (0..c).any(above) {
            flags.push(Flag::EnergyAboveTraining);
        }
        let r = 2 * c;
        if above(r) && self.kind != "regular" {
            flags.push(Flag::LooksRegular);
        }
        if below(r) && self.kind == "regular" {
            flags.push(Flag::LooksIrregular);
        }
        if (c..2 * c).any(|i| below(i) || above(i)) {
            flags.push(Flag::SpectrumShape);
        }
        if flags.is_empty() && self.mahalanobis(features) > self.mahalanobis_limit {
            flags.push(Flag::UnlikeTraining);
        }
        if !flags.contains(&Flag::CalmWater) {
            if hs < self.hs_m[0] * 0.9 || hs > self.hs_m[1] * 1.1 {
                flags.push(Flag::HsBeyondTraining);
            }
            if tp < self.tp_s[0] * 0.95 || tp > self.tp_s[1] * 1.05 {
                flags.push(Flag::TpBeyondTraining);
            }
        }
        flags
    }

    /// √((f − μ)ᵀ Σ⁻¹ (f − μ)).
    pub fn mahalanobis(&self, features: &[f64]) -> f64 {
        let d: Vec<f64> = features.iter().zip(&self.mean).map(|(f, m)| f - m).collect();
        let q: f64 = self
            .inverse_covariance
            .iter()
            .zip(&d)
            .map(|(row, di)| di * row.iter().zip(&d).map(|(a, b)| a * b).sum::<f64>())
            .sum();
        q.max(0.0).sqrt()
    }
}

/// The 2C + 1 domain features of one window, `x` \[channel\]\[sample\] at `rate_hz`.
pub fn features(x: &[&[f64]], rate_hz: f64, band_hz: [f64; 2]) -> Vec<f64> {
    let n = x.first().map_or(0, |c| c.len());
    let df = rate_hz / n as f64;
    let lo = ((band_hz[0] / df).ceil() as usize).max(1);
    let hi = ((band_hz[1] / df).floor() as usize).min(n / 2 - 1);
    let window: Vec<f64> = (0..n).map(|j| hann(j, n)).collect();
    let mut energy = Vec::with_capacity(x.len());
    let mut centroid = Vec::with_capacity(x.len());
    let mut regularity = f64::INFINITY;
    for c in x {
        let mean = c.iter().sum::<f64>() / n as f64;
        let v: Vec<f64> = c.iter().map(|s| s - mean).collect();
        let ms = v.iter().map(|s| s * s).sum::<f64>() / n as f64;
        energy.push(0.5 * ms.max(TINY * TINY).ln());
        let w: Vec<f64> = v.iter().zip(&window).map(|(a, b)| a * b).collect();
        let p = power_spectrum(&w)[lo..=hi].to_vec();
        let total = p.iter().sum::<f64>().max(TINY);
        let first_moment: f64 = p
            .iter()
            .enumerate()
            .map(|(i, pk)| pk * (lo + i) as f64 * df)
            .sum();
        centroid.push((first_moment / total).ln());
        let peak = p
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0, |(i, _)| i);
        let near: f64 = p[peak.saturating_sub(PEAK_HALF_WIDTH)..=(peak + PEAK_HALF_WIDTH).min(p.len() - 1)]
            .iter()
            .sum();
        regularity = regularity.min(near / total);
    }
    energy.extend(centroid);
    energy.push(regularity);
    energy
}

/// How many of `c` channels must be below their training energy for a window to be calm water:
/// all but one. A model trained on seas small enough that one channel moves no more than the
/// IMUs' noise (yaw in the smallest head seas) has that channel's range reach down to the noise,
/// where calm water sits too; no training window of the built-in model has more than two of
/// six channels below their 0.1 % quantile, so all but one is far from any sea it was
/// trained on.
fn calm_channels(c: usize) -> usize {
    c.saturating_sub(1).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn sine(f: f64, phase: f64, n: usize, rate: f64) -> Vec<f64> {
        (0..n)
            .map(|j| (2.0 * PI * f * j as f64 / rate + phase).sin())
            .collect()
    }

    #[test]
    fn a_sine_has_its_energy_its_frequency_and_regularity_one() {
        // RMS of a unit sine is 1/√2; a bin-centred sine's Hann periodogram is bins k−1..k+1,
        // so its centroid is f and all of its power lies within ±2 bins of the peak.
        let (n, rate) = (800, 20.0);
        let x: Vec<Vec<f64>> = (0..3).map(|c| sine(1.0, c as f64, n, rate)).collect();
        let refs: Vec<&[f64]> = x.iter().map(Vec::as_slice).collect();
        let f = features(&refs, rate, [0.3, 3.0]);
        assert_eq!(f.len(), 7);
        for c in 0..3 {
            assert!((f[c] - (0.5f64).sqrt().ln()).abs() < 1e-3, "{}", f[c]);
            assert!((f[3 + c] - 1.0f64.ln()).abs() < 1e-9, "{}", f[3 + c]);
        }
        assert!(f[6] > 0.999, "{}", f[6]);
    }

    #[test]
    fn two_tones_far_apart_are_not_regular() {
        let (n, rate) = (800, 20.0);
        let x: Vec<f64> = sine(0.7, 0.0, n, rate)
            .iter()
            .zip(sine(1.5, 1.0, n, rate))
            .map(|(a, b)| a + b)
            .collect();
        let f = features(&[&x], rate, [0.3, 3.0]);
        assert!((f[2] - 0.5).abs() < 0.01, "{}", f[2]); // half the power at each tone
        assert!((f[1] - 1.1f64.ln()).abs() < 1e-3, "{}", f[1]); // centroid at the mean frequency
    }

    fn domain(kind: &str) -> Domain {
        Domain {
            format_version: 1,
            kind: kind.into(),
            band_hz: [0.3, 3.0],
            features: ["e", "c", "r"].map(String::from).to_vec(),
            lo: vec![-3.0, -0.5, 0.1],
            hi: vec![0.0, 0.5, 0.6],
            mean: vec![-1.5, 0.0, 0.3],
            inverse_covariance: vec![vec![1.0, 0.0, 0.0], vec![0.0, 16.0, 0.0], vec![0.0, 0.0, 40.0]],
            mahalanobis_limit: 2.5,
            hs_m: [0.01, 0.09],
            tp_s: [0.8, 1.5],
            windows: 100,
        }
    }

    #[test]
    fn each_reason_has_its_flag() {
        let d = domain("irregular");
        assert!(d.check(&[-1.5, 0.0, 0.3], 0.05, 1.0).is_empty());
        assert_eq!(d.check(&[-5.0, 0.0, 0.3], 0.0, 0.0), vec![Flag::CalmWater]);
        assert_eq!(
            d.check(&[0.5, 0.0, 0.3], 0.05, 1.0),
            vec![Flag::EnergyAboveTraining]
        );
        assert_eq!(d.check(&[-1.5, 0.0, 0.9], 0.05, 1.0), vec![Flag::LooksRegular]);
        // a regular model takes a regular window; only its distance from the training mean counts
        assert_eq!(
            domain("regular").check(&[-1.5, 0.0, 0.9], 0.05, 1.0),
            vec![Flag::UnlikeTraining]
        );
        assert_eq!(
            domain("regular").check(&[-1.5, 0.0, 0.05], 0.05, 1.0),
            vec![Flag::LooksIrregular]
        );
        assert_eq!(d.check(&[-1.5, 0.7, 0.3], 0.05, 1.0), vec![Flag::SpectrumShape]);
        // in range feature by feature (1.4, 1.6 and 1.6 standard deviations out), 2.65 together
        assert_eq!(d.check(&[-0.1, 0.4, 0.55], 0.05, 1.0), vec![Flag::UnlikeTraining]);
        assert_eq!(d.check(&[-1.5, 0.0, 0.3], 0.2, 1.0), vec![Flag::HsBeyondTraining]);
        assert_eq!(
            d.check(&[-1.5, 0.0, 0.3], 0.05, 2.0),
            vec![Flag::TpBeyondTraining]
        );
    }

    #[test]
    fn calm_water_is_every_channel_but_one_below_its_training_energy() {
        // Three channels: energies, centroids, regularity; the energies' range is [-3, 0].
        let mut d = domain("irregular");
        d.features = ["e1", "e2", "e3", "c1", "c2", "c3", "r"]
            .map(String::from)
            .to_vec();
        d.lo = vec![-3.0, -3.0, -3.0, -0.5, -0.5, -0.5, 0.1];
        d.hi = vec![0.0, 0.0, 0.0, 0.5, 0.5, 0.5, 0.6];
        d.mean = vec![-1.5, -1.5, -1.5, 0.0, 0.0, 0.0, 0.3];
        d.inverse_covariance = (0..7)
            .map(|i| (0..7).map(|j| f64::from(u8::from(i == j))).collect())
            .collect();
        let calm = |e: [f64; 3]| {
            d.check(&[e[0], e[1], e[2], 0.0, 0.0, 0.0, 0.3], 0.0, 0.0)
                .contains(&Flag::CalmWater)
        };
        assert!(calm([-5.0, -5.0, -5.0]));
        assert!(
            calm([-5.0, -5.0, -2.9]),
            "one channel at the noise of the training's smallest seas"
        );
        assert!(
            !calm([-5.0, -2.0, -2.0]),
            "one channel below is a direction, not calm water"
        );
        assert_eq!(calm_channels(1), 1);
    }

    #[test]
    fn the_metadata_is_checked_for_the_model_channels() {
        let text = serde_json::to_string(&domain("irregular")).unwrap();
        assert!(Domain::parse(&text, 1).is_ok());
        assert!(Domain::parse(&text, 3).unwrap_err().contains("7 features"));
    }
}
