use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use seastate::annotate::model::{check_parity, model_bytes, ParityFile};
use seastate::annotate::onnx::{sha256_hex, OnnxModel};
use seastate::annotate::Architecture;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Print a model's card: window, rate, channels, vessel, dataset, code version, test metrics.
    Show {
        /// The ONNX model; default: the built-in one.
        model: Option<PathBuf>,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Run a parity file's inputs through ONNX Runtime and compare with the training
    /// framework's outputs (exit 1 above the file's tolerance).
    Check {
        /// The ONNX model; default: the built-in one.
        model: Option<PathBuf>,
        /// The parity file; default: MODEL.parity.json (required for the built-in model).
        #[arg(long, value_name = "FILE")]
        parity: Option<PathBuf>,
    },
}

pub fn run(a: &Args) -> anyhow::Result<ExitCode> {
    match &a.command {
        Command::Show { model, json } => show(model.as_ref(), *json),
        Command::Check { model, parity } => check(model.as_ref(), parity.as_ref()),
    }
}

fn show(path: Option<&PathBuf>, json: bool) -> anyhow::Result<ExitCode> {
    let (bytes, _, model) = super::load_model(path.map(PathBuf::as_path))?;
    let c = &model.card;
    if json {
        println!("{}", serde_json::to_string_pretty(c)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("model      {}", c.name);
    println!("sha256     {}", c.sha256);
    println!("bytes      {}", bytes.len());
    println!(
        "input      acceleration [batch, {}, {}] float32: {} at {} Hz over {} s",
        c.channels.len(),
        c.window_samples,
        c.channel_names().join(", "),
        c.sample_rate_hz,
        c.window_s
    );
    let or_none = |v: &Option<String>| v.clone().unwrap_or_else(|| "(not given)".into());
    match &c.vessel_sha256 {
        Some(sha) => println!("vessel     {} (vessel file sha256 {sha})", or_none(&c.vessel)),
        None => println!("vessel     {}", or_none(&c.vessel)),
    }
    println!("dataset    {}", or_none(&c.dataset_sha256));
    println!("code       {}", or_none(&c.code_version));
    println!("seas       {}", c.kind);
    if let Some(a) = &c.architecture {
        println!("networks   {}", describe(a));
    }
    match &c.uncertainty {
        Some(u) => println!(
            "uncertainty per-window standard deviations of ln Hs and ln Tp; shares that do not average out: Hs {:.2}, Tp {:.2}",
            u.hs_persistent_share, u.tp_persistent_share
        ),
        None => println!("uncertainty (none: the model gives no standard deviations)"),
    }
    match &c.domain {
        Some(d) => println!(
            "domain     {} features of {} training windows, band {:.2}–{:.2} Hz; Hs {:.4}–{:.4} m, Tp {:.3}–{:.3} s",
            d.features.len(),
            d.windows,
            d.band_hz[0],
            d.band_hz[1],
            d.hs_m[0],
            d.hs_m[1],
            d.tp_s[0],
            d.tp_s[1]
        ),
        None => println!("domain     (none: no window can be flagged)"),
    }
    if let Some(m) = &c.test_metrics {
        println!("test       {m}");
    }
    Ok(ExitCode::SUCCESS)
}

/// `3 (an ensemble: their mean and spread), separate trunks, 16 filters; 217638 weights`.
fn describe(a: &Architecture) -> String {
    let mut out = if a.networks == 1 {
        "1".to_string()
    } else {
        format!("{} (an ensemble: their mean and spread)", a.networks)
    };
    if let Some(t) = &a.trunk {
        out += &format!(", {t} trunks");
    }
    if let Some(f) = a.filters {
        out += &format!(", {f} filters");
    }
    if let Some(p) = a.parameters {
        out += &format!("; {p} weights");
    }
    out
}

fn check(path: Option<&PathBuf>, parity: Option<&PathBuf>) -> anyhow::Result<ExitCode> {
    let parity_path = match (parity, path) {
        (Some(p), _) => p.clone(),
        (None, Some(m)) if seastate::annotate::model::built_in(m).is_some() => bail!(
            "--parity FILE is needed to check a built-in model (models/{}.onnx.parity.json in the source)",
            m.display()
        ),
        (None, Some(m)) => PathBuf::from(format!("{}.parity.json", m.display())),
        (None, None) => bail!("--parity FILE is needed to check the built-in model (models/default.onnx.parity.json in the source)"),
    };
    let text = std::fs::read_to_string(&parity_path)
        .with_context(|| format!("{}: cannot read the parity file", parity_path.display()))?;
    let parity = ParityFile::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", parity_path.display()))?;
    let (bytes, name) = model_bytes(path.map(PathBuf::as_path))?;
    let sha = sha256_hex(&bytes);
    if sha != parity.model_sha256 {
        bail!(
            "{}: written for the model with sha256 {}, not {name} ({sha})",
            parity_path.display(),
            parity.model_sha256
        );
    }
    let mut model = OnnxModel::from_bytes(&bytes, &name, 1)?;
    let report = check_parity(&mut model, &parity)?;
    for (key, d) in &report.max_abs_diff {
        if *key == "domain_features" {
            println!("{key:<22} max |seastate - recipe|      = {d:.3e}");
        } else {
            println!("{key:<22} max |onnxruntime - framework| = {d:.3e}");
        }
    }
    let verdict = if report.passed() { "passed" } else { "FAILED" };
    println!(
        "{name}: parity {verdict} on {} windows ({}): worst {:.3e}, tolerance {:e}",
        report.windows,
        parity.source,
        report.worst(),
        report.tolerance
    );
    Ok(if report.passed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
