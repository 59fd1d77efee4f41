//! The forcing term from basis weights, its gradient, and ridge fitting of the weights.
//!
//! Weights are `(B, d, N)` row-major, which is exactly a column-major `N x (B d)` matrix:
//! a whole chunk of the batch goes through one matrix product with the `(L, N)` design
//! `Phi * x` held by a [`ForcingBasis`].

use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut};

use crate::basis::ForcingBasis;
use crate::config::DmpConfig;
use crate::error::{check_array, check_result, shown, DmpError, Result, ResultCheck};
use crate::frame::{self, Frame};
use crate::parallel::for_each_trajectory;
use crate::rollout::{batch_size, inverse_dynamics};
use crate::Real;

/// Trajectories per matrix product.
const CHUNK: usize = 64;

/// Starts and goals of a batch, `(B, d)` each: they set the frame `S(y0, g)`.
#[derive(Clone, Copy)]
pub struct Endpoints<'a, T> {
    pub y0: &'a [T],
    pub goal: &'a [T],
}

impl<T: Real> Endpoints<'_, T> {
    fn validate(&self, rows: usize) -> Result<()> {
        check_array("y0", self.y0, rows, "(B, d)")?;
        check_array("goal", self.goal, rows, "(B, d)")
    }

    /// Checks that the frame of every trajectory of `batch` is finite and defined.
    fn check_defined(&self, frame: &Frame, batch: usize) -> Result<()> {
        let mut v = vec![T::zero(); self.y0.len() / batch.max(1)];
        for b in 0..batch {
            self.displacement(b, &mut v);
            frame::check_displacement(&v)?;
            frame.check_defined(&v, b)?;
        }
        Ok(())
    }

    /// Writes `g - y0` of trajectory `b` into `v` (`(d,)`).
    #[inline]
    fn displacement(&self, b: usize, v: &mut [T]) {
        let d = v.len();
        for (j, vj) in v.iter_mut().enumerate() {
            *vj = self.goal[b * d + j] - self.y0[b * d + j];
        }
    }
}

/// Applies `op(v, sample_in, sample_out)` to every sample of a chunk, reading samples from
/// a column-major `L x (c d)` matrix `matrix` and writing row-major `(c, L, d)` `out`
/// (or the reverse when `to_matrix`), with `v = g - y0` of each trajectory.
fn map_samples<T: Real>(
    config: &DmpConfig,
    endpoints: &Endpoints<T>,
    first: usize,
    matrix: &mut [T],
    samples: &mut [T],
    to_matrix: bool,
    op: impl Fn(&[T], &[T], &mut [T]),
) {
    let (d, l) = (config.n_dims, config.n_steps);
    let mut v = vec![T::zero(); d];
    let (mut src, mut dst) = (vec![T::zero(); d], vec![T::zero(); d]);
    for c in 0..samples.len() / (l * d) {
        endpoints.displacement(first + c, &mut v);
        for k in 0..l {
            let at = |j: usize| (c * d + j) * l + k;
            let sample = &mut samples[(c * l + k) * d..(c * l + k + 1) * d];
            if to_matrix {
                op(&v, sample, &mut dst);
                for (j, value) in dst.iter().enumerate() {
                    matrix[at(j)] = *value;
                }
            } else {
                for (j, value) in src.iter_mut().enumerate() {
                    *value = matrix[at(j)];
                }
                op(&v, &src, sample);
            }
        }
    }
}

