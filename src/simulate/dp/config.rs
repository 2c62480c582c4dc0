//! Configuration of the DP system (the module documentation of `dp` gives the sources).

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use rand::Rng;
use rand_distr::StandardNormal;
use std::f64::consts::TAU;

use super::{all_positive, finite, mat, positive, rows, wrap_angle, DpError, ThrusterLayout};

/// Guidance parameters (eq. 56–62). Defaults: those of [`DpConfig::csad`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuidanceConfig {
    /// Path speed u_d along a straight line [m/s]; default 0.05.
    pub path_speed: f64,
    /// Acceleration with which the path speed ramps up and down [m/s²]; default 0.005.
    pub path_accel: f64,
    /// Heading rate r_d while turning [rad/s]; default 2°/s.
    pub heading_rate: f64,
    /// Angular acceleration with which the heading rate ramps up and down [rad/s²]; default
    /// 0.5°/s².
    pub heading_accel: f64,
    /// λ of eq. 57–58 (0 < λ ≪ 1); the path variables run over [0, 1 + λ]; default 0.01.
    pub lambda: f64,
    /// ε of eq. 61–62, keeps ṡ finite for a zero-length leg; default 1e-9.
    pub epsilon: f64,
}

/// Gains of the LgV backstepping controller (eq. 69, 72, 88), diagonal matrices. Defaults:
/// those of [`DpConfig::csad`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerGains {
    /// diag(K₁) [1/s]; default 0.5 each (K̃₁ = K₁ + κ₁ = 0.6).
    pub k1: [f64; 3],
    /// diag(K₂) [kg/s, kg/s, kg·m²/s]; default ω₂ M_ii − D_ii with ω₂ = 1 rad/s, at least
    /// 1/(2κ₁) (eq. 89).
    pub k2: [f64; 3],
    /// κ₁ [1/s] (Young's inequality term, eq. 71–72); default 0.1.
    pub kappa1: f64,
}

/// Tuning of the passive observer (eq. 94–99, Fossen 2011 eq. 11.134 ff.), per DOF. Defaults:
/// those of [`DpConfig::csad`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverTuning {
    /// ω₀, dominating wave frequency of the wave filter [rad/s] (eq. 16–17); default 4.5
    /// (a simulated case retunes it to its sea, 2π/T_p, [`ObserverTuning::with_peak_period`]).
    pub omega0: [f64; 3],
    /// λ, relative damping of the wave filter (eq. 16–17); default 0.1.
    pub lambda: [f64; 3],
    /// ζ_n, notch damping (ζ_n > λ); default 2.0.
    pub zeta: [f64; 3],
    /// ω_c, filter cut-off frequency [rad/s], ω_c > ω₀; default 1.1 ω₀.
    pub omega_c: [f64; 3],
    /// T_b, bias time constants \[s\] (eq. 15); default 1000.
    pub t_b: [f64; 3],
    /// diag(K₃) [N/m, N/m, N·m/rad per s] (eq. 97), with 1/T_b ≪ K₃/K₄ ≪ ω₀; default
    /// ω_b (ω_c D_ii + K₄) with ω_b = 0.1 rad/s.
    pub k3: [f64; 3],
    /// diag(K₄) [N/m, N/m, N·m/rad] (eq. 98); default ω_v ω_c M_ii with ω_v = 1 rad/s.
    pub k4: [f64; 3],
}

/// Observer gains of eq. 95–98 (diagonal blocks).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObserverGains {
    /// [k₁, …, k₆] of K₁ = [diag(k₁, k₂, k₃); diag(k₄, k₅, k₆)] (eq. 95): k₁…₃
    /// dimensionless, k₄…₆ [rad/s].
    pub k1: [f64; 6],
    /// diag(K₂) [1/s] (eq. 96), = ω_c.
    pub k2: [f64; 3],
    /// diag(K₃) [N/m, N/m, N·m/rad per s] (eq. 97), as tuned.
    pub k3: [f64; 3],
    /// diag(K₄) [N/m, N/m, N·m/rad] (eq. 98), as tuned.
    pub k4: [f64; 3],
}

