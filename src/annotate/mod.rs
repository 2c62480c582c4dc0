//! `annotate`: sea-state estimates from the CO accelerations of a recording, by a CNN in ONNX.
//!
//! The pure core here: what a model says about itself ([`ModelCard`]), the channels it wants
//! out of `/co/acceleration`, resampling to its rate, the windows, turning raw outputs into
//! estimates, and smoothing them over a longer horizon (a DP system assumes the sea stationary
//! over about 20 minutes). [`onnx`] runs the model with ONNX Runtime; [`output`] is the MCAP
//! adapter.

pub mod domain;
pub mod model;
pub mod onnx;
pub mod output;

use std::collections::BTreeMap;

use serde::Serialize;

use crate::fuse::filter::Butterworth;
pub use domain::{Domain, Flag};

#[derive(Debug, thiserror::Error)]
pub enum AnnotateError {
    #[error("model {model}: {problem}")]
    Model { model: String, problem: String },
    #[error("{0}")]
    Runtime(String),
    #[error("{0}")]
    Input(String),
    /// The recording has no acceleration of CO (`/co/acceleration`) to read.
    #[error("no {0}: the recording is not fused")]
    NotFused(String),
}

/// The channels a model may ask for, as named in its `seastate.channels` metadata, and the
/// `seastate.BodyAcceleration` component each is.
pub const CHANNELS: [&str; 6] = [
    "linear_x",
    "linear_y",
    "linear_z",
    "angular_x",
    "angular_y",
    "angular_z",
];

/// What a model says about itself in its ONNX metadata (`seastate.*` keys, written by the
/// training recipe).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelCard {
    pub name: String,
    pub sha256: String,
    pub window_s: f64,
    pub sample_rate_hz: f64,
    pub window_samples: usize,
    /// Indices into [`CHANNELS`], in the model's input order.
    pub channels: Vec<usize>,
    pub vessel: Option<String>,
    /// SHA-256 of the vessel file the model was trained for (`seastate.vessel_sha256`).
    pub vessel_sha256: Option<String>,
    pub dataset_sha256: Option<String>,
    pub code_version: Option<String>,
    pub test_metrics: Option<serde_json::Value>,
    /// `irregular` or `regular` (`seastate.kind`); irregular for models that do not say.
    pub kind: String,
    /// How its standard deviations were calibrated (`seastate.uncertainty`), when it has them.
    pub uncertainty: Option<UncertaintyCard>,
    /// What its training windows looked like (`seastate.domain`), when it says.
    pub domain: Option<Domain>,
}

/// The part of a model's `seastate.uncertainty` metadata that smoothing needs.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct UncertaintyCard {
    /// Share of the variance of ln Hs's error that windows of one recording have in common
    /// (the vessel's and the sea state's bias): averaging windows does not remove it.
    pub hs_persistent_share: f64,
    pub tp_persistent_share: f64,
    #[serde(default)]
    pub method: Option<String>,
}

