use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use seastate::recording::WriterOptions;
use seastate::simulate::campaign::{CampaignRunError, CampaignSpec, ManifestRow, RunOptions, PRESETS};
use seastate::simulate::case::{
    CaseConfig, DpCase, Record, SeaConfig, VesselModel, DEFAULT_DT_S, DEFAULT_DURATION_S, DEFAULT_IMU_RATE_HZ,
};
use seastate::simulate::imu::{ImuNoise, Rig};
use seastate::simulate::output::simulate_to_file;
use seastate::simulate::vessel::Vessel;
use seastate::simulate::waves::{Realisation, Spectrum};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output MCAP file; with --campaign, the folder that receives one file per case and the manifest.
    #[arg(short, long)]
    output: PathBuf,
    /// Run a campaign: a preset (thesis-irregular, thesis-irregular-noisy, thesis-regular,
    /// realistic, robust, basin-regular) or a campaign file (JSON; docs/simulate.md).
    #[arg(long, value_name = "PRESET|FILE")]
    campaign: Option<String>,
    /// Run only shard K of N (case i belongs to shard (i mod N) + 1), e.g. from a Slurm array.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Number of cases of a preset (its default when absent).
    #[arg(long)]
    count: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Replace an existing output file.
    #[arg(long)]
    force: bool,
    /// A case file (JSON, the `case.json` layout of docs/simulate.md); flags below are ignored.
    #[arg(long, value_name = "FILE")]
    case: Option<PathBuf>,
    /// A vessel data file in the layout of vessels/csad.json (default: CSAD, embedded).
    #[arg(long, value_name = "FILE")]
    vessel: Option<PathBuf>,
    /// Froude scale λ of a preset campaign's seas and rig: heights and lever arms × λ, periods
    /// × √λ (default: the vessel's length over CSAD's, so Table 3 fits the vessel; 1 keeps
    /// Table 3 as it is).
    #[arg(long, value_name = "LAMBDA")]
    sea_scale: Option<f64>,
    /// The IMU rig: `csad`, or a rig file (docs/convert.md; its IMUs are what the simulator
    /// reads); default: Table 10 of the reference thesis.
    #[arg(long, value_name = "FILE")]
    rig: Option<PathBuf>,
    /// Regular wave: height H [m] (crest to trough). Give --period too.
    #[arg(long)]
    height: Option<f64>,
    /// Regular wave period [s].
    #[arg(long)]
    period: Option<f64>,
    /// Irregular sea: significant wave height [m]. Give --tp too.
    #[arg(long)]
    hs: Option<f64>,
    /// Irregular sea: peak period [s].
    #[arg(long)]
    tp: Option<f64>,
    /// Spectrum of an irregular sea: ittc or jonswap.
    #[arg(long, value_enum, default_value_t = SpectrumArg::Ittc)]
    spectrum: SpectrumArg,
    /// JONSWAP peak enhancement factor.
    #[arg(long, default_value_t = 3.3)]
    gamma: f64,
    /// Realisation of an irregular sea: realistic (200 binned components) or thesis (5 of a 40-frequency grid).
    #[arg(long, value_enum, default_value_t = RealisationArg::Realistic)]
    realisation: RealisationArg,
    /// Irregular sea: make it short-crested, cos-2s directional spreading with exponent S ≥ 1
    /// (absent: long-crested).
    #[arg(long, value_name = "S")]
    spreading: Option<f64>,
    /// Relative wave direction [deg], waves going to: 0 following, 90 towards starboard, 180 head sea.
    #[arg(long, default_value_t = 180.0)]
    direction: f64,
    /// Length of the record [s].
    #[arg(long, default_value_t = DEFAULT_DURATION_S)]
    duration: f64,
    /// Integration step [s].
    #[arg(long, default_value_t = DEFAULT_DT_S)]
    dt: f64,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Wall-clock time of the record's start (also of every case of a campaign): RFC 3339
    /// (`2026-12-15T09:00:00Z`) or seconds since 1970. Default 0: log times are then seconds
    /// from the start, and viewers show 1970-01-01.
    #[arg(long, value_name = "TIME")]
    epoch: Option<String>,
    /// IMU sample rate [Hz].
    #[arg(long, default_value_t = DEFAULT_IMU_RATE_HZ)]
    imu_rate: f64,
    /// IMU noise: none or thesis (section 9.1.2 of the reference thesis).
    #[arg(long, value_enum, default_value_t = NoiseArg::None)]
    noise: NoiseArg,
    /// Add the mean wave drift forces.
    #[arg(long)]
    drift: bool,
    /// Include the earth's rotation in the IMU model at this latitude [deg].
    #[arg(long, value_name = "DEG")]
    latitude: Option<f64>,
    /// Simulate without the DP system (the vessel drifts freely).
    #[arg(long)]
    no_dp: bool,
    /// Topics and rates: a comma list of imu, motion=HZ, co_acceleration=HZ, wave_elevation=HZ,
    /// pose=HZ, measurement=HZ, dp=HZ, truth=HZ (the label's repetition, 1 Hz; 0 writes it once);
    /// topics not named are left out. Default: everything.
    #[arg(long)]
    record: Option<String>,
}

