//! Qualisys Track Manager (QTM) 6DOF TSV export (`*_6D.tsv`), as described in the QTM manual's
//! section on the 6DOF TSV export and as the lab's files (2020) show it.
//!
//! The file is tab-separated text, CRLF or LF:
//!
//! ```text
//! NO_OF_FRAMES    22245
//! NO_OF_CAMERAS   4
//! NO_OF_BODIES    1
//! FREQUENCY       100
//! ...
//! TIME_STAMP      2020-01-22, 17:47:17    22107.99179716
//! DATA_INCLUDED   6D
//! BODY_NAMES      PSVH
//! Frame  Time  PSVH X  Y  Z  Roll  Pitch  Yaw  Residual  Rot[0] ... Rot[8]
//! 1      0.00000  -194.91974  2.24150 ...
//! ```
//!
//! A header of `KEY<TAB>value…` lines, then the column row (the body's name only on its first
//! column, 16 columns per body; QTM ends every row with a tab), then one row per frame. Positions
//! are in mm, angles in degrees, `Rot[0..8]` the rotation matrix stored column by column with
//! P_global = R·P_local + P_origin.
//!
//! Angle convention: the three angle columns follow a QTM project setting that the file does not
//! record (their names, Roll/Pitch/Yaw by default, are taken as written). The lab's files satisfy
//! R = Rx(roll)·Ry(pitch)·Rz(yaw) within their printing, i.e. QTM's default "Qualisys standard"
//! (QTM manual, "Rotation angles in QTM": roll about x, then pitch about the rotated y, then yaw
//! about the twice-rotated z, right-handed; the same product as yaw, pitch, roll about fixed
//! axes), and not Rz(yaw)·Ry(pitch)·Rx(roll), which misses `Rot` by six times the printing
//! error. The lab's handbook asks for a custom zyx definition; these files read as the product
//! above. See [`rotation_from_angles_deg`] and the tests.
//! Orientation should be taken from `Rot`, which does not depend on the setting.
//!
//! Untracked frames are kept, never dropped: a body whose fields in a row are empty, NaN or
//! infinite, or whose position and rotation are all zero, gets [`BodySample::tracked`] false and
//! all its values NaN, and the count goes into [`Qtm6d::warnings`]. A row cut short follows the
//! policy of [`super::table`]: an error in the middle of the file, dropped with a warning as the
//! last row.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::Matrix3;

use super::error::Result;
use super::table::{
    field_error, format_error, header_names, lines, parse_number, read_text, DecimalSeparator, Line, Row,
    RowRules,
};

/// Columns per body: X Y Z, three angles, Residual, `Rot[0..8]`.
const COLUMNS_PER_BODY: usize = 16;

/// One body in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodySample {
    /// Origin of the body in the global frame, mm.
    pub position_mm: [f64; 3],
    /// The file's three angle columns, degrees (Roll, Pitch, Yaw by default).
    pub euler_deg: [f64; 3],
    /// QTM's residual of the body fit, mm.
    pub residual_mm: f64,
    /// Rotation matrix as stored, column by column (`Rot[0..8]`).
    pub rotation: [f64; 9],
    /// False where QTM did not track the body in this frame; all values are then NaN.
    pub tracked: bool,
}

impl BodySample {
    /// The sample of an untracked frame.
    const UNTRACKED: BodySample = BodySample {
        position_mm: [f64::NAN; 3],
        euler_deg: [f64::NAN; 3],
        residual_mm: f64::NAN,
        rotation: [f64::NAN; 9],
        tracked: false,
    };

    /// The body's rotation R from its local frame to the global one (P_global = R·P_local +
    /// P_origin), from `Rot` stored column by column.
    pub fn rotation_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_column_slice(&self.rotation)
    }
}

/// R = Rx(a0)·Ry(a1)·Rz(a2) for angles in degrees: the convention that the lab's QTM files' Roll,
/// Pitch and Yaw columns follow.
pub fn rotation_from_angles_deg(angles_deg: [f64; 3]) -> Matrix3<f64> {
    let [a, b, c] = angles_deg.map(f64::to_radians);
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let (sc, cc) = c.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, ca, -sa, 0.0, sa, ca);
    let ry = Matrix3::new(cb, 0.0, sb, 0.0, 1.0, 0.0, -sb, 0.0, cb);
    let rz = Matrix3::new(cc, -sc, 0.0, sc, cc, 0.0, 0.0, 0.0, 1.0);
    rx * ry * rz
}

/// A date and time of day without a time zone, as the lab PC's clock showed it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct LocalDateTime {
    /// Year, four digits.
    pub year: i32,
    /// Month, 1–12.
    pub month: u8,
    /// Day of the month, from 1.
    pub day: u8,
    /// Hour, 0–23.
    pub hour: u8,
    /// Minute, 0–59.
    pub minute: u8,
    /// Second, 0–59 (no leap second).
    pub second: u8,
    /// Fraction of the second \[ns\], from up to nine decimals.
    pub nanosecond: u32,
}

