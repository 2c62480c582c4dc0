//! The rig file (JSON), the one description of a rig that every command reads: the vessel, the
//! IMUs (where they sit and how they are mounted; for logs, which columns hold their axes and
//! in which units; for simulation, how the mounted sensors really differ), the Qualisys body
//! and how its frame relates to NED, and pose columns a DP log may carry. Each command takes
//! the fields it needs and no other is required: `fuse` and `simulate` read the IMUs' geometry
//! (and noise), `convert` and `export` also their log columns.
//!
//! A recording carries the rig of its `/imu` channels as the `rig.json` attachment (the IMU
//! part: SI, right-handed, no log columns), which `fuse` reads; a converted one also carries the
//! file it was converted with as `lab-rig.json`.
//!
//! ```json
//! {
//!   "vessel": "CSAD",
//!   "imus": [{
//!     "id": "imu1", "position_m": [-0.244, 0.184, 0.082], "orientation_deg": [180, 0, 0],
//!     "accelerometer": {"columns": ["Acc_x", "Acc_y", "Acc_z"], "unit": "g", "left_handed": true},
//!     "gyro": {"columns": ["Gyro_x", "Gyro_y", "Gyro_z"], "unit": "deg/s"}
//!   }],
//!   "qualisys": {"body": "CSAD", "frame_to_ned_deg": [180, 0, 0], "utc_offset_h": 1},
//!   "pose_columns": {"x": {"column": "x_m", "unit": "mm"}, "y": {"column": "y_m", "unit": "mm"},
//!                    "yaw": {"column": "psi_m", "unit": "deg"}}
//! }
//! ```

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::table::{DecimalSeparator, Delimiter, Epoch, TableOptions, TimeColumn, TimeUnit};
use crate::simulate::imu::{ImuNoise, ImuSpec, Rig, SensorErrors};
use crate::simulate::kinematics::rotation;
use crate::text::{one_line, FieldError};

/// Standard gravity, the g of accelerometer data sheets [m/s²] (CGPM 1901).
pub const STANDARD_GRAVITY: f64 = 9.806_65;

/// The most IMUs a rig file may list. A hull carries a handful (the lab's four); the bound keeps
/// a damaged or generated file of thousands from being read into memory, and every stage's
/// per-IMU state with it, before it is refused.
pub const MAX_IMUS: usize = 64;

/// The rig file's `imus`, refused at the first item past [`MAX_IMUS`] (serde would otherwise
/// grow the list to whatever the file holds before any check runs).
fn at_most_max_imus<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<RigImu>, D::Error> {
    struct Bounded;
    impl<'de> serde::de::Visitor<'de> for Bounded {
        type Value = Vec<RigImu>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "a list of at most {MAX_IMUS} IMUs")
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut imus = Vec::new();
            while let Some(imu) = seq.next_element()? {
                if imus.len() == MAX_IMUS {
                    return Err(serde::de::Error::custom(format!(
                        "more than {MAX_IMUS} IMUs: a rig lists the IMUs on one hull"
                    )));
                }
                imus.push(imu);
            }
            Ok(imus)
        }
    }
    d.deserialize_seq(Bounded)
}

/// A rig file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigFile {
    /// Name of the vessel (informative; the hydrodynamic data is the simulator's business).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vessel: Option<String>,
    /// The IMUs of the rig (default none; at most [`MAX_IMUS`]).
    #[serde(default, deserialize_with = "at_most_max_imus")]
    pub imus: Vec<RigImu>,
    /// The vessel's Qualisys body and its frames, for QTM 6DOF exports (default none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qualisys: Option<QualisysSetup>,
    /// Pose columns of a DP log (positions in the basin frame, z down; heading).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_columns: Option<PoseColumns>,
    /// How the lab's CSV logs are laid out (for `.csv` IMU logs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub csv: Option<CsvLayout>,
    /// Which TDMS group holds the channels, and the time channel if not waveform timing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tdms: Option<TdmsLayout>,
}

/// Layout of a generic delimited log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CsvLayout {
    /// `auto`, `tab`, `comma` or `semicolon`.
    #[serde(default = "auto")]
    pub delimiter: String,
    /// `point` or `comma`.
    #[serde(default = "point")]
    pub decimal: String,
    /// Lines starting with this (after leading blanks) are skipped (default none).
    #[serde(default)]
    pub comment: Option<String>,
    /// Lines before the header row.
    #[serde(default)]
    pub header_line: usize,
    /// Name of the column that holds each row's time, in `time_unit` since `epoch` (required).
    pub time_column: String,
    /// `s`, `ms`, `us` or `ns`.
    #[serde(default = "seconds")]
    pub time_unit: String,
    /// `unix` or `labview` (1904-01-01 UTC).
    #[serde(default = "unix")]
    pub epoch: String,
}

