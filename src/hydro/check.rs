//! `vessel check`: a vessel file tested against the physics it must satisfy before a model is
//! trained on it.
//!
//! - The force RAOs through the frequency-domain equation of motion
//!   X = [−ω²(M_RB + A(ω)) + iω(B(ω) + B_v + B_roll) + C]⁻¹ F (Faltinsen 1990, ch. 3) against
//!   the file's motion RAOs, per DOF, at every grid frequency and heading. B_roll is the roll
//!   damping the simulator calibrates against the roll RAO, linearised at the file's roll
//!   amplitude: b_lin + b_q·ω|H44| ([`crate::simulate::vessel::Vessel::calibrate_roll_damping`]).
//! - Uncoupled natural periods T = 2π √((M + A(ωn))_ii / C_ii).
//! - The fluid-memory identification per DOF pair: K(iω) of the fitted rational model against
//!   B(ω) + iω(A(ω) − A∞) (Perez & Fossen 2009, frequency-domain identification).
//! - The frequency grid's coverage of the wave band of the sea states asked for.
//! - Port–starboard symmetry ([`super::symmetry`]), which the training's mirror assumes.

use std::f64::consts::TAU;

use serde::Serialize;

use crate::simulate::case::VesselModel;
use crate::simulate::vessel::GridPoint;
use crate::simulate::waves::THESIS_SEA_STATES;

use super::symmetry::{symmetry, Symmetry};
use super::DOF;

/// The largest difference of heave or pitch RAOs through the equation of motion from the
/// file's that passes: 1 %, the accuracy an imported vessel is held to (docs/vessels.md).
pub const RAO_TOLERANCE: f64 = 0.01;

/// The most negative min Re K / max B of a diagonal fluid-memory model that still counts as
/// passive: −1 % of the pair's peak potential damping, found where the data's own B is near
/// zero (the grid's ends), is round-off of the fit, not a hull that makes energy.
pub const PASSIVITY_FLOOR: f64 = -0.01;

/// The widest relative step Δω/ω of the grid in the wave band that is not called coarse:
/// 10 %. Between grid points the force RAOs are interpolated; CSAD's 25 % steps between
/// 7.45 and 9.36 rad/s are where heave and pitch forces turn by 110–180° (design notes).
pub const COARSE_STEP: f64 = 0.10;

/// How the equation of motion reproduces one DOF's motion RAO.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RaoAgreement {
    /// The DOF's name.
    pub dof: &'static str,
    /// max |X_eom − H_file| / max_β |H_file| at the same frequency, over the grid.
    pub max_error: f64,
    /// Where the largest error is: frequency [rad/s] and heading \[deg\].
    pub at_rad_s: f64,
    /// Heading of the largest error \[deg\].
    pub at_deg: f64,
}

/// The wave band of the sea states and the grid's points in it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Coverage {
    /// The peak periods asked for \[s\].
    pub tp_s: (f64, f64),
    /// The band [rad/s]: 0.7 of the lowest peak frequency to 2 of the highest, where an ITTC or
    /// JONSWAP spectrum of those peaks holds nearly all its energy.
    pub band_rad_s: (f64, f64),
    /// Grid frequencies inside the band.
    pub points: usize,
    /// The widest Δω/ω between neighbours that span a part of the band.
    pub widest_step: f64,
    /// Where that step is [rad/s].
    pub widest_between_rad_s: (f64, f64),
    /// The share of the energy of an ITTC (Bretschneider) spectrum outside the data's
    /// frequencies: above the highest for the shortest peak period, below the lowest for the
    /// longest, whichever is larger. The simulator leaves such wave components out (they
    /// excite nothing). For S ∝ ω⁻⁵ exp(−1.25 (ωp/ω)⁴) the share above ω is
    /// 1 − exp(−1.25 (ωp/ω)⁴) (ITTC 1978; DNV-RP-C205 §3.5.5).
    pub energy_outside: f64,
}

impl Coverage {
    /// Whether the band is as coarsely covered as CSAD's.
    pub fn is_coarse(&self) -> bool {
        self.widest_step > COARSE_STEP
    }
}

/// The share of an ITTC spectrum's energy above ω, for peak frequency ωp.
fn ittc_share_above(omega: f64, omega_p: f64) -> f64 {
    1.0 - (-1.25 * (omega_p / omega).powi(4)).exp()
}

