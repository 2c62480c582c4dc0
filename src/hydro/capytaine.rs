//! Capytaine's dataset as `capytaine.io.xarray` writes it to NetCDF (`to_netcdf` after
//! `separate_complex_values`): NetCDF-3 (scipy's engine) or NetCDF-4 (netCDF4 or h5netcdf).
//!
//! Read: `omega` (or `freq` \[Hz\], `period` \[s\]), `wave_direction` \[rad\], `added_mass` and
//! `radiation_damping` (omega, radiating_dof, influenced_dof), `excitation_force` or
//! `Froude_Krylov_force` + `diffraction_force` (complex, omega, wave_direction,
//! influenced_dof), and where present `inertia_matrix`, `hydrostatic_stiffness`, `rho`, `g`,
//! `water_depth`, `forward_speed`, and the motion RAOs `RAO` (complex, omega, wave_direction,
//! radiating_dof) that `capytaine.post_pro.rao` computes. The dimensions are found by name, so their order in the
//! file does not matter. Row i of a matrix is the influenced DOF i, column j the radiating DOF
//! j (A_ij: force i per acceleration j; Capytaine documentation, "Outputs").
//!
//! Zero and infinite frequencies (Capytaine ≥ 2.0 solves them) give A(0) and A(∞); the
//! excitation there is not defined, so they are not part of the frequency grid.

use nalgebra::{Complex, Matrix6};
use netcdf_reader::NcFile;

use super::{check_grid, heading_order, to_body_axes, DofTable, HydroError, Hydrodynamics, AXIS_SIGN};

/// Capytaine's names of the six rigid-body DOF, in our order.
const CAPYTAINE_DOF: [&str; 6] = ["surge", "sway", "heave", "roll", "pitch", "yaw"];

/// A variable with its dimension names, for lookups by name.
struct Named {
    name: String,
    dims: Vec<String>,
    shape: Vec<usize>,
    /// The values in row-major order of `dims`.
    data: Vec<f64>,
}

impl Named {
    fn axis(&self, file: &str, dim: &str) -> Result<usize, HydroError> {
        self.dims.iter().position(|d| d == dim).ok_or_else(|| {
            HydroError::field(
                file,
                &self.name,
                format!("has no dimension '{dim}' (it has {})", self.dims.join(", ")),
            )
        })
    }

    /// The value at the given index of each named dimension (the others at 0).
    fn at(&self, index: &[(usize, usize)]) -> f64 {
        let mut ix = vec![0usize; self.dims.len()];
        for &(axis, i) in index {
            ix[axis] = i;
        }
        // An index past its dimension (a file whose coordinates disagree with its data) reads
        // as NaN, which the checks of every matrix and table refuse.
        if ix.len() != self.shape.len() || ix.iter().zip(&self.shape).any(|(&i, &n)| i >= n) {
            return f64::NAN;
        }
        let flat = ix.iter().zip(&self.shape).fold(0, |acc, (&i, &n)| acc * n + i);
        self.data.get(flat).copied().unwrap_or(f64::NAN)
    }
}

struct Reader<'a> {
    file: &'a str,
    nc: NcFile,
}

