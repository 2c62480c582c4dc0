//! Reading recordings: indexed when the file has a summary, sequential otherwise.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use mcap::records::{ChunkIndex, Record};

use super::error::{RecordingError, Result};
use crate::messages::MessageType;

/// Opcode + record length that starts every MCAP record.
const RECORD_PREFIX: u64 = 9;
/// Footer record body: summary start, summary offset start, summary CRC.
const FOOTER_BODY: u64 = 20;
/// A record longer than this is treated as corrupt rather than allocated.
const RECORD_LIMIT: u64 = 1 << 32;

/// A schema as the file stores it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    /// The schema's id in the file, by which channels refer to it.
    pub id: u16,
    /// The schema's name (`seastate.Imu`, `foxglove.Log`, ...).
    pub name: String,
    /// The encoding of `data` (`jsonschema` for the project's schemas).
    pub encoding: String,
    /// The schema's bytes as stored.
    pub data: Vec<u8>,
}

/// A channel as the file stores it, with its schema (None for schema id 0).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// The channel's id in the file.
    pub id: u16,
    /// The topic the channel carries (`/imu/1`, ...).
    pub topic: String,
    /// The encoding of its messages (`json` for the project's channels).
    pub message_encoding: String,
    /// The channel's key-value metadata.
    pub metadata: BTreeMap<String, String>,
    /// The schema of its messages; None when the channel has none (schema id 0).
    pub schema: Option<Arc<SchemaInfo>>,
}

/// One message, bytes and times exactly as stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// The channel the message was written on.
    pub channel: Arc<ChannelInfo>,
    /// The sequence number its writer gave it (the project's writer counts per channel from 0).
    pub sequence: u32,
    /// When the message was logged \[ns\].
    pub log_time: u64,
    /// When the message was published \[ns\].
    pub publish_time: u64,
    /// The message's bytes, in the channel's message encoding.
    pub data: Vec<u8>,
}

/// A decoded message with its log time.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped<T> {
    /// When the message was logged \[ns\].
    pub log_time: u64,
    /// The decoded message.
    pub message: T,
}

/// Where an attachment record lies and what it says about itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentInfo {
    /// Where the attachment record starts [bytes from the start of the file].
    pub offset: u64,
    /// Length of the whole record, opcode and length prefix included \[bytes\].
    pub length: u64,
    /// The attachment's name (`rig.json`, ...).
    pub name: String,
    /// The attachment's media type (`application/json`, ...).
    pub media_type: String,
    /// The attachment's log time \[ns\].
    pub log_time: u64,
    /// When the attachment was created, as its writer says \[ns\].
    pub create_time: u64,
    /// Size of the attachment's data \[bytes\].
    pub data_size: u64,
}

/// How the messages of a file are reached.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReadMode {
    /// Through the summary's chunk and message indexes.
    Indexed,
    /// Front to back, because the file has no usable index. `stopped_at` is the byte where the
    /// scan ended, `truncated` whether that was short of a complete file.
    Sequential {
        /// Why the index was not used, for a person (`it has no summary: ...`).
        reason: String,
        /// Messages the scan at open found: those of the complete, undamaged chunks, and any outside them.
        messages: u64,
        /// Where the scan ended [bytes from the start of the file].
        stopped_at: u64,
        /// Whether the file ends short of a complete recording (a cut file).
        truncated: bool,
    },
}

/// A chunk that could not be read: its CRC, its compressed data or its records are damaged.
/// Its messages are skipped and the rest of the file is read, as with a cut file; `problem`
/// is the error it gave (`chunk at byte N: CRC mismatch ...`), without the file name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DamagedChunk {
    /// Where the chunk starts [bytes from the start of the file].
    pub offset: u64,
    /// What is wrong with it, for a person.
    pub problem: String,
}

/// The chunks of an indexed file, from its chunk indexes.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ChunkFigures {
    /// Number of chunks.
    pub count: usize,
    /// The compressions used, each once ("" is none).
    pub compression: Vec<String>,
    /// Stored size of all chunks' data together \[bytes\].
    pub compressed_bytes: u64,
    /// Size of all chunks' data together once decompressed \[bytes\].
    pub uncompressed_bytes: u64,
}

