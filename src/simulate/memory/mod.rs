//! Fluid memory: rational approximations of the radiation retardation functions, identified in
//! the frequency domain, and their state-space realisation for the time-domain integrator.
//!
//! The radiation force of the Cummins equation is μ(t) = ∫₀ᵗ K(t − τ) ν(τ) dτ, with the
//! frequency response (Fossen 2011, eqs. 5.41–5.48; potential damping B∞ = 0)
//!
//!   K(iω) = B(ω) + iω [A(ω) − A∞].
//!
//! Each DOF pair (i, j) gets a strictly proper, stable K_ij(s) = P(s)/Q(s) of order n with
//! P(0) = 0 (K(0) = 0) and relative degree 1 (Perez & Fossen 2008, "Time- vs.
//! frequency-domain identification of parametric radiation force models", and 2009, "A Matlab
//! toolbox for parametric identification of radiation-force models of ships and offshore
//! structures"). A∞ is unknown and is estimated with K, from the identity
//! A(ω) − iB(ω)/ω = A∞ + K(iω)/(iω): with D(ω) = B(ω) + iωA(ω) the data are
//! D(ω) ≈ K(iω) + iωA∞, linear in A∞ and in the numerator of K.
//!
//! Identification, per pair and per order n:
//! 1. Levy (1959) linearised least squares, then Sanathanan–Koerner (1963) iterations, on
//!    D(ω)·Q(iω) ≈ iω N(iω) with a free numerator N of degree n (its leading coefficient is
//!    A∞). This gives the denominator Q.
//! 2. Stabilisation: right-half-plane roots of Q are reflected, s ↦ −s̄, which leaves |Q(iω)|
//!    unchanged (Perez & Fossen 2009).
//! 3. Nonlinear refinement of the true weighted output error by Levenberg–Marquardt on the
//!    denominator alone, written as a product of factors s² + 2ζω_n s + ω_n² and s + c with
//!    parameters ln 2ζ, ln ω_n², ln c kept in bounds (decay rate, pole magnitude, damping
//!    ratio), so every iterate is stable; the numerator of K (P(0) = 0, relative degree 1)
//!    and A∞ are the linear least-squares solution for each denominator (variable
//!    projection, Golub & Pereyra 1973).
//!
//! Weights: each frequency's damping error is taken relative to |B(ω)| and its added-mass
//! error, Im ΔK/ω, relative to |A(ω)| (both floored at a fraction of their maximum), so the
//! dense low-frequency grid (DP) and the sparse wave band count point by point; the wave band
//! gets an extra factor. Diagonal pairs must be passive, Re K(iω) ≥ 0 (a radiation force
//! dissipates energy): a hinge penalty on negative Re K over the grid and well beyond it
//! keeps the extrapolation above the data honest. The data's K(iω) is only known up to the
//! top of the grid; without these constraints the CSAD heave and pitch fits buy the steep drop
//! of B at 9.36 rad/s with a lightly damped pole pair and negative damping above the grid,
//! and an A∞ that disagrees with the Kramers–Kronig relation.
//!
//! The order is the smallest in `min_order..=max_order` that meets the tolerance, else the
//! best one. The realisation is a cascade of the first- and second-order factors of Q, which
//! stays well conditioned for close or repeated poles, in frequency-scaled coordinates.
//!
//! Here: the public types, the order selection of one pair and the fit of every pair;
//! `identify` the steps 1–3 for one order, `rational` the model and its realisation, `lstsq`
//! the least-squares solvers, `time_domain` the state the integrator carries.

use nalgebra::{Complex, DMatrix, DVector, Matrix6, RowDVector};

/// One retardation model, K_ij(s) = c (sI − a)⁻¹ b: the radiation force in DOF `row` from the
/// velocity in DOF `col`.
#[derive(Debug, Clone, PartialEq)]
pub struct Retardation {
    /// DOF i of the force μᵢ, 0–5 (surge, sway, heave, roll, pitch, yaw).
    pub row: usize,
    /// DOF j of the velocity νⱼ that drives it, 0–5.
    pub col: usize,
    /// A_r, n × n [rad/s]: the state matrix, whose eigenvalues are the poles of K_ij(s).
    pub a: DMatrix<f64>,
    /// B_r, n entries: how νⱼ drives the states.
    pub b: DVector<f64>,
    /// C_r, n entries: how the states make μᵢ; c (sI − a)⁻¹ b has the units of B_ij(ω).
    pub c: RowDVector<f64>,
}

