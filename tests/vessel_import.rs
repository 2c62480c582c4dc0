//! Importing hydrodynamic data: the same body solved by two solvers (the WEC-Sim ellipsoid,
//! WAMIT 7.2 and Capytaine 2.3.1, fixtures/vessels/ellipsoid/README.md) and the same solution
//! written two ways (the test barge as Capytaine's NetCDF-3, NetCDF-4 and its WAMIT export)
//! must agree once in this project's conventions; and the physics they carry must hold.

use crate::common;

use std::path::{Path, PathBuf};

use common::{harmonic, seastate, stderr};
use nalgebra::{Complex, Matrix6};
use seastate::hydro::files::{load, Source};
use seastate::hydro::particulars::Particulars;
use seastate::hydro::{Hydrodynamics, MIRROR_SIGN};
use seastate::simulate::case::{run_case, CaseConfig, DpCase, Emitted, Record, SeaConfig, VesselModel};
use seastate::simulate::vessel::Vessel;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/vessels")
}

/// Particulars that only say what the data does not: density (and WAMIT's gravity and length
/// scale for a run without its report).
fn particulars(rho: f64) -> Particulars {
    let text = format!(
        r#"{{"name": "test", "lpp_m": 1.0, "breadth_m": 1.0, "draught_m": 1.0, "rho": {rho},
            "g": 9.81, "ulen_m": 1.0,
            "thrusters": {{"positions_m": [[0.0, 0.0]], "azimuth_rad": [0.0], "k": [1.0],
            "thrust_max_n": 1.0, "tau_max": [1.0, 1.0, 1.0], "tau_dot_max": [1.0, 1.0, 1.0]}}}}"#
    );
    Particulars::from_json("test.json", &text).unwrap()
}

fn read(path: &Path, rho: f64) -> Hydrodynamics {
    load(&Source::of(path).unwrap(), &particulars(rho), "test.json")
        .unwrap_or_else(|e| panic!("{e}"))
        .0
}

/// Pairs of grid indices of `a` and `b` at the same frequency.
fn common(a: &Hydrodynamics, b: &Hydrodynamics) -> Vec<(usize, usize)> {
    a.omega
        .iter()
        .enumerate()
        .filter_map(|(i, w)| {
            b.omega
                .iter()
                .position(|v| (v - w).abs() < 1e-6 * w)
                .map(|j| (i, j))
        })
        .collect()
}

/// max |a − b| / max |b| over the pairs.
fn rel(
    pairs: &[(usize, usize)],
    a: impl Fn(usize) -> Complex<f64>,
    b: impl Fn(usize) -> Complex<f64>,
) -> f64 {
    let scale = pairs.iter().map(|&(_, j)| b(j).norm()).fold(0.0, f64::max);
    pairs
        .iter()
        .map(|&(i, j)| (a(i) - b(j)).norm())
        .fold(0.0, f64::max)
        / scale
}

/// The heading index of `deg` [deg, ours] in the data.
fn heading(h: &Hydrodynamics, deg: f64) -> usize {
    h.headings
        .iter()
        .position(|b| (b.to_degrees() - deg).abs() < 1e-6)
        .unwrap_or_else(|| panic!("no heading {deg} deg"))
}

