//! IMU model (thesis eq. 35): specific force at the lever arm and angular velocity, in the
//! sensor frame, with noise, constant bias and bias random walk.

use crate::text::FieldError;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::kinematics::{rotation, skew};

/// Noise and bias of one IMU (per axis of the sensor frame).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuNoise {
    /// White noise standard deviation of each gyro sample [rad/s].
    #[serde(default)]
    pub gyro_std_rad_s: [f64; 3],
    /// White noise standard deviation of each accelerometer sample [m/s²].
    #[serde(default)]
    pub accel_std_m_s2: [f64; 3],
    /// Constant gyro bias [rad/s].
    #[serde(default)]
    pub gyro_bias_rad_s: [f64; 3],
    /// Constant accelerometer bias [m/s²].
    #[serde(default)]
    pub accel_bias_m_s2: [f64; 3],
    /// Gyro bias random walk [rad/s per √s].
    #[serde(default)]
    pub gyro_bias_walk: [f64; 3],
    /// Accelerometer bias random walk [m/s² per √s].
    #[serde(default)]
    pub accel_bias_walk: [f64; 3],
}

impl ImuNoise {
    /// Section 9.1.2 of the reference thesis: gyro std [0.0026, 0.0027, 0.0025]·π/180 rad/s,
    /// accelerometer std [0.001887, 0.0005518, 0.0008167] m/s² (no bias values are given there).
    pub fn thesis() -> Self {
        let d = std::f64::consts::PI / 180.0;
        Self {
            gyro_std_rad_s: [0.0026 * d, 0.0027 * d, 0.0025 * d],
            accel_std_m_s2: [0.001887, 0.0005518, 0.0008167],
            ..Self::default()
        }
    }

    /// True when the IMU has neither noise nor bias (the default).
    pub fn is_silent(&self) -> bool {
        *self == Self::default()
    }
}

/// One IMU of a rig.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuSpec {
    /// Name of the IMU, unique in the rig (letters, digits, '-' or '_'); its channel is `/imu/<id>`.
    pub id: String,
    /// Lever arm l from CO to the sensor in {b} \[m\].
    pub position_m: [f64; 3],
    /// Orientation of {s} relative to {b}: zyx Euler angles φ, θ, ψ \[deg\] (as Table 10).
    pub orientation_deg: [f64; 3],
    /// Sample rate \[Hz\]; the case's IMU rate when absent.
    pub rate_hz: Option<f64>,
    /// Noise and bias of the sensor (none in the rig file's default).
    pub noise: ImuNoise,
    /// How the mounted sensor differs from this nominal description (simulation only: the
    /// recording's rig.json gives the nominal rig, as a lab's rig file would).
    pub errors: Option<SensorErrors>,
}

/// The errors of one mounted IMU beyond its noise: where and how it really sits, how it scales
/// and couples its axes, and how its samples arrive.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorErrors {
    /// True position − nominal position, in {b} \[m\].
    pub lever_m: [f64; 3],
    /// Rotation of the true sensor frame from the nominal one, zyx Euler angles \[deg\].
    pub misalignment_deg: [f64; 3],
    /// Scale-factor error per accelerometer axis (0.01 reads 1 % high).
    pub accel_scale: [f64; 3],
    /// Scale-factor error per gyro axis.
    pub gyro_scale: [f64; 3],
    /// Cross-axis sensitivity of the accelerometer: entries xy, xz, yx, yz, zx, zy of the
    /// sensitivity matrix S = I + diag(scale) + cross (IEEE Std 1293-1998 §10 model).
    pub accel_cross_axis: [f64; 6],
    /// Cross-axis sensitivity of the gyro, the same layout.
    pub gyro_cross_axis: [f64; 6],
    /// Standard deviation of the error of each sample's timestamp \[s\] (clipped to ±0.4 of the
    /// sample period, so that timestamps stay in order).
    pub timestamp_jitter_s: f64,
    /// Probability that a sample is lost.
    pub dropout: f64,
    /// Mean number of short gaps per minute (a Poisson process).
    pub gaps_per_minute: f64,
    /// Longest gap \[s\]: the time between the samples either side of it, uniform between two
    /// sample periods (one sample lost) and this.
    pub max_gap_s: f64,
}

