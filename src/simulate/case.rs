//! One simulated case: its configuration, the set-up of the physics, and the time loop that
//! emits typed messages. No file I/O here; the MCAP adapter (`output.rs`) writes what it emits.
//!
//! Units: a case file gives lengths in \[m\], times in \[s\], rates in \[Hz\] and the angles a user
//! writes (directions, the set-point heading, the heading noise) in \[deg\]; the physics works in
//! \[rad\]. The case's degrees become radians once, where the case is read into the physics
//! ([`DpCase::setpoint_rad`], [`DpCase::position_sensor`], [`build_sea`]).

use std::sync::Arc;

use nalgebra::{Matrix3, Matrix6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::dp::{self, DpConfig, DpOutput, DpSystem, PositionSensor, ThrusterLayout};
use super::dynamics::{Hull, HullError, Rk4, ETA, NU};
use super::excitation::{Coverage, WaveLoads};
use super::imu::{co_acceleration, ImuModel, ImuSample, Rig, StepMotion};
use super::kinematics::wrap_angle;
use super::memory::{fit_radiation, FitOptions, FitReport, FluidMemory, Retardation};
use super::seas::{self, WaveSystem};
use super::uncertainty::{congruence, pair_factor, DpGains, RaoInterpolation, VesselPerturbation};
use super::vessel::{RollCalibration, Vessel};
use super::waves::{froude_scale, thesis_sea_state, Realisation, Sea, Spectrum, WaveError};
use crate::messages::{
    self, BodyAcceleration, DpGuidance, DpObserver, DpThrust, Imu, LabelSource, Pose, PoseInFrame,
    Quaternion, SeaKind, SeaState, SpectrumLabel, Time, Vector3, VesselMotion, WaveElevation,
    WaveSystemLabel,
};

/// Default length of a record \[s\] (`duration_s`, `--duration`).
pub const DEFAULT_DURATION_S: f64 = 40.0;
/// Default integration step \[s\] (`dt_s`, `--dt`; thesis eq. 10 by classical RK4).
pub const DEFAULT_DT_S: f64 = 0.01;
/// Default IMU sample rate \[Hz\] (`imu_rate_hz`, `--imu-rate`).
pub const DEFAULT_IMU_RATE_HZ: f64 = 100.0;
/// Default standard deviations of the position measurement the DP reads, as case files give
/// them (`dp.measurement_noise`): north and east \[m\], heading \[deg\]. Qualisys-like, the same
/// numbers as [`PositionSensor::qualisys`].
pub const DEFAULT_MEASUREMENT_NOISE: [f64; 2] =
    [dp::QUALISYS_SIGMA_POSITION_M, dp::QUALISYS_SIGMA_HEADING_DEG];

fn default_duration() -> f64 {
    DEFAULT_DURATION_S
}
fn default_dt() -> f64 {
    DEFAULT_DT_S
}
fn default_imu_rate() -> f64 {
    DEFAULT_IMU_RATE_HZ
}

/// The sea of a case. Directions are relative to the vessel's initial heading \[deg\], waves
/// going to (0 following, 90 towards starboard, 180 head sea).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SeaConfig {
    /// No waves: free decay from `initial_offset`, or DP alone. Writes no sea-state label.
    Calm {},
    /// One regular (Airy) wave (thesis eq. 52 with one component).
    Regular {
        /// Wave height H, crest to trough \[m\] (the amplitude is H/2).
        height_m: f64,
        /// Wave period T \[s\]; it must lie within the vessel data's frequencies.
        period_s: f64,
        /// Relative direction \[deg\], waves going to.
        direction_deg: f64,
        /// Phase of the wave at the origin at t = 0 \[rad\]; default 0.
        #[serde(default)]
        phase_rad: f64,
    },
    /// A long-crested irregular sea of a spectrum (thesis eq. 52–54).
    Irregular {
        /// The spectrum (ITTC or JONSWAP, in Hs \[m\] and Tp \[s\]).
        spectrum: Spectrum,
        /// How the spectrum is cut into components; default [`Realisation::REALISTIC`] (200
        /// binned components).
        #[serde(default = "realistic")]
        realisation: Realisation,
        /// Relative direction \[deg\], waves going to.
        direction_deg: f64,
    },
    /// The `irregular` sea spread in direction by cos-2s with exponent `spreading` (s ≥ 1)
    /// about `direction_deg`: the same components as the irregular sea of the same seed, each
    /// given its own direction from a separate random stream.
    ShortCrested {
        /// The spectrum (ITTC or JONSWAP, in Hs \[m\] and Tp \[s\]).
        spectrum: Spectrum,
        /// How the spectrum is cut into components; default [`Realisation::REALISTIC`].
        #[serde(default = "realistic")]
        realisation: Realisation,
        /// Mean relative direction θ₀ \[deg\], waves going to.
        direction_deg: f64,
        /// cos-2s spreading exponent s ≥ 1 (DNV-RP-C205 §3.5.8); no default.
        spreading: f64,
    },
    /// A wind sea and a swell, each realised by `realisation` about its own peak, with its own
    /// direction and spreading. Labelled by the total Hs and the dominant system's Tp and
    /// direction (`seas.rs`).
    TwoPeaked {
        /// The wind sea: its spectrum, direction \[deg\] and spreading.
        wind_sea: WaveSystem,
        /// The swell: its spectrum, direction \[deg\] and spreading.
        swell: WaveSystem,
        /// How each system's spectrum is cut into components; default
        /// [`Realisation::REALISTIC`].
        #[serde(default = "realistic")]
        realisation: Realisation,
    },
}

fn realistic() -> Realisation {
    Realisation::REALISTIC
}

impl SeaConfig {
    /// The (Hs, Tp) its label carries: a regular wave's height and period; a spectrum's Hs
    /// and Tp; a two-peaked sea's total Hs and its dominant system's Tp; calm water (0, 0).
    pub fn labelled(&self) -> (f64, f64) {
        match self {
            Self::Calm {} => (0.0, 0.0),
            Self::Regular {
                height_m, period_s, ..
            } => (*height_m, *period_s),
            Self::Irregular { spectrum, .. } | Self::ShortCrested { spectrum, .. } => {
                (spectrum.hs(), spectrum.tp())
            }
            Self::TwoPeaked { wind_sea, swell, .. } => (
                seas::total_hs(wind_sea, swell),
                seas::dominant(wind_sea, swell).spectrum.tp(),
            ),
        }
    }

    /// The sea Froude-scaled by λ: heights × λ, periods × √λ, directions and phases kept.
    pub fn froude_scaled(&self, lambda: f64) -> Self {
        self.rescaled(lambda, lambda.sqrt())
    }

    /// The sea with every height × `h` and every period × `t` (a two-peaked sea's systems
    /// alike, so their ratios stay), directions, shapes and phases kept.
    pub fn rescaled(&self, h: f64, t: f64) -> Self {
        let spectrum = |s: &Spectrum| match *s {
            Spectrum::Ittc { hs, tp } => Spectrum::Ittc {
                hs: hs * h,
                tp: tp * t,
            },
            Spectrum::Jonswap { hs, tp, gamma } => Spectrum::Jonswap {
                hs: hs * h,
                tp: tp * t,
                gamma,
            },
        };
        let mut s = self.clone();
        match &mut s {
            Self::Calm {} => {}
            Self::Regular {
                height_m, period_s, ..
            } => {
                *height_m *= h;
                *period_s *= t;
            }
            Self::Irregular { spectrum: sp, .. } | Self::ShortCrested { spectrum: sp, .. } => {
                *sp = spectrum(sp);
            }
            Self::TwoPeaked { wind_sea, swell, .. } => {
                wind_sea.spectrum = spectrum(&wind_sea.spectrum);
                swell.spectrum = spectrum(&swell.spectrum);
            }
        }
        s
    }

    /// The sea's relative direction \[deg\], waves going to: a two-peaked sea's dominant
    /// system's; 0 in calm water.
    pub fn direction_deg(&self) -> f64 {
        match self {
            Self::Regular { direction_deg, .. }
            | Self::Irregular { direction_deg, .. }
            | Self::ShortCrested { direction_deg, .. } => *direction_deg,
            Self::TwoPeaked { wind_sea, swell, .. } => seas::dominant(wind_sea, swell).direction_deg,
            Self::Calm {} => 0.0,
        }
    }
}

