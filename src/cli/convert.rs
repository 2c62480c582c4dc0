use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use seastate::convert::lab::WaveSettings;
use seastate::convert::output::{convert_run, ConvertRunError, RunReport};
use seastate::convert::rig::{csad_rig, RigFile};
use seastate::convert::runsheet::{parse_run_sheet, run_names, QualisysClock, Run};
use seastate::recording::WriterOptions;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output: a folder (with --run-sheet: one recording per run and summary.csv) or, for one
    /// run given by --imu/--qualisys, a .mcap file.
    #[arg(short, long)]
    output: PathBuf,
    /// The rig file (JSON; docs/convert.md), or `csad` for the lab's CSAD rig (Table 10,
    /// cRIO column names).
    #[arg(long, value_name = "FILE|csad")]
    rig: String,
    /// A run sheet (CSV: run, imu_file, qualisys_file, the wave maker's settings, clock offset).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["imu", "qualisys"])]
    run_sheet: Option<PathBuf>,
    /// One run: the IMU log (VeriStand text, TDMS or CSV).
    #[arg(long, value_name = "FILE")]
    imu: Option<PathBuf>,
    /// One run: the Qualisys 6DOF TSV export.
    #[arg(long, value_name = "FILE")]
    qualisys: Option<PathBuf>,
    /// One run: regular waves of this height [m] (with --period, --direction).
    #[arg(long)]
    height: Option<f64>,
    /// One run: the regular waves' period [s].
    #[arg(long)]
    period: Option<f64>,
    /// One run: irregular waves of this significant height [m] (with --tp, --direction).
    #[arg(long)]
    hs: Option<f64>,
    /// One run: the irregular waves' peak period [s] (labelled a JONSWAP sea, as in run sheets).
    #[arg(long)]
    tp: Option<f64>,
    /// Relative wave direction [deg], waves going to (0 following, 90 towards starboard, 180 head).
    #[arg(long, allow_negative_numbers = true)]
    direction: Option<f64>,
    /// One run: how the Qualisys clock is placed: timestamp (QTM's TIME_STAMP) or imu-start.
    #[arg(long, value_enum, default_value_t = ClockArg::Timestamp)]
    qualisys_clock: ClockArg,
    /// One run: seconds added to the Qualisys times.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    clock_offset: f64,
    /// Replace existing output files.
    #[arg(long)]
    force: bool,
    /// Make the plausibility warnings errors (gravity off after unit conversion, rates no
    /// vessel turns at, waves no basin makes, calm water by omission): the run fails.
    #[arg(long)]
    strict: bool,
    /// One JSON object per run on stdout (run, status, output, warnings, reason), for scripts.
    #[arg(long)]
    json: bool,
    /// Work on shard K of N only: the runs at i with i mod N = K − 1, in the sheet's order; the summary is then summary-K-of-N.csv
    /// (a Slurm array task, a Kubernetes indexed job), as `simulate --shard`.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
}

pub fn load_rig(arg: &str) -> anyhow::Result<(RigFile, serde_json::Value)> {
    let rig = if arg == "csad" && !Path::new(arg).exists() {
        csad_rig()
    } else {
        let text =
            std::fs::read_to_string(arg).with_context(|| format!("{arg}: cannot read the rig file"))?;
        RigFile::from_json(&text).map_err(|e| anyhow::anyhow!("{arg}: not a rig file: {e}"))?
    };
    rig.validate_for_logs()
        .map_err(|e| anyhow::anyhow!("{arg}: {e}"))?;
    let value = serde_json::to_value(&rig).expect("a rig serialises");
    Ok((rig, value))
}

