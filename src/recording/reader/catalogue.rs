//! What the file declares (schemas, channels, attachments, metadata, counts), from its
//! summary or from a front-to-back scan.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use mcap::records::{op, Record};

use crate::recording::error::{RecordingError, Result};

use super::source::{expand, Source, Step};
use super::{AttachmentInfo, ChannelInfo, SchemaInfo};

/// What the file declares: schemas, channels, attachments, metadata and counts.
#[derive(Debug, Default, Clone)]
pub(super) struct Catalogue {
    pub(super) header: Option<(String, String)>,
    pub(super) schemas: BTreeMap<u16, Arc<SchemaInfo>>,
    pub(super) channels: BTreeMap<u16, Arc<ChannelInfo>>,
    pub(super) attachments: Vec<AttachmentInfo>,
    pub(super) metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Where the Data End record is and the data-section CRC it stores.
    pub(super) data_end: Option<(u64, u32)>,
    pub(super) message_count: u64,
    pub(super) channel_counts: BTreeMap<u16, u64>,
    pub(super) time_span: Option<(u64, u64)>,
    /// Damaged chunks met by the front-to-back scan, by offset.
    pub(super) damaged: BTreeMap<u64, String>,
}

pub(super) fn register_schema(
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

pub(super) fn register_channel(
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

/// The problem of a chunk that cannot be read (a CRC mismatch, data that does not
/// decompress, records that do not fit), without the file name; other errors pass through.
pub(super) fn chunk_damage(path: &Path, e: RecordingError) -> Result<String> {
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

/// Scans the whole file front to back, collecting what it declares and counting messages.
/// Returns the catalogue, the byte where the scan stopped and whether that was a truncation.
pub(super) fn scan_catalogue(src: &mut Source) -> Result<(Catalogue, u64, bool)> {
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
