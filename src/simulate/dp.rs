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
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Wraps an angle into [−π, π).
pub fn wrap_angle(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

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
    #[error("{field} must be a finite positive number, got {value}")]
    NotPositive { field: &'static str, value: f64 },
    #[error("{field} must be finite, got {value}")]
    NotFinite { field: &'static str, value: f64 },
    #[error("thruster layout: {0}")]
    Thrusters(String),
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

// ---------------------------------------------------------------------------------------------
// Thrusters and allocation (eq. 100–101)
// ---------------------------------------------------------------------------------------------

/// Fixed-azimuth thruster layout in {b}.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrusterLayout {
    /// (x, y) of each thruster in {b} \[m\].
    pub positions: Vec<[f64; 2]>,
    /// Fixed azimuth α of each thruster \[rad\], the direction of its thrust from the x axis
    /// towards y (starboard).
    pub azimuths: Vec<f64>,
    /// Thrust coefficient of each thruster, K_T = diag(k) in τ = T(α) K_T u (eq. 12).
    pub k: Vec<f64>,
    /// Largest thrust of one thruster, either direction \[N\].
    pub thrust_max: f64,
}

impl ThrusterLayout {
    /// CSAD: positions of Table 1 of the thesis (after Frederich 2016), azimuths of sections
    /// 4.3/5.4, thrust coefficients and limit of the vessel data (`vessels/csad.json`).
    pub fn csad() -> Self {
        ThrusterLayout {
            positions: vec![
                [1.0678, 0.0],
                [0.9344, 0.11],
                [0.9344, -0.11],
                [-1.1644, 0.0],
                [-0.9911, -0.1644],
                [-0.9911, 0.1644],
            ],
            azimuths: vec![PI, PI / 4.0, -PI / 4.0, 0.0, 5.0 * PI / 4.0, 3.0 * PI / 4.0],
            k: vec![0.3763, 0.3901, 0.3776, 0.5641, 0.4799, 0.5588],
            thrust_max: 1.5,
        }
    }

    /// Number of thrusters.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// True when there are no thrusters.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Column i of T(α) (eq. 101): the generalised force of 1 N of thrust of thruster i,
    /// [cos α, sin α, l_x sin α − l_y cos α]. The yaw entry is the moment x F_y − y F_x of the
    /// force F = (cos α, sin α) applied at (l_x, l_y).
    pub fn column(&self, i: usize) -> [f64; 3] {
        let [lx, ly] = self.positions[i];
        let (s, c) = self.azimuths[i].sin_cos();
        [c, s, lx * s - ly * c]
    }

    /// Checks lengths and values.
    pub fn validate(&self) -> Result<(), DpError> {
        let n = self.positions.len();
        if n < 3 {
            return Err(DpError::Thrusters(format!("need at least 3 thrusters, got {n}")));
        }
        if self.azimuths.len() != n || self.k.len() != n {
            return Err(DpError::Thrusters(format!(
                "{n} positions, {} azimuths and {} coefficients",
                self.azimuths.len(),
                self.k.len()
            )));
        }
        let flat: Vec<f64> = self.positions.iter().flatten().copied().collect();
        finite("thruster position", &flat)?;
        finite("thruster azimuth", &self.azimuths)?;
        all_positive("thruster coefficient k", &self.k)?;
        positive("thrust_max", self.thrust_max)
    }
}

/// Thrust allocation by the Moore–Penrose pseudo-inverse of T(α), computed once (eq. 100).
#[derive(Debug, Clone, PartialEq)]
pub struct ThrustAllocation {
    columns: Vec<Vector3<f64>>,
    /// Row i of T† = Tᵀ (T Tᵀ)⁻¹, stored as a column vector.
    pinv_rows: Vec<Vector3<f64>>,
    k: Vec<f64>,
    thrust_max: f64,
}

impl ThrustAllocation {
    /// Builds T(α) and its pseudo-inverse; fails when T has not full row rank.
    pub fn new(layout: &ThrusterLayout) -> Result<Self, DpError> {
        layout.validate()?;
        let columns: Vec<Vector3<f64>> = (0..layout.len()).map(|i| v3(layout.column(i))).collect();
        let ttt: Matrix3<f64> = columns.iter().map(|c| c * c.transpose()).sum();
        // Full row rank: the smallest singular value of T is not negligible.
        let sv = ttt.symmetric_eigenvalues();
        if sv.min() <= 1e-9 * sv.max() {
            return Err(DpError::Singular("T(α)·T(α)ᵀ of the thruster layout"));
        }
        let inv = ttt
            .try_inverse()
            .ok_or(DpError::Singular("T(α)·T(α)ᵀ of the thruster layout"))?;
        let pinv_rows = columns.iter().map(|c| inv * c).collect();
        Ok(ThrustAllocation {
            columns,
            pinv_rows,
            k: layout.k.clone(),
            thrust_max: layout.thrust_max,
        })
    }

    /// Number of thrusters.
    pub fn len(&self) -> usize {
        self.columns.len()
    }

    /// True when there are no thrusters (never, for a built allocation).
    pub fn is_empty(&self) -> bool {
        self.columns.is_empty()
    }

    /// Column i of T(α).
    pub fn column(&self, i: usize) -> [f64; 3] {
        arr(&self.columns[i])
    }

    /// Thrusts f = T† τ \[N\], not clipped (minimum-norm solution of T f = τ).
    pub fn distribute(&self, tau: [f64; 3]) -> Vec<f64> {
        let tau = v3(tau);
        self.pinv_rows.iter().map(|r| r.dot(&tau)).collect()
    }

    /// Thrusts T† τ, each clipped to ±thrust_max \[N\].
    pub fn allocate(&self, tau: [f64; 3]) -> Vec<f64> {
        let m = self.thrust_max;
        self.distribute(tau).into_iter().map(|f| f.clamp(-m, m)).collect()
    }

    /// Generalised force τ = T(α) f of the thrusts f \[N\] (eq. 12 with f = K_T u).
    pub fn force(&self, thrust: &[f64]) -> [f64; 3] {
        let tau: Vector3<f64> = self.columns.iter().zip(thrust).map(|(c, &f)| c * f).sum();
        arr(&tau)
    }

    /// Low-level set-points u = K_T⁻¹ f (eq. 100).
    pub fn control_inputs(&self, thrust: &[f64]) -> Vec<f64> {
        thrust.iter().zip(&self.k).map(|(f, k)| f / k).collect()
    }

    /// Largest thrust of one thruster \[N\].
    pub fn thrust_max(&self) -> f64 {
        self.thrust_max
    }
}

// ---------------------------------------------------------------------------------------------
// Configuration
// ---------------------------------------------------------------------------------------------

/// Guidance parameters (eq. 56–62).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuidanceConfig {
    /// Path speed u_d along a straight line [m/s].
    pub path_speed: f64,
    /// Acceleration with which the path speed ramps up and down [m/s²].
    pub path_accel: f64,
    /// Heading rate r_d while turning [rad/s].
    pub heading_rate: f64,
    /// Angular acceleration with which the heading rate ramps up and down [rad/s²].
    pub heading_accel: f64,
    /// λ of eq. 57–58 (0 < λ ≪ 1); the path variables run over [0, 1 + λ].
    pub lambda: f64,
    /// ε of eq. 61–62, keeps ṡ finite for a zero-length leg.
    pub epsilon: f64,
}

/// Gains of the LgV backstepping controller (eq. 69, 72, 88), diagonal matrices.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerGains {
    /// diag(K₁) [1/s].
    pub k1: [f64; 3],
    /// diag(K₂) [kg/s, kg/s, kg·m²/s].
    pub k2: [f64; 3],
    /// κ₁ [1/s] (Young's inequality term, eq. 71–72).
    pub kappa1: f64,
}

