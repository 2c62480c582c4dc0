//! The DP system checked on CSAD: allocation, guidance, observer and the closed loop.

use super::config::OMEGA_B;
use super::*;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

const DOF: [usize; 3] = [0, 1, 5];
/// Plant and DP step [s].
const H: f64 = 0.01;

/// 3-DOF low-frequency plant of the vessel data: M = M_RB + A(9.36 rad/s) (highest
/// frequency of the grid), D = B_v + B(0.21 rad/s) (lowest).
fn csad_model() -> (Matrix3<f64>, Matrix3<f64>, serde_json::Value) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/vessels/csad.json");
    let text = std::fs::read_to_string(path).expect("vessels/csad.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    let at = |m: &serde_json::Value, i: usize, j: usize| m[DOF[i]][DOF[j]].as_f64().unwrap();
    let nf = v["frequencies_rad_s"].as_array().unwrap().len();
    let a_hi = &v["added_mass"][nf - 1];
    let b_lo = &v["damping"][0];
    let m = Matrix3::from_fn(|i, j| at(&v["mrb"], i, j) + at(a_hi, i, j));
    let d = Matrix3::from_fn(|i, j| at(&v["bv"], i, j) + at(b_lo, i, j));
    (m, d, v)
}

fn csad_config() -> DpConfig {
    let (m, d, _) = csad_model();
    DpConfig::csad(m, d, ThrusterLayout::csad())
}

/// M ν̇ + D ν = τ + τ_wave(t) + Rᵀ(ψ) w, η̇ = R(ψ) ν; RK4, τ held over the step.
struct Plant {
    m_inv: Matrix3<f64>,
    d: Matrix3<f64>,
    eta: Vector3<f64>,
    nu: Vector3<f64>,
}

impl Plant {
    fn rhs(
        &self,
        eta: &Vector3<f64>,
        nu: &Vector3<f64>,
        tau: &Vector3<f64>,
        w: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let r = rot(eta.z);
        (r * nu, self.m_inv * (tau + r.transpose() * w - self.d * nu))
    }

    /// `w(t)`: environmental force in {n}; `wave(t)`: first-order wave force in {b}.
    fn step(
        &mut self,
        t: f64,
        h: f64,
        tau: [f64; 3],
        w: impl Fn(f64) -> Vector3<f64>,
        wave: impl Fn(f64) -> Vector3<f64>,
    ) {
        let f = |s: f64| v3(tau) + wave(s);
        let (e0, n0, t2) = (self.eta, self.nu, t + h / 2.0);
        let (a1, b1) = self.rhs(&e0, &n0, &f(t), &w(t));
        let (a2, b2) = self.rhs(&(e0 + a1 * (h / 2.0)), &(n0 + b1 * (h / 2.0)), &f(t2), &w(t2));
        let (a3, b3) = self.rhs(&(e0 + a2 * (h / 2.0)), &(n0 + b2 * (h / 2.0)), &f(t2), &w(t2));
        let (a4, b4) = self.rhs(&(e0 + a3 * h), &(n0 + b3 * h), &f(t + h), &w(t + h));
        self.eta = e0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
        self.nu = n0 + (b1 + b2 * 2.0 + b3 * 2.0 + b4) * (h / 6.0);
    }
}

/// A closed-loop test case.
#[derive(Debug, Clone)]
struct Scenario {
    duration: f64,
    eta0: [f64; 3],
    /// Constant environmental force in {n} [N, N, N·m].
    env: [f64; 3],
    /// Slowly varying part of the environmental force, amplitudes of sinusoids with periods
    /// of 31, 42 and 63 s [N, N, N·m].
    env_slow: [f64; 3],
    /// First-order wave force amplitudes in {b} [N, N, N·m].
    wave_force: [f64; 3],
    /// Wave-frequency motion added to the measured pose [m, m, rad].
    wave_motion: [f64; 3],
    /// Wave frequency [rad/s].
    omega: f64,
    target: Option<(f64, Target)>,
    seed: u64,
    /// Plant inertia from the added mass at the lowest frequency (0.21 rad/s) instead of
    /// the highest, while the DP keeps its design model: a model error of +9 %, +73 % and
    /// +44 % in surge, sway and yaw.
    plant_low_frequency_mass: bool,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            duration: 150.0,
            eta0: [0.0; 3],
            env: [1.0, 1.0, 0.2],
            env_slow: [0.0; 3],
            wave_force: [0.0; 3],
            wave_motion: [0.0; 3],
            omega: 4.5,
            target: None,
            seed: 7,
            plant_low_frequency_mass: false,
        }
    }
}

