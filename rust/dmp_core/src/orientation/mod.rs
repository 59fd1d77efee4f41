//! Unit-quaternion DMPs, run in the log space of their goal (Koutras and Doulgeri, CoRL 2019),
//! or, for comparison, in Ude et al.'s formulation ([`Formulation::Ude`], see [`ude`]).
//!
//! An orientation `q` (a unit quaternion `(w, x, y, z)`) is run as its rotation vector from
//! the goal `g`, `y = 2 log(q ⊗ conj(g))` (shape `(3,)`, radians, `|y| <= pi`), on which the
//! position system of [`crate::rollout`] runs with goal zero; `q = exp(y / 2) ⊗ g` maps it
//! back. The system is then linear in `y`: its inverse, weight fit and adjoint are the
//! position system's, composed with the two maps and their derivatives.
//!
//! `q ⊗ conj(g)` is taken with `w >= 0`: `q` and `-q` are one orientation, and `y` is the
//! shorter of the two rotations. At exactly 180 degrees (`w = 0`) the axis is that of the
//! vector part as given, so a start half a turn from its goal turns about the axis its
//! quaternion names. A track is continuous in `y` while it stays less than 180 degrees from its
//! goal.
//!
//! Quaternions are checked to lie within [`UNIT_TOLERANCE`] of unit norm and are normalised
//! before use; gradients are with respect to the quaternions as given (through the
//! normalisation). Arrays are flat and row-major: quaternion tracks `(B, L, 4)`, starts and
//! goals `(B, 4)`, forces, scaled velocities and tangent tracks `(B, L, 3)`, scales `(B, 3)`.

mod quaternion;
pub mod ude;

use std::str::FromStr;

use nalgebra::{Vector3, Vector4};

use crate::basis::ForcingBasis;
use crate::config::DmpConfig;
use crate::error::{
    check_array, check_finite, check_len, check_result, DmpError, Result, ResultCheck,
};
use crate::forcing::{self, Endpoints};
use crate::parallel::{for_each_chunk, for_each_trajectory};
use crate::rollout::{
    self, batch_size, check_step_counts, OutputGradients, RolloutInput, StepInput,
};
use crate::Real;
pub use quaternion::UNIT_TOLERANCE;
use quaternion::{
    conjugate, left, quaternion_at, quaternion_jacobian, quaternion_of, right, rotation_vector,
    rotation_vector_jacobian, through_normalisation, unit_quaternions, vector_at,
};

/// Which orientation system runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Formulation {
    /// The position system on the rotation vector from the goal (Koutras and Doulgeri).
    LogSpace,
    /// Ude et al.'s: angular velocity driven by `2 log(g ⊗ conj(q))`, `q` integrated by
    /// `exp` (see [`ude`]). The tangent force has another meaning than in `LogSpace`.
    Ude,
}

impl FromStr for Formulation {
    type Err = DmpError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "log" => Ok(Formulation::LogSpace),
            "ude" => Ok(Formulation::Ude),
            other => Err(DmpError::Config {
                field: "formulation",
                message: format!("must be one of 'log', 'ude', got '{other}'"),
            }),
        }
    }
}

fn check_tangent(config: &DmpConfig) -> Result<()> {
    config.validate()?;
    if config.n_dims == 3 {
        Ok(())
    } else {
        Err(DmpError::Config {
            field: "n_dims",
            message: format!(
                "must be 3 for orientations (the tangent space of the rotations), got {}",
                config.n_dims
            ),
        })
    }
}

/// Rotation vectors `y = 2 log(q ⊗ conj(g))` `(B, M, 3)` of unit quaternions `q` `(B, M, 4)`
/// from their goals `g` `(B, 4)` (already checked and normalised).
fn tangent_of<T: Real>(q: &[T], goal: &[T], per_trajectory: usize) -> Vec<T> {
    let mut y = vec![T::zero(); 3 * q.len() / 4];
    for_each_chunk(&mut y, 3 * per_trajectory, |b, y| {
        let to_goal = right(&conjugate(&quaternion_at(goal, b)));
        for (k, out) in y.chunks_mut(3).enumerate() {
            let p = to_goal * quaternion_at(q, b * per_trajectory + k);
            out.copy_from_slice(rotation_vector(&p).as_slice());
        }
    });
    y
}

/// Unit quaternions `exp(y / 2) ⊗ g` `(B, M, 4)` of rotation vectors `y` `(B, M, 3)` from
/// their (normalised) goals `g` `(B, 4)`.
fn orientations_of<T: Real>(y: &[T], goal: &[T], per_trajectory: usize) -> Vec<T> {
    let mut q = vec![T::zero(); 4 * y.len() / 3];
    for_each_chunk(&mut q, 4 * per_trajectory, |b, q| {
        let from_goal = right(&quaternion_at(goal, b));
        for (k, out) in q.chunks_mut(4).enumerate() {
            let e = quaternion_of(&vector_at(y, b * per_trajectory + k));
            out.copy_from_slice((from_goal * e).as_slice());
        }
    });
    q
}