impl SensorErrors {
    /// True when the sensor sits, scales and samples exactly as described (every error zero).
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }

    /// S = I + diag(scale) + cross-axis terms.
    fn sensitivity(scale: &[f64; 3], cross: &[f64; 6]) -> Matrix3<f64> {
        let [xy, xz, yx, yz, zx, zy] = *cross;
        Matrix3::new(
            1.0 + scale[0],
            xy,
            xz, //
            yx,
            1.0 + scale[1],
            yz, //
            zx,
            zy,
            1.0 + scale[2],
        )
    }

    /// Whether any sample can be lost, delayed or early.
    pub fn affects_timing(&self) -> bool {
        self.timestamp_jitter_s > 0.0 || self.dropout > 0.0 || self.gaps_per_minute > 0.0
    }

    /// Checks the values; the error names the field.
    pub fn validate(&self, at: &str) -> Result<(), FieldError> {
        let all = self
            .lever_m
            .iter()
            .chain(&self.misalignment_deg)
            .chain(&self.accel_scale)
            .chain(&self.gyro_scale)
            .chain(&self.accel_cross_axis)
            .chain(&self.gyro_cross_axis);
        if all.clone().any(|v| !v.is_finite()) {
            return Err(FieldError::new(
                format!("{at}.errors"),
                "every value must be finite",
            ));
        }
        if self
            .accel_scale
            .iter()
            .chain(&self.gyro_scale)
            .any(|s| *s <= -0.5)
        {
            return Err(FieldError::new(
                format!("{at}.errors"),
                "a scale-factor error must be above −0.5",
            ));
        }
        for (name, v, max) in [
            ("timestamp_jitter_s", self.timestamp_jitter_s, 0.01),
            ("dropout", self.dropout, 0.5),
            ("gaps_per_minute", self.gaps_per_minute, 60.0),
            ("max_gap_s", self.max_gap_s, 10.0),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(FieldError::new(
                    format!("{at}.errors.{name}"),
                    format!("{v} must be in [0, {max}]"),
                ));
            }
        }
        Ok(())
    }
}

impl ImuSpec {
    /// R_s^b: rotation from the sensor frame to {b}.
    pub fn sensor_to_body(&self) -> Matrix3<f64> {
        let [a, b, c] = self.orientation_deg.map(f64::to_radians);
        rotation(a, b, c)
    }

    /// The nominal lever arm l from CO to the sensor in {b} \[m\].
    pub fn lever(&self) -> Vector3<f64> {
        Vector3::from(self.position_m)
    }
}

/// The IMUs on a vessel. In JSON (case files, campaign files, a recording's `rig.json`) it is
/// the one rig file of [`crate::convert::rig`], of which it takes the IMUs' geometry, rate,
/// noise and errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    try_from = "crate::convert::rig::RigFile",
    into = "crate::convert::rig::RigFile"
)]
pub struct Rig {
    /// The IMUs, in the rig file's order.
    pub imus: Vec<ImuSpec>,
}

impl Rig {
    /// The four IMUs of the lab (reference thesis Table 10; mm converted to m).
    pub fn thesis_table_10() -> Self {
        let imu = |id: &str, p: [f64; 3], o: [f64; 3]| ImuSpec {
            id: id.into(),
            position_m: p.map(|mm| mm * 1e-3),
            orientation_deg: o,
            rate_hz: None,
            noise: ImuNoise::default(),
            errors: None,
        };
        Self {
            imus: vec![
                imu("imu1", [-244.0, 184.0, 82.0], [180.0, 0.0, 0.0]),
                imu("imu2", [-950.0, -130.0, 0.0], [180.0, -17.5, 6.5]),
                imu("imu3", [740.0, 130.0, 82.0], [180.0, 0.0, 180.0]),
                imu("imu4", [450.0, -160.0, 82.0], [180.0, 0.0, 180.0]),
            ],
        }
    }

    /// The rig as described, without the mounting and timing errors of the simulated sensors.
    pub fn nominal(&self) -> Self {
        let mut r = self.clone();
        for imu in &mut r.imus {
            imu.errors = None;
        }
        r
    }

    /// The same rig with every IMU's noise set.
    pub fn with_noise(mut self, noise: ImuNoise) -> Self {
        for imu in &mut self.imus {
            imu.noise = noise;
        }
        self
    }

