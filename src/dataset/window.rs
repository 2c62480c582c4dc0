//! Windows of one recording: sample rate and gaps, resampling to the dataset rate behind an
//! anti-alias low-pass, window positions, and the label each window takes.

use std::ops::Range;

use super::{count, Counts, DatasetError, Label, Origin, Skip, Window};
use crate::fuse::filter::Butterworth;

/// Order of the anti-alias Butterworth; run forwards and backwards, so |H|² of this order.
pub const ANTI_ALIAS_ORDER: usize = 8;
/// Anti-alias cut-off as a fraction of the dataset rate: below its Nyquist frequency (0.5).
pub const ANTI_ALIAS_FRACTION: f64 = 0.4;
/// Rates this close (relative) are equal, and rate ratios this close to a whole number whole.
pub const RATE_TOLERANCE: f64 = 1e-3;
/// A step longer than this many nominal sample intervals is a gap: no window spans it.
pub const GAP_FACTOR: f64 = 1.5;

/// Window length, stride and rate of a dataset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowSpec {
    /// Window length \[s\] (default: 40, the thesis' case length).
    pub window_s: f64,
    /// Step from one window's start to the next \[s\] (default: 40, the window length: no overlap).
    pub stride_s: f64,
    /// Sample rate of the windows \[Hz\] (default: 20).
    pub rate_hz: f64,
}

impl Default for WindowSpec {
    /// 40-s windows (the thesis' case length) at 20 Hz, side by side.
    fn default() -> Self {
        Self {
            window_s: 40.0,
            stride_s: 40.0,
            rate_hz: 20.0,
        }
    }
}

/// `x` as a whole number when it is one (to 1e-6), for sample counts given in seconds × Hz.
fn whole(x: f64) -> Option<usize> {
    let r = x.round();
    ((x - r).abs() < 1e-6 && r >= 1.0).then_some(r as usize)
}

impl WindowSpec {
    /// Checks that window and stride are whole numbers of samples at the rate.
    pub fn new(window_s: f64, stride_s: f64, rate_hz: f64) -> Result<Self, DatasetError> {
        let bad = |what: &str, v: f64| DatasetError::Options(format!("{what} {v}: must be positive"));
        for (what, v) in [
            ("window length", window_s),
            ("stride", stride_s),
            ("sample rate", rate_hz),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(bad(what, v));
            }
        }
        for (what, v) in [("window length", window_s), ("stride", stride_s)] {
            if whole(v * rate_hz).is_none() {
                return Err(DatasetError::Options(format!(
                    "{what} {v} s at {rate_hz} Hz is not a whole number of samples"
                )));
            }
        }
        Ok(Self {
            window_s,
            stride_s,
            rate_hz,
        })
    }

    /// N: samples per window and channel.
    pub fn samples(&self) -> usize {
        whole(self.window_s * self.rate_hz).unwrap_or(1)
    }

    /// S: samples from one window's start to the next.
    pub fn stride_samples(&self) -> usize {
        whole(self.stride_s * self.rate_hz).unwrap_or(1)
    }

    /// The time a window covers, N sample intervals \[ns\].
    pub fn duration_ns(&self) -> i64 {
        (self.samples() as f64 * 1e9 / self.rate_hz).round() as i64
    }

    /// Whether an estimate whose window runs from `start_ns` to `end_ns` is one of these
    /// windows, to half a sample. `seastate.SeaStateEstimate` stamps `window_end` at the last
    /// sample, so a window of N samples spans (N − 1)/rate (what annotate writes); the nominal
    /// N/rate, as other tools write it, is taken too.
    pub fn fits_estimate_window(&self, start_ns: i64, end_ns: i64) -> bool {
        let half = (0.5e9 / self.rate_hz).round() as i64;
        let dt = (1e9 / self.rate_hz).round() as i64;
        let span = end_ns - start_ns;
        [self.duration_ns() - dt, self.duration_ns()]
            .iter()
            .any(|want| (span - want).abs() <= half)
    }

    /// Start indices of the windows in `n` samples: 0, S, 2S, ... while a whole window fits,
    /// so floor((n − N) / S) + 1 of them when n ≥ N.
    pub fn starts(&self, n: usize) -> Vec<usize> {
        let (w, s) = (self.samples(), self.stride_samples());
        if n < w {
            return Vec::new();
        }
        (0..=(n - w) / s).map(|j| j * s).collect()
    }
}

