//! Reading recordings: indexed when the file has a summary, sequential otherwise.

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use mcap::records::{op, ChunkIndex, Record};

use super::chunk::chunk_records;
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
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// A channel as the file stores it, with its schema (None for schema id 0).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
    pub schema: Option<Arc<SchemaInfo>>,
}

/// One message, bytes and times exactly as stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    pub channel: Arc<ChannelInfo>,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// A decoded message with its log time.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped<T> {
    pub log_time: u64,
    pub message: T,
}

/// Where an attachment record lies and what it says about itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentInfo {
    pub offset: u64,
    pub length: u64,
    pub name: String,
    pub media_type: String,
    pub log_time: u64,
    pub create_time: u64,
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
        reason: String,
        messages: u64,
        stopped_at: u64,
        truncated: bool,
    },
}

/// A chunk that could not be read: its CRC, its compressed data or its records are damaged.
/// Its messages are skipped and the rest of the file is read, as with a cut file; `problem`
/// is the error it gave (`chunk at byte N: CRC mismatch ...`), without the file name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DamagedChunk {
    pub offset: u64,
    pub problem: String,
}

/// The chunks of an indexed file, from its chunk indexes.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ChunkFigures {
    pub count: usize,
    /// The compressions used, each once ("" is none).
    pub compression: Vec<String>,
    pub compressed_bytes: u64,
    pub uncompressed_bytes: u64,
}

/// Which messages to read: topics (all when empty) and log times in `[start, end)`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Selection {
    pub topics: Vec<String>,
    pub start: Option<u64>,
    pub end: Option<u64>,
}

impl Selection {
    pub fn all() -> Self {
        Self::default()
    }
    pub fn topics<S: Into<String>>(topics: impl IntoIterator<Item = S>) -> Self {
        Self {
            topics: topics.into_iter().map(Into::into).collect(),
            ..Self::default()
        }
    }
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

/// What the file declares: schemas, channels, attachments, metadata and counts.
#[derive(Debug, Default, Clone)]
struct Catalogue {
    header: Option<(String, String)>,
    schemas: BTreeMap<u16, Arc<SchemaInfo>>,
    channels: BTreeMap<u16, Arc<ChannelInfo>>,
    attachments: Vec<AttachmentInfo>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Where the Data End record is and the data-section CRC it stores.
    data_end: Option<(u64, u32)>,
    message_count: u64,
    channel_counts: BTreeMap<u16, u64>,
    time_span: Option<(u64, u64)>,
    /// Damaged chunks met by the front-to-back scan, by offset.
    damaged: BTreeMap<u64, String>,
}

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
        let len = file
            .metadata()
            .map_err(|source| RecordingError::Open {
                path: path.clone(),
                source,
            })?
            .len();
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

    pub fn schemas(&self) -> impl Iterator<Item = &Arc<SchemaInfo>> {
        self.catalogue.schemas.values()
    }

    pub fn channels(&self) -> impl Iterator<Item = &Arc<ChannelInfo>> {
        self.catalogue.channels.values()
    }

    /// Topics in the file, sorted.
    pub fn topics(&self) -> Vec<String> {
        let set: BTreeSet<_> = self.channels().map(|c| c.topic.clone()).collect();
        set.into_iter().collect()
    }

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

    pub fn message_count(&self) -> u64 {
        self.catalogue.message_count
    }

    /// First and last message log time, when known.
    pub fn time_span(&self) -> Option<(u64, u64)> {
        self.catalogue.time_span
    }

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

/// What is left to read.
#[derive(Debug)]
enum Plan {
    Chunks(VecDeque<ChunkIndex>),
    Scan { offset: u64 },
}

/// Iterator over selected messages; see [`Recording::messages`].
pub struct Messages<'a> {
    recording: &'a Recording,
    src: Source,
    plan: Plan,
    wanted: Option<BTreeSet<u16>>,
    selection: Selection,
    buffer: VecDeque<RawMessage>,
    channels: BTreeMap<u16, Arc<ChannelInfo>>,
    schemas: BTreeMap<u16, Arc<SchemaInfo>>,
    done: bool,
}

