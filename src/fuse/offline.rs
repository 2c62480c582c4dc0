//! Zero-phase fusion: the steps of the module's list over a stretch of one segment of the
//! common clock (`Chain::run`), and [`fuse_offline`], which runs them over each segment of a
//! record held in memory.
//!
//! Four of the steps need the whole segment: the gyro and accelerometer bias means (bias
//! `Mean`), the linear trend of the gyro-integrated attitude, and the trend of the velocity
//! and mean of ω × v that restore a's mean. Over a whole segment they are taken as they come;
//! a segment fused in blocks ([`super::blocks`]) gets them from earlier passes over the record
//! (`Totals`), and carries the two integrals (attitude and velocity) from block to block.

use std::ops::Range;

use nalgebra::Vector3;

use super::align::{self, Aligned, ImuSeries};
use super::attitude;
use super::filter::{bias_estimate, derivative_central, BiasRemoval, Butterworth, Line, LineSums};
use super::fusion::{gravity_body, GyroAided, Method};
use super::{
    attitude_source, bias_name, row_noise, FuseConfig, FuseError, FuseReport, FusedSeries, ImuQuality,
    Mounting, PoseTrack, Solver,
};

/// Zero-phase fusion of a whole record.
pub fn fuse_offline(
    series: Vec<ImuSeries>,
    mounting: &[Mounting],
    pose: Option<&PoseTrack>,
    cfg: &FuseConfig,
) -> Result<FusedSeries, FuseError> {
    let aligned = align::align(&series, cfg.max_gap_s)?;
    // The samples as read are on the clock now: their memory goes before fusion's.
    drop(series);
    let has_pose = pose.is_some_and(|p| !p.t_ns.is_empty());
    let chain = Chain::new(mounting, cfg, aligned.report.rate_hz, has_pose)?;
    let mut out = FusedSeries {
        t_ns: Vec::new(),
        a: Vec::new(),
        alpha: Vec::new(),
        omega: Vec::new(),
        residual: Vec::new(),
        filled: Vec::new(),
        report: chain.report(aligned.report.clone()),
    };
    let mut after = Afterwards::new(&chain);
    for seg in aligned.segments.clone() {
        if let Some(w) = chain.too_short(seg.len()) {
            out.report.warnings.push(w);
            continue;
        }
        let window = whole_segment(&aligned, seg.clone(), pose);
        let mut carry = Carry::default();
        let s = chain
            .run(&window, 0..seg.len(), &Totals::default(), &mut carry, None)
            .expect("no sums gathered");
        after.take(&chain, s, |f| out.push(f));
        after.end_segment(|f| out.push(f));
    }
    if out.t_ns.is_empty() {
        return Err(FuseError::Config("no segment long enough to fuse".into()));
    }
    after.finish(&chain, &mut out.report);
    Ok(out)
}

fn whole_segment<'a>(al: &'a Aligned, seg: Range<usize>, pose: Option<&'a PoseTrack>) -> Window<'a> {
    Window {
        t_ns: &al.t_ns[seg.clone()],
        gyro: al.gyro.iter().map(|g| &g[seg.clone()]).collect(),
        accel: al.accel.iter().map(|a| &a[seg.clone()]).collect(),
        filled: &al.filled[seg],
        offset: 0,
        whole: true,
        pose: pose.map(|p| (p.t_ns.as_slice(), p.angles.as_slice())),
    }
}

/// Pose times \[ns\] and their roll and pitch \[rad\].
pub(crate) type PoseSlices<'a> = (&'a [i64], &'a [(f64, f64)]);

/// A stretch of one segment on the common clock.
pub(crate) struct Window<'a> {
    /// Times \[ns\].
    pub t_ns: &'a [i64],
    /// \[imu\]\[sample\]: angular velocity in {s} \[rad/s\].
    pub gyro: Vec<&'a [Vector3<f64>]>,
    /// \[imu\]\[sample\]: specific force in {s} \[m/s²\].
    pub accel: Vec<&'a [Vector3<f64>]>,
    /// Interpolated across a bridged gap.
    pub filled: &'a [bool],
    /// Index in the segment of the stretch's first sample.
    pub offset: usize,
    /// The stretch is the whole segment: what needs the whole segment is taken over it.
    pub whole: bool,
    /// Poses (times \[ns\], roll and pitch \[rad\]) around the stretch, when the attitude comes
    /// from them.
    pub pose: Option<PoseSlices<'a>>,
}

