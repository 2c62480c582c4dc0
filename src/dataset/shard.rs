//! A build past one machine: `dataset build --shard K/N` (and `curate --shard K/N`) writes the
//! windows of its share of the inputs as a shard table, and [`merge_shards`] puts the N tables
//! together into the table one build of every input would have written — the same rows in the
//! same order, the same split and the same content hash. A shard cuts, filters and removes
//! repeats (steps that compose: doing them per shard and again over the union gives what one
//! pass gives); the steps that need every window — balancing the sectors, the split, the
//! normalisation, a curation's N worst — are the merge's.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::build::{finish, finish_curation, merge, BuildOptions, BuildSummary, InputTally};
use super::curate::Criteria;
use super::select::Filters;
use super::source::SourceOptions;
use super::table::{read_metadata, read_windows};
use super::window::{WindowOptions, WindowSpec};
use super::{Channel, Counts, DatasetError, SplitFractions, FORMAT_VERSION};
use crate::simulate::campaign::Shard;
use crate::simulate::output::VesselId;

/// What a shard table's metadata says of the build it belongs to.
#[derive(Debug, Clone, PartialEq, Deserialize)]
struct ShardMeta {
    format_version: u32,
    shard: Shard,
    channels: Vec<String>,
    window_s: f64,
    stride_s: f64,
    sample_rate_hz: f64,
    split: SplitMeta,
    filters: Filters,
    acceleration_topic: String,
    dedup: bool,
    balance_sectors: bool,
    keep_unlabelled: bool,
    curation: Option<CurationMeta>,
    // What its inputs came to.
    sources: usize,
    skipped: Counts,
    fused_on_the_fly: usize,
    vessels: Vec<VesselId>,
    dropped_windows: Counts,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
struct SplitMeta {
    seed: u64,
    fractions: SplitFractions,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
struct CurationMeta {
    criteria: Criteria,
    limit: Option<usize>,
    estimates: usize,
}

impl ShardMeta {
    fn of(path: &Path, meta: Option<serde_json::Value>) -> Result<Self, DatasetError> {
        let meta =
            meta.ok_or_else(|| DatasetError::table(path, "no seastate metadata: not a seastate dataset"))?;
        if meta.get("shard").is_none() {
            return Err(DatasetError::table(
                path,
                "not a shard table (its build was not sharded); only the shards of one build merge",
            ));
        }
        let m: ShardMeta =
            serde_json::from_value(meta).map_err(|e| DatasetError::table(path, format!("metadata: {e}")))?;
        if m.format_version != FORMAT_VERSION {
            return Err(DatasetError::table(
                path,
                format!(
                    "format_version {}: this version merges {FORMAT_VERSION}",
                    m.format_version
                ),
            ));
        }
        Ok(m)
    }

    /// The options of the build, field by field, to compare shards by.
    fn build_fields(&self) -> Vec<(&'static str, serde_json::Value)> {
        use serde_json::json;
        vec![
            ("channels", json!(self.channels)),
            ("window_s", json!(self.window_s)),
            ("stride_s", json!(self.stride_s)),
            ("sample_rate_hz", json!(self.sample_rate_hz)),
            ("split.seed", json!(self.split.seed)),
            (
                "split.fractions",
                json!([
                    self.split.fractions.train,
                    self.split.fractions.validation,
                    self.split.fractions.test
                ]),
            ),
            (
                "filters",
                serde_json::to_value(&self.filters).expect("filters serialise"),
            ),
            ("acceleration_topic", json!(self.acceleration_topic)),
            ("dedup", json!(self.dedup)),
            ("balance_sectors", json!(self.balance_sectors)),
            ("keep_unlabelled", json!(self.keep_unlabelled)),
            (
                "curation",
                json!(self.curation.as_ref().map(|c| (
                    serde_json::to_value(c.criteria).expect("criteria serialise"),
                    c.limit
                ))),
            ),
            ("shard.n", json!(self.shard.n)),
        ]
    }

