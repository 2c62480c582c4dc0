//! Test support: a small, physically consistent recording written through the library.
//!
//! The motion is prescribed, not simulated: pure heave z(t) = −a·cos(ωt) (z down, so the hull
//! rises with a crest) and no rotation. With no rotation every IMU, wherever it sits, feels the
//! same specific force f = a_CO − g = (0, 0, a·ω²·cos(ωt) − g) in {b} = {s} (Fossen 2011,
//! eq. 14.4 with ω = 0), which makes every channel checkable by hand.
#![allow(dead_code)]

pub mod alloc;
pub mod mutate;

use std::path::Path;

use seastate::messages::*;
use seastate::recording::{RecordingWriter, WriterOptions};

/// Standard gravity [m/s²].
pub const G: f64 = 9.80665;

#[derive(Debug, Clone)]
pub struct Example {
    /// Record length [s].
    pub duration: f64,
    /// Sample rate of the IMU and truth channels [Hz]; the pose runs at 10 Hz.
    pub rate: f64,
    /// Wave height H [m] (model scale) and period T [s].
    pub height: f64,
    pub period: f64,
    pub direction_deg: f64,
    pub imus: usize,
    pub chunk_size: u64,
}

impl Default for Example {
    fn default() -> Self {
        Self {
            duration: 10.0,
            rate: 100.0,
            height: 0.04,
            period: 1.0,
            direction_deg: 180.0,
            imus: 4,
            chunk_size: 1 << 20,
        }
    }
}

impl Example {
    pub fn omega(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.period
    }

    /// Heave position, velocity and acceleration (z down) at time t.
    pub fn heave(&self, t: f64) -> [f64; 3] {
        let (a, w) = (0.5 * self.height, self.omega());
        let (s, c) = (w * t).sin_cos();
        [-a * c, a * w * s, a * w * w * c]
    }

    pub fn samples(&self) -> usize {
        (self.duration * self.rate).round() as usize
    }

    /// Writes the recording to `path`.
    pub fn write(&self, path: &Path) -> seastate::recording::Result<()> {
        let opts = WriterOptions {
            chunk_size: self.chunk_size,
            command_line: vec!["seastate-tests".into(), "example".into()],
            stage: "example".into(),
            ..WriterOptions::default()
        }
        .force(true);
        let mut w = RecordingWriter::create(path, &opts)?;
        let imus: Vec<_> = (1..=self.imus)
            .map(|i| w.channel::<Imu>(&format!("/imu/{i}")))
            .collect::<Result<_, _>>()?;
        let pose = w.channel::<PoseInFrame>("/vessel/pose")?;
        let motion = w.channel::<VesselMotion>("/truth/motion")?;
        let acc = w.channel::<BodyAcceleration>("/truth/co_acceleration")?;
        let wave = w.channel::<WaveElevation>("/truth/wave_elevation")?;
        let label = w.channel::<SeaState>("/sea_state/truth")?;
        let end = Time::from_nanos(seconds_to_nanos(self.duration));
        w.write(
            label,
            0,
            &SeaState {
                timestamp: Time::default(),
                hs: self.height,
                tp: self.period,
                direction_deg: self.direction_deg,
                sector: sector_of(self.direction_deg),
                kind: SeaKind::Regular,
                spectrum: SpectrumLabel {
                    name: "regular".into(),
                    gamma: None,
                    components: Some(1),
                    realisation: None,
                    ..Default::default()
                },
                sea_state: None,
                seed: None,
                source: LabelSource::Simulation,
                valid_from: Time::default(),
                valid_to: end,
            },
        )?;
        for k in 0..self.samples() {
            let t = k as f64 / self.rate;
            let ns = seconds_to_nanos(t);
            let ts = Time::from_nanos(ns);
            let [z, w_z, a_z] = self.heave(t);
            for (i, &ch) in imus.iter().enumerate() {
                w.write(
                    ch,
                    ns,
                    &Imu {
                        timestamp: ts,
                        frame_id: format!("imu{}", i + 1),
                        angular_velocity: Vector3::default(),
                        linear_acceleration: Vector3::new(0.0, 0.0, a_z - G),
                    },
                )?;
            }
            w.write(
                motion,
                ns,
                &VesselMotion {
                    timestamp: ts,
                    eta: [0.0, 0.0, z, 0.0, 0.0, 0.0],
                    nu: [0.0, 0.0, w_z, 0.0, 0.0, 0.0],
                    nu_dot: [0.0, 0.0, a_z, 0.0, 0.0, 0.0],
                },
            )?;
            w.write(
                acc,
                ns,
                &BodyAcceleration {
                    timestamp: ts,
                    frame_id: "body".into(),
                    linear: Vector3::new(0.0, 0.0, a_z),
                    angular: Vector3::default(),
                    angular_velocity: Some(Vector3::default()),
                    method: "truth".into(),
                },
            )?;
            w.write(
                wave,
                ns,
                &WaveElevation {
                    timestamp: ts,
                    elevation: -z,
                    north: Some(0.0),
                    east: Some(0.0),
                },
            )?;
            if k % (self.rate as usize / 10).max(1) == 0 {
                w.write(
                    pose,
                    ns,
                    &PoseInFrame {
                        timestamp: ts,
                        frame_id: "ned".into(),
                        pose: Pose {
                            position: Vector3::new(0.0, 0.0, z),
                            orientation: Quaternion::from_euler_zyx(0.0, 0.0, 0.0),
                        },
                    },
                )?;
            }
        }
        w.attach_json(
            "case.json",
            0,
            &serde_json::json!({
                "kind": "prescribed-motion example",
                "motion": "pure heave z = -H/2 cos(2 pi t / T), no rotation, no hydrodynamics",
                "height_m": self.height, "period_s": self.period,
                "direction_deg": self.direction_deg, "duration_s": self.duration, "rate_hz": self.rate,
            }),
        )?;
        w.attach_json(
            "rig.json",
            0,
            &serde_json::json!({
                "imus": (1..=self.imus).map(|i| serde_json::json!({
                    "id": format!("imu{i}"), "position_m": [0.3 * i as f64 - 0.75, 0.0, 0.0],
                    "orientation_deg": [0.0, 0.0, 0.0]
                })).collect::<Vec<_>>()
            }),
        )?;
        w.finish()?;
        Ok(())
    }
}