impl LocalDateTime {
    /// Parses `YYYY-MM-DD, hh:mm:ss[.fff]` (QTM's form) or the same with a space or `T` between
    /// date and time.
    pub fn parse(text: &str) -> Option<Self> {
        let text = text.trim();
        let (date, time) = text.split_once(", ").or_else(|| text.split_once([' ', 'T']))?;
        let mut d = date.trim().splitn(3, '-');
        let year: i32 = digits(d.next()?, 4)?.try_into().ok()?;
        let month = u8::try_from(digits(d.next()?, 2)?).ok()?;
        let day = u8::try_from(digits(d.next()?, 2)?).ok()?;
        let (hms, fraction) = match time.trim().split_once('.') {
            Some((hms, f)) => (hms, Some(f)),
            None => (time.trim(), None),
        };
        let mut t = hms.splitn(3, ':');
        let hour = u8::try_from(digits(t.next()?, 2)?).ok()?;
        let minute = u8::try_from(digits(t.next()?, 2)?).ok()?;
        let second = u8::try_from(digits(t.next()?, 2)?).ok()?;
        let nanosecond = match fraction {
            Some(f) if (1..=9).contains(&f.len()) => {
                u32::try_from(digits(f, f.len())? * 10u64.pow(9 - f.len() as u32)).ok()?
            }
            Some(_) => return None,
            None => 0,
        };
        let valid = (1..=12).contains(&month)
            && day >= 1
            && day <= days_in_month(year, month)
            && hour < 24
            && minute < 60
            && second < 60;
        valid.then_some(LocalDateTime {
            year,
            month,
            day,
            hour,
            minute,
            second,
            nanosecond,
        })
    }

    /// Nanoseconds since the Unix epoch of this local time, for a clock `utc_offset_s` seconds
    /// ahead of UTC (3600 for CET, 7200 for CEST). `None` beyond the range of i64.
    pub fn unix_ns(&self, utc_offset_s: i32) -> Option<i64> {
        let days = days_since_unix_epoch(self.year, self.month, self.day);
        let seconds = days * 86_400
            + i64::from(self.hour) * 3600
            + i64::from(self.minute) * 60
            + i64::from(self.second)
            - i64::from(utc_offset_s);
        seconds
            .checked_mul(1_000_000_000)?
            .checked_add(i64::from(self.nanosecond))
    }
}

/// The value of `text` if it is exactly `len` ASCII digits.
fn digits(text: &str, len: usize) -> Option<u64> {
    if text.len() != len || !text.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    text.parse().ok()
}

/// Whether `year` is a Gregorian leap year.
fn is_leap(year: i32) -> bool {
    (year % 4 == 0 && year % 100 != 0) || year % 400 == 0
}

/// Days in `month` (1–12) of `year`.
fn days_in_month(year: i32, month: u8) -> u8 {
    match month {
        2 if is_leap(year) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// Days from 1970-01-01 to the given date (negative before), counting whole years then months.
fn days_since_unix_epoch(year: i32, month: u8, day: u8) -> i64 {
    let year_days = |y: i32| if is_leap(y) { 366 } else { 365 };
    let mut days: i64 = if year >= 1970 {
        (1970..year).map(year_days).sum()
    } else {
        -(year..1970).map(year_days).sum::<i64>()
    };
    days += (1..month).map(|m| i64::from(days_in_month(year, m))).sum::<i64>();
    days + i64::from(day) - 1
}

/// QTM's `TIME_STAMP` line: when the capture started.
#[derive(Debug, Clone, PartialEq)]
pub struct QtmTimeStamp {
    /// The date-time field as written.
    pub text: String,
    /// The same, parsed. It is the lab PC's local time; [`LocalDateTime::unix_ns`] needs the UTC
    /// offset the PC had.
    pub local: LocalDateTime,
    /// The second field: QTM's clock at the start, seconds (since the PC started).
    pub clock_s: Option<f64>,
}

/// A QTM 6DOF TSV export.
#[derive(Debug, Clone, PartialEq)]
pub struct Qtm6d {
    /// Every header line's values by key (the first line where a key repeats).
    pub header: BTreeMap<String, Vec<String>>,
    /// All header lines in file order, repeated keys (such as `EVENT`) included.
    pub header_lines: Vec<(String, Vec<String>)>,
    /// `FREQUENCY`, frames per second.
    pub frequency_hz: f64,
    /// `NO_OF_FRAMES`: frames of the capture (an excerpt has fewer rows).
    pub declared_frames: Option<u64>,
    /// `NO_OF_CAMERAS`.
    pub cameras: Option<u32>,
    /// `TIME_STAMP`, where it parses.
    pub time_stamp: Option<QtmTimeStamp>,
    /// `BODY_NAMES`, in column order.
    pub bodies: Vec<String>,
    /// Names of the three angle columns (the project's Euler angle names).
    pub angle_names: [String; 3],
    /// Frame number of each row.
    pub frames: Vec<u64>,
    /// Time of each row since the start of the capture, s.
    pub time_s: Vec<f64>,
    /// Per body, per row.
    pub samples: Vec<Vec<BodySample>>,
    /// Untracked frames, ignored columns, a dropped last row and the like.
    pub warnings: Vec<String>,
}

impl Qtm6d {
    /// Number of frames (rows) read.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether no frame was read.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Index of the body named `name`.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b == name)
    }

    /// Number of frames in which body `body` (index) was not tracked.
    pub fn untracked_frames(&self, body: usize) -> usize {
        self.samples
            .get(body)
            .map_or(0, |s| s.iter().filter(|s| !s.tracked).count())
    }
}

/// The header read up to the column row.
struct Header<'a> {
    map: BTreeMap<String, (usize, Vec<String>)>,
    lines: Vec<(String, Vec<String>)>,
    /// Index in the file's lines of the column row.
    column_row: usize,
    all: Vec<Line<'a>>,
}

