//! Waves: spectra, realisations and the surface elevation (thesis section 4.6).
//!
//! A sea is a sum of harmonic components ζ(t, x) = Σ aᵢ cos(ωᵢ t − kᵢ x·dᵢ + εᵢ) (thesis eq. 52)
//! with deep-water wave numbers kᵢ = ωᵢ²/g. In a long-crested sea every component travels in
//! the sea's one direction d; in a short-crested or multi-system sea each component carries its
//! own direction dᵢ (one direction per frequency, drawn from the spreading function). Units:
//! model scale, SI, ω in rad/s.

use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Standard gravity [m/s²].
pub const G: f64 = 9.80665;

/// The most frequencies a realisation may ask for (the thesis grid's cells, or the binned
/// components): a million is far past any use (the thesis takes 40, the realistic sea 200) and
/// keeps the memory a case file can ask for bounded.
pub const MAX_GRID: usize = 1_000_000;

/// A one-sided wave spectrum S(ω) [m² s / rad].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "name", rename_all = "kebab-case")]
pub enum Spectrum {
    /// ITTC two-parameter spectrum, the modified Pierson–Moskowitz spectrum in Hs and Tp
    /// (Fossen 2011 eq. 8.12; DNV-RP-C205 eq. 3.5.5.1):
    /// S(ω) = 5/16 Hs² ωp⁴ ω⁻⁵ exp(−5/4 (ωp/ω)⁴), whose zeroth moment is exactly Hs²/16.
    Ittc {
        /// Significant wave height Hs \[m\].
        hs: f64,
        /// Peak period Tp \[s\].
        tp: f64,
    },
    /// JONSWAP: the ITTC shape times the peak enhancement γ^r, r = exp(−(ω−ωp)²/(2σ²ωp²)),
    /// σ = 0.07 below the peak and 0.09 above (DNV-RP-C205 eq. 3.5.5.3). Scaled so that m0 is
    /// exactly Hs²/16 (computed, rather than DNV's approximation 1 − 0.287 ln γ).
    Jonswap {
        /// Significant wave height Hs \[m\].
        hs: f64,
        /// Peak period Tp \[s\].
        tp: f64,
        /// Peak enhancement factor γ [-], in [1, 10] (1 is the ITTC spectrum).
        gamma: f64,
    },
}

/// Why a spectrum or sea cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WaveError {
    /// A height, period, Hs, Tp or cut-off is zero, negative or not finite (also a binned
    /// realisation's `lower` outside [0, cutoff)).
    #[error("{field} must be a finite positive number, got {value}")]
    NotPositive {
        /// The parameter's name.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A JONSWAP γ outside [1, 10].
    #[error("gamma must be in [1, 10] for JONSWAP, got {0}")]
    Gamma(f64),
    /// A cos-2s spreading exponent s below 1 or not finite.
    #[error("spreading exponent s must be a finite number of at least 1, got {0}")]
    Spreading(f64),
    /// A realisation asks for more frequencies or components than [`MAX_GRID`].
    #[error("{field} must be at most {max}, got {value}")]
    TooMany {
        /// The parameter's name.
        field: &'static str,
        /// The largest allowed.
        max: usize,
        /// The value given.
        value: usize,
    },
    /// A realisation has too few frequencies (grid < 2) or components (< 1, or more kept than
    /// the thesis grid has).
    #[error("{field} must be at least {min}, got {value}")]
    TooFew {
        /// The parameter's name.
        field: &'static str,
        /// The smallest allowed.
        min: usize,
        /// The value given.
        value: usize,
    },
}

fn positive(field: &'static str, value: f64) -> Result<f64, WaveError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(WaveError::NotPositive { field, value })
    }
}

/// Peak enhancement exponent of JONSWAP.
fn jonswap_peak(gamma: f64, omega: f64, wp: f64) -> f64 {
    let sigma = if omega <= wp { 0.07 } else { 0.09 };
    let r = (-(omega - wp).powi(2) / (2.0 * sigma * sigma * wp * wp)).exp();
    gamma.powf(r)
}

