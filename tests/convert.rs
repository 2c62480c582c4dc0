//! `convert` end to end: a simulated recording written in each lab format by `export` and
//! converted back equals the original within the format's precision; the real lab samples
//! convert with hand-checked values; a run-sheet batch goes on past bad runs; bad input gets a
//! clear line.

use crate::common;

use std::path::{Path, PathBuf};

use common::{seastate, stderr};
use seastate::messages::{Imu, PoseInFrame, QualisysBody, SeaState};
use seastate::recording::{Recording, WriterOptions};
use seastate::simulate::case::{CaseConfig, DpCase, Record, SeaConfig, VesselModel};
use seastate::simulate::imu::{ImuNoise, Rig};
use seastate::simulate::output::simulate_to_file;
use seastate::simulate::vessel::Vessel;
use seastate::simulate::waves::{Realisation, Spectrum};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 10-s simulated recording with noisy IMUs (so every bit of the samples varies) and the pose.
fn simulated(dir: &Path) -> PathBuf {
    let model = VesselModel::prepare(Vessel::csad()).unwrap();
    let case = CaseConfig {
        id: "rt".into(),
        duration_s: 10.0,
        dt_s: 0.01,
        seed: 2,
        epoch_ns: 1_600_000_000_000_000_000,
        sea: SeaConfig::Irregular {
            spectrum: Spectrum::Jonswap {
                hs: 0.05,
                tp: 1.1,
                gamma: 3.3,
            },
            realisation: Realisation::REALISTIC,
            direction_deg: 150.0,
        },
        drift: false,
        dp: DpCase::default(),
        imu_rate_hz: 100.0,
        rig: Some(Rig::thesis_table_10().with_noise(ImuNoise::thesis())),
        record: Record {
            imu: true,
            pose_hz: 50.0,
            ..Record::nothing()
        },
        initial_offset: [0.0; 6],
        earth_rate_latitude_deg: None,
        vessel_perturbation: None,
        interpolation: Default::default(),
        sea_state: None,
    };
    let p = dir.join("sim.mcap");
    simulate_to_file(&model, &case, &p, &WriterOptions::stage("simulate")).unwrap();
    p
}

/// Per IMU: (log time, angular velocity, specific force) of every sample.
type ImuSamples = Vec<Vec<(u64, [f64; 3], [f64; 3])>>;

fn imus(path: &Path) -> ImuSamples {
    let rec = Recording::open(path).unwrap();
    (1..=4)
        .map(|i| {
            rec.read_typed::<Imu>(&format!("/imu/imu{i}"), (None, None))
                .unwrap()
                .into_iter()
                .map(|m| {
                    (
                        m.log_time,
                        m.message.angular_velocity.to_array(),
                        m.message.linear_acceleration.to_array(),
                    )
                })
                .collect()
        })
        .collect()
}

fn export(input: &Path, rig: &str, format: &str, out: &Path) {
    let o = seastate(&["export", s(input), "--rig", rig, "--format", format, "-o", s(out)]);
    assert!(o.status.success(), "{}", stderr(&o));
}

fn convert(rig: &str, args: &[&str], out: &Path) -> std::process::Output {
    let mut a = vec!["convert", "--rig", rig, "-o", s(out)];
    a.extend_from_slice(args);
    seastate(&a)
}