impl ModelCard {
    /// Reads the card from the model's metadata; the error names the key that is missing or
    /// wrong.
    pub fn from_metadata(
        name: &str,
        sha256: &str,
        meta: &BTreeMap<String, String>,
    ) -> Result<Self, AnnotateError> {
        let err = |problem: String| AnnotateError::Model {
            model: name.to_string(),
            problem,
        };
        let get = |key: &str| {
            meta.get(key).ok_or_else(|| {
                err(format!(
                    "no {key} in its metadata (not exported by the seastate training recipe?)"
                ))
            })
        };
        let number = |key: &str| -> Result<f64, AnnotateError> {
            let v = get(key)?;
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x > 0.0)
                .ok_or_else(|| err(format!("{key} = {v:?} is not a positive number")))
        };
        if let Some(v) = meta.get("seastate.format_version") {
            if v.trim() != "1" {
                return Err(err(format!(
                    "seastate.format_version {v} is not 1, the one this build reads"
                )));
            }
        }
        let window_s = number("seastate.window_s")?;
        let sample_rate_hz = number("seastate.sample_rate_hz")?;
        let window_samples = number("seastate.window_samples")? as usize;
        if (window_samples as f64 - window_s * sample_rate_hz).abs() > 0.5 {
            return Err(err(format!(
                "seastate.window_samples {window_samples} is not window_s × sample_rate_hz ({window_s} × {sample_rate_hz})"
            )));
        }
        let names: Vec<String> = serde_json::from_str(get("seastate.channels")?)
            .map_err(|e| err(format!("seastate.channels is not a JSON list of names: {e}")))?;
        let channels = names
            .iter()
            .map(|c| {
                CHANNELS
                    .iter()
                    .position(|k| k == c)
                    .ok_or_else(|| err(format!("channel {c:?} is not one of {}", CHANNELS.join(", "))))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let kind = meta
            .get("seastate.kind")
            .map_or("irregular", |k| k.trim())
            .to_string();
        if kind != "irregular" && kind != "regular" {
            return Err(err(format!(
                "seastate.kind {kind:?} is neither irregular nor regular"
            )));
        }
        let uncertainty = meta
            .get("seastate.uncertainty")
            .map(|u| {
                serde_json::from_str::<UncertaintyCard>(u)
                    .map_err(|e| err(format!("seastate.uncertainty: {e}")))
            })
            .transpose()?;
        if let Some(u) = &uncertainty {
            if ![u.hs_persistent_share, u.tp_persistent_share]
                .iter()
                .all(|v| (0.0..=1.0).contains(v))
            {
                return Err(err(
                    "seastate.uncertainty: the persistent shares must lie in [0, 1]".into(),
                ));
            }
        }
        let domain = meta
            .get("seastate.domain")
            .map(|d| Domain::parse(d, channels.len()).map_err(err))
            .transpose()?;
        Ok(Self {
            kind,
            uncertainty,
            domain,
            name: name.to_string(),
            sha256: sha256.to_string(),
            window_s,
            sample_rate_hz,
            window_samples,
            channels,
            vessel: meta.get("seastate.vessel").cloned(),
            vessel_sha256: meta.get("seastate.vessel_sha256").cloned(),
            dataset_sha256: meta.get("seastate.dataset_sha256").cloned(),
            code_version: meta.get("seastate.code_version").cloned(),
            test_metrics: meta
                .get("seastate.test_metrics")
                .and_then(|s| serde_json::from_str(s).ok()),
        })
    }

    pub fn channel_names(&self) -> Vec<&'static str> {
        self.channels.iter().map(|&i| CHANNELS[i]).collect()
    }
}

/// A uniformly sampled stretch of the model's channels at the model's rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    pub t0_ns: i64,
    pub dt_ns: f64,
    /// [channel][sample]
    pub x: Vec<Vec<f64>>,
}