/// One fitted DOF pair of the fluid memory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MemoryFit {
    /// (row, col) as DOF names.
    pub pair: (&'static str, &'static str),
    /// The rational model's order.
    pub order: usize,
    /// ‖K_fit − K_data‖ / ‖K_data‖ over the grid.
    pub error: f64,
    /// The largest pointwise relative error in the wave band.
    pub max_error_wave_band: f64,
    /// Diagonal pairs: min Re K / max B (negative: the model generates energy).
    pub passivity: Option<f64>,
}

/// Everything `vessel check` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VesselCheck {
    /// The vessel's name.
    pub vessel: String,
    /// Per DOF, the equation of motion against the file's motion RAOs.
    pub raos: Vec<RaoAgreement>,
    /// Uncoupled natural periods of heave, roll and pitch \[s\].
    pub natural_periods_s: Vec<(&'static str, f64)>,
    /// The roll damping the simulator adds, calibrated against the roll RAO: b_lin
    /// [N·m·s/rad] and b_q [N·m·s²/rad²] of b_lin + b_q·ω|H44|.
    pub roll_damping_added: (f64, f64),
    /// The fluid memory's fitted pairs.
    pub memory: Vec<MemoryFit>,
    /// The grid's coverage of the sea states' wave band.
    pub coverage: Coverage,
    /// How far the vessel is from port–starboard symmetry.
    pub symmetry: Symmetry,
}

impl VesselCheck {
    /// The failures: heave or pitch RAOs off by more than [`RAO_TOLERANCE`], a diagonal
    /// fluid-memory model that is not passive (below [`PASSIVITY_FLOOR`]).
    pub fn failures(&self) -> Vec<String> {
        let mut out = Vec::new();
        for r in self.raos.iter().filter(|r| r.dof == "heave" || r.dof == "pitch") {
            if r.max_error > RAO_TOLERANCE {
                out.push(format!(
                    "{} RAO through the equation of motion is {:.1} % off the file's (at {:.3} rad/s, {:.0} deg), more than {:.0} %",
                    r.dof,
                    100.0 * r.max_error,
                    r.at_rad_s,
                    r.at_deg,
                    100.0 * RAO_TOLERANCE
                ));
            }
        }
        for m in &self.memory {
            if m.passivity.is_some_and(|p| p < PASSIVITY_FLOOR) {
                out.push(format!(
                    "fluid memory {}–{} is not passive (min Re K / max B = {:.3})",
                    m.pair.0,
                    m.pair.1,
                    m.passivity.unwrap_or_default()
                ));
            }
        }
        out
    }
}

/// Table 3's peak periods (model scale of CSAD, Lpp 2.578 m) Froude-scaled to a vessel of
/// length `lpp`: periods scale with √(length) (Froude similarity).
pub fn table_3_periods_for(lpp: f64) -> (f64, f64) {
    let s = crate::simulate::waves::froude_scale(lpp).sqrt();
    let lo = THESIS_SEA_STATES
        .iter()
        .map(|r| r.tp.0)
        .fold(f64::INFINITY, f64::min);
    let hi = THESIS_SEA_STATES.iter().map(|r| r.tp.1).fold(0.0, f64::max);
    (lo * s, hi * s)
}

/// The grid's coverage of the wave band of peak periods `tp` \[s\].
pub fn coverage(omega: &[f64], tp: (f64, f64)) -> Coverage {
    let band = (0.7 * TAU / tp.1, 2.0 * TAU / tp.0);
    let points = omega.iter().filter(|&&w| w >= band.0 && w <= band.1).count();
    let mut widest = (0.0, (band.0, band.1));
    for w in omega.windows(2) {
        // A step that spans part of the band, measured against its lower end.
        if w[1] >= band.0 && w[0] <= band.1 {
            let step = (w[1] - w[0]) / w[0];
            if step > widest.0 {
                widest = (step, (w[0], w[1]));
            }
        }
    }
    let (lo, hi) = (omega[0], omega[omega.len() - 1]);
    let above = ittc_share_above(hi, TAU / tp.0);
    let below = 1.0 - ittc_share_above(lo, TAU / tp.1);
    Coverage {
        tp_s: tp,
        band_rad_s: band,
        points,
        widest_step: widest.0,
        widest_between_rad_s: widest.1,
        energy_outside: above.max(below),
    }
}

