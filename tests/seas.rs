//! Short-crested and two-peaked seas: the directional spreading seen by a pitch-roll buoy, the
//! heave variance of the vessel in a spread sea against the directional transfer integral,
//! both peaks of a two-peaked sea in the elevation's spectrum, the labels, and long-crested
//! seas unchanged to the bit.

use std::f64::consts::{PI, TAU};
use std::sync::OnceLock;

use nalgebra::Complex;
use seastate::evaluate::floor::hs_tp_from_elevation;
use seastate::messages::SeaState;
use seastate::simulate::case::{build_sea, run_case, CaseConfig, Emitted, Record, SeaConfig, VesselModel};
use seastate::simulate::seas::WaveSystem;
use seastate::simulate::vessel::Vessel;
use seastate::simulate::waves::{cos2s_r1, cos2s_r2, Realisation, Sea, Spectrum};
use sha2::{Digest, Sha256};

fn model() -> &'static VesselModel {
    static MODEL: OnceLock<VesselModel> = OnceLock::new();
    MODEL.get_or_init(|| VesselModel::prepare(Vessel::csad()).unwrap())
}

/// A case from its JSON layout (docs/simulate.md), defaults for everything not named.
fn case_json(value: serde_json::Value) -> CaseConfig {
    serde_json::from_value(value).unwrap()
}

fn case(sea: &SeaConfig, duration: f64, record: Record) -> CaseConfig {
    let mut c =
        case_json(serde_json::json!({ "id": "seas", "duration_s": duration, "seed": 11, "sea": sea }));
    c.record = record;
    c
}

/// In-place radix-2 FFT (length a power of two), X_k = Σ x_j e^{−2πi jk/n}.
fn fft(x: &mut [Complex<f64>]) {
    let n = x.len();
    assert!(n.is_power_of_two());
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            x.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let w = Complex::from_polar(1.0, -TAU / len as f64);
        for start in (0..n).step_by(len) {
            let mut wk = Complex::new(1.0, 0.0);
            for k in 0..len / 2 {
                let (a, b) = (x[start + k], x[start + k + len / 2] * wk);
                x[start + k] = a + b;
                x[start + k + len / 2] = a - b;
                wk *= w;
            }
        }
        len <<= 1;
    }
}

fn hann(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| 0.5 - 0.5 * (TAU * i as f64 / n as f64).cos())
        .collect()
}

/// Spectrum of a Hann-windowed record.
fn windowed_fft(x: &[f64], win: &[f64]) -> Vec<Complex<f64>> {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let mut z: Vec<Complex<f64>> = x
        .iter()
        .zip(win)
        .map(|(v, w)| Complex::new((v - mean) * w, 0.0))
        .collect();
    fft(&mut z);
    z
}

/// Welch estimate (Hann, 50 % overlap) of a one-sided spectrum [m² s/rad] at ω_k = 2πk/(seg dt).
fn welch(x: &[f64], dt: f64, seg: usize) -> Vec<(f64, f64)> {
    let win = hann(seg);
    let u: f64 = win.iter().map(|w| w * w).sum();
    let mut acc = vec![0.0; seg / 2];
    let mut count = 0;
    let mut start = 0;
    while start + seg <= x.len() {
        let z = windowed_fft(&x[start..start + seg], &win);
        for (a, z) in acc.iter_mut().zip(&z) {
            *a += z.norm_sqr();
        }
        count += 1;
        start += seg / 2;
    }
    acc.iter()
        .enumerate()
        .map(|(k, a)| {
            (
                TAU * k as f64 / (seg as f64 * dt),
                2.0 * a / count as f64 * dt / (u * TAU),
            )
        })
        .collect()
}

/// Circular mean of the realised component directions relative to χ₀, weighted by energy:
/// Σ aᵢ² e^{i(χᵢ − χ₀)} / Σ aᵢ², and the effective number of components (Σ aᵢ²)² / Σ aᵢ⁴.
fn realised_moment(sea: &Sea, chi0: f64) -> (Complex<f64>, f64) {
    let (mut m, mut e, mut e2) = (Complex::new(0.0, 0.0), 0.0, 0.0);
    for c in &sea.components {
        let a2 = c.amplitude * c.amplitude;
        m += Complex::from_polar(a2, sea.direction_of(c) - chi0);
        e += a2;
        e2 += a2 * a2;
    }
    (m / e, e * e / e2)
}

