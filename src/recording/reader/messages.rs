//! The iterator over selected messages: through the chunk index, or by scanning.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::sync::Arc;

use mcap::records::{op, ChunkIndex, Record};

use crate::recording::error::{RecordingError, Result};

use super::catalogue::{chunk_damage, register_channel, register_schema};
use super::source::{expand, Source, Step};
use super::{ChannelInfo, RawMessage, Recording, SchemaInfo, Selection};

/// What is left to read.
#[derive(Debug)]
pub(super) enum Plan {
    Chunks(VecDeque<ChunkIndex>),
    Scan { offset: u64 },
}

/// Iterator over selected messages; see [`Recording::messages`].
pub struct Messages<'a> {
    pub(super) recording: &'a Recording,
    pub(super) src: Source,
    pub(super) plan: Plan,
    pub(super) wanted: Option<BTreeSet<u16>>,
    pub(super) selection: Selection,
    pub(super) buffer: VecDeque<RawMessage>,
    pub(super) channels: BTreeMap<u16, Arc<ChannelInfo>>,
    pub(super) schemas: BTreeMap<u16, Arc<SchemaInfo>>,
    pub(super) done: bool,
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