struct Run {
    t: Vec<f64>,
    eta: Vec<[f64; 3]>,
    out: Vec<DpOutput>,
}

impl Run {
    fn series(&self, f: impl Fn(&DpOutput) -> f64) -> Vec<f64> {
        self.out.iter().map(f).collect()
    }
}

/// Plant by RK4 at 0.01 s, DP stepped at 0.01 s, measurements at 50 Hz with Qualisys
/// noise (seeded) on the plant pose plus the wave-frequency motion.
fn simulate(cfg: DpConfig, sc: &Scenario) -> Run {
    let (mut m, d, v) = csad_model();
    if sc.plant_low_frequency_mass {
        let a_lo = &v["added_mass"][0];
        m = Matrix3::from_fn(|i, j| {
            v["mrb"][DOF[i]][DOF[j]].as_f64().unwrap() + a_lo[DOF[i]][DOF[j]].as_f64().unwrap()
        });
    }
    let sensor = cfg.sensor;
    let mut dp = DpSystem::new(cfg, sc.eta0).unwrap();
    let mut plant = Plant {
        m_inv: m.try_inverse().unwrap(),
        d,
        eta: v3(sc.eta0),
        nu: Vector3::zeros(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(sc.seed);
    let (w, wf, wm) = (sc.omega, sc.wave_force, sc.wave_motion);
    let wave = move |t: f64| {
        Vector3::new(
            wf[0] * (w * t).cos(),
            wf[1] * (w * t + 0.7).sin(),
            wf[2] * (w * t + 1.9).cos(),
        )
    };
    let (e, es) = (sc.env, sc.env_slow);
    let env = move |t: f64| {
        Vector3::new(
            e[0] + es[0] * (0.20 * t).sin(),
            e[1] + es[1] * (0.15 * t + 1.0).sin(),
            e[2] + es[2] * (0.10 * t + 2.0).sin(),
        )
    };
    let motion = |t: f64| {
        [
            wm[0] * (w * t + 0.4).sin(),
            wm[1] * (w * t + 2.1).cos(),
            wm[2] * (w * t + 1.1).sin(),
        ]
    };
    let steps = (sc.duration / H).round() as usize;
    let every = (1.0 / (sensor.rate_hz * H)).round() as usize;
    let mut run = Run {
        t: Vec::with_capacity(steps),
        eta: Vec::with_capacity(steps),
        out: Vec::with_capacity(steps),
    };
    for k in 0..steps {
        let t = k as f64 * H;
        if let Some((tt, tg)) = sc.target {
            if k == (tt / H).round() as usize {
                dp.set_target(tg);
            }
        }
        let meas = (k % every == 0).then(|| {
            let (p, q) = (arr(&plant.eta), motion(t));
            sensor.sample([p[0] + q[0], p[1] + q[1], p[2] + q[2]], &mut rng)
        });
        let out = dp.step(t, H, meas);
        run.t.push(t);
        run.eta.push(arr(&plant.eta));
        plant.step(t, H, out.tau, env, wave);
        run.out.push(out);
    }
    run
}

/// Amplitude of the ω component of x over the samples with t ≥ t0.
fn amplitude_at(t: &[f64], x: &[f64], t0: f64, omega: f64) -> f64 {
    let (mut c, mut s, mut n) = (0.0, 0.0, 0.0);
    for (&ti, &xi) in t.iter().zip(x).filter(|(&ti, _)| ti >= t0) {
        c += xi * (omega * ti).cos();
        s += xi * (omega * ti).sin();
        n += 1.0;
    }
    2.0 * c.hypot(s) / n
}

/// Horizontal and heading errors of the plant pose against `reference(k)`.
fn errors_against(run: &Run, t0: f64, reference: impl Fn(usize) -> [f64; 3]) -> (f64, f64, f64, f64) {
    let (mut p2, mut pm, mut h2, mut hm, mut n) = (0.0, 0.0_f64, 0.0, 0.0_f64, 0.0);
    for (k, (&t, eta)) in run
        .t
        .iter()
        .zip(&run.eta)
        .enumerate()
        .filter(|(_, (&t, _))| t >= t0)
    {
        let _ = t;
        let r = reference(k);
        let dp = (eta[0] - r[0]).hypot(eta[1] - r[1]);
        let dh = wrap_angle(eta[2] - r[2]).abs();
        p2 += dp * dp;
        h2 += dh * dh;
        pm = pm.max(dp);
        hm = hm.max(dh);
        n += 1.0;
    }
    ((p2 / n).sqrt(), pm, (h2 / n).sqrt(), hm)
}

/// Every step respects |τ_sat| ≤ τ_max, |Δτ_sat| ≤ τ̇_max dt and |f| ≤ thrust_max.
fn assert_limits(cfg: &DpConfig, run: &Run) {
    let l = &cfg.limits;
    let fmax = cfg.thrusters.thrust_max;
    let mut prev = [0.0; 3];
    for (k, o) in run.out.iter().enumerate() {
        for (i, (&tc, &tp)) in o.tau_commanded.iter().zip(&prev).enumerate() {
            assert!(tc.abs() <= l.tau_max[i] + 1e-12, "step {k} DOF {i}: τ_sat {tc}");
            let rate = (tc - tp).abs();
            assert!(
                rate <= l.tau_dot_max[i] * H + 1e-12,
                "step {k} DOF {i}: Δτ {rate}"
            );
        }
        prev = o.tau_commanded;
        for (fc, fa) in o.thrust_commanded.iter().zip(&o.thrust_actual) {
            assert!(
                fc.abs() <= fmax + 1e-12 && fa.abs() <= fmax + 1e-12,
                "step {k}: {fc} {fa}"
            );
        }
    }
}

/// Time at which |position error| < pos_tol and |heading error| < psi_tol from then on.
fn settling_time(run: &Run, target: [f64; 3], pos_tol: f64, psi_tol: f64) -> f64 {
    let inside = |eta: &[f64; 3]| {
        (eta[0] - target[0]).hypot(eta[1] - target[1]) < pos_tol
            && wrap_angle(eta[2] - target[2]).abs() < psi_tol
    };
    let last_out = run.eta.iter().rposition(|e| !inside(e));
    match last_out {
        Some(k) if k + 1 < run.t.len() => run.t[k + 1],
        Some(_) => f64::INFINITY,
        None => run.t[0],
    }
}

#[test]
fn station_keeping_in_waves() {
    // Highest sea state of Table 3: 1 N / 1 N / 0.2 N·m mean environmental load, first-order
    // wave forces of 2 N / 2 N / 0.5 N·m and ±1 cm / ±1 cm / ±0.25° wave motion at 4.5 rad/s.
    let cfg = csad_config();
    let sc = Scenario {
        wave_force: [2.0, 2.0, 0.5],
        wave_motion: [0.01, 0.01, 0.25_f64.to_radians()],
        ..Scenario::default()
    };
    let run = simulate(cfg.clone(), &sc);
    let (p_rms, p_max, h_rms, h_max) = errors_against(&run, 60.0, |k| run.out[k].eta_d);
    let tau_amp: Vec<f64> = (0..3)
        .map(|i| amplitude_at(&run.t, &run.series(|o| o.tau_commanded[i]), 60.0, sc.omega))
        .collect();
    let thrust_amp = (0..6)
        .map(|j| amplitude_at(&run.t, &run.series(|o| o.thrust_commanded[j]), 60.0, sc.omega))
        .fold(0.0, f64::max);
    let b = run.out.last().unwrap().bias_hat;
    eprintln!(
        "station keeping after 60 s: position RMS {:.2} mm, max {:.2} mm; heading RMS {:.3}°, max {:.3}°",
        p_rms * 1e3,
        p_max * 1e3,
        h_rms.to_degrees(),
        h_max.to_degrees()
    );
    eprintln!(
        "  τ_sat at {} rad/s: {:.3} N, {:.3} N, {:.3} N·m; largest thruster {:.3} N; b̂ = {:.3?}",
        sc.omega, tau_amp[0], tau_amp[1], tau_amp[2], thrust_amp, b
    );
    assert!(p_rms < 0.005 && p_max < 0.01, "position error {p_rms} {p_max}");
    assert!(
        h_rms < 0.1_f64.to_radians() && h_max < 0.5_f64.to_radians(),
        "heading {h_rms} {h_max}"
    );
    // The observer filters the waves: the wave-frequency part of the command is under 7.5 %
    // of the wave force on the hull (feeding the raw measurement would ask for
    // ≈ (K₂ + M K̃₁)·ω·1 cm ≈ 9 N in surge, far beyond τ_max).
    for (i, (&amp, &force)) in tau_amp.iter().zip(&sc.wave_force).enumerate() {
        assert!(amp < 0.075 * force, "DOF {i}: {amp:.4}");
    }
    assert!(
        thrust_amp < 0.05 * cfg.thrusters.thrust_max,
        "thruster {thrust_amp}"
    );
    assert_limits(&cfg, &run);
}

/// The pose 0.5 m north of the start, heading 10°.
const STEP_TARGET: [f64; 3] = [0.5, 0.0, 0.174_532_925_199_432_95];
/// The step is commanded once the bias estimate has converged.
const T_STEP: f64 = 60.0;

struct StepFigures {
    settling: f64,
    saturated: f64,
    final_pos: f64,
    final_psi: f64,
    bias_err: [f64; 3],
    peak_thrust: f64,
}

fn step_figures(cfg: &DpConfig, sc: &Scenario, run: &Run) -> StepFigures {
    let l = &cfg.limits;
    let saturated = run
        .out
        .iter()
        .filter(|o| (0..3).any(|i| o.tau_control[i].abs() > l.tau_max[i]))
        .count() as f64
        * H;
    let settling = settling_time(run, STEP_TARGET, 0.01, 0.5_f64.to_radians()) - T_STEP;
    let (final_pos, _, final_psi, _) = errors_against(run, sc.duration - 20.0, |_| STEP_TARGET);
    let b = run.out.last().unwrap().bias_hat;
    let bias_err = [0, 1, 2].map(|i| (b[i] - sc.env[i]).abs() / sc.env[i].abs());
    let peak_thrust = run
        .out
        .iter()
        .flat_map(|o| o.thrust_actual.iter())
        .fold(0.0_f64, |m, f| m.max(f.abs()));
    StepFigures {
        settling,
        saturated,
        final_pos,
        final_psi,
        bias_err,
        peak_thrust,
    }
}

fn print_step(name: &str, f: &StepFigures) {
    eprintln!(
        "{name}: settled (1 cm, 0.5°) {:.1} s after the command; τ demand beyond τ_max for {:.1} s; \
         final RMS error {:.2} mm, {:.3}°; bias error {:.1?} %; peak thrust {:.2} N",
        f.settling,
        f.saturated,
        f.final_pos * 1e3,
        f.final_psi.to_degrees(),
        f.bias_err.map(|e| e * 100.0),
        f.peak_thrust
    );
}

#[test]
fn retuned_wave_filter_follows_the_sea() {
    // Sea state 2 of Table 3 (T_p ≈ 0.97 s): waves at 6.5 rad/s, off the default notch.
    let omega = 6.5;
    let sc = Scenario {
        duration: 100.0,
        wave_force: [1.0, 1.0, 0.25],
        wave_motion: [0.005, 0.005, 0.1_f64.to_radians()],
        omega,
        ..Scenario::default()
    };
    let amp = |cfg: DpConfig| {
        let run = simulate(cfg, &sc);
        amplitude_at(&run.t, &run.series(|o| o.tau_commanded[0]), 50.0, omega)
    };
    let default = amp(csad_config());
    let mut cfg = csad_config();
    cfg.observer = cfg.observer.with_peak_period(TAU / omega);
    let tuned = amp(cfg);
    eprintln!(
        "waves at {omega} rad/s: surge τ_sat amplitude {default:.3} N with ω₀ = 4.5, \
         {tuned:.3} N with ω₀ = {omega}"
    );
    assert!(tuned < 0.5 * default && tuned < 0.075 * sc.wave_force[0]);
}

#[test]
fn rejects_slowly_varying_drift() {
    // Mean plus slowly varying drift: 1 ± 0.5 N in surge and sway, 0.2 ± 0.1 N·m in yaw,
    // with periods of 31–63 s (5–10 min full scale), in the same waves.
    let cfg = csad_config();
    let sc = Scenario {
        duration: 200.0,
        env_slow: [0.5, 0.5, 0.1],
        wave_force: [2.0, 2.0, 0.5],
        wave_motion: [0.01, 0.01, 0.25_f64.to_radians()],
        ..Scenario::default()
    };
    let run = simulate(cfg.clone(), &sc);
    let (p_rms, p_max, h_rms, h_max) = errors_against(&run, 60.0, |k| run.out[k].eta_d);
    eprintln!(
        "slow drift: position RMS {:.2} mm, max {:.2} mm; heading RMS {:.3}°, max {:.3}°",
        p_rms * 1e3,
        p_max * 1e3,
        h_rms.to_degrees(),
        h_max.to_degrees()
    );
    assert!(p_rms < 0.015 && p_max < 0.025, "position {p_rms} {p_max}");
    assert!(h_rms < 0.2_f64.to_radians() && h_max < 0.5_f64.to_radians());
    assert_limits(&cfg, &run);
}

#[test]
fn robust_to_low_frequency_added_mass() {
    // The plant's low-frequency inertia (M_RB + A(0.21 rad/s)) is what a fluid-memory
    // model shows at DP time scales; the DP keeps M_RB + A(9.36 rad/s).
    let cfg = csad_config();
    let waves = Scenario {
        wave_force: [2.0, 2.0, 0.5],
        wave_motion: [0.01, 0.01, 0.25_f64.to_radians()],
        plant_low_frequency_mass: true,
        ..Scenario::default()
    };
    let run = simulate(cfg.clone(), &waves);
    let (p_rms, p_max, h_rms, h_max) = errors_against(&run, 60.0, |k| run.out[k].eta_d);
    let sc = Scenario {
        duration: 180.0,
        target: Some((T_STEP, Target::Hold { eta: STEP_TARGET })),
        plant_low_frequency_mass: true,
        ..Scenario::default()
    };
    let step = simulate(cfg.clone(), &sc);
    let f = step_figures(&cfg, &sc, &step);
    eprintln!(
        "model error: station keeping RMS {:.2} mm, max {:.2} mm, heading RMS {:.3}°, max {:.3}°",
        p_rms * 1e3,
        p_max * 1e3,
        h_rms.to_degrees(),
        h_max.to_degrees()
    );
    print_step("  set-point jump with model error", &f);
    assert!(p_rms < 0.005 && p_max < 0.01 && h_max < 0.5_f64.to_radians());
    assert!(
        f.settling < 60.0 && f.saturated < 20.0,
        "settling {} {}",
        f.settling,
        f.saturated
    );
    // The bias absorbs the model error once the vessel is at rest.
    assert!(f.bias_err.iter().all(|&e| e < 0.05), "bias {:?}", f.bias_err);
    assert_limits(&cfg, &run);
    assert_limits(&cfg, &step);
}

#[test]
fn set_point_step_settles() {
    // η_d jumps by 0.5 m north and 10° (Target::Hold) with the mean load acting.
    let cfg = csad_config();
    let sc = Scenario {
        duration: 180.0,
        target: Some((T_STEP, Target::Hold { eta: STEP_TARGET })),
        ..Scenario::default()
    };
    let run = simulate(cfg.clone(), &sc);
    let f = step_figures(&cfg, &sc, &run);
    print_step("set-point jump", &f);
    assert!(f.settling < 60.0, "settling {}", f.settling);
    assert!(f.saturated < 15.0, "saturated {}", f.saturated);
    assert!(f.final_pos < 0.002 && f.final_psi < 0.05_f64.to_radians());
    assert!(f.bias_err.iter().all(|&e| e < 0.05), "bias {:?}", f.bias_err);
    assert_limits(&cfg, &run);
}

#[test]
fn path_move_settles_without_saturation() {
    // The same change along the guidance's straight line (Target::MoveTo), in waves.
    let cfg = csad_config();
    let sc = Scenario {
        duration: 180.0,
        wave_force: [2.0, 2.0, 0.5],
        wave_motion: [0.01, 0.01, 0.25_f64.to_radians()],
        target: Some((T_STEP, Target::MoveTo { to: STEP_TARGET })),
        ..Scenario::default()
    };
    let run = simulate(cfg.clone(), &sc);
    let f = step_figures(&cfg, &sc, &run);
    print_step("path move", &f);
    let (track_rms, track_max, psi_rms, psi_max) = errors_against(&run, T_STEP, |k| run.out[k].eta_d);
    eprintln!(
        "  tracking error from the command on: RMS {:.2} mm, max {:.2} mm; heading RMS {:.3}°, max {:.3}°",
        track_rms * 1e3,
        track_max * 1e3,
        psi_rms.to_degrees(),
        psi_max.to_degrees()
    );
    assert!(f.settling < 40.0, "settling {}", f.settling);
    assert_eq!(f.saturated, 0.0);
    assert!(track_max < 0.02 && psi_max < 0.5_f64.to_radians());
    assert!(f.bias_err.iter().all(|&e| e < 0.05), "bias {:?}", f.bias_err);
    assert_limits(&cfg, &run);
}

#[test]
fn layout_matches_vessel_file() {
    let (_, _, v) = csad_model();
    let th = &v["thrusters"];
    let l = ThrusterLayout::csad();
    let nums = |x: &serde_json::Value| -> Vec<f64> {
        x.as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_f64().unwrap())
            .collect()
    };
    let pos: Vec<[f64; 2]> = th["positions_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let p = nums(p);
            [p[0], p[1]]
        })
        .collect();
    assert_eq!(pos, l.positions);
    assert_eq!(nums(&th["azimuth_rad"]), l.azimuths);
    assert_eq!(nums(&th["k"]), l.k);
    assert_eq!(th["thrust_max_n"].as_f64(), Some(l.thrust_max));
    let cfg = csad_config();
    assert_eq!(nums(&th["tau_max"]), cfg.limits.tau_max.to_vec());
    assert_eq!(nums(&th["tau_dot_max"]), cfg.limits.tau_dot_max.to_vec());
}