/// The batch size `B` of goals `(B, 4)` and the points `M` per goal of `values`
/// `(B, M, width)`.
fn points_per_goal<T>(
    name: &'static str,
    values: &[T],
    width: usize,
    goal: &[T],
) -> Result<(usize, usize)> {
    let batch = batch_size("goal", goal, 4, "(B, 4)")?;
    if batch == 0 {
        return Ok((0, 0));
    }
    let shape = if width == 4 { "(B, M, 4)" } else { "(B, M, 3)" };
    Ok((batch, batch_size(name, values, width * batch, shape)?))
}

/// The rotation vectors `2 log(q ⊗ conj(g))` `(B, M, 3)` of quaternions `q` `(B, M, 4)` from
/// goals `g` `(B, 4)`: where each orientation is, seen from its goal, in radians.
pub fn log_map<T: Real>(q: &[T], goal: &[T]) -> Result<Vec<T>> {
    let (batch, per_trajectory) = points_per_goal("q", q, 4, goal)?;
    let goal = unit_quaternions("goal", goal, batch, 1)?;
    let q = unit_quaternions("q", q, batch * per_trajectory, per_trajectory.max(1))?;
    Ok(tangent_of(&q, &goal, per_trajectory.max(1)))
}

/// The unit quaternions `exp(y / 2) ⊗ g` `(B, M, 4)` of rotation vectors `y` `(B, M, 3)`
/// from goals `g` `(B, 4)`: the inverse of [`log_map`] where `|y| < pi`.
pub fn exp_map<T: Real>(y: &[T], goal: &[T]) -> Result<Vec<T>> {
    let (batch, per_trajectory) = points_per_goal("y", y, 3, goal)?;
    check_finite("y", y)?;
    let goal = unit_quaternions("goal", goal, batch, 1)?;
    check_result("q", orientations_of(y, &goal, per_trajectory.max(1)))
}

/// Gradients through [`log_map`] or [`exp_map`]: with respect to their first argument
/// (`(B, M, 4)` quaternions or `(B, M, 3)` rotation vectors) and the goals `(B, 4)`.
#[derive(Debug, Clone, PartialEq)]
pub struct MapGradients<T> {
    pub points: Vec<T>,
    pub goal: Vec<T>,
}

/// The gradients through [`log_map`] for `grad_y` `(B, M, 3)`, with respect to `q` and
/// the goals as given.
pub fn log_map_vjp<T: Real>(q: &[T], goal: &[T], grad_y: &[T]) -> Result<MapGradients<T>> {
    let (batch, per) = points_per_goal("q", q, 4, goal)?;
    let unit_goal = unit_quaternions("goal", goal, batch, 1)?;
    let unit_q = unit_quaternions("q", q, batch * per, per.max(1))?;
    check_array("grad_y", grad_y, 3 * batch * per, "(B, M, 3)")?;
    let (mut grad_q, mut grad_goal) = (vec![T::zero(); q.len()], vec![T::zero(); goal.len()]);
    for_each_trajectory(&mut grad_q, 4 * per, &mut grad_goal, 4, |b, gq, gg| {
        let g = quaternion_at(&unit_goal, b);
        let mut to_goal = Vector4::zeros();
        for k in 0..per {
            let index = b * per + k;
            let qi = quaternion_at(&unit_q, index);
            let (to_q, to_g) = rotation_vector_vjp(&qi, &g, &vector_at(grad_y, index));
            let raw = through_normalisation(&quaternion_at(q, index), &qi, &to_q);
            gq[4 * k..4 * k + 4].copy_from_slice(raw.as_slice());
            to_goal += to_g;
        }
        let raw = through_normalisation(&quaternion_at(goal, b), &g, &to_goal);
        gg.copy_from_slice(raw.as_slice());
    });
    Ok(MapGradients {
        points: check_result("grad q", grad_q)?,
        goal: check_result("grad goal", grad_goal)?,
    })
}

/// The gradients through [`exp_map`] for `grad_q` `(B, M, 4)`, with respect to `y` and the
/// goals as given.
pub fn exp_map_vjp<T: Real>(y: &[T], goal: &[T], grad_q: &[T]) -> Result<MapGradients<T>> {
    let (batch, per) = points_per_goal("y", y, 3, goal)?;
    check_finite("y", y)?;
    let unit_goal = unit_quaternions("goal", goal, batch, 1)?;
    check_array("grad_q", grad_q, 4 * batch * per, "(B, M, 4)")?;
    let (mut grad_y, mut grad_goal) = (vec![T::zero(); y.len()], vec![T::zero(); goal.len()]);
    for_each_trajectory(&mut grad_y, 3 * per, &mut grad_goal, 4, |b, gy, gg| {
        let g = quaternion_at(&unit_goal, b);
        let (to_e, mut to_goal) = (right(&g).transpose(), Vector4::zeros());
        for k in 0..per {
            let index = b * per + k;
            let (yi, gq) = (vector_at(y, index), quaternion_at(grad_q, index));
            let back = quaternion_jacobian(&yi).transpose() * (to_e * gq);
            gy[3 * k..3 * k + 3].copy_from_slice(back.as_slice());
            to_goal += left(&quaternion_of(&yi)).transpose() * gq;
        }
        let raw = through_normalisation(&quaternion_at(goal, b), &g, &to_goal);
        gg.copy_from_slice(raw.as_slice());
    });
    Ok(MapGradients {
        points: check_result("grad y", grad_y)?,
        goal: check_result("grad goal", grad_goal)?,
    })
}

