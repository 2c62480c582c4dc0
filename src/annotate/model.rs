//! Which model annotate runs: a file, or the default one built into the binary; and the parity
//! check of an exported model against the outputs its training framework wrote for it
//! (`<model>.parity.json`, training/seastate_train/export.py).

use std::borrow::Cow;
use std::path::Path;

use serde::Deserialize;

use super::onnx::OnnxModel;
use super::AnnotateError;

/// The default model: trained by `training/train.py` on the `realistic` campaign (model card:
/// docs/model-card.md).
pub const DEFAULT_MODEL: &[u8] = include_bytes!("../../models/default.onnx");

/// The name annotate reports for the default model.
pub const DEFAULT_MODEL_NAME: &str = "default (models/default.onnx, built in)";

/// The regular-wave model: trained on the `basin-regular` campaign (labels H and T).
pub const REGULAR_MODEL: &[u8] = include_bytes!("../../models/regular.onnx");

/// The models built into the binary, by the name `--model` takes: (name, bytes, display name).
pub const BUILT_IN: &[(&str, &[u8], &str)] = &[
    ("default", DEFAULT_MODEL, DEFAULT_MODEL_NAME),
    (
        "regular",
        REGULAR_MODEL,
        "regular (models/regular.onnx, built in)",
    ),
];

/// `path` as a bare name (no path separator, no extension): what names a built-in model.
fn bare_name(path: &Path) -> Option<&str> {
    path.to_str().filter(|s| !s.contains(['/', '\\', '.']))
}

/// The built-in model a `--model` value names: a bare name in [`BUILT_IN`].
pub fn built_in(path: &Path) -> Option<(&'static [u8], &'static str)> {
    let s = bare_name(path)?;
    BUILT_IN
        .iter()
        .find(|(n, _, _)| *n == s)
        .map(|(_, b, d)| (*b, *d))
}

/// The bytes and display name of `path` (a file, or a built-in model's name), or of the
/// built-in default when `path` is `None`.
pub fn model_bytes(path: Option<&Path>) -> Result<(Cow<'static, [u8]>, String), AnnotateError> {
    let Some(p) = path else {
        return Ok((Cow::Borrowed(DEFAULT_MODEL), DEFAULT_MODEL_NAME.to_string()));
    };
    if let Some((b, d)) = built_in(p) {
        return Ok((Cow::Borrowed(b), d.to_string()));
    }
    let name = p.display().to_string();
    let bytes = std::fs::read(p).map_err(|e| AnnotateError::Model {
        model: name.clone(),
        problem: if bare_name(p).is_some() {
            format!(
                "cannot read it ({e}), and it is not a built-in model ({})",
                BUILT_IN.iter().map(|b| b.0).collect::<Vec<_>>().join(", ")
            )
        } else {
            format!("cannot read it: {e}")
        },
    })?;
    Ok((Cow::Owned(bytes), name))
}

/// A parity file: inputs and the training framework's outputs on them.
#[derive(Debug, Clone, Deserialize)]
pub struct ParityFile {
    /// Version of the parity file's layout; 1, the one this build reads.
    pub format_version: u32,
    /// Hex SHA-256 of the ONNX file the parity file was written for.
    pub model_sha256: String,
    /// Largest difference allowed between ONNX Runtime's and the framework's values (the recipe
    /// writes 1e-4).
    pub tolerance: f64,
    /// Where the input windows come from, in words (e.g. the first 16 of the test split); empty
    /// when it does not say.
    #[serde(default)]
    pub source: String,
    /// Shape of `input`: `[window, channel, sample]`.
    pub input_shape: Vec<usize>,
    /// The input windows' values, laid out `[window][channel][sample]`: float32 values written
    /// as exact decimals.
    pub input: Vec<f64>,
    /// The framework's outputs on those windows.
    pub outputs: ParityOutputs,
    /// The domain features of the same windows as the recipe computed them.
    #[serde(default)]
    pub domain_features: Option<ParityFeatures>,
}

