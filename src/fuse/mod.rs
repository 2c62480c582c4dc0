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
pub mod blocks;
pub mod filter;
pub mod fusion;
pub mod offline;
pub mod output;
pub mod stream;

pub use offline::{fuse_offline, FusedSample};

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::simulate::imu::{ImuNoise, ImuSpec};
use align::AlignReport;
pub use align::ImuSeries;
use filter::{BackwardDifference, BiasRemoval, Butterworth, CausalState};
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
    /// Reads of the input: 1 when the record was held in memory (and on the causal path); a
    /// record fused in blocks is read once for its clock, once per sum over whole segments the
    /// settings need, and once for the output.
    pub passes: usize,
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
            passes: 1,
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
    ) -> FusedSample {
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
        FusedSample {
            t_ns,
            a: x.a,
            alpha: x.alpha,
            omega,
            residual,
            filled: false,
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
