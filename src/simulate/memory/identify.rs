//! Identification of one DOF pair at one order: the data, weights and passivity checks; the
//! variable projection of the numerator and A∞; the Levy / Sanathanan–Koerner denominator; the
//! Levenberg–Marquardt refinement; the selection error (the module documentation of
//! `memory` gives the method and its sources).

use nalgebra::{DMatrix, DVector};

use super::lstsq::{lstsq_qr, lstsq_svd};
use super::rational::{factors_eval, poly_roots, roots_to_factors, Factor, Rational, C64};
use super::FitOptions;

/// A check point of the inequality constraints.
#[derive(Debug, Clone, Copy)]
pub(super) struct Check {
    pub(super) s: C64,
    pub(super) lo: f64,
    pub(super) hi: f64,
}

/// Data, weights and constraints of one pair.
pub(super) struct PairData {
    /// s̃_k = iω_k/ω₀.
    pub(super) s: Vec<C64>,
    pub(super) omega: Vec<f64>,
    /// D_k = B_k + iω_k A_k.
    pub(super) d: Vec<C64>,
    /// Least-squares weights of the real part (damping) and imaginary part (ω × added mass)
    /// of the residual in D.
    pub(super) w_re: Vec<f64>,
    pub(super) w_im: Vec<f64>,
    /// The same normalisation without the band weight: the selection error.
    pub(super) n_re: Vec<f64>,
    pub(super) n_im: Vec<f64>,
    pub(super) in_band: Vec<bool>,
    /// Inequality constraints lo ≤ Re K(s) ≤ hi on check points, imposed by a hinge penalty
    /// of weight `w_check` per unit of Re K.
    pub(super) checks: Vec<Check>,
    pub(super) w_check: f64,
}

/// Passivity is checked from a quarter of the lowest to this many times the highest grid
/// frequency, on this many log-spaced points: beyond the data the fit is an extrapolation and
/// must still dissipate.
const CHECK_SPAN: f64 = 30.0;
const CHECK_POINTS: usize = 240;

pub(super) fn check_grid(omega: &[f64]) -> Vec<f64> {
    let lo = omega[0] / 4.0;
    let hi = omega[omega.len() - 1] * CHECK_SPAN;
    (0..CHECK_POINTS)
        .map(|i| lo * (hi / lo).powf(i as f64 / (CHECK_POINTS - 1) as f64))
        .collect()
}

impl PairData {
    pub(super) fn new(omega: &[f64], a: &[f64], b: &[f64], w0: f64, passive: bool, o: &FitOptions) -> Self {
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

    pub(super) fn len(&self) -> usize {
        self.s.len()
    }
}

/// The linear part for a given denominator: numerator coefficients p̃₁..p̃ₙ₋₁ (ascending in s̃,
/// p̃₀ = 0) and A∞.
#[derive(Debug, Clone)]
struct Projected {
    pub(super) num: Vec<f64>,
    pub(super) a_inf: f64,
    /// Weighted data residual (2K entries), then the passivity hinge on the check grid.
    pub(super) residual: Vec<f64>,
    pub(super) cost: f64,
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
    pub(super) dmin: f64,
    /// Largest |λ|.
    pub(super) pmax: f64,
    /// Smallest damping ratio of a complex pair.
    pub(super) zmin: f64,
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

/// Pointwise selection error (see [`FitOptions::tolerance`]).
pub(super) fn selection_error(data: &PairData, r: &Rational) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..data.len() {
        let e = r.k(data.omega[i]) + C64::new(0.0, data.omega[i] * r.a_inf) - data.d[i];
        worst = worst
            .max((e.re * data.n_re[i]).abs())
            .max((e.im * data.n_im[i]).abs());
    }
    worst
}

pub(super) fn fit_order(data: &PairData, n: usize, w0: f64, o: &FitOptions) -> Option<Rational> {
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