/// Tuning of the passive observer (eq. 94–99, Fossen 2011 eq. 11.134 ff.), per DOF.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverTuning {
    /// ω₀, dominating wave frequency of the wave filter [rad/s] (eq. 16–17).
    pub omega0: [f64; 3],
    /// λ, relative damping of the wave filter (eq. 16–17).
    pub lambda: [f64; 3],
    /// ζ_n, notch damping (ζ_n > λ).
    pub zeta: [f64; 3],
    /// ω_c, filter cut-off frequency [rad/s], ω_c > ω₀.
    pub omega_c: [f64; 3],
    /// T_b, bias time constants \[s\] (eq. 15).
    pub t_b: [f64; 3],
    /// diag(K₃) [N/m, N/m, N·m/rad per s] (eq. 97), with 1/T_b ≪ K₃/K₄ ≪ ω₀.
    pub k3: [f64; 3],
    /// diag(K₄) [N/m, N/m, N·m/rad] (eq. 98).
    pub k4: [f64; 3],
}

/// Observer gains of eq. 95–98 (diagonal blocks).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObserverGains {
    /// [k₁, …, k₆] of K₁ = [diag(k₁, k₂, k₃); diag(k₄, k₅, k₆)] (eq. 95).
    pub k1: [f64; 6],
    /// diag(K₂) [1/s] (eq. 96).
    pub k2: [f64; 3],
    /// diag(K₃) (eq. 97).
    pub k3: [f64; 3],
    /// diag(K₄) (eq. 98).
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

/// Saturation and rate limit of the commanded generalised force (eq. 102).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceLimits {
    /// |τ_i| ≤ tau_max_i [N, N, N·m].
    pub tau_max: [f64; 3],
    /// |τ̇_i| ≤ tau_dot_max_i [N/s, N/s, N·m/s].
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

/// Position reference (Qualisys-like motion capture): rate and white noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionSensor {
    /// Sample rate \[Hz\].
    pub rate_hz: f64,
    /// Standard deviation of the north and east noise \[m\].
    pub sigma_position: f64,
    /// Standard deviation of the heading noise \[rad\].
    pub sigma_heading: f64,
}

impl PositionSensor {
    /// 50 Hz, σ = 1 mm in position and 0.1° in heading.
    pub fn qualisys() -> Self {
        PositionSensor {
            rate_hz: 50.0,
            sigma_position: 1e-3,
            sigma_heading: 0.1_f64.to_radians(),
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

/// Everything a [`DpSystem`] needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DpConfig {
    /// M of the control design model (eq. 14), surge/sway/yaw, rows.
    pub mass: [[f64; 3]; 3],
    /// D of the control design model (eq. 14), rows.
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
    /// Time constant T of the first-order thruster dynamics ḟ = (f_cmd − f)/T \[s\].
    pub thruster_time_constant: f64,
    /// The τ that feeds the observer.
    pub observer_thrust: ObserverThrust,
    /// Largest integration step of the observer and guidance \[s\]; a longer `dt` is split.
    pub observer_max_step: f64,
    /// The position reference the observer expects (rate and noise); the DP system itself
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
const OMEGA_B: f64 = 0.1;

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

// ---------------------------------------------------------------------------------------------
// Guidance (eq. 55–63)
// ---------------------------------------------------------------------------------------------

/// What the guidance should do.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Target {
    /// Hold the pose η_d = `eta` at once (a set-point jump).
    Hold { eta: [f64; 3] },
    /// Straight line from (p₀, ψ₀) = `from` to (p_t, ψ_t) = `to` (eq. 57–58); η_d jumps to
    /// `from` first. The heading turns the short way.
    Line { from: [f64; 3], to: [f64; 3] },
    /// Straight line from the present desired pose to `to`; η_d stays continuous.
    MoveTo { to: [f64; 3] },
}

/// One leg of a straight-line path with its own path variable s ∈ [0, 1 + λ]: the position
/// leg (s₁, a vector) or the heading leg (s₂, a scalar in slot 0).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Leg {
    /// Start of the leg (p₀ or ψ₀ in slot 0).
    start: [f64; 2],
    /// η_d^s = (end − start)/(1 + λ) (eq. 59–60).
    ds: [f64; 2],
    /// |η_d^s|.
    ds_norm: f64,
    /// Path variable s.
    s: f64,
    /// End of the path variable, 1 + λ.
    s_end: f64,
    /// Speed limit along the leg (u_d or r_d).
    speed: f64,
    /// Acceleration limit along the leg.
    accel: f64,
    epsilon: f64,
}

impl Leg {
    fn new(start: [f64; 2], end: [f64; 2], speed: f64, accel: f64, g: &GuidanceConfig) -> Self {
        let s_end = 1.0 + g.lambda;
        let ds = [(end[0] - start[0]) / s_end, (end[1] - start[1]) / s_end];
        Leg {
            start,
            ds,
            ds_norm: ds[0].hypot(ds[1]),
            s: 0.0,
            s_end,
            speed,
            accel,
            epsilon: g.epsilon,
        }
    }

    /// Point of the leg at s (eq. 57–58): ((1 + λ − s) p₀ + s p_t)/(1 + λ) = p₀ + s η_d^s.
    fn point(&self) -> [f64; 2] {
        [
            self.start[0] + self.s * self.ds[0],
            self.start[1] + self.s * self.ds[1],
        ]
    }

    /// Path speed u_s and its time derivative along the leg at `elapsed` seconds since the
    /// leg began and path variable `s`: u_s = min(u_d, a·t, √(2a·ℓ_left)), which ramps up in
    /// time and brakes in distance so the leg ends at rest. σ (eq. 61) is 0 at the end.
    fn path_speed(&self, elapsed: f64, s: f64) -> (f64, f64) {
        let left = (self.s_end - s).max(0.0) * self.ds_norm;
        if left <= 0.0 {
            return (0.0, 0.0);
        }
        let ramp = self.accel * elapsed.max(0.0);
        let brake = (2.0 * self.accel * left).sqrt();
        if self.speed <= ramp.min(brake) {
            (self.speed, 0.0)
        } else if ramp <= brake {
            (ramp, self.accel)
        } else {
            (brake, -self.accel)
        }
    }

    /// ṡ = v_s = σ u_s/(|η_d^s| + ε) (eq. 61–62).
    fn s_dot(&self, elapsed: f64, s: f64) -> f64 {
        self.path_speed(elapsed, s).0 / (self.ds_norm + self.epsilon)
    }