/// Which messages to read: topics (all when empty) and log times in `[start, end)`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Selection {
    /// The topics to read; every topic when empty.
    pub topics: Vec<String>,
    /// The earliest log time read, included; None from the first message \[ns\].
    pub start: Option<u64>,
    /// The log time reading stops at, excluded; None to the last message \[ns\].
    pub end: Option<u64>,
}

impl Selection {
    /// Every message of the file.
    pub fn all() -> Self {
        Self::default()
    }
    /// Every message of `topics`.
    pub fn topics<S: Into<String>>(topics: impl IntoIterator<Item = S>) -> Self {
        Self {
            topics: topics.into_iter().map(Into::into).collect(),
            ..Self::default()
        }
    }
    /// This selection with its log times in `[start, end)` \[ns\], replacing any earlier range;
    /// None leaves that side open.
    pub fn between(mut self, start: Option<u64>, end: Option<u64>) -> Self {
        self.start = start;
        self.end = end;
        self
    }
    fn contains_time(&self, t: u64) -> bool {
        self.start.is_none_or(|s| t >= s) && self.end.is_none_or(|e| t < e)
    }
    fn overlaps(&self, first: u64, last: u64) -> bool {
        self.start.is_none_or(|s| last >= s) && self.end.is_none_or(|e| first < e)
    }
}

mod catalogue;
mod messages;
mod source;
mod summary;

use catalogue::{scan_catalogue, Catalogue};
pub use messages::Messages;
use messages::Plan;
pub(crate) use source::parse_checked;
use source::{parse, Source};
use summary::read_summary;

/// An MCAP recording opened for reading. It never writes to the file.
#[derive(Debug)]
pub struct Recording {
    path: PathBuf,
    len: u64,
    catalogue: Catalogue,
    chunk_indexes: Vec<ChunkIndex>,
    mode: ReadMode,
    /// Damaged chunks met so far (by the scan at open, or by reads through the index).
    damaged: Mutex<BTreeMap<u64, String>>,
}