#[test]
fn imu_logs_round_trip_within_each_formats_precision() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulated(dir.path());
    let original = imus(&sim);
    // (format, file name, accelerometer and gyro tolerance): VeriStand prints six decimals of
    // g and deg/s (half a unit in the last place: 4.9e-6 m/s², 8.7e-9 rad/s), plus half an f32
    // step of the stored value; TDMS (float64) and CSV (shortest round-trip decimal) are exact.
    let f32_step = |v: f64| v.abs() * f32::EPSILON as f64;
    for (format, name, tol_a, tol_g) in [
        ("veristand", "log.txt", 0.5e-6 * 9.80665, 0.5e-6_f64.to_radians()),
        ("tdms", "log.tdms", 0.0, 0.0),
        ("csv", "log.csv", 0.0, 0.0),
    ] {
        let log = dir.path().join(name);
        export(&sim, "csad", format, &log);
        let back = dir.path().join(format!("{format}.mcap"));
        let rig = if format == "csv" {
            write_csv_rig(dir.path())
        } else {
            "csad".to_string()
        };
        let o = convert(&rig, &["--imu", s(&log)], &back);
        assert!(o.status.success(), "{format}: {}", stderr(&o));
        let got = imus(&back);
        let mut worst = (0.0f64, 0.0f64);
        for (a, b) in original.iter().zip(&got) {
            assert_eq!(a.len(), b.len(), "{format}");
            for (x, y) in a.iter().zip(b) {
                assert_eq!(x.0, y.0, "{format}: times");
                for k in 0..3 {
                    let (dg, da) = ((x.1[k] - y.1[k]).abs(), (x.2[k] - y.2[k]).abs());
                    worst = (worst.0.max(da), worst.1.max(dg));
                    assert!(
                        da <= tol_a + f32_step(x.2[k]),
                        "{format}: accel {} vs {}",
                        x.2[k],
                        y.2[k]
                    );
                    assert!(
                        dg <= tol_g + f32_step(x.1[k]),
                        "{format}: gyro {} vs {}",
                        x.1[k],
                        y.1[k]
                    );
                }
            }
        }
        println!(
            "{format}: largest difference accel {:.2e} m/s², gyro {:.2e} rad/s",
            worst.0, worst.1
        );
        // The converted recording fuses like the original.
        let fused = dir.path().join(format!("{format}-fused.mcap"));
        let o = seastate(&["fuse", s(&back), "-o", s(&fused)]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
}

fn write_csv_rig(dir: &Path) -> String {
    let mut rig = seastate::convert::rig::csad_rig();
    rig.csv = Some(seastate::convert::rig::CsvLayout {
        delimiter: "comma".into(),
        decimal: "point".into(),
        comment: None,
        header_line: 0,
        time_column: "time_ns".into(),
        time_unit: "ns".into(),
        epoch: "unix".into(),
    });
    let p = dir.join("csv-rig.json");
    std::fs::write(&p, serde_json::to_string_pretty(&rig).unwrap()).unwrap();
    p.to_str().unwrap().to_string()
}

fn qualisys_rig(dir: &Path) -> PathBuf {
    // A z-up QTM frame and a body frame defined z up with its origin 0.1 m aft of and 0.05 m
    // below CO: both flips and the lever arm are exercised.
    let p = dir.join("qtm-rig.json");
    std::fs::write(
        &p,
        r#"{"vessel": "CSAD", "qualisys": {"body": "CSAD", "frame_to_ned_deg": [180, 0, 0],
            "body_to_b_deg": [180, 0, 0], "co_in_body_m": [0.1, 0.0, 0.05], "utc_offset_h": 1}}"#,
    )
    .unwrap();
    p
}

fn poses(path: &Path) -> Vec<(u64, [f64; 3], nalgebra::UnitQuaternion<f64>)> {
    Recording::open(path)
        .unwrap()
        .read_typed::<PoseInFrame>("/vessel/pose", (None, None))
        .unwrap()
        .into_iter()
        .map(|p| {
            let o = p.message.pose.orientation;
            (
                p.log_time,
                p.message.pose.position.to_array(),
                nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z)),
            )
        })
        .collect()
}

