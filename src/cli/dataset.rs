use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::Subcommand;
use seastate::dataset::build::{
    build_dataset, curate, BuildOptions, BuildSummary, CurateOptions, FileOutcome,
};
use seastate::dataset::curate::Criteria;
use seastate::dataset::select::{parse_range, parse_set, Filters};
use seastate::dataset::shard::merge_shards;
use seastate::dataset::source::{SourceOptions, CO_ACCELERATION};
use seastate::dataset::stats::charts;
use seastate::dataset::table::table_stats;
use seastate::dataset::window::{WindowOptions, WindowSpec};
use seastate::dataset::{Channel, Origin, SplitFractions};
use seastate::simulate::campaign::Shard;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Cut labelled windows of recordings into one Parquet table for training.
    Build(BuildArgs),
    /// Counts, label ranges, NaN checks and histograms (PNG) of a dataset.
    Stats(StatsArgs),
    /// From annotated recordings, the windows where the model is wrong or least sure.
    Curate(CurateArgs),
    /// Put the shard tables of one `build --shard K/N` (or `curate --shard K/N`) together: the
    /// table one run over every input would have written (same rows, split and hash).
    Merge(MergeArgs),
}

#[derive(Debug, clap::Args)]
struct MergeArgs {
    /// The shard tables, every K of N once, in any order.
    #[arg(required = true)]
    tables: Vec<PathBuf>,
    /// Output Parquet file.
    #[arg(short, long)]
    output: PathBuf,
    /// Replace an existing output file.
    #[arg(long)]
    force: bool,
    /// One JSON object on stdout instead of the summary lines.
    #[arg(long)]
    json: bool,
}

/// Options shared by `build` and `curate`.
#[derive(Debug, clap::Args)]
struct Common {
    /// Output Parquet file.
    #[arg(short, long)]
    output: PathBuf,
    /// Signal columns, comma separated: linear_x, linear_y, linear_z (heave), angular_x
    /// (roll), angular_y (pitch), angular_z; angular_velocity_x/y/z. The default is the
    /// built-in models' input; the reference thesis read linear_z,angular_x,angular_y.
    #[arg(long, default_value_t = Channel::names(Channel::DEFAULT).join(","))]
    channels: String,
    /// Window length [s].
    #[arg(long, default_value_t = 40.0)]
    window: f64,
    /// Step from one window's start to the next [s] (default: the window length, no overlap).
    #[arg(long)]
    stride: Option<f64>,
    /// Sample rate of the table [Hz]; faster sources are low-passed and resampled.
    #[arg(long, default_value_t = 20.0)]
    rate: f64,
    /// The seastate.BodyAcceleration topic windows are cut from.
    #[arg(long, default_value = CO_ACCELERATION)]
    topic: String,
    /// Fuse the IMUs in memory (default fusion settings) for recordings without the topic.
    #[arg(long)]
    fuse: bool,
    /// One JSON object on stdout instead of the summary lines: the output, its size, the
    /// table's metadata (what the Parquet file holds) and the inputs that failed.
    #[arg(long)]
    json: bool,
    /// Train, validation and test fractions of the cases.
    #[arg(long, default_value = "0.7,0.2,0.1")]
    split: String,
    /// Seed of the split and of balancing.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Keep only these Table 3 sea states, e.g. 3,4.
    #[arg(long, value_name = "LIST")]
    sea_state: Option<String>,
    /// Keep only Hs in MIN:MAX [m] (either side may be empty).
    #[arg(long, value_name = "MIN:MAX", allow_hyphen_values = true)]
    hs: Option<String>,
    /// Keep only Tp in MIN:MAX [s].
    #[arg(long, value_name = "MIN:MAX", allow_hyphen_values = true)]
    tp: Option<String>,
    /// Keep only these direction sectors, e.g. 1,2,12.
    #[arg(long, value_name = "LIST")]
    sector: Option<String>,
    /// Keep only windows from simulation or from the lab.
    #[arg(long, value_name = "simulation|lab")]
    origin: Option<String>,
    /// Keep windows whose samples repeat an earlier window's.
    #[arg(long)]
    keep_duplicates: bool,
    /// Replace an existing output file.
    #[arg(long)]
    force: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Work on shard K of N only: the inputs at i with i mod N = K − 1, in the order given
    /// (folders expanded, sorted), as `simulate --shard`. The table is a shard table, without
    /// a split; `dataset merge` puts the N of them together.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
}

