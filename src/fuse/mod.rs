//! `fuse`: from the IMU channels of a recording to the acceleration of CO in {b}.
//!
//! The pure core ([`fuse_offline`], [`CausalFuser`]) works on arrays; [`output`] is the MCAP
//! adapter. The steps (reference thesis sections 4.5.2 and 8.5):
//! 1. each IMU rotated into {b} with its mounting R_s^b (Table 10), the left-handed
//!    accelerometer flipped;
//! 2. the IMUs put on one clock ([`align`]);
//! 3. a Butterworth low-pass, zero phase offline or causal for streaming ([`filter`]);
//! 4. gyro bias removal (mean over the record or a window), the body rate ω as the
//!    noise-weighted mean of the gyros, its derivative α_gyro;
//! 5. roll and pitch ([`attitude`]) for gravity, then the accelerometer bias: the mean of
//!    f_i + ḡ^b − ω×(ω×l_i), which is a + α×l_i and so has zero mean for a vessel that keeps
//!    its position;
//! 6. fusion ([`fusion`]): the thesis' 12 unknowns or the gyro-aided least squares, with each
//!    IMU's residual for diagnostics.

pub mod align;
pub mod attitude;
pub mod filter;
pub mod fusion;
pub mod output;
pub mod stream;

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::simulate::imu::{ImuNoise, ImuSpec};
use align::{AlignReport, Aligned, ImuSeries};
use filter::{
    bias_estimate, derivative_central, detrend, BackwardDifference, BiasRemoval, Butterworth, CausalState,
};
use fusion::{gravity_body, FusionError, GyroAided, Method, RowNoise, ThesisFusion};

/// Settings of the fusion stage (defaults: docs/fuse.md).
#[derive(Debug, Clone, PartialEq)]
pub struct FuseConfig {
    /// Fusion method; default [`Method::GyroAided`] (the [`Default`] impl; `--method` repeats it).
    pub method: Method,
    /// Low-pass cut-off \[Hz\] (default: [`DEFAULT_CUTOFF_HZ`], or 0.4 of the output rate when
    /// that is lower).
    pub cutoff_hz: Option<f64>,
    /// Order of the Butterworth low-pass, 1 to 12 (per pass; offline it runs twice, zero phase);
    /// default 4 (the [`Default`] impl; `--order` repeats it).
    pub order: usize,
    /// How the gyro and accelerometer biases are estimated and removed; default
    /// [`BiasRemoval::Mean`], the mean over the record (the [`Default`] impl; `--bias` repeats it).
    pub bias: BiasRemoval,
    /// Longest gap bridged by interpolation \[s\].
    pub max_gap_s: f64,
    /// Output rate \[Hz\]; the IMU rate when absent.
    pub output_rate_hz: Option<f64>,
    /// Local gravity [m/s²].
    pub g: f64,
    /// Where roll and pitch for gravity come from; default [`AttitudeSource::Auto`] (the
    /// [`Default`] impl; `--attitude` repeats it).
    pub attitude: AttitudeSource,
    /// Time constant of the causal path's complementary attitude filter \[s\].
    pub complementary_tau_s: f64,
}

impl Default for FuseConfig {
    fn default() -> Self {
        Self {
            method: Method::GyroAided,
            cutoff_hz: None,
            order: DEFAULT_ORDER,
            bias: BiasRemoval::Mean,
            max_gap_s: DEFAULT_MAX_GAP_S,
            output_rate_hz: None,
            g: 9.81,
            attitude: AttitudeSource::Auto,
            complementary_tau_s: 10.0,
        }
    }
}

/// Default Butterworth order of the low-pass: −24 dB per octave beyond the cut-off.
pub const DEFAULT_ORDER: usize = 4;
/// Default longest gap in an IMU's samples bridged by interpolation \[s\]: ten samples at 100 Hz.
pub const DEFAULT_MAX_GAP_S: f64 = 0.1;

/// Default low-pass cut-off \[Hz\]. Waves at model scale (1:90) lie below about 3 Hz; the
/// simulated roll acceleration still has 2 % of its RMS between 5 and 10 Hz in beam seas
/// (harmonics of the quadratic roll damping), which a 5 Hz cut-off would take away.
pub const DEFAULT_CUTOFF_HZ: f64 = 10.0;

