//! Equations of motion of the hull (thesis eq. 10, zero-speed potential coefficients, fluid
//! memory through state-space models; Perez & Fossen 2007; Fossen 2011 eq. 5.50):
//!
//!   η̇ = J(η) ν
//!   (MRB + A∞) ν̇ + C(ν) ν + D ν + μ + G η = τ_wave + τ
//!   μ = Σⱼ K_ij ∗ νⱼ realised as ẋ = A_r x + B_r ν, μ = C_r x
//!
//! integrated with the classical 4th-order Runge–Kutta method at a fixed step.

use std::sync::OnceLock;

use nalgebra::{DMatrix, Matrix6, Vector3, Vector6};

use super::excitation::WaveLoads;
use super::kinematics::eta_dot;
use super::memory::FluidMemory;

/// Position of η, ν and the memory states in the state vector.
pub const ETA: usize = 0;
/// Index of ν (body-fixed velocities, 6 entries) in the state vector.
pub const NU: usize = 6;
/// Index of the first fluid-memory state x in the state vector (they fill the rest of it).
pub const MEMORY: usize = 12;

/// The hull's linear and nonlinear terms, ready to integrate.
#[derive(Debug, Clone)]
pub struct Hull {
    /// MRB + A∞.
    pub m: Matrix6<f64>,
    m_inv: Matrix6<f64>,
    /// Linear damping: viscous damping of the vessel data plus the calibrated roll damping.
    pub d: Matrix6<f64>,
    /// Restoring, acting on heave, roll and pitch only (surge, sway and yaw columns zero:
    /// buoyancy does not depend on where the vessel is or where it heads).
    pub c: Matrix6<f64>,
    /// Fluid memory μ = Σⱼ K_ij ∗ νⱼ (radiation forces beyond A∞), as state-space models.
    pub memory: FluidMemory,
    /// Quadratic roll damping B₂: roll moment −B₂|p|p (see `Vessel::calibrate_roll_damping`).
    pub roll_quadratic: f64,
    /// |λ| of the fastest linear mode, found on the first [`Hull::check_step`] (an eigenvalue
    /// problem of the full state, the same for every case on the vessel). The matrices above
    /// are not changed once the hull is built.
    fastest_mode: OnceLock<f64>,
}

/// Why a hull model or step size cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HullError {
    /// The mass matrix MRB + A∞ has no inverse.
    #[error("the mass matrix MRB + A∞ is not invertible")]
    SingularMass,
    #[error(
        "time step {dt} s is too long for the 4th-order Runge–Kutta method on this vessel: its fastest mode \
         ({fastest:.1} rad/s) needs dt < {limit:.4} s"
    )]
    /// The step is too long for RK4: |λ|·dt ≥ 2.5 for the hull's fastest linear mode λ.
    Unstable {
        /// The step asked for \[s\].
        dt: f64,
        /// |λ| of the fastest linear mode [rad/s].
        fastest: f64,
        /// 2.5/|λ| \[s\]: the step must be shorter than this.
        limit: f64,
    },
}

/// |λ·h| below which RK4 is stable for every eigenvalue direction the hull has (the region
/// reaches 2.78 on the negative real axis and 2.83 on the imaginary axis; 2.5 keeps a margin).
const RK4_LIMIT: f64 = 2.5;

impl Hull {
    /// A hull of mass M = MRB + A∞ `m`, linear damping `d`, restoring `c` (its surge, sway
    /// and yaw columns are set to zero), fluid memory and quadratic roll damping B₂
    /// [N·m·s²/rad²]; fails when M has no inverse.
    pub fn new(
        m: Matrix6<f64>,
        d: Matrix6<f64>,
        mut c: Matrix6<f64>,
        memory: FluidMemory,
        roll_quadratic: f64,
    ) -> Result<Self, HullError> {
        for j in [0usize, 1, 5] {
            for i in 0..6 {
                c[(i, j)] = 0.0;
            }
        }
        let m_inv = m.try_inverse().ok_or(HullError::SingularMass)?;
        Ok(Self {
            m,
            m_inv,
            d,
            c,
            memory,
            roll_quadratic,
            fastest_mode: OnceLock::new(),
        })
    }

    /// Length of the state vector: η, ν and the memory states.
    pub fn n_states(&self) -> usize {
        MEMORY + self.memory.n_states()
    }

    /// Coriolis–centripetal forces C(ν)ν of the mass M (Fossen 2011 eq. 3.46 and 6.43, the
    /// skew-symmetric parametrisation): with p₁ = M₁₁ν₁ + M₁₂ν₂, p₂ = M₂₁ν₁ + M₂₂ν₂,
    /// C(ν)ν = [ν₂ × p₁ ; ν₁ × p₁ + ν₂ × p₂]. Second order in ν: negligible in DP, kept for
    /// completeness (thesis eq. 10 has C_RB ν and C_A ν_r).
    fn coriolis(&self, nu: &[f64; 6]) -> [f64; 6] {
        let n = Vector6::from_column_slice(nu);
        let p = self.m * n;
        let (v1, v2) = (
            Vector3::new(nu[0], nu[1], nu[2]),
            Vector3::new(nu[3], nu[4], nu[5]),
        );
        let (p1, p2) = (Vector3::new(p[0], p[1], p[2]), Vector3::new(p[3], p[4], p[5]));
        let top = v2.cross(&p1);
        let bottom = v1.cross(&p1) + v2.cross(&p2);
        [top.x, top.y, top.z, bottom.x, bottom.y, bottom.z]
    }