/// Inputs of a batched orientation rollout.
#[derive(Clone, Copy)]
pub struct OrientationInput<'a, T> {
    /// Force samples in the tangent space, `(B, L, 3)`; the last does not enter the rollout.
    pub force: &'a [T],
    /// Start orientations, `(B, 4)`.
    pub q0: &'a [T],
    /// Goal orientations, `(B, 4)`.
    pub goal: &'a [T],
    /// Start scaled velocities of the rotation vector, `(B, 3)`; zero when absent.
    pub z0: Option<&'a [T]>,
    /// Per-axis multipliers of the force, `(B, 3)`; one when absent.
    pub scale: Option<&'a [T]>,
}

/// The checked and normalised starts and goals of an input, and its batch size.
struct Prepared<T> {
    batch: usize,
    q0: Vec<T>,
    goal: Vec<T>,
    y0: Vec<T>,
    zeros: Vec<T>,
}

impl<T: Real> Prepared<T> {
    fn endpoints(&self) -> Endpoints<'_, T> {
        Endpoints {
            y0: &self.y0,
            goal: &self.zeros,
        }
    }
}

impl<T: Real> OrientationInput<'_, T> {
    fn prepare(&self, config: &DmpConfig) -> Result<Prepared<T>> {
        check_tangent(config)?;
        let batch = batch_size("force", self.force, config.trajectory_len(), "(B, L, 3)")?;
        check_len("q0", self.q0, 4 * batch, "(B, 4)")?;
        prepare_endpoints(config, self.q0, self.goal)
    }

    fn tangent<'b>(&'b self, prepared: &'b Prepared<T>) -> RolloutInput<'b, T> {
        RolloutInput {
            force: self.force,
            y0: &prepared.y0,
            goal: &prepared.zeros,
            z0: self.z0,
            scale: self.scale,
        }
    }
}

/// Orientations `(B, L, 4)` and, on request, the scaled velocities `(B, L, 3)`: of the rotation
/// vector from the goal (`LogSpace`), or the scaled angular velocities (`Ude`).
#[derive(Debug, Clone, PartialEq)]
pub struct Orientations<T> {
    pub q: Vec<T>,
    pub z: Option<Vec<T>>,
}

/// The start velocities and scales of a batch, `(B, 3)` each (zero and one by default).
fn velocities_and_scales<T: Real>(
    z0: Option<&[T]>,
    scale: Option<&[T]>,
    batch: usize,
) -> Result<(Vec<T>, Vec<T>)> {
    let or = |name, values: Option<&[T]>, default: T| -> Result<Vec<T>> {
        match values {
            Some(v) => check_array(name, v, 3 * batch, "(B, 3)").map(|()| v.to_vec()),
            None => Ok(vec![default; 3 * batch]),
        }
    };
    Ok((or("z0", z0, T::zero())?, or("scale", scale, T::one())?))
}

/// Rolls out force sequences: in the log space of the goals, the position system's
/// semi-implicit Euler on `y = 2 log(q ⊗ conj(g))` towards `y = 0`; or Ude's recurrence.
pub fn rollout<T: Real>(
    config: &DmpConfig,
    formulation: Formulation,
    input: &OrientationInput<T>,
    with_z: bool,
) -> Result<Orientations<T>> {
    let prepared = input.prepare(config)?;
    let len = config.n_steps;
    match formulation {
        Formulation::LogSpace => {
            // the rollout of each trajectory's rotation vector, turned into quaternions
            // while its group is still in cache
            let goals: Vec<_> = (0..prepared.batch)
                .map(|b| right(&quaternion_at(&prepared.goal, b)))
                .collect();
            let tangent = input.tangent(&prepared);
            let (q, z) = rollout::rollout_mapped(config, &tangent, with_z, 4, |b, y, q| {
                for (sample, out) in y.chunks(3).zip(q.chunks_mut(4)) {
                    let e = quaternion_of(&Vector3::from_column_slice(sample));
                    out.copy_from_slice((goals[b] * e).as_slice());
                }
            })?;
            Ok(Orientations { q, z })
        }
        Formulation::Ude => {
            check_finite("force", input.force)?;
            let (z0, scale) = velocities_and_scales(input.z0, input.scale, prepared.batch)?;
            let gains = ude::Gains::new(config);
            let mut q = vec![T::zero(); 4 * len * prepared.batch];
            let mut eta = vec![T::zero(); 3 * len * prepared.batch];
            let finite = ResultCheck::default();
            for_each_trajectory(&mut q, 4 * len, &mut eta, 3 * len, |b, q, eta| {
                let force = &input.force[3 * len * b..3 * len * (b + 1)];
                let (q0, goal) = (
                    quaternion_at(&prepared.q0, b),
                    quaternion_at(&prepared.goal, b),
                );
                let (z0, scale) = (vector_at(&z0, b), vector_at(&scale, b));
                ude::rollout(&gains, force, &scale, &q0, &goal, &z0, q, eta);
                finite.record(q.iter().chain(eta.iter()));
            });
            let q = finite.result("q", q)?;
            Ok(Orientations {
                q,
                z: with_z.then_some(eta),
            })
        }
    }
}

