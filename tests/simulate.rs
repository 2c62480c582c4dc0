//! Physics of the simulator, checked the way a naval architect would: steady-state response
//! against the vessel data's motion RAOs, free-decay periods, the statistics of a long
//! irregular sea, the IMU against the motion it measures, symmetry, and station keeping.

use std::sync::OnceLock;

use seastate::simulate::case::{run_case, CaseConfig, DpCase, Emitted, Record, SeaConfig, VesselModel};
use seastate::simulate::vessel::Vessel;

fn model() -> &'static VesselModel {
    static MODEL: OnceLock<VesselModel> = OnceLock::new();
    MODEL.get_or_init(|| VesselModel::prepare(Vessel::csad()).unwrap())
}

/// Only the truth motion, at 100 Hz: fast cases for physics checks.
fn motion_only() -> Record {
    Record {
        imu: false,
        motion_hz: 100.0,
        co_acceleration_hz: 0.0,
        wave_elevation_hz: 0.0,
        pose_hz: 0.0,
        measurement_hz: 0.0,
        dp_hz: 0.0,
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

/// Least-squares fit of x(t) ≈ c + a cos ωt + b sin ωt; returns the complex amplitude a − ib
/// (so that x = Re{X e^{iωt}} + c).
fn harmonic(ts: &[f64], xs: &[f64], omega: f64) -> nalgebra::Complex<f64> {
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for (&t, &x) in ts.iter().zip(xs) {
        let row = nalgebra::Vector3::new(1.0, (omega * t).cos(), (omega * t).sin());
        ata += row * row.transpose();
        atb += row * x;
    }
    let s = ata.lu().solve(&atb).unwrap();
    nalgebra::Complex::new(s[1], -s[2])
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
