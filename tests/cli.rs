//! The `seastate` binary as a person and a script use it.

use crate::common;

use std::path::Path;
use std::process::Output;

use common::{seastate, stderr, Example};

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn write_example(dir: &Path) -> String {
    let p = dir.join("example.mcap");
    Example::default().write(&p).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn inspect_shows_topics_rates_spans_and_values() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_example(dir.path());
    let o = seastate(&["inspect", &p]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("7101 messages, 0.000 s to 9.990 s"), "{text}");
    let imu = text
        .lines()
        .find(|l| l.trim_start().starts_with("/imu/1 "))
        .unwrap();
    assert!(
        imu.contains("seastate.Imu") && imu.contains("1000") && imu.contains("100.00"),
        "{imu}"
    );
    // Specific force in heave: mean −g, amplitude a·ω² = 0.02·(2π)² ≈ 0.790 m/s², so the
    // standard deviation of the cosine is 0.790/√2 ≈ 0.558.
    assert!(
        text.contains("linear_acceleration.z -9.807 ± 0.5583 [-10.6, -9.017]"),
        "{text}"
    );
    assert!(text.contains("case.json (application/json"), "{text}");
    assert!(
        text.contains("seastate: command=seastate-tests example"),
        "{text}"
    );
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
}

#[test]
fn inspect_json_is_one_object_per_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_example(dir.path());
    let o = seastate(&["inspect", "--json", &p, &p]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let lines: Vec<_> = out.lines().collect();
    assert_eq!(lines.len(), 2);
    let v: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    assert_eq!(v["messages"], 7101);
    assert_eq!(v["indexed"], true);
    let pose = v["topics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["topic"] == "/vessel/pose")
        .unwrap();
    assert_eq!(pose["schema"], "foxglove.PoseInFrame");
    assert!((pose["rate_hz"].as_f64().unwrap() - 10.0).abs() < 1e-9);
    assert_eq!(v["attachments"].as_array().unwrap().len(), 2);
}

/// One line on stderr naming the file and the problem, exit code 1, nothing on stdout.
fn assert_one_clear_line(o: &Output, file: &str, problem: &str) {
    assert_eq!(o.status.code(), Some(1), "{}", stderr(o));
    let err = stderr(o);
    let errors: Vec<_> = err
        .lines()
        .filter(|l| l.starts_with("seastate: error:"))
        .collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(errors[0].contains(file) && errors[0].contains(problem), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_files_get_one_clear_line_each() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = write_example(d);
    let bytes = std::fs::read(&good).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.mcap", vec![], "empty file"),
        ("text.mcap", b"not a recording\n".to_vec(), "not an MCAP file"),
        ("half.mcap", bytes[..bytes.len() / 2].to_vec(), "truncated"),
    ];
    for (name, data, problem) in cases {
        let p = d.join(name);
        std::fs::write(&p, data).unwrap();
        let o = seastate(&["inspect", p.to_str().unwrap()]);
        if name == "half.mcap" {
            // A cut file is readable: a warning, not an error.
            assert!(o.status.success(), "{}", stderr(&o));
            let err = stderr(&o);
            assert!(
                err.contains("half.mcap: truncated: recovered") && err.contains("stopped at byte"),
                "{err}"
            );
        } else {
            assert_one_clear_line(&o, name, problem);
        }
    }
    let o = seastate(&["inspect", d.join("nothing.mcap").to_str().unwrap()]);
    assert_one_clear_line(&o, "nothing.mcap", "cannot open");
}

#[test]
fn a_message_that_breaks_its_schema_fails_inspect() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.mcap");
    common::write_unchecked_message(
        &p,
        "seastate.Imu",
        "/imu/1",
        br#"{"timestamp":{"sec":0,"nsec":0},"frame_id":"imu1"}"#,
    );
    let o = seastate(&["inspect", p.to_str().unwrap()]);
    assert_one_clear_line(&o, "bad.mcap", "does not match schema seastate.Imu");
    assert!(stderr(&o).contains("angular_velocity"), "{}", stderr(&o));
    // Without validation the same file is only summarised.
    assert!(seastate(&["inspect", "--no-validate", p.to_str().unwrap()])
        .status
        .success());
}

#[test]
fn a_batch_goes_on_past_a_bad_file_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let good = write_example(dir.path());
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"garbage").unwrap();
    let o = seastate(&["inspect", "--json", bad.to_str().unwrap(), &good]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(stdout(&o).lines().count(), 1, "the good file is still reported");
    assert!(stderr(&o).contains("1 of 2 files failed"), "{}", stderr(&o));
}