/// What a pass over the record gathers for the segments fused in blocks, in the order the steps
/// need them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Gather {
    /// The mean of each low-passed gyro in {b} (bias `mean`).
    GyroMean,
    /// The linear trend of the gyro-integrated roll and pitch (attitude from the gyros).
    Attitude,
    /// The mean of each y_i = f_i + ḡ − ω×(ω×l_i) (bias `mean`).
    YMean,
    /// The linear trend of the velocity ∫a (any bias removal).
    Velocity,
    /// The mean of ω × v̂ (bias `mean`).
    CoriolisMean,
}

/// Sums gathered over a segment's blocks.
#[derive(Debug, Clone, Default)]
pub(crate) struct Sums {
    vectors: Vec<Vector3<f64>>,
    count: usize,
    lines: Vec<LineSums>,
}

impl Sums {
    fn add_vectors(&mut self, v: &[&[Vector3<f64>]]) {
        if self.vectors.len() != v.len() {
            self.vectors = vec![Vector3::zeros(); v.len()];
        }
        for (acc, series) in self.vectors.iter_mut().zip(v) {
            for x in *series {
                *acc += x;
            }
        }
        self.count += v.first().map_or(0, |s| s.len());
    }

    fn add_lines(&mut self, offset: usize, series: &[&[f64]]) {
        if self.lines.len() != series.len() {
            self.lines = vec![LineSums::default(); series.len()];
        }
        for (acc, x) in self.lines.iter_mut().zip(series) {
            for (k, v) in x.iter().enumerate() {
                acc.push(offset + k, *v);
            }
        }
    }

    fn means(&self) -> Vec<Vector3<f64>> {
        let n = self.count.max(1) as f64;
        self.vectors.iter().map(|s| s / n).collect()
    }

    /// Puts what was gathered into `totals`.
    pub fn settle(&self, what: Gather, totals: &mut Totals) {
        let line = |k: usize| self.lines.get(k).and_then(|l| l.line());
        match what {
            Gather::GyroMean => totals.gyro_mean = Some(self.means()),
            Gather::Attitude => totals.attitude = line(0).zip(line(1)).map(|(a, b)| [a, b]),
            Gather::YMean => totals.y_mean = Some(self.means()),
            Gather::Velocity => {
                totals.velocity = match (line(0), line(1), line(2)) {
                    (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                    _ => None,
                }
            }
            Gather::CoriolisMean => totals.coriolis_mean = self.means().first().copied(),
        }
    }
}

/// What the steps need of a whole segment that a block does not see.
#[derive(Debug, Clone, Default)]
pub(crate) struct Totals {
    gyro_mean: Option<Vec<Vector3<f64>>>,
    attitude: Option<[Line; 2]>,
    y_mean: Option<Vec<Vector3<f64>>>,
    velocity: Option<[Line; 3]>,
    coriolis_mean: Option<Vector3<f64>>,
}

/// The integrals a block continues from the one before it: the gyro-integrated roll and pitch
/// before their trend is removed, and the velocity ∫a, over the last samples up to the block's
/// start.
#[derive(Debug, Clone, Default)]
pub(crate) struct Carry {
    phi: Carried<f64>,
    theta: Carried<f64>,
    v: Carried<Vector3<f64>>,
}

/// Values of a series from segment sample `from` on.
#[derive(Debug, Clone, Default)]
struct Carried<T> {
    from: usize,
    values: Vec<T>,
}

impl<T: Copy> Carried<T> {
    /// The carried values into `to`, whose first sample is segment sample `offset`.
    fn fill(&self, offset: usize, to: &mut [T]) {
        for (k, slot) in to.iter_mut().enumerate() {
            if let Some(v) = (offset + k)
                .checked_sub(self.from)
                .and_then(|j| self.values.get(j))
            {
                *slot = *v;
            }
        }
    }

