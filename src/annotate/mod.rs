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
pub mod stream;

use std::collections::BTreeMap;

use serde::Serialize;

pub use domain::{Domain, Flag};

/// Why a model cannot be used or a recording's acceleration cannot be annotated.
#[derive(Debug, thiserror::Error)]
pub enum AnnotateError {
    /// The model cannot be read, loaded or run, or its metadata, interface, outputs or parity
    /// file do not fit what annotate feeds and reads.
    #[error("model {model}: {problem}")]
    Model {
        /// The model's name: its path, or a built-in model's display name.
        model: String,
        /// What is wrong with it, naming the metadata key or output concerned.
        problem: String,
    },
    /// The ONNX Runtime library cannot be found, written out or loaded.
    #[error("{0}")]
    Runtime(String),
    /// The acceleration cannot be windowed: times not strictly increasing, a rate below the
    /// model's, a value that is not finite, or no stretch without a gap as long as a window.
    #[error("{0}")]
    Input(String),
    /// The recording has no acceleration of CO (`/co/acceleration`) to read.
    #[error("no {0}: the recording is not fused")]
    NotFused(String),
}

impl From<crate::fuse::align::NotIncreasing> for AnnotateError {
    fn from(e: crate::fuse::align::NotIncreasing) -> Self {
        AnnotateError::Input(e.to_string())
    }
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

/// The [`CHANNELS`] names of channel indices, in their order.
fn names_of(channels: &[usize]) -> impl Iterator<Item = &'static str> + '_ {
    channels.iter().map(|&i| CHANNELS[i])
}

/// Serialises channel indices as their names, as the model's metadata gives them.
fn serialize_channel_names<S: serde::Serializer>(channels: &[usize], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(names_of(channels))
}

/// What a model says about itself in its ONNX metadata (`seastate.*` keys, written by the
/// training recipe).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelCard {
    /// The name annotate reports for the model: its path, or a built-in model's display name.
    pub name: String,
    /// Hex SHA-256 of the model's ONNX bytes.
    pub sha256: String,
    /// Window length \[s\] (`seastate.window_s`).
    pub window_s: f64,
    /// Sample rate of the model's input \[Hz\] (`seastate.sample_rate_hz`).
    pub sample_rate_hz: f64,
    /// Samples per channel in a window (`seastate.window_samples`): `window_s` × `sample_rate_hz`.
    pub window_samples: usize,
    /// Indices into [`CHANNELS`], in the model's input order; serialised as the names.
    #[serde(serialize_with = "serialize_channel_names")]
    pub channels: Vec<usize>,
    /// Name of the vessel the model was trained for (`seastate.vessel`), when it says.
    pub vessel: Option<String>,
    /// SHA-256 of the vessel file the model was trained for (`seastate.vessel_sha256`).
    pub vessel_sha256: Option<String>,
    /// SHA-256 of the dataset it was trained on (`seastate.dataset_sha256`), when it says.
    pub dataset_sha256: Option<String>,
    /// `git describe` of the training code (`seastate.code_version`), when it says.
    pub code_version: Option<String>,
    /// The recipe's metrics on the test split (`seastate.test_metrics`); `None` when absent or
    /// not JSON.
    pub test_metrics: Option<serde_json::Value>,
    /// `irregular` or `regular` (`seastate.kind`); irregular for models that do not say.
    pub kind: String,
    /// How its standard deviations were calibrated (`seastate.uncertainty`), when it has them.
    pub uncertainty: Option<UncertaintyCard>,
    /// What its training windows looked like (`seastate.domain`), when it says.
    pub domain: Option<Domain>,
    /// Its networks (`seastate.architecture`), when it says in the recipe's form.
    pub architecture: Option<Architecture>,
}

/// What a model is made of, as the training recipe records it (`seastate.architecture`): one
/// network's configuration, or `{"ensemble": [configuration, ...]}`, with the weights in all.
/// Descriptive only: inference does not need it, so a model without it still runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Architecture {
    /// Networks whose outputs the model combines (1 for a single network).
    pub networks: usize,
    /// `separate` (a trunk per head) or `shared`, of the first network.
    pub trunk: Option<String>,
    /// Filters per convolution, of the first network.
    pub filters: Option<u64>,
    /// Weights in all the networks.
    pub parameters: Option<u64>,
}

