//! The lab rig file (JSON): the vessel, the IMUs (where they sit, how they are mounted, which log
//! columns hold their axes and in which units), the Qualisys body and how its frame relates to
//! NED, and pose columns a DP log may carry. It travels into every converted recording as the
//! `lab-rig.json` attachment; the IMU part, converted to the simulator's [`Rig`] (SI, right
//! handed), as `rig.json`, which `fuse` reads.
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
use crate::simulate::imu::{ImuNoise, ImuSpec, Rig};
use crate::simulate::kinematics::rotation;
use crate::text::one_line;

/// Standard gravity, the g of accelerometer data sheets [m/s²] (CGPM 1901).
pub const STANDARD_GRAVITY: f64 = 9.806_65;

/// A rig file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabRig {
    /// Name of the vessel (informative; the hydrodynamic data is the simulator's business).
    #[serde(default)]
    pub vessel: Option<String>,
    #[serde(default)]
    pub imus: Vec<LabImu>,
    #[serde(default)]
    pub qualisys: Option<QualisysSetup>,
    /// Pose columns of a DP log (positions in the basin frame, z down; heading).
    #[serde(default)]
    pub pose_columns: Option<PoseColumns>,
    /// How the lab's CSV logs are laid out (for `.csv` IMU logs).
    #[serde(default)]
    pub csv: Option<CsvLayout>,
    /// Which TDMS group holds the channels, and the time channel if not waveform timing.
    #[serde(default)]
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
    #[serde(default)]
    pub comment: Option<String>,
    /// Lines before the header row.
    #[serde(default)]
    pub header_line: usize,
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
    pub fn options(&self) -> Result<TableOptions, String> {
        let delimiter = match self.delimiter.as_str() {
            "auto" => Delimiter::Auto,
            "tab" => Delimiter::Tab,
            "comma" => Delimiter::Comma,
            "semicolon" => Delimiter::Semicolon,
            d => return Err(format!("csv.delimiter: {d:?} (auto, tab, comma or semicolon)")),
        };
        let decimal = match self.decimal.as_str() {
            "point" => DecimalSeparator::Point,
            "comma" => DecimalSeparator::Comma,
            d => return Err(format!("csv.decimal: {d:?} (point or comma)")),
        };
        let unit = match self.time_unit.as_str() {
            "s" => TimeUnit::Seconds,
            "ms" => TimeUnit::Milliseconds,
            "us" => TimeUnit::Microseconds,
            "ns" => TimeUnit::Nanoseconds,
            u => return Err(format!("csv.time_unit: {u:?} (s, ms, us or ns)")),
        };
        let epoch = match self.epoch.as_str() {
            "unix" => Epoch::Unix,
            "labview" => Epoch::LabView1904,
            e => return Err(format!("csv.epoch: {e:?} (unix or labview)")),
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
pub struct LabImu {
    pub id: String,
    /// Lever arm from CO in {b} [m].
    pub position_m: [f64; 3],
    /// zyx Euler angles of {s} relative to {b} [deg] (Table 10).
    pub orientation_deg: [f64; 3],
    pub accelerometer: AxisColumns,
    pub gyro: AxisColumns,
    /// Nominal sample rate [Hz]; checked against the log when given.
    #[serde(default)]
    pub rate_hz: Option<f64>,
    #[serde(default)]
    pub noise: ImuNoise,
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
    /// zyx Euler angles [deg] of the rotation from QTM's global frame to the basin frame {f} with
    /// z down (NED-like): [180, 0, 0] for a z-up QTM frame with x along the basin.
    #[serde(default)]
    pub frame_to_ned_deg: [f64; 3],
    /// Where CO is in the body's local frame [m], and how {b} is rotated from it (zyx, deg).
    #[serde(default)]
    pub co_in_body_m: [f64; 3],
    #[serde(default)]
    pub body_to_b_deg: [f64; 3],
    /// UTC offset of the QTM PC's clock [h] (1 for CET), for its `TIME_STAMP`.
    #[serde(default)]
    pub utc_offset_h: f64,
}

/// Pose columns of a DP log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseColumns {
    pub x: ScaledColumn,
    pub y: ScaledColumn,
    #[serde(default)]
    pub z: Option<ScaledColumn>,
    #[serde(default)]
    pub roll: Option<ScaledColumn>,
    #[serde(default)]
    pub pitch: Option<ScaledColumn>,
    pub yaw: ScaledColumn,
}

/// A column and its unit (`m`, `mm`, `deg`, `rad`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaledColumn {
    pub column: String,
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

    pub fn co_in_body(&self) -> Vector3<f64> {
        Vector3::from(self.co_in_body_m)
    }
}