/// A message as stored: topic, sequence, log time, publish time, bytes.
pub type StoredMessage = (String, u32, u64, u64, Vec<u8>);

/// Every message of a recording as stored, in file order.
pub fn all_messages(rec: &seastate::recording::Recording) -> Vec<StoredMessage> {
    selected_messages(rec, &seastate::recording::Selection::all())
}

/// The selected messages of a recording as stored, in file order.
pub fn selected_messages(
    rec: &seastate::recording::Recording,
    sel: &seastate::recording::Selection,
) -> Vec<StoredMessage> {
    rec.messages(sel)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.sequence,
                m.log_time,
                m.publish_time,
                m.data,
            )
        })
        .collect()
}

/// A string as MCAP encodes it: u32 length, then the bytes.
pub fn mcap_string(s: &str) -> Vec<u8> {
    let mut v = (s.len() as u32).to_le_bytes().to_vec();
    v.extend(s.as_bytes());
    v
}

/// A minimal MCAP written record by record (magic, then each (opcode, body)), for damage the
/// writer would never make. No footer: readers take it as cut short.
pub fn hand_made_mcap(records: &[(u8, Vec<u8>)]) -> Vec<u8> {
    let mut out = mcap::MAGIC.to_vec();
    for (op, body) in records {
        out.push(*op);
        out.extend((body.len() as u64).to_le_bytes());
        out.extend(body);
    }
    out
}

/// A channel record (opcode 0x04) on `topic`, JSON, pointing at schema `schema_id`.
pub fn channel_record(id: u16, schema_id: u16, topic: &str) -> (u8, Vec<u8>) {
    let mut body = id.to_le_bytes().to_vec();
    body.extend(schema_id.to_le_bytes());
    body.extend(mcap_string(topic));
    body.extend(mcap_string("json"));
    body.extend(0u32.to_le_bytes()); // empty metadata map
    (0x04, body)
}

/// A header record (opcode 0x01) with an empty profile.
pub fn header_record(library: &str) -> (u8, Vec<u8>) {
    let mut body = mcap_string("");
    body.extend(mcap_string(library));
    (0x01, body)
}