impl Messages<'_> {
    fn keep(&self, channel_id: u16, log_time: u64) -> bool {
        self.wanted.as_ref().is_none_or(|w| w.contains(&channel_id)) && self.selection.contains_time(log_time)
    }

    /// Adds the messages of one top-level record (a chunk or a bare message) to the buffer.
    fn take_record(&mut self, offset: u64, opcode: u8, body: &[u8]) -> Result<()> {
        let path = &self.recording.path;
        let mut records = Vec::new();
        if let Err(e) = expand(path, offset, opcode, body, &mut records) {
            if opcode != op::CHUNK {
                return Err(e);
            }
            self.recording.note_damage(offset, chunk_damage(path, e)?);
            return Ok(());
        }
        for rec in records {
            match rec {
                Record::Schema { header, data } => {
                    register_schema(&mut self.schemas, header, data);
                }
                Record::Channel(ch) => {
                    register_channel(path, &self.schemas, &mut self.channels, ch)?;
                }
                Record::Message { header, data } => {
                    if !self.keep(header.channel_id, header.log_time) {
                        continue;
                    }
                    if !self.channels.contains_key(&header.channel_id) && self.recording.has_damage() {
                        continue;
                    }
                    let channel = self.channels.get(&header.channel_id).cloned().ok_or_else(|| {
                        RecordingError::Corrupt {
                            path: path.clone(),
                            offset,
                            detail: format!("message on unknown channel id {}", header.channel_id),
                        }
                    })?;
                    self.buffer.push_back(RawMessage {
                        channel,
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: data.into_owned(),
                    });
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn refill(&mut self) -> Result<()> {
        while self.buffer.is_empty() && !self.done {
            match &mut self.plan {
                Plan::Chunks(chunks) => {
                    let Some(ci) = chunks.pop_front() else {
                        self.done = true;
                        break;
                    };
                    let (opcode, body) = self.src.record_at(ci.chunk_start_offset)?;
                    if opcode != op::CHUNK {
                        return Err(RecordingError::Corrupt {
                            path: self.recording.path.clone(),
                            offset: ci.chunk_start_offset,
                            detail: "the chunk index does not point at a chunk".into(),
                        });
                    }
                    self.take_record(ci.chunk_start_offset, opcode, &body)?;
                }
                Plan::Scan { offset } => {
                    let at = *offset;
                    match self.src.next_record(at)? {
                        Step::Record { opcode, body, next } => {
                            *offset = next;
                            if opcode == op::FOOTER || opcode == op::DATA_END {
                                self.done = true;
                            } else if opcode == op::CHUNK
                                || opcode == op::MESSAGE
                                || opcode == op::SCHEMA
                                || opcode == op::CHANNEL
                            {
                                self.take_record(at, opcode, &body)?;
                            }
                        }
                        Step::End | Step::Truncated => self.done = true,
                    }
                }
            }
        }
        Ok(())
    }
}

impl Iterator for Messages<'_> {
    type Item = Result<RawMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.buffer.is_empty() {
            if let Err(e) = self.refill() {
                self.done = true;
                return Some(Err(e));
            }
        }
        self.buffer.pop_front().map(Ok)
    }
}

/// A record of the file read at a known offset.
enum Step {
    Record {
        opcode: u8,
        body: Vec<u8>,
        next: u64,
    },
    /// Clean end of the file.
    End,
    /// The record at this offset does not fit in the file.
    Truncated,
}

/// Positioned reads of the file with the path for messages.
struct Source {
    path: PathBuf,
    reader: BufReader<File>,
    len: u64,
    pos: u64,
}

impl Source {
    fn new(path: &Path, file: File, len: u64) -> Self {
        Self {
            path: path.to_path_buf(),
            reader: BufReader::with_capacity(1 << 16, file),
            len,
            pos: 0,
        }
    }

    fn io_err(&self, offset: u64, source: std::io::Error) -> RecordingError {
        RecordingError::Read {
            path: self.path.clone(),
            offset,
            source,
        }
    }

    fn seek(&mut self, offset: u64) -> Result<()> {
        if offset != self.pos {
            self.reader
                .seek(SeekFrom::Start(offset))
                .map_err(|e| self.io_err(offset, e))?;
            self.pos = offset;
        }
        Ok(())
    }

    /// Reads up to `buf.len()` bytes at `offset`; returns how many there were.
    fn read_at_most(&mut self, offset: u64, buf: &mut [u8]) -> Result<usize> {
        self.seek(offset)?;
        let mut n = 0;
        while n < buf.len() {
            match self.reader.read(&mut buf[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.io_err(offset, e)),
            }
        }
        self.pos += n as u64;
        Ok(n)
    }

    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<()> {
        let n = self.read_at_most(offset, buf)?;
        if n < buf.len() {
            return Err(RecordingError::Corrupt {
                path: self.path.clone(),
                offset,
                detail: format!("record runs past the end of the file ({} bytes)", self.len),
            });
        }
        Ok(())
    }

    /// The record starting at `offset`, or how the file ends there.
    fn next_record(&mut self, offset: u64) -> Result<Step> {
        if offset >= self.len {
            return Ok(Step::Truncated);
        }
        if offset + RECORD_PREFIX > self.len {
            // Could be the end magic of a complete file.
            if self.len - offset == mcap::MAGIC.len() as u64 {
                let mut m = [0u8; 8];
                self.read_exact_at(offset, &mut m)?;
                if m == mcap::MAGIC {
                    return Ok(Step::End);
                }
            }
            return Ok(Step::Truncated);
        }
        let mut prefix = [0u8; RECORD_PREFIX as usize];
        self.read_exact_at(offset, &mut prefix)?;
        if prefix[..8] == *mcap::MAGIC && offset + 8 == self.len {
            return Ok(Step::End);
        }
        let opcode = prefix[0];
        let len = u64::from_le_bytes(prefix[1..].try_into().expect("8 bytes"));
        let end = offset
            .checked_add(RECORD_PREFIX)
            .and_then(|v| v.checked_add(len))
            .filter(|_| len < RECORD_LIMIT);
        match end {
            Some(end) if end <= self.len => {
                let mut body = vec![0u8; len as usize];
                self.read_exact_at(offset + RECORD_PREFIX, &mut body)?;
                Ok(Step::Record {
                    opcode,
                    body,
                    next: end,
                })
            }
            _ => Ok(Step::Truncated),
        }
    }

    /// The record at `offset`, which an index says is complete.
    fn record_at(&mut self, offset: u64) -> Result<(u8, Vec<u8>)> {
        match self.next_record(offset)? {
            Step::Record { opcode, body, .. } => Ok((opcode, body)),
            _ => Err(RecordingError::Corrupt {
                path: self.path.clone(),
                offset,
                detail: "an index points past the end of the file".into(),
            }),
        }
    }
}

fn parse<'b>(path: &Path, offset: u64, opcode: u8, body: &'b [u8]) -> Result<Record<'b>> {
    parse_checked(path, offset, opcode, body)
}