    /// The build's options (filters included: applying them again changes nothing).
    fn options(&self, force: bool) -> Result<BuildOptions, DatasetError> {
        Ok(BuildOptions {
            source: SourceOptions {
                topic: self.acceleration_topic.clone(),
                channels: self
                    .channels
                    .iter()
                    .map(|c| Channel::parse(c))
                    .collect::<Result<_, _>>()?,
                fuse: false,
            },
            window: WindowOptions {
                spec: WindowSpec::new(self.window_s, self.stride_s, self.sample_rate_hz)?,
                keep_unlabelled: self.keep_unlabelled,
            },
            filters: self.filters.clone(),
            dedup: self.dedup,
            balance_sectors: self.balance_sectors,
            split: self.split.fractions,
            seed: self.split.seed,
            jobs: 1,
            force,
            shard: None,
        })
    }
}

/// Puts the shard tables of one build (every K of N once, in any order) into `output`: the
/// table that build would have written from all its inputs at once.
pub fn merge_shards(tables: &[PathBuf], output: &Path, force: bool) -> Result<BuildSummary, DatasetError> {
    crate::output::check_target(output, force)?;
    crate::output::check_targets(
        tables.iter().map(PathBuf::as_path),
        tables.first().map(|t| (output, t.as_path())),
    )?;
    let mut metas: Vec<(PathBuf, ShardMeta)> = Vec::with_capacity(tables.len());
    for path in tables {
        metas.push((path.clone(), ShardMeta::of(path, read_metadata(path)?)?));
    }
    let Some((first_path, first)) = metas.first().cloned() else {
        return Err(DatasetError::Options("no shard tables to merge".into()));
    };
    let reference = first.build_fields();
    for (path, m) in &metas[1..] {
        for ((name, want), (_, got)) in reference.iter().zip(m.build_fields()) {
            if *want != got {
                return Err(DatasetError::table(
                    path,
                    format!(
                        "not a shard of the same build as {}: {name} is {got}, there {want}",
                        first_path.display()
                    ),
                ));
            }
        }
    }
    let n = first.shard.n;
    for k in 1..=n {
        let holders: Vec<&PathBuf> = metas
            .iter()
            .filter(|(_, m)| m.shard.k == k)
            .map(|(p, _)| p)
            .collect();
        match holders.as_slice() {
            [_] => {}
            [] => {
                return Err(DatasetError::Options(format!(
                    "shard {k}/{n} is missing: the {} tables given hold {}",
                    metas.len(),
                    metas
                        .iter()
                        .map(|(_, m)| format!("{}/{n}", m.shard.k))
                        .collect::<Vec<_>>()
                        .join(", ")
                )))
            }
            [a, b, ..] => {
                return Err(DatasetError::Options(format!(
                    "shard {k}/{n} is given twice: {} and {}",
                    a.display(),
                    b.display()
                )))
            }
        }
    }
    let opts = first.options(force)?;
    let channels: Vec<&str> = first.channels.iter().map(String::as_str).collect();
    let mut windows = Vec::new();
    let mut inputs = InputTally::default();
    let mut dropped = Counts::new();
    let mut estimates = 0;
    for (path, m) in &metas {
        let (w, _) = read_windows(path, &channels)?;
        windows.extend(w);
        inputs.add(&InputTally {
            sources: m.sources,
            skipped: m.skipped.clone(),
            fused: m.fused_on_the_fly,
            vessels: m.vessels.clone(),
        });
        merge(&mut dropped, &m.dropped_windows);
        estimates += m.curation.as_ref().map_or(0, |c| c.estimates);
    }
    match &first.curation {
        None => finish(windows, &inputs, dropped, output, &opts, None),
        Some(c) => finish_curation(
            windows,
            estimates,
            &inputs,
            dropped,
            output,
            &opts,
            (c.criteria, c.limit),
        ),
    }
}
