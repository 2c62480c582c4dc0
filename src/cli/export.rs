use std::path::PathBuf;
use std::process::ExitCode;

use seastate::convert::output::{export_recording, ExportFormat};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A recording with `/imu/<id>` channels (veristand, tdms, csv) or `/vessel/pose` (qtm).
    input: PathBuf,
    /// The lab format: veristand, tdms, csv (IMU logs) or qtm (Qualisys 6DOF TSV of the pose).
    #[arg(long)]
    format: ExportFormat,
    /// The rig file giving column names, units, signs and the Qualisys frames, or `csad`.
    #[arg(long, value_name = "FILE|csad")]
    rig: String,
    /// The file to write.
    #[arg(short, long)]
    output: PathBuf,
    /// Replace an existing output file.
    #[arg(long)]
    force: bool,
}

/// Writes a recording as the lab would have logged it.
pub fn run(a: &Args) -> anyhow::Result<ExitCode> {
    let (rig, _) = super::convert::load_rig(&a.rig)?;
    let rows = export_recording(&a.input, &rig, a.format, &a.output, a.force)?;
    println!("{} -> {}: {rows} rows", a.input.display(), a.output.display());
    Ok(ExitCode::SUCCESS)
}
