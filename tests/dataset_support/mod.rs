//! Test support for the dataset stage: short simulated cases, fused through the library.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use seastate::fuse::output::{fuse_file, FuseFileOptions};
use seastate::fuse::FuseConfig;
use seastate::recording::{copy_recording, Recording, RecordingWriter, WriterOptions};
use seastate::simulate::case::{CaseConfig, DpCase, Record, SeaConfig, VesselModel};
use seastate::simulate::output::simulate_to_file;
use seastate::simulate::vessel::Vessel;
use seastate::simulate::waves::{Realisation, Spectrum};

pub fn model() -> &'static VesselModel {
    static MODEL: OnceLock<VesselModel> = OnceLock::new();
    MODEL.get_or_init(|| VesselModel::prepare(Vessel::csad()).unwrap())
}

/// An irregular ITTC case (thesis realisation), IMUs at 100 Hz, pose at 50 Hz.
pub fn case(id: &str, hs: f64, tp: f64, direction: f64, duration: f64, seed: u64) -> CaseConfig {
    CaseConfig {
        id: id.into(),
        duration_s: duration,
        dt_s: 0.01,
        seed,
        epoch_ns: 0,
        sea: SeaConfig::Irregular {
            spectrum: Spectrum::Ittc { hs, tp },
            realisation: Realisation::THESIS,
            direction_deg: direction,
        },
        drift: false,
        dp: DpCase::default(),
        imu_rate_hz: 100.0,
        rig: None,
        record: Record {
            imu: true,
            pose_hz: 50.0,
            ..Record::nothing()
        },
        initial_offset: [0.0; 6],
        earth_rate_latitude_deg: None,
        vessel_perturbation: None,
        interpolation: Default::default(),
        sea_state: None,
    }
}

/// Simulates `c` into `dir/<id>-raw.mcap`.
pub fn simulate(dir: &Path, c: &CaseConfig) -> PathBuf {
    let p = dir.join(format!("{}-raw.mcap", c.id));
    simulate_to_file(model(), c, &p, &WriterOptions::stage("simulate").force(true)).unwrap();
    p
}

/// Fuses `input` into `output` (at `rate` Hz when given).
pub fn fuse(input: &Path, output: &Path, rate: Option<f64>) -> PathBuf {
    let opts = FuseFileOptions {
        config: FuseConfig {
            output_rate_hz: rate,
            ..FuseConfig::default()
        },
        writer: WriterOptions::stage("fuse").force(true),
        ..Default::default()
    };
    fuse_file(input, output, &opts).unwrap();
    output.to_path_buf()
}

/// Simulates and fuses `c` into `dir/<id>.mcap`.
pub fn simulated_and_fused(dir: &Path, c: &CaseConfig) -> PathBuf {
    let raw = simulate(dir, c);
    let out = fuse(&raw, &dir.join(format!("{}.mcap", c.id)), None);
    std::fs::remove_file(raw).unwrap();
    out
}

/// A copy of `input` at `output` without the topics in `skip`.
pub fn copy_without(input: &Path, output: &Path, skip: &[&str]) -> PathBuf {
    let rec = Recording::open(input).unwrap();
    let mut w = RecordingWriter::create(output, &WriterOptions::stage("copy").force(true)).unwrap();
    copy_recording(&rec, &mut w, skip).unwrap();
    w.finish().unwrap();
    output.to_path_buf()
}

/// Paths as strings for a command line.
pub fn args(paths: &[&Path]) -> Vec<String> {
    paths.iter().map(|p| p.display().to_string()).collect()
}
