//! Batches: recordings read one at a time per core, only their windows kept, then the selection,
//! the split and the statistics over all windows, and the table written. The same for curation
//! from annotated recordings.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::simulate::campaign::Shard;

use super::curate::{judge, worst, Criteria};
use super::select::{apply_filters, balance_sectors, dedup, Filters};
use super::source::{self, SourceOptions};
use super::split::assign_splits;
use super::stats::{normalisation, ChannelStats};
use super::table::{content_sha256, write_table};
use super::window::{
    match_label, resampled_segments, window_at, LabelMatch, WindowOptions, WindowSpec, ANTI_ALIAS_FRACTION,
    ANTI_ALIAS_ORDER, DROP_NON_FINITE, DROP_STRADDLES,
};
use super::Channel;
use super::{
    count, order_and_number, Counts, DatasetError, Skip, Split, SplitFractions, Window, FORMAT_VERSION,
};

/// Runs `work` on every input on the tool's worker pool ([`crate::batch::for_each`]); `done` is
/// called as each finishes (from its worker). An input whose work panics gets
/// `panicked(input, message)` as its result and the others go on. Results come back in input
/// order.
pub fn for_each_file<R: Send>(
    inputs: &[PathBuf],
    jobs: usize,
    work: impl Fn(&Path) -> R + Sync,
    panicked: impl Fn(&Path, String) -> R + Sync,
    done: impl Fn(&Path, &R) + Sync,
) -> Vec<R> {
    crate::batch::for_each(
        inputs.len(),
        jobs,
        |k| {
            let r = work(&inputs[k]);
            done(&inputs[k], &r);
            r
        },
        |k, p| {
            let r = panicked(&inputs[k], p);
            done(&inputs[k], &r);
            r
        },
    )
}

/// Refuses, before any work, a table that exists (unless `force`) or would replace one of the
/// recordings it is made from.
fn check_output(inputs: &[PathBuf], output: &Path, force: bool) -> Result<(), DatasetError> {
    crate::output::check_target(output, force)?;
    crate::output::check_targets(
        inputs.iter().map(PathBuf::as_path),
        inputs.first().map(|i| (output, i.as_path())),
    )?;
    Ok(())
}

/// What became of one input.
#[derive(Debug, Clone, PartialEq)]
pub struct FileOutcome {
    /// The input as given.
    pub path: PathBuf,
    /// Windows it gave (before the dataset-wide selection).
    pub windows: usize,
    /// Windows of it cut but not kept (a label change inside, a NaN sample, ...), by reason.
    pub dropped: Counts,
    /// Why it gave no window, when it was skipped.
    pub skip: Option<Skip>,
    /// Its acceleration was fused in memory (`--fuse`).
    pub fused: bool,
    /// The vessel it was simulated with, where it says.
    pub vessel: Option<crate::simulate::output::VesselId>,
    /// What reading it found that a person should hear: samples out of order or repeated,
    /// fusion's warnings, a truncated or damaged file.
    pub warnings: Vec<String>,
}

impl FileOutcome {
    fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            windows: 0,
            dropped: Counts::new(),
            skip: None,
            fused: false,
            vessel: None,
            warnings: Vec::new(),
        }
    }

    /// An input whose reading panicked: skipped as unreadable, with the panic's message.
    fn panicked(path: &Path, message: String) -> Self {
        Self {
            skip: Some(Skip::Unreadable(format!("internal error: {message}"))),
            ..Self::new(path)
        }
    }
}

