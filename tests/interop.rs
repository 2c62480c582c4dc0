//! Every kind of file the project writes, read back by Foxglove's own readers: the Python
//! `mcap` package (with each message validated by `jsonschema` against its registered schema)
//! and the npm `@mcap/core` reader. `tests/interop/setup.sh` installs both (pinned).

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use seastate::recording::{copy_recording, Recording, RecordingWriter, WriterOptions};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

use common::{interop_python as python, interop_setup as setup};

/// The files the project writes today; each later stage adds its outputs here.
fn project_files(dir: &Path) -> Vec<PathBuf> {
    let example = dir.join("example.mcap");
    common::Example::default().write(&example).unwrap();
    let small_chunks = dir.join("small-chunks.mcap");
    common::Example {
        chunk_size: 4 << 10,
        duration: 3.0,
        ..Default::default()
    }
    .write(&small_chunks)
    .unwrap();
    let copy = dir.join("pass-through.mcap");
    let input = Recording::open(&example).unwrap();
    let mut w = RecordingWriter::create(&copy, &WriterOptions::stage("copy")).unwrap();
    copy_recording(&input, &mut w, &[]).unwrap();
    w.finish().unwrap();
    let simulated = dir.join("simulated.mcap");
    let o = Command::new(common::seastate_bin())
        .args([
            "simulate",
            "--hs",
            "0.05",
            "--tp",
            "1.2",
            "--direction",
            "120",
            "--duration",
            "4",
            "--noise",
            "thesis",
            "-o",
        ])
        .arg(&simulated)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fused = dir.join("fused.mcap");
    let o = common::seastate(&["fuse", simulated.to_str().unwrap(), "-o", fused.to_str().unwrap()]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    vec![
        example,
        small_chunks,
        copy,
        repo().join("fixtures/example.mcap"),
        simulated,
        fused,
    ]
}

fn run_checker(cmd: &mut Command, files: &[PathBuf]) -> Vec<serde_json::Value> {
    let o = cmd.arg("--json").args(files).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "checker failed:\n{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    out.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn foxglove_readers_read_and_validate_everything_we_write() {
    setup();
    let dir = tempfile::tempdir().unwrap();
    let files = project_files(dir.path());
    let py = run_checker(
        Command::new(python()).arg(repo().join("tests/interop/check_mcap.py")),
        &files,
    );
    let js = run_checker(
        Command::new("node").arg(repo().join("tests/interop/check_mcap.mjs")),
        &files,
    );
    assert_eq!(py.len(), files.len());
    for ((f, p), j) in files.iter().zip(&py).zip(&js) {
        let ours = Recording::open(f).unwrap();
        for r in [p, j] {
            assert_eq!(r["ok"], true, "{}: {r}", f.display());
            assert_eq!(r["messages"], ours.message_count(), "{}: {r}", f.display());
            assert_eq!(r["indexed"], true, "{}", f.display());
            for ch in ours.channels() {
                assert_eq!(
                    r["per_topic"][&ch.topic],
                    ours.channel_message_count(ch.id),
                    "{}",
                    ch.topic
                );
            }
            assert_eq!(
                r["attachments"].as_array().unwrap().len(),
                ours.attachment_infos().len()
            );
            assert_eq!(r["metadata"].as_array().unwrap().len(), ours.metadata().len());
        }
    }
}

#[test]
fn the_python_checker_catches_a_message_that_breaks_its_schema() {
    // Guards the guard: the interop check must be able to fail.
    setup();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.mcap");
    common::write_unchecked_message(
        &p,
        "seastate.WaveElevation",
        "/truth/wave_elevation",
        br#"{"timestamp":{"sec":0,"nsec":0},"elevation":"high"}"#,
    );
    let o = Command::new(python())
        .arg(repo().join("tests/interop/check_mcap.py"))
        .arg("--json")
        .arg(&p)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["ok"], false);
    assert!(v["errors"][0].as_str().unwrap().contains("elevation"), "{v}");
}

#[test]
fn vendored_foxglove_schemas_are_byte_for_byte_the_published_ones() {
    let o = Command::new("bash")
        .arg(repo().join("schemas/foxglove/update.sh"))
        .arg("--check")
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn files_written_by_other_tools_read_and_inspect() {
    setup();
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(python())
        .arg(repo().join("tests/interop/write_foreign.py"))
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let expected = [
        ("/binary", 30u64),
        ("/json/a", 50),
        ("/json/b", 20),
        ("/schemaless", 5),
    ];
    for name in [
        "lz4-chunks.mcap",
        "uncompressed-chunks.mcap",
        "unchunked.mcap",
        "no-index.mcap",
    ] {
        let p = dir.path().join(name);
        let rec = Recording::open(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        let report = seastate::inspect::inspect_recording(&rec, true).unwrap();
        assert!(report.ok(), "{name}: {:?}", report.problems);
        let counts: Vec<_> = report
            .topics
            .iter()
            .map(|t| (t.topic.as_str(), t.count))
            .collect();
        assert_eq!(counts, expected, "{name}");
        let a = report.topics.iter().find(|t| t.topic == "/json/a").unwrap();
        // value = 0..49: mean 24.5, rate 50 Hz (20 ms apart).
        let value = a.fields.iter().find(|f| f.field == "value").unwrap();
        assert_eq!((value.mean, value.min, value.max), (24.5, 0.0, 49.0), "{name}");
        assert!((a.rate_hz.unwrap() - 50.0).abs() < 1e-9, "{name}");
        let bin = report.topics.iter().find(|t| t.topic == "/binary").unwrap();
        assert!(
            bin.summary.contains("protobuf messages: values not decoded"),
            "{name}"
        );
        assert!(
            report
                .warnings
                .iter()
                .any(|w| w.contains("/schemaless: JSON messages without a schema")),
            "{name}"
        );
        assert_eq!(report.attachments[0].name, "setup.json");
        assert_eq!(report.metadata[0].name, "operator");
        let indexed = matches!(rec.read_mode(), seastate::recording::ReadMode::Indexed);
        assert_eq!(
            indexed,
            name.ends_with("chunks.mcap"),
            "{name}: {:?}",
            rec.read_mode()
        );
        // Pass-through of a foreign file keeps it whole as well.
        let copy = dir.path().join(format!("copy-{name}"));
        let mut w = RecordingWriter::create(&copy, &WriterOptions::stage("copy")).unwrap();
        copy_recording(&rec, &mut w, &[]).unwrap();
        w.finish().unwrap();
        let back = Recording::open(&copy).unwrap();
        assert_eq!(common::all_messages(&back), common::all_messages(&rec), "{name}");
        assert_eq!(back.metadata().len(), 2);
    }
}
