//! ONNX Runtime through the `ort` crate, loaded dynamically. The library is looked for, in
//! order ([`library_candidates`]): `ORT_DYLIB_PATH` when set (the user's explicit choice, used
//! as given), the library beside the executable (a packed tool, tools/dist.sh), the one the
//! build took out of the PyPI `onnxruntime` wheel (build.rs), and last the copy the executable
//! carries, written once into the user's cache folder. A missing or too old library is a clear
//! error before any model is touched (ort would otherwise panic or hang on first use).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::environment::Environment;
use ort::session::Session;
use ort::value::{Tensor, ValueType};
use sha2::{Digest, Sha256};

use super::{AnnotateError, ModelCard, RawOutput};

/// The ONNX Runtime version the build fetched (ort 2.0.0-rc.15's API level).
pub const ORT_VERSION: &str = env!("SEASTATE_ORT_VERSION");

/// The name of the ONNX Runtime library on this platform.
pub const LIBRARY_NAME: &str = if cfg!(target_os = "macos") {
    "libonnxruntime.dylib"
} else if cfg!(windows) {
    "onnxruntime.dll"
} else {
    "libonnxruntime.so"
};

/// One place the library is looked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Candidate {
    /// Where this place comes from, for a person: "ORT_DYLIB_PATH", "beside the executable", ...
    pub from: &'static str,
    /// The library's path there (for the embedded copy: where it is, or would be, written).
    pub path: PathBuf,
    /// Whether a file was at `path` when the places were listed.
    pub present: bool,
}

static EMBEDDED: OnceLock<&'static [u8]> = OnceLock::new();

/// Gives the library's bytes that the executable carries (src/main.rs); once per process.
pub fn embed_runtime(bytes: &'static [u8]) {
    let _ = EMBEDDED.set(bytes);
}

/// The size of the library the executable carries, if it carries one.
pub fn embedded_size() -> Option<usize> {
    EMBEDDED.get().map(|b| b.len())
}

/// The user's cache folder for the embedded library: `$XDG_CACHE_HOME/seastate`,
/// `~/.cache/seastate`, else the system's temporary folder.
fn cache_dir() -> PathBuf {
    std::env::var_os("XDG_CACHE_HOME")
        .filter(|p| !p.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir)
        .join("seastate")
}

/// Where `bytes` live once written under `dir`: named by version and size (cheap to know on
/// every start; the bytes themselves are compared before the copy is used).
fn extracted_path(bytes: &[u8], dir: &Path) -> PathBuf {
    dir.join(format!("onnxruntime-{ORT_VERSION}-{}", bytes.len()))
        .join(LIBRARY_NAME)
}

/// Writes the embedded library under `dir` unless the same bytes are already there; returns
/// its path. Written as any output is (a temporary file, renamed when whole).
pub fn extract_runtime(bytes: &[u8], dir: &Path) -> std::io::Result<PathBuf> {
    let path = extracted_path(bytes, dir);
    if std::fs::read(&path).is_ok_and(|have| have == bytes) {
        return Ok(path);
    }
    let folder = path.parent().expect("a folder under dir");
    std::fs::create_dir_all(folder)?;
    crate::output::write_file(&path, bytes, true).map_err(std::io::Error::other)?;
    Ok(path)
}

/// The places the library is looked for, in order of preference.
pub fn library_candidates() -> Vec<Candidate> {
    let mut out = Vec::new();
    let mut push = |from, path: PathBuf| {
        let present = path.is_file();
        out.push(Candidate { from, path, present });
    };
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        push("ORT_DYLIB_PATH", PathBuf::from(p));
    }
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        push("beside the executable", dir.join(LIBRARY_NAME));
    }
    let built = env!("SEASTATE_ORT_DYLIB");
    if !built.is_empty() {
        push("the build", PathBuf::from(built));
    }
    if let Some(bytes) = EMBEDDED.get() {
        push("carried by the executable", extracted_path(bytes, &cache_dir()));
    }
    out
}

