//! Roll and pitch for removing gravity from the specific forces.
//!
//! Gravity enters every accelerometer as −ḡ^b = −R_n^b (0, 0, g); in sway and surge it is g·φ
//! and −g·θ to first order, as large as the wave-induced accelerations themselves, so the
//! attitude must be known. Two sources:
//! - the recording's pose (`/vessel/pose`, NED or basin frame, both z down), interpolated onto
//!   the IMU clock (cubic Hermite through the pose samples, Catmull-Rom tangents);
//! - the gyros: Θ̇ = T_Θ(Θ) ω (Fossen 2011 eq. 2.41) integrated by the trapezoidal rule, then
//!   its mean and linear trend removed (the integration constant and what is left of the gyro
//!   bias), and its slow part: a gyro bias that wanders (a random walk of the rate) integrates
//!   into an attitude error growing as t^{3/2}, so over a 20-minute record the detrended angle
//!   drifts by degrees and gravity leaks into every acceleration. The angle's centred moving
//!   mean over [`DRIFT_WINDOW_S`], taken twice (a triangular window; gain sinc²(f W), 2·10⁻⁴ at
//!   0.35 Hz, the low end of model-scale waves), is subtracted. The mean attitude (a static heel)
//!   is then unknown; its constant share of gravity is taken out by the accelerometer bias
//!   removal, which is exact to first order in the heel.
//!
//! The causal path uses a complementary filter instead (see [`Complementary`]).

use nalgebra::Vector3;

use super::filter::detrend;

/// Width \[s\] of the moving mean taken out of the gyro-integrated attitude: 60 s is 40 to 70
/// periods of model-scale waves (0.84–1.44 s); at full scale (periods × √90) it would take 10
/// minutes.
pub const DRIFT_WINDOW_S: f64 = 60.0;

/// Subtracts from `x` (sampled every `h` s) its slow part: a local straight line fitted over
/// [`DRIFT_WINDOW_S`] centred on each sample (clipped at the ends, where a centred mean would
/// be pulled off by the slope), taken twice. In the interior the line's value is the window's
/// mean, so the gain is sinc²(f W).
pub(crate) fn remove_drift(x: &mut [f64], h: f64) {
    let half = drift_half(h);
    let slow = local_line(&local_line(x, half), half);
    for (v, s) in x.iter_mut().zip(slow) {
        *v -= s;
    }
}

/// At each k, the least-squares line through x[k − half ..= k + half] (clipped) evaluated at
/// k, from running sums of x and j·x.
fn local_line(x: &[f64], half: usize) -> Vec<f64> {
    let n = x.len();
    let (mut sx, mut sjx) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    for (j, v) in x.iter().enumerate() {
        sx[j + 1] = sx[j] + v;
        sjx[j + 1] = sjx[j] + j as f64 * v;
    }
    (0..n)
        .map(|k| {
            let (lo, hi) = (k.saturating_sub(half), (k + half + 1).min(n));
            let m = (hi - lo) as f64;
            // Σ u and Σ u² of u = j − k over lo..hi, in closed form.
            let (a, b) = (lo as f64 - k as f64, (hi - 1) as f64 - k as f64);
            let su = (a + b) * m / 2.0;
            let suu = (b * (b + 1.0) * (2.0 * b + 1.0) - (a - 1.0) * a * (2.0 * a - 1.0)) / 6.0;
            let s_x = sx[hi] - sx[lo];
            let s_ux = sjx[hi] - sjx[lo] - k as f64 * s_x;
            let det = m * suu - su * su;
            if det.abs() < 1e-9 {
                s_x / m
            } else {
                (suu * s_x - su * s_ux) / det
            }
        })
        .collect()
}
use crate::simulate::kinematics::euler_rate_matrix;

/// Roll and pitch \[rad\] at the instants `clock` from poses at `t_ns` with zyx angles
/// `(phi, theta)`, by cubic Hermite interpolation; held at the first and last pose outside.
pub fn from_pose(t_ns: &[i64], angles: &[(f64, f64)], clock: &[i64]) -> Vec<(f64, f64)> {
    let n = t_ns.len();
    if n == 0 {
        return vec![(0.0, 0.0); clock.len()];
    }
    if n == 1 {
        return vec![angles[0]; clock.len()];
    }
    let tangent = |k: usize, pick: fn(&(f64, f64)) -> f64| {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        (pick(&angles[b]) - pick(&angles[a])) / (t_ns[b] - t_ns[a]) as f64
    };
    let mut j = 0usize;
    clock
        .iter()
        .map(|&t| {
            if t <= t_ns[0] {
                return angles[0];
            }
            if t >= t_ns[n - 1] {
                return angles[n - 1];
            }
            while t_ns[j + 1] < t {
                j += 1;
            }
            let h = (t_ns[j + 1] - t_ns[j]) as f64;
            let s = (t - t_ns[j]) as f64 / h;
            let hermite = |pick: fn(&(f64, f64)) -> f64| {
                let (p0, p1) = (pick(&angles[j]), pick(&angles[j + 1]));
                let (m0, m1) = (tangent(j, pick) * h, tangent(j + 1, pick) * h);
                let s2 = s * s;
                let s3 = s2 * s;
                (2.0 * s3 - 3.0 * s2 + 1.0) * p0
                    + (s3 - 2.0 * s2 + s) * m0
                    + (-2.0 * s3 + 3.0 * s2) * p1
                    + (s3 - s2) * m1
            };
            (hermite(|a| a.0), hermite(|a| a.1))
        })
        .collect()
}

