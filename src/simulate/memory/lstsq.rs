//! Least squares: Householder QR on unit-norm columns, and the SVD fallback for a rank-deficient
//! system.

use nalgebra::{DMatrix, DVector};

/// min ‖M x − y‖₂ by Householder QR on unit-norm columns. `m` is column-major rows × cols and
/// is overwritten. None if the scaled matrix is numerically rank deficient.
pub(super) fn lstsq_qr(m: &mut [f64], rows: usize, cols: usize, y: &[f64]) -> Option<Vec<f64>> {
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
pub(super) fn lstsq_svd(m: &[f64], rows: usize, cols: usize, y: &[f64]) -> Option<Vec<f64>> {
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