/// Parses `--record`.
pub fn parse_record(spec: &str) -> anyhow::Result<Record> {
    let mut r = Record::nothing();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (name, rate) = match item.split_once('=') {
            Some((n, v)) => (
                n,
                Some(
                    v.parse::<f64>()
                        .with_context(|| format!("--record: {item}: the rate is not a number"))?,
                ),
            ),
            None => (item, None),
        };
        let d = Record::default();
        let slot = match name {
            "imu" => {
                r.imu = true;
                continue;
            }
            "motion" => (&mut r.motion_hz, d.motion_hz),
            "co_acceleration" => (&mut r.co_acceleration_hz, d.co_acceleration_hz),
            "wave_elevation" => (&mut r.wave_elevation_hz, d.wave_elevation_hz),
            "pose" => (&mut r.pose_hz, d.pose_hz),
            "measurement" => (&mut r.measurement_hz, d.measurement_hz),
            "dp" => (&mut r.dp_hz, d.dp_hz),
            "truth" => (&mut r.truth_hz, d.truth_hz),
            other => bail!("--record: unknown topic {other:?} (imu, motion, co_acceleration, wave_elevation, pose, measurement, dp, truth)"),
        };
        *slot.0 = rate.unwrap_or(slot.1);
    }
    Ok(r)
}

fn case_from_flags(a: &Args) -> anyhow::Result<CaseConfig> {
    let sea = match (a.height, a.period, a.hs, a.tp) {
        (Some(_), Some(_), None, None) if a.spreading.is_some() => {
            bail!("--spreading applies to an irregular sea (--hs and --tp), not a regular wave")
        }
        (Some(h), Some(t), None, None) => SeaConfig::Regular {
            height_m: h,
            period_s: t,
            direction_deg: a.direction,
            phase_rad: 0.0,
        },
        (None, None, Some(hs), Some(tp)) => {
            let spectrum = match a.spectrum {
                SpectrumArg::Ittc => Spectrum::Ittc { hs, tp },
                SpectrumArg::Jonswap => Spectrum::Jonswap {
                    hs,
                    tp,
                    gamma: a.gamma,
                },
            };
            let realisation = match a.realisation {
                RealisationArg::Realistic => Realisation::REALISTIC,
                RealisationArg::Thesis => Realisation::THESIS,
            };
            match a.spreading {
                None => SeaConfig::Irregular {
                    spectrum,
                    realisation,
                    direction_deg: a.direction,
                },
                Some(spreading) => SeaConfig::ShortCrested {
                    spectrum,
                    realisation,
                    direction_deg: a.direction,
                    spreading,
                },
            }
        }
        (None, None, None, None) => {
            bail!("no sea: give --height and --period (regular) or --hs and --tp (irregular), or --case FILE")
        }
        _ => bail!("give either --height and --period (regular wave) or --hs and --tp (irregular sea)"),
    };
    let mut rig = match &a.rig {
        Some(p) => super::imu_rig(p)?,
        None => Rig::thesis_table_10(),
    };
    if a.noise == NoiseArg::Thesis {
        rig = rig.with_noise(ImuNoise::thesis());
    }
    Ok(CaseConfig {
        id: a
            .output
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        duration_s: a.duration,
        dt_s: a.dt,
        seed: a.seed,
        epoch_ns: 0,
        sea,
        drift: a.drift,
        dp: DpCase {
            enabled: !a.no_dp,
            ..DpCase::default()
        },
        imu_rate_hz: a.imu_rate,
        rig: Some(rig),
        record: match &a.record {
            Some(s) => parse_record(s)?,
            None => Record::default(),
        },
        initial_offset: [0.0; 6],
        earth_rate_latitude_deg: a.latitude,
        vessel_perturbation: None,
        interpolation: Default::default(),
        sea_state: None,
    })
}

