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

use nalgebra::{Complex, DMatrix, DVector, Matrix6, RowDVector};

type C64 = Complex<f64>;

/// One retardation model, K_ij(s) = c (sI − a)⁻¹ b: the radiation force in DOF `row` from the
/// velocity in DOF `col`.
#[derive(Debug, Clone, PartialEq)]
pub struct Retardation {
    pub row: usize,
    pub col: usize,
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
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
    pub row: usize,
    pub col: usize,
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
    #[error("frequency grid has {len} points, at least {min} are needed")]
    GridTooShort { len: usize, min: usize },
    #[error("{what} has {len} entries, the frequency grid has {expected}")]
    LengthMismatch {
        what: &'static str,
        len: usize,
        expected: usize,
    },
    #[error("frequencies must be finite, positive and strictly increasing (index {index}: {value})")]
    BadFrequency { index: usize, value: f64 },
    #[error("non-finite {what} at frequency index {index}, entry ({row}, {col})")]
    NonFinite {
        what: &'static str,
        index: usize,
        row: usize,
        col: usize,
    },
    #[error("invalid option {field}: {reason}")]
    InvalidOptions {
        field: &'static str,
        reason: &'static str,
    },
    #[error("least squares singular for pair ({row}, {col}) at every order")]
    SingularLeastSquares { row: usize, col: usize },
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

// ---------------------------------------------------------------------------------------------
// Rational model in frequency-scaled form.

/// A real factor of the (monic) denominator in s̃ = s/ω₀.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Factor {
    /// s̃² + a s̃ + b, a, b > 0.
    Quad(f64, f64),
    /// s̃ + c, c > 0.
    Lin(f64),
}

impl Factor {
    fn degree(self) -> usize {
        match self {
            Factor::Quad(..) => 2,
            Factor::Lin(_) => 1,
        }
    }

    fn eval(self, s: C64) -> C64 {
        match self {
            Factor::Quad(a, b) => s * s + s * a + b,
            Factor::Lin(c) => s + c,
        }
    }

    /// Ascending coefficients.
    fn coeffs(self) -> Vec<f64> {
        match self {
            Factor::Quad(a, b) => vec![b, a, 1.0],
            Factor::Lin(c) => vec![c, 1.0],
        }
    }
}

fn poly_mul(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; p.len() + q.len() - 1];
    for (i, &pi) in p.iter().enumerate() {
        for (j, &qj) in q.iter().enumerate() {
            r[i + j] += pi * qj;
        }
    }
    r
}

fn factors_eval(f: &[Factor], s: C64) -> C64 {
    f.iter().fold(C64::new(1.0, 0.0), |acc, x| acc * x.eval(s))
}

/// Groups the roots of a real polynomial (scaled) into stable real factors: right-half-plane
/// roots are reflected (s ↦ −s̄, |Q(iω)| unchanged) and the decay rates are kept ≥ `min_decay`.
fn roots_to_factors(roots: &[C64], min_decay: f64) -> Vec<Factor> {
    let min_decay = min_decay.max(1e-300);
    let mut pairs = Vec::new();
    let mut reals = Vec::new();
    for r in roots {
        let tol = 1e-9 * r.norm().max(1e-300);
        let re = -r.re.abs().max(min_decay);
        if r.im.abs() <= tol {
            reals.push(re);
        } else if r.im > 0.0 {
            pairs.push(C64::new(re, r.im));
        }
    }
    // A real polynomial has conjugate pairs; a defective split falls back to real parts.
    let n = roots.len();
    if 2 * pairs.len() + reals.len() != n {
        reals = roots.iter().map(|r| -r.re.abs().max(min_decay)).collect();
        pairs.clear();
    }
    reals.sort_by(|x, y| x.total_cmp(y));
    let mut f: Vec<Factor> = pairs
        .iter()
        .map(|p| Factor::Quad(-2.0 * p.re, p.norm_sqr()))
        .collect();
    for ch in reals.chunks(2) {
        if ch.len() == 2 {
            f.push(Factor::Quad(-(ch[0] + ch[1]), ch[0] * ch[1]));
        } else {
            f.push(Factor::Lin(-ch[0]));
        }
    }
    f
}

/// Roots of the monic polynomial with ascending coefficients `q` (last = 1), from the
/// companion matrix.
fn poly_roots(q: &[f64]) -> Vec<C64> {
    let n = q.len() - 1;
    if n == 0 {
        return Vec::new();
    }
    let mut m = DMatrix::<f64>::zeros(n, n);
    for c in 0..n {
        m[(0, c)] = -q[n - 1 - c] / q[n];
    }
    for r in 1..n {
        m[(r, r - 1)] = 1.0;
    }
    m.complex_eigenvalues().iter().copied().collect()
}

// ---------------------------------------------------------------------------------------------
// Least squares.