/// The library to load and where it comes from: the first present candidate, the embedded
/// copy written out when it is the first that can be had. `ORT_DYLIB_PATH`, when set, is the
/// only candidate: an explicit choice that is wrong is an error, not skipped.
pub fn library_path() -> Result<(PathBuf, &'static str), AnnotateError> {
    let candidates = library_candidates();
    if let Some(c) = candidates.iter().find(|c| c.from == "ORT_DYLIB_PATH") {
        if !c.present {
            return Err(AnnotateError::Runtime(format!(
                "ONNX Runtime library {} (from ORT_DYLIB_PATH) does not exist; set ORT_DYLIB_PATH to \
                 libonnxruntime.so {ORT_VERSION}, or unset it to use the one seastate carries",
                c.path.display()
            )));
        }
        return Ok((c.path.clone(), c.from));
    }
    if let Some(c) = candidates.iter().find(|c| c.present) {
        return Ok((c.path.clone(), c.from));
    }
    if let Some(bytes) = EMBEDDED.get() {
        let dir = cache_dir();
        return extract_runtime(bytes, &dir)
            .map(|p| (p, "carried by the executable"))
            .map_err(|e| {
                AnnotateError::Runtime(format!(
                    "cannot write the ONNX Runtime library seastate carries under {}: {e}; set ORT_DYLIB_PATH \
                     or XDG_CACHE_HOME",
                    dir.display()
                ))
            });
    }
    let tried: Vec<String> = candidates
        .iter()
        .map(|c| format!("{} ({})", c.path.display(), c.from))
        .collect();
    Err(AnnotateError::Runtime(format!(
        "no ONNX Runtime library {ORT_VERSION} found (tried {}); set ORT_DYLIB_PATH to libonnxruntime.so \
         {ORT_VERSION} (in the PyPI wheel: pip download onnxruntime=={ORT_VERSION}, file \
         onnxruntime/capi/libonnxruntime.so.{ORT_VERSION}) or rebuild",
        if tried.is_empty() {
            "nothing".to_string()
        } else {
            tried.join(", ")
        }
    )))
}

static RUNTIME: OnceLock<Result<Environment, String>> = OnceLock::new();

/// The process's ONNX Runtime environment, loaded on first use.
pub fn runtime() -> Result<&'static Environment, AnnotateError> {
    RUNTIME
        .get_or_init(|| {
            let (path, _) = library_path().map_err(|e| e.to_string())?;
            let builder = ort::init_from(&path).map_err(|e| {
                format!(
                    "cannot use ONNX Runtime at {}: {e} (seastate needs {ORT_VERSION})",
                    path.display()
                )
            })?;
            builder
                .with_name("seastate")
                .build()
                .map_err(|e| format!("ONNX Runtime at {}: {e}", path.display()))
        })
        .as_ref()
        .map_err(|e| AnnotateError::Runtime(e.clone()))
}

/// Hex SHA-256 of the model's bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// A loaded model: its session and card.
pub struct OnnxModel {
    session: Session,
    /// What the model says about itself, read from its metadata.
    pub card: ModelCard,
    has_direction: bool,
    has_log_std: bool,
}

const INPUT: &str = "acceleration";
const OUTPUTS: [&str; 3] = ["hs", "tp", "sector_probabilities"];
const DIRECTION: &str = "direction_sincos";
/// The standard deviations of ln Hs and ln Tp: optional, both or neither.
const LOG_STD: [&str; 2] = ["hs_log_std", "tp_log_std"];

