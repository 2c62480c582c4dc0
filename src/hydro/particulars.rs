//! What the solvers do not give and the user writes in a small JSON file: the vessel's name
//! and main particulars, viscous damping, thrusters, and where wanted the mass properties
//! (docs/vessels.md, "The particulars file").
//!
//! ```json
//! {
//!   "name": "Barge", "scale": 50,
//!   "lpp_m": 2.0, "breadth_m": 0.5, "draught_m": 0.12,
//!   "mass_kg": 118.0, "cg_m": [0.0, 0.0, -0.02], "radii_of_gyration_m": [0.17, 0.55, 0.57],
//!   "viscous_damping": [2.0, 4.0, 0.0, 1.5, 0.0, 1.0],
//!   "thrusters": { "positions_m": [[0.8, 0.0], [-0.8, 0.0]], "azimuth_rad": [1.5708, 1.5708],
//!                  "k": [0.4, 0.4], "thrust_max_n": 1.5,
//!                  "tau_max": [3.0, 3.0, 2.4], "tau_dot_max": [1.0, 1.0, 0.8] }
//! }
//! ```

use nalgebra::{Matrix3, Matrix6, Vector3};
use serde::Deserialize;

use super::HydroError;
use crate::simulate::vessel::ThrusterData;

/// Linear viscous damping: six diagonal terms or a full 6×6 matrix \[SI\].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ViscousDamping {
    /// Bv = diag(d).
    Diagonal([f64; 6]),
    /// Bv as given, row by row.
    Full(Box<[[f64; 6]; 6]>),
}

/// The user's particulars file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Particulars {
    /// The vessel's name, as models and recordings will name it.
    pub name: String,
    /// A sentence on what the vessel is.
    #[serde(default)]
    pub description: Option<String>,
    /// Model scale 1:scale, where the data is of a model.
    #[serde(default)]
    pub scale: Option<f64>,
    /// Length between perpendiculars \[m\].
    pub lpp_m: f64,
    /// Breadth \[m\].
    pub breadth_m: f64,
    /// Draught \[m\].
    pub draught_m: f64,
    /// Water density [kg/m³]: required for WAMIT (its outputs are per unit density); for
    /// Capytaine it must match the dataset's, when given.
    #[serde(default)]
    pub rho: Option<f64>,
    /// Acceleration of gravity [m/s²] of a WAMIT run without its `.out` report.
    #[serde(default)]
    pub g: Option<f64>,
    /// WAMIT's length scale ULEN \[m\] of a run without its `.out` report.
    #[serde(default)]
    pub ulen_m: Option<f64>,
    /// Mass \[kg\]; with it, the rigid-body mass matrix is built from `cg_m` and
    /// `radii_of_gyration_m` instead of taken from the solver.
    #[serde(default)]
    pub mass_kg: Option<f64>,
    /// Centre of gravity in the body frame (x forward, y starboard, z down) about the data's
    /// origin \[m\]; default the origin.
    #[serde(default)]
    pub cg_m: Option<[f64; 3]>,
    /// Radii of gyration about the centre of gravity, roll, pitch, yaw \[m\].
    #[serde(default)]
    pub radii_of_gyration_m: Option<[f64; 3]>,
    /// Linear viscous damping added to the potential damping \[SI\]; default none.
    #[serde(default)]
    pub viscous_damping: Option<ViscousDamping>,
    /// The restoring matrix, when the solver's is missing or to replace it \[SI\].
    #[serde(default)]
    pub restoring: Option<[[f64; 6]; 6]>,
    /// Whether the hull is symmetric port–starboard, so that headings over 0–180° give the
    /// full circle by mirroring (default true, as for ships).
    #[serde(default = "default_true")]
    pub symmetric: bool,
    /// The DP thrusters.
    pub thrusters: ThrusterData,
}

fn default_true() -> bool {
    true
}