#[test]
fn the_two_solvers_agree_on_the_ellipsoid_to_within_their_meshes() {
    // WAMIT 7.2 and Capytaine 2.3.1 solved the same ellipsoid on different meshes: their
    // coefficients agree to a few percent, not to the last digit (the samples' README). Each
    // quantity is compared over the frequencies both have, as max |difference| / max |WAMIT|
    // (a pointwise ratio means nothing where a coefficient crosses zero). Within 5 %: the
    // measured worst is 4.0 % (B33, largest near its peak where the meshes' waterlines
    // differ most). The forces agreeing in phase as well (complex difference) is the check of
    // both readers' time conventions: WAMIT's e^{iωt} kept, Capytaine's e^{−iωt} conjugated.
    let c = read(&fixtures().join("ellipsoid/ellipsoid_hydrodynamics.nc"), 1000.0);
    let w = read(&fixtures().join("ellipsoid/ellipsoid.1"), 1000.0);
    assert_eq!(
        (c.solver.as_str(), w.solver.as_str()),
        ("Capytaine 2.3.1", "WAMIT")
    );
    let pairs = common(&c, &w);
    assert!(pairs.len() > 150, "{} common frequencies", pairs.len());
    let r = |x: f64| Complex::new(x, 0.0);
    for (i, j) in [(0, 0), (1, 1), (2, 2), (3, 3), (4, 4), (0, 4)] {
        let a = rel(
            &pairs,
            |k| r(c.added_mass[k][(i, j)]),
            |k| r(w.added_mass[k][(i, j)]),
        );
        let b = rel(&pairs, |k| r(c.damping[k][(i, j)]), |k| r(w.damping[k][(i, j)]));
        assert!(a < 0.05 && b < 0.05, "A{}{} {a:.4}, B {b:.4}", i + 1, j + 1);
    }
    for dof in [0, 2, 4] {
        let f = rel(
            &pairs,
            |k| c.excitation.get(dof, k, 0),
            |k| w.excitation.get(dof, k, 0),
        );
        assert!(f < 0.05, "F{} {f:.4}", dof + 1);
    }
    // The hydrostatics agree to the meshes' volumes (76.214 against 76.2136 m³).
    let (cc, cw) = (c.restoring.unwrap(), w.restoring.unwrap());
    for k in [2, 3, 4] {
        assert!(
            (cc[(k, k)] / cw[(k, k)] - 1.0).abs() < 1e-3,
            "C{}{}",
            k + 1,
            k + 1
        );
    }
}

#[test]
fn long_waves_lift_the_hull_as_it_would_move_with_the_water() {
    // In a wave much longer than the body (kL ≪ 1) the exciting force is that on a body held
    // still in water moving as the undisturbed wave: restoring, inertia and damping of the
    // relative motion, F3 = (C33 − ω²A33 + iωB33) ζ upwards (Newman 1977, §6.18, the long-wave
    // limit of the Haskind relations), so −(…) in this project's z-down axes and e^{iωt}.
    // Within O(kL)² and O(kT) of that: the ellipsoid at ω = 0.03 rad/s (kL = 1e-4) to 0.1 %;
    // the barge at 1 rad/s (kL = 0.2, kT = 0.01: the Froude–Krylov pressure decays by e^{−kT}
    // ≈ 0.99 to its bottom) to 2 %. Its imaginary part, ωB33, is the sign of the time
    // convention.
    for (path, rho, tol) in [
        ("ellipsoid/ellipsoid_hydrodynamics.nc", 1000.0, 1e-3),
        ("ellipsoid/ellipsoid.1", 1000.0, 1e-3),
        ("barge.nc", 1025.0, 0.02),
        ("barge.1", 1025.0, 0.02),
        // The Wigley hull at 0.5 rad/s: kL = 0.07, kT = 0.003.
        ("wigley.nc", 1025.0, 0.02),
    ] {
        let h = read(&fixtures().join(path), rho);
        let w = h.omega[0];
        let (c33, a33, b33) = (
            h.restoring.unwrap()[(2, 2)],
            h.added_mass[0][(2, 2)],
            h.damping[0][(2, 2)],
        );
        let long_wave = -Complex::new(c33 - w * w * a33, w * b33);
        let f3 = h.excitation.get(2, 0, heading(&h, 0.0));
        assert!(
            (f3 / long_wave - 1.0).norm() < tol,
            "{path}: F3 {f3} against the long-wave limit {long_wave}"
        );
        assert!(
            f3.im.signum() == long_wave.im.signum() || b33 == 0.0,
            "{path}: F3 {f3}"
        );
    }
}

