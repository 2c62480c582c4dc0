//! Thrusters and allocation (eq. 100–101) of the DP system (the module documentation of `dp` gives the sources).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use std::f64::consts::PI;

use super::{all_positive, arr, finite, positive, v3, DpError};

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
    pub(super) columns: Vec<Vector3<f64>>,
    /// Row i of T† = Tᵀ (T Tᵀ)⁻¹, stored as a column vector.
    pub(super) pinv_rows: Vec<Vector3<f64>>,
    pub(super) k: Vec<f64>,
    pub(super) thrust_max: f64,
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