/// Whether `key` looks like a QTM header key (`NO_OF_FRAMES`, `TIME_STAMP`).
fn is_header_key(key: &str) -> bool {
    key.bytes().next().is_some_and(|b| b.is_ascii_uppercase())
        && key
            .bytes()
            .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || b == b'_')
}

/// The values of a header line: the fields after the key, a trailing empty one dropped.
fn header_values(fields: &[&str]) -> Vec<String> {
    let mut values: Vec<String> = fields.iter().map(|f| f.trim().to_string()).collect();
    if values.len() > 1 && values.last().is_some_and(String::is_empty) {
        values.pop();
    }
    values
}

/// Reads the `KEY<TAB>value` lines up to the column row (the line starting `Frame`).
fn read_header<'a>(text: &'a str, path: &Path) -> Result<Header<'a>> {
    let all = lines(text);
    let not_qtm = |found: &str| {
        format_error(
            path,
            format!(
                "not a QTM 6DOF TSV export: expected a header of KEY<TAB>value lines starting with \
                 NO_OF_FRAMES, found \"{}\"",
                found.chars().take(60).collect::<String>()
            ),
        )
    };
    let first = all
        .iter()
        .find(|l| !l.text.trim().is_empty())
        .ok_or_else(|| not_qtm(""))?;
    if first.text.split('\t').next() != Some("NO_OF_FRAMES") {
        return Err(not_qtm(first.text));
    }
    let mut map = BTreeMap::new();
    let mut header_lines = Vec::new();
    for (i, line) in all.iter().enumerate() {
        if line.text.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.text.split('\t').collect();
        if fields[0] == "Frame" {
            return Ok(Header {
                map,
                lines: header_lines,
                column_row: i,
                all,
            });
        }
        if !is_header_key(fields[0]) || fields.len() < 2 {
            return Err(field_error(
                path,
                line.number,
                "1",
                format!(
                    "expected a KEY<TAB>value header line or the column row starting \"Frame\", found \"{}\"",
                    line.text.chars().take(60).collect::<String>()
                ),
            ));
        }
        let values = header_values(&fields[1..]);
        map.entry(fields[0].to_string())
            .or_insert_with(|| (line.number, values.clone()));
        header_lines.push((fields[0].to_string(), values));
    }
    Err(format_error(
        path,
        "no column row (\"Frame<TAB>Time<TAB>…\") after the header",
    ))
}

impl Header<'_> {
    /// The values of `key` and its line, or an error that the header lacks it.
    fn require(&self, key: &str, path: &Path) -> Result<(usize, &[String])> {
        self.map
            .get(key)
            .map(|(line, values)| (*line, values.as_slice()))
            .ok_or_else(|| format_error(path, format!("the QTM header has no {key} line")))
    }

    /// The first value of `key` parsed as `T`, `None` where the header lacks the key.
    fn number<T: std::str::FromStr>(&self, key: &str, path: &Path) -> Result<Option<T>> {
        let Some((line, values)) = self.map.get(key) else {
            return Ok(None);
        };
        let value = values.first().map_or("", String::as_str);
        value
            .parse()
            .map(Some)
            .map_err(|_| field_error(path, *line, "2", format!("{key} \"{value}\" is not a number")))
    }
}

/// The frame rate from the `FREQUENCY` line.
fn frequency(header: &Header<'_>, path: &Path) -> Result<f64> {
    let (line, _) = header.require("FREQUENCY", path)?;
    match header.number::<f64>("FREQUENCY", path)? {
        Some(f) if f.is_finite() && f > 0.0 => Ok(f),
        _ => Err(field_error(
            path,
            line,
            "2",
            "FREQUENCY must be a positive number of frames per second",
        )),
    }
}

