//! The training recipe's own tests (training/tests, pytest), run from `cargo test` so the one
//! test command covers the Python half too: set-up of the pinned environment on first use
//! (training/setup.sh, about 5 GB and 2 minutes), then every recipe test on the CPU, among them
//! a short training run whose ONNX export must agree with PyTorch in onnxruntime to 1e-4.

use std::process::Command;

#[test]
fn the_training_recipe_passes_its_tests() {
    let root = env!("CARGO_MANIFEST_DIR");
    let o = Command::new("bash")
        .arg(format!("{root}/training/run_tests.sh"))
        .output()
        .expect("bash runs");
    let out = format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "training/run_tests.sh failed:\n{out}");
    // pytest's summary line, e.g. "17 passed, 1 skipped in 52.1s": nothing failed, something ran.
    let summary = out
        .lines()
        .rev()
        .find(|l| l.contains(" passed"))
        .unwrap_or_else(|| panic!("no pytest summary in:\n{out}"));
    assert!(
        !summary.contains("failed") && !summary.contains("error"),
        "{summary}"
    );
}