impl Recording {
    /// Opens `path`, reading its summary, or scanning it front to back when it has none.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path).map_err(|source| RecordingError::Open {
            path: path.clone(),
            source,
        })?;
        let meta = file.metadata().map_err(|source| RecordingError::Open {
            path: path.clone(),
            source,
        })?;
        if meta.is_dir() {
            return Err(RecordingError::Folder { path });
        }
        let len = meta.len();
        if len == 0 {
            return Err(RecordingError::Empty { path });
        }
        let mut src = Source::new(&path, file, len);
        let mut magic = [0u8; 8];
        let n = src.read_at_most(0, &mut magic)?;
        if magic[..n] != mcap::MAGIC[..n] {
            return Err(RecordingError::NotMcap { path });
        }
        if n < mcap::MAGIC.len() {
            // The start of the magic and nothing else: a recording cut before its first record.
            return Ok(Self {
                path,
                len,
                catalogue: Catalogue::default(),
                chunk_indexes: Vec::new(),
                damaged: Mutex::default(),
                mode: ReadMode::Sequential {
                    reason: "the file ends inside the MCAP magic".into(),
                    messages: 0,
                    stopped_at: 0,
                    truncated: true,
                },
            });
        }
        let summary = read_summary(&mut src)?;
        let reason = match &summary {
            Some(sum) if sum.usable() => None,
            Some(_) => Some("its summary lacks statistics, channels or chunk indexes"),
            None => Some("it has no summary: truncated, or written without one"),
        };
        match (summary, reason) {
            (Some(sum), None) => Ok(Self {
                path,
                len,
                catalogue: sum.catalogue,
                chunk_indexes: sum.chunk_indexes,
                mode: ReadMode::Indexed,
                damaged: Mutex::default(),
            }),
            (_, reason) => {
                let (catalogue, stopped_at, truncated) = scan_catalogue(&mut src)?;
                Ok(Self {
                    path,
                    len,
                    damaged: Mutex::new(catalogue.damaged.clone()),
                    mode: ReadMode::Sequential {
                        reason: reason.unwrap_or_default().to_string(),
                        messages: catalogue.message_count,
                        stopped_at,
                        truncated,
                    },
                    catalogue,
                    chunk_indexes: Vec::new(),
                })
            }
        }
    }

    /// The file's path, as given to [`open`](Self::open).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Size of the file in bytes.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the file holds no messages.
    pub fn is_empty(&self) -> bool {
        self.catalogue.message_count == 0
    }

    /// How the messages are reached: through the index, or by scanning front to back.
    pub fn read_mode(&self) -> &ReadMode {
        &self.mode
    }

    /// A warning for a person when the file could not be read through its index, or when
    /// damaged chunks were skipped (ask after reading: a damaged chunk found through the index
    /// is known once it has been read).
    pub fn recovery_warning(&self) -> Option<String> {
        self.recovery_note()
            .map(|note| format!("{}: {note}", self.path.display()))
    }

    /// [`recovery_warning`](Self::recovery_warning) without the file name, for a report that
    /// already names the file.
    pub fn recovery_note(&self) -> Option<String> {
        let parts: Vec<String> = self.mode_note().into_iter().chain(self.damage_note()).collect();
        (!parts.is_empty()).then(|| parts.join("; "))
    }

    /// How the file was read when not through its index (truncated, or without a summary), as
    /// one phrase for a person; None for an indexed file.
    pub fn mode_note(&self) -> Option<String> {
        match &self.mode {
            ReadMode::Indexed => None,
            ReadMode::Sequential {
                reason,
                messages,
                stopped_at,
                truncated,
            } => Some(if *truncated {
                format!(
                    "truncated: recovered {messages} complete messages; the scan stopped at byte {stopped_at} of {} ({reason})",
                    self.len
                )
            } else {
                format!("read sequentially, {messages} messages ({reason})")
            }),
        }
    }

    /// The damaged chunks met so far, as one phrase for a person (None when there are none):
    /// "1 damaged chunk skipped, its messages lost, the other chunks read: chunk at byte 39: ...".
    pub fn damage_note(&self) -> Option<String> {
        let damaged = self.damaged_chunks();
        (!damaged.is_empty()).then(|| {
            let shown: Vec<&str> = damaged.iter().take(3).map(|d| d.problem.as_str()).collect();
            let more = damaged.len() - shown.len();
            format!(
                "{} damaged chunk{} skipped, {} messages lost, the other chunks read: {}{}",
                damaged.len(),
                if damaged.len() == 1 { "" } else { "s" },
                if damaged.len() == 1 { "its" } else { "their" },
                shown.join("; "),
                if more > 0 {
                    format!("; and {more} more")
                } else {
                    String::new()
                }
            )
        })
    }

    /// `e`, naming the damaged chunks met so far when there are any: an error that follows from
    /// lost messages ("no topic", too few samples) then says why they were lost.
    pub fn explain(&self, e: RecordingError) -> RecordingError {
        match self.damage_note() {
            Some(damage) => RecordingError::Damaged {
                source: Box::new(e),
                damage,
            },
            None => e,
        }
    }

    /// Count, compressions and sizes of the chunks, when the file is indexed.
    pub fn chunk_figures(&self) -> Option<ChunkFigures> {
        if self.mode != ReadMode::Indexed {
            return None;
        }
        let mut compression: Vec<String> = self.chunk_indexes.iter().map(|c| c.compression.clone()).collect();
        compression.sort();
        compression.dedup();
        Some(ChunkFigures {
            count: self.chunk_indexes.len(),
            compression,
            compressed_bytes: self.chunk_indexes.iter().map(|c| c.compressed_size).sum(),
            uncompressed_bytes: self.chunk_indexes.iter().map(|c| c.uncompressed_size).sum(),
        })
    }

    /// The damaged chunks met so far, in file order.
    pub fn damaged_chunks(&self) -> Vec<DamagedChunk> {
        self.damaged
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
            .map(|(&offset, problem)| DamagedChunk {
                offset,
                problem: problem.clone(),
            })
            .collect()
    }

    fn note_damage(&self, offset: u64, problem: String) {
        self.damaged
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(offset, problem);
    }

    /// Whether a message on a channel no record defines may be explained by a damaged chunk
    /// (the one that held the channel record): then it is lost with that chunk, not an error.
    fn has_damage(&self) -> bool {
        !self.damaged.lock().unwrap_or_else(|p| p.into_inner()).is_empty()
    }

    /// The profile and library of the file's header record, when it was read.
    pub fn header(&self) -> Option<(&str, &str)> {
        self.catalogue
            .header
            .as_ref()
            .map(|(p, l)| (p.as_str(), l.as_str()))
    }

    /// The schemas the file defines, in id order.
    pub fn schemas(&self) -> impl Iterator<Item = &Arc<SchemaInfo>> {
        self.catalogue.schemas.values()
    }

    /// The channels the file declares, in id order.
    pub fn channels(&self) -> impl Iterator<Item = &Arc<ChannelInfo>> {
        self.catalogue.channels.values()
    }

    /// Topics in the file, sorted.
    pub fn topics(&self) -> Vec<String> {
        let set: BTreeSet<_> = self.channels().map(|c| c.topic.clone()).collect();
        set.into_iter().collect()
    }

    /// Whether a channel of the file carries `topic`.
    pub fn has_topic(&self, topic: &str) -> bool {
        self.channels().any(|c| c.topic == topic)
    }

    /// Message count of a channel, from the statistics or the scan.
    pub fn channel_message_count(&self, channel_id: u16) -> u64 {
        self.catalogue
            .channel_counts
            .get(&channel_id)
            .copied()
            .unwrap_or(0)
    }

    /// Number of messages in the file, from the statistics or the scan.
    pub fn message_count(&self) -> u64 {
        self.catalogue.message_count
    }

    /// First and last message log time, when known.
    pub fn time_span(&self) -> Option<(u64, u64)> {
        self.catalogue.time_span
    }

    /// The attachments, as the summary indexes them or in file order.
    pub fn attachment_infos(&self) -> &[AttachmentInfo] {
        &self.catalogue.attachments
    }

    /// Metadata records (name, key-value map) in file order.
    pub fn metadata(&self) -> &[(String, BTreeMap<String, String>)] {
        &self.catalogue.metadata
    }

    /// The bytes of one attachment, CRC-checked.
    pub fn attachment_data(&self, info: &AttachmentInfo) -> Result<Vec<u8>> {
        let mut src = self.source()?;
        let (opcode, body) = src.record_at(info.offset)?;
        match parse(&self.path, info.offset, opcode, &body)? {
            Record::Attachment { data, .. } => Ok(data.into_owned()),
            _ => Err(RecordingError::Corrupt {
                path: self.path.clone(),
                offset: info.offset,
                detail: "the attachment index does not point at an attachment".into(),
            }),
        }
    }

    /// Checks the CRCs that reading messages does not: every attachment's, and the data
    /// section's (stored in the Data End record; 0 means the writer did not compute it). Returns
    /// one error per mismatch or unreadable record, empty when all agree.
    pub fn check_crcs(&self) -> Vec<RecordingError> {
        let mut errors = Vec::new();
        for info in &self.catalogue.attachments {
            if let Err(e) = self.attachment_data(info) {
                errors.push(e);
            }
        }
        if let Some((offset, saved)) = self.catalogue.data_end.filter(|&(_, crc)| crc != 0) {
            match self.data_crc(offset) {
                Ok(calculated) if calculated != saved => errors.push(RecordingError::Crc {
                    path: self.path.clone(),
                    what: "data section",
                    offset: 0,
                    saved,
                    calculated,
                }),
                Ok(_) => {}
                Err(e) => errors.push(e),
            }
        }
        errors
    }

    /// CRC-32 of the bytes before `end`, read in pieces.
    fn data_crc(&self, end: u64) -> Result<u32> {
        let mut src = self.source()?;
        let mut hasher = crc32fast::Hasher::new();
        let mut buf = vec![0u8; 1 << 16];
        let mut at = 0u64;
        while at < end {
            let n = (end - at).min(buf.len() as u64) as usize;
            src.read_exact_at(at, &mut buf[..n])?;
            hasher.update(&buf[..n]);
            at += n as u64;
        }
        Ok(hasher.finalize())
    }

    /// The first attachment called `name`, parsed as JSON.
    pub fn attachment_json(&self, name: &str) -> Result<Option<serde_json::Value>> {
        let Some(info) = self.catalogue.attachments.iter().find(|a| a.name == name) else {
            return Ok(None);
        };
        let data = self.attachment_data(info)?;
        serde_json::from_slice(&data)
            .map(Some)
            .map_err(|e| RecordingError::Invalid {
                path: self.path.clone(),
                detail: format!("attachment {name} is not valid JSON: {e}"),
            })
    }

    /// Streams the selected messages in file order (log-time order for files this project writes).
    /// Asking for a topic the file lacks is an error that lists the topics it has.
    pub fn messages(&self, selection: &Selection) -> Result<Messages<'_>> {
        for topic in &selection.topics {
            if !self.has_topic(topic) {
                return Err(RecordingError::MissingTopic {
                    path: self.path.clone(),
                    topic: topic.clone(),
                    available: self.topics(),
                });
            }
        }
        let wanted: Option<BTreeSet<u16>> = (!selection.topics.is_empty()).then(|| {
            self.channels()
                .filter(|c| selection.topics.contains(&c.topic))
                .map(|c| c.id)
                .collect()
        });
        let plan = match self.mode {
            ReadMode::Indexed => {
                let mut chunks: Vec<ChunkIndex> = self
                    .chunk_indexes
                    .iter()
                    .filter(|c| selection.overlaps(c.message_start_time, c.message_end_time))
                    .filter(|c| match &wanted {
                        Some(ids) if !c.message_index_offsets.is_empty() => {
                            c.message_index_offsets.keys().any(|id| ids.contains(id))
                        }
                        _ => true,
                    })
                    .cloned()
                    .collect();
                chunks.sort_by_key(|c| c.chunk_start_offset);
                Plan::Chunks(chunks.into())
            }
            ReadMode::Sequential { .. } => Plan::Scan {
                offset: mcap::MAGIC.len() as u64,
            },
        };
        Ok(Messages {
            recording: self,
            src: self.source()?,
            plan,
            wanted,
            selection: selection.clone(),
            buffer: VecDeque::new(),
            channels: self.catalogue.channels.clone(),
            schemas: self.catalogue.schemas.clone(),
            done: false,
        })
    }

    /// Checks that `topic` carries schema `T::SCHEMA`.
    pub fn expect_schema<T: MessageType>(&self, topic: &str) -> Result<()> {
        for ch in self.channels().filter(|c| c.topic == topic) {
            let found = ch.schema.as_ref().map(|s| s.name.as_str());
            if found != Some(T::SCHEMA) {
                return Err(RecordingError::WrongSchema {
                    path: self.path.clone(),
                    topic: topic.to_string(),
                    found: found.map_or("no schema".to_string(), |n| format!("schema {n}")),
                    expected: T::SCHEMA.to_string(),
                });
            }
        }
        Ok(())
    }

    /// Reads and decodes every message of `topic` (within the selection's time range).
    pub fn read_typed<T: MessageType>(
        &self,
        topic: &str,
        range: (Option<u64>, Option<u64>),
    ) -> Result<Vec<Stamped<T>>> {
        self.expect_schema::<T>(topic)?;
        let sel = Selection::topics([topic]).between(range.0, range.1);
        let mut out = Vec::new();
        for (index, m) in self.messages(&sel)?.enumerate() {
            let m = m?;
            out.push(Stamped {
                log_time: m.log_time,
                message: self.decode(&m, index as u64)?,
            });
        }
        Ok(out)
    }

    /// Decodes one JSON message; the error names file, topic, message number and field.
    pub fn decode<T: MessageType>(&self, m: &RawMessage, index: u64) -> Result<T> {
        serde_json::from_slice(&m.data).map_err(|e| RecordingError::BadMessage {
            path: self.path.clone(),
            topic: m.channel.topic.clone(),
            index,
            log_time: m.log_time,
            detail: format!("does not match {}: {e}", T::SCHEMA),
        })
    }

    fn source(&self) -> Result<Source> {
        let file = File::open(&self.path).map_err(|source| RecordingError::Open {
            path: self.path.clone(),
            source,
        })?;
        Ok(Source::new(&self.path, file, self.len))
    }
}
