//! MCAP adapter of `convert`: one run (an IMU log and/or a Qualisys export, the rig, the wave
//! maker's settings) into one recording with `/imu/<id>`, `/qualisys/<body>`, `/vessel/pose` and
//! `/sea_state/truth`, and the attachments `rig.json` (for `fuse`), `lab-rig.json` (the rig file
//! as given) and `run.json` (the run, its sources, the clock alignment and warnings).

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::error::{ConvertError, Result};
use super::lab::{
    imu_streams, median_rate, plausibility, poses_from_columns, qualisys_messages, tdms_table,
    wave_maker_label, ImuStream, QualisysOut,
};
use super::qtm::{parse_qtm_6d, Qtm6d};
use super::rig::RigFile;
use super::runsheet::{QualisysClock, Run};
use super::table::{decode_text, parse_table, Table, TableOptions};
use super::tdms::parse_tdms;
use super::veristand::{parse_veristand, ABSOLUTE_TIME};
use crate::messages::{FrameTransform, Imu, PoseInFrame, QualisysBody, SeaState, TF_TOPIC};
use crate::recording::{RecordingError, RecordingWriter, WriterOptions};
use crate::simulate::imu::Rig;

/// An error converting one run, or exporting one recording.
#[derive(Debug, thiserror::Error)]
pub enum ConvertRunError {
    /// A lab log or QTM export cannot be read or used with the rig, a strict plausibility check
    /// failed, or the recording to export lacks what the format needs.
    #[error(transparent)]
    Read(#[from] ConvertError),
    /// The recording cannot be written (`convert`) or read (`export`).
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The exported file is refused (it exists without `--force`, or is the input) or cannot be
    /// written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
}

impl ConvertRunError {
    /// Whether the recording could not be written because the disk is full or the quota spent:
    /// every later run of a batch would fail the same way.
    pub fn exhausts_storage(&self) -> bool {
        match self {
            Self::Recording(e) => e.exhausts_storage(),
            Self::Output(e) => e.exhausts_storage(),
            Self::Read(_) => false,
        }
    }
}

/// The kind of an IMU log, from its name and first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LogFormat {
    /// NI TDMS (`.tdms`, or a file starting with the `TDSm` tag).
    Tdms,
    /// NI VeriStand text log (its header row names `Absolute Time`).
    Veristand,
    /// Generic delimited text laid out as the rig's `csv` says (`.csv`, or other text).
    Csv,
}

/// TDMS by extension; CSV by extension; otherwise a VeriStand text log when its header names
/// `Absolute Time`, else generic delimited text.
pub fn detect_format(path: &Path, bytes: &[u8]) -> LogFormat {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("tdms") => LogFormat::Tdms,
        Some("csv") => LogFormat::Csv,
        _ if bytes.starts_with(b"TDSm") => LogFormat::Tdms,
        _ => {
            let head = &bytes[..bytes.len().min(4096)];
            if decode_text(head)
                .lines()
                .next()
                .is_some_and(|l| l.contains(ABSOLUTE_TIME))
            {
                LogFormat::Veristand
            } else {
                LogFormat::Csv
            }
        }
    }
}

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|source| ConvertError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads an IMU (or DP) log into a table, as its format and the rig's layout say.
pub fn read_log(path: &Path, rig: &RigFile) -> Result<(LogFormat, Table)> {
    let bytes = read_bytes(path)?;
    let format = detect_format(path, &bytes);
    let table = match format {
        LogFormat::Tdms => {
            let file = parse_tdms(&bytes, path)?;
            let layout = rig.tdms.clone().unwrap_or_default();
            tdms_table(
                &file,
                layout.group.as_deref(),
                layout.time_channel.as_deref(),
                path,
            )?
        }
        LogFormat::Veristand => parse_veristand(&decode_text(&bytes), path)?,
        LogFormat::Csv => {
            let options = match &rig.csv {
                Some(c) => c.options().map_err(|problem| ConvertError::Format {
                    path: path.to_path_buf(),
                    problem: format!("rig {problem}"),
                })?,
                None => TableOptions::default(),
            };
            parse_table(&decode_text(&bytes), path, &options)?
        }
    };
    Ok((format, table))
}

/// How the Qualisys clock was put on the run's clock, for `run.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClockAlignment {
    /// How the capture was placed: QTM's `TIME_STAMP`, or the IMU log's start.
    pub method: QualisysClock,
    /// The run's `clock_offset_s` added to the Qualisys times \[s\].
    pub offset_s: f64,
    /// Where the QTM `Time` column's zero lies on the run's clock (the first frame lies at this
    /// plus its `Time`) [ns since the Unix epoch].
    pub qualisys_start_ns: i64,
    /// The first IMU sample [ns since the Unix epoch]; `None` when the run has no IMU samples.
    pub imu_start_ns: Option<i64>,
    /// Time both cover \[s\] (0 when they do not overlap: a warning says so).
    pub overlap_s: f64,
}

