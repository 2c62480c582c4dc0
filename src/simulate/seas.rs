//! Seas beyond one long-crested system: the wave systems of a two-peaked sea, which of them
//! labels it, and a generator of realistic field seas around a Table 3 draw.
//!
//! Label definitions (docs/channels.md, `/sea_state/truth`): a two-peaked sea's Hs is the total
//! 4√(m0,wind + m0,swell) = √(Hs,wind² + Hs,swell²) (the spectral Hs of the sum, DNV-RP-C205
//! §3.5.5.1, m0 of independent systems adds); its Tp and direction are the dominant system's,
//! the dominant being the one whose spectrum is higher at its own peak, S(ωp) (what the peak of
//! the elevation's spectrum shows; the wind sea on a tie); the sector follows that direction.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::case::SeaConfig;
use super::waves::{Realisation, Spectrum};

/// One wave system of a two-peaked sea.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveSystem {
    /// The system's spectrum (ITTC or JONSWAP, in Hs \[m\] and Tp \[s\]).
    pub spectrum: Spectrum,
    /// Relative direction \[deg\], waves going to, as `SeaConfig`'s.
    pub direction_deg: f64,
    /// cos-2s spreading exponent s ≥ 1; absent: long-crested.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spreading: Option<f64>,
}

impl WaveSystem {
    /// Spectral density at the system's own peak, S(2π/Tp) [m² s/rad].
    pub fn peak_density(&self) -> f64 {
        self.spectrum.density(self.spectrum.peak_frequency())
    }
}

/// True when the swell, not the wind sea, is the dominant system of a two-peaked sea: its
/// peak density S(ωp) is strictly the larger.
pub fn swell_dominates(wind_sea: &WaveSystem, swell: &WaveSystem) -> bool {
    swell.peak_density() > wind_sea.peak_density()
}

/// The dominant system of a two-peaked sea.
pub fn dominant<'a>(wind_sea: &'a WaveSystem, swell: &'a WaveSystem) -> &'a WaveSystem {
    if swell_dominates(wind_sea, swell) {
        swell
    } else {
        wind_sea
    }
}

/// Total significant wave height of two systems, 4√(m0₁ + m0₂) = √(Hs₁² + Hs₂²).
pub fn total_hs(wind_sea: &WaveSystem, swell: &WaveSystem) -> f64 {
    wind_sea.spectrum.hs().hypot(swell.spectrum.hs())
}

/// `spectrum` with another Hs, everything else kept.
fn with_hs(spectrum: Spectrum, hs: f64) -> Spectrum {
    match spectrum {
        Spectrum::Ittc { tp, .. } => Spectrum::Ittc { hs, tp },
        Spectrum::Jonswap { tp, gamma, .. } => Spectrum::Jonswap { hs, tp, gamma },
    }
}

/// Probability that a field sea is two-peaked (wind sea and swell).
pub const FIELD_TWO_PEAKED: f64 = 0.3;
/// Probability that a field sea is one long-crested system (as in a wave basin).
pub const FIELD_LONG_CRESTED: f64 = 0.15;
/// cos-2s exponent of a wind sea, drawn log-uniformly in this range.
pub const FIELD_WIND_SPREADING: (f64, f64) = (2.0, 10.0);
/// cos-2s exponent of a swell, drawn log-uniformly in this range.
pub const FIELD_SWELL_SPREADING: (f64, f64) = (13.0, 75.0);
/// Swell peak period over the wind sea's, drawn uniformly.
pub const FIELD_SWELL_PERIOD_RATIO: (f64, f64) = (1.4, 2.2);
/// JONSWAP γ of a swell, drawn uniformly.
pub const FIELD_SWELL_GAMMA: (f64, f64) = (3.0, 7.0);
/// Swell share of the total m0, drawn uniformly (then capped, see `field_sea`).
pub const FIELD_SWELL_SHARE: (f64, f64) = (0.1, 0.4);
/// Largest swell direction relative to the wind sea's \[deg\], drawn uniformly in ±this.
pub const FIELD_SWELL_OFFSET_DEG: f64 = 90.0;
/// The swell's peak density stays at most this fraction of the wind sea's.
pub const FIELD_SWELL_PEAK_RATIO: f64 = 0.8;

fn log_uniform<R: Rng + ?Sized>(rng: &mut R, (lo, hi): (f64, f64)) -> f64 {
    (lo.ln() + rng.random::<f64>() * (hi.ln() - lo.ln())).exp()
}

