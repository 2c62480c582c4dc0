//! The MCAP adapter of the simulator: channels, attachments and the file, around `run_case`.

use std::path::Path;

use serde::Serialize;

use super::case::{build_sea, run_case, CaseConfig, CaseError, CaseSummary, Emitted, VesselModel};
use super::imu::Rig;
use crate::messages::*;
use crate::recording::{ChannelHandle, RecordingError, RecordingWriter, WriterOptions};

/// A case that failed: in its set-up or physics, or in writing the file.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// The case cannot be set up or its simulation fails.
    #[error(transparent)]
    Case(#[from] CaseError),
    /// The recording cannot be written.
    #[error(transparent)]
    Recording(#[from] RecordingError),
}

impl SimulateError {
    /// Whether the recording could not be written because the disk is full (or the quota
    /// spent): every later case would fail the same way.
    pub fn exhausts_storage(&self) -> bool {
        matches!(self, Self::Recording(e) if e.exhausts_storage())
    }
}

/// What the file says about the vessel model it was simulated with.
#[derive(Debug, Serialize)]
struct VesselAttachment<'a> {
    name: &'a str,
    /// SHA-256 of the vessel file (the identity models are checked against).
    sha256: &'a str,
    scale: Option<f64>,
    lpp_m: f64,
    breadth_m: f64,
    draught_m: f64,
    mass_kg: f64,
    frequency_range_rad_s: (f64, f64),
    roll_damping_calibration: &'a super::vessel::RollCalibration,
    added_mass_infinite: Vec<Vec<f64>>,
    fluid_memory_fit: Vec<FitSummary>,
    thrusters: &'a super::vessel::ThrusterData,
}

/// A vessel by name and the SHA-256 of its vessel file, as a simulated recording's
/// `vessel.json` names it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, serde::Deserialize)]
pub struct VesselId {
    /// The vessel's name.
    pub name: String,
    /// SHA-256 of its vessel file; absent in recordings made before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sha256: Option<String>,
}

/// The vessel a recording's `vessel.json` attachment names, if it has one (lab recordings
/// have none).
pub fn recorded_vessel(rec: &crate::recording::Recording) -> Result<Option<VesselId>, RecordingError> {
    let Some(v) = rec.attachment_json("vessel.json")? else {
        return Ok(None);
    };
    let text = |k: &str| v.get(k).and_then(|x| x.as_str()).map(str::to_string);
    Ok(text("name").map(|name| VesselId {
        name,
        sha256: text("sha256"),
    }))
}

/// One fluid-memory model's fit, as recorded in the file.
#[derive(Debug, Serialize)]
struct FitSummary {
    dof: (usize, usize),
    order: usize,
    a_inf: f64,
    rel_error: f64,
    max_rel_error_wave_band: f64,
}

/// Channels of one simulated file: only those the case records (a topic with no messages
/// would show as an empty channel in every viewer).
struct Channels {
    label: ChannelHandle,
    imus: Vec<ChannelHandle>,
    pose: Option<ChannelHandle>,
    measurement: Option<ChannelHandle>,
    motion: Option<ChannelHandle>,
    acc: Option<ChannelHandle>,
    wave: Option<ChannelHandle>,
    guidance: Option<ChannelHandle>,
    observer: Option<ChannelHandle>,
    thrust: Option<ChannelHandle>,
    tf: ChannelHandle,
    scene: Option<ChannelHandle>,
}

/// The channel of `topic`, declared only when the case records it.
fn declared<T: crate::messages::MessageType>(
    w: &mut RecordingWriter,
    recorded: bool,
    topic: &str,
) -> Result<Option<ChannelHandle>, RecordingError> {
    recorded.then(|| w.channel::<T>(topic)).transpose()
}

/// Writes `m` on `ch`, a channel the case records (the simulator emits nothing else).
fn put<T: crate::messages::MessageType>(
    w: &mut RecordingWriter,
    ch: Option<ChannelHandle>,
    t: u64,
    m: &T,
) -> Result<(), RecordingError> {
    match ch {
        Some(ch) => w.write(ch, t, m),
        None => Ok(()),
    }
}

