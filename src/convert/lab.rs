//! The pure core of `convert`: from parsed lab logs (tables, QTM exports) and the rig to the
//! project's messages — IMU samples in SI and right-handed sensor frames, Qualisys samples as
//! exported, the pose of CO, and the wave maker's label.

use std::path::Path;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::error::{ConvertError, Result};
use super::qtm::Qtm6d;
use super::rig::{
    accel_scale, gyro_scale, pose_scale, PoseColumns, QualisysSetup, RigFile, STANDARD_GRAVITY,
};
use super::table::Table;
use super::tdms::TdmsFile;
use crate::messages::{
    self, LabelSource, Pose, PoseInFrame, QualisysBody, Quaternion, SeaKind, SeaState, SpectrumLabel, Time,
    Vector3 as V3,
};
use crate::simulate::kinematics::rotation;

/// One IMU's samples, converted: time [ns since the Unix epoch], angular velocity [rad/s] and
/// specific force [m/s²] in its right-handed sensor frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImuStream {
    /// The IMU's `id` in the rig file (its channel is `/imu/<id>`).
    pub id: String,
    /// Time of each sample [ns since the Unix epoch].
    pub t_ns: Vec<i64>,
    /// Angular velocity of each sample [rad/s], in the right-handed sensor frame.
    pub gyro: Vec<[f64; 3]>,
    /// Specific force of each sample [m/s²], in the right-handed sensor frame.
    pub accel: Vec<[f64; 3]>,
}

fn field(path: &Path, column: &str, problem: String) -> ConvertError {
    ConvertError::Format {
        path: path.to_path_buf(),
        problem: format!("column {column:?}: {problem}"),
    }
}

/// The rows' times, or an error saying the log has no time column.
fn table_times<'a>(table: &'a Table, path: &Path) -> Result<&'a [i64]> {
    table.time_ns.as_deref().ok_or_else(|| ConvertError::Format {
        path: path.to_path_buf(),
        problem:
            "no time column (VeriStand's \"Absolute Time\", a TDMS waveform timing, or the time column named \
                  for CSV)"
                .into(),
    })
}

/// The IMUs of `rig` from the columns of a log. Rows where any of an IMU's six values is not a
/// finite number, or is too large for the recording's single precision (beyond 3.4·10³⁸ in SI),
/// are left out of that IMU and counted in a warning.
pub fn imu_streams(table: &Table, rig: &RigFile, path: &Path) -> Result<(Vec<ImuStream>, Vec<String>)> {
    let t = table_times(table, path)?;
    let mut out = Vec::new();
    let mut warnings = Vec::new();
    for (k, imu) in rig.imus.iter().enumerate() {
        let (acc, gyro) = imu.log_columns(k).map_err(|problem| ConvertError::Format {
            path: path.to_path_buf(),
            problem: format!("the rig's {problem}"),
        })?;
        let a_scale = accel_scale(&acc.unit)
            .ok_or_else(|| field(path, &acc.columns[0], format!("unknown unit {:?}", acc.unit)))?;
        let g_scale = gyro_scale(&gyro.unit)
            .ok_or_else(|| field(path, &gyro.columns[0], format!("unknown unit {:?}", gyro.unit)))?;
        let a_cols: Vec<&[f64]> = acc
            .columns
            .iter()
            .map(|c| table.require(c, path))
            .collect::<Result<_>>()?;
        let g_cols: Vec<&[f64]> = gyro
            .columns
            .iter()
            .map(|c| table.require(c, path))
            .collect::<Result<_>>()?;
        let fa = acc.factors(a_scale);
        let fg = gyro.factors(g_scale);
        let mut s = ImuStream {
            id: imu.id.clone(),
            ..Default::default()
        };
        let mut bad = 0usize;
        for k in 0..t.len() {
            let a = [0, 1, 2].map(|i| a_cols[i][k] * fa[i]);
            let g = [0, 1, 2].map(|i| g_cols[i][k] * fg[i]);
            if a.iter().chain(&g).all(|v| (*v as f32).is_finite()) {
                s.t_ns.push(t[k]);
                s.accel.push(a);
                s.gyro.push(g);
            } else {
                bad += 1;
            }
        }
        if bad > 0 {
            warnings.push(format!(
                "/imu/{}: {bad} rows with an empty, non-numeric or out-of-range value left out",
                imu.id
            ));
        }
        if let (Some(nominal), Some(rate)) = (imu.rate_hz, median_rate(&s.t_ns)) {
            if (rate - nominal).abs() > 0.02 * nominal {
                warnings.push(format!(
                    "/imu/{}: the log's rate is {rate:.2} Hz, the rig says {nominal} Hz",
                    imu.id
                ));
            }
        }
        out.push(s);
    }
    Ok((out, warnings))
}