/// The tangent force `(B, L, 3)` that makes [`rollout`] reproduce the orientations `q`
/// `(B, L, 4)`, for goals `(B, 4)` (default: the last sample) and start scaled velocities
/// `z0` `(B, 3)` (default: zero). The last sample repeats the one before it.
pub fn inverse_dynamics<T: Real>(
    config: &DmpConfig,
    formulation: Formulation,
    q: &[T],
    goal: Option<&[T]>,
    z0: Option<&[T]>,
) -> Result<Vec<T>> {
    check_tangent(config)?;
    let len = config.n_steps;
    let batch = batch_size("q", q, 4 * len, "(B, L, 4)")?;
    let q = unit_quaternions("q", q, batch * len, len)?;
    let goal = match goal {
        Some(goal) => unit_quaternions("goal", goal, batch, 1)?,
        None => last_samples(&q, len),
    };
    inverse_of_unit(config, formulation, &q, &goal, z0)
}

/// [`inverse_dynamics`] of tracks `q` `(B, L, 4)` and goals `(B, 4)` already checked and
/// normalised.
fn inverse_of_unit<T: Real>(
    config: &DmpConfig,
    formulation: Formulation,
    q: &[T],
    goal: &[T],
    z0: Option<&[T]>,
) -> Result<Vec<T>> {
    let len = config.n_steps;
    let batch = goal.len() / 4;
    match formulation {
        Formulation::LogSpace => {
            let y = tangent_of(q, goal, len);
            rollout::inverse_dynamics(config, &y, Some(&vec![T::zero(); 3 * batch]), z0)
        }
        Formulation::Ude => {
            let (z0, _) = velocities_and_scales(z0, None, batch)?;
            let gains = ude::Gains::new(config);
            let mut force = vec![T::zero(); 3 * len * batch];
            let finite = ResultCheck::default();
            for_each_chunk(&mut force, 3 * len, |b, force| {
                let track = &q[4 * len * b..4 * len * (b + 1)];
                let (goal, z0) = (quaternion_at(goal, b), vector_at(&z0, b));
                ude::inverse(&gains, track, &goal, &z0, force);
                finite.record(force.iter());
            });
            finite.result("force", force)
        }
    }
}

/// The last sample `(B, 4)` of each track of `q` `(B, L, 4)`.
fn last_samples<T: Real>(q: &[T], len: usize) -> Vec<T> {
    q.chunks(4 * len)
        .flat_map(|t| t[4 * (len - 1)..].to_vec())
        .collect()
}

/// Ridge least-squares weights `(B, 3, N)` of orientation tracks `q` `(B, L, 4)`: their
/// [`inverse_dynamics`] (goal the last sample, at rest at the start), fitted
/// ([`forcing::fit_force`]) in the frame of their start's rotation vector and zero.
pub fn fit_weights<T: Real>(
    basis: &ForcingBasis<T>,
    formulation: Formulation,
    q: &[T],
    regularization: f64,
) -> Result<Vec<T>> {
    let config = basis.config();
    check_tangent(config)?;
    let len = config.n_steps;
    let batch = batch_size("q", q, 4 * len, "(B, L, 4)")?;
    let q = unit_quaternions("q", q, batch * len, len)?;
    let (starts, goals): (Vec<T>, Vec<T>) = (
        q.chunks(4 * len).flat_map(|t| t[..4].to_vec()).collect(),
        last_samples(&q, len),
    );
    let force = inverse_of_unit(config, formulation, &q, &goals, None)?;
    let endpoints = Endpoints {
        y0: &tangent_of(&starts, &goals, 1),
        goal: &vec![T::zero(); 3 * batch],
    };
    forcing::fit_force(basis, &force, &endpoints, regularization, "q")
}

/// The forcing `(B, L, 3)` of weights `(B, 3, N)` for starts `q0` and goals `(B, 4)`: the
/// position forcing ([`forcing::forcing`]) from the start's rotation vector to zero.
pub fn forcing<T: Real>(
    basis: &ForcingBasis<T>,
    weights: &[T],
    q0: &[T],
    goal: &[T],
) -> Result<Vec<T>> {
    let prepared = prepare_endpoints(basis.config(), q0, goal)?;
    forcing::forcing(basis, weights, &prepared.endpoints())
}