/// Samples of several channels on one clock.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Sample times, log time \[ns\].
    pub t_ns: Vec<i64>,
    /// \[channel\]\[sample\]
    pub values: Vec<Vec<f64>>,
}

impl Series {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.t_ns.is_empty()
    }

    fn slice(&self, r: Range<usize>) -> Series {
        Series {
            t_ns: self.t_ns[r.clone()].to_vec(),
            values: self.values.iter().map(|v| v[r.clone()].to_vec()).collect(),
        }
    }

    /// Puts samples in time order and keeps the first of repeated timestamps; returns how many
    /// were out of order and how many repeated.
    pub fn sort_and_dedup(&mut self) -> (usize, usize) {
        let disorder = self.t_ns.windows(2).filter(|w| w[1] < w[0]).count();
        if disorder > 0 {
            let mut idx: Vec<usize> = (0..self.len()).collect();
            idx.sort_by_key(|&i| (self.t_ns[i], i));
            self.t_ns = idx.iter().map(|&i| self.t_ns[i]).collect();
            for v in &mut self.values {
                *v = idx.iter().map(|&i| v[i]).collect();
            }
        }
        let keep: Vec<bool> = (0..self.len())
            .map(|i| i == 0 || self.t_ns[i] != self.t_ns[i - 1])
            .collect();
        let repeated = keep.iter().filter(|k| !**k).count();
        if repeated > 0 {
            let mut it = keep.iter();
            self.t_ns.retain(|_| *it.next().unwrap_or(&true));
            for v in &mut self.values {
                let mut it = keep.iter();
                v.retain(|_| *it.next().unwrap_or(&true));
            }
        }
        (disorder, repeated)
    }
}

/// The nominal sample interval: the median step between timestamps \[ns\].
pub fn nominal_interval_ns(t: &[i64]) -> Option<i64> {
    let mut d: Vec<i64> = t.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0).collect();
    if d.is_empty() {
        return None;
    }
    let mid = d.len() / 2;
    Some(*d.select_nth_unstable(mid).1)
}

/// Runs of samples without a gap (a step over [`GAP_FACTOR`] nominal intervals).
pub fn segments(t: &[i64], interval_ns: i64) -> Vec<Range<usize>> {
    let limit = GAP_FACTOR * interval_ns as f64;
    let mut out = Vec::new();
    let mut start = 0;
    for k in 1..t.len() {
        if (t[k] - t[k - 1]) as f64 > limit {
            out.push(start..k);
            start = k;
        }
    }
    if start < t.len() {
        out.push(start..t.len());
    }
    out
}

/// How a source rate becomes the dataset rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Resampling {
    /// Already at the rate.
    Keep,
    /// Anti-alias low-pass, then every M-th sample.
    Decimate(usize),
    /// Anti-alias low-pass, then cubic (Catmull–Rom) interpolation onto the dataset's clock:
    /// for a rate that is not a whole multiple of the dataset's.
    Interpolate,
}

/// Chooses the resampling; a source slower than the dataset is refused (nothing to invent).
pub fn resampling_for(source_hz: f64, target_hz: f64) -> Result<Resampling, Skip> {
    let ratio = source_hz / target_hz;
    if (ratio - 1.0).abs() < RATE_TOLERANCE {
        return Ok(Resampling::Keep);
    }
    if ratio < 1.0 {
        return Err(Skip::RateTooLow { source_hz, target_hz });
    }
    let m = ratio.round();
    Ok(if (ratio - m).abs() < RATE_TOLERANCE * ratio {
        Resampling::Decimate(m as usize)
    } else {
        Resampling::Interpolate
    })
}

/// The anti-alias filter for `target_hz` at `source_hz`.
pub fn anti_alias(source_hz: f64, target_hz: f64) -> Butterworth {
    Butterworth::low_pass(ANTI_ALIAS_ORDER, ANTI_ALIAS_FRACTION * target_hz, source_hz)
        .expect("0.4 of a lower rate lies below the source's Nyquist frequency")
}

