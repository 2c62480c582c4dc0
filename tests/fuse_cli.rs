//! `seastate fuse` as a person uses it: one file, a batch with a bad file in it, decimation,
//! the pass-through of everything in the input, and bad input.

use crate::common;

use std::path::{Path, PathBuf};

use common::{seastate, stderr};
use seastate::messages::{BodyAcceleration, FusionDiagnostics};
use seastate::recording::Recording;

fn simulate(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let mut args = vec!["--duration", "20"];
    args.extend_from_slice(extra);
    common::simulate_cli(dir, name, &args)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn one_file_gains_the_co_acceleration_and_keeps_everything_else() {
    let dir = tempfile::tempdir().unwrap();
    let input = simulate(dir.path(), "in.mcap", &[]);
    let before = std::fs::read(&input).unwrap();
    let out = dir.path().join("out.mcap");
    let o = seastate(&["fuse", s(&input), "-o", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(
        line.contains("gyro-aided") && line.contains("cond") && line.contains("matched"),
        "{line}"
    );
    // The input is untouched; the output holds every input message plus the new channels.
    assert_eq!(std::fs::read(&input).unwrap(), before);
    let rin = Recording::open(&input).unwrap();
    let rout = Recording::open(&out).unwrap();
    let ins = common::all_messages(&rin);
    let outs = common::all_messages(&rout);
    let kept: Vec<_> = outs
        .iter()
        .filter(|m| !m.0.starts_with("/co/"))
        .cloned()
        .collect();
    assert_eq!(kept, ins);
    let acc = rout
        .read_typed::<BodyAcceleration>("/co/acceleration", (None, None))
        .unwrap();
    assert_eq!(acc.len(), 2001);
    assert!(acc
        .iter()
        .all(|a| a.message.method == "gyro-aided" && a.message.angular_velocity.is_some()));
    assert!(rout.has_topic("/co/fusion"));
    let report = rout.attachment_json("fusion.json").unwrap().unwrap();
    assert_eq!(report["method"], "gyro-aided");
    assert!(report["cond"].as_f64().unwrap() > 1.0);
    for name in ["vessel.json", "rig.json", "case.json"] {
        assert!(rout.attachment_json(name).unwrap().is_some(), "{name}");
    }
    // Messages stay in log-time order with the new ones interleaved.
    assert!(outs.windows(2).all(|w| w[0].2 <= w[1].2));
    // Not overwritten without --force.
    let o = seastate(&["fuse", s(&input), "-o", s(&out)]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    // Fusing the output again replaces the channels rather than doubling them.
    let again = dir.path().join("again.mcap");
    let o = seastate(&["fuse", s(&out), "-o", s(&again), "--method", "thesis"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = Recording::open(&again).unwrap();
    let acc = r
        .read_typed::<BodyAcceleration>("/co/acceleration", (None, None))
        .unwrap();
    assert_eq!(acc.len(), 2001);
    assert!(acc.iter().all(|a| a.message.method == "thesis"));
}

#[test]
fn decimation_gives_the_asked_rate() {
    let dir = tempfile::tempdir().unwrap();
    let input = simulate(dir.path(), "in.mcap", &[]);
    let out = dir.path().join("out.mcap");
    let o = seastate(&["fuse", s(&input), "-o", s(&out), "--rate", "20"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = Recording::open(&out).unwrap();
    let acc = r
        .read_typed::<BodyAcceleration>("/co/acceleration", (None, None))
        .unwrap();
    assert_eq!(acc.len(), 401);
    assert!(acc
        .windows(2)
        .all(|w| w[1].log_time - w[0].log_time == 50_000_000));
    let diag = r
        .read_typed::<FusionDiagnostics>("/co/fusion", (None, None))
        .unwrap();
    assert_eq!(diag.len(), 401);
    // A cut-off above the new Nyquist frequency is refused: the output would alias.
    let o = seastate(&[
        "fuse",
        s(&input),
        "-o",
        s(&out),
        "--rate",
        "20",
        "--cutoff",
        "15",
        "--force",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("alias"), "{}", stderr(&o));
}

#[test]
fn a_batch_goes_on_past_a_bad_file_and_says_which() {
    let dir = tempfile::tempdir().unwrap();
    let good = simulate(dir.path(), "good.mcap", &[]);
    let no_imu = simulate(dir.path(), "no-imu.mcap", &["--record", "motion=100"]);
    let not_mcap = dir.path().join("notes.mcap");
    std::fs::write(&not_mcap, "not a recording").unwrap();
    let out = dir.path().join("fused");
    let o = seastate(&[
        "fuse",
        s(&good),
        s(&no_imu),
        s(&not_mcap),
        "-o",
        s(&out),
        "--jobs",
        "2",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("no-imu.mcap") && err.contains("/imu/imu1"), "{err}");
    assert!(err.contains("notes.mcap"), "{err}");
    assert!(err.contains("2 of 3 files failed"), "{err}");
    assert!(out.join("good.mcap").exists());
    assert!(!out.join("no-imu.mcap").exists() && !out.join("notes.mcap").exists());
    // No temporary files are left behind.
    let names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn bad_rigs_and_options_get_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let input = simulate(dir.path(), "in.mcap", &[]);
    let out = dir.path().join("out.mcap");
    // A coplanar rig for the thesis method: says why and what would fix it.
    let rig = dir.path().join("flat.json");
    std::fs::write(
        &rig,
        r#"{"imus": [
            {"id": "imu1", "position_m": [-0.244, 0.184, 0.082], "orientation_deg": [180, 0, 0]},
            {"id": "imu2", "position_m": [-0.95, -0.13, 0.082], "orientation_deg": [180, -17.5, 6.5]},
            {"id": "imu3", "position_m": [0.74, 0.13, 0.082], "orientation_deg": [180, 0, 180]},
            {"id": "imu4", "position_m": [0.45, -0.16, 0.082], "orientation_deg": [180, 0, 180]}]}"#,
    )
    .unwrap();
    let o = seastate(&[
        "fuse",
        s(&input),
        "-o",
        s(&out),
        "--method",
        "thesis",
        "--rig",
        s(&rig),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("coplanar") && err.contains("(use --method gyro-aided)"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 2, "{err}"); // the error and the batch count
    assert!(!out.exists());
    // A rig naming an IMU the recording lacks: the missing topic and the ones there are.
    let rig5 = dir.path().join("five.json");
    std::fs::write(
        &rig5,
        r#"{"imus": [{"id": "imu9", "position_m": [0, 0, 0], "orientation_deg": [0, 0, 0]},
                     {"id": "imu1", "position_m": [-0.244, 0.184, 0.082], "orientation_deg": [180, 0, 0]}]}"#,
    )
    .unwrap();
    let o = seastate(&["fuse", s(&input), "-o", s(&out), "--rig", s(&rig5)]);
    let err = stderr(&o);
    assert!(err.contains("/imu/imu9") && err.contains("/imu/imu1"), "{err}");
    // Unknown values of options.
    for (flag, value) in [
        ("--method", "kalman"),
        ("--bias", "sometimes"),
        ("--attitude", "stars"),
    ] {
        let o = seastate(&["fuse", s(&input), "-o", s(&out), flag, value]);
        assert!(!o.status.success(), "{flag}");
        assert!(stderr(&o).contains(value), "{flag}: {}", stderr(&o));
    }
    // A recording without a rig attachment and no --rig.
    let bare = dir.path().join("bare.mcap");
    {
        use seastate::messages::{Imu, Time, Vector3};
        let mut w = seastate::recording::RecordingWriter::create(&bare, &Default::default()).unwrap();
        let ch = w.channel::<Imu>("/imu/imu1").unwrap();
        for k in 0..100u64 {
            let imu = Imu {
                timestamp: Time::from_nanos(k * 10_000_000),
                frame_id: "imu1".into(),
                angular_velocity: Vector3::new(0.0, 0.0, 0.0),
                linear_acceleration: Vector3::new(0.0, 0.0, -9.81),
            };
            w.write(ch, k * 10_000_000, &imu).unwrap();
        }
        w.finish().unwrap();
    }
    let o = seastate(&["fuse", s(&bare), "-o", s(&out)]);
    assert!(stderr(&o).contains("--rig"), "{}", stderr(&o));
    // The output may not replace the input.
    let o = seastate(&["fuse", s(&input), "-o", s(&input), "--force"]);
    assert!(stderr(&o).contains("replace the input"), "{}", stderr(&o));
}

#[test]
fn one_rig_format_for_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let input = simulate(dir.path(), "in.mcap", &[]);
    // The lab's rig file, as convert reads it (columns, units and all), written from the
    // built-in CSAD rig; fuse and simulate take its IMUs.
    let lab = dir.path().join("lab-rig.json");
    std::fs::write(
        &lab,
        serde_json::to_string_pretty(&seastate::convert::rig::csad_rig()).unwrap(),
    )
    .unwrap();
    // A recording's own rig.json is a rig file of the same format, without log columns.
    let own = dir.path().join("own-rig.json");
    let attached = Recording::open(&input)
        .unwrap()
        .attachment_json("rig.json")
        .unwrap()
        .unwrap();
    assert!(
        attached.get("imus").is_some() && !attached.to_string().contains("columns"),
        "{attached}"
    );
    std::fs::write(&own, attached.to_string()).unwrap();
    let mut fused = Vec::new();
    for (k, rig) in ["csad", s(&lab), s(&own)].into_iter().enumerate() {
        let out = dir.path().join(format!("out-{k}.mcap"));
        let o = seastate(&["fuse", s(&input), "--rig", rig, "-o", s(&out)]);
        assert!(o.status.success(), "--rig {rig}: {}", stderr(&o));
        let rec = Recording::open(&out).unwrap();
        fused.push(
            rec.read_typed::<BodyAcceleration>("/co/acceleration", (None, None))
                .unwrap(),
        );
    }
    assert_eq!(fused[0], fused[1], "the same rig either way");
    assert_eq!(fused[0], fused[2], "the same rig either way");
    // simulate takes the lab's file, and its recording says the same rig as the built-in one's.
    let sim = dir.path().join("sim.mcap");
    let o = seastate(&[
        "simulate",
        "--hs",
        "0.04",
        "--tp",
        "1.1",
        "--duration",
        "5",
        "--rig",
        s(&lab),
        "-o",
        s(&sim),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let again = Recording::open(&sim)
        .unwrap()
        .attachment_json("rig.json")
        .unwrap()
        .unwrap();
    assert_eq!(again, attached);
    // Not a rig: one line naming the field.
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"{"sensors": []}"#).unwrap();
    let o = seastate(&[
        "fuse",
        s(&input),
        "--rig",
        s(&bad),
        "-o",
        s(&dir.path().join("x.mcap")),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("bad.json") && err.contains("sensors"), "{err}");
    // convert needs more of the same file than fuse: the log columns.
    let o = seastate(&[
        "convert",
        "--rig",
        s(&own),
        "--imu",
        s(&input),
        "--hs",
        "0.04",
        "--tp",
        "1.1",
        "--direction",
        "0",
        "-o",
        s(&dir.path().join("c.mcap")),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("own-rig.json") && err.contains("imus[0] (imu1).accelerometer: not given"),
        "{err}"
    );
}

#[test]
fn batch_commands_give_one_json_object_per_input_for_scripts() {
    let dir = tempfile::tempdir().unwrap();
    // 45 s: one 40-s window for annotate.
    let good = common::simulate_cli(dir.path(), "good.mcap", &["--duration", "45"]);
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"not a recording").unwrap();
    let out = dir.path().join("fused");
    let o = seastate(&["fuse", "--json", s(&good), s(&bad), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    let ok = lines.iter().find(|l| l["input"] == s(&good)).unwrap();
    assert_eq!(ok["samples"], 4501);
    assert_eq!(ok["report"]["method"], "gyro-aided");
    let failed = lines.iter().find(|l| l["input"] == s(&bad)).unwrap();
    assert!(
        failed["error"].as_str().unwrap().contains("not an MCAP file"),
        "{failed}"
    );

    let annotated = dir.path().join("annotated.mcap");
    let fused = out.join("good.mcap");
    let o = seastate(&["annotate", "--json", s(&fused), "-o", s(&annotated)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["smoothed"]["hs"].as_f64().unwrap() > 0.0, "{v}");
    assert_eq!(v["truth"]["hs"], 0.05);
    assert!(v["windows"].as_u64().unwrap() >= 1);
}

#[test]
fn shards_split_a_batch_into_parts_that_together_are_the_whole() {
    let dir = tempfile::tempdir().unwrap();
    let inputs: Vec<PathBuf> = (0..3)
        .map(|k| simulate(dir.path(), &format!("in-{k}.mcap"), &["--seed", &k.to_string()]))
        .collect();
    let out = dir.path().join("fused");
    let mut seen = Vec::new();
    for shard in ["1/2", "2/2"] {
        let mut args = vec!["fuse", "--shard", shard, "-o", s(&out)];
        args.extend(inputs.iter().map(|p| s(p)));
        let o = seastate(&args);
        assert!(o.status.success(), "{shard}: {}", stderr(&o));
        seen.push(String::from_utf8_lossy(&o.stdout).lines().count());
    }
    assert_eq!(seen, [2, 1], "inputs 0 and 2, then input 1");
    for k in 0..3 {
        assert!(out.join(format!("in-{k}.mcap")).is_file(), "in-{k}");
    }
    let o = seastate(&["fuse", "--shard", "3/2", s(&inputs[0]), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("shard 3/2"), "{}", stderr(&o));
}

#[test]
fn an_attitude_from_a_pose_the_recording_lacks_names_the_flag_that_helps() {
    let dir = tempfile::tempdir().unwrap();
    let input = simulate(dir.path(), "in.mcap", &["--record", "imu,truth"]);
    for causal in [false, true] {
        let out = dir.path().join(format!("out-{causal}.mcap"));
        let mut args = vec!["fuse", s(&input), "-o", s(&out), "--attitude", "pose"];
        if causal {
            args.push("--causal");
        }
        let o = seastate(&args);
        assert_eq!(o.status.code(), Some(1), "causal {causal}");
        let err = stderr(&o);
        // The library's message says what is missing; the command line adds the flag.
        assert!(
            err.contains("no /vessel/pose") && err.contains("(use --attitude gyros)"),
            "causal {causal}: {err}"
        );
        assert!(!out.exists());
    }
    // Without the flag the gyros give the attitude.
    let out = dir.path().join("gyros.mcap");
    let o = seastate(&["fuse", s(&input), "-o", s(&out), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
}
