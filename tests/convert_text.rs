//! The text readers of `convert` on excerpts of real lab files (`fixtures/lab/`, see its README):
//! values copied by hand from the files, the QTM angle convention, and no panic on damaged input.

use std::path::{Path, PathBuf};

use nalgebra::Matrix3;
use seastate::convert::qtm::{self, Qtm6d};
use seastate::convert::table::{self, DecimalSeparator, Table, TableOptions};
use seastate::convert::veristand;

const QTM: &str = "fixtures/lab/qtm/psv-basin-run_6D-excerpt.tsv";
const VERISTAND: &str = "fixtures/lab/veristand/csad-dp-log-2017-07-20-excerpt.txt";

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(name)
}

fn qtm_excerpt() -> Qtm6d {
    qtm::read_qtm_6d_file(&fixture(QTM)).unwrap()
}

fn veristand_excerpt() -> Table {
    veristand::read_veristand_file(&fixture(VERISTAND)).unwrap()
}

#[test]
fn qtm_fixture_is_crlf_with_trailing_tabs() {
    let bytes = std::fs::read(fixture(QTM)).unwrap();
    let lines = bytes.split(|&b| b == b'\n').filter(|l| !l.is_empty()).count();
    assert_eq!(lines, 211);
    assert!(bytes
        .split(|&b| b == b'\n')
        .filter(|l| !l.is_empty())
        .all(|l| l.ends_with(b"\r")));
    assert!(bytes.ends_with(b"\t\r\n"));
}

#[test]
fn qtm_header() {
    let q = qtm_excerpt();
    assert_eq!(q.frequency_hz, 100.0);
    assert_eq!(q.bodies, ["PSVH"]);
    assert_eq!(q.declared_frames, Some(22245));
    assert_eq!(q.cameras, Some(4));
    assert_eq!(q.header["DATA_INCLUDED"], ["6D"]);
    assert_eq!(q.header["TIME_STAMP"], ["2020-01-22, 17:47:17", "22107.99179716"]);
    assert_eq!(q.header.len(), 10);
    assert_eq!(q.angle_names, ["Roll", "Pitch", "Yaw"]);
    let ts = q.time_stamp.as_ref().unwrap();
    assert_eq!(ts.clock_s, Some(22107.99179716));
    // Lab PC on CET in January: 2020-01-22 17:47:17 +01:00 is 1579711637 s after the Unix epoch
    // (python3: datetime(2020,1,22,17,47,17,tzinfo=timezone(timedelta(hours=1))).timestamp()).
    assert_eq!(ts.local.unix_ns(3600), Some(1_579_711_637_000_000_000));
    assert_eq!(
        q.warnings,
        ["NO_OF_FRAMES is 22245, the file has 200 rows (an excerpt?)"]
    );
}

#[test]
fn qtm_rows() {
    let q = qtm_excerpt();
    assert_eq!(q.len(), 200);
    assert_eq!(q.frames.first(), Some(&1));
    assert_eq!(q.frames.last(), Some(&200));
    assert_eq!(q.untracked_frames(0), 0, "every frame of the excerpt is tracked");
    let s = &q.samples[0];
    // Line 12, frame 1:
    // 1 0.00000 -194.91974 2.24150 0.99661 -0.65630 0.09391 0.05772 4.98536 1.00000 0.00099 -0.00165
    //   -0.00101 0.99993 -0.01145 0.00164 0.01145 0.99993
    assert_eq!(q.time_s[0], 0.0);
    assert_eq!(s[0].position_mm, [-194.91974, 2.24150, 0.99661]);
    assert_eq!(s[0].euler_deg, [-0.65630, 0.09391, 0.05772]);
    assert_eq!(s[0].residual_mm, 4.98536);
    assert_eq!(
        s[0].rotation,
        [1.00000, 0.00099, -0.00165, -0.00101, 0.99993, -0.01145, 0.00164, 0.01145, 0.99993]
    );
    // Line 111, frame 100:
    // 100 0.99000 -200.75064 1.41733 -0.55887 -0.25055 0.00310 0.00145 3.17643 1.00000 0.00003 -0.00005
    //   -0.00003 0.99999 -0.00437 0.00005 0.00437 0.99999
    assert_eq!(q.frames[99], 100);
    assert_eq!(q.time_s[99], 0.99);
    assert_eq!(s[99].position_mm, [-200.75064, 1.41733, -0.55887]);
    assert_eq!(s[99].euler_deg, [-0.25055, 0.00310, 0.00145]);
    assert_eq!(s[99].rotation[6], 0.00005);
    // Line 211, frame 200:
    // 200 1.99000 -200.51413 1.41495 -0.43435 -0.22392 -0.00716 0.01788 3.07938 1.00000 0.00031 0.00012
    //   -0.00031 0.99999 -0.00391 -0.00013 0.00391 0.99999
    assert_eq!(q.time_s[199], 1.99);
    assert_eq!(s[199].position_mm, [-200.51413, 1.41495, -0.43435]);
    assert_eq!(s[199].euler_deg, [-0.22392, -0.00716, 0.01788]);
    assert_eq!(s[199].residual_mm, 3.07938);
    assert_eq!(s[199].rotation[7], 0.00391);
    // Time steps of 1/FREQUENCY.
    for w in q.time_s.windows(2) {
        assert!((w[1] - w[0] - 1.0 / q.frequency_hz).abs() < 1e-9);
    }
}