/// Options of [`build_dataset`].
#[derive(Debug, Clone, PartialEq)]
pub struct BuildOptions {
    /// What each recording is read for (default: the six accelerations of
    /// `/co/acceleration`, no fusion).
    pub source: SourceOptions,
    /// How windows are cut (default: 40-s windows at 20 Hz side by side, unlabelled recordings
    /// skipped).
    pub window: WindowOptions,
    /// Which windows to keep by label and origin (default: no filter).
    pub filters: Filters,
    /// Drop windows whose samples repeat an earlier window's.
    /// Default: true (off with `--keep-duplicates`).
    pub dedup: bool,
    /// Bring every sector down to the smallest sector's window count by dropping whole cases
    /// (default: false).
    pub balance_sectors: bool,
    /// Fractions of the cases for train, validation and test (default: 0.7, 0.2, 0.1).
    pub split: SplitFractions,
    /// Seed of the split and of balancing (default: 0).
    pub seed: u64,
    /// Worker threads reading the inputs (default: the cores available).
    pub jobs: usize,
    /// Replace an existing output file (default: false).
    pub force: bool,
    /// The inputs are shard K of N of a larger build: the table keeps its windows for
    /// [`super::shard::merge_shards`], which balances and splits them with the other shards'
    /// (the steps that need every window), so a shard table has no split.
    /// Default: none, the whole build.
    pub shard: Option<Shard>,
}

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            source: SourceOptions::default(),
            window: WindowOptions {
                spec: WindowSpec::default(),
                keep_unlabelled: false,
            },
            filters: Filters::default(),
            dedup: true,
            balance_sectors: false,
            split: SplitFractions::default(),
            seed: 0,
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            force: false,
            shard: None,
        }
    }
}

/// How the table was split, as its metadata says.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SplitInfo {
    /// Seed of the split's draw.
    pub seed: u64,
    /// Fractions of the cases for train, validation and test.
    pub fractions: SplitFractions,
    /// What the split keeps together on one side: always `case`.
    pub by: &'static str,
    /// The fields cases are stratified by: `sector` and `sea_state`.
    pub stratify: [&'static str; 2],
}

/// How the sources were brought to the table's rate, as its metadata says.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResamplingInfo {
    /// The anti-alias low-pass: a Butterworth run forwards and backwards (zero phase).
    pub anti_alias: &'static str,
    /// Order of the Butterworth ([`ANTI_ALIAS_ORDER`]).
    pub order: usize,
    /// Cut-off as a fraction of the table's rate ([`ANTI_ALIAS_FRACTION`]: 8 Hz at 20 Hz).
    pub cutoff_fraction_of_rate: f64,
    /// What a source at a whole multiple of the rate gets: `decimate` (every M-th sample).
    pub whole_multiple: &'static str,
    /// What a faster source at another rate gets: Catmull–Rom interpolation after the filter.
    pub other_rates: &'static str,
    /// What a source slower than the rate gets: `refused`.
    pub slower_sources: &'static str,
}

impl Default for ResamplingInfo {
    fn default() -> Self {
        Self {
            anti_alias: "butterworth, zero phase (forwards and backwards)",
            order: ANTI_ALIAS_ORDER,
            cutoff_fraction_of_rate: ANTI_ALIAS_FRACTION,
            whole_multiple: "decimate",
            other_rates: "catmull-rom interpolation after the anti-alias filter",
            slower_sources: "refused",
        }
    }
}

/// The metadata JSON stored with the table (docs/dataset.md).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metadata {
    /// Version of the table layout and of this JSON ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// The signal columns, in order (`--channels`).
    pub channels: Vec<String>,
    /// Unit of each numeric column by name (`m/s^2`, `rad/s^2`, `rad/s`, `m`, `s`, `deg`, `ns`, `Hz`).
    pub units: BTreeMap<String, String>,
    /// Window length \[s\].
    pub window_s: f64,
    /// Step from one window's start to the next \[s\].
    pub stride_s: f64,
    /// The table's sample rate \[Hz\].
    pub sample_rate_hz: f64,
    /// N: samples per window and channel (window length × rate).
    pub window_samples: usize,
    /// How the cases were split.
    pub split: SplitInfo,
    /// Per channel, the mean and population standard deviation over the training rows only; a
    /// channel is absent when there is no training row (as in a shard's table).
    pub normalisation: BTreeMap<String, ChannelStats>,
    /// Input files given.
    pub sources: usize,
    /// Input files that gave no windows, by reason.
    pub skipped: Counts,
    /// The filters in force (`hs_m`/`tp_s` as [min, max], an open side written as `null`).
    pub filters: Filters,
    /// SHA-256 of the content, row by row in table order ([`content_sha256`]).
    pub dataset_sha256: String,
    /// Version of the seastate crate that wrote the table.
    pub seastate_version: String,
    /// Rows of the table.
    pub rows: usize,
    /// Rows per split by name (`train`, `validation`, `test`; `none` for rows without one).
    pub rows_by_split: BTreeMap<String, usize>,
    /// Distinct case ids among the rows.
    pub cases: usize,
    /// The `seastate.BodyAcceleration` topic the windows were cut from (`--topic`).
    pub acceleration_topic: String,
    /// Recordings fused in memory (`--fuse`).
    pub fused_on_the_fly: usize,
    /// The vessels the recordings that gave windows were simulated with (none for lab
    /// recordings): a model trained on the table is a model of these.
    pub vessels: Vec<crate::simulate::output::VesselId>,
    /// How the sources were brought to the table's rate.
    pub resampling: ResamplingInfo,
    /// Windows cut but not kept, by reason.
    pub dropped_windows: Counts,
    /// Windows repeating an earlier window's samples were dropped.
    pub dedup: bool,
    /// The sectors were balanced to the smallest sector's window count (`--balance-sectors`).
    pub balance_sectors: bool,
    /// Windows without a label were kept (`--keep-unlabelled`; always so in a curated table).
    pub keep_unlabelled: bool,
    /// What curation did, in a curated table.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curation: Option<CurationInfo>,
    /// Set in a shard's table, which `dataset merge` completes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
}