impl Segment {
    pub fn len(&self) -> usize {
        self.x.first().map_or(0, Vec::len)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn time(&self, k: usize) -> i64 {
        self.t0_ns + (k as f64 * self.dt_ns).round() as i64
    }
}

/// Splits samples at gaps (more than 1.5 median intervals) and resamples each stretch to `rate`:
/// a zero-phase Butterworth anti-alias low-pass at 0.4 × `rate` when the source is faster (order
/// 6: −34 dB at the new Nyquist frequency one pass, twice that zero phase), then linear
/// interpolation onto the new clock. `x` is [channel][sample].
pub fn resample(t_ns: &[i64], x: &[Vec<f64>], rate: f64) -> Result<Vec<Segment>, AnnotateError> {
    if t_ns.len() < 2 {
        return Ok(Vec::new());
    }
    let mut d: Vec<i64> = t_ns.windows(2).map(|w| w[1] - w[0]).collect();
    if d.iter().any(|v| *v <= 0) {
        return Err(AnnotateError::Input(
            "the samples are not in strictly increasing time order".into(),
        ));
    }
    d.sort_unstable();
    let dt = d[d.len() / 2] as f64;
    let source_rate = 1e9 / dt;
    if source_rate < rate * 0.999 {
        return Err(AnnotateError::Input(format!(
            "the recording's rate {source_rate:.2} Hz is below the model's {rate} Hz: it cannot be upsampled honestly"
        )));
    }
    let mut segments = Vec::new();
    let mut start = 0;
    for k in 1..=t_ns.len() {
        if k == t_ns.len() || (t_ns[k] - t_ns[k - 1]) as f64 > 1.5 * dt {
            if k - start >= 2 {
                segments.push(resample_stretch(
                    &t_ns[start..k],
                    &x.iter().map(|c| &c[start..k]).collect::<Vec<_>>(),
                    rate,
                    source_rate,
                )?);
            }
            start = k;
        }
    }
    Ok(segments)
}

fn resample_stretch(t: &[i64], x: &[&[f64]], rate: f64, source_rate: f64) -> Result<Segment, AnnotateError> {
    let filtered: Vec<Vec<f64>> = if source_rate > rate * 1.001 {
        let bw = Butterworth::low_pass(6, 0.4 * rate, source_rate)
            .map_err(|e| AnnotateError::Input(e.to_string()))?;
        x.iter().map(|c| bw.zero_phase(c)).collect()
    } else {
        x.iter().map(|c| c.to_vec()).collect()
    };
    let dt_ns = 1e9 / rate;
    let n = (((t[t.len() - 1] - t[0]) as f64) / dt_ns).floor() as usize + 1;
    let mut out = vec![Vec::with_capacity(n); x.len()];
    let mut j = 0;
    for k in 0..n {
        let tk = t[0] as f64 + k as f64 * dt_ns;
        while j + 2 < t.len() && (t[j + 1] as f64) <= tk {
            j += 1;
        }
        let w = ((tk - t[j] as f64) / (t[j + 1] - t[j]) as f64).clamp(0.0, 1.0);
        for (c, f) in filtered.iter().enumerate() {
            out[c].push(f[j] * (1.0 - w) + f[j + 1] * w);
        }
    }
    Ok(Segment {
        t0_ns: t[0],
        dt_ns,
        x: out,
    })
}

/// Start indices of windows of `n` samples every `stride` samples within a segment of `len`.
pub fn window_starts(len: usize, n: usize, stride: usize) -> Vec<usize> {
    if len < n || stride == 0 {
        return Vec::new();
    }
    (0..=(len - n) / stride).map(|k| k * stride).collect()
}

/// One model output for one window.
#[derive(Debug, Clone, PartialEq)]
pub struct RawOutput {
    pub hs: f64,
    pub tp: f64,
    pub probabilities: [f64; 12],
    /// (sin β, cos β) of a continuous direction head, when the model has one.
    pub direction_sincos: Option<[f64; 2]>,
    /// Standard deviations of ln Hs and ln Tp, when the model gives them.
    pub hs_log_std: Option<f64>,
    pub tp_log_std: Option<f64>,
}

/// An estimate of one window (or smoothed over a horizon).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    pub window_start_ns: i64,
    pub window_end_ns: i64,
    pub hs: f64,
    pub tp: f64,
    pub sector: u8,
    pub probabilities: [f64; 12],
    pub direction_deg: Option<f64>,
    pub horizon_s: Option<f64>,
    /// Standard deviation of ln Hs (≈ the relative standard deviation of Hs).
    pub hs_log_std: Option<f64>,
    pub tp_log_std: Option<f64>,
    /// Why the window is outside the model's domain; empty inside it.
    pub flags: Vec<Flag>,
}

/// The standard normal's 95th percentile: a central 90 % interval is ±Z90 σ.
pub const Z90: f64 = 1.644_853_626_951_472_2;

/// The central 90 % interval x·exp(±Z90 σ) of a log-normal estimate with median x.
pub fn interval_90(x: f64, log_std: f64) -> [f64; 2] {
    [x * (-Z90 * log_std).exp(), x * (Z90 * log_std).exp()]
}

/// The most probable sector (1–12).
pub fn sector_of(p: &[f64; 12]) -> u8 {
    (0..12)
        .max_by(|&a, &b| p[a].total_cmp(&p[b]))
        .map_or(1, |k| k as u8 + 1)
}

