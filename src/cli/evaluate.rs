use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use seastate::evaluate::output::{recording_pairs, Skipped};
use seastate::evaluate::{report, summary_line};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Annotated recordings (`/sea_state/estimate` and `/sea_state/truth`).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Folder for report.json and the plots.
    #[arg(short, long)]
    output: PathBuf,
    /// Score the smoothed estimates (`/sea_state/estimate_smoothed`) instead of the per-window ones.
    #[arg(long)]
    smoothed: bool,
    /// Replace an existing report.
    #[arg(long)]
    force: bool,
}

/// Scores every input's estimates against its labels; writes report.json and the plots.
pub fn run(a: &Args) -> anyhow::Result<ExitCode> {
    let mut pairs = Vec::new();
    let mut floor = Vec::new();
    let mut skipped = Skipped::default();
    let mut failed = 0usize;
    let bar = super::progress(a.inputs.len() as u64, "evaluate");
    for input in &a.inputs {
        match recording_pairs(input, a.smoothed, &mut skipped) {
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
        bail!("no estimate with a label to score in {} files", a.inputs.len());
    }
    let what = if a.smoothed {
        "smoothed estimates"
    } else {
        "per-window estimates"
    };
    let r = report(what, &pairs);
    std::fs::create_dir_all(&a.output).with_context(|| format!("{}: cannot create", a.output.display()))?;
    let json = a.output.join("report.json");
    if json.exists() && !a.force {
        bail!("{}: already exists (use --force to overwrite)", json.display());
    }
    let floor_report = (!floor.is_empty()).then(|| {
        report(
            "Hs, Tp from the true wave elevation over the same windows",
            &floor,
        )
    });
    let body = serde_json::json!({
        "report": r, "floor": floor_report, "skipped": skipped, "files": a.inputs.len(), "failed": failed
    });
    let tmp = json.with_extension("json.tmp");
    std::fs::write(&tmp, serde_json::to_vec_pretty(&body)?)
        .with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, &json).with_context(|| format!("{}: cannot write", json.display()))?;
    if let Some(sec) = &r.overall.sector {
        for (name, png) in seastate::evaluate::plots::all(&pairs, &sec.confusion) {
            let p = a.output.join(name);
            let tmp = p.with_extension("png.tmp");
            std::fs::write(&tmp, png).with_context(|| format!("{}: cannot write", tmp.display()))?;
            std::fs::rename(&tmp, &p).with_context(|| format!("{}: cannot write", p.display()))?;
        }
    }
    println!("{} pairs ({what}): {}", pairs.len(), summary_line(&r.overall));
    for (state, s) in &r.by_sea_state {
        println!("  sea state {state}: {}", summary_line(s));
    }
    if let Some(f) = &floor_report {
        let mut s = f.overall.clone();
        s.sector = None;
        println!(
            "floor (from the true wave elevation over the same windows): {}",
            summary_line(&s)
        );
    }
    if skipped.no_label + skipped.label_changes_in_window > 0 {
        eprintln!(
            "seastate: warning: {} estimates without a label, {} across a label change, left out",
            skipped.no_label, skipped.label_changes_in_window
        );
    }
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
