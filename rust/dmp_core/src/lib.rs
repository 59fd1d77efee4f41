//! Batched discrete Dynamic Movement Primitives.
//!
//! Stateless functions over flat, row-major arrays: trajectories are `(B, L, d)`, weights
//! `(B, d, N)`, starts and goals `(B, d)`. The discrete system is the one of
//! `docs/dynamics.md` (semi-implicit Euler), with its exact inverse and its exact adjoint.
//!
//! - [`phase`] and [`basis`]: the canonical phase and the Gaussian basis.
//! - [`frame`]: the scaling of the forcing term to a start and a goal.
//! - [`rollout`]: forward integration, inverse dynamics, closed-loop steps and the adjoint.
//! - [`forcing`]: forcing from weights, its gradient, and ridge weight fitting.
//! - [`via`]: distance from points to a trajectory's polyline, and its gradient.
//! - [`obstacle`]: how deep trajectories run into boxes, and its gradient.
//! - [`orientation`]: unit-quaternion DMPs (the log-space system, or Ude et al.'s): rollout,
//!   inverse, weight fit, closed-loop steps and the adjoint.
//!
//! The Python bindings live in the `python` module behind the cargo feature of that name.

pub mod basis;
pub mod config;
pub mod error;
pub mod forcing;
pub mod frame;
pub mod obstacle;
pub mod orientation;
mod parallel;
pub mod phase;
pub mod rollout;
pub mod via;

#[cfg(feature = "python")]
mod python;

pub use config::{DmpConfig, Scaling};
pub use error::{DmpError, Result};

/// The floating-point types the kernels run on (`f32` and `f64`).
pub trait Real: nalgebra::RealField + Copy + Send + Sync {}

impl Real for f32 {}
impl Real for f64 {}

/// Converts an `f64` constant to `T`.
#[inline]
pub(crate) fn real<T: Real>(value: f64) -> T {
    nalgebra::convert(value)
}
