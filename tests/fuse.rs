//! Fusion checked against the simulator's exact CO acceleration: noise-free IMUs must give
//! heave, roll and pitch accelerations within 1 % RMS (the default 10 Hz low-pass passes the
//! wave band to 10⁻⁴ and single-precision storage costs 10⁻⁷ of g, so what remains is the
//! method itself and the content above the cut-off);
//! noisy IMUs with bias; a mis-mounted IMU; and broken timestamps.
//!
//! Figures: `cargo test --test integration fuse:: -- --nocapture`.

use crate::common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use seastate::fuse::filter::BiasRemoval;
use seastate::fuse::fusion::Method;
use seastate::fuse::output::{for_each_fused_sample, fuse_file, FuseFileOptions, FuseSummary};
use seastate::fuse::{AttitudeSource, FuseConfig};
use seastate::messages::BodyAcceleration;
use seastate::recording::{Recording, WriterOptions};
use seastate::simulate::case::{CaseConfig, DpCase, Record, SeaConfig, VesselModel};
use seastate::simulate::imu::{ImuNoise, Rig};
use seastate::simulate::output::simulate_to_file;
use seastate::simulate::vessel::Vessel;
use seastate::simulate::waves::{Realisation, Spectrum};

fn model() -> &'static VesselModel {
    static MODEL: OnceLock<VesselModel> = OnceLock::new();
    MODEL.get_or_init(|| VesselModel::prepare(Vessel::csad()).unwrap())
}

fn record() -> Record {
    Record {
        imu: true,
        co_acceleration_hz: 100.0,
        pose_hz: 50.0,
        ..Record::nothing()
    }
}

fn case(direction: f64, duration: f64, rig: Option<Rig>, seed: u64) -> CaseConfig {
    CaseConfig {
        id: format!("fuse-{direction}"),
        duration_s: duration,
        dt_s: 0.01,
        seed,
        epoch_ns: 0,
        sea: SeaConfig::Irregular {
            spectrum: Spectrum::Jonswap {
                hs: 0.06,
                tp: 1.2,
                gamma: 3.3,
            },
            realisation: Realisation::REALISTIC,
            direction_deg: direction,
        },
        drift: false,
        dp: DpCase::default(),
        imu_rate_hz: 100.0,
        rig,
        record: record(),
        initial_offset: [0.0; 6],
        earth_rate_latitude_deg: None,
        vessel_perturbation: None,
        interpolation: Default::default(),
        sea_state: None,
    }
}

fn simulate(dir: &Path, name: &str, c: &CaseConfig) -> PathBuf {
    let p = dir.join(name);
    simulate_to_file(model(), c, &p, &WriterOptions::stage("simulate").force(true)).unwrap();
    p
}

fn fuse(input: &Path, out: &Path, config: FuseConfig, causal: bool) -> FuseSummary {
    let opts = FuseFileOptions {
        config,
        causal,
        rig: None,
        writer: WriterOptions::stage("fuse").force(true),
        in_memory_samples: None,
    };
    fuse_file(input, out, &opts).unwrap()
}

fn read_acc(path: &Path, topic: &str) -> Vec<(u64, [f64; 3], [f64; 3])> {
    let rec = Recording::open(path).unwrap();
    rec.read_typed::<BodyAcceleration>(topic, (None, None))
        .unwrap()
        .into_iter()
        .map(|s| {
            (
                s.log_time,
                s.message.linear.to_array(),
                s.message.angular.to_array(),
            )
        })
        .collect()
}