#[test]
fn a_pitch_roll_buoy_sees_the_cos_2s_spreading() {
    // Elevation and slopes at one point over 2¹⁵ samples at 10 Hz (3277 s) of a sea of 1000
    // components, each with its direction from cos-2s. Per frequency bin, a pitch-roll buoy's
    // first Fourier coefficients are a₁ + i b₁ = −i(Q_ζN + i Q_ζE)/√(C_ζζ (C_NN + C_EE))
    // (Longuet-Higgins et al. 1963; Kuik et al. 1988), which for one component is e^{iχ}: with
    // the record resolving 0.0019 rad/s and the components 0.02 rad/s apart, the
    // energy-weighted mean over the bins is the realisation's Σ aᵢ² e^{iχᵢ}/Σ aᵢ² to within the
    // Hann window's leakage (0.01 allowed). Against theory, r₁ = |a₁ + i b₁| = s/(s+1): the
    // realised mean over N_eff = (Σa²)²/Σa⁴ independent directions scatters by
    // √(Var cos θ / N_eff) in r₁ and √(Var sin θ / N_eff)/r₁ rad in direction, with
    // Var cos θ = (1 + r₂)/2 − r₁² and Var sin θ = (1 − r₂)/2; 4 of those allowed.
    let (n, dt) = (1usize << 15, 0.1);
    let win = hann(n);
    for s in [1.0, 4.0, 15.0] {
        let sea_config = SeaConfig::ShortCrested {
            spectrum: Spectrum::Jonswap {
                hs: 0.05,
                tp: 1.1,
                gamma: 3.3,
            },
            realisation: Realisation::Binned {
                components: 1000,
                lower: 0.5,
                cutoff: 4.0,
            },
            direction_deg: 60.0,
            spreading: s,
        };
        let (sea, ..) = build_sea(&case(&sea_config, 10.0, Record::nothing())).unwrap();
        let chi0 = 60f64.to_radians();
        let (mut z, mut sn, mut se) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for j in 0..n {
            let t = j as f64 * dt;
            z[j] = sea.elevation(t, 0.0, 0.0);
            (sn[j], se[j]) = sea.slope(t, 0.0, 0.0);
        }
        let (fz, fn_, fe) = (
            windowed_fft(&z, &win),
            windowed_fft(&sn, &win),
            windowed_fft(&se, &win),
        );
        let peak = fz[1..n / 2].iter().map(|c| c.norm_sqr()).fold(0.0, f64::max);
        let (mut ab, mut weight) = (Complex::new(0.0, 0.0), 0.0);
        for k in 1..n / 2 {
            let czz = fz[k].norm_sqr();
            if czz < 1e-4 * peak {
                continue;
            }
            let q = Complex::new(-(fz[k].conj() * fn_[k]).im, -(fz[k].conj() * fe[k]).im);
            let cxx = fn_[k].norm_sqr() + fe[k].norm_sqr();
            ab += q / (czz * cxx).sqrt() * czz;
            weight += czz;
        }
        let buoy = ab / weight * Complex::from_polar(1.0, -chi0);
        let (realised, n_eff) = realised_moment(&sea, chi0);
        let (r1, r2) = (cos2s_r1(s), cos2s_r2(s));
        let sd_r = (((1.0 + r2) / 2.0 - r1 * r1) / n_eff).sqrt();
        let sd_dir = ((1.0 - r2) / 2.0 / n_eff).sqrt() / r1;
        let spread_deg = |r: f64| (2.0 * (1.0 - r)).sqrt().to_degrees();
        eprintln!(
            "s {s}: buoy r1 {:.4}, mean {:+.2}°, spread {:.1}°; realised r1 {:.4}; theory r1 {r1:.4}, spread {:.1}° (sd {sd_r:.4}, {:.2}°; N_eff {n_eff:.0})",
            buoy.norm(),
            buoy.arg().to_degrees(),
            spread_deg(buoy.norm()),
            realised.norm(),
            spread_deg(r1),
            sd_dir.to_degrees()
        );
        assert!(
            (buoy - realised).norm() < 0.01,
            "s {s}: buoy {buoy} vs realised {realised}"
        );
        assert!(
            (buoy.norm() - r1).abs() < 4.0 * sd_r,
            "s {s}: r1 {} vs {r1}",
            buoy.norm()
        );
        assert!(
            buoy.arg().abs() < 4.0 * sd_dir,
            "s {s}: mean direction off by {} rad",
            buoy.arg()
        );
    }
}