/// m0 of the unnormalised JONSWAP spectrum relative to the ITTC one. With u = ωp/ω the ITTC
/// part is S dω = Hs²/16 · 5u³ exp(−5/4 u⁴) du, whose shape integrates to 1; Simpson's rule on
/// u ∈ (0, 4] (the rest holds e^(−320)) gives the ratio to better than 1e-9 for γ ≤ 10.
fn jonswap_normalisation(gamma: f64) -> f64 {
    let n = 20_000;
    let u_max = 4.0;
    let h = u_max / n as f64;
    let f = |u: f64| {
        if u <= 0.0 {
            return 0.0;
        }
        let shape = 5.0 * u.powi(3) * (-1.25 * u.powi(4)).exp();
        shape * jonswap_peak(gamma, 1.0 / u, 1.0)
    };
    let mut sum = f(0.0) + f(u_max);
    for i in 1..n {
        let w = if i % 2 == 1 { 4.0 } else { 2.0 };
        sum += w * f(i as f64 * h);
    }
    sum * h / 3.0
}

impl Spectrum {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), WaveError> {
        match *self {
            Self::Ittc { hs, tp } => {
                positive("hs", hs)?;
                positive("tp", tp)?;
            }
            Self::Jonswap { hs, tp, gamma } => {
                positive("hs", hs)?;
                positive("tp", tp)?;
                if !(1.0..=10.0).contains(&gamma) {
                    return Err(WaveError::Gamma(gamma));
                }
            }
        }
        Ok(())
    }

    /// Significant wave height Hs \[m\].
    pub fn hs(&self) -> f64 {
        match *self {
            Self::Ittc { hs, .. } | Self::Jonswap { hs, .. } => hs,
        }
    }

    /// Peak period Tp \[s\].
    pub fn tp(&self) -> f64 {
        match *self {
            Self::Ittc { tp, .. } | Self::Jonswap { tp, .. } => tp,
        }
    }

    /// Peak frequency ωp = 2π/Tp (eq. 54).
    pub fn peak_frequency(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.tp()
    }

    /// The spectrum's name as written in labels.
    pub fn label_name(&self) -> &'static str {
        match self {
            Self::Ittc { .. } => "ittc",
            Self::Jonswap { .. } => "jonswap",
        }
    }

    /// JONSWAP's peak enhancement factor γ [-]; `None` for ITTC.
    pub fn gamma(&self) -> Option<f64> {
        match *self {
            Self::Jonswap { gamma, .. } => Some(gamma),
            Self::Ittc { .. } => None,
        }
    }

    /// A density evaluator; JONSWAP's normalisation is computed once here.
    pub fn density_fn(&self) -> impl Fn(f64) -> f64 {
        let (hs, wp) = (self.hs(), self.peak_frequency());
        let (gamma, norm) = match *self {
            Self::Jonswap { gamma, .. } => (gamma, jonswap_normalisation(gamma)),
            Self::Ittc { .. } => (1.0, 1.0),
        };
        move |omega: f64| {
            if omega <= 0.0 {
                return 0.0;
            }
            let ittc =
                5.0 / 16.0 * hs * hs * wp.powi(4) * omega.powi(-5) * (-1.25 * (wp / omega).powi(4)).exp();
            if gamma == 1.0 {
                ittc
            } else {
                ittc * jonswap_peak(gamma, omega, wp) / norm
            }
        }
    }

    /// S(ω) [m² s/rad].
    pub fn density(&self, omega: f64) -> f64 {
        (self.density_fn())(omega)
    }
}

/// One harmonic component of the surface elevation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WaveComponent {
    /// Amplitude a \[m\].
    pub amplitude: f64,
    /// Frequency ω [rad/s].
    pub omega: f64,
    /// Phase ε \[rad\] at t = 0 and the origin of {n}.
    pub phase: f64,
    /// Direction χ \[rad\] in {n} the component travels to, when it has its own (short-crested
    /// and multi-system seas); absent: the sea's direction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction: Option<f64>,
}

impl WaveComponent {
    /// Deep-water wave number k = ω²/g [rad/m] (linear dispersion).
    pub fn wave_number(&self) -> f64 {
        self.omega * self.omega / G
    }
}

/// How the components of an irregular sea are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Realisation {
    /// The reference thesis' set-up (section 4.6): a grid of `grid` equally spaced frequencies
    /// on (0, cutoff·ωp], of which the `components` carrying the most energy are kept, with
    /// random phases and amplitudes scaled so that the sea keeps the spectrum's m0 = Hs²/16.
    /// Our reading of the MSS wave block's parameters (40 frequencies, 5 waves, cut-off 3).
    Thesis {
        /// Number of grid frequencies (at least 2).
        grid: usize,
        /// Number of the strongest grid cells kept (1 to `grid`).
        components: usize,
        /// Upper end of the grid as a multiple of ωp [-].
        cutoff: f64,
    },
    /// `components` equal bins over [lower·ωp, cutoff·ωp], one frequency drawn uniformly inside
    /// each bin (so the record never repeats) with amplitude √(2 S(ω) Δω) and a random phase.
    Binned {
        /// Number of bins, one component each.
        components: usize,
        /// Lower end of the band as a multiple of ωp [-], in [0, cutoff).
        lower: f64,
        /// Upper end of the band as a multiple of ωp [-].
        cutoff: f64,
    },
}

