//! Hydrodynamic data from the solvers hydrodynamicists use, turned into this project's vessel
//! file: Capytaine's NetCDF dataset ([`capytaine`]) and WAMIT's numeric outputs ([`wamit`]),
//! with the main particulars, viscous damping and thrusters from a small JSON the user writes
//! ([`particulars`]). [`vessel_file`] builds the vessel file; [`check`] tests a vessel file against the
//! physics, [`symmetry`] whether it is symmetric port–starboard.
//!
//! Every reader returns a [`Hydrodynamics`] already in this project's conventions
//! (vessels/README.md, docs/vessels.md):
//!
//! - axes: body frame x forward, y starboard, z down. Both solvers use x forward, y port, z up,
//!   a rotation of π about x, so DOF k is multiplied by `AXIS_SIGN[k]` = (+, −, −, +, −, −):
//!   forces and motions as T·F, matrices as T·M·T (Fossen 2011, §2.1; Faltinsen 1990, §2.2);
//! - time: x(t) = Re{H·e^{iωt}} relative to the wave elevation ζ = ζₐ cos ωt at the body origin.
//!   WAMIT uses e^{iωt} (WAMIT User Manual v7, §4.1), Capytaine e^{−iωt} (Capytaine
//!   documentation, "Conventions"), so Capytaine's complex amplitudes are conjugated;
//! - heading: the direction the waves travel to, from the bow towards starboard. The solvers
//!   measure it from +x towards +y (port), so β = −β_solver (mod 2π).

pub mod capytaine;
pub mod check;
pub mod files;
pub mod particulars;
pub mod symmetry;
pub mod vessel_file;
pub mod wamit;

use nalgebra::{Complex, Matrix6};

/// The sign of each DOF (surge, sway, heave, roll, pitch, yaw) between the solvers' z-up,
/// y-port axes and this project's z-down, y-starboard body frame.
pub const AXIS_SIGN: [f64; 6] = [1.0, -1.0, -1.0, 1.0, -1.0, -1.0];

/// The sign of each DOF under the mirror image y → −y of a hull symmetric port–starboard:
/// surge, heave and pitch are even, sway, roll and yaw odd (Faltinsen 1990, §3.3).
pub const MIRROR_SIGN: [f64; 6] = [1.0, -1.0, 1.0, -1.0, 1.0, -1.0];

/// The names of the six DOF in the order of every matrix and table.
pub const DOF: [&str; 6] = ["surge", "sway", "heave", "roll", "pitch", "yaw"];

