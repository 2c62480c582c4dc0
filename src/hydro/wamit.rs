//! WAMIT's numeric output files (WAMIT User Manual v7, ch. 4), one body, for one run ROOT:
//!
//! | file | columns | read as |
//! |---|---|---|
//! | `ROOT.1` | PER I J Ā [B̄] | A = ρ L^k Ā, B = ρ ω L^k B̄ |
//! | `ROOT.3` (or `.2`, Haskind) | PER β I \|X̄\| φ Re Im | X = ρ g L^m X̄ per metre of wave amplitude |
//! | `ROOT.4` (optional) | PER β I \|ξ̄\| φ Re Im | ξ = ξ̄ / L^n per metre of wave amplitude |
//! | `ROOT.hst` | I J C̄ | C = ρ g L^(k−1) C̄ |
//! | `ROOT.mmx` (optional) | I J M̄ (the block after `MASS(I,J)`) | M = ρ L^k M̄ |
//! | `ROOT.out` | the report: `Gravity:`, `Length scale:`, `Water depth:` | g, L, depth |
//!
//! with k = 3, 4, 5 and m = 2, 3 by the number of rotational indices (translation–translation,
//! translation–rotation, rotation–rotation), n = 0 for translations and 1 for rotations.
//! PER is the period \[s\] (IPEROUT = 1, the default); PER = −1 is zero frequency and PER = 0
//! infinite frequency. WAMIT's outputs are per unit density, so ρ comes from the user.
//! WAMIT's time dependence is e^{iωt}, as ours; its axes are z up, y port (module [`super`]).

use std::collections::BTreeMap;

use nalgebra::{Complex, Matrix6};

use super::{check_grid, heading_order, to_body_axes, DofTable, HydroError, Hydrodynamics, AXIS_SIGN};

/// The texts of one WAMIT run's files, each with its name for messages.
#[derive(Debug, Clone, Default)]
pub struct WamitFiles {
    /// `.1`: added mass and damping.
    pub radiation: (String, String),
    /// `.3` (diffraction) or `.2` (Haskind): excitation.
    pub excitation: (String, String),
    /// `.4`: motion RAOs.
    pub motion: Option<(String, String)>,
    /// `.hst`: hydrostatic restoring.
    pub hydrostatics: Option<(String, String)>,
    /// `.mmx`: mass matrix.
    pub mass: Option<(String, String)>,
    /// `.out`: the run's report (gravity, length scale, depth); without it (Capytaine's WAMIT
    /// export writes none) they come from the caller.
    pub report: Option<(String, String)>,
    /// `.cfg`: the run's configuration, where given (IPEROUT).
    pub config: Option<(String, String)>,
}

/// Count of rotational indices (4, 5, 6 in WAMIT's 1-based numbering) among `i`, `j`.
fn rotational(indices: &[usize]) -> i32 {
    indices.iter().filter(|&&i| i >= 3).count() as i32
}

/// The numeric rows of a WAMIT output file: every line whose fields all parse as numbers
/// (the header line and blank lines are skipped). Each row must have one of `widths` fields.
fn rows(file: &str, text: &str, widths: &[usize]) -> Result<Vec<Vec<f64>>, HydroError> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.is_empty() {
            continue;
        }
        let Ok(values) = fields
            .iter()
            .map(|f| f.replace(['D', 'd'], "E").parse::<f64>())
            .collect::<Result<Vec<f64>, _>>()
        else {
            if out.is_empty() {
                continue; // the header
            }
            return Err(HydroError::field(
                file,
                format!("line {}", n + 1),
                format!("'{}' is not a row of numbers", line.trim()),
            ));
        };
        if let Some(v) = values.iter().find(|v| !v.is_finite()) {
            return Err(HydroError::field(
                file,
                format!("line {}", n + 1),
                format!("{v} is not a finite number"),
            ));
        }
        if !widths.contains(&values.len()) {
            return Err(HydroError::field(
                file,
                format!("line {}", n + 1),
                format!(
                    "{} columns where {} are expected",
                    values.len(),
                    widths
                        .iter()
                        .map(|w| w.to_string())
                        .collect::<Vec<_>>()
                        .join(" or ")
                ),
            ));
        }
        out.push(values);
    }
    if out.is_empty() {
        return Err(HydroError::read(file, "no rows of numbers"));
    }
    Ok(out)
}

