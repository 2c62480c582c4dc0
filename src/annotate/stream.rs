//! Annotate's resampling and windows as a stream: a channel is read twice, once for its clock
//! ([`SampleClock`]: the median sample interval) and once for its values ([`WindowStream`]),
//! in memory that does not grow with the record's length.
//!
//! The result is [`super::resample`]'s and [`super::window_starts`]' over the whole record:
//! the zero-phase anti-alias filter runs over blocks with margins of 40 time constants of its
//! slowest pole pair, so what the margin leaves of a block edge's start-up transient (e⁻⁴⁰ of
//! the signal) is below double-precision rounding; interpolation and window positions are the
//! same arithmetic on the same indices.

use super::AnnotateError;
use crate::fuse::filter::Butterworth;

/// Two samples further apart than this many median intervals are the two sides of a gap.
pub const GAP_INTERVALS: f64 = 1.5;

pub use crate::fuse::align::SampleClock;

/// One window of the model's channels at the model's rate.
#[derive(Debug)]
pub struct Window<'a> {
    /// Which stretch without a gap it lies in, counted from 0.
    pub stretch: usize,
    /// Time of the window's first sample \[ns\].
    pub start_ns: i64,
    /// Time of its last sample \[ns\].
    pub end_ns: i64,
    /// \[channel\]\[sample\], `n` samples each.
    pub x: Vec<&'a [f64]>,
}

/// Splits a channel at gaps, resamples each stretch to the model's rate and cuts windows of `n`
/// samples every `stride`, sample by sample.
pub struct WindowStream {
    channels: usize,
    source_dt_ns: f64,
    /// Output sample interval [ns].
    dt_ns: f64,
    filter: Option<Butterworth>,
    /// Samples either side of a block that its filter run also reads.
    margin: usize,
    block: usize,
    n: usize,
    stride: usize,
    stretch: Stretch,
    /// Stretches resampled so far.
    stretches: usize,
    /// Output samples of the longest stretch so far.
    longest: usize,
}

/// The stretch being read: raw samples from `offset` on, and what has been resampled of it.
#[derive(Default)]
struct Stretch {
    /// Stretch index of `t[0]`.
    offset: usize,
    /// Time of the stretch's first sample [ns], the output clock's origin.
    t_first: i64,
    t: Vec<i64>,
    /// [channel][sample]
    x: Vec<Vec<f64>>,
    /// First sample not yet in a block.
    next_core: usize,
    /// Interpolation index: t[j] ≤ t_k < t[j + 1].
    j: usize,
    /// Next output sample.
    k: usize,
    /// Resampled values from output index `out_offset` on, [channel][sample].
    out: Vec<Vec<f64>>,
    out_offset: usize,
    /// Output index of the next window's first sample.
    next_window: usize,
}

impl Stretch {
    /// Samples of the stretch so far (those before `offset` were let go).
    fn len(&self) -> usize {
        self.offset + self.t.len()
    }
}

impl WindowStream {
    /// A stream for a channel of `channels` components whose median interval is
    /// `source_dt_ns` \[ns\], resampled to `rate` \[Hz\] and cut into windows of `n` samples every
    /// `stride`.
    pub fn new(
        channels: usize,
        source_dt_ns: i64,
        rate: f64,
        n: usize,
        stride: usize,
    ) -> Result<Self, AnnotateError> {
        let source_rate = 1e9 / source_dt_ns as f64;
        if source_rate < rate * 0.999 {
            return Err(AnnotateError::Input(format!(
                "the recording's rate {source_rate:.2} Hz is below the model's {rate} Hz: it cannot be upsampled honestly"
            )));
        }
        // Order 6 at 0.4 × rate: |H| = (1 + 1.25¹²)^(−1/2), about −12 dB at the new Nyquist
        // frequency one pass, twice that zero phase. What is left there folds to just below
        // Nyquist, far above the wave band (below 3 Hz at model scale); what would fold into the
        // band (above 17 Hz at 20 Hz) is down by about 78 dB zero phase.
        let filter = if source_rate > rate * 1.001 {
            Some(
                Butterworth::low_pass(6, 0.4 * rate, source_rate)
                    .map_err(|e| AnnotateError::Input(e.to_string()))?,
            )
        } else {
            None
        };
        // settling_samples is 8 time constants of the slowest pole pair: five of it, 40.
        let margin = filter
            .as_ref()
            .map_or(2, |f| f.settling_samples().saturating_mul(5).max(2));
        Ok(Self {
            channels,
            source_dt_ns: source_dt_ns as f64,
            dt_ns: 1e9 / rate,
            filter,
            margin,
            block: margin.saturating_mul(4).max(4096),
            n,
            stride: stride.max(1),
            stretch: Stretch::default(),
            stretches: 0,
            longest: 0,
        })
    }