/// Writes one message `data` on `topic` under the embedded schema `schema`, unchecked: a file
/// whose message breaks its schema.
pub fn write_unchecked_message(path: &Path, schema: &str, topic: &str, data: &[u8]) {
    let opts = WriterOptions {
        validate: false,
        ..WriterOptions::stage("t")
    };
    let mut w = RecordingWriter::create(path, &opts).unwrap();
    let def = seastate::schema::lookup(schema).unwrap();
    let ch = w
        .raw_channel(
            topic,
            "json",
            &Default::default(),
            Some((def.name, "jsonschema", def.data)),
        )
        .unwrap();
    w.write_raw(ch, 0, 0, 0, data).unwrap();
    w.finish().unwrap();
}

/// Path of the seastate binary under test.
pub fn seastate_bin() -> &'static str {
    env!("CARGO_BIN_EXE_seastate")
}

/// Runs the seastate binary with `args` and waits for it.
pub fn seastate(args: &[&str]) -> std::process::Output {
    std::process::Command::new(seastate_bin())
        .args(args)
        .output()
        .expect("binary runs")
}

/// A finished command's standard error as text.
pub fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Copies `input` to `output`, letting `edit` change or drop (None) each message's JSON.
pub fn rewrite(
    input: &std::path::Path,
    output: &std::path::Path,
    mut edit: impl FnMut(&str, u64, serde_json::Value) -> Vec<(u64, serde_json::Value)>,
) {
    let rec = seastate::recording::Recording::open(input).unwrap();
    let mut opts = seastate::recording::WriterOptions::stage("test");
    opts.validate = false;
    opts.force = true;
    let mut w = seastate::recording::RecordingWriter::create(output, &opts).unwrap();
    let mut handles = std::collections::HashMap::new();
    for ch in rec.channels() {
        let s = ch.schema.as_ref().unwrap();
        let h = w
            .raw_channel(
                &ch.topic,
                &ch.message_encoding,
                &ch.metadata,
                Some((s.name.as_str(), s.encoding.as_str(), s.data.as_slice())),
            )
            .unwrap();
        handles.insert(ch.id, h);
    }
    for m in rec.messages(&seastate::recording::Selection::all()).unwrap() {
        let m = m.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        for (t, v) in edit(&m.channel.topic, m.log_time, v) {
            w.write_raw(
                handles[&m.channel.id],
                m.sequence,
                t,
                t,
                &serde_json::to_vec(&v).unwrap(),
            )
            .unwrap();
        }
    }
    for info in rec.attachment_infos() {
        let data = rec.attachment_data(info).unwrap();
        w.attach(
            &info.name,
            &info.media_type,
            info.log_time,
            info.create_time,
            &data,
        )
        .unwrap();
    }
    w.finish().unwrap();
}