/// `mcap::parse_record`, after the checks it lacks (see [`check_layout`]).
pub(crate) fn parse_checked<'b>(path: &Path, offset: u64, opcode: u8, body: &'b [u8]) -> Result<Record<'b>> {
    if let Err(detail) = check_layout(opcode, body) {
        return Err(RecordingError::Corrupt {
            path: path.to_path_buf(),
            offset,
            detail,
        });
    }
    mcap::parse_record(opcode, body).map_err(|e| RecordingError::from_mcap(path, offset, e))
}

/// Parses a top-level record and, for a chunk, decompresses it into its records. The chunk's
/// sizes and CRC are checked before any of its records is used, so a damaged chunk yields
/// nothing (see [`super::chunk`]).
fn expand<'b>(path: &Path, offset: u64, opcode: u8, body: &'b [u8], out: &mut Vec<Record<'b>>) -> Result<()> {
    match parse(path, offset, opcode, body)? {
        Record::Chunk { header, data } => out.extend(chunk_records(path, offset, &header, &data)?),
        other => out.push(other),
    }
    Ok(())
}

/// One field of a record, as far as its length matters.
#[derive(Clone, Copy)]
enum Field {
    Fixed(usize),
    /// u32 length, then that many bytes (the crate reserves the length before reading).
    Str,
    /// u32 byte length, then key-value pairs of strings.
    StrMap,
    /// u32 byte length, then fixed-size entries.
    IntMap,
}