/// Relative RMS error of heave (a_z), roll (α_x) and pitch (α_y) acceleration against the
/// truth, over the fused samples after `skip_s` seconds (the causal path's start-up).
fn errors(path: &Path, skip_s: f64) -> [f64; 3] {
    let truth = read_acc(path, "/truth/co_acceleration");
    let fused = read_acc(path, "/co/acceleration");
    let by_time: std::collections::HashMap<u64, usize> =
        truth.iter().enumerate().map(|(k, t)| (t.0, k)).collect();
    let mut num = [0.0; 3];
    let mut den = [0.0; 3];
    for f in fused.iter().filter(|f| f.0 as f64 * 1e-9 >= skip_s) {
        let t = &truth[by_time[&f.0]];
        let pairs = [(f.1[2], t.1[2]), (f.2[0], t.2[0]), (f.2[1], t.2[1])];
        for (k, (a, b)) in pairs.into_iter().enumerate() {
            num[k] += (a - b).powi(2);
            den[k] += b * b;
        }
    }
    [0, 1, 2].map(|k| (num[k] / den[k]).sqrt())
}

fn show(what: &str, e: [f64; 3]) {
    println!(
        "{what:<58} heave {:6.3} %  roll {:6.3} %  pitch {:6.3} %",
        e[0] * 100.0,
        e[1] * 100.0,
        e[2] * 100.0
    );
}

fn config(method: Method) -> FuseConfig {
    FuseConfig {
        method,
        ..FuseConfig::default()
    }
}

#[test]
fn noise_free_fusion_matches_the_true_co_acceleration_within_one_percent() {
    let dir = tempfile::tempdir().unwrap();
    for direction in [180.0, 150.0, 90.0, 30.0] {
        let input = simulate(dir.path(), "in.mcap", &case(direction, 120.0, None, 3));
        for method in [Method::GyroAided, Method::Thesis] {
            for attitude in [AttitudeSource::Pose, AttitudeSource::Gyros] {
                let out = dir.path().join("out.mcap");
                let cfg = FuseConfig {
                    attitude,
                    ..config(method)
                };
                let s = fuse(&input, &out, cfg, false);
                let e = errors(&out, 0.0);
                show(
                    &format!(
                        "β {direction:>3}°, {}, attitude {}, cond {:.1}",
                        method.name(),
                        s.report.attitude,
                        s.report.cond
                    ),
                    e,
                );
                assert!(
                    e.iter().all(|v| *v < 0.01),
                    "{direction} {method:?} {attitude:?}: {e:?}"
                );
                assert!(s.report.imus.iter().all(|q| !q.flagged), "{:?}", s.report.imus);
            }
        }
    }
}

#[test]
fn three_imus_are_enough_for_the_gyro_aided_fit_and_too_few_for_the_thesis() {
    let dir = tempfile::tempdir().unwrap();
    let mut rig = Rig::thesis_table_10();
    rig.imus.truncate(3);
    let input = simulate(dir.path(), "in.mcap", &case(150.0, 120.0, Some(rig), 4));
    let out = dir.path().join("out.mcap");
    let s = fuse(&input, &out, config(Method::GyroAided), false);
    let e = errors(&out, 0.0);
    show(&format!("3 IMUs, gyro-aided, cond {:.1}", s.report.cond), e);
    assert!(e.iter().all(|v| *v < 0.01), "{e:?}");
    let opts = FuseFileOptions {
        config: config(Method::Thesis),
        writer: WriterOptions::stage("fuse").force(true),
        ..Default::default()
    };
    let err = fuse_file(&input, &out, &opts).unwrap_err().to_string();
    assert!(err.contains("at least 4") && err.contains("gyro-aided"), "{err}");
}

