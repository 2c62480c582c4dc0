//! IMU fusion: from specific forces and angular velocities of IMUs at known lever arms to the
//! linear and angular acceleration of CO. Two methods:
//!
//! - [`ThesisFusion`]: the reference thesis' z = W(l)† ξ with 12 unknowns
//!   z = col(a, α, ω̄), ω̄ the six products of ω (eq. 36–51, after Zappa et al. 2001). Needs four
//!   or more IMUs not all in one plane; the gyros are not used.
//! - [`GyroAided`]: ω from the gyros, so the centripetal term ω×(ω×l) is known; weighted least
//!   squares for the six unknowns (a, α) from every accelerometer axis and, as three more rows,
//!   the angular acceleration differentiated from the gyros. Each row is weighted by the inverse
//!   variance of its noise.
//!
//! Both take the specific forces already rotated into {b} (`f_i = R_s^b f_s`) and the gravity
//! vector in {b}, ḡ^b = R_n^b (0, 0, g), so ξ_i = f_i + ḡ^b (eq. 42).

use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, Vector3};
use thiserror::Error;

use crate::simulate::kinematics::skew;

/// Why a fusion cannot be built for a rig.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FusionError {
    /// The rig has fewer IMUs than the method needs (four for `thesis`, two for `gyro-aided`).
    #[error("the {method} fusion needs at least {needed} IMUs; the rig has {found}{hint}")]
    TooFew {
        /// The method's name.
        method: &'static str,
        /// The IMUs it needs.
        needed: usize,
        /// The IMUs the rig has.
        found: usize,
        /// Why, and what else would do, appended to the message.
        hint: &'static str,
    },
    /// W(l) of the thesis' fusion is ill-conditioned (cond > 10⁸): the IMUs lie in one plane.
    #[error(
        "the IMUs {ids} are coplanar (cond(W) = {cond:.3e}): the 12-unknown fusion of eq. 43-44 needs \
         at least one IMU out of the plane of the others; move one IMU off the plane or fuse gyro-aided"
    )]
    Coplanar {
        /// The IMUs' ids, comma-separated.
        ids: String,
        /// cond(W(l)).
        cond: f64,
    },
    /// The whitened gyro-aided design matrix is ill-conditioned (cond > 10⁸) or its normal
    /// equations are singular.
    #[error("the IMU geometry leaves the accelerations undetermined (cond = {cond:.3e}); {hint}")]
    Degenerate {
        /// cond of the whitened design matrix W^½A.
        cond: f64,
        /// What is wrong.
        hint: &'static str,
    },
}

/// The fusion method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Eq. 36–51 of the reference thesis (12 unknowns, gyros unused).
    Thesis,
    /// Gyro-aided weighted least squares (6 unknowns).
    GyroAided,
}

impl Method {
    /// The name in reports, output messages and on the command line: `thesis` or `gyro-aided`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Thesis => "thesis",
            Method::GyroAided => "gyro-aided",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "thesis" => Ok(Method::Thesis),
            "gyro-aided" => Ok(Method::GyroAided),
            _ => Err(format!("unknown fusion method {s:?} (thesis or gyro-aided)")),
        }
    }
}

/// H(l) of eq. 39: ω×(ω×l) = H(l) ω̄ with ω̄ = (ωx², ωy², ωz², ωxωy, ωxωz, ωyωz) (eq. 38).
pub fn h_matrix(l: &Vector3<f64>) -> SMatrix<f64, 3, 6> {
    let (x, y, z) = (l.x, l.y, l.z);
    SMatrix::<f64, 3, 6>::from_row_slice(&[
        0.0, -x, -x, y, z, 0.0, //
        -y, 0.0, -y, x, 0.0, z, //
        -z, -z, 0.0, 0.0, x, y,
    ])
}

/// ω̄ of eq. 38.
pub fn omega_bar(w: &Vector3<f64>) -> [f64; 6] {
    [w.x * w.x, w.y * w.y, w.z * w.z, w.x * w.y, w.x * w.z, w.y * w.z]
}

/// W_l of eq. 40: [I, −S(l), H(l)], so ξ_l = W_l z (eq. 41).
pub fn w_block(l: &Vector3<f64>) -> SMatrix<f64, 3, 12> {
    let mut w = SMatrix::<f64, 3, 12>::zeros();
    w.fixed_view_mut::<3, 3>(0, 0).copy_from(&Matrix3::identity());
    w.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(l)));
    w.fixed_view_mut::<3, 6>(0, 6).copy_from(&h_matrix(l));
    w
}

/// Ratio of the largest to the smallest singular value (∞ for a rank-deficient matrix).
fn condition_number(m: &DMatrix<f64>) -> f64 {
    let sv = m.clone().svd(false, false).singular_values;
    let max = sv.max();
    let min = sv.min();
    if min <= max * 1e-12 {
        f64::INFINITY
    } else {
        max / min
    }
}