/// What curation did, as a curated table's metadata says.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct CurationInfo {
    /// When a window was picked.
    pub criteria: Criteria,
    /// At most this many picks were kept, the worst first (`--limit`); `None`: all of them.
    pub limit: Option<usize>,
    /// Estimates read from the inputs.
    pub estimates: usize,
    /// Windows picked, after the limit and before filters and de-duplication.
    pub picked: usize,
    /// The models whose estimates were picked, as `name sha256`, sorted, each once.
    pub models: Vec<String>,
}

/// What a build did.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildSummary {
    /// The table written.
    pub output: PathBuf,
    /// Size of the table \[bytes\].
    pub bytes: u64,
    /// The metadata the table holds.
    pub metadata: Metadata,
    /// Per input, in input order.
    pub outcomes: Vec<FileOutcome>,
}

impl BuildSummary {
    /// Inputs skipped for a fault of their own (not by policy).
    pub fn failed(&self) -> usize {
        self.outcomes
            .iter()
            .filter(|o| o.skip.as_ref().is_some_and(Skip::is_error))
            .count()
    }
}

/// What the inputs of a build came to, as the metadata counts them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InputTally {
    /// Input files given.
    pub sources: usize,
    /// Input files that gave no windows, by reason.
    pub skipped: Counts,
    /// Recordings fused in memory.
    pub fused: usize,
    /// The vessels of the recordings that gave windows, sorted, each once.
    pub vessels: Vec<crate::simulate::output::VesselId>,
}

impl InputTally {
    /// The tally of one set of inputs from their outcomes.
    pub fn of(outcomes: &[FileOutcome]) -> Self {
        let mut skipped = Counts::new();
        for o in outcomes {
            if let Some(s) = &o.skip {
                count(&mut skipped, &s.reason(), 1);
            }
        }
        let mut t = Self {
            sources: outcomes.len(),
            skipped,
            fused: outcomes.iter().filter(|o| o.fused).count(),
            vessels: outcomes
                .iter()
                .filter(|o| o.windows > 0)
                .filter_map(|o| o.vessel.clone())
                .collect(),
        };
        t.vessels.sort();
        t.vessels.dedup();
        t
    }

    /// The tally of two sets of inputs together.
    pub fn add(&mut self, other: &InputTally) {
        self.sources += other.sources;
        merge(&mut self.skipped, &other.skipped);
        self.fused += other.fused;
        self.vessels.extend(other.vessels.iter().cloned());
        self.vessels.sort();
        self.vessels.dedup();
    }
}

