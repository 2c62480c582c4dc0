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
    /// Check a vessel file against its physics: the force RAOs through the equation of motion
    /// against the motion RAOs, natural periods, the fluid-memory fit per DOF pair, the grid's
    /// coverage of the sea states' wave band (exit 1 when heave or pitch is off by over 1 %).
    Check {
        /// The vessel file; default: the built-in CSAD.
        vessel: Option<PathBuf>,
        /// Peak periods of the sea states to cover, MIN:MAX [s] (default: Table 3's, Froude-
        /// scaled to the vessel's length).
        #[arg(long, value_name = "MIN:MAX")]
        tp: Option<String>,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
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
        Command::Check { vessel, tp, json } => check(vessel.as_deref(), tp.as_deref(), *json),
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

/// `MIN:MAX` peak periods [s].
fn parse_tp(text: &str) -> anyhow::Result<(f64, f64)> {
    let parsed = text
        .split_once(':')
        .and_then(|(a, b)| Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?)));
    match parsed {
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi => Ok((lo, hi)),
        _ => anyhow::bail!("--tp {text}: expected MIN:MAX peak periods in seconds, 0 < MIN <= MAX"),
    }
}

fn check(path: Option<&Path>, tp: Option<&str>, json: bool) -> anyhow::Result<ExitCode> {
    use seastate::hydro::check::{check, table_3_periods_for, RAO_TOLERANCE};
    let v = super::simulate::read_vessel(path)?;
    let tp = match tp {
        Some(t) => parse_tp(t)?,
        None => table_3_periods_for(v.lpp),
    };
    let name = path.map_or_else(|| "CSAD (built in)".to_string(), |p| p.display().to_string());
    let model =
        seastate::simulate::case::VesselModel::prepare(v).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    let c = check(&model, tp);
    let failures = c.failures();
    if json {
        let mut value = serde_json::to_value(&c)?;
        value["failures"] = serde_json::json!(failures);
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        println!("vessel   {}", c.vessel);
        println!("motion RAOs from the force RAOs through the equation of motion (largest difference / the largest RAO at that frequency):");
        for r in &c.raos {
            println!(
                "  {:<6} {:>7.3} %  at {:.3} rad/s, {:.0} deg",
                r.dof,
                100.0 * r.max_error,
                r.at_rad_s,
                r.at_deg
            );
        }
        println!(
            "  (heave and pitch must agree within {:.0} %; roll with the simulator's calibrated roll damping {:.4} + {:.4}·ω|H44|; surge, sway and yaw have no restoring and are shown only)",
            100.0 * RAO_TOLERANCE,
            c.roll_damping_added.0,
            c.roll_damping_added.1
        );
        let periods: Vec<String> = c
            .natural_periods_s
            .iter()
            .map(|(d, t)| format!("{d} {t:.3} s"))
            .collect();
        println!("natural periods  {}", periods.join(", "));
        println!("fluid memory (K(iω) of the fit against B(ω) + iω(A(ω) − A∞)):");
        for m in &c.memory {
            println!(
                "  {:<13} order {}  error {:>6.2} %, wave band at most {:>6.2} %{}",
                format!("{}–{}", m.pair.0, m.pair.1),
                m.order,
                100.0 * m.error,
                100.0 * m.max_error_wave_band,
                m.passivity
                    .map_or(String::new(), |p| format!(", min Re K / max B {p:+.4}"))
            );
        }
        let g = &c.coverage;
        println!(
            "grid     {} frequencies in the wave band {:.2}–{:.2} rad/s of Tp {:.2}–{:.2} s; widest step {:.0} % ({:.2} to {:.2} rad/s); {:.1} % of an ITTC sea's energy outside the data",
            g.points,
            g.band_rad_s.0,
            g.band_rad_s.1,
            g.tp_s.0,
            g.tp_s.1,
            100.0 * g.widest_step,
            g.widest_between_rad_s.0,
            g.widest_between_rad_s.1,
            100.0 * g.energy_outside
        );
        let s = &c.symmetry;
        let (verdict, advice) = if s.holds() {
            ("holds", "train.py --mirror may be used")
        } else {
            ("does not hold", "do not train with --mirror")
        };
        println!(
            "symmetry port–starboard {verdict}: mirrored headings' excitation within {:.2} %, even–odd DOF coupling {:.2} % of the diagonal ({advice})",
            100.0 * s.excitation,
            100.0 * s.coupling,
        );
    }
    if c.coverage.is_coarse() {
        super::warn(&format!(
            "{name}: the frequency grid is coarse in the wave band (steps up to {:.0} % of ω): between grid points the force RAOs are interpolated, a modelling choice (docs/vessels.md)",
            100.0 * c.coverage.widest_step
        ));
    }
    if c.coverage.energy_outside > 0.01 {
        super::warn(&format!(
            "{name}: {:.0} % of the energy of the sea states asked for lies outside the data's frequencies ({:.2}–{:.2} rad/s); the simulator leaves those wave components out",
            100.0 * c.coverage.energy_outside,
            model.vessel.omega[0],
            model.vessel.omega[model.vessel.omega.len() - 1]
        ));
    }
    for f in &failures {
        eprintln!("seastate: {name}: {}", seastate::text::one_line(f));
    }
    Ok(if failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn show(path: Option<&Path>) -> anyhow::Result<ExitCode> {
    let v = super::simulate::read_vessel(path)?;
    println!("vessel       {}", v.name);
    println!(
        "sha256       {} (of the vessel file: models and recordings name it so)",
        v.sha256
    );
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
