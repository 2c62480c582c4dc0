//! Speed of the simulator, on one core: physics alone (messages built and dropped), physics and
//! the JSON encoding of every message (serde_json and the direct encoders), and whole cases
//! written to MCAP at two zstd levels. `cargo bench --bench simulate` (BENCH_CASES sets the number of cases).
//! Results go to docs/performance.md with the machine they ran on.

use std::time::Instant;

use seastate::messages::MessageType;
use seastate::recording::WriterOptions;
use seastate::simulate::campaign::CampaignSpec;
use seastate::simulate::case::{run_case, CaseConfig, DpCase, Emitted, Record, SeaConfig, VesselModel};
use seastate::simulate::output::simulate_to_file;
use seastate::simulate::vessel::Vessel;
use seastate::simulate::waves::{Realisation, Spectrum};

fn main() {
    let cases: usize = std::env::var("BENCH_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let t0 = Instant::now();
    let model = VesselModel::prepare(Vessel::csad()).unwrap();
    let prepare = t0.elapsed().as_secs_f64();
    let dir = tempfile::tempdir().unwrap();
    println!("simulator benchmark, one core; vessel preparation (roll calibration, fluid-memory fit): {prepare:.3} s");
    fluid_memory_calls(&model);
    // The case of MCSimPython's timing (benches/mcsimpython_case.py): 40 s, RK4 at 0.01 s,
    // 100 components, first-order loads, no DP, nothing recorded.
    let peer = CaseConfig {
        id: "peer".into(),
        duration_s: 40.0,
        dt_s: 0.01,
        seed: 1,
        epoch_ns: 0,
        sea: SeaConfig::Irregular {
            spectrum: Spectrum::Ittc { hs: 0.05, tp: 1.1 },
            realisation: Realisation::Binned {
                components: 100,
                lower: 0.5,
                cutoff: 4.0,
            },
            direction_deg: 180.0,
        },
        drift: false,
        dp: DpCase {
            enabled: false,
            ..DpCase::default()
        },
        imu_rate_hz: 100.0,
        rig: None,
        record: Record::nothing(),
        initial_offset: [0.0; 6],
        earth_rate_latitude_deg: None,
        vessel_perturbation: None,
        interpolation: Default::default(),
        sea_state: None,
    };
    let t0 = Instant::now();
    for _ in 0..cases {
        run_case(&model, &peer, |_, _| Ok::<_, ()>(())).unwrap().unwrap();
    }
    let per_case = t0.elapsed().as_secs_f64() / cases as f64;
    println!(
        "  mcsimpython-equivalent case (40 s, 100 components, no DP): {:.2} ms/case",
        1e3 * per_case
    );
    println!("peer-case-seconds {per_case:.6}");
    for preset in ["thesis-irregular", "realistic"] {
        let spec = CampaignSpec::preset(preset, 1);
        let configs: Vec<_> = (0..cases).map(|i| spec.case(i).unwrap()).collect();
        let simulated: f64 = configs.iter().map(|c| c.duration_s).sum();
        let t0 = Instant::now();
        let mut messages = 0usize;
        for c in &configs {
            run_case(&model, c, |_, _| {
                messages += 1;
                Ok::<_, ()>(())
            })
            .unwrap()
            .unwrap();
        }
        let physics = t0.elapsed().as_secs_f64();
        // The JSON text of every message, through serde_json as the writer once did (a new
        // Vec per message) and through the direct encoders into one reused buffer.
        let mut encode_serde = |m: &Emitted| encode(m, |x| x.serialize().unwrap().len());
        let json_serde = time_encoding(&model, &configs, &mut encode_serde) - physics;
        let mut buf = Vec::new();
        let mut encode_direct = |m: &Emitted| {
            encode(m, |x| {
                buf.clear();
                x.write_json(&mut buf).unwrap();
                buf.len()
            })
        };
        let json_direct = time_encoding(&model, &configs, &mut encode_direct) - physics;
        let mut bytes = [0u64; 2];
        let mut full = [0f64; 2];
        for (slot, level) in [(0, 3), (1, 1)] {
            let t0 = Instant::now();
            for c in &configs {
                let p = dir.path().join(format!("{}.mcap", c.id));
                let opts = WriterOptions {
                    validate: false,
                    compression_level: level,
                    sync: false,
                    ..WriterOptions::stage("simulate").force(true)
                };
                simulate_to_file(&model, c, &p, &opts).unwrap();
                bytes[slot] += std::fs::metadata(&p).unwrap().len();
                std::fs::remove_file(&p).unwrap();
            }
            full[slot] = t0.elapsed().as_secs_f64();
        }
        let ms = |s: f64| 1e3 * s / cases as f64;
        println!(
            "  {preset}: {cases} cases of {:.0} s, {:.0} messages/case; physics {:.1} ms/case ({:.0}× real time); \
             JSON {:.1} ms/case through serde_json, {:.1} direct; whole case to MCAP (direct JSON) at zstd 3 {:.1} ms, {:.3} MB; at zstd 1 {:.1} ms, {:.3} MB",
            configs[0].duration_s,
            messages as f64 / cases as f64,
            ms(physics),
            simulated / physics,
            ms(json_serde),
            ms(json_direct),
            ms(full[0]),
            bytes[0] as f64 / cases as f64 / 1e6,
            ms(full[1]),
            bytes[1] as f64 / cases as f64 / 1e6,
        );
    }
}

/// Hands the message inside `m` to `f` (its encoded length back), whatever its type.
/// The fluid memory's two calls per integrator stage: the state derivative and the force.
fn fluid_memory_calls(model: &VesselModel) {
    let fit = seastate::simulate::memory::fit_radiation(
        &model.vessel.omega,
        &model.vessel.added_mass,
        &model.vessel.damping,
        &seastate::simulate::memory::FitOptions::default(),
    )
    .unwrap();
    let fm = fit.memory();
    let n = fm.n_states();
    let mut x: Vec<f64> = (0..n).map(|q| (q as f64 * 0.37).sin()).collect();
    let mut dx = vec![0.0; n];
    let nu = [0.1, -0.2, 0.3, 0.01, -0.02, 0.03];
    let reps = 2_000_000;
    let t = Instant::now();
    for _ in 0..reps {
        fm.derivative(std::hint::black_box(&x), &nu, &mut dx);
        std::hint::black_box(&mut dx);
    }
    let derivative = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut acc = 0.0;
    for _ in 0..reps {
        acc += std::hint::black_box(fm.force(std::hint::black_box(&x)))[2];
    }
    let force = t.elapsed().as_secs_f64();
    x[0] += 1e-12 * acc;
    std::hint::black_box(&x);
    println!(
        "fluid memory: {n} states in {} models; derivative {:.1} ns, force {:.1} ns per call",
        fm.models().len(),
        1e9 * derivative / reps as f64,
        1e9 * force / reps as f64
    );
}

fn encode(m: &Emitted, f: impl FnOnce(&dyn Encode) -> usize) -> usize {
    match m {
        Emitted::Label(x) => f(x),
        Emitted::Imu(_, x) => f(x),
        Emitted::Pose(x) | Emitted::Measurement(x) => f(x),
        Emitted::Motion(x) => f(x),
        Emitted::CoAcceleration(x) => f(x),
        Emitted::WaveElevation(x) => f(x),
        Emitted::Guidance(x) => f(x),
        Emitted::Observer(x) => f(x),
        Emitted::Thrust(x) => f(x),
    }
}

/// Both encodings of a message, behind one object type.
trait Encode {
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()>;
    fn serialize(&self) -> serde_json::Result<Vec<u8>>;
}

impl<T: MessageType> Encode for T {
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        MessageType::write_json(self, out)
    }
    fn serialize(&self) -> serde_json::Result<Vec<u8>> {
        serde_json::to_vec(self)
    }
}

/// Seconds to run every case and encode each message it emits with `f`.
fn time_encoding(model: &VesselModel, configs: &[CaseConfig], f: &mut dyn FnMut(&Emitted) -> usize) -> f64 {
    let t0 = Instant::now();
    let mut bytes = 0usize;
    for c in configs {
        run_case(model, c, |_, m| {
            bytes += f(&m);
            Ok::<_, ()>(())
        })
        .unwrap()
        .unwrap();
    }
    std::hint::black_box(bytes);
    t0.elapsed().as_secs_f64()
}