impl Retardation {
    /// Number of states.
    pub fn order(&self) -> usize {
        self.b.len()
    }

    /// K(iω) = c (iωI − a)⁻¹ b. NaN if iω is a pole.
    pub fn response(&self, omega: f64) -> Complex<f64> {
        let n = self.order();
        if n == 0 {
            return C64::new(0.0, 0.0);
        }
        let m = DMatrix::<C64>::from_fn(n, n, |r, c| {
            let v = C64::new(-self.a[(r, c)], 0.0);
            if r == c {
                v + C64::new(0.0, omega)
            } else {
                v
            }
        });
        let rhs = DVector::<C64>::from_fn(n, |r, _| C64::new(self.b[r], 0.0));
        match m.lu().solve(&rhs) {
            Some(z) => (0..n).map(|r| z[r] * self.c[r]).sum(),
            None => C64::new(f64::NAN, f64::NAN),
        }
    }

    /// Eigenvalues of `a` [rad/s].
    pub fn poles(&self) -> Vec<Complex<f64>> {
        if self.order() == 0 {
            return Vec::new();
        }
        self.a.complex_eigenvalues().iter().copied().collect()
    }

    /// Every pole strictly in the left half plane.
    pub fn is_stable(&self) -> bool {
        self.poles().iter().all(|p| p.re < 0.0)
    }
}

/// Quality of one fitted pair.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// DOF i of the force, 0–5.
    pub row: usize,
    /// DOF j of the velocity, 0–5.
    pub col: usize,
    /// Number of states n of the model chosen.
    pub order: usize,
    /// Estimated infinite-frequency added mass A∞_ij.
    pub a_inf: f64,
    /// ‖K_fit − K_data‖₂ / ‖K_data‖₂ over the whole grid, K_data = B + iω(A − A∞) with the
    /// fitted A∞.
    pub rel_error: f64,
    /// max |K_fit − K_data| / |K_data| over the grid points in the wave band.
    pub max_rel_error_wave_band: f64,
    /// The order-selection measure (see [`FitOptions::tolerance`]).
    pub selection_error: f64,
    /// Largest pole magnitude [rad/s]: bounds the step of an explicit integrator (RK4 is
    /// stable for |λ| Δt ≲ 2.8 on the real axis).
    pub max_pole_rad_s: f64,
    /// Smallest decay rate −Re λ [rad/s]: transients die as exp(−rate · t).
    pub min_decay_rad_s: f64,
    /// Diagonal pairs: min Re K(iω) / max|B| over the grid and the passivity check grid
    /// (a quarter of the lowest to 30 times the highest frequency). Negative: the model
    /// generates energy there.
    pub passivity: Option<f64>,
}

/// All radiation models of a vessel.
#[derive(Debug, Clone, PartialEq)]
pub struct RadiationFit {
    /// Estimated A∞. Skipped pairs hold the added mass at the highest frequency.
    pub a_inf: Matrix6<f64>,
    /// One model per fitted (row, col); symmetric data give identical (i, j) and (j, i).
    pub models: Vec<Retardation>,
    /// One report per model, same order.
    pub reports: Vec<FitReport>,
    /// Pairs (row, col) left without a model because their damping and added-mass
    /// variation are negligible against the diagonal terms (see
    /// [`FitOptions::skip_threshold`]).
    pub skipped: Vec<(usize, usize)>,
}

impl RadiationFit {
    /// The time-domain state of all models.
    pub fn memory(&self) -> FluidMemory {
        FluidMemory::new(self.models.clone())
    }
}

