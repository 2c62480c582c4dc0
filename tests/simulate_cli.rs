//! `seastate simulate` as a person and a cluster use it: one case, a campaign, shards, and bad input.

use crate::common;

use common::{seastate, stderr};
use seastate::recording::Recording;

#[test]
fn one_case_writes_a_labelled_recording() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("case.mcap");
    let o = seastate(&[
        "simulate",
        "--hs",
        "0.04",
        "--tp",
        "1.1",
        "--direction",
        "90",
        "--duration",
        "5",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = Recording::open(&out).unwrap();
    for topic in [
        "/imu/imu1",
        "/imu/imu4",
        "/vessel/pose",
        "/truth/motion",
        "/truth/co_acceleration",
        "/truth/wave_elevation",
        "/sea_state/truth",
        "/dp/thrust",
        "/dp/measurement",
    ] {
        assert!(rec.has_topic(topic), "{topic}");
    }
    let label = rec
        .read_typed::<seastate::messages::SeaState>("/sea_state/truth", (None, None))
        .unwrap();
    assert_eq!((label[0].message.hs, label[0].message.sector), (0.04, 4));
    for name in ["vessel.json", "rig.json", "case.json"] {
        assert!(rec.attachment_json(name).unwrap().is_some(), "{name}");
    }
    // Refused without --force; the file is kept as it was.
    let before = std::fs::read(&out).unwrap();
    let o = seastate(&[
        "simulate",
        "--hs",
        "0.04",
        "--tp",
        "1.1",
        "--duration",
        "1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("already exists (use --force to overwrite)"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
}

#[test]
fn bad_input_gets_one_line_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bad.mcap");
    let o_path = out.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["--hs", "-0.04", "--tp", "1.1"],
            "hs must be a finite positive number",
        ),
        (vec!["--hs", "0.04", "--tp", "NaN"], "tp must be"),
        (
            vec!["--height", "0.02", "--period", "0.4"],
            "outside the vessel data",
        ),
        (vec!["--hs", "0.04", "--tp", "1.1", "--dt", "0.5"], "dt_s"),
        (
            vec!["--hs", "0.04", "--tp", "1.1", "--record", "imu,wind=3"],
            "unknown topic",
        ),
        (vec!["--hs", "0.04"], "--hs and --tp"),
        // (An unknown --spectrum is clap's usage error, exit 2: tests/cli.rs.)
    ] {
        let mut all = vec!["simulate"];
        all.extend(args.iter().copied());
        all.extend(["--duration", "2", "-o", o_path]);
        let o = seastate(&all);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert_eq!(
            err.lines().filter(|l| l.starts_with("seastate: error:")).count(),
            1,
            "{args:?}: {err}"
        );
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"));
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "{args:?}: nothing written"
        );
    }
    let o = seastate(&[
        "simulate",
        "--hs",
        "0.04",
        "--tp",
        "1.1",
        "-o",
        dir.path().join("no/dir/x.mcap").to_str().unwrap(),
    ]);
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
}