    /// Keeps segment samples `from .. end` of `values`, whose first is segment sample `offset`.
    fn keep(offset: usize, from: usize, end: usize, values: &[T]) -> Self {
        Self {
            from,
            values: values[from - offset..end - offset].to_vec(),
        }
    }
}

/// A segment's fused samples at the IMU rate, before decimation.
pub(crate) struct Segment {
    pub samples: Vec<FusedSample>,
    /// Inputs of the fit, kept for the leave-one-out check: y_i per IMU and α_gyro.
    pub y: Vec<Vec<Vector3<f64>>>,
    pub alpha_gyro: Vec<Vector3<f64>>,
}

/// The fusion steps with everything that does not change from segment to segment.
pub(crate) struct Chain {
    mounting: Vec<Mounting>,
    filter: Butterworth,
    solver: Solver,
    /// The configuration, its default cut-off made concrete.
    pub cfg: FuseConfig,
    /// Rate of the common clock \[Hz\].
    pub rate: f64,
    /// Rate of the output \[Hz\].
    pub out_rate: f64,
    h: f64,
    source: &'static str,
    /// 1/σ² of each gyro axis in {b}, per IMU, and their sum: ω's weights.
    weights: Vec<Vector3<f64>>,
    weight_sum: Vector3<f64>,
}

impl Chain {
    /// The steps for IMUs mounted as `mounting` on a clock of `rate` \[Hz\]; `has_pose` when
    /// the recording has a pose track. Fails where fuse_offline's checks do.
    pub fn new(
        mounting: &[Mounting],
        cfg: &FuseConfig,
        rate: f64,
        has_pose: bool,
    ) -> Result<Self, FuseError> {
        let out_rate = cfg.output_rate_hz.unwrap_or(rate);
        let cfg = cfg.resolved(out_rate);
        let filter = Butterworth::low_pass(cfg.order, cfg.cutoff(), rate)?;
        if out_rate > rate * (1.0 + 1e-9) || out_rate.is_nan() || out_rate <= 0.0 {
            return Err(FuseError::Config(format!(
                "output rate {out_rate} Hz must be positive and at most the IMU rate {rate:.3} Hz"
            )));
        }
        if cfg.cutoff() >= out_rate / 2.0 {
            return Err(FuseError::Config(format!(
                "the low-pass cut-off {} Hz must be below half the output rate ({} Hz), or the output aliases",
                cfg.cutoff(),
                out_rate / 2.0
            )));
        }
        let solver = Solver::new(cfg.method, mounting, &cfg, rate)?;
        let source = attitude_source(cfg.attitude, has_pose)?;
        let weights: Vec<Vector3<f64>> = mounting
            .iter()
            .map(|m| {
                let s = m.sensor_to_body.abs() * Vector3::from(m.noise.gyro_std_rad_s);
                s.map(|v| 1.0 / (v * v))
            })
            .collect();
        let weight_sum = weights.iter().sum();
        Ok(Self {
            mounting: mounting.to_vec(),
            filter,
            solver,
            cfg,
            rate,
            out_rate,
            h: 1.0 / rate,
            source,
            weights,
            weight_sum,
        })
    }

    /// The report before any segment is fused, with the alignment's.
    pub fn report(&self, alignment: align::AlignReport) -> FuseReport {
        FuseReport {
            method: self.cfg.method.name(),
            cond: self.solver.cond(),
            causal: false,
            cutoff_hz: self.cfg.cutoff(),
            order: self.cfg.order,
            filter_lag_s: 0.0,
            bias: bias_name(self.cfg.bias),
            attitude: self.source,
            output_rate_hz: self.out_rate,
            warnings: alignment.warnings(),
            alignment,
            imus: Vec::new(),
            passes: 1,
        }
    }

    /// Whether the attitude comes from the pose track.
    pub fn attitude_from_pose(&self) -> bool {
        self.source == "pose"
    }

    /// The warning for a segment of `len` samples too short to fuse, if it is.
    pub fn too_short(&self, len: usize) -> Option<String> {
        let min_len = 8.max((self.rate / self.cfg.cutoff()).ceil() as usize);
        (len < min_len).then(|| format!("a segment of {len} samples (shorter than {min_len}) left out"))
    }

    /// How far a fused sample depends on the samples around it \[samples\]: 40 time constants
    /// of the low-pass's slowest pole pair (what is left of a start-up transient there, e⁻⁴⁰,
    /// is below rounding), the bias windows three times (gyros, y, ω × v), the attitude's drift
    /// removal and the derivative's stencil.
    pub fn reach(&self) -> usize {
        let filter = self.filter.settling_samples().saturating_mul(5);
        let bias = match self.cfg.bias {
            BiasRemoval::Window(s) => ((s / self.h / 2.0).round() as usize).max(1),
            _ => 0,
        };
        let drift = if self.attitude_from_pose() {
            0
        } else {
            attitude::drift_reach(self.h)
        };
        filter + 3 * bias + drift + 4
    }

