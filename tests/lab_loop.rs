//! The lab's loop end to end, as a basin lab runs it: a run sheet of logged runs is converted,
//! fused and annotated with the built-in model; the annotated windows are curated into a table;
//! the built-in model is fine-tuned on them (a tiny run of the training recipe); the new model
//! passes `model check` and annotates the runs again.

use crate::common;

use std::path::Path;
use std::process::Command;

use common::{ok, s, seastate, training_python};

#[test]
fn a_run_sheet_becomes_a_fine_tuned_model_that_annotates_the_runs_again() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Three runs of the basin, logged by the cRIO as VeriStand text (made here by simulating
    // CSAD and exporting its IMUs with the lab's rig).
    let seas = [
        ("run01", "0.03", "1.0", "180"),
        ("run02", "0.05", "1.2", "90"),
        ("run03", "0.07", "1.3", "150"),
    ];
    let mut sheet = String::from("run,imu_file,waves,hs_m,tp_s,direction_deg\n");
    for (k, (run, hs, tp, dir_deg)) in seas.iter().enumerate() {
        let sim = d.join(format!("{run}-sim.mcap"));
        let seed = k.to_string();
        ok(
            &seastate(&[
                "simulate",
                "--hs",
                hs,
                "--tp",
                tp,
                "--direction",
                dir_deg,
                "--spectrum",
                "jonswap",
                "--duration",
                "100",
                "--seed",
                &seed,
                "--epoch",
                "2026-12-15T09:00:00Z",
                "-o",
                s(&sim),
            ]),
            "simulate",
        );
        let log = d.join(format!("{run}.txt"));
        common::export_veristand(&sim, &log);
        sheet.push_str(&format!("{run},{run}.txt,irregular,{hs},{tp},{dir_deg}\n"));
    }
    let runs = d.join("runs.csv");
    std::fs::write(&runs, sheet).unwrap();

    let converted = d.join("converted");
    ok(
        &seastate(&[
            "convert",
            "--run-sheet",
            s(&runs),
            "--rig",
            "csad",
            "-o",
            s(&converted),
        ]),
        "convert",
    );
    let recordings: Vec<String> = seas
        .iter()
        .map(|(run, ..)| converted.join(format!("{run}.mcap")).display().to_string())
        .collect();
    let fused = d.join("fused");
    let mut args = vec!["fuse", "-o", s(&fused)];
    args.extend(recordings.iter().map(String::as_str));
    ok(&seastate(&args), "fuse");
    let fused_files: Vec<String> = seas
        .iter()
        .map(|(run, ..)| fused.join(format!("{run}.mcap")).display().to_string())
        .collect();
    let annotate = |model: &str, out: &Path| {
        let mut args = vec!["annotate", "--model", model, "--stride", "10", "-o", s(out)];
        args.extend(fused_files.iter().map(String::as_str));
        seastate(&args)
    };
    let annotated = d.join("annotated");
    ok(&annotate("default", &annotated), "annotate");

    // Every labelled window a pick (no tolerance to speak of), split by run for fine-tuning.
    // Its default channels are the built-in model's, so the table feeds its checkpoint.
    let curated = d.join("curated.parquet");
    let o = seastate(&[
        "dataset",
        "curate",
        s(&annotated),
        "--hs-error",
        "1e-9",
        "--tp-error",
        "1e-9",
        "--split",
        "0.67,0.33,0",
        "-o",
        s(&curated),
    ]);
    ok(&o, "curate");
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("|Hs error| > 0.0000001 %"), "{said}");

    // Fine-tune the built-in model's last block and heads on them: one epoch, one thread.
    let model = d.join("tuned.onnx");
    let o = Command::new(training_python(repo))
        .arg(repo.join("training/train.py"))
        .args(["--data", s(&curated), "--out", s(&model)])
        .arg("--init")
        .arg(repo.join("models/default.onnx.pt"))
        .args(["--adapt", "last", "--epochs", "1", "--threads", "1", "--quiet"])
        .output()
        .unwrap();
    ok(&o, "train.py --init");
    assert!(model.is_file() && d.join("tuned.onnx.parity.json").is_file());

    // The new model agrees with PyTorch in ONNX Runtime and annotates the runs again.
    ok(&seastate(&["model", "check", s(&model)]), "model check");
    let again = d.join("annotated-again");
    ok(&annotate(s(&model), &again), "annotate with the tuned model");
    let rec = seastate::recording::Recording::open(again.join("run02.mcap")).unwrap();
    let est = rec
        .read_typed::<seastate::messages::SeaStateEstimate>("/sea_state/estimate", (None, None))
        .unwrap();
    assert!(!est.is_empty());
    let sha = seastate::annotate::onnx::sha256_hex(&std::fs::read(&model).unwrap());
    assert!(
        est.iter().all(|e| e.message.model.sha256 == sha),
        "{:?}",
        est[0].message.model
    );
}