fn metadata(opts: &BuildOptions, windows: &[Window], inputs: &InputTally, dropped: Counts) -> Metadata {
    let names = Channel::names(&opts.source.channels);
    let mut units: BTreeMap<String, String> = [
        ("hs_m", "m"),
        ("tp_s", "s"),
        ("direction_deg", "deg"),
        ("window_start_s", "s"),
        ("window_start_ns", "ns"),
        ("sample_rate_hz", "Hz"),
        ("source_rate_hz", "Hz"),
    ]
    .iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect();
    for c in &opts.source.channels {
        units.insert(c.name().into(), c.unit().into());
    }
    let mut rows_by_split = BTreeMap::new();
    for w in windows {
        *rows_by_split
            .entry(w.split.map_or("none", Split::name).to_string())
            .or_insert(0) += 1;
    }
    let mut cases: Vec<&str> = windows.iter().map(|w| w.case_id.as_str()).collect();
    cases.dedup();
    let spec = &opts.window.spec;
    Metadata {
        format_version: FORMAT_VERSION,
        channels: names.iter().map(|s| s.to_string()).collect(),
        units,
        window_s: spec.window_s,
        stride_s: spec.stride_s,
        sample_rate_hz: spec.rate_hz,
        window_samples: spec.samples(),
        split: SplitInfo {
            seed: opts.seed,
            fractions: opts.split,
            by: "case",
            stratify: ["sector", "sea_state"],
        },
        normalisation: normalisation(windows, &names),
        sources: inputs.sources,
        skipped: inputs.skipped.clone(),
        filters: opts.filters.clone(),
        dataset_sha256: content_sha256(windows),
        seastate_version: env!("CARGO_PKG_VERSION").to_string(),
        rows: windows.len(),
        rows_by_split,
        cases: cases.len(),
        acceleration_topic: opts.source.topic.clone(),
        fused_on_the_fly: inputs.fused,
        vessels: inputs.vessels.clone(),
        resampling: ResamplingInfo::default(),
        dropped_windows: dropped,
        dedup: opts.dedup,
        balance_sectors: opts.balance_sectors,
        keep_unlabelled: opts.window.keep_unlabelled,
        curation: None,
        shard: opts.shard,
    }
}

/// Reads one recording and cuts its windows.
fn windows_of_file(path: &Path, opts: &BuildOptions) -> (Vec<Window>, FileOutcome) {
    let mut outcome = FileOutcome::new(path);
    let result = source::open(path).and_then(|rec| {
        // A recording without a label topic is skipped before its signal is read.
        if !opts.window.keep_unlabelled && !rec.has_topic(source::TRUTH) {
            return Err(Skip::NoLabel.with_damage(&rec));
        }
        source::read(&rec, &opts.source)
            .and_then(|src| {
                outcome.fused = src.fused;
                outcome.vessel = src.vessel.clone();
                outcome.warnings = src.warnings;
                super::window::windows_of(&src.data, &opts.window)
            })
            .map_err(|skip| skip.with_damage(&rec))
    });
    match result {
        Ok(w) => {
            outcome.windows = w.windows.len();
            outcome.dropped = w.dropped;
            outcome.warnings.extend(w.warnings);
            (w.windows, outcome)
        }
        Err(skip) => {
            outcome.skip = Some(skip);
            (Vec::new(), outcome)
        }
    }
}

pub(crate) fn merge(into: &mut Counts, from: &Counts) {
    for (k, v) in from {
        count(into, k, *v);
    }
}

