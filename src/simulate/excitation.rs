//! Wave loads on the hull: first-order excitation from the force RAOs and, as an option, the
//! second-order mean drift (thesis section 4.3; Faltinsen 1990 ch. 3, 5).
//!
//! Component i of the sea, ζᵢ = aᵢ cos(φᵢ) with φᵢ = ωᵢ t − kᵢ (N cos χᵢ + E sin χᵢ) + εᵢ taken
//! at the vessel's position (N, E), gives the force Fⱼ = aᵢ |Fⱼ(ωᵢ, βᵢ)| cos(φᵢ + arg Fⱼ(ωᵢ, βᵢ))
//! in {b}, βᵢ = χᵢ − ψ the relative direction (the phase convention the design notes establish).
//! In a long-crested sea every χᵢ is the sea's χ and one heading interpolation serves all
//! components; in a short-crested or multi-system sea each component has its own χᵢ, heading
//! bracket and weight. Linear superposition over directions holds for the first-order loads;
//! the mean drift of a spread sea is taken as the sum of each component's drift at its own
//! heading (no cross-directional second-order terms, the usual practice for DP capability,
//! Faltinsen 1990 §5.4).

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
    /// Direction χ [rad] in {n} the component travels to, and its cosine and sine.
    direction: f64,
    dir_cos: f64,
    dir_sin: f64,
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
    /// The components travel in directions of their own (short-crested or multi-system sea).
    spread: bool,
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
    /// The reference position (N₀, E₀) of a spread sea, whose components' phasors are
    /// e^{−ikᵢ(N₀ cos χᵢ + E₀ sin χᵢ)}.
    ne_ref: Option<(f64, f64)>,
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

    /// The same for a spread sea: the horizontal offset (ΔN, ΔE) from the reference position,
    /// re-anchored when k_max·|Δ| reaches SMALL_PHASE (so that every |kᵢ Δ·dᵢ| stays below it).
    fn position_offset_ne(&mut self, components: &[Component], north: f64, east: f64) -> (f64, f64) {
        if self.position.len() != components.len() {
            self.k_max = components.iter().map(|c| c.wave_number).fold(0.0, f64::max);
            self.ne_ref = None;
        }
        match self.ne_ref {
            Some((n0, e0)) if (north - n0).hypot(east - e0) * self.k_max < SMALL_PHASE => {
                (north - n0, east - e0)
            }
            _ => {
                self.ne_ref = Some((north, east));
                self.position = components
                    .iter()
                    .map(|c| {
                        Complex::from_polar(1.0, -c.wave_number * (north * c.dir_cos + east * c.dir_sin))
                    })
                    .collect();
                (0.0, 0.0)
            }
        }
    }
}

impl Component {
    /// Caches the RAO columns of heading bracket `bracket` and the next.
    fn cache(&mut self, v: &Vessel, bracket: usize) {
        let next = (bracket + 1) % v.headings.len();
        self.bracket = bracket;
        let fp = self.grid;
        let at = |h: usize| GridPoint::at(h);
        for j in 0..6 {
            self.lower[j] = v.force_rao.interpolate(j, fp, at(bracket));
            self.upper[j] = v.force_rao.interpolate(j, fp, at(next));
        }
        if let Some(d) = &v.drift {
            for j in 0..3 {
                self.drift_lower[j] = d.interpolate(j, fp, at(bracket));
                self.drift_upper[j] = d.interpolate(j, fp, at(next));
            }
        }
    }
}