    /// Checks ids and numbers; the error names the IMU and field.
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.imus.is_empty() {
            return Err(FieldError::new("rig", "no IMUs"));
        }
        for (k, imu) in self.imus.iter().enumerate() {
            if imu.id.is_empty()
                || !imu
                    .id
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-".contains(c))
            {
                return Err(FieldError::new(
                    format!("rig.imus[{k}].id"),
                    format!("{:?} must be letters, digits, '-' or '_'", imu.id),
                ));
            }
            if self.imus[..k].iter().any(|o| o.id == imu.id) {
                return Err(FieldError::new(
                    format!("rig.imus[{k}].id"),
                    format!("{:?} is used twice", imu.id),
                ));
            }
            let all = imu.position_m.iter().chain(&imu.orientation_deg);
            if all.clone().any(|v| !v.is_finite()) {
                return Err(FieldError::new(
                    format!("rig.imus[{k}] ({})", imu.id),
                    "position and orientation must be finite",
                ));
            }
            if let Some(r) = imu.rate_hz {
                if !(r.is_finite() && r > 0.0) {
                    return Err(FieldError::new(
                        format!("rig.imus[{k}].rate_hz ({})", imu.id),
                        "must be positive",
                    ));
                }
            }
            if let Some(e) = &imu.errors {
                e.validate(&format!("rig.imus[{k}] ({})", imu.id))?;
            }
        }
        Ok(())
    }

    /// Whether all IMU positions lie in one plane (or on a line), within `tol` metres: then the
    /// 12-unknown fusion of the thesis (eq. 43–44) cannot separate the accelerations.
    pub fn coplanar(&self, tol: f64) -> bool {
        let p: Vec<Vector3<f64>> = self.imus.iter().map(ImuSpec::lever).collect();
        if p.len() < 4 {
            return true;
        }
        let c = p.iter().sum::<Vector3<f64>>() / p.len() as f64;
        let mut m = Matrix3::zeros();
        for q in &p {
            let d = q - c;
            m += d * d.transpose();
        }
        // The smallest principal spread of the points: RMS distance from the best-fit plane.
        let smallest = m.symmetric_eigenvalues().min().max(0.0);
        (smallest / p.len() as f64).sqrt() < tol
    }
}

/// Earth's rotation rate [rad/s] (thesis section 4.1.1).
pub const EARTH_RATE: f64 = 7.2921e-5;

/// The earth's angular velocity in NED at latitude μ: Ω (cos μ, 0, −sin μ) (Fossen 2011 §2.1).
pub fn earth_rate_ned(latitude: f64) -> Vector3<f64> {
    Vector3::new(EARTH_RATE * latitude.cos(), 0.0, -EARTH_RATE * latitude.sin())
}

/// Specific force at lever arm l in {b} (thesis eq. 35 without the earth-rate terms):
/// f = v̇ + ω×v + ω×(ω×l) + ω̇×l − R_n^b g^n, with g^n = (0, 0, g) in NED.
pub fn specific_force_body(
    eta: &[f64; 6],
    nu: &[f64; 6],
    nu_dot: &[f64; 6],
    lever: &Vector3<f64>,
    g: f64,
) -> Vector3<f64> {
    specific_force_at(&StepMotion::new(eta, nu, nu_dot, g), lever)
}

/// The motion of one instant with the attitude terms every IMU shares, computed once.
#[derive(Debug, Clone, Copy)]
pub struct StepMotion {
    /// η: position in {n} \[m\] and zyx Euler angles φ, θ, ψ \[rad\] of CO.
    pub eta: [f64; 6],
    /// ν: linear [m/s] and angular [rad/s] velocity of CO in {b}.
    pub nu: [f64; 6],
    /// ν̇: time derivative of ν [m/s², rad/s²].
    pub nu_dot: [f64; 6],
    /// R_n^b: rotation from NED to {b} (the transpose of eq. 4's R(Θ)).
    pub r_nb: Matrix3<f64>,
    /// Gravity in {b}, R_n^b g^n with g^n = (0, 0, g).
    pub gravity_b: Vector3<f64>,
}

impl StepMotion {
    /// The motion (η, ν, ν̇) under gravity g [m/s²], with R_n^b and gravity in {b} computed.
    pub fn new(eta: &[f64; 6], nu: &[f64; 6], nu_dot: &[f64; 6], g: f64) -> Self {
        let r_nb = rotation(eta[3], eta[4], eta[5]).transpose();
        Self {
            eta: *eta,
            nu: *nu,
            nu_dot: *nu_dot,
            r_nb,
            gravity_b: r_nb * Vector3::new(0.0, 0.0, g),
        }
    }
}

