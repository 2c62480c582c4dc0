//! `dataset`: recordings into one Parquet table of labelled windows for training, and its
//! curation for retraining (docs/dataset.md).
//!
//! The pure core works on plain data and is tested without files:
//! - [`window`]: sample rate, gaps, anti-alias resampling, window cutting, label matching;
//! - [`split`]: train/validation/test by case, stratified by sector and sea state, from a seed;
//! - [`select`]: filters, de-duplication of identical windows, balancing by sector;
//! - [`stats`]: normalisation statistics (training split only), the `stats` report, histograms;
//! - [`curate`]: which annotated windows disagree with their label or are least sure;
//! - [`plot`]: a small rasteriser that draws labelled bar charts into PNG.
//!
//! The adapters: [`source`] reads a recording through [`crate::recording::Recording`] (fusing on
//! the fly when asked), [`table`] writes and reads the Parquet table through polars, and
//! [`build`] runs a batch of recordings on all cores, keeping only windows in memory.

pub mod build;
pub mod curate;
pub mod plot;
pub mod select;
pub mod shard;
pub mod source;
pub mod split;
pub mod stats;
pub mod table;
pub mod window;

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Serialize;

use crate::messages::{BodyAcceleration, LabelSource, SeaKind, SeaState};

pub use split::{Split, SplitFractions};

/// Version of the table layout and its metadata JSON.
pub const FORMAT_VERSION: u32 = 1;

/// Sectors of the relative wave direction (docs/channels.md), the length of the one-hot vector.
pub const SECTORS: usize = 12;

/// Counts by reason (skipped files, dropped windows), sorted by reason for stable output.
pub type Counts = BTreeMap<String, usize>;

/// Adds one to `counts[reason]`.
pub fn count(counts: &mut Counts, reason: &str, n: usize) {
    if n > 0 {
        *counts.entry(reason.to_string()).or_default() += n;
    }
}

/// A signal channel of `seastate.BodyAcceleration`, one list column of the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    LinearX,
    LinearY,
    LinearZ,
    AngularX,
    AngularY,
    AngularZ,
    AngularVelocityX,
    AngularVelocityY,
    AngularVelocityZ,
}

impl Channel {
    pub const ALL: [Channel; 9] = [
        Channel::LinearX,
        Channel::LinearY,
        Channel::LinearZ,
        Channel::AngularX,
        Channel::AngularY,
        Channel::AngularZ,
        Channel::AngularVelocityX,
        Channel::AngularVelocityY,
        Channel::AngularVelocityZ,
    ];

    /// Heave, roll and pitch acceleration (section 7.1 of the reference thesis).
    pub const DEFAULT: [Channel; 3] = [Channel::LinearZ, Channel::AngularX, Channel::AngularY];

    /// The column name.
    pub fn name(self) -> &'static str {
        match self {
            Channel::LinearX => "linear_x",
            Channel::LinearY => "linear_y",
            Channel::LinearZ => "linear_z",
            Channel::AngularX => "angular_x",
            Channel::AngularY => "angular_y",
            Channel::AngularZ => "angular_z",
            Channel::AngularVelocityX => "angular_velocity_x",
            Channel::AngularVelocityY => "angular_velocity_y",
            Channel::AngularVelocityZ => "angular_velocity_z",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Channel::LinearX | Channel::LinearY | Channel::LinearZ => "m/s^2",
            Channel::AngularX | Channel::AngularY | Channel::AngularZ => "rad/s^2",
            _ => "rad/s",
        }
    }

    pub fn parse(name: &str) -> Result<Self, DatasetError> {
        Channel::ALL
            .into_iter()
            .find(|c| c.name() == name.trim())
            .ok_or_else(|| {
                DatasetError::Options(format!(
                    "unknown channel {name:?}; the channels are {}",
                    Channel::ALL.map(Channel::name).join(", ")
                ))
            })
    }

    /// This channel's value in one message; `None` for an angular velocity the message lacks.
    pub fn of(self, m: &BodyAcceleration) -> Option<f64> {
        let w = m.angular_velocity;
        Some(match self {
            Channel::LinearX => m.linear.x,
            Channel::LinearY => m.linear.y,
            Channel::LinearZ => m.linear.z,
            Channel::AngularX => m.angular.x,
            Channel::AngularY => m.angular.y,
            Channel::AngularZ => m.angular.z,
            Channel::AngularVelocityX => w?.x,
            Channel::AngularVelocityY => w?.y,
            Channel::AngularVelocityZ => w?.z,
        })
    }
}

/// Where the data came from: the label's source (`simulation`, or the lab's `wave-maker`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Origin {
    Simulation,
    Lab,
}

impl Origin {
    pub fn name(self) -> &'static str {
        match self {
            Origin::Simulation => "simulation",
            Origin::Lab => "lab",
        }
    }

    pub fn parse(s: &str) -> Result<Self, DatasetError> {
        match s.trim() {
            "simulation" => Ok(Origin::Simulation),
            "lab" => Ok(Origin::Lab),
            other => Err(DatasetError::Options(format!(
                "origin {other:?}: use simulation or lab"
            ))),
        }
    }
}