impl Architecture {
    /// Reads the recipe's `seastate.architecture` JSON; `None` when it is not that form.
    pub fn parse(text: &str) -> Option<Self> {
        let v: serde_json::Value = serde_json::from_str(text).ok()?;
        let (networks, first) = match v.get("ensemble") {
            Some(serde_json::Value::Array(members)) => (members.len(), members.first()?),
            Some(_) => return None,
            None => (1, &v),
        };
        (networks > 0).then(|| Self {
            networks,
            trunk: first.get("trunk").and_then(|t| t.as_str()).map(str::to_string),
            filters: first.get("filters").and_then(serde_json::Value::as_u64),
            parameters: v.get("parameters").and_then(serde_json::Value::as_u64),
        })
    }
}

/// The part of a model's `seastate.uncertainty` metadata that smoothing needs.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct UncertaintyCard {
    /// Share of the variance of ln Hs's error that windows of one recording have in common
    /// (the vessel's and the sea state's bias): averaging windows does not remove it.
    pub hs_persistent_share: f64,
    /// The same share for ln Tp's error.
    pub tp_persistent_share: f64,
    /// How the standard deviations and the sector probabilities were calibrated, in words.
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
            architecture: meta
                .get("seastate.architecture")
                .and_then(|a| Architecture::parse(a)),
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

    /// The names of the model's input channels ([`CHANNELS`]), in its input order.
    pub fn channel_names(&self) -> Vec<&'static str> {
        names_of(&self.channels).collect()
    }
}

/// A stretch of the model's channels at the model's rate: kept or picked samples at their own
/// times, or interpolated onto the model's clock.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Sample times \[ns\].
    pub t_ns: Vec<i64>,
    /// \[channel\]\[sample\]
    pub x: Vec<Vec<f64>>,
}

impl Segment {
    /// Samples per channel.
    pub fn len(&self) -> usize {
        self.x.first().map_or(0, Vec::len)
    }

    /// Whether the segment has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Time of sample `k` \[ns\].
    pub fn time(&self, k: usize) -> i64 {
        self.t_ns[k]
    }
}

/// Splits samples at gaps (more than 1.5 median intervals) and resamples each stretch to `rate`
/// as the dataset does (`crate::dataset::window::resample`: kept, every M-th sample or
/// Catmull–Rom interpolation, behind its zero-phase anti-alias filter). `x` is
/// \[channel\]\[sample\]. The whole record in memory, as [`stream::WindowStream`] gives it in
/// windows.
pub fn resample(t_ns: &[i64], x: &[Vec<f64>], rate: f64) -> Result<Vec<Segment>, AnnotateError> {
    let mut clock = stream::SampleClock::default();
    for &t in t_ns {
        clock.push(t)?;
    }
    let Some(dt) = clock.median_ns() else {
        return Ok(Vec::new());
    };
    let mut s = stream::WindowStream::new(x.len(), dt, rate, 1, 1)?;
    let mut segments: Vec<Segment> = Vec::new();
    let mut sample = |w: stream::Window<'_>| {
        if segments.len() == w.stretch {
            segments.push(Segment {
                t_ns: Vec::new(),
                x: vec![Vec::new(); x.len()],
            });
        }
        let seg = &mut segments[w.stretch];
        seg.t_ns.push(w.start_ns);
        for (c, v) in seg.x.iter_mut().zip(&w.x) {
            c.push(v[0]);
        }
    };
    let mut v = vec![0.0; x.len()];
    for (k, &t) in t_ns.iter().enumerate() {
        for (v, c) in v.iter_mut().zip(x) {
            *v = c[k];
        }
        s.push(t, &v, &mut sample);
    }
    s.finish(&mut sample);
    Ok(segments)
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
    /// Significant wave height Hs \[m\] (of a regular-wave model: the wave height H).
    pub hs: f64,
    /// Peak period Tp \[s\] (of a regular-wave model: the period T).
    pub tp: f64,
    /// Probability of each of the 12 direction sectors of 30°, sector 1 first.
    pub probabilities: [f64; 12],
    /// (sin β, cos β) of a continuous direction head, when the model has one.
    pub direction_sincos: Option<[f64; 2]>,
    /// Standard deviations of ln Hs and ln Tp, when the model gives them.
    pub hs_log_std: Option<f64>,
    /// Standard deviation of ln Tp; given together with `hs_log_std`.
    pub tp_log_std: Option<f64>,
}