impl FuseConfig {
    /// The cut-off in force \[Hz\].
    pub fn cutoff(&self) -> f64 {
        self.cutoff_hz.unwrap_or(DEFAULT_CUTOFF_HZ)
    }

    /// This configuration with the default cut-off made concrete for output at `out_rate`.
    fn resolved(&self, out_rate: f64) -> Self {
        let mut c = self.clone();
        c.cutoff_hz = Some(self.cutoff_hz.unwrap_or(DEFAULT_CUTOFF_HZ.min(0.4 * out_rate)));
        c
    }
}

/// Where roll and pitch for gravity come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AttitudeSource {
    /// The pose when the recording has one, else the gyros.
    Auto,
    /// The recording's pose (`/vessel/pose`); an error when it has none.
    Pose,
    /// The gyros: integrated and detrended offline, a complementary filter on the causal path.
    Gyros,
}

/// Why fusion failed.
#[derive(Debug, thiserror::Error)]
pub enum FuseError {
    /// The fusion cannot be built for the rig: too few IMUs, coplanar or degenerate geometry.
    #[error(transparent)]
    Fusion(#[from] FusionError),
    /// The IMUs cannot be put on one clock: none, too few usable samples, or no shared span.
    #[error(transparent)]
    Align(#[from] align::AlignError),
    /// The low-pass cannot be designed: cut-off or order out of range.
    #[error(transparent)]
    Filter(#[from] filter::FilterError),
    /// The settings do not fit the data (an output rate above the IMU rate or not positive, a
    /// cut-off not below half the output rate), or nothing is long enough to fuse.
    #[error("{0}")]
    Config(String),
    /// The attitude was to come from the pose, and the recording has none.
    #[error(
        "attitude from the pose asked for, but the recording has no /vessel/pose; the gyros can give it"
    )]
    NoPose,
}

/// The attitude source that applies (`"pose"` or `"gyros"`) for the choice `choice` when the
/// recording has a pose track (`has_pose`) or not: the one rule of the offline and the
/// streaming fusion.
pub fn attitude_source(choice: AttitudeSource, has_pose: bool) -> Result<&'static str, FuseError> {
    match (choice, has_pose) {
        (AttitudeSource::Pose, false) => Err(FuseError::NoPose),
        (AttitudeSource::Pose, true) | (AttitudeSource::Auto, true) => Ok("pose"),
        (AttitudeSource::Gyros, _) | (AttitudeSource::Auto, false) => Ok("gyros"),
    }
}

/// One IMU's mounting and noise, as fusion needs them.
#[derive(Debug, Clone, PartialEq)]
pub struct Mounting {
    /// The IMU's id in the rig; its channel is `/imu/<id>`.
    pub id: String,
    /// R_s^b: rotation from the IMU's {s} to {b}, from the rig's zyx angles (Table 10).
    pub sensor_to_body: Matrix3<f64>,
    /// Lever arm l_i from CO to the IMU in {b} \[m\].
    pub lever: Vector3<f64>,
    /// Noise used for the weights: the rig's, or section 9.1.2's where the rig gives none.
    pub noise: ImuNoise,
}

impl From<&ImuSpec> for Mounting {
    fn from(s: &ImuSpec) -> Self {
        let thesis = ImuNoise::thesis();
        let mut noise = s.noise;
        for k in 0..3 {
            if noise.accel_std_m_s2[k].is_nan() || noise.accel_std_m_s2[k] <= 0.0 {
                noise.accel_std_m_s2[k] = thesis.accel_std_m_s2[k];
            }
            if noise.gyro_std_rad_s[k].is_nan() || noise.gyro_std_rad_s[k] <= 0.0 {
                noise.gyro_std_rad_s[k] = thesis.gyro_std_rad_s[k];
            }
        }
        Self {
            id: s.id.clone(),
            sensor_to_body: s.sensor_to_body(),
            lever: s.lever(),
            noise,
        }
    }
}

/// Roll and pitch samples of a pose channel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PoseTrack {
    /// Time of each pose \[ns\].
    pub t_ns: Vec<i64>,
    /// Roll φ and pitch θ of each pose, its zyx Euler angles \[rad\].
    pub angles: Vec<(f64, f64)>,
}

