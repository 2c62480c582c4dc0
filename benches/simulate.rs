//! Speed of the simulator: physics alone (messages built and dropped), and whole cases written
//! to MCAP, on one core. `cargo bench --bench simulate` (BENCH_CASES sets the number of cases).
//! Results go to docs/performance.md with the machine they ran on.

use std::time::Instant;

use seastate::recording::WriterOptions;
use seastate::simulate::campaign::CampaignSpec;
use seastate::simulate::case::{run_case, CaseConfig, DpCase, Record, SeaConfig, VesselModel};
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
        let t0 = Instant::now();
        let mut bytes = 0u64;
        for c in &configs {
            let p = dir.path().join(format!("{}.mcap", c.id));
            let opts = WriterOptions {
                validate: false,
                ..WriterOptions::stage("simulate").force(true)
            };
            simulate_to_file(&model, c, &p, &opts).unwrap();
            bytes += std::fs::metadata(&p).unwrap().len();
            std::fs::remove_file(&p).unwrap();
        }
        let full = t0.elapsed().as_secs_f64();
        println!(
            "  {preset}: {cases} cases of {:.0} s; physics {:.1} ms/case ({:.0}× real time); with MCAP {:.1} ms/case; {:.2} MB/case, {:.0} messages/case",
            configs[0].duration_s,
            1e3 * physics / cases as f64,
            simulated / physics,
            1e3 * full / cases as f64,
            bytes as f64 / cases as f64 / 1e6,
            messages as f64 / cases as f64
        );
    }
}