impl Reader<'_> {
    fn has(&self, name: &str) -> bool {
        self.nc.variable(name).is_ok()
    }

    fn named(&self, name: &str) -> Result<Named, HydroError> {
        let var = self.nc.variable(name).map_err(|_| {
            HydroError::field(self.file, name, "missing: not a Capytaine hydrodynamics dataset?")
        })?;
        let dims = var.dimensions().iter().map(|d| d.name.clone()).collect();
        let array = self
            .nc
            .read_variable_as_f64(name)
            .map_err(|e| HydroError::field(self.file, name, format!("cannot be read: {e}")))?;
        Ok(Named {
            name: name.to_string(),
            dims,
            shape: array.shape().to_vec(),
            data: array.iter().copied().collect(),
        })
    }

    fn values(&self, name: &str) -> Result<Vec<f64>, HydroError> {
        Ok(self.named(name)?.data)
    }

    fn scalar(&self, name: &str) -> Result<Option<f64>, HydroError> {
        if !self.has(name) {
            return Ok(None);
        }
        match self.values(name)?.as_slice() {
            [v] => Ok(Some(*v)),
            v => Err(HydroError::field(
                self.file,
                name,
                format!("{} values where one is expected", v.len()),
            )),
        }
    }

    fn strings(&self, name: &str) -> Result<Vec<String>, HydroError> {
        self.nc
            .read_variable_as_strings(name)
            .map_err(|e| HydroError::field(self.file, name, format!("cannot be read: {e}")))
    }

    /// For each of our six DOF, its index along the dimension `dim` (names such as "Heave",
    /// or "body__Heave" for a one-body problem).
    fn dof_index(&self, dim: &str) -> Result<[usize; 6], HydroError> {
        let names = self.strings(dim)?;
        let bare: Vec<String> = names
            .iter()
            .map(|n| n.rsplit("__").next().unwrap_or(n).trim().to_lowercase())
            .collect();
        let mut index = [0usize; 6];
        for (k, want) in CAPYTAINE_DOF.iter().enumerate() {
            let found: Vec<usize> = (0..bare.len()).filter(|&i| bare[i] == *want).collect();
            match found.as_slice() {
                [i] => index[k] = *i,
                [] => {
                    return Err(HydroError::field(
                        self.file,
                        dim,
                        format!(
                            "no rigid-body DOF '{want}' (the data has {}); solve all six rigid-body DOF",
                            names.join(", ")
                        ),
                    ))
                }
                _ => {
                    return Err(HydroError::field(
                        self.file,
                        dim,
                        format!("'{want}' appears {} times: one body at a time", found.len()),
                    ))
                }
            }
        }
        Ok(index)
    }

    /// The frequencies [rad/s] of the `omega` dimension (or of `freq` or `period`) in the
    /// file's order, and that dimension's name.
    fn frequencies(&self) -> Result<(String, Vec<f64>), HydroError> {
        for (dim, to_omega) in [
            ("omega", (|w| w) as fn(f64) -> f64),
            ("freq", |f| std::f64::consts::TAU * f),
            ("period", |t| std::f64::consts::TAU / t),
        ] {
            if self.nc.dimension(dim).is_ok() && self.has(dim) {
                let w = self.values(dim)?.into_iter().map(to_omega).collect();
                return Ok((dim.to_string(), w));
            }
        }
        Err(HydroError::field(
            self.file,
            "omega",
            "no frequency dimension (omega, freq or period): wavenumber- or wavelength-indexed datasets are not read; export with omega",
        ))
    }

    /// A complex variable's (re, im) index along its `complex` dimension.
    fn complex_parts(&self) -> Result<(usize, usize), HydroError> {
        if !self.has("complex") {
            return Ok((0, 1));
        }
        let parts = self.strings("complex")?;
        let find = |p: &str| parts.iter().position(|s| s.trim() == p);
        match (find("re"), find("im")) {
            (Some(re), Some(im)) => Ok((re, im)),
            _ => Err(HydroError::field(
                self.file,
                "complex",
                format!("expected 're' and 'im', found {}", parts.join(", ")),
            )),
        }
    }
}

/// Reads a Capytaine dataset from the bytes of a NetCDF file named `file` (for messages).
pub fn read(file: &str, bytes: Vec<u8>) -> Result<Hydrodynamics, HydroError> {
    let nc = NcFile::from_vec(bytes)
        .map_err(|e| HydroError::read(file, format!("not a NetCDF file Capytaine wrote: {e}")))?;
    let r = Reader { file, nc };
    let version =
        r.nc.global_attribute("capytaine_version")
            .ok()
            .and_then(|a| a.value.as_string());
    if let Some(u) = r.scalar("forward_speed")? {
        if u != 0.0 {
            return Err(HydroError::field(
                file,
                "forward_speed",
                format!("{u} m/s: only zero forward speed (DP) is modelled"),
            ));
        }
    }
    let rho = r.scalar("rho")?.unwrap_or(1000.0);
    let g = r.scalar("g")?.unwrap_or(9.81);
    for (name, v) in [("rho", rho), ("g", g)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(HydroError::field(
                file,
                name,
                format!("{v}: must be a positive number"),
            ));
        }
    }
    let water_depth = r.scalar("water_depth")?.filter(|d| d.is_finite());

    let (freq_dim, omega_all) = r.frequencies()?;
    let rad = r.dof_index("radiating_dof")?;
    let inf = r.dof_index("influenced_dof")?;
    let matrix_at = |v: &Named, k: usize| -> Result<Matrix6<f64>, HydroError> {
        let (fa, ra, ia) = (
            v.axis(file, &freq_dim)?,
            v.axis(file, "radiating_dof")?,
            v.axis(file, "influenced_dof")?,
        );
        Ok(to_body_axes(&Matrix6::from_fn(|i, j| {
            v.at(&[(fa, k), (ra, rad[j]), (ia, inf[i])])
        })))
    };
    let a = r.named("added_mass")?;
    let b = r.named("radiation_damping")?;

    // The frequency grid: positive and finite, ascending; ω = 0 and ∞ kept apart.
    let mut grid: Vec<usize> = (0..omega_all.len())
        .filter(|&k| omega_all[k].is_finite() && omega_all[k] > 0.0)
        .collect();
    grid.sort_by(|&x, &y| omega_all[x].total_cmp(&omega_all[y]));
    let special = |pred: fn(f64) -> bool| -> Result<Option<Matrix6<f64>>, HydroError> {
        omega_all
            .iter()
            .position(|&w| pred(w))
            .map(|k| matrix_at(&a, k))
            .transpose()
    };
    let added_mass_zero = special(|w| w == 0.0)?;
    let added_mass_infinite = special(|w| w.is_infinite())?;
    let omega: Vec<f64> = grid.iter().map(|&k| omega_all[k]).collect();
    let added_mass = grid
        .iter()
        .map(|&k| matrix_at(&a, k))
        .collect::<Result<Vec<_>, _>>()?;
    let damping = grid
        .iter()
        .map(|&k| matrix_at(&b, k))
        .collect::<Result<Vec<_>, _>>()?;

    let solver_headings = r.values("wave_direction")?;
    let (headings, order) = heading_order(file, &solver_headings)?;
    let excitation = excitation(&r, &freq_dim, &grid, &order)?;
    // Motion RAOs, where the dataset carries them (`capytaine.post_pro.rao` as variable RAO).
    let motion_rao = if r.has("RAO") {
        let rao = r.named("RAO")?;
        Some(dof_table(&r, &[rao], "radiating_dof", &freq_dim, &grid, &order)?)
    } else {
        None
    };

    let matrix = |name: &str| -> Result<Option<Matrix6<f64>>, HydroError> {
        if !r.has(name) {
            return Ok(None);
        }
        let v = r.named(name)?;
        let (ra, ia) = (v.axis(file, "radiating_dof")?, v.axis(file, "influenced_dof")?);
        if v.dims.len() != 2 {
            return Err(HydroError::field(
                file,
                name,
                format!(
                    "dimensions {}: expected influenced_dof, radiating_dof",
                    v.dims.join(", ")
                ),
            ));
        }
        Ok(Some(to_body_axes(&Matrix6::from_fn(|i, j| {
            v.at(&[(ra, rad[j]), (ia, inf[i])])
        }))))
    };
    let h = Hydrodynamics {
        solver: match version {
            Some(v) => format!("Capytaine {v}"),
            None => "Capytaine".to_string(),
        },
        rho,
        g,
        water_depth,
        omega,
        headings,
        added_mass,
        damping,
        added_mass_infinite,
        added_mass_zero,
        excitation,
        motion_rao,
        mass: matrix("inertia_matrix")?,
        restoring: matrix("hydrostatic_stiffness")?,
    };
    check_grid(file, &h)?;
    Ok(h)
}

