//! Damaged recordings: every stage fails with one clear line and exit 1, never a panic or an
//! abort, and no allocation is larger than the file can justify.
//!
//! `fixtures/fuzz-repro/` holds recordings of `seastate simulate` with one mutation each (see
//! its README); a seeded mutation loop covers their kinds and more.

use crate::common;

use std::path::{Path, PathBuf};

use common::mutate::Rng;
use common::{seastate, stderr, Example};

/// Runs `f` and returns its result with the largest single allocation it made on this thread
/// (the test binary's allocator, tests/common/alloc.rs).
fn largest_allocation<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let (r, usage) = common::alloc::measured(f);
    (r, usage.largest)
}

/// A chunk of the project's recordings is at most 1 MiB uncompressed; reading a damaged file
/// may allocate that and a little more, never what a corrupt length field says.
const ALLOCATION_BOUND: usize = 16 << 20;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/fuzz-repro")
        .join(name)
}

const R1: &str = "R1-zstd-byte-123055-set-00-alloc-abort.mcap";
const R2: &str = "R2-zstd-byte-121369-set-ff-capacity-overflow.mcap";
const R3: &str = "R3-inner-message-length-max.mcap";
const R4: &str = "R4-slow-failure-huge-allocation.mcap";

/// Each reproducer and the problem its one line must name.
const REPRODUCERS: [(&str, &str); 4] = [
    (R1, "chunk at byte 39: CRC mismatch (stored 6f294368, computed 7ab96896); the file is corrupt"),
    (R2, "chunk at byte 39: CRC mismatch (stored 6f294368, computed 17a53c50); the file is corrupt"),
    (
        R3,
        "corrupt record at byte 39: record at byte 18065 of the chunk's 693225 uncompressed bytes claims 18446744073709551615 bytes, past the chunk's end",
    ),
    (
        R4,
        "corrupt record at byte 39: record at byte 178437 of the chunk's 1048623 uncompressed bytes claims 4294967295 bytes, past the chunk's end",
    ),
];