/// One source file of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Source {
    /// The file's path (a run sheet's paths joined to the sheet's folder).
    pub file: String,
    /// What it was read as: `tdms`, `veristand`, `csv` or `qtm-6d-tsv`.
    pub format: String,
    /// The file's size \[bytes\] (0 where it cannot be read).
    pub bytes: u64,
    /// Data rows read (QTM: frames).
    pub rows: usize,
}

/// What converting a run did: the `run.json` attachment and the summary's row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    /// The run's name (the run sheet's `run`, or the log's file stem).
    pub run: String,
    /// 1-based line of the run in the run sheet; `None` for a run given by `--imu`/`--qualisys`.
    pub sheet_line: Option<usize>,
    /// Every field of the run sheet's row, by column name (empty for a run given by flags).
    pub fields: std::collections::BTreeMap<String, String>,
    /// The IMU log and the QTM export read, in that order.
    pub sources: Vec<Source>,
    /// Per IMU: its id, the samples written and their median rate \[Hz\] (`None` under two distinct times).
    pub imu_samples: Vec<(String, usize, Option<f64>)>,
    /// Frames of the QTM export (0 without one).
    pub qualisys_frames: usize,
    /// Frames of the rig's body left out of `/vessel/pose` (untracked, or overflowing the pose).
    pub untracked_frames: usize,
    /// Messages on `/vessel/pose`.
    pub poses: usize,
    /// How the Qualisys capture was put on the IMU log's clock; `None` without a QTM export.
    pub clock: Option<ClockAlignment>,
    /// The `/sea_state/truth` label from the wave maker's settings; `None` for calm water.
    pub label: Option<SeaState>,
    /// Every warning of the run (readers, plausibility, clocks), one line each.
    pub warnings: Vec<String>,
}