    /// ẏ for state y at time t under the thrust τ (in {b}); returns ν̇ as well.
    pub fn derivative(
        &self,
        t: f64,
        y: &[f64],
        loads: &mut WaveLoads,
        tau: &[f64; 6],
        dy: &mut [f64],
    ) -> [f64; 6] {
        let eta: [f64; 6] = y[ETA..ETA + 6].try_into().expect("6");
        let nu: [f64; 6] = y[NU..NU + 6].try_into().expect("6");
        let wave = loads.force(t, &eta);
        let mu = self.memory.force(&y[MEMORY..]);
        let cor = self.coriolis(&nu);
        let nu_v = Vector6::from_column_slice(&nu);
        let eta_v = Vector6::from_column_slice(&eta);
        let mut rhs =
            Vector6::from_fn(|i, _| wave[i] + tau[i] - mu[i] - cor[i]) - self.d * nu_v - self.c * eta_v;
        rhs[3] -= self.roll_quadratic * nu[3].abs() * nu[3];
        let nu_dot = self.m_inv * rhs;
        dy[ETA..ETA + 6].copy_from_slice(&eta_dot(&eta, &nu));
        dy[NU..NU + 6].copy_from_slice(nu_dot.as_slice());
        self.memory.derivative(&y[MEMORY..], &nu, &mut dy[MEMORY..]);
        nu_dot.into()
    }

    /// Eigenvalues of the linearised hull (η̇ = ν, small angles): the system matrix of
    /// [η, ν, x] with M ν̇ = −D ν − C η − C_r x, ẋ = A_r x + B_r ν.
    pub fn linear_modes(&self) -> Vec<nalgebra::Complex<f64>> {
        let n = self.n_states();
        let mut a = DMatrix::<f64>::zeros(n, n);
        for i in 0..6 {
            a[(ETA + i, NU + i)] = 1.0;
        }
        let mc = -(self.m_inv * self.c);
        let md = -(self.m_inv * self.d);
        for i in 0..6 {
            for j in 0..6 {
                a[(NU + i, ETA + j)] = mc[(i, j)];
                a[(NU + i, NU + j)] = md[(i, j)];
            }
        }
        // Memory columns: unit responses of derivative() and force() give A_r, B_r, C_r.
        let m = self.memory.n_states();
        let mut x = vec![0.0; m];
        let mut dx = vec![0.0; m];
        for k in 0..m {
            x.iter_mut().for_each(|v| *v = 0.0);
            x[k] = 1.0;
            self.memory.derivative(&x, &[0.0; 6], &mut dx);
            for (r, v) in dx.iter().enumerate() {
                a[(MEMORY + r, MEMORY + k)] = *v;
            }
            let mu = Vector6::from(self.memory.force(&x));
            let acc = -(self.m_inv * mu);
            for i in 0..6 {
                a[(NU + i, MEMORY + k)] = acc[i];
            }
        }
        x.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..6 {
            let mut nu = [0.0; 6];
            nu[j] = 1.0;
            self.memory.derivative(&x, &nu, &mut dx);
            for (r, v) in dx.iter().enumerate() {
                a[(MEMORY + r, NU + j)] = *v;
            }
        }
        a.complex_eigenvalues().iter().copied().collect()
    }

    /// Refuses a step the integrator cannot keep stable.
    pub fn check_step(&self, dt: f64) -> Result<(), HullError> {
        let fastest = *self
            .fastest_mode
            .get_or_init(|| self.linear_modes().iter().map(|l| l.norm()).fold(0.0, f64::max));
        if fastest * dt >= RK4_LIMIT {
            return Err(HullError::Unstable {
                dt,
                fastest,
                limit: RK4_LIMIT / fastest,
            });
        }
        Ok(())
    }
}

/// Scratch space for one RK4 step, so the loop allocates nothing.
#[derive(Debug, Clone)]
pub struct Rk4 {
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
}

impl Rk4 {
    /// Scratch space for a state vector of `n` entries.
    pub fn new(n: usize) -> Self {
        Self {
            k: std::array::from_fn(|_| vec![0.0; n]),
            tmp: vec![0.0; n],
        }
    }

    /// First stage of a step: ẏ at (t, y) under τ, kept for [`Rk4::complete`]; returns ν̇ at t
    /// (the acceleration the IMUs and the truth channels record at this instant).
    pub fn first_stage(
        &mut self,
        hull: &Hull,
        loads: &mut WaveLoads,
        tau: &[f64; 6],
        t: f64,
        y: &[f64],
    ) -> [f64; 6] {
        hull.derivative(t, y, loads, tau, &mut self.k[0])
    }

    /// Completes the step from t to t + h begun by [`Rk4::first_stage`] at the same (t, y, τ),
    /// with τ held over the step (zero-order hold of the thrust).
    pub fn complete(
        &mut self,
        hull: &Hull,
        loads: &mut WaveLoads,
        tau: &[f64; 6],
        t: f64,
        h: f64,
        y: &mut [f64],
    ) {
        let n = y.len();
        let [k1, k2, k3, k4] = &mut self.k;
        for i in 0..n {
            self.tmp[i] = y[i] + 0.5 * h * k1[i];
        }
        hull.derivative(t + 0.5 * h, &self.tmp, loads, tau, k2);
        for i in 0..n {
            self.tmp[i] = y[i] + 0.5 * h * k2[i];
        }
        hull.derivative(t + 0.5 * h, &self.tmp, loads, tau, k3);
        for i in 0..n {
            self.tmp[i] = y[i] + h * k3[i];
        }
        hull.derivative(t + h, &self.tmp, loads, tau, k4);
        for i in 0..n {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}