/// Quality of one IMU as fusion sees it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImuQuality {
    /// The IMU's id in the rig.
    pub id: String,
    /// RMS of the residual y_i − (a + α×l_i) [m/s²].
    pub residual_rms: f64,
    /// RMS residual of the other IMUs when this one is left out of the fit [m/s²] (gyro-aided
    /// with ≥ 3 IMUs). Leaving out a failed or mis-mounted IMU brings the others down to their
    /// noise; leaving out a good one does not.
    pub others_without_rms: Option<f64>,
    /// What its noise alone would give, filtered to the cut-off [m/s²].
    pub expected_rms: f64,
    /// Flagged as failed or mis-mounted: the others fit far better without it (and a warning
    /// says so).
    pub flagged: bool,
}

/// What fusion did, for the output's `fusion.json` attachment and the command's report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FuseReport {
    /// The method's name: `gyro-aided` or `thesis`.
    pub method: &'static str,
    /// Condition number of the fusion's design matrix (W(l), or the whitened gyro-aided one).
    pub cond: f64,
    /// Fused by the causal (streaming) path rather than zero phase.
    pub causal: bool,
    /// Low-pass cut-off used, the default made concrete \[Hz\].
    pub cutoff_hz: f64,
    /// Butterworth order used.
    pub order: usize,
    /// Lag of the causal path's filter for signals well below the cut-off \[s\] (0 offline).
    pub filter_lag_s: f64,
    /// Bias removal used: `mean`, `none` or `window S s`.
    pub bias: String,
    /// Where roll and pitch came from: `pose` or `gyros`.
    pub attitude: &'static str,
    /// Rate of the output samples \[Hz\] (on the causal path, the first IMU's rate).
    pub output_rate_hz: f64,
    /// How the IMUs were put on one clock (on the causal path only `matched`, `rate_hz` and
    /// `max_skew_s` are filled).
    pub alignment: AlignReport,
    /// Each IMU's residual and flag, in rig order (empty on the causal path).
    pub imus: Vec<ImuQuality>,
    /// One line per thing a person should know about: timestamp faults, segments left out,
    /// flagged IMUs, a recovered input.
    pub warnings: Vec<String>,
}

/// The fused series.
#[derive(Debug, Clone, PartialEq)]
pub struct FusedSeries {
    /// Output times \[ns\]: the IMU clock's, or every 1/rate from each segment's start when the
    /// output rate is lower.
    pub t_ns: Vec<i64>,
    /// Linear acceleration of CO in {b}, gravity removed \[m/s²\].
    pub a: Vec<Vector3<f64>>,
    /// Angular acceleration α in {b} \[rad/s²\].
    pub alpha: Vec<Vector3<f64>>,
    /// Body rate ω in {b}: the bias-removed gyros' noise-weighted mean \[rad/s\].
    pub omega: Vec<Vector3<f64>>,
    /// \[sample\]\[imu\]
    pub residual: Vec<Vec<Vector3<f64>>>,
    /// The sample leans on values interpolated across a gap.
    pub filled: Vec<bool>,
    /// What fusion did (the `fusion.json` attachment).
    pub report: FuseReport,
}

/// The fusion solver of either method.
enum Solver {
    Thesis(ThesisFusion),
    Aided(GyroAided),
}

impl Solver {
    fn new(method: Method, m: &[Mounting], cfg: &FuseConfig, rate_hz: f64) -> Result<Self, FusionError> {
        let ids: Vec<String> = m.iter().map(|i| i.id.clone()).collect();
        let levers: Vec<Vector3<f64>> = m.iter().map(|i| i.lever).collect();
        Ok(match method {
            Method::Thesis => Solver::Thesis(ThesisFusion::new(&ids, &levers)?),
            Method::GyroAided => Solver::Aided(GyroAided::new(&ids, &levers, &row_noise(m, cfg, rate_hz))?),
        })
    }

    fn cond(&self) -> f64 {
        match self {
            Solver::Thesis(s) => s.cond,
            Solver::Aided(s) => s.cond,
        }
    }

    fn solve(
        &self,
        f: &[Vector3<f64>],
        g_b: &Vector3<f64>,
        omega: &Vector3<f64>,
        alpha_gyro: &Vector3<f64>,
        residual: &mut [Vector3<f64>],
    ) -> fusion::Fused {
        match self {
            Solver::Thesis(s) => s.solve(f, g_b, residual),
            Solver::Aided(s) => s.solve(f, g_b, omega, alpha_gyro, residual),
        }
    }
}