/// min ‖M x − y‖₂ by Householder QR on unit-norm columns. `m` is column-major rows × cols and
/// is overwritten. None if the scaled matrix is numerically rank deficient.
fn lstsq_qr(m: &mut [f64], rows: usize, cols: usize, y: &[f64]) -> Option<Vec<f64>> {
    debug_assert_eq!(m.len(), rows * cols);
    if rows < cols {
        return None;
    }
    let mut scale = vec![0.0; cols];
    for (c, s) in scale.iter_mut().enumerate() {
        let col = &mut m[c * rows..(c + 1) * rows];
        let nrm = col.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(nrm > 0.0 && nrm.is_finite()) {
            return None;
        }
        col.iter_mut().for_each(|v| *v /= nrm);
        *s = 1.0 / nrm;
    }
    let mut y = y.to_vec();
    let mut diag = vec![0.0; cols];
    for c in 0..cols {
        let (done, rest) = m.split_at_mut((c + 1) * rows);
        let v = &mut done[c * rows + c..(c + 1) * rows];
        let nrm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if nrm < 1e-12 {
            return None;
        }
        let alpha = if v[0] > 0.0 { -nrm } else { nrm };
        v[0] -= alpha;
        let vv = v.iter().map(|x| x * x).sum::<f64>();
        diag[c] = alpha;
        if vv == 0.0 {
            continue;
        }
        // Reflect the remaining columns and y: x ← x − 2 v (vᵀx)/(vᵀv).
        for cc in 0..cols - c - 1 {
            let col = &mut rest[cc * rows + c..(cc + 1) * rows];
            let d = 2.0 * v.iter().zip(col.iter()).map(|(a, b)| a * b).sum::<f64>() / vv;
            col.iter_mut().zip(v.iter()).for_each(|(x, vi)| *x -= d * vi);
        }
        let yc = &mut y[c..];
        let d = 2.0 * v.iter().zip(yc.iter()).map(|(a, b)| a * b).sum::<f64>() / vv;
        yc.iter_mut().zip(v.iter()).for_each(|(x, vi)| *x -= d * vi);
    }
    let mut x = vec![0.0; cols];
    for c in (0..cols).rev() {
        let mut acc = y[c];
        for (cc, xc) in x.iter().enumerate().skip(c + 1) {
            acc -= m[cc * rows + c] * xc;
        }
        x[c] = acc / diag[c];
    }
    x.iter_mut().zip(scale.iter()).for_each(|(xi, s)| *xi *= s);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Minimum-norm least squares by SVD on unit-norm columns, for the possibly rank-deficient
/// linearised problems.
fn lstsq_svd(m: &[f64], rows: usize, cols: usize, y: &[f64]) -> Option<Vec<f64>> {
    let mut mat = DMatrix::<f64>::from_column_slice(rows, cols, m);
    let mut scale = vec![0.0; cols];
    for (c, s) in scale.iter_mut().enumerate() {
        let nrm = mat.column(c).norm();
        if !(nrm > 0.0 && nrm.is_finite()) {
            *s = 0.0;
            continue;
        }
        mat.column_mut(c).scale_mut(1.0 / nrm);
        *s = 1.0 / nrm;
    }
    let svd = mat.svd(true, true);
    let smax = svd.singular_values.max();
    if !(smax > 0.0 && smax.is_finite()) {
        return None;
    }
    let rhs = DVector::from_column_slice(y);
    let x = svd.solve(&rhs, 1e-13 * smax).ok()?;
    let x: Vec<f64> = x.iter().zip(scale.iter()).map(|(a, s)| a * s).collect();
    x.iter().all(|v| v.is_finite()).then_some(x)
}

// ---------------------------------------------------------------------------------------------
// One pair.

/// A check point of the inequality constraints.
#[derive(Debug, Clone, Copy)]
struct Check {
    s: C64,
    lo: f64,
    hi: f64,
}

/// Data, weights and constraints of one pair.
struct PairData {
    /// s̃_k = iω_k/ω₀.
    s: Vec<C64>,
    omega: Vec<f64>,
    /// D_k = B_k + iω_k A_k.
    d: Vec<C64>,
    /// Least-squares weights of the real part (damping) and imaginary part (ω × added mass)
    /// of the residual in D.
    w_re: Vec<f64>,
    w_im: Vec<f64>,
    /// The same normalisation without the band weight: the selection error.
    n_re: Vec<f64>,
    n_im: Vec<f64>,
    in_band: Vec<bool>,
    /// Inequality constraints lo ≤ Re K(s) ≤ hi on check points, imposed by a hinge penalty
    /// of weight `w_check` per unit of Re K.
    checks: Vec<Check>,
    w_check: f64,
}

/// Passivity is checked from a quarter of the lowest to this many times the highest grid
/// frequency, on this many log-spaced points: beyond the data the fit is an extrapolation and
/// must still dissipate.
const CHECK_SPAN: f64 = 30.0;
const CHECK_POINTS: usize = 240;

fn check_grid(omega: &[f64]) -> Vec<f64> {
    let lo = omega[0] / 4.0;
    let hi = omega[omega.len() - 1] * CHECK_SPAN;
    (0..CHECK_POINTS)
        .map(|i| lo * (hi / lo).powf(i as f64 / (CHECK_POINTS - 1) as f64))
        .collect()
}

impl PairData {
    fn new(omega: &[f64], a: &[f64], b: &[f64], w0: f64, passive: bool, o: &FitOptions) -> Self {
        // Floors: a fraction of the largest |B| and |A|; when one of them is identically zero,
        // the other expressed in the same units (B ~ ωA); 1 when both are.
        let max_of = |f: &dyn Fn(usize) -> f64| (0..omega.len()).fold(0.0f64, |m, i| m.max(f(i)));
        let max_b = max_of(&|i| b[i].abs());
        let max_a = max_of(&|i| a[i].abs());
        let floor = |own: f64, other: f64| {
            let v = o.relative_floor.max(1e-12) * if own > 0.0 { own } else { other };
            if v > 0.0 {
                v
            } else {
                1.0
            }
        };
        let fb = floor(max_b, max_of(&|i| omega[i] * a[i].abs()));
        let fa = floor(max_a, max_of(&|i| b[i].abs() / omega[i]));
        let k = omega.len();
        let mut p = PairData {
            s: Vec::with_capacity(k),
            omega: omega.to_vec(),
            d: Vec::with_capacity(k),
            w_re: Vec::with_capacity(k),
            w_im: Vec::with_capacity(k),
            n_re: Vec::with_capacity(k),
            n_im: Vec::with_capacity(k),
            in_band: Vec::with_capacity(k),
            checks: Vec::new(),
            // A violation of one floor costs as much as a 100 % error at a floor-level data
            // point, times the option.
            w_check: o.constraint_weight / fb,
        };
        if o.constraint_weight > 0.0 {
            // Diagonal: Re K ≥ 0 everywhere. Beyond the grid, where nothing is known, the
            // damping may not exceed its magnitude at the highest frequency (B decays towards
            // B∞ = 0): this is what keeps A∞ = A(ω) − (2/π) PV∫ B(x)/(x² − ω²) dx
            // (Kramers–Kronig) from drifting with an invented damping tail.
            let top = omega[k - 1];
            let b_top = b[k - 1].abs();
            for w in check_grid(omega) {
                let beyond = w > top;
                let (lo, hi) = match (passive, beyond) {
                    (true, false) => (0.0, f64::INFINITY),
                    (true, true) => (0.0, b_top),
                    (false, true) => (-b_top, b_top),
                    (false, false) => continue,
                };
                p.checks.push(Check {
                    s: C64::new(0.0, w / w0),
                    lo,
                    hi,
                });
            }
        }
        for i in 0..k {
            let w = omega[i];
            let band = w >= o.wave_band.0 && w <= o.wave_band.1;
            let bw = if band { o.band_weight } else { 1.0 };
            let nr = 1.0 / b[i].abs().max(fb);
            let ni = 1.0 / (w * a[i].abs().max(fa));
            p.s.push(C64::new(0.0, w / w0));
            p.d.push(C64::new(b[i], w * a[i]));
            p.n_re.push(nr);
            p.n_im.push(ni);
            p.w_re.push(bw * nr);
            p.w_im.push(bw * ni);
            p.in_band.push(band);
        }
        p
    }

    fn len(&self) -> usize {
        self.s.len()
    }
}

/// The linear part for a given denominator: numerator coefficients p̃₁..p̃ₙ₋₁ (ascending in s̃,
/// p̃₀ = 0) and A∞.
#[derive(Debug, Clone)]
struct Projected {
    num: Vec<f64>,
    a_inf: f64,
    /// Weighted data residual (2K entries), then the passivity hinge on the check grid.
    residual: Vec<f64>,
    cost: f64,
}

/// Variable projection: the best numerator and A∞ for the denominator `f`, for the weighted
/// residual of D_fit = P(s̃)/Q(s̃) + iωA∞ against D plus the hinge penalties of the checks,
/// w·(Re K − bound) where a bound is violated. The hinge is handled by an active set: solve,
/// add the rows Re K = bound where a bound is violated, solve again, until the set repeats.
fn project(data: &PairData, f: &[Factor]) -> Option<Projected> {
    let n: usize = f.iter().map(|x| x.degree()).sum();
    let nb = n - 1; // numerator coefficients
    let k = data.len();
    let rows = 2 * k;
    let cols = n; // p̃₁..p̃ₙ₋₁ and A∞
    let powers = |s: C64, out: &mut [C64]| {
        let inv_q = factors_eval(f, s).inv();
        let mut sp = s;
        for o in out.iter_mut() {
            *o = sp * inv_q;
            sp *= s;
        }
    };
    let mut basis = vec![C64::new(0.0, 0.0); k * nb];
    for i in 0..k {
        powers(data.s[i], &mut basis[i * nb..(i + 1) * nb]);
    }
    let nc = data.checks.len();
    let mut check = vec![C64::new(0.0, 0.0); nc * nb];
    for (i, ch) in data.checks.iter().enumerate() {
        powers(ch.s, &mut check[i * nb..(i + 1) * nb]);
    }
    let re_k = |x: &[f64], i: usize| -> f64 { (0..nb).map(|c| check[i * nb + c].re * x[c]).sum::<f64>() };
    // Target of a violated check, None if satisfied.
    let target = |x: &[f64], i: usize| -> Option<f64> {
        let v = re_k(x, i);
        let ch = &data.checks[i];
        if v < ch.lo {
            Some(ch.lo)
        } else if v > ch.hi {
            Some(ch.hi)
        } else {
            None
        }
    };
    // Data rows, column-major.
    let mut m0 = vec![0.0; rows * cols];
    let mut y0 = vec![0.0; rows];
    for i in 0..k {
        for c in 0..nb {
            let phi = basis[i * nb + c];
            m0[c * rows + 2 * i] = data.w_re[i] * phi.re;
            m0[c * rows + 2 * i + 1] = data.w_im[i] * phi.im;
        }
        m0[nb * rows + 2 * i + 1] = data.w_im[i] * data.omega[i];
        y0[2 * i] = data.w_re[i] * data.d[i].re;
        y0[2 * i + 1] = data.w_im[i] * data.d[i].im;
    }
    // Least squares with the rows Re K = bound of the active checks.
    let solve = |active: &[(usize, f64)]| -> Option<Vec<f64>> {
        let rt = rows + active.len();
        let mut m = vec![0.0; rt * cols];
        let mut y = vec![0.0; rt];
        for c in 0..cols {
            m[c * rt..c * rt + rows].copy_from_slice(&m0[c * rows..(c + 1) * rows]);
        }
        y[..rows].copy_from_slice(&y0);
        for (t, &(e, goal)) in active.iter().enumerate() {
            for c in 0..nb {
                m[c * rt + rows + t] = data.w_check * check[e * nb + c].re;
            }
            y[rows + t] = data.w_check * goal;
        }
        lstsq_qr(&mut m.clone(), rt, cols, &y).or_else(|| lstsq_svd(&m, rt, cols, &y))
    };
    // The penalised objective: convex and piecewise quadratic in x.
    let objective = |x: &[f64]| -> f64 {
        let mut f = 0.0;
        for (r, yr) in y0.iter().enumerate() {
            let v: f64 = (0..cols).map(|c| m0[c * rows + r] * x[c]).sum::<f64>() - yr;
            f += v * v;
        }
        for i in 0..nc {
            if let Some(g) = target(x, i) {
                let v = data.w_check * (re_k(x, i) - g);
                f += v * v;
            }
        }
        f
    };
    let violated =
        |x: &[f64]| -> Vec<(usize, f64)> { (0..nc).filter_map(|i| target(x, i).map(|g| (i, g))).collect() };
    // Semi-smooth Newton: solve with the violated checks active, then a backtracking line
    // search on the objective, until the active set is stable.
    let mut x = solve(&[])?;
    let mut f = objective(&x);
    for _ in 0..12 {
        let active = violated(&x);
        if active.is_empty() {
            break;
        }
        let Some(xn) = solve(&active) else {
            break;
        };
        let mut t = 1.0;
        let mut moved = false;
        while t > 1e-3 {
            let xt: Vec<f64> = x.iter().zip(&xn).map(|(a, b)| a + t * (b - a)).collect();
            let ft = objective(&xt);
            if ft < f {
                x = xt;
                f = ft;
                moved = true;
                break;
            }
            t *= 0.5;
        }
        if !moved || (t == 1.0 && violated(&x) == active) {
            break;
        }
    }
    let a_inf = x[nb];
    let num = x[..nb].to_vec();
    let mut residual = vec![0.0; rows + nc];
    for i in 0..k {
        let kf: C64 = (0..nb).map(|c| basis[i * nb + c] * num[c]).sum();
        let e = kf + C64::new(0.0, data.omega[i] * a_inf) - data.d[i];
        residual[2 * i] = data.w_re[i] * e.re;
        residual[2 * i + 1] = data.w_im[i] * e.im;
    }
    for i in 0..nc {
        residual[rows + i] = data.w_check * target(&num, i).map_or(0.0, |g| re_k(&num, i) - g);
    }
    let cost = residual.iter().map(|v| v * v).sum::<f64>();
    cost.is_finite().then_some(Projected {
        num,
        a_inf,
        residual,
        cost,
    })
}

/// Bounds on the poles, in scaled units.
#[derive(Debug, Clone, Copy)]
struct PoleBounds {
    /// Smallest decay rate −Re λ.
    dmin: f64,
    /// Largest |λ|.
    pmax: f64,
    /// Smallest damping ratio of a complex pair.
    zmin: f64,
}

/// Denominator from Levy's linearisation and Sanathanan–Koerner iterations: minimise
/// Σ |w (iω N(s̃) − D Q(s̃)) / Q_prev(s̃)|² over a free N of degree n and a monic Q of degree n
/// (Levy 1959: Q_prev = 1; Sanathanan & Koerner 1963: Q_prev = previous Q). Returns the
/// stabilised, bounded denominator whose projected cost is the lowest among the iterates.
fn sk_denominator(data: &PairData, n: usize, o: &FitOptions, pb: PoleBounds) -> Option<Vec<Factor>> {
    let k = data.len();
    let rows = 2 * k;
    let cols = 2 * n + 1;
    let mut q_prev = vec![C64::new(1.0, 0.0); k];
    let mut best: Option<(f64, Vec<Factor>)> = None;
    let mut q_old: Option<Vec<f64>> = None;
    for _ in 0..o.sk_iterations.max(1) {
        let mut m = vec![0.0; rows * cols];
        let mut y = vec![0.0; rows];
        for i in 0..k {
            let s = data.s[i];
            let inv = q_prev[i].inv();
            let d = data.d[i];
            let mut sp = C64::new(1.0, 0.0); // s̃^c
            for c in 0..=n {
                // N coefficient c: s̃^(c+1)
                let v = sp * s * inv;
                m[c * rows + 2 * i] = data.w_re[i] * v.re;
                m[c * rows + 2 * i + 1] = data.w_im[i] * v.im;
                if c < n {
                    // Q coefficient c: −D s̃^c
                    let v = -d * sp * inv;
                    m[(n + 1 + c) * rows + 2 * i] = data.w_re[i] * v.re;
                    m[(n + 1 + c) * rows + 2 * i + 1] = data.w_im[i] * v.im;
                } else {
                    // monic term on the right: D s̃^n
                    let v = d * sp * inv;
                    y[2 * i] = data.w_re[i] * v.re;
                    y[2 * i + 1] = data.w_im[i] * v.im;
                }
                sp *= s;
            }
        }
        let Some(x) = lstsq_svd(&m, rows, cols, &y) else {
            break;
        };
        let mut q: Vec<f64> = x[n + 1..].to_vec();
        q.push(1.0);
        let roots = poly_roots(&q);
        if roots.iter().any(|r| !r.re.is_finite() || !r.im.is_finite()) {
            break;
        }
        let raw = roots_to_factors(&roots, 0.0);
        let f = admissible(&raw, pb);
        if let Some(p) = project(data, &f) {
            if best.as_ref().is_none_or(|(c, _)| p.cost < *c) {
                best = Some((p.cost, f.clone()));
            }
        }
        // |Q(iω)| is the same for the raw and the reflected roots.
        for (q, &s) in q_prev.iter_mut().zip(&data.s) {
            *q = factors_eval(&raw, s);
        }
        if let Some(old) = &q_old {
            let change = old
                .iter()
                .zip(q.iter())
                .map(|(a, b)| (a - b).abs() / (1.0 + b.abs()))
                .fold(0.0, f64::max);
            if change < 1e-12 {
                break;
            }
        }
        q_old = Some(q);
    }
    best.map(|(_, f)| f)
}

/// Parameters θ of the factors: (ln 2ζ, ln ω_n²) for s̃² + 2ζω_n s̃ + ω_n², ln c for s̃ + c.
/// ζ > 1 is a real pair, so the refinement moves freely between real and complex poles.
fn factors_to_theta(f: &[Factor]) -> Vec<f64> {
    let mut t = Vec::new();
    for x in f {
        match *x {
            Factor::Quad(a, b) => {
                t.push(a.ln() - 0.5 * b.ln());
                t.push(b.ln());
            }
            Factor::Lin(c) => t.push(c.ln()),
        }
    }
    t
}

fn theta_to_factors(template: &[Factor], t: &[f64]) -> Vec<Factor> {
    let mut i = 0;
    template
        .iter()
        .map(|x| match x {
            Factor::Quad(..) => {
                i += 2;
                let b = t[i - 1].exp();
                Factor::Quad(t[i - 2].exp() * b.sqrt(), b)
            }
            Factor::Lin(_) => {
                i += 1;
                Factor::Lin(t[i - 1].exp())
            }
        })
        .collect()
}

/// Projects θ onto the admissible set: ω_n and c in [dmin, pmax]; for a pair, ζ ≥ zmin and
/// ζω_n ≥ dmin, and when real (roots ω_n ρ^{±1}, ρ = ζ + √(ζ² − 1)) ρ ≤ min(pmax/ω_n,
/// ω_n/dmin), i.e. 2ζ ≤ ρ_max + 1/ρ_max.
fn clamp_theta(template: &[Factor], t: &mut [f64], pb: PoleBounds) {
    let mut i = 0;
    for x in template {
        match x {
            Factor::Quad(..) => {
                let v = t[i + 1].clamp(2.0 * pb.dmin.ln(), 2.0 * pb.pmax.ln());
                let wn = (0.5 * v).exp();
                let rho = (pb.pmax / wn).min(wn / pb.dmin).max(1.0);
                let zhi = 0.5 * (rho + 1.0 / rho);
                let zlo = pb.zmin.max(pb.dmin / wn).min(zhi);
                t[i] = t[i].clamp((2.0 * zlo).ln(), (2.0 * zhi).ln());
                t[i + 1] = v;
                i += 2;
            }
            Factor::Lin(_) => {
                t[i] = t[i].clamp(pb.dmin.ln(), pb.pmax.ln());
                i += 1;
            }
        }
    }
}

fn admissible(f: &[Factor], pb: PoleBounds) -> Vec<Factor> {
    let mut t = factors_to_theta(f);
    clamp_theta(f, &mut t, pb);
    theta_to_factors(f, &t)
}

/// Levenberg–Marquardt on θ with the projected residual; forward-difference Jacobian.
fn refine(data: &PairData, start: &[Factor], o: &FitOptions, pb: PoleBounds) -> Vec<Factor> {
    let mut theta = factors_to_theta(start);
    clamp_theta(start, &mut theta, pb);
    let Some(mut cur) = project(data, &theta_to_factors(start, &theta)) else {
        return start.to_vec();
    };
    let p = theta.len();
    let r = cur.residual.len();
    let mut lambda = 1e-3;
    let mut small_steps = 0;
    for _ in 0..o.lm_iterations {
        let mut jac = DMatrix::<f64>::zeros(r, p);
        for c in 0..p {
            let h = 1e-6;
            let mut t2 = theta.clone();
            t2[c] += h;
            let Some(pp) = project(data, &theta_to_factors(start, &t2)) else {
                return theta_to_factors(start, &theta);
            };
            for i in 0..r {
                jac[(i, c)] = (pp.residual[i] - cur.residual[i]) / h;
            }
        }
        let jtj = jac.transpose() * &jac;
        let g = jac.transpose() * DVector::from_column_slice(&cur.residual);
        let mut accepted = false;
        for _ in 0..12 {
            let mut lhs = jtj.clone();
            for d in 0..p {
                lhs[(d, d)] += lambda * (jtj[(d, d)] + 1e-12);
            }
            let Some(ch) = lhs.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = ch.solve(&(-&g));
            let mut t2 = theta.clone();
            for d in 0..p {
                t2[d] += step[d];
            }
            clamp_theta(start, &mut t2, pb);
            match project(data, &theta_to_factors(start, &t2)) {
                Some(pp) if pp.cost < cur.cost => {
                    let gain = (cur.cost - pp.cost) / cur.cost.max(f64::MIN_POSITIVE);
                    small_steps = if gain < 1e-6 { small_steps + 1 } else { 0 };
                    theta = t2;
                    cur = pp;
                    lambda = (lambda / 3.0).max(1e-12);
                    accepted = true;
                    break;
                }
                _ => lambda *= 4.0,
            }
        }
        if !accepted || small_steps >= 3 || cur.cost == 0.0 {
            break;
        }
    }
    theta_to_factors(start, &theta)
}

/// A fitted rational model in scaled form.
#[derive(Debug, Clone)]
struct Rational {
    w0: f64,
    factors: Vec<Factor>,
    /// p̃₁..p̃ₙ₋₁.
    num: Vec<f64>,
    a_inf: f64,
}

impl Rational {
    fn order(&self) -> usize {
        self.factors.iter().map(|f| f.degree()).sum()
    }

    fn k(&self, omega: f64) -> C64 {
        let s = C64::new(0.0, omega / self.w0);
        let mut num = C64::new(0.0, 0.0);
        let mut sp = s;
        for &p in &self.num {
            num += sp * p;
            sp *= s;
        }
        num / factors_eval(&self.factors, s)
    }

    /// Cascade realisation: block k is the factor F_k, driven by the first state of block
    /// k − 1 (block 0 by the velocity), so its states are ν/(F₀⋯F_k) and s̃ν/(F₀⋯F_k). Their
    /// numerators over Q, s̃^e F_{k+1}⋯F_last, are monic of distinct degrees 0..n−1, so c
    /// follows from P by back substitution. Scaled by ω₀: a = ω₀ ã, b = ω₀ b̃, c = c̃.
    fn realise(&self, row: usize, col: usize) -> Retardation {
        let n = self.order();
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut b = DVector::<f64>::zeros(n);
        let mut offsets = Vec::with_capacity(self.factors.len());
        let mut o = 0;
        for (k, f) in self.factors.iter().enumerate() {
            offsets.push(o);
            let input_row = match *f {
                Factor::Quad(qa, qb) => {
                    a[(o, o + 1)] = 1.0;
                    a[(o + 1, o)] = -qb;
                    a[(o + 1, o + 1)] = -qa;
                    o + 1
                }
                Factor::Lin(qc) => {
                    a[(o, o)] = -qc;
                    o
                }
            };
            if k == 0 {
                b[input_row] = 1.0;
            } else {
                a[(input_row, offsets[k - 1])] = 1.0;
            }
            o += f.degree();
        }
        // Basis polynomial of each state and its degree.
        let mut basis: Vec<Vec<f64>> = vec![Vec::new(); n];
        let mut tail = vec![1.0]; // F_{k+1}⋯F_last
        for (k, f) in self.factors.iter().enumerate().rev() {
            for e in 0..f.degree() {
                let mut p = vec![0.0; e];
                p.extend_from_slice(&tail);
                basis[offsets[k] + e] = p;
            }
            tail = poly_mul(&tail, &f.coeffs());
        }
        let mut rem = vec![0.0; n];
        rem[1..n].copy_from_slice(&self.num);
        let mut c = RowDVector::<f64>::zeros(n);
        for deg in (0..n).rev() {
            let Some(idx) = basis.iter().position(|p| p.len() == deg + 1) else {
                continue;
            };
            let coef = rem[deg];
            c[idx] = coef;
            for (d, v) in basis[idx].iter().enumerate() {
                rem[d] -= coef * v;
            }
        }
        Retardation {
            row,
            col,
            a: a * self.w0,
            b: b * self.w0,
            c,
        }
    }
}

/// Pointwise selection error (see [`FitOptions::tolerance`]).
fn selection_error(data: &PairData, r: &Rational) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..data.len() {
        let e = r.k(data.omega[i]) + C64::new(0.0, data.omega[i] * r.a_inf) - data.d[i];
        worst = worst
            .max((e.re * data.n_re[i]).abs())
            .max((e.im * data.n_im[i]).abs());
    }
    worst
}

