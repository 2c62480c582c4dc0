//! The run sheet: a CSV with one row per run of the experiment, naming its log files and the
//! wave maker's settings, so each converted recording gets its `/sea_state/truth` label.
//!
//! ```csv
//! run,imu_file,qualisys_file,waves,height_m,period_s,direction_deg,clock_offset_s
//! reg-01,logs/run01.txt,qtm/run01_6D.tsv,regular,0.04,1.1,180,0.25
//! irr-02,logs/run02.tdms,,irregular,0.05,1.2,150,
//! ```
//!
//! Columns (header names, any order): `run` (required, the output's name), `imu_file` and/or
//! `qualisys_file` (paths relative to the sheet's folder), `waves` (`regular`, `irregular` or
//! `calm`; when absent, `regular` if `height_m` is given, `irregular` if `hs_m` is), `height_m`
//! and `period_s` (regular), `hs_m`, `tp_s`, `spectrum` (default `jonswap`) and `gamma`
//! (irregular), `direction_deg` (relative wave direction, waves going to), `qualisys_clock`
//! (`timestamp`: QTM's TIME_STAMP with the rig's UTC offset, the default; `imu-start`: the
//! Qualisys capture started with the IMU log) and `clock_offset_s` (added to the Qualisys times).
//! Unknown columns are kept as notes in the run's `run.json`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::error::{ConvertError, Result};
use super::lab::WaveSettings;
use super::table::decode_text;

/// How the Qualisys clock is put on the IMU log's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum QualisysClock {
    /// QTM's `TIME_STAMP` (the capture's start on the QTM PC, local time).
    TimeStamp,
    /// The capture started when the IMU log did (a shared start trigger).
    ImuStart,
}

/// One run of the sheet.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// 1-based line of the sheet.
    pub line: usize,
    /// The run's name, the `run` field (letters, digits, `-_.`): the output is `<run>.mcap`.
    pub id: String,
    /// The IMU log (VeriStand text, TDMS or CSV): `imu_file`, resolved against the sheet's folder.
    pub imu_file: Option<PathBuf>,
    /// The Qualisys 6DOF TSV export: `qualisys_file`, resolved against the sheet's folder.
    pub qualisys_file: Option<PathBuf>,
    /// The wave maker's settings: `waves` with `height_m`, `period_s` or `hs_m`, `tp_s`,
    /// `spectrum`, `gamma`, and `direction_deg`.
    pub waves: WaveSettings,
    /// Whether the row says what the waves were (`waves`, or their heights); calm water by
    /// omission is warned about.
    pub waves_given: bool,
    /// How the Qualisys capture is placed on the IMU log's clock (`qualisys_clock`; default
    /// [`QualisysClock::TimeStamp`]).
    pub qualisys_clock: QualisysClock,
    /// Seconds added to the Qualisys times \[s\] (`clock_offset_s`; default 0).
    pub clock_offset_s: f64,
    /// Every field of the row as written, by column name.
    pub fields: BTreeMap<String, String>,
}

const KNOWN: &[&str] = &[
    "run",
    "imu_file",
    "qualisys_file",
    "waves",
    "height_m",
    "period_s",
    "hs_m",
    "tp_s",
    "spectrum",
    "gamma",
    "direction_deg",
    "qualisys_clock",
    "clock_offset_s",
];

/// Splits one CSV line: commas, fields optionally in double quotes ("" for a quote inside).
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out.into_iter().map(|f| f.trim().to_string()).collect()
}

/// The `run` field of each row, in the order [`parse_run_sheet`] gives the rows (even of a row
/// that is an error), so that a bad row is named by its run; None where a row has none.
pub fn run_names(bytes: &[u8]) -> Vec<Option<String>> {
    let text = decode_text(bytes);
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some(header) = lines.next().map(split_csv) else {
        return Vec::new();
    };
    let Some(col) = header.iter().position(|h| h == "run") else {
        return Vec::new();
    };
    lines
        .map(|l| split_csv(l).get(col).filter(|f| !f.is_empty()).cloned())
        .collect()
}