impl From<LabelSource> for Origin {
    fn from(s: LabelSource) -> Self {
        match s {
            LabelSource::Simulation => Origin::Simulation,
            LabelSource::WaveMaker => Origin::Lab,
        }
    }
}

/// A sea-state label as the table needs it, with its validity interval [ns].
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    pub hs_m: f64,
    pub tp_s: f64,
    pub direction_deg: f64,
    pub sector: u8,
    /// Table 3 number of the label, when it has one (irregular seas).
    pub sea_state: Option<u8>,
    pub kind: SeaKind,
    pub spectrum: String,
    pub seed: Option<u64>,
    pub origin: Origin,
    pub valid_from_ns: i64,
    pub valid_to_ns: i64,
}

impl From<&SeaState> for Label {
    fn from(s: &SeaState) -> Self {
        Self {
            hs_m: s.hs,
            tp_s: s.tp,
            direction_deg: s.direction_deg,
            sector: s.sector,
            sea_state: s.sea_state,
            kind: s.kind,
            spectrum: s.spectrum.name.clone(),
            seed: s.seed,
            origin: s.source.into(),
            valid_from_ns: s.valid_from.nanos() as i64,
            valid_to_ns: s.valid_to.nanos() as i64,
        }
    }
}

impl Label {
    /// Section 7.2's one-hot vector: 1 at index sector − 1.
    pub fn sector_onehot(&self) -> [f32; SECTORS] {
        let mut v = [0.0; SECTORS];
        if (1..=SECTORS as u8).contains(&self.sector) {
            v[usize::from(self.sector - 1)] = 1.0;
        }
        v
    }
}

pub fn kind_name(k: SeaKind) -> &'static str {
    match k {
        SeaKind::Regular => "regular",
        SeaKind::Irregular => "irregular",
    }
}

/// What a curated row adds: the model's estimate for the window and why it was picked.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateTrace {
    pub hs_m: f64,
    pub tp_s: f64,
    pub sector: u8,
    pub max_probability: f64,
    /// Entropy of the sector probabilities over ln 12: 0 sure, 1 uniform.
    pub entropy: f64,
    pub reasons: String,
    pub score: f64,
    pub model: String,
    pub model_sha256: String,
}

/// One row of the table: a window of the selected channels, its label and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    pub source_file: String,
    pub case_id: String,
    /// Position among the case's windows in time order (the `#k` of the window id).
    pub k: usize,
    /// Start from the recording's first acceleration sample [s].
    pub start_s: f64,
    /// Start as absolute log time [ns].
    pub start_ns: i64,
    pub sample_rate_hz: f64,
    /// Rate of the acceleration channel before resampling [Hz].
    pub source_rate_hz: f64,
    pub origin: Origin,
    /// The label's seed, else the case's (case.json), when either is known.
    pub seed: Option<u64>,
    pub label: Option<Label>,
    /// [channel][sample], N = window length × rate samples each.
    pub signals: Vec<Vec<f32>>,
    pub split: Option<Split>,
    pub estimate: Option<EstimateTrace>,
}

impl Window {
    pub fn id(&self) -> String {
        format!("{}#{}", self.case_id, self.k)
    }

    pub fn sector(&self) -> Option<u8> {
        self.label.as_ref().map(|l| l.sector)
    }
}

/// Sorts windows by case, start and file, and numbers each case's windows 0, 1, ... in that
/// order, so ids are unique and the table's order does not depend on which core finished first.
pub fn order_and_number(windows: &mut [Window]) {
    windows.sort_by(|a, b| {
        (a.case_id.as_str(), a.start_ns, a.source_file.as_str()).cmp(&(
            b.case_id.as_str(),
            b.start_ns,
            b.source_file.as_str(),
        ))
    });
    let mut k = 0;
    for i in 0..windows.len() {
        k = if i > 0 && windows[i - 1].case_id == windows[i].case_id {
            k + 1
        } else {
            0
        };
        windows[i].k = k;
    }
}

/// Why a recording gives no windows. The reason (the summary's key) names the class; the
/// message adds the numbers.
#[derive(Debug, Clone, PartialEq)]
pub enum Skip {
    NotMcap,
    Unreadable(String),
    NoAcceleration {
        topic: String,
    },
    FusionFailed(String),
    MissingChannel {
        channel: &'static str,
        topic: String,
    },
    NoLabel,
    TooShort {
        samples: usize,
        needed: usize,
        rate_hz: f64,
    },
    RateTooLow {
        source_hz: f64,
        target_hz: f64,
    },
    NoEstimates,
    /// Any of the above for a recording with damaged chunks, which may be why.
    Damaged {
        skip: Box<Skip>,
        damage: String,
    },
}

impl Skip {
    /// `self`, naming the damaged chunks of `rec` when it has any.
    pub fn with_damage(self, rec: &crate::recording::Recording) -> Self {
        match rec.damage_note() {
            Some(damage) => Skip::Damaged {
                skip: Box::new(self),
                damage,
            },
            None => self,
        }
    }