/// Median sample rate of increasing times \[Hz\].
pub fn median_rate(t_ns: &[i64]) -> Option<f64> {
    let mut d: Vec<i64> = t_ns
        .windows(2)
        .map(|w| w[1].saturating_sub(w[0]))
        .filter(|d| *d > 0)
        .collect();
    d.sort_unstable();
    d.get(d.len() / 2).map(|&dt| 1e9 / dt as f64)
}

/// Unit quaternion of a rotation matrix (nalgebra's, Shepperd-style and robust near 180°).
fn quaternion_of(r: &Matrix3<f64>) -> Quaternion {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn pose_message(t: u64, frame: &str, p: Vector3<f64>, r: &Matrix3<f64>) -> PoseInFrame {
    PoseInFrame {
        timestamp: Time::from_nanos(t),
        frame_id: frame.into(),
        pose: Pose {
            position: V3::new(p.x, p.y, p.z),
            orientation: quaternion_of(r),
        },
    }
}

/// The pose of CO in the z-down basin frame from the pose columns of a DP log. Rows with an
/// empty value are left out and counted.
pub fn poses_from_columns(
    table: &Table,
    cols: &PoseColumns,
    path: &Path,
) -> Result<(Vec<PoseInFrame>, usize)> {
    let t = table_times(table, path)?;
    let read = |c: &super::rig::ScaledColumn| -> Result<Vec<f64>> {
        let s = pose_scale(&c.unit)
            .ok_or_else(|| field(path, &c.column, format!("unknown unit {:?}", c.unit)))?;
        Ok(table.require(&c.column, path)?.iter().map(|v| v * s).collect())
    };
    let opt = |c: &Option<super::rig::ScaledColumn>| -> Result<Option<Vec<f64>>> {
        c.as_ref().map(read).transpose()
    };
    let (x, y, yaw) = (read(&cols.x)?, read(&cols.y)?, read(&cols.yaw)?);
    let (z, roll, pitch) = (opt(&cols.z)?, opt(&cols.roll)?, opt(&cols.pitch)?);
    let at = |v: &Option<Vec<f64>>, k: usize| v.as_ref().map_or(0.0, |v| v[k]);
    let mut out = Vec::new();
    let mut bad = 0;
    for k in 0..t.len() {
        let p = Vector3::new(x[k], y[k], at(&z, k));
        let (phi, theta, psi) = (at(&roll, k), at(&pitch, k), yaw[k]);
        if !(p.iter().all(|v| v.is_finite()) && phi.is_finite() && theta.is_finite() && psi.is_finite()) {
            bad += 1;
            continue;
        }
        out.push(pose_message(
            t[k].max(0) as u64,
            "basin",
            p,
            &rotation(phi, theta, psi),
        ));
    }
    Ok((out, bad))
}

/// What the Qualisys part of a run gave.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QualisysOut {
    /// Raw samples as exported, one per frame and body (every body of the export; untracked
    /// frames included, flagged).
    pub raw: Vec<(u64, QualisysBody)>,
    /// Pose of CO in the z-down basin frame, for tracked frames of the vessel's body.
    pub poses: Vec<PoseInFrame>,
    /// Untracked frames of the vessel's body (and frames whose values overflow the pose).
    pub untracked: usize,
}