    /// Takes the next sample (time \[ns\], one value per channel), calling `window` for each
    /// window it completes.
    pub fn push(&mut self, t_ns: i64, x: &[f64], window: &mut impl FnMut(Window<'_>)) {
        let s = &mut self.stretch;
        if let Some(&last) = s.t.last() {
            if t_ns.saturating_sub(last) as f64 > GAP_INTERVALS * self.source_dt_ns {
                self.finish_stretch(window);
            }
        }
        let s = &mut self.stretch;
        if s.x.is_empty() {
            s.x = vec![Vec::new(); self.channels];
            s.out = vec![Vec::new(); self.channels];
        }
        if s.len() == 0 {
            s.t_first = t_ns;
        }
        s.t.push(t_ns);
        for (c, v) in s.x.iter_mut().zip(x) {
            c.push(*v);
        }
        if s.len() >= s.next_core.saturating_add(self.block).saturating_add(self.margin) {
            self.run_block(false, window);
        }
    }

    /// Output samples of the longest stretch without a gap so far.
    pub fn longest(&self) -> usize {
        self.longest
    }

    /// Ends the record: resamples what is left and calls `window` for the last windows.
    pub fn finish(&mut self, window: &mut impl FnMut(Window<'_>)) {
        self.finish_stretch(window);
    }

    fn finish_stretch(&mut self, window: &mut impl FnMut(Window<'_>)) {
        if self.stretch.len() >= 2 {
            self.run_block(true, window);
            self.stretches += 1;
            self.longest = self.longest.max(self.stretch.k);
        }
        self.stretch = Stretch::default();
    }

    /// Filters the block [next_core, next_core + block) (to the stretch's end when `last`) with
    /// its margins, interpolates the output samples whose interval starts in it, and cuts the
    /// windows they complete.
    fn run_block(&mut self, last: bool, window: &mut impl FnMut(Window<'_>)) {
        let s = &mut self.stretch;
        let c0 = s.next_core;
        let len = s.len();
        let c1 = if last { len } else { c0 + self.block };
        let a = c0.saturating_sub(self.margin).max(s.offset);
        let b = if last { len } else { c1 + self.margin };
        let (lo, hi) = (a - s.offset, b - s.offset);
        let f: Vec<Vec<f64>> =
            s.x.iter()
                .map(|c| match &self.filter {
                    Some(bw) => bw.zero_phase(&c[lo..hi]),
                    None => c[lo..hi].to_vec(),
                })
                .collect();
        let t = |i: usize| s.t[i - s.offset];
        let t_first = s.t_first;
        let n_out = if last {
            (t(len - 1).saturating_sub(t_first) as f64 / self.dt_ns).floor() as usize + 1
        } else {
            usize::MAX
        };
        while s.k < n_out {
            let tk = t_first as f64 + s.k as f64 * self.dt_ns;
            while s.j < c1 && s.j + 2 < len && (t(s.j + 1) as f64) <= tk {
                s.j += 1;
            }
            if s.j >= c1 {
                break; // its interval starts in the next block
            }
            let (j0, j1) = (s.j, s.j + 1);
            let w = ((tk - t(j0) as f64) / t(j1).saturating_sub(t(j0)) as f64).clamp(0.0, 1.0);
            for (o, fc) in s.out.iter_mut().zip(&f) {
                o.push(fc[j0 - a] * (1.0 - w) + fc[j1 - a] * w);
            }
            s.k += 1;
            while s.next_window + self.n <= s.k {
                let from = s.next_window - s.out_offset;
                window(Window {
                    stretch: self.stretches,
                    start_ns: t_first.saturating_add((s.next_window as f64 * self.dt_ns).round() as i64),
                    end_ns: t_first
                        .saturating_add(((s.next_window + self.n - 1) as f64 * self.dt_ns).round() as i64),
                    x: s.out.iter().map(|o| &o[from..from + self.n]).collect(),
                });
                s.next_window += self.stride;
            }
        }
        s.next_core = c1;
        // Keep the next block's margin of raw samples, and the next window's outputs.
        let keep_from = c1.saturating_sub(self.margin).min(s.j).max(s.offset);
        let drop = keep_from - s.offset;
        if drop > 0 && !last {
            s.t.drain(..drop);
            for c in &mut s.x {
                c.drain(..drop);
            }
            s.offset = keep_from;
        }
        let out_drop = s.next_window.min(s.k).saturating_sub(s.out_offset);
        if out_drop > 0 {
            for o in &mut s.out {
                o.drain(..out_drop);
            }
            s.out_offset += out_drop;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The record resampled whole: the filter over each stretch at once, then interpolation.
    fn whole(t: &[i64], x: &[f64], rate: f64) -> Vec<Vec<f64>> {
        let mut d: Vec<i64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        d.sort_unstable();
        let dt = d[d.len() / 2] as f64;
        let source_rate = 1e9 / dt;
        let mut out = Vec::new();
        let mut start = 0;
        for k in 1..=t.len() {
            if k < t.len() && ((t[k] - t[k - 1]) as f64) <= GAP_INTERVALS * dt {
                continue;
            }
            let (ts, xs) = (&t[start..k], &x[start..k]);
            start = k;
            if ts.len() < 2 {
                continue;
            }
            let f = if source_rate > rate * 1.001 {
                Butterworth::low_pass(6, 0.4 * rate, source_rate)
                    .unwrap()
                    .zero_phase(xs)
            } else {
                xs.to_vec()
            };
            let dt_out = 1e9 / rate;
            let n = ((ts[ts.len() - 1] - ts[0]) as f64 / dt_out).floor() as usize + 1;
            let mut j = 0;
            out.push(
                (0..n)
                    .map(|k| {
                        let tk = ts[0] as f64 + k as f64 * dt_out;
                        while j + 2 < ts.len() && (ts[j + 1] as f64) <= tk {
                            j += 1;
                        }
                        let w = ((tk - ts[j] as f64) / (ts[j + 1] - ts[j]) as f64).clamp(0.0, 1.0);
                        f[j] * (1.0 - w) + f[j + 1] * w
                    })
                    .collect(),
            );
        }
        out
    }

    /// A jittered 100-Hz clock (±2 ms) with a 5-s gap and a lone sample after a second gap.
    fn record(len: usize) -> (Vec<i64>, Vec<f64>) {
        let mut t = Vec::new();
        let mut jitter = 12345u64;
        for k in 0..len as i64 {
            jitter = jitter
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let dj = (jitter >> 33) as i64 % 4_000_000 - 2_000_000;
            let base = if k < len as i64 * 2 / 3 { 0 } else { 5_000_000_000 };
            t.push(base + k * 10_000_000 + dj);
        }
        t.push(t[t.len() - 1] + 60_000_000_000);
        let x = t
            .iter()
            .map(|&t| {
                let s = t as f64 * 1e-9;
                (0.7 * s).sin() + 0.3 * (5.1 * s).cos() + 0.05 * (31.0 * s).sin()
            })
            .collect();
        (t, x)
    }

    fn streamed(
        t: &[i64],
        x: &[f64],
        rate: f64,
        n: usize,
        stride: usize,
    ) -> Vec<(usize, i64, i64, Vec<f64>)> {
        let mut clock = SampleClock::default();
        t.iter().for_each(|&t| clock.push(t).unwrap());
        let mut s = WindowStream::new(1, clock.median_ns().unwrap(), rate, n, stride).unwrap();
        let mut got = Vec::new();
        let mut take = |w: Window<'_>| got.push((w.stretch, w.start_ns, w.end_ns, w.x[0].to_vec()));
        for (t, x) in t.iter().zip(x) {
            s.push(*t, &[*x], &mut take);
        }
        s.finish(&mut take);
        got
    }

    #[test]
    fn blocks_give_the_whole_record_resampled_within_rounding() {
        // Stretches of 20 000 and 10 000 samples: several 4 096-sample blocks each. What the
        // margins leave of a block edge is e^-40 of the signal (amplitude ~1), far below the
        // 1e-12 allowed for the rounding of different summation orders.
        let (t, x) = record(30_000);
        for rate in [20.0, 100.0] {
            let reference = whole(&t, &x, rate);
            let got = streamed(&t, &x, rate, 1, 1);
            assert_eq!(
                got.len(),
                reference.iter().map(Vec::len).sum::<usize>(),
                "rate {rate}"
            );
            let mut k = 0;
            for (s, r) in reference.iter().enumerate() {
                for v in r {
                    assert_eq!(got[k].0, s);
                    assert!((got[k].3[0] - v).abs() < 1e-12, "rate {rate}, sample {k}");
                    k += 1;
                }
            }
        }
    }

    #[test]
    fn windows_are_every_stride_within_each_stretch() {
        let (t, x) = record(30_000);
        let (n, stride) = (800, 150);
        let reference = whole(&t, &x, 20.0);
        let got = streamed(&t, &x, 20.0, n, stride);
        let expected: Vec<(usize, usize)> = reference
            .iter()
            .enumerate()
            .flat_map(|(s, r)| {
                super::super::window_starts(r.len(), n, stride)
                    .into_iter()
                    .map(move |k| (s, k))
            })
            .collect();
        assert_eq!(got.len(), expected.len());
        for ((s, k), w) in expected.iter().zip(&got) {
            assert_eq!(w.0, *s);
            for (a, b) in w.3.iter().zip(&reference[*s][*k..*k + n]) {
                assert!((a - b).abs() < 1e-12);
            }
            let dt = 50_000_000.0;
            assert_eq!(
                w.2 - w.1,
                ((*k + n - 1) as f64 * dt).round() as i64 - (*k as f64 * dt).round() as i64
            );
        }
    }

    #[test]
    fn times_at_the_ends_of_the_range_do_not_overflow() {
        // A damaged file's times: the stream must give what it can, not panic on an overflow.
        let t = [i64::MIN, -1, 0, 1, i64::MAX - 1, i64::MAX];
        let mut clock = SampleClock::default();
        t.iter().for_each(|&t| clock.push(t).unwrap());
        let dt = clock.median_ns().unwrap();
        if let Ok(mut s) = WindowStream::new(1, dt.max(1), 1e-12, 2, 1) {
            let mut n = 0;
            for &t in &t {
                s.push(t, &[1.0], &mut |_| n += 1);
            }
            s.finish(&mut |_| n += 1);
            assert!(n < 10);
        }
    }

    #[test]
    fn the_clock_is_the_median_interval_and_refuses_disorder() {
        let mut c = SampleClock::default();
        for t in [0, 10, 20, 35, 45, 55] {
            c.push(t).unwrap();
        }
        assert_eq!(c.median_ns(), Some(10));
        assert!(c.push(55).is_err());
        assert_eq!(SampleClock::default().median_ns(), None);
    }
}