#[test]
fn the_undamaged_original_reads_cleanly() {
    let (n, largest) = largest_allocation(|| common::read_everything(&fixture("S.mcap")).unwrap());
    assert!(n > 1000, "{n} messages");
    assert!(largest <= ALLOCATION_BOUND, "{largest} bytes");
    let o = seastate(&["inspect", fixture("S.mcap").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn each_reproducer_is_one_error_with_bounded_allocation() {
    for (name, problem) in REPRODUCERS {
        let path = fixture(name);
        let (r, largest) = largest_allocation(|| common::read_everything(&path));
        let e = r.unwrap_err().to_string();
        assert_eq!(e, format!("{}: {problem}", path.display()));
        // R4 once zero-filled a 4 GiB buffer before failing; R1 asked for 3.4e18 bytes.
        assert!(
            largest <= ALLOCATION_BOUND,
            "{name}: largest allocation {largest} bytes"
        );
    }
}

/// The stage's command line for `input`, writing under `out`. Recordings straight from
/// `simulate` are fused on the fly, so annotate and dataset reach the damaged chunks.
fn stage_args(stage: &str, input: &Path, out: &Path, simulated: bool) -> Vec<String> {
    let i = input.to_str().unwrap().to_string();
    let o = |name: &str| out.join(name).to_str().unwrap().to_string();
    let mut args: Vec<String> = match stage {
        "inspect" => vec!["inspect".into(), i],
        "fuse" => vec!["fuse".into(), "-o".into(), o("fused.mcap"), i],
        "annotate" => vec!["annotate".into(), "-o".into(), o("annotated.mcap"), i],
        "dataset" => vec![
            "dataset".into(),
            "build".into(),
            "-o".into(),
            o("windows.parquet"),
            i,
        ],
        "evaluate" => vec!["evaluate".into(), "-o".into(), o("report"), i],
        _ => unreachable!(),
    };
    if simulated && (stage == "annotate" || stage == "dataset") {
        args.push("--fuse".into());
    }
    args
}

#[test]
fn every_stage_fails_each_reproducer_with_one_line_and_exit_1() {
    for (name, problem) in REPRODUCERS {
        let input = fixture(name);
        let simulated = name != R4;
        for stage in ["inspect", "fuse", "annotate", "dataset", "evaluate"] {
            let dir = tempfile::tempdir().unwrap();
            let args = stage_args(stage, &input, dir.path(), simulated);
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let o = seastate(&args);
            let err = stderr(&o);
            let what = format!("{stage} {name}:\n{err}");
            assert_eq!(o.status.code(), Some(1), "{what}");
            for bad in [
                "panicked",
                "memory allocation",
                "RUST_BACKTRACE",
                "capacity overflow",
            ] {
                assert!(!err.contains(bad), "{what}");
            }
            // Evaluate looks for estimates first: a simulated recording has none, and that is
            // the one line it gives without reading a chunk (R3 has no summary, so opening it
            // scans the chunks).
            let expected = if stage == "evaluate" && simulated && name != R3 {
                "no topic /sea_state/estimate".to_string()
            } else {
                problem.to_string()
            };
            let lines: Vec<&str> = err.lines().filter(|l| l.contains(&expected)).collect();
            assert_eq!(lines.len(), 1, "{what}");
            assert!(lines[0].starts_with("seastate: error: "), "{what}");
            assert!(lines[0].contains(input.to_str().unwrap()), "{what}");
            let left: Vec<_> = std::fs::read_dir(dir.path())
                .unwrap()
                .map(|e| e.unwrap().path())
                .collect();
            assert!(left.is_empty(), "{what}\nleft behind: {left:?}");
        }
    }
}

/// The records of the data section: (offset, opcode, length of the body).
fn top_level_records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if at + 9 + len > bytes.len() {
            break;
        }
        out.push((at, op, len));
        if op == 0x02 {
            break; // footer
        }
        at += 9 + len;
    }
    out
}

const OP_ATTACHMENT: u8 = 0x09;
const OP_CHUNK: u8 = 0x06;
const OP_MESSAGE_INDEX: u8 = 0x07;

fn inspect_file(bytes: &[u8]) -> (std::process::Output, tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("damaged.mcap");
    std::fs::write(&path, bytes).unwrap();
    let o = seastate(&["inspect", path.to_str().unwrap()]);
    (o, dir, path)
}

#[test]
fn inspect_reports_attachment_and_data_section_crc_mismatches() {
    let original = std::fs::read(fixture("S.mcap")).unwrap();
    let records = top_level_records(&original);
    // A byte in the attachment's data (its last byte before the CRC): the attachment CRC and
    // the data-section CRC both disagree.
    let &(at, _, len) = records
        .iter()
        .find(|r| r.1 == OP_ATTACHMENT)
        .expect("S.mcap has rig.json");
    let mut bytes = original.clone();
    bytes[at + 9 + len - 5] ^= 0x01;
    let (o, _dir, path) = inspect_file(&bytes);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let p = path.display().to_string();
    assert!(
        err.contains(&format!(
            "seastate: error: {p}: attachment at byte {at}: CRC mismatch"
        )),
        "{err}"
    );
    assert!(
        err.contains(&format!(
            "seastate: error: {p}: data section at byte 0: CRC mismatch"
        )),
        "{err}"
    );
    // A byte in a message index, which no reader of messages uses: only the data-section CRC
    // can tell.
    let &(at, _, len) = records.iter().find(|r| r.1 == OP_MESSAGE_INDEX).unwrap();
    let mut bytes = original.clone();
    bytes[at + 9 + len - 1] ^= 0x01;
    let (o, _dir, path) = inspect_file(&bytes);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("CRC mismatch")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains(&format!(
            "{}: data section at byte 0: CRC mismatch",
            path.display()
        )),
        "{err}"
    );
}

/// Rebuilds the chunk at `at` (zstd) with the length of one inner record replaced by `len`,
/// keeping its CRC right, and drops everything after the chunk: the file is then read
/// sequentially, like a cut file, and the damage lies behind a valid CRC.
fn with_inner_length(bytes: &[u8], at: usize, rng: &mut Rng, len: u64) -> Option<Vec<u8>> {
    let body = &bytes[at + 9..];
    let mut p = 16;
    let crc_at = p + 8;
    let uncompressed = u64::from_le_bytes(body[p..p + 8].try_into().ok()?) as usize;
    p += 12;
    let clen = u32::from_le_bytes(body[p..p + 4].try_into().ok()?) as usize;
    let compression = std::str::from_utf8(&body[p + 4..p + 4 + clen]).ok()?;
    if compression != "zstd" {
        return None;
    }
    p += 4 + clen;
    let size = u64::from_le_bytes(body[p..p + 8].try_into().ok()?) as usize;
    let data = &body[p + 8..p + 8 + size];
    let mut plain = zstd_decode(data, uncompressed);
    // Walk to a random inner record.
    let mut starts = Vec::new();
    let mut q = 0;
    while q + 9 <= plain.len() {
        starts.push(q);
        q += 9 + u64::from_le_bytes(plain[q + 1..q + 9].try_into().ok()?) as usize;
    }
    let r = starts[rng.below(starts.len())];
    plain[r + 1..r + 9].copy_from_slice(&len.to_le_bytes());
    let packed = zstd_encode(&plain);
    let mut header = body[..p].to_vec();
    header[crc_at..crc_at + 4].copy_from_slice(&crc32(&plain).to_le_bytes());
    header.extend_from_slice(&(packed.len() as u64).to_le_bytes());
    header.extend_from_slice(&packed);
    let mut out = bytes[..at].to_vec();
    out.push(OP_CHUNK);
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(&header);
    Some(out)
}