/// Gradients of a loss through [`forcing`]: weights `(B, 3, N)`, q0 and goal `(B, 4)`.
#[derive(Debug, Clone, PartialEq)]
pub struct OrientationForcingGradients<T> {
    pub weights: Vec<T>,
    pub q0: Vec<T>,
    pub goal: Vec<T>,
}

/// The gradients through [`forcing`] for `grad_force` `(B, L, 3)`.
pub fn forcing_vjp<T: Real>(
    basis: &ForcingBasis<T>,
    weights: &[T],
    q0: &[T],
    goal: &[T],
    grad_force: &[T],
) -> Result<OrientationForcingGradients<T>> {
    let prepared = prepare_endpoints(basis.config(), q0, goal)?;
    let tangent = forcing::forcing_vjp(basis, weights, &prepared.endpoints(), grad_force)?;
    let mut grad_q0 = vec![T::zero(); 4 * prepared.batch];
    let mut grad_goal = vec![T::zero(); 4 * prepared.batch];
    for b in 0..prepared.batch {
        let (d_q0, d_goal) = start_gradients(q0, goal, &prepared, b, &tangent.y0, Vector4::zeros());
        grad_q0[4 * b..4 * b + 4].copy_from_slice(d_q0.as_slice());
        grad_goal[4 * b..4 * b + 4].copy_from_slice(d_goal.as_slice());
    }
    Ok(OrientationForcingGradients {
        weights: tangent.weights,
        q0: grad_q0,
        goal: grad_goal,
    })
}

/// Starts and goals `(B, 4)` checked and normalised, with the starts' rotation vectors.
fn prepare_endpoints<T: Real>(config: &DmpConfig, q0: &[T], goal: &[T]) -> Result<Prepared<T>> {
    check_tangent(config)?;
    let batch = batch_size("q0", q0, 4, "(B, 4)")?;
    let q0 = unit_quaternions("q0", q0, batch, 1)?;
    let goal = unit_quaternions("goal", goal, batch, 1)?;
    let y0 = tangent_of(&q0, &goal, 1);
    Ok(Prepared {
        batch,
        q0,
        goal,
        y0,
        zeros: vec![T::zero(); 3 * batch],
    })
}

/// Orientation states being executed step by step.
#[derive(Clone, Copy)]
pub struct OrientationStepInput<'a, T> {
    /// Orientations, `(B, 4)`.
    pub q: &'a [T],
    /// Scaled velocities of the rotation vector, `(B, 3)`.
    pub z: &'a [T],
    /// Index of the current sample of each trajectory, `(B,)`.
    pub k: &'a [u64],
    /// Force sequences, `(B, L, 3)`; zero force past sample `L - 2`.
    pub force: &'a [T],
    /// Goals, `(B, 4)`; they may change between calls.
    pub goal: &'a [T],
    /// Per-axis multipliers of the force, `(B, 3)`; one when absent.
    pub scale: Option<&'a [T]>,
}

/// The states after an orientation [`step`]: `q` `(B, 4)`, `z` `(B, 3)`, `k` `(B,)`.
#[derive(Debug, Clone, PartialEq)]
pub struct OrientationState<T> {
    pub q: Vec<T>,
    pub z: Vec<T>,
    pub k: Vec<u64>,
}

/// Advances every state by `n_steps` steps (closed-loop execution). In `LogSpace` the
/// rotation vector is taken from the goal of this call, so a goal that moves between calls
/// is followed; the scaled velocity `z` is kept as it is across such a move.
pub fn step<T: Real>(
    config: &DmpConfig,
    formulation: Formulation,
    input: &OrientationStepInput<T>,
    n_steps: u64,
) -> Result<OrientationState<T>> {
    check_tangent(config)?;
    let batch = batch_size("q", input.q, 4, "(B, 4)")?;
    let q = unit_quaternions("q", input.q, batch, 1)?;
    check_len("goal", input.goal, 4 * batch, "(B, 4)")?;
    let goal = unit_quaternions("goal", input.goal, batch, 1)?;
    if formulation == Formulation::LogSpace {
        let y = tangent_of(&q, &goal, 1);
        let zeros = vec![T::zero(); 3 * batch];
        let state = rollout::step(
            config,
            &StepInput {
                y: &y,
                z: input.z,
                k: input.k,
                force: input.force,
                goal: &zeros,
                scale: input.scale,
            },
            n_steps,
        )?;
        return Ok(OrientationState {
            q: orientations_of(&state.y, &goal, 1),
            z: state.z,
            k: state.k,
        });
    }
    let len = config.n_steps;
    check_array("z", input.z, 3 * batch, "(B, 3)")?;
    check_array("force", input.force, 3 * len * batch, "(B, L, 3)")?;
    let (_, scale) = velocities_and_scales(None, input.scale, batch)?;
    check_len("k", input.k, batch, "(B,)")?;
    check_step_counts(input.k, n_steps, 3 * batch)?;
    let gains = ude::Gains::new(config);
    let (mut q_out, mut z_out) = (q, input.z.to_vec());
    for_each_trajectory(&mut q_out, 4, &mut z_out, 3, |b, q, z| {
        let force = &input.force[3 * len * b..3 * len * (b + 1)];
        let (goal, scale) = (quaternion_at(&goal, b), vector_at(&scale, b));
        let (mut qk, mut zk) = (quaternion_at(q, 0), vector_at(z, 0));
        for k in input.k[b]..input.k[b] + n_steps {
            let f = match usize::try_from(k) {
                Ok(k) if k + 2 <= len => vector_at(force, k).component_mul(&scale),
                _ => Vector3::zeros(),
            };
            (qk, zk) = gains.step(&qk, &zk, &f, &goal);
        }
        q.copy_from_slice(qk.as_slice());
        z.copy_from_slice(zk.as_slice());
    });
    Ok(OrientationState {
        q: check_result("q", q_out)?,
        z: check_result("z", z_out)?,
        k: input.k.iter().map(|k| k + n_steps).collect(),
    })
}

