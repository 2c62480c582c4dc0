//! Dynamic positioning of CSAD in surge, sway and yaw (thesis section 5, eq. 55–102).
//!
//! One [`DpSystem`] holds the whole loop of figure 10 of the thesis:
//!
//! * **guidance** (eq. 55–63): hold a pose, or move along a straight line from (p₀, ψ₀) to
//!   (p_t, ψ_t) with separate path variables for position (s₁) and heading (s₂), a path speed
//!   u_d and a heading rate r_d, each ramped up and down with an acceleration limit;
//! * **LgV backstepping controller** (eq. 64–93) on the estimates of the observer;
//! * **saturation and rate limit** of the commanded generalised force (eq. 102);
//! * **fixed-azimuth thrust allocation** by the pseudo-inverse (eq. 100–101), per-thruster
//!   clipping and first-order thruster dynamics;
//! * **nonlinear passive observer** with wave filter (eq. 94–99, Fossen 2011 section 11.3),
//!   fed by position measurements y = [N, E, ψ] (Qualisys-like, 50 Hz, noisy) and the thrust.
//!
//! Frames and units: η = [N, E, ψ] in NED {n}, ν = [u, v, r] and τ in {b} (x to the bow,
//! y to starboard); the bias b is a force in {n} and enters the body as Rᵀ(ψ) b. SI units at
//! model scale (1:90); angles in rad; ψ errors are always wrapped into [−π, π).
//!
//! # Default tuning ([`DpConfig::csad`])
//!
//! The design model M, D (eq. 14) is whatever the caller passes; K₂, K₃ and K₄ are derived from
//! it so that the loop speeds below hold for any model. The figures are for M = M_RB +
//! A(9.36 rad/s) ≈ diag(129.0, 139.1, 70.2) and D = B_v + B(0.21 rad/s) ≈ diag(16.4, 128.8,
//! 50.5) (surge, sway, yaw: the 3-DOF blocks of `vessels/csad.json`).
//!
//! | block | parameter | value | why |
//! |---|---|---|---|
//! | controller | K̃₁ = K₁ + κ₁I | 0.6 rad/s each DOF (K₁ = 0.5, κ₁ = 0.1) | position-loop pole (eq. 92) |
//! | controller | K₂ | ω₂ M_ii − D_ii, ω₂ = 1.0 rad/s: ≈ (112.6, 10.4, 19.7) | velocity-loop pole (D + K₂)/M = ω₂ (eq. 93); at least 2·1/(4κ₁) so that eq. 89 holds |
//! | controller | stiffness (K₂ + D)K̃₁, damping K₂ + M K̃₁ | ≈ (77, 83, 42), (190, 94, 62) | 1 cm of error costs ≈ 0.8 N of the 3 N budget |
//! | observer | ω₀ | 4.5 rad/s (T_p = 1.40 s) | highest sea state of Table 3; retune with [`ObserverTuning::with_peak_period`] |
//! | observer | λ, ζ_n | 0.1, 2.0 | notch depth λ/ζ_n = 0.05, wide enough for 4–5 rad/s |
//! | observer | ω_c | 1.1 ω₀ = 4.95 rad/s | ω₀ < ω_c (eq. 99c) |
//! | observer | K₁, K₂ (eq. 95–96) | k₁…₃ = −4.18, k₄…₆ = 17.1, K₂ = 4.95 | Fossen 2011 eq. 11.134 ff. |
//! | observer | K₄ | ω_v ω_c M_ii, ω_v = 1 rad/s: ≈ (639, 689, 347) | low-frequency velocity loop K₄/(ω_c M) = ω_v, faster than the controller |
//! | observer | K₃ | ω_b (ω_c D_ii + K₄), ω_b = 0.1 rad/s: ≈ (72, 133, 60) | bias pole ≈ ω_b (9 s); K₃/K₄ = 0.11–0.19 ≪ ω₀ |
//! | observer | T_b | 1000 s | 1/T_b ≪ K₃/K₄; steady bias error ≈ (D K₂ + K₄)/(K₃ T_b) ≈ 1 % |
//! | limits | τ_max, τ̇_max | (3 N, 3 N, 3 N·m), (2.88 N/s, 1.60 N/s, 1.36 N·m/s) | eq. 102 |
//! | thrusters | time constant | 0.2 s | ≈ 1.9 s at full scale (×√90), a usual thruster spin-up time |
//! | guidance | u_d, a_d | 0.05 m/s, 0.005 m/s² | ≈ 0.9 kn full scale; 0.65 N to accelerate |
//! | guidance | r_d, ṙ_d | 2°/s, 0.5°/s² | 0.6 N·m to accelerate in yaw |
//! | observer | integration | Heun (RK2), substeps ≤ 0.01 s | fastest observer pole 16.3 rad/s: h·λ = 0.16 |
//!
//! Resulting observer error poles (linearised at ψ = 0): bias 0.11 rad/s; velocity pair
//! 0.44 ± 0.94i (surge), 0.79 ± 1.08i (sway), 0.70 ± 1.06i (yaw) rad/s; wave filter 5.8 and
//! 16.3 rad/s. The closed loop stays at rest at the set-point: the bias estimate integrates the
//! mean load.
//!
//! The tuning trades wave filtering against stiffness to slowly varying loads. Per cm of
//! wave-frequency motion in the measurement the command carries 0.10 N (surge), 0.075 N
//! (sway) at 4.5 rad/s, but 0.27 N and 0.20 N at 6 rad/s, off the notch: tune ω₀ to the sea
//! (2π/T_p) where it is known. The peak compliance to a slowly varying force is 3.5 cm/N
//! (surge), 1.8 cm/N (sway) and 2.4°/(N·m) (yaw), near 0.25 rad/s. A faster observer
//! (larger K₄) lowers the compliance and lets more of the waves through; a smaller one the
//! reverse.
//!
//! # Notes on the thesis equations
//!
//! * Eq. 14 and 19d write R(ψ) b, eq. 84, 88 and 94d Rᵀ(ψ) b; with b in {n} the force in {b}
//!   is Rᵀ(ψ) b, which is used throughout.
//! * Eq. 78 drops the minus sign of eq. 74: α₁ = −K̃₁ z₁ + Rᵀ η_d^s v_s.
//! * Eq. 99a reads ω_ci/ω_ci; Fossen 2011 (eq. 11.134 ff.) has k_i = −2(ζ_ni − λ_i) ω_ci/ω_oi.
//! * The φ(α) of eq. 101 (L cos β sin α with β = tan(L_x/L_y)) is not the yaw moment of a
//!   thruster; from moment = x F_y − y F_x the third row is l_x sin α − l_y cos α.
//! * Eq. 58 interpolates ψ without wrapping; the heading leg here turns the short way.
//! * The τ_max box of eq. 102 is larger than the six 1.5 N thrusters give through T†: the most
//!   loaded thruster takes 0.25 N per N of surge, 0.35 N per N of sway and 0.43 N per N·m of
//!   yaw, so τ = (3, 3, 3) asks 2.9 N of one thruster. Thrusts are clipped, and T(α) f then
//!   falls short of τ_sat; the observer is fed T(α) f_cmd so that it sees the force really
//!   commanded.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

