//! The time-domain state of the retardation models, integrated with the equations of motion.

use super::Retardation;

/// Time-domain state of all models for the integrator. The states of model m are
/// `x[offsets[m]..offsets[m] + order]`. Internally all models form one block-diagonal system
/// stored row by row with a fixed number of entries per row (ELLPACK: the widest row of
/// non-zeros, padded with zeros) and global column indices, so `derivative` is one
/// allocation-free loop over the states. The cascade realisation of
/// [`fit_radiation`](super::fit_radiation) has at most three non-zeros per row, which gets an unrolled path.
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