/// One gap-free segment at `source_hz` brought to `target_hz` as `how` says.
pub fn resample(seg: &Series, source_hz: f64, target_hz: f64, how: Resampling) -> Series {
    if how == Resampling::Keep || seg.len() < 2 {
        return seg.clone();
    }
    let filter = anti_alias(source_hz, target_hz);
    let filtered: Vec<Vec<f64>> = seg.values.iter().map(|v| filter.zero_phase(v)).collect();
    match how {
        Resampling::Decimate(m) => {
            let idx: Vec<usize> = (0..seg.len()).step_by(m).collect();
            Series {
                t_ns: idx.iter().map(|&i| seg.t_ns[i]).collect(),
                values: filtered
                    .iter()
                    .map(|v| idx.iter().map(|&i| v[i]).collect())
                    .collect(),
            }
        }
        _ => {
            let (t0, t_end) = (seg.t_ns[0], seg.t_ns[seg.len() - 1]);
            let step = 1e9 / target_hz;
            let clock: Vec<i64> = (0..)
                .map(|j| t0 + (j as f64 * step).round() as i64)
                .take_while(|t| *t <= t_end)
                .collect();
            Series {
                values: filtered
                    .iter()
                    .map(|v| clock.iter().map(|&t| catmull_rom(&seg.t_ns, v, t)).collect())
                    .collect(),
                t_ns: clock,
            }
        }
    }
}

/// Cubic Catmull–Rom interpolation of (t, x) at `at` (t ascending, nearly uniform): exact for
/// quadratics; neighbours past the ends are clamped.
fn catmull_rom(t: &[i64], x: &[f64], at: i64) -> f64 {
    let n = t.len();
    let i = t.partition_point(|&v| v <= at).saturating_sub(1).min(n - 2);
    let s = (at - t[i]) as f64 / (t[i + 1] - t[i]) as f64;
    let p = |k: isize| x[(i as isize + k).clamp(0, n as isize - 1) as usize];
    catmull_rom_at([p(-1), p(0), p(1), p(2)], s)
}

/// The Catmull–Rom spline through `p[1]` (at `s` = 0) and `p[2]` (at 1), its tangents from
/// the neighbours `p[0]` and `p[3]`.
pub fn catmull_rom_at([p0, p1, p2, p3]: [f64; 4], s: f64) -> f64 {
    0.5 * (2.0 * p1
        + (p2 - p0) * s
        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * s * s
        + (3.0 * (p1 - p2) + p3 - p0) * s * s * s)
}

/// Which label a window [start, end) takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LabelMatch<'a> {
    /// The label whose validity interval holds the whole window.
    Within(&'a Label),
    /// The window overlaps a label's interval but no single interval holds it.
    Straddles,
    /// No label interval overlaps it.
    Outside,
}

/// The label a window [start_ns, end_ns) of log time \[ns\] takes: the first whose validity
/// holds it whole; else whether it overlaps one.
pub fn match_label(labels: &[Label], start_ns: i64, end_ns: i64) -> LabelMatch<'_> {
    if let Some(l) = labels
        .iter()
        .find(|l| l.valid_from_ns <= start_ns && end_ns <= l.valid_to_ns)
    {
        return LabelMatch::Within(l);
    }
    if labels
        .iter()
        .any(|l| l.valid_from_ns < end_ns && start_ns < l.valid_to_ns)
    {
        LabelMatch::Straddles
    } else {
        LabelMatch::Outside
    }
}

/// Windows dropped because they straddle a label change.
pub const DROP_STRADDLES: &str = "straddles a label change";
/// Windows dropped because no label interval covers them (labelled recordings).
pub const DROP_OUTSIDE: &str = "outside every label interval";
/// Windows dropped because a sample is NaN or infinite.
pub const DROP_NON_FINITE: &str = "NaN or infinite sample";