/// A 1-based WAMIT mode index as our 0-based DOF; bodies after the first are refused.
fn mode(file: &str, line: usize, v: f64) -> Result<usize, HydroError> {
    if v.fract() != 0.0 || !(1.0..=6.0).contains(&v) {
        return Err(HydroError::field(
            file,
            format!("row {line}"),
            format!("mode index {v}: one body with modes 1–6 is read"),
        ));
    }
    Ok(v as usize - 1)
}

/// A period key that sorts and compares exactly (the files print the same text for one
/// period, so the parsed values are identical).
fn key(per: f64) -> u64 {
    per.to_bits()
}

/// What the report says about the run: gravity, length scale and water depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunReport {
    /// g [m/s²].
    pub gravity: f64,
    /// ULEN, the length that makes the outputs non-dimensional \[m\].
    pub length_scale: f64,
    /// Water depth \[m\]; None for infinite.
    pub water_depth: Option<f64>,
}

/// Reads `Gravity:`, `Length scale:` and `Water depth:` from a WAMIT `.out` report.
pub fn run_report(file: &str, text: &str) -> Result<RunReport, HydroError> {
    let after = |label: &str| -> Option<&str> {
        text.lines()
            .find_map(|l| l.find(label).map(|i| l[i + label.len()..].trim()))
    };
    let number = |label: &str| -> Result<f64, HydroError> {
        let v = after(label)
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|s| s.parse::<f64>().ok())
            .ok_or_else(|| HydroError::field(file, label.trim_end_matches(':'), "not found in the report"))?;
        if !(v.is_finite() && v > 0.0) {
            return Err(HydroError::field(
                file,
                label.trim_end_matches(':'),
                format!("{v}: must be a positive number"),
            ));
        }
        Ok(v)
    };
    let water_depth = match after("Water depth:") {
        Some(rest) if rest.to_lowercase().starts_with("infinite") => None,
        Some(rest) => rest
            .split_whitespace()
            .next()
            .and_then(|s| s.parse::<f64>().ok())
            .filter(|d| d.is_finite() && *d > 0.0),
        None => None,
    };
    Ok(RunReport {
        gravity: number("Gravity:")?,
        length_scale: number("Length scale:")?,
        water_depth,
    })
}

/// A 6×6 matrix from rows `I J value`, scaled by `scale(i, j)`, turned into our axes.
fn matrix_from_rows(
    file: &str,
    rows: &[Vec<f64>],
    scale: impl Fn(usize, usize) -> f64,
) -> Result<Matrix6<f64>, HydroError> {
    let mut m = Matrix6::zeros();
    for (n, r) in rows.iter().enumerate() {
        let (i, j) = (mode(file, n + 1, r[0])?, mode(file, n + 1, r[1])?);
        m[(i, j)] = r[2] * scale(i, j);
    }
    Ok(to_body_axes(&m))
}

/// The mass block of a `.mmx` file: the `I J value` rows after the line naming `MASS(I,J)`.
fn mass_rows(file: &str, text: &str) -> Result<Vec<Vec<f64>>, HydroError> {
    let mut lines = text.lines().skip_while(|l| !l.contains("MASS(I,J)"));
    if lines.next().is_none() {
        return Err(HydroError::field(file, "MASS(I,J)", "no mass matrix block"));
    }
    let block: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split_whitespace()
                .map(str::parse::<f64>)
                .collect::<Result<Vec<_>, _>>()
        })
        .take_while(|r| matches!(r, Ok(v) if v.len() == 3))
        .map(Result::unwrap)
        .collect();
    if block.is_empty() {
        return Err(HydroError::field(file, "MASS(I,J)", "the block holds no rows"));
    }
    Ok(block)
}

