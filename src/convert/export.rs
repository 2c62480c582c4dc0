//! Writers of the lab formats, the inverse of the readers: IMU samples as a NI VeriStand text
//! log, a NI TDMS file or CSV, and the pose as a Qualisys 6DOF TSV export, in the raw units,
//! signs and column names the rig file gives. With them a simulated recording can be written as
//! the lab would have logged it and converted back, which is how `convert` is tested end to end.

use nalgebra::{Matrix3, Vector3};

use super::lab::ImuStream;
use super::rig::{accel_scale, gyro_scale, QualisysSetup, RigFile};
use super::table::LABVIEW_EPOCH_OFFSET_S;

/// Columns of a log in its raw units, on one clock.
#[derive(Debug, Clone, PartialEq)]
pub struct RawColumns {
    /// ns since the Unix epoch.
    pub t_ns: Vec<i64>,
    /// Column names as the rig gives them: per IMU, its three accelerometer columns, then its
    /// three gyro columns.
    pub names: Vec<String>,
    /// One vector per column, as long as `t_ns`, in the rig's log units and axis signs.
    pub values: Vec<Vec<f64>>,
}

/// Raw columns for the rig's IMUs, all on the first IMU's clock (the IMUs of one logger share
/// it), in log units; `None` if the IMUs' clocks differ or a unit is unknown.
pub fn raw_imu_columns(rig: &RigFile, imus: &[ImuStream]) -> Option<RawColumns> {
    let t = imus.first()?.t_ns.clone();
    let mut names = Vec::new();
    let mut cols = Vec::new();
    for imu in &rig.imus {
        let s = imus.iter().find(|s| s.id == imu.id)?;
        if s.t_ns != t {
            return None;
        }
        let (acc, gyro) = (imu.accelerometer.as_ref()?, imu.gyro.as_ref()?);
        let fa = acc.factors(accel_scale(&acc.unit)?);
        let fg = gyro.factors(gyro_scale(&gyro.unit)?);
        for k in 0..3 {
            names.push(acc.columns[k].clone());
            cols.push(s.accel.iter().map(|a| a[k] / fa[k]).collect());
        }
        for k in 0..3 {
            names.push(gyro.columns[k].clone());
            cols.push(s.gyro.iter().map(|g| g[k] / fg[k]).collect());
        }
    }
    Some(RawColumns {
        t_ns: t,
        names,
        values: cols,
    })
}

/// Seconds since 1904-01-01 UTC with six decimals, as VeriStand writes `Absolute Time`, from ns
/// since the Unix epoch (exact: integer arithmetic, rounded to the microsecond).
fn labview_seconds(t_ns: i64, decimal: char) -> String {
    let us = (t_ns + 500).div_euclid(1000) + LABVIEW_EPOCH_OFFSET_S * 1_000_000;
    format!(
        "{}{decimal}{:06}",
        us.div_euclid(1_000_000),
        us.rem_euclid(1_000_000)
    )
}

/// A VeriStand text log: tab-separated, a header row, six decimals with a decimal comma (the
/// lab's locale), `Absolute Time` last.
pub fn veristand_text(raw: &RawColumns) -> String {
    let (t_ns, names, cols) = (&raw.t_ns, &raw.names, &raw.values);
    let mut out = String::new();
    for n in names {
        out.push_str(n);
        out.push('\t');
    }
    out.push_str("Absolute Time\n");
    for (k, t) in t_ns.iter().enumerate() {
        for c in cols {
            out.push_str(&format!("{:.6}", c[k]).replace('.', ","));
            out.push('\t');
        }
        out.push_str(&labview_seconds(*t, ','));
        out.push('\n');
    }
    out
}

/// CSV with a `time_ns` column (ns since the Unix epoch) and full-precision values (Rust's
/// shortest representation that reads back to the same f64).
pub fn csv_text(raw: &RawColumns) -> String {
    let (t_ns, names, cols) = (&raw.t_ns, &raw.names, &raw.values);
    let mut out = String::from("time_ns");
    for n in names {
        out.push(',');
        out.push_str(n);
    }
    out.push('\n');
    for (k, t) in t_ns.iter().enumerate() {
        out.push_str(&t.to_string());
        for c in cols {
            out.push(',');
            out.push_str(&c[k].to_string());
        }
        out.push('\n');
    }
    out
}