impl Realisation {
    /// The thesis' 40-frequency grid, 5 components, cut-off factor 3.
    pub const THESIS: Self = Self::Thesis {
        grid: 40,
        components: 5,
        cutoff: 3.0,
    };
    /// The project's default: 200 components over [0.5 ωp, 4 ωp] (the spectrum outside holds
    /// 0.4 % of m0 for ITTC).
    pub const REALISTIC: Self = Self::Binned {
        components: 200,
        lower: 0.5,
        cutoff: 4.0,
    };

    /// A one-line description of the realisation, as written in labels.
    pub fn label(&self) -> String {
        match *self {
            Self::Thesis {
                grid,
                components,
                cutoff,
            } => {
                format!("thesis: {components} strongest of a {grid}-frequency grid, cut-off {cutoff}")
            }
            Self::Binned {
                components,
                lower,
                cutoff,
            } => {
                format!("binned: {components} components drawn in bins over [{lower}, {cutoff}] wp")
            }
        }
    }

    /// Number of wave components the realisation produces.
    pub fn component_count(&self) -> usize {
        match *self {
            Self::Thesis { components, .. } | Self::Binned { components, .. } => components,
        }
    }
}

/// A sea: components travelling towards `direction` \[rad\] in {n} (from north towards east),
/// or each towards its own direction where it has one (`WaveComponent::direction`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sea {
    /// Mean direction χ \[rad\] in {n} the sea travels to.
    pub direction: f64,
    /// The harmonic components.
    pub components: Vec<WaveComponent>,
}

impl Sea {
    /// One regular wave of height H (crest to trough) and period T.
    pub fn regular(height: f64, period: f64, direction: f64, phase: f64) -> Result<Self, WaveError> {
        positive("height", height)?;
        positive("period", period)?;
        Ok(Self {
            direction,
            components: vec![WaveComponent {
                amplitude: 0.5 * height,
                omega: 2.0 * std::f64::consts::PI / period,
                phase,
                direction: None,
            }],
        })
    }

    /// An irregular realisation of `spectrum`, every random choice drawn from `seed`.
    pub fn irregular(
        spectrum: &Spectrum,
        how: Realisation,
        direction: f64,
        seed: u64,
    ) -> Result<Self, WaveError> {
        spectrum.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let s = spectrum.density_fn();
        let wp = spectrum.peak_frequency();
        let two_pi = 2.0 * std::f64::consts::PI;
        let components = match how {
            Realisation::Thesis {
                grid,
                components,
                cutoff,
            } => {
                if grid < 2 {
                    return Err(WaveError::TooFew {
                        field: "grid",
                        min: 2,
                        value: grid,
                    });
                }
                if grid > MAX_GRID {
                    return Err(WaveError::TooMany {
                        field: "grid",
                        max: MAX_GRID,
                        value: grid,
                    });
                }
                if components < 1 || components > grid {
                    return Err(WaveError::TooFew {
                        field: "components",
                        min: 1,
                        value: components,
                    });
                }
                positive("cutoff", cutoff)?;
                let dw = cutoff * wp / grid as f64;
                let mut cells: Vec<(f64, f64)> = (1..=grid)
                    .map(|k| (k as f64 * dw, s(k as f64 * dw) * dw))
                    .collect();
                cells.sort_by(|a, b| b.1.total_cmp(&a.1));
                cells.truncate(components);
                cells.sort_by(|a, b| a.0.total_cmp(&b.0));
                let kept: f64 = cells.iter().map(|c| c.1).sum();
                let m0 = spectrum.hs().powi(2) / 16.0;
                cells
                    .into_iter()
                    .map(|(omega, energy)| WaveComponent {
                        amplitude: (2.0 * energy * m0 / kept).sqrt(),
                        omega,
                        phase: rng.random::<f64>() * two_pi,
                        direction: None,
                    })
                    .collect()
            }
            Realisation::Binned {
                components,
                lower,
                cutoff,
            } => {
                if components < 1 {
                    return Err(WaveError::TooFew {
                        field: "components",
                        min: 1,
                        value: components,
                    });
                }
                if components > MAX_GRID {
                    return Err(WaveError::TooMany {
                        field: "components",
                        max: MAX_GRID,
                        value: components,
                    });
                }
                positive("cutoff", cutoff)?;
                if !(lower >= 0.0 && lower < cutoff) {
                    return Err(WaveError::NotPositive {
                        field: "lower (below cutoff)",
                        value: lower,
                    });
                }
                let (lo, hi) = (lower * wp, cutoff * wp);
                let dw = (hi - lo) / components as f64;
                (0..components)
                    .map(|i| {
                        let omega = lo + (i as f64 + rng.random::<f64>()) * dw;
                        WaveComponent {
                            amplitude: (2.0 * s(omega) * dw).sqrt(),
                            omega,
                            phase: rng.random::<f64>() * two_pi,
                            direction: None,
                        }
                    })
                    .collect()
            }
        };
        Ok(Self {
            direction,
            components,
        })
    }