/// |H₃(ω, β)|² of the vessel data's heave motion RAO, or None outside its frequencies.
fn heave_rao2(v: &Vessel, omega: f64, beta: f64) -> Option<f64> {
    Some(
        v.motion_rao
            .interpolate(2, v.frequency_point(omega)?, v.heading_point(beta))
            .norm_sqr(),
    )
}

#[test]
fn heave_variance_follows_the_directional_transfer_integral() {
    // Head sea (180°) spread with s = 1, 1000 components, the vessel in DP. Three figures:
    // - measured: the variance of the heave over 100–600 s (the memory transients of the start
    //   decay within 100 s, docs/simulate.md). For a fixed realisation of 200 components spaced
    //   ~0.1 rad/s the record variance converges to its steady-state value as 1/(T Δω): cross
    //   terms of components Δω = 0.02 rad/s apart average to sinc(Δω T/2) ≤ 0.2 of their size
    //   over 500 s, which leaves about √(Σ sinc² / N_eff) ≈ 2 % of the variance;
    // - realised: Σ aᵢ²/2 |H₃(ωᵢ, χᵢ − ψ)|² over this realisation's components, the exact
    //   steady-state expectation of a linear system with the data's motion RAO. The simulator
    //   is not that system exactly: it reproduces the RAO within 7.3 % in amplitude at grid
    //   frequencies (docs/simulate.md), and in a long-crested beam sea of this spectrum its heave
    //   variance is 13 % above the same sum (the heave resonance, 5.9 rad/s, lies at the
    //   spectral peak, between grid frequencies; 3–5 % below it at 135° and 180°). Beam
    //   components carry most of the spread sea's heave, so 20 % allowed;
    // - integral: ∫∫ |H₃|² S(ω) D(θ) dθ dω over the realisation's band. The realisation draws one
    //   direction per component, so its sum is a Monte Carlo estimate of the integral with
    //   standard deviation √(Σ (aᵢ²/2)² Var_θ |H₃(ωᵢ, θ)|²), computed here; 4 of those plus 1 %
    //   for the frequency binning allowed.
    // And the spread is seen: the long-crested sea's Σ aᵢ²/2 |H₃(ωᵢ, 180°)|² must lie outside
    // the measured figure's 20 %.
    let v = &model().vessel;
    let (hs, tp, s) = (0.05, 1.1, 1.0);
    let spectrum = Spectrum::Jonswap { hs, tp, gamma: 3.3 };
    let sea_config = SeaConfig::ShortCrested {
        spectrum,
        realisation: Realisation::Binned {
            components: 1000,
            lower: 0.5,
            cutoff: 4.0,
        },
        direction_deg: 180.0,
        spreading: s,
    };
    let record = Record {
        motion_hz: 10.0,
        ..Record::nothing()
    };
    let c = case(&sea_config, 600.0, record);
    let (sea, ..) = build_sea(&c).unwrap();
    let mut heave = Vec::new();
    let mut psi = Vec::new();
    run_case(model(), &c, |t, m| {
        if let Emitted::Motion(x) = m {
            if t as f64 * 1e-9 >= 100.0 {
                heave.push(x.eta[2]);
                psi.push(x.eta[5]);
            }
        }
        Ok::<_, ()>(())
    })
    .unwrap()
    .unwrap();
    let mean = heave.iter().sum::<f64>() / heave.len() as f64;
    let measured = heave.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / heave.len() as f64;
    let psi_max = psi.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    assert!(psi_max < 0.05, "DP holds the heading: {psi_max} rad");

    let realised: f64 = sea
        .components
        .iter()
        .filter_map(|c| Some(0.5 * c.amplitude.powi(2) * heave_rao2(v, c.omega, sea.direction_of(c))?))
        .sum();
    let long_crested: f64 = sea
        .components
        .iter()
        .filter_map(|c| Some(0.5 * c.amplitude.powi(2) * heave_rao2(v, c.omega, PI)?))
        .sum();
    // D(θ) on a 1° grid, normalised numerically; mean and variance of |H₃|² over θ at each ω.
    let thetas: Vec<f64> = (0..360).map(|i| -PI + (i as f64 + 0.5) * TAU / 360.0).collect();
    let d: Vec<f64> = thetas.iter().map(|t| (0.5 * t).cos().powf(2.0 * s)).collect();
    let d_sum: f64 = d.iter().sum();
    let moments = |omega: f64| -> Option<(f64, f64)> {
        let (mut m1, mut m2) = (0.0, 0.0);
        for (t, w) in thetas.iter().zip(&d) {
            let h = heave_rao2(v, omega, PI + t)?;
            m1 += w * h / d_sum;
            m2 += w * h * h / d_sum;
        }
        Some((m1, m2 - m1 * m1))
    };
    let wp = spectrum.peak_frequency();
    let density = spectrum.density_fn();
    let (lo, hi, steps) = (0.5 * wp, 4.0 * wp, 2000);
    let dw = (hi - lo) / steps as f64;
    let integral: f64 = (0..steps)
        .filter_map(|i| {
            let w = lo + (i as f64 + 0.5) * dw;
            Some(density(w) * moments(w)?.0 * dw)
        })
        .sum();
    let mc_sd = sea
        .components
        .iter()
        .filter_map(|c| Some((0.5 * c.amplitude.powi(2)).powi(2) * moments(c.omega)?.1))
        .sum::<f64>()
        .sqrt();
    eprintln!(
        "heave variance: measured {measured:.4e}, realised {realised:.4e} ({:+.1} %), integral {integral:.4e} \
         (realised {:+.1} %, Monte Carlo sd {:.1} %), long-crested {long_crested:.4e} ({:+.1} %)",
        100.0 * (measured / realised - 1.0),
        100.0 * (realised / integral - 1.0),
        100.0 * mc_sd / integral,
        100.0 * (long_crested / measured - 1.0)
    );
    assert!(
        (measured / realised - 1.0).abs() < 0.20,
        "measured {measured} vs realised {realised}"
    );
    assert!(
        (realised - integral).abs() < 4.0 * mc_sd + 0.01 * integral,
        "realised {realised} vs integral {integral} (sd {mc_sd})"
    );
    assert!(
        (long_crested / measured - 1.0).abs() > 0.20,
        "the long-crested prediction {long_crested} is as good as the spread one for {measured}"
    );
}

