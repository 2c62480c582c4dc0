//! Wave loads on the hull: first-order excitation from the force RAOs and, as an option, the
//! second-order mean drift, for a long-crested sea (thesis section 4.3; Faltinsen 1990 ch. 3, 5).
//!
//! Component i of the sea, ζᵢ = aᵢ cos(φᵢ) with φᵢ = ωᵢ t − kᵢ (N cos χ + E sin χ) + εᵢ taken at
//! the vessel's position (N, E), gives the force Fⱼ = aᵢ |Fⱼ(ωᵢ, β)| cos(φᵢ + arg Fⱼ(ωᵢ, β)) in
//! {b}, β = χ − ψ the relative direction (the phase convention the design notes establish).

use std::sync::Arc;

use nalgebra::Complex;

use super::vessel::{GridPoint, Vessel};
use super::waves::Sea;

/// One wave component as the hull sees it.
#[derive(Debug, Clone)]
struct Component {
    amplitude: f64,
    omega: f64,
    wave_number: f64,
    phase: f64,
    /// Where ω lies on the vessel's frequency grid (only covered components are kept).
    grid: GridPoint,
    /// Heading bracket [index] whose two columns are cached, and their RAO values.
    bracket: usize,
    lower: [Complex<f64>; 6],
    upper: [Complex<f64>; 6],
    drift_lower: [f64; 3],
    drift_upper: [f64; 3],
}

/// Excitation of one sea on one vessel.
#[derive(Debug, Clone)]
pub struct WaveLoads {
    vessel: Arc<Vessel>,
    direction: f64,
    components: Vec<Component>,
    with_drift: bool,
    phasors: Phasors,
    coverage: Coverage,
    /// cos χ and sin χ of the wave direction.
    dir_cos: f64,
    dir_sin: f64,
}

/// Cached phasors of the components, so that a Runge–Kutta step costs complex products rather
/// than a sine and cosine per component and stage (the step's times repeat: t, t + h/2 twice,
/// t + h, then t + h again as the next step's start).
#[derive(Debug, Clone, Default)]
struct Phasors {
    /// e^{i(ωt + ε)} at the two latest times asked for, the newest last.
    times: Vec<(f64, Vec<Complex<f64>>)>,
    /// e^{iωΔ} for the latest time step Δ between requests.
    step: f64,
    step_factors: Vec<Complex<f64>>,
    /// Products since the last exact evaluation (round-off grows linearly; reset every 256).
    chained: u32,
    /// e^{−ik·x₀} at the reference position x₀ along the wave direction.
    along_ref: Option<f64>,
    position: Vec<Complex<f64>>,
    k_max: f64,
}

/// Times closer than this are the same instant (RK4's t + h and the next step's t differ by
/// round-off only).
const SAME_TIME: f64 = 1e-9;
/// |k·Δx| below which e^{−ikΔx} is taken from its Taylor series to 4th order (error below
/// (kΔx)⁵/120 ≈ 3e-11).
const SMALL_PHASE: f64 = 0.02;

/// e^{−iθ} to 4th order in θ.
fn small_rotation(theta: f64) -> Complex<f64> {
    let t2 = theta * theta;
    Complex::new(1.0 - t2 * (0.5 - t2 / 24.0), -theta * (1.0 - t2 / 6.0))
}