#[test]
fn allocation_moment_arm_by_hand() {
    let a = ThrustAllocation::new(&ThrusterLayout::csad()).unwrap();
    let h = std::f64::consts::FRAC_1_SQRT_2;
    // Thruster 2 at (0.9344, 0.11) pushing at 45° (forward and to starboard): a force
    // (F/√2, F/√2) at the bow, starboard of the centre line. Moment x·F_y − y·F_x =
    // (0.9344 − 0.11)/√2 = 0.58291 N·m per N, bow to starboard (positive yaw).
    let c = a.column(1);
    assert!((c[0] - h).abs() < 1e-15 && (c[1] - h).abs() < 1e-15);
    assert!((c[2] - 0.8244 * h).abs() < 1e-12, "{c:?}");
    // Thruster 5 at (−0.9911, −0.1644), α = 5π/4: force (−F/√2, −F/√2) at the stern, port
    // side. Moment = (−0.9911)(−1/√2) − (−0.1644)(−1/√2) = 0.8267/√2.
    assert!((a.column(4)[2] - 0.8267 * h).abs() < 1e-12);
    // Thruster 1 at the bow pushing aft, thruster 4 at the stern pushing ahead: no moment.
    assert!(a.column(0)[2].abs() < 1e-15 && a.column(3)[2].abs() < 1e-15);
    // The garbled φ(α) of eq. 101, L cos(tan(l_x/l_y)) sin α, would give another number.
    let (lx, ly) = (0.9344_f64, 0.11_f64);
    let phi = lx.hypot(ly) * (lx / ly).tan().cos() * h;
    assert!((phi - c[2]).abs() > 0.1);
}