/// [`specific_force_body`] for a motion whose attitude terms are already computed.
pub fn specific_force_at(m: &StepMotion, lever: &Vector3<f64>) -> Vector3<f64> {
    let (nu, nu_dot) = (&m.nu, &m.nu_dot);
    let v = Vector3::new(nu[0], nu[1], nu[2]);
    let w = Vector3::new(nu[3], nu[4], nu[5]);
    let v_dot = Vector3::new(nu_dot[0], nu_dot[1], nu_dot[2]);
    let w_dot = Vector3::new(nu_dot[3], nu_dot[4], nu_dot[5]);
    let a_co = v_dot + w.cross(&v); // eq. 32
    a_co + w.cross(&w.cross(lever)) + skew(&w_dot) * lever - m.gravity_b
}

/// Acceleration of CO in {b} with gravity removed, a = v̇ + ω×v (eq. 32): what fusion estimates.
pub fn co_acceleration(nu: &[f64; 6], nu_dot: &[f64; 6]) -> Vector3<f64> {
    let v = Vector3::new(nu[0], nu[1], nu[2]);
    let w = Vector3::new(nu[3], nu[4], nu[5]);
    Vector3::new(nu_dot[0], nu_dot[1], nu_dot[2]) + w.cross(&v)
}

/// A sample as the IMU reports it in {s}: angular velocity [rad/s], specific force [m/s²].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Angular velocity in {s} [rad/s].
    pub angular_velocity: Vector3<f64>,
    /// Specific force in {s} [m/s²] (a sensor aligned with {b}, at rest, reads (0, 0, −g)).
    pub specific_force: Vector3<f64>,
}

/// One IMU with its bias state, sampling the vessel's motion.
#[derive(Debug, Clone)]
pub struct ImuModel {
    /// The IMU as described, with its noise and mounting errors.
    pub spec: ImuSpec,
    /// R_b^s of the sensor as mounted (the nominal orientation turned by any misalignment).
    body_to_sensor: Matrix3<f64>,
    /// The lever arm as mounted (nominal plus any error).
    lever: Vector3<f64>,
    /// Sensitivity matrices of accelerometer and gyro, when not the identity.
    sensitivity: Option<(Matrix3<f64>, Matrix3<f64>)>,
    gyro_bias: Vector3<f64>,
    accel_bias: Vector3<f64>,
}

impl ImuModel {
    /// The IMU as mounted (orientation, lever arm and sensitivity with its errors), its bias
    /// starting at the constant bias of its noise.
    pub fn new(spec: ImuSpec) -> Self {
        let (mut body_to_sensor, mut lever) = (spec.sensor_to_body().transpose(), spec.lever());
        let mut sensitivity = None;
        if let Some(e) = &spec.errors {
            // R_s^b(true) = R_s^b(nominal) R(misalignment): the small rotation is of the
            // sensor frame about its own axes.
            let [a, b, c] = e.misalignment_deg.map(f64::to_radians);
            body_to_sensor = (spec.sensor_to_body() * rotation(a, b, c)).transpose();
            lever += Vector3::from(e.lever_m);
            let s = (
                SensorErrors::sensitivity(&e.accel_scale, &e.accel_cross_axis),
                SensorErrors::sensitivity(&e.gyro_scale, &e.gyro_cross_axis),
            );
            sensitivity = (s != (Matrix3::identity(), Matrix3::identity())).then_some(s);
        }
        Self {
            body_to_sensor,
            lever,
            sensitivity,
            gyro_bias: Vector3::from(spec.noise.gyro_bias_rad_s),
            accel_bias: Vector3::from(spec.noise.accel_bias_m_s2),
            spec,
        }
    }

    /// The exact (noise-free) reading for the motion (η, ν, ν̇). With the earth's rate ω_ie (in
    /// NED) the gyro also reads it, and the accelerometer the Coriolis term 2 ω_ie × (v + ω × l)
    /// of eq. 35 (the centripetal part is in the local gravity g).
    pub fn ideal(
        &self,
        eta: &[f64; 6],
        nu: &[f64; 6],
        nu_dot: &[f64; 6],
        g: f64,
        earth: Option<&Vector3<f64>>,
    ) -> ImuSample {
        self.ideal_at(&StepMotion::new(eta, nu, nu_dot, g), earth)
    }

