//! The thin file layer of the import: which solver wrote a path, reading its files, and their
//! hashes for the vessel file's provenance.

use std::path::{Path, PathBuf};

use super::particulars::Particulars;
use super::vessel_file::SourceFile;
use super::wamit::{RunReport, WamitFiles};
use super::{capytaine, wamit, HydroError, Hydrodynamics};
use crate::annotate::onnx::sha256_hex;

/// The extensions of a WAMIT run's files this import reads.
const WAMIT_EXTENSIONS: [&str; 8] = ["1", "2", "3", "4", "hst", "mmx", "out", "cfg"];

/// What wrote the data at a path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// A Capytaine dataset (`*.nc`).
    Capytaine(PathBuf),
    /// A WAMIT run, by its files' common stem (`run` for `run.1`, `run.3`, …).
    Wamit(PathBuf),
}

impl Source {
    /// A `.nc` file is Capytaine's; a WAMIT file (`run.1`, `run.out`, …) or the stem of one
    /// (`run` with `run.1` beside it) is a WAMIT run.
    pub fn of(path: &Path) -> Result<Self, HydroError> {
        let name = path.display().to_string();
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext.eq_ignore_ascii_case("nc") {
            return Ok(Self::Capytaine(path.to_path_buf()));
        }
        if WAMIT_EXTENSIONS.contains(&ext.to_lowercase().as_str()) {
            return Ok(Self::Wamit(path.with_extension("")));
        }
        if with_ext(path, "1").is_file() {
            return Ok(Self::Wamit(path.to_path_buf()));
        }
        Err(HydroError::read(
            name,
            "not a Capytaine dataset (.nc) or a WAMIT run (ROOT.1, ROOT.3, …)",
        ))
    }
}

/// `stem.ext`, keeping any dots already in the stem's name.
fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_os_string();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, HydroError> {
    std::fs::read(path).map_err(|e| HydroError::read(path.display().to_string(), e))
}

fn read_text(path: &Path) -> Result<String, HydroError> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes)
        .map_err(|_| HydroError::read(path.display().to_string(), "not a text file (not UTF-8)"))
}

fn source_file(path: &Path, bytes: &[u8]) -> SourceFile {
    SourceFile {
        path: path.to_path_buf(),
        name: path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        sha256: sha256_hex(bytes),
    }
}

/// Reads the data at `source`, with the particulars for what the files do not say (WAMIT's
/// density, and its gravity and length scale when the run has no `.out`).
pub fn load(
    source: &Source,
    particulars: &Particulars,
    particulars_file: &str,
) -> Result<(Hydrodynamics, Vec<SourceFile>), HydroError> {
    match source {
        Source::Capytaine(path) => {
            let bytes = read_bytes(path)?;
            let used = vec![source_file(path, &bytes)];
            let h = capytaine::read(&path.display().to_string(), bytes)?;
            Ok((h, used))
        }
        Source::Wamit(stem) => {
            let mut used = Vec::new();
            let mut take = |ext: &str| -> Result<Option<(String, String)>, HydroError> {
                let p = with_ext(stem, ext);
                if !p.is_file() {
                    return Ok(None);
                }
                let text = read_text(&p)?;
                used.push(source_file(&p, text.as_bytes()));
                Ok(Some((p.display().to_string(), text)))
            };
            let missing = |ext: &str| {
                HydroError::read(
                    with_ext(stem, ext).display().to_string(),
                    "missing: WAMIT's added mass and damping file is needed",
                )
            };
            let radiation = take("1")?.ok_or_else(|| missing("1"))?;
            let excitation = match take("3")? {
                Some(x) => x,
                None => take("2")?.ok_or_else(|| {
                    HydroError::read(
                        with_ext(stem, "3").display().to_string(),
                        "missing (and no .2): WAMIT's excitation file is needed",
                    )
                })?,
            };
            let files = WamitFiles {
                radiation,
                excitation,
                motion: take("4")?,
                hydrostatics: take("hst")?,
                mass: take("mmx")?,
                report: take("out")?,
                config: take("cfg")?,
            };
            let rho = particulars.rho.ok_or_else(|| {
                HydroError::field(
                    particulars_file,
                    "rho",
                    "missing: WAMIT's outputs are per unit density, give the water density",
                )
            })?;
            let given = match (particulars.g, particulars.ulen_m) {
                (Some(gravity), Some(length_scale)) => Some(RunReport {
                    gravity,
                    length_scale,
                    water_depth: None,
                }),
                _ => None,
            };
            let h = wamit::read(&files, rho, given)?;
            Ok((h, used))
        }
    }
}