    /// Zeroth spectral moment of the realisation, Σ aᵢ²/2 \[m²\].
    pub fn m0(&self) -> f64 {
        self.components
            .iter()
            .map(|c| 0.5 * c.amplitude * c.amplitude)
            .sum()
    }

    /// Direction χ \[rad\] in {n} of component `c`: its own, or the sea's.
    pub fn direction_of(&self, c: &WaveComponent) -> f64 {
        c.direction.unwrap_or(self.direction)
    }

    /// True when every component travels in the sea's one direction.
    pub fn is_long_crested(&self) -> bool {
        self.components.iter().all(|c| c.direction.is_none())
    }

    /// Phase of component `c` at time t and position (north, east): ωt − k(x cos χ + y sin χ) + ε.
    pub fn phase_at(&self, c: &WaveComponent, t: f64, north: f64, east: f64) -> f64 {
        let chi = self.direction_of(c);
        let along = north * chi.cos() + east * chi.sin();
        c.omega * t - c.wave_number() * along + c.phase
    }

    /// Surface elevation ζ \[m\], positive up, at time t and position (north, east).
    pub fn elevation(&self, t: f64, north: f64, east: f64) -> f64 {
        self.components
            .iter()
            .map(|c| c.amplitude * self.phase_at(c, t, north, east).cos())
            .sum()
    }

    /// Surface slopes (∂ζ/∂N, ∂ζ/∂E) at time t and position (north, east): for
    /// ζᵢ = aᵢ cos φᵢ, ∂ζᵢ/∂N = aᵢ kᵢ cos χᵢ sin φᵢ and ∂ζᵢ/∂E = aᵢ kᵢ sin χᵢ sin φᵢ (what a
    /// pitch-roll buoy measures).
    pub fn slope(&self, t: f64, north: f64, east: f64) -> (f64, f64) {
        self.components.iter().fold((0.0, 0.0), |(n, e), c| {
            let chi = self.direction_of(c);
            let s = c.amplitude * c.wave_number() * self.phase_at(c, t, north, east).sin();
            (n + s * chi.cos(), e + s * chi.sin())
        })
    }

    /// Spreads the sea by the cos-2s function about its direction: each component gets its own
    /// direction χᵢ = χ₀ + θᵢ, θᵢ drawn independently from D(θ) (`draw_cos2s`), all from
    /// `seed`. This is the single-direction-per-frequency method: every frequency carries one
    /// direction, so the sea stays ergodic (a record at one point sees the directional
    /// spectrum) and no two components share a frequency to phase-lock (Jefferys 1987,
    /// "Directional seas should be ergodic"). Amplitudes, frequencies and phases are untouched.
    pub fn spread(mut self, s: f64, seed: u64) -> Result<Self, WaveError> {
        validate_spreading(s)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for c in &mut self.components {
            c.direction = Some(self.direction + draw_cos2s(&mut rng, s));
        }
        Ok(self)
    }

    /// The sum of several seas (wave systems), each component keeping its system's direction;
    /// the result's own direction is `direction` (the dominant system's, by convention).
    pub fn superpose(systems: &[Sea], direction: f64) -> Self {
        let components = systems
            .iter()
            .flat_map(|sea| {
                sea.components.iter().map(|c| WaveComponent {
                    direction: Some(sea.direction_of(c)),
                    ..*c
                })
            })
            .collect();
        Self {
            direction,
            components,
        }
    }
}

