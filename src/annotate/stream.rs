//! Annotate's resampling and windows as a stream: a channel is read twice, once for its clock
//! ([`SampleClock`]: the median sample interval) and once for its values ([`WindowStream`]),
//! in memory that does not grow with the record's length.
//!
//! The resampling is the dataset's (`crate::dataset::window`: the same rule, filter and
//! interpolation), so that a model reads at annotation the windows it was trained on: samples
//! kept as they are at the model's rate (to 0.1 %), every M-th sample at a whole multiple of
//! it, Catmull–Rom interpolation onto the model's clock otherwise, behind the same zero-phase
//! anti-alias filter. The result is the dataset's over the whole record: the filter runs over
//! blocks with margins of 40 time constants of its slowest pole pair, so what the margin leaves
//! of a block edge's start-up transient (e⁻⁴⁰ of the signal) is below double-precision
//! rounding; picking, interpolation and window positions are the same arithmetic on the same
//! indices.

use super::AnnotateError;
use crate::dataset::window::{
    catmull_rom_at, resampling_for, Resampling, ANTI_ALIAS_FRACTION, ANTI_ALIAS_ORDER,
};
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
    /// The dataset's rule for this source rate.
    how: Resampling,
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
    /// Interpolation index, t[j] ≤ t_k < t[j + 1]; kept and picked samples: the next one's.
    j: usize,
    /// Next output sample.
    k: usize,
    /// Resampled values from output index `out_offset` on, [channel][sample].
    out: Vec<Vec<f64>>,
    /// Their times [ns].
    out_t: Vec<i64>,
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
        let how = resampling_for(source_rate, rate).map_err(|_| {
            AnnotateError::Input(format!(
                "the recording's rate {source_rate:.2} Hz is below the model's {rate} Hz: it cannot be upsampled honestly"
            ))
        })?;
        // The dataset's anti-alias filter (order 8 at 0.4 × rate, zero phase): |H|² = (1 +
        // 1.25¹⁶)^(−1), about −31 dB at the new Nyquist frequency; what would fold into the wave
        // band (below 3 Hz at model scale, from above 17 Hz at 20 Hz) is down by about 104 dB.
        let filter = if how == Resampling::Keep {
            None
        } else {
            Some(
                Butterworth::low_pass(ANTI_ALIAS_ORDER, ANTI_ALIAS_FRACTION * rate, source_rate)
                    .map_err(|e| AnnotateError::Input(e.to_string()))?,
            )
        };
        // settling_samples is 8 time constants of the slowest pole pair: five of it, 40.
        let margin = filter
            .as_ref()
            .map_or(2, |f| f.settling_samples().saturating_mul(5).max(2));
        Ok(Self {
            channels,
            source_dt_ns: source_dt_ns as f64,
            dt_ns: 1e9 / rate,
            how,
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
        let step = self.dt_ns;
        loop {
            // The next output sample's time and the source samples it is made of.
            let tk = match picked_every(self.how) {
                Some(m) => {
                    let i = s.k.saturating_mul(m);
                    s.j = i;
                    if i >= c1 {
                        break; // in the next block, or past the stretch's end
                    }
                    for (o, fc) in s.out.iter_mut().zip(&f) {
                        o.push(fc[i - a]);
                    }
                    t(i)
                }
                None => {
                    let tk = t_first.saturating_add((s.k as f64 * step).round() as i64);
                    if tk > t(len - 1) {
                        break; // past the stretch's end (or its next sample is not read yet)
                    }
                    while s.j < c1 && s.j + 2 < len && t(s.j + 1) <= tk {
                        s.j += 1;
                    }
                    if s.j >= c1 {
                        break; // its interval starts in the next block
                    }
                    // Catmull–Rom through four samples, those beyond the stretch's ends
                    // repeated (as the dataset does): all within the block's margins.
                    let j0 = s.j;
                    let at = |k: isize| (j0 as isize + k).clamp(0, len as isize - 1) as usize - a;
                    let frac = (tk - t(j0)) as f64 / t(j0 + 1).saturating_sub(t(j0)) as f64;
                    for (o, fc) in s.out.iter_mut().zip(&f) {
                        o.push(catmull_rom_at(
                            [fc[at(-1)], fc[at(0)], fc[at(1)], fc[at(2)]],
                            frac,
                        ));
                    }
                    tk
                }
            };
            s.out_t.push(tk);
            s.k += 1;
            while s.next_window + self.n <= s.k {
                let from = s.next_window - s.out_offset;
                window(Window {
                    stretch: self.stretches,
                    start_ns: s.out_t[from],
                    end_ns: s.out_t[from + self.n - 1],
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
            s.out_t.drain(..out_drop);
            s.out_offset += out_drop;
        }
    }
}

/// Every how many source samples the output takes one, where it takes source samples as they
/// are (1: all, M: every M-th); `None` where it interpolates.
fn picked_every(how: Resampling) -> Option<usize> {
    match how {
        Resampling::Keep => Some(1),
        Resampling::Decimate(m) => Some(m),
        Resampling::Interpolate => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The record resampled whole by the dataset (each stretch filtered at once): per stretch
    /// of two samples or more, the times and values.
    fn whole(t: &[i64], x: &[f64], rate: f64) -> Vec<(Vec<i64>, Vec<f64>)> {
        let series = crate::dataset::window::Series {
            t_ns: t.to_vec(),
            values: vec![x.to_vec()],
        };
        let (segs, _, _) = crate::dataset::window::resampled_segments(&series, rate).unwrap();
        segs.into_iter()
            .filter(|s| s.len() >= 2)
            .map(|s| (s.t_ns, s.values.into_iter().next().unwrap()))
            .collect()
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
        // 1e-12 allowed for the rounding of different summation orders. 20 Hz picks every
        // fifth sample, 100 Hz keeps them, 30 Hz interpolates.
        let (t, x) = record(30_000);
        for rate in [20.0, 100.0, 30.0] {
            let reference = whole(&t, &x, rate);
            let got = streamed(&t, &x, rate, 1, 1);
            assert_eq!(
                got.len(),
                reference.iter().map(|r| r.1.len()).sum::<usize>(),
                "rate {rate}"
            );
            let mut k = 0;
            for (s, (times, values)) in reference.iter().enumerate() {
                for (t, v) in times.iter().zip(values) {
                    assert_eq!((got[k].0, got[k].1), (s, *t), "rate {rate}, sample {k}");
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
                super::super::window_starts(r.1.len(), n, stride)
                    .into_iter()
                    .map(move |k| (s, k))
            })
            .collect();
        assert_eq!(got.len(), expected.len());
        for ((s, k), w) in expected.iter().zip(&got) {
            let (times, values) = &reference[*s];
            assert_eq!(w.0, *s);
            for (a, b) in w.3.iter().zip(&values[*k..*k + n]) {
                assert!((a - b).abs() < 1e-12);
            }
            assert_eq!((w.1, w.2), (times[*k], times[*k + n - 1]));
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