/// The gradients of trajectory `b` with respect to its start and goal as given (`q0`,
/// `goal`, `(B, 4)`), from the one with respect to its start's rotation vector
/// `y0 = 2 log(q0 ⊗ conj(g))` (`grad_y0`, `(B, 3)`) and `grad_goal`, one with respect to its
/// normalised goal.
fn start_gradients<T: Real>(
    q0: &[T],
    goal: &[T],
    prepared: &Prepared<T>,
    b: usize,
    grad_y0: &[T],
    grad_goal: Vector4<T>,
) -> (Vector4<T>, Vector4<T>) {
    let (unit_q0, g) = (
        quaternion_at(&prepared.q0, b),
        quaternion_at(&prepared.goal, b),
    );
    let (to_q0, to_goal) = rotation_vector_vjp(&unit_q0, &g, &vector_at(grad_y0, b));
    (
        through_normalisation(&quaternion_at(q0, b), &unit_q0, &to_q0),
        through_normalisation(&quaternion_at(goal, b), &g, &(to_goal + grad_goal)),
    )
}

/// The gradients with respect to unit `q` and `g` of a loss whose gradient with respect to
/// `y = 2 log(q ⊗ conj(g))` is `grad_y`.
fn rotation_vector_vjp<T: Real>(
    q: &Vector4<T>,
    g: &Vector4<T>,
    grad_y: &Vector3<T>,
) -> (Vector4<T>, Vector4<T>) {
    let p = left(q) * conjugate(g);
    let back = rotation_vector_jacobian(&p).transpose() * grad_y;
    let to_q = right(&conjugate(g)).transpose() * back;
    (to_q, conjugate(&(left(q).transpose() * back)))
}

/// Gradients of a loss through [`rollout`]: force `(B, L, 3)`, q0 and goal `(B, 4)`, z0 and
/// scale `(B, 3)`.
#[derive(Debug, Clone, PartialEq)]
pub struct OrientationGradients<T> {
    pub force: Vec<T>,
    pub q0: Vec<T>,
    pub z0: Vec<T>,
    pub goal: Vec<T>,
    pub scale: Vec<T>,
}

/// The exact adjoint of [`rollout`], given the loss's gradients with respect to its
/// orientations `(B, L, 4)` and, optionally, its scaled velocities `(B, L, 3)`.
///
/// `LogSpace`: the rollout is run again for its rotation vectors; the loss's gradient goes
/// back through `exp(y / 2) ⊗ g` to them, through the position system's adjoint to the
/// force, `y0`, `z0` and the scale, and through `y0 = 2 log(q0 ⊗ conj(g))` to the start and
/// the goal. `Ude`: a reverse sweep of its recurrence ([`ude`]).
pub fn rollout_adjoint<T: Real>(
    config: &DmpConfig,
    formulation: Formulation,
    input: &OrientationInput<T>,
    grad_q: &[T],
    grad_z: Option<&[T]>,
) -> Result<OrientationGradients<T>> {
    let prepared = input.prepare(config)?;
    let (batch, len) = (prepared.batch, config.n_steps);
    check_array("grad_q", grad_q, 4 * len * batch, "(B, L, 4)")?;
    if let Some(gz) = grad_z {
        check_array("grad_z", gz, 3 * len * batch, "(B, L, 3)")?;
    }
    let gradients = match formulation {
        Formulation::LogSpace => log_space_adjoint(config, input, &prepared, grad_q, grad_z)?,
        Formulation::Ude => ude_adjoint(config, input, &prepared, grad_q, grad_z)?,
    };
    Ok(OrientationGradients {
        force: check_result("grad force", gradients.force)?,
        q0: check_result("grad q0", gradients.q0)?,
        z0: check_result("grad z0", gradients.z0)?,
        goal: check_result("grad goal", gradients.goal)?,
        scale: check_result("grad scale", gradients.scale)?,
    })
}

