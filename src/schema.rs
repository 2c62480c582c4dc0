//! The message schemas of the channel contract, embedded in the binary.
//!
//! Every schema in `schemas/` is compiled in here and registered, by its exact name, in every
//! file a stage writes. Foxglove's well-known schemas are kept byte-for-byte as Foxglove
//! publishes them (npm `@foxglove/schemas` 2.1.0, see `schemas/foxglove/README.md`), so
//! recordings open in Foxglove's panels.

use std::collections::HashMap;
use std::sync::OnceLock;

/// The schema encoding of every schema the project writes (MCAP well-known encoding).
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// The message encoding of every channel the project writes.
pub const MESSAGE_ENCODING: &str = "json";

/// One embedded schema: its registered name and the exact bytes written into files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SchemaDef {
    /// The name it is registered under, e.g. `seastate.Imu`.
    pub name: &'static str,
    /// The schema's JSON text, byte for byte as in `schemas/`.
    pub data: &'static [u8],
}

macro_rules! embedded {
    ($( $name:literal => $path:literal ),* $(,)?) => {
        /// All schemas of the channel contract.
        pub const SCHEMAS: &[SchemaDef] = &[
            $( SchemaDef { name: $name, data: include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/schemas/", $path)) }, )*
        ];
    };
}

embedded! {
    "foxglove.PoseInFrame" => "foxglove/PoseInFrame.json",
    "foxglove.FrameTransform" => "foxglove/FrameTransform.json",
    "foxglove.SceneUpdate" => "foxglove/SceneUpdate.json",
    "seastate.Imu" => "seastate/Imu.json",
    "seastate.BodyAcceleration" => "seastate/BodyAcceleration.json",
    "seastate.VesselMotion" => "seastate/VesselMotion.json",
    "seastate.WaveElevation" => "seastate/WaveElevation.json",
    "seastate.SeaState" => "seastate/SeaState.json",
    "seastate.SeaStateEstimate" => "seastate/SeaStateEstimate.json",
    "seastate.QualisysBody" => "seastate/QualisysBody.json",
    "seastate.DpGuidance" => "seastate/DpGuidance.json",
    "seastate.DpObserver" => "seastate/DpObserver.json",
    "seastate.DpThrust" => "seastate/DpThrust.json",
    "seastate.FusionDiagnostics" => "seastate/FusionDiagnostics.json",
}

/// The embedded schema registered under `name`, if the project has one.
pub fn lookup(name: &str) -> Option<&'static SchemaDef> {
    SCHEMAS.iter().find(|s| s.name == name)
}

/// A message that does not satisfy its schema, or a schema that cannot be compiled.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SchemaError {
    /// The schema's bytes do not parse as JSON.
    #[error("schema {name} is not valid JSON: {detail}")]
    NotJson {
        /// The name the schema is registered under.
        name: String,
        /// What the JSON parser reported.
        detail: String,
    },
    /// The schema is JSON but not a JSON Schema the validator can compile.
    #[error("schema {name} is not a usable JSON Schema: {detail}")]
    Invalid {
        /// The name the schema is registered under.
        name: String,
        /// What the schema compiler reported.
        detail: String,
    },
    /// A message's bytes do not parse as JSON; holds what the JSON parser reported.
    #[error("message is not valid JSON: {0}")]
    MessageNotJson(String),
    /// A message does not satisfy its schema.
    #[error("message does not match schema {name}: {detail}")]
    Mismatch {
        /// The name of the schema it was checked against.
        name: String,
        /// The first failing field, by its JSON pointer, and what is wrong with it.
        detail: String,
    },
}

/// A compiled JSON Schema that checks messages.
pub struct Validator {
    name: String,
    inner: jsonschema::Validator,
}

impl std::fmt::Debug for Validator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Validator")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl Validator {
    /// Compiles the schema `data` registered under `name`.
    pub fn compile(name: &str, data: &[u8]) -> Result<Self, SchemaError> {
        let value: serde_json::Value = serde_json::from_slice(data).map_err(|e| SchemaError::NotJson {
            name: name.to_string(),
            detail: e.to_string(),
        })?;
        let inner = jsonschema::validator_for(&value).map_err(|e| SchemaError::Invalid {
            name: name.to_string(),
            detail: e.to_string(),
        })?;
        Ok(Self {
            name: name.to_string(),
            inner,
        })
    }

    /// Checks a parsed message; the error names the first failing field by its JSON pointer.
    pub fn check_value(&self, message: &serde_json::Value) -> Result<(), SchemaError> {
        match self.inner.iter_errors(message).next() {
            None => Ok(()),
            Some(err) => {
                let at = err.instance_path().to_string();
                let at = if at.is_empty() { "/".to_string() } else { at };
                Err(SchemaError::Mismatch {
                    name: self.name.clone(),
                    detail: format!("at {at}: {err}"),
                })
            }
        }
    }

    /// Parses and checks a JSON-encoded message.
    pub fn check(&self, message: &[u8]) -> Result<(), SchemaError> {
        let value: serde_json::Value =
            serde_json::from_slice(message).map_err(|e| SchemaError::MessageNotJson(e.to_string()))?;
        self.check_value(&value)
    }
}

/// The compiled validator of an embedded schema, built once per process.
pub fn embedded_validator(name: &str) -> Option<&'static Validator> {
    static CACHE: OnceLock<HashMap<&'static str, Validator>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| {
        SCHEMAS
            .iter()
            .map(|s| {
                let v = Validator::compile(s.name, s.data)
                    .unwrap_or_else(|e| panic!("embedded schema {} is broken: {e}", s.name));
                (s.name, v)
            })
            .collect()
    });
    cache.get(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn has_ref(v: &serde_json::Value) -> bool {
        match v {
            serde_json::Value::Object(m) => m.contains_key("$ref") || m.values().any(has_ref),
            serde_json::Value::Array(a) => a.iter().any(has_ref),
            _ => false,
        }
    }

    #[test]
    fn every_embedded_schema_follows_foxglove_rules() {
        for s in SCHEMAS {
            let v: serde_json::Value = serde_json::from_slice(s.data).unwrap();
            assert_eq!(v["type"], "object", "{}: top level must be an object", s.name);
            assert_eq!(
                v["title"], s.name,
                "{}: title must be the registered name",
                s.name
            );
            assert!(!has_ref(&v), "{}: $ref is not allowed", s.name);
            assert!(embedded_validator(s.name).is_some());
        }
    }

    #[test]
    fn names_are_unique() {
        let mut names: Vec<_> = SCHEMAS.iter().map(|s| s.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), SCHEMAS.len());
    }

    #[test]
    fn validator_names_the_failing_field() {
        let v = embedded_validator("seastate.Imu").unwrap();
        let bad = br#"{"timestamp":{"sec":1,"nsec":0},"frame_id":"imu1",
            "angular_velocity":{"x":0,"y":0,"z":0},"linear_acceleration":{"x":0,"y":"a","z":0}}"#;
        let err = v.check(bad).unwrap_err().to_string();
        assert!(err.contains("/linear_acceleration/y"), "{err}");
        assert!(v.check(b"{not json").is_err());
    }
}