/// The forcing `f[b, k] = S(y0_b, g_b) (w_b Phi[k]) x_k`, shape `(B, L, d)`, for weights
/// `(B, d, N)`.
pub fn forcing<T: Real>(
    basis: &ForcingBasis<T>,
    weights: &[T],
    endpoints: &Endpoints<T>,
) -> Result<Vec<T>> {
    let config = basis.config();
    let (d, l, n) = (config.n_dims, config.n_steps, config.n_basis);
    let batch = batch_size("weights", weights, d * n, "(B, d, N)")?;
    check_array("weights", weights, batch * d * n, "(B, d, N)")?;
    endpoints.validate(batch * d)?;
    let frame = Frame::of(config);
    endpoints.check_defined(&frame, batch)?;
    let design = basis.design();
    let mut force = vec![T::zero(); batch * l * d];
    let mut canonical = vec![T::zero(); batch * l * d];
    let finite = ResultCheck::default();
    for_each_trajectory(
        &mut force,
        CHUNK * l * d,
        &mut canonical,
        CHUNK * l * d,
        |chunk, f, u| {
            let count = f.len() / (l * d);
            let first = chunk * CHUNK;
            let w = DMatrixView::from_slice(
                &weights[first * d * n..(first + count) * d * n],
                n,
                count * d,
            );
            DMatrixViewMut::from_slice(u, l, count * d).gemm(T::one(), design, &w, T::zero());
            map_samples(config, endpoints, first, u, f, false, |v, u, out| {
                frame.apply(v, u, out)
            });
            finite.record(f.iter());
        },
    );
    finite.result("force", force)
}

/// Gradients of a loss through [`forcing`]: weights `(B, d, N)`, y0 and goal `(B, d)`.
#[derive(Debug, Clone, PartialEq)]
pub struct ForcingGradients<T> {
    pub weights: Vec<T>,
    pub y0: Vec<T>,
    pub goal: Vec<T>,
}

/// The vector-Jacobian product of [`forcing`] for the incoming gradient `grad_force`
/// `(B, L, d)`.
pub fn forcing_vjp<T: Real>(
    basis: &ForcingBasis<T>,
    weights: &[T],
    endpoints: &Endpoints<T>,
    grad_force: &[T],
) -> Result<ForcingGradients<T>> {
    let config = basis.config();
    let (d, l, n) = (config.n_dims, config.n_steps, config.n_basis);
    let batch = batch_size("weights", weights, d * n, "(B, d, N)")?;
    check_array("weights", weights, batch * d * n, "(B, d, N)")?;
    endpoints.validate(batch * d)?;
    check_array("grad_force", grad_force, batch * l * d, "(B, L, d)")?;
    let frame = Frame::of(config);
    endpoints.check_defined(&frame, batch)?;
    let design = basis.design();
    let mut grad_weights = vec![T::zero(); batch * d * n];
    // Per trajectory: [canonical force u (L, d) | S^T grad (L, d) | d v (d,)].
    let per = 2 * l * d + d;
    let mut scratch = vec![T::zero(); batch * per];
    let finite = ResultCheck::default();
    for_each_trajectory(
        &mut grad_weights,
        CHUNK * d * n,
        &mut scratch,
        CHUNK * per,
        |chunk, gw, s| {
            let count = gw.len() / (d * n);
            let first = chunk * CHUNK;
            let (u, rest) = s.split_at_mut(count * l * d);
            let (gu, gv) = rest.split_at_mut(count * l * d);
            let w = DMatrixView::from_slice(
                &weights[first * d * n..(first + count) * d * n],
                n,
                count * d,
            );
            DMatrixViewMut::from_slice(u, l, count * d).gemm(T::one(), design, &w, T::zero());
            let mut grad = grad_force[first * l * d..(first + count) * l * d].to_vec();
            map_samples(
                config,
                endpoints,
                first,
                gu,
                &mut grad,
                true,
                |v, g, out| frame.apply_transpose(v, g, out),
            );
            let gu = DMatrixView::from_slice(gu, l, count * d);
            DMatrixViewMut::from_slice(gw, n, count * d).gemm_tr(T::one(), design, &gu, T::zero());
            finite.record(gw.iter());
            let (mut sample, mut v) = (vec![T::zero(); d], vec![T::zero(); d]);
            for c in 0..count {
                endpoints.displacement(first + c, &mut v);
                let g_v = &mut gv[c * d..(c + 1) * d];
                for k in 0..l {
                    for (j, value) in sample.iter_mut().enumerate() {
                        *value = u[(c * d + j) * l + k];
                    }
                    let g = &grad_force[((first + c) * l + k) * d..((first + c) * l + k + 1) * d];
                    frame.accumulate_vjp(&v, &sample, g, g_v);
                }
            }
        },
    );
    let goal: Vec<T> = scratch
        .chunks(CHUNK * per)
        .flat_map(|s| {
            let count = s.len() / per;
            s[2 * count * l * d..].to_vec()
        })
        .collect();
    let y0 = goal.iter().map(|g| -*g).collect();
    Ok(ForcingGradients {
        weights: finite.result("grad weights", grad_weights)?,
        y0: check_result("grad y0", y0)?,
        goal: check_result("grad goal", goal)?,
    })
}