#[test]
fn a_campaign_goes_on_past_a_bad_case_and_shards_split_it() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("campaign.json");
    std::fs::write(
        &spec,
        r#"{"preset": "thesis-regular", "count": 4, "seed": 5, "duration_s": 3,
            "cases": [{"id": "too-long-period", "duration_s": 2,
                       "sea": {"kind": "regular", "height_m": 0.02, "period_s": 60, "direction_deg": 0}}]}"#,
    )
    .unwrap();
    let whole = dir.path().join("whole");
    let o = seastate(&[
        "simulate",
        "--campaign",
        spec.to_str().unwrap(),
        "-o",
        whole.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("5 cases, 1 failed"), "{out}");
    assert!(stderr(&o).contains("1 of 5 cases failed"), "{}", stderr(&o));
    let manifest = std::fs::read_to_string(whole.join("manifest.csv")).unwrap();
    let rows: Vec<&str> = manifest.lines().skip(1).collect();
    assert_eq!(rows.len(), 5);
    assert!(
        rows[4].contains("too-long-period")
            && rows[4].contains("failed")
            && rows[4].contains("outside the vessel data"),
        "{}",
        rows[4]
    );
    assert!(
        rows[..4].iter().all(|r| r.contains(",ok,regular,regular,")),
        "{manifest}"
    );
    assert!(
        !whole.join("too-long-period.mcap").exists(),
        "no partial output for the failed case"
    );
    // Two shards make the same files as the whole.
    let split = dir.path().join("split");
    for k in ["1/2", "2/2"] {
        let o = seastate(&[
            "simulate",
            "--campaign",
            spec.to_str().unwrap(),
            "--shard",
            k,
            "-o",
            split.to_str().unwrap(),
        ]);
        assert_eq!(
            o.status.code(),
            Some(if k == "1/2" { 1 } else { 0 }),
            "{k}: {}",
            stderr(&o)
        );
    }
    for i in 0..4 {
        let name = format!("thesis-regular-{i:06}.mcap");
        let a = Recording::open(whole.join(&name)).unwrap();
        let b = Recording::open(split.join(&name)).unwrap();
        assert_eq!(common::all_messages(&a), common::all_messages(&b), "{name}");
    }
    assert!(split.join("manifest-1-of-2.csv").exists() && split.join("manifest-2-of-2.csv").exists());
    let o = seastate(&[
        "simulate",
        "--campaign",
        "stormy",
        "-o",
        dir.path().join("x").to_str().unwrap(),
    ]);
    assert!(
        stderr(&o).contains("neither a preset") || stderr(&o).contains("unknown preset"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn frames_for_foxglove_connect_ned_the_body_and_every_imu() {
    use seastate::messages::{FrameTransform, PoseInFrame, BODY_FRAME, TF_TOPIC};
    let dir = tempfile::tempdir().unwrap();
    let out = common::simulate_cli(dir.path(), "tf.mcap", &["--duration", "4"]);
    let rec = Recording::open(&out).unwrap();
    let tf: Vec<FrameTransform> = rec
        .read_typed::<FrameTransform>(TF_TOPIC, (None, None))
        .unwrap()
        .into_iter()
        .map(|m| m.message)
        .collect();
    let poses = rec
        .read_typed::<PoseInFrame>("/vessel/pose", (None, None))
        .unwrap();
    // Every IMU of the rig once, in the body, where Table 10 puts it (mm → m).
    let rig = seastate::simulate::imu::Rig::thesis_table_10();
    for imu in &rig.imus {
        let f: Vec<_> = tf.iter().filter(|f| f.child_frame_id == imu.id).collect();
        assert_eq!(f.len(), 1, "{}", imu.id);
        assert_eq!(f[0].parent_frame_id, BODY_FRAME);
        assert_eq!(f[0].translation.to_array(), imu.position_m);
        let q = &f[0].rotation;
        assert!(
            ((q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z) - 1.0).abs() < 1e-12,
            "unit"
        );
    }
    // The body in NED with every pose, equal to it.
    let body: Vec<_> = tf.iter().filter(|f| f.child_frame_id == BODY_FRAME).collect();
    assert_eq!(body.len(), poses.len());
    for (f, p) in body.iter().zip(&poses) {
        assert_eq!(f.parent_frame_id, "ned");
        assert_eq!(f.timestamp, p.message.timestamp);
        assert_eq!(f.translation, p.message.pose.position);
        assert_eq!(f.rotation, p.message.pose.orientation);
    }
}

#[test]
fn a_record_starts_at_the_wall_clock_epoch_given() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dated.mcap");
    let o = seastate(&[
        "simulate",
        "--hs",
        "0.05",
        "--tp",
        "1.1",
        "--duration",
        "2",
        "--epoch",
        "2026-12-15T09:00:00Z",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let start = 1_797_325_200_000_000_000u64; // 2026-12-15T09:00:00Z
    let rec = Recording::open(&out).unwrap();
    assert_eq!(rec.time_span().unwrap().0, start);
    let o = seastate(&["inspect", out.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("2026-12-15T09:00:00.000Z to 2026-12-15T09:00:02.000Z"),
        "{text}"
    );
    let o = seastate(&[
        "simulate",
        "--hs",
        "0.05",
        "--tp",
        "1.1",
        "--epoch",
        "yesterday",
        "-o",
        "x.mcap",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--epoch yesterday: neither seconds nor RFC 3339"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn the_scene_shows_the_hull_and_where_the_waves_go() {
    use seastate::messages::{SceneUpdate, SCENE_TOPIC};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scene.mcap");
    let o = seastate(&[
        "simulate",
        "--hs",
        "0.05",
        "--tp",
        "1.1",
        "--direction",
        "90",
        "--duration",
        "12",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = Recording::open(&out).unwrap();
    let scenes = rec.read_typed::<SceneUpdate>(SCENE_TOPIC, (None, None)).unwrap();
    assert_eq!(scenes.len(), 2, "at 0 s and 10 s");
    let v = seastate::simulate::vessel::Vessel::csad();
    let s = &scenes[0].message;
    let hull = &s.entities[0].cubes[0];
    assert_eq!(hull.size.to_array(), [v.lpp, v.breadth, 2.0 * v.draught]);
    // Waves going towards starboard: the arrow starts 1.5 Lpp to port and its x axis, rotated
    // by the quaternion, is +y of the body.
    let arrow = &s.entities[1].arrows[0];
    let p = arrow.pose.position.to_array();
    assert!(
        (p[0]).abs() < 1e-12 && (p[1] + 1.5 * v.lpp).abs() < 1e-12,
        "{p:?}"
    );
    let q = arrow.pose.orientation;
    let x_axis = [
        1.0 - 2.0 * (q.y * q.y + q.z * q.z),
        2.0 * (q.x * q.y + q.w * q.z),
        2.0 * (q.x * q.z - q.w * q.y),
    ];
    assert!(
        (x_axis[0]).abs() < 1e-12 && (x_axis[1] - 1.0).abs() < 1e-12,
        "{x_axis:?}"
    );
}

#[test]
fn a_recording_declares_only_the_topics_it_records() {
    // A `robust` case records the IMUs, the CO acceleration, the wave elevation and the label,
    // not the pose or the DP's internals: those channels are not declared at all (an empty
    // channel shows in every viewer as a topic without data).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sim");
    let o = seastate(&[
        "simulate",
        "--campaign",
        "robust",
        "--count",
        "1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = seastate::recording::Recording::open(out.join("robust-000000.mcap")).unwrap();
    for t in [
        "/imu/imu1",
        "/truth/co_acceleration",
        "/truth/wave_elevation",
        "/sea_state/truth",
        "/tf",
    ] {
        assert!(rec.has_topic(t), "{t}");
    }
    for t in [
        "/vessel/pose",
        "/scene",
        "/dp/guidance",
        "/dp/observer",
        "/dp/thrust",
        "/dp/measurement",
        "/truth/motion",
    ] {
        assert!(!rec.has_topic(t), "{t} declared");
    }
}

#[test]
fn a_campaign_file_gives_its_own_sea_states() {
    // `sea_states` in a campaign file replaces Table 3: the labels carry the class number and
    // Hs lies in its range (here a 1:30 model's seas, given directly).
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("seas.json");
    std::fs::write(
        &spec,
        r#"{"preset": "robust", "count": 6, "seed": 2,
            "sea_states": [{"hs_m": [0.04, 0.08], "tp_s": [1.2, 1.5]}, {"hs_m": [0.08, 0.12], "tp_s": [1.5, 1.9]}]}"#,
    )
    .unwrap();
    let out = dir.path().join("sim");
    let o = seastate(&[
        "simulate",
        "--campaign",
        spec.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for k in 0..6 {
        let rec = seastate::recording::Recording::open(out.join(format!("robust-{k:06}.mcap"))).unwrap();
        let l = &rec
            .read_typed::<seastate::messages::SeaState>("/sea_state/truth", (None, None))
            .unwrap()[0]
            .message;
        let (lo, hi) = match l.sea_state {
            Some(1) => (0.04, 0.08),
            Some(2) => (0.08, 0.12),
            other => panic!("case {k}: class {other:?}"),
        };
        assert!(
            l.hs >= lo && l.hs <= hi,
            "case {k}: Hs {} not in [{lo}, {hi}]",
            l.hs
        );
    }
}