/// Roll and pitch from the body angular velocity sampled every `h` seconds (trapezoidal
/// integration of Θ̇ = T_Θ(Θ) ω), detrended and its slow drift removed.
pub fn from_gyros(omega: &[Vector3<f64>], h: f64) -> Vec<(f64, f64)> {
    let n = omega.len();
    let mut phi = vec![0.0; n];
    let mut theta = vec![0.0; n];
    integrate_gyros(omega, h, &mut phi, &mut theta, 1);
    for x in [&mut phi, &mut theta] {
        detrend(x);
        remove_drift(x, h);
    }
    phi.into_iter().zip(theta).collect()
}

/// Continues the integral of Θ̇ = T_Θ(Θ) ω over `omega` from sample `from` on, the angles
/// before it given in `phi` and `theta`, by Heun's method: a trapezoid whose end slope uses the
/// predicted angles.
pub(crate) fn integrate_gyros(
    omega: &[Vector3<f64>],
    h: f64,
    phi: &mut [f64],
    theta: &mut [f64],
    from: usize,
) {
    let rate = |p: f64, t: f64, w: &Vector3<f64>| {
        let d = euler_rate_matrix(p, t) * w;
        (d.x, d.y)
    };
    for k in from.max(1)..omega.len() {
        let (dp0, dt0) = rate(phi[k - 1], theta[k - 1], &omega[k - 1]);
        let (pp, tp) = (phi[k - 1] + h * dp0, theta[k - 1] + h * dt0);
        let (dp1, dt1) = rate(pp, tp, &omega[k]);
        phi[k] = phi[k - 1] + 0.5 * h * (dp0 + dp1);
        theta[k] = theta[k - 1] + 0.5 * h * (dt0 + dt1);
    }
}

/// How far [`remove_drift`] reaches on each side of a sample \[samples\]: two moving lines of
/// half-width [`DRIFT_WINDOW_S`]/2.
pub(crate) fn drift_reach(h: f64) -> usize {
    2 * drift_half(h)
}

fn drift_half(h: f64) -> usize {
    ((DRIFT_WINDOW_S / h / 2.0).round() as usize).max(1)
}

/// Causal roll and pitch: gyro integration corrected towards the tilt of the mean specific
/// force with time constant `tau` (a first-order complementary filter; Mahony, Hamel & Pflimlin
/// 2008 in its simplest, Euler-angle form). The accelerometer tilt, φ_a = atan2(−f_y, −f_z),
/// θ_a = atan2(f_x, √(f_y² + f_z²)), is right on average when the vessel's mean acceleration is
/// zero, as in DP; the gyro carries the wave-frequency motion.
#[derive(Debug, Clone)]
pub struct Complementary {
    /// Time constant of the pull towards the accelerometer tilt \[s\].
    pub tau: f64,
    angles: Option<(f64, f64)>,
}

impl Complementary {
    /// A filter with time constant `tau` \[s\]; its first sample takes the accelerometer tilt.
    pub fn new(tau: f64) -> Self {
        Self { tau, angles: None }
    }