    /// (η_d^s ṡ, η_d^s s̈): with a straight line η_d^{s²} = 0, and s̈ = v_s^t + v_s^s ṡ, the
    /// terms of eq. 82–83 that carry the reference.
    fn rates(&self, elapsed: f64) -> ([f64; 2], [f64; 2]) {
        let (u, u_dot) = self.path_speed(elapsed, self.s);
        let k = 1.0 / (self.ds_norm + self.epsilon);
        let (sd, sdd) = (u * k, u_dot * k);
        (
            [self.ds[0] * sd, self.ds[1] * sd],
            [self.ds[0] * sdd, self.ds[1] * sdd],
        )
    }

    /// Advances s over h by Heun's method, clamped to the end of the leg.
    fn advance(&mut self, elapsed: f64, h: f64) {
        if self.s >= self.s_end || self.ds_norm == 0.0 {
            self.s = self.s_end;
            return;
        }
        let k1 = self.s_dot(elapsed, self.s);
        let k2 = self.s_dot(elapsed + h, (self.s + h * k1).min(self.s_end));
        self.s = (self.s + 0.5 * h * (k1 + k2)).min(self.s_end);
        // A leg that brakes as √(2a·ℓ) ends in finite time; close the last micrometre.
        if (self.s_end - self.s) * self.ds_norm < 1e-9 {
            self.s = self.s_end;
        }
    }
}

/// Guidance state: a held pose or a straight line with separate position and heading legs.
#[derive(Debug, Clone, PartialEq)]
struct Guidance {
    position: Leg,
    heading: Leg,
    /// Time the present target began, set by the first step after `set_target`.
    t_start: Option<f64>,
}

impl Guidance {
    fn hold(eta: [f64; 3], g: &GuidanceConfig) -> Self {
        Self::line(eta, eta, g)
    }

    fn line(from: [f64; 3], to: [f64; 3], g: &GuidanceConfig) -> Self {
        // Turn the short way: ψ_t is taken as ψ₀ + wrap(ψ_t − ψ₀); ψ_d itself is not wrapped
        // inside the leg, only on output.
        let psi0 = from[2];
        let psit = psi0 + wrap_angle(to[2] - psi0);
        Guidance {
            position: Leg::new([from[0], from[1]], [to[0], to[1]], g.path_speed, g.path_accel, g),
            heading: Leg::new([psi0, 0.0], [psit, 0.0], g.heading_rate, g.heading_accel, g),
            t_start: None,
        }
    }

    /// η_d, η̇_d, η̈_d in {n} at time t.
    fn reference(&mut self, t: f64) -> [[f64; 3]; 3] {
        let t0 = *self.t_start.get_or_insert(t);
        let el = t - t0;
        let p = self.position.point();
        let psi = self.heading.point()[0];
        let (pv, pa) = self.position.rates(el);
        let (hv, ha) = self.heading.rates(el);
        [
            [p[0], p[1], wrap_angle(psi)],
            [pv[0], pv[1], hv[0]],
            [pa[0], pa[1], ha[0]],
        ]
    }

    fn advance(&mut self, t: f64, dt: f64, n: usize) {
        let t0 = *self.t_start.get_or_insert(t);
        let h = dt / n as f64;
        for i in 0..n {
            let el = t - t0 + i as f64 * h;
            self.position.advance(el, h);
            self.heading.advance(el, h);
        }
    }

    /// The present desired pose, heading wrapped.
    fn pose(&self) -> [f64; 3] {
        let p = self.position.point();
        [p[0], p[1], wrap_angle(self.heading.point()[0])]
    }
}

// ---------------------------------------------------------------------------------------------
// Observer (eq. 94)
// ---------------------------------------------------------------------------------------------

/// Observer states: wave filter ξ (x_w1) and x_w2 (eq. 17), η̂, ν̂, b̂.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ObserverState {
    xi: Vector3<f64>,
    xw: Vector3<f64>,
    eta: Vector3<f64>,
    nu: Vector3<f64>,
    b: Vector3<f64>,
}

impl ObserverState {
    fn axpy(&self, h: f64, d: &ObserverState) -> ObserverState {
        ObserverState {
            xi: self.xi + d.xi * h,
            xw: self.xw + d.xw * h,
            eta: self.eta + d.eta * h,
            nu: self.nu + d.nu * h,
            b: self.b + d.b * h,
        }
    }
}

/// Precomputed observer matrices.
#[derive(Debug, Clone, PartialEq)]
struct Observer {
    omega0_sq: Vector3<f64>,
    two_lambda_omega0: Vector3<f64>,
    k1a: Vector3<f64>,
    k1b: Vector3<f64>,
    k2: Vector3<f64>,
    k3: Vector3<f64>,
    k4: Vector3<f64>,
    inv_tb: Vector3<f64>,
    m_inv: Matrix3<f64>,
    d: Matrix3<f64>,
}

impl Observer {
    fn new(t: &ObserverTuning, m: &Matrix3<f64>, d: &Matrix3<f64>) -> Result<Self, DpError> {
        let g = t.gains();
        let w0 = v3(t.omega0);
        Ok(Observer {
            omega0_sq: w0.component_mul(&w0),
            two_lambda_omega0: 2.0 * v3(t.lambda).component_mul(&w0),
            k1a: Vector3::new(g.k1[0], g.k1[1], g.k1[2]),
            k1b: Vector3::new(g.k1[3], g.k1[4], g.k1[5]),
            k2: v3(g.k2),
            k3: v3(g.k3),
            k4: v3(g.k4),
            inv_tb: v3(t.t_b).map(|x| 1.0 / x),
            m_inv: m.try_inverse().ok_or(DpError::Singular("mass"))?,
            d: *d,
        })
    }

    /// Right-hand side of eq. 94 for the held measurement y and thrust τ. R is evaluated at
    /// the measured heading (the passivity/GES design of Fossen 2011 assumes ψ known).
    fn rhs(&self, x: &ObserverState, y: &Vector3<f64>, tau: &Vector3<f64>) -> ObserverState {
        // ỹ = y − ŷ, ŷ = η̂ + C_w x̂_w (eq. 94e); heading error wrapped.
        let mut yt = y - x.eta - x.xw;
        yt.z = wrap_angle(yt.z);
        let r = rot(y.z);
        let rt = r.transpose();
        ObserverState {
            // eq. 94a with A_w of eq. 17.
            xi: x.xw + self.k1a.component_mul(&yt),
            xw: -self.omega0_sq.component_mul(&x.xi) - self.two_lambda_omega0.component_mul(&x.xw)
                + self.k1b.component_mul(&yt),
            // eq. 94b.
            eta: r * x.nu + self.k2.component_mul(&yt),
            // eq. 94d.
            nu: self.m_inv * (-self.d * x.nu + rt * x.b + tau + rt * self.k4.component_mul(&yt)),
            // eq. 94c.
            b: -self.inv_tb.component_mul(&x.b) + self.k3.component_mul(&yt),
        }
    }

