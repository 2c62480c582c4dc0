//! The vessel as an uncertain model: how one case's hull, hydrodynamics, sensors and DP tuning
//! deviate from the nominal data, and the distributions a campaign draws them from.
//!
//! Every deviation is a relative change (0 = the data as it is) unless its unit says otherwise,
//! so a case with every deviation at zero is exactly the nominal simulation. Matrices are
//! perturbed by congruence, M' = D M D with D = diag(√(1 + δᵢ)): entry (i, j) scales by
//! √((1 + δᵢ)(1 + δⱼ)), which keeps them symmetric and keeps positive definite mass and passive
//! radiation (Re K ≥ 0) what they are (Sylvester's law of inertia).

use crate::text::FieldError;
use nalgebra::{Complex, Matrix6};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::imu::{ImuNoise, SensorErrors};

/// How the force RAOs are read between the data's frequencies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RaoInterpolation {
    /// Real and imaginary parts linear in ω (and in heading): a value that changes sign between
    /// two frequencies passes through zero (a Froude–Krylov cancellation).
    #[default]
    ComplexLinear,
    /// Amplitude and phase linear in ω, the phase turning the shorter way between neighbours
    /// after the wave's travel along the hull (the part of the phase linear in k) is taken out;
    /// the travel is put back with the wave number of the frequency asked for.
    AmplitudePhase,
}

impl RaoInterpolation {
    /// True for [`RaoInterpolation::ComplexLinear`], the default.
    pub fn is_default(&self) -> bool {
        *self == Self::ComplexLinear
    }

    /// The scheme's name in case files and manifests (`complex-linear`, `amplitude-phase`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::ComplexLinear => "complex-linear",
            Self::AmplitudePhase => "amplitude-phase",
        }
    }
}

/// Deviations of one case's vessel from the data, relative (0 = as the data says).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VesselPerturbation {
    /// First-order excitation amplitude per DOF: |F| → (1 + δ)|F|.
    pub excitation_amplitude: [f64; 6],
    /// Phase added to the first-order excitation per DOF \[deg\].
    pub excitation_phase_deg: [f64; 6],
    /// Infinite-frequency added mass A∞ per DOF (congruence).
    pub added_mass: [f64; 6],
    /// Potential (radiation) damping per DOF: the fluid-memory kernel K (congruence). By
    /// Kramers–Kronig B(ω) and A(ω) − A∞ are one causal function, so both scale together.
    pub potential_damping: [f64; 6],
    /// Linear viscous damping Bv of the data per DOF (congruence).
    pub viscous_damping: [f64; 6],
    /// Total added roll damping at the calibration's reference roll velocity.
    pub roll_damping: f64,
    /// The quadratic part of the roll damping: −1 purely linear (the same equivalent damping at
    /// the reference roll velocity), 0 the calibration, +0.5 half as much again (the linear part
    /// shrinking to keep the equivalent damping, down to zero).
    pub roll_quadratic: f64,
    /// Transverse metacentric height GM_T (C44 = ρg∇GM_T).
    pub gm_transverse: f64,
    /// Longitudinal metacentric height GM_L (C55 = ρg∇GM_L).
    pub gm_longitudinal: f64,
    /// Rigid-body mass (the translational block of MRB and its coupling to rotation).
    pub mass: f64,
    /// Moments of inertia about x, y, z (radii of gyration squared).
    pub inertia: [f64; 3],
}