/// `seastate simulate` of an irregular sea (Hs 0.05 m, Tp 1.1 s, 150°) into `dir/name`, with
/// `extra` arguments (the duration among them) after the defaults.
pub fn simulate_cli(dir: &std::path::Path, name: &str, extra: &[&str]) -> std::path::PathBuf {
    let out = dir.join(name);
    let mut args = vec![
        "simulate",
        "--hs",
        "0.05",
        "--tp",
        "1.1",
        "--direction",
        "150",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = seastate(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

/// Installs the pinned interop readers (tests/interop/setup.sh) once per test binary; panics
/// with the script's output when it fails.
pub fn interop_setup() {
    static DONE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let result = DONE.get_or_init(|| {
        let o = std::process::Command::new("bash")
            .arg(repo.join("tests/interop/setup.sh"))
            .output()
            .unwrap();
        if o.status.success() {
            Ok(())
        } else {
            Err(String::from_utf8_lossy(&o.stderr).into_owned())
        }
    });
    if let Err(e) = result {
        panic!("interop setup failed:\n{e}");
    }
}

/// The interop virtualenv's Python.
pub fn interop_python() -> std::path::PathBuf {
    std::env::var_os("SEASTATE_INTEROP_VENV")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/interop-venv"))
        .join("bin/python")
}

/// Reads everything a stage can read (messages, attachments) and what inspect checks (damaged
/// chunks, CRCs); the number of messages.
pub fn read_everything(path: &Path) -> Result<u64, seastate::recording::RecordingError> {
    let rec = seastate::recording::Recording::open(path)?;
    let mut n = 0;
    for m in rec.messages(&seastate::recording::Selection::all())? {
        m?;
        n += 1;
    }
    for info in rec.attachment_infos() {
        rec.attachment_data(info)?;
    }
    // Stages read past a damaged chunk with a warning; here, as in inspect, it is the error.
    if let Some(d) = rec.damaged_chunks().into_iter().next() {
        return Err(seastate::recording::RecordingError::Invalid {
            path: path.to_path_buf(),
            detail: d.problem,
        });
    }
    if let Some(e) = rec.check_crcs().into_iter().next() {
        return Err(e);
    }
    Ok(n)
}

/// Least-squares fit of x(t) ≈ c + a cos ωt + b sin ωt; returns the complex amplitude a − ib
/// (so that x = Re{X e^{iωt}} + c), the steady state of a regular wave's response.
pub fn harmonic(ts: &[f64], xs: &[f64], omega: f64) -> nalgebra::Complex<f64> {
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for (&t, &x) in ts.iter().zip(xs) {
        let row = nalgebra::Vector3::new(1.0, (omega * t).cos(), (omega * t).sin());
        ata += row * row.transpose();
        atb += row * x;
    }
    let s = ata.lu().solve(&atb).unwrap();
    nalgebra::Complex::new(s[1], -s[2])
}

/// A path as a command-line argument.
pub fn s(p: &std::path::Path) -> &str {
    p.to_str().unwrap()
}

/// Asserts a command succeeded, with its standard error in the message.
pub fn ok(o: &std::process::Output, what: &str) {
    assert!(o.status.success(), "{what}: {}", stderr(o));
}

/// The training recipe's pinned Python (training/setup.sh, which is quick once installed).
pub fn training_python(repo: &std::path::Path) -> std::path::PathBuf {
    let o = std::process::Command::new("bash")
        .arg(repo.join("training/setup.sh"))
        .output()
        .unwrap();
    ok(&o, "training/setup.sh");
    std::env::var_os("SEASTATE_TRAINING_VENV")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| repo.join("target/training-venv"))
        .join("bin/python")
}

/// Feeds `h` every message a case emits (log time, IMU index and the message's JSON, which
/// writes each f64 by its shortest round-trip form, so equal digests mean equal bits) and
/// returns the case's summary: the golden digests of the simulator's output.
pub fn hash_case(
    h: &mut sha2::Sha256,
    model: &seastate::simulate::case::VesselModel,
    c: &seastate::simulate::case::CaseConfig,
) -> seastate::simulate::case::CaseSummary {
    use seastate::simulate::case::{run_case, Emitted};
    use sha2::Digest;
    run_case(model, c, |t, m| {
        h.update(t.to_le_bytes());
        let json = match m {
            Emitted::Label(x) => serde_json::to_vec(&x),
            Emitted::Imu(i, x) => {
                h.update((i as u64).to_le_bytes());
                serde_json::to_vec(&x)
            }
            Emitted::Pose(x) | Emitted::Measurement(x) => serde_json::to_vec(&x),
            Emitted::Motion(x) => serde_json::to_vec(&x),
            Emitted::CoAcceleration(x) => serde_json::to_vec(&x),
            Emitted::WaveElevation(x) => serde_json::to_vec(&x),
            Emitted::Guidance(x) => serde_json::to_vec(&x),
            Emitted::Observer(x) => serde_json::to_vec(&x),
            Emitted::Thrust(x) => serde_json::to_vec(&x),
        };
        h.update(json.unwrap());
        Ok::<_, ()>(())
    })
    .unwrap()
    .unwrap()
}

/// `seastate export` of `sim` as the VeriStand text log `log` (CSAD's rig), as a lab's logger
/// would have written it.
pub fn export_veristand(sim: &Path, log: &Path) {
    ok(
        &seastate(&[
            "export",
            s(sim),
            "--rig",
            "csad",
            "--format",
            "veristand",
            "-o",
            s(log),
        ]),
        "export",
    );
}