/// Checks a cos-2s spreading exponent (s ≥ 1; s → ∞ is the long-crested limit).
pub fn validate_spreading(s: f64) -> Result<f64, WaveError> {
    if s.is_finite() && s >= 1.0 {
        Ok(s)
    } else {
        Err(WaveError::Spreading(s))
    }
}

/// A direction θ \[rad\] relative to the mean, drawn from the cos-2s spreading function
/// D(θ) = Γ(s+1) / (2√π Γ(s+½)) cos^{2s}(θ/2), θ ∈ (−π, π] (Longuet-Higgins, Cartwright and
/// Smith 1963; DNV-RP-C205 §3.5.8). Exactly, by a change of variables: with φ = θ/2 and
/// y = sin φ, the density of y is ∝ cos^{2s}φ / cos φ = (1 − y²)^{s−½}, so (1 + y)/2 is
/// Beta(s+½, s+½) and θ = 2 asin(2B − 1).
pub fn draw_cos2s<R: Rng + ?Sized>(rng: &mut R, s: f64) -> f64 {
    use rand_distr::Distribution;
    let beta = rand_distr::Beta::new(s + 0.5, s + 0.5).expect("s ≥ 1");
    let b: f64 = beta.sample(rng);
    2.0 * (2.0 * b - 1.0).clamp(-1.0, 1.0).asin()
}

/// First circular moment of the cos-2s function, r₁ = E[cos θ] = s/(s+1) (Kuik, van Vledder
/// and Holthuijsen 1988, with the moments of cos-2s): what a pitch-roll buoy measures
/// as |a₁ + i b₁|; the circular spread is σ = √(2(1 − r₁)).
pub fn cos2s_r1(s: f64) -> f64 {
    s / (s + 1.0)
}

/// Second circular moment of the cos-2s function, r₂ = E[cos 2θ] = s(s−1)/((s+1)(s+2)).
pub fn cos2s_r2(s: f64) -> f64 {
    s * (s - 1.0) / ((s + 1.0) * (s + 2.0))
}

/// A sea state of the reference thesis' Table 3 (model scale).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeaStateRange {
    /// Sea state code of Table 3 (1 to 4).
    pub code: u8,
    /// Its name in Table 3 ("moderate", "rough", "very rough", "high").
    pub name: &'static str,
    /// Hs range \[m\].
    pub hs: (f64, f64),
    /// Tp range \[s\].
    pub tp: (f64, f64),
}

/// Table 3 of the reference thesis: the four sea states of its irregular-sea data.
pub const THESIS_SEA_STATES: [SeaStateRange; 4] = [
    SeaStateRange {
        code: 1,
        name: "moderate",
        hs: (0.0125, 0.025),
        tp: (0.84, 0.97),
    },
    SeaStateRange {
        code: 2,
        name: "rough",
        hs: (0.025, 0.04),
        tp: (0.97, 1.1),
    },
    SeaStateRange {
        code: 3,
        name: "very rough",
        hs: (0.04, 0.06),
        tp: (1.1, 1.25),
    },
    SeaStateRange {
        code: 4,
        name: "high",
        hs: (0.06, 0.09),
        tp: (1.25, 1.44),
    },
];

/// CSAD's length between perpendiculars in its data file (vessels/csad.json, 2.578 m as the
/// data's single precision holds it): the length Table 3's sea states belong to.
pub const CSAD_LPP_M: f64 = 2.5780001;

/// The Froude scale λ of a vessel of length `lpp` against CSAD: its seas are Table 3's with
/// lengths (Hs) × λ and times (Tp) × √λ (Froude similarity; Journée & Massie 2001, §3.3).
/// Exactly 1 for CSAD.
pub fn froude_scale(lpp: f64) -> f64 {
    lpp / CSAD_LPP_M
}

