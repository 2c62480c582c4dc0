//! The project's vessel file (the layout of vessels/csad.json, read by
//! [`crate::simulate::vessel::Vessel::from_json`]) from imported hydrodynamic data and the
//! user's particulars.
//!
//! - Headings: the vessel file needs the full circle, equally spaced from 0. Data over 0–180°
//!   (either side) of a hull symmetric port–starboard gives the other side by the mirror image
//!   y → −y: F_k(2π − β) = s_k F_k(β) with s = [`MIRROR_SIGN`].
//! - Motion RAOs: the solver's where it computed them, else the frequency-domain equation of
//!   motion X = [−ω²(M_RB + A(ω)) + iω(B(ω) + B_v) + C]⁻¹ F(ω, β) (Faltinsen 1990, ch. 3;
//!   as [`crate::simulate::vessel::Vessel::frequency_response`]), with the particulars' viscous damping.

use nalgebra::{Complex, Matrix6, Vector6};
use serde_json::{json, Value};

use super::particulars::Particulars;
use super::{reflected, DofTable, HydroError, Hydrodynamics, MIRROR_SIGN};
use crate::simulate::vessel::impedance;

/// The conventions every vessel file states: CSAD's file's own (vessels/README.md), the one
/// place they are written.
fn conventions() -> Value {
    let csad: Value =
        serde_json::from_str(crate::simulate::vessel::CSAD_JSON).expect("the embedded CSAD data is JSON");
    csad["conventions"].clone()
}

/// Where each heading of the full circle comes from: the data's heading index, and whether
/// it is that heading's mirror image.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadingPlan {
    /// The full circle \[rad\]: 0, 2π/n, …
    pub headings: Vec<f64>,
    /// Per heading of the circle: (index in the data's headings, mirrored).
    pub source: Vec<(usize, bool)>,
}

impl HeadingPlan {
    /// Whether any heading of the circle is a mirror image.
    pub fn mirrors(&self) -> bool {
        self.source.iter().any(|s| s.1)
    }
}

/// The full circle of headings from the data's, mirrored where the hull is symmetric.
pub fn heading_plan(file: &str, data: &[f64], symmetric: bool) -> Result<HeadingPlan, HydroError> {
    use std::f64::consts::TAU;
    const TOL: f64 = 1e-6;
    let mut circle: Vec<f64> = data.to_vec();
    if symmetric {
        for &b in data {
            let m = reflected(b);
            if !circle.iter().any(|&c| (c - m).abs() < TOL) {
                circle.push(m);
            }
        }
    }
    circle.sort_by(f64::total_cmp);
    let n = circle.len();
    let listed = || {
        data.iter()
            .map(|b| format!("{:.1}", b.to_degrees()))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let spaced = n >= 2
        && circle
            .iter()
            .enumerate()
            .all(|(k, &c)| (c - k as f64 * TAU / n as f64).abs() < 1e-4);
    if !spaced {
        let hint = if symmetric {
            "headings equally spaced over the full circle, or over 0–180 deg (the other side mirrored)"
        } else {
            "headings equally spaced over the full circle (the hull is not symmetric)"
        };
        return Err(HydroError::field(
            file,
            "wave headings",
            format!(
                "{} heading(s) in this project's convention ({} deg): a vessel file needs {hint}; solve those headings",
                data.len(),
                listed()
            ),
        ));
    }
    let source = circle
        .iter()
        .map(|&c| match data.iter().position(|&b| (b - c).abs() < TOL) {
            Some(i) => (i, false),
            None => (
                data.iter()
                    .position(|&b| (b - reflected(c)).abs() < TOL)
                    .expect("the circle is the data and its mirror"),
                true,
            ),
        })
        .collect();
    Ok(HeadingPlan {
        headings: circle,
        source,
    })
}

/// A table of the data's headings laid out on the plan's circle.
fn on_circle(t: &DofTable, plan: &HeadingPlan) -> DofTable {
    let mut out = DofTable::zeros(t.n_freq, plan.headings.len());
    for (h, &(src, mirrored)) in plan.source.iter().enumerate() {
        for (dof, &sign) in MIRROR_SIGN.iter().enumerate() {
            let s = if mirrored { sign } else { 1.0 };
            for f in 0..t.n_freq {
                out.set(dof, f, h, t.get(dof, f, src) * s);
            }
        }
    }
    out
}

/// X = [−ω²(M + A) + iω(B + B_v) + C]⁻¹ F for every frequency and heading.
pub fn motion_from_forces(
    h: &Hydrodynamics,
    forces: &DofTable,
    mrb: &Matrix6<f64>,
    c: &Matrix6<f64>,
    bv: &Matrix6<f64>,
) -> Option<DofTable> {
    let mut out = DofTable::zeros(forces.n_freq, forces.n_head);
    for (f, &w) in h.omega.iter().enumerate() {
        let lu = impedance(w, &(mrb + h.added_mass[f]), &(h.damping[f] + bv), c).lu();
        for head in 0..forces.n_head {
            let x = lu.solve(&Vector6::from_fn(|i, _| forces.get(i, f, head)))?;
            for dof in 0..6 {
                out.set(dof, f, head, x[dof]);
            }
        }
    }
    Some(out)
}

fn rows(m: &Matrix6<f64>) -> Vec<Vec<f64>> {
    (0..6).map(|i| (0..6).map(|j| m[(i, j)]).collect()).collect()
}

fn rao_json(t: &DofTable) -> Value {
    let part = |f: fn(Complex<f64>) -> f64| -> Vec<Vec<Vec<f64>>> {
        (0..6)
            .map(|dof| {
                (0..t.n_freq)
                    .map(|k| (0..t.n_head).map(|h| f(t.get(dof, k, h))).collect())
                    .collect()
            })
            .collect()
    };
    json!({ "amplitude": part(|c| c.norm()), "phase_rad": part(|c| c.arg()) })
}

/// The inputs a vessel file records as its provenance: file name and SHA-256.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceFile {
    /// Where it was read.
    pub path: std::path::PathBuf,
    /// The file's name (without its folder), as the vessel file records it.
    pub name: String,
    /// Hex SHA-256 of its bytes.
    pub sha256: String,
}