impl ObserverTuning {
    /// Gains by the tuning rules of Fossen 2011 (eq. 11.134 ff.; thesis eq. 99 with 99a
    /// corrected): k_i = −2(ζ_i − λ_i) ω_ci/ω_0i, k_{3+i} = 2 ω_0i (ζ_i − λ_i), k_{6+i} = ω_ci;
    /// K₃ and K₄ as given.
    pub fn gains(&self) -> ObserverGains {
        let mut k1 = [0.0; 6];
        for i in 0..3 {
            let dz = self.zeta[i] - self.lambda[i];
            k1[i] = -2.0 * dz * self.omega_c[i] / self.omega0[i];
            k1[i + 3] = 2.0 * self.omega0[i] * dz;
        }
        ObserverGains {
            k1,
            k2: self.omega_c,
            k3: self.k3,
            k4: self.k4,
        }
    }

    /// Retunes the wave filter to the peak period T_p \[s\] of the sea: ω₀ = 2π/T_p, keeping
    /// the ratio ω_c/ω₀ of each DOF (K₃ and K₄ are kept).
    pub fn with_peak_period(mut self, tp: f64) -> Self {
        let w0 = TAU / tp;
        for i in 0..3 {
            let ratio = self.omega_c[i] / self.omega0[i];
            self.omega0[i] = w0;
            self.omega_c[i] = ratio * w0;
        }
        self
    }

    /// Checks the tuning rules: ζ > λ > 0, ω_c > ω₀ > 0, T_b > 0, K₃, K₄ > 0 and
    /// 1/T_b < K₃/K₄ < ω₀ (Fossen asks for ≪ on both sides).
    pub fn validate(&self) -> Result<(), DpError> {
        all_positive("observer omega0", &self.omega0)?;
        all_positive("observer lambda", &self.lambda)?;
        all_positive("observer t_b", &self.t_b)?;
        all_positive("observer k4", &self.k4)?;
        all_positive("observer k3", &self.k3)?;
        for i in 0..3 {
            positive("observer zeta - lambda", self.zeta[i] - self.lambda[i])?;
            positive("observer omega_c - omega0", self.omega_c[i] - self.omega0[i])?;
            let ratio = self.k3[i] / self.k4[i];
            positive("observer omega0 - k3/k4", self.omega0[i] - ratio)?;
            positive("observer k3/k4 - 1/t_b", ratio - 1.0 / self.t_b[i])?;
        }
        Ok(())
    }
}

/// Saturation and rate limit of the commanded generalised force (eq. 102). Defaults: those
/// of [`DpConfig::csad`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceLimits {
    /// |τ_i| ≤ tau_max_i [N, N, N·m]; default (3, 3, 3).
    pub tau_max: [f64; 3],
    /// |τ̇_i| ≤ tau_dot_max_i [N/s, N/s, N·m/s]; default (2.88, 1.60, 1.36).
    pub tau_dot_max: [f64; 3],
}

/// Which generalised force the observer is fed with (its τ in eq. 94d).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObserverThrust {
    /// The saturated, rate-limited command as the allocation can realise it, T(α) f_cmd
    /// (equal to τ_sat unless a thruster is clipped). The thesis' choice.
    Commanded,
    /// The force the thrusters produce after their dynamics (thrust feedback).
    Produced,
}

/// Sample rate of the Qualisys-like position reference \[Hz\].
pub const QUALISYS_RATE_HZ: f64 = 50.0;
/// Standard deviation of its north and east noise \[m\].
pub const QUALISYS_SIGMA_POSITION_M: f64 = 1e-3;
/// Standard deviation of its heading noise \[deg\] (as case files give it; the sensor
/// holds it in \[rad\]).
pub const QUALISYS_SIGMA_HEADING_DEG: f64 = 0.1;

