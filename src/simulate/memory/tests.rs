//! The fluid-memory identification checked on CSAD's data and on known rational models.

use super::rational::*;
use super::*;
use std::sync::OnceLock;

type Data = (Vec<f64>, Vec<Matrix6<f64>>, Vec<Matrix6<f64>>);

/// CSAD grid, added mass and damping from the vessel file.
fn csad() -> &'static Data {
    static DATA: OnceLock<Data> = OnceLock::new();
    DATA.get_or_init(|| {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/vessels/csad.json");
        let text = std::fs::read_to_string(path).expect("vessel file");
        let v: serde_json::Value = serde_json::from_str(&text).expect("json");
        let omega: Vec<f64> = v["frequencies_rad_s"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let mats = |key: &str| -> Vec<Matrix6<f64>> {
            v[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|m| Matrix6::from_fn(|i, j| m[i][j].as_f64().unwrap()))
                .collect()
        };
        (omega, mats("added_mass"), mats("damping"))
    })
}

/// One fit of the CSAD data, shared by the tests (about 0.5 s in the dev profile).
fn csad_fit() -> &'static RadiationFit {
    static FIT: OnceLock<RadiationFit> = OnceLock::new();
    FIT.get_or_init(|| {
        let (w, a, b) = csad();
        fit_radiation(w, a, b, &FitOptions::default()).expect("fit")
    })
}

fn find(fit: &RadiationFit, i: usize, j: usize) -> (&Retardation, &FitReport) {
    let k = fit
        .models
        .iter()
        .position(|m| m.row == i && m.col == j)
        .unwrap_or_else(|| panic!("no model ({i}, {j})"));
    (&fit.models[k], &fit.reports[k])
}

/// Largest relative errors of the damping, |Re K − B| / max(|B|, floor·max|B|), and of
/// the added mass, |A∞ + Im K/ω − A| / max(|A|, floor·max|A|), for ω in [lo, hi].
fn band_errors(i: usize, j: usize, lo: f64, hi: f64, floor: f64) -> (f64, f64) {
    let (w, a, b) = csad();
    let fit = csad_fit();
    let (m, r) = find(fit, i, j);
    let max_b = b.iter().fold(0.0f64, |x, y| x.max(y[(i, j)].abs()));
    let max_a = a.iter().fold(0.0f64, |x, y| x.max(y[(i, j)].abs()));
    let (mut eb, mut ea) = (0.0f64, 0.0f64);
    for k in (0..w.len()).filter(|&k| w[k] >= lo && w[k] <= hi) {
        let kk = m.response(w[k]);
        let (bd, ad) = (b[k][(i, j)], a[k][(i, j)]);
        eb = eb.max((kk.re - bd).abs() / bd.abs().max(floor * max_b));
        ea = ea.max((r.a_inf + kk.im / w[k] - ad).abs() / ad.abs().max(floor * max_a));
    }
    (eb, ea)
}

/// (g, ζ, ω_n) of a section g·2ζω_n s / (s² + 2ζω_n s + ω_n²).
type Section = (f64, f64, f64);

/// Sum of passive second-order sections.
fn sections(s: C64, sec: &[Section]) -> C64 {
    sec.iter()
        .map(|&(g, z, wn)| s * (g * 2.0 * z * wn) / (s * s + s * (2.0 * z * wn) + wn * wn))
        .sum()
}