fn fit_order(data: &PairData, n: usize, w0: f64, o: &FitOptions) -> Option<Rational> {
    let pb = PoleBounds {
        dmin: o.min_decay_rad_s / w0,
        pmax: o.max_pole_rad_s / w0,
        zmin: o.min_damping_ratio,
    };
    let start = sk_denominator(data, n, o, pb)?;
    let f = refine(data, &start, o, pb);
    let p = project(data, &f)?;
    Some(Rational {
        w0,
        factors: f,
        num: p.num,
        a_inf: p.a_inf,
    })
}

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

// ---------------------------------------------------------------------------------------------
// Time domain.

/// Time-domain state of all models for the integrator. The states of model m are
/// `x[offsets[m]..offsets[m] + order]`. Internally all models form one block-diagonal system
/// stored row by row with a fixed number of entries per row (ELLPACK: the widest row of
/// non-zeros, padded with zeros) and global column indices, so `derivative` is one
/// allocation-free loop over the states. The cascade realisation of [`fit_radiation`] has at
/// most three non-zeros per row, which gets an unrolled path.
#[derive(Debug, Clone, PartialEq)]
pub struct FluidMemory {
    models: Vec<Retardation>,
    offsets: Vec<usize>,
    n_states: usize,
    /// Entries per row.
    width: usize,
    /// Global column and value of the stored entries, `width` per state.
    ell_cols: Vec<u32>,
    ell_vals: Vec<f64>,
    /// Per state: the velocity DOF driving it and the gain (b).
    input_dof: Vec<u8>,
    input_gain: Vec<f64>,
    /// Per model: force DOF and first and one-past-last state, for μ = c x.
    outputs: Vec<(usize, usize, usize)>,
    /// c of every model, in state order.
    c: Vec<f64>,
}