fn auto() -> String {
    "auto".into()
}
fn point() -> String {
    "point".into()
}
fn seconds() -> String {
    "s".into()
}
fn unix() -> String {
    "unix".into()
}

impl CsvLayout {
    /// The reader's options, or the field that is wrong.
    pub fn options(&self) -> Result<TableOptions, FieldError> {
        let delimiter = match self.delimiter.as_str() {
            "auto" => Delimiter::Auto,
            "tab" => Delimiter::Tab,
            "comma" => Delimiter::Comma,
            "semicolon" => Delimiter::Semicolon,
            d => {
                return Err(FieldError::new(
                    "csv.delimiter",
                    format!("{d:?} (auto, tab, comma or semicolon)"),
                ))
            }
        };
        let decimal = match self.decimal.as_str() {
            "point" => DecimalSeparator::Point,
            "comma" => DecimalSeparator::Comma,
            d => return Err(FieldError::new("csv.decimal", format!("{d:?} (point or comma)"))),
        };
        let unit = match self.time_unit.as_str() {
            "s" => TimeUnit::Seconds,
            "ms" => TimeUnit::Milliseconds,
            "us" => TimeUnit::Microseconds,
            "ns" => TimeUnit::Nanoseconds,
            u => {
                return Err(FieldError::new(
                    "csv.time_unit",
                    format!("{u:?} (s, ms, us or ns)"),
                ))
            }
        };
        let epoch = match self.epoch.as_str() {
            "unix" => Epoch::Unix,
            "labview" => Epoch::LabView1904,
            e => return Err(FieldError::new("csv.epoch", format!("{e:?} (unix or labview)"))),
        };
        Ok(TableOptions {
            delimiter,
            decimal,
            comment_prefix: self.comment.clone(),
            header_line: self.header_line,
            time: Some(TimeColumn {
                name: self.time_column.clone(),
                unit,
                epoch,
            }),
        })
    }
}

/// Where a TDMS log's channels are.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TdmsLayout {
    /// The group (columns are then the channel names); all groups as `group/channel` if absent.
    #[serde(default)]
    pub group: Option<String>,
    /// A timestamp (or seconds since the Unix epoch) channel; waveform timing if absent.
    #[serde(default)]
    pub time_channel: Option<String>,
}

/// One IMU of the rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigImu {
    /// The IMU's name, unique in the rig: its channel is `/imu/<id>`.
    pub id: String,
    /// Lever arm from CO in {b} \[m\].
    pub position_m: [f64; 3],
    /// zyx Euler angles of {s} relative to {b} \[deg\] (Table 10).
    pub orientation_deg: [f64; 3],
    /// Where a log holds the accelerometer's axes (`convert` and `export` need it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accelerometer: Option<AxisColumns>,
    /// Where a log holds the gyro's axes (`convert` and `export` need it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro: Option<AxisColumns>,
    /// Nominal sample rate \[Hz\]: a log at another rate gets a warning; the simulated sensor's
    /// rate (the case's IMU rate when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    /// Noise and bias of the sensor: `fuse` weighs by it, `simulate` adds it (default: none).
    #[serde(default, skip_serializing_if = "ImuNoise::is_silent")]
    pub noise: ImuNoise,
    /// How the mounted sensor differs from this nominal description (simulation only: the
    /// recording's `rig.json` gives the nominal rig, as a lab's rig file would).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub errors: Option<SensorErrors>,
    /// The name that recordings written before the one rig format gave to their channels'
    /// handedness. Read, never written: `/imu` channels are right-handed (`convert` applies
    /// `accelerometer.left_handed`), so only `false` is accepted.
    #[serde(default, skip_serializing)]
    pub left_handed_accelerometer: Option<bool>,
}

impl RigImu {
    /// An IMU described by its geometry alone (no log columns, no noise).
    pub fn at(id: &str, position_m: [f64; 3], orientation_deg: [f64; 3]) -> Self {
        Self {
            id: id.into(),
            position_m,
            orientation_deg,
            accelerometer: None,
            gyro: None,
            rate_hz: None,
            noise: ImuNoise::default(),
            errors: None,
            left_handed_accelerometer: None,
        }
    }