// Headings and heading errors wrapped into [−π, π) (the recorded η_d and η̂ carry −π, not π).
use super::kinematics::wrap_angle;

/// R(ψ), the rotation from {b} to {n} in the horizontal plane (eq. 13).
fn rot(psi: f64) -> Matrix3<f64> {
    let (s, c) = psi.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// S of eq. 66.
fn skew_z() -> Matrix3<f64> {
    Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn mat(a: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| a[i][j])
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)]))
}

/// Why a DP configuration cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DpError {
    /// A field that must be finite and positive is not.
    #[error("{field} must be a finite positive number, got {value}")]
    NotPositive {
        /// The field, in the configuration's words (`observer k3`).
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A field that must be finite is not.
    #[error("{field} must be finite, got {value}")]
    NotFinite {
        /// The field, in the configuration's words.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The thruster layout is inconsistent (lengths, too few thrusters).
    #[error("thruster layout: {0}")]
    Thrusters(String),
    /// A matrix that must be inverted is singular: the mass, or T(α)T(α)ᵀ.
    #[error("{0} is singular")]
    Singular(&'static str),
}

fn positive(field: &'static str, value: f64) -> Result<(), DpError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(DpError::NotPositive { field, value })
    }
}

fn all_positive(field: &'static str, values: &[f64]) -> Result<(), DpError> {
    values.iter().try_for_each(|&v| positive(field, v))
}

fn finite(field: &'static str, values: &[f64]) -> Result<(), DpError> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(DpError::NotFinite { field, value }),
        None => Ok(()),
    }
}

mod allocation;
mod config;
mod guidance;
mod observer;
#[cfg(test)]
mod tests;

pub use allocation::{ThrustAllocation, ThrusterLayout};
pub use config::{
    ControllerGains, DpConfig, ForceLimits, GuidanceConfig, ObserverGains, ObserverThrust, ObserverTuning,
    PositionSensor, QUALISYS_RATE_HZ, QUALISYS_SIGMA_HEADING_DEG, QUALISYS_SIGMA_POSITION_M,
};
use guidance::Guidance;
pub use guidance::Target;
use observer::{Observer, ObserverState};

// ---------------------------------------------------------------------------------------------
// The DP system
// ---------------------------------------------------------------------------------------------