/// One fused sample in {b}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fused {
    /// Linear acceleration of CO, gravity removed [m/s²].
    pub a: Vector3<f64>,
    /// Angular acceleration [rad/s²].
    pub alpha: Vector3<f64>,
}

/// The thesis' fusion (eq. 43–44): z = W(l)† ξ.
#[derive(Debug, Clone)]
pub struct ThesisFusion {
    levers: Vec<Vector3<f64>>,
    pinv: DMatrix<f64>,
    /// cond(W(l)).
    pub cond: f64,
}

impl ThesisFusion {
    /// W(l) for IMUs `ids` at lever arms `levers` from CO in {b} \[m\], and its pseudo-inverse;
    /// fails for fewer than four IMUs or for coplanar ones.
    pub fn new(ids: &[String], levers: &[Vector3<f64>]) -> Result<Self, FusionError> {
        if levers.len() < 4 {
            return Err(FusionError::TooFew {
                method: "thesis",
                needed: 4,
                found: levers.len(),
                hint: " (12 unknowns, 3 equations per IMU); the gyro-aided fusion needs 2",
            });
        }
        let n = levers.len();
        let mut w = DMatrix::zeros(3 * n, 12);
        for (i, l) in levers.iter().enumerate() {
            w.view_mut((3 * i, 0), (3, 12)).copy_from(&w_block(l));
        }
        let cond = condition_number(&w);
        if cond > 1e8 {
            return Err(FusionError::Coplanar {
                ids: ids.join(", "),
                cond,
            });
        }
        let pinv = w.clone().pseudo_inverse(1e-12).expect("SVD of a finite matrix");
        Ok(Self {
            levers: levers.to_vec(),
            pinv,
            cond,
        })
    }

    /// z = W† ξ with ξ_i = f_i + ḡ^b (eq. 46 without the bias, removed beforehand), and the
    /// residual ξ_i − W_i z of each IMU (zero for exactly four IMUs: W is square).
    pub fn solve(&self, f: &[Vector3<f64>], g_b: &Vector3<f64>, residual: &mut [Vector3<f64>]) -> Fused {
        let n = self.levers.len();
        let xi = DVector::from_iterator(3 * n, f.iter().flat_map(|v| <[f64; 3]>::from(v + g_b)));
        let z = &self.pinv * &xi;
        for (i, l) in self.levers.iter().enumerate() {
            let pred = w_block(l) * SMatrix::<f64, 12, 1>::from_iterator(z.iter().copied());
            residual[i] = Vector3::new(xi[3 * i], xi[3 * i + 1], xi[3 * i + 2]) - pred;
        }
        Fused {
            a: Vector3::new(z[0], z[1], z[2]),
            alpha: Vector3::new(z[3], z[4], z[5]),
        }
    }
}

/// Noise of the rows of the gyro-aided fit.
#[derive(Debug, Clone, PartialEq)]
pub struct RowNoise {
    /// Per IMU: covariance of its specific force in {b} [(m/s²)²].
    pub accel_cov_b: Vec<Matrix3<f64>>,
    /// Standard deviation of the gyro-derived angular acceleration, per {b} axis [rad/s²];
    /// `None` leaves those rows out (α from the accelerometers only).
    pub alpha_std: Option<Vector3<f64>>,
}

/// Gyro-aided weighted least squares for x = (a, α).
#[derive(Debug, Clone)]
pub struct GyroAided {
    levers: Vec<Vector3<f64>>,
    /// x = K col(y_1 … y_N, α_gyro): the weighted least-squares gain (AᵀWA)⁻¹AᵀW.
    gain: DMatrix<f64>,
    with_alpha_rows: bool,
    /// cond of the whitened design matrix W^½A.
    pub cond: f64,
}