    /// The accelerometer's and the gyro's log columns, or the field that is missing.
    pub fn log_columns(&self, k: usize) -> Result<(&AxisColumns, &AxisColumns), FieldError> {
        let missing = |what: &str| {
            FieldError::new(
                format!("imus[{k}] ({}).{what}", self.id),
                "not given; a log's IMU needs its columns and unit",
            )
        };
        Ok((
            self.accelerometer
                .as_ref()
                .ok_or_else(|| missing("accelerometer"))?,
            self.gyro.as_ref().ok_or_else(|| missing("gyro"))?,
        ))
    }
}

/// Where one sensor's three axes are in the log, and how to read them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisColumns {
    /// Column names of the x, y and z axes.
    pub columns: [String; 3],
    /// `g`, `mg` or `m/s2` for accelerometers; `deg/s` or `rad/s` for gyros.
    pub unit: String,
    /// Sign of each axis as logged (−1 where the sensor's axis points the other way).
    #[serde(default = "unit_signs")]
    pub signs: [f64; 3],
    /// The sensor's axes are left-handed: all three are negated into a right-handed frame
    /// (ADIS16364 accelerometers, reference thesis sections 4.1.1 and 8.5).
    #[serde(default)]
    pub left_handed: bool,
}

fn unit_signs() -> [f64; 3] {
    [1.0; 3]
}

/// The Qualisys body of the vessel and the frames around it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QualisysSetup {
    /// The body's name in the QTM export.
    pub body: String,
    /// zyx Euler angles \[deg\] of the rotation from QTM's global frame to the basin frame {f} with
    /// z down (NED-like): [180, 0, 0] for a z-up QTM frame with x along the basin.
    #[serde(default)]
    pub frame_to_ned_deg: [f64; 3],
    /// Where CO is in the body's local frame \[m\], and how {b} is rotated from it (zyx, deg).
    #[serde(default)]
    pub co_in_body_m: [f64; 3],
    /// zyx Euler angles \[deg\] of {b} relative to the body's local frame (default [0, 0, 0];
    /// [180, 0, 0] when the body was defined z up).
    #[serde(default)]
    pub body_to_b_deg: [f64; 3],
    /// UTC offset of the QTM PC's clock \[h\] (1 for CET), for its `TIME_STAMP`.
    #[serde(default)]
    pub utc_offset_h: f64,
}

/// Pose columns of a DP log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseColumns {
    /// x of CO in the basin frame (z down).
    pub x: ScaledColumn,
    /// y of CO in the basin frame.
    pub y: ScaledColumn,
    /// z of CO in the basin frame, down; 0 if absent.
    #[serde(default)]
    pub z: Option<ScaledColumn>,
    /// Roll φ of {b} in the basin frame (zyx Euler angles); 0 if absent.
    #[serde(default)]
    pub roll: Option<ScaledColumn>,
    /// Pitch θ of {b} in the basin frame; 0 if absent.
    #[serde(default)]
    pub pitch: Option<ScaledColumn>,
    /// Yaw ψ, the heading, of {b} in the basin frame.
    pub yaw: ScaledColumn,
}

/// A column and its unit (`m`, `mm`, `deg`, `rad`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaledColumn {
    /// The column's name in the log.
    pub column: String,
    /// Unit of its values, read into \[m\] or \[rad\]: `m`, `mm` or `cm` for positions; `deg` or `rad`
    /// for angles.
    pub unit: String,
}

/// Scale from an accelerometer unit to m/s².
pub fn accel_scale(unit: &str) -> Option<f64> {
    match unit {
        "g" => Some(STANDARD_GRAVITY),
        "mg" => Some(STANDARD_GRAVITY * 1e-3),
        "m/s2" | "m/s^2" | "m/s²" => Some(1.0),
        _ => None,
    }
}

/// Scale from a gyro unit to rad/s.
pub fn gyro_scale(unit: &str) -> Option<f64> {
    match unit {
        "deg/s" => Some(std::f64::consts::PI / 180.0),
        "rad/s" => Some(1.0),
        _ => None,
    }
}

