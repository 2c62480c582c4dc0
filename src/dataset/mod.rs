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
    /// Surge acceleration of CO in {b}, x to the bow [m/s²].
    LinearX,
    /// Sway acceleration of CO in {b}, y to starboard [m/s²].
    LinearY,
    /// Heave acceleration of CO in {b}, z down [m/s²].
    LinearZ,
    /// Roll acceleration, about x of {b} [rad/s²].
    AngularX,
    /// Pitch acceleration, about y of {b} [rad/s²].
    AngularY,
    /// Yaw acceleration, about z of {b} [rad/s²].
    AngularZ,
    /// Roll rate, angular velocity of {b} about x (fusion's or the truth's) \[rad/s\].
    AngularVelocityX,
    /// Pitch rate, angular velocity of {b} about y (fusion's or the truth's) \[rad/s\].
    AngularVelocityY,
    /// Yaw rate, angular velocity of {b} about z (fusion's or the truth's) \[rad/s\].
    AngularVelocityZ,
}

impl Channel {
    /// Every channel, in the message's order: linear, angular, angular velocity.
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

    /// The six CO accelerations, the built-in models' input (docs/model-card.md): surge, sway
    /// and yaw beside the heave, roll and pitch of section 7.1 of the reference thesis, because
    /// surge against pitch tells head from following seas and sway against roll port from
    /// starboard. The first six of [`Channel::ALL`].
    pub const DEFAULT: &'static [Channel] = Channel::ALL.split_at(6).0;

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

    /// The column names of `channels`, in their order.
    pub fn names(channels: &[Channel]) -> Vec<&'static str> {
        channels.iter().map(|c| c.name()).collect()
    }

    /// The unit as the metadata writes it: `m/s^2`, `rad/s^2` or `rad/s`.
    pub fn unit(self) -> &'static str {
        match self {
            Channel::LinearX | Channel::LinearY | Channel::LinearZ => "m/s^2",
            Channel::AngularX | Channel::AngularY | Channel::AngularZ => "rad/s^2",
            _ => "rad/s",
        }
    }

    /// From a column name (`linear_z`, ...); an unknown name is an options error that lists them.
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
    /// A simulated recording.
    Simulation,
    /// A lab recording: the wave maker's label, or none and no sign of a simulation.
    Lab,
}

impl Origin {
    /// The `origin` column's value: `simulation` or `lab`.
    pub fn name(self) -> &'static str {
        match self {
            Origin::Simulation => "simulation",
            Origin::Lab => "lab",
        }
    }

    /// From `simulation` or `lab` (`--origin`).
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

/// A sea-state label as the table needs it, with its validity interval \[ns\].
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// Significant wave height Hs \[m\]; the wave height H for a regular wave.
    pub hs_m: f64,
    /// Peak period Tp \[s\]; the wave period for a regular wave.
    pub tp_s: f64,
    /// Relative direction the waves travel to \[deg\]: 0 following, 180 head sea (docs/channels.md).
    pub direction_deg: f64,
    /// Direction sector, 1..12 (docs/channels.md).
    pub sector: u8,
    /// Table 3 number of the label, when it has one (irregular seas).
    pub sea_state: Option<u8>,
    /// Regular or irregular waves.
    pub kind: SeaKind,
    /// The spectrum's name (`regular`, `ittc`, `pierson-moskowitz`, `jonswap`, ...).
    pub spectrum: String,
    /// The label's seed; `None` when nothing was random (a regular wave, a wave-maker label).
    pub seed: Option<u64>,
    /// From the label's source: `simulation`, or the lab's `wave-maker`.
    pub origin: Origin,
    /// Start of the validity interval, log time \[ns\].
    pub valid_from_ns: i64,
    /// End of the validity interval, log time \[ns\]: a window ending by then is within it.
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

/// The `kind` column's value: `regular` or `irregular`.
pub fn kind_name(k: SeaKind) -> &'static str {
    match k {
        SeaKind::Regular => "regular",
        SeaKind::Irregular => "irregular",
    }
}