#[test]
fn usage_errors_exit_2() {
    let o = seastate(&["inspect"]);
    assert_eq!(o.status.code(), Some(2));
    let o = seastate(&["frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
    // The causal path writes at the IMU rate: an output rate with it is refused, not ignored.
    let o = seastate(&["fuse", "in.mcap", "-o", "out.mcap", "--causal", "--rate", "20"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--rate"), "{}", stderr(&o));
}

#[test]
fn a_corrupt_chunk_and_an_orphan_channel_get_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let good = write_example(dir.path());
    let mut bytes = std::fs::read(&good).unwrap();
    // After the magic (8) comes the header record; the first chunk follows it. Its uncompressed
    // CRC sits after opcode, length and three u64 fields.
    let header_len = u64::from_le_bytes(bytes[9..17].try_into().unwrap()) as usize;
    let chunk = 8 + 9 + header_len;
    assert_eq!(bytes[chunk], 0x06, "a chunk follows the header");
    bytes[chunk + 9 + 24] ^= 0x5a;
    let p = dir.path().join("crc.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let o = seastate(&["inspect", p.to_str().unwrap()]);
    assert_one_clear_line(&o, "crc.mcap", &format!("chunk at byte {chunk}: CRC mismatch"));

    // A channel record naming schema id 9, which no schema record defines.
    let rec = common::hand_made_mcap(&[
        common::header_record("hand-made"),
        common::channel_record(1, 9, "/imu/1"),
    ]);
    let p = dir.path().join("orphan.mcap");
    std::fs::write(&p, rec).unwrap();
    let o = seastate(&["inspect", p.to_str().unwrap()]);
    assert_one_clear_line(
        &o,
        "orphan.mcap",
        "refers to schema id 9, which the file does not define",
    );
}

#[test]
fn completions_and_man_pages_come_from_the_command_definitions() {
    for shell in ["bash", "zsh", "fish"] {
        let o = seastate(&["completions", shell]);
        assert!(o.status.success(), "{shell}");
        let text = stdout(&o);
        // Every command is offered.
        for cmd in [
            "inspect", "simulate", "convert", "fuse", "annotate", "dataset", "doctor",
        ] {
            assert!(text.contains(cmd), "{shell}: {cmd}");
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let man = dir.path().join("man");
    let o = seastate(&["man", "-o", man.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fuse = std::fs::read_to_string(man.join("seastate-fuse.1")).unwrap();
    assert!(
        fuse.starts_with(".ie") || fuse.contains(".TH seastate-fuse"),
        "{}",
        &fuse[..200.min(fuse.len())]
    );
    assert!(fuse.contains("cutoff"));
    assert!(man.join("seastate.1").is_file());
    // Not replaced without --force.
    let o = seastate(&["man", "-o", man.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn enumerated_flags_are_checked_by_the_parser_with_their_values_listed() {
    // Each enumerated flag is a clap value enum: a wrong value is a usage error (exit 2, as
    // for every other flag clap checks) that lists what is allowed, before any work starts.
    for (args, values) in [
        (
            &[
                "simulate",
                "--spectrum",
                "pm",
                "--hs",
                "0.03",
                "--tp",
                "1",
                "-o",
                "/tmp/never.mcap",
            ][..],
            "ittc, jonswap",
        ),
        (
            &["simulate", "--realisation", "x", "-o", "/tmp/never.mcap"][..],
            "realistic, thesis",
        ),
        (
            &["simulate", "--noise", "loud", "-o", "/tmp/never.mcap"][..],
            "none, thesis",
        ),
        (
            &["convert", "--qualisys-clock", "gps", "-o", "/tmp/never"][..],
            "timestamp, imu-start",
        ),
        (
            &["fuse", "--attitude", "imu", "x.mcap", "-o", "/tmp/never"][..],
            "auto, pose, gyros",
        ),
        (
            &[
                "evaluate",
                "--dataset",
                "t.parquet",
                "--split",
                "all",
                "-o",
                "/tmp/never",
            ][..],
            "test, validation, train",
        ),
    ] {
        let o = common::seastate(args);
        let e = common::stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains(values), "{args:?}: {e}");
    }
    let o = common::seastate(&["fuse", "--bias", "often", "x.mcap", "-o", "/tmp/never"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(common::stderr(&o).contains("use mean, none or a window length in seconds"));
}