/// Rz(c)·Ry(b)·Rx(a), the other common reading of "roll, pitch, yaw", for comparison.
fn rotation_zyx_deg([a, b, c]: [f64; 3]) -> Matrix3<f64> {
    let axis = |v: nalgebra::Vector3<f64>, deg: f64| {
        *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(v), deg.to_radians()).matrix()
    };
    axis(nalgebra::Vector3::z(), c) * axis(nalgebra::Vector3::y(), b) * axis(nalgebra::Vector3::x(), a)
}

#[test]
fn qtm_rot_is_orthonormal_and_matches_roll_pitch_yaw_as_rx_ry_rz() {
    let q = qtm_excerpt();
    let mut worst_xyz: f64 = 0.0;
    let mut worst_zyx: f64 = 0.0;
    for (k, s) in q.samples[0].iter().enumerate() {
        let r = s.rotation_matrix();
        // Printed to 5 decimals: orthonormal to about 1e-5.
        assert!(
            (r.determinant() - 1.0).abs() < 1e-4,
            "frame {}: det {}",
            q.frames[k],
            r.determinant()
        );
        assert!(
            (r.transpose() * r - Matrix3::identity()).abs().max() < 1e-4,
            "frame {}",
            q.frames[k]
        );
        worst_xyz = worst_xyz.max((r - qtm::rotation_from_angles_deg(s.euler_deg)).abs().max());
        worst_zyx = worst_zyx.max((r - rotation_zyx_deg(s.euler_deg)).abs().max());
    }
    // Rx(roll)·Ry(pitch)·Rz(yaw) reproduces Rot within its printing (±5e-6 per entry plus the
    // angles' rounding); Rz·Ry·Rx misses by six times that, so the test tells the two apart even
    // at the excerpt's small angles (|roll| < 0.8°).
    assert!(worst_xyz < 1e-5, "Rx·Ry·Rz misses Rot by {worst_xyz}");
    assert!(
        worst_zyx > 2e-5,
        "Rz·Ry·Rx is as good ({worst_zyx}): the excerpt cannot tell them apart"
    );
}

#[test]
fn veristand_channels_and_rows() {
    let t = veristand_excerpt();
    assert_eq!(
        t.columns,
        [
            "x_m",
            "y_m",
            "psi_m",
            "x_ref",
            "y_ref",
            "psi_ref",
            "psi_error",
            "x_error",
            "y_error",
            "Absolute Time"
        ]
    );
    assert_eq!(t.rows(), 300);
    assert!(t.warnings.is_empty(), "{:?}", t.warnings);
    let x = t.require("x_m", &fixture(VERISTAND)).unwrap();
    let psi_error = t.column("psi_error").unwrap();
    // Line 2: 1704,390684 21,164884 2,786863 1,700000 0,000000 0,000000 0,048801 0,004312 0,021063
    //   3583382577,280021
    assert_eq!(x[0], 1704.390684);
    assert_eq!(t.column("y_m").unwrap()[0], 21.164884);
    assert_eq!(t.column("x_ref").unwrap()[0], 1.7);
    assert_eq!(psi_error[0], 0.048801);
    // Line 151: 1705,619913 24,108364 3,023138 1,700000 0,000000 0,000000 0,052907 0,005565 0,023982
    //   3583382578,770053
    assert_eq!(x[149], 1705.619913);
    assert_eq!(t.column("y_error").unwrap()[149], 0.023982);
    // Line 301: 1706,759463 27,176184 3,241759 1,700000 0,000000 0,000000 0,056733 0,006713 0,027074
    //   3583382580,270084
    assert_eq!(x[299], 1706.759463);
    assert_eq!(t.column("psi_m").unwrap()[299], 3.241759);
    let time = t.time_ns.as_deref().unwrap();
    assert_eq!(time[149], 1_500_537_778_770_053_000);
    assert_eq!(time[299], 1_500_537_780_270_084_000);
}

