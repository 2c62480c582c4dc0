use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use seastate::hydro::files::{load, Source};
use seastate::hydro::particulars::Particulars;
use seastate::hydro::vessel_file;
use seastate::simulate::vessel::Vessel;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Turn a Capytaine dataset (.nc) or a WAMIT run (ROOT.1, .3, .hst, .mmx, .out) into a
    /// vessel file for `simulate --vessel`, with the particulars, viscous damping and
    /// thrusters from a small JSON file (docs/vessels.md).
    Import {
        /// Capytaine's NetCDF file, or a WAMIT run by any of its files or their common stem.
        data: PathBuf,
        /// The particulars file (JSON): name, main dimensions, thrusters; mass properties,
        /// viscous damping and WAMIT's density where needed.
        #[arg(long, value_name = "FILE")]
        particulars: PathBuf,
        /// The vessel file to write (JSON).
        #[arg(short, long)]
        output: PathBuf,
        /// Replace an existing output file.
        #[arg(long)]
        force: bool,
    },
    /// Print a vessel file's particulars, grid and natural periods.
    Show {
        /// The vessel file; default: the built-in CSAD.
        vessel: Option<PathBuf>,
    },
}

pub fn run(a: &Args) -> anyhow::Result<ExitCode> {
    match &a.command {
        Command::Import {
            data,
            particulars,
            output,
            force,
        } => import(data, particulars, output, *force),
        Command::Show { vessel } => show(vessel.as_deref()),
    }
}

fn import(data: &Path, particulars: &Path, output: &Path, force: bool) -> anyhow::Result<ExitCode> {
    seastate::output::check_target(output, force)?;
    let p_name = particulars.display().to_string();
    let p_text = std::fs::read_to_string(particulars).with_context(|| format!("{p_name}: cannot read"))?;
    let p = Particulars::from_json(&p_name, &p_text)?;
    let source = Source::of(data)?;
    let (h, used) = load(&source, &p, &p_name)?;
    if let Some(depth) = h.water_depth {
        super::warn(&format!(
            "{}: solved in water {depth} m deep; the simulator's waves are deep-water waves",
            data.display()
        ));
    }
    let inputs: Vec<&Path> = used
        .iter()
        .map(|u| u.path.as_path())
        .chain([particulars])
        .collect();
    seastate::output::check_targets(inputs, [(output, data)])?;
    let file = vessel_file::build(&h, &p, &p_name, &used)?;
    let text = serde_json::to_string_pretty(&file)? + "\n";
    // What simulate will read must read: the file is checked by the vessel reader first.
    let vessel =
        Vessel::from_json(&text).with_context(|| format!("{}: the imported vessel", output.display()))?;
    seastate::output::write_file(output, text.as_bytes(), force)?;
    let mirrored = vessel.headings.len() - h.headings.len();
    println!(
        "{}: {} from {} ({} frequencies {:.3}–{:.3} rad/s, {} headings{}); natural periods heave {:.3} s, roll {:.3} s, pitch {:.3} s",
        output.display(),
        vessel.name,
        h.solver,
        vessel.omega.len(),
        vessel.omega[0],
        vessel.omega[vessel.omega.len() - 1],
        vessel.headings.len(),
        if mirrored > 0 { format!(", {mirrored} of them mirrored") } else { String::new() },
        vessel.natural_period(2).0,
        vessel.natural_period(3).0,
        vessel.natural_period(4).0,
    );
    Ok(ExitCode::SUCCESS)
}

fn show(path: Option<&Path>) -> anyhow::Result<ExitCode> {
    let v = match path {
        None => Vessel::csad(),
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
            Vessel::from_json(&text).with_context(|| format!("{}", p.display()))?
        }
    };
    println!("vessel       {}", v.name);
    if let Some(s) = v.scale {
        println!("scale        1:{s}");
    }
    println!(
        "dimensions   Lpp {} m, breadth {} m, draught {} m, mass {:.4} kg",
        v.lpp, v.breadth, v.draught, v.mass
    );
    println!("water        rho {} kg/m³, g {} m/s²", v.rho, v.g);
    let (lo, hi) = v.frequency_range();
    println!(
        "frequencies  {} from {lo:.3} to {hi:.3} rad/s (periods {:.3}–{:.3} s)",
        v.omega.len(),
        std::f64::consts::TAU / hi,
        std::f64::consts::TAU / lo
    );
    println!(
        "headings     {} every {:.1} deg",
        v.headings.len(),
        360.0 / v.headings.len() as f64
    );
    for (dof, name) in [(2, "heave"), (3, "roll"), (4, "pitch")] {
        let (t, _) = v.natural_period(dof);
        println!("natural      {name:<6} {t:.3} s (uncoupled, with A(ω) at resonance)");
    }
    println!("thrusters    {}", v.thrusters.positions_m.len());
    Ok(ExitCode::SUCCESS)
}