/// What the adapter read from one recording: the selected channels and the labels.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingData {
    /// The recording's path as given.
    pub source_file: String,
    /// The `case.json` attachment's `id`, else the file stem.
    pub case_id: String,
    /// Origin when no label says (case.json: simulation; else lab).
    pub origin: Origin,
    /// The case's seed from case.json, when it has one.
    pub case_seed: Option<u64>,
    /// The selected channels at the source rate, in time order, each timestamp once.
    pub series: Series,
    /// The labels of `/sea_state/truth`, sorted by the start of their validity.
    pub labels: Vec<Label>,
}

/// How windows are cut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowOptions {
    /// Window length, stride and rate.
    pub spec: WindowSpec,
    /// Keep windows without a label (null label columns, no split) instead of skipping.
    /// False in the default build options; curation always keeps them.
    pub keep_unlabelled: bool,
}

/// The windows of one recording and what was dropped on the way.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Windowed {
    /// The windows, in time order within each gap-free stretch, not yet numbered.
    pub windows: Vec<Window>,
    /// Windows cut but not kept, by reason.
    pub dropped: Counts,
    /// The source's rate, from the median step between timestamps \[Hz\].
    pub source_rate_hz: f64,
    /// How the source was brought to the dataset rate.
    pub resampling: Option<Resampling>,
    /// What a person should hear about the recording, reported with the input.
    pub warnings: Vec<String>,
}

/// The series resampled to the dataset rate, segment by segment (gaps split it).
pub fn resampled_segments(series: &Series, rate_hz: f64) -> Result<(Vec<Series>, f64, Resampling), Skip> {
    let too_short = |samples| Skip::TooShort {
        samples,
        needed: 2,
        rate_hz,
    };
    let interval = nominal_interval_ns(&series.t_ns).ok_or(too_short(series.len()))?;
    let source_hz = 1e9 / interval as f64;
    let how = resampling_for(source_hz, rate_hz)?;
    let segs = segments(&series.t_ns, interval)
        .into_iter()
        .map(|r| resample(&series.slice(r), source_hz, rate_hz, how))
        .collect();
    Ok((segs, source_hz, how))
}

/// The window of `seg` from sample `i` as a row of `rec`, with `label`; `None` when one of its
/// samples is NaN or infinite.
pub fn window_at(
    rec: &RecordingData,
    seg: &Series,
    i: usize,
    spec: &WindowSpec,
    source_hz: f64,
    label: Option<Label>,
) -> Option<Window> {
    let n = spec.samples();
    let signals: Vec<Vec<f32>> = seg
        .values
        .iter()
        .map(|v| v[i..i + n].iter().map(|&x| x as f32).collect())
        .collect();
    if signals.iter().flatten().any(|x| !x.is_finite()) {
        return None;
    }
    let start_ns = seg.t_ns[i];
    Some(Window {
        source_file: rec.source_file.clone(),
        case_id: rec.case_id.clone(),
        k: 0,
        start_s: (start_ns - rec.series.t_ns[0]) as f64 * 1e-9,
        start_ns,
        sample_rate_hz: spec.rate_hz,
        source_rate_hz: source_hz,
        origin: label.as_ref().map_or(rec.origin, |l| l.origin),
        seed: label.as_ref().and_then(|l| l.seed).or(rec.case_seed),
        label,
        signals,
        split: None,
        estimate: None,
    })
}

