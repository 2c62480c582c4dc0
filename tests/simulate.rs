//! Physics of the simulator, checked the way a naval architect would: steady-state response
//! against the vessel data's motion RAOs, free-decay periods, the statistics of a long
//! irregular sea, the IMU against the motion it measures, symmetry, and station keeping.

use crate::common;

use std::sync::OnceLock;

use common::harmonic;

use seastate::simulate::case::{run_case, CaseConfig, DpCase, Emitted, Record, SeaConfig, VesselModel};
use seastate::simulate::vessel::Vessel;
use seastate::simulate::waves::{Realisation, Spectrum};

fn model() -> &'static VesselModel {
    static MODEL: OnceLock<VesselModel> = OnceLock::new();
    MODEL.get_or_init(|| VesselModel::prepare(Vessel::csad()).unwrap())
}

/// Only the truth motion, at 100 Hz: fast cases for physics checks.
fn motion_only() -> Record {
    Record {
        motion_hz: 100.0,
        truth_hz: 0.0,
        ..Record::nothing()
    }
}

fn case(sea: SeaConfig, duration: f64) -> CaseConfig {
    CaseConfig {
        id: "test".into(),
        duration_s: duration,
        dt_s: 0.01,
        seed: 11,
        epoch_ns: 0,
        sea,
        drift: false,
        dp: DpCase::default(),
        imu_rate_hz: 100.0,
        rig: None,
        record: motion_only(),
        initial_offset: [0.0; 6],
        earth_rate_latitude_deg: None,
        vessel_perturbation: None,
        interpolation: Default::default(),
        sea_state: None,
    }
}

/// (t, η, ν, ν̇) of every motion sample.
type Track = Vec<(f64, [f64; 6], [f64; 6], [f64; 6])>;

fn run(c: &CaseConfig) -> (Track, Vec<Emitted>) {
    let mut track = Vec::new();
    let mut other = Vec::new();
    run_case(model(), c, |t, m| {
        match m {
            Emitted::Motion(x) => track.push((t as f64 * 1e-9, x.eta, x.nu, x.nu_dot)),
            e => other.push(e),
        }
        Ok::<_, ()>(())
    })
    .unwrap()
    .unwrap();
    (track, other)
}

#[test]
fn regular_waves_reproduce_the_motion_raos() {
    // Steady state of a regular wave of amplitude ζa: each DOF oscillates as ζa·H(ω, β) with H
    // the motion RAO of the vessel data (its phase relative to the elevation at CO).
    // Tolerance 10 % (the issue's): the hull uses a rational fit of the radiation forces (a few
    // % off A(ω), B(ω) in the wave band) and one constant roll damping calibrated against the
    // roll RAO; both are the model, the RAO is the data. Phase within 10° where the response
    // is above 5 % of its long-wave value. The frequencies are grid points of the data (T =
    // 1.53, 1.19, 1.01 s): between them the tabulated RAO is only a linear interpolation of a
    // curve with sharp features (heave cancels near 7 rad/s in head sea), not data.
    let v = &model().vessel;
    let mut worst = 0.0f64;
    let grid = |target: f64| {
        *v.omega
            .iter()
            .min_by(|a, b| (*a - target).abs().total_cmp(&(*b - target).abs()))
            .unwrap()
    };
    for omega in [grid(4.1), grid(5.3), grid(6.2)] {
        for beta_deg in [180.0f64, 135.0, 90.0, 45.0] {
            let period = std::f64::consts::TAU / omega;
            let za = 0.01;
            let c = case(
                SeaConfig::Regular {
                    height_m: 2.0 * za,
                    period_s: period,
                    direction_deg: beta_deg,
                    phase_rad: 0.0,
                },
                60.0,
            );
            let (track, _) = run(&c);
            // The last 20 s: at least 12 periods after 40 s of settling (heave and pitch
            // damping ratios are 0.1–0.3, roll with its calibrated damping about 0.3).
            let tail: Vec<_> = track.iter().filter(|s| s.0 >= 40.0).collect();
            let ts: Vec<f64> = tail.iter().map(|s| s.0).collect();
            let fp = v.frequency_point(omega).unwrap();
            let hp = v.heading_point(beta_deg.to_radians());
            for (dof, floor) in [(2usize, 1.0), (3, 0.02), (4, 0.02)] {
                let rao = v.motion_rao.interpolate(dof, fp, hp);
                if rao.norm() < 0.05 * floor {
                    continue; // roll in head sea: nothing to compare
                }
                let xs: Vec<f64> = tail.iter().map(|s| s.1[dof]).collect();
                let got = harmonic(&ts, &xs, omega) / za;
                let err = (got.norm() / rao.norm() - 1.0).abs();
                let phase = ((got / rao).arg()).to_degrees().abs();
                worst = worst.max(err);
                assert!(
                    err < 0.10 && phase < 10.0,
                    "ω {omega} β {beta_deg} dof {dof}: |H| {:.4} vs RAO {:.4} ({:.1} %), phase off {phase:.1}°",
                    got.norm(),
                    rao.norm(),
                    100.0 * err
                );
            }
        }
    }
    eprintln!(
        "worst amplitude error against the motion RAOs: {:.1} %",
        100.0 * worst
    );
}

