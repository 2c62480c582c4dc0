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

mod config;
mod run;
mod sea;

pub use config::*;
pub use run::run_case;
pub use sea::build_sea;

/// Why a vessel cannot be simulated: its fluid memory cannot be identified from its A(ω) and
/// B(ω), or its hull's matrices are unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PrepareError {
    /// The identification of K(s) from the frequency-domain data failed.
    #[error(transparent)]
    Fit(#[from] crate::simulate::memory::FitError),
    /// The hull's mass, damping or stiffness cannot be used (singular, not finite).
    #[error(transparent)]
    Hull(#[from] HullError),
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
    pub fn prepare(vessel: Vessel) -> Result<Self, PrepareError> {
        let roll = vessel.calibrate_roll_damping();
        let fit = fit_radiation(
            &vessel.omega,
            &vessel.added_mass,
            &vessel.damping,
            &FitOptions::default(),
        )?;
        let mut d = vessel.bv;
        d[(3, 3)] += roll.linear;
        let hull = Hull::new(
            vessel.mrb + fit.a_inf,
            d,
            vessel.c,
            FluidMemory::new(fit.models.clone()),
            roll.quadratic,
        )?;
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
    /// What the run warns of (a coplanar rig, sea energy outside the vessel data).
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

/// A [`CaseError::Field`] of case `id`.
fn field_error(id: &str, field: &str, problem: impl Into<String>) -> CaseError {
    CaseError::Field {
        id: id.into(),
        field: field.into(),
        problem: problem.into(),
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