/// Cuts the windows of one recording. A recording is skipped when it has no label (unless
/// unlabelled windows are kept), when its rate is below the dataset's, or when no gap-free
/// stretch holds one window.
pub fn windows_of(rec: &RecordingData, opts: &WindowOptions) -> Result<Windowed, Skip> {
    if rec.labels.is_empty() && !opts.keep_unlabelled {
        return Err(Skip::NoLabel);
    }
    let spec = &opts.spec;
    let (segs, source_hz, how) = resampled_segments(&rec.series, spec.rate_hz)?;
    let longest = segs.iter().map(Series::len).max().unwrap_or(0);
    if longest < spec.samples() {
        return Err(Skip::TooShort {
            samples: longest,
            needed: spec.samples(),
            rate_hz: spec.rate_hz,
        });
    }
    let mut out = Windowed {
        source_rate_hz: source_hz,
        resampling: Some(how),
        ..Windowed::default()
    };
    for seg in &segs {
        for start in spec.starts(seg.len()) {
            let start_ns = seg.t_ns[start];
            let label = match match_label(&rec.labels, start_ns, start_ns + spec.duration_ns()) {
                LabelMatch::Within(l) => Some(l.clone()),
                LabelMatch::Straddles => {
                    count(&mut out.dropped, DROP_STRADDLES, 1);
                    continue;
                }
                LabelMatch::Outside if opts.keep_unlabelled => None,
                LabelMatch::Outside => {
                    count(&mut out.dropped, DROP_OUTSIDE, 1);
                    continue;
                }
            };
            match window_at(rec, seg, start, spec, source_hz, label) {
                Some(w) => out.windows.push(w),
                None => count(&mut out.dropped, DROP_NON_FINITE, 1),
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_estimate_window_fits_by_its_last_sample_or_its_nominal_length() {
        let spec = WindowSpec::default(); // 40 s, 800 samples at 20 Hz
        let s = 1_000_000_000;
        // annotate: 800 samples, the last at 39.95 s; a nominal 40-s window.
        assert!(spec.fits_estimate_window(s, s + 39_950_000_000));
        assert!(spec.fits_estimate_window(s, s + 40_000_000_000));
        // 799 or 802 samples are another window.
        assert!(!spec.fits_estimate_window(s, s + 39_900_000_000 - 1));
        assert!(!spec.fits_estimate_window(s, s + 40_100_000_000));
        assert!(!spec.fits_estimate_window(s, s + 20_000_000_000));
    }
    use crate::dataset::testing::label;
    use std::f64::consts::PI;

    fn clock(n: usize, rate: f64) -> Vec<i64> {
        (0..n).map(|k| (k as f64 * 1e9 / rate).round() as i64).collect()
    }

    fn sine_series(f: f64, phase: f64, rate: f64, seconds: f64) -> Series {
        let t = clock((seconds * rate).round() as usize, rate);
        let x = t
            .iter()
            .map(|&t| (2.0 * PI * f * t as f64 * 1e-9 + phase).sin())
            .collect();
        Series {
            t_ns: t,
            values: vec![x],
        }
    }

    #[test]
    fn window_count_is_floor_of_length_minus_window_over_stride_plus_one() {
        for (t, w, s) in [
            (40.0, 40.0, 40.0),
            (120.0, 40.0, 20.0),
            (130.0, 40.0, 20.0),
            (100.0, 10.0, 3.0),
            (39.95, 40.0, 40.0),
        ] {
            let spec = WindowSpec::new(w, s, 20.0).unwrap();
            let n = (t * 20.0_f64).round() as usize;
            let expected = if t >= w {
                ((t - w) / s).floor() as usize + 1
            } else {
                0
            };
            let starts = spec.starts(n);
            assert_eq!(starts.len(), expected, "T {t} W {w} S {s}");
            assert!(starts.iter().all(|&k| k + spec.samples() <= n));
        }
    }

    #[test]
    fn options_that_are_not_whole_samples_are_refused() {
        assert!(WindowSpec::new(40.0, 40.0, 20.0).is_ok());
        assert!(WindowSpec::new(40.01, 40.0, 20.0).is_err());
        assert!(WindowSpec::new(40.0, 0.0, 20.0).is_err());
        assert!(WindowSpec::new(40.0, 20.0, -1.0).is_err());
    }

    #[test]
    fn rates_choose_keep_decimate_interpolate_or_refuse() {
        assert_eq!(resampling_for(20.0, 20.0), Ok(Resampling::Keep));
        assert_eq!(resampling_for(100.0, 20.0), Ok(Resampling::Decimate(5)));
        assert_eq!(resampling_for(99.99, 20.0), Ok(Resampling::Decimate(5)));
        assert_eq!(resampling_for(50.0, 20.0), Ok(Resampling::Interpolate));
        assert!(matches!(resampling_for(10.0, 20.0), Err(Skip::RateTooLow { .. })));
    }

    /// Amplitude and phase of x against sin(2πft + φ) by projection on sin and cos over the
    /// middle of the record (away from the reflected ends).
    fn amplitude_phase(t: &[i64], x: &[f64], f: f64) -> (f64, f64) {
        let (lo, hi) = (x.len() / 5, 4 * x.len() / 5);
        let (mut s, mut c, mut n) = (0.0, 0.0, 0.0);
        for k in lo..hi {
            let w = 2.0 * PI * f * t[k] as f64 * 1e-9;
            s += x[k] * w.sin();
            c += x[k] * w.cos();
            n += 1.0;
        }
        let (s, c) = (2.0 * s / n, 2.0 * c / n);
        (s.hypot(c), c.atan2(s))
    }

    #[test]
    fn decimating_a_sine_keeps_amplitude_and_phase_within_the_pass_band_error() {
        // 100 → 20 Hz behind an order-8 zero-phase Butterworth at 8 Hz. In the wave band (up to
        // 3 Hz) |H|² = 1/(1 + (f/8)^16) (bilinear warping makes it flatter still): the
        // amplitude error is below 2e-7 at 3 Hz, and zero phase means no shift at all.
        // Tolerances: that bound plus the projection's leakage over a non-whole number of
        // periods (< 1e-3 over 90 s).
        for (f, phase) in [(0.5, 0.3), (1.0, 1.2), (3.0, -0.7)] {
            let s = sine_series(f, phase, 100.0, 150.0);
            let filter = anti_alias(100.0, 20.0);
            let pass_band_error = 1.0 - filter.gain(f).powi(2);
            assert!(pass_band_error < 2e-7, "{f} Hz: {pass_band_error}");
            let r = resample(&s, 100.0, 20.0, Resampling::Decimate(5));
            assert_eq!(r.len(), 3000);
            assert_eq!(r.t_ns[1] - r.t_ns[0], 50_000_000);
            let (a, p) = amplitude_phase(&r.t_ns, &r.values[0], f);
            assert!((a - 1.0).abs() < 1e-3 + pass_band_error, "{f} Hz: amplitude {a}");
            assert!((p - phase).abs() < 1e-3, "{f} Hz: phase {p} vs {phase}");
        }
    }

    #[test]
    fn content_above_the_new_nyquist_frequency_is_taken_out_before_decimating() {
        // 14 Hz at 100 Hz would alias to 6 Hz at 20 Hz; the filter passes |H(14)|² ≈ 6e-5, so
        // of the sine's RMS 0.71 about 4e-5 is left.
        let s = sine_series(14.0, 0.0, 100.0, 60.0);
        let r = resample(&s, 100.0, 20.0, Resampling::Decimate(5));
        let mid = &r.values[0][200..1000];
        let rms = (mid.iter().map(|v| v * v).sum::<f64>() / mid.len() as f64).sqrt();
        assert!(rms < 2e-4, "{rms}");
    }

    #[test]
    fn interpolating_from_a_rate_that_is_not_a_multiple_keeps_the_wave_band() {
        // 50 → 20 Hz: anti-alias filter, then Catmull–Rom. Its error on a sine is third order
        // in ωh; at 1 Hz (ωh = 0.126) well below 1e-3, at 3 Hz (ωh = 0.377) below 1 %.
        for (f, tol) in [(1.0, 1e-3), (3.0, 1e-2)] {
            let s = sine_series(f, 0.4, 50.0, 100.0);
            let r = resample(&s, 50.0, 20.0, Resampling::Interpolate);
            assert_eq!(r.t_ns[1] - r.t_ns[0], 50_000_000);
            let worst = r
                .t_ns
                .iter()
                .zip(&r.values[0])
                .skip(100)
                .take(r.len() - 200)
                .map(|(&t, &x)| (x - (2.0 * PI * f * t as f64 * 1e-9 + 0.4).sin()).abs())
                .fold(0.0, f64::max);
            assert!(worst < tol, "{f} Hz: {worst}");
        }
    }

    #[test]
    fn gaps_split_the_series_and_no_window_spans_one() {
        let mut t = clock(1000, 20.0);
        for v in t.iter_mut().skip(500) {
            *v += 2_000_000_000; // a 2-s hole after 25 s
        }
        let r = segments(&t, 50_000_000);
        assert_eq!(r, vec![0..500, 500..1000]);
        let rec = RecordingData {
            source_file: "a.mcap".into(),
            case_id: "a".into(),
            origin: Origin::Simulation,
            case_seed: None,
            series: Series {
                values: vec![vec![0.0; 1000]],
                t_ns: t,
            },
            labels: vec![label(0.03, 1.0, 1, Some(2))],
        };
        let opts = WindowOptions {
            spec: WindowSpec::new(20.0, 20.0, 20.0).unwrap(),
            keep_unlabelled: false,
        };
        let w = windows_of(&rec, &opts).unwrap();
        // 25 s on each side: one 20-s window each, the second starting after the gap.
        assert_eq!(w.windows.len(), 2);
        assert_eq!(w.windows[1].start_ns, 27_000_000_000);
        assert!((w.windows[1].start_s - 27.0).abs() < 1e-12);
    }

    #[test]
    fn a_window_takes_the_label_that_holds_it_and_straddling_windows_are_dropped() {
        let mut a = label(0.03, 1.0, 1, Some(2));
        let mut b = label(0.05, 1.2, 4, Some(3));
        a.valid_from_ns = 0;
        a.valid_to_ns = 60_000_000_000;
        b.valid_from_ns = 60_000_000_000;
        b.valid_to_ns = 200_000_000_000;
        let rec = RecordingData {
            source_file: "lab.mcap".into(),
            case_id: "lab".into(),
            origin: Origin::Lab,
            case_seed: None,
            series: sine_series(1.0, 0.0, 100.0, 180.0),
            labels: vec![a.clone(), b.clone()],
        };
        let opts = WindowOptions {
            spec: WindowSpec::new(40.0, 20.0, 20.0).unwrap(),
            keep_unlabelled: false,
        };
        let w = windows_of(&rec, &opts).unwrap();
        // Starts 0, 20, ..., 140 s: [0,40) and [20,60) take a; [40,80) straddles; the five
        // from [60,100) to [140,180) take b.
        let sectors: Vec<u8> = w.windows.iter().map(|w| w.sector().unwrap()).collect();
        assert_eq!(sectors, [1, 1, 4, 4, 4, 4, 4]);
        assert_eq!(w.dropped.get(DROP_STRADDLES), Some(&1));
        assert!(w.windows.iter().all(|w| w.signals[0].len() == 800));
        assert_eq!(w.source_rate_hz, 100.0);
    }

    #[test]
    fn unlabelled_short_and_slow_recordings_are_skipped_with_their_reason() {
        let mut rec = RecordingData {
            source_file: "x.mcap".into(),
            case_id: "x".into(),
            origin: Origin::Lab,
            case_seed: Some(9),
            series: sine_series(1.0, 0.0, 100.0, 50.0),
            labels: vec![],
        };
        let mut opts = WindowOptions {
            spec: WindowSpec::default(),
            keep_unlabelled: false,
        };
        assert_eq!(windows_of(&rec, &opts).unwrap_err(), Skip::NoLabel);
        opts.keep_unlabelled = true;
        let w = windows_of(&rec, &opts).unwrap();
        assert_eq!(w.windows.len(), 1);
        assert!(w.windows[0].label.is_none());
        assert_eq!(w.windows[0].seed, Some(9));
        rec.series = sine_series(1.0, 0.0, 100.0, 30.0);
        assert!(matches!(
            windows_of(&rec, &opts).unwrap_err(),
            Skip::TooShort {
                samples: 600,
                needed: 800,
                ..
            }
        ));
        rec.series = sine_series(1.0, 0.0, 10.0, 100.0);
        assert!(matches!(
            windows_of(&rec, &opts).unwrap_err(),
            Skip::RateTooLow { .. }
        ));
    }

    #[test]
    fn sorting_puts_samples_in_order_and_drops_repeats() {
        let mut s = Series {
            t_ns: vec![0, 20, 10, 10, 30],
            values: vec![vec![0.0, 2.0, 1.0, 9.0, 3.0]],
        };
        assert_eq!(s.sort_and_dedup(), (1, 1));
        assert_eq!(s.t_ns, [0, 10, 20, 30]);
        assert_eq!(s.values[0], [0.0, 1.0, 2.0, 3.0]);
    }
}