#[test]
fn the_wigley_hull_keeps_its_closed_form_hydrostatics() {
    // y = B/2 (1 − (2x/L)²)(1 − (z/T)²) integrates in closed form: displacement ∇ = 4/9 LBT,
    // waterplane area 2/3 LB, its longitudinal second moment BL³/30, and the centre of
    // buoyancy 3T/8 below the waterline, where the centre of gravity is. So C33 = ρg·2/3 LB and
    // C55 = ρg(BL³/30 − ∇·3T/8) (Newman 1977, §6.16). The panels are chords of the curved
    // hull: the waterline is exact at the 61 stations (C33 and the waterplane term of C55
    // within 0.1 %), the sections lose about 1 % of the volume between 6 waterlines (2 %).
    let (l, b, t, rho, g) = (2.578, 0.44, 0.13, 1025.0, 9.81);
    let h = read(&fixtures().join("wigley.nc"), rho);
    let volume = 4.0 / 9.0 * l * b * t;
    let mass = h.mass.unwrap()[(0, 0)];
    assert!(
        (mass / rho / volume - 1.0).abs() < 0.02,
        "∇ {} against {volume}",
        mass / rho
    );
    let c = h.restoring.unwrap();
    let c33 = rho * g * 2.0 / 3.0 * l * b;
    assert!(
        (c[(2, 2)] / c33 - 1.0).abs() < 0.01,
        "C33 {} against {c33}",
        c[(2, 2)]
    );
    let c55 = rho * g * (b * l.powi(3) / 30.0 - volume * 3.0 * t / 8.0);
    assert!(
        (c[(4, 4)] / c55 - 1.0).abs() < 0.01,
        "C55 {} against {c55}",
        c[(4, 4)]
    );
    // Fore and aft alike: heave and pitch are not coupled by restoring.
    assert!(
        c[(2, 4)].abs() < 1e-4 * (c[(2, 2)] * c[(4, 4)]).sqrt(),
        "C35 {}",
        c[(2, 4)]
    );
}

#[test]
fn the_pitch_moment_of_a_following_wave_lags_a_quarter_period() {
    // The Froude–Krylov pitch moment of a slender body in a long wave going to +x (β = 0):
    // M5 = −∫ x f3(x) dx with f3 = −ρ g b(x) e^{−ikx}, so M5 ≈ −i k ρ g ∫ x² b dx: a quarter
    // period behind the elevation at the origin (phase −90°), ahead (+90°) in head seas. With
    // the time convention wrong the signs swap. Within 10° (diffraction adds a little phase).
    for (path, rho) in [
        ("ellipsoid/ellipsoid_hydrodynamics.nc", 1000.0),
        ("ellipsoid/ellipsoid.1", 1000.0),
        ("barge.nc", 1025.0),
        ("barge.1", 1025.0),
    ] {
        let h = read(&fixtures().join(path), rho);
        let f5 = h.excitation.get(4, 0, heading(&h, 0.0));
        assert!(
            (f5.arg().to_degrees() + 90.0).abs() < 10.0,
            "{path}: following sea F5 {f5}"
        );
        if h.headings.len() > 1 {
            let f5 = h.excitation.get(4, 0, heading(&h, 180.0));
            assert!(
                (f5.arg().to_degrees() - 90.0).abs() < 10.0,
                "{path}: head sea F5 {f5}"
            );
        }
    }
}

#[test]
fn one_solution_written_three_ways_reads_the_same() {
    // The barge as Capytaine's NetCDF-3 (scipy), NetCDF-4 (HDF5) and its WAMIT export: the
    // NetCDF files are the same numbers bit for bit; the WAMIT text keeps 7 significant
    // digits, so within 1e-5 of each quantity's largest value.
    let n3 = read(&fixtures().join("barge.nc"), 1025.0);
    let n4 = read(&fixtures().join("barge.nc4.nc"), 1025.0);
    assert_eq!(n3, n4);
    let w = read(&fixtures().join("barge.1"), 1025.0);
    let pairs = common(&n3, &w);
    assert_eq!(pairs.len(), n3.omega.len());
    assert_eq!(w.headings, n3.headings);
    let r = |x: f64| Complex::new(x, 0.0);
    for i in 0..6 {
        for j in 0..6 {
            // Capytaine's WAMIT export writes I = the radiating DOF, where WAMIT's own files
            // (and this import) put the force's DOF first: its matrices arrive transposed.
            // The barge's coarse mesh makes A24 and A42 differ by 9 %, so this shows.
            let scale = pairs
                .iter()
                .map(|&(k, _)| n3.added_mass[k][(i, i)].abs().max(n3.added_mass[k][(j, j)].abs()))
                .fold(0.0, f64::max);
            let a = pairs
                .iter()
                .map(|&(k, l)| (n3.added_mass[k][(i, j)] - w.added_mass[l][(j, i)]).abs())
                .fold(0.0, f64::max);
            assert!(a <= 1e-5 * scale, "A{}{}: {a:e} of {scale:e}", i + 1, j + 1);
            let b = rel(
                &pairs,
                |k| r(n3.damping[k][(i, j)] + n3.damping[k][(j, i)]),
                |k| r(w.damping[k][(i, j)] + w.damping[k][(j, i)]),
            );
            assert!(b < 1e-5 || i != j, "B{}{} {b:e}", i + 1, j + 1);
        }
    }
    for h in 0..n3.headings.len() {
        for dof in 0..6 {
            let f = rel(
                &pairs,
                |k| n3.excitation.get(dof, k, h),
                |k| w.excitation.get(dof, k, h),
            );
            assert!(f < 1e-5, "F{} heading {h}: {f:e}", dof + 1);
        }
    }
}

