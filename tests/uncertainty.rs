//! The vessel as an uncertain model, checked the way a naval architect would: each perturbation
//! changes what it should by the amount the equations say, nothing changes when every
//! perturbation is zero, and the sensors' timing errors have the statistics asked for.

use crate::common;

use std::sync::OnceLock;

use nalgebra::Complex;
use seastate::recording::Recording;
use seastate::simulate::campaign::{preset_case, CampaignSpec};
use seastate::simulate::case::{run_case, CaseConfig, DpCase, Emitted, Record, SeaConfig, VesselModel};
use seastate::simulate::imu::{Rig, SensorErrors};
use seastate::simulate::uncertainty::{DpGains, RaoInterpolation, UncertaintySpec, VesselPerturbation};
use seastate::simulate::vessel::Vessel;
use sha2::{Digest, Sha256};

fn model() -> &'static VesselModel {
    static MODEL: OnceLock<VesselModel> = OnceLock::new();
    MODEL.get_or_init(|| VesselModel::prepare(Vessel::csad()).unwrap())
}

/// The message text of an emitted item (IMUs prefixed with their index).
fn text(e: &Emitted) -> String {
    match e {
        Emitted::Label(x) => serde_json::to_string(x),
        Emitted::Imu(i, x) => serde_json::to_string(x).map(|s| format!("{i}{s}")),
        Emitted::Pose(x) | Emitted::Measurement(x) => serde_json::to_string(x),
        Emitted::Motion(x) => serde_json::to_string(x),
        Emitted::CoAcceleration(x) => serde_json::to_string(x),
        Emitted::WaveElevation(x) => serde_json::to_string(x),
        Emitted::Guidance(x) => serde_json::to_string(x),
        Emitted::Observer(x) => serde_json::to_string(x),
        Emitted::Thrust(x) => serde_json::to_string(x),
    }
    .unwrap()
}