impl Phasors {
    fn time(&mut self, components: &[Component], t: f64) -> &[Complex<f64>] {
        if let Some(i) = self.times.iter().position(|(ti, _)| (ti - t).abs() < SAME_TIME) {
            return &self.times[i].1;
        }
        // The slot to overwrite: the older of two (buffers are reused, nothing is allocated
        // once both exist).
        while self.times.len() < 2 {
            self.times
                .insert(0, (f64::NAN, vec![Complex::default(); components.len()]));
        }
        let (older, newer) = self.times.split_at_mut(1);
        let (old_slot, new_slot) = (&mut older[0], &newer[0]);
        let (tl, zl) = (new_slot.0, &new_slot.1);
        let chain = tl.is_finite() && t > tl && t - tl < 1.0 && self.chained < 256;
        if chain {
            let dt = t - tl;
            if (dt - self.step).abs() > 1e-12 || self.step_factors.len() != components.len() {
                self.step = dt;
                self.step_factors = components
                    .iter()
                    .map(|c| Complex::from_polar(1.0, c.omega * dt))
                    .collect();
            }
            self.chained += 1;
            for ((z, prev), f) in old_slot.1.iter_mut().zip(zl).zip(&self.step_factors) {
                *z = prev * f;
            }
        } else {
            self.chained = 0;
            for (z, c) in old_slot.1.iter_mut().zip(components) {
                // The amplitude rides in the phasor: recurrences keep its magnitude.
                *z = Complex::from_polar(c.amplitude, c.omega * t + c.phase);
            }
        }
        old_slot.0 = t;
        // Newest last.
        self.times.swap(0, 1);
        &self.times[1].1
    }

    /// The offset from the reference position, re-anchoring the reference when it grows large.
    fn position_offset(&mut self, components: &[Component], along: f64) -> f64 {
        if self.position.len() != components.len() {
            self.k_max = components.iter().map(|c| c.wave_number).fold(0.0, f64::max);
            self.along_ref = None;
        }
        match self.along_ref {
            Some(x0) if (along - x0).abs() * self.k_max < SMALL_PHASE => along - x0,
            _ => {
                self.along_ref = Some(along);
                self.position = components
                    .iter()
                    .map(|c| Complex::from_polar(1.0, -c.wave_number * along))
                    .collect();
                0.0
            }
        }
    }
}

/// What fraction of the sea the vessel data cannot excite.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Coverage {
    /// Components whose frequency lies outside the vessel data's range.
    pub outside: usize,
    pub total: usize,
    /// Their share of the sea's m0.
    pub energy_share: f64,
}

impl WaveLoads {
    /// Prepares the loads of `sea` on `vessel`; `with_drift` adds the mean drift (surge, sway, yaw).
    pub fn new(vessel: Arc<Vessel>, sea: &Sea, with_drift: bool) -> Self {
        let m0: f64 = sea.components.iter().map(|c| c.amplitude * c.amplitude).sum();
        let outside: Vec<_> = sea
            .components
            .iter()
            .filter(|c| vessel.frequency_point(c.omega).is_none())
            .collect();
        let coverage = Coverage {
            outside: outside.len(),
            total: sea.components.len(),
            energy_share: if m0 > 0.0 {
                outside.iter().map(|c| c.amplitude * c.amplitude).sum::<f64>() / m0
            } else {
                0.0
            },
        };
        // Only the components the vessel data covers are kept: the others excite nothing.
        let components = sea
            .components
            .iter()
            .filter_map(|c| Some((c, vessel.frequency_point(c.omega)?)))
            .map(|(c, grid)| Component {
                amplitude: c.amplitude,
                omega: c.omega,
                wave_number: c.wave_number(),
                phase: c.phase,
                grid,
                bracket: usize::MAX,
                lower: [Complex::default(); 6],
                upper: [Complex::default(); 6],
                drift_lower: [0.0; 3],
                drift_upper: [0.0; 3],
            })
            .collect();
        Self {
            vessel,
            direction: sea.direction,
            components,
            with_drift,
            phasors: Phasors::default(),
            coverage,
            dir_cos: sea.direction.cos(),
            dir_sin: sea.direction.sin(),
        }
    }

    /// Components outside the vessel data's frequencies get no excitation; this says how much
    /// of the sea that is.
    pub fn coverage(&self) -> Coverage {
        self.coverage
    }

    /// Caches the RAO columns bracketing heading `beta` for every component.
    fn refresh(&mut self, bracket: usize) {
        let n_head = self.vessel.headings.len();
        let v = &self.vessel;
        let next = (bracket + 1) % n_head;
        for c in &mut self.components {
            if c.bracket == bracket {
                continue;
            }
            c.bracket = bracket;
            let fp = c.grid;
            let at = |h: usize| GridPoint::at(h);
            for j in 0..6 {
                c.lower[j] = v.force_rao.interpolate(j, fp, at(bracket));
                c.upper[j] = v.force_rao.interpolate(j, fp, at(next));
            }
            if let Some(d) = &v.drift {
                for j in 0..3 {
                    c.drift_lower[j] = d.interpolate(j, fp, at(bracket));
                    c.drift_upper[j] = d.interpolate(j, fp, at(next));
                }
            }
        }
    }