/// DP settings of a case, in the units of a case file (angles in \[deg\]). Every field is
/// optional; an absent one takes its value from [`DpCase::default`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DpCase {
    /// Whether the DP system holds the vessel; without it the vessel drifts freely (the
    /// position is still measured and can be recorded). Default true.
    pub enabled: bool,
    /// Set-point north, east \[m\] and heading \[deg\]; the vessel starts there. Default
    /// [0, 0, 0].
    pub setpoint: [f64; 3],
    /// Standard deviations of the white noise of the position measurement the DP reads
    /// (Qualisys-like, at the DP's position sensor rate, 50 Hz): north and east \[m\], heading
    /// \[deg\]. Default [`DEFAULT_MEASUREMENT_NOISE`], [0.001, 0.1]. A negative value is read as
    /// 0. In degrees, as every angle a case file gives; [`DpCase::position_sensor`] converts
    /// it to the DP's [m, rad].
    pub measurement_noise: [f64; 2],
    /// The controller and observer gains relative to the default tuning; as tuned when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gains: Option<DpGains>,
}

impl Default for DpCase {
    fn default() -> Self {
        Self {
            enabled: true,
            setpoint: [0.0; 3],
            measurement_noise: DEFAULT_MEASUREMENT_NOISE,
            gains: None,
        }
    }
}

impl DpCase {
    /// The set-point η_d = [N, E, ψ] in the DP's units [m, m, rad].
    pub fn setpoint_rad(&self) -> [f64; 3] {
        [self.setpoint[0], self.setpoint[1], self.setpoint[2].to_radians()]
    }

    /// The position reference of this case in the DP's units: `measurement_noise` [m, deg],
    /// as case files give it, converted here, the one place it is, to [`PositionSensor`]'s
    /// σ \[m\] and σ_ψ \[rad\]; at `rate_hz` \[Hz\] (the DP's sensor rate: case files do not set it).
    pub fn position_sensor(&self, rate_hz: f64) -> PositionSensor {
        PositionSensor {
            rate_hz,
            sigma_position: self.measurement_noise[0],
            sigma_heading: self.measurement_noise[1].to_radians(),
        }
    }
}

/// Which topics are written and how often \[Hz\]; 0 leaves a topic out. Every field is optional;
/// an absent one takes its value from [`Record::default`]. A rate must be a whole number of
/// integration steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Record {
    /// Write `/imu/<id>`, each IMU at its own rate. Default true.
    pub imu: bool,
    /// `/truth/motion` (η, ν, ν̇) \[Hz\]. Default 100.
    pub motion_hz: f64,
    /// `/truth/co_acceleration` \[Hz\]. Default 100.
    pub co_acceleration_hz: f64,
    /// `/truth/wave_elevation`, the elevation at the vessel \[Hz\]. Default 100.
    pub wave_elevation_hz: f64,
    /// `/vessel/pose`, the true pose \[Hz\]. Default 50.
    pub pose_hz: f64,
    /// `/dp/measurement`, the noisy position the DP reads \[Hz\], written at the steps where the
    /// DP reads one (its sensor's rate, 50 Hz) that fall on this rate. Default 50.
    pub measurement_hz: f64,
    /// `/dp/guidance`, `/dp/observer` and `/dp/thrust` \[Hz\]; none without DP. Default 10.
    pub dp_hz: f64,
    /// Repetitions of the `/sea_state/truth` label \[Hz\] after the one at t = 0, so that a plot
    /// shows truth over the whole record; 0 writes the label once. Default [`TRUTH_HZ`], 1.
    #[serde(skip_serializing_if = "is_one_hz")]
    pub truth_hz: f64,
}

/// The default label repetition rate \[Hz\].
pub const TRUTH_HZ: f64 = 1.0;

fn is_one_hz(v: &f64) -> bool {
    *v == TRUTH_HZ
}

impl Record {
    /// No topic at all (only the label): the starting point for naming topics one by one.
    pub fn nothing() -> Self {
        Self {
            imu: false,
            motion_hz: 0.0,
            co_acceleration_hz: 0.0,
            wave_elevation_hz: 0.0,
            pose_hz: 0.0,
            measurement_hz: 0.0,
            dp_hz: 0.0,
            truth_hz: TRUTH_HZ,
        }
    }
}

impl Default for Record {
    fn default() -> Self {
        Self {
            imu: true,
            motion_hz: 100.0,
            co_acceleration_hz: 100.0,
            wave_elevation_hz: 100.0,
            pose_hz: 50.0,
            measurement_hz: 50.0,
            dp_hz: 10.0,
            truth_hz: TRUTH_HZ,
        }
    }
}

/// Everything that defines one simulated recording: the layout of a case file
/// (docs/simulate.md, "Case files"). Only `sea` is required; unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseConfig {
    /// Name of the case (the file stem of a campaign's recording). Default empty.
    #[serde(default)]
    pub id: String,
    /// Length of the record \[s\], rounded to whole steps. Default [`DEFAULT_DURATION_S`], 40.
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Integration step \[s\], in (0, 0.1]; every rate must be a whole number of steps. Default
    /// [`DEFAULT_DT_S`], 0.01.
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Seed of every random choice (sea, IMU noise, position measurements, sensor timing, each
    /// from its own stream). Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Log time of t = 0 \[ns\] since 1970. Default 0.
    #[serde(default)]
    pub epoch_ns: u64,
    /// The sea; required.
    pub sea: SeaConfig,
    /// Add the second-order mean drift forces. Default false.
    #[serde(default)]
    pub drift: bool,
    /// The DP system; default [`DpCase::default`] (on, at the origin).
    #[serde(default)]
    pub dp: DpCase,
    /// Default IMU sample rate \[Hz\] for IMUs that do not set their own. Default
    /// [`DEFAULT_IMU_RATE_HZ`], 100.
    #[serde(default = "default_imu_rate")]
    pub imu_rate_hz: f64,
    /// The IMU rig; Table 10 of the reference thesis when absent.
    #[serde(default)]
    pub rig: Option<Rig>,
    /// The topics written and their rates; default [`Record::default`] (every topic).
    #[serde(default)]
    pub record: Record,
    /// Displacement from the set-point at t = 0: north, east, down \[m\], roll, pitch, yaw \[rad\].
    /// Default 0.
    #[serde(default)]
    pub initial_offset: [f64; 6],
    /// Latitude \[deg\] for the earth-rate terms of the IMU model (thesis eq. 35); none when absent.
    #[serde(default)]
    pub earth_rate_latitude_deg: Option<f64>,
    /// How this case's vessel differs from the data; the data as it is when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vessel_perturbation: Option<VesselPerturbation>,
    /// How the force RAOs are read between the data's frequencies. Default complex-linear.
    #[serde(default, skip_serializing_if = "RaoInterpolation::is_default")]
    pub interpolation: RaoInterpolation,
    /// The label's sea-state class when the campaign's own sea-state ranges drew this sea
    /// (1 for its first range, …); absent: Table 3's class at the vessel's Froude scale.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sea_state: Option<u8>,
}

impl CaseConfig {
    /// Reads a case file's JSON. The error is serde_json's on one line: a key or name it quotes
    /// from the file has its control characters escaped. It does not name the file.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| crate::text::one_line(&e.to_string()))
    }
}

/// A case that cannot be run, with the field that is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CaseError {
    /// A field of the case is wrong.
    #[error("case {id}: {field}: {problem}")]
    Field {
        /// The case's id.
        id: String,
        /// The field, as a path into the case file (`record.pose_hz`, `rig.imus[imu1].rate_hz`).
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The sea cannot be realised; the case's id second.
    #[error("case {id}: sea: {0}", id = .1)]
    Sea(WaveError, String),
    /// The hull model refuses the case (its step, or a perturbed vessel); the case's id second.
    #[error("case {id}: {0}", id = .1)]
    Hull(HullError, String),
    /// The fluid-memory fit failed: the problem, then the case's id.
    #[error("case {id}: fluid-memory fit: {0}", id = .1)]
    Fit(String, String),
}

