//! Forward integration, its exact inverse, closed-loop steps and the exact adjoint.
//!
//! All functions work on flat row-major batches: forces and positions `(B, L, d)`,
//! starts, goals, velocities and scales `(B, d)`. The batch size `B` is read from the length
//! of the main array and every other array is checked against it.

use crate::config::DmpConfig;
use crate::error::{check_array, check_finite, DmpError, Result};
use crate::parallel::for_each_trajectory;
use crate::{real, Real};

/// The constants of one Euler step: `z' = decay z + spring (g - y) + gain s f`, `y' = y + gain z'`.
#[derive(Clone, Copy)]
struct StepGains<T> {
    gain: T,
    decay: T,
    spring: T,
}

impl<T: Real> StepGains<T> {
    fn new(config: &DmpConfig) -> Self {
        let a = config.step_gain();
        StepGains {
            gain: real(a),
            decay: real(1.0 - a * config.alpha_z),
            spring: real(a * config.alpha_z * config.beta_z),
        }
    }
}

/// The number of items in `values` when each has `item_len` values; an error names the array.
pub(crate) fn batch_size<T>(
    name: &'static str,
    values: &[T],
    item_len: usize,
    shape: &str,
) -> Result<usize> {
    if item_len > 0 && values.len().is_multiple_of(item_len) {
        Ok(values.len() / item_len)
    } else {
        Err(DmpError::Shape {
            name,
            message: format!(
                "expected a multiple of {item_len} values (shape {shape}), got {}",
                values.len()
            ),
        })
    }
}

/// Checks an optional `(B, d)` array.
fn check_optional<T: Real>(
    name: &'static str,
    values: Option<&[T]>,
    expected: usize,
) -> Result<()> {
    values.map_or(Ok(()), |v| check_array(name, v, expected, "(B, d)"))
}

/// The `b`-th `(d,)` row of an optional `(B, d)` array, or `default` (a `(d,)` row).
#[inline]
fn row<'a, T>(values: Option<&'a [T]>, default: &'a [T], b: usize, d: usize) -> &'a [T] {
    values.map_or(default, |v| &v[b * d..(b + 1) * d])
}

/// Inputs of a batched rollout.
#[derive(Clone, Copy)]
pub struct RolloutInput<'a, T> {
    /// Force samples, `(B, L, d)`; the last sample does not enter the rollout.
    pub force: &'a [T],
    /// Start positions, `(B, d)`.
    pub y0: &'a [T],
    /// Goals (attractors), `(B, d)`.
    pub goal: &'a [T],
    /// Start scaled velocities `tau dy/dt`, `(B, d)`; zero when absent.
    pub z0: Option<&'a [T]>,
    /// Per-dimension multipliers of the force, `(B, d)`; one when absent.
    pub scale: Option<&'a [T]>,
}

impl<T: Real> RolloutInput<'_, T> {
    /// Checks every array against the batch size of `force`; returns that batch size.
    fn validate(&self, config: &DmpConfig) -> Result<usize> {
        let batch = batch_size("force", self.force, config.trajectory_len(), "(B, L, d)")?;
        check_finite("force", self.force)?;
        let rows = batch * config.n_dims;
        check_array("y0", self.y0, rows, "(B, d)")?;
        check_array("goal", self.goal, rows, "(B, d)")?;
        check_optional("z0", self.z0, rows)?;
        check_optional("scale", self.scale, rows)?;
        Ok(batch)
    }
}

/// Positions `(B, L, d)` and, on request, scaled velocities `z = tau dy/dt`, `(B, L, d)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectories<T> {
    pub y: Vec<T>,
    pub z: Option<Vec<T>>,
}

/// One trajectory's arrays for [`integrate`]: rows of width `d`, of which a kernel works on
/// the columns `first..first + D`.
struct Lanes<'a, T> {
    force: &'a [T],
    y0: &'a [T],
    z0: &'a [T],
    goal: &'a [T],
    scale: &'a [T],
}