/// Noise of the gyro-aided rows after the low-pass: white noise σ at rate fs filtered to fc
/// keeps σ√(2fc/fs); the derivative of the gyros' band-limited noise has standard deviation
/// σ_ω 2π √(2fc³/(3fs)) (∫₀^fc (2πf)² σ²/(fs/2) df), and ω is the mean of N gyros (σ/√N).
fn row_noise(m: &[Mounting], cfg: &FuseConfig, rate_hz: f64) -> RowNoise {
    let fc = cfg.cutoff().min(rate_hz / 2.0);
    let band = (2.0 * fc / rate_hz).sqrt();
    let accel_cov_b = m
        .iter()
        .map(|i| {
            let s = Vector3::from(i.noise.accel_std_m_s2) * band;
            i.sensor_to_body * Matrix3::from_diagonal(&s.component_mul(&s)) * i.sensor_to_body.transpose()
        })
        .collect();
    let n = m.len() as f64;
    let mut gyro_var_b = Matrix3::zeros();
    for i in m {
        let s = Vector3::from(i.noise.gyro_std_rad_s);
        gyro_var_b +=
            i.sensor_to_body * Matrix3::from_diagonal(&s.component_mul(&s)) * i.sensor_to_body.transpose();
    }
    let gyro_std_b = (gyro_var_b / (n * n)).diagonal().map(f64::sqrt);
    let derivative = 2.0 * std::f64::consts::PI * (2.0 * fc.powi(3) / (3.0 * rate_hz)).sqrt();
    RowNoise {
        accel_cov_b,
        alpha_std: Some(gyro_std_b * derivative),
    }
}

fn bias_name(b: BiasRemoval) -> String {
    match b {
        BiasRemoval::None => "none".into(),
        BiasRemoval::Mean => "mean".into(),
        BiasRemoval::Window(s) => format!("window {s} s"),
    }
}

fn rms_of(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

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
    let rate = aligned.report.rate_hz;
    let out_rate = cfg.output_rate_hz.unwrap_or(rate);
    let cfg = &cfg.resolved(out_rate);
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
    let solver = Solver::new(cfg.method, mounting, cfg, rate)?;
    let source = attitude_source(cfg.attitude, pose.is_some_and(|p| !p.t_ns.is_empty()))?;
    let h = 1.0 / rate;
    let n_imu = mounting.len();
    let mut out = FusedSeries {
        t_ns: Vec::new(),
        a: Vec::new(),
        alpha: Vec::new(),
        omega: Vec::new(),
        residual: Vec::new(),
        filled: Vec::new(),
        report: FuseReport {
            method: cfg.method.name(),
            cond: solver.cond(),
            causal: false,
            cutoff_hz: cfg.cutoff(),
            order: cfg.order,
            filter_lag_s: 0.0,
            bias: bias_name(cfg.bias),
            attitude: source,
            output_rate_hz: out_rate,
            alignment: aligned.report.clone(),
            imus: Vec::new(),
            warnings: aligned.report.warnings(),
        },
    };
    let mut loo_sq = vec![(0.0, 0usize); n_imu];
    for seg in aligned.segments.clone() {
        let min_len = 8.max((rate / cfg.cutoff()).ceil() as usize);
        if seg.len() < min_len {
            out.report.warnings.push(format!(
                "a segment of {} samples (shorter than {min_len}) left out",
                seg.len()
            ));
            continue;
        }
        let s = fuse_segment(&aligned, seg, mounting, pose, source, &filter, &solver, cfg, h)?;
        leave_one_out(&s, mounting, cfg, rate, &mut loo_sq);
        decimate_into(&mut out, s, rate, out_rate);
    }
    if out.t_ns.is_empty() {
        return Err(FuseError::Config("no segment long enough to fuse".into()));
    }
    out.report.imus = quality(&out, mounting, cfg, rate, &loo_sq);
    for q in out.report.imus.iter().filter(|q| q.flagged) {
        out.report.warnings.push(format!(
            "/imu/{}: residual {:.2e} m/s² is far above its noise ({:.1e}) and the other IMUs': failed or mis-mounted?",
            q.id,
            q.residual_rms,
            q.expected_rms
        ));
    }
    Ok(out)
}

