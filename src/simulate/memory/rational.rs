//! The rational model in frequency-scaled form: real factors of the monic denominator in
//! s̃ = s/ω₀, polynomial products and roots, and the fitted K(s̃) = P(s̃)/Q(s̃) with its cascade
//! realisation.

use nalgebra::{Complex, DMatrix, DVector, RowDVector};

use super::Retardation;

pub(super) type C64 = Complex<f64>;

/// A real factor of the (monic) denominator in s̃ = s/ω₀.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Factor {
    /// s̃² + a s̃ + b, a, b > 0.
    Quad(f64, f64),
    /// s̃ + c, c > 0.
    Lin(f64),
}

impl Factor {
    pub(super) fn degree(self) -> usize {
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

pub(super) fn factors_eval(f: &[Factor], s: C64) -> C64 {
    f.iter().fold(C64::new(1.0, 0.0), |acc, x| acc * x.eval(s))
}

/// Groups the roots of a real polynomial (scaled) into stable real factors: right-half-plane
/// roots are reflected (s ↦ −s̄, |Q(iω)| unchanged) and the decay rates are kept ≥ `min_decay`.
pub(super) fn roots_to_factors(roots: &[C64], min_decay: f64) -> Vec<Factor> {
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
pub(super) fn poly_roots(q: &[f64]) -> Vec<C64> {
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

/// A fitted rational model in scaled form.
#[derive(Debug, Clone)]
pub(super) struct Rational {
    pub(super) w0: f64,
    pub(super) factors: Vec<Factor>,
    /// p̃₁..p̃ₙ₋₁.
    pub(super) num: Vec<f64>,
    pub(super) a_inf: f64,
}

impl Rational {
    pub(super) fn order(&self) -> usize {
        self.factors.iter().map(|f| f.degree()).sum()
    }

    pub(super) fn k(&self, omega: f64) -> C64 {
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
    pub(super) fn realise(&self, row: usize, col: usize) -> Retardation {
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