#[test]
fn the_pose_round_trips_through_a_qtm_export() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulated(dir.path());
    let rig = qualisys_rig(dir.path());
    let tsv = dir.path().join("run_6D.tsv");
    export(&sim, s(&rig), "qtm", &tsv);
    let text = std::fs::read_to_string(&tsv).unwrap();
    assert!(
        text.starts_with("NO_OF_FRAMES\t501\r\n") && text.contains("TIME_STAMP\t2020-09-13, 13:26:40.000")
    );
    let back = dir.path().join("back.mcap");
    let o = convert(s(&rig), &["--qualisys", s(&tsv)], &back);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (poses(&sim), poses(&back));
    assert_eq!(a.len(), b.len());
    let (mut dp, mut da) = (0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.0, y.0, "times");
        for k in 0..3 {
            dp = dp.max((x.1[k] - y.1[k]).abs());
        }
        da = da.max(x.2.angle_to(&y.2));
    }
    println!("QTM round trip: position {dp:.2e} m, orientation {da:.2e} rad");
    // Five decimals: 5e-9 m in position; the rotation matrix to 5e-6 per entry, so about 1e-5
    // rad, which moves CO by 1e-5 × 0.11 m of lever.
    assert!(dp < 5e-9 + 2e-6, "{dp}");
    assert!(da < 2e-5, "{da}");
    // The raw channel keeps what QTM wrote (mm), and the run sheet's absence means no label.
    let rec = Recording::open(&back).unwrap();
    let raw = rec
        .read_typed::<QualisysBody>("/qualisys/CSAD", (None, None))
        .unwrap();
    assert_eq!(raw.len(), 501);
    assert!(raw.iter().all(|r| r.message.tracked));
    assert!(rec
        .read_typed::<SeaState>("/sea_state/truth", (None, None))
        .unwrap()
        .is_empty());
}

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/lab")
        .join(rel)
}

#[test]
fn the_real_qtm_sample_converts_with_untracked_frames_flagged() {
    let dir = tempfile::tempdir().unwrap();
    let rig = dir.path().join("rig.json");
    std::fs::write(
        &rig,
        r#"{"qualisys": {"body": "PSVH", "frame_to_ned_deg": [180, 0, 0], "utc_offset_h": 1}}"#,
    )
    .unwrap();
    // Frames 3 and 4 of the excerpt made untracked the two ways QTM files show it.
    let text = std::fs::read_to_string(fixture("qtm/psv-basin-run_6D-excerpt.tsv")).unwrap();
    let mut lines: Vec<String> = text.split("\r\n").map(String::from).collect();
    let blank = |line: &str, with: &str| {
        let f: Vec<&str> = line.split('\t').collect();
        let mut out: Vec<String> = f[..2].iter().map(|s| s.to_string()).collect();
        out.extend(std::iter::repeat_n(with.to_string(), 16));
        out.push(String::new());
        out.join("\t")
    };
    lines[13] = blank(&lines[13], "0.00000");
    lines[14] = blank(&lines[14], "");
    let tsv = dir.path().join("run_6D.tsv");
    std::fs::write(&tsv, lines.join("\r\n")).unwrap();
    let out = dir.path().join("out.mcap");
    let o = convert(
        s(&rig),
        &[
            "--qualisys",
            s(&tsv),
            "--height",
            "0.04",
            "--period",
            "1.1",
            "--direction",
            "180",
        ],
        &out,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 untracked frames"), "{}", stderr(&o));
    let rec = Recording::open(&out).unwrap();
    let raw = rec
        .read_typed::<QualisysBody>("/qualisys/PSVH", (None, None))
        .unwrap();
    assert_eq!(raw.len(), 200);
    assert_eq!(raw.iter().filter(|r| !r.message.tracked).count(), 2);
    assert!(!raw[2].message.tracked && raw[2].message.position_mm[0].is_none());
    let p = poses(&out);
    assert_eq!(p.len(), 198);
    // Frame 1 (line 12): X −194.91974 mm, Y 2.24150, Z 0.99661; z-up QTM frame → z down.
    assert!((p[0].1[0] - -0.19491974).abs() < 1e-12);
    assert!((p[0].1[1] - -0.00224150).abs() < 1e-12);
    assert!((p[0].1[2] - -0.00099661).abs() < 1e-12);
    // TIME_STAMP 2020-01-22, 17:47:17 in CET = 16:47:17 UTC.
    assert_eq!(p[0].0, 1_579_711_637_000_000_000);
    let label = rec
        .read_typed::<SeaState>("/sea_state/truth", (None, None))
        .unwrap();
    assert_eq!((label[0].message.hs, label[0].message.sector), (0.04, 7));
}

/// A rig for the lab's DP log: positions in mm and heading in degrees.
fn dp_log_rig(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(
        &p,
        r#"{"pose_columns": {"x": {"column": "x_m", "unit": "mm"}, "y": {"column": "y_m", "unit": "mm"},
                             "yaw": {"column": "psi_m", "unit": "deg"}}}"#,
    )
    .unwrap();
    p
}