    /// Generalised wave force in {b} [N, N·m] at time t for the vessel pose η.
    pub fn force(&mut self, t: f64, eta: &[f64; 6]) -> [f64; 6] {
        let beta = self.direction - eta[5];
        let hp = self.vessel.heading_point(beta);
        self.refresh(hp.index());
        let w = hp.weight();
        let along = eta[0] * self.dir_cos + eta[1] * self.dir_sin;
        let dx = self.phasors.position_offset(&self.components, along);
        let position = std::mem::take(&mut self.phasors.position);
        let time = self.phasors.time(&self.components, t);
        // Re{F e} summed separately over the two bracketing headings' RAOs, blended once at the
        // end: τ_j = (1 − w) Σ Re{F_lo e} + w Σ Re{F_hi e}.
        let (mut lo_sum, mut hi_sum) = ([0.0; 6], [0.0; 6]);
        let mut drift = [0.0; 3];
        for ((c, z), p) in self.components.iter().zip(time).zip(&position) {
            // a·e^{i(ωt + ε)}·e^{−ik x₀}·e^{−ik(x − x₀)}, the last by its Taylor series.
            let e = z * p * small_rotation(c.wave_number * dx);
            for j in 0..6 {
                lo_sum[j] += c.lower[j].re * e.re - c.lower[j].im * e.im;
                hi_sum[j] += c.upper[j].re * e.re - c.upper[j].im * e.im;
            }
            if self.with_drift {
                let a2 = c.amplitude * c.amplitude;
                for (k, d) in drift.iter_mut().enumerate() {
                    *d += a2 * (c.drift_lower[k] * (1.0 - w) + c.drift_upper[k] * w);
                }
            }
        }
        let mut tau: [f64; 6] = std::array::from_fn(|j| (1.0 - w) * lo_sum[j] + w * hi_sum[j]);
        for (k, dof) in [0usize, 1, 5].into_iter().enumerate() {
            tau[dof] += drift[k];
        }
        self.phasors.position = position;
        tau
    }