#[test]
fn allocation_reproduces_tau_within_limits() {
    let a = ThrustAllocation::new(&ThrusterLayout::csad()).unwrap();
    let tau_max = csad_config().limits.tau_max;
    let mut worst = 0.0_f64;
    let mut clipped = 0;
    let mut total = 0;
    let grid = [-1.0, -0.5, 0.0, 0.5, 1.0];
    for &x in &grid {
        for &y in &grid {
            for &n in &grid {
                let tau = [x * tau_max[0], y * tau_max[1], n * tau_max[2]];
                let f = a.distribute(tau);
                let back = a.force(&f);
                for i in 0..3 {
                    assert!((back[i] - tau[i]).abs() < 1e-12, "{tau:?} -> {back:?}");
                }
                total += 1;
                let fmax = f.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                worst = worst.max(fmax);
                if fmax > a.thrust_max() {
                    clipped += 1;
                } else {
                    assert_eq!(a.allocate(tau), f);
                }
            }
        }
    }
    // Per unit of each generalised force, the largest thruster share.
    let unit: Vec<f64> = (0..3)
        .map(|i| {
            let mut t = [0.0; 3];
            t[i] = 1.0;
            a.distribute(t).iter().fold(0.0_f64, |m, v| m.max(v.abs()))
        })
        .collect();
    eprintln!(
        "allocation: largest thrust per 1 N / 1 N / 1 N·m: {unit:.3?}; over the τ_max grid the \
         largest is {worst:.2} N, {clipped} of {total} corners need clipping"
    );
    // Beyond a thruster's limit the allocation clips and T f falls short of τ.
    let f = a.allocate([3.0, 3.0, 3.0]);
    assert!(f.iter().all(|v| v.abs() <= a.thrust_max()));
    let u = a.control_inputs(&f);
    assert!((u[3] * 0.5641 - f[3]).abs() < 1e-15);
}

