//! `evaluate` on annotated recordings: the report's figures are those of the estimate and label
//! messages recomputed by hand, and the floor from the true wave elevation behaves as the
//! theory of a finite record says.

use crate::common;

use std::path::Path;

use common::{seastate, stderr};
use seastate::messages::{SeaState, SeaStateEstimate};
use seastate::recording::Recording;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn the_report_recomputes_from_the_messages() {
    let dir = tempfile::tempdir().unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models/closed-form.onnx");
    let mut annotated = Vec::new();
    for (k, (hs, tp, dir_deg)) in [("0.04", "1.0", "150"), ("0.07", "1.3", "30")].iter().enumerate() {
        let raw = dir.path().join(format!("raw{k}.mcap"));
        let o = seastate(&[
            "simulate",
            "--hs",
            hs,
            "--tp",
            tp,
            "--direction",
            dir_deg,
            "--duration",
            "90",
            "--record",
            "imu,wave_elevation=20",
            "-o",
            s(&raw),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let out = dir.path().join(format!("ann{k}.mcap"));
        let o = seastate(&["annotate", s(&raw), "-o", s(&out), "--model", s(&model), "--fuse"]);
        assert!(o.status.success(), "{}", stderr(&o));
        annotated.push(out);
    }
    let report_dir = dir.path().join("report");
    let mut args = vec!["evaluate", "-o", s(&report_dir)];
    args.extend(annotated.iter().map(|p| s(p)));
    let o = seastate(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(report_dir.join("report.json")).unwrap()).unwrap();
    // By hand: |100 (Hs − Hs_true)/Hs_true| over every window of both files.
    let mut abs = Vec::new();
    let mut right = 0;
    for p in &annotated {
        let rec = Recording::open(p).unwrap();
        let label = rec
            .read_typed::<SeaState>("/sea_state/truth", (None, None))
            .unwrap()[0]
            .message
            .clone();
        for e in rec
            .read_typed::<SeaStateEstimate>("/sea_state/estimate", (None, None))
            .unwrap()
        {
            abs.push((100.0 * (e.message.hs - label.hs) / label.hs).abs());
            right += usize::from(e.message.sector == label.sector);
        }
    }
    let mean = abs.iter().sum::<f64>() / abs.len() as f64;
    let hs = &report["report"]["overall"]["hs"];
    assert_eq!(hs["n"].as_u64().unwrap() as usize, abs.len());
    assert!((hs["mean_abs_pct"].as_f64().unwrap() - mean).abs() < 1e-9 * mean);
    let acc = report["report"]["overall"]["sector"]["accuracy"]
        .as_f64()
        .unwrap();
    assert!((acc - right as f64 / abs.len() as f64).abs() < 1e-12);
    // Two sea states of Table 3 (by Hs: 0.04 m and 0.07 m fall in different ones).
    let groups: Vec<&String> = report["report"]["by_sea_state"]
        .as_object()
        .unwrap()
        .keys()
        .collect();
    assert_eq!(groups.len(), 2, "{groups:?}");
    // The floor exists (the recordings carry the elevation) and is far better than this
    // deliberately meaningless model: 4·std of 40 s of a 200-component sea scatters by a few
    // percent (design notes: about 5–6 % mean error).
    let floor = report["floor"]["overall"]["hs"]["mean_abs_pct"].as_f64().unwrap();
    assert!(floor < 15.0 && floor < mean, "{floor} vs {mean}");
    // The pictures a person looks at, as PNG.
    for name in [
        "hs.png",
        "tp.png",
        "confusion.png",
        "hs-error-vs-tp.png",
        "hs-error-vs-direction.png",
        "reliability.png",
    ] {
        let bytes = std::fs::read(report_dir.join(name)).unwrap();
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 1000,
            "{name}"
        );
    }
    // The sectors' calibration is reported (the closed-form model states no σ: no coverage).
    assert!(report["report"]["overall"]["sector_calibration"]["ece"].is_number());
    assert!(report["report"]["overall"]["calibration"].is_null());
    // Not overwritten without --force.
    let o = seastate(&args);
    assert!(!o.status.success() && stderr(&o).contains("--force"));

    // Smoothed estimates whose windows span at least 60 s: of the six per 90-s file (windows
    // every 10 s, the smoothed ones reaching back to 0 s, spans 39.95 … 89.95 s), three.
    let smooth_dir = dir.path().join("smoothed");
    let mut args = vec!["evaluate", "--smoothed", "--min-span", "60", "-o", s(&smooth_dir)];
    args.extend(annotated.iter().map(|p| s(p)));
    let o = seastate(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(smooth_dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["report"]["overall"]["hs"]["n"], 6, "{}", r["skipped"]);
    assert_eq!(r["skipped"]["shorter_than_min_span"], 6);
}

#[test]
fn files_without_estimates_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let raw = common::simulate_cli(dir.path(), "raw.mcap", &["--duration", "5"]);
    let o = seastate(&["evaluate", s(&raw), "-o", s(&dir.path().join("r"))]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/sea_state/estimate"), "{}", stderr(&o));
}

/// `evaluate --dataset`: the closed-form model (hs = 4·RMS of the first channel) on a table's
/// test split; the report's Hs error must be what that formula gives on the table's own samples.
#[test]
fn a_dataset_split_is_scored_window_by_window() {
    use seastate::dataset::table::read_split;
    let dir = tempfile::tempdir().unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models/closed-form.onnx");
    let mut raws = Vec::new();
    for (k, (hs, dir_deg)) in [("0.03", "180"), ("0.06", "60")].iter().enumerate() {
        let raw = dir.path().join(format!("raw{k}.mcap"));
        let o = seastate(&[
            "simulate",
            "--hs",
            hs,
            "--tp",
            "1.1",
            "--direction",
            dir_deg,
            "--duration",
            "80",
            "--imu-rate",
            "20",
            "--record",
            "imu",
            "--seed",
            &k.to_string(),
            "-o",
            s(&raw),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        raws.push(raw);
    }
    let table = dir.path().join("t.parquet");
    let mut args = vec![
        "dataset",
        "build",
        "--fuse",
        "--split",
        "0,0,1",
        "--stride",
        "20",
        "-o",
        s(&table),
    ];
    args.extend(raws.iter().map(|p| s(p)));
    let o = seastate(&args);
    assert!(o.status.success(), "{}", stderr(&o));

    let out = dir.path().join("report");
    let o = seastate(&[
        "evaluate",
        "--dataset",
        s(&table),
        "--model",
        s(&model),
        "-o",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();

    let w = read_split(&table, "test", &["linear_z", "angular_x", "angular_y"], 800).unwrap();
    // Two 80-s records, windows of 40 s every 20 s: three each.
    assert_eq!(w.len(), 6);
    let abs: Vec<f64> = (0..w.len())
        .map(|r| {
            let z = &w.signals[r * 2400..r * 2400 + 800];
            let rms = (z.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() / 800.0).sqrt();
            (100.0 * (4.0 * rms - w.labels[r].hs_m) / w.labels[r].hs_m).abs()
        })
        .collect();
    let mean = abs.iter().sum::<f64>() / abs.len() as f64;
    let got = report["report"]["overall"]["hs"]["mean_abs_pct"]
        .as_f64()
        .unwrap();
    // f32 arithmetic in the model against f64 here: 1e-5 relative on each estimate.
    assert!((got - mean).abs() < 1e-3 * mean.max(1.0), "{got} against {mean}");
    assert_eq!(report["speed"]["windows"], 6);
    assert_eq!(report["split"], "test");

    // A split with no rows is one clear line.
    let o = seastate(&[
        "evaluate",
        "--dataset",
        s(&table),
        "--split",
        "train",
        "--model",
        s(&model),
        "-o",
        s(&out),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no labelled train window"), "{}", stderr(&o));
}