    /// The same force by the direct formula, one sine and cosine per component.
    #[cfg(test)]
    fn force_direct(&mut self, t: f64, eta: &[f64; 6]) -> [f64; 6] {
        let beta = self.direction - eta[5];
        let hp = self.vessel.heading_point(beta);
        self.refresh(hp.index());
        let w = hp.weight();
        let along = eta[0] * self.direction.cos() + eta[1] * self.direction.sin();
        let mut tau = [0.0; 6];
        for c in &self.components {
            let e = Complex::from_polar(c.amplitude, c.omega * t - c.wave_number * along + c.phase);
            for (t, (lo, hi)) in tau.iter_mut().zip(c.lower.iter().zip(&c.upper)) {
                *t += ((lo * (1.0 - w) + hi * w) * e).re;
            }
        }
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_regular_wave_force_is_the_rao_times_the_amplitude() {
        // Heave force of a head-sea wave: amplitude a·|F3(ω, 180°)|, phase arg F3 relative to the
        // elevation at CO (design notes). Checked against the RAO table at a grid point.
        let v = Arc::new(Vessel::csad());
        let omega = v.omega[30];
        let sea = Sea::regular(0.04, std::f64::consts::TAU / omega, std::f64::consts::PI, 0.3).unwrap();
        let mut loads = WaveLoads::new(v.clone(), &sea, false);
        let f = v.force_rao.interpolate(
            2,
            v.frequency_point(omega).unwrap(),
            v.heading_point(std::f64::consts::PI),
        );
        for &t in &[0.0, 0.1, 0.77] {
            let tau = loads.force(t, &[0.0; 6]);
            let expected = 0.02 * f.norm() * (omega * t + 0.3 + f.arg()).cos();
            assert!(
                (tau[2] - expected).abs() < 1e-9 * f.norm(),
                "t={t}: {} vs {expected}",
                tau[2]
            );
        }
    }

    #[test]
    fn the_phase_follows_the_vessel_position() {
        // Moving the vessel one wavelength along the wave direction changes nothing; half a
        // wavelength flips the sign.
        let v = Arc::new(Vessel::csad());
        let sea = Sea::regular(0.04, 1.2, 0.5, 0.0).unwrap();
        let mut loads = WaveLoads::new(v, &sea, false);
        let k = sea.components[0].wave_number();
        let lambda = std::f64::consts::TAU / k;
        let (n, e) = (0.5f64.cos(), 0.5f64.sin());
        let at = |d: f64| [d * n, d * e, 0.0, 0.0, 0.0, 0.0];
        let f0 = loads.force(0.4, &at(0.0));
        let f1 = loads.force(0.4, &at(lambda));
        let fh = loads.force(0.4, &at(0.5 * lambda));
        for j in 0..6 {
            assert!((f0[j] - f1[j]).abs() < 1e-9 * (1.0 + f0[j].abs()));
            assert!((f0[j] + fh[j]).abs() < 1e-9 * (1.0 + f0[j].abs()));
        }
    }

    #[test]
    fn heading_interpolation_is_continuous_across_brackets() {
        let v = Arc::new(Vessel::csad());
        let sea = Sea::regular(0.04, 1.1, 1.0, 0.0).unwrap();
        let mut loads = WaveLoads::new(v, &sea, true);
        // Yaw the vessel through a grid heading (β = 1.0 − ψ crosses 50° = 0.8727 rad).
        let psi_cross = 1.0 - 50f64.to_radians();
        let a = loads.force(0.2, &[0.0, 0.0, 0.0, 0.0, 0.0, psi_cross - 1e-9]);
        let b = loads.force(0.2, &[0.0, 0.0, 0.0, 0.0, 0.0, psi_cross + 1e-9]);
        for j in 0..6 {
            assert!(
                (a[j] - b[j]).abs() < 1e-5 * (1.0 + a[j].abs()),
                "dof {j}: {} vs {}",
                a[j],
                b[j]
            );
        }
    }

    #[test]
    fn cached_phasors_equal_the_direct_formula_over_a_long_run() {
        // RK4's request pattern for 20 000 steps (200 s) with the vessel drifting 0.5 m and
        // yawing: the recurrences stay within 1e-9 of the direct sine and cosine evaluation.
        let v = Arc::new(Vessel::csad());
        let spectrum = crate::simulate::waves::Spectrum::Ittc { hs: 0.05, tp: 1.1 };
        let sea = Sea::irregular(&spectrum, crate::simulate::waves::Realisation::REALISTIC, 2.0, 3).unwrap();
        let mut fast = WaveLoads::new(v.clone(), &sea, false);
        let mut slow = WaveLoads::new(v, &sea, false);
        let h = 0.01;
        let mut worst = 0.0f64;
        let scale = 1e4 * 0.05;
        for k in 0..20_000 {
            let t = k as f64 * h;
            let eta = |s: f64| {
                [
                    0.5 * (s / 200.0),
                    0.01 * (0.3 * s).sin(),
                    0.0,
                    0.0,
                    0.0,
                    0.05 * (0.1 * s).sin(),
                ]
            };
            for s in [t, t + 0.5 * h, t + 0.5 * h, t + h] {
                let (a, b) = (fast.force(s, &eta(s)), slow.force_direct(s, &eta(s)));
                for j in 0..6 {
                    worst = worst.max((a[j] - b[j]).abs() / scale);
                }
            }
        }
        assert!(worst < 1e-9, "{worst}");
    }

    #[test]
    fn components_outside_the_data_are_counted() {
        let v = Arc::new(Vessel::csad());
        let sea = Sea::regular(0.04, 0.5, 0.0, 0.0).unwrap(); // 12.6 rad/s > 9.36
        let loads = WaveLoads::new(v, &sea, false);
        let c = loads.coverage();
        assert_eq!((c.outside, c.total), (1, 1));
        assert!((c.energy_share - 1.0).abs() < 1e-12);
    }
}