    /// The reason as the summary counts it.
    pub fn reason(&self) -> String {
        match self {
            Skip::NotMcap => "not an MCAP recording".into(),
            Skip::Unreadable(_) => "unreadable recording".into(),
            Skip::NoAcceleration { topic } if topic == source::CO_ACCELERATION => {
                format!("no {topic}: the recording is not fused")
            }
            Skip::NoAcceleration { topic } => format!("no {topic}"),
            Skip::FusionFailed(_) => "fusion on the fly failed".into(),
            Skip::MissingChannel { .. } => "a selected channel is not in the messages".into(),
            Skip::NoLabel => "no label (/sea_state/truth)".into(),
            Skip::TooShort { .. } => "shorter than one window".into(),
            Skip::RateTooLow { .. } => "sample rate below the dataset rate".into(),
            Skip::NoEstimates => "no /sea_state/estimate: annotate it first".into(),
            Skip::Damaged { skip, .. } => skip.reason(),
        }
    }

    /// One line for a person.
    pub fn message(&self) -> String {
        match self {
            Skip::Damaged { skip, damage } => format!("{} (the input is damaged: {damage})", skip.message()),
            Skip::Unreadable(e) | Skip::FusionFailed(e) => format!("{}: {e}", self.reason()),
            Skip::MissingChannel { channel, topic } => {
                format!("{topic} has no values for channel {channel}")
            }
            Skip::TooShort {
                samples,
                needed,
                rate_hz,
            } => format!(
                "{}: the longest stretch without a gap is {samples} samples at {rate_hz} Hz, a window needs {needed}",
                self.reason()
            ),
            Skip::RateTooLow {
                source_hz,
                target_hz,
            } => format!(
                "{}: {source_hz:.3} Hz is slower than the dataset's {target_hz} Hz",
                self.reason()
            ),
            _ => self.reason(),
        }
    }

    /// Whether this is a fault of the input (exit code 1) rather than a policy of the dataset
    /// (no label, too short: the recording is left out and the build succeeds).
    pub fn is_error(&self) -> bool {
        !matches!(self, Skip::NoLabel | Skip::TooShort { .. }) || matches!(self, Skip::Damaged { .. })
    }
}

/// Errors of the dataset stage.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error(transparent)]
    Recording(#[from] crate::recording::RecordingError),
    #[error("{}: {detail}", path.display())]
    Table { path: PathBuf, detail: String },
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    #[error("{0}")]
    Options(String),
    #[error("no windows left to write: {0}")]
    Empty(String),
}

impl DatasetError {
    pub(crate) fn table(path: &std::path::Path, detail: impl std::fmt::Display) -> Self {
        DatasetError::Table {
            path: path.to_path_buf(),
            detail: detail.to_string(),
        }
    }
}

#[cfg(test)]
pub(crate) mod testing {
    //! Windows made up for the core's tests.
    use super::*;

    pub fn label(hs: f64, tp: f64, sector: u8, sea_state: Option<u8>) -> Label {
        Label {
            hs_m: hs,
            tp_s: tp,
            direction_deg: f64::from(sector - 1) * 30.0,
            sector,
            sea_state,
            kind: SeaKind::Irregular,
            spectrum: "ittc".into(),
            seed: Some(1),
            origin: Origin::Simulation,
            valid_from_ns: 0,
            valid_to_ns: i64::MAX,
        }
    }

    /// A window of case `case` with one channel of `n` samples all equal to `value`.
    pub fn window(case: &str, k: usize, label: Option<Label>, value: f32, n: usize) -> Window {
        Window {
            source_file: format!("{case}.mcap"),
            case_id: case.into(),
            k,
            start_s: k as f64 * 20.0,
            start_ns: k as i64 * 20_000_000_000,
            sample_rate_hz: 20.0,
            source_rate_hz: 100.0,
            origin: Origin::Simulation,
            seed: Some(1),
            label,
            signals: vec![vec![value; n]],
            split: None,
            estimate: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testing::*;
    use super::*;

    #[test]
    fn channels_parse_by_column_name() {
        for c in Channel::ALL {
            assert_eq!(Channel::parse(c.name()).unwrap(), c);
        }
        let e = Channel::parse("heave").unwrap_err().to_string();
        assert!(e.contains("linear_z"), "{e}");
    }

    #[test]
    fn one_hot_marks_only_the_sector() {
        for s in 1..=12u8 {
            let v = label(0.03, 1.0, s, Some(2)).sector_onehot();
            assert_eq!(v.iter().sum::<f32>(), 1.0);
            assert_eq!(v[usize::from(s - 1)], 1.0);
        }
    }

    #[test]
    fn numbering_is_per_case_in_time_order() {
        let mut w = vec![
            window("b", 0, None, 0.0, 1),
            window("a", 1, None, 0.0, 1),
            window("a", 0, None, 0.0, 1),
        ];
        w[1].start_ns = 5;
        w[2].start_ns = 1;
        order_and_number(&mut w);
        let ids: Vec<String> = w.iter().map(Window::id).collect();
        assert_eq!(ids, ["a#0", "a#1", "b#0"]);
        assert_eq!(w[0].start_ns, 1);
    }
}
