//! Filters for IMU signals: Butterworth low-pass as second-order sections, run causally or
//! forwards-and-backwards (zero phase), finite-difference differentiators and bias removal.
//!
//! Design by the bilinear transform with pre-warping (Oppenheim & Schafer, *Discrete-Time
//! Signal Processing*, 3rd ed., §7.1.2); the analog prototype's poles lie evenly on the unit
//! circle's left half (Butterworth): p_k = exp(iπ(2k + N − 1) / 2N), k = 1..N.

use std::f64::consts::PI;

use thiserror::Error;

/// Why a low-pass cannot be designed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FilterError {
    /// The cut-off is not strictly between 0 and half the sample rate (or is NaN).
    #[error("low-pass cut-off {cutoff_hz} Hz must lie between 0 and half the sample rate ({nyquist_hz} Hz)")]
    Cutoff {
        /// The cut-off asked for \[Hz\].
        cutoff_hz: f64,
        /// Half the sample rate \[Hz\].
        nyquist_hz: f64,
    },
    /// The order is not between 1 and 12.
    #[error("filter order {0} must be between 1 and 12")]
    Order(usize),
}

/// One second-order section, a0 = 1: H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    /// Numerator coefficients b0, b1, b2.
    pub b: [f64; 3],
    /// Denominator coefficients a1, a2 (a0 = 1).
    pub a: [f64; 2],
}

impl Biquad {
    /// Gain at z = 1 (DC).
    pub fn dc_gain(&self) -> f64 {
        (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1])
    }

    /// State of the transposed direct form II that a constant input `x` holds still.
    fn steady_state(&self, x: f64) -> [f64; 2] {
        let y = self.dc_gain() * x;
        let s2 = self.b[2] * x - self.a[1] * y;
        let s1 = self.b[1] * x - self.a[0] * y + s2;
        [s1, s2]
    }

    /// One step of the transposed direct form II.
    #[inline]
    fn step(&self, s: &mut [f64; 2], x: f64) -> f64 {
        let y = self.b[0] * x + s[0];
        s[0] = self.b[1] * x - self.a[0] * y + s[1];
        s[1] = self.b[2] * x - self.a[1] * y;
        y
    }
}

/// A Butterworth low-pass filter as a cascade of second-order sections.
#[derive(Debug, Clone, PartialEq)]
pub struct Butterworth {
    /// Order N, 1 to 12.
    pub order: usize,
    /// The −3 dB point of one pass \[Hz\].
    pub cutoff_hz: f64,
    /// Sample rate of the signals it filters \[Hz\].
    pub sample_rate_hz: f64,
    /// The sections, applied in turn: one per conjugate pole pair, then for an odd order a
    /// first-order one (b2 = a2 = 0) for the real pole.
    pub sections: Vec<Biquad>,
}

impl Butterworth {
    /// An order-N low-pass with its −3 dB point at `cutoff_hz` (for one pass).
    pub fn low_pass(order: usize, cutoff_hz: f64, sample_rate_hz: f64) -> Result<Self, FilterError> {
        if !(1..=12).contains(&order) {
            return Err(FilterError::Order(order));
        }
        let nyquist_hz = sample_rate_hz / 2.0;
        if !(cutoff_hz > 0.0 && cutoff_hz < nyquist_hz) {
            return Err(FilterError::Cutoff {
                cutoff_hz,
                nyquist_hz,
            });
        }
        // Pre-warped analog cut-off for the bilinear map s = K (z − 1)/(z + 1), K = 2 fs.
        let k = 2.0 * sample_rate_hz;
        let wc = k * (PI * cutoff_hz / sample_rate_hz).tan();
        let mut sections = Vec::new();
        for i in 0..order / 2 {
            // Conjugate pole pair at angle θ from the negative real axis: s² + 2 sin(θ') wc s + wc².
            let angle = PI * (2 * i + 1) as f64 / (2 * order) as f64;
            let q = 2.0 * angle.sin() * wc;
            let a0 = k * k + q * k + wc * wc;
            sections.push(Biquad {
                b: [wc * wc / a0, 2.0 * wc * wc / a0, wc * wc / a0],
                a: [2.0 * (wc * wc - k * k) / a0, (k * k - q * k + wc * wc) / a0],
            });
        }
        if order % 2 == 1 {
            // The real pole −wc: H(s) = wc / (s + wc).
            let a0 = k + wc;
            sections.push(Biquad {
                b: [wc / a0, wc / a0, 0.0],
                a: [(wc - k) / a0, 0.0],
            });
        }
        Ok(Self {
            order,
            cutoff_hz,
            sample_rate_hz,
            sections,
        })
    }