/// Direction [deg, 0–360) of a (sin, cos) pair.
pub fn direction_of(sc: [f64; 2]) -> f64 {
    sc[0].atan2(sc[1]).to_degrees().rem_euclid(360.0)
}

impl Estimate {
    pub fn from_raw(o: &RawOutput, start_ns: i64, end_ns: i64) -> Self {
        Self {
            window_start_ns: start_ns,
            window_end_ns: end_ns,
            hs: o.hs,
            tp: o.tp,
            sector: sector_of(&o.probabilities),
            probabilities: o.probabilities,
            direction_deg: o.direction_sincos.map(direction_of),
            horizon_s: None,
            hs_log_std: o.hs_log_std,
            tp_log_std: o.tp_log_std,
            flags: Vec::new(),
        }
    }

    pub fn in_domain(&self) -> bool {
        self.flags.is_empty()
    }
}

/// Standard deviation of the mean of windows' log estimates (Bendat & Piersol, the variance of
/// an average of correlated estimates): a share `persistent` of each window's variance is
/// common to every window of the recording (the vessel's and the sea state's bias) and does
/// not average out; the rest is the sampling variability of the window's stretch of sea,
/// independent between windows that do not overlap, so it falls with the number of
/// independent windows, the time the windows cover over one window's length.
pub fn smoothed_log_std(log_std: &[f64], persistent: f64, covered_s: f64, window_s: f64) -> f64 {
    let n = log_std.len() as f64;
    let mean_var = log_std.iter().map(|s| s * s).sum::<f64>() / n;
    let independent = (covered_s / window_s).clamp(1.0, n);
    (mean_var * (persistent + (1.0 - persistent) / independent)).sqrt()
}

/// The time covered by windows sorted by start: the length of the union of their intervals [s].
fn covered_s(span: &[Estimate]) -> f64 {
    let mut total = 0i64;
    let mut end = i64::MIN;
    for e in span {
        let start = e.window_start_ns.max(end);
        if e.window_end_ns > start {
            total += e.window_end_ns - start;
        }
        end = end.max(e.window_end_ns);
    }
    total as f64 * 1e-9
}