fn calm(offset: [f64; 6], duration: f64) -> CaseConfig {
    CaseConfig {
        initial_offset: offset,
        ..case(SeaConfig::Calm {}, duration)
    }
}

/// Mean period between upward zero crossings of x − mean(x) over the first `cycles` cycles.
fn decay_period(track: &Track, dof: usize, cycles: usize) -> f64 {
    let xs: Vec<f64> = track.iter().map(|s| s.1[dof]).collect();
    let tail_mean = xs[xs.len() * 3 / 4..].iter().sum::<f64>() / (xs.len() - xs.len() * 3 / 4) as f64;
    let mut ups = Vec::new();
    for i in 1..xs.len() {
        let (a, b) = (xs[i - 1] - tail_mean, xs[i] - tail_mean);
        if a < 0.0 && b >= 0.0 {
            // Linear interpolation of the crossing time.
            ups.push(track[i - 1].0 + (track[i].0 - track[i - 1].0) * (-a / (b - a)));
        }
        if ups.len() > cycles {
            break;
        }
    }
    assert!(ups.len() > cycles, "dof {dof}: only {} crossings", ups.len());
    (ups[cycles] - ups[0]) / cycles as f64
}

#[test]
fn free_decay_periods_are_the_natural_periods() {
    // Released from a heave, roll or pitch offset in calm water, the hull oscillates at its
    // natural period T = 2π √((M + A(ωn))_ii / C_ii) (uncoupled; Faltinsen 1990 §3). Within 5 %:
    // heave and pitch are coupled through C35 and A35 and the decay is damped (a damped
    // period is longer by 1/√(1 − ζ²), 2 % at ζ = 0.2), which the uncoupled estimate ignores.
    let v = &model().vessel;
    for (dof, offset) in [(2usize, 0.01), (3, 3f64.to_radians()), (4, 0.5f64.to_radians())] {
        let mut off = [0.0; 6];
        off[dof] = offset;
        let (track, _) = run(&calm(off, 12.0));
        let measured = decay_period(&track, dof, 3);
        let (tn, _) = v.natural_period(dof);
        eprintln!("dof {dof}: decay period {measured:.4} s, natural period {tn:.4} s");
        assert!(
            (measured / tn - 1.0).abs() < 0.05,
            "dof {dof}: decay {measured:.4} s vs natural {tn:.4} s"
        );
    }
}

/// Welch estimate of a one-sided spectrum [m² s/rad] with Hann windows of `seg` samples and
/// 50 % overlap, at ω_k = 2π k/(seg·dt) for k < kmax.
fn welch(x: &[f64], dt: f64, seg: usize, kmax: usize) -> Vec<(f64, f64)> {
    let win: Vec<f64> = (0..seg)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / seg as f64).cos())
        .collect();
    let u: f64 = win.iter().map(|w| w * w).sum::<f64>();
    let mut acc = vec![0.0; kmax];
    let mut count = 0;
    let mut start = 0;
    while start + seg <= x.len() {
        let s = &x[start..start + seg];
        let mean = s.iter().sum::<f64>() / seg as f64;
        for (k, a) in acc.iter_mut().enumerate() {
            let (mut re, mut im) = (0.0, 0.0);
            for (i, (xi, wi)) in s.iter().zip(&win).enumerate() {
                let ph = std::f64::consts::TAU * (k * i) as f64 / seg as f64;
                re += (xi - mean) * wi * ph.cos();
                im -= (xi - mean) * wi * ph.sin();
            }
            *a += re * re + im * im;
        }
        count += 1;
        start += seg / 2;
    }
    // One-sided density in ω: 2·|X|²·dt / (U·2π).
    acc.iter()
        .enumerate()
        .map(|(k, a)| {
            (
                std::f64::consts::TAU * k as f64 / (seg as f64 * dt),
                2.0 * a / count as f64 * dt / (u * std::f64::consts::TAU),
            )
        })
        .collect()
}