/// Position reference (Qualisys-like motion capture): rate and white noise, in the DP's units
/// (SI, angles in \[rad\]). A simulated case measures at `rate_hz` with these σ, its own
/// `dp.measurement_noise` [m, deg] converted ([`crate::simulate::case::DpCase::position_sensor`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionSensor {
    /// Sample rate \[Hz\]; default [`QUALISYS_RATE_HZ`], 50.
    pub rate_hz: f64,
    /// Standard deviation of the north and east noise \[m\]; default
    /// [`QUALISYS_SIGMA_POSITION_M`], 1 mm.
    pub sigma_position: f64,
    /// Standard deviation of the heading noise \[rad\]; default
    /// [`QUALISYS_SIGMA_HEADING_DEG`], 0.1°, in radians.
    pub sigma_heading: f64,
}

impl PositionSensor {
    /// 50 Hz, σ = 1 mm in position and 0.1° in heading (the `QUALISYS_*` constants).
    pub fn qualisys() -> Self {
        PositionSensor {
            rate_hz: QUALISYS_RATE_HZ,
            sigma_position: QUALISYS_SIGMA_POSITION_M,
            sigma_heading: QUALISYS_SIGMA_HEADING_DEG.to_radians(),
        }
    }

    /// One noisy measurement y = [N, E, ψ] of the pose `eta` (heading wrapped).
    pub fn sample<R: Rng + ?Sized>(&self, eta: [f64; 3], rng: &mut R) -> [f64; 3] {
        let mut g = || rng.sample::<f64, _>(StandardNormal);
        [
            eta[0] + self.sigma_position * g(),
            eta[1] + self.sigma_position * g(),
            wrap_angle(eta[2] + self.sigma_heading * g()),
        ]
    }
}

/// Everything a [`DpSystem`](super::DpSystem) needs. Defaults: [`DpConfig::csad`], the tuning the module
/// documentation tabulates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DpConfig {
    /// M of the control design model (eq. 14), surge/sway/yaw, rows [kg, kg, kg·m²]; no
    /// default (the caller's model).
    pub mass: [[f64; 3]; 3],
    /// D of the control design model (eq. 14), rows [kg/s, kg/s, kg·m²/s]; no default.
    pub damping: [[f64; 3]; 3],
    /// Thruster layout for the allocation.
    pub thrusters: ThrusterLayout,
    /// Guidance speeds.
    pub guidance: GuidanceConfig,
    /// Controller gains.
    pub controller: ControllerGains,
    /// Observer tuning; the gains follow from [`ObserverTuning::gains`].
    pub observer: ObserverTuning,
    /// Saturation and rate limit of τ (eq. 102).
    pub limits: ForceLimits,
    /// Time constant T of the first-order thruster dynamics ḟ = (f_cmd − f)/T \[s\]; default
    /// 0.2.
    pub thruster_time_constant: f64,
    /// The τ that feeds the observer; default [`ObserverThrust::Commanded`].
    pub observer_thrust: ObserverThrust,
    /// Largest integration step of the observer and guidance \[s\]; a longer `dt` is split;
    /// default 0.01.
    pub observer_max_step: f64,
    /// The position reference the observer expects (rate and noise); default
    /// [`PositionSensor::qualisys`]. The simulator measures at its rate; the DP system itself
    /// accepts measurements whenever they come.
    pub sensor: PositionSensor,
}

/// Position-loop pole K̃₁ = K₁ + κ₁ I of the default tuning [rad/s].
const K1_TILDE: f64 = 0.6;
/// κ₁ of the default tuning [1/s].
const KAPPA1: f64 = 0.1;
/// Velocity-loop pole (D + K₂)/M of the default tuning [rad/s].
const OMEGA_2: f64 = 1.0;
/// Wave filter ω₀ of the default tuning [rad/s].
const OMEGA_0: f64 = 4.5;
/// Low-frequency velocity loop of the observer, K₄/(ω_c M), of the default tuning [rad/s].
const OMEGA_V: f64 = 1.0;
/// Bias pole K₃/(ω_c D + K₄) of the default tuning [rad/s].
pub(super) const OMEGA_B: f64 = 0.1;

