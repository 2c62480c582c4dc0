//! Speed of the simulator: physics alone (messages built and dropped), and whole cases written
//! to MCAP, on one core. `cargo bench --bench simulate` (BENCH_CASES sets the number of cases).
//! Results go to docs/performance.md with the machine they ran on.

use std::time::Instant;

use seastate::recording::WriterOptions;
use seastate::simulate::campaign::CampaignSpec;
use seastate::simulate::case::{run_case, VesselModel};
use seastate::simulate::output::simulate_to_file;
use seastate::simulate::vessel::Vessel;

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