/// Checks that every string and map a record declares fits in its body. The `mcap` crate
/// reserves a string's declared length (up to 4 GiB) before it reads it, and slices an
/// attachment's body at `len - 4` without checking that its CRC is there, so a damaged record
/// can make it allocate gigabytes or panic; a record that passes this cannot.
fn check_layout(opcode: u8, body: &[u8]) -> std::result::Result<(), String> {
    use Field::{Fixed, IntMap, Str, StrMap};
    let fields: &[Field] = match opcode {
        op::HEADER => &[Str, Str],
        op::SCHEMA => &[Fixed(2), Str, Str],
        op::CHANNEL => &[Fixed(4), Str, Str, StrMap],
        op::CHUNK => &[Fixed(28), Str],
        op::CHUNK_INDEX => &[Fixed(32), IntMap, Fixed(8), Str],
        // Data length and CRC follow the strings.
        op::ATTACHMENT => &[Fixed(16), Str, Str, Fixed(12)],
        op::ATTACHMENT_INDEX => &[Fixed(40), Str, Str],
        op::METADATA => &[Str, StrMap],
        op::METADATA_INDEX => &[Fixed(16), Str],
        _ => &[],
    };
    let too_short = |at: usize| {
        format!(
            "a field at byte {at} of the record runs past its end ({} bytes)",
            body.len()
        )
    };
    let u32_at = |at: usize| -> std::result::Result<usize, String> {
        let b = body.get(at..at + 4).ok_or_else(|| too_short(at))?;
        Ok(u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)
    };
    let skip = |at: usize, n: usize| -> std::result::Result<usize, String> {
        at.checked_add(n)
            .filter(|&end| end <= body.len())
            .ok_or_else(|| too_short(at))
    };
    let string = |at: usize| skip(at + 4, u32_at(at)?);
    let mut at = 0usize;
    for &field in fields {
        at = match field {
            Fixed(n) => skip(at, n)?,
            Str => string(at)?,
            IntMap => skip(at + 4, u32_at(at)?)?,
            StrMap => {
                let end = skip(at + 4, u32_at(at)?)?;
                let mut p = at + 4;
                while p < end {
                    p = string(string(p)?)?;
                }
                p
            }
        };
    }
    Ok(())
}

fn register_schema(
    schemas: &mut BTreeMap<u16, Arc<SchemaInfo>>,
    header: mcap::records::SchemaHeader,
    data: Cow<'_, [u8]>,
) {
    schemas.entry(header.id).or_insert_with(|| {
        Arc::new(SchemaInfo {
            id: header.id,
            name: header.name,
            encoding: header.encoding,
            data: data.into_owned(),
        })
    });
}

fn register_channel(
    path: &Path,
    schemas: &BTreeMap<u16, Arc<SchemaInfo>>,
    channels: &mut BTreeMap<u16, Arc<ChannelInfo>>,
    ch: mcap::records::Channel,
) -> Result<()> {
    if channels.contains_key(&ch.id) {
        return Ok(());
    }
    let schema = if ch.schema_id == 0 {
        None
    } else {
        Some(
            schemas
                .get(&ch.schema_id)
                .cloned()
                .ok_or_else(|| RecordingError::UnknownSchema {
                    path: path.to_path_buf(),
                    topic: ch.topic.clone(),
                    channel_id: ch.id,
                    schema_id: ch.schema_id,
                })?,
        )
    };
    channels.insert(
        ch.id,
        Arc::new(ChannelInfo {
            id: ch.id,
            topic: ch.topic,
            message_encoding: ch.message_encoding,
            metadata: ch.metadata,
            schema,
        }),
    );
    Ok(())
}

fn widen(span: &mut Option<(u64, u64)>, t: u64) {
    *span = Some(match *span {
        None => (t, t),
        Some((a, b)) => (a.min(t), b.max(t)),
    });
}

/// What a summary section holds.
struct SummaryContents {
    catalogue: Catalogue,
    chunk_indexes: Vec<ChunkIndex>,
    statistics: Option<mcap::records::Statistics>,
}

impl SummaryContents {
    /// Whether the summary alone says where every message is: statistics that count them,
    /// every channel declared, and a chunk index for each chunk (none needed when empty).
    fn usable(&self) -> bool {
        let Some(st) = &self.statistics else { return false };
        let channels_known = self.catalogue.channels.len() as u64 == u64::from(st.channel_count);
        let chunks_known = st.chunk_count > 0 && self.chunk_indexes.len() as u64 == u64::from(st.chunk_count);
        channels_known && (st.message_count == 0 || chunks_known)
    }
}