/// Checks a prepared vessel model against its own data, for sea states of peak periods `tp`.
pub fn check(model: &VesselModel, tp: (f64, f64)) -> VesselCheck {
    let v = &model.vessel;
    let mut raos: Vec<RaoAgreement> = DOF
        .iter()
        .map(|&dof| RaoAgreement {
            dof,
            max_error: 0.0,
            at_rad_s: v.omega[0],
            at_deg: 0.0,
        })
        .collect();
    for (f, &w) in v.omega.iter().enumerate() {
        let file: Vec<Vec<_>> = (0..v.headings.len())
            .map(|h| {
                (0..6)
                    .map(|d| v.motion_rao.interpolate(d, GridPoint::at(f), GridPoint::at(h)))
                    .collect()
            })
            .collect();
        for (h, &beta) in v.headings.iter().enumerate() {
            let mut b_extra = v.bv;
            b_extra[(3, 3)] += model.roll.linear + model.roll.linear_slope * w * file[h][3].norm();
            let Some(x) = v.frequency_response(w, beta, &b_extra) else {
                continue;
            };
            for (d, r) in raos.iter_mut().enumerate() {
                let scale = file.iter().map(|row| row[d].norm()).fold(0.0, f64::max);
                if scale == 0.0 {
                    continue;
                }
                let e = (x[d] - file[h][d]).norm() / scale;
                if e > r.max_error {
                    *r = RaoAgreement {
                        dof: r.dof,
                        max_error: e,
                        at_rad_s: w,
                        at_deg: beta.to_degrees(),
                    };
                }
            }
        }
    }
    let memory = model
        .fit
        .iter()
        .map(|r| MemoryFit {
            pair: (DOF[r.row], DOF[r.col]),
            order: r.order,
            error: r.rel_error,
            max_error_wave_band: r.max_rel_error_wave_band,
            passivity: r.passivity,
        })
        .collect();
    VesselCheck {
        vessel: v.name.clone(),
        raos,
        natural_periods_s: [(2, "heave"), (3, "roll"), (4, "pitch")]
            .iter()
            .map(|&(d, name)| (name, v.natural_period(d).0))
            .collect(),
        roll_damping_added: (model.roll.linear, model.roll.linear_slope),
        memory,
        coverage: coverage(&v.omega, tp),
        symmetry: symmetry(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::vessel::Vessel;

    #[test]
    fn csad_passes_and_its_wave_band_is_called_coarse() {
        // The design notes: CSAD's force RAOs reproduce its motion RAOs exactly in heave and
        // pitch; its grid has 25 % steps in the wave band of Table 3.
        let model = VesselModel::prepare(Vessel::csad()).unwrap();
        let c = check(&model, table_3_periods_for(model.vessel.lpp));
        assert!(c.failures().is_empty(), "{:?}", c.failures());
        let heave = &c.raos[2];
        assert!(heave.max_error < RAO_TOLERANCE, "{heave:?}");
        assert!(c.coverage.is_coarse(), "{:?}", c.coverage);
        assert_eq!(c.coverage.tp_s, (0.84, 1.44));
    }

    #[test]
    fn a_fine_grid_is_not_coarse_and_a_short_one_leaves_energy_out() {
        let fine: Vec<f64> = (0..400).map(|k| 0.5 + 0.05 * k as f64).collect();
        let c = coverage(&fine, (0.84, 1.44));
        assert!(!c.is_coarse(), "{c:?}");
        assert!(c.points > 200);
        // Up to 20.45 rad/s: the ITTC share above 2.73 ωp is 1 − exp(−1.25/2.73⁴) ≈ 2 %.
        assert!((c.energy_outside - (1.0 - (-1.25f64 / (20.45 * 0.84 / TAU).powi(4)).exp())).abs() < 1e-12);
        assert!(c.energy_outside < 0.03, "{c:?}");
        // Stopping at the peak frequency of the shortest sea leaves 71 % (1 − e^−1.25) out.
        let short: Vec<f64> = (0..50)
            .map(|k| 1.0 + (TAU / 0.84 - 1.0) * k as f64 / 49.0)
            .collect();
        let c = coverage(&short, (0.84, 1.44));
        assert!(
            (c.energy_outside - (1.0 - (-1.25f64).exp())).abs() < 1e-9,
            "{c:?}"
        );
    }

    #[test]
    fn froude_scaling_of_the_periods_goes_with_the_root_of_length() {
        let (lo, hi) = table_3_periods_for(4.0 * crate::simulate::waves::CSAD_LPP_M);
        assert!((lo - 1.68).abs() < 1e-12 && (hi - 2.88).abs() < 1e-12);
    }
}