#[test]
fn a_long_irregular_sea_has_the_requested_hs_and_tp() {
    // 30 minutes of the realistic realisation (200 components drawn in bins): 4√m0 of the
    // recorded elevation within 3 % of Hs (the realisation leaves 0.4 % of m0 outside its band;
    // a 30-minute record of a sea with Tp ≈ 1.2 s holds some 1500 waves, so the sampling error of
    // m0 is about 1/√(T·Δω_s/π) ≈ 2 % at worst), and the Welch spectrum peaks within one
    // frequency bin (2π/60 s = 0.105 rad/s) of 2π/Tp. Each Welch ordinate of 59 half-overlapping
    // segments still scatters by about 1/√(59·0.7) ≈ 15 %, as much as the spectrum falls two
    // bins from its peak, so the peak is read from the spectrum smoothed over 5 bins (a
    // 0.5 rad/s band, narrower than JONSWAP's peak).
    let (hs, tp) = (0.05, 1.2);
    let mut c = case(
        SeaConfig::Irregular {
            spectrum: Spectrum::Jonswap { hs, tp, gamma: 3.3 },
            realisation: Realisation::REALISTIC,
            direction_deg: 150.0,
        },
        1800.0,
    );
    c.record = Record {
        wave_elevation_hz: 10.0,
        motion_hz: 0.0,
        ..motion_only()
    };
    let (_, emitted) = run(&c);
    let zeta: Vec<f64> = emitted
        .iter()
        .filter_map(|e| {
            if let Emitted::WaveElevation(w) = e {
                Some(w.elevation)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(zeta.len(), 18001);
    let mean = zeta.iter().sum::<f64>() / zeta.len() as f64;
    let m0 = zeta.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / zeta.len() as f64;
    let hs_rec = 4.0 * m0.sqrt();
    eprintln!("Hs from the record: {hs_rec:.5} m (requested {hs})");
    assert!((hs_rec / hs - 1.0).abs() < 0.03, "Hs {hs_rec}");
    let spectrum = welch(&zeta, 0.1, 600, 200);
    let smooth: Vec<(f64, f64)> = (2..spectrum.len() - 2)
        .map(|k| {
            (
                spectrum[k].0,
                spectrum[k - 2..=k + 2].iter().map(|s| s.1).sum::<f64>() / 5.0,
            )
        })
        .collect();
    let (w_peak, _) = smooth.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    let wp = std::f64::consts::TAU / tp;
    let bin = std::f64::consts::TAU / 60.0;
    eprintln!("spectral peak {w_peak:.3} rad/s, requested {wp:.3}, bin {bin:.3}");
    assert!((w_peak - wp).abs() <= bin, "peak {w_peak} vs {wp}");
    let m0_spec: f64 = spectrum.iter().map(|s| s.1).sum::<f64>() * bin;
    assert!(
        (m0_spec / m0 - 1.0).abs() < 0.05,
        "Welch m0 {m0_spec} vs variance {m0}"
    );
}

fn irregular(hs: f64, tp: f64, direction: f64, duration: f64) -> CaseConfig {
    case(
        SeaConfig::Irregular {
            spectrum: Spectrum::Jonswap { hs, tp, gamma: 3.3 },
            realisation: Realisation::REALISTIC,
            direction_deg: direction,
        },
        duration,
    )
}

#[test]
fn noise_free_imus_measure_the_second_derivative_of_their_position() {
    // p_s = p + R(Θ) l (thesis eq. 23); the accelerometer must read R_s^bᵀ R_n^b (p̈_s − g^n).
    // p̈_s by central differences of the recorded motion at 100 Hz has a truncation error of
    // h²/12·|d⁴p/dt⁴| ≈ (0.01²/12)·ω²·|p̈| ≈ 7e-4·|p̈| at ω = 9 rad/s, the top of the sea: the
    // dynamic part of the reading must agree to 1 % RMS.
    let mut c = irregular(0.06, 1.3, 120.0, 20.0);
    c.record = Record {
        imu: true,
        ..motion_only()
    };
    let (track, emitted) = run(&c);
    let rig = seastate::simulate::imu::Rig::thesis_table_10();
    for (i, spec) in rig.imus.iter().enumerate() {
        let readings: Vec<[f64; 3]> = emitted
            .iter()
            .filter_map(|e| match e {
                Emitted::Imu(k, m) if *k == i => Some(m.linear_acceleration.to_array()),
                _ => None,
            })
            .collect();
        assert_eq!(readings.len(), track.len());
        let r_bs = spec.sensor_to_body();
        let lever = spec.lever();
        let pos = |k: usize| {
            let e = track[k].1;
            nalgebra::Vector3::new(e[0], e[1], e[2])
                + seastate::simulate::kinematics::rotation(e[3], e[4], e[5]) * lever
        };
        let h = 0.01;
        let (mut err2, mut sig2) = (0.0, 0.0);
        let mean = readings
            .iter()
            .fold([0.0; 3], |a, r| [a[0] + r[0], a[1] + r[1], a[2] + r[2]])
            .map(|v| v / readings.len() as f64);
        for k in 1..track.len() - 1 {
            let p_dd = (pos(k + 1) - 2.0 * pos(k) + pos(k - 1)) / (h * h);
            let e = track[k].1;
            let f_b = seastate::simulate::kinematics::rotation(e[3], e[4], e[5]).transpose()
                * (p_dd - nalgebra::Vector3::new(0.0, 0.0, model().vessel.g));
            let f_s = r_bs.transpose() * f_b;
            for a in 0..3 {
                err2 += (f_s[a] - readings[k][a]).powi(2);
                sig2 += (readings[k][a] - mean[a]).powi(2);
            }
        }
        let rel = (err2 / sig2).sqrt();
        eprintln!(
            "{}: finite-difference mismatch {:.3} % of the dynamic signal",
            spec.id,
            100.0 * rel
        );
        assert!(rel < 0.01, "{}: {rel}", spec.id);
    }
}

fn roll_series(direction: f64) -> Vec<f64> {
    let (track, _) = run(&irregular(0.05, 1.3, direction, 30.0));
    track.iter().map(|s| s.1[3]).collect()
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

#[test]
fn roll_is_symmetric_about_the_centre_plane() {
    // A port–starboard symmetric hull: in head sea the waves excite no roll; beam seas from port
    // and from starboard (β = 90° and 270°, the same waves) give the same roll with opposite
    // sign. Not exactly: the DP's measurement noise is the same draw, not mirrored, and drives
    // a little sway–yaw–roll of its own.
    let head = roll_series(180.0);
    let port = roll_series(90.0);
    let starboard = roll_series(270.0);
    let (r_head, r_beam) = (rms(&head), rms(&port));
    eprintln!("roll RMS: head {r_head:.2e} rad, beam {r_beam:.2e} rad");
    assert!(
        r_head < 0.01 * r_beam,
        "head sea rolls: {r_head} vs beam {r_beam}"
    );
    let sum: Vec<f64> = port.iter().zip(&starboard).map(|(a, b)| a + b).collect();
    assert!(
        rms(&sum) < 0.01 * r_beam,
        "mirror mismatch {}",
        rms(&sum) / r_beam
    );
}

/// Moving average over `w` samples, aligned with the window's centre.
fn low_pass(x: &[f64], w: usize) -> Vec<f64> {
    (w..=x.len())
        .map(|k| x[k - w..k].iter().sum::<f64>() / w as f64)
        .collect()
}

#[test]
fn dp_holds_station_in_the_highest_sea_state() {
    // Table 3, sea state 4 (Hs 0.06–0.09 m, Tp 1.25–1.44 s): Hs 0.09 m, Tp 1.35 s, bow-quartering
    // (β = 150°), first-order wave loads as in the thesis' data, for 10 minutes. The DP answers
    // for the low-frequency motion (the observer filters the wave-frequency motion out, on
    // purpose: no thruster can follow 5 rad/s). Stated bounds on the low-frequency error (10-s
    // moving average) after the first minute, model scale (full scale ×90): horizontal max
    // 0.05 m (4.5 m), RMS 0.01 m; heading max 3°. The wave-frequency motion is reported.
    // (With the mean drift on, this sea pushes with about 2.5 N in surge and 3 N in sway, at the
    // limit of the model's thrusters; docs/simulate.md reports that case.)
    let c = irregular(0.09, 1.35, 150.0, 600.0);
    let (track, _) = run(&c);
    let series =
        |dof: usize| -> Vec<f64> { track.iter().filter(|s| s.0 >= 55.0).map(|s| s.1[dof]).collect() };
    let (n, e, psi) = (series(0), series(1), series(5));
    let w = 1000;
    let (n_lf, e_lf, psi_lf) = (low_pass(&n, w), low_pass(&e, w), low_pass(&psi, w));
    let horizontal: Vec<f64> = n_lf.iter().zip(&e_lf).map(|(a, b)| a.hypot(*b)).collect();
    let max_pos = horizontal.iter().copied().fold(0.0, f64::max);
    let max_psi = psi_lf.iter().fold(0.0f64, |a, v| a.max(v.abs())).to_degrees();
    let wf_n: Vec<f64> = n_lf.iter().enumerate().map(|(k, lf)| n[k + w / 2] - lf).collect();
    eprintln!(
        "station keeping, low frequency: position max {max_pos:.4} m, RMS {:.4} m, heading max {max_psi:.2}°; \
         wave-frequency surge RMS {:.4} m",
        rms(&horizontal),
        rms(&wf_n)
    );
    assert!(max_pos < 0.05 && rms(&horizontal) < 0.01 && max_psi < 3.0);
}

#[test]
fn dp_brings_the_vessel_back_to_its_set_point() {
    // Released 0.2 m north, 0.1 m east and 5° off its set-point in calm water, the DP returns
    // it within 1 cm and 0.5° in under 60 s (model scale).
    let (track, _) = run(&calm([0.2, 0.1, 0.0, 0.0, 0.0, 5f64.to_radians()], 90.0));
    let settled = track
        .iter()
        .rposition(|s| (s.1[0].powi(2) + s.1[1].powi(2)).sqrt() > 0.01 || s.1[5].to_degrees().abs() > 0.5)
        .map_or(0.0, |k| track[k].0);
    eprintln!("settled after {settled:.1} s");
    assert!(settled < 60.0, "still off after {settled} s");
}

#[test]
fn a_twenty_minute_run_stays_finite() {
    let (track, _) = run(&irregular(0.08, 1.3, 60.0, 1200.0));
    assert_eq!(track.len(), 120_001);
    assert!(track
        .iter()
        .all(|s| s.1.iter().chain(&s.2).chain(&s.3).all(|v| v.is_finite())));
}

#[test]
fn bad_cases_are_refused_by_name() {
    let err = |c: CaseConfig| {
        run_case(model(), &c, |_, _| Ok::<_, ()>(()))
            .unwrap_err()
            .to_string()
    };
    let e = err(irregular(-0.05, 1.2, 0.0, 10.0));
    assert!(e.contains("hs"), "{e}");
    let e = err(irregular(0.05, f64::NAN, 0.0, 10.0));
    assert!(e.contains("tp"), "{e}");
    let e = err(case(
        SeaConfig::Regular {
            height_m: 0.02,
            period_s: 0.5,
            direction_deg: 0.0,
            phase_rad: 0.0,
        },
        10.0,
    ));
    assert!(
        e.contains("period_s") && e.contains("outside the vessel data"),
        "{e}"
    );
    let e = err(CaseConfig {
        dt_s: 0.2,
        ..irregular(0.05, 1.2, 0.0, 10.0)
    });
    assert!(e.contains("dt_s"), "{e}");
    let mut c = irregular(0.05, 1.2, 0.0, 10.0);
    c.record.pose_hz = 30.0;
    let e = err(c);
    assert!(e.contains("record.pose_hz") && e.contains("whole number"), "{e}");
    // A step that the DP's position sensor rate (50 Hz) is not a whole number of.
    let mut c = CaseConfig {
        dt_s: 0.03,
        imu_rate_hz: 100.0 / 3.0,
        ..irregular(0.05, 1.2, 0.0, 1.0)
    };
    c.record = Record {
        truth_hz: 0.0,
        ..Record::nothing()
    };
    let e = err(c);
    assert!(
        e.contains("dt_s (the DP reads positions at 50 Hz)") && e.contains("whole number"),
        "{e}"
    );
    // The DP's measurements exist at 50 Hz only: 20 Hz (every 2.5th) or 100 Hz cannot be
    // recorded as asked, where they were once written at 10 and 50 Hz without a word.
    for hz in [20.0, 100.0] {
        let mut c = irregular(0.05, 1.2, 0.0, 1.0);
        c.record.measurement_hz = hz;
        let e = err(c);
        assert!(
            e.contains("record.measurement_hz") && e.contains("50 Hz"),
            "{hz}: {e}"
        );
    }
    let mut c = irregular(0.05, 1.2, 0.0, 1.0);
    c.record.measurement_hz = 25.0;
    assert!(
        run_case(model(), &c, |_, _| Ok::<_, ()>(())).is_ok(),
        "25 Hz divides 50 Hz"
    );
    let mut c = irregular(0.05, 1.2, 0.0, 1.0);
    c.dp.measurement_noise = [-0.001, 0.1];
    let e = err(c);
    assert!(e.contains("dp.measurement_noise"), "{e}");
}

#[test]
fn a_sea_beyond_the_data_is_warned_about() {
    // Tp 0.84 s (ωp 7.5 rad/s) with components up to 4 ωp: much of the sea lies above the
    // data's 9.36 rad/s and excites nothing; the summary says so.
    let mut warnings = Vec::new();
    let c = irregular(0.02, 0.84, 0.0, 2.0);
    let s = run_case(model(), &c, |_, _| Ok::<_, ()>(())).unwrap().unwrap();
    warnings.extend(s.warnings);
    assert!(
        warnings.iter().any(|w| w.contains("outside the vessel data")),
        "{warnings:?}"
    );
}

#[test]
fn a_coplanar_rig_is_warned_about() {
    // Four IMUs at the same height: the 12-unknown fusion of the thesis cannot be solved.
    let mut rig = seastate::simulate::imu::Rig::thesis_table_10();
    for imu in &mut rig.imus {
        imu.position_m[2] = 0.05;
    }
    let c = CaseConfig {
        rig: Some(rig),
        ..irregular(0.03, 1.1, 30.0, 1.0)
    };
    let s = run_case(model(), &c, |_, _| Ok::<_, ()>(())).unwrap().unwrap();
    assert!(
        s.warnings.iter().any(|w| w.contains("lie in one plane")),
        "{:?}",
        s.warnings
    );
    let s = run_case(model(), &irregular(0.03, 1.1, 30.0, 1.0), |_, _| Ok::<_, ()>(()))
        .unwrap()
        .unwrap();
    assert!(
        s.warnings.iter().all(|w| !w.contains("one plane")),
        "Table 10 is not coplanar"
    );
}

/// SHA-256 of every message a case emits (log time, IMU index and the message's JSON, which
/// writes each f64 by its shortest round-trip form, so equal digests mean equal bits) and of
/// its summary.
fn digest(c: &CaseConfig) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    let summary = crate::common::hash_case(&mut h, model(), c);
    h.update(serde_json::to_vec(&summary).unwrap());
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn the_dp_and_its_position_reference_give_the_messages_they_gave_before() {
    // Digests of cases the sea golden cases (seas.rs) leave out, computed with the simulator
    // as it was before run_case was split and the DP's sensor rate and noise came from its
    // configuration: a set-point heading of 180° (η_d and η̂ wrapped to −π, the heading error
    // at ±π), the case's own measurement noise (in degrees), the DP off (the position still
    // measured and recorded), a calm start at a yaw of −π and DP gains off the default.
    let cases = [
        serde_json::json!({ "id": "heading-180", "duration_s": 2.0, "seed": 2,
            "sea": { "kind": "irregular", "spectrum": { "name": "jonswap", "hs": 0.06, "tp": 1.3, "gamma": 3.3 },
                     "direction_deg": 150.0 },
            "dp": { "setpoint": [0.1, -0.2, 180], "measurement_noise": [0.002, 0.5] } }),
        serde_json::json!({ "id": "no-dp", "duration_s": 2.0, "seed": 4,
            "sea": { "kind": "regular", "height_m": 0.04, "period_s": 1.1, "direction_deg": 200.0 },
            "dp": { "enabled": false } }),
        serde_json::json!({ "id": "yaw-pi", "duration_s": 2.0, "seed": 4, "sea": { "kind": "calm" },
            "dp": { "gains": { "controller": 1.3, "observer": 0.8 } },
            "initial_offset": [0, 0, 0, 0, 0, -std::f64::consts::PI] }),
    ];
    let got: Vec<String> = cases
        .into_iter()
        .map(|v| digest(&serde_json::from_value(v).unwrap()))
        .collect();
    assert_eq!(got, DP_GOLDEN);
}

// The first case's summary warns of sea energy outside the vessel data (its messages are the
// same as before; the warning's words changed from "above" to "outside", which is what it counts).
const DP_GOLDEN: [&str; 3] = [
    "fcf8449e57aa4db4129707c4c7337f4cacc6642b32228031b5a827f49734247e",
    "7392a9dcca60cb749ca4dd69d49ee9c9c2b5803431cd90698d854994397fe127",
    "9110b3e9454e1474409e4b6bfe7dc1cd68f816676ae0c06fb4dce54655762cef",
];
