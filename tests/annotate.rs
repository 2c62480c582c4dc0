//! `annotate` through ONNX Runtime (loaded dynamically from the PyPI wheel's library) with the
//! closed-form test models of fixtures/models: every estimate must be what the model's formula
//! gives on the window the stage says it used, so windows, resampling, channel order and the
//! runtime's plumbing are all checked; then bad models, bad recordings and a missing runtime.

use crate::common;

use std::path::{Path, PathBuf};

use common::{seastate, stderr};
use seastate::annotate::onnx::OnnxModel;
use seastate::annotate::output::{annotate_file, AnnotateOptions};
use seastate::annotate::{resample, window_starts};
use seastate::fuse::output::{fuse_file, FuseFileOptions};
use seastate::messages::{BodyAcceleration, SeaStateEstimate};
use seastate::recording::Recording;

fn model_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/models")
        .join(name)
}

fn model(name: &str) -> OnnxModel {
    OnnxModel::from_bytes(&std::fs::read(model_path(name)).unwrap(), name, 1).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn simulate(dir: &Path, name: &str, duration: &str) -> PathBuf {
    common::simulate_cli(dir, name, &["--duration", duration, "--record", "imu,pose=50"])
}

fn fused(dir: &Path, duration: &str) -> PathBuf {
    let raw = simulate(dir, &format!("raw-{duration}.mcap"), duration);
    let f = dir.join(format!("fused-{duration}.mcap"));
    fuse_file(&raw, &f, &FuseFileOptions::default()).unwrap();
    f
}

fn estimates(path: &Path, topic: &str) -> Vec<SeaStateEstimate> {
    Recording::open(path)
        .unwrap()
        .read_typed::<SeaStateEstimate>(topic, (None, None))
        .unwrap()
        .into_iter()
        .map(|m| m.message)
        .collect()
}

#[test]
fn estimates_are_the_models_outputs_on_the_stated_windows() {
    let dir = tempfile::tempdir().unwrap();
    let input = fused(dir.path(), "100");
    let out = dir.path().join("out.mcap");
    let mut m = model("closed-form.onnx");
    let opts = AnnotateOptions {
        stride_s: 7.5,
        horizon_s: 30.0,
        batch: 4,
        ..Default::default()
    };
    let summary = annotate_file(&input, &out, &mut m, &opts).unwrap();
    // 100 s at 20 Hz = 2001 samples; 800-sample windows every 150 samples: 9 windows.
    assert_eq!(summary.estimates.len(), window_starts(2001, 800, 150).len());
    assert_eq!(summary.estimates.len(), 9);
    // Recompute from /co/acceleration the way the stage does: the model's channels, resampled.
    let rec = Recording::open(&input).unwrap();
    let acc = rec
        .read_typed::<BodyAcceleration>("/co/acceleration", (None, None))
        .unwrap();
    let t: Vec<i64> = acc.iter().map(|a| a.message.timestamp.nanos() as i64).collect();
    let x = vec![
        acc.iter().map(|a| a.message.linear.z).collect::<Vec<_>>(),
        acc.iter().map(|a| a.message.angular.x).collect(),
        acc.iter().map(|a| a.message.angular.y).collect(),
    ];
    let seg = &resample(&t, &x, 20.0).unwrap()[0];
    let written = estimates(&out, "/sea_state/estimate");
    assert_eq!(written.len(), 9);
    for (w, e) in written.iter().enumerate() {
        let k = w * 150;
        assert_eq!(e.window_start.nanos() as i64, seg.time(k));
        assert_eq!(e.window_end.nanos() as i64, seg.time(k + 799));
        let r: Vec<f64> = (0..3)
            .map(|c| {
                (seg.x[c][k..k + 800]
                    .iter()
                    .map(|v| (*v as f32 as f64).powi(2))
                    .sum::<f64>()
                    / 800.0)
                    .sqrt()
            })
            .collect();
        // f32 inference: relative 1e-5 is ten times the single-precision sum's rounding.
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * b.abs().max(1e-3);
        assert!(
            close(e.hs, 4.0 * r[0]),
            "window {w}: hs {} vs {}",
            e.hs,
            4.0 * r[0]
        );
        assert!(
            close(e.tp, 1.0 + r[1]),
            "window {w}: tp {} vs {}",
            e.tp,
            1.0 + r[1]
        );
        let logits: Vec<f64> = (0..12)
            .map(|j| {
                (0..3)
                    .map(|c| {
                        r[c] * (c as f64 + 1.0) * (j as f64 * std::f64::consts::PI / 6.0 + c as f64).cos()
                    })
                    .sum()
            })
            .collect();
        let z: f64 = logits.iter().map(|l| l.exp()).sum();
        for (j, l) in logits.iter().enumerate() {
            assert!(
                (e.sector_probabilities[j] - l.exp() / z).abs() < 1e-5,
                "window {w}, sector {j}"
            );
        }
        let best = (0..12).max_by(|&a, &b| logits[a].total_cmp(&logits[b])).unwrap();
        assert_eq!(e.sector as usize, best + 1);
        let dir = (r[0] - r[1])
            .tanh()
            .atan2(r[2].tanh())
            .to_degrees()
            .rem_euclid(360.0);
        assert!(
            (e.direction_deg.unwrap() - dir).abs() < 1e-3,
            "{} vs {dir}",
            e.direction_deg.unwrap()
        );
        assert_eq!(e.model.name, "closed-form.onnx");
        assert_eq!(e.model.sha256.len(), 64);
    }
    // Smoothed over 30 s: the mean of the windows ending within (end − 30 s, end].
    let smoothed = estimates(&out, "/sea_state/estimate_smoothed");
    let hs: Vec<f64> = written.iter().map(|e| e.hs).collect();
    assert!((smoothed[5].hs - (hs[2] + hs[3] + hs[4] + hs[5]) / 4.0).abs() < 1e-12);
    assert_eq!(smoothed[5].horizon_s, Some(30.0));
    // Everything else passes through.
    let rin = Recording::open(&input).unwrap();
    let rout = Recording::open(&out).unwrap();
    assert_eq!(rout.message_count(), rin.message_count() + 18);
    assert!(rout.attachment_json("model.json").unwrap().is_some());
}

#[test]
fn bad_models_are_refused_with_the_reason() {
    for (name, says) in [
        ("closed-form-no-metadata.onnx", "seastate.window_s"),
        ("closed-form-mismatch.onnx", "shape"),
    ] {
        let bytes = std::fs::read(model_path(name)).unwrap();
        let e = OnnxModel::from_bytes(&bytes, name, 1)
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains(name) && e.contains(says), "{e}");
    }
    let e = OnnxModel::from_bytes(b"not a model", "junk.onnx", 1)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("junk.onnx") && e.contains("cannot load"), "{e}");
    // A 2-channel model is fine on its own terms.
    assert_eq!(model("closed-form-2ch.onnx").card.channels.len(), 2);
}