fn two_peaked(swell_hs: f64) -> SeaConfig {
    SeaConfig::TwoPeaked {
        wind_sea: WaveSystem {
            spectrum: Spectrum::Jonswap {
                hs: 0.04,
                tp: 1.0,
                gamma: 3.3,
            },
            direction_deg: 150.0,
            spreading: Some(5.0),
        },
        swell: WaveSystem {
            spectrum: Spectrum::Jonswap {
                hs: swell_hs,
                tp: 2.0,
                gamma: 5.0,
            },
            direction_deg: 60.0,
            spreading: Some(30.0),
        },
        realisation: Realisation::REALISTIC,
    }
}

#[test]
fn a_two_peaked_sea_shows_both_peaks_and_the_floor_reads_the_dominant() {
    // Wind sea Hs 0.04 m, Tp 1.0 s and swell Hs 0.02 m, Tp 2.0 s: the wind sea's peak density
    // is 1.6 times the swell's, so it is the dominant system. The elevation at one point over
    // 2¹⁵ samples at 10 Hz, Welch with 256-sample segments (bins of 0.245 rad/s, 255
    // half-overlapping segments) smoothed over 3 bins: each ordinate scatters by a few %,
    // while one bin from its peak the wind sea's spectrum falls by 16 % (γ = 3.3, σ ωp = 0.44
    // rad/s) and the swell's by half (γ = 5, σ ωp = 0.22 rad/s), so each peak is found within one
    // bin. The trough between them (at 4–5 rad/s, where the sum of the spectra is below a tenth
    // of the swell's peak) is
    // required below half of the lower peak.
    let c = case(&two_peaked(0.02), 10.0, Record::nothing());
    let (sea, hs, tp, label, _) = build_sea(&c).unwrap();
    assert_eq!(sea.components.len(), 400);
    assert!((hs - (0.04f64.powi(2) + 0.02f64.powi(2)).sqrt()).abs() < 1e-15);
    assert_eq!(tp, 1.0);
    assert_eq!(label.systems.len(), 2);
    assert!(label.systems[0].dominant && !label.systems[1].dominant);
    let ratio = label.systems[0].peak_density / label.systems[1].peak_density;
    assert!(
        (1.3..2.0).contains(&ratio),
        "wind over swell peak density {ratio}"
    );

    let (n, dt) = (1usize << 15, 0.1);
    let z: Vec<f64> = (0..n).map(|j| sea.elevation(j as f64 * dt, 0.0, 0.0)).collect();
    let spectrum = welch(&z, dt, 256);
    let smooth: Vec<(f64, f64)> = (1..spectrum.len() - 1)
        .map(|k| {
            (
                spectrum[k].0,
                (spectrum[k - 1].1 + spectrum[k].1 + spectrum[k + 1].1) / 3.0,
            )
        })
        .collect();
    let bin = TAU / (256.0 * dt);
    let (w_wind, w_swell) = (TAU / 1.0, TAU / 2.0);
    let argmax = |range: std::ops::Range<f64>| {
        smooth
            .iter()
            .copied()
            .filter(|(w, _)| range.contains(w))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap()
    };
    let (wind_peak, wind_s) = argmax(0.0..100.0);
    let (swell_peak, swell_s) = argmax(0.0..(w_wind * w_swell).sqrt());
    let trough = smooth
        .iter()
        .filter(|(w, _)| *w > swell_peak && *w < wind_peak)
        .map(|s| s.1)
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "two-peaked: peaks at {wind_peak:.3} rad/s (wind sea {w_wind:.3}) and {swell_peak:.3} (swell {w_swell:.3}), \
         bin {bin:.3}; densities {wind_s:.3e}, {swell_s:.3e}, trough {trough:.3e}"
    );
    assert!((wind_peak - w_wind).abs() <= bin, "dominant peak at {wind_peak}");
    assert!((swell_peak - w_swell).abs() <= bin, "swell peak at {swell_peak}");
    assert!(
        trough < 0.5 * swell_s.min(wind_s),
        "no trough between the peaks: {trough}"
    );

    // The wave-elevation floor on the same record: Hs = 4√m0 is the total (the realisations
    // leave 0.4 % of m0 outside their bands; the record's m0 of a fixed realisation over
    // 3277 s is within 1 % of Σ a²/2), Tp the dominant system's peak, read from the
    // periodogram's highest line: the component nearest the wind sea's peak, within one
    // component spacing (0.11 rad/s, 2 %) of it; 3 % allowed.
    let (floor_hs, floor_tp) = hs_tp_from_elevation(&z, 1.0 / dt, 0.33, 3.0).unwrap();
    eprintln!("floor: Hs {floor_hs:.4} m (label {hs:.4}), Tp {floor_tp:.3} s (label {tp})");
    assert!((floor_hs / hs - 1.0).abs() < 0.02, "floor Hs {floor_hs}");
    assert!((floor_tp / tp - 1.0).abs() < 0.03, "floor Tp {floor_tp}");
}