impl VesselPerturbation {
    /// True when the vessel is the data as it is.
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }

    /// The factor (1 + δ)·e^{iφ} on each DOF's force RAO.
    pub fn excitation_factors(&self) -> [Complex<f64>; 6] {
        std::array::from_fn(|j| {
            Complex::from_polar(
                1.0 + self.excitation_amplitude[j],
                self.excitation_phase_deg[j].to_radians(),
            )
        })
    }

    /// The diagonal of D for the rigid-body mass: mass on surge, sway, heave; inertia on roll,
    /// pitch, yaw.
    pub fn mass_factors(&self) -> [f64; 6] {
        let [ix, iy, iz] = self.inertia;
        [self.mass, self.mass, self.mass, ix, iy, iz]
    }

    /// Every relative change with the name of its field, for range checks and summaries.
    fn fields(&self) -> Vec<(String, f64)> {
        let mut v = Vec::new();
        let mut arr = |name: &str, a: &[f64]| {
            for (i, x) in a.iter().enumerate() {
                v.push((format!("{name}[{i}]"), *x));
            }
        };
        arr("excitation_amplitude", &self.excitation_amplitude);
        arr("added_mass", &self.added_mass);
        arr("potential_damping", &self.potential_damping);
        arr("viscous_damping", &self.viscous_damping);
        arr("inertia", &self.inertia);
        for (n, x) in [
            ("roll_damping", self.roll_damping),
            ("roll_quadratic", self.roll_quadratic),
            ("gm_transverse", self.gm_transverse),
            ("gm_longitudinal", self.gm_longitudinal),
            ("mass", self.mass),
        ] {
            v.push((n.into(), x));
        }
        v
    }

    /// Checks that every change keeps the quantity positive (δ > −0.9) and is finite; the
    /// error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (name, x) in self.fields() {
            if !x.is_finite() || x <= -0.9 && name != "roll_quadratic" {
                return Err(FieldError::new(
                    name,
                    format!("{x} must be a finite relative change above −0.9"),
                ));
            }
        }
        if !(-1.0..=10.0).contains(&self.roll_quadratic) {
            return Err(FieldError::new(
                "roll_quadratic",
                format!("{} must be in [−1 (purely linear), 10]", self.roll_quadratic),
            ));
        }
        if self.excitation_phase_deg.iter().any(|p| !p.is_finite()) {
            return Err(FieldError::new("excitation_phase_deg", "must be finite"));
        }
        Ok(())
    }
}

/// D M D with D = diag(√(1 + δ)): the congruence that scales entry (i, j) by √((1+δᵢ)(1+δⱼ)).
pub fn congruence(m: &Matrix6<f64>, delta: &[f64; 6]) -> Matrix6<f64> {
    let d = delta.map(|x| (1.0 + x).sqrt());
    Matrix6::from_fn(|i, j| m[(i, j)] * d[i] * d[j])
}

/// The factor of entry (i, j) under [`congruence`].
pub fn pair_factor(delta: &[f64; 6], i: usize, j: usize) -> f64 {
    ((1.0 + delta[i]) * (1.0 + delta[j])).sqrt()
}

/// DP tuning of one case relative to the default (1 = as tuned).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DpGains {
    /// Multiplier of the controller gains K₁ and K₂ (thesis eq. 64–93).
    pub controller: f64,
    /// Multiplier of the observer gains K₃ and K₄ (thesis eq. 94–99).
    pub observer: f64,
}

/// A distribution of one relative change: uniform on [−h, h] (a number), uniform on [lo, hi]
/// (a pair), or outside a range: |δ| uniform on [from, to] with a random sign (for test sets
/// beyond what a model was trained on).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Spread {
    /// Uniform on [−h, h]; 0 draws nothing.
    HalfWidth(f64),
    /// Uniform on [lo, hi].
    Range([f64; 2]),
    /// |δ| uniform on [beyond, to], the sign + or − with equal odds.
    Beyond {
        /// Smallest |δ| drawn (≥ 0).
        beyond: f64,
        /// Largest |δ| drawn (≥ 0).
        to: f64,
    },
}

impl Spread {
    /// No change (half-width 0): every spread's default.
    pub const NONE: Self = Self::HalfWidth(0.0);

    /// One draw. A zero half-width draws nothing, so that a spread left at zero never moves
    /// the random stream.
    pub fn draw<R: Rng>(&self, rng: &mut R) -> f64 {
        match *self {
            Self::HalfWidth(0.0) => 0.0,
            Self::HalfWidth(h) => rng.random_range(-h.abs()..=h.abs()),
            Self::Range([lo, hi]) if lo == hi => lo,
            Self::Range([lo, hi]) => rng.random_range(lo.min(hi)..=lo.max(hi)),
            Self::Beyond { beyond, to } => {
                let m = if beyond == to {
                    beyond
                } else {
                    rng.random_range(beyond.min(to)..=beyond.max(to))
                };
                if rng.random_bool(0.5) {
                    m
                } else {
                    -m
                }
            }
        }
    }