/// The one run of --imu/--qualisys and the wave flags.
fn single_run(a: &Args) -> anyhow::Result<Run> {
    let waves = match (a.height, a.period, a.hs, a.tp) {
        (None, None, None, None) => WaveSettings::Calm,
        (Some(h), Some(t), None, None) => WaveSettings::Regular {
            height_m: h,
            period_s: t,
            direction_deg: a.direction.context("--direction is needed with --height")?,
        },
        (None, None, Some(h), Some(t)) => WaveSettings::Irregular {
            hs_m: h,
            tp_s: t,
            direction_deg: a.direction.context("--direction is needed with --hs")?,
            spectrum: "jonswap".into(),
            gamma: None,
        },
        _ => {
            bail!("give --height with --period (regular waves) or --hs with --tp (irregular), or none (calm)")
        }
    };
    let qualisys_clock = match a.qualisys_clock {
        ClockArg::Timestamp => QualisysClock::TimeStamp,
        ClockArg::ImuStart => QualisysClock::ImuStart,
    };
    let stem = a
        .imu
        .as_ref()
        .or(a.qualisys.as_ref())
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .context("give --run-sheet, or --imu and/or --qualisys")?;
    for f in a.imu.iter().chain(&a.qualisys) {
        if !f.is_file() {
            bail!("{}: no such file", f.display());
        }
    }
    Ok(Run {
        line: 0,
        id: stem,
        imu_file: a.imu.clone(),
        qualisys_file: a.qualisys.clone(),
        waves,
        waves_given: a.height.is_some() || a.hs.is_some(),
        qualisys_clock,
        clock_offset_s: a.clock_offset,
        fields: Default::default(),
    })
}