    /// Advances by `h` seconds with body rate `omega` and the specific force `f` at CO.
    pub fn push(&mut self, omega: &Vector3<f64>, f: &Vector3<f64>, h: f64) -> (f64, f64) {
        let tilt = ((-f.y).atan2(-f.z), f.x.atan2((f.y * f.y + f.z * f.z).sqrt()));
        let (p, t) = match self.angles {
            None => tilt,
            Some((p, t)) => {
                let d = euler_rate_matrix(p, t) * omega;
                let k = h / self.tau;
                (p + h * d.x + k * (tilt.0 - p), t + h * d.y + k * (tilt.1 - t))
            }
        };
        self.angles = Some((p, t));
        (p, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn pose_interpolation_follows_a_sine_to_third_order() {
        // 50 Hz poses of a 1 Hz roll: cubic Hermite error ~ (ωh)⁴/384·amplitude.
        let w = 2.0 * PI;
        let t_pose: Vec<i64> = (0..500).map(|k| k * 20_000_000).collect();
        let angles: Vec<(f64, f64)> = t_pose
            .iter()
            .map(|&t| (0.02 * (w * t as f64 * 1e-9).sin(), 0.0))
            .collect();
        let clock: Vec<i64> = (10..990).map(|k| k * 10_000_000 + 3_000_000).collect();
        let got = from_pose(&t_pose, &angles, &clock);
        let worst = clock
            .iter()
            .zip(&got)
            .map(|(&t, g)| (g.0 - 0.02 * (w * t as f64 * 1e-9).sin()).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.02 * 1e-3, "{worst}");
    }

    #[test]
    fn gyro_integration_recovers_a_coupled_roll_and_pitch() {
        // Prescribed φ(t), θ(t) (ψ fixed); ω = T_Θ⁻¹ Θ̇.
        let h = 0.01;
        let n = 4000;
        let ang = |t: f64| (0.03 * (4.0 * t).sin(), 0.02 * (5.0 * t + 1.0).sin());
        let dang = |t: f64| (0.12 * (4.0 * t).cos(), 0.1 * (5.0 * t + 1.0).cos());
        let omega: Vec<Vector3<f64>> = (0..n)
            .map(|k| {
                let t = k as f64 * h;
                let (p, th) = ang(t);
                let (dp, dt) = dang(t);
                euler_rate_matrix(p, th).try_inverse().unwrap() * Vector3::new(dp, dt, 0.0)
            })
            .collect();
        let got = from_gyros(&omega, h);
        let mut truth: Vec<(f64, f64)> = (0..n).map(|k| ang(k as f64 * h)).collect();
        let (mut p, mut t): (Vec<f64>, Vec<f64>) = truth.drain(..).unzip();
        for x in [&mut p, &mut t] {
            detrend(x);
            remove_drift(x, h);
        }
        let worst = (0..n)
            .map(|k| (got[k].0 - p[k]).abs().max((got[k].1 - t[k]).abs()))
            .fold(0.0, f64::max);
        // Heun's local error (ωh)³/12 per step over 4000 steps of a 0.03 rad signal.
        assert!(worst < 1e-5, "{worst}");
    }

    #[test]
    fn a_wandering_gyro_bias_does_not_tilt_a_long_record() {
        // 20 minutes at 20 Hz of roll 0.02 sin(5t) with a gyro bias walking 2e-4 rad/s per √s
        // (the robust preset's largest): integrated, the walk alone drifts by a good fraction of a
        // radian. After the drift removal the attitude error stays at the wave-band leak of the
        // walk: well under the 1e-3 rad that tilts 9.81 m/s² by 0.01 m/s².
        let (h, n): (f64, usize) = (0.05, 24_000);
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12345);
        let mut normal = || rng.sample::<f64, _>(rand_distr::StandardNormal);
        let mut bias = 0.0;
        let omega: Vec<Vector3<f64>> = (0..n)
            .map(|k| {
                bias += 2e-4 * h.sqrt() * normal();
                Vector3::new(0.1 * (5.0 * k as f64 * h).cos() + bias, 0.0, 0.0)
            })
            .collect();
        let rms = |got: &[(f64, f64)], from: usize| {
            let e: f64 = got
                .iter()
                .enumerate()
                .map(|(k, g)| (g.0 - 0.02 * (5.0 * (from + k) as f64 * h).sin()).powi(2))
                .sum();
            (e / got.len() as f64).sqrt()
        };
        let long = rms(&from_gyros(&omega, h), 0);
        // The same record cut into the 120-s records the models are trained on.
        let short = (0..10)
            .map(|c| rms(&from_gyros(&omega[c * 2400..(c + 1) * 2400], h), c * 2400).powi(2))
            .sum::<f64>()
            .sqrt()
            / 10f64.sqrt();
        // Detrending alone, as before: the integrated walk left in.
        let mut phi: Vec<f64> = omega
            .iter()
            .scan(0.0, |a, w| {
                *a += w.x * h;
                Some(*a)
            })
            .collect();
        detrend(&mut phi);
        let before = (phi
            .iter()
            .enumerate()
            .map(|(k, p)| (p - 0.02 * (5.0 * k as f64 * h).sin()).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
        println!("attitude RMS error: 20 min {long:.2e} rad, 120-s records {short:.2e}, detrended only {before:.2e}");
        assert!(
            long < 1.5 * short && long < 0.1 * before,
            "{long} {short} {before}"
        );
    }

    #[test]
    fn complementary_filter_settles_on_a_static_heel() {
        let g = 9.81;
        let (phi, theta) = (0.05_f64, -0.02_f64);
        let f = -Vector3::new(-theta.sin(), theta.cos() * phi.sin(), theta.cos() * phi.cos()) * g;
        let mut c = Complementary::new(5.0);
        let mut last = (0.0, 0.0);
        for _ in 0..1000 {
            last = c.push(&Vector3::zeros(), &f, 0.01);
        }
        assert!(
            (last.0 - phi).abs() < 1e-12 && (last.1 - theta).abs() < 1e-12,
            "{last:?}"
        );
    }
}