/// Scale from a pose column's unit to m or rad.
pub fn pose_scale(unit: &str) -> Option<f64> {
    match unit {
        "m" | "rad" => Some(1.0),
        "mm" => Some(1e-3),
        "cm" => Some(1e-2),
        "deg" => Some(std::f64::consts::PI / 180.0),
        _ => None,
    }
}

impl AxisColumns {
    /// Per-axis factor from logged values to SI in a right-handed sensor frame.
    pub fn factors(&self, scale: f64) -> [f64; 3] {
        let hand = if self.left_handed { -1.0 } else { 1.0 };
        self.signs.map(|s| s * scale * hand)
    }
}

impl QualisysSetup {
    /// R from QTM's global frame to the z-down basin frame.
    pub fn frame_to_ned(&self) -> Matrix3<f64> {
        let [a, b, c] = self.frame_to_ned_deg.map(f64::to_radians);
        rotation(a, b, c)
    }

    /// R from {b} to the body's local frame.
    pub fn b_to_body(&self) -> Matrix3<f64> {
        let [a, b, c] = self.body_to_b_deg.map(f64::to_radians);
        rotation(a, b, c)
    }

    /// CO in the body's local frame \[m\].
    pub fn co_in_body(&self) -> Vector3<f64> {
        Vector3::from(self.co_in_body_m)
    }
}

impl RigFile {
    /// Reads a rig file's JSON (not yet checked: see [`RigFile::validate`]). The error is
    /// serde_json's on one line: a key or name it quotes from the file has its control characters
    /// escaped. It does not name the file.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| one_line(&e.to_string()))
    }

    /// Checks what the rig gives (the IMUs' geometry, noise and errors, any units, signs,
    /// layouts and frames); a command that needs more checks that too. The message names the
    /// field.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !self.imus.is_empty() {
            self.imu_rig()?.validate()?;
        }
        for (k, imu) in self.imus.iter().enumerate() {
            let at = |what: &str| format!("imus[{k}] ({}).{what}", imu.id);
            if let Some(a) = imu
                .accelerometer
                .as_ref()
                .filter(|a| accel_scale(&a.unit).is_none())
            {
                return Err(FieldError::new(
                    at("accelerometer.unit"),
                    format!("unknown unit {:?} (g, mg or m/s2)", a.unit),
                ));
            }
            if let Some(g) = imu.gyro.as_ref().filter(|g| gyro_scale(&g.unit).is_none()) {
                return Err(FieldError::new(
                    at("gyro.unit"),
                    format!("unknown unit {:?} (deg/s or rad/s)", g.unit),
                ));
            }
            for (name, axes) in [("accelerometer", &imu.accelerometer), ("gyro", &imu.gyro)] {
                if axes
                    .as_ref()
                    .is_some_and(|a| a.signs.iter().any(|s| *s != 1.0 && *s != -1.0))
                {
                    return Err(FieldError::new(
                        at(&format!("{name}.signs")),
                        "each sign must be 1 or -1",
                    ));
                }
            }
        }
        if let Some(p) = &self.pose_columns {
            let all = [
                ("x", Some(&p.x)),
                ("y", Some(&p.y)),
                ("z", p.z.as_ref()),
                ("roll", p.roll.as_ref()),
                ("pitch", p.pitch.as_ref()),
                ("yaw", Some(&p.yaw)),
            ];
            for (axis, c) in all {
                if let Some(c) = c.filter(|c| pose_scale(&c.unit).is_none()) {
                    return Err(FieldError::new(
                        format!("pose_columns.{axis}.unit"),
                        format!("unknown unit {:?} (m, mm, cm, deg or rad)", c.unit),
                    ));
                }
            }
        }
        if let Some(c) = &self.csv {
            c.options()?;
        }
        if let Some(q) = &self.qualisys {
            let all = q
                .frame_to_ned_deg
                .iter()
                .chain(&q.co_in_body_m)
                .chain(&q.body_to_b_deg);
            if all.clone().any(|v| !v.is_finite()) || !q.utc_offset_h.is_finite() {
                return Err(FieldError::new(
                    "qualisys",
                    "angles, offsets and utc_offset_h must be finite",
                ));
            }
        }
        Ok(())
    }

    /// Checks the rig for reading lab logs (`convert`, `export`): [`RigFile::validate`], at
    /// least one thing to convert, and every IMU's log columns.
    pub fn validate_for_logs(&self) -> Result<(), FieldError> {
        if self.imus.is_empty() && self.qualisys.is_none() && self.pose_columns.is_none() {
            return Err(FieldError::new(
                "imus",
                "none, and no qualisys body or pose_columns: nothing to convert",
            ));
        }
        self.validate()?;
        for (k, imu) in self.imus.iter().enumerate() {
            imu.log_columns(k)?;
        }
        Ok(())
    }

    /// The IMUs of the rig as the simulator and fusion use them: geometry, rate, noise and
    /// simulated errors; `/imu` channels are SI and right-handed (the log columns' units,
    /// signs and handedness are what `convert` undoes). Refused: a file of an older version
    /// that marks its channels left-handed.
    pub fn imu_rig(&self) -> Result<Rig, FieldError> {
        let mut imus = Vec::with_capacity(self.imus.len());
        for (k, i) in self.imus.iter().enumerate() {
            if i.left_handed_accelerometer == Some(true) {
                return Err(FieldError::new(
                    format!("imus[{k}] ({}).left_handed_accelerometer", i.id),
                    "/imu channels are right-handed; a left-handed sensor is described by its log's \
                     accelerometer.left_handed",
                ));
            }
            imus.push(ImuSpec {
                id: i.id.clone(),
                position_m: i.position_m,
                orientation_deg: i.orientation_deg,
                rate_hz: i.rate_hz,
                noise: i.noise,
                errors: i.errors,
            });
        }
        Ok(Rig { imus })
    }
}