#[test]
fn guidance_line_ends_at_target_within_speed_limits() {
    let cfg = csad_config();
    let g = cfg.guidance;
    let mut dp = DpSystem::new(cfg, [1.0, -2.0, 170_f64.to_radians()]).unwrap();
    // Across ±180°: the short way is +30°.
    let to = [1.3, -1.6, -160_f64.to_radians()];
    dp.set_target(Target::MoveTo { to });
    let mut prev: Option<DpOutput> = None;
    let (mut umax, mut rmax) = (0.0_f64, 0.0_f64);
    for k in 0..6000 {
        let o = dp.step(k as f64 * H, H, None);
        let u = o.eta_d_dot[0].hypot(o.eta_d_dot[1]);
        umax = umax.max(u);
        rmax = rmax.max(o.eta_d_dot[2].abs());
        assert!(o.eta_d_dot[2] >= 0.0, "turns the short way");
        if let Some(p) = &prev {
            // η̇_d agrees with the finite difference of η_d (heading wrapped).
            for i in 0..3 {
                let mut dd = o.eta_d[i] - p.eta_d[i];
                if i == 2 {
                    dd = wrap_angle(dd);
                }
                let fd = dd / H;
                let mid = 0.5 * (o.eta_d_dot[i] + p.eta_d_dot[i]);
                assert!((fd - mid).abs() < 2e-4, "step {k} DOF {i}: {fd} vs {mid}");
            }
        }
        prev = Some(o);
    }
    let last = prev.unwrap();
    assert!((last.eta_d[0] - to[0]).abs() < 1e-9 && (last.eta_d[1] - to[1]).abs() < 1e-9);
    assert!(wrap_angle(last.eta_d[2] - to[2]).abs() < 1e-9);
    assert_eq!(last.eta_d_dot, [0.0; 3]);
    assert!(umax <= g.path_speed + 1e-12 && umax > 0.99 * g.path_speed);
    assert!(rmax <= g.heading_rate + 1e-12 && rmax > 0.99 * g.heading_rate);
}