/// The Table 3 sea state whose Hs range holds `hs` (a shared bound belongs to the higher one).
pub fn thesis_sea_state(hs: f64) -> Option<u8> {
    let last = THESIS_SEA_STATES.len() - 1;
    THESIS_SEA_STATES
        .iter()
        .enumerate()
        .find(|(i, r)| hs >= r.hs.0 && (hs < r.hs.1 || *i == last && hs <= r.hs.1))
        .map(|(_, r)| r.code)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ S dω by Simpson's rule over (0, 20 ωp].
    fn m0_of(s: &Spectrum) -> f64 {
        let f = s.density_fn();
        let (n, hi) = (200_000, 20.0 * s.peak_frequency());
        let h = hi / n as f64;
        let mut sum = f(hi);
        for i in 1..n {
            sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * h);
        }
        sum * h / 3.0
    }

    #[test]
    fn a_realisation_asking_for_too_many_frequencies_is_refused_before_allocating() {
        let s = Spectrum::Ittc { hs: 0.05, tp: 1.1 };
        let huge = 1_000_000_000_000;
        for how in [
            Realisation::Thesis {
                grid: huge,
                components: 5,
                cutoff: 3.0,
            },
            Realisation::Binned {
                components: huge,
                lower: 0.5,
                cutoff: 3.0,
            },
        ] {
            let e = Sea::irregular(&s, how, 0.0, 1).unwrap_err();
            assert!(e.to_string().contains("must be at most 1000000"), "{e}");
        }
    }

    #[test]
    fn spectra_hold_hs_squared_over_16() {
        // Eq. 53: Hs = 4√m0. The tail beyond 20 ωp holds 1 − exp(−5/4 / 20⁴) ≈ 8e-6 of m0.
        for s in [
            Spectrum::Ittc { hs: 0.05, tp: 1.1 },
            Spectrum::Jonswap {
                hs: 0.05,
                tp: 1.1,
                gamma: 1.0,
            },
            Spectrum::Jonswap {
                hs: 0.03,
                tp: 0.9,
                gamma: 3.3,
            },
            Spectrum::Jonswap {
                hs: 0.08,
                tp: 1.4,
                gamma: 5.0,
            },
        ] {
            let m0 = m0_of(&s);
            assert!(
                (4.0 * m0.sqrt() / s.hs() - 1.0).abs() < 1e-4,
                "{s:?}: Hs from m0 {}",
                4.0 * m0.sqrt()
            );
        }
    }

    #[test]
    fn spectra_peak_at_tp() {
        for s in [
            Spectrum::Ittc { hs: 0.05, tp: 1.1 },
            Spectrum::Jonswap {
                hs: 0.05,
                tp: 1.1,
                gamma: 3.3,
            },
        ] {
            let wp = s.peak_frequency();
            let f = s.density_fn();
            let best = (1..4000)
                .map(|i| i as f64 * 1e-3 * wp * 3.0)
                .max_by(|a, b| f(*a).total_cmp(&f(*b)))
                .unwrap();
            assert!((best / wp - 1.0).abs() < 2e-3, "{s:?}: peak at {best}, wp {wp}");
        }
        // γ = 3.3 raises the peak by γ·A_γ ≈ 3.3 × 0.657 ≈ 2.2 (DNV's normalisation, 1-2 % off ours).
        let ratio = Spectrum::Jonswap {
            hs: 0.05,
            tp: 1.1,
            gamma: 3.3,
        }
        .density(5.712)
            / Spectrum::Ittc { hs: 0.05, tp: 1.1 }.density(5.712);
        assert!(
            (ratio - 3.3 * (1.0 - 0.287 * 3.3f64.ln())).abs() < 0.05,
            "{ratio}"
        );
    }

    #[test]
    fn realisations_are_reproducible_from_the_seed() {
        let s = Spectrum::Ittc { hs: 0.05, tp: 1.1 };
        let a = Sea::irregular(&s, Realisation::REALISTIC, 0.3, 42).unwrap();
        let b = Sea::irregular(&s, Realisation::REALISTIC, 0.3, 42).unwrap();
        let c = Sea::irregular(&s, Realisation::REALISTIC, 0.3, 43).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn the_thesis_realisation_keeps_m0_in_five_components() {
        let s = Spectrum::Ittc { hs: 0.05, tp: 1.1 };
        let sea = Sea::irregular(&s, Realisation::THESIS, 0.0, 1).unwrap();
        assert_eq!(sea.components.len(), 5);
        assert!((4.0 * sea.m0().sqrt() - 0.05).abs() < 1e-12);
        // The strongest cells of a 40-point grid on (0, 3 ωp] straddle the peak.
        let wp = s.peak_frequency();
        assert!(
            sea.components
                .iter()
                .all(|c| (0.75..1.4).contains(&(c.omega / wp))),
            "{sea:?}"
        );
    }

    #[test]
    fn binned_realisation_keeps_the_energy_inside_its_band() {
        // m0 of the realisation versus ∫ S over [0.5 ωp, 4 ωp]: the binned sum is a Monte Carlo
        // estimate with one point per bin; for 200 bins on a smooth spectrum it is within 1 %.
        let s = Spectrum::Jonswap {
            hs: 0.04,
            tp: 1.0,
            gamma: 3.3,
        };
        let sea = Sea::irregular(&s, Realisation::REALISTIC, 0.0, 7).unwrap();
        let hs = 4.0 * sea.m0().sqrt();
        assert!((hs / 0.04 - 1.0).abs() < 0.01, "Hs of the realisation {hs}");
        let wp = s.peak_frequency();
        assert!(sea
            .components
            .iter()
            .all(|c| c.omega >= 0.5 * wp && c.omega <= 4.0 * wp));
    }

    #[test]
    fn a_regular_wave_moves_at_its_phase_speed() {
        // A crest at x = 0, t = 0 is at x = c t later, c = ω/k = g/ω (deep water).
        let sea = Sea::regular(0.04, 1.0, 0.0, 0.0).unwrap();
        let w = sea.components[0].omega;
        let (t, x) = (0.37, G / w * 0.37);
        assert!((sea.elevation(t, x, 0.0) - 0.02).abs() < 1e-12);
        assert!(
            (sea.elevation(0.0, 0.0, 5.0) - 0.02).abs() < 1e-12,
            "long-crested: nothing changes across the crest"
        );
    }

    #[test]
    fn bad_parameters_are_refused_by_name() {
        let e = Spectrum::Ittc { hs: -1.0, tp: 1.0 }
            .validate()
            .unwrap_err()
            .to_string();
        assert!(e.contains("hs"), "{e}");
        let e = Spectrum::Ittc {
            hs: 0.04,
            tp: f64::NAN,
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(e.contains("tp"), "{e}");
        assert!(Spectrum::Jonswap {
            hs: 0.04,
            tp: 1.0,
            gamma: 0.5
        }
        .validate()
        .is_err());
        assert!(Sea::regular(0.0, 1.0, 0.0, 0.0).is_err());
    }

    #[test]
    fn cos_2s_draws_have_the_functions_circular_moments() {
        // 20 000 draws: the sample mean of cos θ has standard error √(Var cos θ / n) with
        // Var cos θ = (1 + r₂)/2 − r₁² (0.083 at s = 1, so 0.002); likewise cos 2θ with
        // (1 + r₄)/2 − r₂². 5 standard errors. The mean of sin θ is 0 by symmetry (Var ≤ 1/2).
        let n = 20_000;
        for s in [1.0, 4.0, 15.0, 75.0] {
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let th: Vec<f64> = (0..n).map(|_| draw_cos2s(&mut rng, s)).collect();
            assert!(th.iter().all(|t| t.abs() <= std::f64::consts::PI));
            let mean = |f: &dyn Fn(f64) -> f64| th.iter().map(|t| f(*t)).sum::<f64>() / n as f64;
            let (r1, r2) = (cos2s_r1(s), cos2s_r2(s));
            // r₄ = Γ(s+1)² / (Γ(s−3) Γ(s+5)) = s(s−1)(s−2)(s−3) / ((s+1)(s+2)(s+3)(s+4)).
            let r4 = s * (s - 1.0) * (s - 2.0) * (s - 3.0) / ((s + 1.0) * (s + 2.0) * (s + 3.0) * (s + 4.0));
            let se1 = (((1.0 + r2) / 2.0 - r1 * r1) / n as f64).sqrt();
            let se2 = (((1.0 + r4) / 2.0 - r2 * r2) / n as f64).sqrt();
            let (c1, c2, s1) = (mean(&|t| t.cos()), mean(&|t| (2.0 * t).cos()), mean(&|t| t.sin()));
            eprintln!("s {s}: r1 {c1:.4} vs {r1:.4}, r2 {c2:.4} vs {r2:.4}");
            assert!((c1 - r1).abs() < 5.0 * se1, "s {s}: r1 {c1} vs {r1}");
            assert!((c2 - r2).abs() < 5.0 * se2, "s {s}: r2 {c2} vs {r2}");
            assert!(s1.abs() < 5.0 * (0.5 / n as f64).sqrt(), "s {s}: mean sin {s1}");
        }
    }

    #[test]
    fn cos_2s_draws_follow_the_density() {
        // Histogram of 40 000 draws for s = 3 in 12 bins of 30° against ∫ D over each bin
        // (Simpson, normalised numerically): each count is binomial, so within 5 √(n p (1 − p)).
        let (n, s) = (40_000usize, 3.0);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut counts = [0usize; 12];
        let pi = std::f64::consts::PI;
        for _ in 0..n {
            let t = draw_cos2s(&mut rng, s);
            counts[(((t + pi) / (2.0 * pi) * 12.0) as usize).min(11)] += 1;
        }
        let d = |t: f64| (0.5 * t).cos().powf(2.0 * s);
        let integral = |a: f64, b: f64| {
            let m = 200;
            let h = (b - a) / m as f64;
            (0..=m)
                .map(|i| {
                    let w = if i == 0 || i == m {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    w * d(a + i as f64 * h)
                })
                .sum::<f64>()
                * h
                / 3.0
        };
        let total = integral(-pi, pi);
        for (k, &c) in counts.iter().enumerate() {
            let (a, b) = (-pi + k as f64 * pi / 6.0, -pi + (k + 1) as f64 * pi / 6.0);
            let p = integral(a, b) / total;
            let expected = n as f64 * p;
            let sd = (n as f64 * p * (1.0 - p)).sqrt();
            assert!(
                (c as f64 - expected).abs() <= 5.0 * sd + 1.0,
                "bin {k}: {c} vs {expected:.1}"
            );
        }
    }

    #[test]
    fn spreading_changes_only_the_directions() {
        let s = Spectrum::Ittc { hs: 0.05, tp: 1.1 };
        let long = Sea::irregular(&s, Realisation::REALISTIC, 0.3, 42).unwrap();
        assert!(long.is_long_crested());
        let short = long.clone().spread(4.0, 7).unwrap();
        assert!(!short.is_long_crested());
        for (a, b) in long.components.iter().zip(&short.components) {
            assert_eq!((a.amplitude, a.omega, a.phase), (b.amplitude, b.omega, b.phase));
        }
        assert_eq!(short, long.clone().spread(4.0, 7).unwrap());
        assert!(long.clone().spread(0.5, 7).is_err());
        assert!(long.clone().spread(f64::INFINITY, 7).is_err());
        // A huge s is long-crested to within a fraction of a degree: the spread of θ is
        // √(2(1 − r₁)) = √(2/(s+1)) ≈ 0.0014 rad for s = 1e6.
        let narrow = long.spread(1e6, 7).unwrap();
        assert!(narrow
            .components
            .iter()
            .all(|c| (c.direction.unwrap() - 0.3).abs() < 0.01));
    }

    #[test]
    fn components_with_their_own_direction_move_that_way() {
        // A regular wave given its own direction χ = 1.1 equals the long-crested wave towards
        // 1.1, elevation and slopes; the slopes are the gradient of the elevation.
        let own = {
            let mut sea = Sea::regular(0.04, 1.0, 0.2, 0.4).unwrap();
            sea.components[0].direction = Some(1.1);
            sea
        };
        let plain = Sea::regular(0.04, 1.0, 1.1, 0.4).unwrap();
        let h = 1e-5;
        for &(t, n, e) in &[(0.0, 0.0, 0.0), (0.3, 0.5, -0.2), (2.1, -1.0, 0.7)] {
            assert!((own.elevation(t, n, e) - plain.elevation(t, n, e)).abs() < 1e-15);
            let (sn, se) = own.slope(t, n, e);
            let dn = (own.elevation(t, n + h, e) - own.elevation(t, n - h, e)) / (2.0 * h);
            let de = (own.elevation(t, n, e + h) - own.elevation(t, n, e - h)) / (2.0 * h);
            assert!(
                (sn - dn).abs() < 1e-7 && (se - de).abs() < 1e-7,
                "{sn} {dn} {se} {de}"
            );
        }
        // Superposed systems keep each system's direction; m0 adds up.
        let swell = Sea::regular(0.02, 2.0, -0.5, 0.0).unwrap();
        let both = Sea::superpose(&[plain.clone(), swell.clone()], 1.1);
        assert_eq!(both.components.len(), 2);
        assert_eq!(both.components[1].direction, Some(-0.5));
        assert!((both.m0() - plain.m0() - swell.m0()).abs() < 1e-15);
        let t = 0.77;
        assert!(
            (both.elevation(t, 0.3, 0.1) - plain.elevation(t, 0.3, 0.1) - swell.elevation(t, 0.3, 0.1)).abs()
                < 1e-15
        );
    }

    #[test]
    fn table_3_sea_states() {
        assert_eq!(thesis_sea_state(0.0125), Some(1));
        assert_eq!(thesis_sea_state(0.025), Some(2));
        assert_eq!(thesis_sea_state(0.09), Some(4));
        assert_eq!(thesis_sea_state(0.1), None);
    }
}
