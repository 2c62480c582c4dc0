//! The built-in model: it runs in ONNX Runtime through the binary with the outputs PyTorch gave
//! for it (the parity file the training recipe wrote, tolerance 1e-4), its card is what the
//! recipe wrote, `annotate` uses it when no model is named, and its estimates on fresh simulated
//! seas are physically ordered and near the truth. Then `seastate demo`, the README's main job.

use crate::common;

use std::path::{Path, PathBuf};

use common::{seastate, stderr};
use seastate::annotate::model::{check_parity, ParityFile, BUILT_IN, DEFAULT_MODEL};
use seastate::annotate::onnx::{sha256_hex, OnnxModel};
use seastate::fuse::output::{fuse_file, FuseFileOptions};
use seastate::messages::SeaStateEstimate;
use seastate::recording::Recording;

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn parity_path() -> PathBuf {
    repo("models/default.onnx.parity.json")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn the_built_in_models_give_the_frameworks_outputs_within_1e_4() {
    for (name, bytes, display) in BUILT_IN {
        let path = repo(&format!("models/{name}.onnx.parity.json"));
        let text = std::fs::read_to_string(&path).unwrap();
        let parity = ParityFile::parse(&text).unwrap();
        assert_eq!(
            parity.model_sha256,
            sha256_hex(bytes),
            "{name}: parity file of another model"
        );
        assert_eq!(parity.tolerance, 1e-4);
        let mut model = OnnxModel::from_bytes(bytes, display, 1).unwrap();
        // Both built-in models state their uncertainty and their domain.
        assert!(
            model.card.uncertainty.is_some() && model.card.domain.is_some(),
            "{name}"
        );
        let report = check_parity(&mut model, &parity).unwrap();
        assert_eq!(report.windows, 16);
        let keys: Vec<&str> = report.max_abs_diff.iter().map(|(k, _)| *k).collect();
        assert_eq!(
            keys,
            [
                "hs",
                "tp",
                "sector_probabilities",
                "direction_sincos",
                "hs_log_std",
                "tp_log_std",
                "domain_features"
            ],
            "{name}"
        );
        assert!(report.worst() <= 1e-4, "{name}: {report:?}");

        // And through the binary, the model chosen by its name.
        let o = seastate(&["model", "check", name, "--parity", s(&path)]);
        assert!(o.status.success(), "{}", stderr(&o));
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains("parity passed on 16 windows"), "{out}");
    }
    assert_eq!(BUILT_IN[1].0, "regular");
    let o = seastate(&["model", "show", "regular"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("seas       regular"), "{out}");
    assert!(
        out.contains("networks   2 (an ensemble: their mean and spread), separate trunks"),
        "{out}"
    );
    let o = seastate(&["model", "show"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("networks   6 (an ensemble"), "{out}");
}

#[test]
fn a_parity_check_fails_when_the_outputs_differ_or_the_file_is_for_another_model() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(parity_path()).unwrap()).unwrap();
    // 1e-3 m on one Hs: ten times the tolerance.
    let v = doc["outputs"]["hs"]["values"][3].as_f64().unwrap();
    doc["outputs"]["hs"]["values"][3] = serde_json::json!(v + 1e-3);
    let off = dir.path().join("off.parity.json");
    std::fs::write(&off, doc.to_string()).unwrap();
    let o = seastate(&["model", "check", "--parity", s(&off)]);
    assert_eq!(o.status.code(), Some(1));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("FAILED") && out.contains("hs"), "{out}");

    doc["model_sha256"] = serde_json::json!("0".repeat(64));
    std::fs::write(&off, doc.to_string()).unwrap();
    let o = seastate(&["model", "check", "--parity", s(&off)]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("off.parity.json") && e.contains("sha256"), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");

    let o = seastate(&["model", "check"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--parity"), "{}", stderr(&o));
}

#[test]
fn the_built_in_models_card_is_the_recipes_metadata() {
    let o = seastate(&["model", "show", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let card: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(card["window_s"], 40.0);
    assert_eq!(card["sample_rate_hz"], 20.0);
    assert_eq!(card["window_samples"], 800);
    // What `dataset build` cuts by default (the six CO accelerations, tests/dataset.rs), so
    // that a table built or curated at the defaults fine-tunes it.
    let default = seastate::dataset::Channel::names(seastate::dataset::Channel::DEFAULT);
    assert_eq!(card["channels"], serde_json::json!(default));
    assert_eq!(card["sha256"], sha256_hex(DEFAULT_MODEL));
    assert_eq!(card["vessel"], "CSAD");
    assert!(card["vessel_sha256"].as_str().is_some_and(|h| h.len() == 64));
    // The dataset it was trained on is the robust campaign's table (docs/model-card.md).
    assert!(card["dataset_sha256"].as_str().is_some_and(|h| h.len() == 64));
    assert_eq!(card["kind"], "irregular");
    let m = &card["test_metrics"];
    for k in [
        "hs_mean_abs_pct",
        "tp_mean_abs_pct",
        "sector_accuracy",
        "hs_coverage_90",
        "sector_ece",
    ] {
        assert!(m[k].is_number(), "test metric {k} missing: {m}");
    }
}

/// Fresh seas the model has not seen (another seed than the campaign's), 160 s each, fused
/// from noisy, biased IMUs: the smoothed estimate is averaged over 13 windows.
#[test]
fn annotate_without_a_model_uses_the_built_in_one_and_its_estimates_follow_the_sea() {
    let dir = tempfile::tempdir().unwrap();
    // (Hs, Tp, direction): a low and a high sea from Table 3's outer ranges.
    let seas = [(0.02, 0.9, 180.0), (0.075, 1.35, 90.0)];
    let card = seastate(&["model", "show", "--json"]);
    let card: serde_json::Value = serde_json::from_slice(&card.stdout).unwrap();
    let mut est = Vec::new();
    for (k, (hs, tp, direction)) in seas.iter().enumerate() {
        let raw = dir.path().join(format!("raw{k}.mcap"));
        let (hs, tp, dir_deg, seed) = (
            hs.to_string(),
            tp.to_string(),
            direction.to_string(),
            (100 + k).to_string(),
        );
        let o = seastate(&[
            "simulate",
            "--hs",
            &hs,
            "--tp",
            &tp,
            "--direction",
            &dir_deg,
            "--spectrum",
            "jonswap",
            "--duration",
            "160",
            "--seed",
            &seed,
            "--imu-rate",
            "20",
            "--noise",
            "thesis",
            "--record",
            "imu",
            "-o",
            s(&raw),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let fused = dir.path().join(format!("fused{k}.mcap"));
        fuse_file(&raw, &fused, &FuseFileOptions::default()).unwrap();
        let out = dir.path().join(format!("out{k}.mcap"));
        let o = seastate(&["annotate", s(&fused), "-o", s(&out)]);
        assert!(o.status.success(), "{}", stderr(&o));
        // The built-in model was trained for the built-in vessel, which the fused recording
        // names: no warning of another one.
        let named = seastate::simulate::output::recorded_vessel(&Recording::open(&fused).unwrap())
            .unwrap()
            .and_then(|v| v.sha256);
        assert_eq!(named.as_deref(), card["vessel_sha256"].as_str());
        assert!(!stderr(&o).contains("simulated with vessel"), "{}", stderr(&o));
        // Default stride 10 s; the default 20-minute horizon spans the whole record, so the last
        // smoothed estimate is the mean of all 13 windows.
        let rec = Recording::open(&out).unwrap();
        let read = |topic| rec.read_typed::<SeaStateEstimate>(topic, (None, None)).unwrap();
        assert_eq!(read("/sea_state/estimate").len(), 13);
        est.push(read("/sea_state/estimate_smoothed").pop().unwrap().message);
    }
    // The model's own test error is a few per cent per window (docs/model-card.md); averaged
    // over 13 windows of one realisation, 25 % on Hs and 15 % on Tp leave room for the sample
    // variability of a 160-s record's Hs (about 10 % at these periods) and still fail a
    // model that ignores its input (the two seas differ by a factor 3.75 in Hs).
    for ((hs, tp, _), e) in seas.iter().zip(&est) {
        assert!((e.hs - hs).abs() / hs < 0.25, "Hs {} against {hs}", e.hs);
        assert!((e.tp - tp).abs() / tp < 0.15, "Tp {} against {tp}", e.tp);
    }
    assert!(est[1].hs > 2.0 * est[0].hs);
    // Head sea is sector 7 (180°), beam sea sector 4 (90°): one sector either way.
    let near = |got: u8, want: i32| {
        (i32::from(got) - want)
            .rem_euclid(12)
            .min((want - i32::from(got)).rem_euclid(12))
            <= 1
    };
    assert!(near(est[0].sector, 7), "sector {}", est[0].sector);
    assert!(near(est[1].sector, 4), "sector {}", est[1].sector);
}

#[test]
fn the_demo_runs_the_pipeline_and_leaves_the_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = seastate(&["demo", "-o", s(&out), "--duration", "60"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for case in ["head-moderate", "bow-rough", "beam-very-rough", "quartering-high"] {
        assert!(text.contains(case), "{text}");
        for stage in ["sim", "fused", "annotated"] {
            assert!(out.join(stage).join(format!("demo-{case}.mcap")).is_file());
        }
    }
    // A second run does not overwrite without --force.
    let o = seastate(&["demo", "-o", s(&out), "--duration", "60"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    let o = seastate(&["demo", "-o", s(&out), "--duration", "60", "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));

    // The retraining loop: curate reads what annotate writes. With no tolerance to speak of every labelled
    // window is a pick (all in the test split here); each is a whole dataset window (800
    // samples at 20 Hz), so the model can be scored on them.
    let curated = dir.path().join("curated.parquet");
    let o = seastate(&[
        "dataset",
        "curate",
        s(&out.join("annotated")),
        "--hs-error",
        "1e-9",
        "--tp-error",
        "1e-9",
        "--split",
        "0,0,1",
        "-o",
        s(&curated),
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("window length differs"), "{err}");
    let report = dir.path().join("report");
    let o = seastate(&[
        "evaluate",
        "--dataset",
        s(&curated),
        "--model",
        "default",
        "-o",
        s(&report),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// The value at a Foxglove message path (`.a.b[2].c`) of a message's JSON, if there is one.
fn at_path<'a>(mut v: &'a serde_json::Value, path: &str) -> Option<&'a serde_json::Value> {
    for part in path.split('.').filter(|p| !p.is_empty()) {
        let (name, index) = match part.split_once('[') {
            Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().ok()?)),
            None => (part, None),
        };
        v = v.get(name)?;
        if let Some(i) = index {
            v = v.get(i)?;
        }
    }
    Some(v)
}

#[test]
fn the_shipped_foxglove_layouts_plot_what_the_demo_records() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = seastate(&["demo", "-o", s(&out), "--duration", "45"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let annotated = out.join("annotated/demo-head-moderate.mcap");
    let rec = seastate::recording::Recording::open(&annotated).unwrap();
    let first = |topic: &str| -> Option<serde_json::Value> {
        let m = rec
            .messages(&seastate::recording::Selection::topics([topic]))
            .ok()?
            .next()?
            .ok()?;
        serde_json::from_slice(&m.data).ok()
    };
    let layouts = Path::new(env!("CARGO_MANIFEST_DIR")).join("foxglove/layouts");
    for name in ["sea-state.json", "lab-run.json"] {
        let layout: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(layouts.join(name)).unwrap()).unwrap();
        let panels = layout["configById"].as_object().unwrap();
        for (id, config) in panels {
            for p in config["paths"].as_array().into_iter().flatten() {
                let path = p["value"].as_str().unwrap();
                let (topic, field) = path.split_at(path.find('.').unwrap());
                let message = first(topic).unwrap_or_else(|| panic!("{name} {id}: no {topic} in the demo"));
                let v = at_path(&message, field);
                assert!(
                    v.is_some_and(|v| v.is_number()),
                    "{name} {id}: {path} is not a number"
                );
            }
            if let Some(t) = config["followTf"].as_str() {
                let tf: Vec<_> = rec
                    .read_typed::<seastate::messages::FrameTransform>("/tf", (None, None))
                    .unwrap();
                assert!(
                    tf.iter().any(|f| f.message.child_frame_id == t),
                    "{name}: no frame {t}"
                );
            }
        }
        // Every panel the layout tree names is configured.
        let tree = layout["layout"].to_string();
        for id in panels.keys() {
            assert!(tree.contains(&format!("\"{id}\"")), "{name}: {id} is not placed");
        }
    }
}
