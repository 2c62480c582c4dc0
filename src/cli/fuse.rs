use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::bail;
use seastate::fuse::filter::BiasRemoval;
use seastate::fuse::fusion::Method;
use seastate::fuse::output::{fuse_file, FuseFileOptions, FuseSummary};
use seastate::fuse::{AttitudeSource, FuseConfig, DEFAULT_MAX_GAP_S, DEFAULT_ORDER};
use seastate::recording::WriterOptions;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recordings with IMU channels (`/imu/<id>`) and, unless --rig is given, a rig.json
    /// attachment; or folders of them.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Output: a .mcap file for one input, else a folder that receives one file per input under
    /// the input's file name.
    #[arg(short, long)]
    output: PathBuf,
    /// Fusion method: gyro-aided (weighted least squares with the gyros' ω) or thesis (the
    /// 12-unknown z = W(l)† ξ of the reference thesis, eq. 36-51).
    #[arg(long, default_value = "gyro-aided")]
    method: Method,
    /// Low-pass cut-off [Hz] (default 10 Hz, or 0.4 of the output rate when that is lower).
    #[arg(long)]
    cutoff: Option<f64>,
    /// Butterworth order.
    #[arg(long, default_value_t = DEFAULT_ORDER)]
    order: usize,
    /// Bias removal: mean (over the record), none, or a window in seconds (e.g. 60).
    #[arg(long, default_value = "mean", value_parser = parse_bias)]
    bias: BiasRemoval,
    /// Longest gap in an IMU's samples bridged by interpolation [s]; longer gaps split the output.
    #[arg(long, default_value_t = DEFAULT_MAX_GAP_S)]
    max_gap: f64,
    /// Output rate [Hz] (default: the IMU rate); offline only (the causal path writes at the IMU
    /// rate).
    #[arg(long, conflicts_with = "causal")]
    rate: Option<f64>,
    /// Roll and pitch for gravity: auto (the pose when the file has one), pose, or gyros.
    #[arg(long, value_enum, default_value_t = AttitudeArg::Auto)]
    attitude: AttitudeArg,
    /// Streaming fusion: causal filter, running bias, complementary attitude; memory independent
    /// of the record's length.
    #[arg(long)]
    causal: bool,
    /// The IMU rig instead of the recording's rig.json attachment: `csad`, or a rig file
    /// (docs/convert.md; its IMUs are what fusion reads).
    #[arg(long, value_name = "FILE")]
    rig: Option<PathBuf>,
    /// Replace existing output files.
    #[arg(long)]
    force: bool,
    /// One JSON object per input on stdout (input, output, samples and the fusion report, or
    /// the error), for scripts.
    #[arg(long)]
    json: bool,
    /// Work on shard K of N only: the inputs at i with i mod N = K − 1, in the order given
    /// (a Slurm array task, a Kubernetes indexed job), as `simulate --shard`.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
}

/// `--bias`: mean, none or a window length in seconds.
fn parse_bias(s: &str) -> Result<BiasRemoval, String> {
    Ok(match s {
        "mean" => BiasRemoval::Mean,
        "none" => BiasRemoval::None,
        w => match w.trim_end_matches('s').parse::<f64>() {
            Ok(v) if v > 0.0 && v.is_finite() => BiasRemoval::Window(v),
            _ => return Err("use mean, none or a window length in seconds".into()),
        },
    })
}

/// `--attitude`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum AttitudeArg {
    Auto,
    Pose,
    Gyros,
}

impl From<AttitudeArg> for AttitudeSource {
    fn from(a: AttitudeArg) -> Self {
        match a {
            AttitudeArg::Auto => Self::Auto,
            AttitudeArg::Pose => Self::Pose,
            AttitudeArg::Gyros => Self::Gyros,
        }
    }
}

/// Fuses every input on all cores; a bad file is reported and the rest go on.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let rig = args.rig.as_deref().map(super::imu_rig).transpose()?;
    if let Some(c) = args.cutoff.filter(|c| !(*c > 0.0 && c.is_finite())) {
        bail!("--cutoff {c}: must be a positive frequency in Hz");
    }
    if !(args.max_gap >= 0.0 && args.max_gap.is_finite()) {
        bail!(
            "--max-gap {}: must be a non-negative time in seconds",
            args.max_gap
        );
    }
    let opts = FuseFileOptions {
        config: FuseConfig {
            method: args.method,
            cutoff_hz: args.cutoff,
            order: args.order,
            bias: args.bias,
            max_gap_s: args.max_gap,
            output_rate_hz: args.rate,
            attitude: args.attitude.into(),
            ..FuseConfig::default()
        },
        causal: args.causal,
        rig,
        writer: WriterOptions::stage("fuse").force(args.force),
        in_memory_samples: None,
    };
    let work = super::shard(
        super::targets(&super::expand(&args.inputs)?, &args.output)?,
        super::parse_shard(args.shard.as_deref())?,
    );
    let jobs = super::jobs(args.jobs, work.len(), "recordings");
    let bar = super::progress(work.len() as u64, "fuse");
    if work.len() < 2 {
        bar.finish_and_clear();
    }
    // A full disk stops the batch: every later output would fail the same way.
    let results = seastate::batch::pool_until(
        work.len(),
        jobs,
        || Some(()),
        |_, k| {
            let (input, output) = &work[k];
            let (r, full) = super::batch_item(
                fuse_file(input, output, &opts),
                seastate::fuse::output::FuseFileError::exhausts_storage,
            );
            bar.suspend(|| super::tell(input, &r, args.json, |s| report(input, s), json_fields));
            bar.inc(1);
            (r, full)
        },
        |k, p| {
            bar.inc(1);
            (
                Err(format!("{}: internal error: {p}", work[k].0.display())),
                false,
            )
        },
        |(_, full)| *full,
    );
    bar.finish_and_clear();
    let left = results.iter().filter(|r| r.is_none()).count();
    let failed: Vec<String> = results
        .into_iter()
        .flatten()
        .filter_map(|(r, _)| r.err())
        .collect();
    if left > 0 {
        super::tell_disk_full(left, work.len(), "recordings", ("fuse", "fused"));
    }
    Ok(super::batch_exit(&failed, work.len(), "files"))
}

/// A success's fields for `--json` ([`super::tell`] adds the input).
fn json_fields(s: &FuseSummary) -> serde_json::Value {
    serde_json::json!({ "output": s.output, "samples": s.samples, "report": s.report })
}

fn report(input: &Path, s: &FuseSummary) {
    let r = &s.report;
    let skew = if r.alignment.matched {
        "IMUs matched sample by sample".to_string()
    } else {
        format!(
            "IMUs resampled onto one clock, largest skew {:.1} ms",
            r.alignment.max_skew_s * 1e3
        )
    };
    // A record too long to hold is fused in blocks, reading it several times.
    let reads = match r.passes {
        0 | 1 => String::new(),
        n => format!(", in blocks ({n} reads of the input)"),
    };
    println!(
        "{} -> {}: {} samples at {:.1} Hz, {} (cond {:.1}), attitude from {}, {}{reads}",
        input.display(),
        s.output.display(),
        s.samples,
        r.output_rate_hz,
        r.method,
        r.cond,
        r.attitude,
        skew
    );
    for w in &r.warnings {
        super::warn(&format!("{}: {w}", input.display()));
    }
}