/// The body names, checked against `NO_OF_BODIES` and `DATA_INCLUDED`.
fn body_names(header: &Header<'_>, path: &Path) -> Result<Vec<String>> {
    if let Some((line, values)) = header.map.get("DATA_INCLUDED") {
        if values.first().map(String::as_str) != Some("6D") {
            return Err(field_error(
                path,
                *line,
                "2",
                format!(
                    "DATA_INCLUDED is \"{}\"; expected 6D (a 6DOF export, not a 3D marker export)",
                    values.join(" ")
                ),
            ));
        }
    }
    let count: u64 = header
        .number("NO_OF_BODIES", path)?
        .ok_or_else(|| format_error(path, "the QTM header has no NO_OF_BODIES line"))?;
    let (line, names) = header.require("BODY_NAMES", path)?;
    let names: Vec<String> = names.iter().filter(|n| !n.is_empty()).cloned().collect();
    if names.len() as u64 != count {
        return Err(field_error(
            path,
            line,
            "2",
            format!(
                "BODY_NAMES lists {} bodies, NO_OF_BODIES says {count}",
                names.len()
            ),
        ));
    }
    Ok(names)
}

/// The `TIME_STAMP` line parsed, or a warning why not.
fn time_stamp(header: &Header<'_>, warnings: &mut Vec<String>) -> Option<QtmTimeStamp> {
    let (line, values) = header.map.get("TIME_STAMP")?;
    let text = values.first().cloned().unwrap_or_default();
    let Some(local) = LocalDateTime::parse(&text) else {
        warnings.push(format!(
            "line {line}: TIME_STAMP \"{text}\" is not a date and time; start time unknown"
        ));
        return None;
    };
    let clock_s = values.get(1).and_then(|v| v.parse().ok());
    Some(QtmTimeStamp { text, local, clock_s })
}

/// Where each body's columns start in the column row, and the angle names.
struct Layout {
    /// Column index of each body's X.
    starts: Vec<usize>,
    angle_names: [String; 3],
    /// Display name of every column (`PSVH Y` for a body's Y).
    names: Vec<String>,
}

