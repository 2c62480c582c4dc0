//! A dataset read by pyarrow exactly as the training recipe reads it
//! (`tests/interop/read_dataset.py`): contract types, metadata JSON, a [rows, channels, N] float32
//! array, normalisation and content hash recomputed in Python.

use crate::common;
use crate::dataset_support;

use std::path::PathBuf;
use std::process::Command;

use dataset_support::{case, simulated_and_fused};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The interop virtualenv (tests/interop/setup.sh, pinned versions) and its Python.
fn python() -> PathBuf {
    common::interop_setup();
    common::interop_python()
}

#[test]
fn pyarrow_reads_the_table_as_the_training_recipe_does() {
    let dir = tempfile::tempdir().unwrap();
    let mut inputs = Vec::new();
    for (k, (hs, tp, direction)) in [
        (0.03, 1.0, 180.0),
        (0.05, 1.2, 90.0),
        (0.07, 1.3, 0.0),
        (0.02, 0.9, 270.0),
    ]
    .into_iter()
    .enumerate()
    {
        let c = case(&format!("py-{k}"), hs, tp, direction, 60.0, k as u64);
        inputs.push(simulated_and_fused(dir.path(), &c).display().to_string());
    }
    let table = dir.path().join("data.parquet");
    // 60-s cases, 40-s windows every 10 s: three windows per case, twelve rows; split 50/25/25
    // so that four cases reach every side.
    let mut a: Vec<&str> = vec!["dataset", "build"];
    a.extend(inputs.iter().map(String::as_str));
    a.extend([
        "-o",
        table.to_str().unwrap(),
        "--stride",
        "10",
        "--split",
        "0.5,0.25,0.25",
    ]);
    let o = common::seastate(&a);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let o = Command::new(python())
        .arg(repo().join("tests/interop/read_dataset.py"))
        .arg(&table)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["ok"], true, "{v}");
    assert_eq!(v["rows"], 12);
    assert_eq!(v["x_dtype"], "float32");
    let train = v["train_rows"].as_u64().unwrap();
    // The default channels (the six CO accelerations) × 40 s at 20 Hz.
    let channels = seastate::dataset::Channel::DEFAULT.len();
    assert_eq!(v["x_shape"], serde_json::json!([train, channels, 800]));
    assert_eq!(train, 6, "two of four cases, three windows each");
    assert_eq!(v["splits"], serde_json::json!(["test", "train", "validation"]));
    let (_, meta) = seastate::dataset::table::read_table(&table).unwrap();
    assert_eq!(v["sha256"], meta.unwrap()["dataset_sha256"]);
}

#[test]
fn the_python_example_reads_the_estimates_as_seastate_wrote_them() {
    use seastate::messages::{SeaState, SeaStateEstimate};
    let dir = tempfile::tempdir().unwrap();
    let c = case("py-est", 0.05, 1.2, 90.0, 90.0, 3);
    let fused = simulated_and_fused(dir.path(), &c);
    let annotated = dir.path().join("annotated.mcap");
    let o = common::seastate(&[
        "annotate",
        fused.to_str().unwrap(),
        "-o",
        annotated.to_str().unwrap(),
        "--stride",
        "10",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let o = Command::new(python())
        .arg(repo().join("docs/examples/estimates.py"))
        .arg(&annotated)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    let got: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // The same from the recording, in Rust.
    let rec = seastate::recording::Recording::open(&annotated).unwrap();
    let est = rec
        .read_typed::<SeaStateEstimate>("/sea_state/estimate", (None, None))
        .unwrap();
    let truth = &rec
        .read_typed::<SeaState>("/sea_state/truth", (None, None))
        .unwrap()[0]
        .message;
    let mape = 100.0
        * est
            .iter()
            .map(|e| (e.message.hs - truth.hs).abs() / truth.hs)
            .sum::<f64>()
        / est.len() as f64;
    let covered = est
        .iter()
        .filter(|e| {
            e.message
                .hs_interval_90
                .is_some_and(|[lo, hi]| lo <= truth.hs && truth.hs <= hi)
        })
        .count();
    assert_eq!(got["windows"], est.len());
    assert_eq!(got["labelled"], est.len(), "one label covers the record");
    assert!(
        (got["hs_mape_pct"].as_f64().unwrap() - mape).abs() < 1e-9,
        "{got}"
    );
    assert_eq!(got["hs_in_interval_90"], covered);
}