#[test]
fn a_veristand_dp_log_gives_the_pose_from_its_columns() {
    let dir = tempfile::tempdir().unwrap();
    let rig = dp_log_rig(dir.path(), "rig.json");
    let out = dir.path().join("out.mcap");
    let log = fixture("veristand/csad-dp-log-2017-07-20-excerpt.txt");
    let o = convert(s(&rig), &["--imu", s(&log)], &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let p = poses(&out);
    assert_eq!(p.len(), 300);
    // Row 1: x_m 1704,390684 (mm), y_m 21,164884, psi_m 2,786863 (deg); Absolute Time
    // 3583382577,280021 s since 1904 = 2017-07-20 08:02:57.280021 UTC.
    assert_eq!(p[0].0, 1_500_537_777_280_021_000);
    assert!((p[0].1[0] - 1.704390684).abs() < 1e-12 && (p[0].1[1] - 0.021164884).abs() < 1e-12);
    let (_, _, yaw) = p[0].2.euler_angles();
    assert!((yaw - 2.786863_f64.to_radians()).abs() < 1e-12);
    // The same log with the CSAD rig: its IMU columns are not there; the message lists what is.
    let o = convert("csad", &["--imu", s(&log)], &dir.path().join("x.mcap"));
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("csad-dp-log") && e.contains("\"Acc_x\"") && e.contains("\"psi_error\""),
        "{e}"
    );
}

#[test]
fn a_run_sheet_batch_converts_every_good_run_and_reports_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulated(dir.path());
    export(&sim, "csad", "veristand", &dir.path().join("run1.txt"));
    export(&sim, "csad", "tdms", &dir.path().join("run2.tdms"));
    std::fs::write(
        dir.path().join("broken.txt"),
        "Acc_x\tAbsolute Time\n1,0\t3583382577,28\nabc\t3583382577,29\n",
    )
    .unwrap();
    let sheet = dir.path().join("runs.csv");
    std::fs::write(
        &sheet,
        "run,imu_file,waves,height_m,period_s,hs_m,tp_s,direction_deg\n\
         reg-1,run1.txt,regular,0.04,1.1,,,180\n\
         irr-2,run2.tdms,irregular,,,0.05,1.2,150\n\
         lost-3,nowhere.txt,regular,0.04,1.1,,,180\n\
         bad-4,run1.txt,regular,tall,1.1,,,180\n\
         broken-5,broken.txt,calm,,,,,\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = seastate(&[
        "convert",
        "--run-sheet",
        s(&sheet),
        "--rig",
        "csad",
        "-o",
        s(&out),
        "--jobs",
        "2",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("runs.csv: line 4, column imu_file") && e.contains("nowhere.txt"),
        "{e}"
    );
    assert!(
        e.contains("runs.csv: line 5, column height_m") && e.contains("\"tall\""),
        "{e}"
    );
    assert!(e.contains("broken.txt: line 3"), "{e}");
    assert!(e.contains("3 of 5 runs failed"), "{e}");
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let rows: Vec<&str> = summary.lines().collect();
    assert_eq!(rows[0], "run,status,output,warnings,reason");
    assert_eq!(rows.len(), 6);
    assert!(
        rows[1].starts_with("reg-1,converted,") && rows[2].starts_with("irr-2,converted,"),
        "{summary}"
    );
    assert!(rows[3].contains("failed") && rows[4].contains("failed") && rows[5].contains("failed"));
    // A bad row is named by its run, and its reason is in the summary on stdout too.
    assert!(
        rows[3].starts_with("lost-3,failed,") && rows[4].starts_with("bad-4,failed,"),
        "{summary}"
    );
    let printed = String::from_utf8_lossy(&o.stdout);
    assert!(
        printed
            .lines()
            .any(|l| l.starts_with("bad-4") && l.contains("\"tall\"")),
        "{printed}"
    );
    let rec = Recording::open(out.join("irr-2.mcap")).unwrap();
    let label = rec
        .read_typed::<SeaState>("/sea_state/truth", (None, None))
        .unwrap();
    assert_eq!(
        (label[0].message.hs, label[0].message.tp, label[0].message.sector),
        (0.05, 1.2, 6)
    );
    let run = rec.attachment_json("run.json").unwrap().unwrap();
    assert_eq!(run["run"], "irr-2");
    assert_eq!(run["sheet_line"], 3);
    assert!(
        rec.attachment_json("rig.json").unwrap().is_some()
            && rec.attachment_json("lab-rig.json").unwrap().is_some()
    );
    // Not overwritten without --force: the good runs fail the second time, the files stay.
    let before = std::fs::read(out.join("reg-1.mcap")).unwrap();
    let o = seastate(&[
        "convert",
        "--run-sheet",
        s(&sheet),
        "--rig",
        "csad",
        "-o",
        s(&out),
    ]);
    assert!(stderr(&o).contains("--force"));
    assert_eq!(std::fs::read(out.join("reg-1.mcap")).unwrap(), before);
}