fn uniform<R: Rng + ?Sized>(rng: &mut R, (lo, hi): (f64, f64)) -> f64 {
    lo + rng.random::<f64>() * (hi - lo)
}

/// A realistic field sea around a Table 3 draw: `spectrum` (its Hs, Tp and, for JONSWAP, γ)
/// and relative `direction_deg` are what the label will say — total Hs, the dominant system's
/// Tp and direction — whatever kind of sea is drawn:
///
/// - with probability `FIELD_TWO_PEAKED` (0.3) a wind sea plus a swell: the wind sea has the
///   draw's spectrum shape, Tp and direction and a cos-2s spreading s log-uniform in [2, 10];
///   the swell a JONSWAP with Tp 1.4–2.2 times longer, γ in [3, 7], a direction within ±90° of
///   the wind sea's and s log-uniform in [13, 75]. The swell takes a share of m0 uniform in
///   [0.1, 0.4], capped so that its peak density stays below 0.8 of the wind sea's (the wind sea
///   stays dominant and the label the draw); the two Hs then add to the draw's Hs in quadrature;
/// - with probability `FIELD_LONG_CRESTED` (0.15) the draw as one long-crested sea, as the
///   thesis' basin data (its `irregular` case, unchanged);
/// - otherwise the draw as a short-crested wind sea, s log-uniform in [2, 10].
///
/// Sources of the ranges: DNV-RP-C205 §3.5.8.4 gives cos^n spreading with n = 2–4 for wind
/// sea and n ≥ 6 for swell; near the mean direction cos^n θ ≈ 1 − nθ²/2 and
/// cos^{2s}(θ/2) ≈ 1 − sθ²/4, so s ≈ 2n: 4–8 for wind sea, 12 and more for swell. Goda (2000,
/// *Random seas and design of maritime structures*, §2.3) gives s_max = 10 for wind waves and
/// 25 (short decay distance) to 75 (long decay distance) for swell, for the Mitsuyasu-type
/// cos-2s whose s peaks at ωp (a frequency-independent s lies below s_max). Hence [2, 10] for
/// wind sea and [13, 75] for swell. In Torsethaugen's two-peaked spectrum (DNV-RP-C205 §3.5.6)
/// the swell peak lies well below the wind sea's and is the narrower; the period ratio 1.4–2.2,
/// the swell's γ, direction and share, and the probabilities are this generator's choices, not
/// a site's statistics: an estimator must meet short-crested and two-peaked seas, and the label
/// must stay the Table 3 draw.
///
/// All draws come from `rng`, a fixed number per kind of sea.
pub fn field_sea<R: Rng + ?Sized>(
    rng: &mut R,
    spectrum: Spectrum,
    direction_deg: f64,
    realisation: Realisation,
) -> SeaConfig {
    let kind: f64 = rng.random();
    let wind_spreading = log_uniform(rng, FIELD_WIND_SPREADING);
    if kind < FIELD_TWO_PEAKED {
        let hs = spectrum.hs();
        let tp_swell = spectrum.tp() * uniform(rng, FIELD_SWELL_PERIOD_RATIO);
        let gamma = uniform(rng, FIELD_SWELL_GAMMA);
        let offset = uniform(rng, (-FIELD_SWELL_OFFSET_DEG, FIELD_SWELL_OFFSET_DEG));
        let swell_spreading = log_uniform(rng, FIELD_SWELL_SPREADING);
        let share = uniform(rng, FIELD_SWELL_SHARE);
        // Peak densities scale with Hs², so the ratio of the two at share f is
        // f/(1 − f) · R with R the ratio at equal Hs: cap f where that reaches the limit.
        let unit = |s: Spectrum| {
            WaveSystem {
                spectrum: with_hs(s, 1.0),
                direction_deg: 0.0,
                spreading: None,
            }
            .peak_density()
        };
        let swell_shape = Spectrum::Jonswap {
            hs: 1.0,
            tp: tp_swell,
            gamma,
        };
        let r = unit(swell_shape) / unit(spectrum);
        let q = FIELD_SWELL_PEAK_RATIO / r;
        let share = share.min(q / (1.0 + q));
        SeaConfig::TwoPeaked {
            wind_sea: WaveSystem {
                spectrum: with_hs(spectrum, hs * (1.0 - share).sqrt()),
                direction_deg,
                spreading: Some(wind_spreading),
            },
            swell: WaveSystem {
                spectrum: with_hs(swell_shape, hs * share.sqrt()),
                direction_deg: direction_deg + offset,
                spreading: Some(swell_spreading),
            },
            realisation,
        }
    } else if kind < FIELD_TWO_PEAKED + FIELD_LONG_CRESTED {
        SeaConfig::Irregular {
            spectrum,
            realisation,
            direction_deg,
        }
    } else {
        SeaConfig::ShortCrested {
            spectrum,
            realisation,
            direction_deg,
            spreading: wind_spreading,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_dominant_system_has_the_higher_peak() {
        let wind = WaveSystem {
            spectrum: Spectrum::Jonswap {
                hs: 0.04,
                tp: 1.0,
                gamma: 3.3,
            },
            direction_deg: 150.0,
            spreading: Some(4.0),
        };
        let mut swell = WaveSystem {
            spectrum: Spectrum::Jonswap {
                hs: 0.02,
                tp: 2.0,
                gamma: 5.0,
            },
            direction_deg: 90.0,
            spreading: None,
        };
        // S(ωp) ∝ Hs² Tp × (peak factor): 0.02² · 2 · f(5) against 0.04² · 1 · f(3.3), the
        // wind sea's twice the swell's or more.
        assert!(!swell_dominates(&wind, &swell));
        assert_eq!(dominant(&wind, &swell).direction_deg, 150.0);
        swell.spectrum = Spectrum::Jonswap {
            hs: 0.035,
            tp: 2.0,
            gamma: 5.0,
        };
        assert!(swell_dominates(&wind, &swell));
        assert_eq!(dominant(&wind, &swell).direction_deg, 90.0);
        assert!((total_hs(&wind, &swell) - (0.04f64.powi(2) + 0.035f64.powi(2)).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn field_seas_keep_the_draw_as_their_label() {
        // 3000 draws: each kind's count is binomial, within 5 √(n p (1 − p)) of n p; every
        // two-peaked sea has the draw's total Hs, a dominant wind sea with the draw's Tp and
        // direction, and parameters inside the documented ranges.
        let n = 3000;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (mut two, mut long, mut short) = (0usize, 0usize, 0usize);
        let draw = Spectrum::Jonswap {
            hs: 0.05,
            tp: 1.2,
            gamma: 3.3,
        };
        let inside = |x: f64, (lo, hi): (f64, f64)| x >= lo && x <= hi;
        for _ in 0..n {
            match field_sea(&mut rng, draw, 120.0, Realisation::REALISTIC) {
                SeaConfig::TwoPeaked { wind_sea, swell, .. } => {
                    two += 1;
                    assert!((total_hs(&wind_sea, &swell) - 0.05).abs() < 1e-12);
                    assert!(!swell_dominates(&wind_sea, &swell));
                    assert!(
                        swell.peak_density()
                            <= FIELD_SWELL_PEAK_RATIO * wind_sea.peak_density() * (1.0 + 1e-9)
                    );
                    assert_eq!((wind_sea.spectrum.tp(), wind_sea.direction_deg), (1.2, 120.0));
                    assert!(inside(swell.spectrum.tp() / 1.2, FIELD_SWELL_PERIOD_RATIO));
                    assert!((swell.direction_deg - 120.0).abs() <= FIELD_SWELL_OFFSET_DEG);
                    assert!(inside(wind_sea.spreading.unwrap(), FIELD_WIND_SPREADING));
                    assert!(inside(swell.spreading.unwrap(), FIELD_SWELL_SPREADING));
                    assert!(inside(swell.spectrum.gamma().unwrap(), FIELD_SWELL_GAMMA));
                }
                SeaConfig::Irregular { spectrum, .. } => {
                    long += 1;
                    assert_eq!(spectrum, draw);
                }
                SeaConfig::ShortCrested {
                    spectrum,
                    spreading,
                    direction_deg,
                    ..
                } => {
                    short += 1;
                    assert_eq!((spectrum, direction_deg), (draw, 120.0));
                    assert!(inside(spreading, FIELD_WIND_SPREADING));
                }
                other => panic!("{other:?}"),
            }
        }
        for (count, p) in [
            (two, FIELD_TWO_PEAKED),
            (long, FIELD_LONG_CRESTED),
            (short, 1.0 - FIELD_TWO_PEAKED - FIELD_LONG_CRESTED),
        ] {
            let sd = (n as f64 * p * (1.0 - p)).sqrt();
            assert!(
                (count as f64 - n as f64 * p).abs() < 5.0 * sd,
                "{count} of {n} for p = {p}"
            );
        }
    }
}