    /// |H(e^{iω})| at frequency `f_hz` for one pass.
    pub fn gain(&self, f_hz: f64) -> f64 {
        let w = 2.0 * PI * f_hz / self.sample_rate_hz;
        let z1 = (w.cos(), -w.sin()); // z⁻¹
        let z2 = ((2.0 * w).cos(), -(2.0 * w).sin());
        let mut g = 1.0;
        for s in &self.sections {
            let num = (
                s.b[0] + s.b[1] * z1.0 + s.b[2] * z2.0,
                s.b[1] * z1.1 + s.b[2] * z2.1,
            );
            let den = (1.0 + s.a[0] * z1.0 + s.a[1] * z2.0, s.a[0] * z1.1 + s.a[1] * z2.1);
            g *= (num.0.hypot(num.1)) / (den.0.hypot(den.1));
        }
        g
    }

    /// Group delay of one causal pass at low frequency \[s\]: τ₀ = Σ_k sin((2k − 1)π / 2N) / ωc
    /// for the analog prototype (the poles' real parts over |p|²), which the bilinear map keeps
    /// to first order for fc ≪ fs. The lag of the causal path, for signals well below cut-off.
    pub fn group_delay_s(&self) -> f64 {
        let n = self.order;
        let wc = 2.0 * PI * self.cutoff_hz;
        (1..=n)
            .map(|k| (PI * (2 * k - 1) as f64 / (2 * n) as f64).sin())
            .sum::<f64>()
            / wc
    }

    /// Number of samples the filter takes to settle (about 8 time constants of the slowest
    /// pole pair), the length of the reflection padding of [`Self::zero_phase`].
    pub fn settling_samples(&self) -> usize {
        let slowest = (PI / (2 * self.order) as f64).sin() * 2.0 * PI * self.cutoff_hz;
        (8.0 / slowest * self.sample_rate_hz).ceil() as usize
    }

    /// A causal run over `x`, started in the steady state of its first value.
    pub fn causal(&self, x: &[f64]) -> Vec<f64> {
        let mut out = x.to_vec();
        let mut state = CausalState::new(self, x.first().copied().unwrap_or(0.0));
        for v in &mut out {
            *v = state.push(self, *v);
        }
        out
    }

    /// Forward and backward (zero phase, |H|² — so −6 dB at the cut-off), with the ends padded
    /// by odd reflection about the end values so the start-up transient falls in the padding
    /// (Gustafsson's method in spirit: the state starts at steady state of the padded edge).
    pub fn zero_phase(&self, x: &[f64]) -> Vec<f64> {
        let n = x.len();
        if n < 2 {
            return x.to_vec();
        }
        let pad = self.settling_samples().min(n - 1);
        let mut ext = Vec::with_capacity(n + 2 * pad);
        for i in (1..=pad).rev() {
            ext.push(2.0 * x[0] - x[i]);
        }
        ext.extend_from_slice(x);
        for i in 1..=pad {
            ext.push(2.0 * x[n - 1] - x[n - 1 - i]);
        }
        let mut y = self.causal(&ext);
        y.reverse();
        let mut y = self.causal(&y);
        y.reverse();
        y[pad..pad + n].to_vec()
    }
}

/// The running state of a causal Butterworth filter, for streaming.
#[derive(Debug, Clone)]
pub struct CausalState {
    states: Vec<[f64; 2]>,
}

impl CausalState {
    /// Starts in the steady state of the constant input `x0`, so no start-up step is seen.
    pub fn new(filter: &Butterworth, x0: f64) -> Self {
        let mut x = x0;
        let states = filter
            .sections
            .iter()
            .map(|s| {
                let st = s.steady_state(x);
                x *= s.dc_gain();
                st
            })
            .collect();
        Self { states }
    }

    /// Filters the next sample `x` through `filter`, the filter this state was made for, and
    /// returns the output.
    #[inline]
    pub fn push(&mut self, filter: &Butterworth, x: f64) -> f64 {
        filter
            .sections
            .iter()
            .zip(&mut self.states)
            .fold(x, |v, (s, st)| s.step(st, v))
    }
}