fn label_of(c: &CaseConfig) -> (SeaState, Vec<(f64, f64, f64, f64)>) {
    let mut label = None;
    let mut waves = Vec::new();
    run_case(model(), c, |t, m| {
        match m {
            Emitted::Label(l) => label = Some(l),
            Emitted::WaveElevation(w) => {
                waves.push((t as f64 * 1e-9, w.north.unwrap(), w.east.unwrap(), w.elevation))
            }
            _ => {}
        }
        Ok::<_, ()>(())
    })
    .unwrap()
    .unwrap();
    (label.unwrap(), waves)
}

#[test]
fn labels_say_the_total_hs_and_the_dominant_system() {
    let record = Record {
        wave_elevation_hz: 10.0,
        ..Record::nothing()
    };
    // Wind sea dominant.
    let c = case(&two_peaked(0.02), 5.0, record.clone());
    let (sea, ..) = build_sea(&c).unwrap();
    let (label, waves) = label_of(&c);
    assert!((label.hs - 0.02f64.hypot(0.04)).abs() < 1e-15, "{}", label.hs);
    assert_eq!((label.tp, label.direction_deg, label.sector), (1.0, 150.0, 6));
    assert_eq!(label.sea_state, Some(3));
    assert_eq!(label.spectrum.name, "two-peaked");
    assert_eq!(label.spectrum.components, Some(400));
    let roles: Vec<_> = label
        .spectrum
        .systems
        .iter()
        .map(|s| (s.role.as_str(), s.dominant))
        .collect();
    assert_eq!(roles, [("wind-sea", true), ("swell", false)]);
    assert_eq!(label.spectrum.systems[1].direction_deg, 60.0);
    assert_eq!(label.spectrum.systems[1].spreading, Some(30.0));
    // The recorded elevation is the sea's at the vessel, every component in its own direction.
    // (The log time in ns gives t to 1e-9 s: equal to 1e-9 of the elevation's scale.)
    for (t, n, e, z) in &waves {
        assert!((z - sea.elevation(*t, *n, *e)).abs() < 1e-9 * 0.05, "t {t}: {z}");
    }
    // A swell of Hs 0.035 m has the higher peak: the label follows it.
    let (label, _) = label_of(&case(&two_peaked(0.035), 1.0, record.clone()));
    assert_eq!((label.tp, label.direction_deg, label.sector), (2.0, 60.0, 3));
    assert!(label.spectrum.systems[1].dominant && !label.spectrum.systems[0].dominant);
    // A short-crested sea: the spectrum's label with its spreading, no systems.
    let short = SeaConfig::ShortCrested {
        spectrum: Spectrum::Ittc { hs: 0.03, tp: 1.0 },
        realisation: Realisation::REALISTIC,
        direction_deg: -30.0,
        spreading: 6.0,
    };
    let (label, _) = label_of(&case(&short, 1.0, record));
    assert_eq!(
        (label.hs, label.tp, label.direction_deg, label.sector),
        (0.03, 1.0, 330.0, 12)
    );
    assert_eq!(label.spectrum.name, "ittc");
    assert_eq!(label.spectrum.spreading, Some(6.0));
    assert!(label.spectrum.systems.is_empty());
    let json = serde_json::to_value(&label).unwrap();
    assert!(json["spectrum"].get("systems").is_none());
}

