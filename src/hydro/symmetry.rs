//! Whether a vessel is symmetric about its centre plane, as the port–starboard mirror of the
//! training recipe (`train.py --mirror`) assumes.
//!
//! The mirror y → −y maps such a vessel onto itself, and its motion in a sea from β onto its
//! motion in the sea from −β. In the data that means (Faltinsen 1990, §3.3):
//! - the excitation of mirrored headings is the same up to the DOF's sign:
//!   F_k(ω, −β) = s_k F_k(ω, β), s = [`MIRROR_SIGN`];
//! - no matrix (M_RB, C, B_v, A(ω), B(ω)) couples an even DOF (surge, heave, pitch) with an odd
//!   one (sway, roll, yaw).
//!
//! The thrusters need not be mirrored: the DP controller's gains are diagonal in surge, sway and
//! yaw, so a mirrored error gives the mirrored force command, and the allocation delivers it by
//! whatever thrusters there are (CSAD's pairs differ in their thrust coefficients by up to 15 %);
//! only a saturated thruster would break the mirror, and that only at the low frequencies of
//! station keeping, below the wave band the estimator reads.

use nalgebra::Matrix6;
use serde::Serialize;

use crate::simulate::vessel::{GridPoint, Vessel};

use super::MIRROR_SIGN;

/// The largest departure from symmetry, relative to the quantity's own size, that still lets
/// the mirror hold: 1 %. A mirrored window then differs from what the vessel would do by about
/// that share, a tenth of the 5–10 % error of a single 40-s estimate. (A centre of gravity off
/// the centre line by y_g couples heave and roll by y_g / r_xx, r_xx the roll radius of
/// gyration: 1 % is 1.5 mm on CSAD.)
pub const SYMMETRY_TOLERANCE: f64 = 0.01;

/// How far a vessel is from port–starboard symmetry. Serialised with `holds`, the verdict of
/// [`Symmetry::holds`], so that a script can decide on the mirror without its own tolerance.
#[derive(Debug, Clone, PartialEq)]
pub struct Symmetry {
    /// max |F_k(ω, −β) − s_k F_k(ω, β)| / max_β |F_k(ω, β)| over DOF, frequency and heading.
    pub excitation: f64,
    /// max |M_ij| / √(|M_ii| |M_jj|) over the matrices and the pairs of an even and an odd DOF.
    pub coupling: f64,
}

impl Symmetry {
    /// Whether the vessel is symmetric within [`SYMMETRY_TOLERANCE`].
    pub fn holds(&self) -> bool {
        self.excitation <= SYMMETRY_TOLERANCE && self.coupling <= SYMMETRY_TOLERANCE
    }
}

impl Serialize for Symmetry {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut s = serializer.serialize_struct("Symmetry", 3)?;
        s.serialize_field("excitation", &self.excitation)?;
        s.serialize_field("coupling", &self.coupling)?;
        s.serialize_field("holds", &self.holds())?;
        s.end()
    }
}

/// The vessel's departure from port–starboard symmetry.
pub fn symmetry(v: &Vessel) -> Symmetry {
    Symmetry {
        excitation: excitation_asymmetry(v),
        coupling: coupling_asymmetry(v),
    }
}

/// The grid's headings are equally spaced from 0 over the circle, so heading i mirrors onto
/// heading n − i.
fn excitation_asymmetry(v: &Vessel) -> f64 {
    let n = v.headings.len();
    let mut worst: f64 = 0.0;
    for (dof, &sign) in MIRROR_SIGN.iter().enumerate() {
        for f in 0..v.omega.len() {
            let at = |h: usize| v.force_rao.interpolate(dof, GridPoint::at(f), GridPoint::at(h));
            let scale = (0..n).map(|h| at(h).norm()).fold(0.0, f64::max);
            if scale == 0.0 {
                continue;
            }
            for h in 0..n {
                worst = worst.max((at((n - h) % n) - at(h) * sign).norm() / scale);
            }
        }
    }
    worst
}

fn is_odd(dof: usize) -> bool {
    MIRROR_SIGN[dof] < 0.0
}

/// The largest coupling of an even with an odd DOF in one matrix, against its diagonal.
fn matrix_coupling(m: &Matrix6<f64>) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..6 {
        for j in 0..6 {
            let scale = (m[(i, i)] * m[(j, j)]).abs().sqrt();
            if is_odd(i) != is_odd(j) && scale > 0.0 {
                worst = worst.max(m[(i, j)].abs() / scale);
            }
        }
    }
    worst
}

fn coupling_asymmetry(v: &Vessel) -> f64 {
    [v.mrb, v.c, v.bv]
        .iter()
        .chain(&v.added_mass)
        .chain(&v.damping)
        .map(matrix_coupling)
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csad_is_symmetric_and_an_offset_centre_of_gravity_is_not() {
        let v = Vessel::csad();
        let s = symmetry(&v);
        assert!(s.holds(), "{s:?}");
        // A centre of gravity 2 cm to starboard couples heave with roll in M_RB:
        // M_RB[heave, roll] = −m y_g (Fossen 2011, eq. 3.44), against √(m · I_xx).
        let mut w = v.clone();
        let yg = 0.02;
        w.mrb[(2, 3)] = -w.mass * yg;
        w.mrb[(3, 2)] = -w.mass * yg;
        let s = symmetry(&w);
        let expected = w.mass * yg / (w.mrb[(2, 2)] * w.mrb[(3, 3)]).sqrt();
        assert!((s.coupling - expected).abs() < 1e-12 && !s.holds(), "{s:?}");
        // The JSON carries the verdict the recipe reads.
        let j = serde_json::to_value(&s).unwrap();
        assert_eq!(
            (j["holds"].as_bool(), j["coupling"].as_f64()),
            (Some(false), Some(s.coupling))
        );
    }

    #[test]
    fn a_sway_force_raised_at_one_beam_heading_is_measured() {
        // CSAD's sway force is largest in beam seas: 5 % more of it at 90° alone leaves the
        // mirrored heading (270°) 0.05 |F| apart, against a scale at most 1.05 |F|, so the
        // departure is 0.05/1.05 = 4.76 % give or take the data's own (below 1 %).
        let before = excitation_asymmetry(&Vessel::csad());
        let mut file: serde_json::Value = serde_json::from_str(crate::simulate::vessel::CSAD_JSON).unwrap();
        let beam = file["headings_deg"]
            .as_array()
            .unwrap()
            .iter()
            .position(|h| h.as_f64() == Some(90.0))
            .unwrap();
        for f in file["force_rao"]["amplitude"][1].as_array_mut().unwrap() {
            let a = f[beam].as_f64().unwrap();
            f[beam] = (1.05 * a).into();
        }
        let v = Vessel::from_json(&file.to_string()).unwrap();
        let after = excitation_asymmetry(&v);
        assert!(
            (after - 0.05 / 1.05).abs() <= before + 1e-9,
            "{before} -> {after}"
        );
        assert!(!symmetry(&v).holds());
    }
}