/// Why a fit cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// The grid has fewer frequencies than `max_order + 1`.
    #[error("frequency grid has {len} points, at least {min} are needed")]
    GridTooShort {
        /// Frequencies in the grid.
        len: usize,
        /// Frequencies needed.
        min: usize,
    },
    /// The added mass or damping does not have one matrix per frequency.
    #[error("{what} has {len} entries, the frequency grid has {expected}")]
    LengthMismatch {
        /// `added_mass` or `damping`.
        what: &'static str,
        /// Matrices given.
        len: usize,
        /// Frequencies in the grid.
        expected: usize,
    },
    /// A frequency is not finite, not positive or not above the one before it.
    #[error("frequencies must be finite, positive and strictly increasing (index {index}: {value})")]
    BadFrequency {
        /// Its index in the grid.
        index: usize,
        /// The frequency [rad/s].
        value: f64,
    },
    /// An entry of A(ω) or B(ω) is NaN or infinite.
    #[error("non-finite {what} at frequency index {index}, entry ({row}, {col})")]
    NonFinite {
        /// `added_mass` or `damping`.
        what: &'static str,
        /// Index of the frequency in the grid.
        index: usize,
        /// Row of the entry, 0–5.
        row: usize,
        /// Column of the entry, 0–5.
        col: usize,
    },
    /// A [`FitOptions`] value is out of its range.
    #[error("invalid option {field}: {reason}")]
    InvalidOptions {
        /// The option (or options) at fault.
        field: &'static str,
        /// The range they must meet.
        reason: &'static str,
    },
    /// No order in `min_order..=max_order` gave a fit with a finite error for the pair.
    #[error("least squares singular for pair ({row}, {col}) at every order")]
    SingularLeastSquares {
        /// DOF i of the force, 0–5.
        row: usize,
        /// DOF j of the velocity, 0–5.
        col: usize,
    },
}

/// Settings of [`fit_radiation`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Lowest order tried (≥ 2: order 1 cannot have P(0) = 0).
    pub min_order: usize,
    /// Highest order tried.
    pub max_order: usize,
    /// The smallest order whose selection error is at or below this is taken. The selection
    /// error is the largest pointwise relative error over the grid,
    /// max_k max(|ΔRe K| / B̂_k, |ΔIm K| / (ω_k Â_k)), with B̂_k = max(|B_k|, floor · max|B|)
    /// and Â_k = max(|A_k|, floor · max|A|): the error of the damping and of the added mass
    /// A∞ + Im K/ω relative to the data.
    pub tolerance: f64,
    /// Wave band [rad/s], inclusive: weighted by `band_weight`, and where
    /// `max_rel_error_wave_band` is measured.
    pub wave_band: (f64, f64),
    /// Extra least-squares weight of the wave band.
    pub band_weight: f64,
    /// Relative floor of the magnitudes that normalise the errors (see `tolerance`).
    pub relative_floor: f64,
    /// Pairs whose max|B_ij| and max|A_ij − A_ij(ω_max)| are both at most this times
    /// sqrt(X_ii X_jj) (same measure on the diagonal) get no model.
    pub skip_threshold: f64,
    /// Sanathanan–Koerner iterations per order.
    pub sk_iterations: usize,
    /// Levenberg–Marquardt iterations per order (0: none).
    pub lm_iterations: usize,
    /// Upper bound on the pole magnitudes [rad/s], enforced in the refinement. The default,
    /// about ten times the highest CSAD frequency, keeps RK4 at Δt = 0.01 s well inside its
    /// stability region (|λ| Δt ≤ 2.78 on the real axis).
    pub max_pole_rad_s: f64,
    /// Lower bound on the decay rate −Re λ of every pole [rad/s].
    pub min_decay_rad_s: f64,
    /// Lower bound on the damping ratio of complex poles. Radiation from a surface-piercing
    /// hull has no sharp resonance; lightly damped poles only appear when the fit bends
    /// between sparse grid points.
    pub min_damping_ratio: f64,
    /// Weight of the inequality constraints (0: none): passivity of diagonal pairs,
    /// Re K(iω) ≥ 0, from a quarter of the lowest to 30 times the highest grid frequency, and
    /// |Re K| ≤ |B(ω_max)| above the grid for every pair. A violation of floor · max|B| at a
    /// check point costs this times as much as a 100 % error at a floor-level data point.
    pub constraint_weight: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            min_order: 2,
            max_order: 8,
            tolerance: 0.02,
            wave_band: (3.0, 9.5),
            band_weight: 3.0,
            relative_floor: 0.01,
            skip_threshold: 1e-3,
            sk_iterations: 30,
            lm_iterations: 150,
            max_pole_rad_s: 100.0,
            min_decay_rad_s: 0.02,
            min_damping_ratio: 0.1,
            constraint_weight: 1.0,
        }
    }
}