/// The body's samples from a QTM export whose first frame is at `start_ns`. Orientation is taken
/// from the rotation matrix (P_global = R·P_local + P_origin, lab README); positions mm → m; the
/// QTM frame to the z-down basin frame by `frame_to_ned_deg`; CO from `co_in_body_m`.
pub fn qualisys_messages(
    qtm: &Qtm6d,
    setup: &QualisysSetup,
    start_ns: i64,
    path: &Path,
) -> Result<QualisysOut> {
    let body = qtm.body_index(&setup.body).ok_or_else(|| ConvertError::Format {
        path: path.to_path_buf(),
        problem: format!(
            "no body {:?} (the rig's qualisys.body); the export has: {}",
            setup.body,
            qtm.bodies
                .iter()
                .map(|b| format!("{b:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    })?;
    let r_fn = setup.frame_to_ned();
    let r_b_body = setup.b_to_body();
    let lever = setup.co_in_body();
    let mut out = QualisysOut::default();
    let times: Vec<u64> = qtm
        .time_s
        .iter()
        .zip(&qtm.frames)
        .map(|(t, frame)| {
            let ns = t * 1e9;
            // `as` saturates: a time beyond the range of i64 nanoseconds is refused, not clamped.
            let at = (ns.abs() < i64::MAX as f64)
                .then(|| start_ns.checked_add(ns.round() as i64))
                .flatten()
                .ok_or_else(|| ConvertError::Format {
                    path: path.to_path_buf(),
                    problem: format!(
                        "frame {frame}: time {t} s from the capture's start at {start_ns} ns is beyond the range of \
                         i64 nanoseconds"
                    ),
                })?;
            Ok(at.max(0) as u64)
        })
        .collect::<Result<_>>()?;
    for (k, &t) in times.iter().enumerate() {
        for (b, name) in qtm.bodies.iter().enumerate() {
            let s = &qtm.samples[b][k];
            let opt = |v: f64| v.is_finite().then_some(v);
            out.raw.push((
                t,
                QualisysBody {
                    timestamp: Time::from_nanos(t),
                    body: name.clone(),
                    frame: qtm.frames[k],
                    tracked: s.tracked,
                    position_mm: s.position_mm.map(opt),
                    euler_deg: s.euler_deg.map(opt),
                    residual: opt(s.residual_mm),
                    rotation: s.rotation.map(opt),
                },
            ));
        }
        let s = &qtm.samples[body][k];
        if !s.tracked {
            out.untracked += 1;
            continue;
        }
        let r_body = s.rotation_matrix();
        let origin = Vector3::from(s.position_mm) * 1e-3;
        let p = r_fn * (origin + r_body * lever);
        let r = r_fn * r_body * r_b_body;
        // Fields so large that the pose overflows (or its SVD does) are no more a pose than
        // NaN ones.
        let r = r.iter().all(|v| v.is_finite()).then(|| orthonormalised(&r));
        match r {
            Some(r) if p.iter().chain(r.iter()).all(|v| v.is_finite()) => {
                out.poses.push(pose_message(t, "basin", p, &r));
            }
            _ => out.untracked += 1,
        }
    }
    Ok(out)
}

/// The nearest rotation to `r` (QTM prints its matrix with 5 decimals, so it is orthonormal only
/// to about 10⁻⁵): the polar factor U Vᵀ of its SVD.
fn orthonormalised(r: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = r.svd(true, true);
    let (u, v_t) = (svd.u.expect("u"), svd.v_t.expect("v_t"));
    let mut m = u * v_t;
    if m.determinant() < 0.0 {
        m = -m;
    }
    m
}

/// The wave maker's settings for one run (from the run sheet).
#[derive(Debug, Clone, PartialEq)]
pub enum WaveSettings {
    /// Calm water: no `/sea_state/truth` label.
    Calm,
    /// Regular waves (`waves=regular`, or `--height`).
    Regular {
        /// Wave height H \[m\] (the label's `hs`, as the simulator's).
        height_m: f64,
        /// Wave period \[s\] (the label's `tp`).
        period_s: f64,
        /// Relative wave direction, waves going to \[deg\] (0 following, 90 towards starboard,
        /// 180 head).
        direction_deg: f64,
    },
    /// Irregular waves (`waves=irregular`, or `--hs`).
    Irregular {
        /// Significant wave height Hs \[m\].
        hs_m: f64,
        /// Peak period Tp \[s\].
        tp_s: f64,
        /// Relative wave direction, waves going to \[deg\] (0 following, 90 towards starboard,
        /// 180 head).
        direction_deg: f64,
        /// Name of the wave maker's spectrum, as the run sheet writes it (default `jonswap`).
        spectrum: String,
        /// The spectrum's peak enhancement factor γ, where the run sheet gives one (no default).
        gamma: Option<f64>,
    },
}

/// A moored or DP-held model ship in a basin: its specific force averages to gravity, its rates
/// stay far below this, its waves below these. Beyond them a number is most likely a unit slip
/// (mg for g, deg/s for rad/s, cm for m), not the sea.
///
/// Gravity: |f| = |g + a| with zero-mean wave accelerations a of a few 0.1 m/s² averages to
/// g·(1 + σ²/(2g²)) ≈ g·(1 + 0.001); sensor bias and scale errors are a few 0.1 %. 5 % is far
/// outside both and far inside any unit error (a factor of 9.81 or 1000).
pub const GRAVITY_TOLERANCE: f64 = 0.05;
/// Angular rate no vessel in waves reaches [rad/s] (about 290 °/s; a 1:90 model rolls at well
/// under 1 rad/s): a rate read as rad/s that was deg/s is 57 times too large.
pub const MAX_RATE_RAD_S: f64 = 5.0;
/// The largest wave height and the period range a model basin makes [m, s] (the deepest
/// basins make about 0.5 m; a 1:90 model's seas are centimetres at periods of about 0.5–2.5 s).
pub const MAX_BASIN_WAVE_M: f64 = 0.5;
/// The wave periods a model basin makes, shortest and longest \[s\]: a period outside is warned
/// about (ms typed, or a full-scale period).
pub const BASIN_PERIOD_S: [f64; 2] = [0.2, 10.0];

/// One warning per implausible number of a run: gravity off after the unit conversion, rates
/// beyond [`MAX_RATE_RAD_S`], wave settings no basin makes, and calm water that the run sheet
/// only implies by saying nothing of the waves.
pub fn plausibility(imus: &[ImuStream], waves: &WaveSettings, waves_given: bool) -> Vec<String> {
    let mut out = Vec::new();
    for s in imus {
        let norms: Vec<f64> = s
            .accel
            .iter()
            .map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt())
            .filter(|n| n.is_finite())
            .collect();
        if !norms.is_empty() {
            let mean = norms.iter().sum::<f64>() / norms.len() as f64;
            if (mean / STANDARD_GRAVITY - 1.0).abs() > GRAVITY_TOLERANCE {
                out.push(format!(
                    "{}: the accelerometer reads {mean:.4} m/s² of gravity on average, not {STANDARD_GRAVITY} \
                     (×{:.3}): check the rig's accelerometer.unit (g, mg or m/s2)",
                    s.id,
                    mean / STANDARD_GRAVITY
                ));
            }
        }
        let fastest = s
            .gyro
            .iter()
            .flat_map(|w| w.iter().map(|x| x.abs()))
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max);
        if fastest > MAX_RATE_RAD_S {
            out.push(format!(
                "{}: angular rates up to {fastest:.3} rad/s, beyond what a vessel in waves turns at \
                 ({MAX_RATE_RAD_S} rad/s): check the rig's gyro.unit (deg/s or rad/s)",
                s.id
            ));
        }
    }
    let (height, period, what) = match waves {
        WaveSettings::Calm => (None, None, ""),
        WaveSettings::Regular {
            height_m, period_s, ..
        } => (Some(*height_m), Some(*period_s), "height_m/period_s"),
        WaveSettings::Irregular { hs_m, tp_s, .. } => (Some(*hs_m), Some(*tp_s), "hs_m/tp_s"),
    };
    if let Some(h) = height.filter(|h| *h > MAX_BASIN_WAVE_M) {
        out.push(format!(
            "waves: {h} m is higher than a basin makes ({MAX_BASIN_WAVE_M} m); {what} are in metres at model scale (cm typed?)"
        ));
    }
    if let Some(t) = period.filter(|t| !(BASIN_PERIOD_S[0]..=BASIN_PERIOD_S[1]).contains(t)) {
        out.push(format!(
            "waves: a period of {t} s is outside what a basin makes ({}–{} s); {what} are in seconds at model scale",
            BASIN_PERIOD_S[0], BASIN_PERIOD_S[1]
        ));
    }
    if !waves_given {
        out.push(
            "waves: the run says nothing of the waves, so it is labelled calm water; say waves=calm \
             (or give the wave maker's settings)"
                .into(),
        );
    }
    out
}

/// The `/sea_state/truth` label of a run, valid over [from, to].
pub fn wave_maker_label(w: &WaveSettings, from_ns: u64, to_ns: u64) -> Option<SeaState> {
    let (hs, tp, dir, kind, spectrum) = match w {
        WaveSettings::Calm => return None,
        WaveSettings::Regular {
            height_m,
            period_s,
            direction_deg,
        } => (
            *height_m,
            *period_s,
            *direction_deg,
            SeaKind::Regular,
            SpectrumLabel {
                name: "regular".into(),
                gamma: None,
                components: Some(1),
                realisation: None,
                ..Default::default()
            },
        ),
        WaveSettings::Irregular {
            hs_m,
            tp_s,
            direction_deg,
            spectrum,
            gamma,
        } => (
            *hs_m,
            *tp_s,
            *direction_deg,
            SeaKind::Irregular,
            SpectrumLabel {
                name: spectrum.clone(),
                gamma: *gamma,
                components: None,
                realisation: Some("wave maker".into()),
                ..Default::default()
            },
        ),
    };
    let dir = dir.rem_euclid(360.0);
    Some(SeaState {
        timestamp: Time::from_nanos(from_ns),
        hs,
        tp,
        direction_deg: dir,
        sector: messages::sector_of(dir),
        kind,
        spectrum,
        // Table 3's classes are of irregular seas (at CSAD's scale, the basin's); a regular wave
        // has none, as in simulation.
        sea_state: match kind {
            SeaKind::Irregular => crate::simulate::waves::thesis_sea_state(hs),
            SeaKind::Regular => None,
        },
        seed: None,
        source: LabelSource::WaveMaker,
        valid_from: Time::from_nanos(from_ns),
        valid_to: Time::from_nanos(to_ns),
    })
}

/// A TDMS file as a table: the numeric channels of `group` (or of every group, named
/// `group/channel` when the file has more than one), all of one length, timed by the first channel's waveform properties or by
/// the channel `time_channel` (a timestamp channel, or seconds since the Unix epoch).
pub fn tdms_table(
    file: &TdmsFile,
    group: Option<&str>,
    time_channel: Option<&str>,
    path: &Path,
) -> Result<Table> {
    let format = |problem: String| ConvertError::Format {
        path: path.to_path_buf(),
        problem,
    };
    let groups: Vec<_> = match group {
        Some(g) => vec![file.group(g).ok_or_else(|| {
            format(format!(
                "no TDMS group {g:?}; the file has: {}",
                file.groups
                    .iter()
                    .map(|g| format!("{:?}", g.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?],
        None => file.groups.iter().collect(),
    };
    let mut table = Table {
        warnings: file.warnings.clone(),
        ..Default::default()
    };
    let mut times: Option<Vec<i64>> = None;
    for g in groups {
        for ch in &g.channels {
            let name = if group.is_some() || file.groups.len() == 1 {
                ch.name.clone()
            } else {
                format!("{}/{}", g.name, ch.name)
            };
            if Some(name.as_str()) == time_channel {
                times =
                    Some(channel_times(ch).map_err(|why| format(format!("TDMS channel {name:?}: {why}")))?);
                continue;
            }
            let Some(values) = ch.values_f64() else { continue };
            if times.is_none() && time_channel.is_none() {
                if let Some(t) = ch.waveform_time_ns() {
                    let t: Option<Vec<i64>> = t.into_iter().map(|v| i64::try_from(v).ok()).collect();
                    times = Some(t.ok_or_else(|| {
                        format(format!(
                            "TDMS channel {name:?}: its waveform times lie beyond the range of i64 nanoseconds"
                        ))
                    })?);
                }
            }
            if let Some(first) = table.values.first() {
                if first.len() != values.len() {
                    return Err(format(format!(
                        "TDMS channel {name:?} has {} values, {:?} has {}: channels of one log must be \
                         equally long",
                        values.len(),
                        table.columns[0],
                        first.len()
                    )));
                }
            }
            table.columns.push(name);
            table.values.push(values);
        }
    }
    if let (Some(t), Some(v)) = (&times, table.values.first()) {
        if t.len() != v.len() {
            return Err(format(format!(
                "the time track has {} values, the channels {}",
                t.len(),
                v.len()
            )));
        }
    }
    table.time_ns = times;
    Ok(table)
}

/// The times of a time channel [ns since the Unix epoch], or what is wrong with it.
fn channel_times(ch: &super::tdms::Channel) -> std::result::Result<Vec<i64>, &'static str> {
    match &ch.data {
        super::tdms::ChannelData::Timestamp(ts) => ts
            .iter()
            .map(|t| i64::try_from(t.to_unix_nanos()).ok())
            .collect::<Option<_>>()
            .ok_or("a timestamp beyond the range of i64 nanoseconds"),
        _ => ch
            .values_f64()
            .map(|v| v.iter().map(|s| (s * 1e9).round() as i64).collect())
            .ok_or("not a timestamp or numeric channel"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rate_in_deg_per_s_read_as_rad_per_s_and_a_level_imu_are_told_apart() {
        let n = 200;
        let imu = |scale: f64| ImuStream {
            id: "imu1".into(),
            t_ns: (0..n).map(|k| k * 10_000_000).collect(),
            // A roll of 0.2 rad/s amplitude; gravity plus a 0.3 m/s² heave.
            gyro: (0..n)
                .map(|k| [scale * 0.2 * (k as f64 * 0.1).sin(), 0.0, 0.0])
                .collect(),
            accel: (0..n)
                .map(|k| [0.0, 0.0, -STANDARD_GRAVITY + 0.3 * (k as f64 * 0.1).cos()])
                .collect(),
        };
        let waves = WaveSettings::Regular {
            height_m: 0.04,
            period_s: 1.1,
            direction_deg: 180.0,
        };
        assert!(plausibility(&[imu(1.0)], &waves, true).is_empty());
        let w = plausibility(&[imu(180.0 / std::f64::consts::PI)], &waves, true);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("gyro.unit"), "{w:?}");
        let slow = WaveSettings::Regular {
            height_m: 0.04,
            period_s: 110.0,
            direction_deg: 180.0,
        };
        assert!(plausibility(&[], &slow, true)[0].contains("period of 110 s"));
    }
    use crate::convert::rig::csad_rig;

    fn table(columns: &[&str], rows: &[&[f64]], t0: i64, dt: i64) -> Table {
        Table {
            columns: columns.iter().map(|c| c.to_string()).collect(),
            values: (0..columns.len())
                .map(|c| rows.iter().map(|r| r[c]).collect())
                .collect(),
            time_ns: Some((0..rows.len() as i64).map(|k| t0 + k * dt).collect()),
            warnings: vec![],
        }
    }

    #[test]
    fn imu_columns_become_si_and_right_handed() {
        let mut rig = csad_rig();
        rig.imus.truncate(1);
        let t = table(
            &["Acc_x", "Acc_y", "Acc_z", "Gyro_x", "Gyro_y", "Gyro_z"],
            &[
                &[0.0, 0.0, 1.0, 10.0, 0.0, -5.0],
                &[0.1, f64::NAN, 1.0, 0.0, 0.0, 0.0],
                &[0.0, 0.2, -1.0, 0.0, 180.0, 0.0],
            ],
            1_000,
            50_000_000,
        );
        let p = Path::new("log.txt");
        let (s, w) = imu_streams(&t, &rig, p).unwrap();
        // Left-handed accelerometer in g: −g·value; gyro deg/s → rad/s.
        assert_eq!(s[0].t_ns, vec![1_000, 100_001_000]);
        assert!((s[0].accel[0][2] + 9.80665).abs() < 1e-12);
        assert!((s[0].gyro[0][0] - 10f64.to_radians()).abs() < 1e-15);
        assert!((s[0].gyro[1][1] - std::f64::consts::PI).abs() < 1e-12);
        assert!(w[0].contains("1 rows"), "{w:?}");
        // A missing column lists what the file has.
        let mut rig2 = rig.clone();
        rig2.imus[0].gyro.as_mut().unwrap().columns[2] = "Gyro_zz".into();
        let e = imu_streams(&t, &rig2, p).unwrap_err().to_string();
        assert!(
            e.contains("log.txt") && e.contains("Gyro_zz") && e.contains("\"Gyro_z\""),
            "{e}"
        );
    }

    #[test]
    fn labels_carry_the_wave_makers_settings() {
        let l = wave_maker_label(
            &WaveSettings::Regular {
                height_m: 0.04,
                period_s: 1.1,
                direction_deg: -30.0,
            },
            5,
            10,
        )
        .unwrap();
        assert_eq!((l.hs, l.tp, l.direction_deg, l.sector), (0.04, 1.1, 330.0, 12));
        assert_eq!(l.source, LabelSource::WaveMaker);
        // Table 3 classes irregular seas only: a regular wave has none (as in simulation), an
        // irregular one of Hs 0.03 m is sea state 2 (0.025-0.04 m).
        assert_eq!(l.sea_state, None);
        let irregular = WaveSettings::Irregular {
            hs_m: 0.03,
            tp_s: 1.1,
            direction_deg: 0.0,
            spectrum: "jonswap".into(),
            gamma: Some(3.3),
        };
        assert_eq!(wave_maker_label(&irregular, 5, 10).unwrap().sea_state, Some(2));
        assert!(wave_maker_label(&WaveSettings::Calm, 0, 1).is_none());
    }

    #[test]
    fn a_printed_rotation_is_made_orthonormal() {
        let r = rotation(0.01, -0.02, 0.3);
        let printed = r.map(|v| (v * 1e5).round() / 1e5);
        let o = orthonormalised(&printed);
        assert!((o.transpose() * o - Matrix3::identity()).norm() < 1e-12);
        assert!((o - r).norm() < 2e-5);
    }
}