    /// What the passes over a record must gather, in order, for segments fused in blocks.
    pub fn gathers(&self) -> Vec<Gather> {
        let mean = self.cfg.bias == BiasRemoval::Mean;
        let none = self.cfg.bias == BiasRemoval::None;
        [
            (Gather::GyroMean, mean),
            (Gather::Attitude, !self.attitude_from_pose()),
            (Gather::YMean, mean),
            (Gather::Velocity, !none),
            (Gather::CoriolisMean, mean),
        ]
        .into_iter()
        .filter_map(|(g, needed)| needed.then_some(g))
        .collect()
    }

    /// Runs the steps over `w` and returns the samples `core` (indices in `w`). A whole
    /// segment needs no `totals`; a block needs those its segment's passes gathered, takes its
    /// integrals from `carry` (its start, up to `core.start`) and leaves them there for the
    /// next block. With `gather`, it stops at that step, adds the step's sums over `core`, and
    /// returns nothing.
    pub fn run(
        &self,
        w: &Window<'_>,
        core: Range<usize>,
        totals: &Totals,
        carry: &mut Carry,
        gather: Option<(Gather, &mut Sums)>,
    ) -> Option<Segment> {
        let (cfg, h, n) = (&self.cfg, self.h, w.t_ns.len());
        let mounting = &self.mounting;
        let core_end = w.offset + core.end;
        // 1. Into {b}, then 3. the low-pass, per channel.
        let into_body = |x: &[Vector3<f64>], m: &Mounting| -> Vec<Vector3<f64>> {
            let rotated: Vec<Vector3<f64>> = x.iter().map(|v| m.sensor_to_body * v).collect();
            filter_vectors(&rotated, |x| self.filter.zero_phase(x))
        };
        let mut gyro_b: Vec<Vec<Vector3<f64>>> = mounting
            .iter()
            .zip(&w.gyro)
            .map(|(m, g)| into_body(g, m))
            .collect();
        // 4. Gyro bias, then ω as the noise-weighted mean of the gyros, and its derivative.
        if cfg.bias == BiasRemoval::Mean && !w.whole {
            if let Some((Gather::GyroMean, sums)) = gather {
                let cores: Vec<&[Vector3<f64>]> = gyro_b.iter().map(|g| &g[core.clone()]).collect();
                sums.add_vectors(&cores);
                return None;
            }
            let means = totals.gyro_mean.as_ref().expect("the gyro means gathered");
            for (g, m) in gyro_b.iter_mut().zip(means) {
                g.iter_mut().for_each(|v| *v -= m);
            }
        } else {
            for g in &mut gyro_b {
                remove_bias(g, cfg.bias, h);
            }
        }
        let omega: Vec<Vector3<f64>> = (0..n)
            .map(|k| {
                let mut s = Vector3::zeros();
                for (i, g) in gyro_b.iter().enumerate() {
                    s += g[k].component_mul(&self.weights[i]);
                }
                s.component_div(&self.weight_sum)
            })
            .collect();
        drop(gyro_b); // only ω needed it
        let alpha_gyro = filter_vectors(&omega, |x| derivative_central(x, h));
        // 5. Attitude and gravity.
        let angles = match (self.attitude_from_pose(), w.pose) {
            (true, Some((t, a))) => attitude::from_pose(t, a, w.t_ns),
            (true, None) => vec![(0.0, 0.0); n],
            (false, _) if w.whole => attitude::from_gyros(&omega, h),
            (false, _) => {
                let (mut phi, mut theta) = (vec![0.0; n], vec![0.0; n]);
                carry.phi.fill(w.offset, &mut phi[..core.start]);
                carry.theta.fill(w.offset, &mut theta[..core.start]);
                attitude::integrate_gyros(&omega, h, &mut phi, &mut theta, core.start);
                let keep_from = core_end.saturating_sub(self.reach()).max(w.offset);
                carry.phi = Carried::keep(w.offset, keep_from, core_end, &phi);
                carry.theta = Carried::keep(w.offset, keep_from, core_end, &theta);
                if let Some((Gather::Attitude, sums)) = gather {
                    sums.add_lines(w.offset + core.start, &[&phi[core.clone()], &theta[core.clone()]]);
                    return None;
                }
                if let Some([lp, lt]) = &totals.attitude {
                    lp.remove(&mut phi, w.offset);
                    lt.remove(&mut theta, w.offset);
                }
                attitude::remove_drift(&mut phi, h);
                attitude::remove_drift(&mut theta, h);
                phi.into_iter().zip(theta).collect()
            }
        };
        let g_b: Vec<Vector3<f64>> = angles.iter().map(|&(p, t)| gravity_body(p, t, cfg.g)).collect();
        let mut f_b: Vec<Vec<Vector3<f64>>> = mounting
            .iter()
            .zip(&w.accel)
            .map(|(m, f)| into_body(f, m))
            .collect();
        // Accelerometer bias: the mean of y_i = f_i + ḡ − ω×(ω×l_i), which is a + α×l_i.
        let mut y: Vec<Vec<Vector3<f64>>> = mounting
            .iter()
            .zip(&f_b)
            .map(|(m, f)| {
                (0..n)
                    .map(|k| f[k] + g_b[k] - omega[k].cross(&omega[k].cross(&m.lever)))
                    .collect()
            })
            .collect();
        if let Some((Gather::YMean, sums)) = gather {
            let cores: Vec<&[Vector3<f64>]> = y.iter().map(|v| &v[core.clone()]).collect();
            sums.add_vectors(&cores);
            return None;
        }
        for (i, yi) in y.iter_mut().enumerate() {
            let before = yi.clone();
            if cfg.bias == BiasRemoval::Mean && !w.whole {
                let m = totals.y_mean.as_ref().expect("the y means gathered")[i];
                yi.iter_mut().for_each(|v| *v -= m);
            } else {
                remove_bias(yi, cfg.bias, h);
            }
            for k in 0..n {
                f_b[i][k] -= before[k] - yi[k];
            }
        }
        // 6. Fusion.
        let mut a = Vec::with_capacity(n);
        let mut alpha = Vec::with_capacity(n);
        let mut residual = Vec::with_capacity(n);
        let mut f_k = vec![Vector3::zeros(); mounting.len()];
        for k in 0..n {
            for (i, f) in f_b.iter().enumerate() {
                f_k[i] = f[k];
            }
            let mut r = vec![Vector3::zeros(); mounting.len()];
            let x = self
                .solver
                .solve(&f_k, &g_b[k], &omega[k], &alpha_gyro[k], &mut r);
            a.push(x.a);
            alpha.push(x.alpha);
            residual.push(r);
        }
        if cfg.bias != BiasRemoval::None {
            let gather = gather.filter(|(g, _)| matches!(g, Gather::Velocity | Gather::CoriolisMean));
            let restored =
                self.restore_mean_acceleration(&mut a, &omega, w, core.clone(), totals, carry, gather);
            if !restored {
                return None;
            }
        }
        let c = core.clone();
        Some(Segment {
            samples: c
                .clone()
                .map(|k| FusedSample {
                    t_ns: w.t_ns[k],
                    a: a[k],
                    alpha: alpha[k],
                    omega: omega[k],
                    residual: std::mem::take(&mut residual[k]),
                    filled: w.filled[k],
                })
                .collect(),
            y: y.iter().map(|v| v[c.clone()].to_vec()).collect(),
            alpha_gyro: alpha_gyro[c].to_vec(),
        })
    }