    /// Heun's method (RK2) over h.
    fn heun(&self, x: &ObserverState, y: &Vector3<f64>, tau: &Vector3<f64>, h: f64) -> ObserverState {
        let k1 = self.rhs(x, y, tau);
        let xp = x.axpy(h, &k1);
        let k2 = self.rhs(&xp, y, tau);
        let mut out = x.axpy(0.5 * h, &k1).axpy(0.5 * h, &k2);
        out.eta.z = wrap_angle(out.eta.z);
        out
    }
}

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
    /// η_d (heading wrapped).
    pub eta_d: [f64; 3],
    /// η̇_d = η_d^s ṡ.
    pub eta_d_dot: [f64; 3],
    /// η̈_d.
    pub eta_d_ddot: [f64; 3],
    /// η̂ (heading wrapped).
    pub eta_hat: [f64; 3],
    /// ν̂.
    pub nu_hat: [f64; 3],
    /// b̂ in {n}.
    pub bias_hat: [f64; 3],
    /// Estimated wave-frequency motion C_w x̂_w (eq. 94e).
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
    /// Thrust of each thruster now [N].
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::rand_core::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const DOF: [usize; 3] = [0, 1, 5];
    /// Plant and DP step [s].
    const H: f64 = 0.01;

    /// 3-DOF low-frequency plant of the vessel data: M = M_RB + A(9.36 rad/s) (highest
    /// frequency of the grid), D = B_v + B(0.21 rad/s) (lowest).
    fn csad_model() -> (Matrix3<f64>, Matrix3<f64>, serde_json::Value) {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/vessels/csad.json");
        let text = std::fs::read_to_string(path).expect("vessels/csad.json");
        let v: serde_json::Value = serde_json::from_str(&text).expect("json");
        let at = |m: &serde_json::Value, i: usize, j: usize| m[DOF[i]][DOF[j]].as_f64().unwrap();
        let nf = v["frequencies_rad_s"].as_array().unwrap().len();
        let a_hi = &v["added_mass"][nf - 1];
        let b_lo = &v["damping"][0];
        let m = Matrix3::from_fn(|i, j| at(&v["mrb"], i, j) + at(a_hi, i, j));
        let d = Matrix3::from_fn(|i, j| at(&v["bv"], i, j) + at(b_lo, i, j));
        (m, d, v)
    }

    fn csad_config() -> DpConfig {
        let (m, d, _) = csad_model();
        DpConfig::csad(m, d, ThrusterLayout::csad())
    }

    /// M ν̇ + D ν = τ + τ_wave(t) + Rᵀ(ψ) w, η̇ = R(ψ) ν; RK4, τ held over the step.
    struct Plant {
        m_inv: Matrix3<f64>,
        d: Matrix3<f64>,
        eta: Vector3<f64>,
        nu: Vector3<f64>,
    }

    impl Plant {
        fn rhs(
            &self,
            eta: &Vector3<f64>,
            nu: &Vector3<f64>,
            tau: &Vector3<f64>,
            w: &Vector3<f64>,
        ) -> (Vector3<f64>, Vector3<f64>) {
            let r = rot(eta.z);
            (r * nu, self.m_inv * (tau + r.transpose() * w - self.d * nu))
        }

        /// `w(t)`: environmental force in {n}; `wave(t)`: first-order wave force in {b}.
        fn step(
            &mut self,
            t: f64,
            h: f64,
            tau: [f64; 3],
            w: impl Fn(f64) -> Vector3<f64>,
            wave: impl Fn(f64) -> Vector3<f64>,
        ) {
            let f = |s: f64| v3(tau) + wave(s);
            let (e0, n0, t2) = (self.eta, self.nu, t + h / 2.0);
            let (a1, b1) = self.rhs(&e0, &n0, &f(t), &w(t));
            let (a2, b2) = self.rhs(&(e0 + a1 * (h / 2.0)), &(n0 + b1 * (h / 2.0)), &f(t2), &w(t2));
            let (a3, b3) = self.rhs(&(e0 + a2 * (h / 2.0)), &(n0 + b2 * (h / 2.0)), &f(t2), &w(t2));
            let (a4, b4) = self.rhs(&(e0 + a3 * h), &(n0 + b3 * h), &f(t + h), &w(t + h));
            self.eta = e0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
            self.nu = n0 + (b1 + b2 * 2.0 + b3 * 2.0 + b4) * (h / 6.0);
        }
    }

    /// A closed-loop test case.
    #[derive(Debug, Clone)]
    struct Scenario {
        duration: f64,
        eta0: [f64; 3],
        /// Constant environmental force in {n} [N, N, N·m].
        env: [f64; 3],
        /// Slowly varying part of the environmental force, amplitudes of sinusoids with periods
        /// of 31, 42 and 63 s [N, N, N·m].
        env_slow: [f64; 3],
        /// First-order wave force amplitudes in {b} [N, N, N·m].
        wave_force: [f64; 3],
        /// Wave-frequency motion added to the measured pose [m, m, rad].
        wave_motion: [f64; 3],
        /// Wave frequency [rad/s].
        omega: f64,
        target: Option<(f64, Target)>,
        seed: u64,
        /// Plant inertia from the added mass at the lowest frequency (0.21 rad/s) instead of
        /// the highest, while the DP keeps its design model: a model error of +9 %, +73 % and
        /// +44 % in surge, sway and yaw.
        plant_low_frequency_mass: bool,
    }

    impl Default for Scenario {
        fn default() -> Self {
            Scenario {
                duration: 150.0,
                eta0: [0.0; 3],
                env: [1.0, 1.0, 0.2],
                env_slow: [0.0; 3],
                wave_force: [0.0; 3],
                wave_motion: [0.0; 3],
                omega: 4.5,
                target: None,
                seed: 7,
                plant_low_frequency_mass: false,
            }
        }
    }

    struct Run {
        t: Vec<f64>,
        eta: Vec<[f64; 3]>,
        out: Vec<DpOutput>,
    }

    impl Run {
        fn series(&self, f: impl Fn(&DpOutput) -> f64) -> Vec<f64> {
            self.out.iter().map(f).collect()
        }
    }

    /// Plant by RK4 at 0.01 s, DP stepped at 0.01 s, measurements at 50 Hz with Qualisys
    /// noise (seeded) on the plant pose plus the wave-frequency motion.
    fn simulate(cfg: DpConfig, sc: &Scenario) -> Run {
        let (mut m, d, v) = csad_model();
        if sc.plant_low_frequency_mass {
            let a_lo = &v["added_mass"][0];
            m = Matrix3::from_fn(|i, j| {
                v["mrb"][DOF[i]][DOF[j]].as_f64().unwrap() + a_lo[DOF[i]][DOF[j]].as_f64().unwrap()
            });
        }
        let sensor = cfg.sensor;
        let mut dp = DpSystem::new(cfg, sc.eta0).unwrap();
        let mut plant = Plant {
            m_inv: m.try_inverse().unwrap(),
            d,
            eta: v3(sc.eta0),
            nu: Vector3::zeros(),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(sc.seed);
        let (w, wf, wm) = (sc.omega, sc.wave_force, sc.wave_motion);
        let wave = move |t: f64| {
            Vector3::new(
                wf[0] * (w * t).cos(),
                wf[1] * (w * t + 0.7).sin(),
                wf[2] * (w * t + 1.9).cos(),
            )
        };
        let (e, es) = (sc.env, sc.env_slow);
        let env = move |t: f64| {
            Vector3::new(
                e[0] + es[0] * (0.20 * t).sin(),
                e[1] + es[1] * (0.15 * t + 1.0).sin(),
                e[2] + es[2] * (0.10 * t + 2.0).sin(),
            )
        };
        let motion = |t: f64| {
            [
                wm[0] * (w * t + 0.4).sin(),
                wm[1] * (w * t + 2.1).cos(),
                wm[2] * (w * t + 1.1).sin(),
            ]
        };
        let steps = (sc.duration / H).round() as usize;
        let every = (1.0 / (sensor.rate_hz * H)).round() as usize;
        let mut run = Run {
            t: Vec::with_capacity(steps),
            eta: Vec::with_capacity(steps),
            out: Vec::with_capacity(steps),
        };
        for k in 0..steps {
            let t = k as f64 * H;
            if let Some((tt, tg)) = sc.target {
                if k == (tt / H).round() as usize {
                    dp.set_target(tg);
                }
            }
            let meas = (k % every == 0).then(|| {
                let (p, q) = (arr(&plant.eta), motion(t));
                sensor.sample([p[0] + q[0], p[1] + q[1], p[2] + q[2]], &mut rng)
            });
            let out = dp.step(t, H, meas);
            run.t.push(t);
            run.eta.push(arr(&plant.eta));
            plant.step(t, H, out.tau, env, wave);
            run.out.push(out);
        }
        run
    }

    /// Amplitude of the ω component of x over the samples with t ≥ t0.
    fn amplitude_at(t: &[f64], x: &[f64], t0: f64, omega: f64) -> f64 {
        let (mut c, mut s, mut n) = (0.0, 0.0, 0.0);
        for (&ti, &xi) in t.iter().zip(x).filter(|(&ti, _)| ti >= t0) {
            c += xi * (omega * ti).cos();
            s += xi * (omega * ti).sin();
            n += 1.0;
        }
        2.0 * c.hypot(s) / n
    }

    /// Horizontal and heading errors of the plant pose against `reference(k)`.
    fn errors_against(run: &Run, t0: f64, reference: impl Fn(usize) -> [f64; 3]) -> (f64, f64, f64, f64) {
        let (mut p2, mut pm, mut h2, mut hm, mut n) = (0.0, 0.0_f64, 0.0, 0.0_f64, 0.0);
        for (k, (&t, eta)) in run
            .t
            .iter()
            .zip(&run.eta)
            .enumerate()
            .filter(|(_, (&t, _))| t >= t0)
        {
            let _ = t;
            let r = reference(k);
            let dp = (eta[0] - r[0]).hypot(eta[1] - r[1]);
            let dh = wrap_angle(eta[2] - r[2]).abs();
            p2 += dp * dp;
            h2 += dh * dh;
            pm = pm.max(dp);
            hm = hm.max(dh);
            n += 1.0;
        }
        ((p2 / n).sqrt(), pm, (h2 / n).sqrt(), hm)
    }

    /// Every step respects |τ_sat| ≤ τ_max, |Δτ_sat| ≤ τ̇_max dt and |f| ≤ thrust_max.
    fn assert_limits(cfg: &DpConfig, run: &Run) {
        let l = &cfg.limits;
        let fmax = cfg.thrusters.thrust_max;
        let mut prev = [0.0; 3];
        for (k, o) in run.out.iter().enumerate() {
            for (i, (&tc, &tp)) in o.tau_commanded.iter().zip(&prev).enumerate() {
                assert!(tc.abs() <= l.tau_max[i] + 1e-12, "step {k} DOF {i}: τ_sat {tc}");
                let rate = (tc - tp).abs();
                assert!(
                    rate <= l.tau_dot_max[i] * H + 1e-12,
                    "step {k} DOF {i}: Δτ {rate}"
                );
            }
            prev = o.tau_commanded;
            for (fc, fa) in o.thrust_commanded.iter().zip(&o.thrust_actual) {
                assert!(
                    fc.abs() <= fmax + 1e-12 && fa.abs() <= fmax + 1e-12,
                    "step {k}: {fc} {fa}"
                );
            }
        }
    }

    /// Time at which |position error| < pos_tol and |heading error| < psi_tol from then on.
    fn settling_time(run: &Run, target: [f64; 3], pos_tol: f64, psi_tol: f64) -> f64 {
        let inside = |eta: &[f64; 3]| {
            (eta[0] - target[0]).hypot(eta[1] - target[1]) < pos_tol
                && wrap_angle(eta[2] - target[2]).abs() < psi_tol
        };
        let last_out = run.eta.iter().rposition(|e| !inside(e));
        match last_out {
            Some(k) if k + 1 < run.t.len() => run.t[k + 1],
            Some(_) => f64::INFINITY,
            None => run.t[0],
        }
    }

    #[test]
    fn station_keeping_in_waves() {
        // Highest sea state of Table 3: 1 N / 1 N / 0.2 N·m mean environmental load, first-order
        // wave forces of 2 N / 2 N / 0.5 N·m and ±1 cm / ±1 cm / ±0.25° wave motion at 4.5 rad/s.
        let cfg = csad_config();
        let sc = Scenario {
            wave_force: [2.0, 2.0, 0.5],
            wave_motion: [0.01, 0.01, 0.25_f64.to_radians()],
            ..Scenario::default()
        };
        let run = simulate(cfg.clone(), &sc);
        let (p_rms, p_max, h_rms, h_max) = errors_against(&run, 60.0, |k| run.out[k].eta_d);
        let tau_amp: Vec<f64> = (0..3)
            .map(|i| amplitude_at(&run.t, &run.series(|o| o.tau_commanded[i]), 60.0, sc.omega))
            .collect();
        let thrust_amp = (0..6)
            .map(|j| amplitude_at(&run.t, &run.series(|o| o.thrust_commanded[j]), 60.0, sc.omega))
            .fold(0.0, f64::max);
        let b = run.out.last().unwrap().bias_hat;
        eprintln!(
            "station keeping after 60 s: position RMS {:.2} mm, max {:.2} mm; heading RMS {:.3}°, max {:.3}°",
            p_rms * 1e3,
            p_max * 1e3,
            h_rms.to_degrees(),
            h_max.to_degrees()
        );
        eprintln!(
            "  τ_sat at {} rad/s: {:.3} N, {:.3} N, {:.3} N·m; largest thruster {:.3} N; b̂ = {:.3?}",
            sc.omega, tau_amp[0], tau_amp[1], tau_amp[2], thrust_amp, b
        );
        assert!(p_rms < 0.005 && p_max < 0.01, "position error {p_rms} {p_max}");
        assert!(
            h_rms < 0.1_f64.to_radians() && h_max < 0.5_f64.to_radians(),
            "heading {h_rms} {h_max}"
        );
        // The observer filters the waves: the wave-frequency part of the command is under 7.5 %
        // of the wave force on the hull (feeding the raw measurement would ask for
        // ≈ (K₂ + M K̃₁)·ω·1 cm ≈ 9 N in surge, far beyond τ_max).
        for (i, (&amp, &force)) in tau_amp.iter().zip(&sc.wave_force).enumerate() {
            assert!(amp < 0.075 * force, "DOF {i}: {amp:.4}");
        }
        assert!(
            thrust_amp < 0.05 * cfg.thrusters.thrust_max,
            "thruster {thrust_amp}"
        );
        assert_limits(&cfg, &run);
    }

    /// The pose 0.5 m north of the start, heading 10°.
    const STEP_TARGET: [f64; 3] = [0.5, 0.0, 0.174_532_925_199_432_95];
    /// The step is commanded once the bias estimate has converged.
    const T_STEP: f64 = 60.0;

    struct StepFigures {
        settling: f64,
        saturated: f64,
        final_pos: f64,
        final_psi: f64,
        bias_err: [f64; 3],
        peak_thrust: f64,
    }

    fn step_figures(cfg: &DpConfig, sc: &Scenario, run: &Run) -> StepFigures {
        let l = &cfg.limits;
        let saturated = run
            .out
            .iter()
            .filter(|o| (0..3).any(|i| o.tau_control[i].abs() > l.tau_max[i]))
            .count() as f64
            * H;
        let settling = settling_time(run, STEP_TARGET, 0.01, 0.5_f64.to_radians()) - T_STEP;
        let (final_pos, _, final_psi, _) = errors_against(run, sc.duration - 20.0, |_| STEP_TARGET);
        let b = run.out.last().unwrap().bias_hat;
        let bias_err = [0, 1, 2].map(|i| (b[i] - sc.env[i]).abs() / sc.env[i].abs());
        let peak_thrust = run
            .out
            .iter()
            .flat_map(|o| o.thrust_actual.iter())
            .fold(0.0_f64, |m, f| m.max(f.abs()));
        StepFigures {
            settling,
            saturated,
            final_pos,
            final_psi,
            bias_err,
            peak_thrust,
        }
    }

    fn print_step(name: &str, f: &StepFigures) {
        eprintln!(
            "{name}: settled (1 cm, 0.5°) {:.1} s after the command; τ demand beyond τ_max for {:.1} s; \
             final RMS error {:.2} mm, {:.3}°; bias error {:.1?} %; peak thrust {:.2} N",
            f.settling,
            f.saturated,
            f.final_pos * 1e3,
            f.final_psi.to_degrees(),
            f.bias_err.map(|e| e * 100.0),
            f.peak_thrust
        );
    }

    #[test]
    fn retuned_wave_filter_follows_the_sea() {
        // Sea state 2 of Table 3 (T_p ≈ 0.97 s): waves at 6.5 rad/s, off the default notch.
        let omega = 6.5;
        let sc = Scenario {
            duration: 100.0,
            wave_force: [1.0, 1.0, 0.25],
            wave_motion: [0.005, 0.005, 0.1_f64.to_radians()],
            omega,
            ..Scenario::default()
        };
        let amp = |cfg: DpConfig| {
            let run = simulate(cfg, &sc);
            amplitude_at(&run.t, &run.series(|o| o.tau_commanded[0]), 50.0, omega)
        };
        let default = amp(csad_config());
        let mut cfg = csad_config();
        cfg.observer = cfg.observer.with_peak_period(TAU / omega);
        let tuned = amp(cfg);
        eprintln!(
            "waves at {omega} rad/s: surge τ_sat amplitude {default:.3} N with ω₀ = 4.5, \
             {tuned:.3} N with ω₀ = {omega}"
        );
        assert!(tuned < 0.5 * default && tuned < 0.075 * sc.wave_force[0]);
    }

    #[test]
    fn rejects_slowly_varying_drift() {
        // Mean plus slowly varying drift: 1 ± 0.5 N in surge and sway, 0.2 ± 0.1 N·m in yaw,
        // with periods of 31–63 s (5–10 min full scale), in the same waves.
        let cfg = csad_config();
        let sc = Scenario {
            duration: 200.0,
            env_slow: [0.5, 0.5, 0.1],
            wave_force: [2.0, 2.0, 0.5],
            wave_motion: [0.01, 0.01, 0.25_f64.to_radians()],
            ..Scenario::default()
        };
        let run = simulate(cfg.clone(), &sc);
        let (p_rms, p_max, h_rms, h_max) = errors_against(&run, 60.0, |k| run.out[k].eta_d);
        eprintln!(
            "slow drift: position RMS {:.2} mm, max {:.2} mm; heading RMS {:.3}°, max {:.3}°",
            p_rms * 1e3,
            p_max * 1e3,
            h_rms.to_degrees(),
            h_max.to_degrees()
        );
        assert!(p_rms < 0.015 && p_max < 0.025, "position {p_rms} {p_max}");
        assert!(h_rms < 0.2_f64.to_radians() && h_max < 0.5_f64.to_radians());
        assert_limits(&cfg, &run);
    }

    #[test]
    fn robust_to_low_frequency_added_mass() {
        // The plant's low-frequency inertia (M_RB + A(0.21 rad/s)) is what a fluid-memory
        // model shows at DP time scales; the DP keeps M_RB + A(9.36 rad/s).
        let cfg = csad_config();
        let waves = Scenario {
            wave_force: [2.0, 2.0, 0.5],
            wave_motion: [0.01, 0.01, 0.25_f64.to_radians()],
            plant_low_frequency_mass: true,
            ..Scenario::default()
        };
        let run = simulate(cfg.clone(), &waves);
        let (p_rms, p_max, h_rms, h_max) = errors_against(&run, 60.0, |k| run.out[k].eta_d);
        let sc = Scenario {
            duration: 180.0,
            target: Some((T_STEP, Target::Hold { eta: STEP_TARGET })),
            plant_low_frequency_mass: true,
            ..Scenario::default()
        };
        let step = simulate(cfg.clone(), &sc);
        let f = step_figures(&cfg, &sc, &step);
        eprintln!(
            "model error: station keeping RMS {:.2} mm, max {:.2} mm, heading RMS {:.3}°, max {:.3}°",
            p_rms * 1e3,
            p_max * 1e3,
            h_rms.to_degrees(),
            h_max.to_degrees()
        );
        print_step("  set-point jump with model error", &f);
        assert!(p_rms < 0.005 && p_max < 0.01 && h_max < 0.5_f64.to_radians());
        assert!(
            f.settling < 60.0 && f.saturated < 20.0,
            "settling {} {}",
            f.settling,
            f.saturated
        );
        // The bias absorbs the model error once the vessel is at rest.
        assert!(f.bias_err.iter().all(|&e| e < 0.05), "bias {:?}", f.bias_err);
        assert_limits(&cfg, &run);
        assert_limits(&cfg, &step);
    }

    #[test]
    fn set_point_step_settles() {
        // η_d jumps by 0.5 m north and 10° (Target::Hold) with the mean load acting.
        let cfg = csad_config();
        let sc = Scenario {
            duration: 180.0,
            target: Some((T_STEP, Target::Hold { eta: STEP_TARGET })),
            ..Scenario::default()
        };
        let run = simulate(cfg.clone(), &sc);
        let f = step_figures(&cfg, &sc, &run);
        print_step("set-point jump", &f);
        assert!(f.settling < 60.0, "settling {}", f.settling);
        assert!(f.saturated < 15.0, "saturated {}", f.saturated);
        assert!(f.final_pos < 0.002 && f.final_psi < 0.05_f64.to_radians());
        assert!(f.bias_err.iter().all(|&e| e < 0.05), "bias {:?}", f.bias_err);
        assert_limits(&cfg, &run);
    }

    #[test]
    fn path_move_settles_without_saturation() {
        // The same change along the guidance's straight line (Target::MoveTo), in waves.
        let cfg = csad_config();
        let sc = Scenario {
            duration: 180.0,
            wave_force: [2.0, 2.0, 0.5],
            wave_motion: [0.01, 0.01, 0.25_f64.to_radians()],
            target: Some((T_STEP, Target::MoveTo { to: STEP_TARGET })),
            ..Scenario::default()
        };
        let run = simulate(cfg.clone(), &sc);
        let f = step_figures(&cfg, &sc, &run);
        print_step("path move", &f);
        let (track_rms, track_max, psi_rms, psi_max) = errors_against(&run, T_STEP, |k| run.out[k].eta_d);
        eprintln!(
            "  tracking error from the command on: RMS {:.2} mm, max {:.2} mm; heading RMS {:.3}°, max {:.3}°",
            track_rms * 1e3,
            track_max * 1e3,
            psi_rms.to_degrees(),
            psi_max.to_degrees()
        );
        assert!(f.settling < 40.0, "settling {}", f.settling);
        assert_eq!(f.saturated, 0.0);
        assert!(track_max < 0.02 && psi_max < 0.5_f64.to_radians());
        assert!(f.bias_err.iter().all(|&e| e < 0.05), "bias {:?}", f.bias_err);
        assert_limits(&cfg, &run);
    }

    #[test]
    fn layout_matches_vessel_file() {
        let (_, _, v) = csad_model();
        let th = &v["thrusters"];
        let l = ThrusterLayout::csad();
        let nums = |x: &serde_json::Value| -> Vec<f64> {
            x.as_array()
                .unwrap()
                .iter()
                .map(|a| a.as_f64().unwrap())
                .collect()
        };
        let pos: Vec<[f64; 2]> = th["positions_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                let p = nums(p);
                [p[0], p[1]]
            })
            .collect();
        assert_eq!(pos, l.positions);
        assert_eq!(nums(&th["azimuth_rad"]), l.azimuths);
        assert_eq!(nums(&th["k"]), l.k);
        assert_eq!(th["thrust_max_n"].as_f64(), Some(l.thrust_max));
        let cfg = csad_config();
        assert_eq!(nums(&th["tau_max"]), cfg.limits.tau_max.to_vec());
        assert_eq!(nums(&th["tau_dot_max"]), cfg.limits.tau_dot_max.to_vec());
    }

    #[test]
    fn allocation_moment_arm_by_hand() {
        let a = ThrustAllocation::new(&ThrusterLayout::csad()).unwrap();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        // Thruster 2 at (0.9344, 0.11) pushing at 45° (forward and to starboard): a force
        // (F/√2, F/√2) at the bow, starboard of the centre line. Moment x·F_y − y·F_x =
        // (0.9344 − 0.11)/√2 = 0.58291 N·m per N, bow to starboard (positive yaw).
        let c = a.column(1);
        assert!((c[0] - h).abs() < 1e-15 && (c[1] - h).abs() < 1e-15);
        assert!((c[2] - 0.8244 * h).abs() < 1e-12, "{c:?}");
        // Thruster 5 at (−0.9911, −0.1644), α = 5π/4: force (−F/√2, −F/√2) at the stern, port
        // side. Moment = (−0.9911)(−1/√2) − (−0.1644)(−1/√2) = 0.8267/√2.
        assert!((a.column(4)[2] - 0.8267 * h).abs() < 1e-12);
        // Thruster 1 at the bow pushing aft, thruster 4 at the stern pushing ahead: no moment.
        assert!(a.column(0)[2].abs() < 1e-15 && a.column(3)[2].abs() < 1e-15);
        // The garbled φ(α) of eq. 101, L cos(tan(l_x/l_y)) sin α, would give another number.
        let (lx, ly) = (0.9344_f64, 0.11_f64);
        let phi = lx.hypot(ly) * (lx / ly).tan().cos() * h;
        assert!((phi - c[2]).abs() > 0.1);
    }

    #[test]
    fn allocation_reproduces_tau_within_limits() {
        let a = ThrustAllocation::new(&ThrusterLayout::csad()).unwrap();
        let tau_max = csad_config().limits.tau_max;
        let mut worst = 0.0_f64;
        let mut clipped = 0;
        let mut total = 0;
        let grid = [-1.0, -0.5, 0.0, 0.5, 1.0];
        for &x in &grid {
            for &y in &grid {
                for &n in &grid {
                    let tau = [x * tau_max[0], y * tau_max[1], n * tau_max[2]];
                    let f = a.distribute(tau);
                    let back = a.force(&f);
                    for i in 0..3 {
                        assert!((back[i] - tau[i]).abs() < 1e-12, "{tau:?} -> {back:?}");
                    }
                    total += 1;
                    let fmax = f.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                    worst = worst.max(fmax);
                    if fmax > a.thrust_max() {
                        clipped += 1;
                    } else {
                        assert_eq!(a.allocate(tau), f);
                    }
                }
            }
        }
        // Per unit of each generalised force, the largest thruster share.
        let unit: Vec<f64> = (0..3)
            .map(|i| {
                let mut t = [0.0; 3];
                t[i] = 1.0;
                a.distribute(t).iter().fold(0.0_f64, |m, v| m.max(v.abs()))
            })
            .collect();
        eprintln!(
            "allocation: largest thrust per 1 N / 1 N / 1 N·m: {unit:.3?}; over the τ_max grid the \
             largest is {worst:.2} N, {clipped} of {total} corners need clipping"
        );
        // Beyond a thruster's limit the allocation clips and T f falls short of τ.
        let f = a.allocate([3.0, 3.0, 3.0]);
        assert!(f.iter().all(|v| v.abs() <= a.thrust_max()));
        let u = a.control_inputs(&f);
        assert!((u[3] * 0.5641 - f[3]).abs() < 1e-15);
    }

    #[test]
    fn guidance_line_ends_at_target_within_speed_limits() {
        let cfg = csad_config();
        let g = cfg.guidance;
        let mut dp = DpSystem::new(cfg, [1.0, -2.0, 170_f64.to_radians()]).unwrap();
        // Across ±180°: the short way is +30°.
        let to = [1.3, -1.6, -160_f64.to_radians()];
        dp.set_target(Target::MoveTo { to });
        let mut prev: Option<DpOutput> = None;
        let (mut umax, mut rmax) = (0.0_f64, 0.0_f64);
        for k in 0..6000 {
            let o = dp.step(k as f64 * H, H, None);
            let u = o.eta_d_dot[0].hypot(o.eta_d_dot[1]);
            umax = umax.max(u);
            rmax = rmax.max(o.eta_d_dot[2].abs());
            assert!(o.eta_d_dot[2] >= 0.0, "turns the short way");
            if let Some(p) = &prev {
                // η̇_d agrees with the finite difference of η_d (heading wrapped).
                for i in 0..3 {
                    let mut dd = o.eta_d[i] - p.eta_d[i];
                    if i == 2 {
                        dd = wrap_angle(dd);
                    }
                    let fd = dd / H;
                    let mid = 0.5 * (o.eta_d_dot[i] + p.eta_d_dot[i]);
                    assert!((fd - mid).abs() < 2e-4, "step {k} DOF {i}: {fd} vs {mid}");
                }
            }
            prev = Some(o);
        }
        let last = prev.unwrap();
        assert!((last.eta_d[0] - to[0]).abs() < 1e-9 && (last.eta_d[1] - to[1]).abs() < 1e-9);
        assert!(wrap_angle(last.eta_d[2] - to[2]).abs() < 1e-9);
        assert_eq!(last.eta_d_dot, [0.0; 3]);
        assert!(umax <= g.path_speed + 1e-12 && umax > 0.99 * g.path_speed);
        assert!(rmax <= g.heading_rate + 1e-12 && rmax > 0.99 * g.heading_rate);
    }

    #[test]
    fn holds_heading_across_the_wrap() {
        // Heading 180°: measurement noise flips ψ between +π and −π every few samples.
        let cfg = csad_config();
        let sc = Scenario {
            duration: 100.0,
            eta0: [0.0, 0.0, PI],
            ..Scenario::default()
        };
        let run = simulate(cfg, &sc);
        let (p_rms, _, h_rms, h_max) = errors_against(&run, 60.0, |_| [0.0, 0.0, PI]);
        assert!(p_rms < 0.005 && h_rms < 0.1_f64.to_radians() && h_max < 0.3_f64.to_radians());
        assert!(run.out.iter().all(|o| o.eta_hat[2].abs() <= PI));
    }

    #[test]
    fn observer_gains_follow_fossen() {
        let t = csad_config().observer;
        let g = t.gains();
        // k₁ = −2(ζ − λ) ω_c/ω₀ = −2·1.9·1.1, k₄ = 2 ω₀ (ζ − λ) = 2·4.5·1.9, k₇ = ω_c.
        assert!((g.k1[0] + 4.18).abs() < 1e-12 && (g.k1[3] - 17.1).abs() < 1e-12);
        assert!((g.k2[1] - 4.95).abs() < 1e-12);
        let r = t.with_peak_period(1.0);
        assert!((r.omega0[0] - TAU).abs() < 1e-12 && (r.omega_c[0] - 1.1 * TAU).abs() < 1e-12);
    }

    #[test]
    fn config_round_trips_and_validates() {
        let cfg = csad_config();
        let text = serde_json::to_string(&cfg).unwrap();
        let back: DpConfig = serde_json::from_str(&text).unwrap();
        assert_eq!(back, cfg);
        let t: Target = serde_json::from_str(r#"{"kind":"move-to","to":[1,2,0.5]}"#).unwrap();
        assert_eq!(t, Target::MoveTo { to: [1.0, 2.0, 0.5] });
        let mut bad = cfg.clone();
        bad.observer.omega_c = bad.observer.omega0;
        assert!(DpSystem::new(bad, [0.0; 3]).is_err());
        let mut bad = cfg.clone();
        bad.thrusters.azimuths = vec![0.0; 6];
        bad.thrusters.positions = vec![[1.0, 0.0]; 6];
        assert!(matches!(DpSystem::new(bad, [0.0; 3]), Err(DpError::Singular(_))));
    }

    #[test]
    fn limits_hold_for_a_far_set_point() {
        // A 20 m / 90° jump keeps every limit active for a long time.
        let cfg = csad_config();
        let sc = Scenario {
            duration: 40.0,
            env: [0.0; 3],
            target: Some((
                1.0,
                Target::Hold {
                    eta: [20.0, -20.0, 1.5],
                },
            )),
            ..Scenario::default()
        };
        let run = simulate(cfg.clone(), &sc);
        let sat = run
            .out
            .iter()
            .filter(|o| {
                o.tau_commanded
                    .iter()
                    .zip(&cfg.limits.tau_max)
                    .any(|(t, m)| t.abs() >= m - 1e-9)
            })
            .count();
        assert!(sat > 1000);
        assert_limits(&cfg, &run);
        // The produced force lags the command through the thruster time constant.
        let o = &run.out[(1.2 / H) as usize];
        assert!(o.tau[0].abs() < o.tau_commanded[0].abs());
    }

    #[test]
    fn observer_error_dynamics_are_stable() {
        // Linearised at ψ = 0, each DOF of eq. 94 is a 5-state system (ξ, x_w, η̂, ν̂, b̂) with
        // ỹ = −η̂ − x_w; its poles are the observer's error dynamics.
        let cfg = csad_config();
        let g = cfg.observer.gains();
        let (m, d) = (mat(&cfg.mass), mat(&cfg.damping));
        for i in 0..3 {
            let (w0, l) = (cfg.observer.omega0[i], cfg.observer.lambda[i]);
            let (mi, di) = (m[(i, i)], d[(i, i)]);
            let (k1a, k1b, k2, k3, k4) = (g.k1[i], g.k1[i + 3], g.k2[i], g.k3[i], g.k4[i]);
            #[rustfmt::skip]
            let a = nalgebra::Matrix5::<f64>::from_row_slice(&[
                0.0, 1.0 - k1a, -k1a, 0.0, 0.0,
                -w0 * w0, -2.0 * l * w0 - k1b, -k1b, 0.0, 0.0,
                0.0, -k2, -k2, 1.0, 0.0,
                0.0, -k4 / mi, -k4 / mi, -di / mi, 1.0 / mi,
                0.0, -k3, -k3, 0.0, -1.0 / cfg.observer.t_b[i],
            ]);
            let poles = a.complex_eigenvalues();
            let slowest = poles.iter().map(|p| -p.re).fold(f64::INFINITY, f64::min);
            let fastest = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
            eprintln!("observer DOF {i}: poles {:.3?}", poles.as_slice());
            // The bias pole sits at OMEGA_B by construction (within 20 %); the fastest pole
            // is well inside the stability region of Heun's method at 0.01 s (|hλ| < 2).
            assert!(
                (slowest - OMEGA_B).abs() < 0.2 * OMEGA_B,
                "DOF {i}: slowest {slowest}"
            );
            assert!(
                fastest * cfg.observer_max_step < 0.5,
                "DOF {i}: fastest {fastest}"
            );
        }
    }

    #[test]
    fn observer_fed_with_produced_thrust() {
        let mut cfg = csad_config();
        cfg.observer_thrust = ObserverThrust::Produced;
        let sc = Scenario {
            duration: 180.0,
            target: Some((T_STEP, Target::Hold { eta: STEP_TARGET })),
            ..Scenario::default()
        };
        let run = simulate(cfg.clone(), &sc);
        let f = step_figures(&cfg, &sc, &run);
        print_step("set-point jump, observer fed with the produced thrust", &f);
        assert!(f.settling < 60.0 && f.final_pos < 0.002);
        assert!(f.bias_err.iter().all(|&e| e < 0.05), "bias {:?}", f.bias_err);
        assert_limits(&cfg, &run);
    }
}