    /// `N` independent draws, in order.
    pub fn draw_each<const N: usize, R: Rng>(&self, rng: &mut R) -> [f64; N] {
        std::array::from_fn(|_| self.draw(rng))
    }

    /// The widest change this spread can draw.
    pub fn widest(&self) -> f64 {
        match *self {
            Self::HalfWidth(h) => h.abs(),
            Self::Range([lo, hi]) => lo.abs().max(hi.abs()),
            Self::Beyond { beyond, to } => beyond.abs().max(to.abs()),
        }
    }

    fn check(&self, name: &str) -> Result<(), FieldError> {
        // The width too must be finite: a uniform draw over [−1e308, 1e308] overflows.
        let ok = match *self {
            Self::HalfWidth(h) => (2.0 * h).is_finite(),
            Self::Range([lo, hi]) => (hi - lo).is_finite(),
            Self::Beyond { beyond, to } => (to - beyond).is_finite() && beyond >= 0.0 && to >= 0.0,
        };
        if ok {
            Ok(())
        } else {
            Err(FieldError::new(
                format!("uncertainty.{name}"),
                "must be finite, with a finite width (and non-negative for beyond/to)",
            ))
        }
    }
}

fn spread(h: f64) -> Spread {
    Spread::HalfWidth(h)
}

/// The distributions of the vessel's deviations in a campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VesselSpread {
    /// Relative change of the excitation amplitude |F|, each DOF drawn apart; default none,
    /// `robust` ±0.10.
    pub excitation_amplitude: Spread,
    /// Phase added to the excitation \[deg\], each DOF drawn apart; default none, `robust` ±10°.
    pub excitation_phase_deg: Spread,
    /// Relative change of A∞, each DOF drawn apart; default none, `robust` ±0.10.
    pub added_mass: Spread,
    /// Relative change of the fluid-memory kernel K (B(ω) and A(ω) − A∞), each DOF drawn
    /// apart; default none, `robust` ±0.20.
    pub potential_damping: Spread,
    /// Relative change of the viscous damping Bv, each DOF drawn apart; default none, `robust` ±0.50.
    pub viscous_damping: Spread,
    /// Relative change of the total added roll damping; default none, `robust` ±0.30.
    pub roll_damping: Spread,
    /// The quadratic part of the roll damping (−1 purely linear, 0 the calibration, see
    /// [`VesselPerturbation::roll_quadratic`]); default none, `robust` [−1, 0.5].
    pub roll_quadratic: Spread,
    /// Relative change of GM_T (C44); default none, `robust` ±0.10.
    pub gm_transverse: Spread,
    /// Relative change of GM_L (C55); default none, `robust` ±0.05.
    pub gm_longitudinal: Spread,
    /// Relative change of the rigid-body mass; default none, `robust` ±0.02.
    pub mass: Spread,
    /// Relative change of the moments of inertia about x, y, z, each drawn apart; default none,
    /// `robust` ±0.10.
    pub inertia: Spread,
    /// The interpolation schemes drawn from, equally likely.
    pub interpolation: Vec<RaoInterpolation>,
}

impl VesselSpread {
    /// Nothing uncertain.
    pub fn none() -> Self {
        Self {
            excitation_amplitude: Spread::NONE,
            excitation_phase_deg: Spread::NONE,
            added_mass: Spread::NONE,
            potential_damping: Spread::NONE,
            viscous_damping: Spread::NONE,
            roll_damping: Spread::NONE,
            roll_quadratic: Spread::NONE,
            gm_transverse: Spread::NONE,
            gm_longitudinal: Spread::NONE,
            mass: Spread::NONE,
            inertia: Spread::NONE,
            interpolation: vec![RaoInterpolation::ComplexLinear],
        }
    }