/// Converts one run into `output`.
pub fn convert_run(
    run: &Run,
    rig: &RigFile,
    rig_file: &serde_json::Value,
    output: &Path,
    writer: &WriterOptions,
    strict: bool,
) -> std::result::Result<(PathBuf, RunReport), ConvertRunError> {
    let mut report = RunReport {
        run: run.id.clone(),
        sheet_line: (run.line > 0).then_some(run.line),
        fields: run.fields.clone(),
        sources: Vec::new(),
        imu_samples: Vec::new(),
        qualisys_frames: 0,
        untracked_frames: 0,
        poses: 0,
        clock: None,
        label: None,
        warnings: Vec::new(),
    };
    let mut imus: Vec<ImuStream> = Vec::new();
    let mut poses: Vec<PoseInFrame> = Vec::new();
    if let Some(path) = &run.imu_file {
        let (format, table) = read_log(path, rig)?;
        report
            .sources
            .push(source(path, format_name(format), table.rows()));
        report
            .warnings
            .extend(table.warnings.iter().map(|w| format!("{}: {w}", path.display())));
        if !rig.imus.is_empty() {
            let (s, w) = imu_streams(&table, rig, path)?;
            imus = s;
            report.warnings.extend(w);
        }
        if let Some(cols) = &rig.pose_columns {
            let (p, bad) = poses_from_columns(&table, cols, path)?;
            if bad > 0 {
                report.warnings.push(format!(
                    "/vessel/pose: {bad} rows with an empty pose value left out"
                ));
            }
            poses = p;
        }
    }
    let implausible = plausibility(&imus, &run.waves, run.waves_given);
    if strict {
        if let Some(first) = implausible.first() {
            return Err(ConvertError::Format {
                path: run
                    .imu_file
                    .clone()
                    .or_else(|| run.qualisys_file.clone())
                    .unwrap_or_else(|| PathBuf::from(&run.id)),
                problem: format!("{first} (refused by the strict plausibility checks)"),
            }
            .into());
        }
    }
    report.warnings.extend(implausible);
    let imu_start = imus.iter().filter_map(|s| s.t_ns.first().copied()).min();
    let mut qualisys = QualisysOut::default();
    if let Some(path) = &run.qualisys_file {
        let setup = rig.qualisys.as_ref().ok_or_else(|| ConvertError::Format {
            path: path.to_path_buf(),
            problem: "the rig has no \"qualisys\" section naming the body and its frame".into(),
        })?;
        let text = read_bytes(path)?;
        let qtm = parse_qtm_6d(&decode_text(&text), path)?;
        report.sources.push(source(path, "qtm-6d-tsv", qtm.len()));
        report
            .warnings
            .extend(qtm.warnings.iter().map(|w| format!("{}: {w}", path.display())));
        let start = qualisys_start(&qtm, run, setup.utc_offset_h, imu_start, path)?;
        qualisys = qualisys_messages(&qtm, setup, start, path)?;
        report.qualisys_frames = qtm.len();
        report.untracked_frames = qualisys.untracked;
        if qualisys.untracked > 0 {
            report.warnings.push(format!(
                "/qualisys/{}: {} untracked frames kept (flagged) and left out of /vessel/pose",
                setup.body, qualisys.untracked
            ));
        }
        if !poses.is_empty() {
            report.warnings.push(
                "both the log's pose columns and Qualisys give a pose: /vessel/pose is Qualisys'".into(),
            );
        }
        poses = std::mem::take(&mut qualisys.poses);
        // The capture spans its first to its last frame: `start` is where its Time column's
        // zero falls, and QTM's first frame need not be at Time 0.
        let at = |t_s: f64| {
            start
                .checked_add((t_s * 1e9) as i64)
                .ok_or_else(|| out_of_range(path))
        };
        let q_start = at(qtm.time_s.first().copied().unwrap_or(0.0))?;
        let q_end = at(qtm.time_s.last().copied().unwrap_or(0.0))?;
        let imu_end = imus.iter().filter_map(|s| s.t_ns.last().copied()).max();
        let overlap = match (imu_start, imu_end) {
            (Some(a), Some(b)) => {
                ((i128::from(b.min(q_end)) - i128::from(a.max(q_start))) as f64 * 1e-9).max(0.0)
            }
            _ => 0.0,
        };
        if imu_start.is_some() && overlap <= 0.0 {
            report.warnings.push(format!(
                "the Qualisys capture and the IMU log do not overlap in time ({}): check the clock offset",
                match run.qualisys_clock {
                    QualisysClock::TimeStamp => "QTM TIME_STAMP with the rig's qualisys.utc_offset_h",
                    QualisysClock::ImuStart => "shared start",
                }
            ));
        }
        report.clock = Some(ClockAlignment {
            method: run.qualisys_clock,
            offset_s: run.clock_offset_s,
            qualisys_start_ns: start,
            imu_start_ns: imu_start,
            overlap_s: overlap,
        });
    }
    for s in &imus {
        report
            .imu_samples
            .push((s.id.clone(), s.t_ns.len(), median_rate(&s.t_ns)));
    }
    report.poses = poses.len();
    let times = imus
        .iter()
        .flat_map(|s| s.t_ns.first().into_iter().chain(s.t_ns.last()))
        .copied()
        .chain(qualisys.raw.first().map(|r| r.0 as i64))
        .chain(qualisys.raw.last().map(|r| r.0 as i64))
        .chain(poses.first().map(|p| p.timestamp.nanos() as i64))
        .chain(poses.last().map(|p| p.timestamp.nanos() as i64));
    let (from, to) = times.fold((i64::MAX, i64::MIN), |(a, b), t| (a.min(t), b.max(t)));
    if from > to {
        return Err(ConvertError::Format {
            path: run
                .imu_file
                .clone()
                .or(run.qualisys_file.clone())
                .unwrap_or_default(),
            problem: "no samples to convert".into(),
        }
        .into());
    }
    report.label = wave_maker_label(&run.waves, from.max(0) as u64, to.max(0) as u64);
    let imu_rig = rig.imu_rig().map_err(|problem| ConvertError::Format {
        path: run.imu_file.clone().unwrap_or_default(),
        problem: format!("the rig's {problem}"),
    })?;
    let path = write_run(
        output,
        writer,
        &imu_rig,
        rig_file,
        &report,
        &imus,
        &qualisys.raw,
        &poses,
    )?;
    Ok((path, report))
}

fn format_name(f: LogFormat) -> &'static str {
    match f {
        LogFormat::Tdms => "tdms",
        LogFormat::Veristand => "veristand",
        LogFormat::Csv => "csv",
    }
}

fn source(path: &Path, format: &str, rows: usize) -> Source {
    Source {
        file: path.display().to_string(),
        format: format.into(),
        bytes: std::fs::metadata(path).map_or(0, |m| m.len()),
        rows,
    }
}

/// The time of the first Qualisys frame on the run's clock.
/// A capture whose times, with the clock offset, do not fit in i64 nanoseconds of UTC.
fn out_of_range(path: &Path) -> ConvertError {
    ConvertError::Format {
        path: path.to_path_buf(),
        problem:
            "the capture's times with the run's clock_offset_s lie beyond ±292 years of 1970: check the \
                  Time column and the clock offset"
                .into(),
    }
}