/// How often the scene (hull and wave arrow) is repeated [s], so that a viewer that starts
/// playing in the middle of a record finds it.
const SCENE_PERIOD_S: f64 = 10.0;

/// The hull of the vessel and the direction of its sea, for Foxglove's 3D panel.
fn scene(model: &VesselModel, case: &CaseConfig, t_ns: u64) -> SceneUpdate {
    let v = &model.vessel;
    let (direction, label) = match &case.sea {
        super::case::SeaConfig::Calm {} => (None, String::new()),
        sea => (
            Some(sea.direction_deg()),
            format!("waves to {:.0}° (relative)", sea.direction_deg()),
        ),
    };
    SceneUpdate::vessel(
        Time::from_nanos(t_ns),
        v.lpp,
        v.breadth,
        v.draught,
        direction,
        &label,
    )
}

/// The attachment written last, with what the run reports (the realised Hs and Tp, the DP
/// errors, the vessel's natural periods, warnings): the case's [`CaseSummary`].
pub const SUMMARY_ATTACHMENT: &str = "summary.json";

/// `vessel.json`, `rig.json` (the nominal rig) and `case.json` (the configuration and the sea's
/// components), written before any message.
fn attach_description(
    w: &mut RecordingWriter,
    model: &VesselModel,
    case: &CaseConfig,
    sea: &super::waves::Sea,
    rig: &Rig,
) -> Result<(), RecordingError> {
    let v = &model.vessel;
    let vessel = VesselAttachment {
        name: &v.name,
        sha256: &v.sha256,
        scale: v.scale,
        lpp_m: v.lpp,
        breadth_m: v.breadth,
        draught_m: v.draught,
        mass_kg: v.mass,
        frequency_range_rad_s: v.frequency_range(),
        roll_damping_calibration: &model.roll,
        added_mass_infinite: (0..6)
            .map(|i| (0..6).map(|j| model.a_inf[(i, j)]).collect())
            .collect(),
        fluid_memory_fit: model
            .fit
            .iter()
            .map(|r| FitSummary {
                dof: (r.row, r.col),
                order: r.order,
                a_inf: r.a_inf,
                rel_error: r.rel_error,
                max_rel_error_wave_band: r.max_rel_error_wave_band,
            })
            .collect(),
        thrusters: &v.thrusters,
    };
    let t0 = case.epoch_ns;
    w.attach_json("vessel.json", t0, &vessel)?;
    w.attach_json("rig.json", t0, &rig.nominal())?;
    w.attach_json(
        "case.json",
        t0,
        &serde_json::json!({ "config": case, "sea_components": sea.components, "sea_direction_ned_rad": sea.direction }),
    )?;
    Ok(())
}