    /// The `robust` preset's ranges; docs/simulate.md gives the reason for each.
    pub fn robust() -> Self {
        Self {
            excitation_amplitude: spread(0.10),
            excitation_phase_deg: spread(10.0),
            added_mass: spread(0.10),
            potential_damping: spread(0.20),
            viscous_damping: spread(0.50),
            roll_damping: spread(0.30),
            roll_quadratic: Spread::Range([-1.0, 0.5]),
            gm_transverse: spread(0.10),
            gm_longitudinal: spread(0.05),
            mass: spread(0.02),
            inertia: spread(0.10),
            interpolation: vec![RaoInterpolation::ComplexLinear, RaoInterpolation::AmplitudePhase],
        }
    }

    fn check(&self) -> Result<(), FieldError> {
        for (n, s) in [
            ("excitation_amplitude", &self.excitation_amplitude),
            ("excitation_phase_deg", &self.excitation_phase_deg),
            ("added_mass", &self.added_mass),
            ("potential_damping", &self.potential_damping),
            ("viscous_damping", &self.viscous_damping),
            ("roll_damping", &self.roll_damping),
            ("roll_quadratic", &self.roll_quadratic),
            ("gm_transverse", &self.gm_transverse),
            ("gm_longitudinal", &self.gm_longitudinal),
            ("mass", &self.mass),
            ("inertia", &self.inertia),
        ] {
            s.check(&format!("vessel.{n}"))?;
        }
        if self.interpolation.is_empty() {
            return Err(FieldError::new(
                "uncertainty.vessel.interpolation",
                "name at least one scheme",
            ));
        }
        Ok(())
    }

    /// One vessel: each DOF of a per-DOF quantity is drawn independently.
    pub fn draw<R: Rng>(&self, rng: &mut R) -> (VesselPerturbation, RaoInterpolation) {
        let excitation_amplitude = self.excitation_amplitude.draw_each(rng);
        let excitation_phase_deg = self.excitation_phase_deg.draw_each(rng);
        let added_mass = self.added_mass.draw_each(rng);
        let potential_damping = self.potential_damping.draw_each(rng);
        let viscous_damping = self.viscous_damping.draw_each(rng);
        let p = VesselPerturbation {
            excitation_amplitude,
            excitation_phase_deg,
            added_mass,
            potential_damping,
            viscous_damping,
            roll_damping: self.roll_damping.draw(rng),
            roll_quadratic: self.roll_quadratic.draw(rng),
            gm_transverse: self.gm_transverse.draw(rng),
            gm_longitudinal: self.gm_longitudinal.draw(rng),
            mass: self.mass.draw(rng),
            inertia: self.inertia.draw_each(rng),
        };
        let scheme = if self.interpolation.len() == 1 {
            self.interpolation[0]
        } else {
            self.interpolation[rng.random_range(0..self.interpolation.len())]
        };
        (p, scheme)
    }
}

impl Default for VesselSpread {
    fn default() -> Self {
        Self::none()
    }
}

/// The distributions of the rig's and sensors' deviations in a campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpread {
    /// Error of each lever-arm component \[m\].
    pub lever_arm_m: Spread,
    /// Mounting misalignment about each axis \[deg\].
    pub misalignment_deg: Spread,
    /// Scale-factor error of each accelerometer and gyro axis.
    pub scale_factor: Spread,
    /// Cross-axis sensitivity of each off-diagonal pair.
    pub cross_axis: Spread,
    /// Range \[lo, hi\] of a multiplier of the thesis' noise levels (section 9.1.2), one draw per
    /// IMU; absent: the drawn sensor has no white noise (the case's own noise stays when no bias
    /// is drawn either).
    pub noise_scale: Option<[f64; 2]>,
    /// Standard deviation of the constant accelerometer bias [m/s²] (normal).
    pub accel_bias_std_m_s2: f64,
    /// Standard deviation of the constant gyro bias [deg/s] (normal).
    pub gyro_bias_std_deg_s: f64,
    /// Bias random walk of accelerometer [m/s² per √s] and gyro [rad/s per √s], uniform in [0, this].
    pub bias_walk: f64,
    /// IMU sample rates drawn from, equally likely \[Hz\] (one per case, every IMU alike).
    pub rates_hz: Vec<f64>,
    /// Timestamp jitter std \[s\], uniform in the range.
    pub timestamp_jitter_s: [f64; 2],
    /// Probability that one sample is dropped, uniform in the range.
    pub dropout: [f64; 2],
    /// Short gaps per minute (uniform in the range) and their longest length \[s\].
    pub gaps_per_minute: [f64; 2],
    /// Longest gap \[s\] of every IMU (not drawn); default 0, `robust` 0.08.
    pub max_gap_s: f64,
}