/// SHA-256 of every message and its log time, in emission order.
fn digest(c: &CaseConfig) -> (usize, String) {
    let mut h = Sha256::new();
    let mut n = 0;
    run_case(model(), c, |t, m| {
        h.update(t.to_le_bytes());
        h.update(text(&m).as_bytes());
        n += 1;
        Ok::<_, ()>(())
    })
    .unwrap()
    .unwrap();
    (n, h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// A short case of a preset with every topic the DP writes, its label written once.
fn short_preset_case(preset: &str, index: usize) -> CaseConfig {
    let mut c = preset_case(preset, 42, index).unwrap();
    c.duration_s = 8.0;
    c.record.pose_hz = 50.0;
    c.record.dp_hz = 10.0;
    c.record.motion_hz = 20.0;
    c.record.truth_hz = 0.0;
    c
}

/// Message digests of four short preset cases, recorded with the simulator as it was before
/// the uncertainty model existed (same messages, same order, same log times).
const BEFORE: [(&str, usize, usize, &str); 4] = [
    (
        "realistic",
        3,
        1772,
        "39648fcadeadec634854321f25303e84df9927290dc710709155fce83f421db9",
    ),
    (
        "thesis-irregular-noisy",
        5,
        4811,
        "945e43ef6c45f5abefdfc586b760ed8de8f69fee918c7fd121bad738af784509",
    ),
    (
        "thesis-regular",
        7,
        1611,
        "9e22386a1d94df3e473f9b2a095647975ff296df60b6e482e56384387b5a76d3",
    ),
    (
        "thesis-irregular",
        1,
        4811,
        "7f7c1c790bb19d5a1a30151724d515aeaadbb86951f6806b7fc0dc5d790281cb",
    ),
];

#[test]
fn every_perturbation_at_zero_is_todays_simulation() {
    for (preset, index, count, hash) in BEFORE {
        let plain = short_preset_case(preset, index);
        assert_eq!(digest(&plain), (count, hash.to_string()), "{preset} {index}");
        // The same case with every perturbation present and zero: the perturbed model, the
        // sensor-error path and the gain scaling are identities.
        let mut zero = plain.clone();
        zero.vessel_perturbation = Some(VesselPerturbation::default());
        for imu in &mut zero.rig.get_or_insert_with(Rig::thesis_table_10).imus {
            imu.errors = Some(SensorErrors::default());
        }
        zero.dp.gains = Some(DpGains {
            controller: 1.0,
            observer: 1.0,
        });
        assert_eq!(
            digest(&zero),
            (count, hash.to_string()),
            "{preset} {index}, zero perturbation"
        );
    }
}

fn calm_roll(p: Option<VesselPerturbation>) -> CaseConfig {
    CaseConfig {
        id: "decay".into(),
        duration_s: 20.0,
        dt_s: 0.01,
        seed: 1,
        epoch_ns: 0,
        sea: SeaConfig::Calm {},
        drift: false,
        dp: DpCase::default(),
        imu_rate_hz: 100.0,
        rig: None,
        record: Record {
            motion_hz: 100.0,
            ..Record::nothing()
        },
        initial_offset: [0.0, 0.0, 0.0, 5f64.to_radians(), 0.0, 0.0],
        earth_rate_latitude_deg: None,
        vessel_perturbation: p,
        interpolation: RaoInterpolation::ComplexLinear,
        sea_state: None,
    }
}

/// DOF `dof` of the motion, sampled at 100 Hz.
fn motion(c: &CaseConfig, dof: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    run_case(model(), c, |t, m| {
        if let Emitted::Motion(x) = m {
            out.push((t as f64 * 1e-9, x.eta[dof]));
        }
        Ok::<_, ()>(())
    })
    .unwrap()
    .unwrap();
    out
}

/// Mean period between the first `cycles` upward zero crossings (linearly interpolated).
fn zero_crossing_period(x: &[(f64, f64)], cycles: usize) -> f64 {
    let ups: Vec<f64> = x
        .windows(2)
        .filter(|w| w[0].1 < 0.0 && w[1].1 >= 0.0)
        .map(|w| w[0].0 + (w[1].0 - w[0].0) * (-w[0].1 / (w[1].1 - w[0].1)))
        .take(cycles + 1)
        .collect();
    (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
}

#[test]
fn ten_percent_more_gm_shortens_the_roll_period_by_its_square_root() {
    // T₄ = 2π √((I₄₄ + A₄₄(ω))/C₄₄) and C₄₄ = ρg∇GM_T: +10 % GM gives T'/T = 1/√1.1 = 0.9535
    // when A₄₄ is constant. A₄₄ changes with ω, so the frequency-domain natural periods of the
    // two hulls give the expected ratio (within 0.5 % of 1/√1.1); the free decay, whose period
    // also holds coupling and damping (the same for both hulls to first order), must show that
    // ratio within 1 %.
    let stiff = VesselPerturbation {
        gm_transverse: 0.1,
        ..Default::default()
    };
    let t0 = model().natural_periods()[1];
    let t1 = model()
        .perturbed(&stiff, RaoInterpolation::ComplexLinear)
        .unwrap()
        .natural_periods()[1];
    let expected = t1 / t0;
    assert!((expected * 1.1f64.sqrt() - 1.0).abs() < 0.005, "{t0} {t1}");
    let free = zero_crossing_period(&motion(&calm_roll(None), 3), 8);
    let stiffer = zero_crossing_period(&motion(&calm_roll(Some(stiff)), 3), 8);
    let ratio = stiffer / free;
    assert!(
        (ratio / expected - 1.0).abs() < 0.01,
        "decay {free:.4} → {stiffer:.4} s: ratio {ratio:.4}, expected {expected:.4}"
    );
}

#[test]
fn added_mass_lengthens_the_heave_period_as_the_mass_ratio_says() {
    // T₃ ∝ √((m + A₃₃)/C₃₃): A∞₃₃ + 10 % adds 0.1·A∞₃₃ to A₃₃(ω) at every ω (the memory part
    // A − A∞ unchanged), so the natural period grows by √((m + A₃₃ + 0.1 A∞₃₃)/(m + A₃₃)) with
    // A₃₃ at the new period; the fixed point of the perturbed hull must agree to 0.1 %.
    let heavy = model()
        .perturbed(
            &VesselPerturbation {
                added_mass: [0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
                ..Default::default()
            },
            RaoInterpolation::ComplexLinear,
        )
        .unwrap();
    let (t, w) = heavy.vessel.natural_period(2);
    let v = &model().vessel;
    let m = v.mrb[(2, 2)] + v.added_mass_at(w)[(2, 2)];
    let expected = std::f64::consts::TAU * ((m + 0.1 * model().a_inf[(2, 2)]) / v.c[(2, 2)]).sqrt();
    assert!((t / expected - 1.0).abs() < 1e-3, "{t} vs {expected}");
    let nominal = v.natural_period(2).0;
    assert!(t > nominal, "heavier in heave, slower: {t} vs {nominal}");
}

#[test]
fn potential_damping_scales_the_fluid_memory_kernel() {
    // The retardation K(iω) = B(ω) + iω(A(ω) − A∞) of each DOF pair (i, j) scales by
    // √((1 + δᵢ)(1 + δⱼ)); the tabulated B(ω) follows. Exact up to rounding.
    let d = [0.0, 0.0, 0.2, 0.0, -0.1, 0.0];
    let p = model()
        .perturbed(
            &VesselPerturbation {
                potential_damping: d,
                ..Default::default()
            },
            RaoInterpolation::ComplexLinear,
        )
        .unwrap();
    let before = model().hull.memory.models();
    for (a, b) in before.iter().zip(p.hull.memory.models()) {
        let f = ((1.0 + d[a.row]) * (1.0 + d[a.col])).sqrt();
        for w in [2.0, 5.0, 8.0] {
            let (ka, kb) = (a.response(w), b.response(w));
            assert!(
                (kb - ka * f).norm() <= 1e-12 * (1.0 + ka.norm()),
                "{} {}",
                a.row,
                a.col
            );
        }
    }
    let k = 30;
    assert!((p.vessel.damping[k][(2, 2)] - 1.2 * model().vessel.damping[k][(2, 2)]).abs() < 1e-9);
    let f24 = (1.2f64 * 0.9).sqrt();
    assert!((p.vessel.damping[k][(2, 4)] - f24 * model().vessel.damping[k][(2, 4)]).abs() < 1e-9);
}

/// Steady-state complex amplitude per unit wave amplitude of DOF `dof` in a regular wave
/// (least-squares fit of c + a cos ωt + b sin ωt over the last 20 s of 60).
fn regular_response(
    p: Option<VesselPerturbation>,
    scheme: RaoInterpolation,
    period: f64,
    beta: f64,
    dof: usize,
) -> Complex<f64> {
    let za = 0.01;
    let mut c = calm_roll(p);
    c.initial_offset = [0.0; 6];
    c.duration_s = 60.0;
    c.interpolation = scheme;
    c.sea = SeaConfig::Regular {
        height_m: 2.0 * za,
        period_s: period,
        direction_deg: beta,
        phase_rad: 0.0,
    };
    let omega = std::f64::consts::TAU / period;
    let tail: Vec<(f64, f64)> = motion(&c, dof).into_iter().filter(|s| s.0 >= 40.0).collect();
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for &(t, x) in &tail {
        let row = nalgebra::Vector3::new(1.0, (omega * t).cos(), (omega * t).sin());
        ata += row * row.transpose();
        atb += row * x;
    }
    let s = ata.lu().solve(&atb).unwrap();
    Complex::new(s[1], -s[2]) / za
}

#[test]
fn the_excitation_scales_the_response_of_a_linear_hull() {
    // Heave and pitch in a regular head sea are linear in the first-order forces (the Coriolis
    // terms are second order, the DP acts far below the wave band): +10 % and +10° on every
    // DOF's force give 1.1 times the heave amplitude, turned by 10°, within 0.5 % and 0.5°.
    // (Heave alone would not do: heave couples with pitch, whose force is unchanged.)
    let period = std::f64::consts::TAU / 5.30;
    let p = VesselPerturbation {
        excitation_amplitude: [0.1; 6],
        excitation_phase_deg: [10.0; 6],
        ..Default::default()
    };
    let a = regular_response(None, RaoInterpolation::ComplexLinear, period, 180.0, 2);
    let b = regular_response(Some(p), RaoInterpolation::ComplexLinear, period, 180.0, 2);
    let r = b / a;
    assert!((r.norm() - 1.1).abs() < 0.0055, "{}", r.norm());
    assert!(
        (r.arg().to_degrees() - 10.0).abs() < 0.5,
        "{}",
        r.arg().to_degrees()
    );
}

#[test]
fn the_interpolation_schemes_agree_on_the_grid_and_differ_between() {
    // On the data's frequencies both schemes give the data. Between them, amplitude–phase
    // keeps |F| between its neighbours' amplitudes, while complex-linear never exceeds the
    // linear blend of the amplitudes (triangle inequality) and dips where the phase turns.
    let v = &model().vessel;
    let polar = v
        .force_rao
        .clone()
        .with_interpolation(RaoInterpolation::AmplitudePhase, &v.omega);
    let mut largest_ratio = 1.0f64;
    for dof in 0..6 {
        for beta_deg in (0..360).step_by(30) {
            let hp = v.heading_point(f64::from(beta_deg).to_radians());
            for k in 10..v.omega.len() - 1 {
                let on = v.frequency_point(v.omega[k]).unwrap();
                let (a, b) = (
                    v.force_rao.interpolate(dof, on, hp),
                    polar.interpolate(dof, on, hp),
                );
                assert!(
                    (a - b).norm() <= 1e-9 * (1.0 + a.norm()),
                    "dof {dof} β {beta_deg} k {k}"
                );
                let mid = v.frequency_point(0.5 * (v.omega[k] + v.omega[k + 1])).unwrap();
                let next = v.frequency_point(v.omega[k + 1]).unwrap();
                let (lo, hi) = (
                    v.force_rao.interpolate(dof, on, hp).norm(),
                    v.force_rao.interpolate(dof, next, hp).norm(),
                );
                let lin = v.force_rao.interpolate(dof, mid, hp).norm();
                let pol = polar.interpolate(dof, mid, hp).norm();
                let tol = 1e-9 * (1.0 + hi.max(lo));
                assert!(
                    lin <= 0.5 * (lo + hi) + tol,
                    "complex-linear above the amplitude blend"
                );
                assert!(
                    pol >= lo.min(hi) - tol && pol <= lo.max(hi) + tol,
                    "amplitude-phase outside its neighbours"
                );
                if lin > 1e-3 * hi.max(lo) && hi.max(lo) > 1e-6 {
                    largest_ratio = largest_ratio.max(pol / lin);
                }
            }
        }
    }
    // Where the phase turns by most of half a turn between neighbours (heave and pitch in
    // head and following seas, design notes) the two readings differ by large factors.
    assert!(largest_ratio > 3.0, "{largest_ratio}");
}

#[test]
fn the_label_is_repeated_at_its_rate() {
    // 10 s at 1 Hz: the label at t = 0 and at every whole second to the end, 11 in all, each
    // the same label with its own timestamp.
    let mut c = preset_case("realistic", 1, 0).unwrap();
    c.duration_s = 10.0;
    let mut labels = Vec::new();
    run_case(model(), &c, |t, m| {
        if let Emitted::Label(l) = m {
            labels.push((t, l));
        }
        Ok::<_, ()>(())
    })
    .unwrap()
    .unwrap();
    assert_eq!(labels.len(), 11);
    for (k, (t, l)) in labels.iter().enumerate() {
        assert_eq!(*t, k as u64 * 1_000_000_000);
        assert_eq!(l.timestamp.nanos(), *t);
        let mut same = l.clone();
        same.timestamp = labels[0].1.timestamp;
        assert_eq!(same, labels[0].1);
    }
}

/// Ten minutes of one IMU at 100 Hz with `errors`: (log time, timestamp) of every sample that
/// arrived, and the samples lost.
fn timed_imu(errors: SensorErrors) -> (Vec<(u64, u64)>, u64) {
    let mut c = calm_roll(None);
    c.duration_s = 600.0;
    c.initial_offset = [0.0; 6];
    let mut rig = Rig::thesis_table_10();
    rig.imus.truncate(1);
    rig.imus[0].errors = Some(errors);
    c.rig = Some(rig);
    c.record = Record {
        imu: true,
        ..Record::nothing()
    };
    let mut samples = Vec::new();
    let summary = run_case(model(), &c, |t, m| {
        if let Emitted::Imu(_, x) = m {
            samples.push((t, x.timestamp.nanos()));
        }
        Ok::<_, ()>(())
    })
    .unwrap()
    .unwrap();
    (samples, summary.samples_lost.unwrap())
}

#[test]
fn sample_timing_errors_have_their_statistics() {
    // 600 s of one IMU at 100 Hz (60 001 samples) with 2 % dropout and 2 ms jitter, no gaps:
    // the lost fraction is binomial (σ = √(p(1−p)/n) = 0.057 %, so within ±0.25 %), and the
    // timestamp error's std is the jitter's clipped at ±4 ms = 2σ: E[min(X², 4)] for a standard
    // normal X is (2Φ(2) − 1) − 4φ(2) + 8(1 − Φ(2)) = 0.9206, so √0.9206·2 ms = 1.919 ms (the
    // sample std of 58 800 values scatters by 1/√(2n) = 0.3 %: within 1 %).
    let (samples, lost) = timed_imu(SensorErrors {
        timestamp_jitter_s: 0.002,
        dropout: 0.02,
        ..Default::default()
    });
    let n = 60_001.0;
    assert_eq!((samples.len() as u64 + lost) as f64, n);
    assert!((lost as f64 / n - 0.02).abs() < 0.0025, "{}", lost as f64 / n);
    let offsets: Vec<f64> = samples.iter().map(|&(t, s)| s as f64 - t as f64).collect();
    let std = (offsets.iter().map(|o| o * o).sum::<f64>() / offsets.len() as f64).sqrt() * 1e-9;
    let expected = 0.9206f64.sqrt() * 0.002;
    assert!((std / expected - 1.0).abs() < 0.01, "{std} vs {expected}");
    assert!(offsets.iter().all(|o| o.abs() <= 4.0e6 + 1.0));
}

#[test]
fn gaps_arrive_at_their_rate_and_last_at_most_their_length() {
    // 20 gaps per minute over 10 minutes: Poisson(200) gaps (σ ≈ 14). A gap, the time between
    // the samples either side of it, is uniform on [0.02, 0.3] s at 100 Hz: it loses gap/0.01 − 1
    // samples, 1 to 29 and 15 on average, so ≈ 3 000 in all. A run of missing samples is one gap
    // unless a gap starts on the sample right after another ends (probability 1/300 per gap:
    // about one pair in 200).
    let (samples, _) = timed_imu(SensorErrors {
        gaps_per_minute: 20.0,
        max_gap_s: 0.3,
        ..Default::default()
    });
    let runs: Vec<u64> = samples
        .windows(2)
        .map(|w| (w[1].1 - w[0].1) / 10_000_000)
        .filter(|&steps| steps > 1)
        .map(|steps| steps - 1)
        .collect();
    // Gaps that touch merge, so count runs against 200 ± 4σ with room for merging below.
    assert!((120..=260).contains(&runs.len()), "{} gaps", runs.len());
    let longer = runs.iter().filter(|&&r| r > 29).count();
    assert!(
        longer <= 5 && runs.iter().all(|&r| r <= 59),
        "{longer} runs over 29 samples, longest {:?}",
        runs.iter().max()
    );
    let lost: u64 = runs.iter().sum();
    assert!((2100..=3900).contains(&lost), "{lost}");
}

#[test]
fn robust_cases_are_realistic_cases_with_a_drawn_vessel_and_rig() {
    // Case i of `robust` has the sea of case i of `realistic` (same seed, same sea stream) and
    // a vessel, rig and DP tuning drawn within the preset's ranges.
    let u = UncertaintySpec::robust();
    for i in 0..50 {
        let r = preset_case("robust", 9, i).unwrap();
        let n = preset_case("realistic", 9, i).unwrap();
        assert_eq!(r.sea, n.sea);
        assert_eq!(r.seed, n.seed);
        assert!(u.sensors.rates_hz.contains(&r.imu_rate_hz));
        let p = r.vessel_perturbation.clone().unwrap();
        p.validate().unwrap();
        assert!(p.excitation_amplitude.iter().all(|x| x.abs() <= 0.1));
        let g = r.dp.gains.unwrap();
        assert!((0.7..=1.4).contains(&g.controller) && (0.7..=1.4).contains(&g.observer));
        for imu in &r.rig.as_ref().unwrap().imus {
            let e = imu.errors.unwrap();
            assert!(e.lever_m.iter().all(|x| x.abs() <= 0.01));
            assert!(e.misalignment_deg.iter().all(|x| x.abs() <= 1.0));
            assert!((0.0..=0.01).contains(&e.dropout));
        }
        // The regular-wave preset draws its uncertainty the same way.
        let b = preset_case("basin-regular", 9, i).unwrap();
        assert!(matches!(b.sea, SeaConfig::Regular { .. }) && b.vessel_perturbation.is_some());
    }
    // `field` keeps each case's Table 3 draw as its label (total Hs, the dominant Tp and
    // direction) and meets the vessel with spread and two-peaked seas as well as long-crested.
    let mut kinds = std::collections::BTreeMap::new();
    for i in 0..200 {
        let f = preset_case("field", 9, i).unwrap();
        let n = preset_case("realistic", 9, i).unwrap();
        let (_, hs, tp, ..) = seastate::simulate::case::build_sea(&f).unwrap();
        let (_, hs_n, tp_n, ..) = seastate::simulate::case::build_sea(&n).unwrap();
        assert!(
            (hs / hs_n - 1.0).abs() < 1e-12 && tp == tp_n,
            "case {i}: {hs} {tp} vs {hs_n} {tp_n}"
        );
        assert!((f.sea.direction_deg() - n.sea.direction_deg()).abs() < 1e-12);
        let kind = match f.sea {
            SeaConfig::Irregular { .. } => "long-crested",
            SeaConfig::ShortCrested { .. } => "short-crested",
            SeaConfig::TwoPeaked { .. } => "two-peaked",
            _ => "other",
        };
        *kinds.entry(kind).or_insert(0) += 1;
        assert!(f.vessel_perturbation.is_some());
    }
    // Probabilities 0.15 / 0.55 / 0.3 (seas::field_sea): each count within 4σ of 200·p.
    for (kind, p) in [
        ("long-crested", 0.15f64),
        ("short-crested", 0.55),
        ("two-peaked", 0.3),
    ] {
        let n = *kinds.get(kind).unwrap_or(&0) as f64;
        let sd = (200.0 * p * (1.0 - p)).sqrt();
        assert!((n - 200.0 * p).abs() < 4.0 * sd, "{kinds:?}");
    }
    // A campaign file can widen the spread beyond the training ranges (a test set outside them).
    let spec: CampaignSpec = serde_json::from_str(
        r#"{"preset": "robust", "seed": 9, "count": 20,
            "uncertainty": {"vessel": {"viscous_damping": {"beyond": 0.5, "to": 0.75},
                                       "interpolation": ["amplitude-phase"]}}}"#,
    )
    .unwrap();
    spec.validate().unwrap();
    for i in 0..20 {
        let c = spec.case(i).unwrap();
        assert_eq!(c.interpolation, RaoInterpolation::AmplitudePhase);
        let p = c.vessel_perturbation.unwrap();
        assert!(p.viscous_damping.iter().all(|x| (0.5..=0.75).contains(&x.abs())));
        assert!(
            p.added_mass.iter().all(|x| *x == 0.0),
            "fields not given are not drawn"
        );
    }
}

#[test]
fn a_robust_file_records_the_draws_and_a_nominal_rig() {
    // case.json holds the drawn vessel and sensors, summary.json the natural periods they give; rig.json
    // the rig as a lab would describe it (no errors: fusion must not know them).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c");
    let o = common::seastate(&[
        "simulate",
        "--campaign",
        "robust",
        "--count",
        "2",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let rec = Recording::open(out.join("robust-000000.mcap")).unwrap();
    let case: serde_json::Value = rec.attachment_json("case.json").unwrap().unwrap();
    assert!(
        case["config"]["vessel_perturbation"]["gm_transverse"].is_number(),
        "{case}"
    );
    let summary: serde_json::Value = rec.attachment_json("summary.json").unwrap().unwrap();
    let periods = &summary["vessel"]["natural_periods_s"];
    assert!(periods[1].as_f64().unwrap() > 1.0, "{periods}");
    assert!(case["config"]["rig"]["imus"][0]["errors"].is_object());
    let rig: serde_json::Value = rec.attachment_json("rig.json").unwrap().unwrap();
    assert!(rig["imus"][0].get("errors").is_none(), "{rig}");
    let manifest = std::fs::read_to_string(out.join("manifest.csv")).unwrap();
    assert!(manifest
        .lines()
        .next()
        .unwrap()
        .ends_with("roll_period_s,pitch_period_s,imu_samples_lost"));
}

#[test]
fn robust_shards_make_the_same_files_as_the_whole() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, shard: Option<&str>| {
        let out = dir.path().join(name);
        let mut args = vec![
            "simulate",
            "--campaign",
            "robust",
            "--count",
            "4",
            "-o",
            out.to_str().unwrap(),
        ];
        if let Some(s) = shard {
            args.extend(["--shard", s]);
        }
        let spec = dir.path().join("short.json");
        std::fs::write(
            &spec,
            r#"{"preset": "robust", "count": 4, "seed": 2, "duration_s": 3}"#,
        )
        .unwrap();
        args[2] = spec.to_str().unwrap();
        let o = common::seastate(&args);
        assert!(o.status.success(), "{}", common::stderr(&o));
        out
    };
    let whole = run("whole", None);
    let split = run("split", Some("1/2"));
    run("split", Some("2/2"));
    for i in 0..4 {
        let name = format!("robust-{i:06}.mcap");
        let a = Recording::open(whole.join(&name)).unwrap();
        let b = Recording::open(split.join(&name)).unwrap();
        assert_eq!(common::all_messages(&a), common::all_messages(&b), "{name}");
    }
}

/// The held-out test sets of docs/results.md: every campaign file parses and validates, and the
/// outside-range set's draws lie outside `robust`'s ranges in every quantity it names, while the
/// one-vessel set is one vessel.
#[test]
fn the_held_out_campaign_files_draw_what_they_say() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns");
    let read = |name: &str| -> CampaignSpec {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let spec: CampaignSpec = serde_json::from_str(&text).unwrap();
        spec.validate().unwrap();
        spec
    };
    let mut files = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        let spec = read(&name);
        assert!(!spec.is_empty() && spec.count == Some(spec.len()), "{name}");
        files += 1;
    }
    assert!(files >= 7);
    let outside = read("robust-outside.json");
    for i in 0..40 {
        let c = outside.case(i).unwrap();
        let p = c.vessel_perturbation.unwrap();
        assert!(
            p.excitation_amplitude.iter().all(|d| d.abs() >= 0.10 - 1e-12),
            "{p:?}"
        );
        assert!(p.potential_damping.iter().all(|d| d.abs() >= 0.20 - 1e-12));
        assert!(p.roll_damping.abs() >= 0.30 - 1e-12);
        assert_eq!(c.interpolation, RaoInterpolation::AmplitudePhase);
    }
    let one = read("one-vessel.json");
    let first = one.case(0).unwrap().vessel_perturbation;
    for i in 1..20 {
        assert_eq!(one.case(i).unwrap().vessel_perturbation, first);
    }
}