/// The recipe's domain features of the parity windows.
#[derive(Debug, Clone, Deserialize)]
pub struct ParityFeatures {
    /// The band \[Hz\] the features were computed in (the model's `band_hz`).
    pub band_hz: [f64; 2],
    /// Sample rate \[Hz\] of the windows.
    pub sample_rate_hz: f64,
    /// \[window\]\[feature\]
    pub values: Vec<Vec<f64>>,
}

/// The training framework's outputs on the parity windows, one tensor per model output.
#[derive(Debug, Clone, Deserialize)]
pub struct ParityOutputs {
    /// Hs \[m\], one per window.
    pub hs: ParityTensor,
    /// Tp \[s\], one per window.
    pub tp: ParityTensor,
    /// The 12 sector probabilities of each window.
    pub sector_probabilities: ParityTensor,
    /// (sin β, cos β) of each window, when the model has a continuous direction head.
    #[serde(default)]
    pub direction_sincos: Option<ParityTensor>,
    /// Standard deviation of ln Hs of each window, when the model gives them.
    #[serde(default)]
    pub hs_log_std: Option<ParityTensor>,
    /// Standard deviation of ln Tp of each window, when the model gives them.
    #[serde(default)]
    pub tp_log_std: Option<ParityTensor>,
}

/// One output as the framework wrote it.
#[derive(Debug, Clone, Deserialize)]
pub struct ParityTensor {
    /// Its shape, window first.
    pub shape: Vec<usize>,
    /// Its values, flattened in row-major order.
    pub values: Vec<f64>,
}

/// The largest difference per output between ONNX Runtime and the framework.
#[derive(Debug, Clone, PartialEq)]
pub struct ParityReport {
    /// Windows run through the model.
    pub windows: usize,
    /// The parity file's tolerance.
    pub tolerance: f64,
    /// (output, largest |ONNX Runtime − framework|).
    pub max_abs_diff: Vec<(&'static str, f64)>,
}

impl ParityReport {
    /// The largest difference over all outputs.
    pub fn worst(&self) -> f64 {
        self.max_abs_diff.iter().map(|(_, d)| *d).fold(0.0, f64::max)
    }