#[test]
fn the_qualisys_clock_is_placed_as_the_run_says_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulated(dir.path());
    let mut rig = seastate::convert::rig::csad_rig();
    rig.qualisys = Some(seastate::convert::rig::QualisysSetup {
        body: "CSAD".into(),
        frame_to_ned_deg: [180.0, 0.0, 0.0],
        co_in_body_m: [0.0; 3],
        body_to_b_deg: [180.0, 0.0, 0.0],
        utc_offset_h: 0.0,
    });
    let rig_path = dir.path().join("rig.json");
    std::fs::write(&rig_path, serde_json::to_string(&rig).unwrap()).unwrap();
    let log = dir.path().join("imu.txt");
    let tsv = dir.path().join("q_6D.tsv");
    export(&sim, "csad", "veristand", &log);
    export(&sim, s(&rig_path), "qtm", &tsv);
    // The log and the capture, the capture's first frame placed 0.5 s after the log's start;
    // the run's clock report.
    let convert_run = |out: &Path| {
        let args = [
            "--imu",
            s(&log),
            "--qualisys",
            s(&tsv),
            "--qualisys-clock",
            "imu-start",
        ];
        let o = convert(
            s(&rig_path),
            &[&args[..], &["--clock-offset", "0.5"]].concat(),
            out,
        );
        assert!(o.status.success(), "{}", stderr(&o));
        Recording::open(out)
            .unwrap()
            .attachment_json("run.json")
            .unwrap()
            .unwrap()["clock"]
            .clone()
    };
    let out = dir.path().join("out.mcap");
    let clock = &convert_run(&out);
    assert_eq!(clock["method"], "imu-start");
    assert_eq!(clock["offset_s"], 0.5);
    assert_eq!(clock["qualisys_start_ns"], 1_600_000_000_500_000_000i64);
    assert!((clock["overlap_s"].as_f64().unwrap() - 9.5).abs() < 1e-9);
    // The poses follow the offset.
    assert_eq!(poses(&out)[0].0, 1_600_000_000_500_000_000);
    // A capture whose first frame is 2 s into its Time column: `imu-start` puts that first frame
    // 0.5 s after the log's start, so the overlap is 9.5 s still (counted from the Time column's
    // zero, 2 s before the first frame, it came out as the log's whole 10 s).
    let text = std::fs::read_to_string(&tsv).unwrap();
    let shifted: Vec<String> = text
        .lines()
        .map(|l| {
            let mut f: Vec<String> = l.split('\t').map(str::to_string).collect();
            if f[0].parse::<u64>().is_ok() && f.len() > 1 {
                f[1] = format!("{:.5}", f[1].parse::<f64>().unwrap() + 2.0);
            }
            f.join("\t")
        })
        .collect();
    std::fs::write(&tsv, shifted.join("\n") + "\n").unwrap();
    let clock = &convert_run(&dir.path().join("late.mcap"));
    assert!(
        (clock["overlap_s"].as_f64().unwrap() - 9.5).abs() < 1e-6,
        "{clock}"
    );
}