#[test]
fn holds_heading_across_the_wrap() {
    // Heading 180°: measurement noise flips ψ between +π and −π every few samples.
    let cfg = csad_config();
    let sc = Scenario {
        duration: 100.0,
        eta0: [0.0, 0.0, PI],
        ..Scenario::default()
    };
    let run = simulate(cfg, &sc);
    let (p_rms, _, h_rms, h_max) = errors_against(&run, 60.0, |_| [0.0, 0.0, PI]);
    assert!(p_rms < 0.005 && h_rms < 0.1_f64.to_radians() && h_max < 0.3_f64.to_radians());
    assert!(run.out.iter().all(|o| o.eta_hat[2].abs() <= PI));
}

#[test]
fn observer_gains_follow_fossen() {
    let t = csad_config().observer;
    let g = t.gains();
    // k₁ = −2(ζ − λ) ω_c/ω₀ = −2·1.9·1.1, k₄ = 2 ω₀ (ζ − λ) = 2·4.5·1.9, k₇ = ω_c.
    assert!((g.k1[0] + 4.18).abs() < 1e-12 && (g.k1[3] - 17.1).abs() < 1e-12);
    assert!((g.k2[1] - 4.95).abs() < 1e-12);
    let r = t.with_peak_period(1.0);
    assert!((r.omega0[0] - TAU).abs() < 1e-12 && (r.omega_c[0] - 1.1 * TAU).abs() < 1e-12);
}

