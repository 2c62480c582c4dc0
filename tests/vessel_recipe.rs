//! The recipe for a vessel of one's own (docs/vessels.md), at small size: import the test
//! barge's Capytaine data → check it → simulate a `robust` campaign Froude-scaled to it →
//! build a dataset → train a (tiny) model → `model check` → annotate. The model names the
//! vessel it was trained for by its file's hash, and annotate warns on a recording of another.

use crate::common;

use std::path::Path;
use std::process::Command;

use common::{ok, s, seastate, stderr, training_python};
use seastate::recording::Recording;
use seastate::simulate::output::recorded_vessel;

#[test]
fn a_new_vessel_goes_from_its_hydrodynamics_to_a_model_of_its_own() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fixtures = repo.join("fixtures/vessels");

    // Import and check.
    let vessel = d.join("barge.json");
    ok(
        &seastate(&[
            "vessel",
            "import",
            s(&fixtures.join("barge.nc")),
            "--particulars",
            s(&fixtures.join("barge.particulars.json")),
            "-o",
            s(&vessel),
        ]),
        "vessel import",
    );
    let check = seastate(&["vessel", "check", s(&vessel)]);
    ok(&check, "vessel check");
    assert!(
        String::from_utf8_lossy(&check.stdout).contains("--mirror may be used"),
        "{}",
        String::from_utf8_lossy(&check.stdout)
    );
    let sha = seastate::annotate::onnx::sha256_hex(&std::fs::read(&vessel).unwrap());

    // A robust campaign at the barge's size: Lpp 2.0 m against CSAD's 2.578 m, λ = 0.776.
    let sim = d.join("sim");
    let o = seastate(&[
        "simulate",
        "--campaign",
        "robust",
        "--vessel",
        s(&vessel),
        "--count",
        "24",
        "--seed",
        "5",
        "-o",
        s(&sim),
    ]);
    ok(&o, "simulate");
    let e = stderr(&o);
    assert!(e.contains("Froude-scaled by 0.7758"), "{e}");
    // Every recording names the barge by its file's hash, and its labels are Table 3's
    // classes at the barge's size: Hs within λ × [0.0125, 0.09] m and a sea state 1–4.
    let first = Recording::open(sim.join("robust-000000.mcap")).unwrap();
    let v = recorded_vessel(&first).unwrap().unwrap();
    assert_eq!(
        (v.name.as_str(), v.sha256.as_deref()),
        ("Barge", Some(sha.as_str()))
    );
    let lambda = 2.0 / seastate::simulate::waves::CSAD_LPP_M;
    for k in 0..24 {
        let rec = Recording::open(sim.join(format!("robust-{k:06}.mcap"))).unwrap();
        let labels = rec
            .read_typed::<seastate::messages::SeaState>("/sea_state/truth", (None, None))
            .unwrap();
        let l = &labels[0].message;
        assert!(
            l.hs >= 0.0125 * lambda - 1e-12 && l.hs <= 0.09 * lambda + 1e-12,
            "case {k}: Hs {}",
            l.hs
        );
        assert!(matches!(l.sea_state, Some(1..=4)), "case {k}: {:?}", l.sea_state);
    }

    // The dataset says which vessel it is of; the model trained on it names it.
    let table = d.join("barge.parquet");
    ok(
        &seastate(&[
            "dataset",
            "build",
            s(&sim),
            "--fuse",
            "--stride",
            "20",
            "--split",
            "0.6,0.2,0.2",
            // As the recipe builds its table: the default, all six accelerations (the horizontal
            // ones carry the direction, and the mirror's signs for linear y and angular z get used).
            "-o",
            s(&table),
        ]),
        "dataset build",
    );
    let model = d.join("barge.onnx");
    let o = Command::new(training_python(repo))
        .arg(repo.join("training/train.py"))
        .args(["--data", s(&table), "--out", s(&model)])
        // As the recipe trains (the barge is symmetric port–starboard, as the check said).
        .args(["--epochs", "1", "--schedule", "cosine", "--mirror"])
        .args(["--filters", "4", "--threads", "1", "--quiet"])
        .output()
        .unwrap();
    ok(&o, "train.py");
    ok(&seastate(&["model", "check", s(&model)]), "model check");
    let card = seastate(&["model", "show", s(&model), "--json"]);
    ok(&card, "model show");
    let card: serde_json::Value = serde_json::from_slice(&card.stdout).unwrap();
    assert_eq!(card["vessel"], "Barge", "{card}");
    assert_eq!(card["vessel_sha256"], sha.as_str(), "{card}");
    let six = seastate::dataset::Channel::names(seastate::dataset::Channel::DEFAULT);
    assert_eq!(card["channels"], serde_json::json!(six), "{card}");

    // Annotating the barge's own recordings: no vessel warning. A CSAD recording: a warning
    // that names both vessels.
    let annotate = |input: &Path, out: &Path| {
        seastate(&["annotate", "--fuse", "--model", s(&model), "-o", s(out), s(input)])
    };
    let o = annotate(&sim.join("robust-000001.mcap"), &d.join("annotated.mcap"));
    ok(&o, "annotate the barge");
    assert!(!stderr(&o).contains("simulated with vessel"), "{}", stderr(&o));
    let csad = d.join("csad.mcap");
    ok(
        &seastate(&[
            "simulate",
            "--duration",
            "60",
            "--hs",
            "0.03",
            "--tp",
            "1.0",
            "-o",
            s(&csad),
        ]),
        "simulate CSAD",
    );
    let o = annotate(&csad, &d.join("csad-annotated.mcap"));
    ok(&o, "annotate CSAD");
    let e = stderr(&o);
    assert!(
        e.contains("simulated with vessel 'CSAD'") && e.contains("trained for 'Barge'"),
        "{e}"
    );
}