/// Random streams of a case, so that changing one part of a case never changes another's draws.
const STREAM_SEA: u64 = 1;
const STREAM_IMU: u64 = 2;
const STREAM_MEASUREMENT: u64 = 3;
/// Directions of a short-crested sea's components (apart, so that the components themselves
/// are those of the long-crested sea of the same seed).
const STREAM_SEA_DIRECTIONS: u64 = 4;
/// Timestamp jitter, dropouts and gaps of the IMUs.
const STREAM_SENSOR_TIMING: u64 = 5;

/// Seeded generator of stream `stream` of a case.
pub fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// The vessel's physics prepared once and shared by every case on it.
#[derive(Debug, Clone)]
pub struct VesselModel {
    /// The vessel data (`vessels/csad.json` or a vessel file).
    pub vessel: Arc<Vessel>,
    /// The 6-DOF hull model of the time loop (thesis eq. 10): M = MRB + A∞, D = Bv plus the
    /// calibrated linear roll damping, C, the fluid memory and the quadratic roll damping.
    pub hull: Hull,
    /// The roll damping calibrated against the roll RAO.
    pub roll: RollCalibration,
    /// How well the fluid-memory models fit K(iω), per DOF pair.
    pub fit: Vec<FitReport>,
    /// The infinite-frequency added mass A∞ the fit estimated.
    pub a_inf: Matrix6<f64>,
}

impl VesselModel {
    /// Fits the fluid memory and calibrates roll damping (about a second for CSAD).
    pub fn prepare(vessel: Vessel) -> Result<Self, String> {
        let roll = vessel.calibrate_roll_damping();
        let fit = fit_radiation(
            &vessel.omega,
            &vessel.added_mass,
            &vessel.damping,
            &FitOptions::default(),
        )
        .map_err(|e| e.to_string())?;
        let mut d = vessel.bv;
        d[(3, 3)] += roll.linear;
        let hull = Hull::new(
            vessel.mrb + fit.a_inf,
            d,
            vessel.c,
            FluidMemory::new(fit.models.clone()),
            roll.quadratic,
        )
        .map_err(|e| e.to_string())?;
        Ok(Self {
            vessel: Arc::new(vessel),
            hull,
            roll,
            fit: fit.reports,
            a_inf: fit.a_inf,
        })
    }

    /// The model of a vessel that differs from this one by `p`, its force RAOs read by `scheme`
    /// (nothing is refitted: a copy of the tables and a 6×6 inverse). Added mass scales A∞ and potential damping
    /// the fluid-memory kernel K, both by congruence; the tabulated A(ω), B(ω) follow, as
    /// A'(ω) = A'∞ + K-scaled (A(ω) − A∞) and B'(ω) = K-scaled B(ω), so the frequency-domain
    /// checks (natural periods, RAOs) see the same hull as the time-domain model.
    pub fn perturbed(&self, p: &VesselPerturbation, scheme: RaoInterpolation) -> Result<Self, HullError> {
        let mut v = (*self.vessel).clone();
        let excited = if p.excitation_amplitude == [0.0; 6] && p.excitation_phase_deg == [0.0; 6] {
            v.force_rao
        } else {
            v.force_rao.scaled(&p.excitation_factors())
        };
        v.force_rao = excited.with_interpolation(scheme, &self.vessel.omega);
        v.mrb = congruence(&self.vessel.mrb, &p.mass_factors());
        v.bv = congruence(&self.vessel.bv, &p.viscous_damping);
        v.c[(3, 3)] *= 1.0 + p.gm_transverse;
        v.c[(4, 4)] *= 1.0 + p.gm_longitudinal;
        let a_inf = congruence(&self.a_inf, &p.added_mass);
        if p.added_mass != [0.0; 6] || p.potential_damping != [0.0; 6] {
            let memory_scale = Matrix6::from_fn(|i, j| pair_factor(&p.potential_damping, i, j));
            for (a, b) in v.added_mass.iter_mut().zip(v.damping.iter_mut()) {
                *a = a_inf + (*a - self.a_inf).component_mul(&memory_scale);
                *b = b.component_mul(&memory_scale);
            }
        }
        let models: Vec<Retardation> = self
            .hull
            .memory
            .models()
            .iter()
            .map(|m| Retardation {
                c: &m.c * pair_factor(&p.potential_damping, m.row, m.col),
                ..m.clone()
            })
            .collect();
        let (roll_linear, roll_quadratic) = self.roll.perturbed(p.roll_damping, p.roll_quadratic);
        let mut d = v.bv;
        d[(3, 3)] += roll_linear;
        let hull = Hull::new(v.mrb + a_inf, d, v.c, FluidMemory::new(models), roll_quadratic)?;
        Ok(Self {
            vessel: Arc::new(v),
            hull,
            roll: RollCalibration {
                linear: roll_linear,
                quadratic: roll_quadratic,
                ..self.roll.clone()
            },
            fit: self.fit.clone(),
            a_inf,
        })
    }

    /// Uncoupled natural periods of heave, roll and pitch \[s\] (see [`Vessel::natural_period`]).
    pub fn natural_periods(&self) -> [f64; 3] {
        [2, 3, 4].map(|dof| self.vessel.natural_period(dof).0)
    }

    /// The 3-DOF (surge, sway, yaw) control design model of the DP system (thesis eq. 14):
    /// the low-frequency mass MRB + A(ω_min) and damping Bv + B(ω_min), since the DP loop lives
    /// well below the wave band where the fluid memory makes the hull as heavy as A(0).
    pub fn dp_model(&self) -> (Matrix3<f64>, Matrix3<f64>) {
        let idx = [0usize, 1, 5];
        let v = &self.vessel;
        let m = Matrix3::from_fn(|i, j| v.mrb[(idx[i], idx[j])] + v.added_mass[0][(idx[i], idx[j])]);
        let d = Matrix3::from_fn(|i, j| self.hull.d[(idx[i], idx[j])] + v.damping[0][(idx[i], idx[j])]);
        (m, d)
    }

    /// The vessel's thrusters as the DP's allocation sees them (fixed azimuths, thesis eq. 101).
    pub fn thruster_layout(&self) -> ThrusterLayout {
        let t = &self.vessel.thrusters;
        ThrusterLayout {
            positions: t.positions_m.clone(),
            azimuths: t.azimuth_rad.clone(),
            k: t.k.clone(),
            thrust_max: t.thrust_max_n,
        }
    }
}

/// A message of the simulated recording, stamped with its log time.
#[derive(Debug, Clone, PartialEq)]
pub enum Emitted {
    /// `/sea_state/truth`: the label, at t = 0 and repeated at `record.truth_hz`.
    Label(SeaState),
    /// `/imu/<id>`: a sample of the rig's IMU of this index.
    Imu(usize, Imu),
    /// `/vessel/pose`: the true pose.
    Pose(PoseInFrame),
    /// `/dp/measurement`: the noisy position the DP reads.
    Measurement(PoseInFrame),
    /// `/truth/motion`: η, ν and ν̇.
    Motion(VesselMotion),
    /// `/truth/co_acceleration`: the acceleration of the body origin.
    CoAcceleration(BodyAcceleration),
    /// `/truth/wave_elevation`: the elevation at the vessel.
    WaveElevation(WaveElevation),
    /// `/dp/guidance`: η_d and its derivatives.
    Guidance(DpGuidance),
    /// `/dp/observer`: the observer's estimates.
    Observer(DpObserver),
    /// `/dp/thrust`: the commanded and produced forces and thrusts.
    Thrust(DpThrust),
}