/// Hydrodynamic data that cannot be read or used, with the file and field that are wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HydroError {
    /// A file could not be read at all.
    #[error("{file}: {problem}")]
    Read {
        /// The file's path.
        file: String,
        /// Why it could not be read.
        problem: String,
    },
    /// A field of a file is missing or holds values that cannot be used.
    #[error("{file}: {field}: {problem}")]
    Field {
        /// The file's path.
        file: String,
        /// Where in it, such as a NetCDF variable or dimension, a line or block of a WAMIT file
        /// or a key of the particulars.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}

impl HydroError {
    /// The problem's text is put on one line: a damaged file's names and a reading crate's
    /// messages that quote them may hold control characters (escaped here).
    pub(crate) fn read(file: impl Into<String>, problem: impl std::fmt::Display) -> Self {
        Self::Read {
            file: file.into(),
            problem: crate::text::one_line(&problem.to_string()),
        }
    }

    /// As [`read`](Self::read), with the field; both on one line.
    pub(crate) fn field(
        file: impl Into<String>,
        field: impl Into<String>,
        problem: impl std::fmt::Display,
    ) -> Self {
        Self::Field {
            file: file.into(),
            field: crate::text::one_line(&field.into()),
            problem: crate::text::one_line(&problem.to_string()),
        }
    }
}

/// A complex quantity per DOF, frequency and heading (a force RAO per metre of wave amplitude,
/// or a motion RAO), stored \[dof\]\[freq\]\[heading\].
#[derive(Debug, Clone, PartialEq)]
pub struct DofTable {
    /// Number of frequencies.
    pub n_freq: usize,
    /// Number of headings.
    pub n_head: usize,
    values: Vec<Complex<f64>>,
}

impl DofTable {
    /// A table of zeros.
    pub fn zeros(n_freq: usize, n_head: usize) -> Self {
        Self {
            n_freq,
            n_head,
            values: vec![Complex::new(0.0, 0.0); 6 * n_freq * n_head],
        }
    }

    fn index(&self, dof: usize, freq: usize, head: usize) -> usize {
        (dof * self.n_freq + freq) * self.n_head + head
    }

    /// The value of DOF `dof` at frequency index `freq` and heading index `head`.
    pub fn get(&self, dof: usize, freq: usize, head: usize) -> Complex<f64> {
        self.values[self.index(dof, freq, head)]
    }

    /// Sets the value of DOF `dof` at frequency index `freq` and heading index `head`.
    pub fn set(&mut self, dof: usize, freq: usize, head: usize, value: Complex<f64>) {
        let i = self.index(dof, freq, head);
        self.values[i] = value;
    }

    /// Whether every value is a finite number.
    pub fn is_finite(&self) -> bool {
        self.values.iter().all(|v| v.re.is_finite() && v.im.is_finite())
    }
}

/// One body's first-order hydrodynamic data at zero forward speed, in this project's
/// conventions (module documentation), dimensional SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Hydrodynamics {
    /// What wrote the data ("Capytaine 2.3.1", "WAMIT").
    pub solver: String,
    /// Water density the data is dimensioned with [kg/m³].
    pub rho: f64,
    /// Acceleration of gravity [m/s²].
    pub g: f64,
    /// Water depth \[m\]; None for infinite depth.
    pub water_depth: Option<f64>,
    /// Wave frequencies [rad/s], positive, finite and strictly ascending.
    pub omega: Vec<f64>,
    /// Wave headings \[rad\] in [0, 2π), strictly ascending (the data's own headings, turned
    /// into this project's convention).
    pub headings: Vec<f64>,
    /// Added mass A(ω) per frequency [kg, kg·m, kg·m²].
    pub added_mass: Vec<Matrix6<f64>>,
    /// Potential (radiation) damping B(ω) per frequency [kg/s, kg·m/s, kg·m²/s].
    pub damping: Vec<Matrix6<f64>>,
    /// Added mass at infinite frequency, where the data has it.
    pub added_mass_infinite: Option<Matrix6<f64>>,
    /// Added mass at zero frequency, where the data has it.
    pub added_mass_zero: Option<Matrix6<f64>>,
    /// First-order wave excitation (Froude–Krylov plus diffraction) per metre of wave
    /// amplitude [N/m, N·m/m].
    pub excitation: DofTable,
    /// Motion RAOs [m/m, rad/m], where the solver computed them.
    pub motion_rao: Option<DofTable>,
    /// Rigid-body mass matrix about the body origin, where the data has it.
    pub mass: Option<Matrix6<f64>>,
    /// Hydrostatic and gravitational restoring matrix C, where the data has it.
    pub restoring: Option<Matrix6<f64>>,
}

/// T·M·T with T = diag([`AXIS_SIGN`]): a 6×6 matrix turned from the solvers' axes into ours.
pub fn to_body_axes(m: &Matrix6<f64>) -> Matrix6<f64> {
    Matrix6::from_fn(|i, j| AXIS_SIGN[i] * AXIS_SIGN[j] * m[(i, j)])
}

/// The heading −β in [0, 2π): the reflection y → −y of a heading, which turns a solver's
/// (from +x towards port) into this project's (from the bow towards starboard), and a heading
/// into its mirror image across the centre plane.
pub fn reflected(beta: f64) -> f64 {
    let h = (-beta).rem_euclid(std::f64::consts::TAU);
    // −0 and values a rounding below 2π are heading 0.
    if h >= std::f64::consts::TAU - 1e-9 {
        0.0
    } else {
        h.abs()
    }
}

/// A solver's wave heading \[rad\] (travel direction from +x towards port) as this project's
/// heading (from the bow towards starboard) in [0, 2π).
pub fn heading_from_solver(beta: f64) -> f64 {
    reflected(beta)
}

/// The order of a solver's headings once turned into this project's: `order[k]` is the index
/// in the solver's list of the k-th smallest heading. Errors on repeated headings.
pub(crate) fn heading_order(
    file: &str,
    solver_headings: &[f64],
) -> Result<(Vec<f64>, Vec<usize>), HydroError> {
    let ours: Vec<f64> = solver_headings.iter().map(|&b| heading_from_solver(b)).collect();
    let mut order: Vec<usize> = (0..ours.len()).collect();
    order.sort_by(|&a, &b| ours[a].total_cmp(&ours[b]));
    let sorted: Vec<f64> = order.iter().map(|&k| ours[k]).collect();
    if let Some(w) = sorted.windows(2).find(|w| (w[1] - w[0]).abs() < 1e-9) {
        return Err(HydroError::field(
            file,
            "wave headings",
            format!(
                "heading {:.3} deg appears twice (after turning into 0..360 deg)",
                w[0].to_degrees()
            ),
        ));
    }
    Ok((sorted, order))
}