/// The selection, split and statistics over every window, then the table. A shard's table
/// stops before the steps that need every window of the build (balancing, the split).
pub(crate) fn finish(
    mut windows: Vec<Window>,
    inputs: &InputTally,
    mut dropped: Counts,
    output: &Path,
    opts: &BuildOptions,
    curation: Option<CurationInfo>,
) -> Result<BuildSummary, DatasetError> {
    order_and_number(&mut windows);
    // A curated shard keeps its N worst picks as they are: filtering or removing repeats
    // before the merge's own N worst would let a pick the whole build leaves out take a place.
    if opts.shard.is_none() || curation.is_none() {
        windows = apply_filters(windows, &opts.filters, &mut dropped);
        if opts.dedup {
            windows = dedup(windows, &mut dropped);
        }
    }
    if opts.balance_sectors && opts.shard.is_none() {
        windows = balance_sectors(windows, opts.seed, &mut dropped);
    }
    if windows.is_empty() && opts.shard.is_none() {
        let skipped: Vec<&str> = inputs.skipped.keys().map(String::as_str).collect();
        return Err(DatasetError::Empty(format!(
            "{} inputs; skipped: {}; windows dropped: {}",
            inputs.sources,
            if skipped.is_empty() {
                "none".to_string()
            } else {
                skipped.join("; ")
            },
            if dropped.is_empty() {
                "none".to_string()
            } else {
                dropped
                    .iter()
                    .map(|(k, v)| format!("{v} {k}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        )));
    }
    if opts.shard.is_none() {
        assign_splits(&mut windows, &opts.split, opts.seed);
    }
    let mut meta = metadata(opts, &windows, inputs, dropped);
    meta.curation = curation;
    let json = serde_json::to_string(&meta).expect("metadata serialises");
    let names = Channel::names(&opts.source.channels);
    let bytes = write_table(output, &windows, &names, &json, opts.force)?;
    Ok(BuildSummary {
        output: output.to_path_buf(),
        bytes,
        metadata: meta,
        outcomes: Vec::new(),
    })
}

/// The windows dropped while reading each input, together.
fn dropped_of(outcomes: &[FileOutcome]) -> Counts {
    let mut dropped = Counts::new();
    for o in outcomes {
        merge(&mut dropped, &o.dropped);
    }
    dropped
}

/// Builds a dataset from `inputs` into the Parquet file `output`. Each input that gives no
/// window is reported in its outcome (and counted in the metadata's `skipped`); the rest go on.
/// `on_file` hears of each input as it finishes. Memory: the windows, not the recordings.
pub fn build_dataset(
    inputs: &[PathBuf],
    output: &Path,
    opts: &BuildOptions,
    on_file: &(dyn Fn(&FileOutcome) + Sync),
) -> Result<BuildSummary, DatasetError> {
    check_output(inputs, output, opts.force)?;
    let results = for_each_file(
        inputs,
        opts.jobs,
        |p| windows_of_file(p, opts),
        |p, message| (Vec::new(), FileOutcome::panicked(p, message)),
        |_, r| on_file(&r.1),
    );
    let mut windows = Vec::new();
    let mut outcomes = Vec::with_capacity(results.len());
    for (w, o) in results {
        windows.extend(w);
        outcomes.push(o);
    }
    let mut summary = finish(
        windows,
        &InputTally::of(&outcomes),
        dropped_of(&outcomes),
        output,
        opts,
        None,
    )?;
    summary.outcomes = outcomes;
    Ok(summary)
}

/// Options of [`curate`] beyond those of a build (whose filters, split and seed apply too).
#[derive(Debug, Clone, PartialEq)]
pub struct CurateOptions {
    /// Reading, windowing, filters, de-duplication, split and seed, as for a build; unlabelled
    /// windows are always kept.
    pub build: BuildOptions,
    /// When a window is picked (defaults: [`Criteria::default`]).
    pub criteria: Criteria,
    /// Keep only the N worst picks.
    pub limit: Option<usize>,
}

/// Windows dropped in curation because the estimate's window is not a dataset window.
pub const DROP_WINDOW_LENGTH: &str = "estimate window length differs from the dataset's";
/// Windows dropped in curation because no gap-free stretch of the acceleration holds the
/// estimate's window.
pub const DROP_NOT_IN_SIGNAL: &str = "estimate window not covered by the acceleration";

/// The picked windows of one annotated recording, with the number of estimates it had.
fn picks_of_file(path: &Path, opts: &CurateOptions) -> (Vec<Window>, usize, FileOutcome) {
    let mut outcome = FileOutcome::new(path);
    let mut n_estimates = 0;
    let result = source::open(path).and_then(|rec| {
        (|| -> Result<Vec<Window>, Skip> {
            let estimates = source::estimates(&rec)?;
            n_estimates = estimates.len();
            let src = source::read(&rec, &opts.build.source)?;
            outcome.fused = src.fused;
            outcome.vessel = src.vessel.clone();
            outcome.warnings = src.warnings;
            let spec = opts.build.window.spec;
            let (segs, source_hz, _) = resampled_segments(&src.data.series, spec.rate_hz)?;
            let half = (0.5e9 / spec.rate_hz) as i64;
            let n = spec.samples();
            let mut out = Vec::new();
            for e in &estimates {
                let (start, end) = (e.window_start.nanos() as i64, e.window_end.nanos() as i64);
                if !spec.fits_estimate_window(start, end) {
                    count(&mut outcome.dropped, DROP_WINDOW_LENGTH, 1);
                    continue;
                }
                let label = match match_label(&src.data.labels, start, end) {
                    LabelMatch::Within(l) => Some(l.clone()),
                    LabelMatch::Straddles => {
                        count(&mut outcome.dropped, DROP_STRADDLES, 1);
                        continue;
                    }
                    LabelMatch::Outside => None,
                };
                let Some(trace) = judge(e, label.as_ref(), &opts.criteria) else {
                    continue;
                };
                // The resampled samples from the window's start, in one gap-free segment.
                let found = segs.iter().find_map(|s| {
                    let i = s.t_ns.partition_point(|&t| t < start - half);
                    (i + n <= s.len() && (s.t_ns[i] - start).abs() <= half).then_some((s, i))
                });
                let Some((seg, i)) = found else {
                    count(&mut outcome.dropped, DROP_NOT_IN_SIGNAL, 1);
                    continue;
                };
                match window_at(&src.data, seg, i, &spec, source_hz, label) {
                    Some(mut w) => {
                        w.estimate = Some(trace);
                        out.push(w);
                    }
                    None => count(&mut outcome.dropped, DROP_NON_FINITE, 1),
                }
            }
            Ok(out)
        })()
        .map_err(|skip| skip.with_damage(&rec))
    });
    match result {
        Ok(w) => {
            outcome.windows = w.len();
            (w, n_estimates, outcome)
        }
        Err(skip) => {
            outcome.skip = Some(skip);
            (Vec::new(), n_estimates, outcome)
        }
    }
}

/// From annotated recordings, the windows where the estimate disagrees with the label (or,
/// unlabelled, where the model is least sure), in the table layout of a dataset, with the
/// estimate's columns added.
pub fn curate(
    inputs: &[PathBuf],
    output: &Path,
    opts: &CurateOptions,
    on_file: &(dyn Fn(&FileOutcome) + Sync),
) -> Result<BuildSummary, DatasetError> {
    check_output(inputs, output, opts.build.force)?;
    let results = for_each_file(
        inputs,
        opts.build.jobs,
        |p| picks_of_file(p, opts),
        |p, message| (Vec::new(), 0, FileOutcome::panicked(p, message)),
        |_, r| on_file(&r.2),
    );
    let mut windows = Vec::new();
    let mut outcomes = Vec::new();
    let mut estimates = 0;
    for (w, n, o) in results {
        windows.extend(w);
        estimates += n;
        outcomes.push(o);
    }
    let build = BuildOptions {
        window: WindowOptions {
            keep_unlabelled: true,
            ..opts.build.window
        },
        ..opts.build.clone()
    };
    let mut summary = finish_curation(
        windows,
        estimates,
        &InputTally::of(&outcomes),
        dropped_of(&outcomes),
        output,
        &build,
        (opts.criteria, opts.limit),
    )?;
    summary.outcomes = outcomes;
    Ok(summary)
}

/// The N worst picks (in the tables' canonical order, so that ties fall the same way however
/// the inputs were grouped), what curation did, then [`finish`].
pub(crate) fn finish_curation(
    mut windows: Vec<Window>,
    estimates: usize,
    inputs: &InputTally,
    dropped: Counts,
    output: &Path,
    build: &BuildOptions,
    (criteria, limit): (Criteria, Option<usize>),
) -> Result<BuildSummary, DatasetError> {
    order_and_number(&mut windows);
    let windows = worst(windows, |w| w.estimate.as_ref().map_or(0.0, |e| e.score), limit);
    let mut models: Vec<String> = windows
        .iter()
        .filter_map(|w| {
            w.estimate
                .as_ref()
                .map(|e| format!("{} {}", e.model, e.model_sha256))
        })
        .collect();
    models.sort();
    models.dedup();
    let info = CurationInfo {
        criteria,
        limit,
        estimates,
        picked: windows.len(),
        models,
    };
    finish(windows, inputs, dropped, output, build, Some(info))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn a_panicking_input_is_that_input_s_result_and_the_others_go_on() {
        let inputs: Vec<PathBuf> = ["a.mcap", "bad.mcap", "c.mcap"]
            .iter()
            .map(PathBuf::from)
            .collect();
        let done = Mutex::new(Vec::new());
        let results = for_each_file(
            &inputs,
            2,
            |p| {
                if p.ends_with("bad.mcap") {
                    panic!("broken reader");
                }
                Ok(p.display().to_string())
            },
            |p, message| Err(format!("{}: {message}", p.display())),
            |p, _| done.lock().unwrap().push(p.to_path_buf()),
        );
        assert_eq!(
            results,
            vec![
                Ok("a.mcap".to_string()),
                Err("bad.mcap: broken reader".to_string()),
                Ok("c.mcap".to_string())
            ]
        );
        assert_eq!(done.into_inner().unwrap().len(), 3);
    }
}