/// What a run reports beside its messages (the `summary.json` attachment).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseSummary {
    /// The case's id.
    pub id: String,
    /// The case's seed.
    pub seed: u64,
    /// Hs of the label \[m\] (a regular wave's height; 0 in calm water).
    pub hs: f64,
    /// Tp of the label \[s\] (a regular wave's period; 0 in calm water).
    pub tp: f64,
    /// Relative direction of the label \[deg\] in [0, 360), waves going to.
    pub direction_deg: f64,
    /// The label's direction sector (1–12, 30° each).
    pub sector: u8,
    /// Regular or irregular (calm water counts as regular).
    pub kind: SeaKind,
    /// Integration steps of the record (the messages run over steps + 1 instants).
    pub steps: u64,
    /// What share of the sea lies outside the vessel data's frequencies.
    pub coverage: Coverage,
    /// Largest horizontal excursion from the set-point \[m\].
    pub max_position_error_m: f64,
    /// Largest heading error from the set-point \[deg\].
    pub max_heading_error_deg: f64,
    /// What the run warns of (a coplanar rig, sea energy above the vessel data).
    pub warnings: Vec<String>,
    /// The vessel as simulated, when it differs from the data.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vessel: Option<VesselSummary>,
    /// IMU samples lost to dropouts and gaps, when any sensor had timing errors.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub samples_lost: Option<u64>,
}

/// What a perturbed vessel came out as.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VesselSummary {
    /// How its force RAOs were read between the data's frequencies.
    pub interpolation: RaoInterpolation,
    /// Uncoupled natural periods of heave, roll and pitch \[s\].
    pub natural_periods_s: [f64; 3],
    /// Added linear roll damping [N·m·s/rad].
    pub roll_damping_linear: f64,
    /// Quadratic roll damping B₂ [N·m·s²/rad²].
    pub roll_damping_quadratic: f64,
}

/// Steps between samples for a rate \[Hz\] at step dt; errors unless 1/rate is a whole number of steps.
fn decimation(rate: f64, dt: f64, id: &str, field: &str) -> Result<Option<u64>, CaseError> {
    if rate == 0.0 {
        return Ok(None);
    }
    let bad = |problem: String| CaseError::Field {
        id: id.into(),
        field: field.into(),
        problem,
    };
    if !(rate.is_finite() && rate > 0.0) {
        return Err(bad(format!(
            "rate {rate} Hz must be positive (or 0 to leave the topic out)"
        )));
    }
    let steps = 1.0 / (rate * dt);
    let n = steps.round();
    if n < 1.0 || (steps - n).abs() > 1e-6 * n {
        return Err(bad(format!(
            "rate {rate} Hz is not a whole number of {dt} s steps"
        )));
    }
    Ok(Some(n as u64))
}

