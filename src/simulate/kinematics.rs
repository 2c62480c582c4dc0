//! Kinematics with zyx Euler angles (thesis section 4.1.3; Fossen 2011 ch. 2).

use nalgebra::{Matrix3, Vector3};

/// Rotation from {b} to {n}, R_b^n(Θ) = R_z(ψ) R_y(θ) R_x(φ) (thesis eq. 3).
pub fn rotation(phi: f64, theta: f64, psi: f64) -> Matrix3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    Matrix3::new(
        cp * ct,
        -sp * cf + cp * st * sf,
        sp * sf + cp * cf * st,
        sp * ct,
        cp * cf + sf * st * sp,
        -cp * sf + st * sp * cf,
        -st,
        ct * sf,
        ct * cf,
    )
}

/// T_Θ(Θ), mapping body angular velocity to Euler angle rates (thesis eq. 4). Singular at
/// θ = ±90°, which a floating vessel never reaches.
pub fn euler_rate_matrix(phi: f64, theta: f64) -> Matrix3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (ct, tt) = (theta.cos(), theta.tan());
    Matrix3::new(1.0, sf * tt, cf * tt, 0.0, cf, -sf, 0.0, sf / ct, cf / ct)
}

/// The skew-symmetric matrix S(ω) with S(a) b = a × b (thesis eq. 5).
pub fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// η̇ = J(η) ν: position rates in {n} and Euler angle rates from body velocities (eq. 2–4),
/// with each angle's sine and cosine taken once.
pub fn eta_dot(eta: &[f64; 6], nu: &[f64; 6]) -> [f64; 6] {
    let (sf, cf) = eta[3].sin_cos();
    let (st, ct) = eta[4].sin_cos();
    let (sp, cp) = eta[5].sin_cos();
    let (u, v, w) = (nu[0], nu[1], nu[2]);
    let (p, q, r) = (nu[3], nu[4], nu[5]);
    let tt = st / ct;
    [
        cp * ct * u + (-sp * cf + cp * st * sf) * v + (sp * sf + cp * cf * st) * w,
        sp * ct * u + (cp * cf + sf * st * sp) * v + (-cp * sf + st * sp * cf) * w,
        -st * u + ct * sf * v + ct * cf * w,
        p + sf * tt * q + cf * tt * r,
        cf * q - sf * r,
        sf / ct * q + cf / ct * r,
    ]
}

/// Wraps an angle \[rad\] into [−π, π): π itself becomes −π. The one wrap of the crate: the DP
/// (thesis section 5) wraps its heading errors and headings with it, and the recorded η_d and
/// η̂ headings (`/dp/guidance`, `/dp/observer`) carry its −π. In floating point an angle a
/// rounding error below an odd multiple of −π can come out as π itself.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_is_orthonormal_and_composes_zyx() {
        let (phi, theta, psi) = (0.3, -0.2, 1.1);
        let r = rotation(phi, theta, psi);
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
        assert!((r.determinant() - 1.0).abs() < 1e-14);
        let rx = rotation(phi, 0.0, 0.0);
        let ry = rotation(0.0, theta, 0.0);
        let rz = rotation(0.0, 0.0, psi);
        assert!((rz * ry * rx - r).norm() < 1e-14);
    }

    #[test]
    fn euler_rates_integrate_the_rotation() {
        // d/dt R = R S(ω) (thesis, below eq. 4): check by finite differences along Θ̇ = T(Θ) ω.
        let (phi, theta, psi) = (0.2, 0.1, -0.4);
        let w = Vector3::new(0.05, -0.03, 0.02);
        let rates = euler_rate_matrix(phi, theta) * w;
        let h = 1e-6;
        let r1 = rotation(phi + h * rates.x, theta + h * rates.y, psi + h * rates.z);
        let r0 = rotation(phi - h * rates.x, theta - h * rates.y, psi - h * rates.z);
        let dr = (r1 - r0) / (2.0 * h);
        assert!((dr - rotation(phi, theta, psi) * skew(&w)).norm() < 1e-8);
    }

    #[test]
    fn eta_dot_is_j_times_nu() {
        let eta = [1.0, 2.0, 0.1, 0.2, -0.15, 2.4];
        let nu = [0.3, -0.2, 0.05, 0.01, 0.02, -0.03];
        let p = rotation(eta[3], eta[4], eta[5]) * Vector3::new(nu[0], nu[1], nu[2]);
        let a = euler_rate_matrix(eta[3], eta[4]) * Vector3::new(nu[3], nu[4], nu[5]);
        let d = eta_dot(&eta, &nu);
        for (x, y) in d.iter().zip([p.x, p.y, p.z, a.x, a.y, a.z]) {
            assert!((x - y).abs() < 1e-15);
        }
    }

    #[test]
    fn wrap_keeps_angles_in_the_half_open_interval() {
        use std::f64::consts::{PI, TAU};
        assert_eq!(wrap_angle(PI), -PI);
        assert_eq!(wrap_angle(-PI), -PI);
        assert!((wrap_angle(3.0 * PI).abs() - PI).abs() < 1e-12);
        assert!((wrap_angle(-0.1) + 0.1).abs() < 1e-15);
        assert!((wrap_angle(7.0) - (7.0 - TAU)).abs() < 1e-12);
        assert!((wrap_angle(-7.0) - (TAU - 7.0)).abs() < 1e-12);
        for k in -1000..1000 {
            let w = wrap_angle(0.01 * k as f64);
            assert!((-PI..=PI).contains(&w), "{k}: {w}");
        }
    }
}
