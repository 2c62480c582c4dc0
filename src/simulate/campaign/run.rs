//! Running a campaign: its cases (or one shard's) on the worker pool into one folder, each
//! case isolated from the others' failures and panics, resumable after a stop (a finished
//! case's file is verified and kept), and the manifest written last as the record of what
//! completed.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use super::{CampaignError, CampaignSpec, ManifestRow, Shard};
use crate::output::OutputError;
use crate::recording::WriterOptions;
use crate::simulate::case::VesselModel;
use crate::simulate::output::{recorded_summary, simulate_to_file};

/// How a campaign is run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The share of the cases this run simulates (default: all, 1/1).
    pub shard: Shard,
    /// Worker threads (default: 1; the command line gives all cores).
    pub jobs: usize,
    /// Wall-clock start of every case's record \[ns since 1970\], overriding the cases' own.
    pub epoch_ns: Option<u64>,
    /// Simulate cases again whose files exist, and replace a complete campaign's manifest.
    pub force: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            shard: Shard { k: 1, n: 1 },
            jobs: 1,
            epoch_ns: None,
            force: false,
        }
    }
}

/// Why a campaign could not run (a failed case is not this: it is a row of the manifest).
#[derive(Debug, thiserror::Error)]
pub enum CampaignRunError {
    /// The campaign itself is not valid.
    #[error(transparent)]
    Campaign(#[from] CampaignError),
    /// The folder above the output folder does not exist.
    #[error("{dir}: output folder {parent} does not exist")]
    NoParent {
        /// The output folder.
        dir: PathBuf,
        /// The missing folder above it.
        parent: PathBuf,
    },
    /// The output folder cannot be created.
    #[error("{dir}: cannot create the output folder: {source}")]
    Folder {
        /// The output folder.
        dir: PathBuf,
        /// What the file system said.
        #[source]
        source: std::io::Error,
    },
    /// The manifest is there: this campaign (or shard) already completed.
    #[error("{0}: already exists: the campaign is complete")]
    Complete(PathBuf),
    /// The manifest could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// What a campaign run did.
#[derive(Debug, Clone)]
pub struct CampaignRun {
    /// One row per case of the run, in case order (failed cases say why).
    pub rows: Vec<ManifestRow>,
    /// Whether the run stopped because the disk was full.
    pub disk_full: bool,
    /// Cases it did not start because the disk was full: failed rows that say so
    /// ([`NOT_STARTED`]).
    pub not_started: usize,
    /// Cases whose files were already complete and were kept.
    pub kept: usize,
    /// The manifest written.
    pub manifest: PathBuf,
    /// Temporary files of an earlier run that was stopped, removed before this one.
    pub removed: Vec<PathBuf>,
}

impl CampaignRun {
    /// Cases that failed.
    pub fn failed(&self) -> usize {
        self.rows.iter().filter(|r| r.status != "ok").count()
    }
}

/// The manifest of `shard` of a campaign in `dir`: `manifest.csv`, or `manifest-K-of-N.csv`.
pub fn manifest_path(dir: &Path, shard: Shard) -> PathBuf {
    if shard.n == 1 {
        dir.join("manifest.csv")
    } else {
        dir.join(format!("manifest-{}-of-{}.csv", shard.k, shard.n))
    }
}

/// Simulates the cases of `spec` that `opts.shard` holds with `model`, one MCAP file per case
/// in `dir`, then writes the manifest. `on_case` hears of each case as it finishes.
///
/// Case files are renamed into place without an fsync each (24 000 of them cost a fifth of a
/// campaign); the manifest, written and flushed last, is the record of what completed. They
/// are written with zstd level 1 in 512-KiB chunks: on these JSON chunks level 1 is both faster
/// than the default 3 and a few per cent smaller, and 512 KiB fits its window, so zstd never
/// compresses from a wrapped buffer (docs/performance.md).
pub fn run_campaign(
    spec: &CampaignSpec,
    model: &VesselModel,
    dir: &Path,
    opts: &RunOptions,
    on_case: &(dyn Fn(&ManifestRow) + Sync),
) -> Result<CampaignRun, CampaignRunError> {
    spec.validate()?;
    if let Some(parent) = dir.parent() {
        if !parent.as_os_str().is_empty() && !parent.is_dir() {
            return Err(CampaignRunError::NoParent {
                dir: dir.to_path_buf(),
                parent: parent.to_path_buf(),
            });
        }
    }
    std::fs::create_dir_all(dir).map_err(|source| CampaignRunError::Folder {
        dir: dir.to_path_buf(),
        source,
    })?;
    let manifest = manifest_path(dir, opts.shard);
    if manifest.exists() && !opts.force {
        return Err(CampaignRunError::Complete(manifest));
    }
    let removed = crate::output::remove_stale_temps(dir);
    let indices = spec.cases_of(opts.shard);
    let writer = WriterOptions {
        sync: false,
        compression_level: 1,
        chunk_size: 512 << 10,
        ..WriterOptions::stage("simulate").force(opts.force)
    };
    let kept = AtomicUsize::new(0);
    let outcomes = crate::batch::pool_until(
        indices.len(),
        opts.jobs,
        || Some(()),
        |_, k| {
            let outcome = campaign_case(spec, indices[k], opts.epoch_ns, dir, model, &writer, &kept);
            on_case(&outcome.row);
            outcome
        },
        |k, p| {
            let row = ManifestRow::failed(
                indices[k],
                "",
                "",
                0,
                &format!("case {}: internal error: {p}", indices[k]),
            );
            on_case(&row);
            row.into()
        },
        |o| o.disk_full,
    );
    let disk_full = outcomes.iter().flatten().any(|o| o.disk_full);
    let left = outcomes.iter().filter(|o| o.is_none()).count();
    let rows: Vec<ManifestRow> = outcomes
        .into_iter()
        .zip(&indices)
        .map(|(o, &index)| o.map_or_else(|| not_started(index), |o| o.row))
        .collect();
    let mut text = String::from(ManifestRow::HEADER);
    text.push('\n');
    for r in &rows {
        text.push_str(&r.to_csv());
        text.push('\n');
    }
    crate::output::write_file(&manifest, text.as_bytes(), opts.force)?;
    Ok(CampaignRun {
        rows,
        disk_full,
        not_started: left,
        kept: kept.into_inner(),
        manifest,
        removed,
    })
}

/// The error of a case a campaign did not start because an earlier one found the disk full.
const NOT_STARTED: &str = "not simulated: the campaign stopped when the disk was full";

/// The manifest row of case `index`, not started ([`NOT_STARTED`]).
fn not_started(index: usize) -> ManifestRow {
    ManifestRow::failed(index, "", "", 0, NOT_STARTED)
}

/// A case's manifest row, and whether its file could not be written for a full disk.
struct CaseOutcome {
    row: ManifestRow,
    disk_full: bool,
}

impl From<ManifestRow> for CaseOutcome {
    /// A row that says nothing of the disk.
    fn from(row: ManifestRow) -> Self {
        Self {
            row,
            disk_full: false,
        }
    }
}

/// One case of a campaign: kept when its file is already there, whole and of this case (a run
/// that was stopped and is resumed), else simulated.
fn campaign_case(
    spec: &CampaignSpec,
    index: usize,
    epoch_ns: Option<u64>,
    dir: &Path,
    model: &VesselModel,
    writer: &WriterOptions,
    kept: &AtomicUsize,
) -> CaseOutcome {
    let mut case = match spec.case(index) {
        Ok(c) => c,
        Err(e) => return ManifestRow::failed(index, "", "", 0, &e.to_string()).into(),
    };
    if let Some(e) = epoch_ns {
        case.epoch_ns = e;
    }
    let file = format!("{}.mcap", case.id);
    let path = dir.join(&file);
    if path.exists() && !writer.force {
        let row = match recorded_summary(&path, &case) {
            Ok(summary) => {
                kept.fetch_add(1, Ordering::Relaxed);
                ManifestRow::ok(index, &file, &case, &summary)
            }
            Err(why) => ManifestRow::failed(
                index,
                &file,
                &case.id,
                case.seed,
                &format!("{}: already exists and {why}; not replaced", path.display()),
            ),
        };
        return row.into();
    }
    match simulate_to_file(model, &case, &path, writer) {
        Ok(summary) => ManifestRow::ok(index, &file, &case, &summary).into(),
        Err(e) => CaseOutcome {
            row: ManifestRow::failed(index, &file, &case.id, case.seed, &e.to_string()),
            disk_full: e.exhausts_storage(),
        },
    }
}