/// The excitation force per metre of wave amplitude on the grid frequencies `grid` and
/// headings in `order`, conjugated from e^{−iωt} and turned into our axes.
fn excitation(r: &Reader, freq_dim: &str, grid: &[usize], order: &[usize]) -> Result<DofTable, HydroError> {
    let parts: Vec<Named> = if r.has("excitation_force") {
        vec![r.named("excitation_force")?]
    } else if r.has("Froude_Krylov_force") && r.has("diffraction_force") {
        vec![r.named("Froude_Krylov_force")?, r.named("diffraction_force")?]
    } else {
        return Err(HydroError::field(
            r.file,
            "excitation_force",
            "missing (and no Froude_Krylov_force with diffraction_force): solve the diffraction problems too",
        ));
    };
    dof_table(r, &parts, "influenced_dof", freq_dim, grid, order)
}

/// The sum of the complex variables `parts` (complex, frequency, wave_direction, `dof_dim`) on
/// the grid frequencies and headings, conjugated from e^{−iωt} and turned into our axes.
fn dof_table(
    r: &Reader,
    parts: &[Named],
    dof_dim: &str,
    freq_dim: &str,
    grid: &[usize],
    order: &[usize],
) -> Result<DofTable, HydroError> {
    let file = r.file;
    let (re, im) = r.complex_parts()?;
    let inf = r.dof_index(dof_dim)?;
    let mut table = DofTable::zeros(grid.len(), order.len());
    for v in parts {
        let (ca, fa, ha, ia) = (
            v.axis(file, "complex")?,
            v.axis(file, freq_dim)?,
            v.axis(file, "wave_direction")?,
            v.axis(file, dof_dim)?,
        );
        for (f, &k) in grid.iter().enumerate() {
            for (h, &d) in order.iter().enumerate() {
                for dof in 0..6 {
                    let at = |c| v.at(&[(ca, c), (fa, k), (ha, d), (ia, inf[dof])]);
                    // e^{−iωt} → e^{iωt}: the conjugate; then T.
                    let value = Complex::new(at(re), -at(im)) * AXIS_SIGN[dof];
                    table.set(dof, f, h, table.get(dof, f, h) + value);
                }
            }
        }
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_that_are_not_netcdf_name_the_file() {
        let e = read("hull.nc", b"not a netcdf file".to_vec()).unwrap_err();
        assert!(e.to_string().starts_with("hull.nc: not a NetCDF file"), "{e}");
        let e = read("empty.nc", Vec::new()).unwrap_err();
        assert!(e.to_string().starts_with("empty.nc:"), "{e}");
    }
}