/// Five-point central difference, ẋ_k = (x_{k−2} − 8x_{k−1} + 8x_{k+1} − x_{k+2}) / 12h
/// (Abramowitz & Stegun 25.3.6): no lag; relative gain error −(ωh)⁴/30 (2.6·10⁻⁶ at 1.5 Hz
/// sampled at 100 Hz); white-noise gain √130/12 ≈ 0.95 σ/h. Second-order stencils at the
/// two samples of each end.
pub fn derivative_central(x: &[f64], h: f64) -> Vec<f64> {
    let n = x.len();
    let mut d = vec![0.0; n];
    if n < 3 {
        if n == 2 {
            d[0] = (x[1] - x[0]) / h;
            d[1] = d[0];
        }
        return d;
    }
    for k in 0..n {
        d[k] = if k >= 2 && k + 2 < n {
            (x[k - 2] - 8.0 * x[k - 1] + 8.0 * x[k + 1] - x[k + 2]) / (12.0 * h)
        } else if k == 0 {
            (-3.0 * x[0] + 4.0 * x[1] - x[2]) / (2.0 * h)
        } else if k == n - 1 {
            (3.0 * x[k] - 4.0 * x[k - 1] + x[k - 2]) / (2.0 * h)
        } else {
            (x[k + 1] - x[k - 1]) / (2.0 * h)
        };
    }
    d
}

/// Causal second-order backward difference ẋ_k = (3x_k − 4x_{k−1} + x_{k−2}) / 2h: exact for
/// quadratics; its response is iω(1 + (ωh)²/3 + O((ωh)³)), so no lag to second order and a gain
/// error of +(ωh)²/3 (0.3 % at 1.5 Hz sampled at 100 Hz); white-noise gain √26/2 ≈ 2.55 σ/h.
#[derive(Debug, Clone, Default)]
pub struct BackwardDifference {
    past: [Option<f64>; 2],
}

impl BackwardDifference {
    /// Takes the next sample `x`, `h` \[s\] after the last, and returns the derivative at it
    /// (0 at the first sample, the first difference at the second).
    pub fn push(&mut self, x: f64, h: f64) -> f64 {
        let d = match self.past {
            [Some(x1), Some(x2)] => (3.0 * x - 4.0 * x1 + x2) / (2.0 * h),
            [Some(x1), None] => (x - x1) / h,
            _ => 0.0,
        };
        self.past = [Some(x), self.past[0]];
        d
    }
}

/// How a constant sensor bias is estimated and removed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BiasRemoval {
    /// Leave the signal as it is.
    None,
    /// Subtract the mean over the whole record (reference thesis section 8.5).
    Mean,
    /// Subtract a centred moving mean over this many seconds (a slowly drifting bias); on the
    /// causal path, an exponential mean with this time constant.
    Window(f64),
}

/// The bias estimate of `x` at every sample, as `removal` says (`h` the sample interval).
pub fn bias_estimate(x: &[f64], removal: BiasRemoval, h: f64) -> Vec<f64> {
    match removal {
        BiasRemoval::None => vec![0.0; x.len()],
        BiasRemoval::Mean => {
            let m = x.iter().sum::<f64>() / x.len().max(1) as f64;
            vec![m; x.len()]
        }
        BiasRemoval::Window(seconds) => centred_mean(x, ((seconds / h / 2.0).round() as usize).max(1)),
    }
}

/// Mean over [k − half, k + half], clipped at the ends, by a running sum.
pub(crate) fn centred_mean(x: &[f64], half: usize) -> Vec<f64> {
    let n = x.len();
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    for v in x {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + v);
    }
    (0..n)
        .map(|k| {
            let lo = k.saturating_sub(half);
            let hi = (k + half + 1).min(n);
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// |Σ_j w_j e^{−2πi jk/n}|² for k = 0 ..= n/2: the periodogram of a (windowed) real record, by
/// a real-input FFT (realfft, over rustfft; O(n log n), where the direct sum over a band of
/// bins was O(n · bins): 40 s for the floor of one 20-minute record).
pub fn power_spectrum(w: &[f64]) -> Vec<f64> {
    thread_local! {
        static PLANNER: std::cell::RefCell<realfft::RealFftPlanner<f64>> =
            std::cell::RefCell::new(realfft::RealFftPlanner::new());
    }
    if w.is_empty() {
        return Vec::new();
    }
    let fft = PLANNER.with(|p| p.borrow_mut().plan_fft_forward(w.len()));
    let mut input = w.to_vec();
    let mut out = fft.make_output_vec();
    fft.process(&mut input, &mut out)
        .expect("buffers made by the plan have its lengths");
    out.iter().map(|c| c.norm_sqr()).collect()
}

/// The Hann window's weight 0.5 − 0.5 cos(2πj/n) of sample j of n.
pub fn hann(j: usize, n: usize) -> f64 {
    0.5 - 0.5 * (2.0 * PI * j as f64 / n as f64).cos()
}

/// The least-squares line through a series x_k, k = 0 .. n: x ≈ mean + slope (k − centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// Mean of the series.
    pub mean: f64,
    /// Slope per sample.
    pub slope: f64,
    /// Centre (n − 1)/2 of the sample indices.
    pub centre: f64,
}

impl Line {
    /// The line through `x`, or `None` below two samples.
    pub fn fit(x: &[f64]) -> Option<Self> {
        let n = x.len() as f64;
        if n < 2.0 {
            return None;
        }
        let centre = (n - 1.0) / 2.0;
        let mean = x.iter().sum::<f64>() / n;
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for (k, v) in x.iter().enumerate() {
            let dt = k as f64 - centre;
            sxy += dt * (v - mean);
            sxx += dt * dt;
        }
        Some(Self {
            mean,
            slope: sxy / sxx,
            centre,
        })
    }

    /// Subtracts the line from `x`, whose first sample is sample `offset` of the series.
    pub fn remove(&self, x: &mut [f64], offset: usize) {
        for (k, v) in x.iter_mut().enumerate() {
            *v -= self.mean + self.slope * ((offset + k) as f64 - self.centre);
        }
    }
}

/// Running sums for [`Line`] over a series met in pieces: Σx and Σk·x, the centred sums
/// following in closed form (Σ(k − c)² = n(n² − 1)/12).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LineSums {
    n: usize,
    sum: f64,
    sum_kx: f64,
}

