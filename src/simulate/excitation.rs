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
    /// Where ω lies on the vessel's frequency grid; None when outside the data.
    grid: Option<GridPoint>,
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
        let components = sea
            .components
            .iter()
            .map(|c| Component {
                amplitude: c.amplitude,
                omega: c.omega,
                wave_number: c.wave_number(),
                phase: c.phase,
                grid: vessel.frequency_point(c.omega),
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
        }
    }

    /// Components outside the vessel data's frequencies get no excitation; this says how much
    /// of the sea that is.
    pub fn coverage(&self) -> Coverage {
        let m0: f64 = self.components.iter().map(|c| c.amplitude * c.amplitude).sum();
        let out: Vec<_> = self.components.iter().filter(|c| c.grid.is_none()).collect();
        Coverage {
            outside: out.len(),
            total: self.components.len(),
            energy_share: if m0 > 0.0 {
                out.iter().map(|c| c.amplitude * c.amplitude).sum::<f64>() / m0
            } else {
                0.0
            },
        }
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
            let Some(fp) = c.grid else { continue };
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
        let along = eta[0] * self.direction.cos() + eta[1] * self.direction.sin();
        let mut tau = [0.0; 6];
        for c in &self.components {
            if c.grid.is_none() {
                continue;
            }
            let phi = c.omega * t - c.wave_number * along + c.phase;
            let e = Complex::from_polar(c.amplitude, phi);
            for (t, (lo, hi)) in tau.iter_mut().zip(c.lower.iter().zip(&c.upper)) {
                *t += ((lo * (1.0 - w) + hi * w) * e).re;
            }
            if self.with_drift {
                let a2 = c.amplitude * c.amplitude;
                for (k, dof) in [0usize, 1, 5].into_iter().enumerate() {
                    tau[dof] += a2 * (c.drift_lower[k] * (1.0 - w) + c.drift_upper[k] * w);
                }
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
    fn components_outside_the_data_are_counted() {
        let v = Arc::new(Vessel::csad());
        let sea = Sea::regular(0.04, 0.5, 0.0, 0.0).unwrap(); // 12.6 rad/s > 9.36
        let loads = WaveLoads::new(v, &sea, false);
        let c = loads.coverage();
        assert_eq!((c.outside, c.total), (1, 1));
        assert!((c.energy_share - 1.0).abs() < 1e-12);
    }
}