/// What one step of the DP system gives. τ values are in {b}; guidance and estimates of
/// pose and bias in {n}; ν̂ in {b}.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DpOutput {
    /// Force the thrusters produce over [t, t + dt] (the mean of their first-order response
    /// over the step, T(α) f), to be applied to the vessel [N, N, N·m].
    pub tau: [f64; 3],
    /// τ_sat: the control law after saturation and rate limit (eq. 102), input of the
    /// allocation.
    pub tau_commanded: [f64; 3],
    /// The control law τ of eq. 91 before saturation.
    pub tau_control: [f64; 3],
    /// Thrust commanded to each thruster, T† τ_sat clipped to ±thrust_max \[N\].
    pub thrust_commanded: Vec<f64>,
    /// Thrust each thruster produces over the step (mean, see `tau`) \[N\].
    pub thrust_actual: Vec<f64>,
    /// η_d [m, m, rad] (heading wrapped into [−π, π)).
    pub eta_d: [f64; 3],
    /// η̇_d = η_d^s ṡ [m/s, m/s, rad/s].
    pub eta_d_dot: [f64; 3],
    /// η̈_d [m/s², m/s², rad/s²].
    pub eta_d_ddot: [f64; 3],
    /// η̂ [m, m, rad] (heading wrapped into [−π, π)).
    pub eta_hat: [f64; 3],
    /// ν̂ [m/s, m/s, rad/s].
    pub nu_hat: [f64; 3],
    /// b̂ in {n} [N, N, N·m].
    pub bias_hat: [f64; 3],
    /// Estimated wave-frequency motion C_w x̂_w (eq. 94e) [m, m, rad].
    pub wave_motion_hat: [f64; 3],
}

/// Guidance, controller, observer, allocation and thrusters of one vessel.
#[derive(Debug, Clone)]
pub struct DpSystem {
    config: DpConfig,
    m: Matrix3<f64>,
    d: Matrix3<f64>,
    k1_tilde: Matrix3<f64>,
    k2: Matrix3<f64>,
    observer: Observer,
    allocation: ThrustAllocation,
    guidance: Guidance,
    state: ObserverState,
    /// Last measurement, held between samples.
    y: Vector3<f64>,
    /// Last τ_sat, for the rate limit.
    tau_sat: Vector3<f64>,
    /// Thrust of each thruster now \[N\].
    thrust: Vec<f64>,
}