impl LineSums {
    /// Takes sample `k` of the series, value `x` (samples in any order, each once).
    pub fn push(&mut self, k: usize, x: f64) {
        self.n += 1;
        self.sum += x;
        self.sum_kx += k as f64 * x;
    }

    /// The line, or `None` below two samples.
    pub fn line(&self) -> Option<Line> {
        let n = self.n as f64;
        if self.n < 2 {
            return None;
        }
        let centre = (n - 1.0) / 2.0;
        let sxx = n * (n * n - 1.0) / 12.0;
        Some(Line {
            mean: self.sum / n,
            slope: (self.sum_kx - centre * self.sum) / sxx,
            centre,
        })
    }
}

/// Removes the least-squares line.
pub fn detrend(x: &mut [f64]) {
    if let Some(line) = Line::fit(x) {
        line.remove(x, 0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(f: f64, fs: f64, n: usize) -> Vec<f64> {
        (0..n).map(|k| (2.0 * PI * f * k as f64 / fs).sin()).collect()
    }

    fn rms(x: &[f64]) -> f64 {
        (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
    }

    #[test]
    fn the_fft_periodogram_is_the_dft_sum_at_every_bin() {
        // |Σ_j w_j e^{−2πi jk/n}|² by its definition, for an even and an odd length.
        for n in [800usize, 777] {
            let w: Vec<f64> = (0..n)
                .map(|j| ((j * 7919) % 101) as f64 / 50.0 - 1.0 + (0.3 * j as f64).sin())
                .collect();
            let p = power_spectrum(&w);
            assert_eq!(p.len(), n / 2 + 1);
            let total: f64 = p.iter().sum();
            for (k, &pk) in p.iter().enumerate() {
                let step = 2.0 * PI * k as f64 / n as f64;
                let (re, im) = w.iter().enumerate().fold((0.0, 0.0), |(re, im), (j, v)| {
                    let (s, c) = (step * j as f64).sin_cos();
                    (re + v * c, im - v * s)
                });
                assert!((pk - (re * re + im * im)).abs() <= 1e-9 * total, "n {n} bin {k}");
            }
        }
    }

    #[test]
    fn butterworth_magnitude_is_maximally_flat() {
        // |H(f)|² = 1 / (1 + (f_a/fc)^2N) with f_a the pre-warped frequency (bilinear map).
        for order in [1, 2, 3, 4, 5, 8] {
            let fs = 100.0;
            let fc = 5.0;
            let bw = Butterworth::low_pass(order, fc, fs).unwrap();
            for f in [0.0, 1.0, 3.0, 5.0, 10.0, 30.0] {
                let warp = |f: f64| (PI * f / fs).tan();
                let expected = 1.0 / (1.0 + (warp(f) / warp(fc)).powi(2 * order as i32)).sqrt();
                assert!(
                    (bw.gain(f) - expected).abs() < 1e-9,
                    "N={order} f={f}: {} vs {expected}",
                    bw.gain(f)
                );
            }
        }
    }

    #[test]
    fn bad_designs_are_refused() {
        assert!(Butterworth::low_pass(4, 60.0, 100.0).is_err());
        assert!(Butterworth::low_pass(4, 0.0, 100.0).is_err());
        assert!(Butterworth::low_pass(0, 5.0, 100.0).is_err());
    }

    #[test]
    fn zero_phase_keeps_phase_and_squares_the_gain() {
        let fs = 100.0;
        let bw = Butterworth::low_pass(4, 5.0, fs).unwrap();
        for f in [1.0, 4.0, 6.0] {
            let x = sine(f, fs, 4000);
            let y = bw.zero_phase(&x);
            let g = bw.gain(f).powi(2);
            // Away from the ends the output is g·x, sample by sample (no shift).
            let err: Vec<f64> = (500..3500).map(|k| y[k] - g * x[k]).collect();
            assert!(rms(&err) < 1e-6, "f={f}: {}", rms(&err));
        }
    }

    #[test]
    fn zero_phase_ends_have_no_start_up_transient() {
        // A slow sine with an offset: reflection padding keeps the ends within the
        // pass-band error (the transient of a zero start would be the whole offset).
        let fs = 100.0;
        let bw = Butterworth::low_pass(4, 5.0, fs).unwrap();
        let x: Vec<f64> = sine(0.7, fs, 2000).iter().map(|v| 0.3 + v).collect();
        let y = bw.zero_phase(&x);
        let worst = x.iter().zip(&y).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst < 2e-3, "{worst}");
    }

    #[test]
    fn causal_lag_matches_the_group_delay() {
        let fs = 100.0;
        let bw = Butterworth::low_pass(4, 5.0, fs).unwrap();
        let f = 0.5;
        let x = sine(f, fs, 6000);
        let y = bw.causal(&x);
        // Phase from the projection on sin and cos over whole periods after settling.
        let (mut s, mut c) = (0.0, 0.0);
        for (k, yk) in y.iter().enumerate().skip(1000) {
            let w = 2.0 * PI * f * k as f64 / fs;
            s += yk * w.sin();
            c += yk * w.cos();
        }
        let lag = -(c.atan2(s)) / (2.0 * PI * f);
        assert!(
            (lag - bw.group_delay_s()).abs() < 0.02 * bw.group_delay_s(),
            "{lag} vs {}",
            bw.group_delay_s()
        );
    }

    #[test]
    fn central_difference_is_fourth_order() {
        let h = 0.01;
        let w = 2.0 * PI * 1.5;
        let x: Vec<f64> = (0..1000).map(|k| (w * k as f64 * h).sin()).collect();
        let d = derivative_central(&x, h);
        let worst = (2..998)
            .map(|k| (d[k] - w * (w * k as f64 * h).cos()).abs() / w)
            .fold(0.0, f64::max);
        // (ωh)⁴/30 = 2.6e-6.
        assert!(worst < 3e-6, "{worst}");
    }

    #[test]
    fn backward_difference_is_exact_for_quadratics() {
        let h = 0.01;
        let mut d = BackwardDifference::default();
        let mut last = 0.0;
        for k in 0..10 {
            let t = k as f64 * h;
            last = d.push(1.0 + 2.0 * t + 3.0 * t * t, h);
        }
        let t = 9.0 * h;
        assert!((last - (2.0 + 6.0 * t)).abs() < 1e-9);
    }

    #[test]
    fn running_sums_give_the_fitted_line() {
        // A line plus a sine: the pieces' sums give the whole fit's line to rounding.
        let x: Vec<f64> = (0..10_000)
            .map(|k| 0.3 - 2e-5 * k as f64 + (k as f64 * 0.07).sin())
            .collect();
        let whole = Line::fit(&x).unwrap();
        let mut sums = LineSums::default();
        for (k, v) in x.iter().enumerate().rev() {
            sums.push(k, *v);
        }
        let part = sums.line().unwrap();
        assert_eq!(part.centre, whole.centre);
        assert!((part.mean - whole.mean).abs() < 1e-13, "{part:?} {whole:?}");
        assert!((part.slope - whole.slope).abs() < 1e-15, "{part:?} {whole:?}");
        assert!(LineSums::default().line().is_none());
    }

    #[test]
    fn bias_removal_recovers_a_constant() {
        let h = 0.01;
        let x: Vec<f64> = sine(1.0, 100.0, 10_000).iter().map(|v| v + 0.05).collect();
        let m = bias_estimate(&x, BiasRemoval::Mean, h);
        assert!((m[0] - 0.05).abs() < 1e-12);
        // A 10-s centred window over whole periods: exact away from the ends.
        let w = bias_estimate(&x, BiasRemoval::Window(10.0), h);
        assert!((w[5000] - 0.05).abs() < 1e-3, "{}", w[5000]);
        assert!(bias_estimate(&x, BiasRemoval::None, h).iter().all(|v| *v == 0.0));
    }
}