impl LabRig {
    /// Reads a rig file's JSON (not yet checked: see [`LabRig::validate`]). The error is
    /// serde_json's on one line: a key or name it quotes from the file has its control characters
    /// escaped. It does not name the file.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| one_line(&e.to_string()))
    }

    /// Checks the rig; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if self.imus.is_empty() && self.qualisys.is_none() && self.pose_columns.is_none() {
            return Err(
                "the rig names no IMUs, no qualisys body and no pose_columns: nothing to convert".into(),
            );
        }
        if !self.imus.is_empty() {
            self.fuse_rig().validate()?;
        }
        for (k, imu) in self.imus.iter().enumerate() {
            let at = |what: &str| format!("imus[{k}] ({}).{what}", imu.id);
            if accel_scale(&imu.accelerometer.unit).is_none() {
                return Err(format!(
                    "{}: unknown unit {:?} (g, mg or m/s2)",
                    at("accelerometer.unit"),
                    imu.accelerometer.unit
                ));
            }
            if gyro_scale(&imu.gyro.unit).is_none() {
                return Err(format!(
                    "{}: unknown unit {:?} (deg/s or rad/s)",
                    at("gyro.unit"),
                    imu.gyro.unit
                ));
            }
            for (name, axes) in [("accelerometer", &imu.accelerometer), ("gyro", &imu.gyro)] {
                if axes.signs.iter().any(|s| *s != 1.0 && *s != -1.0) {
                    return Err(format!(
                        "{}: each sign must be 1 or -1",
                        at(&format!("{name}.signs"))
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
                    return Err(format!(
                        "pose_columns.{axis}.unit: unknown unit {:?} (m, mm, cm, deg or rad)",
                        c.unit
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
                return Err("qualisys: angles, offsets and utc_offset_h must be finite".into());
            }
        }
        Ok(())
    }

    /// The IMUs as `fuse` needs them: SI, right-handed (the conversion has done the units,
    /// signs and handedness).
    pub fn fuse_rig(&self) -> Rig {
        Rig {
            imus: self
                .imus
                .iter()
                .map(|i| ImuSpec {
                    id: i.id.clone(),
                    position_m: i.position_m,
                    orientation_deg: i.orientation_deg,
                    left_handed_accelerometer: false,
                    rate_hz: i.rate_hz,
                    noise: i.noise,
                    errors: None,
                })
                .collect(),
        }
    }
}

/// The lab's CSAD rig: Table 10 of the reference thesis with the cRIO's column names (one
/// ADIS16364 per IMU, accelerometers in g and left-handed, gyros in deg/s; lab README). Column
/// names for IMUs 2–4 carry the IMU number (`Acc_x2` …); a lab renames them in its own file.
pub fn csad_lab_rig() -> LabRig {
    let table10 = Rig::thesis_table_10();
    LabRig {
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
                LabImu {
                    id: s.id.clone(),
                    position_m: s.position_m,
                    orientation_deg: s.orientation_deg,
                    accelerometer: AxisColumns {
                        columns: cols("Acc"),
                        unit: "g".into(),
                        signs: [1.0; 3],
                        left_handed: true,
                    },
                    gyro: AxisColumns {
                        columns: cols("Gyro"),
                        unit: "deg/s".into(),
                        signs: [1.0; 3],
                        left_handed: false,
                    },
                    rate_hz: None,
                    noise: ImuNoise::default(),
                }
            })
            .collect(),
        qualisys: None,
        pose_columns: None,
        csv: None,
        tdms: None,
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
        let mut rig = csad_lab_rig();
        assert!(rig.validate().is_ok());
        rig.imus[1].accelerometer.unit = "furlong".into();
        let e = rig.validate().unwrap_err();
        assert!(
            e.contains("imus[1] (imu2).accelerometer.unit") && e.contains("furlong"),
            "{e}"
        );
        let mut rig = csad_lab_rig();
        rig.imus[0].gyro.signs = [1.0, 0.5, 1.0];
        assert!(rig.validate().unwrap_err().contains("gyro.signs"));
        let mut rig = csad_lab_rig();
        rig.imus[2].id = "imu1".into();
        assert!(rig.validate().unwrap_err().contains("used twice"));
        let text = r#"{"imus": [], "colour": "red"}"#;
        assert!(serde_json::from_str::<LabRig>(text)
            .unwrap_err()
            .to_string()
            .contains("colour"));
    }

    #[test]
    fn the_fuse_rig_is_right_handed_si() {
        let rig = csad_lab_rig().fuse_rig();
        assert_eq!(rig, Rig::thesis_table_10());
    }
}