impl OnnxModel {
    /// Loads a model from its bytes; checks its interface and metadata against what annotate
    /// feeds and reads.
    pub fn from_bytes(bytes: &[u8], name: &str, threads: usize) -> Result<Self, AnnotateError> {
        let env = runtime()?;
        let err = |problem: String| AnnotateError::Model {
            model: name.to_string(),
            problem,
        };
        let session = Session::builder(env)
            .and_then(|b| b.with_intra_threads(threads.max(1)).map_err(ort::Error::from))
            .and_then(|mut b| b.commit_from_memory(bytes))
            .map_err(|e| err(format!("ONNX Runtime cannot load it: {e}")))?;
        let meta = session.metadata().map_err(|e| err(format!("no metadata: {e}")))?;
        let mut map = BTreeMap::new();
        for key in meta.custom_keys().map_err(|e| err(e.to_string()))? {
            if let Some(v) = meta.custom(&key) {
                map.insert(key, v);
            }
        }
        drop(meta);
        let card = ModelCard::from_metadata(name, &sha256_hex(bytes), &map)?;
        // The input: [batch, C, N] float32.
        let input = session
            .inputs()
            .iter()
            .find(|i| i.name() == INPUT)
            .ok_or_else(|| err(format!("no input named {INPUT:?}")))?;
        if let ValueType::Tensor { shape, .. } = input.dtype() {
            let want = [card.channels.len() as i64, card.window_samples as i64];
            if shape.len() != 3
                || (shape[1] >= 0 && shape[1] != want[0])
                || (shape[2] >= 0 && shape[2] != want[1])
            {
                return Err(err(format!(
                    "input {INPUT:?} has shape {:?}; its metadata says [batch, {}, {}]",
                    &shape[..],
                    want[0],
                    want[1]
                )));
            }
        } else {
            return Err(err(format!("input {INPUT:?} is not a tensor")));
        }
        let names: Vec<&str> = session.outputs().iter().map(|o| o.name()).collect();
        for o in OUTPUTS {
            if !names.contains(&o) {
                return Err(err(format!(
                    "no output named {o:?} (it has {})",
                    names.join(", ")
                )));
            }
        }
        let has_direction = names.contains(&DIRECTION);
        let has_log_std = match LOG_STD.map(|o| names.contains(&o)) {
            [true, true] => true,
            [false, false] => false,
            _ => {
                return Err(err(format!(
                    "it has one of {} but not the other",
                    LOG_STD.join(" and ")
                )))
            }
        };
        Ok(Self {
            session,
            card,
            has_direction,
            has_log_std,
        })
    }

    /// Runs `batch` windows laid out \[window\]\[channel\]\[sample\] in `x`.
    pub fn infer(&mut self, x: Vec<f32>, batch: usize) -> Result<Vec<RawOutput>, AnnotateError> {
        let (c, n) = (self.card.channels.len(), self.card.window_samples);
        assert_eq!(x.len(), batch * c * n, "input laid out [batch, C, N]");
        let name = self.card.name.clone();
        let err = move |e: ort::Error| AnnotateError::Model {
            model: name.clone(),
            problem: format!("inference failed: {e}"),
        };
        let tensor = Tensor::from_array(([batch, c, n], x)).map_err(&err)?;
        let outputs = self.session.run(ort::inputs![INPUT => tensor]).map_err(&err)?;
        let take = |key: &str, per: usize| -> Result<Vec<f32>, AnnotateError> {
            let (shape, data) = outputs[key].try_extract_tensor::<f32>().map_err(&err)?;
            if data.len() != batch * per {
                return Err(AnnotateError::Model {
                    model: self.card.name.clone(),
                    problem: format!(
                        "output {key:?} has shape {:?}, expected {batch} × {per}",
                        &shape[..]
                    ),
                });
            }
            Ok(data.to_vec())
        };
        let hs = take("hs", 1)?;
        let tp = take("tp", 1)?;
        let p = take("sector_probabilities", 12)?;
        let d = if self.has_direction {
            Some(take(DIRECTION, 2)?)
        } else {
            None
        };
        let sd = if self.has_log_std {
            Some((take(LOG_STD[0], 1)?, take(LOG_STD[1], 1)?))
        } else {
            None
        };
        Ok((0..batch)
            .map(|b| RawOutput {
                hs: f64::from(hs[b]),
                tp: f64::from(tp[b]),
                probabilities: std::array::from_fn(|k| f64::from(p[b * 12 + k])),
                direction_sincos: d.as_ref().map(|d| [f64::from(d[2 * b]), f64::from(d[2 * b + 1])]),
                hs_log_std: sd.as_ref().map(|s| f64::from(s.0[b])),
                tp_log_std: sd.as_ref().map(|s| f64::from(s.1[b])),
            })
            .collect())
    }
}