/// Converts a run sheet's runs, or one run, on all cores; writes the summary; exit 1 if any
/// run failed.
pub fn run(a: &Args) -> anyhow::Result<ExitCode> {
    let (rig, rig_value) = load_rig(&a.rig)?;
    let writer = WriterOptions::stage("convert").force(a.force);
    // Each run with the name a person knows it by (a bad row by its `run` field).
    type Named = (Option<String>, Result<Run, String>);
    let (named, folder): (Vec<Named>, Option<PathBuf>) = match &a.run_sheet {
        Some(sheet) => {
            let bytes = std::fs::read(sheet).with_context(|| format!("{}: cannot read", sheet.display()))?;
            let runs = parse_run_sheet(&bytes, sheet)?;
            let mut names = run_names(&bytes).into_iter();
            std::fs::create_dir_all(&a.output)
                .with_context(|| format!("{}: cannot create", a.output.display()))?;
            (
                runs.into_iter()
                    .map(|r| (names.next().flatten(), r.map_err(|e| e.to_string())))
                    .collect(),
                Some(a.output.clone()),
            )
        }
        None => {
            let run = single_run(a)?;
            if a.output.extension().is_some_and(|e| e == "mcap") {
                (vec![(None, Ok(run))], None)
            } else {
                std::fs::create_dir_all(&a.output)
                    .with_context(|| format!("{}: cannot create", a.output.display()))?;
                (vec![(None, Ok(run))], Some(a.output.clone()))
            }
        }
    };
    let shard = super::parse_shard(a.shard.as_deref())?;
    let (names, runs): (Vec<Option<String>>, Vec<Result<Run, String>>) =
        super::shard(named, shard).into_iter().unzip();
    let target = |r: &Run| match &folder {
        Some(f) => f.join(format!("{}.mcap", r.id)),
        None => a.output.clone(),
    };
    let jobs = super::jobs(a.jobs, runs.len(), "runs");
    let bar = super::progress(runs.len() as u64, "convert");
    if runs.len() < 2 {
        bar.finish_and_clear();
    }
    let inputs: Vec<&Path> = runs
        .iter()
        .flatten()
        .flat_map(|r| r.imu_file.iter().chain(&r.qualisys_file))
        .map(PathBuf::as_path)
        .collect();
    let targets: Vec<(PathBuf, &Path)> = runs
        .iter()
        .flatten()
        .map(|r| {
            (
                target(r),
                r.imu_file
                    .as_ref()
                    .or(r.qualisys_file.as_ref())
                    .map_or(Path::new(&r.id), PathBuf::as_path),
            )
        })
        .collect();
    seastate::output::check_targets(inputs, targets.iter().map(|(o, i)| (o.as_path(), *i)))?;
    let summary_name = if shard.n == 1 {
        "summary.csv".to_string()
    } else {
        format!("summary-{}-of-{}.csv", shard.k, shard.n)
    };
    let summary = folder.as_ref().map(|f| f.join(&summary_name));
    if let Some(p) = &summary {
        seastate::output::check_target(p, a.force)?;
    }
    // A full disk stops the batch: every later recording would fail the same way.
    let results = seastate::batch::pool_until(
        runs.len(),
        jobs,
        || Some(()),
        |_, k| {
            let r = match &runs[k] {
                Ok(run) => super::batch_item(
                    convert_run(run, &rig, &rig_value, &target(run), &writer, a.strict),
                    ConvertRunError::exhausts_storage,
                ),
                Err(e) => (Err(e.clone()), false),
            };
            bar.inc(1);
            r
        },
        |k, p| {
            bar.inc(1);
            let what = runs[k]
                .as_ref()
                .map_or("a run".to_string(), |r| format!("run {}", r.id));
            (Err(format!("{what}: internal error: {p}")), false)
        },
        |(_, full)| *full,
    );
    bar.finish_and_clear();
    let results: Vec<Option<Result<(PathBuf, RunReport), String>>> =
        results.into_iter().map(|r| r.map(|(r, _)| r)).collect();
    let rows = summary_rows(&names, &runs, &results);
    if a.json {
        for r in &rows {
            println!("{}", serde_json::to_string(r)?);
        }
    } else {
        print_summary(&rows);
    }
    let failed = rows.iter().filter(|r| r.status == FAILED).count();
    for r in rows.iter().filter(|r| r.status == FAILED) {
        eprintln!("seastate: error: {}", r.reason);
    }
    for r in &rows {
        for w in &r.warnings {
            super::warn(&format!("{}: {w}", r.run));
        }
    }
    let left = rows.iter().filter(|r| r.status == NOT_STARTED).count();
    if left > 0 {
        super::tell_disk_full(left, rows.len(), "runs", ("convert", "converted"));
    }
    // Written last, and its own failure (the same full disk) told after the batch's count.
    let written = summary.as_ref().map(|p| write_summary(p, &rows, a.force));
    if failed > 0 {
        eprintln!("seastate: {failed} of {} runs failed", rows.len());
    }
    written.transpose()?;
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// The status of a run that could not be converted.
const FAILED: &str = "failed";
/// The status of a run the batch did not start because the disk filled up before it.
const NOT_STARTED: &str = "not started";

/// One run of the batch, as the summary, summary.csv and `--json` give it.
#[derive(serde::Serialize)]
struct Row {
    run: String,
    status: &'static str,
    output: String,
    warnings: Vec<String>,
    reason: String,
}

fn summary_rows(
    names: &[Option<String>],
    runs: &[Result<Run, String>],
    results: &[Option<Result<(PathBuf, RunReport), String>>],
) -> Vec<Row> {
    runs.iter()
        .zip(results)
        .enumerate()
        .map(|(k, (run, res))| {
            let name = match (run, &names[k]) {
                (Ok(r), _) => r.id.clone(),
                (Err(_), Some(n)) => n.clone(),
                (Err(_), None) => format!("row {}", k + 1),
            };
            match res {
                Some(Ok((path, report))) => Row {
                    run: name,
                    status: if report.warnings.is_empty() {
                        "converted"
                    } else {
                        "converted with warnings"
                    },
                    output: path.display().to_string(),
                    warnings: report.warnings.clone(),
                    reason: String::new(),
                },
                Some(Err(e)) => Row {
                    run: name,
                    status: FAILED,
                    output: String::new(),
                    warnings: Vec::new(),
                    reason: e.clone(),
                },
                None => Row {
                    run: name,
                    status: NOT_STARTED,
                    output: String::new(),
                    warnings: Vec::new(),
                    reason: "the disk filled up before this run was started".into(),
                },
            }
        })
        .collect()
}

fn print_summary(rows: &[Row]) {
    for r in rows {
        let detail = if r.status == FAILED || r.status == NOT_STARTED {
            r.reason.clone()
        } else {
            r.output.clone()
        };
        println!("{:<24} {:<24} {}", r.run, r.status, detail);
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `summary.csv`: run, status, output, warnings, reason — one [`seastate::output::OutputFile`].
fn write_summary(path: &Path, rows: &[Row], force: bool) -> anyhow::Result<()> {
    let mut text = String::from("run,status,output,warnings,reason\n");
    for r in rows {
        text.push_str(&format!(
            "{},{},{},{},{}\n",
            csv_field(&r.run),
            csv_field(r.status),
            csv_field(&r.output),
            csv_field(&r.warnings.join("; ")),
            csv_field(&r.reason)
        ));
    }
    seastate::output::write_file(path, text.as_bytes(), force)?;
    Ok(())
}

/// `--qualisys-clock`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ClockArg {
    Timestamp,
    ImuStart,
}