impl SensorSpread {
    /// Perfect sensors at the case's own rate.
    pub fn none() -> Self {
        Self {
            lever_arm_m: Spread::NONE,
            misalignment_deg: Spread::NONE,
            scale_factor: Spread::NONE,
            cross_axis: Spread::NONE,
            noise_scale: None,
            accel_bias_std_m_s2: 0.0,
            gyro_bias_std_deg_s: 0.0,
            bias_walk: 0.0,
            rates_hz: Vec::new(),
            timestamp_jitter_s: [0.0, 0.0],
            dropout: [0.0, 0.0],
            gaps_per_minute: [0.0, 0.0],
            max_gap_s: 0.0,
        }
    }

    /// The `robust` preset's ranges; docs/simulate.md gives the reason for each.
    pub fn robust() -> Self {
        Self {
            lever_arm_m: spread(0.01),
            misalignment_deg: spread(1.0),
            scale_factor: spread(0.01),
            cross_axis: spread(0.005),
            noise_scale: Some([0.5, 3.0]),
            accel_bias_std_m_s2: 0.01,
            gyro_bias_std_deg_s: 0.05,
            bias_walk: 2e-4,
            rates_hz: vec![20.0, 25.0, 50.0, 100.0],
            timestamp_jitter_s: [0.0, 0.002],
            dropout: [0.0, 0.01],
            gaps_per_minute: [0.0, 1.0],
            max_gap_s: 0.08,
        }
    }

    fn check(&self) -> Result<(), FieldError> {
        for (n, s) in [
            ("lever_arm_m", &self.lever_arm_m),
            ("misalignment_deg", &self.misalignment_deg),
            ("scale_factor", &self.scale_factor),
            ("cross_axis", &self.cross_axis),
        ] {
            s.check(&format!("sensors.{n}"))?;
        }
        let finite_range = |n: &str, r: [f64; 2], max: f64| {
            if r.iter().all(|v| v.is_finite() && (0.0..=max).contains(v)) && r[0] <= r[1] {
                Ok(())
            } else {
                Err(FieldError::new(
                    format!("uncertainty.sensors.{n}"),
                    format!("must be [lo, hi] with 0 ≤ lo ≤ hi ≤ {max}"),
                ))
            }
        };
        finite_range("timestamp_jitter_s", self.timestamp_jitter_s, 0.01)?;
        finite_range("dropout", self.dropout, 0.5)?;
        finite_range("gaps_per_minute", self.gaps_per_minute, 60.0)?;
        if let Some(r) = self.noise_scale {
            finite_range("noise_scale", r, 100.0)?;
        }
        for (n, v) in [
            ("accel_bias_std_m_s2", self.accel_bias_std_m_s2),
            ("gyro_bias_std_deg_s", self.gyro_bias_std_deg_s),
            ("bias_walk", self.bias_walk),
            ("max_gap_s", self.max_gap_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(FieldError::new(
                    format!("uncertainty.sensors.{n}"),
                    "must be a non-negative number",
                ));
            }
        }
        if self.rates_hz.iter().any(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(FieldError::new(
                "uncertainty.sensors.rates_hz",
                "rates must be positive",
            ));
        }
        Ok(())
    }