impl FluidMemory {
    /// Panics if a model has a DOF index above 5 or inconsistent dimensions.
    pub fn new(models: Vec<Retardation>) -> Self {
        let mut offsets = Vec::with_capacity(models.len());
        let mut n_states = 0;
        let mut width = 0;
        for m in &models {
            let n = m.order();
            assert!(m.row < 6 && m.col < 6, "DOF index out of range");
            assert!(
                m.a.nrows() == n && m.a.ncols() == n && m.c.len() == n,
                "inconsistent model dimensions"
            );
            for r in 0..n {
                width = width.max((0..n).filter(|&q| m.a[(r, q)] != 0.0).count());
            }
            offsets.push(n_states);
            n_states += n;
        }
        let width = width.max(3);
        let mut ell_cols = Vec::with_capacity(n_states * width);
        let mut ell_vals = Vec::with_capacity(n_states * width);
        let mut input_dof = Vec::with_capacity(n_states);
        let mut input_gain = Vec::with_capacity(n_states);
        let mut outputs = Vec::with_capacity(models.len());
        let mut c = Vec::with_capacity(n_states);
        for (m, &off) in models.iter().zip(&offsets) {
            let n = m.order();
            for r in 0..n {
                let mut k = 0;
                for q in (0..n).filter(|&q| m.a[(r, q)] != 0.0) {
                    ell_cols.push((off + q) as u32);
                    ell_vals.push(m.a[(r, q)]);
                    k += 1;
                }
                for _ in k..width {
                    ell_cols.push((off + r) as u32);
                    ell_vals.push(0.0);
                }
                input_dof.push(m.col as u8);
                input_gain.push(m.b[r]);
            }
            outputs.push((m.row, off, off + n));
            c.extend(m.c.iter());
        }
        Self {
            models,
            offsets,
            n_states,
            width,
            ell_cols,
            ell_vals,
            input_dof,
            input_gain,
            outputs,
            c,
        }
    }