#[test]
fn veristand_absolute_time_of_the_first_row() {
    let t = veristand_excerpt();
    // 3583382577,280021 s after 1904-01-01 00:00:00 UTC is 2017-07-20 08:02:57.280021 UTC
    // (python3: datetime(1904,1,1,tzinfo=timezone.utc) + timedelta(seconds=3583382577,
    // microseconds=280021)), 1500537777.280021 s after the Unix epoch.
    assert_eq!(t.time_ns.as_deref().unwrap()[0], 1_500_537_777_280_021_000);
    // Logged at 100 Hz: 10 ms steps within the logger's few-µs jitter.
    let steps: Vec<i64> = t.time_ns.unwrap().windows(2).map(|w| w[1] - w[0]).collect();
    assert!(
        steps.iter().all(|d| (d - 10_000_000).abs() < 100_000),
        "{:?}",
        &steps[..5]
    );
}

#[test]
fn veristand_fixture_through_the_generic_reader() {
    let options = TableOptions {
        decimal: DecimalSeparator::Comma,
        time: Some(table::TimeColumn {
            name: "Absolute Time".into(),
            unit: table::TimeUnit::Seconds,
            epoch: table::Epoch::LabView1904,
        }),
        ..Default::default()
    };
    let generic = table::read_table_file(&fixture(VERISTAND), &options).unwrap();
    assert_eq!(generic, veristand_excerpt());
}

/// Parses `bytes` with every reader; any result is fine, a panic is not.
/// Every parser on `bytes`: each must read them or fail with one line that names the file
/// (a panic fails the test by itself).
fn parse_all(bytes: &[u8]) {
    let text = table::decode_text(bytes);
    let path = Path::new("damaged");
    let named = |r: Result<(), String>| {
        if let Err(e) = r {
            assert!(e.starts_with("damaged: ") && !e.contains('\n'), "{e:?}");
        }
    };
    named(
        qtm::parse_qtm_6d(&text, path)
            .map(|_| ())
            .map_err(|e| e.to_string()),
    );
    named(
        veristand::parse_veristand(&text, path)
            .map(|_| ())
            .map_err(|e| e.to_string()),
    );
    named(
        table::parse_table(&text, path, &TableOptions::default())
            .map(|_| ())
            .map_err(|e| e.to_string()),
    );
    let comma = TableOptions {
        decimal: DecimalSeparator::Comma,
        comment_prefix: Some("#".into()),
        header_line: 1,
        time: Some(table::TimeColumn {
            name: "Absolute Time".into(),
            unit: table::TimeUnit::Milliseconds,
            epoch: table::Epoch::Unix,
        }),
        ..Default::default()
    };
    named(
        table::parse_table(&text, path, &comma)
            .map(|_| ())
            .map_err(|e| e.to_string()),
    );
}

#[test]
fn damaged_files_give_one_line_errors_naming_the_file() {
    for name in [QTM, VERISTAND] {
        let bytes = std::fs::read(fixture(name)).unwrap();
        // Cut at many offsets, the header's included.
        for cut in (0..bytes.len()).step_by(53).chain(0..700) {
            parse_all(&bytes[..cut]);
        }
        // Replace single bytes with characters that matter to the parsers.
        let replacements = b"\t\r\n,.-+eE0 x\xff";
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        for _ in 0..600 {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let at = (state >> 33) as usize % bytes.len();
            let with = replacements[(state >> 20) as usize % replacements.len()];
            let mut damaged = bytes.clone();
            damaged[at] = with;
            parse_all(&damaged);
        }
    }
}

#[test]
fn a_damaged_qtm_row_is_reported_at_its_line() {
    let text = std::fs::read_to_string(fixture(QTM)).unwrap();
    // Line 111 (frame 100): its Y field 1.41733 made into text.
    let damaged = text.replace("\t1.41733\t", "\t1.4l733\t");
    let m = qtm::parse_qtm_6d(&damaged, Path::new(QTM))
        .unwrap_err()
        .to_string();
    assert_eq!(
        m,
        format!("{QTM}: line 111, column PSVH Y: \"1.4l733\" is not a number")
    );
}