/// Reads a run sheet. A problem with the sheet as a whole (no `run` column, neither file column)
/// is an error; a problem with one row (a number that is not one, a file that does not exist)
/// makes that row an error and leaves the others usable.
pub fn parse_run_sheet(bytes: &[u8], path: &Path) -> Result<Vec<Result<Run>>> {
    let text = decode_text(bytes);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (_, header) = lines.next().ok_or_else(|| ConvertError::Format {
        path: path.to_path_buf(),
        problem: "empty run sheet".into(),
    })?;
    let header = split_csv(header);
    let col = |name: &str| header.iter().position(|h| h == name);
    if col("run").is_none() {
        return Err(ConvertError::Format {
            path: path.to_path_buf(),
            problem: format!("no \"run\" column; the header has: {}", header.join(", ")),
        });
    }
    if col("imu_file").is_none() && col("qualisys_file").is_none() {
        return Err(ConvertError::Format {
            path: path.to_path_buf(),
            problem: "neither an \"imu_file\" nor a \"qualisys_file\" column".into(),
        });
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let mut ids = BTreeMap::new();
    Ok(lines
        .map(|(line, text)| {
            let fields = split_csv(text);
            let run = parse_row(&header, &fields, line, path, base)?;
            if let Some(first) = ids.insert(run.id.clone(), line) {
                return Err(ConvertError::Field {
                    path: path.to_path_buf(),
                    line,
                    column: "run".into(),
                    problem: format!("run \"{}\" is named twice (also line {first})", run.id),
                });
            }
            Ok(run)
        })
        .collect())
}

fn parse_row(header: &[String], fields: &[String], line: usize, path: &Path, base: &Path) -> Result<Run> {
    let err = |column: &str, problem: String| ConvertError::Field {
        path: path.to_path_buf(),
        line,
        column: column.into(),
        problem,
    };
    if fields.len() > header.len() {
        return Err(err(
            &format!("{}", header.len() + 1),
            format!("{} fields, the header has {}", fields.len(), header.len()),
        ));
    }
    let map: BTreeMap<String, String> = header
        .iter()
        .cloned()
        .zip(fields.iter().cloned().chain(std::iter::repeat(String::new())))
        .collect();
    let text = |name: &str| map.get(name).filter(|v| !v.is_empty()).cloned();
    let number = |name: &str| -> Result<Option<f64>> {
        match text(name) {
            None => Ok(None),
            Some(v) => match v.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(Some(x)),
                _ => Err(err(name, format!("{v:?} is not a number"))),
            },
        }
    };
    let id = text("run").ok_or_else(|| err("run", "empty run name".into()))?;
    if !id.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) {
        return Err(err(
            "run",
            format!("{id:?}: use letters, digits, '-', '_' or '.' (it names the output file)"),
        ));
    }
    let file = |name: &str| -> Result<Option<PathBuf>> {
        match text(name) {
            None => Ok(None),
            Some(f) => {
                let p = base.join(&f);
                if p.is_file() {
                    Ok(Some(p))
                } else {
                    Err(err(name, format!("{} does not exist", p.display())))
                }
            }
        }
    };
    let imu_file = file("imu_file")?;
    let qualisys_file = file("qualisys_file")?;
    if imu_file.is_none() && qualisys_file.is_none() {
        return Err(err("imu_file", "the run names no file".into()));
    }
    let positive = |name: &str| -> Result<f64> {
        match number(name)? {
            Some(v) if v > 0.0 => Ok(v),
            Some(v) => Err(err(name, format!("{v} must be positive"))),
            None => Err(err(name, "missing for this kind of waves".into())),
        }
    };
    let direction =
        || -> Result<f64> { number("direction_deg")?.ok_or_else(|| err("direction_deg", "missing".into())) };
    let waves_given = text("waves").is_some() || text("height_m").is_some() || text("hs_m").is_some();
    let kind = match text("waves") {
        Some(k) => k,
        None if text("height_m").is_some() => "regular".into(),
        None if text("hs_m").is_some() => "irregular".into(),
        None => "calm".into(),
    };
    let waves = match kind.as_str() {
        "calm" => WaveSettings::Calm,
        "regular" => WaveSettings::Regular {
            height_m: positive("height_m")?,
            period_s: positive("period_s")?,
            direction_deg: direction()?,
        },
        "irregular" => WaveSettings::Irregular {
            hs_m: positive("hs_m")?,
            tp_s: positive("tp_s")?,
            direction_deg: direction()?,
            spectrum: text("spectrum").unwrap_or_else(|| "jonswap".into()),
            gamma: number("gamma")?,
        },
        other => return Err(err("waves", format!("{other:?}: use regular, irregular or calm"))),
    };
    let qualisys_clock = match text("qualisys_clock").as_deref() {
        None | Some("timestamp") => QualisysClock::TimeStamp,
        Some("imu-start") => QualisysClock::ImuStart,
        Some(other) => {
            return Err(err(
                "qualisys_clock",
                format!("{other:?}: use timestamp or imu-start"),
            ))
        }
    };
    Ok(Run {
        line,
        id,
        imu_file,
        qualisys_file,
        waves,
        waves_given,
        qualisys_clock,
        clock_offset_s: number("clock_offset_s")?.unwrap_or(0.0),
        fields: map
            .into_iter()
            .filter(|(k, v)| !v.is_empty() || KNOWN.contains(&k.as_str()))
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sheet(dir: &Path, text: &str) -> Vec<Result<Run>> {
        std::fs::write(dir.join("a.txt"), "x").unwrap();
        std::fs::write(dir.join("b.tsv"), "x").unwrap();
        let p = dir.join("runs.csv");
        std::fs::write(&p, text).unwrap();
        parse_run_sheet(text.as_bytes(), &p).unwrap()
    }

    #[test]
    fn rows_become_runs_with_labels() {
        let dir = tempfile::tempdir().unwrap();
        let runs = sheet(
            dir.path(),
            "run,imu_file,qualisys_file,height_m,period_s,direction_deg,clock_offset_s,note\n\
             r1,a.txt,b.tsv,0.04,1.1,180,0.25,first\n\
             # a comment\n\
             r2,\"a.txt\",,0.05,1.2,90,,\n",
        );
        let r1 = runs[0].as_ref().unwrap();
        assert_eq!(r1.id, "r1");
        assert_eq!(r1.line, 2);
        assert_eq!(r1.clock_offset_s, 0.25);
        assert!(r1.qualisys_file.as_ref().unwrap().ends_with("b.tsv"));
        assert!(matches!(r1.waves, WaveSettings::Regular { height_m, .. } if height_m == 0.04));
        assert_eq!(r1.fields["note"], "first");
        let r2 = runs[1].as_ref().unwrap();
        assert_eq!(r2.line, 4);
        assert!(r2.qualisys_file.is_none());
    }

    #[test]
    fn a_bad_row_names_line_and_column_and_spares_the_others() {
        let dir = tempfile::tempdir().unwrap();
        let runs = sheet(
            dir.path(),
            "run,imu_file,hs_m,tp_s,direction_deg\n\
             ok,a.txt,0.05,1.2,150\n\
             lost,missing.txt,0.05,1.2,150\n\
             text,a.txt,high,1.2,150\n\
             ok,a.txt,0.05,1.2,150\n",
        );
        assert!(runs[0].is_ok());
        let e = runs[1].as_ref().unwrap_err().to_string();
        assert!(
            e.contains("line 3") && e.contains("imu_file") && e.contains("missing.txt"),
            "{e}"
        );
        let e = runs[2].as_ref().unwrap_err().to_string();
        assert!(
            e.contains("line 4") && e.contains("hs_m") && e.contains("\"high\""),
            "{e}"
        );
        let e = runs[3].as_ref().unwrap_err().to_string();
        assert!(e.contains("named twice"), "{e}");
    }

    #[test]
    fn a_sheet_without_the_needed_columns_is_refused() {
        let p = Path::new("runs.csv");
        let e = parse_run_sheet(b"name,file\nx,y\n", p).unwrap_err().to_string();
        assert!(e.contains("no \"run\" column"), "{e}");
        let e = parse_run_sheet(b"run,height_m\nx,1\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("imu_file"), "{e}");
    }
}