/// Estimates smoothed over the `horizon_s` before each window's end: Hs and Tp averaged, the
/// sector probabilities averaged (then the most probable sector), the direction as the
/// circular mean. One smoothed estimate per window, from the windows whose end lies within
/// (end − horizon, end]; its start is the earliest such window's start. Its standard deviations
/// follow [`smoothed_log_std`] with the model's persistent shares (`persistent`: Hs, Tp; none:
/// every window independent); it carries the flags that at least half of its windows carry.
pub fn smooth(estimates: &[Estimate], horizon_s: f64, persistent: Option<[f64; 2]>) -> Vec<Estimate> {
    let [rho_hs, rho_tp] = persistent.unwrap_or([0.0, 0.0]);
    let h = (horizon_s * 1e9) as i64;
    let mut out = Vec::with_capacity(estimates.len());
    let mut lo = 0;
    for (k, e) in estimates.iter().enumerate() {
        while estimates[lo].window_end_ns <= e.window_end_ns - h {
            lo += 1;
        }
        let span = &estimates[lo..=k];
        let n = span.len() as f64;
        let mut p = [0.0; 12];
        for s in span {
            for (a, b) in p.iter_mut().zip(&s.probabilities) {
                *a += b / n;
            }
        }
        let direction = span.iter().all(|s| s.direction_deg.is_some()).then(|| {
            let (sn, cs) = span.iter().fold((0.0, 0.0), |(a, b), s| {
                let d = s.direction_deg.unwrap_or(0.0).to_radians();
                (a + d.sin(), b + d.cos())
            });
            direction_of([sn, cs])
        });
        let window_s = (e.window_end_ns - e.window_start_ns) as f64 * 1e-9;
        let covered = covered_s(span);
        let combined = |get: fn(&Estimate) -> Option<f64>, rho: f64| {
            let s: Option<Vec<f64>> = span.iter().map(get).collect();
            s.map(|s| smoothed_log_std(&s, rho, covered, window_s.max(1e-9)))
        };
        let mut counts: BTreeMap<Flag, usize> = BTreeMap::new();
        for f in span.iter().flat_map(|s| &s.flags) {
            *counts.entry(*f).or_default() += 1;
        }
        out.push(Estimate {
            window_start_ns: span[0].window_start_ns,
            window_end_ns: e.window_end_ns,
            hs: span.iter().map(|s| s.hs).sum::<f64>() / n,
            tp: span.iter().map(|s| s.tp).sum::<f64>() / n,
            sector: sector_of(&p),
            probabilities: p,
            direction_deg: direction,
            horizon_s: Some(horizon_s),
            hs_log_std: combined(|s| s.hs_log_std, rho_hs),
            tp_log_std: combined(|s| s.tp_log_std, rho_tp),
            flags: counts
                .into_iter()
                .filter(|(_, c)| 2 * c >= span.len())
                .map(|(f, _)| f)
                .collect(),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    fn good() -> BTreeMap<String, String> {
        meta(&[
            ("seastate.window_s", "40"),
            ("seastate.sample_rate_hz", "20"),
            ("seastate.window_samples", "800"),
            ("seastate.channels", r#"["linear_z", "angular_x", "angular_y"]"#),
        ])
    }

    #[test]
    fn the_model_card_is_read_and_checked_key_by_key() {
        let c = ModelCard::from_metadata("m.onnx", "ab", &good()).unwrap();
        assert_eq!(c.channels, vec![2, 3, 4]);
        assert_eq!(c.window_samples, 800);
        let mut m = good();
        m.remove("seastate.sample_rate_hz");
        let e = ModelCard::from_metadata("m.onnx", "ab", &m)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("m.onnx") && e.contains("seastate.sample_rate_hz"),
            "{e}"
        );
        let mut m = good();
        m.insert("seastate.window_samples".into(), "600".into());
        assert!(ModelCard::from_metadata("m", "", &m)
            .unwrap_err()
            .to_string()
            .contains("window_s"));
        let mut m = good();
        m.insert("seastate.channels".into(), r#"["heave"]"#.into());
        assert!(ModelCard::from_metadata("m", "", &m)
            .unwrap_err()
            .to_string()
            .contains("\"heave\""));
    }

    #[test]
    fn resampling_keeps_a_wave_band_sine_and_splits_at_gaps() {
        // 100 Hz → 20 Hz: a 1 Hz sine keeps amplitude and phase within the anti-alias filter's
        // pass-band error (|H|² at 1 Hz of an order-6 Butterworth at 8 Hz: 1 − 4·10⁻¹¹).
        let w = 2.0 * std::f64::consts::PI;
        let mut t: Vec<i64> = (0..6000).map(|k| k * 10_000_000).collect();
        t.extend((7000..9000).map(|k| k * 10_000_000)); // a 10-s gap
        let x = vec![t.iter().map(|&t| (w * t as f64 * 1e-9).sin()).collect::<Vec<_>>()];
        let s = resample(&t, &x, 20.0).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].len(), 1200);
        let worst = (100..1100)
            .map(|k| (s[0].x[0][k] - (w * s[0].time(k) as f64 * 1e-9).sin()).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "{worst}");
        assert!(resample(&t, &x, 200.0)
            .unwrap_err()
            .to_string()
            .contains("upsampled"));
    }

    #[test]
    fn windows_fit_inside_the_segment() {
        assert_eq!(window_starts(800, 800, 200), vec![0]);
        assert_eq!(window_starts(1600, 800, 200), vec![0, 200, 400, 600, 800]);
        assert!(window_starts(799, 800, 200).is_empty());
    }

    #[test]
    fn smoothing_averages_over_the_horizon_only() {
        let e = |end_s: i64, hs: f64, sector: usize| {
            let mut p = [0.0; 12];
            p[sector - 1] = 1.0;
            Estimate {
                window_start_ns: (end_s - 40) * 1_000_000_000,
                window_end_ns: end_s * 1_000_000_000,
                hs,
                tp: 1.0,
                sector: sector as u8,
                probabilities: p,
                direction_deg: Some(if sector == 1 { 350.0 } else { 10.0 }),
                horizon_s: None,
                hs_log_std: None,
                tp_log_std: None,
                flags: Vec::new(),
            }
        };
        let raw = vec![e(40, 1.0, 1), e(50, 2.0, 2), e(60, 3.0, 2), e(200, 5.0, 1)];
        let s = smooth(&raw, 30.0, None);
        assert_eq!(s[2].hs, 2.0); // 40, 50, 60 s all within (30, 60]
        assert_eq!(s[2].sector, 2);
        assert_eq!(s[2].window_start_ns, 0);
        assert_eq!(s[3].hs, 5.0); // alone in (170, 200]
                                  // Circular mean of 350° and 10° is 0°, not 180°.
        let d = s[1].direction_deg.unwrap();
        assert!(d < 1e-9 || (360.0 - d) < 1e-9, "{d}");
    }

    fn window(start_s: f64, log_std: f64, flags: Vec<Flag>) -> Estimate {
        Estimate {
            window_start_ns: (start_s * 1e9) as i64,
            window_end_ns: ((start_s + 40.0) * 1e9) as i64,
            hs: 0.05,
            tp: 1.0,
            sector: 1,
            probabilities: [1.0 / 12.0; 12],
            direction_deg: None,
            horizon_s: None,
            hs_log_std: Some(log_std),
            tp_log_std: Some(log_std),
            flags,
        }
    }

    #[test]
    fn the_smoothed_interval_shrinks_only_with_independent_windows() {
        // 30 windows of 40 s end to end: independent, σ/√30 without a persistent part.
        let apart: Vec<Estimate> = (0..30).map(|k| window(40.0 * k as f64, 0.1, vec![])).collect();
        let s = smooth(&apart, 1200.0, Some([0.0, 0.0]));
        assert!((s[29].hs_log_std.unwrap() - 0.1 / 30f64.sqrt()).abs() < 1e-12);
        // The same 1 200 s cut every 10 s: 117 windows, four times as many, no more independent.
        let dense: Vec<Estimate> = (0..117).map(|k| window(10.0 * k as f64, 0.1, vec![])).collect();
        let d = smooth(&dense, 1200.0, Some([0.0, 0.0]));
        assert!((d[116].hs_log_std.unwrap() - 0.1 / 30f64.sqrt()).abs() < 1e-12);
        // A persistent share ρ is a floor: σ √(ρ + (1 − ρ)/30) ≥ σ √ρ.
        let p = smooth(&apart, 1200.0, Some([0.25, 0.0]));
        let want = 0.1 * (0.25f64 + 0.75 / 30.0).sqrt();
        assert!((p[29].hs_log_std.unwrap() - want).abs() < 1e-12);
        assert!((p[29].tp_log_std.unwrap() - 0.1 / 30f64.sqrt()).abs() < 1e-12);
        // One window alone keeps its own σ.
        assert!((s[0].hs_log_std.unwrap() - 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_smoothed_estimate_carries_the_flags_of_half_its_windows() {
        let w: Vec<Estimate> = (0..4)
            .map(|k| {
                window(
                    40.0 * k as f64,
                    0.1,
                    if k < 2 { vec![Flag::LooksRegular] } else { vec![] },
                )
            })
            .collect();
        let s = smooth(&w, 1200.0, None);
        assert_eq!(s[0].flags, vec![Flag::LooksRegular]); // 1 of 1
        assert_eq!(s[3].flags, vec![Flag::LooksRegular]); // 2 of 4
        let w: Vec<Estimate> = (0..3)
            .map(|k| {
                window(
                    40.0 * k as f64,
                    0.1,
                    if k == 0 { vec![Flag::CalmWater] } else { vec![] },
                )
            })
            .collect();
        assert!(smooth(&w, 1200.0, None)[2].flags.is_empty()); // 1 of 3
    }

    #[test]
    fn a_log_normal_interval_is_symmetric_in_the_log() {
        let [lo, hi] = interval_90(2.0, 0.1);
        assert!(((hi / 2.0).ln() - Z90 * 0.1).abs() < 1e-12 && ((2.0 / lo).ln() - Z90 * 0.1).abs() < 1e-12);
    }
}