    /// Whether the largest difference is within the tolerance.
    pub fn passed(&self) -> bool {
        self.worst() <= self.tolerance
    }
}

impl ParityFile {
    /// Parses a parity file; the error says what is wrong with it.
    pub fn parse(text: &str) -> Result<Self, String> {
        let p: Self = serde_json::from_str(text).map_err(|e| format!("not a parity file: {e}"))?;
        if p.format_version != 1 {
            return Err(format!("format_version {} is not 1", p.format_version));
        }
        let n: usize = p.input_shape.iter().product();
        if p.input_shape.len() != 3 || n != p.input.len() {
            return Err(format!(
                "input_shape {:?} does not hold the {} input values",
                p.input_shape,
                p.input.len()
            ));
        }
        if p.tolerance.is_nan() || p.tolerance <= 0.0 {
            return Err(format!("tolerance {} is not positive", p.tolerance));
        }
        Ok(p)
    }
}

/// Runs the parity inputs through `model` and compares every output with the framework's.
/// The input values are float32 written as exact decimals, so the cast gives the same bits.
pub fn check_parity(model: &mut OnnxModel, parity: &ParityFile) -> Result<ParityReport, AnnotateError> {
    let [batch, c, n] = [
        parity.input_shape[0],
        parity.input_shape[1],
        parity.input_shape[2],
    ];
    let name = model.card.name.clone();
    let bad = |problem: String| AnnotateError::Model {
        model: name.clone(),
        problem,
    };
    if (c, n) != (model.card.channels.len(), model.card.window_samples) {
        return Err(bad(format!(
            "the parity file's windows are {c} × {n}, the model's {} × {}",
            model.card.channels.len(),
            model.card.window_samples
        )));
    }
    let x: Vec<f32> = parity.input.iter().map(|&v| v as f32).collect();
    let got = model.infer(x, batch)?;
    let o = &parity.outputs;
    let mut diffs = Vec::new();
    let mut compare =
        |key: &'static str, want: &ParityTensor, per: usize, pick: &dyn Fn(usize, usize) -> f64| {
            if want.values.len() != batch * per {
                return Err(bad(format!(
                    "parity output {key:?} has {} values, expected {batch} × {per}",
                    want.values.len()
                )));
            }
            let worst = (0..batch)
                .flat_map(|b| (0..per).map(move |k| (b, k)))
                .map(|(b, k)| (pick(b, k) - want.values[b * per + k]).abs())
                .fold(0.0, f64::max);
            diffs.push((key, worst));
            Ok(())
        };
    compare("hs", &o.hs, 1, &|b, _| got[b].hs)?;
    compare("tp", &o.tp, 1, &|b, _| got[b].tp)?;
    compare("sector_probabilities", &o.sector_probabilities, 12, &|b, k| {
        got[b].probabilities[k]
    })?;
    if let Some(d) = &o.direction_sincos {
        if got.iter().any(|g| g.direction_sincos.is_none()) {
            return Err(bad(
                "the parity file has direction_sincos; the model does not".into()
            ));
        }
        compare("direction_sincos", d, 2, &|b, k| {
            got[b].direction_sincos.expect("checked above")[k]
        })?;
    }
    for (key, want, pick) in [
        (
            "hs_log_std",
            &o.hs_log_std,
            (|g: &super::RawOutput| g.hs_log_std) as fn(&super::RawOutput) -> Option<f64>,
        ),
        ("tp_log_std", &o.tp_log_std, |g: &super::RawOutput| g.tp_log_std),
    ] {
        if let Some(want) = want {
            if got.iter().any(|g| pick(g).is_none()) {
                return Err(bad(format!("the parity file has {key}; the model does not")));
            }
            compare(key, want, 1, &|b, _| pick(&got[b]).expect("checked above"))?;
        }
    }
    if let Some(f) = &parity.domain_features {
        if f.values.len() != batch {
            return Err(bad(format!(
                "parity domain_features has {} windows, the input {batch}",
                f.values.len()
            )));
        }
        let mut worst = 0.0f64;
        for (b, want) in f.values.iter().enumerate() {
            let w: Vec<Vec<f64>> = (0..c)
                .map(|ch| {
                    parity.input[(b * c + ch) * n..(b * c + ch + 1) * n]
                        .iter()
                        .map(|&v| f64::from(v as f32))
                        .collect()
                })
                .collect();
            let refs: Vec<&[f64]> = w.iter().map(Vec::as_slice).collect();
            let mine = super::domain::features(&refs, f.sample_rate_hz, f.band_hz);
            if mine.len() != want.len() {
                return Err(bad(format!(
                    "parity domain_features has {} features per window, this build computes {}",
                    want.len(),
                    mine.len()
                )));
            }
            worst = mine
                .iter()
                .zip(want)
                .map(|(a, b)| (a - b).abs())
                .fold(worst, f64::max);
        }
        diffs.push(("domain_features", worst));
    }
    Ok(ParityReport {
        windows: batch,
        tolerance: parity.tolerance,
        max_abs_diff: diffs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parity_files_with_inconsistent_shapes_are_refused() {
        let ok = r#"{"format_version":1,"model_sha256":"x","tolerance":1e-4,"input_shape":[1,1,2],
            "input":[0.5,1.0],"outputs":{"hs":{"shape":[1],"values":[0.1]},"tp":{"shape":[1],"values":[1.0]},
            "sector_probabilities":{"shape":[1,12],"values":[0,0,0,0,0,0,0,0,0,0,0,1]}}}"#;
        assert!(ParityFile::parse(ok).is_ok());
        let short = ok.replace("[0.5,1.0]", "[0.5]");
        assert!(ParityFile::parse(&short).unwrap_err().contains("input_shape"));
        let v2 = ok.replace("\"format_version\":1", "\"format_version\":2");
        assert!(ParityFile::parse(&v2).unwrap_err().contains("format_version"));
    }

    #[test]
    fn the_default_model_is_an_onnx_file_with_seastate_metadata() {
        // ONNX is protobuf; the training recipe writes seastate.* metadata_props keys.
        assert!(DEFAULT_MODEL.len() > 10_000);
        let text = String::from_utf8_lossy(DEFAULT_MODEL);
        for key in [
            "seastate.window_s",
            "seastate.sample_rate_hz",
            "seastate.channels",
        ] {
            assert!(text.contains(key), "{key} missing from the default model");
        }
    }
}