    /// Total number of states.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// The models, in state order.
    pub fn models(&self) -> &[Retardation] {
        &self.models
    }

    /// First state index of each model.
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }

    /// dx = A x + B ν_j for every model, written into dx (same layout as x).
    pub fn derivative(&self, x: &[f64], nu: &[f64; 6], dx: &mut [f64]) {
        assert!(x.len() == self.n_states && dx.len() == self.n_states);
        let rows = dx
            .iter_mut()
            .zip(&self.input_gain)
            .zip(&self.input_dof)
            .map(|((d, &g), &j)| (d, g * nu[j as usize]));
        if self.width == 3 {
            let cols = self.ell_cols.chunks_exact(3);
            let vals = self.ell_vals.chunks_exact(3);
            for (((d, acc), q), v) in rows.zip(cols).zip(vals) {
                *d = acc + v[0] * x[q[0] as usize] + v[1] * x[q[1] as usize] + v[2] * x[q[2] as usize];
            }
        } else {
            let cols = self.ell_cols.chunks_exact(self.width);
            let vals = self.ell_vals.chunks_exact(self.width);
            for (((d, mut acc), qs), vs) in rows.zip(cols).zip(vals) {
                for (&q, &v) in qs.iter().zip(vs) {
                    acc += v * x[q as usize];
                }
                *d = acc;
            }
        }
    }

    /// μ = Σ C x per row i.
    pub fn force(&self, x: &[f64]) -> [f64; 6] {
        assert!(x.len() == self.n_states);
        let mut mu = [0.0; 6];
        for &(i, lo, hi) in &self.outputs {
            mu[i] += x[lo..hi]
                .iter()
                .zip(&self.c[lo..hi])
                .map(|(a, b)| a * b)
                .sum::<f64>();
        }
        mu
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::OnceLock;

    type Data = (Vec<f64>, Vec<Matrix6<f64>>, Vec<Matrix6<f64>>);

    /// CSAD grid, added mass and damping from the vessel file.
    fn csad() -> &'static Data {
        static DATA: OnceLock<Data> = OnceLock::new();
        DATA.get_or_init(|| {
            let path = concat!(env!("CARGO_MANIFEST_DIR"), "/vessels/csad.json");
            let text = std::fs::read_to_string(path).expect("vessel file");
            let v: serde_json::Value = serde_json::from_str(&text).expect("json");
            let omega: Vec<f64> = v["frequencies_rad_s"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            let mats = |key: &str| -> Vec<Matrix6<f64>> {
                v[key]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|m| Matrix6::from_fn(|i, j| m[i][j].as_f64().unwrap()))
                    .collect()
            };
            (omega, mats("added_mass"), mats("damping"))
        })
    }

    /// One fit of the CSAD data, shared by the tests (about 0.5 s in the dev profile).
    fn csad_fit() -> &'static RadiationFit {
        static FIT: OnceLock<RadiationFit> = OnceLock::new();
        FIT.get_or_init(|| {
            let (w, a, b) = csad();
            fit_radiation(w, a, b, &FitOptions::default()).expect("fit")
        })
    }

    fn find(fit: &RadiationFit, i: usize, j: usize) -> (&Retardation, &FitReport) {
        let k = fit
            .models
            .iter()
            .position(|m| m.row == i && m.col == j)
            .unwrap_or_else(|| panic!("no model ({i}, {j})"));
        (&fit.models[k], &fit.reports[k])
    }

    /// Largest relative errors of the damping, |Re K − B| / max(|B|, floor·max|B|), and of
    /// the added mass, |A∞ + Im K/ω − A| / max(|A|, floor·max|A|), for ω in [lo, hi].
    fn band_errors(i: usize, j: usize, lo: f64, hi: f64, floor: f64) -> (f64, f64) {
        let (w, a, b) = csad();
        let fit = csad_fit();
        let (m, r) = find(fit, i, j);
        let max_b = b.iter().fold(0.0f64, |x, y| x.max(y[(i, j)].abs()));
        let max_a = a.iter().fold(0.0f64, |x, y| x.max(y[(i, j)].abs()));
        let (mut eb, mut ea) = (0.0f64, 0.0f64);
        for k in (0..w.len()).filter(|&k| w[k] >= lo && w[k] <= hi) {
            let kk = m.response(w[k]);
            let (bd, ad) = (b[k][(i, j)], a[k][(i, j)]);
            eb = eb.max((kk.re - bd).abs() / bd.abs().max(floor * max_b));
            ea = ea.max((r.a_inf + kk.im / w[k] - ad).abs() / ad.abs().max(floor * max_a));
        }
        (eb, ea)
    }

    /// (g, ζ, ω_n) of a section g·2ζω_n s / (s² + 2ζω_n s + ω_n²).
    type Section = (f64, f64, f64);

    /// Sum of passive second-order sections.
    fn sections(s: C64, sec: &[Section]) -> C64 {
        sec.iter()
            .map(|&(g, z, wn)| s * (g * 2.0 * z * wn) / (s * s + s * (2.0 * z * wn) + wn * wn))
            .sum()
    }

    #[test]
    fn recovers_a_synthetic_model_and_its_a_inf() {
        // Known kernels on the CSAD grid: heave-like order 4 and pitch-like order 4, a
        // heave–pitch coupling of order 2, everything else zero. A(ω) = A∞ + Im K/ω,
        // B(ω) = Re K (Fossen 2011 eq. 5.44).
        let (w, _, _) = csad();
        let heave = [(600.0, 0.4, 3.0), (250.0, 0.25, 7.0)];
        let pitch = [(300.0, 0.5, 4.0), (60.0, 0.3, 8.0)];
        let couple = [(80.0, 0.6, 5.0)];
        type Truth<'a> = (usize, usize, &'a [Section], f64);
        let truth: [Truth; 3] = [
            (2, 2, &heave, 250.0),
            (4, 4, &pitch, 100.0),
            (2, 4, &couple, 20.0),
        ];
        let mut am = vec![Matrix6::<f64>::zeros(); w.len()];
        let mut dm = vec![Matrix6::<f64>::zeros(); w.len()];
        for (k, &om) in w.iter().enumerate() {
            for &(i, j, sec, ainf) in &truth {
                let kk = sections(C64::new(0.0, om), sec);
                for (r, c) in [(i, j), (j, i)] {
                    am[k][(r, c)] = ainf + kk.im / om;
                    dm[k][(r, c)] = kk.re;
                }
            }
        }
        // A tolerance far below the error of any lower order: the selection must stop at the
        // true order, where the noise-free data are matched to rounding.
        let o = FitOptions {
            tolerance: 1e-9,
            ..FitOptions::default()
        };
        let fit = fit_radiation(w, &am, &dm, &o).unwrap();
        assert_eq!(fit.models.len(), 4);
        assert_eq!(fit.skipped.len(), 36 - 4);
        for &(i, j, sec, ainf) in &truth {
            let (m, r) = find(&fit, i, j);
            assert_eq!(r.order, 2 * sec.len(), "({i}, {j})");
            // 1e-6: the data carry 16 digits, the fit's conditioning loses at most a few.
            assert!((r.a_inf - ainf).abs() < 1e-6 * ainf, "({i}, {j}) A∞ {}", r.a_inf);
            assert!((fit.a_inf[(i, j)] - ainf).abs() < 1e-6 * ainf);
            // On the grid and on a dense grid beyond it, 0.05 to 100 rad/s.
            let dense = (0..200).map(|q| 0.05 * 2000f64.powf(q as f64 / 199.0));
            for om in w.iter().copied().chain(dense) {
                let want = sections(C64::new(0.0, om), sec);
                let got = m.response(om);
                assert!(
                    (got - want).norm() < 1e-6 * want.norm(),
                    "({i}, {j}) ω {om}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn csad_heave_and_pitch_match_the_data() {
        // 2–9.4 rad/s: the wave band of the 1:90 model and the heave/pitch resonances
        // (5.9 and 6.1 rad/s). Damping within 5 %, added mass within 2 %, as asked; the fit
        // reaches 0.5 % and 1.5 % (heave), 0.5 % and 1.1 % (pitch).
        for dof in [2, 4] {
            let (eb, ea) = band_errors(dof, dof, 2.0, 9.4, 0.0);
            assert!(eb < 0.05, "({dof},{dof}) damping error {eb}");
            assert!(ea < 0.02, "({dof},{dof}) added-mass error {ea}");
        }
    }

    #[test]
    fn csad_other_diagonals_match_the_data() {
        // Surge, sway, roll, yaw over 2–9.4 rad/s within 10 % (the fit reaches 0.5 %). Below
        // 2 rad/s their damping is below 1.5 % of its maximum and B ~ ω⁵; the floor of 1 % of
        // max|B| keeps that from counting as a relative error.
        for dof in [0, 1, 3, 5] {
            let (eb, ea) = band_errors(dof, dof, 2.0, 9.4, 0.01);
            assert!(eb < 0.10, "({dof},{dof}) damping error {eb}");
            assert!(ea < 0.10, "({dof},{dof}) added-mass error {ea}");
        }
        // Over the whole grid, including DP frequencies, the added mass is within 1 %.
        for dof in [0, 1, 3, 5] {
            let (_, ea) = band_errors(dof, dof, 0.0, 10.0, 0.0);
            assert!(ea < 0.01, "({dof},{dof}) added-mass error {ea}");
        }
    }

    #[test]
    fn csad_couplings_match_the_data() {
        // Couplings change sign (sway–roll damping at 5–6 rad/s), so errors are relative to
        // max(|X|, 5 % of max|X|). The fit reaches 0.5–0.9 %, 2 % for the heave–pitch added
        // mass; assert 5 %.
        for (i, j) in [(1, 3), (1, 5), (3, 5), (2, 4)] {
            let (eb, ea) = band_errors(i, j, 0.0, 10.0, 0.05);
            assert!(eb < 0.05, "({i},{j}) damping error {eb}");
            assert!(ea < 0.05, "({i},{j}) added-mass error {ea}");
            // The mirrored model is identical (A and B are symmetric).
            let fit = csad_fit();
            assert_eq!(find(fit, i, j).0.a, find(fit, j, i).0.a);
            assert_eq!(fit.a_inf[(i, j)], fit.a_inf[(j, i)]);
        }
    }

    #[test]
    fn csad_pairs_skipped_are_the_negligible_ones() {
        let fit = csad_fit();
        let fitted: Vec<(usize, usize)> = fit.models.iter().map(|m| (m.row, m.col)).collect();
        let want = [
            (0, 0),
            (1, 1),
            (1, 3),
            (3, 1),
            (1, 5),
            (5, 1),
            (2, 2),
            (2, 4),
            (4, 2),
            (3, 3),
            (3, 5),
            (5, 3),
            (4, 4),
            (5, 5),
        ];
        assert_eq!(fitted, want);
        // Surge–pitch is identically zero in the data (strip theory has no such coupling),
        // like every other skipped pair.
        let (_, a, b) = csad();
        for &(i, j) in &fit.skipped {
            assert!(a.iter().zip(b).all(|(x, y)| x[(i, j)] == 0.0 && y[(i, j)] == 0.0));
            assert_eq!(fit.a_inf[(i, j)], 0.0);
        }
        assert!(fit.skipped.contains(&(0, 4)) && fit.skipped.contains(&(4, 0)));
        assert_eq!(fit.skipped.len() + fitted.len(), 36);
        assert_eq!(fit.reports.len(), fit.models.len());
    }

    #[test]
    fn csad_models_are_stable_and_passive() {
        let (w, _, b) = csad();
        let fit = csad_fit();
        for (m, r) in fit.models.iter().zip(&fit.reports) {
            assert!(m.is_stable(), "({}, {}) poles {:?}", m.row, m.col, m.poles());
            // Fast poles would constrain the integrator; slow ones the transients.
            assert!(r.max_pole_rad_s <= FitOptions::default().max_pole_rad_s * (1.0 + 1e-9));
            assert!(r.min_decay_rad_s >= 0.05, "({}, {})", m.row, m.col);
        }
        // A radiation model must not generate energy: Re K_ii(iω) ≥ 0. Allowed: −0.1 % of
        // max B_ii, on the grid and on a dense grid from 0.01 to 1000 rad/s. The worst is heave
        // at −0.025 % between the penalty's check points.
        for i in 0..6 {
            let (m, _) = find(fit, i, i);
            let max_b = b.iter().fold(0.0f64, |x, y| x.max(y[(i, i)].abs()));
            let dense = (0..2000).map(|q| 0.01 * 1e5f64.powf(q as f64 / 1999.0));
            for om in w.iter().copied().chain(dense) {
                let re = m.response(om).re;
                assert!(re >= -1e-3 * max_b, "({i},{i}) Re K({om}) = {re}");
            }
        }
    }

    /// A∞ from the Kramers–Kronig relation of K (Ogilvie 1964; Fossen 2011 eq. 5.45 ff.):
    /// A∞ = A(ω₀) − (2/π) PV∫₀^∞ B(x) / (x² − ω₀²) dx, with B linear between grid points,
    /// proportional to ω below the grid and zero above it.
    fn kramers_kronig_a_inf(i: usize, k0: usize) -> f64 {
        let (w, a, b) = csad();
        let bx = |x: f64| -> f64 {
            if x <= w[0] {
                return b[0][(i, i)] * x / w[0];
            }
            let k = w.partition_point(|&v| v < x).min(w.len() - 1);
            let t = (x - w[k - 1]) / (w[k] - w[k - 1]);
            b[k - 1][(i, i)] * (1.0 - t) + b[k][(i, i)] * t
        };
        let (w0, b0, top) = (w[k0], b[k0][(i, i)], w[w.len() - 1]);
        let n = 20000;
        let h = top / n as f64;
        // Subtracting B(ω₀) removes the singularity; its own principal value is analytic.
        let mut s: f64 = (0..n)
            .map(|q| {
                let x = (q as f64 + 0.5) * h;
                (bx(x) - b0) / (x * x - w0 * w0) * h
            })
            .sum();
        s += b0 / (2.0 * w0) * ((top - w0) / (top + w0)).ln();
        a[k0][(i, i)] - 2.0 / std::f64::consts::PI * s
    }

    #[test]
    fn heave_and_pitch_a_inf_agree_with_kramers_kronig() {
        // Heave and pitch damping has decayed at the top of the grid, so the Kramers–Kronig
        // estimate hardly depends on the unknown tail (a B ~ ω⁻⁴ tail instead of zero moves it
        // by 0.5 %), but it depends on ω₀ by ±1.5 % (B interpolated linearly on a coarse grid
        // at high frequency); the fit's A∞ carries its added-mass error (≤ 1.6 % of A). 5 %
        // allows all of it; the fit is 0.8 % (heave) and 2.2 % (pitch) below. The A∞ in the
        // vessel file, 297.4 and 121.6, is 18 % above.
        let fit = csad_fit();
        for dof in [2, 4] {
            let kk = kramers_kronig_a_inf(dof, 40); // ω₀ = 3.70 rad/s
            let got = fit.a_inf[(dof, dof)];
            assert!((got - kk).abs() < 0.05 * kk, "({dof},{dof}) A∞ {got} vs {kk}");
        }
    }

    /// Classical RK4 step of ẋ = f(x, ν(t)).
    fn rk4(fm: &FluidMemory, x: &mut [f64], t: f64, dt: f64, nu: impl Fn(f64) -> [f64; 6]) {
        let n = x.len();
        let (mut k1, mut k2, mut k3, mut k4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut tmp = vec![0.0; n];
        fm.derivative(x, &nu(t), &mut k1);
        for q in 0..n {
            tmp[q] = x[q] + 0.5 * dt * k1[q];
        }
        fm.derivative(&tmp, &nu(t + 0.5 * dt), &mut k2);
        for q in 0..n {
            tmp[q] = x[q] + 0.5 * dt * k2[q];
        }
        fm.derivative(&tmp, &nu(t + 0.5 * dt), &mut k3);
        for q in 0..n {
            tmp[q] = x[q] + dt * k3[q];
        }
        fm.derivative(&tmp, &nu(t + dt), &mut k4);
        for q in 0..n {
            x[q] += dt / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]);
        }
    }

    #[test]
    fn time_domain_matches_the_frequency_response() {
        // ν_j = sin ωt from rest; once the transients have died (exp(−d_min t) < 1e-5),
        // μ_i = Re K sin ωt + Im K cos ωt. Sampling whole periods at 1/Δt, the rectangle rule
        // projects exactly on sin and cos; RK4's error at |λ|Δt ≤ 0.1 is below 1e-5. Asked:
        // 0.5 % in amplitude and phase; asserted: 1e-4 (relative, and rad); reached: 2e-6.
        let fit = csad_fit();
        let fm = fit.memory();
        for j in 0..6 {
            let cols: Vec<usize> = (0..fit.models.len())
                .filter(|&m| fit.models[m].col == j)
                .collect();
            if cols.is_empty() {
                continue;
            }
            let dmin = cols
                .iter()
                .map(|&m| fit.reports[m].min_decay_rad_s)
                .fold(f64::INFINITY, f64::min);
            for om in [1.0, 5.0] {
                let period = std::f64::consts::TAU / om;
                let per = (period / 0.01).ceil() as usize;
                let dt = period / per as f64;
                let settle = ((11.5 / dmin) / period).ceil() as usize;
                let avg = 2usize;
                let nu = |t: f64| {
                    let mut v = [0.0; 6];
                    v[j] = (om * t).sin();
                    v
                };
                let mut x = vec![0.0; fm.n_states()];
                let (mut ps, mut pc) = ([0.0; 6], [0.0; 6]);
                for step in 0..(settle + avg) * per {
                    let t = step as f64 * dt;
                    if step >= settle * per {
                        let mu = fm.force(&x);
                        for i in 0..6 {
                            ps[i] += mu[i] * (om * t).sin();
                            pc[i] += mu[i] * (om * t).cos();
                        }
                    }
                    rk4(&fm, &mut x, t, dt, nu);
                }
                for &m in &cols {
                    let i = fit.models[m].row;
                    let got = C64::new(ps[i], pc[i]) * (2.0 / (avg * per) as f64);
                    let want = fit.models[m].response(om);
                    let amp = (got.norm() - want.norm()).abs() / want.norm();
                    let phase = (got / want).arg().abs();
                    assert!(amp < 1e-4 && phase < 1e-4, "({i},{j}) ω {om}: {got} vs {want}");
                }
            }
        }
    }

    #[test]
    fn fluid_memory_layout_and_linearity() {
        let fit = csad_fit();
        let fm = fit.memory();
        let total: usize = fit.models.iter().map(|m| m.order()).sum();
        assert_eq!(fm.n_states(), total);
        assert_eq!(fm.offsets().len(), fit.models.len());
        // dx = B ν at x = 0; μ = c x for a state vector that is one model's unit vector.
        let nu = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let mut dx = vec![f64::NAN; fm.n_states()];
        fm.derivative(&vec![0.0; fm.n_states()], &nu, &mut dx);
        for (m, &off) in fit.models.iter().zip(fm.offsets()) {
            for r in 0..m.order() {
                assert_eq!(dx[off + r], m.b[r] * nu[m.col]);
            }
        }
        let (m, off) = (&fit.models[3], fm.offsets()[3]);
        let mut x = vec![0.0; fm.n_states()];
        x[off + 1] = 1.0;
        let mu = fm.force(&x);
        for (i, v) in mu.iter().enumerate() {
            assert_eq!(*v, if i == m.row { m.c[1] } else { 0.0 });
        }
        fm.derivative(&x, &[0.0; 6], &mut dx);
        for r in 0..m.order() {
            assert_eq!(dx[off + r], m.a[(r, 1)]);
        }
        assert!(FluidMemory::new(Vec::new()).force(&[]) == [0.0; 6]);
    }

    #[test]
    fn rejects_bad_input() {
        let (w, a, b) = csad();
        let o = FitOptions::default();
        let err = fit_radiation(&w[..5], &a[..5], &b[..5], &o).unwrap_err();
        assert!(matches!(err, FitError::GridTooShort { len: 5, min: 9 }), "{err}");
        let err = fit_radiation(w, &a[..40], b, &o).unwrap_err();
        assert!(matches!(
            err,
            FitError::LengthMismatch {
                what: "added_mass",
                ..
            }
        ));
        let mut w2 = w.clone();
        w2[10] = w2[9];
        let err = fit_radiation(&w2, a, b, &o).unwrap_err();
        assert!(matches!(err, FitError::BadFrequency { index: 10, .. }));
        let mut b2 = b.clone();
        b2[7][(2, 4)] = f64::NAN;
        let err = fit_radiation(w, a, &b2, &o).unwrap_err();
        assert!(matches!(
            err,
            FitError::NonFinite {
                what: "damping",
                index: 7,
                row: 2,
                col: 4
            }
        ));
        let bad = FitOptions {
            min_order: 1,
            ..FitOptions::default()
        };
        assert!(matches!(
            fit_radiation(w, a, b, &bad).unwrap_err(),
            FitError::InvalidOptions { .. }
        ));
    }
}