/// Checks what every reader must deliver: frequencies positive and ascending, matrices and
/// forces finite and of matching sizes.
pub(crate) fn check_grid(file: &str, h: &Hydrodynamics) -> Result<(), HydroError> {
    if h.omega.len() < 2 {
        return Err(HydroError::field(
            file,
            "frequencies",
            format!(
                "{} finite positive frequencies; at least 2 are needed",
                h.omega.len()
            ),
        ));
    }
    if let Some(k) = (1..h.omega.len()).find(|&k| h.omega[k] <= h.omega[k - 1]) {
        return Err(HydroError::field(
            file,
            "frequencies",
            format!(
                "not strictly ascending once sorted: {} rad/s appears twice",
                h.omega[k]
            ),
        ));
    }
    if h.headings.is_empty() {
        return Err(HydroError::field(file, "wave headings", "none in the data"));
    }
    for (name, mats) in [("added mass", &h.added_mass), ("damping", &h.damping)] {
        if mats.len() != h.omega.len() {
            return Err(HydroError::field(
                file,
                name,
                format!("{} matrices for {} frequencies", mats.len(), h.omega.len()),
            ));
        }
        if let Some(k) = mats.iter().position(|m| m.iter().any(|v| !v.is_finite())) {
            return Err(HydroError::field(
                file,
                name,
                format!("a value at {:.4} rad/s is not a finite number", h.omega[k]),
            ));
        }
    }
    for (name, m) in [
        ("mass matrix", h.mass),
        ("hydrostatic stiffness", h.restoring),
        ("added mass at infinite frequency", h.added_mass_infinite),
        ("added mass at zero frequency", h.added_mass_zero),
    ] {
        if m.is_some_and(|m| m.iter().any(|v| !v.is_finite())) {
            return Err(HydroError::field(
                file,
                name,
                "holds a value that is not a finite number",
            ));
        }
    }
    if h.motion_rao.as_ref().is_some_and(|t| !t.is_finite()) {
        return Err(HydroError::field(
            file,
            "motion RAO",
            "holds a value that is not a finite number",
        ));
    }
    if (h.excitation.n_freq, h.excitation.n_head) != (h.omega.len(), h.headings.len()) {
        return Err(HydroError::field(
            file,
            "excitation",
            "its frequencies or headings differ from the radiation data's",
        ));
    }
    if !h.excitation.is_finite() {
        return Err(HydroError::field(
            file,
            "excitation",
            "holds a value that is not a finite number",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_problem_quoting_a_damaged_name_is_one_line() {
        let e = HydroError::read("b.nc", "variable 'x\n_FillValue\0' references dimension 9");
        let text = e.to_string();
        assert_eq!(text.lines().count(), 1, "{text}");
        assert!(text.contains("x\\n_FillValue\\u{0}"), "{text}");
        let e = HydroError::field("b.nc", "wave\nlength", "bad\rvalue");
        assert_eq!(e.to_string(), "b.nc: wave\\nlength: bad\\rvalue");
    }

    #[test]
    fn solver_headings_turn_to_starboard_positive() {
        // Waves travelling along +x (following sea) stay 0; waves to port (+y up-frame) are
        // waves to port in ours too, 270 deg; head seas stay 180 deg.
        assert_eq!(heading_from_solver(0.0), 0.0);
        assert!((heading_from_solver(PI / 2.0) - 1.5 * PI).abs() < 1e-12);
        assert!((heading_from_solver(PI) - PI).abs() < 1e-12);
        assert!((heading_from_solver(-PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert_eq!(heading_from_solver(2.0 * PI), 0.0);
    }

    #[test]
    fn the_axis_change_is_a_rotation_and_its_own_inverse() {
        // T·M·T twice is M, and the change keeps a symmetric matrix symmetric.
        let m = Matrix6::from_fn(|i, j| (1 + i + j) as f64 + if i == j { 10.0 } else { 0.0 });
        assert_eq!(to_body_axes(&to_body_axes(&m)), m);
        assert_eq!(to_body_axes(&m), to_body_axes(&m).transpose());
        // Heave-pitch coupling keeps its sign (both flip), sway-roll coupling flips.
        assert_eq!(to_body_axes(&m)[(2, 4)], m[(2, 4)]);
        assert_eq!(to_body_axes(&m)[(1, 3)], -m[(1, 3)]);
    }

    #[test]
    fn repeated_headings_are_refused() {
        let e = heading_order("f.nc", &[0.0, 2.0 * PI]).unwrap_err();
        assert!(e.to_string().contains("appears twice"), "{e}");
        let (h, order) = heading_order("f.nc", &[0.0, PI / 2.0, PI]).unwrap();
        assert_eq!(order, vec![0, 2, 1]);
        assert!((h[2] - 1.5 * PI).abs() < 1e-12);
    }
}
