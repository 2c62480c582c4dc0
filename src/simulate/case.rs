//! One simulated case: its configuration, the set-up of the physics, and the time loop that
//! emits typed messages. No file I/O here; the MCAP adapter (`output.rs`) writes what it emits.

use std::sync::Arc;

use nalgebra::{Matrix3, Matrix6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::dp::{DpConfig, DpOutput, DpSystem, ThrusterLayout};
use super::dynamics::{Hull, HullError, Rk4, ETA, NU};
use super::excitation::{Coverage, WaveLoads};
use super::imu::{co_acceleration, ImuModel, Rig, StepMotion};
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

fn default_duration() -> f64 {
    40.0
}
fn default_dt() -> f64 {
    0.01
}
fn default_imu_rate() -> f64 {
    100.0
}
fn default_true() -> bool {
    true
}

/// The sea of a case. Directions are relative to the vessel's initial heading [deg], waves
/// going to (0 following, 90 towards starboard, 180 head sea).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SeaConfig {
    /// No waves: free decay from `initial_offset`, or DP alone. Writes no sea-state label.
    Calm {},
    Regular {
        height_m: f64,
        period_s: f64,
        direction_deg: f64,
        #[serde(default)]
        phase_rad: f64,
    },
    Irregular {
        spectrum: Spectrum,
        #[serde(default = "realistic")]
        realisation: Realisation,
        direction_deg: f64,
    },
    /// The `irregular` sea spread in direction by cos-2s with exponent `spreading` (s ≥ 1)
    /// about `direction_deg`: the same components as the irregular sea of the same seed, each
    /// given its own direction from a separate random stream.
    ShortCrested {
        spectrum: Spectrum,
        #[serde(default = "realistic")]
        realisation: Realisation,
        direction_deg: f64,
        spreading: f64,
    },
    /// A wind sea and a swell, each realised by `realisation` about its own peak, with its own
    /// direction and spreading. Labelled by the total Hs and the dominant system's Tp and
    /// direction (`seas.rs`).
    TwoPeaked {
        wind_sea: WaveSystem,
        swell: WaveSystem,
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

/// DP settings of a case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DpCase {
    #[serde(default = "default_true")]
    pub enabled: bool,
    /// Set-point north, east [m] and heading [deg]; the vessel starts there.
    #[serde(default)]
    pub setpoint: [f64; 3],
    /// Position measurement noise (Qualisys-like, 50 Hz): position [m] and heading [deg] std.
    #[serde(default = "default_measurement_noise")]
    pub measurement_noise: [f64; 2],
    /// The controller and observer gains relative to the default tuning; as tuned when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gains: Option<DpGains>,
}

fn default_measurement_noise() -> [f64; 2] {
    [0.001, 0.1]
}

impl Default for DpCase {
    fn default() -> Self {
        Self {
            enabled: true,
            setpoint: [0.0; 3],
            measurement_noise: default_measurement_noise(),
            gains: None,
        }
    }
}

/// Which topics are written and how often [Hz]; 0 leaves a topic out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Record {
    pub imu: bool,
    pub motion_hz: f64,
    pub co_acceleration_hz: f64,
    pub wave_elevation_hz: f64,
    pub pose_hz: f64,
    pub measurement_hz: f64,
    pub dp_hz: f64,
    /// Repetitions of the `/sea_state/truth` label [Hz] after the one at t = 0, so that a plot
    /// shows truth over the whole record; 0 writes the label once.
    #[serde(skip_serializing_if = "is_one_hz")]
    pub truth_hz: f64,
}

/// The default label repetition rate [Hz].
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

