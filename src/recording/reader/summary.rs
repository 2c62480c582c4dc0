//! The summary section, read through the footer.

use mcap::records::{op, ChunkIndex, Record};

use crate::recording::error::{RecordingError, Result};

use super::catalogue::{register_channel, register_schema, Catalogue};
use super::source::{parse, Source, Step};
use super::{AttachmentInfo, FOOTER_BODY, RECORD_PREFIX};

/// What a summary section holds.
pub(super) struct SummaryContents {
    pub(super) catalogue: Catalogue,
    pub(super) chunk_indexes: Vec<ChunkIndex>,
    pub(super) statistics: Option<mcap::records::Statistics>,
}

impl SummaryContents {
    /// Whether the summary alone says where every message is: statistics that count them,
    /// every channel declared, and a chunk index for each chunk (none needed when empty).
    pub(super) fn usable(&self) -> bool {
        let Some(st) = &self.statistics else { return false };
        let channels_known = self.catalogue.channels.len() as u64 == u64::from(st.channel_count);
        let chunks_known = st.chunk_count > 0 && self.chunk_indexes.len() as u64 == u64::from(st.chunk_count);
        channels_known && (st.message_count == 0 || chunks_known)
    }
}

/// Reads the summary section through the footer. `Ok(None)` when the file has no complete
/// footer or no summary; an error when the summary is there but damaged.
pub(super) fn read_summary(src: &mut Source) -> Result<Option<SummaryContents>> {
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