impl Particulars {
    /// Parses and checks a particulars file's text; `file` names it in messages.
    pub fn from_json(file: &str, text: &str) -> Result<Self, HydroError> {
        let p: Self = serde_json::from_str(text).map_err(|e| HydroError::read(file, e))?;
        let positive = [
            ("lpp_m", Some(p.lpp_m)),
            ("breadth_m", Some(p.breadth_m)),
            ("draught_m", Some(p.draught_m)),
            ("rho", p.rho),
            ("g", p.g),
            ("ulen_m", p.ulen_m),
            ("mass_kg", p.mass_kg),
            ("scale", p.scale),
        ];
        for (name, v) in positive {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(HydroError::field(
                        file,
                        name,
                        format!("{v}: must be a positive number"),
                    ));
                }
            }
        }
        if let Some(r) = p.radii_of_gyration_m {
            if r.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(HydroError::field(
                    file,
                    "radii_of_gyration_m",
                    "every radius must be a positive number",
                ));
            }
        }
        if p.radii_of_gyration_m.is_some() != p.mass_kg.is_some() {
            return Err(HydroError::field(
                file,
                "mass_kg",
                "mass_kg and radii_of_gyration_m go together (the mass matrix is built from both)",
            ));
        }
        let t = &p.thrusters;
        let n = t.positions_m.len();
        if n == 0 || t.azimuth_rad.len() != n || t.k.len() != n {
            return Err(HydroError::field(
                file,
                "thrusters",
                "positions_m, azimuth_rad and k must have one entry per thruster",
            ));
        }
        Ok(p)
    }

    /// Bv \[SI\].
    pub fn viscous_damping(&self) -> Matrix6<f64> {
        match &self.viscous_damping {
            None => Matrix6::zeros(),
            Some(ViscousDamping::Diagonal(d)) => Matrix6::from_diagonal(&(*d).into()),
            Some(ViscousDamping::Full(m)) => Matrix6::from_fn(|i, j| m[i][j]),
        }
    }

    /// The rigid-body mass matrix about the body origin from mass, centre of gravity and
    /// radii of gyration, when the file gives them: M_RB = [m I, −m S(r_g); m S(r_g), I_o]
    /// with I_o = I_g − m S(r_g)² (Fossen 2011, eqs. 3.44 and 3.37, the parallel-axis theorem).
    pub fn rigid_body_mass(&self) -> Option<Matrix6<f64>> {
        let (m, r) = (self.mass_kg?, self.radii_of_gyration_m?);
        let rg = Vector3::from(self.cg_m.unwrap_or([0.0; 3]));
        let s = rg.cross_matrix();
        let ig = Matrix3::from_diagonal(&Vector3::new(r[0] * r[0], r[1] * r[1], r[2] * r[2])) * m;
        let io = ig - s * s * m;
        let mut mrb = Matrix6::zeros();
        mrb.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * m));
        mrb.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-s * m));
        mrb.fixed_view_mut::<3, 3>(3, 0).copy_from(&(s * m));
        mrb.fixed_view_mut::<3, 3>(3, 3).copy_from(&io);
        Some(mrb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const THRUSTERS: &str = r#""thrusters": {"positions_m": [[1.0, 0.0]], "azimuth_rad": [0.0], "k": [0.5],
        "thrust_max_n": 1.0, "tau_max": [1.0, 1.0, 1.0], "tau_dot_max": [1.0, 1.0, 1.0]}"#;

    fn parse(extra: &str) -> Result<Particulars, HydroError> {
        let text = format!(
            r#"{{"name": "B", "lpp_m": 2.0, "breadth_m": 0.5, "draught_m": 0.1, {extra} {THRUSTERS}}}"#
        );
        Particulars::from_json("p.json", &text)
    }

    #[test]
    fn the_mass_matrix_follows_the_parallel_axis_theorem() {
        let p =
            parse(r#""mass_kg": 100.0, "cg_m": [0.2, 0.0, -0.05], "radii_of_gyration_m": [0.2, 0.5, 0.5],"#)
                .unwrap();
        let m = p.rigid_body_mass().unwrap();
        // Symmetric, positive definite, I_o = I_g + m (|r|² I − r rᵀ).
        assert!((m - m.transpose()).norm() < 1e-12);
        assert!(m.symmetric_eigenvalues().min() > 0.0);
        assert!((m[(3, 3)] - 100.0 * (0.04 + 0.05 * 0.05)).abs() < 1e-9);
        assert!((m[(4, 4)] - 100.0 * (0.25 + 0.2 * 0.2 + 0.05 * 0.05)).abs() < 1e-9);
        assert!((m[(3, 5)] - 1.0).abs() < 1e-9); // −m x_g z_g = −100·0.2·(−0.05)
                                                 // Heave force from pitch acceleration: −m x_g (Fossen eq. 3.44, m S(r_g) block).
        assert!((m[(2, 4)] + 100.0 * 0.2).abs() < 1e-9, "{}", m[(2, 4)]);
    }

    #[test]
    fn bad_fields_are_named() {
        let e = parse(r#""mass_kg": -1.0, "radii_of_gyration_m": [0.2, 0.5, 0.5],"#).unwrap_err();
        assert_eq!(e.to_string(), "p.json: mass_kg: -1: must be a positive number");
        let e = parse(r#""mass_kg": 10.0,"#).unwrap_err();
        assert!(e.to_string().contains("go together"), "{e}");
        let e = parse(r#""colour": "red","#).unwrap_err();
        assert!(e.to_string().contains("colour"), "{e}");
        let p = parse(r#""viscous_damping": [1, 2, 3, 4, 5, 6],"#).unwrap();
        assert_eq!(p.viscous_damping()[(3, 3)], 4.0);
    }
}
