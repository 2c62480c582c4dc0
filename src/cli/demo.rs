//! `seastate demo`: the whole pipeline on built-in defaults. Simulates CSAD in DP in a few sea
//! states (one per Table 3 range, directions around the compass, the `realistic` preset's IMU
//! noise and bias), fuses the IMUs, annotates with the built-in model and prints truth against
//! estimate. The recordings stay in the output folder for Foxglove.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use seastate::annotate::onnx::OnnxModel;
use seastate::annotate::output::{annotate_file, AnnotateOptions, AnnotateSummary};
use seastate::fuse::output::{fuse_file, FuseFileOptions};
use seastate::recording::WriterOptions;
use seastate::simulate::campaign::preset_case;
use seastate::simulate::case::{CaseConfig, SeaConfig};
use seastate::simulate::output::simulate_to_file;
use seastate::simulate::waves::{Realisation, Spectrum};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder for the recordings: sim/ (simulated), fused/ and annotated/.
    #[arg(short, long, default_value = "demo")]
    output: PathBuf,
    /// Length of each simulated record [s].
    #[arg(long, default_value_t = 300.0)]
    duration: f64,
    /// Seed of the sea realisations and the IMU noise.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// The ONNX model; default: the built-in one.
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
    /// Replace the files of an earlier demo in the output folder.
    #[arg(long)]
    force: bool,
}

/// (name, Hs [m], Tp [s], direction [deg]): one sea state in each of Table 3's ranges
/// (model scale 1:90), JONSWAP γ = 3.3.
const SEAS: [(&str, f64, f64, f64); 4] = [
    ("head-moderate", 0.02, 0.90, 180.0),
    ("bow-rough", 0.032, 1.04, 140.0),
    ("beam-very-rough", 0.05, 1.18, 95.0),
    ("quartering-high", 0.075, 1.35, 320.0),
];

fn demo_case(seed: u64, k: usize, duration: f64) -> anyhow::Result<CaseConfig> {
    let (name, hs, tp, direction) = SEAS[k];
    let mut case = preset_case("realistic", seed, k)?;
    case.id = format!("demo-{name}");
    case.duration_s = duration;
    // The pose too, so Foxglove's 3D panel moves the vessel (/vessel/pose and /tf at 10 Hz).
    case.record.pose_hz = 10.0;
    case.sea = SeaConfig::Irregular {
        spectrum: Spectrum::Jonswap { hs, tp, gamma: 3.3 },
        realisation: Realisation::REALISTIC,
        direction_deg: direction,
    };
    Ok(case)
}

pub fn run(a: &Args) -> anyhow::Result<ExitCode> {
    if !(a.duration.is_finite() && a.duration > 0.0) {
        anyhow::bail!("--duration must be a positive number of seconds");
    }
    let dirs = ["sim", "fused", "annotated"].map(|d| a.output.join(d));
    for d in &dirs {
        std::fs::create_dir_all(d).with_context(|| format!("{}: cannot create", d.display()))?;
    }
    if !a.force {
        for (name, ..) in SEAS {
            let file = format!("demo-{name}.mcap");
            if let Some(p) = dirs.iter().map(|d| d.join(&file)).find(|p| p.exists()) {
                anyhow::bail!("{}: already exists (use --force to overwrite)", p.display());
            }
        }
    }
    let (bytes, name, first) = super::load_model(a.model.as_deref())?;
    let window = first.card.window_s;
    if a.duration < window {
        anyhow::bail!(
            "--duration {} s is shorter than the model's {window}-s window",
            a.duration
        );
    }
    let model_vessel = super::simulate::load_vessel(None)?;
    let writer = |stage: &str| WriterOptions::stage(stage).force(a.force);
    let bar = super::progress(3 * SEAS.len() as u64, "demo");
    let results = super::with_models(
        SEAS.len(),
        super::jobs(None, SEAS.len(), "sea states"),
        (first, &bytes, &name),
        |model, k| one_case(a, k, &dirs, model, &model_vessel, &writer, &|| bar.inc(1)),
        |_, p| Err(anyhow::anyhow!("internal error: {p}")),
        |e| bar.suspend(|| eprintln!("seastate: error: {e}")),
        |_| false,
    );
    bar.finish_and_clear();
    println!(
        "model: {name}; {} s records, estimate smoothed over the whole record",
        a.duration
    );
    println!(
        "{:<16} {:>7} {:>7} {:>6} {:>6} {:>6} {:>6} {:>7} {:>7} {:>6} {:>4}",
        "case", "Hs [m]", "est", "err %", "Tp [s]", "est", "err %", "dir [°]", "est", "sector", "est"
    );
    let mut failed = Vec::new();
    for (k, r) in results.into_iter().enumerate() {
        match r {
            Some(Ok(s)) => print_row(SEAS[k].0, &s),
            Some(Err(e)) => failed.push(format!("{}: {e:#}", SEAS[k].0)),
            None => failed.push(format!("{}: not run", SEAS[k].0)),
        }
    }
    println!(
        "recordings: {} (simulated), {} (fused), {} (annotated; open in Foxglove)",
        dirs[0].display(),
        dirs[1].display(),
        dirs[2].display()
    );
    Ok(super::batch_exit(&failed, SEAS.len(), "cases"))
}

fn one_case(
    a: &Args,
    k: usize,
    dirs: &[PathBuf; 3],
    model: &mut OnnxModel,
    vessel: &seastate::simulate::case::VesselModel,
    writer: &dyn Fn(&str) -> WriterOptions,
    tick: &dyn Fn(),
) -> anyhow::Result<AnnotateSummary> {
    let case = demo_case(a.seed, k, a.duration)?;
    let file = format!("{}.mcap", case.id);
    let [sim, fused, annotated] = [0, 1, 2].map(|i| dirs[i].join(&file));
    simulate_to_file(vessel, &case, &sim, &writer("simulate"))?;
    tick();
    let fuse = FuseFileOptions {
        writer: writer("fuse"),
        ..FuseFileOptions::default()
    };
    fuse_file(&sim, &fused, &fuse)?;
    tick();
    let opts = AnnotateOptions {
        stride_s: seastate::annotate::output::DEFAULT_STRIDE_S,
        horizon_s: a.duration,
        batch: seastate::annotate::output::DEFAULT_BATCH,
        fuse_in_memory_samples: None,
        fuse: false,
        writer: writer("annotate"),
    };
    let s = annotate_file(&fused, &annotated, model, &opts)?;
    tick();
    Ok(s)
}

fn print_row(name: &str, s: &AnnotateSummary) {
    let e = s.smoothed.last().expect("at least one window");
    let Some(t) = &s.truth else {
        println!("{name:<16} (no label)");
        return;
    };
    let dir = e
        .direction_deg
        .map_or_else(|| "-".to_string(), |d| format!("{d:.0}"));
    let pct = |est: f64, truth: f64| 100.0 * (est - truth) / truth;
    println!(
        "{name:<16} {:>7.4} {:>7.4} {:>+6.1} {:>6.3} {:>6.3} {:>+6.1} {:>7.0} {:>7} {:>6} {:>4}",
        t.hs,
        e.hs,
        pct(e.hs, t.hs),
        t.tp,
        e.tp,
        pct(e.tp, t.tp),
        t.direction_deg,
        dir,
        t.sector,
        e.sector
    );
}