#[test]
fn noise_and_bias_cost_each_method_what_theory_says_filtering_wins_back() {
    let dir = tempfile::tempdir().unwrap();
    let mut noise = ImuNoise::thesis();
    noise.accel_bias_m_s2 = [0.02, -0.015, 0.03];
    noise.gyro_bias_rad_s = [0.002, -0.001, 0.0015];
    let rig = Rig::thesis_table_10().with_noise(noise);
    let input = simulate(dir.path(), "in.mcap", &case(150.0, 120.0, Some(rig), 5));
    let out = dir.path().join("out.mcap");
    let mut table = Vec::new();
    for method in [Method::GyroAided, Method::Thesis] {
        // "Before filtering": a cut-off near Nyquist passes the noise; bias still removed.
        let raw = FuseConfig {
            cutoff_hz: Some(45.0),
            ..config(method)
        };
        fuse(&input, &out, raw, false);
        let before = errors(&out, 0.0);
        fuse(&input, &out, config(method), false);
        let after = errors(&out, 0.0);
        let no_bias = FuseConfig {
            bias: BiasRemoval::None,
            ..config(method)
        };
        fuse(&input, &out, no_bias, false);
        let biased = errors(&out, 0.0);
        show(&format!("noisy, {}, 45 Hz low-pass", method.name()), before);
        show(
            &format!("noisy, {}, 10 Hz low-pass (default)", method.name()),
            after,
        );
        show(
            &format!("noisy, {}, 10 Hz low-pass, no bias removal", method.name()),
            biased,
        );
        for k in 0..3 {
            assert!(
                after[k] < before[k],
                "{method:?}: filtering must help: {after:?} vs {before:?}"
            );
        }
        // A constant bias of 0.02 m/s² on ≈ 0.1 m/s² signals costs tens of percent unless removed.
        assert!(biased[0] > 3.0 * after[0], "{method:?}: {biased:?} vs {after:?}");
        table.push(after);
    }
    // Filtered gyro-aided heave within 1 %: σ_a √(2fc/fs) ≈ 4·10⁻⁴ m/s² on ≈ 0.1 m/s².
    assert!(table[0][0] < 0.01, "{:?}", table[0]);
    // The gyro-aided fit uses the gyros for ω and α: better than the thesis' 12 unknowns on
    // roll and pitch, whose W(l) is ill-conditioned for the flat Table 10 rig.
    assert!(
        table[0][1] < table[1][1] && table[0][2] < table[1][2],
        "{table:?}"
    );
}

#[test]
fn the_causal_path_follows_the_truth_after_its_start_up() {
    let dir = tempfile::tempdir().unwrap();
    let input = simulate(dir.path(), "in.mcap", &case(150.0, 120.0, None, 6));
    let out = dir.path().join("out.mcap");
    let cfg = FuseConfig {
        attitude: AttitudeSource::Gyros,
        ..config(Method::GyroAided)
    };
    let s = fuse(&input, &out, cfg, true);
    assert!(s.report.causal);
    // The causal filter lags by its group delay (≈ 0.042 s at 10 Hz, order 4): at the wave
    // frequency ω ≈ 5 rad/s that is a phase error of ≈ 0.2 rad, so compare with the truth
    // delayed by that lag. What is left must be small.
    let lag_ns = (s.report.filter_lag_s * 1e9).round() as i64;
    let truth = read_acc(&out, "/truth/co_acceleration");
    let fused = read_acc(&out, "/co/acceleration");
    let at: std::collections::HashMap<u64, usize> = truth.iter().enumerate().map(|(k, t)| (t.0, k)).collect();
    let step = 10_000_000i64;
    let mut num = 0.0;
    let mut den = 0.0;
    for f in fused.iter().filter(|f| f.0 > 20_000_000_000) {
        let t_lag = (f.0 as i64 - lag_ns) as f64 / step as f64;
        let k0 = t_lag.floor() as i64 * step;
        let w = t_lag - t_lag.floor();
        let (Some(&a), Some(&b)) = (at.get(&(k0 as u64)), at.get(&((k0 + step) as u64))) else {
            continue;
        };
        let truth_z = truth[a].1[2] * (1.0 - w) + truth[b].1[2] * w;
        num += (f.1[2] - truth_z).powi(2);
        den += truth_z * truth_z;
    }
    let e = (num / den).sqrt();
    println!(
        "causal heave, truth delayed by the group delay {:.3} s: {:.2} %",
        s.report.filter_lag_s,
        e * 100.0
    );
    // Group delay is only constant well below the cut-off; at a tenth of it the phase
    // deviates by about a degree: allow 5 %.
    assert!(e < 0.05, "{e}");
}