/// Integrates the columns `first..first + D` of one trajectory with its state in
/// registers. `y` is `(L, d)`; `z` is `(L, d)` when requested.
#[inline(always)]
fn integrate_lanes<T: Real, const D: usize>(
    gains: StepGains<T>,
    input: &Lanes<T>,
    first: usize,
    y: &mut [T],
    mut z: Option<&mut [T]>,
) {
    let d = input.y0.len();
    let lane = |v: &[T]| -> [T; D] { std::array::from_fn(|j| v[first + j]) };
    let (mut yk, mut zk, goal) = (lane(input.y0), lane(input.z0), lane(input.goal));
    let force_gain = lane(input.scale).map(|s| gains.gain * s);
    let store = |out: &mut [T], k: usize, v: &[T; D]| {
        out[k * d + first..k * d + first + D].copy_from_slice(v)
    };
    store(y, 0, &yk);
    if let Some(z) = z.as_deref_mut() {
        store(z, 0, &zk);
    }
    let steps = y.len() / d;
    for k in 0..steps - 1 {
        let f = &input.force[k * d + first..k * d + first + D];
        for j in 0..D {
            zk[j] = gains.decay * zk[j] + gains.spring * (goal[j] - yk[j]) + force_gain[j] * f[j];
            yk[j] += gains.gain * zk[j];
        }
        store(y, k + 1, &yk);
        if let Some(z) = z.as_deref_mut() {
            store(z, k + 1, &zk);
        }
    }
}

/// Integrates one trajectory `(L, d)`, two dimensions at a time.
#[inline]
fn integrate<T: Real>(gains: StepGains<T>, input: &Lanes<T>, y: &mut [T], mut z: Option<&mut [T]>) {
    let d = input.y0.len();
    for first in (0..d).step_by(2) {
        if first + 2 <= d {
            integrate_lanes::<T, 2>(gains, input, first, y, z.as_deref_mut());
        } else {
            integrate_lanes::<T, 1>(gains, input, first, y, z.as_deref_mut());
        }
    }
}

/// Rolls out a batch of force sequences (semi-implicit Euler of `docs/dynamics.md`).
pub fn rollout<T: Real>(
    config: &DmpConfig,
    input: &RolloutInput<T>,
    with_z: bool,
) -> Result<Trajectories<T>> {
    config.validate()?;
    let batch = input.validate(config)?;
    let (d, len) = (config.n_dims, config.trajectory_len());
    let gains = StepGains::new(config);
    let (zeros, ones) = (vec![T::zero(); d], vec![T::one(); d]);
    let mut y = vec![T::zero(); batch * len];
    let lanes = |b: usize| Lanes {
        force: &input.force[b * len..(b + 1) * len],
        y0: &input.y0[b * d..(b + 1) * d],
        z0: row(input.z0, &zeros, b, d),
        goal: &input.goal[b * d..(b + 1) * d],
        scale: row(input.scale, &ones, b, d),
    };
    let mut z = vec![T::zero(); if with_z { batch * len } else { batch }];
    let z_len = if with_z { len } else { 1 };
    for_each_trajectory(&mut y, len, &mut z, z_len, |b, y_b, z_b| {
        integrate(gains, &lanes(b), y_b, with_z.then_some(z_b));
    });
    Ok(Trajectories {
        y,
        z: with_z.then_some(z),
    })
}