fn zstd_decode(data: &[u8], size: usize) -> Vec<u8> {
    zstd::bulk::decompress(data, size).unwrap()
}

fn zstd_encode(data: &[u8]) -> Vec<u8> {
    zstd::bulk::compress(data, 1).unwrap()
}

fn crc32(data: &[u8]) -> u32 {
    crc32fast::hash(data)
}

/// One mutated copy of `bytes`, and what was done.
fn mutate(bytes: &[u8], records: &[(usize, u8, usize)], rng: &mut Rng) -> (Vec<u8>, String) {
    let chunks: Vec<_> = records.iter().filter(|r| r.1 == OP_CHUNK).collect();
    let mut out = bytes.to_vec();
    match rng.below(6) {
        0 | 1 => {
            // Flip bits of one to four bytes inside a chunk's compressed data (past its header).
            let &&(at, _, len) = &chunks[rng.below(chunks.len())];
            let mut what = Vec::new();
            for _ in 0..1 + rng.below(4) {
                let i = at + 9 + 40 + rng.below(len - 40);
                let x = 1 + rng.below(255) as u8;
                out[i] ^= x;
                what.push(format!("{i}^{x:02x}"));
            }
            (out, format!("flip in chunk at {at}: {}", what.join(",")))
        }
        2 => {
            // A huge value in a chunk header's size fields or in a record's length.
            let &(at, _, _) = &records[rng.below(records.len())];
            let field = [1, 9 + 16, 9 + 24][rng.below(3)];
            let field = if at + field + 8 <= out.len() { field } else { 1 };
            let huge = [u64::MAX, u64::MAX - 8, 1 << 32, (1 << 32) - 1, 1 << 62][rng.below(5)];
            out[at + field..at + field + 8].copy_from_slice(&huge.to_le_bytes());
            (out, format!("record at {at}: field +{field} = {huge}"))
        }
        3 => {
            // A huge inner record length behind a valid chunk CRC.
            let &&(at, _, _) = &chunks[rng.below(chunks.len())];
            let huge = [u64::MAX, u64::MAX - 8, 1 << 32, (1 << 32) - 1, 1 << 40][rng.below(5)];
            match with_inner_length(bytes, at, rng, huge) {
                Some(v) => (v, format!("inner length {huge} in chunk at {at}")),
                None => (out, "unchanged".into()),
            }
        }
        4 => {
            let cut = rng.below(bytes.len());
            out.truncate(cut);
            (out, format!("cut at {cut}"))
        }
        _ => {
            // Anywhere: header, summary, footer included.
            let i = rng.below(bytes.len());
            let x = 1 + rng.below(255) as u8;
            out[i] ^= x;
            (out, format!("flip {i}^{x:02x}"))
        }
    }
}

#[test]
fn mutated_recordings_read_or_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let generated = dir.path().join("generated.mcap");
    Example {
        duration: 3.0,
        chunk_size: 16 << 10,
        ..Example::default()
    }
    .write(&generated)
    .unwrap();
    let mut rng = Rng(0x5EA5_7A7E_2024_0001);
    let (mut read, mut failed) = (0, 0);
    for (source, copies) in [(generated.clone(), 300), (fixture("S.mcap"), 100)] {
        let original = std::fs::read(&source).unwrap();
        let records = top_level_records(&original);
        let expected = common::read_everything(&source).unwrap();
        let path = dir.path().join("mutant.mcap");
        for k in 0..copies {
            let (bytes, what) = mutate(&original, &records, &mut rng);
            std::fs::write(&path, &bytes).unwrap();
            let (r, largest) =
                largest_allocation(|| seastate::batch::isolated(|| common::read_everything(&path)));
            let context = format!("{} copy {k} ({what})", source.display());
            match r {
                Err(panic) => panic!("{context}: panicked: {panic}"),
                Ok(Ok(n)) => {
                    // A cut file yields the complete chunks before the cut, never more.
                    assert!(n <= expected, "{context}: {n} of {expected} messages");
                    read += 1;
                }
                Ok(Err(e)) => {
                    let line = e.to_string();
                    assert!(!line.contains('\n'), "{context}: {line}");
                    assert!(line.starts_with(&path.display().to_string()), "{context}: {line}");
                    failed += 1;
                }
            }
            assert!(
                largest <= ALLOCATION_BOUND,
                "{context}: largest allocation {largest} bytes"
            );
        }
    }
    eprintln!("mutated copies: {read} read, {failed} clean errors");
    assert!(read > 0 && failed > 0, "{read} read, {failed} failed");
}