#[derive(Debug, clap::Args)]
struct BuildArgs {
    /// Recordings (MCAP), or folders whose *.mcap files are taken.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    #[command(flatten)]
    common: Common,
    /// Keep recordings without a label: their windows get null labels and no split.
    #[arg(long)]
    keep_unlabelled: bool,
    /// Bring every sector down to the smallest sector's count, dropping whole cases.
    #[arg(long)]
    balance_sectors: bool,
}

#[derive(Debug, clap::Args)]
struct StatsArgs {
    /// A dataset (Parquet) written by `seastate dataset build` or `curate`.
    input: PathBuf,
    /// Folder for the histograms (default: beside the table, named <stem>-hs.png, ...).
    #[arg(long, value_name = "DIR")]
    png: Option<PathBuf>,
    /// Write no histograms.
    #[arg(long)]
    no_png: bool,
    /// Replace existing histograms.
    #[arg(long)]
    force: bool,
}

#[derive(Debug, clap::Args)]
struct CurateArgs {
    /// Annotated recordings (with /sea_state/estimate), or folders of them.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    #[command(flatten)]
    common: Common,
    /// Pick a labelled window when |Hs estimate − Hs| / Hs exceeds this.
    #[arg(long, default_value_t = 0.2)]
    hs_error: f64,
    /// Pick a labelled window when |Tp estimate − Tp| / Tp exceeds this.
    #[arg(long, default_value_t = 0.1)]
    tp_error: f64,
    /// Do not pick labelled windows for a wrong sector alone.
    #[arg(long)]
    ignore_sector: bool,
    /// Pick an unlabelled window when its largest sector probability is below this.
    #[arg(long, default_value_t = 0.5)]
    max_probability: f64,
    /// Keep only the N worst picks.
    #[arg(long, value_name = "N")]
    limit: Option<usize>,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    match &args.command {
        Command::Build(a) => run_build(a),
        Command::Stats(a) => run_stats(a),
        Command::Curate(a) => run_curate(a),
        Command::Merge(a) => run_merge(a),
    }
}

fn options(c: &Common, keep_unlabelled: bool, balance_sectors: bool) -> anyhow::Result<BuildOptions> {
    let channels = c
        .channels
        .split(',')
        .map(Channel::parse)
        .collect::<Result<Vec<_>, _>>()?;
    let mut seen = std::collections::BTreeSet::new();
    if let Some(d) = channels.iter().find(|ch| !seen.insert(**ch)) {
        bail!("--channels: {} is named twice", d.name());
    }
    let filters = Filters {
        sea_states: c
            .sea_state
            .as_deref()
            .map(|s| parse_set("--sea-state", s, 1, 4))
            .transpose()?,
        hs_m: c.hs.as_deref().map(|s| parse_range("--hs", s)).transpose()?,
        tp_s: c.tp.as_deref().map(|s| parse_range("--tp", s)).transpose()?,
        sectors: c
            .sector
            .as_deref()
            .map(|s| parse_set("--sector", s, 1, 12))
            .transpose()?,
        origin: c.origin.as_deref().map(Origin::parse).transpose()?,
    };
    Ok(BuildOptions {
        source: SourceOptions {
            topic: c.topic.clone(),
            channels,
            fuse: c.fuse,
        },
        window: WindowOptions {
            spec: WindowSpec::new(c.window, c.stride.unwrap_or(c.window), c.rate)?,
            keep_unlabelled,
        },
        filters,
        dedup: !c.keep_duplicates,
        balance_sectors,
        split: SplitFractions::parse(&c.split).context("--split")?,
        seed: c.seed,
        jobs: c
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .max(1),
        force: c.force,
        shard: c.shard.as_deref().map(Shard::parse).transpose()?,
    })
}