fn log_space_adjoint<T: Real>(
    config: &DmpConfig,
    input: &OrientationInput<T>,
    prepared: &Prepared<T>,
    grad_q: &[T],
    grad_z: Option<&[T]>,
) -> Result<OrientationGradients<T>> {
    let batch = prepared.batch;
    let y = rollout::rollout(config, &input.tangent(prepared), false)?.y;
    // grad_y (B, L, 3) and the (normalised) goal's gradient through the output map (B, 4)
    let MapGradients {
        points: grad_y,
        goal: mut grad_goal,
    } = exp_map_vjp(&y, &prepared.goal, grad_q)?;
    let tangent = rollout::rollout_adjoint(
        config,
        input.force,
        input.scale,
        &OutputGradients {
            y: &grad_y,
            z: grad_z,
        },
    )?;
    let mut grad_q0 = vec![T::zero(); 4 * batch];
    for b in 0..batch {
        let through_goal = quaternion_at(&grad_goal, b);
        let (q0, goal) =
            start_gradients(input.q0, input.goal, prepared, b, &tangent.y0, through_goal);
        grad_q0[4 * b..4 * b + 4].copy_from_slice(q0.as_slice());
        grad_goal[4 * b..4 * b + 4].copy_from_slice(goal.as_slice());
    }
    Ok(OrientationGradients {
        force: tangent.force,
        q0: grad_q0,
        z0: tangent.z0,
        goal: grad_goal,
        scale: tangent.scale,
    })
}