mod identify;
mod lstsq;
mod rational;
#[cfg(test)]
mod tests;
mod time_domain;

use identify::{check_grid, fit_order, selection_error, PairData};
use rational::{Rational, C64};
pub use time_domain::FluidMemory;

/// Fits one pair: the best order by the selection rule, with its report.
fn fit_pair(
    omega: &[f64],
    a: &[f64],
    b: &[f64],
    row: usize,
    col: usize,
    o: &FitOptions,
) -> Result<(Retardation, FitReport), FitError> {
    let w0 = (omega[0] * omega[omega.len() - 1]).sqrt();
    let data = PairData::new(omega, a, b, w0, row == col, o);
    let mut best: Option<(f64, Rational)> = None;
    for n in o.min_order..=o.max_order {
        let Some(r) = fit_order(&data, n, w0, o) else {
            continue;
        };
        let e = selection_error(&data, &r);
        if !e.is_finite() {
            continue;
        }
        let better = best.as_ref().is_none_or(|(eb, _)| e < *eb);
        if better {
            best = Some((e, r));
        }
        if e <= o.tolerance {
            break;
        }
    }
    let Some((sel, r)) = best else {
        return Err(FitError::SingularLeastSquares { row, col });
    };
    let model = r.realise(row, col);
    let (mut num, mut den, mut worst) = (0.0, 0.0, 0.0f64);
    for (i, &w) in omega.iter().enumerate() {
        let kd = C64::new(b[i], w * (a[i] - r.a_inf));
        let e = (r.k(w) - kd).norm();
        num += e * e;
        den += kd.norm_sqr();
        if data.in_band[i] && kd.norm() > 0.0 {
            worst = worst.max(e / kd.norm());
        }
    }
    let poles = model.poles();
    let passivity = (row == col).then(|| {
        let max_b = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = omega
            .iter()
            .copied()
            .chain(check_grid(omega))
            .map(|w| r.k(w).re)
            .fold(f64::INFINITY, f64::min);
        if max_b > 0.0 {
            worst / max_b
        } else {
            worst
        }
    });
    let report = FitReport {
        row,
        col,
        order: r.order(),
        a_inf: r.a_inf,
        rel_error: if den > 0.0 { (num / den).sqrt() } else { 0.0 },
        max_rel_error_wave_band: worst,
        selection_error: sel,
        max_pole_rad_s: poles.iter().map(|p| p.norm()).fold(0.0, f64::max),
        min_decay_rad_s: poles.iter().map(|p| -p.re).fold(f64::INFINITY, f64::min),
        passivity,
    };
    Ok((model, report))
}

fn check_inputs(
    omega: &[f64],
    added_mass: &[Matrix6<f64>],
    damping: &[Matrix6<f64>],
    o: &FitOptions,
) -> Result<(), FitError> {
    // Order 1 cannot have P(0) = 0 with P ≠ 0.
    if o.min_order < 2 || o.max_order < o.min_order || o.max_order > 16 {
        return Err(FitError::InvalidOptions {
            field: "min_order/max_order",
            reason: "need 2 <= min_order <= max_order <= 16",
        });
    }
    if o.wave_band.0.partial_cmp(&o.wave_band.1) != Some(std::cmp::Ordering::Less) {
        return Err(FitError::InvalidOptions {
            field: "wave_band",
            reason: "need lower < upper",
        });
    }
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !(o.tolerance.is_finite() && o.tolerance >= 0.0) {
        return Err(FitError::InvalidOptions {
            field: "tolerance",
            reason: "must be >= 0",
        });
    }
    if !(positive(o.band_weight) && o.relative_floor >= 0.0 && o.skip_threshold >= 0.0) {
        return Err(FitError::InvalidOptions {
            field: "band_weight/relative_floor/skip_threshold",
            reason: "band_weight must be > 0, the others >= 0",
        });
    }
    if !(o.min_damping_ratio >= 0.0 && o.min_damping_ratio <= 1.0 && o.constraint_weight >= 0.0) {
        return Err(FitError::InvalidOptions {
            field: "min_damping_ratio/constraint_weight",
            reason: "need 0 <= min_damping_ratio <= 1 and constraint_weight >= 0",
        });
    }
    if !(positive(o.max_pole_rad_s) && positive(o.min_decay_rad_s)) || o.min_decay_rad_s >= o.max_pole_rad_s {
        return Err(FitError::InvalidOptions {
            field: "max_pole_rad_s/min_decay_rad_s",
            reason: "need 0 < min_decay_rad_s < max_pole_rad_s",
        });
    }
    // 2K real equations against 2n + 1 unknowns in the linearised step.
    let min = o.max_order + 1;
    if omega.len() < min {
        return Err(FitError::GridTooShort {
            len: omega.len(),
            min,
        });
    }
    for (what, len) in [("added_mass", added_mass.len()), ("damping", damping.len())] {
        if len != omega.len() {
            return Err(FitError::LengthMismatch {
                what,
                len,
                expected: omega.len(),
            });
        }
    }
    for (index, &value) in omega.iter().enumerate() {
        if !positive(value) || (index > 0 && value <= omega[index - 1]) {
            return Err(FitError::BadFrequency { index, value });
        }
    }
    for (what, mats) in [("added_mass", added_mass), ("damping", damping)] {
        for (index, m) in mats.iter().enumerate() {
            if let Some(p) = m.iter().position(|v| !v.is_finite()) {
                return Err(FitError::NonFinite {
                    what,
                    index,
                    row: p % 6,
                    col: p / 6,
                });
            }
        }
    }
    Ok(())
}