/// The vessel file's JSON for data `h` from the files `sources`, with the particulars `p`
/// (named `p_file` in messages).
pub fn build(
    h: &Hydrodynamics,
    p: &Particulars,
    p_file: &str,
    sources: &[SourceFile],
) -> Result<Value, HydroError> {
    let data_file = sources.first().map_or("the data", |s| s.name.as_str());
    if let Some(rho) = p.rho {
        if (rho - h.rho).abs() > 1e-9 * rho {
            return Err(HydroError::field(
                p_file,
                "rho",
                format!("{rho} kg/m³, but {data_file} is dimensioned with {} kg/m³", h.rho),
            ));
        }
    }
    let plan = heading_plan(data_file, &h.headings, p.symmetric)?;
    let mrb = match (p.rigid_body_mass(), h.mass) {
        (Some(m), _) => m,
        (None, Some(m)) => m,
        (None, None) => {
            return Err(HydroError::field(
                p_file,
                "mass_kg",
                format!("{data_file} has no mass matrix: give mass_kg, cg_m and radii_of_gyration_m"),
            ))
        }
    };
    if mrb.symmetric_eigenvalues().min() <= 0.0 {
        return Err(HydroError::field(
            p_file,
            "radii_of_gyration_m",
            format!(
                "the mass matrix of {data_file} is not positive definite (no rotational inertia?): give mass_kg, cg_m and radii_of_gyration_m"
            ),
        ));
    }
    let c = match (&p.restoring, h.restoring) {
        (Some(m), _) => Matrix6::from_fn(|i, j| m[i][j]),
        (None, Some(m)) => m,
        (None, None) => {
            return Err(HydroError::field(
                p_file,
                "restoring",
                format!("{data_file} has no hydrostatic stiffness: give the restoring matrix"),
            ))
        }
    };
    let bv = p.viscous_damping();
    let forces = on_circle(&h.excitation, &plan);
    let motion = match &h.motion_rao {
        Some(m) => on_circle(m, &plan),
        None => motion_from_forces(h, &forces, &mrb, &c, &bv).ok_or_else(|| {
            HydroError::field(
                data_file,
                "restoring",
                "the equation of motion is singular at some frequency: check the mass and restoring",
            )
        })?,
    };
    let mut main = json!({
        "lpp_m": p.lpp_m,
        "breadth_m": p.breadth_m,
        "draught_m": p.draught_m,
        "mass_kg": mrb[(0, 0)],
    });
    if let Some(cg) = p.cg_m {
        main["cg_m"] = json!(cg);
    }
    if let Some(r) = p.radii_of_gyration_m {
        main["radii_of_gyration_m"] = json!(r);
    }
    let headings_deg: Vec<f64> = plan.headings.iter().map(|b| b.to_degrees()).collect();
    let mut v = json!({
        "format_version": 1,
        "name": p.name,
        "description": p.description.clone().unwrap_or_default(),
        "source": {
            "package": h.solver,
            "files_sha256": sources.iter().map(|s| (s.name.clone(), Value::from(s.sha256.clone()))).collect::<serde_json::Map<_, _>>(),
            "particulars": p_file,
            "headings_mirrored": plan.mirrors(),
            "motion_rao": if h.motion_rao.is_some() { "from the solver" } else { "from the force RAOs through the frequency-domain equation of motion with the particulars' viscous damping" },
            "note": "imported by seastate vessel import; conventions turned into this project's (docs/vessels.md)",
        },
        "conventions": conventions(),
        "rho": h.rho,
        "g": h.g,
        "water_depth_m": h.water_depth,
        "forward_speed_m_s": 0.0,
        "main_particulars": main,
        "mrb": rows(&mrb),
        "c": rows(&c),
        "bv": rows(&bv),
        "frequencies_rad_s": h.omega,
        "headings_deg": headings_deg,
        "headings_rad": plan.headings,
        "added_mass": h.added_mass.iter().map(rows).collect::<Vec<_>>(),
        "damping": h.damping.iter().map(rows).collect::<Vec<_>>(),
        "force_rao": rao_json(&forces),
        "motion_rao": rao_json(&motion),
        "thrusters": p.thrusters,
    });
    if let Some(s) = p.scale {
        v["scale"] = json!(s);
    }
    if let Some(a) = h.added_mass_infinite {
        v["added_mass_infinite"] = json!(rows(&a));
    }
    if let Some(a) = h.added_mass_zero {
        v["added_mass_zero"] = json!(rows(&a));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn half_a_circle_is_mirrored_into_the_full_one() {
        // Solver headings 0, 45, …, 180 towards port are ours 0, 315, …, 180.
        let data: Vec<f64> = [0.0, 315.0, 270.0, 225.0, 180.0]
            .iter()
            .map(|d: &f64| d.to_radians())
            .collect();
        let plan = heading_plan("x.nc", &data, true).unwrap();
        assert_eq!(plan.headings.len(), 8);
        assert!(plan.mirrors());
        // 45 deg is the mirror of 315 (data index 1); 0 and 180 are the data's own.
        assert_eq!(plan.source[1], (1, true));
        assert_eq!(plan.source[0], (0, false));
        assert_eq!(plan.source[4], (4, false));
        // Not symmetric: half a circle is not enough.
        let e = heading_plan("x.nc", &data, false).unwrap_err();
        assert!(e.to_string().contains("not symmetric"), "{e}");
    }

    #[test]
    fn one_heading_or_uneven_headings_are_refused_with_what_is_needed() {
        let e = heading_plan("ellipsoid.nc", &[0.0], true).unwrap_err();
        let m = e.to_string();
        assert!(m.starts_with("ellipsoid.nc: wave headings: 1 heading(s)"), "{m}");
        assert!(m.contains("0–180 deg"), "{m}");
        let e = heading_plan("x.nc", &[0.0, 0.3, PI], true).unwrap_err();
        assert!(e.to_string().contains("equally spaced"), "{e}");
    }

    #[test]
    fn a_mirrored_heading_flips_the_odd_dofs() {
        let plan = HeadingPlan {
            headings: vec![0.0, PI / 2.0, PI, 1.5 * PI],
            source: vec![(0, false), (1, true), (2, false), (1, false)],
        };
        let mut t = DofTable::zeros(1, 3);
        for dof in 0..6 {
            t.set(dof, 0, 1, Complex::new(1.0 + dof as f64, 0.5));
        }
        let c = on_circle(&t, &plan);
        for (dof, &sign) in MIRROR_SIGN.iter().enumerate() {
            assert_eq!(c.get(dof, 0, 1), t.get(dof, 0, 1) * sign);
            assert_eq!(c.get(dof, 0, 3), t.get(dof, 0, 1));
        }
    }
}