impl DpConfig {
    /// The default CSAD tuning (see the table in the module documentation) for the design
    /// model `m3` (M_RB + added mass in surge/sway/yaw, rows and columns 0, 1, 5 of the 6-DOF
    /// matrices) and `d3` (linear damping), and the thruster layout (usually
    /// [`ThrusterLayout::csad`]).
    ///
    /// K₂ = ω₂ M_ii − D_ii (at least 2/(4κ₁), so that eq. 89 holds), K₄ = ω_v ω_c M_ii and
    /// K₃ = ω_b (ω_c D_ii + K₄) are derived from `m3` and `d3`, so the loop speeds stay put
    /// when the model changes. The tests use A(9.36 rad/s) as A∞; the tuning also holds a plant
    /// with the low-frequency added mass A(0.21 rad/s), 73 % heavier in sway.
    pub fn csad(m3: Matrix3<f64>, d3: Matrix3<f64>, thrusters: ThrusterLayout) -> Self {
        let omega_c = 1.1 * OMEGA_0;
        let k2 = [0, 1, 2].map(|i| (OMEGA_2 * m3[(i, i)] - d3[(i, i)]).max(0.5 / KAPPA1));
        let k4 = [0, 1, 2].map(|i| OMEGA_V * omega_c * m3[(i, i)]);
        let k3 = [0, 1, 2].map(|i| OMEGA_B * (omega_c * d3[(i, i)] + k4[i]));
        DpConfig {
            mass: rows(&m3),
            damping: rows(&d3),
            thrusters,
            guidance: GuidanceConfig {
                path_speed: 0.05,
                path_accel: 0.005,
                heading_rate: 2.0_f64.to_radians(),
                heading_accel: 0.5_f64.to_radians(),
                lambda: 0.01,
                epsilon: 1e-9,
            },
            controller: ControllerGains {
                k1: [K1_TILDE - KAPPA1; 3],
                k2,
                kappa1: KAPPA1,
            },
            observer: ObserverTuning {
                omega0: [OMEGA_0; 3],
                lambda: [0.1; 3],
                zeta: [2.0; 3],
                omega_c: [omega_c; 3],
                t_b: [1000.0; 3],
                k3,
                k4,
            },
            limits: ForceLimits {
                tau_max: [3.0, 3.0, 3.0],
                tau_dot_max: [2.88, 1.60, 1.36],
            },
            thruster_time_constant: 0.2,
            observer_thrust: ObserverThrust::Commanded,
            observer_max_step: 0.01,
            sensor: PositionSensor::qualisys(),
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), DpError> {
        let flat = |m: &[[f64; 3]; 3]| m.iter().flatten().copied().collect::<Vec<f64>>();
        finite("mass", &flat(&self.mass))?;
        finite("damping", &flat(&self.damping))?;
        if mat(&self.mass).try_inverse().is_none() {
            return Err(DpError::Singular("mass"));
        }
        self.thrusters.validate()?;
        let g = &self.guidance;
        positive("guidance path_speed", g.path_speed)?;
        positive("guidance path_accel", g.path_accel)?;
        positive("guidance heading_rate", g.heading_rate)?;
        positive("guidance heading_accel", g.heading_accel)?;
        positive("guidance lambda", g.lambda)?;
        positive("guidance epsilon", g.epsilon)?;
        let c = &self.controller;
        all_positive("controller k1", &c.k1)?;
        all_positive("controller k2", &c.k2)?;
        positive("controller kappa1", c.kappa1)?;
        self.observer.validate()?;
        all_positive("tau_max", &self.limits.tau_max)?;
        all_positive("tau_dot_max", &self.limits.tau_dot_max)?;
        positive("thruster_time_constant", self.thruster_time_constant)?;
        positive("observer_max_step", self.observer_max_step)?;
        positive("sensor rate_hz", self.sensor.rate_hz)?;
        Ok(())
    }
}