/// A fused segment at the IMU rate, before decimation.
struct Segment {
    t_ns: Vec<i64>,
    a: Vec<Vector3<f64>>,
    alpha: Vec<Vector3<f64>>,
    omega: Vec<Vector3<f64>>,
    residual: Vec<Vec<Vector3<f64>>>,
    filled: Vec<bool>,
    /// Inputs of the fit, kept for the leave-one-out check: y_i per IMU and α_gyro.
    y: Vec<Vec<Vector3<f64>>>,
    alpha_gyro: Vec<Vector3<f64>>,
}

#[allow(clippy::too_many_arguments)]
fn fuse_segment(
    al: &Aligned,
    seg: std::ops::Range<usize>,
    mounting: &[Mounting],
    pose: Option<&PoseTrack>,
    source: &str,
    filter: &Butterworth,
    solver: &Solver,
    cfg: &FuseConfig,
    h: f64,
) -> Result<Segment, FuseError> {
    let n = seg.len();
    let t_ns = al.t_ns[seg.clone()].to_vec();
    // 1. Into {b}, then 3. the low-pass, per channel.
    let mut gyro_b = Vec::with_capacity(mounting.len());
    let mut f_b = Vec::with_capacity(mounting.len());
    for (i, m) in mounting.iter().enumerate() {
        let g: Vec<Vector3<f64>> = al.gyro[i][seg.clone()]
            .iter()
            .map(|v| m.sensor_to_body * v)
            .collect();
        let f: Vec<Vector3<f64>> = al.accel[i][seg.clone()]
            .iter()
            .map(|v| m.sensor_to_body * v)
            .collect();
        gyro_b.push(filter_vectors(&g, |x| filter.zero_phase(x)));
        f_b.push(filter_vectors(&f, |x| filter.zero_phase(x)));
    }
    // 4. Gyro bias, then ω as the noise-weighted mean of the gyros, and its derivative.
    for g in &mut gyro_b {
        remove_bias(g, cfg.bias, h);
    }
    let weights: Vec<Vector3<f64>> = mounting
        .iter()
        .map(|m| {
            let s = m.sensor_to_body.abs() * Vector3::from(m.noise.gyro_std_rad_s);
            s.map(|v| 1.0 / (v * v))
        })
        .collect();
    let wsum: Vector3<f64> = weights.iter().sum();
    let omega: Vec<Vector3<f64>> = (0..n)
        .map(|k| {
            let mut w = Vector3::zeros();
            for (i, g) in gyro_b.iter().enumerate() {
                w += g[k].component_mul(&weights[i]);
            }
            w.component_div(&wsum)
        })
        .collect();
    drop(gyro_b); // only ω needed it
    let alpha_gyro = filter_vectors(&omega, |x| derivative_central(x, h));
    // 5. Attitude and gravity.
    let angles = match (source, pose) {
        ("pose", Some(p)) => attitude::from_pose(&p.t_ns, &p.angles, &t_ns),
        _ => attitude::from_gyros(&omega, h),
    };
    let g_b: Vec<Vector3<f64>> = angles.iter().map(|&(p, t)| gravity_body(p, t, cfg.g)).collect();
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
    for (i, yi) in y.iter_mut().enumerate() {
        let before = yi.clone();
        remove_bias(yi, cfg.bias, h);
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
        let x = solver.solve(&f_k, &g_b[k], &omega[k], &alpha_gyro[k], &mut r);
        a.push(x.a);
        alpha.push(x.alpha);
        residual.push(r);
    }
    if cfg.bias != BiasRemoval::None {
        restore_mean_acceleration(&mut a, &omega, cfg.bias, h);
    }
    Ok(Segment {
        filled: al.filled[seg].to_vec(),
        t_ns,
        a,
        alpha,
        omega,
        residual,
        y,
        alpha_gyro,
    })
}

