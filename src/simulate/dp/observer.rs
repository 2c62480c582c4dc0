//! Observer (eq. 94) of the DP system (the module documentation of `dp` gives the sources).

use nalgebra::{Matrix3, Vector3};

use super::{rot, v3, wrap_angle, DpError, ObserverTuning};

/// Observer states: wave filter ξ (x_w1) and x_w2 (eq. 17), η̂, ν̂, b̂.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ObserverState {
    pub(super) xi: Vector3<f64>,
    pub(super) xw: Vector3<f64>,
    pub(super) eta: Vector3<f64>,
    pub(super) nu: Vector3<f64>,
    pub(super) b: Vector3<f64>,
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
pub(super) struct Observer {
    pub(super) omega0_sq: Vector3<f64>,
    pub(super) two_lambda_omega0: Vector3<f64>,
    pub(super) k1a: Vector3<f64>,
    pub(super) k1b: Vector3<f64>,
    pub(super) k2: Vector3<f64>,
    pub(super) k3: Vector3<f64>,
    pub(super) k4: Vector3<f64>,
    pub(super) inv_tb: Vector3<f64>,
    pub(super) m_inv: Matrix3<f64>,
    pub(super) d: Matrix3<f64>,
}

impl Observer {
    pub(super) fn new(t: &ObserverTuning, m: &Matrix3<f64>, d: &Matrix3<f64>) -> Result<Self, DpError> {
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
    pub(super) fn rhs(&self, x: &ObserverState, y: &Vector3<f64>, tau: &Vector3<f64>) -> ObserverState {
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
    pub(super) fn heun(
        &self,
        x: &ObserverState,
        y: &Vector3<f64>,
        tau: &Vector3<f64>,
        h: f64,
    ) -> ObserverState {
        let k1 = self.rhs(x, y, tau);
        let xp = x.axpy(h, &k1);
        let k2 = self.rhs(&xp, y, tau);
        let mut out = x.axpy(0.5 * h, &k1).axpy(0.5 * h, &k2);
        out.eta.z = wrap_angle(out.eta.z);
        out
    }
}