fn qualisys_start(
    qtm: &Qtm6d,
    run: &Run,
    utc_offset_h: f64,
    imu_start: Option<i64>,
    path: &Path,
) -> Result<i64> {
    let offset = (run.clock_offset_s * 1e9).round() as i64;
    let first = (qtm.time_s.first().copied().unwrap_or(0.0) * 1e9).round() as i64;
    match run.qualisys_clock {
        QualisysClock::TimeStamp => {
            let ts = qtm.time_stamp.as_ref().ok_or_else(|| ConvertError::Format {
                path: path.to_path_buf(),
                problem: "no usable TIME_STAMP header to place the capture in time; set qualisys_clock to imu-start \
                          in the run sheet"
                    .into(),
            })?;
            let utc = ts
                .local
                .unix_ns((utc_offset_h * 3600.0).round() as i32)
                .ok_or_else(|| ConvertError::Format {
                    path: path.to_path_buf(),
                    problem: format!("TIME_STAMP {:?} is out of range", ts.text),
                })?;
            utc.checked_add(offset)
                .and_then(|t| t.checked_sub(first))
                .ok_or_else(|| out_of_range(path))
        }
        QualisysClock::ImuStart => {
            let start = imu_start.ok_or_else(|| ConvertError::Format {
                path: path.to_path_buf(),
                problem: "qualisys_clock imu-start needs an IMU log in the same run".into(),
            })?;
            start
                .checked_add(offset)
                .and_then(|t| t.checked_sub(first))
                .ok_or_else(|| out_of_range(path))
        }
    }
}

/// One message to write, in time order.
enum Item<'a> {
    Label(&'a SeaState),
    Imu(usize, usize),
    Raw(&'a QualisysBody),
    Pose(&'a PoseInFrame),
}

#[allow(clippy::too_many_arguments)]
fn write_run(
    output: &Path,
    writer: &WriterOptions,
    rig: &Rig,
    rig_file: &serde_json::Value,
    report: &RunReport,
    imus: &[ImuStream],
    raw: &[(u64, QualisysBody)],
    poses: &[PoseInFrame],
) -> std::result::Result<PathBuf, RecordingError> {
    let mut w = RecordingWriter::create(output, writer)?;
    // What describes the run goes first, so a file cut short keeps it.
    if !rig.imus.is_empty() {
        w.attach_json("rig.json", 0, rig)?;
    }
    w.attach_json("lab-rig.json", 0, rig_file)?;
    w.attach_json("run.json", 0, report)?;
    let label_ch = w.channel::<SeaState>("/sea_state/truth")?;
    let imu_ch = imus
        .iter()
        .map(|s| w.channel::<Imu>(&format!("/imu/{}", s.id)))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let mut raw_ch = std::collections::BTreeMap::new();
    for (_, m) in raw {
        if !raw_ch.contains_key(&m.body) {
            raw_ch.insert(
                m.body.clone(),
                w.channel::<QualisysBody>(&format!("/qualisys/{}", m.body))?,
            );
        }
    }
    let pose_ch = (!poses.is_empty())
        .then(|| w.channel::<PoseInFrame>("/vessel/pose"))
        .transpose()?;
    // The frames for Foxglove: each IMU in the body (the rig), once at the first message; the
    // body in the basin with every pose.
    let tf_ch = w.channel::<FrameTransform>(TF_TOPIC)?;
    let mut items: Vec<(u64, u8, Item)> = Vec::new();
    if let Some(l) = &report.label {
        items.push((l.timestamp.nanos(), 0, Item::Label(l)));
    }
    for (i, s) in imus.iter().enumerate() {
        items.extend(
            s.t_ns
                .iter()
                .enumerate()
                .map(|(k, t)| (t.max(&0).unsigned_abs(), 1, Item::Imu(i, k))),
        );
    }
    items.extend(raw.iter().map(|(t, m)| (*t, 2, Item::Raw(m))));
    items.extend(poses.iter().map(|p| (p.timestamp.nanos(), 3, Item::Pose(p))));
    items.sort_by_key(|(t, order, _)| (*t, *order));
    if let Some(&(t0, ..)) = items.first() {
        for f in FrameTransform::of_rig(rig, crate::messages::Time::from_nanos(t0)) {
            w.write(tf_ch, t0, &f)?;
        }
    }
    for (t, _, item) in items {
        match item {
            Item::Label(l) => w.write(label_ch, t, l)?,
            Item::Imu(i, k) => {
                let s = &imus[i];
                let m = Imu {
                    timestamp: crate::messages::Time::from_nanos(t),
                    frame_id: s.id.clone(),
                    angular_velocity: crate::messages::Vector3::from_arr(s.gyro[k]),
                    linear_acceleration: crate::messages::Vector3::from_arr(s.accel[k]),
                };
                w.write(imu_ch[i], t, &m)?
            }
            Item::Raw(m) => w.write(raw_ch[&m.body], t, m)?,
            Item::Pose(p) => {
                w.write(pose_ch.expect("declared"), t, p)?;
                w.write(tf_ch, t, &FrameTransform::of_pose(p))?
            }
        }
    }
    w.finish()
}

/// Lab formats `export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    /// NI VeriStand text log: tab-separated, `Absolute Time`, six decimals, decimal comma.
    Veristand,
    /// NI TDMS: one little-endian segment of float64 waveform channels in the rig's `tdms.group`
    /// (default `IMU`).
    Tdms,
    /// CSV with a `time_ns` column and shortest round-trip decimals.
    Csv,
    /// QTM 6DOF TSV of the rig's Qualisys body, from `/vessel/pose`.
    Qtm,
}

impl std::str::FromStr for ExportFormat {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "veristand" => Ok(Self::Veristand),
            "tdms" => Ok(Self::Tdms),
            "csv" => Ok(Self::Csv),
            "qtm" => Ok(Self::Qtm),
            _ => Err(format!("unknown format {s:?} (veristand, tdms, csv or qtm)")),
        }
    }
}