/// An estimate of one window (or smoothed over a horizon).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// Time of the window's first sample \[ns\] (smoothed: the earliest window's).
    pub window_start_ns: i64,
    /// Time of the window's last sample \[ns\], the time the estimate holds for.
    pub window_end_ns: i64,
    /// Significant wave height Hs \[m\] (smoothed: the mean over the horizon).
    pub hs: f64,
    /// Peak period Tp \[s\] (smoothed: the mean over the horizon).
    pub tp: f64,
    /// The most probable of the 12 direction sectors of 30°, 1–12 (1 centred on following sea,
    /// 7 on head sea).
    pub sector: u8,
    /// Probability of each sector 1 to 12, in order (smoothed: the means).
    pub probabilities: [f64; 12],
    /// Relative wave direction β \[deg\], 0–360, from the continuous direction head (smoothed:
    /// the circular mean), when the model has one.
    pub direction_deg: Option<f64>,
    /// Smoothing horizon \[s\] of a smoothed estimate; `None` for a single window.
    pub horizon_s: Option<f64>,
    /// Standard deviation of ln Hs (≈ the relative standard deviation of Hs).
    pub hs_log_std: Option<f64>,
    /// Standard deviation of ln Tp, when the model gives one.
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
    /// The estimate of one window from its model output and the times \[ns\] of its first and
    /// last samples; no flags yet, no horizon.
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

    /// Whether no flag is set: the window is inside the model's domain (or the model has none).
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

    #[test]
    fn the_architecture_counts_an_ensembles_networks_and_tolerates_other_forms() {
        let one = r#"{"channels": 6, "filters": 16, "trunk": "separate", "parameters": 72546}"#;
        let a = Architecture::parse(one).unwrap();
        assert_eq!((a.networks, a.filters, a.parameters), (1, Some(16), Some(72546)));
        assert_eq!(a.trunk.as_deref(), Some("separate"));
        let three = r#"{"ensemble": [{"filters": 8, "trunk": "shared"}, {}, {}], "parameters": 9}"#;
        let e = Architecture::parse(three).unwrap();
        assert_eq!((e.networks, e.filters, e.parameters), (3, Some(8), Some(9)));
        // Descriptive only: anything else is no architecture, not an error.
        for bad in ["not json", r#"{"ensemble": []}"#, r#"{"ensemble": 3}"#] {
            assert_eq!(Architecture::parse(bad), None, "{bad}");
        }
    }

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

    /// The model reads at annotation the windows it was trained on: annotate's streaming
    /// resampler gives the dataset's samples (src/dataset/window.rs) for a 100-Hz record of
    /// white noise, the input whose band near and above the new Nyquist frequency any other
    /// filter would change most. Both run the same zero-phase Butterworth; the stream's blocks
    /// overlap by 40 time constants (e⁻⁴⁰ of a transient is left), so the samples agree to
    /// rounding.
    #[test]
    fn annotate_resamples_as_the_dataset_does() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let t: Vec<i64> = (0..30_000).map(|k| 1_000_000 + k * 10_000_000).collect();
        let x: Vec<Vec<f64>> = (0..2)
            .map(|_| t.iter().map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect();
        let ours = resample(&t, &x, 20.0).unwrap();
        let series = crate::dataset::window::Series {
            t_ns: t.clone(),
            values: x.clone(),
        };
        let (theirs, _, _) = crate::dataset::window::resampled_segments(&series, 20.0).unwrap();
        assert_eq!((ours.len(), theirs.len()), (1, 1));
        let (a, b) = (&ours[0], &theirs[0]);
        assert_eq!(a.len(), b.len());
        for (k, &t) in b.t_ns.iter().enumerate() {
            assert_eq!(a.time(k), t);
        }
        let worst = (0..2)
            .flat_map(|c| a.x[c].iter().zip(&b.values[c]).map(|(p, q)| (p - q).abs()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "{worst}");
    }

    #[test]
    fn resampling_keeps_a_wave_band_sine_and_splits_at_gaps() {
        // 100 Hz → 20 Hz: a 1 Hz sine keeps amplitude and phase within the anti-alias filter's
        // pass-band error (|H|² at 1 Hz of an order-8 Butterworth at 8 Hz: 1 − 4·10⁻¹⁵).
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