#[test]
fn a_mis_mounted_imu_is_flagged_by_its_residual() {
    let dir = tempfile::tempdir().unwrap();
    let clean = simulate(dir.path(), "clean.mcap", &case(150.0, 60.0, None, 7));
    let bad = dir.path().join("bad.mcap");
    // imu3's accelerometer y axis has the wrong sign (a left-handed axis left unconverted).
    common::rewrite(&clean, &bad, |topic, t, mut v| {
        if topic == "/imu/imu3" {
            let y = v["linear_acceleration"]["y"].as_f64().unwrap();
            v["linear_acceleration"]["y"] = (-y).into();
        }
        vec![(t, v)]
    });
    let out = dir.path().join("out.mcap");
    let s = fuse(&bad, &out, config(Method::GyroAided), false);
    for q in &s.report.imus {
        println!(
            "{}: residual {:.2e}, others without it {:.2e}, expected {:.1e}, flagged {}",
            q.id,
            q.residual_rms,
            q.others_without_rms.unwrap(),
            q.expected_rms,
            q.flagged
        );
    }
    let flagged: Vec<&str> = s
        .report
        .imus
        .iter()
        .filter(|q| q.flagged)
        .map(|q| q.id.as_str())
        .collect();
    assert_eq!(flagged, ["imu3"]);
    assert!(s
        .report
        .warnings
        .iter()
        .any(|w| w.contains("/imu/imu3") && w.contains("mis-mounted")));
    // The per-sample channel shows it too: imu3's residual is the largest on average.
    let rec = Recording::open(&out).unwrap();
    let diag = rec
        .read_typed::<seastate::messages::FusionDiagnostics>("/co/fusion", (None, None))
        .unwrap();
    let mean = |i: usize| diag.iter().map(|d| d.message.residuals[i].norm).sum::<f64>() / diag.len() as f64;
    let worst = (0..4).max_by(|&a, &b| mean(a).total_cmp(&mean(b))).unwrap();
    assert_eq!(diag[0].message.residuals[worst].imu, "imu3");
    // The clean file flags nothing.
    let s = fuse(&clean, &out, config(Method::GyroAided), false);
    assert!(s.report.imus.iter().all(|q| !q.flagged));
}

/// A copy of `clean` whose /imu/imu2 has a 50-ms gap, a 1-s gap, a repeated sample, a NaN
/// written as JSON null and, with `swap`, two samples swapped in time order.
fn break_imu2(clean: &Path, broken: &Path, swap: bool) {
    let ms = 1_000_000u64;
    let mut held: Option<(u64, serde_json::Value)> = None;
    common::rewrite(clean, broken, |topic, t, mut v| {
        if topic != "/imu/imu2" {
            return vec![(t, v)];
        }
        let k = t / (10 * ms);
        match k {
            // A 50-ms gap: bridged by interpolation and flagged.
            1000..=1004 => vec![],
            // A 1-s gap: the output is split there.
            3000..=3099 => vec![],
            // A repeated sample.
            1500 => vec![(t, v.clone()), (t, v)],
            // Two samples swapped in time order.
            2000 if swap => {
                held = Some((t, v));
                vec![]
            }
            2001 if swap => {
                let mut out = vec![(t, v)];
                out.extend(held.take());
                out
            }
            // A NaN written as JSON null.
            2500 => {
                v["linear_acceleration"]["z"] = serde_json::Value::Null;
                vec![(t, v)]
            }
            _ => vec![(t, v)],
        }
    });
}

