//! Parquet adapter of the dataset stage, through polars: windows into a table (one row group per
//! batch of rows, so the columnar copy never holds more than a batch), the metadata JSON under
//! the key-value metadata key [`METADATA_KEY`], and the table read back.

use std::fs::File;
use std::path::Path;

use polars::prelude::*;
use polars_parquet::write::schema_to_metadata_key;
use sha2::{Digest, Sha256};

use super::{kind_name, DatasetError, Window, SECTORS};
use crate::output::OutputFile;

/// Parquet key-value metadata key of the dataset's metadata JSON.
pub const METADATA_KEY: &str = "seastate.dataset";

/// Rows per row group: about 10 MB of signals with three 800-sample channels.
const ROWS_PER_GROUP: usize = 1024;

/// The SHA-256 of a table's content, row by row in table order: the window id, the split and
/// each label field, then every signal's samples as little-endian f32. The same content gives
/// the same value whatever the Parquet encoding; docs/dataset.md gives the byte layout.
#[derive(Default)]
pub struct ContentHash(Sha256);

impl ContentHash {
    /// Takes one row. Nulls hash as the byte 0 (a present value is the byte 1 and its bytes).
    #[allow(clippy::too_many_arguments)]
    pub fn row(
        &mut self,
        window_id: &str,
        split: Option<&str>,
        hs_m: Option<f64>,
        tp_s: Option<f64>,
        direction_deg: Option<f64>,
        sector: Option<u8>,
        signals: &[&[f32]],
    ) {
        let h = &mut self.0;
        h.update((window_id.len() as u64).to_le_bytes());
        h.update(window_id.as_bytes());
        let s = split.unwrap_or("");
        h.update((s.len() as u64).to_le_bytes());
        h.update(s.as_bytes());
        for v in [hs_m, tp_s, direction_deg] {
            match v {
                Some(v) => {
                    h.update([1]);
                    h.update(v.to_le_bytes());
                }
                None => h.update([0]),
            }
        }
        match sector {
            Some(s) => h.update([1, s]),
            None => h.update([0]),
        }
        for sig in signals {
            h.update((sig.len() as u64).to_le_bytes());
            for x in *sig {
                h.update(x.to_le_bytes());
            }
        }
    }

    /// Takes one window, as its row is written.
    pub fn window(&mut self, w: &Window) {
        let l = w.label.as_ref();
        let signals: Vec<&[f32]> = w.signals.iter().map(Vec::as_slice).collect();
        self.row(
            &w.id(),
            w.split.map(|s| s.name()),
            l.map(|l| l.hs_m),
            l.map(|l| l.tp_s),
            l.map(|l| l.direction_deg),
            l.map(|l| l.sector),
            &signals,
        );
    }