/// The force `(B, L, d)` that makes [`rollout`] reproduce the positions `y` `(B, L, d)`
/// exactly, for goals `goal` `(B, d)` (default: the last sample) and start scaled
/// velocities `z0` `(B, d)` (default: zero). The last sample repeats the one before it.
pub fn inverse_dynamics<T: Real>(
    config: &DmpConfig,
    y: &[T],
    goal: Option<&[T]>,
    z0: Option<&[T]>,
) -> Result<Vec<T>> {
    config.validate()?;
    let (d, len) = (config.n_dims, config.trajectory_len());
    let batch = batch_size("y", y, len, "(B, L, d)")?;
    check_finite("y", y)?;
    check_optional("goal", goal, batch * d)?;
    check_optional("z0", z0, batch * d)?;
    let a: T = real(config.step_gain());
    let (alpha, beta): (T, T) = (real(config.alpha_z), real(config.beta_z));
    let zeros = vec![T::zero(); d];
    let mut force = vec![T::zero(); batch * len];
    // A per-trajectory (d,) buffer holding the scaled velocity of the current sample.
    let mut z_now = vec![T::zero(); batch * d];
    for_each_trajectory(&mut force, len, &mut z_now, d, |b, f, z| {
        let y = &y[b * len..(b + 1) * len];
        let last = &y[len - d..];
        let g = goal.map_or(last, |g| &g[b * d..(b + 1) * d]);
        z.copy_from_slice(row(z0, &zeros, b, d));
        for k in 0..config.n_steps - 1 {
            for j in 0..d {
                let (now, next) = (k * d + j, (k + 1) * d + j);
                let z_next = (y[next] - y[now]) / a;
                f[now] = (z_next - z[j]) / a - alpha * (beta * (g[j] - y[now]) - z[j]);
                z[j] = z_next;
            }
        }
        let (end, before) = (len - d, len - 2 * d);
        f.copy_within(before..end, end);
    });
    Ok(force)
}

/// States of a batch being executed step by step.
#[derive(Clone, Copy)]
pub struct StepInput<'a, T> {
    /// Positions, `(B, d)`.
    pub y: &'a [T],
    /// Scaled velocities `tau dy/dt`, `(B, d)`.
    pub z: &'a [T],
    /// Index of the current sample of each trajectory, `(B,)`.
    pub k: &'a [u64],
    /// Force sequences, `(B, L, d)`; zero force is used past sample `L - 2`.
    pub force: &'a [T],
    /// Goals, `(B, d)`; they may change between calls.
    pub goal: &'a [T],
    /// Per-dimension multipliers of the force, `(B, d)`; one when absent.
    pub scale: Option<&'a [T]>,
}

/// The states after a [`step`]: positions and scaled velocities `(B, d)`, indices `(B,)`.
#[derive(Debug, Clone, PartialEq)]
pub struct StepState<T> {
    pub y: Vec<T>,
    pub z: Vec<T>,
    pub k: Vec<u64>,
}

/// Advances every state by `n_steps` steps of the recurrence (closed-loop execution).
pub fn step<T: Real>(
    config: &DmpConfig,
    input: &StepInput<T>,
    n_steps: u64,
) -> Result<StepState<T>> {
    config.validate()?;
    let (d, len) = (config.n_dims, config.trajectory_len());
    let batch = batch_size("y", input.y, d, "(B, d)")?;
    check_finite("y", input.y)?;
    check_array("z", input.z, batch * d, "(B, d)")?;
    check_array("force", input.force, batch * len, "(B, L, d)")?;
    check_array("goal", input.goal, batch * d, "(B, d)")?;
    check_optional("scale", input.scale, batch * d)?;
    if input.k.len() != batch {
        return Err(DmpError::Shape {
            name: "k",
            message: format!(
                "expected {batch} step indices (shape (B,)), got {}",
                input.k.len()
            ),
        });
    }
    let gains = StepGains::<T>::new(config);
    let ones = vec![T::one(); d];
    let last_force = (config.n_steps - 2) as u64;
    let mut y = input.y.to_vec();
    let mut z = input.z.to_vec();
    for_each_trajectory(&mut y, d, &mut z, d, |b, y, z| {
        let force = &input.force[b * len..(b + 1) * len];
        let goal = &input.goal[b * d..(b + 1) * d];
        let scale = row(input.scale, &ones, b, d);
        for k in input.k[b]..input.k[b].saturating_add(n_steps) {
            for j in 0..d {
                let f = if k <= last_force {
                    scale[j] * force[k as usize * d + j]
                } else {
                    T::zero()
                };
                z[j] = gains.decay * z[j] + gains.spring * (goal[j] - y[j]) + gains.gain * f;
                y[j] += gains.gain * z[j];
            }
        }
    });
    let k = input.k.iter().map(|k| k.saturating_add(n_steps)).collect();
    Ok(StepState { y, z, k })
}