impl GyroAided {
    /// The weighted least-squares gain for IMUs at lever arms `levers` from CO in {b} \[m\] with
    /// row noise `noise` (`ids` is not used); fails for fewer than two IMUs or a degenerate
    /// geometry.
    pub fn new(ids: &[String], levers: &[Vector3<f64>], noise: &RowNoise) -> Result<Self, FusionError> {
        let _ = ids;
        if levers.len() < 2 {
            return Err(FusionError::TooFew {
                method: "gyro-aided",
                needed: 2,
                found: levers.len(),
                hint: " (with one IMU nothing is redundant, so its errors cannot be seen)",
            });
        }
        let n = levers.len();
        let extra = if noise.alpha_std.is_some() { 3 } else { 0 };
        let rows = 3 * n + extra;
        let mut a = DMatrix::zeros(rows, 6);
        let mut whiten = DMatrix::zeros(rows, rows);
        for (i, l) in levers.iter().enumerate() {
            // y_i = f_i + ḡ − ω×(ω×l_i) = a + α×l_i = [I, −S(l_i)] (a, α)  (eq. 37 with ω known).
            a.view_mut((3 * i, 0), (3, 3)).copy_from(&Matrix3::identity());
            a.view_mut((3 * i, 3), (3, 3)).copy_from(&(-skew(l)));
            let inv_sqrt = inverse_sqrt_spd(&noise.accel_cov_b[i]);
            whiten.view_mut((3 * i, 3 * i), (3, 3)).copy_from(&inv_sqrt);
        }
        if let Some(s) = noise.alpha_std {
            a.view_mut((3 * n, 3), (3, 3)).copy_from(&Matrix3::identity());
            for k in 0..3 {
                whiten[(3 * n + k, 3 * n + k)] = 1.0 / s[k];
            }
        }
        let wa = &whiten * &a;
        let cond = condition_number(&wa);
        if cond > 1e8 {
            return Err(FusionError::Degenerate {
                cond,
                hint: "with the gyro rows left out, the IMUs must not lie on one line",
            });
        }
        let normal = wa.transpose() * &wa;
        let inv = normal.try_inverse().ok_or(FusionError::Degenerate {
            cond,
            hint: "the normal equations are singular",
        })?;
        let gain = inv * wa.transpose() * &whiten;
        Ok(Self {
            levers: levers.to_vec(),
            gain,
            with_alpha_rows: extra > 0,
            cond,
        })
    }

    /// Solves for (a, α) given each IMU's specific force in {b}, the angular velocity ω and the
    /// gyro-derived α (ignored when built without those rows); writes each IMU's residual
    /// y_i − (a + α×l_i).
    pub fn solve(
        &self,
        f: &[Vector3<f64>],
        g_b: &Vector3<f64>,
        omega: &Vector3<f64>,
        alpha_gyro: &Vector3<f64>,
        residual: &mut [Vector3<f64>],
    ) -> Fused {
        let n = self.levers.len();
        let rows = 3 * n + if self.with_alpha_rows { 3 } else { 0 };
        let mut y = DVector::zeros(rows);
        for (i, l) in self.levers.iter().enumerate() {
            let yi = f[i] + g_b - omega.cross(&omega.cross(l));
            y.fixed_rows_mut::<3>(3 * i).copy_from(&yi);
        }
        if self.with_alpha_rows {
            y.fixed_rows_mut::<3>(3 * n).copy_from(alpha_gyro);
        }
        let x = &self.gain * &y;
        let a = Vector3::new(x[0], x[1], x[2]);
        let alpha = Vector3::new(x[3], x[4], x[5]);
        for (i, l) in self.levers.iter().enumerate() {
            residual[i] = y.fixed_rows::<3>(3 * i) - (a + alpha.cross(l));
        }
        Fused { a, alpha }
    }
}

/// M^{−½} of a symmetric positive definite matrix (by its eigen-decomposition).
fn inverse_sqrt_spd(m: &Matrix3<f64>) -> Matrix3<f64> {
    let e = m.symmetric_eigen();
    let d = Matrix3::from_diagonal(&e.eigenvalues.map(|v| 1.0 / v.max(1e-30).sqrt()));
    e.eigenvectors * d * e.eigenvectors.transpose()
}

