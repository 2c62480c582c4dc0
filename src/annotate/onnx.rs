//! ONNX Runtime through the `ort` crate, loaded dynamically: the library is `ORT_DYLIB_PATH`
//! when set, else the one the build took out of the PyPI `onnxruntime` wheel (build.rs). A
//! missing or too old library is a clear error before any model is touched (ort would otherwise
//! panic or hang on first use).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::OnceLock;

use ort::environment::Environment;
use ort::session::Session;
use ort::value::{Tensor, ValueType};
use sha2::{Digest, Sha256};

use super::{AnnotateError, ModelCard, RawOutput};

/// The ONNX Runtime version the build fetched (ort 2.0.0-rc.15's API level).
pub const ORT_VERSION: &str = env!("SEASTATE_ORT_VERSION");

/// Where the ONNX Runtime library is looked for, in order.
pub fn library_path() -> Result<PathBuf, AnnotateError> {
    let (path, from) = match std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        Some(p) => (PathBuf::from(p), "ORT_DYLIB_PATH"),
        None => match env!("SEASTATE_ORT_DYLIB") {
            "" => {
                return Err(AnnotateError::Runtime(format!(
                    "ONNX Runtime was not obtained when seastate was built (no Python or no network then); \
                     set ORT_DYLIB_PATH to libonnxruntime.so {ORT_VERSION} (in the PyPI wheel: pip download \
                     onnxruntime=={ORT_VERSION}, file onnxruntime/capi/libonnxruntime.so.{ORT_VERSION}) or rebuild"
                )))
            }
            p => (PathBuf::from(p), "the build"),
        },
    };
    if !path.is_file() {
        return Err(AnnotateError::Runtime(format!(
            "ONNX Runtime library {} (from {from}) does not exist; set ORT_DYLIB_PATH to libonnxruntime.so \
             {ORT_VERSION}, or rebuild to fetch it again",
            path.display()
        )));
    }
    Ok(path)
}

static RUNTIME: OnceLock<Result<Environment, String>> = OnceLock::new();

/// The process's ONNX Runtime environment, loaded on first use.
pub fn runtime() -> Result<&'static Environment, AnnotateError> {
    RUNTIME
        .get_or_init(|| {
            let path = library_path().map_err(|e| e.to_string())?;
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

    /// Runs `batch` windows laid out [window][channel][sample] in `x`.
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
