//! The MCAP layer against real files: round trip, selection, pass-through, atomic output,
//! truncation recovery and damaged input.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{all_messages, Example, G};
use seastate::messages::{Imu, MessageType, SeaState};
use seastate::recording::*;

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn example(dir: &Path, ex: &Example) -> PathBuf {
    let p = dir.join("example.mcap");
    ex.write(&p).unwrap();
    p
}

#[test]
fn written_recording_reads_back_through_the_index() {
    let dir = tmp();
    let ex = Example::default();
    let p = example(dir.path(), &ex);
    let rec = Recording::open(&p).unwrap();
    assert_eq!(rec.read_mode(), &ReadMode::Indexed);
    assert!(rec.recovery_warning().is_none());
    let n = ex.samples() as u64;
    // 4 IMUs + motion + acceleration + elevation at the full rate, pose at 10 Hz, one label.
    assert_eq!(rec.message_count(), 7 * n + n / 10 + 1);
    assert_eq!(
        rec.topics(),
        [
            "/imu/1",
            "/imu/2",
            "/imu/3",
            "/imu/4",
            "/sea_state/truth",
            "/truth/co_acceleration",
            "/truth/motion",
            "/truth/wave_elevation",
            "/vessel/pose"
        ]
    );
    for ch in rec.channels() {
        assert_eq!(ch.message_encoding, "json");
        let s = ch.schema.as_ref().unwrap();
        assert_eq!(s.encoding, "jsonschema");
        assert_eq!(
            s.data,
            seastate::schema::lookup(&s.name).unwrap().data,
            "schema bytes as embedded"
        );
    }
    // Typed values come back as written: heave acceleration a·ω²·cos(ωt) − g, to the single
    // precision IMU samples are stored at: the shortest decimal that reads back as the same f32
    // lies within one f32 ulp, relative 2⁻²³ ≈ 1.2e-7.
    let imu = rec.read_typed::<Imu>("/imu/3", (None, None)).unwrap();
    assert_eq!(imu.len() as u64, n);
    for (k, s) in imu.iter().enumerate() {
        let t = k as f64 / ex.rate;
        let expected = ex.heave(t)[2] - G;
        assert!(
            (s.message.linear_acceleration.z - expected).abs() <= 1.2e-7 * expected.abs(),
            "{k}"
        );
        assert_eq!(s.message.timestamp.nanos(), s.log_time);
    }
    let label = rec
        .read_typed::<SeaState>("/sea_state/truth", (None, None))
        .unwrap();
    assert_eq!(label.len(), 1);
    assert_eq!(label[0].message.sector, 7, "head sea is sector 7");
    let case = rec.attachment_json("case.json").unwrap().unwrap();
    assert_eq!(case["period_s"], 1.0);
    let (name, meta) = rec.metadata().last().unwrap();
    assert_eq!(name, TOOL_METADATA_NAME);
    assert_eq!(meta["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(meta["command"], "seastate-tests example");
    assert_eq!(meta["stage"], "example");
}

#[test]
fn time_range_and_topic_selection_return_exactly_the_messages_inside() {
    let dir = tmp();
    let ex = Example {
        chunk_size: 8 << 10,
        ..Example::default()
    };
    let p = example(dir.path(), &ex);
    let rec = Recording::open(&p).unwrap();
    let everything = all_messages(&rec);
    let (start, end) = (2_345_000_000, 7_000_000_000);
    let sel = Selection::topics(["/imu/2", "/vessel/pose"]).between(Some(start), Some(end));
    let got = common::selected_messages(&rec, &sel);
    let expected: Vec<_> = everything
        .into_iter()
        .filter(|m| (m.0 == "/imu/2" || m.0 == "/vessel/pose") && m.2 >= start && m.2 < end)
        .collect();
    assert!(!expected.is_empty());
    assert_eq!(got, expected);
}

#[test]
fn asking_for_a_missing_topic_lists_the_topics_there_are() {
    let dir = tmp();
    let p = example(dir.path(), &Example::default());
    let rec = Recording::open(&p).unwrap();
    let err = rec
        .messages(&Selection::topics(["/co/acceleration"]))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("no topic /co/acceleration"), "{err}");
    assert!(err.contains("/imu/1, /imu/2"), "{err}");
    assert!(err.contains("example.mcap"), "{err}");
    let wrong = rec
        .read_typed::<Imu>("/vessel/pose", (None, None))
        .unwrap_err()
        .to_string();
    assert!(wrong.contains("expected schema seastate.Imu"), "{wrong}");
}

#[test]
fn pass_through_keeps_every_record() {
    let dir = tmp();
    let src = example(dir.path(), &Example::default());
    let input = Recording::open(&src).unwrap();
    let out = dir.path().join("copy.mcap");
    let mut w = RecordingWriter::create(&out, &WriterOptions::stage("copy")).unwrap();
    let report = copy_recording(&input, &mut w, &[]).unwrap();
    w.finish().unwrap();
    let output = Recording::open(&out).unwrap();
    assert_eq!(report.messages, input.message_count());
    assert_eq!(all_messages(&output), all_messages(&input));
    let schemas = |r: &Recording| {
        let mut v: Vec<_> = r
            .schemas()
            .map(|s| (s.name.clone(), s.encoding.clone(), s.data.clone()))
            .collect();
        v.sort();
        v
    };
    assert_eq!(schemas(&output), schemas(&input));
    let channels = |r: &Recording| {
        let mut v: Vec<_> = r
            .channels()
            .map(|c| {
                (
                    c.topic.clone(),
                    c.message_encoding.clone(),
                    c.metadata.clone(),
                    c.schema.as_ref().map(|s| s.name.clone()),
                )
            })
            .collect();
        v.sort();
        v
    };
    assert_eq!(channels(&output), channels(&input));
    let attachments = |r: &Recording| {
        r.attachment_infos()
            .iter()
            .map(|a| {
                (
                    a.name.clone(),
                    a.media_type.clone(),
                    a.log_time,
                    a.create_time,
                    r.attachment_data(a).unwrap(),
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(attachments(&output), attachments(&input));
    // The input's metadata first, then this stage's own record.
    let (inm, outm) = (input.metadata(), output.metadata());
    assert_eq!(&outm[..inm.len()], inm);
    assert_eq!(outm.len(), inm.len() + 1);
    assert_eq!(outm.last().unwrap().1["stage"], "copy");
}

#[test]
fn pass_through_can_leave_out_a_topic_the_stage_rewrites() {
    let dir = tmp();
    let src = example(dir.path(), &Example::default());
    let input = Recording::open(&src).unwrap();
    let out = dir.path().join("copy.mcap");
    let mut w = RecordingWriter::create(&out, &WriterOptions::stage("copy")).unwrap();
    copy_recording(&input, &mut w, &["/truth/motion"]).unwrap();
    w.finish().unwrap();
    let output = Recording::open(&out).unwrap();
    assert!(!output.has_topic("/truth/motion"));
    assert_eq!(
        output.message_count(),
        input.message_count() - Example::default().samples() as u64
    );
}

#[test]
fn existing_outputs_are_kept_unless_forced() {
    let dir = tmp();
    let p = dir.path().join("out.mcap");
    std::fs::write(&p, b"precious").unwrap();
    let err = RecordingWriter::create(&p, &WriterOptions::stage("t")).unwrap_err();
    assert!(
        matches!(
            err,
            RecordingError::Output(seastate::output::OutputError::Exists { .. })
        ),
        "{err}"
    );
    // The library says what is wrong; the flag that helps is the command line's to add.
    assert!(err.to_string().ends_with("out.mcap: already exists"), "{err}");
    assert_eq!(std::fs::read(&p).unwrap(), b"precious");
    let w = RecordingWriter::create(&p, &WriterOptions::stage("t").force(true)).unwrap();
    // Until finish, the old file is untouched.
    assert_eq!(std::fs::read(&p).unwrap(), b"precious");
    w.finish().unwrap();
    assert!(Recording::open(&p).is_ok());
}

#[test]
fn an_unfinished_writer_leaves_nothing_behind() {
    let dir = tmp();
    let p = dir.path().join("out.mcap");
    {
        let mut w = RecordingWriter::create(&p, &WriterOptions::stage("t")).unwrap();
        let ch = w.channel::<Imu>("/imu/1").unwrap();
        for k in 0..1000u64 {
            w.write(ch, k, &imu_at(k)).unwrap();
        }
        // Dropped here, as when a stage fails half way.
    }
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "no output, no temporary file"
    );
}

fn imu_at(k: u64) -> Imu {
    Imu {
        timestamp: seastate::messages::Time::from_nanos(k),
        frame_id: "imu1".into(),
        angular_velocity: Default::default(),
        linear_acceleration: [0.0, 0.0, -G].into(),
    }
}

#[test]
fn an_output_in_a_missing_folder_is_refused() {
    let dir = tmp();
    let p = dir.path().join("no/such/dir/out.mcap");
    let err = RecordingWriter::create(&p, &WriterOptions::stage("t"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("output folder") && err.contains("does not exist"),
        "{err}"
    );
}

#[test]
fn a_message_that_breaks_its_schema_is_refused_when_validating() {
    let dir = tmp();
    let p = dir.path().join("out.mcap");
    let mut w = RecordingWriter::create(&p, &WriterOptions::stage("t")).unwrap();
    let ch = w.channel::<Imu>("/imu/1").unwrap();
    let mut bad = imu_at(0);
    bad.linear_acceleration.x = f64::NAN; // JSON has no NaN: serde writes null, which the schema refuses.
    let err = w.write(ch, 0, &bad).unwrap_err().to_string();
    assert!(err.contains("linear_acceleration/x"), "{err}");
}

/// A chunk's first and one-past-last byte and its messages as (channel id, sequence).
type ChunkLayout = (u64, u64, Vec<(u16, u32)>);

/// Every chunk of a file, from its index.
fn chunk_layout(p: &Path) -> Vec<ChunkLayout> {
    let bytes = std::fs::read(p).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut out = Vec::new();
    for ci in &summary.chunk_indexes {
        let msgs = summary
            .stream_chunk(&bytes, ci)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (m.channel.id, m.sequence)
            })
            .collect();
        out.push((
            ci.chunk_start_offset,
            ci.chunk_start_offset + ci.chunk_length,
            msgs,
        ));
    }
    out
}

#[test]
fn a_cut_file_yields_exactly_the_messages_of_its_complete_chunks() {
    let dir = tmp();
    let ex = Example {
        duration: 3.0,
        chunk_size: 6 << 10,
        ..Example::default()
    };
    let full = example(dir.path(), &ex);
    let bytes = std::fs::read(&full).unwrap();
    let layout = chunk_layout(&full);
    assert!(
        layout.len() >= 20,
        "the test wants many chunks, got {}",
        layout.len()
    );
    let total: usize = layout.iter().map(|c| c.2.len()).sum();
    let full_rec = Recording::open(&full).unwrap();
    assert_eq!(
        total as u64,
        full_rec.message_count(),
        "every message sits in a chunk"
    );

    // Cuts at every chunk boundary and one byte either side, plus a sweep through the file.
    let mut cuts: Vec<u64> = layout
        .iter()
        .flat_map(|c| [c.0 - 1, c.0, c.0 + 1, c.1 - 1, c.1, c.1 + 1])
        .collect();
    cuts.extend((0..bytes.len() as u64).step_by(211));
    cuts.extend([1, 7, 8, 9, bytes.len() as u64 - 1]);
    cuts.sort_unstable();
    cuts.dedup();
    let cut_path = dir.path().join("cut.mcap");
    for &cut in &cuts {
        std::fs::write(&cut_path, &bytes[..cut as usize]).unwrap();
        let rec = match Recording::open(&cut_path) {
            Ok(r) => r,
            Err(e) => {
                assert!(cut == 0, "cut at {cut}: {e}");
                assert!(matches!(e, RecordingError::Empty { .. }));
                continue;
            }
        };
        let expected: Vec<(u16, u32)> = layout
            .iter()
            .filter(|c| c.1 <= cut)
            .flat_map(|c| c.2.iter().copied())
            .collect();
        let got: Vec<(u16, u32)> = rec
            .messages(&Selection::all())
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (m.channel.id, m.sequence)
            })
            .collect();
        // Channel ids are the writer's, identical in every cut of the same file.
        assert_eq!(got, expected, "cut at byte {cut} of {}", bytes.len());
        let ReadMode::Sequential {
            messages,
            stopped_at,
            truncated,
            ..
        } = rec.read_mode().clone()
        else {
            panic!("cut at {cut}: a cut file has no footer, so no index");
        };
        assert!(truncated, "cut at {cut}");
        assert_eq!(messages as usize, expected.len());
        assert!(stopped_at <= cut);
        let warning = rec.recovery_warning().unwrap();
        assert!(
            warning.contains(&format!("recovered {} complete messages", expected.len())),
            "{warning}"
        );
        assert!(
            warning.contains(&format!("byte {stopped_at} of {cut}")),
            "{warning}"
        );
    }
}

#[test]
fn a_file_without_summary_is_read_sequentially_with_a_note() {
    let dir = tmp();
    let p = dir.path().join("plain.mcap");
    {
        let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        let mut w = mcap::WriteOptions::new()
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_chunk_indexes(false)
            .emit_statistics(false)
            .emit_message_indexes(false)
            .emit_metadata_indexes(false)
            .emit_attachment_indexes(false)
            .create(f)
            .unwrap();
        let def = seastate::schema::lookup(Imu::SCHEMA).unwrap();
        let sid = w.add_schema(def.name, "jsonschema", def.data).unwrap();
        let cid = w.add_channel(sid, "/imu/1", "json", &BTreeMap::new()).unwrap();
        for k in 0..500u64 {
            let data = serde_json::to_vec(&imu_at(k)).unwrap();
            let header = mcap::records::MessageHeader {
                channel_id: cid,
                sequence: k as u32,
                log_time: k,
                publish_time: k,
            };
            w.write_to_known_channel(&header, &data).unwrap();
        }
        w.finish().unwrap();
    }
    let rec = Recording::open(&p).unwrap();
    let ReadMode::Sequential {
        messages, truncated, ..
    } = rec.read_mode().clone()
    else {
        panic!()
    };
    assert_eq!((messages, truncated), (500, false));
    assert_eq!(
        rec.read_typed::<Imu>("/imu/1", (Some(100), Some(200)))
            .unwrap()
            .len(),
        100
    );
    assert!(rec
        .recovery_warning()
        .unwrap()
        .contains("read sequentially, 500 messages"));
}

#[test]
fn a_chunk_with_a_bad_crc_is_skipped_and_named_by_its_byte() {
    let dir = tmp();
    let p = example(
        dir.path(),
        &Example {
            duration: 2.0,
            chunk_size: 8 << 10,
            ..Example::default()
        },
    );
    let layout = chunk_layout(&p);
    let mut bytes = std::fs::read(&p).unwrap();
    // Chunk record: opcode (1), length (8), start time (8), end time (8), uncompressed size (8),
    // then the uncompressed CRC: corrupt it in the third chunk.
    let at = layout[2].0 as usize + 9 + 24;
    bytes[at] ^= 0xff;
    std::fs::write(&p, &bytes).unwrap();
    // The chunk is skipped, named by its byte; the others are read (tests/damaged_chunks.rs).
    let rec = Recording::open(&p).unwrap();
    let read = rec
        .messages(&Selection::all())
        .unwrap()
        .filter(|m| m.is_ok())
        .count();
    assert!(rec.messages(&Selection::all()).unwrap().all(|m| m.is_ok()));
    assert!(read > 0 && (read as u64) < rec.message_count(), "{read}");
    let damaged = rec.damaged_chunks();
    assert_eq!(damaged.len(), 1);
    assert_eq!(damaged[0].offset, layout[2].0);
    let text = &damaged[0].problem;
    assert!(
        text.starts_with(&format!("chunk at byte {}: CRC mismatch", layout[2].0)),
        "{text}"
    );
}

#[test]
fn not_mcap_and_empty_files_are_named_as_such() {
    let dir = tmp();
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let e = Recording::open(&empty).unwrap_err().to_string();
    assert!(e.contains("empty.mcap") && e.contains("empty file"), "{e}");
    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, b"time,heave\n0,0.1\n").unwrap();
    let e = Recording::open(&text).unwrap_err().to_string();
    assert!(e.contains("notes.mcap") && e.contains("not an MCAP file"), "{e}");
    let e = Recording::open(dir.path().join("missing.mcap"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.mcap") && e.contains("cannot open"), "{e}");
}

#[test]
fn a_channel_whose_schema_is_missing_is_an_error() {
    let bytes = common::hand_made_mcap(&[
        common::header_record("hand"),
        common::channel_record(1, 5, "/imu/1"),
    ]);
    let dir = tmp();
    let p = dir.path().join("orphan.mcap");
    std::fs::write(&p, bytes).unwrap();
    let e = Recording::open(&p).unwrap_err().to_string();
    assert!(
        e.contains("orphan.mcap") && e.contains("schema id 5") && e.contains("/imu/1"),
        "{e}"
    );
}

#[test]
fn a_folder_is_named_as_one_not_as_a_read_error() {
    let dir = tmp();
    let e = Recording::open(dir.path()).unwrap_err();
    assert!(matches!(e, RecordingError::Folder { .. }), "{e:?}");
    assert_eq!(
        e.to_string(),
        format!("{}: is a folder, not a recording", dir.path().display())
    );
}
