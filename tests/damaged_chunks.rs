//! A recording with one damaged chunk in the middle is read as a cut file is: the messages of
//! every good chunk, nothing of the damaged one, and a warning that names it. Only `inspect`,
//! the file's checker, calls it an error.

use crate::common;

use std::path::Path;

use common::{seastate, stderr, Example};
use seastate::recording::{Recording, Selection};

const OP_CHUNK: u8 = 0x06;
const OP_MESSAGE: u8 = 0x05;
const OP_DATA_END: u8 = 0x0F;
/// A chunk's body up to its records: start, end, uncompressed size (u64 each), CRC (u32),
/// compression ("zstd", with its u32 length), records length (u64).
const CHUNK_HEADER: usize = 8 + 8 + 8 + 4 + 4 + 4 + 8;

/// The top-level records of the data section: (offset, opcode, body length).
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((at, bytes[at], len));
        at += 9 + len;
    }
    out
}

/// How many messages the (zstd) chunk at `at` holds.
fn messages_in_chunk(bytes: &[u8], at: usize, len: usize) -> usize {
    let body = &bytes[at + 9..at + 9 + len];
    let size = u64::from_le_bytes(body[16..24].try_into().unwrap()) as usize;
    let plain = zstd::bulk::decompress(&body[CHUNK_HEADER..], size).unwrap();
    let (mut n, mut q) = (0, 0);
    while q + 9 <= plain.len() {
        n += usize::from(plain[q] == OP_MESSAGE);
        q += 9 + u64::from_le_bytes(plain[q + 1..q + 9].try_into().unwrap()) as usize;
    }
    n
}

fn topic_and_times(path: &Path) -> Vec<(String, u64)> {
    let rec = Recording::open(path).unwrap();
    rec.messages(&Selection::all())
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time)
        })
        .collect()
}

/// An example recording of many small chunks, and a copy with one byte of the compressed data
/// of a chunk in the middle flipped: (original, damaged, the chunk's offset, its messages).
fn damaged_example(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf, usize, usize) {
    let original = dir.join("original.mcap");
    Example {
        duration: 20.0,
        chunk_size: 16 << 10,
        ..Example::default()
    }
    .write(&original)
    .unwrap();
    let mut bytes = std::fs::read(&original).unwrap();
    let chunks: Vec<_> = records(&bytes).into_iter().filter(|r| r.1 == OP_CHUNK).collect();
    assert!(chunks.len() >= 10, "{} chunks", chunks.len());
    let (at, _, len) = chunks[chunks.len() / 2];
    let lost = messages_in_chunk(&bytes, at, len);
    bytes[at + 9 + CHUNK_HEADER + 100] ^= 0x5A;
    let damaged = dir.join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    (original, damaged, at, lost)
}

/// `read` is `all` with one contiguous run of `lost` messages taken out.
fn assert_one_run_missing(all: &[(String, u64)], read: &[(String, u64)], lost: usize) {
    assert_eq!(read.len() + lost, all.len());
    let i = all.iter().zip(read).take_while(|(a, b)| a == b).count();
    assert!(i < all.len());
    assert_eq!(&read[..i], &all[..i]);
    assert_eq!(
        &read[i..],
        &all[i + lost..],
        "everything after the damaged chunk is read"
    );
}

#[test]
fn a_damaged_chunk_costs_its_messages_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let (original, damaged, at, lost) = damaged_example(dir.path());
    assert!(lost > 0);
    let all = topic_and_times(&original);

    // Through the index.
    let read = topic_and_times(&damaged);
    assert_one_run_missing(&all, &read, lost);
    let rec = Recording::open(&damaged).unwrap();
    assert!(rec.recovery_warning().is_none(), "nothing known before reading");
    rec.messages(&Selection::all()).unwrap().for_each(|m| {
        m.unwrap();
    });
    let warning = rec.recovery_warning().unwrap();
    assert!(
        warning.contains(&format!(
            "1 damaged chunk skipped, its messages lost, the other chunks read: chunk at byte {at}: CRC mismatch"
        )),
        "{warning}"
    );
    assert_eq!(rec.damaged_chunks().len(), 1);
    assert_eq!(rec.damaged_chunks()[0].offset, at as u64);

    // Front to back: the same file without its summary (cut at the Data End record).
    let bytes = std::fs::read(&damaged).unwrap();
    let end = records(&bytes)
        .into_iter()
        .find(|r| r.1 == OP_DATA_END)
        .unwrap()
        .0;
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..end]).unwrap();
    let rec = Recording::open(&cut).unwrap();
    assert_eq!(rec.damaged_chunks().len(), 1, "the scan at open finds it");
    assert_eq!(rec.message_count() as usize, all.len() - lost);
    assert_one_run_missing(&all, &topic_and_times(&cut), lost);
    let warning = rec.recovery_warning().unwrap();
    assert!(
        warning.contains("truncated") && warning.contains(&format!("chunk at byte {at}")),
        "{warning}"
    );
}

#[test]
fn stages_read_past_a_damaged_chunk_and_inspect_calls_it_an_error() {
    let dir = tempfile::tempdir().unwrap();
    // A simulated record long enough for several 1-MiB chunks.
    let original = common::simulate_cli(dir.path(), "sim.mcap", &["--duration", "120"]);
    let mut bytes = std::fs::read(&original).unwrap();
    let chunks: Vec<_> = records(&bytes).into_iter().filter(|r| r.1 == OP_CHUNK).collect();
    assert!(chunks.len() >= 3, "{} chunks", chunks.len());
    let at = chunks[chunks.len() / 2].0;
    bytes[at + 9 + CHUNK_HEADER + 100] ^= 0x5A;
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    let out = dir.path().join("fused.mcap");
    let o = seastate(&["fuse", damaged.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    let named = format!("chunk at byte {at}: CRC mismatch");
    assert!(
        err.lines()
            .any(|l| l.starts_with("seastate: warning:") && l.contains(&named)),
        "{err}"
    );
    // The seconds lost with the chunk split the fused signal rather than being bridged.
    let fused = Recording::open(&out).unwrap();
    let report = fused.attachment_json("fusion.json").unwrap().unwrap();
    assert!(report["warnings"].to_string().contains(&named), "{report}");
    assert!(
        report["warnings"].to_string().contains("too long to bridge"),
        "{report}"
    );

    let o = seastate(&["inspect", damaged.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.lines()
            .any(|l| l.starts_with("seastate: error:") && l.contains(&named)),
        "{err}"
    );
}