/// The sea of the case, with directions in {n} (the vessel starts at the set-point heading).
pub fn build_sea(case: &CaseConfig) -> Result<(Sea, f64, f64, SpectrumLabel, SeaKind), CaseError> {
    let heading = case.dp.setpoint_rad()[2];
    let chi = case.sea.direction_deg().to_radians() + heading;
    let sea_err = |e| CaseError::Sea(e, case.id.clone());
    let (hs, tp) = case.sea.labelled();
    match &case.sea {
        SeaConfig::Calm {} => {
            let label = SpectrumLabel {
                name: "calm".into(),
                gamma: None,
                components: Some(0),
                realisation: None,
                ..Default::default()
            };
            Ok((
                Sea {
                    direction: chi,
                    components: Vec::new(),
                },
                hs,
                tp,
                label,
                SeaKind::Regular,
            ))
        }
        SeaConfig::Regular {
            height_m,
            period_s,
            phase_rad,
            ..
        } => {
            let sea = Sea::regular(*height_m, *period_s, chi, *phase_rad).map_err(sea_err)?;
            let label = SpectrumLabel {
                name: "regular".into(),
                gamma: None,
                components: Some(1),
                realisation: None,
                ..Default::default()
            };
            Ok((sea, hs, tp, label, SeaKind::Regular))
        }
        SeaConfig::Irregular {
            spectrum,
            realisation,
            ..
        } => {
            let seed: u64 = rand::Rng::random(&mut stream(case.seed, STREAM_SEA));
            let sea = Sea::irregular(spectrum, *realisation, chi, seed).map_err(sea_err)?;
            let label = SpectrumLabel {
                name: spectrum.label_name().into(),
                gamma: spectrum.gamma(),
                components: Some(realisation.component_count() as u32),
                realisation: Some(realisation.label()),
                ..Default::default()
            };
            Ok((sea, hs, tp, label, SeaKind::Irregular))
        }
        SeaConfig::ShortCrested {
            spectrum,
            realisation,
            spreading,
            ..
        } => {
            let seed: u64 = rand::Rng::random(&mut stream(case.seed, STREAM_SEA));
            let directions: u64 = rand::Rng::random(&mut stream(case.seed, STREAM_SEA_DIRECTIONS));
            let sea = Sea::irregular(spectrum, *realisation, chi, seed)
                .and_then(|sea| sea.spread(*spreading, directions))
                .map_err(sea_err)?;
            let label = SpectrumLabel {
                name: spectrum.label_name().into(),
                gamma: spectrum.gamma(),
                components: Some(sea.components.len() as u32),
                realisation: Some(realisation.label()),
                spreading: Some(*spreading),
                systems: Vec::new(),
            };
            Ok((sea, hs, tp, label, SeaKind::Irregular))
        }
        SeaConfig::TwoPeaked {
            wind_sea,
            swell,
            realisation,
        } => {
            // Wind sea first, then swell, from the sea stream and the directions stream; a
            // direction seed is drawn for each system whether it is spread or not.
            let (mut seeds, mut directions) = (
                stream(case.seed, STREAM_SEA),
                stream(case.seed, STREAM_SEA_DIRECTIONS),
            );
            let mut realise = |system: &WaveSystem, field: &str| -> Result<Sea, CaseError> {
                let (seed, spread_seed): (u64, u64) =
                    (rand::Rng::random(&mut seeds), rand::Rng::random(&mut directions));
                if !system.direction_deg.is_finite() {
                    return Err(CaseError::Field {
                        id: case.id.clone(),
                        field: format!("sea.{field}.direction_deg"),
                        problem: "must be a finite number".into(),
                    });
                }
                let chi = system.direction_deg.to_radians() + heading;
                let sea = Sea::irregular(&system.spectrum, *realisation, chi, seed).map_err(sea_err)?;
                match system.spreading {
                    Some(s) => sea.spread(s, spread_seed).map_err(sea_err),
                    None => Ok(sea),
                }
            };
            let parts = [realise(wind_sea, "wind_sea")?, realise(swell, "swell")?];
            let sea = Sea::superpose(&parts, chi);
            let swell_dominant = seas::swell_dominates(wind_sea, swell);
            let system_label = |system: &WaveSystem, role: &str, dominant: bool| WaveSystemLabel {
                role: role.into(),
                hs: system.spectrum.hs(),
                tp: system.spectrum.tp(),
                direction_deg: system.direction_deg.rem_euclid(360.0),
                name: system.spectrum.label_name().into(),
                gamma: system.spectrum.gamma(),
                spreading: system.spreading,
                peak_density: system.peak_density(),
                dominant,
            };
            let label = SpectrumLabel {
                name: "two-peaked".into(),
                gamma: None,
                components: Some(sea.components.len() as u32),
                realisation: Some(realisation.label()),
                spreading: None,
                systems: vec![
                    system_label(wind_sea, "wind-sea", !swell_dominant),
                    system_label(swell, "swell", swell_dominant),
                ],
            };
            Ok((sea, hs, tp, label, SeaKind::Irregular))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Validation of the case
// ---------------------------------------------------------------------------------------------

/// A [`CaseError::Field`] of case `id`.
fn field_error(id: &str, field: &str, problem: impl Into<String>) -> CaseError {
    CaseError::Field {
        id: id.into(),
        field: field.into(),
        problem: problem.into(),
    }
}

/// The checks of a case's own fields, before any physics.
fn check_case(case: &CaseConfig) -> Result<(), CaseError> {
    let bad = |field: &str, problem: &str| field_error(&case.id, field, problem);
    if !(case.duration_s.is_finite() && case.duration_s > 0.0) {
        return Err(bad("duration_s", "must be a positive number of seconds"));
    }
    if !(case.dt_s.is_finite() && case.dt_s > 0.0 && case.dt_s <= 0.1) {
        return Err(bad("dt_s", "must be in (0, 0.1] s"));
    }
    if !case.sea.direction_deg().is_finite() {
        return Err(bad("sea.direction_deg", "must be a finite number"));
    }
    if !(case.imu_rate_hz.is_finite() && case.imu_rate_hz > 0.0) {
        return Err(bad("imu_rate_hz", "must be positive"));
    }
    if case.dp.setpoint.iter().any(|v| !v.is_finite()) {
        return Err(bad("dp.setpoint", "must be finite"));
    }
    if case
        .dp
        .measurement_noise
        .iter()
        .any(|v| !(v.is_finite() && *v >= 0.0))
    {
        return Err(bad(
            "dp.measurement_noise",
            "standard deviations must be finite and not negative",
        ));
    }
    Ok(())
}

/// The vessel the case sails: `None` for the prepared model as it is, else the model perturbed
/// by `vessel_perturbation` (none when absent) with its force RAOs read by `interpolation`.
fn case_vessel(model: &VesselModel, case: &CaseConfig) -> Result<Option<VesselModel>, CaseError> {
    let id = case.id.as_str();
    match (&case.vessel_perturbation, case.interpolation) {
        (None, RaoInterpolation::ComplexLinear) => Ok(None),
        (p, scheme) => {
            let p = p.clone().unwrap_or_default();
            p.validate()
                .map_err(|problem| field_error(id, "vessel_perturbation", problem))?;
            model
                .perturbed(&p, scheme)
                .map(Some)
                .map_err(|e| CaseError::Hull(e, id.into()))
        }
    }
}

/// A regular wave outside the vessel data's frequencies has no loads to read: refused.
fn check_regular_period(model: &VesselModel, case: &CaseConfig) -> Result<(), CaseError> {
    let SeaConfig::Regular { period_s, .. } = case.sea else {
        return Ok(());
    };
    let (lo, hi) = model.vessel.frequency_range();
    let w = std::f64::consts::TAU / period_s;
    if w < lo || w > hi {
        return Err(field_error(
            &case.id,
            "sea.period_s",
            format!(
                "{period_s} s ({w:.3} rad/s) is outside the vessel data's {:.3}–{:.3} s",
                std::f64::consts::TAU / hi,
                std::f64::consts::TAU / lo
            ),
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Set-up: vessel state, seas, DP, sensors, channels
// ---------------------------------------------------------------------------------------------

/// Steps between the events of a run, each a whole number of integration steps dt.
#[derive(Debug, Clone)]
struct Schedule {
    /// Steps between the samples of each IMU of the rig.
    imu: Vec<u64>,
    /// Steps between the position measurements the DP reads (its sensor's rate).
    position: u64,
    /// Steps between the messages of each recorded topic; `None` leaves the topic out.
    motion: Option<u64>,
    co_acceleration: Option<u64>,
    wave_elevation: Option<u64>,
    pose: Option<u64>,
    measurement: Option<u64>,
    dp: Option<u64>,
    truth: Option<u64>,
}

impl Schedule {
    /// The decimations of the rig's IMU rates, the recorded topics' rates and the DP's position
    /// reference rate `position_rate_hz` \[Hz\]; each rate that is not a whole number of steps
    /// is refused by the field that sets it, in this order.
    fn new(case: &CaseConfig, rig: &Rig, position_rate_hz: f64) -> Result<Self, CaseError> {
        let (dt, id) = (case.dt_s, case.id.as_str());
        let imu = rig
            .imus
            .iter()
            .map(|imu| {
                let field = format!("rig.imus[{}].rate_hz", imu.id);
                decimation(imu.rate_hz.unwrap_or(case.imu_rate_hz), dt, id, &field)
                    .map(|d| d.unwrap_or(u64::MAX))
            })
            .collect::<Result<_, _>>()?;
        let r = &case.record;
        let every = |rate: f64, field: &str| decimation(rate, dt, id, field);
        let motion = every(r.motion_hz, "record.motion_hz")?;
        let co_acceleration = every(r.co_acceleration_hz, "record.co_acceleration_hz")?;
        let wave_elevation = every(r.wave_elevation_hz, "record.wave_elevation_hz")?;
        let pose = every(r.pose_hz, "record.pose_hz")?;
        let measurement = every(r.measurement_hz, "record.measurement_hz")?;
        let dp = every(r.dp_hz, "record.dp_hz")?;
        let truth = every(r.truth_hz, "record.truth_hz")?;
        // The DP reads the position reference at its sensor's rate, whatever is recorded.
        let field = format!("dt_s (the DP reads positions at {position_rate_hz} Hz)");
        let position = decimation(position_rate_hz, dt, id, &field)?
            .ok_or_else(|| field_error(id, &field, "the position reference's rate must be positive"))?;
        // A measurement exists only when the DP reads one: a rate that is not a divisor of the
        // DP's would be recorded at a slower one than asked.
        if measurement.is_some_and(|m| !m.is_multiple_of(position)) {
            return Err(field_error(
                id,
                "record.measurement_hz",
                format!("must divide the rate the DP reads positions at ({position_rate_hz} Hz)"),
            ));
        }
        Ok(Self {
            imu,
            position,
            motion,
            co_acceleration,
            wave_elevation,
            pose,
            measurement,
            dp,
            truth,
        })
    }
}

/// Whether an event every `every` steps falls on step `k`.
fn due(every: Option<u64>, k: u64) -> bool {
    every.is_some_and(|e| k.is_multiple_of(e))
}

/// What a case warns of, in this order: a rig whose IMUs lie in one plane, and sea energy
/// above the vessel data's frequencies.
fn case_warnings(model: &VesselModel, rig: &Rig, coverage: &Coverage) -> Vec<String> {
    let mut warnings = Vec::new();
    if rig.coplanar(1e-3) {
        warnings.push(format!(
            "the rig's {} IMUs lie in one plane (or fewer than 4): the 12-unknown fusion of the thesis (eq. 43–44) \
             cannot separate the accelerations; gyro-aided fusion still can with 3 or more",
            rig.imus.len()
        ));
    }
    if coverage.energy_share > 0.05 {
        warnings.push(format!(
            "{:.0} % of the sea's energy lies above the vessel data's {:.2} rad/s and excites nothing",
            100.0 * coverage.energy_share,
            model.vessel.frequency_range().1
        ));
    }
    warnings
}

/// The DP system's configuration for a case: the default CSAD tuning on the vessel's design
/// model (thesis section 5), its wave filter notched at the sea's peak period `tp` \[s\] when
/// there is one (eq. 94a, 99), the case's gains, and the case's position reference.
fn dp_config(model: &VesselModel, case: &CaseConfig, tp: f64) -> DpConfig {
    let (m3, d3) = model.dp_model();
    let mut config = DpConfig::csad(m3, d3, model.thruster_layout());
    if tp > 0.0 {
        config.observer = config.observer.with_peak_period(tp);
    }
    if let Some(g) = case.dp.gains {
        scale_dp_gains(&mut config, g);
    }
    config.sensor = case.dp.position_sensor(config.sensor.rate_hz);
    config
}

/// A DP tuning off the default: controller gains K₁, K₂ (thesis eq. 64–93) and observer gains
/// K₃, K₄ (eq. 94–99) multiplied; the wave filter's frequencies stay with the sea.
fn scale_dp_gains(config: &mut DpConfig, g: DpGains) {
    let c = &mut config.controller;
    c.k1 = c.k1.map(|k| k * g.controller);
    c.k2 = c.k2.map(|k| k * g.controller);
    let o = &mut config.observer;
    o.k3 = o.k3.map(|k| k * g.observer);
    o.k4 = o.k4.map(|k| k * g.observer);
}

/// The hull's state at t = 0, y = [η, ν, fluid-memory states] (thesis eq. 10): at rest at the
/// set-point η_d = `setpoint` [m, m, rad], displaced by the case's `initial_offset`.
fn initial_state(model: &VesselModel, case: &CaseConfig, setpoint: [f64; 3]) -> Result<Vec<f64>, CaseError> {
    let mut y = vec![0.0; model.hull.n_states()];
    for (i, off) in case.initial_offset.iter().enumerate() {
        if !off.is_finite() {
            return Err(field_error(
                &case.id,
                &format!("initial_offset[{i}]"),
                "must be finite",
            ));
        }
        y[ETA + i] = *off;
    }
    y[ETA] += setpoint[0];
    y[ETA + 1] += setpoint[1];
    y[ETA + 5] += setpoint[2];
    Ok(y)
}

/// The rig's IMUs as simulated: their models (thesis eq. 35), the arrival of their samples
/// and their random streams.
struct Imus {
    models: Vec<ImuModel>,
    /// Timestamp jitter, dropouts and gaps of each IMU that has them.
    timing: Vec<Option<SampleTiming>>,
    /// The earth's rotation in {n} [rad/s], when the case gives a latitude.
    earth: Option<nalgebra::Vector3<f64>>,
    noise_rng: ChaCha8Rng,
    timing_rng: ChaCha8Rng,
}

impl Imus {
    fn new(case: &CaseConfig, rig: &Rig, schedule: &Schedule) -> Self {
        Self {
            models: rig.imus.iter().cloned().map(ImuModel::new).collect(),
            timing: rig
                .imus
                .iter()
                .zip(&schedule.imu)
                .map(|(imu, &steps)| {
                    imu.errors
                        .filter(|e| e.affects_timing())
                        .map(|e| SampleTiming::new(e, steps as f64 * case.dt_s))
                })
                .collect(),
            earth: case
                .earth_rate_latitude_deg
                .map(|lat| super::imu::earth_rate_ned(lat.to_radians())),
            noise_rng: stream(case.seed, STREAM_IMU),
            timing_rng: stream(case.seed, STREAM_SENSOR_TIMING),
        }
    }

    /// IMU samples lost to dropouts and gaps, when any IMU has timing errors.
    fn samples_lost(&self) -> Option<u64> {
        let timing = &self.timing;
        timing
            .iter()
            .any(Option::is_some)
            .then(|| timing.iter().flatten().map(|t| t.lost).sum())
    }
}

/// The position reference the DP reads (Qualisys-like): the pose with white noise of the
/// [`PositionSensor`]'s standard deviations, drawn from the case's measurement stream.
struct PositionReference {
    position: Normal<f64>,
    heading: Normal<f64>,
    rng: ChaCha8Rng,
}

impl PositionReference {
    /// A negative (or NaN) standard deviation is read as none.
    fn new(sensor: &PositionSensor, seed: u64) -> Self {
        Self {
            position: Normal::new(0.0, sensor.sigma_position.max(0.0)).expect("finite std"),
            heading: Normal::new(0.0, sensor.sigma_heading.max(0.0)).expect("finite std"),
            rng: stream(seed, STREAM_MEASUREMENT),
        }
    }

    /// y = [N, E, ψ] [m, m, rad] of the pose `eta`. The heading is the hull's, not wrapped
    /// (unlike [`PositionSensor::sample`]): `/dp/measurement` records it as the pose does, and
    /// the DP wraps what it reads.
    fn measure(&mut self, eta: &[f64; 6]) -> [f64; 3] {
        [
            eta[0] + self.position.sample(&mut self.rng),
            eta[1] + self.position.sample(&mut self.rng),
            eta[5] + self.heading.sample(&mut self.rng),
        ]
    }
}

/// Why a run stopped before its end: the case failed, or `emit` refused a message.
enum Halt<E> {
    Case(CaseError),
    Emit(E),
}

/// Where a run's messages go.
type Sink<'a, E> = dyn FnMut(u64, Emitted) -> Result<(), E> + 'a;

/// Hands one message to the sink.
fn send<E>(emit: &mut Sink<'_, E>, t_ns: u64, m: Emitted) -> Result<(), Halt<E>> {
    emit(t_ns, m).map_err(Halt::Emit)
}

/// The state of one run: the hull and its loads, the DP, the sensors, and what the summary
/// reports.
struct CaseRun<'a> {
    model: &'a VesselModel,
    case: &'a CaseConfig,
    sea: Sea,
    kind: SeaKind,
    /// The `/sea_state/truth` label; none is written in calm water.
    label: SeaState,
    calm: bool,
    coverage: Coverage,
    warnings: Vec<String>,
    steps: u64,
    /// Log time of the last step \[ns\].
    end_ns: u64,
    schedule: Schedule,
    /// η_d [m, m, rad].
    setpoint: [f64; 3],
    /// The hull's state [η, ν, fluid-memory states], its integrator and its wave loads.
    y: Vec<f64>,
    rk4: Rk4,
    loads: WaveLoads,
    /// The thrust applied over the present step, 6 DOF [N, N, N, N·m, N·m, N·m].
    tau: [f64; 6],
    dp: Option<DpSystem>,
    last_dp: Option<DpOutput>,
    position: PositionReference,
    imus: Imus,
    /// Largest horizontal distance from the set-point \[m\] and heading error \[deg\] so far.
    max_position_error: f64,
    max_heading_error: f64,
}

impl<'a> CaseRun<'a> {
    /// Everything a case needs before its first step, on the vessel `model` it sails: the rig,
    /// the sea and its loads, the schedule of events, the sensors, the DP and the hull's
    /// initial state. Errors name the case's field at fault.
    fn set_up(model: &'a VesselModel, case: &'a CaseConfig) -> Result<Self, CaseError> {
        let id = case.id.as_str();
        let rig = case.rig.clone().unwrap_or_else(Rig::thesis_table_10);
        rig.validate().map_err(|p| field_error(id, "rig", p))?;
        model
            .hull
            .check_step(case.dt_s)
            .map_err(|e| CaseError::Hull(e, id.into()))?;
        let (sea, hs, tp, spectrum_label, kind) = build_sea(case)?;
        check_regular_period(model, case)?;
        let loads = WaveLoads::new(model.vessel.clone(), &sea, case.drift);
        let coverage = loads.coverage();
        let warnings = case_warnings(model, &rig, &coverage);
        let steps = (case.duration_s / case.dt_s).round() as u64;
        let end_ns = case.epoch_ns + messages::seconds_to_nanos(steps as f64 * case.dt_s);
        let config = dp_config(model, case, tp);
        let schedule = Schedule::new(case, &rig, config.sensor.rate_hz)?;
        let imus = Imus::new(case, &rig, &schedule);
        let position = PositionReference::new(&config.sensor, case.seed);
        let setpoint = case.dp.setpoint_rad();
        let dp = if case.dp.enabled {
            let dp = DpSystem::new(config, setpoint).map_err(|e| field_error(id, "dp", e.to_string()))?;
            Some(dp)
        } else {
            None
        };
        let y = initial_state(model, case, setpoint)?;
        Ok(Self {
            model,
            case,
            label: sea_state_label(model, case, (hs, tp, kind), spectrum_label, end_ns),
            calm: matches!(case.sea, SeaConfig::Calm {}),
            sea,
            kind,
            coverage,
            warnings,
            steps,
            end_ns,
            schedule,
            setpoint,
            rk4: Rk4::new(y.len()),
            y,
            loads,
            tau: [0.0; 6],
            dp,
            last_dp: None,
            position,
            imus,
            max_position_error: 0.0,
            max_heading_error: 0.0,
        })
    }

    /// Log time of t \[s\] into the record \[ns\].
    fn ns(&self, t: f64) -> u64 {
        self.case.epoch_ns + messages::seconds_to_nanos(t)
    }

    // -----------------------------------------------------------------------------------------
    // The time loop
    // -----------------------------------------------------------------------------------------

    /// The label at t = 0, then every step from t = 0 to the duration.
    fn run<E>(&mut self, emit: &mut Sink<'_, E>) -> Result<(), Halt<E>> {
        if !self.calm {
            send(emit, self.case.epoch_ns, Emitted::Label(self.label.clone()))?;
        }
        for k in 0..=self.steps {
            self.step(k, emit)?;
        }
        Ok(())
    }

    /// Step k, at t = k·dt: the label's repetition, the position measurement, the DP, the
    /// hull's acceleration under the thrust now applied, the IMUs, the truth and DP channels;
    /// then the hull is integrated to t + dt with the thrust held over the step.
    fn step<E>(&mut self, k: u64, emit: &mut Sink<'_, E>) -> Result<(), Halt<E>> {
        let dt = self.case.dt_s;
        let t = k as f64 * dt;
        let t_ns = self.ns(t);
        if k > 0 && !self.calm && due(self.schedule.truth, k) {
            let label = SeaState {
                timestamp: Time::from_nanos(t_ns),
                ..self.label.clone()
            };
            send(emit, t_ns, Emitted::Label(label))?;
        }
        let eta: [f64; 6] = self.y[ETA..ETA + 6].try_into().expect("6");
        let nu: [f64; 6] = self.y[NU..NU + 6].try_into().expect("6");
        // DP: the measurement at its sensor's rate, the controller every step.
        let fresh = self.measure_position(k, t_ns, &eta, emit)?;
        self.step_dp(t, fresh);
        // ν̇ at this instant, from the equations of motion with the thrust now applied.
        let nu_dot = self
            .rk4
            .first_stage(&self.model.hull, &mut self.loads, &self.tau, t, &self.y);
        self.track_errors(&eta);
        if !eta.iter().chain(&nu).all(|v| v.is_finite()) {
            return Err(Halt::Case(field_error(
                &self.case.id,
                "dt_s",
                format!("the motion became non-finite at t = {t:.2} s"),
            )));
        }
        self.sample_imus(k, t, t_ns, [&eta, &nu, &nu_dot], emit)?;
        self.record_truth(k, t, t_ns, [&eta, &nu, &nu_dot], emit)?;
        self.record_dp(k, t_ns, emit)?;
        if k < self.steps {
            self.rk4
                .complete(&self.model.hull, &mut self.loads, &self.tau, t, dt, &mut self.y);
        }
        Ok(())
    }

    /// The position measurement of the pose `eta` when one is due at step k (`/dp/measurement`
    /// when recorded then).
    fn measure_position<E>(
        &mut self,
        k: u64,
        t_ns: u64,
        eta: &[f64; 6],
        emit: &mut Sink<'_, E>,
    ) -> Result<Option<[f64; 3]>, Halt<E>> {
        if !k.is_multiple_of(self.schedule.position) {
            return Ok(None);
        }
        let y = self.position.measure(eta);
        if due(self.schedule.measurement, k) {
            let pose = [y[0], y[1], eta[2], 0.0, 0.0, y[2]];
            send(emit, t_ns, Emitted::Measurement(pose_message(t_ns, "ned", &pose)))?;
        }
        Ok(Some(y))
    }

    /// One step of the DP system at t with the measurement, if fresh: the thrust it produces
    /// over [t, t + dt] becomes the hull's τ (surge, sway, yaw). Without DP, τ stays 0.
    fn step_dp(&mut self, t: f64, fresh: Option<[f64; 3]>) {
        if let Some(dp) = self.dp.as_mut() {
            let o = dp.step(t, self.case.dt_s, fresh);
            self.tau = [o.tau[0], o.tau[1], 0.0, 0.0, 0.0, o.tau[2]];
            self.last_dp = Some(o);
        }
    }

    /// The largest position and heading errors from the set-point so far.
    fn track_errors(&mut self, eta: &[f64; 6]) {
        let sp = self.setpoint;
        let position = ((eta[0] - sp[0]).powi(2) + (eta[1] - sp[1]).powi(2)).sqrt();
        self.max_position_error = self.max_position_error.max(position);
        // |ψ − ψ_d| is the same at −π and π: either convention of the wrap would do.
        let heading = wrap_angle(eta[5] - sp[2]).abs().to_degrees();
        self.max_heading_error = self.max_heading_error.max(heading);
    }

    /// Each IMU due at step k samples the motion (thesis eq. 35); its sample goes out stamped
    /// with its arrival time, unless it is lost to a dropout or a gap.
    fn sample_imus<E>(
        &mut self,
        k: u64,
        t: f64,
        t_ns: u64,
        [eta, nu, nu_dot]: [&[f64; 6]; 3],
        emit: &mut Sink<'_, E>,
    ) -> Result<(), Halt<E>> {
        let steps = &self.schedule.imu;
        if !(self.case.record.imu && steps.iter().any(|&e| k.is_multiple_of(e))) {
            return Ok(());
        }
        let motion = StepMotion::new(eta, nu, nu_dot, self.model.vessel.g);
        let imus = &mut self.imus;
        for (i, imu) in imus.models.iter_mut().enumerate() {
            if !k.is_multiple_of(steps[i]) {
                continue;
            }
            let period = steps[i] as f64 * self.case.dt_s;
            let s = imu.sample_at(&motion, imus.earth.as_ref(), period, &mut imus.noise_rng);
            let stamp_ns = match imus.timing[i].as_mut() {
                None => t_ns,
                Some(tm) => match tm.next(t, &mut imus.timing_rng) {
                    // Within the record: the label's validity covers every stamp.
                    Some(offset) => t_ns
                        .saturating_add_signed((offset * 1e9).round() as i64)
                        .clamp(self.case.epoch_ns, self.end_ns),
                    None => continue,
                },
            };
            send(
                emit,
                t_ns,
                Emitted::Imu(i, imu_message(stamp_ns, &imu.spec.id, &s)),
            )?;
        }
        Ok(())
    }

    /// The truth channels due at step k: motion, co-acceleration, wave elevation at the vessel
    /// and pose.
    fn record_truth<E>(
        &self,
        k: u64,
        t: f64,
        t_ns: u64,
        [eta, nu, nu_dot]: [&[f64; 6]; 3],
        emit: &mut Sink<'_, E>,
    ) -> Result<(), Halt<E>> {
        let ts = Time::from_nanos(t_ns);
        let s = &self.schedule;
        if due(s.motion, k) {
            let m = VesselMotion {
                timestamp: ts,
                eta: *eta,
                nu: *nu,
                nu_dot: *nu_dot,
            };
            send(emit, t_ns, Emitted::Motion(m))?;
        }
        if due(s.co_acceleration, k) {
            send(
                emit,
                t_ns,
                Emitted::CoAcceleration(co_acceleration_message(ts, nu, nu_dot)),
            )?;
        }
        if due(s.wave_elevation, k) {
            let m = WaveElevation {
                timestamp: ts,
                elevation: self.sea.elevation(t, eta[0], eta[1]),
                north: Some(eta[0]),
                east: Some(eta[1]),
            };
            send(emit, t_ns, Emitted::WaveElevation(m))?;
        }
        if due(s.pose, k) {
            send(emit, t_ns, Emitted::Pose(pose_message(t_ns, "ned", eta)))?;
        }
        Ok(())
    }

    /// The DP's channels due at step k, from its output of this step.
    fn record_dp<E>(&self, k: u64, t_ns: u64, emit: &mut Sink<'_, E>) -> Result<(), Halt<E>> {
        if let Some(o) = self.last_dp.as_ref().filter(|_| due(self.schedule.dp, k)) {
            for m in dp_messages(Time::from_nanos(t_ns), o) {
                send(emit, t_ns, m)?;
            }
        }
        Ok(())
    }

    /// What the run reports; `perturbed`: the vessel sailed, when it is not the data's.
    fn summary(self, perturbed: Option<&VesselModel>) -> CaseSummary {
        let case = self.case;
        CaseSummary {
            id: case.id.clone(),
            seed: case.seed,
            hs: self.label.hs,
            tp: self.label.tp,
            direction_deg: self.label.direction_deg,
            sector: self.label.sector,
            kind: self.kind,
            steps: self.steps,
            coverage: self.coverage,
            max_position_error_m: self.max_position_error,
            max_heading_error_deg: self.max_heading_error,
            samples_lost: self.imus.samples_lost(),
            warnings: self.warnings,
            vessel: perturbed.map(|m| VesselSummary {
                interpolation: case.interpolation,
                natural_periods_s: m.natural_periods(),
                roll_damping_linear: m.roll.linear,
                roll_damping_quadratic: m.roll.quadratic,
            }),
        }
    }
}

/// Runs one case on a prepared vessel and hands each message to `emit` in time order.
///
/// `Err` when the case cannot be run (the field at fault named); `Ok(Err)` with `emit`'s own
/// error when it refused a message, which ends the run.
pub fn run_case<E>(
    model: &VesselModel,
    case: &CaseConfig,
    mut emit: impl FnMut(u64, Emitted) -> Result<(), E>,
) -> Result<Result<CaseSummary, E>, CaseError> {
    check_case(case)?;
    let perturbed = case_vessel(model, case)?;
    let mut run = CaseRun::set_up(perturbed.as_ref().unwrap_or(model), case)?;
    match run.run(&mut emit) {
        Ok(()) => Ok(Ok(run.summary(perturbed.as_ref()))),
        Err(Halt::Emit(e)) => Ok(Err(e)),
        Err(Halt::Case(e)) => Err(e),
    }
}

// ---------------------------------------------------------------------------------------------
// The messages emitted
// ---------------------------------------------------------------------------------------------

/// The `/sea_state/truth` label of the case's sea (its Hs \[m\], Tp \[s\] and kind), valid over
/// the whole record, up to `end_ns`.
fn sea_state_label(
    model: &VesselModel,
    case: &CaseConfig,
    (hs, tp, kind): (f64, f64, SeaKind),
    spectrum: SpectrumLabel,
    end_ns: u64,
) -> SeaState {
    SeaState {
        timestamp: Time::from_nanos(case.epoch_ns),
        hs,
        tp,
        direction_deg: case.sea.direction_deg().rem_euclid(360.0),
        sector: messages::sector_of(case.sea.direction_deg()),
        kind,
        spectrum,
        sea_state: match kind {
            // Table 3's classes, Froude-scaled to this vessel (1 for CSAD).
            SeaKind::Irregular => case
                .sea_state
                .or_else(|| thesis_sea_state(hs / froude_scale(model.vessel.lpp))),
            SeaKind::Regular => None,
        },
        seed: match kind {
            SeaKind::Irregular => Some(case.seed),
            SeaKind::Regular => None,
        },
        source: LabelSource::Simulation,
        valid_from: Time::from_nanos(case.epoch_ns),
        valid_to: Time::from_nanos(end_ns),
    }
}

/// `/imu/<id>`: one sample of the IMU `frame_id`, stamped `stamp_ns`.
fn imu_message(stamp_ns: u64, frame_id: &str, s: &ImuSample) -> Imu {
    let v = |x: &nalgebra::Vector3<f64>| x.as_slice().try_into().map(Vector3::from_arr).expect("3");
    Imu {
        timestamp: Time::from_nanos(stamp_ns),
        frame_id: frame_id.into(),
        angular_velocity: v(&s.angular_velocity),
        linear_acceleration: v(&s.specific_force),
    }
}

/// `/truth/co_acceleration`: the acceleration of the body origin in {b} (thesis eq. 35 without
/// lever arm) and the angular acceleration and velocity.
fn co_acceleration_message(ts: Time, nu: &[f64; 6], nu_dot: &[f64; 6]) -> BodyAcceleration {
    let a = co_acceleration(nu, nu_dot);
    BodyAcceleration {
        timestamp: ts,
        frame_id: "body".into(),
        linear: Vector3::new(a.x, a.y, a.z),
        angular: Vector3::new(nu_dot[3], nu_dot[4], nu_dot[5]),
        angular_velocity: Some(Vector3::new(nu[3], nu[4], nu[5])),
        method: "truth".into(),
    }
}

/// `/dp/guidance`, `/dp/observer` and `/dp/thrust` of one DP output.
fn dp_messages(ts: Time, o: &DpOutput) -> [Emitted; 3] {
    [
        Emitted::Guidance(DpGuidance {
            timestamp: ts,
            eta_d: o.eta_d,
            eta_d_dot: o.eta_d_dot,
            eta_d_ddot: o.eta_d_ddot,
        }),
        Emitted::Observer(DpObserver {
            timestamp: ts,
            eta_hat: o.eta_hat,
            nu_hat: o.nu_hat,
            bias_hat: o.bias_hat,
        }),
        Emitted::Thrust(DpThrust {
            timestamp: ts,
            tau_commanded: o.tau_commanded,
            tau_actual: o.tau,
            thrust_commanded: o.thrust_commanded.clone(),
            thrust_actual: o.thrust_actual.clone(),
        }),
    ]
}

/// A pose η = [N, E, D, φ, θ, ψ] [m, rad] in `frame` as a position and a zyx quaternion.
fn pose_message(t_ns: u64, frame: &str, eta: &[f64; 6]) -> PoseInFrame {
    PoseInFrame {
        timestamp: Time::from_nanos(t_ns),
        frame_id: frame.into(),
        pose: Pose {
            position: Vector3::new(eta[0], eta[1], eta[2]),
            orientation: Quaternion::from_euler_zyx(eta[3], eta[4], eta[5]),
        },
    }
}

/// The arrival of one IMU's samples: timestamp jitter, dropped samples and short gaps (a
/// Poisson process of gaps; each gap, the time between the samples either side of it, uniform
/// between two sample periods and the longest).
#[derive(Debug, Clone)]
struct SampleTiming {
    errors: super::imu::SensorErrors,
    period: f64,
    /// The current gap ends at this time \[s\].
    gap_until: f64,
    lost: u64,
    /// Whether the first sample has been taken.
    started: bool,
}

impl SampleTiming {
    fn new(errors: super::imu::SensorErrors, period: f64) -> Self {
        Self {
            errors,
            period,
            gap_until: f64::NEG_INFINITY,
            lost: 0,
            started: false,
        }
    }

    /// The timestamp error \[s\] of the sample taken at `t`, or None when it is lost. Draws the
    /// same numbers for every sample, lost or not, so one error's setting never moves another's.
    /// The first sample arrives on time: it starts the record, which the label's validity and
    /// every later stage's windows start from.
    fn next<R: rand::Rng>(&mut self, t: f64, rng: &mut R) -> Option<f64> {
        let e = &self.errors;
        let jitter: f64 = rng.sample(rand_distr::StandardNormal);
        let (drop, gap_start, gap_len): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
        if !self.started {
            self.started = true;
            return Some(0.0);
        }
        let limit = 0.4 * self.period;
        let offset = (e.timestamp_jitter_s * jitter).clamp(-limit, limit);
        if t >= self.gap_until && gap_start < e.gaps_per_minute / 60.0 * self.period {
            // Samples lost over (gap − one period), at least one.
            let longest = e.max_gap_s.max(2.0 * self.period);
            let gap = 2.0 * self.period + gap_len * (longest - 2.0 * self.period);
            // The sample before this one arrived; the next to arrive is one gap after it (half a
            // period of margin for rounding).
            self.gap_until = t - self.period + gap - 0.5 * self.period;
        }
        if t < self.gap_until || drop < e.dropout {
            self.lost += 1;
            return None;
        }
        Some(offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_case_reads_its_noise_in_degrees_and_the_dp_gets_radians() {
        // The default: the Qualisys sensor of the DP's configuration, to the bit.
        assert_eq!(
            DpCase::default().position_sensor(dp::QUALISYS_RATE_HZ),
            PositionSensor::qualisys()
        );
        // A case file as docs/simulate.md writes it: [m, deg], absent fields defaulted.
        let c = CaseConfig::from_json(
            r#"{"sea": {"kind": "calm"}, "dp": {"setpoint": [1, 2, 90], "measurement_noise": [0.002, 0.5]}}"#,
        )
        .unwrap();
        assert!(c.dp.enabled && c.dp.gains.is_none());
        let s = c.dp.position_sensor(25.0);
        assert_eq!((s.rate_hz, s.sigma_position), (25.0, 0.002));
        assert_eq!(s.sigma_heading, 0.5_f64.to_radians());
        assert_eq!(c.dp.setpoint_rad(), [1.0, 2.0, 90.0_f64.to_radians()]);
        let c = CaseConfig::from_json(r#"{"sea": {"kind": "calm"}}"#).unwrap();
        assert_eq!(c.dp, DpCase::default());
        assert_eq!(c.dp.measurement_noise, [0.001, 0.1]);
        assert_eq!(
            (c.duration_s, c.dt_s, c.imu_rate_hz),
            (DEFAULT_DURATION_S, DEFAULT_DT_S, DEFAULT_IMU_RATE_HZ)
        );
    }
}
