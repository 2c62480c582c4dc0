//! The domain flag of the built-in models, end to end: simulate, fuse, annotate, read the
//! estimates back. A sea like the training seas stays in the domain; calm water, a regular
//! wave, a sea twice the largest training Hs and a recording with a dead IMU are flagged, each
//! for its reason; the regular-wave model takes the regular wave.

use crate::common;

use std::path::{Path, PathBuf};

use common::{seastate, stderr};
use seastate::messages::SeaStateEstimate;
use seastate::recording::Recording;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// 200 s of CSAD in DP at 150°, the thesis' noise, IMUs at 20 Hz, with the sea `sea`.
fn simulate(dir: &Path, name: &str, sea: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut args = vec![
        "simulate",
        "--duration",
        "200",
        "--direction",
        "150",
        "--noise",
        "thesis",
        "--imu-rate",
        "20",
        "--seed",
        "5",
        "--record",
        "imu,pose=20,truth=1",
        "-o",
        s(&out),
    ];
    args.extend_from_slice(sea);
    let o = seastate(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

/// `annotate --fuse` with `model`; the per-window estimates and the summary line.
fn annotate(dir: &Path, input: &Path, model: &str) -> (Vec<SeaStateEstimate>, String) {
    let out = dir.join(format!(
        "{}-{model}.annotated.mcap",
        input.file_stem().unwrap().to_string_lossy()
    ));
    let o = seastate(&[
        "annotate",
        "--fuse",
        "--model",
        model,
        "--stride",
        "20",
        s(input),
        "-o",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = Recording::open(&out)
        .unwrap()
        .read_typed::<SeaStateEstimate>("/sea_state/estimate", (None, None))
        .unwrap()
        .into_iter()
        .map(|m| m.message)
        .collect();
    (e, String::from_utf8_lossy(&o.stdout).into_owned())
}

fn share_with(e: &[SeaStateEstimate], flag: &str) -> f64 {
    e.iter().filter(|x| x.flags.iter().any(|f| f == flag)).count() as f64 / e.len() as f64
}

#[test]
fn a_training_like_sea_is_in_the_domain_with_an_interval_around_its_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let rec = simulate(
        dir.path(),
        "sea.mcap",
        &["--hs", "0.05", "--tp", "1.1", "--spectrum", "jonswap"],
    );
    let (e, line) = annotate(dir.path(), &rec, "default");
    assert!(e.len() >= 8);
    // The domain's limits are the training windows' 0.1/99.9 % quantiles: an ordinary sea
    // may lose a window to chance, not more.
    let inside = e.iter().filter(|x| x.in_domain == Some(true)).count();
    assert!(inside + 1 >= e.len(), "{inside} of {}: {line}", e.len());
    for x in &e {
        let [lo, hi] = x.hs_interval_90.unwrap();
        assert!(lo < x.hs && x.hs < hi && x.hs_log_std.unwrap() > 0.0);
        assert!((hi / x.hs).ln() > 0.01, "a 40-s window cannot know Hs to 1 %");
    }
    assert!(line.contains("90 %:"), "{line}");
}

#[test]
fn calm_water_is_flagged_as_calm() {
    let dir = tempfile::tempdir().unwrap();
    // The same case as a sea's, in calm water: its case.json with the sea replaced.
    let sea = simulate(dir.path(), "sea.mcap", &["--hs", "0.05", "--tp", "1.1"]);
    let mut case = Recording::open(&sea)
        .unwrap()
        .attachment_json("case.json")
        .unwrap()
        .unwrap();
    case["config"]["sea"] = serde_json::json!({"kind": "calm"});
    let file = dir.path().join("calm.json");
    std::fs::write(&file, case["config"].to_string()).unwrap();
    let rec = dir.path().join("calm.mcap");
    let o = seastate(&["simulate", "--case", s(&file), "-o", s(&rec)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (e, line) = annotate(dir.path(), &rec, "default");
    // The built-in model was trained down to Hs 0.0063 m at sea state 1's periods, where yaw
    // moves no more than the IMUs' noise: calm water is below the training energy in every
    // channel but that one, which is what calm-water asks.
    assert!(share_with(&e, "calm-water") == 1.0, "{line}");
    assert!(e.iter().all(|x| x.in_domain == Some(false)), "{line}");
    assert!(line.contains("outside the model's domain"), "{line}");
}

#[test]
fn a_regular_wave_is_flagged_and_the_regular_model_takes_it() {
    let dir = tempfile::tempdir().unwrap();
    let rec = simulate(
        dir.path(),
        "regular.mcap",
        &["--height", "0.04", "--period", "1.2"],
    );
    let (e, line) = annotate(dir.path(), &rec, "default");
    assert!(share_with(&e, "looks-regular") >= 0.9, "{line}");
    assert!(line.contains("--model regular"), "{line}");
    let (r, line) = annotate(dir.path(), &rec, "regular");
    let inside = r.iter().filter(|x| x.in_domain == Some(true)).count();
    assert!(inside + 1 >= r.len(), "{line}");
    // The regular model is 9–10 % off in H per case (docs/results.md: the vessel's uncertainty
    // leaves 8.5 % to any estimator of one frequency) and says so: the truth lies within three
    // of its standard deviations (99.7 % of a calibrated Gaussian). T is within 2 % (its
    // 90th percentile is 1.4 %).
    for x in &r {
        let z = (0.04f64 / x.hs).ln().abs() / x.hs_log_std.unwrap();
        assert!(z < 3.0, "H {} ± {} against 0.04", x.hs, x.hs_log_std.unwrap());
        assert!((x.tp / 1.2 - 1.0).abs() < 0.02, "T {}", x.tp);
    }
}

#[test]
fn a_sea_twice_the_largest_training_height_is_flagged() {
    let dir = tempfile::tempdir().unwrap();
    // Training Hs reaches 0.15 m (at sea state 4's periods, twice the top of its Table 3 box):
    // 0.30 m at 1.44 s, a sea the DP cannot hold either (the vessel drifts tens of metres).
    let rec = simulate(
        dir.path(),
        "high.mcap",
        &["--hs", "0.30", "--tp", "1.44", "--spectrum", "jonswap"],
    );
    let (e, line) = annotate(dir.path(), &rec, "default");
    // Beyond its training the network's estimate is an extrapolation, right or wrong by
    // chance: the flag is what tells. A 40-s window of a sea at the edge may fall inside by
    // chance: most, not all, windows.
    let flagged = e.iter().filter(|x| x.in_domain == Some(false)).count();
    assert!(flagged as f64 >= 0.75 * e.len() as f64, "{line}");
    assert!(share_with(&e, "energy-above-training") >= 0.75, "{line}");
}

#[test]
fn a_dead_imu_is_a_sensor_fault_on_every_window() {
    let dir = tempfile::tempdir().unwrap();
    let rec = simulate(
        dir.path(),
        "sea.mcap",
        &["--hs", "0.05", "--tp", "1.1", "--spectrum", "jonswap"],
    );
    let dead = dir.path().join("dead.mcap");
    // imu2 stops: every sample reads zero (no gravity, no rotation), its clock still running.
    common::rewrite(&rec, &dead, |topic, t, mut v| {
        if topic == "/imu/imu2" {
            for key in ["linear_acceleration", "angular_velocity"] {
                for axis in ["x", "y", "z"] {
                    v[key][axis] = 0.0.into();
                }
            }
        }
        vec![(t, v)]
    });
    let (e, line) = annotate(dir.path(), &dead, "default");
    assert!(share_with(&e, "sensor-fault") == 1.0, "{line}");
}