/// Ridge least-squares weights `(B, d, N)` of the demonstrations `y` `(B, L, d)`.
///
/// The force comes from [`inverse_dynamics`] (goal = last sample, zero start velocity) and
/// is fitted by [`fit_force`] in the frame of each demonstration's first and last sample.
pub fn fit_weights<T: Real>(
    basis: &ForcingBasis<T>,
    y: &[T],
    regularization: f64,
) -> Result<Vec<T>> {
    let config = basis.config();
    check_regularization(regularization)?;
    let force = inverse_dynamics(config, y, None, None)?;
    let (d, l) = (config.n_dims, config.n_steps);
    let y0: Vec<T> = y.chunks(l * d).flat_map(|t| t[..d].to_vec()).collect();
    let goal: Vec<T> = y
        .chunks(l * d)
        .flat_map(|t| t[(l - 1) * d..].to_vec())
        .collect();
    let endpoints = Endpoints {
        y0: &y0,
        goal: &goal,
    };
    fit_force(basis, &force, &endpoints, regularization, "y")
}

fn check_regularization(regularization: f64) -> Result<()> {
    if regularization.is_finite() && regularization >= 0.0 {
        Ok(())
    } else {
        Err(DmpError::Config {
            field: "regularization",
            message: format!(
                "must be a finite number >= 0, got {}",
                shown(regularization)
            ),
        })
    }
}

/// Ridge least-squares weights `(B, d, N)` of forces `(B, L, d)` for their starts and goals.
///
/// Each force is mapped into the canonical frame by `S(y0, g)^{-1}` and fitted onto the
/// design `Phi * x` with `regularization` added to the diagonal of the normal matrix; one
/// Cholesky factorisation serves the whole batch. A singular frame's error names `source`,
/// the array the force came from.
pub fn fit_force<T: Real>(
    basis: &ForcingBasis<T>,
    force: &[T],
    endpoints: &Endpoints<T>,
    regularization: f64,
    source: &str,
) -> Result<Vec<T>> {
    let config = basis.config();
    check_regularization(regularization)?;
    let (d, l, n) = (config.n_dims, config.n_steps, config.n_basis);
    let batch = batch_size("force", force, l * d, "(B, L, d)")?;
    endpoints.validate(batch * d)?;
    let frame = Frame::of(config);
    let mut v = vec![T::zero(); d];
    for b in 0..batch {
        endpoints.displacement(b, &mut v);
        frame::check_displacement(&v)?;
        frame.check_invertible(&v, b).map_err(|err| match err {
            DmpError::Singular(message) => DmpError::Singular(format!("{source}: {message}")),
            other => other,
        })?;
    }
    let design = basis.design();
    let mut normal: DMatrix<T> = basis.normal().clone();
    for i in 0..n {
        normal[(i, i)] += crate::real(regularization);
    }
    let cholesky = normal.cholesky().ok_or_else(|| {
        DmpError::Singular(format!(
            "the normal matrix of the basis is not positive definite with regularization \
             {regularization}; increase it"
        ))
    })?;
    let mut weights = vec![T::zero(); batch * d * n];
    let mut canonical = vec![T::zero(); batch * l * d];
    let finite = ResultCheck::default();
    for_each_trajectory(
        &mut weights,
        CHUNK * d * n,
        &mut canonical,
        CHUNK * l * d,
        |chunk, w, u| {
            let count = w.len() / (d * n);
            let first = chunk * CHUNK;
            let mut f = force[first * l * d..(first + count) * l * d].to_vec();
            map_samples(config, endpoints, first, u, &mut f, true, |v, f, out| {
                frame.solve(v, f, out)
            });
            let u = DMatrixView::from_slice(u, l, count * d);
            let mut w = DMatrixViewMut::from_slice(w, n, count * d);
            w.gemm_tr(T::one(), design, &u, T::zero());
            cholesky.solve_mut(&mut w);
            finite.record(w.iter());
        },
    );
    finite.result("weights", weights)
}
