use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use seastate::evaluate::dataset::dataset_pairs;
use seastate::evaluate::output::{recording_pairs, Skipped};
use seastate::evaluate::{report, summary_line, Pair};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Annotated recordings (`/sea_state/estimate` and `/sea_state/truth`), or folders of them.
    #[arg(required_unless_present = "dataset", conflicts_with = "dataset")]
    inputs: Vec<PathBuf>,
    /// Score a model on a dataset table's split instead (the windows as training saw them).
    #[arg(long, value_name = "PARQUET")]
    dataset: Option<PathBuf>,
    /// The split scored with --dataset: test, validation or train.
    #[arg(long, value_enum, default_value_t = SplitArg::Test, requires = "dataset")]
    split: SplitArg,
    /// The model scored with --dataset; default: the built-in one.
    #[arg(long, value_name = "FILE", requires = "dataset")]
    model: Option<PathBuf>,
    /// Windows per inference call with --dataset.
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// Folder for report.json and the plots.
    #[arg(short, long)]
    output: PathBuf,
    /// Score the smoothed estimates (`/sea_state/estimate_smoothed`) instead of the per-window ones.
    #[arg(long, conflicts_with = "dataset")]
    smoothed: bool,
    /// Score only estimates spanning at least this long [s] (with --smoothed: those whose
    /// horizon was full, e.g. 1200 for 20-minute estimates).
    #[arg(long, value_name = "SECONDS", conflicts_with = "dataset")]
    min_span: Option<f64>,
    /// Replace an existing report.
    #[arg(long)]
    force: bool,
}

/// Scores every input's estimates against its labels; writes report.json and the plots.
pub fn run(a: &Args) -> anyhow::Result<ExitCode> {
    // Refused before any work, on either path.
    let json = a.output.join("report.json");
    if json.exists() && !a.force {
        bail!("{}: already exists (use --force to overwrite)", json.display());
    }
    if let Some(table) = &a.dataset {
        return run_dataset(a, table);
    }
    let mut pairs = Vec::new();
    let mut floor = Vec::new();
    let mut skipped = Skipped::default();
    let mut failed = 0usize;
    let inputs = super::expand(&a.inputs)?;
    let bar = super::progress(inputs.len() as u64, "evaluate");
    for input in &inputs {
        match recording_pairs(input, a.smoothed, a.min_span, &mut skipped) {
            Ok((p, f)) => {
                pairs.extend(p);
                floor.extend(f);
            }
            Err(e) => {
                failed += 1;
                bar.suspend(|| eprintln!("seastate: error: {e}"));
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    if pairs.is_empty() {
        bail!("no estimate with a label to score in {} files", inputs.len());
    }
    let what = if a.smoothed {
        "smoothed estimates"
    } else {
        "per-window estimates"
    };
    let extra = serde_json::json!({"skipped": skipped, "files": inputs.len(), "failed": failed});
    write_report(a, what, &pairs, &floor, extra)?;
    if skipped.no_label + skipped.label_changes_in_window > 0 {
        super::warn(&format!(
            "{} estimates without a label, {} across a label change, left out",
            skipped.no_label, skipped.label_changes_in_window
        ));
    }
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// `--dataset`: the model on a table's split.
fn run_dataset(a: &Args, table: &std::path::Path) -> anyhow::Result<ExitCode> {
    if a.batch == 0 {
        bail!("--batch must be positive");
    }
    let (_, name, mut model) = super::load_model(a.model.as_deref())?;
    let split = a.split.name();
    let score = dataset_pairs(table, split, &mut model, a.batch)?;
    let n = score.pairs.len();
    let what = format!("{name} on the {split} split of {}", table.display());
    let speed = serde_json::json!({
        "windows": n,
        "inference_s": score.inference_s,
        "windows_per_s": n as f64 / score.inference_s,
        "threads": 1,
        "batch": a.batch,
    });
    let extra = serde_json::json!({"dataset": table, "split": split, "model": name, "model_sha256": model.card.sha256, "speed": speed});
    write_report(a, &what, &score.pairs, &[], extra)?;
    println!(
        "inference: {n} windows in {:.2} s on one thread ({:.0} windows/s)",
        score.inference_s,
        n as f64 / score.inference_s
    );
    Ok(ExitCode::SUCCESS)
}

/// Writes report.json (the scores, the floor when there is one, and `extra`) and the plots,
/// each atomically; prints the summary.
fn write_report(
    a: &Args,
    what: &str,
    pairs: &[Pair],
    floor: &[Pair],
    extra: serde_json::Value,
) -> anyhow::Result<()> {
    let r = report(what, pairs);
    std::fs::create_dir_all(&a.output).with_context(|| format!("{}: cannot create", a.output.display()))?;
    let json = a.output.join("report.json");
    let floor_report = (!floor.is_empty())
        .then(|| report("Hs, Tp from the true wave elevation over the same windows", floor));
    let mut body = serde_json::json!({"report": r, "floor": floor_report});
    if let (Some(b), serde_json::Value::Object(e)) = (body.as_object_mut(), extra) {
        b.extend(e);
    }
    let mut files = vec![(json, serde_json::to_vec_pretty(&body)?)];
    if let Some(sec) = &r.overall.sector {
        files.extend(
            seastate::evaluate::plots::all(pairs, &sec.confusion)
                .into_iter()
                .map(|(name, png)| (a.output.join(name), png)),
        );
    }
    seastate::output::write_files(&files, a.force)?;
    println!("{} pairs ({what}): {}", pairs.len(), summary_line(&r.overall));
    for (state, s) in &r.by_sea_state {
        println!("  sea state {state}: {}", summary_line(s));
    }
    if let Some(f) = floor_report {
        let mut s = f.overall.clone();
        s.sector = None;
        println!(
            "floor (from the true wave elevation over the same windows): {}",
            summary_line(&s)
        );
    }
    Ok(())
}

/// `--split`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum SplitArg {
    Test,
    Validation,
    Train,
}

impl SplitArg {
    fn name(self) -> &'static str {
        match self {
            Self::Test => "test",
            Self::Validation => "validation",
            Self::Train => "train",
        }
    }
}