    /// The noise of one IMU: the thesis' white noise scaled, a normal constant bias and a bias
    /// walk.
    pub fn draw_noise<R: Rng>(&self, rng: &mut R) -> ImuNoise {
        let mut n = match self.noise_scale {
            Some(r) => {
                let s = Spread::Range(r).draw(rng);
                let t = ImuNoise::thesis();
                ImuNoise {
                    gyro_std_rad_s: t.gyro_std_rad_s.map(|v| v * s),
                    accel_std_m_s2: t.accel_std_m_s2.map(|v| v * s),
                    ..ImuNoise::default()
                }
            }
            None => ImuNoise::default(),
        };
        let walk = if self.bias_walk > 0.0 {
            rng.random_range(0.0..=self.bias_walk)
        } else {
            0.0
        };
        for k in 0..3 {
            if self.gyro_bias_std_deg_s > 0.0 {
                n.gyro_bias_rad_s[k] =
                    self.gyro_bias_std_deg_s.to_radians() * rng.sample::<f64, _>(StandardNormal);
            }
            if self.accel_bias_std_m_s2 > 0.0 {
                n.accel_bias_m_s2[k] = self.accel_bias_std_m_s2 * rng.sample::<f64, _>(StandardNormal);
            }
            n.gyro_bias_walk[k] = walk;
            n.accel_bias_walk[k] = walk;
        }
        n
    }

    /// The deterministic and timing errors of one IMU; None when all are zero.
    pub fn draw_errors<R: Rng>(&self, rng: &mut R) -> Option<SensorErrors> {
        let lever_m = self.lever_arm_m.draw_each(rng);
        let misalignment_deg = self.misalignment_deg.draw_each(rng);
        let accel_scale = self.scale_factor.draw_each(rng);
        let gyro_scale = self.scale_factor.draw_each(rng);
        let accel_cross_axis = self.cross_axis.draw_each(rng);
        let gyro_cross_axis = self.cross_axis.draw_each(rng);
        let e = SensorErrors {
            lever_m,
            misalignment_deg,
            accel_scale,
            gyro_scale,
            accel_cross_axis,
            gyro_cross_axis,
            timestamp_jitter_s: Spread::Range(self.timestamp_jitter_s).draw(rng),
            dropout: Spread::Range(self.dropout).draw(rng),
            gaps_per_minute: Spread::Range(self.gaps_per_minute).draw(rng),
            max_gap_s: self.max_gap_s,
        };
        (!e.is_zero()).then_some(e)
    }
}

impl Default for SensorSpread {
    fn default() -> Self {
        Self::none()
    }
}

/// Everything uncertain in a campaign: the vessel, the rig and sensors, the DP tuning.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UncertaintySpec {
    /// The vessel's deviations; default none (the data as it is, complex-linear RAOs).
    pub vessel: VesselSpread,
    /// The rig's and sensors' deviations; default none (the case's own sensors and rate).
    pub sensors: SensorSpread,
    /// Multipliers of the controller and observer gains, uniform in the range; none = as tuned.
    pub dp_gains: Option<[f64; 2]>,
}

impl UncertaintySpec {
    /// The `robust` preset's uncertainty.
    pub fn robust() -> Self {
        Self {
            vessel: VesselSpread::robust(),
            sensors: SensorSpread::robust(),
            dp_gains: Some([0.7, 1.4]),
        }
    }