    /// Bias removal leaves a with zero mean, but a = v̇ + ω×v (eq. 32) does not have zero mean:
    /// v̇ does (the velocity of a vessel in DP stays bounded), ω×v has a second-order mean where
    /// roll rate and sway velocity, or pitch rate and surge velocity, move together (0.7 % of
    /// the heave acceleration's RMS in a 120-s head sea). It is restored from v̂, the integral of
    /// a with its mean and trend removed: a += mean(ω × v̂) over the same window as the bias.
    /// Returns false when it stopped to gather.
    #[allow(clippy::too_many_arguments)]
    fn restore_mean_acceleration(
        &self,
        a: &mut [Vector3<f64>],
        omega: &[Vector3<f64>],
        w: &Window<'_>,
        core: Range<usize>,
        totals: &Totals,
        carry: &mut Carry,
        gather: Option<(Gather, &mut Sums)>,
    ) -> bool {
        let (h, n) = (self.h, a.len());
        let mut v = vec![Vector3::zeros(); n];
        if !w.whole {
            carry.v.fill(w.offset, &mut v[..core.start]);
        }
        for k in core.start.max(1)..n {
            v[k] = v[k - 1] + (a[k - 1] + a[k]) * (0.5 * h);
        }
        let core_end = w.offset + core.end;
        if !w.whole {
            let keep_from = core_end.saturating_sub(self.reach()).max(w.offset);
            carry.v = Carried::keep(w.offset, keep_from, core_end, &v);
        }
        let mut components: Vec<Vec<f64>> = (0..3).map(|c| v.iter().map(|s| s[c]).collect()).collect();
        match gather {
            Some((Gather::Velocity, sums)) => {
                let cores: Vec<&[f64]> = components.iter().map(|x| &x[core.clone()]).collect();
                sums.add_lines(w.offset + core.start, &cores);
                return false;
            }
            _ if w.whole => components.iter_mut().for_each(|x| super::filter::detrend(x)),
            _ => {
                if let Some(lines) = &totals.velocity {
                    for (x, l) in components.iter_mut().zip(lines) {
                        l.remove(x, w.offset);
                    }
                }
            }
        }
        for (k, s) in v.iter_mut().enumerate() {
            *s = Vector3::new(components[0][k], components[1][k], components[2][k]);
        }
        let mut coriolis: Vec<Vector3<f64>> = omega.iter().zip(&v).map(|(w, v)| w.cross(v)).collect();
        let raw = coriolis.clone();
        if self.cfg.bias == BiasRemoval::Mean && !w.whole {
            if let Some((_, sums)) = gather {
                sums.add_vectors(&[&coriolis[core]]);
                return false;
            }
            let m = totals.coriolis_mean.expect("the mean of ω × v gathered");
            coriolis.iter_mut().for_each(|c| *c -= m);
        } else {
            remove_bias(&mut coriolis, self.cfg.bias, h);
        }
        for k in 0..n {
            a[k] += raw[k] - coriolis[k];
        }
        true
    }
}

/// Applies a scalar operation to each component of a vector series.
fn filter_vectors(v: &[Vector3<f64>], op: impl Fn(&[f64]) -> Vec<f64>) -> Vec<Vector3<f64>> {
    let comps: Vec<Vec<f64>> = (0..3)
        .map(|c| op(&v.iter().map(|x| x[c]).collect::<Vec<_>>()))
        .collect();
    (0..v.len())
        .map(|k| Vector3::new(comps[0][k], comps[1][k], comps[2][k]))
        .collect()
}

fn remove_bias(v: &mut [Vector3<f64>], removal: BiasRemoval, h: f64) {
    for c in 0..3 {
        let x: Vec<f64> = v.iter().map(|s| s[c]).collect();
        let b = bias_estimate(&x, removal, h);
        for (s, b) in v.iter_mut().zip(b) {
            s[c] -= b;
        }
    }
}

/// One fused sample: at the output rate offline, at the IMU rate on the causal path.
#[derive(Debug, Clone, PartialEq)]
pub struct FusedSample {
    /// Time \[ns\].
    pub t_ns: i64,
    /// Linear acceleration of CO in {b}, gravity removed \[m/s²\].
    pub a: Vector3<f64>,
    /// Angular acceleration α in {b} \[rad/s²\].
    pub alpha: Vector3<f64>,
    /// Body rate ω in {b}: the mean of the bias-removed gyros (weighted by their noise
    /// offline) \[rad/s\].
    pub omega: Vector3<f64>,
    /// Each IMU's residual, measured minus fitted specific force in {b}, in rig order \[m/s²\].
    pub residual: Vec<Vector3<f64>>,
    /// The sample leans on values interpolated across a gap (never on the causal path, which
    /// holds the latest sample).
    pub filled: bool,
}

impl FusedSeries {
    fn push(&mut self, s: FusedSample) {
        self.t_ns.push(s.t_ns);
        self.a.push(s.a);
        self.alpha.push(s.alpha);
        self.omega.push(s.omega);
        self.residual.push(s.residual);
        self.filled.push(s.filled);
    }
}

/// What follows the steps, segment after segment: the decimation to the output rate, the
/// leave-one-out fits and each IMU's residual statistics.
pub(crate) struct Afterwards {
    decimator: Decimator,
    others: Vec<Option<(Vec<usize>, GyroAided)>>,
    without: Vec<(f64, usize)>,
    /// Σ|r_i|² and the count of output samples, per IMU and over all.
    residual_sq: Vec<f64>,
    all_sq: f64,
    samples: usize,
}

impl Afterwards {
    pub fn new(chain: &Chain) -> Self {
        let m = &chain.mounting;
        let n_imu = m.len();
        let others = (0..n_imu)
            .map(|skip| {
                if chain.cfg.method != Method::GyroAided || n_imu < 3 {
                    return None;
                }
                let keep: Vec<usize> = (0..n_imu).filter(|i| *i != skip).collect();
                let others: Vec<Mounting> = keep.iter().map(|&i| m[i].clone()).collect();
                let ids: Vec<String> = others.iter().map(|m| m.id.clone()).collect();
                let levers: Vec<Vector3<f64>> = others.iter().map(|m| m.lever).collect();
                let fit = GyroAided::new(&ids, &levers, &row_noise(&others, &chain.cfg, chain.rate)).ok()?;
                Some((keep, fit))
            })
            .collect();
        Self {
            decimator: Decimator::new(chain.rate, chain.out_rate),
            others,
            without: vec![(0.0, 0); n_imu],
            residual_sq: vec![0.0; n_imu],
            all_sq: 0.0,
            samples: 0,
        }
    }