/// Simulates `case` and writes it to `path` (atomically; nothing is left behind on failure).
pub fn simulate_to_file(
    model: &VesselModel,
    case: &CaseConfig,
    path: &Path,
    options: &WriterOptions,
) -> Result<CaseSummary, SimulateError> {
    // Check the sea before creating anything.
    let (sea, ..) = build_sea(case)?;
    let mut w = RecordingWriter::create(path, options)?;
    let rig = case.rig.clone().unwrap_or_else(Rig::thesis_table_10);
    // What describes the recording goes first, so a file cut short keeps it.
    attach_description(&mut w, model, case, &sea, &rig)?;
    let r = &case.record;
    let dp = case.dp.enabled && r.dp_hz > 0.0;
    let ch = Channels {
        label: w.channel::<SeaState>("/sea_state/truth")?,
        imus: if r.imu {
            rig.imus
                .iter()
                .map(|i| w.channel::<Imu>(&format!("/imu/{}", i.id)))
                .collect::<Result<_, _>>()?
        } else {
            Vec::new()
        },
        pose: declared::<PoseInFrame>(&mut w, r.pose_hz > 0.0, "/vessel/pose")?,
        measurement: declared::<PoseInFrame>(&mut w, r.measurement_hz > 0.0, "/dp/measurement")?,
        motion: declared::<VesselMotion>(&mut w, r.motion_hz > 0.0, "/truth/motion")?,
        acc: declared::<BodyAcceleration>(&mut w, r.co_acceleration_hz > 0.0, "/truth/co_acceleration")?,
        wave: declared::<WaveElevation>(&mut w, r.wave_elevation_hz > 0.0, "/truth/wave_elevation")?,
        guidance: declared::<DpGuidance>(&mut w, dp, "/dp/guidance")?,
        observer: declared::<DpObserver>(&mut w, dp, "/dp/observer")?,
        thrust: declared::<DpThrust>(&mut w, dp, "/dp/thrust")?,
        tf: w.channel::<FrameTransform>(TF_TOPIC)?,
        scene: declared::<SceneUpdate>(&mut w, r.pose_hz > 0.0, SCENE_TOPIC)?,
    };
    // The frames for Foxglove: each IMU in the body (the rig as described), once at the start;
    // the body in NED with every pose.
    for f in FrameTransform::of_rig(&rig.nominal(), Time::from_nanos(case.epoch_ns)) {
        w.write(ch.tf, case.epoch_ns, &f)?;
    }
    let period_ns = seconds_to_nanos(SCENE_PERIOD_S);
    let mut next_scene = case.epoch_ns;
    let summary = run_case(model, case, |t, m| match m {
        Emitted::Label(x) => w.write(ch.label, t, &x),
        Emitted::Imu(i, x) => put(&mut w, ch.imus.get(i).copied(), t, &x),
        Emitted::Pose(x) => {
            put(&mut w, ch.pose, t, &x)?;
            w.write(ch.tf, t, &FrameTransform::of_pose(&x))?;
            if t >= next_scene {
                next_scene = t + period_ns;
                put(&mut w, ch.scene, t, &scene(model, case, t))?;
            }
            Ok(())
        }
        Emitted::Measurement(x) => put(&mut w, ch.measurement, t, &x),
        Emitted::Motion(x) => put(&mut w, ch.motion, t, &x),
        Emitted::CoAcceleration(x) => put(&mut w, ch.acc, t, &x),
        Emitted::WaveElevation(x) => put(&mut w, ch.wave, t, &x),
        Emitted::Guidance(x) => put(&mut w, ch.guidance, t, &x),
        Emitted::Observer(x) => put(&mut w, ch.observer, t, &x),
        Emitted::Thrust(x) => put(&mut w, ch.thrust, t, &x),
    })??;
    w.attach_json(SUMMARY_ATTACHMENT, case.epoch_ns, &summary)?;
    w.finish()?;
    Ok(summary)
}

/// The summary of a case already written to `path`, when the file is whole and holds `case`
/// (its `case.json` configuration is `case`, field by field); else why not. This is how a
/// campaign that was stopped resumes: the files it finished are kept, not simulated again.
pub fn recorded_summary(path: &Path, case: &CaseConfig) -> Result<CaseSummary, String> {
    let rec = crate::recording::Recording::open(path).map_err(|e| e.to_string())?;
    if let Some(w) = rec.recovery_warning() {
        return Err(format!("is incomplete ({w})"));
    }
    let recorded = rec
        .attachment_json("case.json")
        .map_err(|e| e.to_string())?
        .and_then(|c| c.get("config").cloned());
    let wanted = serde_json::to_value(case).map_err(|e| e.to_string())?;
    if recorded.as_ref() != Some(&wanted) {
        return Err("holds another case".into());
    }
    let summary = rec
        .attachment_json(SUMMARY_ATTACHMENT)
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("has no {SUMMARY_ATTACHMENT}"))?;
    serde_json::from_value(summary).map_err(|e| format!("{SUMMARY_ATTACHMENT}: {e}"))
}