/// Everything that defines one simulated recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseConfig {
    #[serde(default)]
    pub id: String,
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    #[serde(default)]
    pub seed: u64,
    /// Log time of t = 0 [ns].
    #[serde(default)]
    pub epoch_ns: u64,
    pub sea: SeaConfig,
    /// Add the second-order mean drift forces.
    #[serde(default)]
    pub drift: bool,
    #[serde(default)]
    pub dp: DpCase,
    /// Default IMU sample rate [Hz] for IMUs that do not set their own.
    #[serde(default = "default_imu_rate")]
    pub imu_rate_hz: f64,
    /// The IMU rig; Table 10 of the reference thesis when absent.
    #[serde(default)]
    pub rig: Option<Rig>,
    #[serde(default)]
    pub record: Record,
    /// Displacement from the set-point at t = 0: north, east, down [m], roll, pitch, yaw [rad].
    #[serde(default)]
    pub initial_offset: [f64; 6],
    /// Latitude [deg] for the earth-rate terms of the IMU model (thesis eq. 35); none when absent.
    #[serde(default)]
    pub earth_rate_latitude_deg: Option<f64>,
    /// How this case's vessel differs from the data; the data as it is when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vessel_perturbation: Option<VesselPerturbation>,
    /// How the force RAOs are read between the data's frequencies.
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
    #[error("case {id}: {field}: {problem}")]
    Field {
        id: String,
        field: String,
        problem: String,
    },
    #[error("case {id}: sea: {0}", id = .1)]
    Sea(WaveError, String),
    #[error("case {id}: {0}", id = .1)]
    Hull(HullError, String),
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
    pub vessel: Arc<Vessel>,
    pub hull: Hull,
    pub roll: RollCalibration,
    pub fit: Vec<FitReport>,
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

    /// Uncoupled natural periods of heave, roll and pitch [s] (see [`Vessel::natural_period`]).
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
    Label(SeaState),
    Imu(usize, Imu),
    Pose(PoseInFrame),
    Measurement(PoseInFrame),
    Motion(VesselMotion),
    CoAcceleration(BodyAcceleration),
    WaveElevation(WaveElevation),
    Guidance(DpGuidance),
    Observer(DpObserver),
    Thrust(DpThrust),
}

/// What a run reports beside its messages (the `summary.json` attachment).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseSummary {
    pub id: String,
    pub seed: u64,
    pub hs: f64,
    pub tp: f64,
    pub direction_deg: f64,
    pub sector: u8,
    pub kind: SeaKind,
    pub steps: u64,
    pub coverage: Coverage,
    /// Largest horizontal excursion from the set-point [m] and heading error [deg].
    pub max_position_error_m: f64,
    pub max_heading_error_deg: f64,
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
    pub interpolation: RaoInterpolation,
    /// Uncoupled natural periods of heave, roll and pitch [s].
    pub natural_periods_s: [f64; 3],
    /// Added roll damping: linear [N·m·s/rad] and quadratic B₂ [N·m·s²/rad²].
    pub roll_damping_linear: f64,
    pub roll_damping_quadratic: f64,
}

/// Steps between samples for a rate [Hz] at step dt; errors unless 1/rate is a whole number of steps.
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
    let heading = case.dp.setpoint[2].to_radians();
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

fn check_case(case: &CaseConfig) -> Result<(), CaseError> {
    let bad = |field: &str, problem: &str| CaseError::Field {
        id: case.id.clone(),
        field: field.into(),
        problem: problem.into(),
    };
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
    Ok(())
}