    /// Takes the next fused samples of a segment, giving `emit` those at the output rate.
    pub fn take(&mut self, chain: &Chain, s: Segment, mut emit: impl FnMut(FusedSample)) {
        self.leave_one_out(&s, chain.mounting.len());
        let mut out = Vec::new();
        self.decimator.take(s, |f| out.push(f));
        for f in out {
            self.count(&f);
            emit(f);
        }
    }

    /// Ends a segment, giving `emit` its last output sample if it falls on the segment's end.
    pub fn end_segment(&mut self, mut emit: impl FnMut(FusedSample)) {
        if let Some(f) = self.decimator.end_segment() {
            self.count(&f);
            emit(f);
        }
    }

    fn count(&mut self, f: &FusedSample) {
        for (i, r) in f.residual.iter().enumerate() {
            let x = r.norm();
            self.residual_sq[i] += x * x;
            self.all_sq += x * x;
        }
        self.samples += 1;
    }

    /// Accumulates, per IMU i, the squared residuals of the other IMUs in the fit without i
    /// (gyro-aided with three or more IMUs).
    fn leave_one_out(&mut self, s: &Segment, n_imu: usize) {
        for (fit, acc) in self.others.iter().zip(&mut self.without) {
            let Some((keep, fit)) = fit else { continue };
            let mut r = vec![Vector3::zeros(); n_imu - 1];
            for k in 0..s.samples.len() {
                // y_j already has gravity and the centripetal term in it: ḡ = 0 and ω = 0 here.
                let yk: Vec<Vector3<f64>> = keep.iter().map(|&i| s.y[i][k]).collect();
                fit.solve(
                    &yk,
                    &Vector3::zeros(),
                    &Vector3::zeros(),
                    &s.alpha_gyro[k],
                    &mut r,
                );
                acc.0 += r.iter().map(|e| e.norm_squared()).sum::<f64>();
                acc.1 += r.len();
            }
        }
    }