/// `seastate vessel import DATA --particulars P -o OUT EXTRA…`.
fn import(data: &Path, particulars: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "vessel",
        "import",
        data.to_str().unwrap(),
        "--particulars",
        particulars.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    seastate(&args)
}

/// The barge imported by the command line into `dir`, and read back as `simulate` reads it.
fn imported_barge(dir: &Path) -> (PathBuf, Vessel) {
    let out = dir.join("barge.json");
    let data = fixtures().join("barge.nc");
    let p = fixtures().join("barge.particulars.json");
    let o = import(&data, &p, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(
        line.contains("Barge from Capytaine 3.0.0") && line.contains("12 headings, 5 of them mirrored"),
        "{line}"
    );
    let v = Vessel::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap();
    (out, v)
}

#[test]
fn the_imported_vessel_rides_long_waves_and_is_symmetric() {
    // The vessel file's motion RAOs (from the imported forces through the equation of motion)
    // must do what any hull does in long waves: heave with the surface (|H3| → 1, phase π in
    // z-down axes) and pitch with its slope (H5 → −ik in a following sea: bow up a quarter
    // period after the crest passes the origin). At 1 rad/s the barge's heave is 1/(1 −
    // (ω/ωn)²) ≈ 1.03 of static (ωn ≈ 6.2 rad/s) and its Froude–Krylov force 0.99 of the
    // hydrostatic: within 5 %, phase within 5°. And the hull is symmetric port–starboard:
    // the mirrored half of the circle must satisfy H_k(2π − β) = s_k H_k(β) for every DOF.
    let dir = tempfile::tempdir().unwrap();
    let (_, v) = imported_barge(dir.path());
    assert_eq!(v.headings.len(), 12);
    let w = v.omega[0];
    let k = w * w / v.g;
    let fp = v.frequency_point(w).unwrap();
    let h0 = v.heading_point(0.0);
    let heave = v.motion_rao.interpolate(2, fp, h0);
    assert!(
        (heave.norm() - 1.0).abs() < 0.05 && (heave.arg().abs().to_degrees() - 180.0).abs() < 5.0,
        "heave {heave}"
    );
    let pitch = v.motion_rao.interpolate(4, fp, h0) / k;
    assert!(
        (pitch.norm() - 1.0).abs() < 0.05 && (pitch.arg().to_degrees() + 90.0).abs() < 5.0,
        "pitch/k {pitch}"
    );
    for f in 0..v.omega.len() {
        let fp = seastate::simulate::vessel::GridPoint::at(f);
        for b in 1..6 {
            // Heading b·30° and its mirror 360° − b·30°.
            let (a, m) = (
                seastate::simulate::vessel::GridPoint::at(b),
                seastate::simulate::vessel::GridPoint::at(12 - b),
            );
            for (dof, &sign) in MIRROR_SIGN.iter().enumerate() {
                for rao in [&v.motion_rao, &v.force_rao] {
                    // Relative to the DOF's largest value at this frequency: in beam seas
                    // surge is round-off of the data's even–odd couplings (1e-15 of A).
                    let scale = (0..12)
                        .map(|h| {
                            rao.interpolate(dof, fp, seastate::simulate::vessel::GridPoint::at(h))
                                .norm()
                        })
                        .fold(0.0, f64::max);
                    let (x, y) = (rao.interpolate(dof, fp, a), rao.interpolate(dof, fp, m));
                    assert!(
                        (y - x * sign).norm() <= 1e-9 * scale,
                        "dof {dof} β {}: {x} {y}",
                        b * 30
                    );
                }
            }
        }
    }
}

#[test]
fn the_simulated_barge_answers_regular_waves_with_its_imported_raos() {
    // The time-domain simulator of the imported barge (its fluid memory identified from the
    // 16 imported frequencies, its roll damping calibrated against the imported roll RAO) in
    // a regular wave: each DOF's steady state is ζa·H(ω, β) with H the imported motion RAO.
    // Within 10 % and 10° as for CSAD (tests/simulate.rs): the rational fit of A(ω), B(ω) is
    // the model, the RAO is the data. At grid frequencies, where the RAO is data.
    let dir = tempfile::tempdir().unwrap();
    let (_, v) = imported_barge(dir.path());
    let model = VesselModel::prepare(v).unwrap();
    let v = &model.vessel;
    let record = Record {
        motion_hz: 50.0,
        truth_hz: 0.0,
        ..Record::nothing()
    };
    for (f, beta_deg) in [(6, 180.0f64), (8, 150.0), (10, 90.0), (7, 30.0)] {
        let omega = v.omega[f];
        let za = 0.005;
        let c = CaseConfig {
            id: "barge".into(),
            duration_s: 50.0,
            dt_s: 0.01,
            seed: 3,
            epoch_ns: 0,
            sea: SeaConfig::Regular {
                height_m: 2.0 * za,
                period_s: std::f64::consts::TAU / omega,
                direction_deg: beta_deg,
                phase_rad: 0.0,
            },
            drift: false,
            dp: DpCase::default(),
            imu_rate_hz: 100.0,
            rig: None,
            record: record.clone(),
            initial_offset: [0.0; 6],
            earth_rate_latitude_deg: None,
            vessel_perturbation: None,
            interpolation: Default::default(),
            sea_state: None,
        };
        let mut track = Vec::new();
        run_case(&model, &c, |t, m| {
            if let Emitted::Motion(x) = m {
                track.push((t as f64 * 1e-9, x.eta));
            }
            Ok::<_, ()>(())
        })
        .unwrap()
        .unwrap();
        let tail: Vec<_> = track.iter().filter(|s| s.0 >= 30.0).collect();
        let ts: Vec<f64> = tail.iter().map(|s| s.0).collect();
        let fp = seastate::simulate::vessel::GridPoint::at(f);
        let hp = v.heading_point(beta_deg.to_radians());
        for (dof, floor) in [(2usize, 1.0), (3, 0.05), (4, 0.05)] {
            let rao = v.motion_rao.interpolate(dof, fp, hp);
            if rao.norm() < 0.05 * floor {
                continue;
            }
            let xs: Vec<f64> = tail.iter().map(|s| s.1[dof]).collect();
            let got = harmonic(&ts, &xs, omega) / za;
            let err = (got.norm() / rao.norm() - 1.0).abs();
            let phase = (got / rao).arg().to_degrees().abs();
            assert!(err < 0.10 && phase < 10.0, "ω {omega:.3} β {beta_deg} dof {dof}: |H| {:.4} vs RAO {:.4} ({:.1} %), phase off {phase:.1}°", got.norm(), rao.norm(), 100.0 * err);
        }
    }
}

#[test]
fn what_cannot_become_a_vessel_file_is_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = fixtures().join("barge.particulars.json");
    let run = |data: &Path, out: &Path, extra: &[&str]| import(data, &p, out, extra);
    // The particulars' density must be the data's.
    let o = run(
        &fixtures().join("ellipsoid/ellipsoid_hydrodynamics.nc"),
        &d.join("e.json"),
        &[],
    );
    assert!(
        stderr(&o).contains("rho: 1025 kg/m³, but ellipsoid_hydrodynamics.nc is dimensioned with 1000"),
        "{}",
        stderr(&o)
    );
    // One heading cannot fill the circle: the file, the field and what to solve.
    let mut no_rho: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    no_rho.as_object_mut().unwrap().remove("rho");
    let p = d.join("no-rho.json");
    std::fs::write(&p, no_rho.to_string()).unwrap();
    let run = |data: &Path, out: &Path, extra: &[&str]| import(data, &p, out, extra);
    let o = run(
        &fixtures().join("ellipsoid/ellipsoid_hydrodynamics.nc"),
        &d.join("e.json"),
        &[],
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(
        e.contains("ellipsoid_hydrodynamics.nc: wave headings: 1 heading(s)"),
        "{e}"
    );
    assert!(!d.join("e.json").exists());
    // A WAMIT run needs the density, and mass properties where it has no .mmx.
    let o = run(&fixtures().join("barge.1"), &d.join("w.json"), &[]);
    assert!(
        stderr(&o).contains("rho: missing: WAMIT's outputs are per unit density"),
        "{}",
        stderr(&o)
    );
    let o = import(
        &fixtures().join("barge.1"),
        &fixtures().join("barge.particulars.json"),
        &d.join("w.json"),
        &[],
    );
    assert!(
        stderr(&o).contains("give mass_kg, cg_m and radii_of_gyration_m"),
        "{}",
        stderr(&o)
    );
    // Not hydrodynamic data at all.
    let o = run(&p, &d.join("x.json"), &[]);
    assert!(
        stderr(&o).contains("not a Capytaine dataset (.nc) or a WAMIT run"),
        "{}",
        stderr(&o)
    );
    // An existing output is kept without --force.
    let out = d.join("barge.json");
    std::fs::write(&out, "keep").unwrap();
    let o = run(&fixtures().join("barge.nc"), &out, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep");
    assert!(run(&fixtures().join("barge.nc"), &out, &["--force"])
        .status
        .success());
    // A damaged dataset: cut in half.
    let bytes = std::fs::read(fixtures().join("barge.nc")).unwrap();
    let cut = d.join("cut.nc");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let o = run(&cut, &d.join("c.json"), &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("cut.nc") && !e.contains("panicked"), "{e}");
}

#[test]
fn mass_properties_from_the_particulars_complete_a_wamit_run() {
    // The same barge from its WAMIT export, with the mass the NetCDF holds given as mass,
    // centre of gravity and radii of gyration: the two vessel files agree in their motion.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, from_nc) = imported_barge(d);
    let m: Matrix6<f64> = from_nc.mrb;
    let r = |i: usize| (m[(i, i)] / m[(0, 0)]).sqrt();
    let mut p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixtures().join("barge.particulars.json")).unwrap())
            .unwrap();
    // The NetCDF's inertia is about the centre of gravity (Capytaine's rotation centre).
    p["mass_kg"] = m[(0, 0)].into();
    p["radii_of_gyration_m"] = serde_json::json!([r(3), r(4), r(5)]);
    let pf = d.join("p.json");
    std::fs::write(&pf, p.to_string()).unwrap();
    let out = d.join("w.json");
    let o = import(&fixtures().join("barge.1"), &pf, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let from_w = Vessel::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!((from_w.mrb - from_nc.mrb).norm() <= 1e-9 * from_nc.mrb.norm());
    for f in 0..from_nc.omega.len() {
        for h in 0..12 {
            let (fp, hp) = (
                seastate::simulate::vessel::GridPoint::at(f),
                seastate::simulate::vessel::GridPoint::at(h),
            );
            // Heave: 7 printed digits and the transposed coupling terms of Capytaine's
            // export (surge–pitch is 0.4 % asymmetric on this mesh, which reaches pitch but
            // barely heave): 1e-3.
            let (a, b) = (
                from_nc.motion_rao.interpolate(2, fp, hp),
                from_w.motion_rao.interpolate(2, fp, hp),
            );
            assert!(
                (a - b).norm() <= 1e-3 * a.norm().max(1e-6),
                "heave f {f} h {h}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn vessel_check_passes_good_data_and_names_what_is_off() {
    // CSAD: its force RAOs reproduce its motion RAOs in heave and pitch (design notes), so the
    // check passes, and says its grid is coarse in the wave band and how much of a Table 3
    // sea lies above its highest frequency (9.36 rad/s: 40 % of an ITTC sea of Tp 0.84 s).
    let o = seastate(&["vessel", "check", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(c["failures"], serde_json::json!([]));
    assert!(
        c["symmetry"]["excitation"].as_f64().unwrap() <= 0.01 && c["symmetry"]["holds"] == true,
        "{}",
        c["symmetry"]
    );
    assert!(
        c["raos"][2]["max_error"].as_f64().unwrap() < 0.01,
        "{}",
        c["raos"][2]
    );
    let outside = c["coverage"]["energy_outside"].as_f64().unwrap();
    assert!(
        (outside - (1.0 - (-1.25f64 * (7.479 / 9.364f64).powi(4)).exp())).abs() < 1e-3,
        "{outside}"
    );
    let e = stderr(&o);
    assert!(
        e.contains("coarse in the wave band") && e.contains("40 % of the energy"),
        "{e}"
    );
    // The imported barge passes too.
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = imported_barge(dir.path());
    let o = seastate(&["vessel", "check", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("natural periods  heave 1.006 s") && text.contains("heave–heave"),
        "{text}"
    );
    // A box barge is symmetric port–starboard: the training's mirror may be used.
    assert!(
        text.contains("symmetry port–starboard holds") && text.contains("--mirror may be used"),
        "{text}"
    );
    // A file whose heave RAOs were scaled by 3 % no longer follows from its forces.
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for per_freq in v["motion_rao"]["amplitude"][2].as_array_mut().unwrap() {
        for a in per_freq.as_array_mut().unwrap() {
            *a = (a.as_f64().unwrap() * 1.03).into();
        }
    }
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, v.to_string()).unwrap();
    let o = seastate(&["vessel", "check", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("bad.json: heave RAO through the equation of motion is 2.9 % off"),
        "{e}"
    );
    // Bad --tp is refused by name.
    let o = seastate(&["vessel", "check", "--tp", "2:1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--tp 2:1"), "{}", stderr(&o));
}

#[test]
fn the_solvers_own_motion_raos_follow_from_its_forces() {
    // Capytaine's motion RAOs (capytaine.post_pro.rao, potential damping only) in the dataset:
    // imported as the vessel file's motion RAOs, they must follow from the imported forces
    // through the equation of motion within 1 % in heave and pitch (the barge's particulars
    // add no viscous damping there); where the particulars add some (surge, sway, roll, yaw),
    // the check shows the difference it makes.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rao.json");
    let o = import(
        &fixtures().join("barge-rao.nc"),
        &fixtures().join("barge.particulars.json"),
        &out,
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v = Vessel::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap();
    // The solver's heave RAO in long waves: 1, in phase π (z down).
    let heave = v.motion_rao.interpolate(
        2,
        seastate::simulate::vessel::GridPoint::at(0),
        v.heading_point(0.0),
    );
    assert!((heave + 1.0).norm() < 0.05, "{heave}");
    let o = seastate(&["vessel", "check", "--json", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let err = |k: usize| c["raos"][k]["max_error"].as_f64().unwrap();
    assert!(
        err(2) < 0.01 && err(4) < 0.01,
        "heave {} pitch {}",
        err(2),
        err(4)
    );
    // Roll: the particulars' 0.3 N·m·s/rad of viscous roll damping, near resonance.
    assert!(err(3) > 0.05, "roll {}", err(3));
}

#[test]
fn a_wamit_motion_file_reads_as_the_same_raos() {
    // barge.4 holds Capytaine's RAOs in WAMIT's .4 layout (e^{iωt}, z up, written by
    // tools/capytaine-test-vessel.py): read through the WAMIT import they are the NetCDF's RAOs
    // (conjugated there), to the 7 digits the text keeps.
    let nc = read(&fixtures().join("barge-rao.nc"), 1025.0);
    let w = read(&fixtures().join("barge.1"), 1025.0);
    let (a, b) = (nc.motion_rao.unwrap(), w.motion_rao.unwrap());
    for dof in 0..6 {
        let scale = (0..a.n_freq)
            .flat_map(|f| (0..a.n_head).map(move |h| (f, h)))
            .map(|(f, h)| a.get(dof, f, h).norm())
            .fold(0.0, f64::max);
        for f in 0..a.n_freq {
            for h in 0..a.n_head {
                let d = (a.get(dof, f, h) - b.get(dof, f, h)).norm();
                assert!(
                    d <= 1e-5 * scale,
                    "dof {dof} f {f} h {h}: {} vs {}",
                    a.get(dof, f, h),
                    b.get(dof, f, h)
                );
            }
        }
    }
}