/// Runs one case on a prepared vessel and hands each message to `emit` in time order.
pub fn run_case<E>(
    model: &VesselModel,
    case: &CaseConfig,
    mut emit: impl FnMut(u64, Emitted) -> Result<(), E>,
) -> Result<Result<CaseSummary, E>, CaseError> {
    check_case(case)?;
    let id = case.id.as_str();
    let perturbed = match (&case.vessel_perturbation, case.interpolation) {
        (None, RaoInterpolation::ComplexLinear) => None,
        (p, scheme) => {
            let p = p.clone().unwrap_or_default();
            p.validate().map_err(|problem| CaseError::Field {
                id: id.into(),
                field: "vessel_perturbation".into(),
                problem,
            })?;
            Some(
                model
                    .perturbed(&p, scheme)
                    .map_err(|e| CaseError::Hull(e, id.into()))?,
            )
        }
    };
    let model = perturbed.as_ref().unwrap_or(model);
    let rig = case.rig.clone().unwrap_or_else(Rig::thesis_table_10);
    rig.validate().map_err(|p| CaseError::Field {
        id: id.into(),
        field: "rig".into(),
        problem: p,
    })?;
    model
        .hull
        .check_step(case.dt_s)
        .map_err(|e| CaseError::Hull(e, id.into()))?;
    let (sea, hs, tp, spectrum_label, kind) = build_sea(case)?;
    let mut warnings = Vec::new();
    let (lo, hi) = model.vessel.frequency_range();
    if let SeaConfig::Regular { period_s, .. } = case.sea {
        let w = std::f64::consts::TAU / period_s;
        if w < lo || w > hi {
            return Err(CaseError::Field {
                id: id.into(),
                field: "sea.period_s".into(),
                problem: format!(
                    "{period_s} s ({w:.3} rad/s) is outside the vessel data's {:.3}–{:.3} s",
                    std::f64::consts::TAU / hi,
                    std::f64::consts::TAU / lo
                ),
            });
        }
    }
    if rig.coplanar(1e-3) {
        warnings.push(format!(
            "the rig's {} IMUs lie in one plane (or fewer than 4): the 12-unknown fusion of the thesis (eq. 43–44) \
             cannot separate the accelerations; gyro-aided fusion still can with 3 or more",
            rig.imus.len()
        ));
    }
    let mut loads = WaveLoads::new(model.vessel.clone(), &sea, case.drift);
    let coverage = loads.coverage();
    if coverage.energy_share > 0.05 {
        warnings.push(format!(
            "{:.0} % of the sea's energy lies above the vessel data's {hi:.2} rad/s and excites nothing",
            100.0 * coverage.energy_share
        ));
    }

    let dt = case.dt_s;
    let steps = (case.duration_s / dt).round() as u64;
    let imu_steps: Vec<u64> = rig
        .imus
        .iter()
        .map(|imu| {
            let field = format!("rig.imus[{}].rate_hz", imu.id);
            decimation(imu.rate_hz.unwrap_or(case.imu_rate_hz), dt, id, &field).map(|d| d.unwrap_or(u64::MAX))
        })
        .collect::<Result<_, _>>()?;
    let r = &case.record;
    let every = |rate: f64, field: &str| decimation(rate, dt, id, field);
    let motion_every = every(r.motion_hz, "record.motion_hz")?;
    let acc_every = every(r.co_acceleration_hz, "record.co_acceleration_hz")?;
    let wave_every = every(r.wave_elevation_hz, "record.wave_elevation_hz")?;
    let pose_every = every(r.pose_hz, "record.pose_hz")?;
    let meas_every = every(r.measurement_hz, "record.measurement_hz")?;
    let dp_every = every(r.dp_hz, "record.dp_hz")?;
    let truth_every = every(r.truth_hz, "record.truth_hz")?;
    // The DP system reads the position measurement at 50 Hz, whatever is recorded.
    let dp_measure_every =
        decimation(50.0, dt, id, "dt_s (the DP reads positions at 50 Hz)")?.expect("50 Hz");

    let mut imus: Vec<ImuModel> = rig.imus.iter().cloned().map(ImuModel::new).collect();
    let mut timing: Vec<Option<SampleTiming>> = rig
        .imus
        .iter()
        .zip(&imu_steps)
        .map(|(imu, &steps)| {
            imu.errors
                .filter(|e| e.affects_timing())
                .map(|e| SampleTiming::new(e, steps as f64 * dt))
        })
        .collect();
    let mut timing_rng = stream(case.seed, STREAM_SENSOR_TIMING);
    let end_ns = case.epoch_ns + messages::seconds_to_nanos(steps as f64 * dt);
    let earth = case
        .earth_rate_latitude_deg
        .map(|lat| super::imu::earth_rate_ned(lat.to_radians()));
    let mut imu_rng = stream(case.seed, STREAM_IMU);
    let mut meas_rng = stream(case.seed, STREAM_MEASUREMENT);
    let pos_noise = Normal::new(0.0, case.dp.measurement_noise[0].max(0.0)).expect("finite std");
    let psi_noise = Normal::new(0.0, case.dp.measurement_noise[1].max(0.0).to_radians()).expect("finite std");

    let setpoint = [
        case.dp.setpoint[0],
        case.dp.setpoint[1],
        case.dp.setpoint[2].to_radians(),
    ];
    let (m3, d3) = model.dp_model();
    let mut dp = if case.dp.enabled {
        let mut config = DpConfig::csad(m3, d3, model.thruster_layout());
        // Notch the observer's wave filter at this sea's peak (thesis eq. 94a, 99).
        if tp > 0.0 {
            config.observer = config.observer.with_peak_period(tp);
        }
        if let Some(g) = case.dp.gains {
            scale_dp_gains(&mut config, g);
        }
        let dp = DpSystem::new(config, setpoint).map_err(|e| CaseError::Field {
            id: id.into(),
            field: "dp".into(),
            problem: e.to_string(),
        })?;
        Some(dp)
    } else {
        None
    };

    let mut y = vec![0.0; model.hull.n_states()];
    for (i, off) in case.initial_offset.iter().enumerate() {
        if !off.is_finite() {
            return Err(CaseError::Field {
                id: id.into(),
                field: format!("initial_offset[{i}]"),
                problem: "must be finite".into(),
            });
        }
        y[ETA + i] = *off;
    }
    y[ETA] += setpoint[0];
    y[ETA + 1] += setpoint[1];
    y[ETA + 5] += setpoint[2];
    let mut rk4 = Rk4::new(y.len());
    let mut tau = [0.0; 6];
    let mut last_dp: Option<DpOutput> = None;
    let mut measurement = [setpoint[0], setpoint[1], setpoint[2]];
    let (mut max_pos, mut max_psi) = (0.0f64, 0.0f64);
    let g = model.vessel.g;
    let ns = |t: f64| case.epoch_ns + messages::seconds_to_nanos(t);

    let label = SeaState {
        timestamp: Time::from_nanos(case.epoch_ns),
        hs,
        tp,
        direction_deg: case.sea.direction_deg().rem_euclid(360.0),
        sector: messages::sector_of(case.sea.direction_deg()),
        kind,
        spectrum: spectrum_label,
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
        valid_to: Time::from_nanos(ns(steps as f64 * dt)),
    };
    let calm = matches!(case.sea, SeaConfig::Calm {});
    if !calm {
        if let Err(e) = emit(case.epoch_ns, Emitted::Label(label.clone())) {
            return Ok(Err(e));
        }
    }

    macro_rules! out {
        ($t:expr, $m:expr) => {
            if let Err(e) = emit($t, $m) {
                return Ok(Err(e));
            }
        };
    }

    for k in 0..=steps {
        let t = k as f64 * dt;
        let t_ns = ns(t);
        if k > 0 && !calm && truth_every.is_some_and(|e| k % e == 0) {
            out!(
                t_ns,
                Emitted::Label(SeaState {
                    timestamp: Time::from_nanos(t_ns),
                    ..label.clone()
                })
            );
        }
        let eta: [f64; 6] = y[ETA..ETA + 6].try_into().expect("6");
        let nu: [f64; 6] = y[NU..NU + 6].try_into().expect("6");
        // DP: measurement at 50 Hz, controller every step, thrust held over the step.
        if k % dp_measure_every == 0 {
            measurement = [
                eta[0] + pos_noise.sample(&mut meas_rng),
                eta[1] + pos_noise.sample(&mut meas_rng),
                eta[5] + psi_noise.sample(&mut meas_rng),
            ];
            if meas_every.is_some_and(|e| k % e == 0) {
                out!(
                    t_ns,
                    Emitted::Measurement(pose_message(
                        t_ns,
                        "ned",
                        &[measurement[0], measurement[1], eta[2], 0.0, 0.0, measurement[2]]
                    ))
                );
            }
        }
        if let Some(dp) = dp.as_mut() {
            let fresh = (k % dp_measure_every == 0).then_some(measurement);
            let o = dp.step(t, dt, fresh);
            tau = [o.tau[0], o.tau[1], 0.0, 0.0, 0.0, o.tau[2]];
            last_dp = Some(o);
        }
        // ν̇ at this instant, from the equations of motion with the thrust now applied.
        let nu_dot = rk4.first_stage(&model.hull, &mut loads, &tau, t, &y);
        max_pos = max_pos.max(((eta[0] - setpoint[0]).powi(2) + (eta[1] - setpoint[1]).powi(2)).sqrt());
        max_psi = max_psi.max(
            super::kinematics::wrap_pi(eta[5] - setpoint[2])
                .abs()
                .to_degrees(),
        );
        if !eta.iter().chain(&nu).all(|v| v.is_finite()) {
            return Err(CaseError::Field {
                id: id.into(),
                field: "dt_s".into(),
                problem: format!("the motion became non-finite at t = {t:.2} s"),
            });
        }
        let sampled = r.imu && imu_steps.iter().any(|&e| k % e == 0);
        let motion = sampled.then(|| StepMotion::new(&eta, &nu, &nu_dot, g));
        for (i, imu) in imus.iter_mut().enumerate() {
            if let Some(m) = motion.as_ref().filter(|_| k % imu_steps[i] == 0) {
                let period = imu_steps[i] as f64 * dt;
                let s = imu.sample_at(m, earth.as_ref(), period, &mut imu_rng);
                let stamp_ns = match timing[i].as_mut() {
                    None => t_ns,
                    Some(tm) => match tm.next(t, &mut timing_rng) {
                        // Within the record: the label's validity covers every stamp.
                        Some(offset) => t_ns
                            .saturating_add_signed((offset * 1e9).round() as i64)
                            .clamp(case.epoch_ns, end_ns),
                        None => continue,
                    },
                };
                out!(
                    t_ns,
                    Emitted::Imu(
                        i,
                        Imu {
                            timestamp: Time::from_nanos(stamp_ns),
                            frame_id: imu.spec.id.clone(),
                            angular_velocity: s
                                .angular_velocity
                                .as_slice()
                                .try_into()
                                .map(Vector3::from_arr)
                                .expect("3"),
                            linear_acceleration: s
                                .specific_force
                                .as_slice()
                                .try_into()
                                .map(Vector3::from_arr)
                                .expect("3"),
                        }
                    )
                );
            }
        }
        let ts = Time::from_nanos(t_ns);
        if motion_every.is_some_and(|e| k % e == 0) {
            out!(
                t_ns,
                Emitted::Motion(VesselMotion {
                    timestamp: ts,
                    eta,
                    nu,
                    nu_dot
                })
            );
        }
        if acc_every.is_some_and(|e| k % e == 0) {
            let a = co_acceleration(&nu, &nu_dot);
            out!(
                t_ns,
                Emitted::CoAcceleration(BodyAcceleration {
                    timestamp: ts,
                    frame_id: "body".into(),
                    linear: Vector3::new(a.x, a.y, a.z),
                    angular: Vector3::new(nu_dot[3], nu_dot[4], nu_dot[5]),
                    angular_velocity: Some(Vector3::new(nu[3], nu[4], nu[5])),
                    method: "truth".into(),
                })
            );
        }
        if wave_every.is_some_and(|e| k % e == 0) {
            out!(
                t_ns,
                Emitted::WaveElevation(WaveElevation {
                    timestamp: ts,
                    elevation: sea.elevation(t, eta[0], eta[1]),
                    north: Some(eta[0]),
                    east: Some(eta[1]),
                })
            );
        }
        if pose_every.is_some_and(|e| k % e == 0) {
            out!(t_ns, Emitted::Pose(pose_message(t_ns, "ned", &eta)));
        }
        if let (Some(o), Some(e)) = (&last_dp, dp_every) {
            if k % e == 0 {
                out!(
                    t_ns,
                    Emitted::Guidance(DpGuidance {
                        timestamp: ts,
                        eta_d: o.eta_d,
                        eta_d_dot: o.eta_d_dot,
                        eta_d_ddot: o.eta_d_ddot
                    })
                );
                out!(
                    t_ns,
                    Emitted::Observer(DpObserver {
                        timestamp: ts,
                        eta_hat: o.eta_hat,
                        nu_hat: o.nu_hat,
                        bias_hat: o.bias_hat
                    })
                );
                out!(
                    t_ns,
                    Emitted::Thrust(DpThrust {
                        timestamp: ts,
                        tau_commanded: o.tau_commanded,
                        tau_actual: o.tau,
                        thrust_commanded: o.thrust_commanded.clone(),
                        thrust_actual: o.thrust_actual.clone(),
                    })
                );
            }
        }
        if k < steps {
            rk4.complete(&model.hull, &mut loads, &tau, t, dt, &mut y);
        }
    }
    Ok(Ok(CaseSummary {
        id: case.id.clone(),
        seed: case.seed,
        hs,
        tp,
        direction_deg: label.direction_deg,
        sector: label.sector,
        kind,
        steps,
        coverage,
        max_position_error_m: max_pos,
        max_heading_error_deg: max_psi,
        warnings,
        vessel: perturbed.as_ref().map(|m| VesselSummary {
            interpolation: case.interpolation,
            natural_periods_s: m.natural_periods(),
            roll_damping_linear: m.roll.linear,
            roll_damping_quadratic: m.roll.quadratic,
        }),
        samples_lost: timing
            .iter()
            .any(Option::is_some)
            .then(|| timing.iter().flatten().map(|t| t.lost).sum()),
    }))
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

/// The arrival of one IMU's samples: timestamp jitter, dropped samples and short gaps (a
/// Poisson process of gaps; each gap, the time between the samples either side of it, uniform
/// between two sample periods and the longest).
#[derive(Debug, Clone)]
struct SampleTiming {
    errors: super::imu::SensorErrors,
    period: f64,
    /// The current gap ends at this time [s].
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

    /// The timestamp error [s] of the sample taken at `t`, or None when it is lost. Draws the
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
