//! MCAP adapter of the dataset stage: the selected acceleration channels, the labels, the
//! case's identity and, for curation, the estimates of one recording, read through
//! [`Recording`]; with `fuse`, a recording without the acceleration topic is fused in memory.

use std::path::Path;

use nalgebra::Vector3;

use super::window::{RecordingData, Series};
use super::{Channel, Label, Origin, Skip};
use crate::fuse::output::FuseFileOptions;
use crate::messages::{BodyAcceleration, SeaState, SeaStateEstimate};
use crate::recording::{Recording, RecordingError, Selection};
use crate::simulate::output::recorded_vessel;

/// The fused acceleration of CO that windows are cut from (by default).
pub const CO_ACCELERATION: &str = "/co/acceleration";
/// The label topic.
pub const TRUTH: &str = "/sea_state/truth";
/// The model's estimates, one per window (curation).
pub const ESTIMATE: &str = "/sea_state/estimate";

/// What to read from a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceOptions {
    /// The `seastate.BodyAcceleration` topic windows are cut from.
    /// Default: [`CO_ACCELERATION`].
    pub topic: String,
    /// The signal channels, in column order (default: the six CO accelerations, [`Channel::DEFAULT`]).
    pub channels: Vec<Channel>,
    /// Fuse the IMUs in memory (default configuration) when the topic is missing.
    /// Default: false.
    pub fuse: bool,
}

impl Default for SourceOptions {
    fn default() -> Self {
        Self {
            topic: CO_ACCELERATION.into(),
            channels: Channel::DEFAULT.to_vec(),
            fuse: false,
        }
    }
}

/// One recording's data and what a person should hear about it.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceData {
    /// The selected channels, the labels and the case's identity.
    pub data: RecordingData,
    /// The acceleration was fused in memory (`--fuse`).
    pub fused: bool,
    /// The vessel the recording was simulated with (its `vessel.json`), where it says.
    pub vessel: Option<crate::simulate::output::VesselId>,
    /// What a person should hear: samples out of order or repeated, fusion's warnings, a
    /// truncated or damaged file.
    pub warnings: Vec<String>,
}

/// Maps a reader error of the recording at `path` to a skip; the message leaves out the path,
/// which the report puts in front.
fn unreadable(path: &Path) -> impl Fn(RecordingError) -> Skip + '_ {
    move |e| match e {
        RecordingError::NotMcap { .. } | RecordingError::Empty { .. } => Skip::NotMcap,
        e => {
            let text = e.to_string();
            let prefix = format!("{}: ", path.display());
            Skip::Unreadable(text.strip_prefix(&prefix).map_or(text.clone(), str::to_string))
        }
    }
}

/// Opens a recording; a file that is not MCAP, or cannot be read, is a skip with its reason.
pub fn open(path: &Path) -> Result<Recording, Skip> {
    Recording::open(path).map_err(unreadable(path))
}

/// The case's id and seed from `case.json` (`id`/`seed` at the top or under `config`, as the
/// simulator writes it), else the file stem; the origin when no label says: simulation for a
/// file with `case.json` or `/truth/` topics, else lab.
fn identity(rec: &Recording) -> Result<(String, Option<u64>, Origin), Skip> {
    let case = rec.attachment_json("case.json").map_err(unreadable(rec.path()))?;
    let field = |name: &str| {
        case.as_ref()
            .and_then(|c| c.get(name).or_else(|| c.get("config").and_then(|x| x.get(name))))
            .cloned()
    };
    let stem = rec
        .path()
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let id = field("id")
        .and_then(|v| v.as_str().map(str::to_string))
        .filter(|s| !s.is_empty())
        .unwrap_or(stem);
    let seed = field("seed").and_then(|v| v.as_u64());
    let simulated = case.is_some() || rec.topics().iter().any(|t| t.starts_with("/truth/"));
    let origin = if simulated {
        Origin::Simulation
    } else {
        Origin::Lab
    };
    Ok((id, seed, origin))
}

/// The labels of `/sea_state/truth`, sorted by the start of their validity.
pub fn labels(rec: &Recording) -> Result<Vec<Label>, Skip> {
    if !rec.has_topic(TRUTH) {
        return Ok(Vec::new());
    }
    let mut l: Vec<Label> = rec
        .read_typed::<SeaState>(TRUTH, (None, None))
        .map_err(unreadable(rec.path()))?
        .iter()
        .map(|s| Label::from(&s.message))
        .collect();
    l.sort_by_key(|l| (l.valid_from_ns, l.valid_to_ns));
    Ok(l)
}

