//! Normalised Gaussian basis functions over the phase.

use nalgebra::DMatrix;

use crate::config::DmpConfig;
use crate::error::{shown, DmpError, Result};
use crate::phase::phase;
use crate::{real, Real};

/// Centres `c_i = exp(-alpha_x (i / (N - 1)) run_time / tau)`: equal time intervals over the
/// run, mapped to phase. Shape `(N,)`.
pub fn centres(config: &DmpConfig) -> Vec<f64> {
    let last = (config.n_basis - 1) as f64;
    let span = config.alpha_x * config.run_time / config.tau;
    (0..config.n_basis)
        .map(|i| (-span * i as f64 / last).exp())
        .collect()
}

/// Widths `h_i = 1 / (c_{i+1} - c_i)^2`, the last repeating the one before. Shape `(N,)`.
pub fn widths(config: &DmpConfig) -> Vec<f64> {
    let c = centres(config);
    let mut h: Vec<f64> = c.windows(2).map(|w| 1.0 / (w[1] - w[0]).powi(2)).collect();
    h.push(h[h.len() - 1]);
    h
}

/// The basis matrix `Phi[k, i] = psi_i(x_k) / sum_j psi_j(x_k)`, shape `(L, N)`.
pub fn basis_matrix(config: &DmpConfig) -> DMatrix<f64> {
    let c = centres(config);
    let h = widths(config);
    let x = phase(config);
    let mut phi = DMatrix::from_fn(config.n_steps, config.n_basis, |k, i| {
        (-h[i] * (x[k] - c[i]).powi(2)).exp()
    });
    for mut row in phi.row_iter_mut() {
        let sum: f64 = row.sum();
        row /= sum;
    }
    phi
}

/// The design matrix of the forcing term, `Phi[k, i] * x_k`, shape `(L, N)`, in `T`.
pub fn forcing_design<T: Real>(config: &DmpConfig) -> DMatrix<T> {
    let x = phase(config);
    let phi = basis_matrix(config);
    DMatrix::from_fn(config.n_steps, config.n_basis, |k, i| {
        real(phi[(k, i)] * x[k])
    })
}

/// A validated configuration with its forcing design `Phi * x` `(L, N)` and the normal
/// matrix `(Phi x)^T (Phi x)` `(N, N)`, computed once and shared by every call of
/// [`crate::forcing`]. Immutable.
#[derive(Debug, Clone)]
pub struct ForcingBasis<T: Real> {
    config: DmpConfig,
    design: DMatrix<T>,
    normal: DMatrix<T>,
}

impl<T: Real> ForcingBasis<T> {
    /// Validates `config` and computes its matrices.
    ///
    /// A basis that is not finite (centres that underflow or coincide, so that widths or
    /// normalising sums are infinite or zero) is a configuration error naming `alpha_x`.
    pub fn new(config: &DmpConfig) -> Result<Self> {
        config.validate()?;
        let design = forcing_design::<T>(config);
        if !design.iter().all(|v| v.is_finite()) {
            return Err(DmpError::Config {
                field: "alpha_x",
                message: format!(
                    "gives a basis that is not finite: alpha_x * run_time / tau = {} spreads \
                     {} centres over phases down to exp(-{0}), which underflow or coincide; \
                     lower alpha_x or n_basis",
                    shown(config.alpha_x * config.run_time / config.tau),
                    config.n_basis
                ),
            });
        }
        let normal = design.tr_mul(&design);
        Ok(ForcingBasis {
            config: config.clone(),
            design,
            normal,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DmpConfig {
        &self.config
    }

    /// The design `Phi * x`, shape `(L, N)`.
    pub fn design(&self) -> &DMatrix<T> {
        &self.design
    }

    /// The normal matrix `(Phi x)^T (Phi x)`, shape `(N, N)`.
    pub fn normal(&self) -> &DMatrix<T> {
        &self.normal
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_sum_to_one_and_centres_span_the_phase() {
        let c = DmpConfig::default();
        let phi = basis_matrix(&c);
        assert_eq!(phi.shape(), (c.n_steps, c.n_basis));
        for row in phi.row_iter() {
            assert!((row.sum() - 1.0).abs() < 1e-12);
        }
        let x = phase(&c);
        let centres = centres(&c);
        assert!((centres[0] - x[0]).abs() < 1e-15);
        assert!((centres[c.n_basis - 1] - x[c.n_steps - 1]).abs() < 1e-15);
        assert!(widths(&c).iter().all(|h| h.is_finite() && *h > 0.0));
    }
}