/// What fraction of the sea the vessel data cannot excite.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Coverage {
    /// Components whose frequency lies outside the vessel data's range.
    pub outside: usize,
    /// Components in the sea.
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
                direction: sea.direction_of(c),
                dir_cos: sea.direction_of(c).cos(),
                dir_sin: sea.direction_of(c).sin(),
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
            spread: !sea.is_long_crested(),
        }
    }

    /// Components outside the vessel data's frequencies get no excitation; this says how much
    /// of the sea that is.
    pub fn coverage(&self) -> Coverage {
        self.coverage
    }

    /// Caches the RAO columns bracketing heading `beta` for every component.
    fn refresh(&mut self, bracket: usize) {
        let v = &self.vessel;
        for c in &mut self.components {
            if c.bracket != bracket {
                c.cache(v, bracket);
            }
        }
    }

    /// Generalised wave force in {b} [N, N·m] at time t for the vessel pose η.
    pub fn force(&mut self, t: f64, eta: &[f64; 6]) -> [f64; 6] {
        if self.spread {
            return self.force_spread(t, eta);
        }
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

    /// `force` for a sea whose components travel in directions of their own: each component's
    /// heading βᵢ = χᵢ − ψ picks its own RAO bracket and weight, and its position phase is
    /// kᵢ(N cos χᵢ + E sin χᵢ).
    fn force_spread(&mut self, t: f64, eta: &[f64; 6]) -> [f64; 6] {
        let (dn, de) = self.phasors.position_offset_ne(&self.components, eta[0], eta[1]);
        let position = std::mem::take(&mut self.phasors.position);
        let time = self.phasors.time(&self.components, t);
        let v = &*self.vessel;
        let mut tau = [0.0; 6];
        let mut drift = [0.0; 3];
        for ((c, z), p) in self.components.iter_mut().zip(time).zip(&position) {
            let hp = v.heading_point(c.direction - eta[5]);
            if c.bracket != hp.index() {
                c.cache(v, hp.index());
            }
            let w = hp.weight();
            let e = z * p * small_rotation(c.wave_number * (dn * c.dir_cos + de * c.dir_sin));
            for (j, tj) in tau.iter_mut().enumerate() {
                let lo = c.lower[j].re * e.re - c.lower[j].im * e.im;
                let hi = c.upper[j].re * e.re - c.upper[j].im * e.im;
                *tj += (1.0 - w) * lo + w * hi;
            }
            if self.with_drift {
                let a2 = c.amplitude * c.amplitude;
                for (k, d) in drift.iter_mut().enumerate() {
                    *d += a2 * (c.drift_lower[k] * (1.0 - w) + c.drift_upper[k] * w);
                }
            }
        }
        for (k, dof) in [0usize, 1, 5].into_iter().enumerate() {
            tau[dof] += drift[k];
        }
        self.phasors.position = position;
        tau
    }

    /// The force of any sea by the direct formula: per component its own heading, RAO
    /// interpolation and position phase, one sine and cosine each, drift included.
    #[cfg(test)]
    fn force_reference(&self, t: f64, eta: &[f64; 6]) -> [f64; 6] {
        let v = &self.vessel;
        let mut tau = [0.0; 6];
        for c in &self.components {
            let hp = v.heading_point(c.direction - eta[5]);
            let along = eta[0] * c.direction.cos() + eta[1] * c.direction.sin();
            let e = Complex::from_polar(c.amplitude, c.omega * t - c.wave_number * along + c.phase);
            for (j, tj) in tau.iter_mut().enumerate() {
                *tj += (v.force_rao.interpolate(j, c.grid, hp) * e).re;
            }
            if let (true, Some(d)) = (self.with_drift, &v.drift) {
                for (k, dof) in [0usize, 1, 5].into_iter().enumerate() {
                    tau[dof] += c.amplitude * c.amplitude * d.interpolate(k, c.grid, hp);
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
    fn cached_phasors_equal_the_direct_formula_over_a_long_run() {
        // RK4's request pattern for 20 000 steps (200 s) with the vessel drifting 0.5 m and
        // yawing: the recurrences stay within 1e-9 of the direct sine and cosine evaluation.
        let v = Arc::new(Vessel::csad());
        let spectrum = crate::simulate::waves::Spectrum::Ittc { hs: 0.05, tp: 1.1 };
        let sea = Sea::irregular(&spectrum, crate::simulate::waves::Realisation::REALISTIC, 2.0, 3).unwrap();
        let mut loads = WaveLoads::new(v, &sea, false);
        let worst = worst_against_reference(&mut loads, 20_000, 1e4 * 0.05);
        assert!(worst < 1e-9, "{worst}");
    }

    /// RK4's request pattern (t, t + h/2 twice, t + h) over `steps` steps of 0.01 s with the
    /// vessel drifting 0.5 m per 200 s and yawing ±0.05 rad: the worst difference between the
    /// fast path and the direct per-component formula, relative to `scale`.
    fn worst_against_reference(loads: &mut WaveLoads, steps: usize, scale: f64) -> f64 {
        let h = 0.01;
        let mut worst = 0.0f64;
        for k in 0..steps {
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
                let (a, b) = (loads.force(s, &eta(s)), loads.force_reference(s, &eta(s)));
                for j in 0..6 {
                    worst = worst.max((a[j] - b[j]).abs() / scale);
                }
            }
        }
        worst
    }

    #[test]
    fn a_spread_sea_takes_each_components_own_heading_and_position() {
        // cos-2s with s = 2 about 2.0 rad: components spread over all headings, so every
        // heading bracket of the table is used. The fast path (cached phasors, per-component
        // brackets) equals the direct formula within the same 1e-9 as the long-crested one;
        // with the mean drift too.
        let v = Arc::new(Vessel::csad());
        let spectrum = crate::simulate::waves::Spectrum::Ittc { hs: 0.05, tp: 1.1 };
        let sea = Sea::irregular(&spectrum, crate::simulate::waves::Realisation::REALISTIC, 2.0, 3)
            .unwrap()
            .spread(2.0, 4)
            .unwrap();
        for drift in [false, true] {
            let mut loads = WaveLoads::new(v.clone(), &sea, drift);
            assert!(loads.spread);
            let worst = worst_against_reference(&mut loads, 5_000, 1e4 * 0.05);
            assert!(worst < 1e-9, "drift {drift}: {worst}");
        }
        // The reference formula is the long-crested one for a long-crested sea.
        let long = Sea::irregular(&spectrum, crate::simulate::waves::Realisation::REALISTIC, 2.0, 3).unwrap();
        let mut loads = WaveLoads::new(v, &long, true);
        assert!(!loads.spread);
        assert!(worst_against_reference(&mut loads, 500, 1e4 * 0.05) < 1e-9);
    }

    #[test]
    fn own_directions_equal_to_the_seas_give_the_long_crested_force() {
        // Every component given the sea's direction explicitly: the per-component path sums the
        // same terms in another order and blend, so equal to round-off.
        let v = Arc::new(Vessel::csad());
        let spectrum = crate::simulate::waves::Spectrum::Jonswap {
            hs: 0.04,
            tp: 1.0,
            gamma: 3.3,
        };
        let long = Sea::irregular(&spectrum, crate::simulate::waves::Realisation::REALISTIC, 0.7, 5).unwrap();
        let mut own = long.clone();
        for c in &mut own.components {
            c.direction = Some(0.7);
        }
        let mut a = WaveLoads::new(v.clone(), &long, true);
        let mut b = WaveLoads::new(v, &own, true);
        for &(t, n, e, psi) in &[
            (0.0, 0.0, 0.0, 0.0),
            (3.3, 0.1, -0.05, 0.2),
            (10.0, -0.3, 0.2, -1.0),
        ] {
            let eta = [n, e, 0.0, 0.0, 0.0, psi];
            let (fa, fb) = (a.force(t, &eta), b.force(t, &eta));
            for j in 0..6 {
                assert!(
                    (fa[j] - fb[j]).abs() < 1e-12 * (1.0 + fa[j].abs()),
                    "dof {j}: {} vs {}",
                    fa[j],
                    fb[j]
                );
            }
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