/// Checks the column row against the bodies: `Frame`, `Time`, then per body `<body> X`, `Y`, `Z`,
/// three angles, `Residual`, `Rot[0]`…`Rot[8]`. Columns between are ignored with a warning.
fn column_layout(
    names: &[String],
    bodies: &[String],
    line: usize,
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<Layout> {
    let missing = |index: usize, expected: &str| {
        let found = names
            .get(index)
            .map_or("the end of the row".to_string(), |n| format!("\"{n}\""));
        field_error(
            path,
            line,
            &(index + 1).to_string(),
            format!("missing column \"{expected}\", found {found}"),
        )
    };
    for (i, expected) in ["Frame", "Time"].iter().enumerate() {
        if names.get(i).map(String::as_str) != Some(*expected) {
            return Err(missing(i, expected));
        }
    }
    let mut display: Vec<String> = names.to_vec();
    let mut starts = Vec::with_capacity(bodies.len());
    let mut angle_names: Option<[String; 3]> = None;
    let mut cursor = 2;
    for body in bodies {
        let first = format!("{body} X");
        let start = (cursor..names.len())
            .find(|&j| names[j] == first)
            .ok_or_else(|| missing(cursor, &first))?;
        if start > cursor {
            warnings.push(format!("line {line}: columns {}–{} ignored", cursor + 1, start));
        }
        let mut fixed: Vec<(usize, String)> = vec![(1, "Y".into()), (2, "Z".into()), (6, "Residual".into())];
        fixed.extend((0..9).map(|k| (7 + k, format!("Rot[{k}]"))));
        for (offset, expected) in fixed {
            if names.get(start + offset) != Some(&expected) {
                return Err(missing(start + offset, &expected));
            }
        }
        let angles = [3, 4, 5].map(|k| names[start + k].clone());
        angle_names.get_or_insert(angles);
        for name in &mut display[start + 1..start + COLUMNS_PER_BODY] {
            *name = format!("{body} {name}");
        }
        starts.push(start);
        cursor = start + COLUMNS_PER_BODY;
    }
    if cursor < names.len() {
        warnings.push(format!(
            "line {line}: columns {}–{} ignored",
            cursor + 1,
            names.len()
        ));
    }
    let angle_names = angle_names.unwrap_or_else(|| ["Roll", "Pitch", "Yaw"].map(String::from));
    Ok(Layout {
        starts,
        angle_names,
        names: display,
    })
}

/// One body's 16 fields of a row; untracked where any is empty, NaN or infinite, or position and
/// rotation are all zero.
fn body_sample(
    fields: &[&str],
    start: usize,
    line: usize,
    names: &[String],
    path: &Path,
) -> Result<BodySample> {
    let mut v = [0.0; COLUMNS_PER_BODY];
    let mut complete = true;
    for (k, slot) in v.iter_mut().enumerate() {
        let c = start + k;
        match parse_number(fields[c], DecimalSeparator::Point)
            .map_err(|p| field_error(path, line, &names[c], p))?
        {
            Some(x) if x.is_finite() => *slot = x,
            _ => complete = false,
        }
    }
    let zero = v[..3].iter().chain(&v[7..]).all(|x| *x == 0.0);
    if !complete || zero {
        return Ok(BodySample::UNTRACKED);
    }
    let mut rotation = [0.0; 9];
    rotation.copy_from_slice(&v[7..]);
    Ok(BodySample {
        position_mm: [v[0], v[1], v[2]],
        euler_deg: [v[3], v[4], v[5]],
        residual_mm: v[6],
        rotation,
        tracked: true,
    })
}

/// The frame number of a row.
fn frame_number(field: &str, line: usize, path: &Path) -> Result<u64> {
    field.trim().parse().map_err(|_| {
        field_error(
            path,
            line,
            "Frame",
            format!("\"{}\" is not a frame number", field.trim()),
        )
    })
}

/// The time of a row, s.
fn frame_time(field: &str, line: usize, path: &Path) -> Result<f64> {
    match parse_number(field, DecimalSeparator::Point) {
        Ok(Some(t)) if t.is_finite() => Ok(t),
        Ok(_) => Err(field_error(
            path,
            line,
            "Time",
            format!("\"{}\" is not a time", field.trim()),
        )),
        Err(p) => Err(field_error(path, line, "Time", p)),
    }
}

/// Warnings about the frame numbers: gaps and the header's frame count.
fn frame_warnings(qtm: &Qtm6d) -> Vec<String> {
    let mut out = Vec::new();
    let jumps = qtm
        .frames
        .windows(2)
        .filter(|w| w[1] != w[0].wrapping_add(1))
        .count();
    if jumps > 0 {
        out.push(format!("frame numbers are not consecutive at {jumps} places"));
    }
    if let Some(n) = qtm.declared_frames {
        if n != qtm.frames.len() as u64 {
            out.push(format!(
                "NO_OF_FRAMES is {n}, the file has {} rows (an excerpt?)",
                qtm.frames.len()
            ));
        }
    }
    for (b, body) in qtm.bodies.iter().enumerate() {
        let untracked = qtm.untracked_frames(b);
        if untracked > 0 {
            out.push(format!(
                "body {body}: {untracked} of {} frames untracked",
                qtm.frames.len()
            ));
        }
    }
    out
}

/// Reads a QTM 6DOF TSV export; `path` is used only in messages.
pub fn parse_qtm_6d(text: &str, path: &Path) -> Result<Qtm6d> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let header = read_header(text, path)?;
    let mut warnings = Vec::new();
    let frequency_hz = frequency(&header, path)?;
    let bodies = body_names(&header, path)?;
    let declared_frames = header.number("NO_OF_FRAMES", path)?;
    let cameras = header.number("NO_OF_CAMERAS", path)?;
    let time_stamp = time_stamp(&header, &mut warnings);
    let column_line = &header.all[header.column_row];
    let (names, trailing_delimiter) = header_names(column_line, '\t', false, path)?;
    let layout = column_layout(&names, &bodies, column_line.number, path, &mut warnings)?;
    let rules = RowRules {
        delimiter: '\t',
        names: &layout.names,
        trailing_delimiter,
    };
    let data: Vec<&Line<'_>> = header.all[header.column_row + 1..]
        .iter()
        .filter(|l| !l.text.trim().is_empty())
        .collect();
    let mut frames = Vec::with_capacity(data.len());
    let mut time_s = Vec::with_capacity(data.len());
    let mut samples: Vec<Vec<BodySample>> = vec![Vec::with_capacity(data.len()); bodies.len()];
    for (k, line) in data.iter().enumerate() {
        let fields = match rules.split(line, k + 1 == data.len(), path)? {
            Row::Complete(fields) => fields,
            Row::Truncated(warning) => {
                warnings.push(warning);
                continue;
            }
        };
        frames.push(frame_number(fields[0], line.number, path)?);
        time_s.push(frame_time(fields[1], line.number, path)?);
        for (b, &start) in layout.starts.iter().enumerate() {
            samples[b].push(body_sample(&fields, start, line.number, &layout.names, path)?);
        }
    }
    let mut qtm = Qtm6d {
        header: header.map.into_iter().map(|(k, (_, v))| (k, v)).collect(),
        header_lines: header.lines,
        frequency_hz,
        declared_frames,
        cameras,
        time_stamp,
        bodies,
        angle_names: layout.angle_names,
        frames,
        time_s,
        samples,
        warnings,
    };
    let more = frame_warnings(&qtm);
    qtm.warnings.extend(more);
    Ok(qtm)
}

