//! Chunk decoding with every size checked before it is allocated.
//!
//! The `mcap` crate's chunk reader sizes its output buffer from the chunk header's
//! `uncompressed_size` (zero-filled), and reads the length of each inner record from the
//! decompressed bytes before the chunk CRC is known, so a damaged chunk can make it allocate
//! whatever eight bytes of garbage say, or overflow an addition. This module does the same job
//! in an order that cannot: bound the declared size by a limit and by what the compressed data
//! can expand to, decompress into a buffer of exactly that capacity, check the size and CRC,
//! then walk the inner records checking each length against the bytes left in the chunk.

use std::io::Read;
use std::path::Path;

use mcap::records::{ChunkHeader, Record};

use super::error::{RecordingError, Result};

/// The largest uncompressed chunk read. The project writes 1 MiB chunks (512 KiB in
/// campaigns); other tools write a few MiB.
pub(crate) const CHUNK_LIMIT: u64 = 1 << 30;

/// lz4 cannot expand one input byte into more than 255 output bytes.
const LZ4_MAX_RATIO: u64 = 255;
/// Largest output of one compressed zstd block (RFC 8878, Block_Maximum_Size).
const ZSTD_BLOCK_MAX: u64 = 128 * 1024;
const ZSTD_MAGIC: u32 = 0xFD2F_B528;

/// Opcode + record length that starts every record.
const PREFIX: usize = 9;

/// The records of one chunk, decompressed and CRC-checked; `offset` is the chunk's byte in
/// the file, for messages.
pub(crate) fn chunk_records(
    path: &Path,
    offset: u64,
    header: &ChunkHeader,
    data: &[u8],
) -> Result<Vec<Record<'static>>> {
    let corrupt = |detail: String| RecordingError::Corrupt {
        path: path.to_path_buf(),
        offset,
        detail,
    };
    if !matches!(header.compression.as_str(), "" | "zstd" | "lz4") {
        // Not damage but a file this reader cannot read: refused as a whole, by name.
        return Err(RecordingError::Invalid {
            path: path.to_path_buf(),
            detail: format!(
                "chunk at byte {offset}: compression `{}` is not supported (zstd, lz4 or none)",
                header.compression
            ),
        });
    }
    let declared = header.uncompressed_size;
    let bound = expansion_bound(&header.compression, data).map_err(|d| corrupt(d.to_string()))?;
    if declared > CHUNK_LIMIT {
        return Err(corrupt(format!(
            "chunk declares {declared} uncompressed bytes, more than the {CHUNK_LIMIT}-byte limit"
        )));
    }
    if declared > bound {
        return Err(corrupt(format!(
            "chunk declares {declared} uncompressed bytes; its {} {} bytes can hold at most {bound}",
            data.len(),
            compression_name(&header.compression)
        )));
    }
    let size = declared as usize;
    let plain = decompress(&header.compression, data, size).map_err(corrupt)?;
    if plain.len() != size {
        return Err(corrupt(format!(
            "chunk decompresses to {} bytes, its header says {size}",
            plain.len()
        )));
    }
    if header.uncompressed_crc != 0 {
        let calculated = crc32fast::hash(&plain);
        if calculated != header.uncompressed_crc {
            return Err(RecordingError::Crc {
                path: path.to_path_buf(),
                what: "chunk",
                offset,
                saved: header.uncompressed_crc,
                calculated,
            });
        }
    }
    let mut out = Vec::new();
    let mut pos = 0usize;
    while pos < plain.len() {
        let left = plain.len() - pos;
        if left < PREFIX {
            return Err(corrupt(format!(
                "chunk ends inside a record header (byte {pos} of its {size} uncompressed bytes)"
            )));
        }
        let opcode = plain[pos];
        let len = u64::from_le_bytes(plain[pos + 1..pos + PREFIX].try_into().expect("8 bytes"));
        if len > (left - PREFIX) as u64 {
            return Err(corrupt(format!(
                "record at byte {pos} of the chunk's {size} uncompressed bytes claims {len} bytes, \
                 past the chunk's end"
            )));
        }
        let body = &plain[pos + PREFIX..pos + PREFIX + len as usize];
        let rec = super::reader::parse_checked(path, offset, opcode, body)?;
        out.push(rec.into_owned());
        pos += PREFIX + len as usize;
    }
    Ok(out)
}

fn compression_name(c: &str) -> &str {
    if c.is_empty() {
        "uncompressed"
    } else {
        c
    }
}

/// The most bytes `data` can decompress to, from its own structure.
fn expansion_bound(compression: &str, data: &[u8]) -> std::result::Result<u64, String> {
    match compression {
        "" => Ok(data.len() as u64),
        "zstd" => zstd_bound(data),
        "lz4" => Ok((data.len() as u64).saturating_mul(LZ4_MAX_RATIO)),
        other => Err(format!(
            "chunk compression `{other}` is not supported (zstd, lz4 or none)"
        )),
    }
}