    /// [`Self::ideal`] for a motion whose attitude terms are computed once for every IMU.
    pub fn ideal_at(&self, m: &StepMotion, earth: Option<&Vector3<f64>>) -> ImuSample {
        let nu = &m.nu;
        let mut f_b = specific_force_at(m, &self.lever);
        let mut w_b = Vector3::new(nu[3], nu[4], nu[5]);
        if let Some(w_ie) = earth {
            let w_ie_b = m.r_nb * w_ie;
            let v_s = Vector3::new(nu[0], nu[1], nu[2]) + w_b.cross(&self.lever);
            f_b += 2.0 * w_ie_b.cross(&v_s);
            w_b += w_ie_b;
        }
        let mut f_s = self.body_to_sensor * f_b;
        let mut w_s = self.body_to_sensor * w_b;
        if let Some((s_acc, s_gyro)) = &self.sensitivity {
            f_s = s_acc * f_s;
            w_s = s_gyro * w_s;
        }
        ImuSample {
            angular_velocity: w_s,
            specific_force: f_s,
        }
    }

    /// A reading with bias and white noise; advances the bias random walk by `dt` \[s\] after.
    #[allow(clippy::too_many_arguments)]
    pub fn sample<R: Rng>(
        &mut self,
        eta: &[f64; 6],
        nu: &[f64; 6],
        nu_dot: &[f64; 6],
        g: f64,
        earth: Option<&Vector3<f64>>,
        dt: f64,
        rng: &mut R,
    ) -> ImuSample {
        self.sample_at(&StepMotion::new(eta, nu, nu_dot, g), earth, dt, rng)
    }