/// Reads the QTM 6DOF TSV export at `path`.
pub fn read_qtm_6d_file(path: &Path) -> Result<Qtm6d> {
    parse_qtm_6d(&read_text(path)?, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "NO_OF_FRAMES\t3\nNO_OF_CAMERAS\t4\nNO_OF_BODIES\t1\nFREQUENCY\t100\n\
                          NO_OF_ANALOG\t0\nANALOG_FREQUENCY\t0\nDESCRIPTION\t--\n\
                          TIME_STAMP\t2020-01-22, 17:47:17\t22107.99179716\nDATA_INCLUDED\t6D\n\
                          BODY_NAMES\tB1\n";
    const COLUMNS: &str = "Frame\tTime\tB1 X\tY\tZ\tRoll\tPitch\tYaw\tResidual\tRot[0]\tRot[1]\tRot[2]\
                           \tRot[3]\tRot[4]\tRot[5]\tRot[6]\tRot[7]\tRot[8]\t\n";
    const ROW1: &str = "1\t0.00000\t-194.91974\t2.24150\t0.99661\t-0.65630\t0.09391\t0.05772\t4.98536\t\
                        1.00000\t0.00099\t-0.00165\t-0.00101\t0.99993\t-0.01145\t0.00164\t0.01145\t0.99993\t\n";
    const ROW2: &str = "2\t0.01000\t-195.64748\t1.62077\t0.72224\t-0.78772\t0.05832\t0.12055\t4.77517\t\
                        1.00000\t0.00209\t-0.00105\t-0.00210\t0.99990\t-0.01375\t0.00102\t0.01375\t0.99990\t\n";
    const ROW3: &str = "3\t0.02000\t-194.95781\t2.21758\t0.98296\t-0.66356\t0.09491\t0.05952\t4.99253\t\
                        1.00000\t0.00102\t-0.00167\t-0.00104\t0.99993\t-0.01158\t0.00166\t0.01158\t0.99993\t\n";

    fn file(rows: &[&str]) -> String {
        let mut s = format!("{HEADER}{COLUMNS}");
        for r in rows {
            s.push_str(r);
        }
        s
    }

    fn parse(text: &str) -> Result<Qtm6d> {
        parse_qtm_6d(text, Path::new("run_6D.tsv"))
    }

    fn error(text: &str) -> String {
        parse(text).expect_err("an error").to_string()
    }

    #[test]
    fn reads_header_and_rows_lf() {
        let q = parse(&file(&[ROW1, ROW2, ROW3])).unwrap();
        assert_eq!(q.frequency_hz, 100.0);
        assert_eq!(q.bodies, ["B1"]);
        assert_eq!(q.declared_frames, Some(3));
        assert_eq!(q.cameras, Some(4));
        assert_eq!(q.header["DESCRIPTION"], ["--"]);
        assert_eq!(q.header_lines.len(), 10);
        assert_eq!(q.angle_names, ["Roll", "Pitch", "Yaw"]);
        assert_eq!(q.frames, [1, 2, 3]);
        assert_eq!(q.time_s, [0.0, 0.01, 0.02]);
        let s = q.samples[0][1];
        assert!(s.tracked);
        assert_eq!(s.position_mm, [-195.64748, 1.62077, 0.72224]);
        assert_eq!(s.euler_deg, [-0.78772, 0.05832, 0.12055]);
        assert_eq!(s.residual_mm, 4.77517);
        assert_eq!(s.rotation[8], 0.99990);
        assert!(q.warnings.is_empty(), "{:?}", q.warnings);
    }

    #[test]
    fn crlf_and_no_trailing_tab_read_the_same() {
        let lf = parse(&file(&[ROW1, ROW2, ROW3])).unwrap();
        let crlf = parse(&file(&[ROW1, ROW2, ROW3]).replace('\n', "\r\n")).unwrap();
        let bare = parse(&file(&[ROW1, ROW2, ROW3]).replace("\t\n", "\n")).unwrap();
        assert_eq!(lf, crlf);
        assert_eq!(lf.samples, bare.samples);
        assert_eq!(lf.frames, bare.frames);
    }

    #[test]
    fn time_stamp_is_kept_and_parsed() {
        let q = parse(&file(&[ROW1])).unwrap();
        let ts = q.time_stamp.unwrap();
        assert_eq!(ts.text, "2020-01-22, 17:47:17");
        assert_eq!(ts.clock_s, Some(22107.99179716));
        assert_eq!(
            ts.local,
            LocalDateTime {
                year: 2020,
                month: 1,
                day: 22,
                hour: 17,
                minute: 47,
                second: 17,
                nanosecond: 0
            }
        );
        // 2020-01-22 16:47:17 UTC, the lab PC being on CET (UTC+1).
        assert_eq!(ts.local.unix_ns(3600), Some(1_579_711_637_000_000_000));
        assert_eq!(ts.local.unix_ns(0), Some(1_579_715_237_000_000_000));
    }

    #[test]
    fn local_date_time_forms() {
        let t = LocalDateTime::parse("2019-05-29 11:23:44.395").unwrap();
        assert_eq!((t.hour, t.second, t.nanosecond), (11, 44, 395_000_000));
        assert_eq!(
            LocalDateTime::parse("1970-01-01T00:00:00").unwrap().unix_ns(0),
            Some(0)
        );
        assert_eq!(
            LocalDateTime::parse("1969-12-31, 23:59:59").unwrap().unix_ns(0),
            Some(-1_000_000_000)
        );
        // 2000-03-01 after a leap day in a year divisible by 400: 951868800 s.
        assert_eq!(
            LocalDateTime::parse("2000-03-01, 00:00:00").unwrap().unix_ns(0),
            Some(951_868_800_000_000_000)
        );
        assert!(LocalDateTime::parse("2019-02-29, 10:00:00").is_none());
        assert!(LocalDateTime::parse("2020-13-01, 10:00:00").is_none());
        assert!(LocalDateTime::parse("22107.99").is_none());
        assert!(LocalDateTime::parse("2020-01-22, 7:47:17").is_none());
    }

    #[test]
    fn unparsable_time_stamp_is_a_warning() {
        let text = file(&[ROW1]).replace("2020-01-22, 17:47:17", "yesterday");
        let q = parse(&text).unwrap();
        assert!(q.time_stamp.is_none());
        assert!(
            q.warnings[0].contains("line 8: TIME_STAMP \"yesterday\""),
            "{:?}",
            q.warnings
        );
    }

    #[test]
    fn nan_empty_and_zero_frames_are_untracked_not_dropped() {
        let nan =
            "2\t0.01000\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\t\n";
        let empty = "3\t0.02000\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\n";
        let zero = "4\t0.03000\t0.000\t0.000\t0.000\t0.000\t0.000\t0.000\t0.000\t0.000\t0.000\t0.000\
                    \t0.000\t0.000\t0.000\t0.000\t0.000\t0.000\t\n";
        let q = parse(&file(&[
            ROW1,
            nan,
            empty,
            zero,
            &ROW3.replacen("3\t0.02000", "5\t0.04000", 1),
        ]))
        .unwrap();
        assert_eq!(q.frames, [1, 2, 3, 4, 5]);
        let tracked: Vec<bool> = q.samples[0].iter().map(|s| s.tracked).collect();
        assert_eq!(tracked, [true, false, false, false, true]);
        assert_eq!(q.untracked_frames(0), 3);
        assert!(
            q.samples[0][3].position_mm[0].is_nan(),
            "an untracked sample carries no zeros"
        );
        assert!(
            q.warnings.iter().any(|w| w == "body B1: 3 of 5 frames untracked"),
            "{:?}",
            q.warnings
        );
    }

    #[test]
    fn one_empty_field_makes_the_frame_untracked() {
        let row = ROW2.replace("\t4.77517\t", "\t\t");
        let q = parse(&file(&[ROW1, &row, ROW3])).unwrap();
        assert!(!q.samples[0][1].tracked);
        assert_eq!(q.untracked_frames(0), 1);
    }

    #[test]
    fn rotation_matrix_is_column_major_and_matches_xyz_angles() {
        let q = parse(&file(&[ROW1])).unwrap();
        let s = q.samples[0][0];
        let r = s.rotation_matrix();
        // Rot[1] is row 1, column 0; Rot[3] is row 0, column 1.
        assert_eq!(r[(1, 0)], 0.00099);
        assert_eq!(r[(0, 1)], -0.00101);
        let from_angles = rotation_from_angles_deg(s.euler_deg);
        assert!((r - from_angles).abs().max() < 1e-5);
    }

    #[test]
    fn two_bodies() {
        let header = HEADER
            .replace("NO_OF_BODIES\t1", "NO_OF_BODIES\t2")
            .replace("BODY_NAMES\tB1", "BODY_NAMES\tB1\tB 2");
        let body2 = COLUMNS
            .trim_start_matches("Frame\tTime\t")
            .replace("B1 X", "B 2 X");
        let columns = format!(
            "{}{}",
            COLUMNS.trim_end_matches("\t\n"),
            format_args!("\t{body2}")
        );
        let row = |r: &str| {
            format!(
                "{}\t{}",
                r.trim_end_matches("\t\n"),
                r.splitn(3, '\t').nth(2).unwrap()
            )
        };
        let text = format!("{header}{columns}{}{}", row(ROW1), row(ROW2));
        let q = parse(&text).unwrap();
        assert_eq!(q.bodies, ["B1", "B 2"]);
        assert_eq!(q.samples.len(), 2);
        assert_eq!(q.samples[1][1].position_mm, [-195.64748, 1.62077, 0.72224]);
        assert_eq!(q.body_index("B 2"), Some(1));
    }

    #[test]
    fn not_a_qtm_file() {
        let m = error("x_m\ty_m\n1\t2\n");
        assert!(
            m.contains("not a QTM 6DOF TSV export: expected a header of KEY<TAB>value lines"),
            "{m}"
        );
        assert!(error("").contains("not a QTM 6DOF TSV export"));
        let m = error(&file(&[ROW1]).replace("DATA_INCLUDED\t6D", "DATA_INCLUDED\t3D"));
        assert_eq!(
            m,
            "run_6D.tsv: line 9, column 2: DATA_INCLUDED is \"3D\"; expected 6D (a 6DOF export, not a 3D marker export)"
        );
        let m = error(&file(&[ROW1]).replace("FREQUENCY\t100", "FREQUENCY\tfast"));
        assert_eq!(
            m,
            "run_6D.tsv: line 4, column 2: FREQUENCY \"fast\" is not a number"
        );
        let m = error(&file(&[ROW1]).replace("FREQUENCY\t100\n", ""));
        assert_eq!(m, "run_6D.tsv: the QTM header has no FREQUENCY line");
        let m = error(&file(&[ROW1]).replace("BODY_NAMES\tB1", "BODY_NAMES\tB1\tB2"));
        assert_eq!(
            m,
            "run_6D.tsv: line 10, column 2: BODY_NAMES lists 2 bodies, NO_OF_BODIES says 1"
        );
        let m = error(HEADER);
        assert!(m.contains("no column row"), "{m}");
        let m = error(&file(&[ROW1]).replace("DESCRIPTION\t--", "some free text"));
        assert!(
            m.starts_with("run_6D.tsv: line 7, column 1: expected a KEY<TAB>value header line"),
            "{m}"
        );
    }

    #[test]
    fn missing_columns_are_named() {
        let m = error(&file(&[ROW1]).replace("Rot[4]\t", ""));
        assert_eq!(
            m,
            "run_6D.tsv: line 11, column 14: missing column \"Rot[4]\", found \"Rot[5]\""
        );
        let m = error(&file(&[ROW1]).replace("Frame\tTime\t", "Frame\t"));
        assert_eq!(
            m,
            "run_6D.tsv: line 11, column 2: missing column \"Time\", found \"B1 X\""
        );
        let m = error(&file(&[ROW1]).replace("B1 X", "Other X"));
        assert_eq!(
            m,
            "run_6D.tsv: line 11, column 3: missing column \"B1 X\", found \"Other X\""
        );
        let m = error(&file(&[ROW1]).replace("\tRot[8]\t\n", "\t\n"));
        assert_eq!(
            m,
            "run_6D.tsv: line 11, column 18: missing column \"Rot[8]\", found the end of the row"
        );
    }

    #[test]
    fn custom_angle_names_are_kept() {
        let text = file(&[ROW1]).replace("Roll\tPitch\tYaw", "Heel\tTrim\tHeading");
        assert_eq!(parse(&text).unwrap().angle_names, ["Heel", "Trim", "Heading"]);
    }

    #[test]
    fn text_in_a_number_field_names_line_and_column() {
        let m = error(&file(&[ROW1, &ROW2.replace("1.62077", "1.6x077"), ROW3]));
        assert_eq!(m, "run_6D.tsv: line 13, column B1 Y: \"1.6x077\" is not a number");
        let m = error(&file(&[ROW1, &ROW2.replacen("2\t", "two\t", 1), ROW3]));
        assert_eq!(
            m,
            "run_6D.tsv: line 13, column Frame: \"two\" is not a frame number"
        );
        let m = error(&file(&[ROW1, &ROW2.replacen("0.01000", "", 1), ROW3]));
        assert_eq!(m, "run_6D.tsv: line 13, column Time: \"\" is not a time");
    }

    #[test]
    fn wrong_field_counts() {
        let m = error(&file(&[ROW1, &ROW2.replace("\t\n", "\t7\t\n"), ROW3]));
        assert_eq!(
            m,
            "run_6D.tsv: line 13, column 19: 19 fields, the header has 18 columns"
        );
        let short = ROW2.split('\t').take(10).collect::<Vec<_>>().join("\t") + "\n";
        let m = error(&file(&[ROW1, &short, ROW3]));
        assert_eq!(
            m,
            "run_6D.tsv: line 13, column B1 Rot[1]: row ends after 10 of 18 fields"
        );
    }

    #[test]
    fn truncated_last_line_is_dropped_with_a_warning() {
        let cut = &ROW3[..40];
        let q = parse(&file(&[ROW1, ROW2, cut])).unwrap();
        assert_eq!(q.frames, [1, 2]);
        assert!(
            q.warnings[0].starts_with("line 14: the last row has"),
            "{:?}",
            q.warnings
        );
        // Cut inside the last field: all fields there, the trailing tab missing.
        let cut = ROW3.trim_end_matches("3\t\n");
        let q = parse(&file(&[ROW1, ROW2, cut])).unwrap();
        assert_eq!(q.frames, [1, 2]);
        assert!(
            q.warnings[0].contains("lacks the line ending"),
            "{:?}",
            q.warnings
        );
    }

    #[test]
    fn frame_gaps_and_declared_count_are_warnings() {
        let row5 = ROW3.replacen("3\t", "5\t", 1);
        let q = parse(&file(&[ROW1, ROW2, &row5]).replace("NO_OF_FRAMES\t3", "NO_OF_FRAMES\t5")).unwrap();
        assert!(q
            .warnings
            .contains(&"frame numbers are not consecutive at 1 places".to_string()));
        assert!(q
            .warnings
            .iter()
            .any(|w| w.starts_with("NO_OF_FRAMES is 5, the file has 3 rows")));
    }
}