impl DpSystem {
    /// A DP system at rest, holding `eta0` (observer initialised there with ν̂ = 0, b̂ = 0,
    /// thrusters idle).
    pub fn new(config: DpConfig, eta0: [f64; 3]) -> Result<Self, DpError> {
        config.validate()?;
        finite("eta0", &eta0)?;
        let m = mat(&config.mass);
        let d = mat(&config.damping);
        let c = &config.controller;
        let k1_tilde = Matrix3::from_diagonal(&v3(c.k1).add_scalar(c.kappa1));
        let k2 = Matrix3::from_diagonal(&v3(c.k2));
        let observer = Observer::new(&config.observer, &m, &d)?;
        let allocation = ThrustAllocation::new(&config.thrusters)?;
        let eta0 = [eta0[0], eta0[1], wrap_angle(eta0[2])];
        let guidance = Guidance::hold(eta0, &config.guidance);
        let n = allocation.len();
        Ok(DpSystem {
            m,
            d,
            k1_tilde,
            k2,
            observer,
            allocation,
            guidance,
            state: ObserverState {
                xi: Vector3::zeros(),
                xw: Vector3::zeros(),
                eta: v3(eta0),
                nu: Vector3::zeros(),
                b: Vector3::zeros(),
            },
            y: v3(eta0),
            tau_sat: Vector3::zeros(),
            thrust: vec![0.0; n],
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DpConfig {
        &self.config
    }

    /// The allocation (T(α) and T†).
    pub fn allocation(&self) -> &ThrustAllocation {
        &self.allocation
    }

    /// The present desired pose η_d.
    pub fn desired_pose(&self) -> [f64; 3] {
        self.guidance.pose()
    }

    /// Sets a new target; the guidance clock starts at the next [`DpSystem::step`].
    pub fn set_target(&mut self, target: Target) {
        let g = &self.config.guidance;
        self.guidance = match target {
            Target::Hold { eta } => Guidance::hold(eta, g),
            Target::Line { from, to } => Guidance::line(from, to, g),
            Target::MoveTo { to } => Guidance::line(self.guidance.pose(), to, g),
        };
    }

    /// LgV backstepping control law (eq. 64–91) with ω = 0 (ṡ = v_s, eq. 77).
    fn control(&self, refs: &[[f64; 3]; 3]) -> Vector3<f64> {
        let x = &self.state;
        let r_mat = rot(x.eta.z);
        let rt = r_mat.transpose();
        let s = skew_z();
        let mut e = x.eta - v3(refs[0]);
        e.z = wrap_angle(e.z);
        let eta_d_dot = v3(refs[1]);
        let eta_d_ddot = v3(refs[2]);
        let r = x.nu.z;
        // eq. 64: z₁ = Rᵀ(η − η_d).
        let z1 = rt * e;
        // eq. 74/78 (sign as in 74): α₁ = −K̃₁ z₁ + Rᵀ η_d^s v_s.
        let ff = rt * eta_d_dot;
        let alpha1 = -self.k1_tilde * z1 + ff;
        // eq. 64: z₂ = ν − α₁.
        let z2 = x.nu - alpha1;
        // eq. 82–83: α̇₁ = σ₁ + α₁^s ṡ
        //   = r K̃₁ S z₁ − K̃₁ ν + K̃₁ Rᵀ η_d^s ṡ − r S Rᵀ η_d^s v_s + Rᵀ η̈_d.
        let alpha1_dot = self.k1_tilde * (r * (s * z1) - x.nu + ff) - r * (s * ff) + rt * eta_d_ddot;
        // eq. 91: τ = −K₂ z₂ + D α₁ − Rᵀ b̂ + M (σ₁ + α₁^s ṡ).
        -self.k2 * z2 + self.d * alpha1 - rt * x.b + self.m * alpha1_dot
    }

    /// Saturation, then rate limit against the previous τ_sat (eq. 102).
    fn limit(&self, tau: &Vector3<f64>, dt: f64) -> Vector3<f64> {
        let l = &self.config.limits;
        Vector3::from_fn(|i, _| {
            let sat = tau[i].clamp(-l.tau_max[i], l.tau_max[i]);
            let step = l.tau_dot_max[i] * dt.max(0.0);
            self.tau_sat[i] + (sat - self.tau_sat[i]).clamp(-step, step)
        })
    }

    /// One step at time t: uses the measurement y(t) when given (else the last one), runs
    /// guidance, controller, limits, allocation and thrusters, and returns the force to apply
    /// over [t, t + dt]. The observer and the guidance are then propagated to t + dt with
    /// Heun's method in substeps of at most `observer_max_step`, the measurement and thrust
    /// held constant. The estimates and references in the output are those at t, from which
    /// τ was computed. A `dt` ≤ 0 computes the output without advancing any state; a
    /// measurement with a non-finite entry is ignored (the last one is held).
    pub fn step(&mut self, t: f64, dt: f64, measurement: Option<[f64; 3]>) -> DpOutput {
        if let Some(y) = measurement {
            if y.iter().all(|v| v.is_finite()) {
                self.y = Vector3::new(y[0], y[1], wrap_angle(y[2]));
            }
        }
        let dt = if dt.is_finite() { dt.max(0.0) } else { 0.0 };
        let refs = self.guidance.reference(t);
        let before = self.state;

        let tau_control = self.control(&refs);
        let tau_sat = self.limit(&tau_control, dt);
        self.tau_sat = tau_sat;
        let thrust_commanded = self.allocation.allocate(arr(&tau_sat));

        // First-order thrusters, exact over the step: f(t+h) = f_c + (f − f_c) e^{−h/T};
        // the mean over [t, t+dt] is f_c + (f − f_c)(T/dt)(1 − e^{−dt/T}).
        let tc = self.config.thruster_time_constant;
        let (decay, mean_w) = if dt > 0.0 {
            let e = (-dt / tc).exp();
            (e, tc / dt * (1.0 - e))
        } else {
            (1.0, 1.0)
        };
        let mut thrust_actual = Vec::with_capacity(self.thrust.len());
        for (f, &fc) in self.thrust.iter_mut().zip(&thrust_commanded) {
            thrust_actual.push(fc + (*f - fc) * mean_w);
            *f = fc + (*f - fc) * decay;
        }
        let tau = self.allocation.force(&thrust_actual);

        if dt > 0.0 {
            let tau_obs = match self.config.observer_thrust {
                ObserverThrust::Commanded => v3(self.allocation.force(&thrust_commanded)),
                ObserverThrust::Produced => v3(tau),
            };
            let n = (dt / self.config.observer_max_step).ceil().max(1.0) as usize;
            let h = dt / n as f64;
            for _ in 0..n {
                self.state = self.observer.heun(&self.state, &self.y, &tau_obs, h);
            }
            self.guidance.advance(t, dt, n);
        }

        DpOutput {
            tau,
            tau_commanded: arr(&tau_sat),
            tau_control: arr(&tau_control),
            thrust_commanded,
            thrust_actual,
            eta_d: refs[0],
            eta_d_dot: refs[1],
            eta_d_ddot: refs[2],
            eta_hat: arr(&before.eta),
            nu_hat: arr(&before.nu),
            bias_hat: arr(&before.b),
            wave_motion_hat: arr(&before.xw),
        }
    }
}