#[test]
fn gaps_repeats_disorder_and_nan_are_reported_and_handled() {
    let dir = tempfile::tempdir().unwrap();
    let clean = simulate(dir.path(), "clean.mcap", &case(150.0, 60.0, None, 8));
    let broken = dir.path().join("broken.mcap");
    break_imu2(&clean, &broken, true);
    let ms = 1_000_000u64;
    let out = dir.path().join("out.mcap");
    let s = fuse(&broken, &out, config(Method::GyroAided), false);
    let imu2 = s.report.alignment.imus.iter().find(|i| i.id == "imu2").unwrap();
    println!("{imu2:?}");
    for w in &s.report.warnings {
        println!("warning: {w}");
    }
    assert_eq!(imu2.non_finite, 1);
    assert_eq!(imu2.duplicate_times, 1);
    assert_eq!(imu2.out_of_order, 1);
    assert_eq!(imu2.gaps_split, 1);
    assert!(imu2.gaps_bridged >= 2); // the 50-ms gap and the NaN's sample
    assert_eq!(s.report.alignment.segments.len(), 2);
    assert!(s.report.warnings.iter().any(|w| w.contains("/imu/imu2")));
    // Nothing is produced inside the long gap; the bridged samples are flagged; and the fused
    // result is still right outside the gap.
    let rec = Recording::open(&out).unwrap();
    let diag = rec
        .read_typed::<seastate::messages::FusionDiagnostics>("/co/fusion", (None, None))
        .unwrap();
    let in_gap = diag
        .iter()
        .filter(|d| (30_010 * ms..30_990 * ms).contains(&d.log_time))
        .count();
    assert_eq!(in_gap, 0);
    let filled: Vec<u64> = diag
        .iter()
        .filter(|d| d.message.filled)
        .map(|d| d.log_time / (10 * ms))
        .collect();
    assert!((1000..=1004).all(|k| filled.contains(&k)), "{filled:?}");
    let e = errors(&out, 0.0);
    show("imu2 with gaps, a repeat, disorder and a NaN", e);
    assert!(e.iter().all(|v| *v < 0.02), "{e:?}");
    // Read in passes, as a record too long to hold would be: with a sample out of time order
    // it cannot be aligned as it is read, and is fused in memory all the same; without, it is
    // aligned as read (the repeat, the NaN and the gaps counted as in memory), and its
    // segments, shorter than a block, are each fused whole: the result is the in-memory one to
    // the bit.
    let in_blocks = |input: &Path, name: &str| {
        let opts = FuseFileOptions {
            config: config(Method::GyroAided),
            writer: WriterOptions::stage("fuse").force(true),
            in_memory_samples: Some(0),
            ..Default::default()
        };
        let out = dir.path().join(name);
        (fuse_file(input, &out, &opts).unwrap(), out)
    };
    let (b, _) = in_blocks(&broken, "disorder-blocks.mcap");
    assert_eq!(b.report.passes, 1);
    assert_eq!(b.report, s.report);
    let in_order = dir.path().join("in-order.mcap");
    break_imu2(&clean, &in_order, false);
    let memory = fuse(
        &in_order,
        &dir.path().join("in-order-memory.mcap"),
        config(Method::GyroAided),
        false,
    );
    let (b, out_b) = in_blocks(&in_order, "in-order-blocks.mcap");
    // The clock; the first of the passes for sums, which finds every segment shorter than a
    // block, so that nothing is to be gathered; the output.
    assert_eq!(b.report.passes, 3);
    assert_eq!(b.report.alignment, memory.report.alignment);
    assert_eq!(b.report.imus, memory.report.imus);
    assert_eq!(b.report.warnings, memory.report.warnings);
    assert_eq!(
        read_acc(&out_b, "/co/acceleration"),
        read_acc(&dir.path().join("in-order-memory.mcap"), "/co/acceleration")
    );
}