    /// Output samples so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Each IMU's residual statistics and flag into `report`, and the warning for a flagged
    /// IMU: when the fit of all IMUs misfits by far more than their noise, the IMU whose
    /// removal alone brings the others back near their noise is the failed or mis-mounted one.
    pub fn finish(&self, chain: &Chain, report: &mut FuseReport) {
        let band = (2.0 * chain.cfg.cutoff().min(chain.rate / 2.0) / chain.rate).sqrt();
        let n = self.samples.max(1) as f64;
        let mut q: Vec<ImuQuality> = chain
            .mounting
            .iter()
            .enumerate()
            .map(|(i, m)| ImuQuality {
                id: m.id.clone(),
                residual_rms: (self.residual_sq[i] / n).sqrt(),
                others_without_rms: (self.without[i].1 > 0)
                    .then(|| (self.without[i].0 / self.without[i].1 as f64).sqrt()),
                expected_rms: Vector3::from(m.noise.accel_std_m_s2).norm() * band,
                flagged: false,
            })
            .collect();
        let expected = q.iter().map(|x| x.expected_rms).fold(0.0, f64::max);
        let all = (self.all_sq / (self.samples * chain.mounting.len()).max(1) as f64).sqrt();
        let mut order: Vec<(usize, f64)> = q
            .iter()
            .enumerate()
            .filter_map(|(i, x)| x.others_without_rms.map(|v| (i, v)))
            .collect();
        order.sort_by(|a, b| a.1.total_cmp(&b.1));
        if let [(best, best_rms), (_, next_rms), ..] = order[..] {
            // Misfit ten times the noise; without `best` the rest fit three times better than
            // without any other IMU, and within a quarter of the full fit's misfit.
            if all > 10.0 * expected && next_rms > 3.0 * best_rms && best_rms < 0.25 * all {
                q[best].flagged = true;
            }
        }
        for x in q.iter().filter(|q| q.flagged) {
            report.warnings.push(format!(
                "/imu/{}: residual {:.2e} m/s² is far above its noise ({:.1e}) and the other IMUs': failed or mis-mounted?",
                x.id, x.residual_rms, x.expected_rms
            ));
        }
        report.imus = q;
    }
}

/// A segment's samples at the IMU rate taken to the output rate: every 1/rate from the
/// segment's start, by linear interpolation of the low-passed signals (the cut-off is below the
/// output's Nyquist frequency); at the IMU rate they pass as they are.
#[derive(Debug, Default)]
struct Decimator {
    /// The output interval \[ns\], or `None` at the IMU rate.
    step: Option<f64>,
    /// The segment's first time \[ns\].
    t0: i64,
    /// The next output instant's number in the segment.
    k: u64,
    /// The segment's last two samples so far, the latest last.
    before_last: Option<FusedSample>,
    last: Option<FusedSample>,
}

impl Decimator {
    fn new(rate: f64, out_rate: f64) -> Self {
        Self {
            step: ((out_rate - rate).abs() > rate * 1e-9).then(|| 1e9 / out_rate),
            ..Default::default()
        }
    }