#[test]
fn bad_input_gets_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.mcap");
    // An unknown unit in the rig file names the field.
    let rig = dir.path().join("rig.json");
    let mut r = seastate::convert::rig::csad_rig();
    r.imus[0].accelerometer.as_mut().unwrap().unit = "gee".into();
    std::fs::write(&rig, serde_json::to_string(&r).unwrap()).unwrap();
    let log = fixture("veristand/csad-dp-log-2017-07-20-excerpt.txt");
    let o = convert(s(&rig), &["--imu", s(&log)], &out);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("imus[0] (imu1).accelerometer.unit") && e.contains("gee"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    // A header that is not QTM's.
    let fake = dir.path().join("fake_6D.tsv");
    std::fs::write(&fake, "Frame\tTime\tX\n1\t0\t1\n").unwrap();
    let qrig = qualisys_rig(dir.path());
    let o = convert(s(&qrig), &["--qualisys", s(&fake)], &out);
    let e = stderr(&o);
    assert!(e.contains("fake_6D.tsv") && !o.status.success(), "{e}");
    // A truncated last line is a warning, the rest converts.
    let text = std::fs::read_to_string(fixture("veristand/csad-dp-log-2017-07-20-excerpt.txt")).unwrap();
    let cut = dir.path().join("cut.txt");
    std::fs::write(&cut, &text[..text.len() - 30]).unwrap();
    let prig = dp_log_rig(dir.path(), "prig.json");
    let o = convert(s(&prig), &["--imu", s(&cut)], &out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning") && stderr(&o).contains("line 301"),
        "{}",
        stderr(&o)
    );
    assert_eq!(poses(&out).len(), 299);
    // Text in a number field names line and column.
    let bad = dir.path().join("bad.txt");
    std::fs::write(&bad, text.replacen("21,164884", "twenty-one", 1)).unwrap();
    let o = convert(s(&prig), &["--imu", s(&bad), "--force"], &out);
    let e = stderr(&o);
    assert!(e.contains("bad.txt: line 2, column y_m"), "{e}");
    // A rig file that is not JSON, and a missing input file.
    std::fs::write(&rig, "{ not json").unwrap();
    let o = convert(s(&rig), &["--imu", s(&log)], &out);
    assert!(stderr(&o).contains("rig.json: not a rig file"), "{}", stderr(&o));
    let o = convert("csad", &["--imu", "/nonexistent/log.txt"], &out);
    assert!(
        stderr(&o).contains("/nonexistent/log.txt: no such file"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn every_body_of_a_qtm_export_is_kept_raw_and_the_vessels_gives_the_pose() {
    let dir = tempfile::tempdir().unwrap();
    // The real excerpt with a second body, "Buoy", whose columns repeat the vessel's moved 1 m.
    let text = std::fs::read_to_string(fixture("qtm/psv-basin-run_6D-excerpt.tsv")).unwrap();
    let mut out = Vec::new();
    for (k, line) in text.split("\r\n").enumerate() {
        let fields: Vec<&str> = line.trim_end_matches('\t').split('\t').collect();
        out.push(match k {
            2 => "NO_OF_BODIES\t2".to_string(),
            9 => "BODY_NAMES\tPSVH\tBuoy".to_string(),
            10 => format!("{}\tBuoy X\t{}\t", fields.join("\t"), fields[3..].join("\t")),
            _ if k > 10 && fields.len() == 18 => {
                let x: f64 = fields[2].parse().unwrap();
                let mut second: Vec<String> = fields[2..].iter().map(|f| f.to_string()).collect();
                second[0] = format!("{:.5}", x + 1000.0);
                format!("{}\t{}\t", fields.join("\t"), second.join("\t"))
            }
            _ => line.to_string(),
        });
    }
    let tsv = dir.path().join("two_6D.tsv");
    std::fs::write(&tsv, out.join("\r\n")).unwrap();
    let rig = dir.path().join("rig.json");
    std::fs::write(
        &rig,
        r#"{"qualisys": {"body": "PSVH", "frame_to_ned_deg": [180, 0, 0], "utc_offset_h": 1}}"#,
    )
    .unwrap();
    let mcap = dir.path().join("out.mcap");
    let o = convert(s(&rig), &["--qualisys", s(&tsv)], &mcap);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = Recording::open(&mcap).unwrap();
    let vessel = rec
        .read_typed::<QualisysBody>("/qualisys/PSVH", (None, None))
        .unwrap();
    let buoy = rec
        .read_typed::<QualisysBody>("/qualisys/Buoy", (None, None))
        .unwrap();
    assert_eq!((vessel.len(), buoy.len()), (200, 200));
    let dx = buoy[0].message.position_mm[0].unwrap() - vessel[0].message.position_mm[0].unwrap();
    assert!((dx - 1000.0).abs() < 1e-9);
    // The pose is the vessel's, not the buoy's.
    assert!((poses(&mcap)[0].1[0] - -0.19491974).abs() < 1e-12);
}

#[test]
fn implausible_numbers_get_one_warning_each_and_strict_makes_them_errors() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulated(dir.path());
    let log = dir.path().join("run.txt");
    export(&sim, "csad", "veristand", &log);
    // The same rig with the accelerometers declared in mg: gravity then reads 1000 times small.
    let mut rig = seastate::convert::rig::csad_rig();
    for imu in &mut rig.imus {
        imu.accelerometer.as_mut().unwrap().unit = "mg".into();
    }
    let mg = dir.path().join("mg-rig.json");
    std::fs::write(&mg, serde_json::to_string(&rig).unwrap()).unwrap();
    let waves = ["--hs", "0.05", "--tp", "1.1", "--direction", "150"];
    let out = dir.path().join("out.mcap");
    let mut args = vec!["--imu", s(&log)];
    args.extend(waves);
    let o = convert(s(&mg), &args, &out);
    let err = stderr(&o);
    assert!(o.status.success(), "a warning, not an error: {err}");
    let gravity: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("of gravity on average"))
        .collect();
    assert_eq!(gravity.len(), 4, "one line per IMU: {err}");
    assert!(
        gravity[0].contains("×0.001") && gravity[0].contains("accelerometer.unit"),
        "{err}"
    );
    // The right rig and settings: no such warning; --json gives the run as one object.
    let good = dir.path().join("good.mcap");
    let mut json_args = args.clone();
    json_args.push("--json");
    let o = convert("csad", &json_args, &good);
    assert!(
        o.status.success() && !stderr(&o).contains("of gravity"),
        "{}",
        stderr(&o)
    );
    let row: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(row["run"], "run");
    assert_eq!(row["output"], s(&good));
    assert!(row["status"].as_str().unwrap().starts_with("converted"), "{row}");
    // No wave settings: calm water by omission is said.
    let calm = dir.path().join("calm.mcap");
    let o = convert("csad", &["--imu", s(&log)], &calm);
    assert!(stderr(&o).contains("says nothing of the waves"), "{}", stderr(&o));
    // Hs typed in cm.
    let cm = dir.path().join("cm.mcap");
    let o = convert(
        "csad",
        &["--imu", s(&log), "--hs", "5", "--tp", "1.1", "--direction", "150"],
        &cm,
    );
    assert!(stderr(&o).contains("higher than a basin makes"), "{}", stderr(&o));
    // --strict: the run fails, one line, nothing written.
    let strict = dir.path().join("strict.mcap");
    let mut strict_args = args.clone();
    strict_args.push("--strict");
    let o = convert(s(&mg), &strict_args, &strict);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("of gravity on average") && err.contains("strict plausibility checks"),
        "{err}"
    );
    assert!(!strict.exists());
}