/// Bias removal leaves a with zero mean, but a = v̇ + ω×v (eq. 32) does not have zero mean:
/// v̇ does (the velocity of a vessel in DP stays bounded), ω×v has a second-order mean where
/// roll rate and sway velocity, or pitch rate and surge velocity, move together (0.7 % of the
/// heave acceleration's RMS in a 120-s head sea). It is restored from v̂, the integral of a with
/// its mean and trend removed: a += mean(ω × v̂) over the same window as the bias.
fn restore_mean_acceleration(a: &mut [Vector3<f64>], omega: &[Vector3<f64>], bias: BiasRemoval, h: f64) {
    let mut v = vec![Vector3::zeros(); a.len()];
    for k in 1..a.len() {
        v[k] = v[k - 1] + (a[k - 1] + a[k]) * (0.5 * h);
    }
    for c in 0..3 {
        let mut x: Vec<f64> = v.iter().map(|s| s[c]).collect();
        detrend(&mut x);
        for (s, x) in v.iter_mut().zip(x) {
            s[c] = x;
        }
    }
    let mut coriolis: Vec<Vector3<f64>> = omega.iter().zip(&v).map(|(w, v)| w.cross(v)).collect();
    let raw = coriolis.clone();
    remove_bias(&mut coriolis, bias, h);
    for k in 0..a.len() {
        a[k] += raw[k] - coriolis[k];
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

/// Accumulates, per IMU i, the squared residuals of the other IMUs in the fit without i
/// (gyro-aided with three or more IMUs).
fn leave_one_out(s: &Segment, mounting: &[Mounting], cfg: &FuseConfig, rate: f64, acc: &mut [(f64, usize)]) {
    let n_imu = mounting.len();
    if cfg.method != Method::GyroAided || n_imu < 3 {
        return;
    }
    for (skip, acc) in acc.iter_mut().enumerate().take(n_imu) {
        let keep: Vec<usize> = (0..n_imu).filter(|i| *i != skip).collect();
        let others: Vec<Mounting> = keep.iter().map(|&i| mounting[i].clone()).collect();
        let ids: Vec<String> = others.iter().map(|m| m.id.clone()).collect();
        let levers: Vec<Vector3<f64>> = others.iter().map(|m| m.lever).collect();
        let Ok(fit) = GyroAided::new(&ids, &levers, &row_noise(&others, cfg, rate)) else {
            continue;
        };
        let mut r = vec![Vector3::zeros(); others.len()];
        for k in 0..s.t_ns.len() {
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

/// Per-IMU residual statistics, and the flag: when the fit of all IMUs misfits by far more
/// than their noise, the IMU whose removal alone brings the others back near their noise is
/// the failed or mis-mounted one.
fn quality(
    out: &FusedSeries,
    mounting: &[Mounting],
    cfg: &FuseConfig,
    rate: f64,
    without: &[(f64, usize)],
) -> Vec<ImuQuality> {
    let band = (2.0 * cfg.cutoff().min(rate / 2.0) / rate).sqrt();
    let mut q: Vec<ImuQuality> = mounting
        .iter()
        .enumerate()
        .map(|(i, m)| ImuQuality {
            id: m.id.clone(),
            residual_rms: rms_of(out.residual.iter().map(|r| r[i].norm())),
            others_without_rms: (without[i].1 > 0).then(|| (without[i].0 / without[i].1 as f64).sqrt()),
            expected_rms: Vector3::from(m.noise.accel_std_m_s2).norm() * band,
            flagged: false,
        })
        .collect();
    let expected = q.iter().map(|x| x.expected_rms).fold(0.0, f64::max);
    let all = rms_of(out.residual.iter().flat_map(|r| r.iter().map(|e| e.norm())));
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
    q
}

/// Appends a segment to the output at `out_rate` (linear interpolation of the low-passed
/// signals; the cut-off is below the output's Nyquist frequency).
fn decimate_into(out: &mut FusedSeries, s: Segment, rate: f64, out_rate: f64) {
    if (out_rate - rate).abs() <= rate * 1e-9 {
        // The first segment's arrays become the output's, rather than being copied into it.
        fn append<T>(to: &mut Vec<T>, from: Vec<T>) {
            if to.is_empty() {
                *to = from;
            } else {
                to.extend(from);
            }
        }
        append(&mut out.t_ns, s.t_ns);
        append(&mut out.a, s.a);
        append(&mut out.alpha, s.alpha);
        append(&mut out.omega, s.omega);
        append(&mut out.residual, s.residual);
        append(&mut out.filled, s.filled);
        return;
    }
    let t0 = s.t_ns[0];
    let t_end = *s.t_ns.last().expect("non-empty");
    let step = 1e9 / out_rate;
    let mut j = 0usize;
    let mut k = 0u64;
    loop {
        let t = t0 + (k as f64 * step).round() as i64;
        if t > t_end {
            break;
        }
        while j + 2 < s.t_ns.len() && s.t_ns[j + 1] <= t {
            j += 1;
        }
        let (ta, tb) = (s.t_ns[j], s.t_ns[(j + 1).min(s.t_ns.len() - 1)]);
        let w = if tb > ta {
            (t - ta) as f64 / (tb - ta) as f64
        } else {
            0.0
        };
        let jb = (j + 1).min(s.t_ns.len() - 1);
        let lerp = |v: &[Vector3<f64>]| v[j] * (1.0 - w) + v[jb] * w;
        out.t_ns.push(t);
        out.a.push(lerp(&s.a));
        out.alpha.push(lerp(&s.alpha));
        out.omega.push(lerp(&s.omega));
        out.residual.push(
            (0..s.residual[j].len())
                .map(|i| s.residual[j][i] * (1.0 - w) + s.residual[jb][i] * w)
                .collect(),
        );
        out.filled.push(s.filled[j] || s.filled[jb]);
        k += 1;
    }
}

/// One output of the causal path.
#[derive(Debug, Clone, PartialEq)]
pub struct CausalSample {
    /// Time of the sample \[ns\].
    pub t_ns: i64,
    /// Linear acceleration of CO in {b}, gravity removed \[m/s²\].
    pub a: Vector3<f64>,
    /// Angular acceleration α in {b} \[rad/s²\].
    pub alpha: Vector3<f64>,
    /// Body rate ω in {b}: the mean of the bias-removed gyros \[rad/s\].
    pub omega: Vector3<f64>,
    /// Each IMU's residual, measured minus fitted specific force in {b}, in rig order \[m/s²\].
    pub residual: Vec<Vector3<f64>>,
}

/// Streaming fusion: causal filters, running bias estimates, a complementary attitude filter
/// (or the latest pose); memory independent of the record's length.
pub struct CausalFuser {
    mounting: Vec<Mounting>,
    filter: Butterworth,
    solver: Solver,
    cfg: FuseConfig,
    h: f64,
    gyro_state: Vec<[CausalState; 3]>,
    accel_state: Vec<[CausalState; 3]>,
    gyro_bias: Vec<RunningMean>,
    accel_bias: Vec<RunningMean>,
    diff: [BackwardDifference; 3],
    attitude: attitude::Complementary,
    started: bool,
    /// What fusion does, set when built; the caller fills in the attitude source, the
    /// alignment and the warnings.
    pub report: FuseReport,
}

/// A running estimate of a constant: the cumulative mean (bias `Mean`) or an exponential mean
/// with the window as time constant (`Window`).
#[derive(Debug, Clone)]
struct RunningMean {
    mean: Vector3<f64>,
    count: f64,
    window: Option<f64>,
}

impl RunningMean {
    fn new(b: BiasRemoval) -> Option<Self> {
        match b {
            BiasRemoval::None => None,
            BiasRemoval::Mean => Some(Self {
                mean: Vector3::zeros(),
                count: 0.0,
                window: None,
            }),
            BiasRemoval::Window(s) => Some(Self {
                mean: Vector3::zeros(),
                count: 0.0,
                window: Some(s),
            }),
        }
    }

    fn push(&mut self, x: &Vector3<f64>, h: f64) -> Vector3<f64> {
        self.count += 1.0;
        let k = match self.window {
            Some(w) => (1.0 / self.count).max(h / w),
            None => 1.0 / self.count,
        };
        self.mean += (x - self.mean) * k;
        self.mean
    }
}

impl CausalFuser {
    /// A fuser for IMUs mounted as `mounting` and sampled at `rate_hz` \[Hz\]; fails when the
    /// low-pass or the fusion cannot be built for them.
    pub fn new(mounting: &[Mounting], rate_hz: f64, cfg: &FuseConfig) -> Result<Self, FuseError> {
        let cfg = &cfg.resolved(rate_hz);
        let filter = Butterworth::low_pass(cfg.order, cfg.cutoff(), rate_hz)?;
        let solver = Solver::new(cfg.method, mounting, cfg, rate_hz)?;
        let report = FuseReport {
            method: cfg.method.name(),
            cond: solver.cond(),
            causal: true,
            cutoff_hz: cfg.cutoff(),
            order: cfg.order,
            filter_lag_s: filter.group_delay_s(),
            bias: bias_name(cfg.bias),
            attitude: "gyros",
            output_rate_hz: rate_hz,
            alignment: AlignReport::default(),
            imus: Vec::new(),
            warnings: Vec::new(),
        };
        let n = mounting.len();
        let zero = CausalState::new(&filter, 0.0);
        let bias = |b| (0..n).filter_map(|_| RunningMean::new(b)).collect::<Vec<_>>();
        Ok(Self {
            gyro_state: vec![[zero.clone(), zero.clone(), zero.clone()]; n],
            accel_state: vec![[zero.clone(), zero.clone(), zero.clone()]; n],
            gyro_bias: bias(cfg.bias),
            accel_bias: bias(cfg.bias),
            diff: Default::default(),
            attitude: attitude::Complementary::new(cfg.complementary_tau_s),
            mounting: mounting.to_vec(),
            filter,
            solver,
            cfg: cfg.clone(),
            h: 1.0 / rate_hz,
            started: false,
            report,
        })
    }

    /// Takes one sample of every IMU (sensor frame, SI) taken together at `t_ns`; `pose` gives
    /// roll and pitch when the caller has them, else the complementary filter is used.
    pub fn push(
        &mut self,
        t_ns: i64,
        gyro: &[Vector3<f64>],
        accel: &[Vector3<f64>],
        pose: Option<(f64, f64)>,
    ) -> CausalSample {
        let n = self.mounting.len();
        let mut g_b = vec![Vector3::zeros(); n];
        let mut f_b = vec![Vector3::zeros(); n];
        for (i, m) in self.mounting.iter().enumerate() {
            let gr = m.sensor_to_body * gyro[i];
            let fr = m.sensor_to_body * accel[i];
            if !self.started {
                for c in 0..3 {
                    self.gyro_state[i][c] = CausalState::new(&self.filter, gr[c]);
                    self.accel_state[i][c] = CausalState::new(&self.filter, fr[c]);
                }
            }
            for c in 0..3 {
                g_b[i][c] = self.gyro_state[i][c].push(&self.filter, gr[c]);
                f_b[i][c] = self.accel_state[i][c].push(&self.filter, fr[c]);
            }
            if let Some(b) = self.gyro_bias.get_mut(i) {
                let bias = b.push(&g_b[i], self.h);
                g_b[i] -= bias;
            }
        }
        self.started = true;
        let omega = g_b.iter().sum::<Vector3<f64>>() / n as f64;
        let alpha_gyro = Vector3::from_fn(|c, _| self.diff[c].push(omega[c], self.h));
        let f_mean = f_b.iter().sum::<Vector3<f64>>() / n as f64;
        let (phi, theta) = match pose {
            Some(p) => p,
            None => self.attitude.push(&omega, &f_mean, self.h),
        };
        let grav = gravity_body(phi, theta, self.cfg.g);
        for (i, m) in self.mounting.iter().enumerate() {
            if let Some(b) = self.accel_bias.get_mut(i) {
                let y = f_b[i] + grav - omega.cross(&omega.cross(&m.lever));
                f_b[i] -= b.push(&y, self.h);
            }
        }
        let mut residual = vec![Vector3::zeros(); n];
        let x = self.solver.solve(&f_b, &grav, &omega, &alpha_gyro, &mut residual);
        CausalSample {
            t_ns,
            a: x.a,
            alpha: x.alpha,
            omega,
            residual,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_attitude_comes_from_the_pose_when_there_is_one_unless_the_gyros_are_asked_for() {
        use AttitudeSource::{Auto, Gyros, Pose};
        assert_eq!(attitude_source(Auto, true).unwrap(), "pose");
        assert_eq!(attitude_source(Auto, false).unwrap(), "gyros");
        assert_eq!(attitude_source(Gyros, true).unwrap(), "gyros");
        assert_eq!(attitude_source(Pose, true).unwrap(), "pose");
        let e = attitude_source(Pose, false).unwrap_err();
        assert!(matches!(e, FuseError::NoPose));
        // The library speaks of the data, not of flags.
        assert!(!e.to_string().contains("--"), "{e}");
    }
}