/// What a curated row adds: the model's estimate for the window and why it was picked.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateTrace {
    /// Estimated Hs \[m\].
    pub hs_m: f64,
    /// Estimated Tp \[s\].
    pub tp_s: f64,
    /// Estimated sector, 1..12.
    pub sector: u8,
    /// Largest of the 12 sector probabilities.
    pub max_probability: f64,
    /// Entropy of the sector probabilities over ln 12: 0 sure, 1 uniform.
    pub entropy: f64,
    /// Why it was picked: `hs`, `tp`, `sector`, `uncertain`, comma separated.
    pub reasons: String,
    /// How badly: the largest over the reasons of each relative error over its tolerance and,
    /// for a wrong sector, 1 + the largest sector probability − the true sector's; unlabelled,
    /// 1 − the largest probability.
    pub score: f64,
    /// Name of the model that made the estimate.
    pub model: String,
    /// SHA-256 of that model.
    pub model_sha256: String,
}

/// One row of the table: a window of the selected channels, its label and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// The recording's path as given.
    pub source_file: String,
    /// The `case.json` attachment's `id`, else the file stem.
    pub case_id: String,
    /// Position among the case's windows in time order (the `#k` of the window id).
    pub k: usize,
    /// Start from the recording's first acceleration sample \[s\].
    pub start_s: f64,
    /// Start as absolute log time \[ns\].
    pub start_ns: i64,
    /// The table's rate \[Hz\].
    pub sample_rate_hz: f64,
    /// Rate of the acceleration channel before resampling \[Hz\].
    pub source_rate_hz: f64,
    /// Simulation or lab: the label's source, else what the recording shows (docs/dataset.md).
    pub origin: Origin,
    /// The label's seed, else the case's (case.json), when either is known.
    pub seed: Option<u64>,
    /// The label whose validity holds the window; `None` for an unlabelled window.
    pub label: Option<Label>,
    /// \[channel\]\[sample\], N = window length × rate samples each.
    pub signals: Vec<Vec<f32>>,
    /// The side of the split; `None` for an unlabelled window, before the split and in a shard's
    /// table.
    pub split: Option<Split>,
    /// The model's estimate and why the window was picked, in a curated table.
    pub estimate: Option<EstimateTrace>,
}

impl Window {
    /// The window id, `<case_id>#<k>`: unique in a table.
    pub fn id(&self) -> String {
        format!("{}#{}", self.case_id, self.k)
    }

    /// The label's sector, 1..12; `None` unlabelled.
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
    /// Not an MCAP file, or an empty one.
    NotMcap,
    /// The reader failed (a corrupt file, a message breaking its schema, an internal error): its line.
    Unreadable(String),
    /// The acceleration topic is missing and fusion on the fly was not asked for.
    NoAcceleration {
        /// The topic looked for.
        topic: String,
    },
    /// Fusion on the fly failed (no rig, too few IMUs): fusion's message.
    FusionFailed(String),
    /// A message lacks a selected channel (an angular velocity not written).
    MissingChannel {
        /// The channel's column name.
        channel: &'static str,
        /// The acceleration topic.
        topic: String,
    },
    /// No `/sea_state/truth` label, and unlabelled windows are not kept.
    NoLabel,
    /// No gap-free stretch holds one window.
    TooShort {
        /// Samples of the longest gap-free stretch at the dataset rate (of the whole series when it
        /// has too few timestamps to take a rate from).
        samples: usize,
        /// Samples a window needs, N (2 when there is no rate to take).
        needed: usize,
        /// The dataset rate \[Hz\].
        rate_hz: f64,
    },
    /// The source is slower than the dataset rate: nothing above its Nyquist frequency can be
    /// recovered.
    RateTooLow {
        /// The source's rate, from the median step between timestamps \[Hz\].
        source_hz: f64,
        /// The dataset rate \[Hz\].
        target_hz: f64,
    },
    /// No `/sea_state/estimate` to curate: the recording is not annotated.
    NoEstimates,
    /// Any of the above for a recording with damaged chunks, which may be why.
    Damaged {
        /// Why the recording was skipped.
        skip: Box<Skip>,
        /// The reader's note on the damaged chunks.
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
    /// A recording could not be read.
    #[error(transparent)]
    Recording(#[from] crate::recording::RecordingError),
    /// A table cannot be written or read, or is not what was asked for (not a seastate dataset,
    /// a column missing or mistyped, a shard of another build).
    #[error("{}: {detail}", path.display())]
    Table {
        /// The table.
        path: PathBuf,
        /// What is wrong, in one line.
        detail: String,
    },
    /// The output file is refused (it exists and `force` is not set, or it would replace an input)
    /// or cannot be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// Options that do not hold (an unknown channel, a window not a whole number of samples, bad
    /// fractions or ranges), or shard tables that are not one complete set.
    #[error("{0}")]
    Options(String),
    /// No window was left to write; the message lists what was skipped and dropped.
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