#[test]
fn a_short_crested_sea_keeps_the_long_crested_components() {
    // Same seed: the same amplitudes, frequencies and phases as the irregular sea, only the
    // directions added (from their own random stream).
    let spectrum = Spectrum::Jonswap {
        hs: 0.05,
        tp: 1.2,
        gamma: 3.3,
    };
    let long = SeaConfig::Irregular {
        spectrum,
        realisation: Realisation::REALISTIC,
        direction_deg: 120.0,
    };
    let short = SeaConfig::ShortCrested {
        spectrum,
        realisation: Realisation::REALISTIC,
        direction_deg: 120.0,
        spreading: 3.0,
    };
    let (a, ..) = build_sea(&case(&long, 1.0, Record::nothing())).unwrap();
    let (b, ..) = build_sea(&case(&short, 1.0, Record::nothing())).unwrap();
    assert!(a.is_long_crested() && !b.is_long_crested());
    for (x, y) in a.components.iter().zip(&b.components) {
        assert_eq!((x.amplitude, x.omega, x.phase), (y.amplitude, y.omega, y.phase));
    }
    // Case files: the new kinds read and write back the same; unknown fields are refused.
    for sea in [short, two_peaked(0.02)] {
        let text = serde_json::to_string(&sea).unwrap();
        assert_eq!(serde_json::from_str::<SeaConfig>(&text).unwrap(), sea);
    }
    let bad = r#"{"kind": "short-crested", "spectrum": {"name": "ittc", "hs": 0.03, "tp": 1.0},
                  "direction_deg": 0, "spreading": 2, "spread": 3}"#;
    assert!(serde_json::from_str::<SeaConfig>(bad).is_err());
    let bad = serde_json::json!({ "id": "bad", "sea": {"kind": "short-crested",
        "spectrum": {"name": "ittc", "hs": 0.03, "tp": 1.0}, "direction_deg": 0, "spreading": 0.5} });
    let e = build_sea(&case_json(bad)).unwrap_err().to_string();
    assert!(e.contains("spreading"), "{e}");
}