/// A one-segment, little-endian TDMS file (NI "TDMS File Format Internal Structure", version
/// 4713): group `group` with one float64 channel per column, timed by the waveform properties
/// `wf_start_time`, `wf_start_offset`, `wf_increment`. The columns must be uniformly sampled.
pub fn tdms_bytes(group: &str, raw: &RawColumns) -> Vec<u8> {
    let (t_ns, names, cols) = (&raw.t_ns, &raw.names, &raw.values);
    fn string(out: &mut Vec<u8>, s: &str) {
        out.extend_from_slice(&(s.len() as u32).to_le_bytes());
        out.extend_from_slice(s.as_bytes());
    }
    fn path(parts: &[&str]) -> String {
        parts
            .iter()
            .map(|p| format!("/'{}'", p.replace('\'', "''")))
            .collect()
    }
    let n = t_ns.len() as u64;
    let start = t_ns.first().copied().unwrap_or(0);
    let increment = if t_ns.len() > 1 {
        (t_ns[t_ns.len() - 1] - start) as f64 * 1e-9 / (t_ns.len() - 1) as f64
    } else {
        0.0
    };
    let mut meta = Vec::new();
    meta.extend_from_slice(&(2 + names.len() as u32).to_le_bytes());
    string(&mut meta, "/");
    meta.extend_from_slice(&u32::MAX.to_le_bytes()); // no raw data
    meta.extend_from_slice(&0u32.to_le_bytes()); // no properties
    string(&mut meta, &path(&[group]));
    meta.extend_from_slice(&u32::MAX.to_le_bytes());
    meta.extend_from_slice(&0u32.to_le_bytes());
    // wf_start_time: i64 seconds since 1904 and u64 fractions of 2⁻⁶⁴ s (little-endian: fractions first).
    let secs = start.div_euclid(1_000_000_000) + LABVIEW_EPOCH_OFFSET_S;
    let frac = ((start.rem_euclid(1_000_000_000) as u128) << 64) / 1_000_000_000;
    for name in names {
        string(&mut meta, &path(&[group, name]));
        meta.extend_from_slice(&20u32.to_le_bytes()); // raw data index length
        meta.extend_from_slice(&10u32.to_le_bytes()); // tdsTypeDoubleFloat
        meta.extend_from_slice(&1u32.to_le_bytes()); // dimension
        meta.extend_from_slice(&n.to_le_bytes());
        meta.extend_from_slice(&3u32.to_le_bytes());
        string(&mut meta, "wf_start_time");
        meta.extend_from_slice(&0x44u32.to_le_bytes());
        meta.extend_from_slice(&(frac as u64).to_le_bytes());
        meta.extend_from_slice(&secs.to_le_bytes());
        string(&mut meta, "wf_start_offset");
        meta.extend_from_slice(&10u32.to_le_bytes());
        meta.extend_from_slice(&0f64.to_le_bytes());
        string(&mut meta, "wf_increment");
        meta.extend_from_slice(&10u32.to_le_bytes());
        meta.extend_from_slice(&increment.to_le_bytes());
    }
    let raw_len = 8 * n * names.len() as u64;
    let mut out = Vec::with_capacity(28 + meta.len() + raw_len as usize);
    out.extend_from_slice(b"TDSm");
    out.extend_from_slice(&((1u32 << 1) | (1 << 2) | (1 << 3)).to_le_bytes()); // meta, new object list, raw
    out.extend_from_slice(&4713u32.to_le_bytes());
    out.extend_from_slice(&(meta.len() as u64 + raw_len).to_le_bytes());
    out.extend_from_slice(&(meta.len() as u64).to_le_bytes());
    out.extend_from_slice(&meta);
    for c in cols {
        for v in c {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// A pose of CO in the z-down basin frame at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BasinPose {
    /// Time [ns since the Unix epoch].
    pub t_ns: i64,
    /// Position of CO in the basin frame \[m\].
    pub position_m: Vector3<f64>,
    /// Rotation from {b} to the basin frame (R_b^f).
    pub r: Matrix3<f64>,
}

/// Angles of R = Rx(a)·Ry(b)·Rz(c) (QTM's default "Qualisys standard" Roll, Pitch,
/// Yaw), in degrees.
fn qualisys_angles(r: &Matrix3<f64>) -> [f64; 3] {
    // Rx·Ry·Rz has r02 = sin b, r12 = −sin a cos b, r22 = cos a cos b, r01 = −cos b sin c, r00 = cos b cos c.
    let b = r[(0, 2)].clamp(-1.0, 1.0).asin();
    let a = (-r[(1, 2)]).atan2(r[(2, 2)]);
    let c = (-r[(0, 1)]).atan2(r[(0, 0)]);
    [a, b, c].map(f64::to_degrees)
}

/// A QTM 6DOF TSV export of one body with the header of QTM's own (10 key lines, the column
/// row, CRLF, every row ending with a tab), positions in mm with five decimals. The inverse of
/// [`super::lab::qualisys_messages`] with the same rig.
pub fn qtm_text(setup: &QualisysSetup, poses: &[BasinPose], frequency_hz: f64) -> String {
    let r_fn = setup.frame_to_ned();
    let r_b_body = setup.b_to_body();
    let lever = setup.co_in_body();
    let start = poses.first().map_or(0, |p| p.t_ns);
    // TIME_STAMP is the QTM PC's local time.
    let (date, clock) = utc_date_time(start + (setup.utc_offset_h * 3.6e12).round() as i64);
    let mut out = String::new();
    let mut line = |s: String| {
        out.push_str(&s);
        out.push_str("\r\n");
    };
    line(format!("NO_OF_FRAMES\t{}", poses.len()));
    line("NO_OF_CAMERAS\t4".into());
    line("NO_OF_BODIES\t1".into());
    line(format!("FREQUENCY\t{frequency_hz}"));
    line("NO_OF_ANALOG\t0".into());
    line("ANALOG_FREQUENCY\t0".into());
    line("DESCRIPTION\t--".into());
    line(format!("TIME_STAMP\t{date}, {clock}\t0.00000000"));
    line("DATA_INCLUDED\t6D".into());
    line(format!("BODY_NAMES\t{}", setup.body));
    let mut header = format!("Frame\tTime\t{} X\tY\tZ\tRoll\tPitch\tYaw\tResidual", setup.body);
    for k in 0..9 {
        header.push_str(&format!("\tRot[{k}]"));
    }
    header.push('\t');
    line(header);
    for (k, p) in poses.iter().enumerate() {
        // Inverse of p = R_fn (origin + R_body lever), R = R_fn R_body R_b_body.
        let r_body = r_fn.transpose() * p.r * r_b_body.transpose();
        let origin = r_fn.transpose() * p.position_m - r_body * lever;
        let mm = origin * 1e3;
        let ang = qualisys_angles(&r_body);
        let mut row = format!(
            "{}\t{:.5}\t{:.5}\t{:.5}\t{:.5}\t{:.5}\t{:.5}\t{:.5}\t{:.5}",
            k + 1,
            (p.t_ns - start) as f64 * 1e-9,
            mm.x,
            mm.y,
            mm.z,
            ang[0],
            ang[1],
            ang[2],
            0.0
        );
        // Rot stored column by column.
        for c in 0..3 {
            for r in 0..3 {
                row.push_str(&format!("\t{:.5}", r_body[(r, c)]));
            }
        }
        row.push('\t');
        line(row);
    }
    out
}

/// `YYYY-MM-DD` and `hh:mm:ss.fff` of ns since the Unix epoch (civil from days, Howard
/// Hinnant's algorithm).
fn utc_date_time(t_ns: i64) -> (String, String) {
    let secs = t_ns.div_euclid(1_000_000_000);
    let ms = t_ns.rem_euclid(1_000_000_000) / 1_000_000;
    let (days, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (
        format!("{y:04}-{m:02}-{d:02}"),
        format!("{:02}:{:02}:{:02}.{ms:03}", sod / 3600, sod % 3600 / 60, sod % 60),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::qtm::rotation_from_angles_deg;

    #[test]
    fn labview_time_is_exact_to_the_microsecond() {
        // 2017-07-20 08:02:57.280021 UTC, the first row of the lab's VeriStand sample.
        assert_eq!(
            labview_seconds(1_500_537_777_280_021_000, ','),
            "3583382577,280021"
        );
        assert_eq!(labview_seconds(0, '.'), "2082844800.000000");
    }

    #[test]
    fn civil_dates() {
        assert_eq!(utc_date_time(0), ("1970-01-01".into(), "00:00:00.000".into()));
        assert_eq!(
            utc_date_time(1_579_711_637_250_000_000),
            ("2020-01-22".into(), "16:47:17.250".into())
        );
        assert_eq!(utc_date_time(951_782_400_000_000_000).0, "2000-02-29");
    }

    #[test]
    fn qualisys_angles_invert_rx_ry_rz() {
        let a = [3.0, -12.0, 40.0];
        let got = qualisys_angles(&rotation_from_angles_deg(a));
        for k in 0..3 {
            assert!((got[k] - a[k]).abs() < 1e-12, "{got:?}");
        }
    }
}