    /// [`Self::sample`] for a motion whose attitude terms are computed once for every IMU.
    pub fn sample_at<R: Rng>(
        &mut self,
        m: &StepMotion,
        earth: Option<&Vector3<f64>>,
        dt: f64,
        rng: &mut R,
    ) -> ImuSample {
        let mut s = self.ideal_at(m, earth);
        let n = self.spec.noise;
        if n.is_silent() {
            return s;
        }
        let mut gauss = || rng.sample::<f64, _>(StandardNormal);
        for k in 0..3 {
            s.angular_velocity[k] += self.gyro_bias[k] + n.gyro_std_rad_s[k] * gauss();
            s.specific_force[k] += self.accel_bias[k] + n.accel_std_m_s2[k] * gauss();
        }
        let sq = dt.sqrt();
        for k in 0..3 {
            self.gyro_bias[k] += n.gyro_bias_walk[k] * sq * gauss();
            self.accel_bias[k] += n.accel_bias_walk[k] * sq * gauss();
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::kinematics::{euler_rate_matrix, rotation};
    use rand::SeedableRng;

    const G: f64 = 9.81;

    #[test]
    fn at_rest_an_imu_reads_gravity() {
        // Level and still: f^b = −R_n^b g = (0, 0, −g). Table 10's IMUs are mounted upside down
        // (φ = 180°), so their z axis points up and reads +g.
        let rig = Rig::thesis_table_10();
        for spec in rig.imus {
            let m = ImuModel::new(spec.clone());
            let s = m.ideal(&[0.0; 6], &[0.0; 6], &[0.0; 6], G, None);
            assert!((s.specific_force.norm() - G).abs() < 1e-12, "{}", spec.id);
            assert!(s.angular_velocity.norm() < 1e-15);
            if spec.orientation_deg[1] == 0.0 {
                assert!(
                    (s.specific_force.z - G).abs() < 1e-12,
                    "{}: {:?}",
                    spec.id,
                    s.specific_force
                );
            }
        }
    }

    /// A smooth prescribed rigid-body motion: η(t) with every DOF moving.
    fn eta_at(t: f64) -> [f64; 6] {
        [
            0.02 * (0.7 * t).sin(),
            -0.01 * (0.9 * t).cos(),
            0.015 * (5.0 * t).sin(),
            0.04 * (4.3 * t + 0.2).sin(),
            0.03 * (5.5 * t - 0.4).cos(),
            0.1 + 0.02 * (0.5 * t).sin(),
        ]
    }

    /// ν from η̇ = J(η) ν, with η̇ by central differences.
    fn nu_at(t: f64) -> [f64; 6] {
        let h = 1e-5;
        let (e1, e0, e) = (eta_at(t + h), eta_at(t - h), eta_at(t));
        let d: Vec<f64> = (0..6).map(|i| (e1[i] - e0[i]) / (2.0 * h)).collect();
        let r = rotation(e[3], e[4], e[5]);
        let v = r.transpose() * Vector3::new(d[0], d[1], d[2]);
        let w = euler_rate_matrix(e[3], e[4]).try_inverse().unwrap() * Vector3::new(d[3], d[4], d[5]);
        [v.x, v.y, v.z, w.x, w.y, w.z]
    }

    #[test]
    fn the_model_equals_the_second_derivative_of_the_sensor_position_plus_gravity() {
        // p_s = p + R(Θ) l (eq. 23); f^b = R_n^b (p̈_s − g^n) must equal eq. 35. Both sides are
        // computed by central differences with steps 1e-3 s (for p̈) and 1e-5 s (for ν, ν̇);
        // truncation errors are O(h²)·|d⁴p/dt⁴| ≈ 1e-6·0.02·5⁴ ≈ 1e-5 m/s², round-off about
        // 1e-16·0.02/1e-6 ≈ 2e-12: a tolerance of 1e-4 m/s² (1e-5 g) is ample and still sharp.
        let lever = Vector3::new(0.74, 0.13, 0.082);
        for &t in &[0.3, 1.7, 4.2] {
            let p_s = |t: f64| {
                let e = eta_at(t);
                Vector3::new(e[0], e[1], e[2]) + rotation(e[3], e[4], e[5]) * lever
            };
            let h = 1e-3;
            let p_dd = (p_s(t + h) - 2.0 * p_s(t) + p_s(t - h)) / (h * h);
            let e = eta_at(t);
            let expected = rotation(e[3], e[4], e[5]).transpose() * (p_dd - Vector3::new(0.0, 0.0, G));
            let hd = 1e-5;
            let (n1, n0) = (nu_at(t + hd), nu_at(t - hd));
            let nu_dot: [f64; 6] = std::array::from_fn(|i| (n1[i] - n0[i]) / (2.0 * hd));
            let model = specific_force_body(&e, &nu_at(t), &nu_dot, &lever, G);
            assert!(
                (model - expected).norm() < 1e-4,
                "t={t}: {model:?} vs {expected:?}"
            );
        }
    }

    #[test]
    fn noise_has_the_configured_spread() {
        // 20 000 samples: the sample std of a Gaussian is within 3·σ/√(2n) ≈ 1.5 % of σ.
        let spec = ImuSpec {
            noise: ImuNoise::thesis(),
            ..Rig::thesis_table_10().imus[0].clone()
        };
        let mut m = ImuModel::new(spec);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let ideal = m.ideal(&[0.0; 6], &[0.0; 6], &[0.0; 6], G, None);
        let n = 20_000;
        let mut sum2 = [0.0; 3];
        for _ in 0..n {
            let s = m.sample(&[0.0; 6], &[0.0; 6], &[0.0; 6], G, None, 0.01, &mut rng);
            for (k, acc) in sum2.iter_mut().enumerate() {
                *acc += (s.specific_force[k] - ideal.specific_force[k]).powi(2);
            }
        }
        let want = ImuNoise::thesis().accel_std_m_s2;
        for k in 0..3 {
            let std = (sum2[k] / n as f64).sqrt();
            assert!(
                (std / want[k] - 1.0).abs() < 0.015,
                "axis {k}: {std} vs {}",
                want[k]
            );
        }
    }

    #[test]
    fn a_still_gyro_reads_the_earth_rate() {
        // At rest at 63.4° N (Trondheim) a level gyro reads Ω(cos μ, 0, −sin μ) in NED: about
        // 15°/h in all, 13.4°/h of it vertical. Table 10's IMU 1 is upside down (φ = 180°), so
        // its y and z axes read the opposite sign.
        let lat = 63.4f64.to_radians();
        let m = ImuModel::new(Rig::thesis_table_10().imus[0].clone());
        let s = m.ideal(&[0.0; 6], &[0.0; 6], &[0.0; 6], G, Some(&earth_rate_ned(lat)));
        assert!((s.angular_velocity.norm() - EARTH_RATE).abs() < 1e-15);
        assert!((s.angular_velocity.x - EARTH_RATE * lat.cos()).abs() < 1e-15);
        assert!((s.angular_velocity.z - EARTH_RATE * lat.sin()).abs() < 1e-15);
        // Still, the Coriolis term vanishes: the accelerometer still reads g.
        assert!((s.specific_force.norm() - G).abs() < 1e-12);
    }

    #[test]
    fn table_10_is_not_coplanar_but_a_flat_rig_is() {
        let rig = Rig::thesis_table_10();
        assert!(!rig.coplanar(0.01));
        let mut flat = rig.clone();
        for imu in &mut flat.imus {
            imu.position_m[2] = 0.05;
        }
        assert!(flat.coplanar(1e-6));
        let mut dup = rig;
        dup.imus[1].id = "imu1".into();
        let e = dup.validate().unwrap_err();
        assert!(
            e.field == "rig.imus[1].id" && e.problem.contains("used twice"),
            "{e}"
        );
    }
}