/// The inputs of the command line, folders expanded, and of them the share of `opts.shard`.
fn inputs(given: &[PathBuf], opts: &BuildOptions) -> anyhow::Result<Vec<PathBuf>> {
    Ok(super::shard(
        super::expand(given)?,
        opts.shard.unwrap_or(Shard::ALL),
    ))
}

/// Says what happened to one input, as it finishes: an error for a fault of the file, a
/// warning for a policy skip (no label, too short) and for what reading found.
fn tell(o: &FileOutcome) {
    let p = o.path.display();
    let with_remedy = |s: &seastate::dataset::Skip| match super::remedy::of_skip(s) {
        Some(r) => format!("{} ({r})", s.message()),
        None => s.message(),
    };
    match &o.skip {
        Some(s) if s.is_error() => eprintln!("seastate: error: {p}: {}", with_remedy(s)),
        Some(s) => super::warn(&format!("{p}: skipped: {}", with_remedy(s))),
        None => {}
    }
    for w in &o.warnings {
        super::warn(&format!("{p}: {w}"));
    }
}

fn list(c: &seastate::dataset::Counts) -> String {
    c.iter()
        .map(|(k, v)| format!("{v} {k}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The summary lines (or with `json` one object) and the exit code (1 when an input failed).
fn summarise(s: &BuildSummary, what: &str, json: bool) -> ExitCode {
    let failed = s.failed();
    let code = if failed > 0 {
        eprintln!("seastate: {failed} of {} recordings failed", s.outcomes.len());
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    };
    if json {
        let failures: Vec<serde_json::Value> = s
            .outcomes
            .iter()
            .filter_map(|o| {
                o.skip
                    .as_ref()
                    .filter(|k| k.is_error())
                    .map(|k| serde_json::json!({ "input": o.path, "error": k.message() }))
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "output": s.output,
                "bytes": s.bytes,
                "metadata": s.metadata,
                "failed": failures,
            })
        );
        return code;
    }
    let m = &s.metadata;
    let splits: Vec<String> = m.rows_by_split.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!(
        "{}: {} {what} of {} cases from {} recordings ({}); {} channels × {} samples at {} Hz; {}",
        s.output.display(),
        m.rows,
        m.cases,
        m.sources,
        splits.join(", "),
        m.channels.len(),
        m.window_samples,
        m.sample_rate_hz,
        if s.bytes >= 1_000_000 {
            format!("{:.1} MB", s.bytes as f64 / 1e6)
        } else {
            format!("{:.1} kB", s.bytes as f64 / 1e3)
        }
    );
    if !m.skipped.is_empty() {
        println!(
            "skipped {} recordings: {}",
            m.skipped.values().sum::<usize>(),
            list(&m.skipped)
        );
    }
    if !m.dropped_windows.is_empty() {
        println!("windows left out: {}", list(&m.dropped_windows));
    }
    if m.fused_on_the_fly > 0 {
        println!("fused on the fly: {} recordings", m.fused_on_the_fly);
    }
    code
}

/// Runs a batch with a progress bar; `body` gets the per-file callback.
fn with_progress<T>(n: usize, what: &str, body: impl FnOnce(&(dyn Fn(&FileOutcome) + Sync)) -> T) -> T {
    let bar = super::progress(n as u64, what);
    if n < 2 {
        bar.finish_and_clear();
    }
    let on_file = |o: &FileOutcome| {
        bar.suspend(|| tell(o));
        bar.inc(1);
    };
    let r = body(&on_file);
    bar.finish_and_clear();
    r
}

fn run_build(a: &BuildArgs) -> anyhow::Result<ExitCode> {
    let opts = options(&a.common, a.keep_unlabelled, a.balance_sectors)?;
    let inputs = inputs(&a.inputs, &opts)?;
    let summary = with_progress(inputs.len(), "dataset", |on_file| {
        build_dataset(&inputs, &a.common.output, &opts, on_file)
    })?;
    Ok(summarise(&summary, "windows", a.common.json))
}

fn run_curate(a: &CurateArgs) -> anyhow::Result<ExitCode> {
    for (name, v) in [("--hs-error", a.hs_error), ("--tp-error", a.tp_error)] {
        if !(v > 0.0 && v.is_finite()) {
            bail!("{name} {v}: must be a positive fraction (0.2 for 20 %)");
        }
    }
    if !(0.0..=1.0).contains(&a.max_probability) {
        bail!("--max-probability {}: must lie in [0, 1]", a.max_probability);
    }
    let opts = CurateOptions {
        build: options(&a.common, true, false)?,
        criteria: Criteria {
            hs_rel: a.hs_error,
            tp_rel: a.tp_error,
            sector: !a.ignore_sector,
            max_probability: a.max_probability,
        },
        limit: a.limit,
    };
    let inputs = inputs(&a.inputs, &opts.build)?;
    let summary = with_progress(inputs.len(), "curate", |on_file| {
        curate(&inputs, &a.common.output, &opts, on_file)
    })?;
    if let Some(c) = summary.metadata.curation.as_ref().filter(|_| !a.common.json) {
        println!(
            "picked {} of {} estimates (|Hs error| > {} %, |Tp error| > {} %{}, or unlabelled with max probability < {})",
            c.picked,
            c.estimates,
            percent(a.hs_error),
            percent(a.tp_error),
            if a.ignore_sector { "" } else { ", wrong sector" },
            a.max_probability
        );
    }
    Ok(summarise(&summary, "picked windows", a.common.json))
}

/// A fraction in per cent to four significant digits, so that 1e-9 prints as 0.0000001 and
/// not with the binary rounding of 1e-9 × 100.
fn percent(fraction: f64) -> f64 {
    format!("{:.3e}", fraction * 100.0)
        .parse()
        .unwrap_or(fraction * 100.0)
}

fn run_merge(a: &MergeArgs) -> anyhow::Result<ExitCode> {
    let summary = merge_shards(&a.tables, &a.output, a.force)?;
    let what = if summary.metadata.curation.is_some() {
        "picked windows"
    } else {
        "windows"
    };
    Ok(summarise(&summary, what, a.json))
}

fn run_stats(a: &StatsArgs) -> anyhow::Result<ExitCode> {
    let t = table_stats(&a.input)?;
    println!("{}", a.input.display());
    if let Some(m) = &t.metadata {
        let get = |k: &str| m.get(k).map_or("?".to_string(), |v| v.to_string());
        println!(
            "channels {}, {} samples per window ({} s at {} Hz, stride {} s), split {} by case, seed {}",
            get("channels"),
            get("window_samples"),
            get("window_s"),
            get("sample_rate_hz"),
            get("stride_s"),
            m.pointer("/split/fractions")
                .map_or("?".into(), |v| v.to_string()),
            m.pointer("/split/seed").map_or("?".into(), |v| v.to_string()),
        );
        println!("normalisation (train): {}", get("normalisation"));
        println!(
            "skipped recordings: {}; windows left out: {}",
            get("skipped"),
            get("dropped_windows")
        );
    } else {
        println!(
            "no {} metadata: not written by seastate",
            seastate::dataset::table::METADATA_KEY
        );
    }
    print!("{}", t.report.to_text());
    match t.sha256_matches {
        Some(true) => println!("dataset_sha256 {} matches the content", t.sha256),
        Some(false) => println!(
            "dataset_sha256 does NOT match the content (recomputed {})",
            t.sha256
        ),
        None => println!("content sha256 {}", t.sha256),
    }
    if !a.no_png {
        let dir = a.png.clone().unwrap_or_else(|| {
            a.input
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
        });
        std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
        let stem = a
            .input
            .file_stem()
            .map_or("dataset".to_string(), |s| s.to_string_lossy().into_owned());
        let plots: Vec<_> = charts(&t.report, &t.rows)
            .into_iter()
            .map(|(name, chart)| (dir.join(format!("{stem}-{name}.png")), chart.draw().png()))
            .collect();
        seastate::output::write_files(&plots, a.force)?;
        for (path, _) in &plots {
            println!("histogram {}", path.display());
        }
    }
    let problems = t.report.problems();
    if !problems.is_empty() || t.sha256_matches == Some(false) {
        eprintln!(
            "seastate: error: {}: the dataset fails its checks",
            a.input.display()
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