/// Reads the summary section through the footer. `Ok(None)` when the file has no complete
/// footer or no summary; an error when the summary is there but damaged.
fn read_summary(src: &mut Source) -> Result<Option<SummaryContents>> {
    let magic_len = mcap::MAGIC.len() as u64;
    let footer_len = RECORD_PREFIX + FOOTER_BODY;
    if src.len < 2 * magic_len + footer_len {
        return Ok(None);
    }
    let mut tail = vec![0u8; (footer_len + magic_len) as usize];
    let footer_at = src.len - footer_len - magic_len;
    src.read_exact_at(footer_at, &mut tail)?;
    if tail[footer_len as usize..] != *mcap::MAGIC || tail[0] != op::FOOTER {
        return Ok(None);
    }
    let summary_start = u64::from_le_bytes(tail[9..17].try_into().expect("8 bytes"));
    let summary_crc = u32::from_le_bytes(tail[25..29].try_into().expect("4 bytes"));
    if summary_start == 0 {
        return Ok(None);
    }
    if summary_start < magic_len || summary_start > footer_at {
        return Err(RecordingError::Corrupt {
            path: src.path.clone(),
            offset: footer_at,
            detail: format!("footer points at a summary at byte {summary_start}, outside the file"),
        });
    }
    let mut summary = vec![0u8; (footer_at - summary_start) as usize];
    src.read_exact_at(summary_start, &mut summary)?;
    if summary_crc != 0 {
        let mut h = crc32fast::Hasher::new();
        h.update(&summary);
        h.update(&tail[..25]);
        let calculated = h.finalize();
        if calculated != summary_crc {
            return Err(RecordingError::Crc {
                path: src.path.clone(),
                what: "summary section",
                offset: summary_start,
                saved: summary_crc,
                calculated,
            });
        }
    }
    let mut cat = Catalogue {
        data_end: data_end_before(src, summary_start)?,
        ..Catalogue::default()
    };
    let mut chunk_indexes = Vec::new();
    let mut metadata_indexes = Vec::new();
    let mut statistics = None;
    let mut pos = 0usize;
    while pos < summary.len() {
        let offset = summary_start + pos as u64;
        let corrupt = |detail: &str| RecordingError::Corrupt {
            path: src.path.clone(),
            offset,
            detail: detail.to_string(),
        };
        if pos + RECORD_PREFIX as usize > summary.len() {
            return Err(corrupt("summary section ends inside a record"));
        }
        let opcode = summary[pos];
        let len = u64::from_le_bytes(summary[pos + 1..pos + 9].try_into().expect("8 bytes")) as usize;
        let body_start = pos + RECORD_PREFIX as usize;
        let Some(body) = summary.get(body_start..body_start.saturating_add(len)) else {
            return Err(corrupt("summary record runs past the footer"));
        };
        match parse(&src.path, offset, opcode, body)? {
            Record::Schema { header, data } => register_schema(&mut cat.schemas, header, data),
            Record::Channel(ch) => register_channel(&src.path, &cat.schemas, &mut cat.channels, ch)?,
            Record::ChunkIndex(ci) => chunk_indexes.push(ci),
            Record::AttachmentIndex(ai) => cat.attachments.push(AttachmentInfo {
                offset: ai.offset,
                length: ai.length,
                name: ai.name,
                media_type: ai.media_type,
                log_time: ai.log_time,
                create_time: ai.create_time,
                data_size: ai.data_size,
            }),
            Record::MetadataIndex(mi) => metadata_indexes.push(mi),
            Record::Statistics(st) => {
                cat.message_count = st.message_count;
                cat.channel_counts = st.channel_message_counts.clone();
                if st.message_count > 0 {
                    cat.time_span = Some((st.message_start_time, st.message_end_time));
                }
                statistics = Some(st);
            }
            _ => {}
        }
        pos = body_start + len;
    }
    for mi in metadata_indexes {
        let (opcode, body) = src.record_at(mi.offset)?;
        if let Record::Metadata(m) = parse(&src.path, mi.offset, opcode, &body)? {
            cat.metadata.push((m.name, m.metadata));
        }
    }
    // The header record is the first one after the magic.
    if let Step::Record {
        opcode: op::HEADER,
        body,
        ..
    } = src.next_record(magic_len)?
    {
        if let Record::Header(h) = parse(&src.path, magic_len, op::HEADER, &body)? {
            cat.header = Some((h.profile, h.library));
        }
    }
    Ok(Some(SummaryContents {
        catalogue: cat,
        chunk_indexes,
        statistics,
    }))
}