/// The IMU rig in the rig file's form: its geometry, rate, noise and errors, no log columns.
impl From<Rig> for RigFile {
    fn from(rig: Rig) -> Self {
        Self {
            imus: rig
                .imus
                .into_iter()
                .map(|s| RigImu {
                    rate_hz: s.rate_hz,
                    noise: s.noise,
                    errors: s.errors,
                    ..RigImu::at(&s.id, s.position_m, s.orientation_deg)
                })
                .collect(),
            ..Self::default()
        }
    }
}

impl TryFrom<RigFile> for Rig {
    type Error = FieldError;

    fn try_from(file: RigFile) -> Result<Self, FieldError> {
        file.imu_rig()
    }
}

/// The lab's CSAD rig: Table 10 of the reference thesis with the cRIO's column names (one
/// ADIS16364 per IMU, accelerometers in g and left-handed, gyros in deg/s; lab README). Column
/// names for IMUs 2–4 carry the IMU number (`Acc_x2` …); a lab renames them in its own file.
pub fn csad_rig() -> RigFile {
    let table10 = Rig::thesis_table_10();
    RigFile {
        vessel: Some("CSAD".into()),
        imus: table10
            .imus
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let suffix = if k == 0 {
                    String::new()
                } else {
                    (k + 1).to_string()
                };
                let cols = |p: &str| ["x", "y", "z"].map(|a| format!("{p}_{a}{suffix}"));
                RigImu {
                    accelerometer: Some(AxisColumns {
                        columns: cols("Acc"),
                        unit: "g".into(),
                        signs: [1.0; 3],
                        left_handed: true,
                    }),
                    gyro: Some(AxisColumns {
                        columns: cols("Gyro"),
                        unit: "deg/s".into(),
                        signs: [1.0; 3],
                        left_handed: false,
                    }),
                    ..RigImu::at(&s.id, s.position_m, s.orientation_deg)
                }
            })
            .collect(),
        ..RigFile::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_scale_to_si() {
        assert_eq!(accel_scale("g"), Some(9.80665));
        assert!((accel_scale("mg").unwrap() - 0.00980665).abs() < 1e-15);
        assert_eq!(accel_scale("m/s2"), Some(1.0));
        assert!((gyro_scale("deg/s").unwrap() * 180.0 - std::f64::consts::PI).abs() < 1e-15);
        assert_eq!(accel_scale("G"), None);
        assert_eq!(pose_scale("mm"), Some(1e-3));
    }

    #[test]
    fn a_left_handed_axis_set_is_negated() {
        let a = AxisColumns {
            columns: ["a".into(), "b".into(), "c".into()],
            unit: "g".into(),
            signs: [1.0, -1.0, 1.0],
            left_handed: true,
        };
        assert_eq!(a.factors(2.0), [-2.0, 2.0, -2.0]);
    }

    #[test]
    fn bad_rigs_name_the_field() {
        let mut rig = csad_rig();
        assert!(rig.validate().is_ok());
        rig.imus[1].accelerometer.as_mut().unwrap().unit = "furlong".into();
        let e = rig.validate().unwrap_err();
        assert_eq!(e.field, "imus[1] (imu2).accelerometer.unit");
        assert!(e.problem.contains("furlong"), "{e}");
        let mut rig = csad_rig();
        rig.imus[0].gyro.as_mut().unwrap().signs = [1.0, 0.5, 1.0];
        assert_eq!(rig.validate().unwrap_err().field, "imus[0] (imu1).gyro.signs");
        let mut rig = csad_rig();
        rig.imus[2].id = "imu1".into();
        let e = rig.validate().unwrap_err();
        assert!(
            e.field == "rig.imus[2].id" && e.problem.contains("used twice"),
            "{e}"
        );
        let text = r#"{"imus": [], "colour": "red"}"#;
        assert!(serde_json::from_str::<RigFile>(text)
            .unwrap_err()
            .to_string()
            .contains("colour"));
    }

    #[test]
    fn a_rig_lists_at_most_max_imus() {
        let mut rig = csad_rig();
        let imu = rig.imus[0].clone();
        rig.imus = (0..MAX_IMUS)
            .map(|k| RigImu {
                id: format!("imu{k}"),
                ..imu.clone()
            })
            .collect();
        let text = serde_json::to_string(&rig).unwrap();
        assert_eq!(RigFile::from_json(&text).unwrap().imus.len(), MAX_IMUS);
        rig.imus.push(RigImu {
            id: "one-too-many".into(),
            ..imu
        });
        let e = RigFile::from_json(&serde_json::to_string(&rig).unwrap()).unwrap_err();
        assert!(e.contains(&format!("more than {MAX_IMUS} IMUs")), "{e}");
    }

    #[test]
    fn the_imu_rig_is_right_handed_si() {
        let rig = csad_rig().imu_rig().unwrap();
        assert_eq!(rig, Rig::thesis_table_10());
    }

    #[test]
    fn a_rig_of_geometry_alone_is_a_rig_but_not_for_logs() {
        let text = r#"{"imus": [{"id": "a", "position_m": [1, 0, 0], "orientation_deg": [0, 0, 0]}]}"#;
        let rig = RigFile::from_json(text).unwrap();
        assert!(rig.validate().is_ok());
        let e = rig.validate_for_logs().unwrap_err();
        assert_eq!(
            e.to_string(),
            "imus[0] (a).accelerometer: not given; a log's IMU needs its columns and unit"
        );
    }

    #[test]
    fn the_imu_rig_goes_through_the_file_form_unchanged() {
        let mut rig = Rig::thesis_table_10().with_noise(ImuNoise::thesis());
        rig.imus[1].rate_hz = Some(50.0);
        rig.imus[2].errors = Some(SensorErrors {
            lever_m: [0.01, 0.0, -0.002],
            dropout: 0.01,
            ..SensorErrors::default()
        });
        let text = serde_json::to_string(&rig).unwrap();
        assert!(
            !text.contains("accelerometer") && !text.contains("vessel"),
            "{text}"
        );
        let back: Rig = serde_json::from_str(&text).unwrap();
        assert_eq!(back, rig);
        let as_file = RigFile::from_json(&text).unwrap();
        assert_eq!(as_file.imu_rig().unwrap(), rig);
        // The whole lab rig reads as an IMU rig too: its log fields are not needed there.
        let lab = serde_json::to_string(&csad_rig()).unwrap();
        assert_eq!(serde_json::from_str::<Rig>(&lab).unwrap(), Rig::thesis_table_10());
    }

    #[test]
    fn rigs_of_older_recordings_read_and_left_handed_channels_are_refused() {
        let old = r#"{"imus": [{"id": "imu1", "position_m": [-0.244, 0.184, 0.082],
            "orientation_deg": [180, 0, 0], "left_handed_accelerometer": false, "rate_hz": null,
            "noise": {"gyro_std_rad_s": [0, 0, 0]}}]}"#;
        let rig: Rig = serde_json::from_str(old).unwrap();
        assert_eq!(rig.imus[0], Rig::thesis_table_10().imus[0]);
        let left = old.replace(
            "\"left_handed_accelerometer\": false",
            "\"left_handed_accelerometer\": true",
        );
        let e = serde_json::from_str::<Rig>(&left).unwrap_err().to_string();
        assert!(e.contains("imus[0] (imu1).left_handed_accelerometer"), "{e}");
    }
}