/// Writes a recording's IMUs (veristand, tdms, csv) or pose (qtm) as the lab would have logged
/// them with `rig`, as one [`crate::output::OutputFile`]; an output that is the input is refused.
pub fn export_recording(
    input: &Path,
    rig: &RigFile,
    format: ExportFormat,
    output: &Path,
    force: bool,
) -> std::result::Result<usize, ConvertRunError> {
    use super::export::{csv_text, qtm_text, raw_imu_columns, tdms_bytes, veristand_text, BasinPose};
    crate::output::check_targets([input], [(output, input)])?;
    crate::output::check_target(output, force)?;
    let rec = crate::recording::Recording::open(input)?;
    let fail = |problem: String| ConvertError::Format {
        path: input.to_path_buf(),
        problem,
    };
    let (bytes, rows) = if format == ExportFormat::Qtm {
        let setup = rig
            .qualisys
            .as_ref()
            .ok_or_else(|| fail("the rig has no qualisys section for a QTM export".into()))?;
        let poses: Vec<BasinPose> = rec
            .read_typed::<PoseInFrame>("/vessel/pose", (None, None))?
            .into_iter()
            .map(|p| {
                let o = p.message.pose.orientation;
                let q =
                    nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
                let pos = p.message.pose.position;
                BasinPose {
                    t_ns: p.message.timestamp.nanos() as i64,
                    position_m: nalgebra::Vector3::new(pos.x, pos.y, pos.z),
                    r: q.to_rotation_matrix().into_inner(),
                }
            })
            .collect();
        let rate = median_rate(&poses.iter().map(|p| p.t_ns).collect::<Vec<_>>()).unwrap_or(0.0);
        (qtm_text(setup, &poses, rate.round()).into_bytes(), poses.len())
    } else {
        let imu_rig = rig
            .imu_rig()
            .map_err(|problem| fail(format!("the rig's {problem}")))?;
        let series = crate::fuse::output::read_imu_series(&rec, &imu_rig).map_err(|e| match e {
            crate::fuse::output::FuseFileError::Recording(r) => ConvertRunError::Recording(r),
            other => fail(other.to_string()).into(),
        })?;
        let imus: Vec<ImuStream> = series
            .into_iter()
            .map(|s| ImuStream {
                id: s.id,
                t_ns: s.t_ns,
                gyro: s.gyro,
                accel: s.accel,
            })
            .collect();
        let raw = raw_imu_columns(rig, &imus)
            .ok_or_else(|| fail("the IMUs are not on one clock, or a rig unit is unknown".into()))?;
        let bytes = match format {
            ExportFormat::Veristand => veristand_text(&raw).into_bytes(),
            ExportFormat::Csv => csv_text(&raw).into_bytes(),
            _ => {
                let group = rig
                    .tdms
                    .as_ref()
                    .and_then(|l| l.group.clone())
                    .unwrap_or_else(|| "IMU".into());
                tdms_bytes(&group, &raw)
            }
        };
        (bytes, raw.t_ns.len())
    };
    crate::output::write_file(output, &bytes, force)?;
    Ok(rows)
}