/// Gravity in {b}: ḡ^b = R_n^b (0, 0, g) = g (−sin θ, cos θ sin φ, cos θ cos φ) (Fossen 2011,
/// eq. 2.18 transposed, yaw drops out).
pub fn gravity_body(phi: f64, theta: f64, g: f64) -> Vector3<f64> {
    Vector3::new(-theta.sin(), theta.cos() * phi.sin(), theta.cos() * phi.cos()) * g
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::imu::Rig;

    fn table_10() -> (Vec<String>, Vec<Vector3<f64>>) {
        let rig = Rig::thesis_table_10();
        (
            rig.imus.iter().map(|i| i.id.clone()).collect(),
            rig.imus.iter().map(|i| i.lever()).collect(),
        )
    }

    /// Exact specific forces in {b} for a rigid body (eq. 35 without the earth's rate).
    fn forces(
        levers: &[Vector3<f64>],
        a: &Vector3<f64>,
        al: &Vector3<f64>,
        w: &Vector3<f64>,
        g_b: &Vector3<f64>,
    ) -> Vec<Vector3<f64>> {
        levers
            .iter()
            .map(|l| a + w.cross(&w.cross(l)) + al.cross(l) - g_b)
            .collect()
    }

    #[test]
    fn h_matrix_is_the_centripetal_term() {
        let l = Vector3::new(0.3, -0.2, 0.08);
        let w = Vector3::new(0.05, -0.11, 0.02);
        let lhs = h_matrix(&l) * SMatrix::<f64, 6, 1>::from(omega_bar(&w));
        assert!((lhs - w.cross(&w.cross(&l))).norm() < 1e-15);
    }

    #[test]
    fn both_methods_invert_an_exact_rigid_body_motion() {
        let (ids, levers) = table_10();
        let a = Vector3::new(0.01, -0.03, 0.2);
        let al = Vector3::new(0.15, -0.08, 0.01);
        let w = Vector3::new(0.04, 0.06, -0.01);
        let g_b = gravity_body(0.02, -0.01, 9.81);
        let f = forces(&levers, &a, &al, &w, &g_b);
        let mut r = vec![Vector3::zeros(); 4];
        let thesis = ThesisFusion::new(&ids, &levers).unwrap();
        let x = thesis.solve(&f, &g_b, &mut r);
        assert!((x.a - a).norm() < 1e-9 && (x.alpha - al).norm() < 1e-9, "{x:?}");
        let noise = RowNoise {
            accel_cov_b: vec![Matrix3::identity() * 1e-6; 4],
            alpha_std: Some(Vector3::repeat(3e-4)),
        };
        let aided = GyroAided::new(&ids, &levers, &noise).unwrap();
        let x = aided.solve(&f, &g_b, &w, &al, &mut r);
        assert!((x.a - a).norm() < 1e-12 && (x.alpha - al).norm() < 1e-12, "{x:?}");
        assert!(r.iter().all(|v| v.norm() < 1e-12));
    }

    #[test]
    fn degenerate_rigs_are_refused_with_the_reason() {
        let (ids, mut levers) = table_10();
        for l in &mut levers {
            l.z = 0.08; // all four in one plane
        }
        let e = ThesisFusion::new(&ids, &levers).unwrap_err();
        assert!(matches!(e, FusionError::Coplanar { .. }), "{e}");
        assert!(e.to_string().contains("gyro-aided"));
        let e = ThesisFusion::new(&ids[..3], &levers[..3]).unwrap_err();
        assert!(e.to_string().contains("at least 4"), "{e}");
        let noise = RowNoise {
            accel_cov_b: vec![Matrix3::identity(); 4],
            alpha_std: None,
        };
        // Collinear IMUs without the gyro rows: α about their line is unobservable.
        let line: Vec<_> = (0..3).map(|k| Vector3::new(k as f64 * 0.3, 0.0, 0.0)).collect();
        assert!(GyroAided::new(&ids[..3], &line, &noise).is_err());
        // With the gyro rows it is determined.
        let noise = RowNoise {
            accel_cov_b: vec![Matrix3::identity(); 3],
            alpha_std: Some(Vector3::repeat(1.0)),
        };
        assert!(GyroAided::new(&ids[..3], &line, &noise).is_ok());
        assert!(GyroAided::new(&ids[..1], &line[..1], &noise).is_err());
    }

    #[test]
    fn the_table_10_rig_is_well_conditioned_for_both() {
        let (ids, levers) = table_10();
        let thesis = ThesisFusion::new(&ids, &levers).unwrap();
        // Table 10 spans 1.7 m × 0.34 m × 0.08 m: the small height makes W(l) ill-conditioned
        // but invertible; the gyro-aided fit depends far less on it.
        let noise = RowNoise {
            accel_cov_b: vec![Matrix3::identity(); 4],
            alpha_std: None,
        };
        let aided = GyroAided::new(&ids, &levers, &noise).unwrap();
        assert!(
            thesis.cond.is_finite() && aided.cond < thesis.cond,
            "{} {}",
            thesis.cond,
            aided.cond
        );
    }

    #[test]
    fn a_wrong_sign_shows_in_that_imus_residual() {
        let (ids, levers) = table_10();
        let a = Vector3::new(0.05, 0.1, 0.2);
        let al = Vector3::new(0.1, 0.05, 0.0);
        let w = Vector3::new(0.03, 0.02, 0.0);
        let g_b = gravity_body(0.0, 0.0, 9.81);
        let mut f = forces(&levers, &a, &al, &w, &g_b);
        f[2].y = -f[2].y;
        let noise = RowNoise {
            accel_cov_b: vec![Matrix3::identity() * 1e-6; 4],
            alpha_std: Some(Vector3::repeat(3e-4)),
        };
        let aided = GyroAided::new(&ids, &levers, &noise).unwrap();
        let mut r = vec![Vector3::zeros(); 4];
        aided.solve(&f, &g_b, &w, &al, &mut r);
        let worst = (0..4)
            .max_by(|&i, &j| r[i].norm().total_cmp(&r[j].norm()))
            .unwrap();
        assert_eq!(worst, 2, "{r:?}");
    }
}
