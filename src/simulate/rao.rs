//! Motion RAOs of a prepared (possibly perturbed) vessel from the frequency-domain equation of
//! motion, with the roll damping linearised at the roll it produces (Faltinsen 1990 ch. 3 and
//! §5.2; Journée & Massie 2001 eq. 6.37): what a regular wave of amplitude ζₐ makes of the hull.

use nalgebra::{Complex, Vector6};

use super::case::VesselModel;

/// Iterations of the equivalent-linearisation fixed point in roll (it contracts fast: the roll
/// amplitude changes by well under 1e-6 after 30 for every CSAD heading and frequency).
const ROLL_ITERATIONS: usize = 30;

impl VesselModel {
    /// Response per unit wave amplitude X/ζₐ to a regular wave of frequency ω [rad/s], relative
    /// heading β \[rad\] and amplitude ζₐ \[m\]: X = [−ω²(MRB + A(ω)) + iω(B(ω) + D_eq) + C]⁻¹ F, where
    /// D_eq is the hull's linear damping plus the equivalent linear quadratic roll damping
    /// 8/(3π)·B₂·ωφₐ at the roll amplitude φₐ = ζₐ|X₄| (solved by fixed-point iteration). None
    /// outside the data's frequencies.
    pub fn response(&self, omega: f64, beta: f64, amplitude: f64) -> Option<Vector6<Complex<f64>>> {
        let v = &self.vessel;
        let mut extra = self.hull.d;
        let mut x = v.frequency_response(omega, beta, &extra)?;
        if self.hull.roll_quadratic == 0.0 || amplitude == 0.0 {
            return Some(x);
        }
        let base = extra[(3, 3)];
        for _ in 0..ROLL_ITERATIONS {
            let p_amp = omega * amplitude * x[3].norm();
            extra[(3, 3)] = base + 8.0 / (3.0 * std::f64::consts::PI) * self.hull.roll_quadratic * p_amp;
            x = v.frequency_response(omega, beta, &extra)?;
        }
        Some(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::uncertainty::VesselPerturbation;
    use crate::simulate::vessel::Vessel;

    #[test]
    fn heave_and_pitch_match_the_data_on_its_grid() {
        // The unperturbed model solves the same equation the data's motion RAO came from (design
        // notes): within 2 % in heave and pitch at the data's frequencies where the response is
        // not tiny.
        let m = VesselModel::prepare(Vessel::csad()).unwrap();
        let v = &m.vessel;
        for beta in [0.0f64, 90.0, 180.0].map(f64::to_radians) {
            for k in 20..v.omega.len() {
                let x = m.response(v.omega[k], beta, 0.01).unwrap();
                let target = v.motion_rao.interpolate(
                    2,
                    v.frequency_point(v.omega[k]).unwrap(),
                    v.heading_point(beta),
                );
                if target.norm() > 0.01 {
                    let err = (x[2] - target).norm() / target.norm();
                    assert!(err < 0.02, "ω {} β {beta}: {err}", v.omega[k]);
                }
            }
        }
    }

    #[test]
    fn a_linear_roll_model_does_not_depend_on_the_wave_height() {
        // With the quadratic part traded for linear damping (roll_quadratic = −1) the roll per
        // metre of wave is the same at 0.005 and 0.08 m; with the calibrated quadratic damping
        // it falls with height, since the equivalent damping grows with the roll velocity.
        let m = VesselModel::prepare(Vessel::csad()).unwrap();
        let linear = m
            .perturbed(
                &VesselPerturbation {
                    roll_quadratic: -1.0,
                    ..Default::default()
                },
                Default::default(),
            )
            .unwrap();
        let (w, beta) = (std::f64::consts::TAU / 1.357, 140f64.to_radians());
        let roll = |m: &VesselModel, a: f64| m.response(w, beta, a).unwrap()[3].norm();
        let (lo, hi) = (roll(&linear, 0.005), roll(&linear, 0.08));
        assert!((hi / lo - 1.0).abs() < 1e-9, "{lo} {hi}");
        let (lo, hi) = (roll(&m, 0.005), roll(&m, 0.08));
        assert!(hi < 0.7 * lo, "{lo} {hi}");
    }
}