/// `--spectrum`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum SpectrumArg {
    Ittc,
    Jonswap,
}

/// `--realisation`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum RealisationArg {
    Realistic,
    Thesis,
}

/// `--noise`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum NoiseArg {
    None,
    Thesis,
}

/// Loads the vessel (embedded CSAD unless a file is given) and prepares its physics.
pub fn load_vessel(path: Option<&PathBuf>) -> anyhow::Result<VesselModel> {
    Ok(VesselModel::prepare(read_vessel(path.map(PathBuf::as_path))?)?)
}

/// The vessel file at `path` (named in its errors), or the embedded CSAD.
pub fn read_vessel(path: Option<&std::path::Path>) -> anyhow::Result<Vessel> {
    Ok(match path {
        None => Vessel::csad(),
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
            Vessel::from_json(&text).with_context(|| format!("{}", p.display()))?
        }
    })
}

/// `--epoch` in nanoseconds since 1970.
fn epoch_ns(a: &Args) -> anyhow::Result<Option<u64>> {
    let Some(text) = &a.epoch else { return Ok(None) };
    if let Ok(s) = text.parse::<f64>() {
        if !(s.is_finite() && (0.0..1.8e10).contains(&s)) {
            bail!("--epoch {text}: seconds since 1970 must lie between 0 and 1.8e10");
        }
        return Ok(Some(seastate::messages::seconds_to_nanos(s)));
    }
    let t = humantime::parse_rfc3339(text)
        .map_err(|e| anyhow::anyhow!("--epoch {text}: neither seconds nor RFC 3339 ({e})"))?;
    let d = t
        .duration_since(std::time::UNIX_EPOCH)
        .map_err(|_| anyhow::anyhow!("--epoch {text}: before 1970"))?;
    Ok(Some(
        u64::try_from(d.as_nanos()).map_err(|_| anyhow::anyhow!("--epoch {text}: too far ahead"))?,
    ))
}

pub fn run(a: &Args) -> anyhow::Result<ExitCode> {
    if let Some(spec) = &a.campaign {
        return run_campaign(a, spec);
    }
    let epoch = epoch_ns(a)?;
    let mut case = match &a.case {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
            CaseConfig::from_json(&text)
                .map_err(|e| anyhow::anyhow!("{}: not a valid case file: {e}", p.display()))?
        }
        None => case_from_flags(a)?,
    };
    if let Some(e) = epoch {
        case.epoch_ns = e;
    }
    let model = load_vessel(a.vessel.as_ref())?;
    let summary = simulate_to_file(
        &model,
        &case,
        &a.output,
        &WriterOptions::stage("simulate").force(a.force),
    )?;
    for w in &summary.warnings {
        super::warn(&format!("{}: {w}", a.output.display()));
    }
    println!(
        "{}: {} steps, Hs {} m, Tp {} s, direction {}° (sector {}), max position error {:.4} m",
        a.output.display(),
        summary.steps,
        summary.hs,
        summary.tp,
        summary.direction_deg,
        summary.sector,
        summary.max_position_error_m
    );
    Ok(ExitCode::SUCCESS)
}