/// SHA-256 of every message a case emits (log time, topic index and the message's JSON, which
/// writes each f64 by its shortest round-trip form, so equal digests mean equal bits) and of the
/// sea's components as `case.json` records them.
fn digest(c: &CaseConfig) -> String {
    let mut h = Sha256::new();
    let (sea, ..) = build_sea(c).unwrap();
    h.update(serde_json::to_vec(&sea.components).unwrap());
    h.update(sea.direction.to_bits().to_le_bytes());
    crate::common::hash_case(&mut h, model(), c);
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Long-crested cases of every kind, with every topic recorded and the mean drift on in one.
pub fn golden_cases() -> Vec<CaseConfig> {
    [
        serde_json::json!({ "id": "golden-jonswap", "duration_s": 3.0, "seed": 5, "drift": true,
            "sea": { "kind": "irregular", "spectrum": { "name": "jonswap", "hs": 0.06, "tp": 1.3, "gamma": 3.3 },
                     "direction_deg": 150.0 } }),
        serde_json::json!({ "id": "golden-thesis", "duration_s": 3.0, "seed": 9,
            "sea": { "kind": "irregular", "spectrum": { "name": "ittc", "hs": 0.03, "tp": 1.0 },
                     "realisation": { "kind": "thesis", "grid": 40, "components": 5, "cutoff": 3.0 },
                     "direction_deg": 45.0 } }),
        serde_json::json!({ "id": "golden-regular", "duration_s": 2.0, "seed": 1,
            "sea": { "kind": "regular", "height_m": 0.04, "period_s": 1.1, "direction_deg": 200.0 } }),
    ]
    .into_iter()
    .map(|v| {
        // The label once, as it was written then (it is now repeated at 1 Hz by default).
        let mut c = case_json(v);
        c.record.truth_hz = 0.0;
        c
    })
    .collect()
}

#[test]
fn long_crested_seas_give_the_messages_they_gave_before_short_crested_seas_existed() {
    // Digests of the same cases computed with the simulator as it was before this module's
    // seas (commit aa7a9e4): a long-crested sea keeps its components, random draws and forces
    // to the bit. Any change of the physics of long-crested seas changes them, on purpose.
    let expected = [
        ("golden-jonswap", GOLDEN[0]),
        ("golden-thesis", GOLDEN[1]),
        ("golden-regular", GOLDEN[2]),
    ];
    for (c, (id, want)) in golden_cases().iter().zip(expected) {
        assert_eq!(c.id, id);
        assert_eq!(digest(c), want, "{id}");
    }
}

const GOLDEN: [&str; 3] = [
    "a455f935ae3844510a773bdd28dba71379ea9c6fddb47f4af027731f25d70137",
    "9ee613c33f02ea309b41717c0278bb4c24926745ec0216a4f865b977ca851659",
    "1155898e3e6c22ee9ccfc26e914bf9b1eea4400400c183c5bf74fbabc66127f9",
];