    /// The digest as lowercase hex.
    pub fn hex(self) -> String {
        self.0.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// The content hash of windows in the order given.
pub fn content_sha256(windows: &[Window]) -> String {
    let mut h = ContentHash::default();
    for w in windows {
        h.window(w);
    }
    h.hex()
}

fn list_f32<'a>(
    name: &str,
    n: usize,
    rows: impl Iterator<Item = Option<&'a [f32]>>,
    values: usize,
) -> Column {
    let mut b = ListPrimitiveChunkedBuilder::<Float32Type>::new(name.into(), n, values, DataType::Float32);
    for r in rows {
        b.append_opt_slice(r);
    }
    b.finish().into_series().into_column()
}

/// The columns of a batch of windows (docs/dataset.md lists them).
fn frame(windows: &[Window], channels: &[&str], estimates: bool) -> PolarsResult<DataFrame> {
    let n = windows.len();
    let label = |f: &dyn Fn(&super::Label) -> f64| -> Vec<Option<f64>> {
        windows.iter().map(|w| w.label.as_ref().map(f)).collect()
    };
    let onehots: Vec<Option<[f32; SECTORS]>> = windows
        .iter()
        .map(|w| w.label.as_ref().map(|l| l.sector_onehot()))
        .collect();
    let mut cols = vec![
        Column::new(
            "window_id".into(),
            windows.iter().map(Window::id).collect::<Vec<_>>(),
        ),
        Column::new(
            "source_file".into(),
            windows.iter().map(|w| w.source_file.as_str()).collect::<Vec<_>>(),
        ),
        Column::new(
            "case_id".into(),
            windows.iter().map(|w| w.case_id.as_str()).collect::<Vec<_>>(),
        ),
        Column::new(
            "origin".into(),
            windows.iter().map(|w| w.origin.name()).collect::<Vec<_>>(),
        ),
        Column::new(
            "kind".into(),
            windows
                .iter()
                .map(|w| w.label.as_ref().map(|l| kind_name(l.kind)))
                .collect::<Vec<_>>(),
        ),
        Column::new(
            "spectrum".into(),
            windows
                .iter()
                .map(|w| w.label.as_ref().map(|l| l.spectrum.as_str()))
                .collect::<Vec<_>>(),
        ),
        Column::new("seed".into(), windows.iter().map(|w| w.seed).collect::<Vec<_>>()),
        Column::new(
            "sea_state".into(),
            windows
                .iter()
                .map(|w| w.label.as_ref().and_then(|l| l.sea_state))
                .collect::<Vec<_>>(),
        ),
        Column::new("hs_m".into(), label(&|l| l.hs_m)),
        Column::new("tp_s".into(), label(&|l| l.tp_s)),
        Column::new("direction_deg".into(), label(&|l| l.direction_deg)),
        Column::new(
            "sector".into(),
            windows.iter().map(|w| w.sector()).collect::<Vec<_>>(),
        ),
        list_f32(
            "sector_onehot",
            n,
            onehots.iter().map(|o| o.as_ref().map(|v| &v[..])),
            n * SECTORS,
        ),
        Column::new(
            "window_start_s".into(),
            windows.iter().map(|w| w.start_s).collect::<Vec<_>>(),
        ),
        Column::new(
            "window_start_ns".into(),
            windows.iter().map(|w| w.start_ns).collect::<Vec<_>>(),
        ),
        Column::new(
            "sample_rate_hz".into(),
            windows.iter().map(|w| w.sample_rate_hz).collect::<Vec<_>>(),
        ),
        Column::new(
            "split".into(),
            windows
                .iter()
                .map(|w| w.split.map(|s| s.name()))
                .collect::<Vec<_>>(),
        ),
    ];
    for (k, name) in channels.iter().enumerate() {
        let values = windows.first().map_or(0, |w| w.signals[k].len()) * n;
        cols.push(list_f32(
            name,
            n,
            windows.iter().map(|w| Some(w.signals[k].as_slice())),
            values,
        ));
    }
    cols.push(Column::new(
        "source_rate_hz".into(),
        windows.iter().map(|w| w.source_rate_hz).collect::<Vec<_>>(),
    ));
    if estimates {
        let est = |f: &dyn Fn(&super::EstimateTrace) -> f64| -> Vec<Option<f64>> {
            windows.iter().map(|w| w.estimate.as_ref().map(f)).collect()
        };
        let text = |f: &dyn Fn(&super::EstimateTrace) -> &str| -> Vec<Option<String>> {
            windows
                .iter()
                .map(|w| w.estimate.as_ref().map(|e| f(e).to_string()))
                .collect()
        };
        cols.extend([
            Column::new("estimate_hs_m".into(), est(&|e| e.hs_m)),
            Column::new("estimate_tp_s".into(), est(&|e| e.tp_s)),
            Column::new(
                "estimate_sector".into(),
                windows
                    .iter()
                    .map(|w| w.estimate.as_ref().map(|e| e.sector))
                    .collect::<Vec<_>>(),
            ),
            Column::new("estimate_max_probability".into(), est(&|e| e.max_probability)),
            Column::new("estimate_entropy".into(), est(&|e| e.entropy)),
            Column::new("pick_reasons".into(), text(&|e| &e.reasons)),
            Column::new("pick_score".into(), est(&|e| e.score)),
            Column::new("model_name".into(), text(&|e| &e.model)),
            Column::new("model_sha256".into(), text(&|e| &e.model_sha256)),
        ]);
    }
    DataFrame::new(n, cols)
}

/// The Arrow schema stored beside the table (`ARROW:schema`), which Arrow readers follow: with
/// plain `utf8` strings and `list` lists instead of the string views and large lists polars
/// holds in memory, so pyarrow reads the contract's types (`string`, `list<float>`) and its
/// compute kernels take them. The Parquet columns are the same either way.
fn plain_arrow_schema(schema: &Schema) -> ArrowSchema {
    fn plain(dtype: ArrowDataType) -> ArrowDataType {
        match dtype {
            ArrowDataType::Utf8View | ArrowDataType::LargeUtf8 => ArrowDataType::Utf8,
            ArrowDataType::LargeList(f) | ArrowDataType::List(f) => {
                let f = *f;
                ArrowDataType::List(Box::new(ArrowField::new(
                    f.name.clone(),
                    plain(f.dtype),
                    f.is_nullable,
                )))
            }
            other => other,
        }
    }
    schema
        .to_arrow(CompatLevel::newest())
        .iter_values()
        .map(|f| {
            let f = ArrowField::new(f.name.clone(), plain(f.dtype.clone()), f.is_nullable);
            (f.name.clone(), f)
        })
        .collect()
}

/// Writes `windows` (all of one channel layout) with `metadata` (JSON) to `target`, atomically.
pub fn write_table(
    target: &Path,
    windows: &[Window],
    channels: &[&str],
    metadata: &str,
    force: bool,
) -> Result<u64, DatasetError> {
    let fail = |e: &dyn std::fmt::Display| DatasetError::table(target, format!("cannot write: {e}"));
    let mut file = OutputFile::create(target, force)?;
    let estimates = windows.iter().any(|w| w.estimate.is_some());
    let schema = frame(&windows[..windows.len().min(1)], channels, estimates)
        .map_err(|e| fail(&e))?
        .schema()
        .as_ref()
        .clone();
    let mut writer = ParquetWriter::new(&mut file)
        .with_compression(ParquetCompression::Zstd(None))
        .with_key_value_metadata(Some(KeyValueMetadata::Static(vec![
            schema_to_metadata_key(&plain_arrow_schema(&schema)),
            polars_parquet::parquet::metadata::KeyValue {
                key: METADATA_KEY.to_string(),
                value: Some(metadata.to_string()),
            },
        ])))
        .batched(&schema)
        .map_err(|e| fail(&e))?;
    for batch in windows.chunks(ROWS_PER_GROUP) {
        let df = frame(batch, channels, estimates).map_err(|e| fail(&e))?;
        writer.write_batch(&df).map_err(|e| fail(&e))?;
    }
    let size = writer.finish().map_err(|e| fail(&e))?;
    drop(writer);
    file.finish()?;
    Ok(size)
}

/// Reads a table and its metadata JSON (None when the file has no `seastate.dataset` key).
pub fn read_table(path: &Path) -> Result<(DataFrame, Option<serde_json::Value>), DatasetError> {
    let mut reader = parquet_reader(path)?;
    let meta = metadata_json(&mut reader, path)?;
    let df = reader
        .finish()
        .map_err(|e| DatasetError::table(path, format!("cannot read as Parquet: {e}")))?;
    Ok((df, meta))
}

/// A table's metadata JSON alone, from the Parquet footer (the rows are not read).
pub fn read_metadata(path: &Path) -> Result<Option<serde_json::Value>, DatasetError> {
    metadata_json(&mut parquet_reader(path)?, path)
}

fn parquet_reader(path: &Path) -> Result<ParquetReader<File>, DatasetError> {
    let file = File::open(path).map_err(|e| DatasetError::table(path, format!("cannot open: {e}")))?;
    Ok(ParquetReader::new(file))
}

fn metadata_json(
    reader: &mut ParquetReader<File>,
    path: &Path,
) -> Result<Option<serde_json::Value>, DatasetError> {
    let text = reader
        .get_metadata()
        .map_err(|e| DatasetError::table(path, format!("cannot read as Parquet: {e}")))?
        .key_value_metadata()
        .as_ref()
        .and_then(|kv| kv.iter().find(|k| k.key == METADATA_KEY))
        .and_then(|k| k.value.clone());
    text.map(|text| {
        serde_json::from_str(&text)
            .map_err(|e| DatasetError::table(path, format!("metadata {METADATA_KEY} is not valid JSON: {e}")))
    })
    .transpose()
}

/// A column by name, with a one-line error naming the file when it is missing or mistyped.
pub fn column<'a>(df: &'a DataFrame, path: &Path, name: &str) -> Result<&'a Column, DatasetError> {
    df.column(name)
        .map_err(|_| DatasetError::table(path, format!("no column {name}; is this a seastate dataset?")))
}