/// The Data End record that ends right before `at` (the summary), with its CRC, if there is one.
fn data_end_before(src: &mut Source, at: u64) -> Result<Option<(u64, u32)>> {
    const DATA_END_LEN: u64 = RECORD_PREFIX + 4;
    if at < mcap::MAGIC.len() as u64 + DATA_END_LEN {
        return Ok(None);
    }
    let offset = at - DATA_END_LEN;
    let mut rec = [0u8; DATA_END_LEN as usize];
    src.read_exact_at(offset, &mut rec)?;
    let len = u64::from_le_bytes(rec[1..9].try_into().expect("8 bytes"));
    Ok((rec[0] == op::DATA_END && len == 4).then(|| {
        (
            offset,
            u32::from_le_bytes(rec[9..13].try_into().expect("4 bytes")),
        )
    }))
}

/// Scans the whole file front to back, collecting what it declares and counting messages.
/// Returns the catalogue, the byte where the scan stopped and whether that was a truncation.
/// The problem of a chunk that cannot be read (a CRC mismatch, data that does not
/// decompress, records that do not fit), without the file name; other errors pass through.
fn chunk_damage(path: &Path, e: RecordingError) -> Result<String> {
    match e {
        RecordingError::Crc { .. } | RecordingError::Corrupt { .. } => {
            let text = e.to_string();
            let prefix = format!("{}: ", path.display());
            Ok(text
                .strip_prefix(&prefix)
                .map_or_else(|| text.clone(), str::to_string))
        }
        e => Err(e),
    }
}

fn scan_catalogue(src: &mut Source) -> Result<(Catalogue, u64, bool)> {
    let mut cat = Catalogue::default();
    let mut offset = mcap::MAGIC.len() as u64;
    loop {
        match src.next_record(offset)? {
            Step::End => return Ok((cat, offset, false)),
            Step::Truncated => return Ok((cat, offset, true)),
            Step::Record { opcode, body, next } => {
                if opcode == op::FOOTER {
                    // A footer with nothing (or not the magic) after it is still a complete data section.
                    let complete = next + mcap::MAGIC.len() as u64 == src.len;
                    return Ok((cat, next, !complete));
                }
                let mut records = Vec::new();
                if let Err(e) = expand(&src.path, offset, opcode, &body, &mut records) {
                    if opcode != op::CHUNK {
                        return Err(e);
                    }
                    cat.damaged.insert(offset, chunk_damage(&src.path, e)?);
                    offset = next;
                    continue;
                }
                for rec in records {
                    match rec {
                        Record::Header(h) => cat.header = Some((h.profile, h.library)),
                        Record::Schema { header, data } => register_schema(&mut cat.schemas, header, data),
                        Record::Channel(ch) => {
                            register_channel(&src.path, &cat.schemas, &mut cat.channels, ch)?
                        }
                        Record::Message { header, .. } => {
                            if !cat.channels.contains_key(&header.channel_id) {
                                if !cat.damaged.is_empty() {
                                    // Its channel record was in a damaged chunk: lost with it.
                                    continue;
                                }
                                return Err(RecordingError::Corrupt {
                                    path: src.path.clone(),
                                    offset,
                                    detail: format!("message on unknown channel id {}", header.channel_id),
                                });
                            }
                            cat.message_count += 1;
                            *cat.channel_counts.entry(header.channel_id).or_default() += 1;
                            widen(&mut cat.time_span, header.log_time);
                        }
                        Record::Attachment { header, data, .. } => cat.attachments.push(AttachmentInfo {
                            offset,
                            length: next - offset,
                            name: header.name,
                            media_type: header.media_type,
                            log_time: header.log_time,
                            create_time: header.create_time,
                            data_size: data.len() as u64,
                        }),
                        Record::Metadata(m) => cat.metadata.push((m.name, m.metadata)),
                        Record::DataEnd(d) => cat.data_end = Some((offset, d.data_section_crc)),
                        _ => {}
                    }
                }
                offset = next;
            }
        }
    }
}