/// A record too long to hold (here: told so, with `in_memory_samples` 0) is fused in blocks
/// over several passes; the output is the in-memory fusion's within rounding. Ten minutes of
/// four noisy IMUs at 100 Hz make two blocks of the default 32 768 samples and their margins,
/// so a block edge, the carried integrals and the gathered means all take part. Tolerance: the
/// whole-record computation differences running sums over the record (n samples), whose
/// rounding grows as n·ε (the unit test of `fuse::blocks` argues it); the channel stores single
/// precision, so here the two agree to the bit.
#[test]
fn a_long_record_fused_in_blocks_gives_the_in_memory_result() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = case(150.0, 600.0, None, 21);
    c.rig = Some(Rig::thesis_table_10().with_noise(ImuNoise::thesis()));
    let input = simulate(dir.path(), "long.mcap", &c);
    for (attitude, bias) in [
        (AttitudeSource::Gyros, BiasRemoval::Mean),
        (AttitudeSource::Pose, BiasRemoval::Window(30.0)),
    ] {
        let config = FuseConfig {
            attitude,
            bias,
            ..FuseConfig::default()
        };
        let run = |in_memory_samples, name: &str| {
            let opts = FuseFileOptions {
                config: config.clone(),
                writer: WriterOptions::stage("fuse").force(true),
                in_memory_samples,
                ..Default::default()
            };
            let out = dir.path().join(name);
            (fuse_file(&input, &out, &opts).unwrap(), out)
        };
        let (memory, a) = run(None, "memory.mcap");
        let (blocks, b) = run(Some(0), "blocks.mcap");
        // The clock, the sums over whole segments (mean bias with the gyros' attitude: gyro
        // means, attitude trend, y means, velocity trend, mean of ω × v; a moving bias with
        // the pose: the velocity trend only), the output.
        let gathers = if bias == BiasRemoval::Mean { 5 } else { 1 };
        assert_eq!((memory.report.passes, blocks.report.passes), (1, gathers + 2));
        assert_eq!(blocks.samples, memory.samples);
        assert_eq!(blocks.report.alignment, memory.report.alignment);
        assert_eq!(blocks.report.warnings, memory.report.warnings);
        let (x, y) = (read_acc(&a, "/co/acceleration"), read_acc(&b, "/co/acceleration"));
        assert_eq!(x.len(), y.len());
        let rms = (x.iter().map(|s| s.1[2] * s.1[2]).sum::<f64>() / x.len() as f64).sqrt();
        let worst = x
            .iter()
            .zip(&y)
            .map(|(p, q)| {
                assert_eq!(p.0, q.0);
                (0..3)
                    .map(|c| (p.1[c] - q.1[c]).abs().max((p.2[c] - q.2[c]).abs()))
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        println!("{attitude:?}, {bias:?}: worst difference {worst:.2e} (heave RMS {rms:.2e})");
        assert!(worst < 64.0 * x.len() as f64 * f64::EPSILON * rms, "{worst:e}");
        // The rest of the input is copied as it was.
        let (ra, rb) = (Recording::open(&a).unwrap(), Recording::open(&b).unwrap());
        assert_eq!(ra.message_count(), rb.message_count());
        assert_eq!(ra.topics(), rb.topics());
        // What `dataset --fuse` reads: the same samples, in memory or in blocks.
        if bias == BiasRemoval::Mean {
            let rec = Recording::open(&input).unwrap();
            let samples = |in_memory_samples| {
                let opts = FuseFileOptions {
                    config: config.clone(),
                    in_memory_samples,
                    ..Default::default()
                };
                let mut out = Vec::new();
                let report = for_each_fused_sample(&rec, &opts, |f| out.push((f.t_ns, f.a))).unwrap();
                (out, report.passes)
            };
            let ((m, mp), (k, kp)) = (samples(None), samples(Some(0)));
            assert_eq!((mp, kp), (1, gathers + 2));
            assert_eq!(m.len(), k.len());
            let worst = m
                .iter()
                .zip(&k)
                .map(|(p, q)| (p.1 - q.1).norm())
                .fold(0.0, f64::max);
            assert!(worst < 64.0 * m.len() as f64 * f64::EPSILON * rms, "{worst:e}");
        }
    }
}