/// The error for a column `name` of the wrong type, naming the file.
pub fn mistyped(path: &Path, name: &str, e: PolarsError) -> DatasetError {
    DatasetError::table(path, format!("column {name}: {e}"))
}

/// What `stats` reads from a table.
#[derive(Debug, Clone, PartialEq)]
pub struct TableStats {
    /// The fields of each row that the report needs, in table order.
    pub rows: Vec<super::stats::StatRow>,
    /// The report of the rows.
    pub report: super::stats::Report,
    /// The table's `seastate.dataset` metadata JSON; `None` when it has none.
    pub metadata: Option<serde_json::Value>,
    /// The content hash recomputed from the table ([`content_sha256`]).
    pub sha256: String,
    /// Whether `sha256` equals the metadata's `dataset_sha256`; `None` when it has none.
    pub sha256_matches: Option<bool>,
}

fn strings(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<Option<String>>, DatasetError> {
    Ok(column(df, path, name)?
        .str()
        .map_err(|e| mistyped(path, name, e))?
        .iter()
        .map(|s| s.map(str::to_string))
        .collect())
}

fn floats(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<Option<f64>>, DatasetError> {
    Ok(column(df, path, name)?
        .f64()
        .map_err(|e| mistyped(path, name, e))?
        .iter()
        .collect())
}

fn bytes(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<Option<u8>>, DatasetError> {
    Ok(column(df, path, name)?
        .u8()
        .map_err(|e| mistyped(path, name, e))?
        .iter()
        .collect())
}

/// The rows of a list<f32> column, each as its samples (None for a null list).
fn lists(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<Option<Vec<f32>>>, DatasetError> {
    let ca = column(df, path, name)?
        .list()
        .map_err(|e| mistyped(path, name, e))?;
    ca.amortized_iter()
        .map(|s| match s {
            None => Ok(None),
            Some(s) => Ok(Some(
                s.as_ref()
                    .f32()
                    .map_err(|e| mistyped(path, name, e))?
                    .iter()
                    .map(|x| x.unwrap_or(f32::NAN))
                    .collect(),
            )),
        })
        .collect()
}

fn uints(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<Option<u64>>, DatasetError> {
    Ok(column(df, path, name)?
        .u64()
        .map_err(|e| mistyped(path, name, e))?
        .iter()
        .collect())
}

fn ints(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<Option<i64>>, DatasetError> {
    Ok(column(df, path, name)?
        .i64()
        .map_err(|e| mistyped(path, name, e))?
        .iter()
        .collect())
}

/// The windows of a table written by [`write_table`], as they were written (their signal
/// columns `channels`, their labels, splits and, in a curated table, estimates), with the
/// metadata JSON. A label's validity is not stored: it reads as the window's start.
pub fn read_windows(
    path: &Path,
    channels: &[&str],
) -> Result<(Vec<Window>, Option<serde_json::Value>), DatasetError> {
    use super::{EstimateTrace, Label, Origin, Split};
    use crate::messages::SeaKind;
    let (df, metadata) = read_table(path)?;
    let ids = strings(&df, path, "window_id")?;
    let files = strings(&df, path, "source_file")?;
    let cases = strings(&df, path, "case_id")?;
    let origins = strings(&df, path, "origin")?;
    let kinds = strings(&df, path, "kind")?;
    let spectra = strings(&df, path, "spectrum")?;
    let seeds = uints(&df, path, "seed")?;
    let sea_states = bytes(&df, path, "sea_state")?;
    let (hs, tp, dir) = (
        floats(&df, path, "hs_m")?,
        floats(&df, path, "tp_s")?,
        floats(&df, path, "direction_deg")?,
    );
    let sectors = bytes(&df, path, "sector")?;
    let starts_s = floats(&df, path, "window_start_s")?;
    let starts_ns = ints(&df, path, "window_start_ns")?;
    let rates = floats(&df, path, "sample_rate_hz")?;
    let source_rates = floats(&df, path, "source_rate_hz")?;
    let splits = strings(&df, path, "split")?;
    let signals = channels
        .iter()
        .map(|c| lists(&df, path, c))
        .collect::<Result<Vec<_>, _>>()?;
    let curated = df.column("pick_score").is_ok();
    let estimates = if curated {
        Some((
            floats(&df, path, "estimate_hs_m")?,
            floats(&df, path, "estimate_tp_s")?,
            bytes(&df, path, "estimate_sector")?,
            floats(&df, path, "estimate_max_probability")?,
            floats(&df, path, "estimate_entropy")?,
            strings(&df, path, "pick_reasons")?,
            floats(&df, path, "pick_score")?,
            strings(&df, path, "model_name")?,
            strings(&df, path, "model_sha256")?,
        ))
    } else {
        None
    };
    let mut out = Vec::with_capacity(df.height());
    for r in 0..df.height() {
        let id = ids[r].clone().unwrap_or_default();
        let bad = |what: &str| DatasetError::table(path, format!("row {r} ({id}): {what}"));
        let k = id
            .rsplit_once('#')
            .and_then(|(_, k)| k.parse().ok())
            .ok_or_else(|| bad("window_id is not CASE#K"))?;
        let origin = match origins[r].as_deref() {
            Some("simulation") => Origin::Simulation,
            Some("lab") => Origin::Lab,
            other => return Err(bad(&format!("origin {other:?} is not simulation or lab"))),
        };
        let start_ns = starts_ns[r].ok_or_else(|| bad("window_start_ns is null"))?;
        let label = match (hs[r], tp[r], sectors[r]) {
            (Some(hs_m), Some(tp_s), Some(sector)) => Some(Label {
                hs_m,
                tp_s,
                direction_deg: dir[r].unwrap_or(f64::NAN),
                sector,
                sea_state: sea_states[r],
                kind: match kinds[r].as_deref() {
                    Some("regular") => SeaKind::Regular,
                    Some("irregular") => SeaKind::Irregular,
                    other => return Err(bad(&format!("kind {other:?} is not regular or irregular"))),
                },
                spectrum: spectra[r].clone().unwrap_or_default(),
                seed: seeds[r],
                origin,
                valid_from_ns: start_ns,
                valid_to_ns: start_ns,
            }),
            _ => None,
        };
        let split = match splits[r].as_deref() {
            None => None,
            Some(name) => Some(
                Split::ALL
                    .into_iter()
                    .find(|s| s.name() == name)
                    .ok_or_else(|| bad(&format!("split {name:?}")))?,
            ),
        };
        let signals = channels
            .iter()
            .zip(&signals)
            .map(|(c, col)| col[r].clone().ok_or_else(|| bad(&format!("column {c} is null"))))
            .collect::<Result<Vec<_>, _>>()?;
        let estimate = estimates.as_ref().and_then(|e| {
            Some(EstimateTrace {
                hs_m: e.0[r]?,
                tp_s: e.1[r]?,
                sector: e.2[r]?,
                max_probability: e.3[r]?,
                entropy: e.4[r]?,
                reasons: e.5[r].clone()?,
                score: e.6[r]?,
                model: e.7[r].clone()?,
                model_sha256: e.8[r].clone()?,
            })
        });
        out.push(Window {
            source_file: files[r].clone().unwrap_or_default(),
            case_id: cases[r].clone().unwrap_or_default(),
            k,
            start_s: starts_s[r].unwrap_or(f64::NAN),
            start_ns,
            sample_rate_hz: rates[r].unwrap_or(f64::NAN),
            source_rate_hz: source_rates[r].unwrap_or(f64::NAN),
            origin,
            seed: seeds[r],
            label,
            signals,
            split,
            estimate,
        });
    }
    Ok((out, metadata))
}

/// Reads a table and checks it: counts, label ranges, non-finite values, list lengths, the
/// one-hot vectors, and the content hash against the metadata's.
pub fn table_stats(path: &Path) -> Result<TableStats, DatasetError> {
    use super::stats::{Report, SignalCheck, StatRow};
    let (df, metadata) = read_table(path)?;
    let channels: Vec<String> = match metadata
        .as_ref()
        .and_then(|m| m.get("channels"))
        .and_then(|c| c.as_array())
    {
        Some(c) => c.iter().filter_map(|v| v.as_str().map(str::to_string)).collect(),
        None => super::Channel::ALL
            .iter()
            .map(|c| c.name().to_string())
            .filter(|n| df.column(n).is_ok())
            .collect(),
    };
    let expected = metadata
        .as_ref()
        .and_then(|m| m.get("window_samples"))
        .and_then(|v| v.as_u64())
        .map(|v| v as usize);
    let ids = strings(&df, path, "window_id")?;
    let cases = strings(&df, path, "case_id")?;
    let split = strings(&df, path, "split")?;
    let origin = strings(&df, path, "origin")?;
    let hs = floats(&df, path, "hs_m")?;
    let tp = floats(&df, path, "tp_s")?;
    let dir = floats(&df, path, "direction_deg")?;
    let sector = bytes(&df, path, "sector")?;
    let sea_state = bytes(&df, path, "sea_state")?;
    let onehot = lists(&df, path, "sector_onehot")?;
    let signals: Vec<Vec<Option<Vec<f32>>>> = channels
        .iter()
        .map(|c| lists(&df, path, c))
        .collect::<Result<_, _>>()?;
    let n = df.height();
    let expected = expected.unwrap_or_else(|| {
        signals
            .first()
            .and_then(|s| s.first())
            .and_then(|r| r.as_ref())
            .map_or(0, Vec::len)
    });
    let mut checks: Vec<SignalCheck> = channels.iter().map(|c| SignalCheck::new(c)).collect();
    let mut hash = ContentHash::default();
    let mut rows = Vec::with_capacity(n);
    let empty: Vec<f32> = Vec::new();
    for i in 0..n {
        for (check, s) in checks.iter_mut().zip(&signals) {
            check.push(s[i].as_deref(), expected);
        }
        let sig: Vec<&[f32]> = signals
            .iter()
            .map(|s| s[i].as_deref().unwrap_or(&empty))
            .collect();
        hash.row(
            ids[i].as_deref().unwrap_or(""),
            split[i].as_deref(),
            hs[i],
            tp[i],
            dir[i],
            sector[i],
            &sig,
        );
        let onehot_ok = match (sector[i], &onehot[i]) {
            (Some(s), Some(v)) => {
                v.len() == SECTORS
                    && v.iter()
                        .enumerate()
                        .all(|(k, x)| *x == if k + 1 == usize::from(s) { 1.0 } else { 0.0 })
            }
            (None, None) => true,
            _ => false,
        };
        rows.push(StatRow {
            case_id: cases[i].clone().unwrap_or_default(),
            split: split[i].clone(),
            origin: origin[i].clone(),
            sector: sector[i],
            sea_state: sea_state[i],
            hs_m: hs[i],
            tp_s: tp[i],
            direction_deg: dir[i],
            onehot_ok,
        });
    }
    let sha256 = hash.hex();
    let sha256_matches = metadata
        .as_ref()
        .and_then(|m| m.get("dataset_sha256"))
        .and_then(|v| v.as_str())
        .map(|s| s == sha256);
    let report = Report::new(&rows, checks);
    Ok(TableStats {
        rows,
        report,
        metadata,
        sha256,
        sha256_matches,
    })
}

/// The label columns of one row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowLabel {
    /// Hs \[m\] (the wave height H for a regular wave).
    pub hs_m: f64,
    /// Tp \[s\] (the period for a regular wave).
    pub tp_s: f64,
    /// Relative direction the waves travel to \[deg\]; NaN when null.
    pub direction_deg: f64,
    /// Direction sector, 1..12.
    pub sector: u8,
    /// Table 3 sea state, when the label has one.
    pub sea_state: Option<u8>,
}

/// Labelled windows of one split, as `evaluate --dataset` scores them.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitWindows {
    /// The window id of each row read, in table order.
    pub window_ids: Vec<String>,
    /// The labels, in the same order.
    pub labels: Vec<RowLabel>,
    /// The channels read, in the order asked for.
    pub channels: Vec<String>,
    /// N: samples per window and channel.
    pub window_samples: usize,
    /// Laid out \[window\]\[channel\]\[sample\].
    pub signals: Vec<f32>,
    /// The table's `seastate.dataset` metadata.
    pub metadata: Option<serde_json::Value>,
}

impl SplitWindows {
    /// Number of windows.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether there is no window.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }
}

/// Reads the labelled rows of `split` (train, validation or test) with the signal columns
/// `channels`; every window must have `window_samples` samples per channel.
pub fn read_split(
    path: &Path,
    split: &str,
    channels: &[&str],
    window_samples: usize,
) -> Result<SplitWindows, DatasetError> {
    let (df, metadata) = read_table(path)?;
    let ids = strings(&df, path, "window_id")?;
    let splits = strings(&df, path, "split")?;
    let hs = floats(&df, path, "hs_m")?;
    let tp = floats(&df, path, "tp_s")?;
    let dir = floats(&df, path, "direction_deg")?;
    let sector = bytes(&df, path, "sector")?;
    let sea_state = bytes(&df, path, "sea_state")?;
    let signals = channels
        .iter()
        .map(|c| lists(&df, path, c))
        .collect::<Result<Vec<_>, _>>()?;
    let mut out = SplitWindows {
        window_ids: Vec::new(),
        labels: Vec::new(),
        channels: channels.iter().map(|c| c.to_string()).collect(),
        window_samples,
        signals: Vec::new(),
        metadata,
    };
    for r in 0..df.height() {
        if splits[r].as_deref() != Some(split) {
            continue;
        }
        let id = ids[r].clone().unwrap_or_default();
        let (Some(hs_m), Some(tp_s), Some(sector)) = (hs[r], tp[r], sector[r]) else {
            continue;
        };
        let label = RowLabel {
            hs_m,
            tp_s,
            direction_deg: dir[r].unwrap_or(f64::NAN),
            sector,
            sea_state: sea_state[r],
        };
        for (c, col) in channels.iter().zip(&signals) {
            let s = col[r]
                .as_ref()
                .ok_or_else(|| DatasetError::table(path, format!("row {r} ({id}): column {c} is null")))?;
            if s.len() != window_samples {
                return Err(DatasetError::table(
                    path,
                    format!(
                        "row {r} ({id}): column {c} has {} samples, the model wants {window_samples}",
                        s.len()
                    ),
                ));
            }
            out.signals.extend_from_slice(s);
        }
        out.window_ids.push(id);
        out.labels.push(label);
    }
    Ok(out)
}