    /// Checks every distribution; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.vessel.check()?;
        self.sensors.check()?;
        if let Some([lo, hi]) = self.dp_gains {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
                return Err(FieldError::new(
                    "uncertainty.dp_gains",
                    "must be [lo, hi] with 0 < lo ≤ hi",
                ));
            }
        }
        Ok(())
    }

    /// The DP gains of one case.
    pub fn draw_dp<R: Rng>(&self, rng: &mut R) -> Option<DpGains> {
        self.dp_gains.map(|r| DpGains {
            controller: Spread::Range(r).draw(rng),
            observer: Spread::Range(r).draw(rng),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn a_spread_too_wide_to_draw_from_is_refused() {
        // Each bound finite, the width not: the draw would overflow.
        for s in [
            Spread::HalfWidth(1e308),
            Spread::Range([-1e308, 1e308]),
            Spread::Beyond {
                beyond: 0.0,
                to: f64::INFINITY,
            },
        ] {
            assert!(
                s.check("x").unwrap_err().problem.contains("finite width"),
                "{s:?}"
            );
        }
        assert!(Spread::HalfWidth(0.2).check("x").is_ok());
    }

    #[test]
    fn draws_stay_in_their_ranges() {
        // Every drawn change lies within the spread that drew it, and the robust draws reach
        // both ends (2 000 draws of a uniform: the largest lies within 0.5 % of the end with
        // probability 1 − 0.995^2000 ≈ 1 − 4e-5).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let s = VesselSpread::robust();
        let mut widest = 0.0f64;
        let mut quad = (f64::MAX, f64::MIN);
        for _ in 0..2000 {
            let (p, _) = s.draw(&mut rng);
            p.validate().unwrap();
            for a in p.excitation_amplitude {
                assert!(a.abs() <= 0.10);
                widest = widest.max(a.abs());
            }
            assert!(p.potential_damping.iter().all(|x| x.abs() <= 0.2));
            assert!((-1.0..=0.5).contains(&p.roll_quadratic));
            quad = (quad.0.min(p.roll_quadratic), quad.1.max(p.roll_quadratic));
            assert!(p.gm_transverse.abs() <= 0.1 && p.mass.abs() <= 0.02);
        }
        assert!(widest > 0.0995, "{widest}");
        assert!(quad.0 < -0.99 && quad.1 > 0.49, "{quad:?}");
    }

    #[test]
    fn beyond_draws_lie_outside_the_training_range() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let s = Spread::Beyond { beyond: 0.2, to: 0.3 };
        let (mut neg, mut pos) = (0i32, 0i32);
        for _ in 0..1000 {
            let x = s.draw(&mut rng);
            assert!((0.2..=0.3).contains(&x.abs()), "{x}");
            if x < 0.0 {
                neg += 1
            } else {
                pos += 1
            }
        }
        // Binomial(1000, 1/2): 4 standard deviations is ±63.
        assert!((neg - pos).abs() < 126, "{neg} {pos}");
    }

    #[test]
    fn congruence_keeps_symmetry_and_scales_pairs() {
        let m = Matrix6::from_fn(|i, j| 1.0 + (i * j) as f64 + if i == j { 10.0 } else { 0.0 });
        let d = [0.1, -0.2, 0.0, 0.3, 0.05, -0.1];
        let c = congruence(&m, &d);
        for i in 0..6 {
            for j in 0..6 {
                assert!((c[(i, j)] - c[(j, i)]).abs() < 1e-12);
                assert!((c[(i, j)] - m[(i, j)] * pair_factor(&d, i, j)).abs() < 1e-12);
            }
            assert!((c[(i, i)] - m[(i, i)] * (1.0 + d[i])).abs() < 1e-12);
        }
        assert!(c.symmetric_eigenvalues().min() > 0.0);
    }

    #[test]
    fn zero_spreads_draw_nothing_and_move_no_stream() {
        // A campaign with every spread at zero gives nominal cases, and the stream after the
        // draw is where it was: nothing else of the case changes.
        let mut a = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut b = a.clone();
        let (p, scheme) = VesselSpread::none().draw(&mut a);
        assert!(p.is_zero() && scheme.is_default());
        assert!(SensorSpread::none().draw_errors(&mut a).is_none());
        assert_eq!(a.random::<u64>(), b.random::<u64>());
    }

    #[test]
    fn bad_perturbations_name_the_field() {
        let p = VesselPerturbation {
            gm_transverse: -0.95,
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "gm_transverse");
        let p = VesselPerturbation {
            roll_quadratic: -1.5,
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "roll_quadratic");
        let mut s = UncertaintySpec::robust();
        s.sensors.dropout = [0.2, 0.1];
        assert_eq!(s.validate().unwrap_err().field, "uncertainty.sensors.dropout");
    }
}