    fn next_instant(&self) -> i64 {
        self.t0 + (self.k as f64 * self.step.unwrap_or(0.0)).round() as i64
    }

    fn take(&mut self, s: Segment, mut emit: impl FnMut(FusedSample)) {
        for sample in s.samples {
            if self.step.is_none() {
                emit(sample);
                continue;
            }
            match &self.last {
                // The output instants in [last, sample).
                Some(last) => {
                    while self.next_instant() < sample.t_ns {
                        emit(lerp(last, &sample, self.next_instant()));
                        self.k += 1;
                    }
                }
                None => self.t0 = sample.t_ns,
            }
            self.before_last = self.last.replace(sample);
        }
    }

    /// Ends the segment: its output instant at the last sample, if there is one, from the last
    /// two samples.
    fn end_segment(&mut self) -> Option<FusedSample> {
        let (before_last, last) = (self.before_last.take(), self.last.take()?);
        let t = self.next_instant();
        self.k = 0;
        (t == last.t_ns).then(|| lerp(before_last.as_ref().unwrap_or(&last), &last, t))
    }
}

/// The linear interpolation of two fused samples at `t` \[ns\].
fn lerp(a: &FusedSample, b: &FusedSample, t: i64) -> FusedSample {
    let w = if b.t_ns > a.t_ns {
        (t - a.t_ns) as f64 / (b.t_ns - a.t_ns) as f64
    } else {
        0.0
    };
    let mix = |x: &Vector3<f64>, y: &Vector3<f64>| x * (1.0 - w) + y * w;
    FusedSample {
        t_ns: t,
        a: mix(&a.a, &b.a),
        alpha: mix(&a.alpha, &b.alpha),
        omega: mix(&a.omega, &b.omega),
        residual: a
            .residual
            .iter()
            .zip(&b.residual)
            .map(|(x, y)| mix(x, y))
            .collect(),
        filled: a.filled || b.filled,
    }
}