/// Gradients of a loss through [`rollout`]: force `(B, L, d)`; y0, z0, goal, scale `(B, d)`.
#[derive(Debug, Clone, PartialEq)]
pub struct RolloutGradients<T> {
    pub force: Vec<T>,
    pub y0: Vec<T>,
    pub z0: Vec<T>,
    pub goal: Vec<T>,
    pub scale: Vec<T>,
}

/// Incoming gradients of the adjoint: with respect to the positions `(B, L, d)` and,
/// optionally, the scaled velocities `(B, L, d)` of the rollout.
#[derive(Clone, Copy)]
pub struct OutputGradients<'a, T> {
    pub y: &'a [T],
    pub z: Option<&'a [T]>,
}

/// The exact discrete adjoint of [`rollout`]: one reverse sweep per trajectory.
///
/// The system is linear, so the sweep needs only the force and the scale, not the states.
pub fn rollout_adjoint<T: Real>(
    config: &DmpConfig,
    force: &[T],
    scale: Option<&[T]>,
    grad: &OutputGradients<T>,
) -> Result<RolloutGradients<T>> {
    config.validate()?;
    let (d, len) = (config.n_dims, config.trajectory_len());
    let batch = batch_size("force", force, len, "(B, L, d)")?;
    check_finite("force", force)?;
    check_optional("scale", scale, batch * d)?;
    check_array("grad_y", grad.y, batch * len, "(B, L, d)")?;
    if let Some(gz) = grad.z {
        check_array("grad_z", gz, batch * len, "(B, L, d)")?;
    }
    let gains = StepGains::<T>::new(config);
    let ones = vec![T::one(); d];
    let mut grad_force = vec![T::zero(); batch * len];
    // Per trajectory: [lambda_y -> d y0 | lambda_z -> d z0 | d goal | d scale], 4 x (d,).
    let mut packed = vec![T::zero(); batch * 4 * d];
    for_each_trajectory(&mut grad_force, len, &mut packed, 4 * d, |b, gf, out| {
        let f = &force[b * len..(b + 1) * len];
        let gy = &grad.y[b * len..(b + 1) * len];
        let gz = grad.z.map(|gz| &gz[b * len..(b + 1) * len]);
        let s = row(scale, &ones, b, d);
        let (lam_y, rest) = out.split_at_mut(d);
        let (lam_z, rest) = rest.split_at_mut(d);
        let (g_goal, g_scale) = rest.split_at_mut(d);
        let last = len - d;
        for j in 0..d {
            lam_y[j] = gy[last + j];
            lam_z[j] = gz.map_or(T::zero(), |gz| gz[last + j]) + gains.gain * lam_y[j];
        }
        for k in (0..config.n_steps - 1).rev() {
            for j in 0..d {
                let i = k * d + j;
                let lz_next = lam_z[j];
                gf[i] = gains.gain * s[j] * lz_next;
                g_goal[j] += gains.spring * lz_next;
                g_scale[j] += gains.gain * f[i] * lz_next;
                lam_y[j] += gy[i] - gains.spring * lz_next;
                let through_y = if k > 0 {
                    gains.gain * lam_y[j]
                } else {
                    T::zero()
                };
                lam_z[j] = gz.map_or(T::zero(), |gz| gz[i]) + gains.decay * lz_next + through_y;
            }
        }
    });
    let column = |c: usize| -> Vec<T> {
        packed
            .chunks(4 * d)
            .flat_map(|p| p[c * d..(c + 1) * d].iter().copied())
            .collect()
    };
    Ok(RolloutGradients {
        y0: column(0),
        z0: column(1),
        goal: column(2),
        scale: column(3),
        force: grad_force,
    })
}