#[test]
fn config_round_trips_and_validates() {
    let cfg = csad_config();
    let text = serde_json::to_string(&cfg).unwrap();
    let back: DpConfig = serde_json::from_str(&text).unwrap();
    assert_eq!(back, cfg);
    let t: Target = serde_json::from_str(r#"{"kind":"move-to","to":[1,2,0.5]}"#).unwrap();
    assert_eq!(t, Target::MoveTo { to: [1.0, 2.0, 0.5] });
    let mut bad = cfg.clone();
    bad.observer.omega_c = bad.observer.omega0;
    assert!(DpSystem::new(bad, [0.0; 3]).is_err());
    let mut bad = cfg.clone();
    bad.thrusters.azimuths = vec![0.0; 6];
    bad.thrusters.positions = vec![[1.0, 0.0]; 6];
    assert!(matches!(DpSystem::new(bad, [0.0; 3]), Err(DpError::Singular(_))));
}

#[test]
fn limits_hold_for_a_far_set_point() {
    // A 20 m / 90° jump keeps every limit active for a long time.
    let cfg = csad_config();
    let sc = Scenario {
        duration: 40.0,
        env: [0.0; 3],
        target: Some((
            1.0,
            Target::Hold {
                eta: [20.0, -20.0, 1.5],
            },
        )),
        ..Scenario::default()
    };
    let run = simulate(cfg.clone(), &sc);
    let sat = run
        .out
        .iter()
        .filter(|o| {
            o.tau_commanded
                .iter()
                .zip(&cfg.limits.tau_max)
                .any(|(t, m)| t.abs() >= m - 1e-9)
        })
        .count();
    assert!(sat > 1000);
    assert_limits(&cfg, &run);
    // The produced force lags the command through the thruster time constant.
    let o = &run.out[(1.2 / H) as usize];
    assert!(o.tau[0].abs() < o.tau_commanded[0].abs());
}

#[test]
fn observer_error_dynamics_are_stable() {
    // Linearised at ψ = 0, each DOF of eq. 94 is a 5-state system (ξ, x_w, η̂, ν̂, b̂) with
    // ỹ = −η̂ − x_w; its poles are the observer's error dynamics.
    let cfg = csad_config();
    let g = cfg.observer.gains();
    let (m, d) = (mat(&cfg.mass), mat(&cfg.damping));
    for i in 0..3 {
        let (w0, l) = (cfg.observer.omega0[i], cfg.observer.lambda[i]);
        let (mi, di) = (m[(i, i)], d[(i, i)]);
        let (k1a, k1b, k2, k3, k4) = (g.k1[i], g.k1[i + 3], g.k2[i], g.k3[i], g.k4[i]);
        #[rustfmt::skip]
        let a = nalgebra::Matrix5::<f64>::from_row_slice(&[
            0.0, 1.0 - k1a, -k1a, 0.0, 0.0,
            -w0 * w0, -2.0 * l * w0 - k1b, -k1b, 0.0, 0.0,
            0.0, -k2, -k2, 1.0, 0.0,
            0.0, -k4 / mi, -k4 / mi, -di / mi, 1.0 / mi,
            0.0, -k3, -k3, 0.0, -1.0 / cfg.observer.t_b[i],
        ]);
        let poles = a.complex_eigenvalues();
        let slowest = poles.iter().map(|p| -p.re).fold(f64::INFINITY, f64::min);
        let fastest = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
        eprintln!("observer DOF {i}: poles {:.3?}", poles.as_slice());
        // The bias pole sits at OMEGA_B by construction (within 20 %); the fastest pole
        // is well inside the stability region of Heun's method at 0.01 s (|hλ| < 2).
        assert!(
            (slowest - OMEGA_B).abs() < 0.2 * OMEGA_B,
            "DOF {i}: slowest {slowest}"
        );
        assert!(
            fastest * cfg.observer_max_step < 0.5,
            "DOF {i}: fastest {fastest}"
        );
    }
}

#[test]
fn observer_fed_with_produced_thrust() {
    let mut cfg = csad_config();
    cfg.observer_thrust = ObserverThrust::Produced;
    let sc = Scenario {
        duration: 180.0,
        target: Some((T_STEP, Target::Hold { eta: STEP_TARGET })),
        ..Scenario::default()
    };
    let run = simulate(cfg.clone(), &sc);
    let f = step_figures(&cfg, &sc, &run);
    print_step("set-point jump, observer fed with the produced thrust", &f);
    assert!(f.settling < 60.0 && f.final_pos < 0.002);
    assert!(f.bias_err.iter().all(|&e| e < 0.05), "bias {:?}", f.bias_err);
    assert_limits(&cfg, &run);
}