#[test]
fn bad_recordings_get_one_clear_line_and_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let m = model_path("closed-form.onnx");
    // Shorter than one window.
    let short = fused(dir.path(), "20");
    let out = dir.path().join("out.mcap");
    let o = seastate(&["annotate", s(&short), "-o", s(&out), "--model", s(&m)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("shorter than the model's 40 s window"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    // No /co/acceleration: says to fuse; with --fuse it works.
    let raw = simulate(dir.path(), "raw2.mcap", "45");
    let o = seastate(&["annotate", s(&raw), "-o", s(&out), "--model", s(&m)]);
    assert!(
        stderr(&o).contains("run `seastate fuse` first") && !out.exists(),
        "{}",
        stderr(&o)
    );
    let o = seastate(&["annotate", s(&raw), "-o", s(&out), "--model", s(&m), "--fuse"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("estimate Hs") && stdout.contains("truth Hs 0.0500 m"),
        "{stdout}"
    );
    let r = Recording::open(&out).unwrap();
    assert!(r.has_topic("/co/acceleration") && r.has_topic("/sea_state/estimate"));
    // A model whose metadata does not fit: one line, nothing written.
    let o = seastate(&[
        "annotate",
        s(&raw),
        "-o",
        s(&dir.path().join("x.mcap")),
        "--model",
        s(&model_path("closed-form-no-metadata.onnx")),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("seastate.window_s"), "{}", stderr(&o));
    assert!(!dir.path().join("x.mcap").exists());
    // A batch goes on past a bad file.
    let folder = dir.path().join("batch");
    let notes = dir.path().join("notes.mcap");
    std::fs::write(&notes, "no").unwrap();
    let good = fused(dir.path(), "45");
    let o = seastate(&[
        "annotate",
        s(&good),
        s(&notes),
        "-o",
        s(&folder),
        "--model",
        s(&m),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("notes.mcap") && stderr(&o).contains("1 of 2 files failed"),
        "{}",
        stderr(&o)
    );
    assert!(folder.join("fused-45.mcap").exists() && !folder.join("notes.mcap").exists());
}

#[test]
fn a_missing_or_wrong_runtime_library_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let input = fused(dir.path(), "45");
    let out = dir.path().join("out.mcap");
    let m = model_path("closed-form.onnx");
    let run = |lib: &str| {
        std::process::Command::new(common::seastate_bin())
            .args(["annotate", s(&input), "-o", s(&out), "--model", s(&m)])
            .env("ORT_DYLIB_PATH", lib)
            .output()
            .unwrap()
    };
    let o = run("/nonexistent/libonnxruntime.so");
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("/nonexistent/libonnxruntime.so")
            && e.contains("ORT_DYLIB_PATH")
            && e.lines().count() == 1,
        "{e}"
    );
    // A shared library that is not ONNX Runtime (this system's C library).
    let libc = [
        "/lib/x86_64-linux-gnu/libc.so.6",
        "/usr/lib/x86_64-linux-gnu/libc.so.6",
        "/lib64/libc.so.6",
    ]
    .into_iter()
    .find(|p| Path::new(p).exists());
    if let Some(libc) = libc {
        let o = run(libc);
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr(&o).contains("OrtGetApiBase"), "{}", stderr(&o));
    }
    assert!(!out.exists());
}

#[test]
fn a_null_in_the_input_is_reported_not_guessed() {
    let dir = tempfile::tempdir().unwrap();
    let input = fused(dir.path(), "45");
    // Rewrite one /co/acceleration sample's heave as JSON null (how a writer stores NaN).
    let broken = dir.path().join("broken.mcap");
    let mut k = 0;
    common::rewrite(&input, &broken, |topic, t, mut v| {
        if topic == "/co/acceleration" {
            k += 1;
            if k == 500 {
                v["linear"]["z"] = serde_json::Value::Null;
            }
        }
        vec![(t, v)]
    });
    let out = dir.path().join("out.mcap");
    let o = seastate(&[
        "annotate",
        s(&broken),
        "-o",
        s(&out),
        "--model",
        s(&model_path("closed-form.onnx")),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("broken.mcap") && e.contains("/co/acceleration") && e.contains("499"),
        "{e}"
    );
    assert!(!out.exists());
}

#[test]
fn a_long_record_annotated_with_fuse_in_blocks_gives_what_it_gives_in_memory() {
    // A record too long to hold (here: told so) is fused in blocks over several passes and
    // its windows streamed: the estimates and the fused channels are those of the in-memory
    // path (the channels store single precision; the model's input is single precision).
    let dir = tempfile::tempdir().unwrap();
    let raw = simulate(dir.path(), "raw-600.mcap", "600");
    let mut m = model("closed-form.onnx");
    let run = |limit, name: &str, m: &mut seastate::annotate::onnx::OnnxModel| {
        let out = dir.path().join(name);
        let opts = AnnotateOptions {
            stride_s: 20.0,
            fuse: true,
            fuse_in_memory_samples: limit,
            ..Default::default()
        };
        let s = annotate_file(&raw, &out, m, &opts).unwrap();
        (s, out)
    };
    let (memory, a) = run(None, "memory.mcap", &mut m);
    let (blocks, b) = run(Some(0), "blocks.mcap", &mut m);
    assert!(memory.estimates.len() >= 25, "{}", memory.estimates.len());
    assert_eq!(memory.warnings, blocks.warnings);
    for topic in [
        "/sea_state/estimate",
        "/sea_state/estimate_smoothed",
        "/co/acceleration",
    ] {
        let count = |p: &Path| {
            let r = Recording::open(p).unwrap();
            r.channels()
                .filter(|c| c.topic == topic)
                .map(|c| r.channel_message_count(c.id))
                .sum::<u64>()
        };
        assert_eq!(count(&a), count(&b), "{topic}");
    }
    for topic in ["/sea_state/estimate", "/sea_state/estimate_smoothed"] {
        let (x, y) = (estimates(&a, topic), estimates(&b, topic));
        for (p, q) in x.iter().zip(&y) {
            assert_eq!(p.window_start, q.window_start);
            assert!(
                (p.hs - q.hs).abs() <= 1e-6 * p.hs && (p.tp - q.tp).abs() <= 1e-6 * p.tp,
                "{p:?} {q:?}"
            );
        }
    }
    let report = |p: &Path| {
        Recording::open(p)
            .unwrap()
            .attachment_json("fusion.json")
            .unwrap()
            .unwrap()
    };
    assert_eq!(report(&a)["passes"], 1);
    assert!(report(&b)["passes"].as_u64().unwrap() > 2);
}

#[test]
fn annotating_with_fuse_is_fusing_then_annotating() {
    // One rule for fusion: `annotate --fuse` fuses in memory as `fuse` does offline, so its
    // output holds the same fused channels and the same estimates as `fuse` then `annotate`.
    let dir = tempfile::tempdir().unwrap();
    let raw = simulate(dir.path(), "raw-60.mcap", "60");
    let fused = dir.path().join("fused.mcap");
    fuse_file(&raw, &fused, &FuseFileOptions::default()).unwrap();
    let opts = AnnotateOptions {
        stride_s: 5.0,
        ..Default::default()
    };
    let (two_steps, one_step) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let mut m = model("closed-form.onnx");
    annotate_file(&fused, &two_steps, &mut m, &opts).unwrap();
    let s = annotate_file(&raw, &one_step, &mut m, &AnnotateOptions { fuse: true, ..opts }).unwrap();
    assert!(s.estimates.len() >= 5);
    // The fused file holds each channel as f32 text, fusion in memory keeps f64: the model's
    // f32 input can differ by one rounding step (6e-8 relative) in a few samples, which moves
    // its outputs by a few f32 steps at most. The windows and everything else agree exactly.
    for topic in ["/sea_state/estimate", "/sea_state/estimate_smoothed"] {
        let (x, y) = (estimates(&two_steps, topic), estimates(&one_step, topic));
        assert_eq!(x.len(), y.len(), "{topic}");
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(b.abs()).max(1e-3);
        for (p, q) in x.iter().zip(&y) {
            assert_eq!(
                (p.window_start, p.window_end, p.sector),
                (q.window_start, q.window_end, q.sector)
            );
            assert!(near(p.hs, q.hs) && near(p.tp, q.tp), "{topic}: {p:?} {q:?}");
            for (a, b) in p.sector_probabilities.iter().zip(&q.sector_probabilities) {
                assert!(near(*a, *b), "{topic}: {p:?} {q:?}");
            }
            assert_eq!((&p.flags, &p.model), (&q.flags, &q.model));
        }
    }
    let co = |p: &Path| {
        Recording::open(p)
            .unwrap()
            .read_typed::<BodyAcceleration>("/co/acceleration", (None, None))
            .unwrap()
            .into_iter()
            .map(|m| (m.log_time, m.message))
            .collect::<Vec<_>>()
    };
    assert_eq!(co(&two_steps), co(&one_step));
    let r = Recording::open(&one_step).unwrap();
    assert!(r.has_topic("/co/fusion"));
    assert!(r.attachment_json("fusion.json").unwrap().is_some());
    let stages: Vec<String> = r
        .metadata()
        .iter()
        .filter(|(name, _)| name.as_str() == "seastate")
        .filter_map(|(_, m)| m.get("stage").cloned())
        .collect();
    assert!(
        stages.ends_with(&["fuse".to_string(), "annotate".to_string()]),
        "{stages:?}"
    );
}