/// Walks the frame and block headers of zstd data (RFC 8878) without decoding anything, and
/// adds up the most each frame can produce: its content size when the frame states it, else
/// the sizes of its raw and RLE blocks and 128 KiB for each compressed block.
fn zstd_bound(data: &[u8]) -> std::result::Result<u64, String> {
    let malformed =
        |at: usize, what: &str| format!("zstd data malformed at byte {at} of the chunk's data: {what}");
    let byte = |at: usize| {
        data.get(at)
            .copied()
            .ok_or_else(|| malformed(at, "it ends early"))
    };
    let le = |at: usize, n: usize| -> std::result::Result<u64, String> {
        let b = data
            .get(at..at + n)
            .ok_or_else(|| malformed(at, "it ends early"))?;
        Ok(b.iter().rev().fold(0u64, |v, &x| (v << 8) | u64::from(x)))
    };
    let mut total = 0u64;
    let mut pos = 0usize;
    while pos < data.len() {
        let magic = le(pos, 4)? as u32;
        if magic & 0xFFFF_FFF0 == 0x184D_2A50 {
            // A skippable frame: no output.
            let n = le(pos + 4, 4)? as usize;
            pos = pos
                .checked_add(8 + n)
                .filter(|&p| p <= data.len())
                .ok_or_else(|| malformed(pos, "a skippable frame runs past the end"))?;
            continue;
        }
        if magic != ZSTD_MAGIC {
            return Err(malformed(pos, "not a zstd frame"));
        }
        let fhd = byte(pos + 4)?;
        let fcs_flag = fhd >> 6;
        let single_segment = fhd & 0x20 != 0;
        let checksum = fhd & 0x04 != 0;
        let dict_len = [0usize, 1, 2, 4][usize::from(fhd & 0x03)];
        let fcs_len = match fcs_flag {
            0 if single_segment => 1,
            0 => 0,
            1 => 2,
            2 => 4,
            _ => 8,
        };
        let mut at = pos + 5 + usize::from(!single_segment) + dict_len;
        let content_size = match fcs_len {
            0 => None,
            2 => Some(le(at, 2)? + 256),
            n => Some(le(at, n)?),
        };
        at += fcs_len;
        let mut blocks = 0u64;
        loop {
            let h = le(at, 3)?;
            let last = h & 1 != 0;
            let size = h >> 3;
            at += 3;
            let (stored, produced) = match (h >> 1) & 3 {
                0 => (size, size),
                1 => (1, size),
                2 => (size, ZSTD_BLOCK_MAX),
                _ => return Err(malformed(at - 3, "reserved block type")),
            };
            if size > ZSTD_BLOCK_MAX {
                return Err(malformed(at - 3, "block larger than 128 KiB"));
            }
            at = at
                .checked_add(stored as usize)
                .filter(|&p| p <= data.len())
                .ok_or_else(|| malformed(at - 3, "a block runs past the end"))?;
            blocks = blocks.saturating_add(produced);
            if last {
                break;
            }
        }
        if checksum {
            at += 4;
            if at > data.len() {
                return Err(malformed(pos, "the frame's checksum is missing"));
            }
        }
        total = total.saturating_add(content_size.map_or(blocks, |c| c.min(blocks)));
        pos = at;
    }
    Ok(total)
}

/// Decompresses `data` into a buffer of capacity `size`; never writes more.
fn decompress(compression: &str, data: &[u8], size: usize) -> std::result::Result<Vec<u8>, String> {
    match compression {
        "" => Ok(data.to_vec()),
        "zstd" => {
            let mut out = Vec::with_capacity(size);
            let mut z = zstd::bulk::Decompressor::new().map_err(|e| format!("zstd: {e}"))?;
            z.decompress_to_buffer(data, &mut out).map_err(|e| {
                format!("zstd data does not decompress to the {size} bytes the chunk declares: {e}")
            })?;
            Ok(out)
        }
        "lz4" => {
            let mut out = Vec::with_capacity(size);
            let decoder = lz4::Decoder::new(data).map_err(|e| format!("lz4: {e}"))?;
            decoder
                .take(size as u64 + 1)
                .read_to_end(&mut out)
                .map_err(|e| format!("lz4 data does not decompress: {e}"))?;
            Ok(out)
        }
        other => Err(format!(
            "chunk compression `{other}` is not supported (zstd, lz4 or none)"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zstd_bound_covers_real_frames_and_rejects_garbage() {
        for data in [
            b"".to_vec(),
            vec![7u8; 1 << 20],
            (0..300_000u32).map(|i| (i * 31 % 251) as u8).collect(),
        ] {
            for level in [1, 19] {
                let z = zstd::bulk::compress(&data, level).unwrap();
                let bound = zstd_bound(&z).unwrap();
                assert!(bound >= data.len() as u64, "{bound} < {}", data.len());
                // Two frames back to back hold twice as much.
                let two = [z.clone(), z].concat();
                assert!(zstd_bound(&two).unwrap() >= 2 * data.len() as u64);
            }
        }
        assert!(zstd_bound(b"not zstd at all").is_err());
        let z = zstd::bulk::compress(&[1u8; 1000], 3).unwrap();
        assert!(zstd_bound(&z[..z.len() - 2]).is_err());
    }

    #[test]
    fn a_declared_size_beyond_the_data_is_refused_before_allocating() {
        let plain = vec![0u8; 4096];
        let z = zstd::bulk::compress(&plain, 3).unwrap();
        let header = ChunkHeader {
            message_start_time: 0,
            message_end_time: 0,
            uncompressed_size: u64::MAX / 2,
            uncompressed_crc: 0,
            compression: "zstd".into(),
            compressed_size: z.len() as u64,
        };
        let e = chunk_records(Path::new("x.mcap"), 39, &header, &z).unwrap_err();
        assert!(e.to_string().contains("limit"), "{e}");
        let header = ChunkHeader {
            uncompressed_size: 1 << 29,
            ..header
        };
        let e = chunk_records(Path::new("x.mcap"), 39, &header, &z).unwrap_err();
        assert!(e.to_string().contains("can hold at most"), "{e}");
    }
}
