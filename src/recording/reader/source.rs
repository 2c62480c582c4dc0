//! Positioned reads of the file and the framing of its records: opcode, length, the
//! layout of each record's body checked before the `mcap` crate parses it.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::{op, Record};

use crate::recording::chunk::chunk_records;
use crate::recording::error::{RecordingError, Result};

use super::{RECORD_LIMIT, RECORD_PREFIX};

/// A record of the file read at a known offset.
pub(super) enum Step {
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
pub(super) struct Source {
    pub(super) path: PathBuf,
    pub(super) reader: BufReader<File>,
    pub(super) len: u64,
    pub(super) pos: u64,
}

impl Source {
    pub(super) fn new(path: &Path, file: File, len: u64) -> Self {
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
    pub(super) fn read_at_most(&mut self, offset: u64, buf: &mut [u8]) -> Result<usize> {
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

    pub(super) fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<()> {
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
    pub(super) fn next_record(&mut self, offset: u64) -> Result<Step> {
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
    pub(super) fn record_at(&mut self, offset: u64) -> Result<(u8, Vec<u8>)> {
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

pub(super) fn parse<'b>(path: &Path, offset: u64, opcode: u8, body: &'b [u8]) -> Result<Record<'b>> {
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
pub(super) fn expand<'b>(
    path: &Path,
    offset: u64,
    opcode: u8,
    body: &'b [u8],
    out: &mut Vec<Record<'b>>,
) -> Result<()> {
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