/// The run's IPEROUT from its `.cfg` (1, periods, when not given).
fn period_output(file: &str, text: &str) -> Result<(), HydroError> {
    for line in text.lines() {
        let l = line.trim().to_uppercase();
        if let Some(rest) = l.strip_prefix("IPEROUT") {
            let v = rest.trim_start_matches([' ', '=']).split_whitespace().next();
            if v != Some("1") {
                return Err(HydroError::field(
                    file,
                    "IPEROUT",
                    format!(
                        "{}: only periods in the first column (IPEROUT=1, the default) are read",
                        v.unwrap_or("?")
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// A table `PER β I |X| φ Re Im` on the grid `periods` (ascending ω) and `headings` (solver
/// degrees, in the order of `order`), scaled per DOF and turned into our axes.
fn dof_table(
    file: &str,
    rows: &[Vec<f64>],
    periods: &[u64],
    solver_headings: &[u64],
    order: &[usize],
    scale: impl Fn(usize) -> f64,
) -> Result<DofTable, HydroError> {
    let mut table = DofTable::zeros(periods.len(), order.len());
    let mut seen = vec![false; 6 * periods.len() * order.len()];
    for (n, r) in rows.iter().enumerate() {
        if r[0] <= 0.0 {
            continue; // zero or infinite frequency: no excitation there
        }
        let Some(f) = periods.iter().position(|&p| p == key(r[0])) else {
            return Err(HydroError::field(
                file,
                format!("row {}", n + 1),
                format!("period {} s is not one of the radiation file's", r[0]),
            ));
        };
        let Some(d) = solver_headings.iter().position(|&b| b == key(r[1])) else {
            return Err(HydroError::field(
                file,
                format!("row {}", n + 1),
                format!("heading {} deg is not one of the excitation file's", r[1]),
            ));
        };
        let h = order
            .iter()
            .position(|&k| k == d)
            .expect("order is a permutation");
        let dof = mode(file, n + 1, r[2])?;
        let value = Complex::new(r[5], r[6]) * (scale(dof) * AXIS_SIGN[dof]);
        table.set(dof, f, h, value);
        seen[(dof * periods.len() + f) * order.len() + h] = true;
    }
    if let Some(i) = seen.iter().position(|s| !s) {
        let (dof, rest) = (
            i / (periods.len() * order.len()),
            i % (periods.len() * order.len()),
        );
        let (f, h) = (rest / order.len(), rest % order.len());
        let per = f64::from_bits(periods[f]);
        return Err(HydroError::field(
            file,
            "rows",
            format!(
                "no value for mode {} at period {per} s, heading {:.1} deg",
                dof + 1,
                f64::from_bits(solver_headings[order[h]])
            ),
        ));
    }
    Ok(table)
}

/// Reads one WAMIT run, dimensioned with the water density `rho` [kg/m³]; `given` stands in
/// for the `.out` report where the run has none.
pub fn read(files: &WamitFiles, rho: f64, given: Option<RunReport>) -> Result<Hydrodynamics, HydroError> {
    let (one_name, one) = &files.radiation;
    if !(rho.is_finite() && rho > 0.0) {
        return Err(HydroError::field(
            one_name,
            "rho",
            format!("{rho}: must be a positive number"),
        ));
    }
    if let Some((name, text)) = &files.config {
        period_output(name, text)?;
    }
    let report = match (&files.report, given) {
        (Some((name, text)), _) => run_report(name, text)?,
        (None, Some(r)) => r,
        (None, None) => {
            return Err(HydroError::field(
                one_name,
                "Length scale",
                "no .out report beside it: give g and ulen_m (WAMIT's gravity and length scale) in the particulars",
            ))
        }
    };
    let (g, l) = (report.gravity, report.length_scale);

    // Added mass and damping per period, with ω = 0 (PER = −1) and ∞ (PER = 0) apart.
    let radiation = rows(one_name, one, &[4, 5])?;
    let mut by_period: BTreeMap<u64, (f64, Matrix6<f64>, Matrix6<f64>)> = BTreeMap::new();
    let mut zero = None::<Matrix6<f64>>;
    let mut infinite = None::<Matrix6<f64>>;
    for (n, r) in radiation.iter().enumerate() {
        let (i, j) = (mode(one_name, n + 1, r[1])?, mode(one_name, n + 1, r[2])?);
        let k = 3 + rotational(&[i, j]);
        let a = rho * l.powi(k) * r[3];
        let per = r[0];
        if per == -1.0 || per == 0.0 {
            let m = if per == -1.0 { &mut zero } else { &mut infinite };
            m.get_or_insert_with(Matrix6::zeros)[(i, j)] = a;
            continue;
        }
        if !(per.is_finite() && per > 0.0) || r.len() < 5 {
            return Err(HydroError::field(
                one_name,
                format!("row {}", n + 1),
                format!("period {per} s without a damping column, or not a positive number"),
            ));
        }
        let omega = std::f64::consts::TAU / per;
        let e = by_period
            .entry(key(per))
            .or_insert((omega, Matrix6::zeros(), Matrix6::zeros()));
        e.1[(i, j)] = a;
        e.2[(i, j)] = rho * omega * l.powi(k) * r[4];
    }
    // Ascending ω is descending period.
    let mut grid: Vec<(u64, f64, Matrix6<f64>, Matrix6<f64>)> =
        by_period.into_iter().map(|(p, (w, a, b))| (p, w, a, b)).collect();
    grid.sort_by(|x, y| x.1.total_cmp(&y.1));
    let periods: Vec<u64> = grid.iter().map(|g| g.0).collect();

    let (x_name, x_text) = &files.excitation;
    let x_rows = rows(x_name, x_text, &[7])?;
    let mut solver_deg: Vec<u64> = Vec::new();
    for r in x_rows.iter().filter(|r| r[0] > 0.0) {
        if !solver_deg.contains(&key(r[1])) {
            solver_deg.push(key(r[1]));
        }
    }
    let solver_rad: Vec<f64> = solver_deg
        .iter()
        .map(|&b| f64::from_bits(b).to_radians())
        .collect();
    let (headings, order) = heading_order(x_name, &solver_rad)?;
    let excitation = dof_table(x_name, &x_rows, &periods, &solver_deg, &order, |dof| {
        rho * g * l.powi(2 + rotational(&[dof]))
    })?;
    let motion_rao = match &files.motion {
        None => None,
        Some((name, text)) => {
            let r = rows(name, text, &[7])?;
            Some(dof_table(name, &r, &periods, &solver_deg, &order, |dof| {
                l.powi(-rotational(&[dof]))
            })?)
        }
    };
    let restoring = match &files.hydrostatics {
        None => None,
        Some((name, text)) => Some(matrix_from_rows(name, &rows(name, text, &[3])?, |i, j| {
            rho * g * l.powi(2 + rotational(&[i, j]))
        })?),
    };
    let mass = match &files.mass {
        None => None,
        Some((name, text)) => Some(matrix_from_rows(name, &mass_rows(name, text)?, |i, j| {
            rho * l.powi(3 + rotational(&[i, j]))
        })?),
    };
    let h = Hydrodynamics {
        solver: "WAMIT".to_string(),
        rho,
        g,
        water_depth: report.water_depth,
        omega: grid.iter().map(|g| g.1).collect(),
        headings,
        added_mass: grid.iter().map(|g| to_body_axes(&g.2)).collect(),
        damping: grid.iter().map(|g| to_body_axes(&g.3)).collect(),
        added_mass_infinite: infinite.map(|m| to_body_axes(&m)),
        added_mass_zero: zero.map(|m| to_body_axes(&m)),
        excitation,
        motion_rao,
        mass,
        restoring,
    };
    check_grid(one_name, &h)?;
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    const REPORT: &str =
        " Gravity:     9.81000                Length scale:        2.00000\n Water depth:        infinite\n";

    fn files(one: &str, three: &str) -> WamitFiles {
        WamitFiles {
            radiation: ("r.1".into(), one.into()),
            excitation: ("r.3".into(), three.into()),
            report: Some(("r.out".into(), REPORT.into())),
            ..Default::default()
        }
    }

    /// One period (2π s, ω = 1), heave–heave and pitch–pitch only, one heading.
    const ONE: &str = " WAMIT header\n -1.0 3 3 9.0\n 0.0 3 3 4.0\n 6.283185307179586 3 3 5.0 0.5\n 6.283185307179586 5 5 7.0 0.25\n 3.141592653589793 3 3 4.5 0.4\n";
    /// Every mode at both periods, heading 0; heave Re 1 at ω = 1 and Im 1 at ω = 2.
    fn three() -> String {
        let mut t = String::from(" header\n");
        for (per, re, im) in [("6.283185307179586", 1.0, 0.0), ("3.141592653589793", 0.0, 1.0)] {
            for m in 1..=6 {
                let (re, im) = if m == 3 { (re, im) } else { (0.0, 0.0) };
                t += &format!(" {per} 0.0 {m} 1.0 0.0 {re} {im}\n");
            }
        }
        t
    }

    #[test]
    fn the_non_dimensional_outputs_are_dimensioned_by_rho_g_and_the_length_scale() {
        let h = read(&files(ONE, &three()), 1000.0, None).unwrap();
        // ω ascending: 1 then 2 rad/s.
        assert_eq!(h.omega.len(), 2);
        assert!((h.omega[0] - 1.0).abs() < 1e-12 && (h.omega[1] - 2.0).abs() < 1e-12);
        // A33 = ρ L³ Ā (k = 3), B33 = ρ ω L³ B̄; A55 = ρ L⁵ Ā (k = 5).
        assert!((h.added_mass[0][(2, 2)] - 1000.0 * 8.0 * 5.0).abs() < 1e-9);
        assert!((h.damping[0][(2, 2)] - 1000.0 * 1.0 * 8.0 * 0.5).abs() < 1e-9);
        assert!((h.damping[1][(2, 2)] - 1000.0 * 2.0 * 8.0 * 0.4).abs() < 1e-9);
        assert!((h.added_mass[0][(4, 4)] - 1000.0 * 32.0 * 7.0).abs() < 1e-9);
        // PER = −1 and 0 are A(0) and A(∞), not grid points.
        assert!((h.added_mass_zero.unwrap()[(2, 2)] - 1000.0 * 8.0 * 9.0).abs() < 1e-9);
        assert!((h.added_mass_infinite.unwrap()[(2, 2)] - 1000.0 * 8.0 * 4.0).abs() < 1e-9);
        // Heave force X3 = ρ g L² X̄, and z up → z down flips its sign; e^{iωt} is kept.
        let x = h.excitation.get(2, 0, 0);
        assert!(
            (x.re + 1000.0 * 9.81 * 4.0).abs() < 1e-6 && x.im.abs() < 1e-9,
            "{x}"
        );
        let x = h.excitation.get(2, 1, 0);
        assert!(
            x.re.abs() < 1e-9 && (x.im + 1000.0 * 9.81 * 4.0).abs() < 1e-6,
            "{x}"
        );
    }

    #[test]
    fn a_missing_excitation_value_and_a_bad_row_are_named() {
        let e = read(
            &files(ONE, " h\n 6.283185307179586 0.0 3 1.0 0.0 1.0 0.0\n"),
            1000.0,
            None,
        )
        .unwrap_err();
        assert!(e.to_string().contains("no value for mode 1"), "{e}");
        let e = read(
            &files(" h\n 6.28 3 3 1.0 1.0\n 6.28 3 3 oops 1\n", &three()),
            1000.0,
            None,
        )
        .unwrap_err();
        assert!(e.to_string().contains("r.1"), "{e}");
        let e = read(&files(" h\n 6.28 3 9 1.0 1.0\n", &three()), 1000.0, None).unwrap_err();
        assert!(e.to_string().contains("mode index 9"), "{e}");
        let mut f = files(ONE, &three());
        f.report = Some(("r.out".into(), "no numbers here".into()));
        let e = read(&f, 1000.0, None).unwrap_err();
        assert_eq!(e.to_string(), "r.out: Gravity: not found in the report");
    }

    #[test]
    fn only_periods_in_the_first_column_are_read() {
        let mut f = files(ONE, &three());
        f.config = Some(("r.cfg".into(), "IPEROUT=2\n".into()));
        let e = read(&f, 1000.0, None).unwrap_err();
        assert!(e.to_string().contains("IPEROUT"), "{e}");
        f.config = Some(("r.cfg".into(), "IPERIN=2\nIPEROUT = 1\n".into()));
        assert!(read(&f, 1000.0, None).is_ok());
    }
}