/// Identifies A∞ and the retardation models of every significant DOF pair from the added mass
/// A(ω) and potential damping B(ω) on the grid `omega` [rad/s].
pub fn fit_radiation(
    omega: &[f64],
    added_mass: &[Matrix6<f64>],
    damping: &[Matrix6<f64>],
    options: &FitOptions,
) -> Result<RadiationFit, FitError> {
    check_inputs(omega, added_mass, damping, options)?;
    let last = omega.len() - 1;
    let series =
        |m: &[Matrix6<f64>], i: usize, j: usize| -> Vec<f64> { m.iter().map(|x| x[(i, j)]).collect() };
    // Size measures for the skip rule.
    let size_b = |i: usize, j: usize| damping.iter().fold(0.0f64, |m, x| m.max(x[(i, j)].abs()));
    let size_a = |i: usize, j: usize| {
        added_mass
            .iter()
            .fold(0.0f64, |m, x| m.max((x[(i, j)] - added_mass[last][(i, j)]).abs()))
    };
    let symmetric = |i: usize, j: usize| {
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1e-300);
        added_mass
            .iter()
            .zip(damping.iter())
            .all(|(a, b)| close(a[(i, j)], a[(j, i)]) && close(b[(i, j)], b[(j, i)]))
    };
    let mut a_inf = Matrix6::<f64>::zeros();
    let mut models = Vec::new();
    let mut reports = Vec::new();
    let mut skipped = Vec::new();
    for i in 0..6 {
        for j in 0..6 {
            if j < i && symmetric(i, j) {
                continue; // mirrored below
            }
            let tb = options.skip_threshold * (size_b(i, i) * size_b(j, j)).sqrt();
            let ta = options.skip_threshold * (size_a(i, i) * size_a(j, j)).sqrt();
            let negligible = size_b(i, j) <= tb && size_a(i, j) <= ta;
            let mirror = i != j && symmetric(i, j);
            if negligible {
                a_inf[(i, j)] = added_mass[last][(i, j)];
                skipped.push((i, j));
                if mirror {
                    a_inf[(j, i)] = added_mass[last][(j, i)];
                    skipped.push((j, i));
                }
                continue;
            }
            let (model, report) = fit_pair(
                omega,
                &series(added_mass, i, j),
                &series(damping, i, j),
                i,
                j,
                options,
            )?;
            a_inf[(i, j)] = report.a_inf;
            if mirror {
                a_inf[(j, i)] = report.a_inf;
                let mut m2 = model.clone();
                m2.row = j;
                m2.col = i;
                let mut r2 = report.clone();
                r2.row = j;
                r2.col = i;
                models.push(model);
                reports.push(report);
                models.push(m2);
                reports.push(r2);
            } else {
                models.push(model);
                reports.push(report);
            }
        }
    }
    skipped.sort_unstable();
    Ok(RadiationFit {
        a_inf,
        models,
        reports,
        skipped,
    })
}