#[test]
fn recovers_a_synthetic_model_and_its_a_inf() {
    // Known kernels on the CSAD grid: heave-like order 4 and pitch-like order 4, a
    // heave–pitch coupling of order 2, everything else zero. A(ω) = A∞ + Im K/ω,
    // B(ω) = Re K (Fossen 2011 eq. 5.44).
    let (w, _, _) = csad();
    let heave = [(600.0, 0.4, 3.0), (250.0, 0.25, 7.0)];
    let pitch = [(300.0, 0.5, 4.0), (60.0, 0.3, 8.0)];
    let couple = [(80.0, 0.6, 5.0)];
    type Truth<'a> = (usize, usize, &'a [Section], f64);
    let truth: [Truth; 3] = [
        (2, 2, &heave, 250.0),
        (4, 4, &pitch, 100.0),
        (2, 4, &couple, 20.0),
    ];
    let mut am = vec![Matrix6::<f64>::zeros(); w.len()];
    let mut dm = vec![Matrix6::<f64>::zeros(); w.len()];
    for (k, &om) in w.iter().enumerate() {
        for &(i, j, sec, ainf) in &truth {
            let kk = sections(C64::new(0.0, om), sec);
            for (r, c) in [(i, j), (j, i)] {
                am[k][(r, c)] = ainf + kk.im / om;
                dm[k][(r, c)] = kk.re;
            }
        }
    }
    // A tolerance far below the error of any lower order: the selection must stop at the
    // true order, where the noise-free data are matched to rounding.
    let o = FitOptions {
        tolerance: 1e-9,
        ..FitOptions::default()
    };
    let fit = fit_radiation(w, &am, &dm, &o).unwrap();
    assert_eq!(fit.models.len(), 4);
    assert_eq!(fit.skipped.len(), 36 - 4);
    for &(i, j, sec, ainf) in &truth {
        let (m, r) = find(&fit, i, j);
        assert_eq!(r.order, 2 * sec.len(), "({i}, {j})");
        // 1e-6: the data carry 16 digits, the fit's conditioning loses at most a few.
        assert!((r.a_inf - ainf).abs() < 1e-6 * ainf, "({i}, {j}) A∞ {}", r.a_inf);
        assert!((fit.a_inf[(i, j)] - ainf).abs() < 1e-6 * ainf);
        // On the grid and on a dense grid beyond it, 0.05 to 100 rad/s.
        let dense = (0..200).map(|q| 0.05 * 2000f64.powf(q as f64 / 199.0));
        for om in w.iter().copied().chain(dense) {
            let want = sections(C64::new(0.0, om), sec);
            let got = m.response(om);
            assert!(
                (got - want).norm() < 1e-6 * want.norm(),
                "({i}, {j}) ω {om}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn csad_heave_and_pitch_match_the_data() {
    // 2–9.4 rad/s: the wave band of the 1:90 model and the heave/pitch resonances
    // (5.9 and 6.1 rad/s). Damping within 5 %, added mass within 2 %, as asked; the fit
    // reaches 0.5 % and 1.5 % (heave), 0.5 % and 1.1 % (pitch).
    for dof in [2, 4] {
        let (eb, ea) = band_errors(dof, dof, 2.0, 9.4, 0.0);
        assert!(eb < 0.05, "({dof},{dof}) damping error {eb}");
        assert!(ea < 0.02, "({dof},{dof}) added-mass error {ea}");
    }
}

#[test]
fn csad_other_diagonals_match_the_data() {
    // Surge, sway, roll, yaw over 2–9.4 rad/s within 10 % (the fit reaches 0.5 %). Below
    // 2 rad/s their damping is below 1.5 % of its maximum and B ~ ω⁵; the floor of 1 % of
    // max|B| keeps that from counting as a relative error.
    for dof in [0, 1, 3, 5] {
        let (eb, ea) = band_errors(dof, dof, 2.0, 9.4, 0.01);
        assert!(eb < 0.10, "({dof},{dof}) damping error {eb}");
        assert!(ea < 0.10, "({dof},{dof}) added-mass error {ea}");
    }
    // Over the whole grid, including DP frequencies, the added mass is within 1 %.
    for dof in [0, 1, 3, 5] {
        let (_, ea) = band_errors(dof, dof, 0.0, 10.0, 0.0);
        assert!(ea < 0.01, "({dof},{dof}) added-mass error {ea}");
    }
}

#[test]
fn csad_couplings_match_the_data() {
    // Couplings change sign (sway–roll damping at 5–6 rad/s), so errors are relative to
    // max(|X|, 5 % of max|X|). The fit reaches 0.5–0.9 %, 2 % for the heave–pitch added
    // mass; assert 5 %.
    for (i, j) in [(1, 3), (1, 5), (3, 5), (2, 4)] {
        let (eb, ea) = band_errors(i, j, 0.0, 10.0, 0.05);
        assert!(eb < 0.05, "({i},{j}) damping error {eb}");
        assert!(ea < 0.05, "({i},{j}) added-mass error {ea}");
        // The mirrored model is identical (A and B are symmetric).
        let fit = csad_fit();
        assert_eq!(find(fit, i, j).0.a, find(fit, j, i).0.a);
        assert_eq!(fit.a_inf[(i, j)], fit.a_inf[(j, i)]);
    }
}

#[test]
fn csad_pairs_skipped_are_the_negligible_ones() {
    let fit = csad_fit();
    let fitted: Vec<(usize, usize)> = fit.models.iter().map(|m| (m.row, m.col)).collect();
    let want = [
        (0, 0),
        (1, 1),
        (1, 3),
        (3, 1),
        (1, 5),
        (5, 1),
        (2, 2),
        (2, 4),
        (4, 2),
        (3, 3),
        (3, 5),
        (5, 3),
        (4, 4),
        (5, 5),
    ];
    assert_eq!(fitted, want);
    // Surge–pitch is identically zero in the data (strip theory has no such coupling),
    // like every other skipped pair.
    let (_, a, b) = csad();
    for &(i, j) in &fit.skipped {
        assert!(a.iter().zip(b).all(|(x, y)| x[(i, j)] == 0.0 && y[(i, j)] == 0.0));
        assert_eq!(fit.a_inf[(i, j)], 0.0);
    }
    assert!(fit.skipped.contains(&(0, 4)) && fit.skipped.contains(&(4, 0)));
    assert_eq!(fit.skipped.len() + fitted.len(), 36);
    assert_eq!(fit.reports.len(), fit.models.len());
}

#[test]
fn csad_models_are_stable_and_passive() {
    let (w, _, b) = csad();
    let fit = csad_fit();
    for (m, r) in fit.models.iter().zip(&fit.reports) {
        assert!(m.is_stable(), "({}, {}) poles {:?}", m.row, m.col, m.poles());
        // Fast poles would constrain the integrator; slow ones the transients.
        assert!(r.max_pole_rad_s <= FitOptions::default().max_pole_rad_s * (1.0 + 1e-9));
        assert!(r.min_decay_rad_s >= 0.05, "({}, {})", m.row, m.col);
    }
    // A radiation model must not generate energy: Re K_ii(iω) ≥ 0. Allowed: −0.1 % of
    // max B_ii, on the grid and on a dense grid from 0.01 to 1000 rad/s. The worst is heave
    // at −0.025 % between the penalty's check points.
    for i in 0..6 {
        let (m, _) = find(fit, i, i);
        let max_b = b.iter().fold(0.0f64, |x, y| x.max(y[(i, i)].abs()));
        let dense = (0..2000).map(|q| 0.01 * 1e5f64.powf(q as f64 / 1999.0));
        for om in w.iter().copied().chain(dense) {
            let re = m.response(om).re;
            assert!(re >= -1e-3 * max_b, "({i},{i}) Re K({om}) = {re}");
        }
    }
}

/// A∞ from the Kramers–Kronig relation of K (Ogilvie 1964; Fossen 2011 eq. 5.45 ff.):
/// A∞ = A(ω₀) − (2/π) PV∫₀^∞ B(x) / (x² − ω₀²) dx, with B linear between grid points,
/// proportional to ω below the grid and zero above it.
fn kramers_kronig_a_inf(i: usize, k0: usize) -> f64 {
    let (w, a, b) = csad();
    let bx = |x: f64| -> f64 {
        if x <= w[0] {
            return b[0][(i, i)] * x / w[0];
        }
        let k = w.partition_point(|&v| v < x).min(w.len() - 1);
        let t = (x - w[k - 1]) / (w[k] - w[k - 1]);
        b[k - 1][(i, i)] * (1.0 - t) + b[k][(i, i)] * t
    };
    let (w0, b0, top) = (w[k0], b[k0][(i, i)], w[w.len() - 1]);
    let n = 20000;
    let h = top / n as f64;
    // Subtracting B(ω₀) removes the singularity; its own principal value is analytic.
    let mut s: f64 = (0..n)
        .map(|q| {
            let x = (q as f64 + 0.5) * h;
            (bx(x) - b0) / (x * x - w0 * w0) * h
        })
        .sum();
    s += b0 / (2.0 * w0) * ((top - w0) / (top + w0)).ln();
    a[k0][(i, i)] - 2.0 / std::f64::consts::PI * s
}

#[test]
fn heave_and_pitch_a_inf_agree_with_kramers_kronig() {
    // Heave and pitch damping has decayed at the top of the grid, so the Kramers–Kronig
    // estimate hardly depends on the unknown tail (a B ~ ω⁻⁴ tail instead of zero moves it
    // by 0.5 %), but it depends on ω₀ by ±1.5 % (B interpolated linearly on a coarse grid
    // at high frequency); the fit's A∞ carries its added-mass error (≤ 1.6 % of A). 5 %
    // allows all of it; the fit is 0.8 % (heave) and 2.2 % (pitch) below. The A∞ in the
    // vessel file, 297.4 and 121.6, is 18 % above.
    let fit = csad_fit();
    for dof in [2, 4] {
        let kk = kramers_kronig_a_inf(dof, 40); // ω₀ = 3.70 rad/s
        let got = fit.a_inf[(dof, dof)];
        assert!((got - kk).abs() < 0.05 * kk, "({dof},{dof}) A∞ {got} vs {kk}");
    }
}

/// Classical RK4 step of ẋ = f(x, ν(t)).
fn rk4(fm: &FluidMemory, x: &mut [f64], t: f64, dt: f64, nu: impl Fn(f64) -> [f64; 6]) {
    let n = x.len();
    let (mut k1, mut k2, mut k3, mut k4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut tmp = vec![0.0; n];
    fm.derivative(x, &nu(t), &mut k1);
    for q in 0..n {
        tmp[q] = x[q] + 0.5 * dt * k1[q];
    }
    fm.derivative(&tmp, &nu(t + 0.5 * dt), &mut k2);
    for q in 0..n {
        tmp[q] = x[q] + 0.5 * dt * k2[q];
    }
    fm.derivative(&tmp, &nu(t + 0.5 * dt), &mut k3);
    for q in 0..n {
        tmp[q] = x[q] + dt * k3[q];
    }
    fm.derivative(&tmp, &nu(t + dt), &mut k4);
    for q in 0..n {
        x[q] += dt / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]);
    }
}

#[test]
fn time_domain_matches_the_frequency_response() {
    // ν_j = sin ωt from rest; once the transients have died (exp(−d_min t) < 1e-5),
    // μ_i = Re K sin ωt + Im K cos ωt. Sampling whole periods at 1/Δt, the rectangle rule
    // projects exactly on sin and cos; RK4's error at |λ|Δt ≤ 0.1 is below 1e-5. Asked:
    // 0.5 % in amplitude and phase; asserted: 1e-4 (relative, and rad); reached: 2e-6.
    let fit = csad_fit();
    let fm = fit.memory();
    for j in 0..6 {
        let cols: Vec<usize> = (0..fit.models.len())
            .filter(|&m| fit.models[m].col == j)
            .collect();
        if cols.is_empty() {
            continue;
        }
        let dmin = cols
            .iter()
            .map(|&m| fit.reports[m].min_decay_rad_s)
            .fold(f64::INFINITY, f64::min);
        for om in [1.0, 5.0] {
            let period = std::f64::consts::TAU / om;
            let per = (period / 0.01).ceil() as usize;
            let dt = period / per as f64;
            let settle = ((11.5 / dmin) / period).ceil() as usize;
            let avg = 2usize;
            let nu = |t: f64| {
                let mut v = [0.0; 6];
                v[j] = (om * t).sin();
                v
            };
            let mut x = vec![0.0; fm.n_states()];
            let (mut ps, mut pc) = ([0.0; 6], [0.0; 6]);
            for step in 0..(settle + avg) * per {
                let t = step as f64 * dt;
                if step >= settle * per {
                    let mu = fm.force(&x);
                    for i in 0..6 {
                        ps[i] += mu[i] * (om * t).sin();
                        pc[i] += mu[i] * (om * t).cos();
                    }
                }
                rk4(&fm, &mut x, t, dt, nu);
            }
            for &m in &cols {
                let i = fit.models[m].row;
                let got = C64::new(ps[i], pc[i]) * (2.0 / (avg * per) as f64);
                let want = fit.models[m].response(om);
                let amp = (got.norm() - want.norm()).abs() / want.norm();
                let phase = (got / want).arg().abs();
                assert!(amp < 1e-4 && phase < 1e-4, "({i},{j}) ω {om}: {got} vs {want}");
            }
        }
    }
}

#[test]
fn fluid_memory_layout_and_linearity() {
    let fit = csad_fit();
    let fm = fit.memory();
    let total: usize = fit.models.iter().map(|m| m.order()).sum();
    assert_eq!(fm.n_states(), total);
    assert_eq!(fm.offsets().len(), fit.models.len());
    // dx = B ν at x = 0; μ = c x for a state vector that is one model's unit vector.
    let nu = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let mut dx = vec![f64::NAN; fm.n_states()];
    fm.derivative(&vec![0.0; fm.n_states()], &nu, &mut dx);
    for (m, &off) in fit.models.iter().zip(fm.offsets()) {
        for r in 0..m.order() {
            assert_eq!(dx[off + r], m.b[r] * nu[m.col]);
        }
    }
    let (m, off) = (&fit.models[3], fm.offsets()[3]);
    let mut x = vec![0.0; fm.n_states()];
    x[off + 1] = 1.0;
    let mu = fm.force(&x);
    for (i, v) in mu.iter().enumerate() {
        assert_eq!(*v, if i == m.row { m.c[1] } else { 0.0 });
    }
    fm.derivative(&x, &[0.0; 6], &mut dx);
    for r in 0..m.order() {
        assert_eq!(dx[off + r], m.a[(r, 1)]);
    }
    assert!(FluidMemory::new(Vec::new()).force(&[]) == [0.0; 6]);
}

#[test]
fn rejects_bad_input() {
    let (w, a, b) = csad();
    let o = FitOptions::default();
    let err = fit_radiation(&w[..5], &a[..5], &b[..5], &o).unwrap_err();
    assert!(matches!(err, FitError::GridTooShort { len: 5, min: 9 }), "{err}");
    let err = fit_radiation(w, &a[..40], b, &o).unwrap_err();
    assert!(matches!(
        err,
        FitError::LengthMismatch {
            what: "added_mass",
            ..
        }
    ));
    let mut w2 = w.clone();
    w2[10] = w2[9];
    let err = fit_radiation(&w2, a, b, &o).unwrap_err();
    assert!(matches!(err, FitError::BadFrequency { index: 10, .. }));
    let mut b2 = b.clone();
    b2[7][(2, 4)] = f64::NAN;
    let err = fit_radiation(w, a, &b2, &o).unwrap_err();
    assert!(matches!(
        err,
        FitError::NonFinite {
            what: "damping",
            index: 7,
            row: 2,
            col: 4
        }
    ));
    let bad = FitOptions {
        min_order: 1,
        ..FitOptions::default()
    };
    assert!(matches!(
        fit_radiation(w, a, b, &bad).unwrap_err(),
        FitError::InvalidOptions { .. }
    ));
}