/// Runs a campaign (or one shard of it) on all cores; a failed case is reported in the manifest
/// and the rest go on. Exit code 1 when any case failed.
fn run_campaign(a: &Args, spec_arg: &str) -> anyhow::Result<ExitCode> {
    let mut spec = if PRESETS.contains(&spec_arg) {
        CampaignSpec::preset(spec_arg, a.seed)
    } else {
        let text = std::fs::read_to_string(spec_arg).with_context(|| {
            format!(
                "{spec_arg}: neither a preset ({}) nor a readable campaign file",
                PRESETS.join(", ")
            )
        })?;
        CampaignSpec::from_json(&text)
            .map_err(|e| anyhow::anyhow!("{spec_arg}: not a valid campaign file: {e}"))?
    };
    if let Some(n) = a.count {
        spec.count = Some(n);
    }
    spec.validate()?;
    let shard = super::parse_shard(a.shard.as_deref())?;
    let model = load_vessel(a.vessel.as_ref())?;
    if let Some(l) = a.sea_scale {
        if !(l.is_finite() && l > 0.0) {
            bail!("--sea-scale {l}: must be a positive number");
        }
        spec.sea_scale = Some(l);
    } else if let Some(l) = spec.scale_to_vessel(model.vessel.lpp) {
        super::warn(&format!(
            "{}: Lpp {} m, so the preset's seas and rig are Froude-scaled by {l:.4} (Hs × {l:.4}, Tp × {:.4}; --sea-scale 1 keeps Table 3)",
            model.vessel.name,
            model.vessel.lpp,
            l.sqrt()
        ));
    }
    let count = spec.cases_of(shard).len();
    let opts = RunOptions {
        shard,
        jobs: super::jobs(a.jobs, count, "cases"),
        epoch_ns: epoch_ns(a)?,
        force: a.force,
    };
    let bar = super::progress(count as u64, "simulate");
    let on_case = |row: &ManifestRow| {
        bar.inc(1);
        if row.status != "ok" {
            let id = if row.case_id.is_empty() {
                row.index.to_string()
            } else {
                row.case_id.clone()
            };
            // A file of another or an unfinished case is kept unless forced.
            let hint = if row.error.ends_with("not replaced") {
                " (use --force)"
            } else {
                ""
            };
            bar.suspend(|| eprintln!("seastate: error: case {id}: {}{hint}", row.error));
        }
    };
    let run = match seastate::simulate::campaign::run_campaign(&spec, &model, &a.output, &opts, &on_case) {
        Err(CampaignRunError::Complete(m)) => {
            bail!(
                "{}: already exists: the campaign is complete (use --force to run it again)",
                m.display()
            )
        }
        r => r?,
    };
    bar.finish_and_clear();
    for stale in &run.removed {
        eprintln!(
            "seastate: removed {}, left by a run that was stopped",
            stale.display()
        );
    }
    if run.kept > 0 {
        eprintln!(
            "{}: {} cases were already complete and are kept (use --force to simulate them again)",
            a.output.display(),
            run.kept
        );
    }
    let failed = run.failed();
    // The result on stdout, diagnostics on stderr, as every command.
    println!(
        "{}: {} cases, {} failed; manifest {}",
        a.output.display(),
        run.rows.len(),
        failed,
        run.manifest.display()
    );
    Ok(if failed > 0 {
        if run.disk_full {
            eprintln!(
                "seastate: the disk is full: the campaign stopped with {} cases not simulated; free space and run the same command again (finished cases are kept)",
                run.not_started
            );
        }
        eprintln!(
            "seastate: {failed} of {} cases failed (their rows in the manifest say why)",
            run.rows.len()
        );
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