fn ude_adjoint<T: Real>(
    config: &DmpConfig,
    input: &OrientationInput<T>,
    prepared: &Prepared<T>,
    grad_q: &[T],
    grad_z: Option<&[T]>,
) -> Result<OrientationGradients<T>> {
    let (batch, len) = (prepared.batch, config.n_steps);
    check_finite("force", input.force)?;
    let (z0, scale) = velocities_and_scales(input.z0, input.scale, batch)?;
    let gains = ude::Gains::new(config);
    let mut grad_force = vec![T::zero(); 3 * len * batch];
    // per trajectory [d q0 (normalised) | d z0 | d goal (normalised) | d scale]
    let mut packed = vec![T::zero(); 14 * batch];
    for_each_trajectory(&mut grad_force, 3 * len, &mut packed, 14, |b, gf, out| {
        let trajectory = ude::AdjointInput {
            force: &input.force[3 * len * b..3 * len * (b + 1)],
            scale: vector_at(&scale, b),
            q0: quaternion_at(&prepared.q0, b),
            goal: quaternion_at(&prepared.goal, b),
            eta0: vector_at(&z0, b),
            grad_q: &grad_q[4 * len * b..4 * len * (b + 1)],
            grad_eta: grad_z.map(|g| &g[3 * len * b..3 * len * (b + 1)]),
        };
        let (q0, eta0, goal, scale) = ude::adjoint(&gains, &trajectory, gf);
        let q0 = through_normalisation(&quaternion_at(input.q0, b), &trajectory.q0, &q0);
        let goal = through_normalisation(&quaternion_at(input.goal, b), &trajectory.goal, &goal);
        for (at, part) in [
            (0, q0.as_slice()),
            (4, eta0.as_slice()),
            (7, goal.as_slice()),
            (11, scale.as_slice()),
        ] {
            out[at..at + part.len()].copy_from_slice(part);
        }
    });
    let column = |at: usize, width: usize| -> Vec<T> {
        packed
            .chunks(14)
            .flat_map(|p| p[at..at + width].to_vec())
            .collect()
    };
    Ok(OrientationGradients {
        q0: column(0, 4),
        z0: column(4, 3),
        goal: column(7, 4),
        scale: column(11, 3),
        force: grad_force,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(n_steps: usize) -> DmpConfig {
        DmpConfig {
            n_dims: 3,
            n_steps,
            ..DmpConfig::default()
        }
    }

    /// Values in [-1, 1) from a linear congruential generator.
    fn uniform(n: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect()
    }

    fn unit(n: usize, seed: u64) -> Vec<f64> {
        uniform(4 * n, seed)
            .chunks(4)
            .flat_map(|q| {
                Vector4::from_column_slice(q)
                    .normalize()
                    .as_slice()
                    .to_vec()
            })
            .collect()
    }

    /// The largest rotation angle between the orientations of `a` and `b` `(n, 4)`.
    fn largest_angle(a: &[f64], b: &[f64]) -> f64 {
        a.chunks(4)
            .zip(b.chunks(4))
            .map(|(a, b)| {
                let (a, b) = (Vector4::from_column_slice(a), Vector4::from_column_slice(b));
                rotation_vector(&(left(&a) * conjugate(&b))).norm()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn inverse_dynamics_reproduces_a_track_in_both_formulations() {
        let config = config(60);
        let len = config.n_steps;
        // a smooth track from a start 170 degrees from a goal to it, with a detour
        let axis = Vector3::new(1.0, 2.0, -0.5).normalize();
        let goal = unit(1, 4);
        let q: Vec<f64> = (0..len)
            .flat_map(|k| {
                let s = k as f64 / (len - 1) as f64;
                let angle = 170f64.to_radians() * (1.0 - s * s * (3.0 - 2.0 * s));
                let detour = Vector3::new(0.0, 0.3 * (1.0 - (6.0 * s).cos()), 0.0);
                let e = quaternion_of(&(axis * angle + detour));
                (right(&Vector4::from_column_slice(&goal)) * e)
                    .as_slice()
                    .to_vec()
            })
            .collect();
        for formulation in [Formulation::LogSpace, Formulation::Ude] {
            let force = inverse_dynamics(&config, formulation, &q, None, None).unwrap();
            let input = OrientationInput {
                force: &force,
                q0: &q[..4],
                goal: &q[4 * (len - 1)..],
                z0: None,
                scale: None,
            };
            let out = rollout(&config, formulation, &input, false).unwrap();
            let error = largest_angle(&out.q, &q);
            assert!(error < 1e-12, "{formulation:?}: {error}");
        }
    }

    /// The adjoint's gradients against central differences of `sum(c * q) + sum(d * z)`.
    #[test]
    fn the_adjoints_match_finite_differences() {
        let config = config(25);
        let (batch, len) = (2, config.n_steps);
        let force: Vec<f64> = uniform(3 * len * batch, 5)
            .iter()
            .map(|v| 10.0 * v)
            .collect();
        let (q0, goal) = (unit(batch, 6), unit(batch, 7));
        let z0 = uniform(3 * batch, 8);
        let scale: Vec<f64> = uniform(3 * batch, 9)
            .iter()
            .map(|v| 1.0 + 0.5 * v)
            .collect();
        let (c, d) = (uniform(4 * len * batch, 10), uniform(3 * len * batch, 11));
        for formulation in [Formulation::LogSpace, Formulation::Ude] {
            let loss = |arrays: [&[f64]; 5]| -> f64 {
                let input = OrientationInput {
                    force: arrays[0],
                    q0: arrays[1],
                    goal: arrays[2],
                    z0: Some(arrays[3]),
                    scale: Some(arrays[4]),
                };
                let out = rollout(&config, formulation, &input, true).unwrap();
                let z = out.z.unwrap();
                out.q.iter().zip(&c).map(|(a, b)| a * b).sum::<f64>()
                    + z.iter().zip(&d).map(|(a, b)| a * b).sum::<f64>()
            };
            let input = OrientationInput {
                force: &force,
                q0: &q0,
                goal: &goal,
                z0: Some(&z0),
                scale: Some(&scale),
            };
            let g = rollout_adjoint(&config, formulation, &input, &c, Some(&d)).unwrap();
            let arrays = [&force, &q0, &goal, &z0, &scale];
            let gradients = [&g.force, &g.q0, &g.goal, &g.z0, &g.scale];
            for (which, (values, gradient)) in arrays.iter().zip(gradients).enumerate() {
                for i in (0..values.len()).step_by(7) {
                    let h = 1e-6;
                    let shifted = |by: f64| {
                        let mut v = values.to_vec();
                        v[i] += by;
                        let mut all: Vec<&[f64]> = arrays.iter().map(|a| a.as_slice()).collect();
                        all[which] = &v;
                        loss([all[0], all[1], all[2], all[3], all[4]])
                    };
                    let numeric = (shifted(h) - shifted(-h)) / (2.0 * h);
                    let error = (numeric - gradient[i]).abs();
                    assert!(
                        error < 1e-6 * (1.0 + numeric.abs()),
                        "{formulation:?} input {which}[{i}]: {numeric} vs {}",
                        gradient[i]
                    );
                }
            }
        }
    }

    #[test]
    fn bad_quaternions_and_configurations_are_named() {
        let config = config(30);
        let force = vec![0.0; 90];
        let input = |q0: &'static [f64]| OrientationInput {
            force: &force,
            q0,
            goal: &[1.0, 0.0, 0.0, 0.0],
            z0: None,
            scale: None,
        };
        let run =
            |config: &DmpConfig, q0| rollout(config, Formulation::LogSpace, &input(q0), false);
        let zero = run(&config, &[0.0; 4]).unwrap_err().to_string();
        assert!(zero.contains("q0: quaternion 0 is zero"), "{zero}");
        let long = run(&config, &[2.0, 0.0, 0.0, 0.0]).unwrap_err().to_string();
        assert!(long.contains("has norm 2.00000"), "{long}");
        let nan = run(&config, &[f64::NAN, 0.0, 0.0, 0.0]).unwrap_err();
        assert_eq!(nan, DmpError::NonFinite { name: "q0" });
        let position = DmpConfig {
            n_dims: 2,
            ..config
        };
        let wrong = run(&position, &[1.0, 0.0, 0.0, 0.0]).unwrap_err();
        assert!(
            wrong.to_string().contains("must be 3 for orientations"),
            "{wrong}"
        );
        let unknown = "cayley".parse::<Formulation>().unwrap_err();
        assert!(unknown.to_string().contains("'log', 'ude'"), "{unknown}");
    }
}