/// The model's estimates, in log-time order.
pub fn estimates(rec: &Recording) -> Result<Vec<SeaStateEstimate>, Skip> {
    if !rec.has_topic(ESTIMATE) {
        return Err(Skip::NoEstimates);
    }
    Ok(rec
        .read_typed::<SeaStateEstimate>(ESTIMATE, (None, None))
        .map_err(unreadable(rec.path()))?
        .into_iter()
        .map(|s| s.message)
        .collect())
}

/// The selected channels of the acceleration topic.
fn read_topic(rec: &Recording, opts: &SourceOptions) -> Result<Series, Skip> {
    rec.expect_schema::<BodyAcceleration>(&opts.topic)
        .map_err(unreadable(rec.path()))?;
    let n = rec
        .channels()
        .filter(|c| c.topic == opts.topic)
        .map(|c| rec.channel_message_count(c.id))
        .sum::<u64>() as usize;
    let mut s = Series {
        t_ns: Vec::with_capacity(n),
        values: vec![Vec::with_capacity(n); opts.channels.len()],
    };
    let messages = rec
        .messages(&Selection::topics([opts.topic.clone()]))
        .map_err(unreadable(rec.path()))?;
    for (index, m) in messages.enumerate() {
        let m = m.map_err(unreadable(rec.path()))?;
        let a: BodyAcceleration = rec.decode(&m, index as u64).map_err(unreadable(rec.path()))?;
        for (v, c) in s.values.iter_mut().zip(&opts.channels) {
            v.push(c.of(&a).ok_or(Skip::MissingChannel {
                channel: c.name(),
                topic: opts.topic.clone(),
            })?);
        }
        s.t_ns.push(m.log_time as i64);
    }
    Ok(s)
}

fn fused_value(c: Channel, a: &Vector3<f64>, alpha: &Vector3<f64>, omega: &Vector3<f64>) -> f64 {
    match c {
        Channel::LinearX => a.x,
        Channel::LinearY => a.y,
        Channel::LinearZ => a.z,
        Channel::AngularX => alpha.x,
        Channel::AngularY => alpha.y,
        Channel::AngularZ => alpha.z,
        Channel::AngularVelocityX => omega.x,
        Channel::AngularVelocityY => omega.y,
        Channel::AngularVelocityZ => omega.z,
    }
}

/// Fuses the recording's IMUs with the default configuration, as `seastate fuse` would
/// (gravity from `vessel.json` when it has one): in memory, or in blocks for a record too long
/// to hold.
fn fused_series(rec: &Recording, channels: &[Channel]) -> Result<(Series, Vec<String>), Skip> {
    let failed = |e: &dyn std::fmt::Display| Skip::FusionFailed(e.to_string());
    let mut s = Series {
        t_ns: Vec::new(),
        values: vec![Vec::new(); channels.len()],
    };
    let report = crate::fuse::output::for_each_fused_sample(rec, &FuseFileOptions::default(), |f| {
        s.t_ns.push(f.t_ns);
        for (v, &c) in s.values.iter_mut().zip(channels) {
            v.push(fused_value(c, &f.a, &f.alpha, &f.omega));
        }
    })
    .map_err(|e| failed(&e))?;
    Ok((s, report.warnings))
}

/// Reads what the windows of one recording need.
pub fn read(rec: &Recording, opts: &SourceOptions) -> Result<SourceData, Skip> {
    let (case_id, case_seed, origin) = identity(rec)?;
    let labels = labels(rec)?;
    let mut warnings = Vec::new();
    let (mut series, fused) = if rec.has_topic(&opts.topic) {
        (read_topic(rec, opts)?, false)
    } else if opts.fuse {
        let (s, w) = fused_series(rec, &opts.channels)?;
        warnings.extend(w.into_iter().map(|w| format!("fusion: {w}")));
        (s, true)
    } else {
        return Err(Skip::NoAcceleration {
            topic: opts.topic.clone(),
        });
    };
    let (disorder, repeated) = series.sort_and_dedup();
    if disorder + repeated > 0 {
        warnings.push(format!(
            "{}: {disorder} samples out of time order (sorted), {repeated} repeated timestamps (first kept)",
            opts.topic
        ));
    }
    // A truncated file, or chunks skipped as damaged, once everything has been read.
    warnings.extend(rec.recovery_warning());
    let vessel = recorded_vessel(rec).map_err(unreadable(rec.path()))?;
    Ok(SourceData {
        vessel,
        data: RecordingData {
            source_file: rec.path().display().to_string(),
            case_id,
            origin,
            case_seed,
            series,
            labels,
        },
        fused,
        warnings,
    })
}
