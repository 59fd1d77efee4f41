//! Forward integration, its exact inverse, closed-loop steps and the exact adjoint.
//!
//! All functions work on flat row-major batches: forces and positions `(B, L, d)`,
//! starts, goals, velocities and scales `(B, d)`. The batch size `B` is read from the length
//! of the main array and every other array is checked against it.

use crate::config::DmpConfig;
use crate::error::{check_array, check_finite, check_result, DmpError, Result, ResultCheck};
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

/// Rows `first..first + count` (`(count, d)`) of an optional `(B, d)` array, or the first
/// `count` rows of `default`.
#[inline]
fn rows<'a, T>(
    values: Option<&'a [T]>,
    default: &'a [T],
    first: usize,
    count: usize,
    d: usize,
) -> &'a [T] {
    match values {
        Some(v) => &v[first * d..(first + count) * d],
        None => &default[..count * d],
    }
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

/// Trajectories integrated together so that their independent recurrences overlap in the
/// processor: the latency of one step, not its arithmetic, bounds a single trajectory.
const GROUP: usize = 8;

/// The arrays of a group of `c` trajectories for [`integrate`]: force `(c, L, d)`, the
/// others `(c, d)`. Lane `l` is dimension `l % d` of trajectory `l / d`.
struct Lanes<'a, T> {
    dims: usize,
    force: &'a [T],
    y0: &'a [T],
    z0: &'a [T],
    goal: &'a [T],
    scale: &'a [T],
}

/// Integrates the lanes `first..first + N` of a group with their states in registers.
/// `y` is `(c, L, d)`; `z` is `(c, L, d)` when requested.
#[inline(always)]
fn integrate_lanes<T: Real, const N: usize>(
    gains: StepGains<T>,
    input: &Lanes<T>,
    first: usize,
    y: &mut [T],
    mut z: Option<&mut [T]>,
) {
    let d = input.dims;
    let len = input.force.len() / (input.y0.len() / d);
    let offset: [usize; N] = std::array::from_fn(|i| (first + i) / d * len + (first + i) % d);
    let lane = |v: &[T]| -> [T; N] { std::array::from_fn(|i| v[first + i]) };
    let (mut yk, mut zk, goal) = (lane(input.y0), lane(input.z0), lane(input.goal));
    let force_gain = lane(input.scale).map(|s| gains.gain * s);
    for i in 0..N {
        y[offset[i]] = yk[i];
        if let Some(z) = z.as_deref_mut() {
            z[offset[i]] = zk[i];
        }
    }
    for k in 0..len / d - 1 {
        for i in 0..N {
            let at = offset[i] + k * d;
            zk[i] = gains.decay * zk[i]
                + gains.spring * (goal[i] - yk[i])
                + force_gain[i] * input.force[at];
            yk[i] += gains.gain * zk[i];
            y[at + d] = yk[i];
            if let Some(z) = z.as_deref_mut() {
                z[at + d] = zk[i];
            }
        }
    }
}

/// A kernel over blocks of `N` lanes of a trajectory group, `N` known at compile time so
/// that a block's states stay in registers.
trait LaneKernel {
    fn run<const N: usize>(&mut self, first: usize);
}

/// Runs `kernel` over `lanes` lanes in blocks of eight, four, two or one.
fn in_lane_blocks(lanes: usize, kernel: &mut impl LaneKernel) {
    let mut first = 0;
    while first < lanes {
        let width = match lanes - first {
            8.. => 8,
            4..=7 => 4,
            2..=3 => 2,
            _ => 1,
        };
        match width {
            8 => kernel.run::<8>(first),
            4 => kernel.run::<4>(first),
            2 => kernel.run::<2>(first),
            _ => kernel.run::<1>(first),
        }
        first += width;
    }
}

/// The forward kernel of a group: inputs, gains and the outputs `y` (and `z`) `(c, L, d)`.
struct Forward<'a, 'b, T> {
    gains: StepGains<T>,
    input: &'b Lanes<'a, T>,
    y: &'b mut [T],
    z: Option<&'b mut [T]>,
}

impl<T: Real> LaneKernel for Forward<'_, '_, T> {
    fn run<const N: usize>(&mut self, first: usize) {
        integrate_lanes::<T, N>(self.gains, self.input, first, self.y, self.z.as_deref_mut());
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
    let group = Group::new(config, input);
    let mut y = vec![T::zero(); batch * len];
    let (mut z, z_len) = velocities(batch, len, with_z);
    for_each_trajectory(&mut y, GROUP * len, &mut z, z_len, |index, y_g, z_g| {
        group.integrate(index, y_g, with_z.then_some(z_g));
    });
    // A value that is not finite stays so through every later step (infinities and NaN
    // propagate through the sums and products of an update; 0 * inf is NaN), so the last
    // sample of each trajectory tells for all of its samples, without a pass over them.
    let ends = y.chunks(len).flat_map(|t| &t[len - d..]).copied().collect();
    check_result("y", ends)?;
    Ok(Trajectories {
        y,
        z: with_z.then_some(z),
    })
}

/// The rollout of `input` with each trajectory's positions `(L, d)` turned by
/// `map(b, positions, out)` into `width` values per sample (`b` the trajectory), while its
/// group is in cache; the positions are not kept. Returns the mapped samples
/// `(B, L, width)` and, with `with_z`, the scaled velocities `(B, L, d)`. The map must keep
/// finite values finite, and infinite or NaN ones so in the last sample (the check of
/// [`rollout`] reads the last sample alone).
pub(crate) fn rollout_mapped<T: Real>(
    config: &DmpConfig,
    input: &RolloutInput<T>,
    with_z: bool,
    width: usize,
    map: impl Fn(usize, &[T], &mut [T]) + Send + Sync,
) -> Result<(Vec<T>, Option<Vec<T>>)> {
    config.validate()?;
    let batch = input.validate(config)?;
    let (n, len) = (config.n_steps, config.trajectory_len());
    let group = Group::new(config, input);
    let mut out = vec![T::zero(); batch * n * width];
    let (mut z, z_len) = velocities(batch, len, with_z);
    for_each_trajectory(
        &mut out,
        GROUP * n * width,
        &mut z,
        z_len,
        |index, out_g, z_g| {
            let mut y_g = vec![T::zero(); out_g.len() / width * config.n_dims];
            group.integrate(index, &mut y_g, with_z.then_some(z_g));
            let trajectories = y_g.chunks(len).zip(out_g.chunks_mut(n * width));
            for (i, (y, out)) in trajectories.enumerate() {
                map(index * GROUP + i, y, out);
            }
        },
    );
    let ends = out
        .chunks(n * width)
        .flat_map(|t| &t[(n - 1) * width..])
        .copied()
        .collect();
    check_result("y", ends)?;
    Ok((out, with_z.then_some(z)))
}

/// The scaled-velocity buffer of a rollout and its chunk per group: `(B, L, d)` with
/// `with_z`, else one unused value per group.
fn velocities<T: Real>(batch: usize, len: usize, with_z: bool) -> (Vec<T>, usize) {
    if with_z {
        (vec![T::zero(); batch * len], GROUP * len)
    } else {
        (vec![T::zero(); batch.div_ceil(GROUP)], 1)
    }
}

/// A rollout's inputs and gains, integrated a group of [`GROUP`] trajectories at a time.
struct Group<'a, T> {
    gains: StepGains<T>,
    input: &'a RolloutInput<'a, T>,
    dims: usize,
    len: usize,
    zeros: Vec<T>,
    ones: Vec<T>,
}

impl<'a, T: Real> Group<'a, T> {
    fn new(config: &DmpConfig, input: &'a RolloutInput<'a, T>) -> Self {
        let d = config.n_dims;
        Group {
            gains: StepGains::new(config),
            input,
            dims: d,
            len: config.trajectory_len(),
            zeros: vec![T::zero(); GROUP * d],
            ones: vec![T::one(); GROUP * d],
        }
    }

    /// Integrates group `index` into `y` (and `z`), `(c, L, d)` for its `c` trajectories.
    fn integrate(&self, index: usize, y: &mut [T], z: Option<&mut [T]>) {
        let (d, len, input) = (self.dims, self.len, self.input);
        let (first, count) = (index * GROUP, y.len() / len);
        let lanes = Lanes {
            dims: d,
            force: &input.force[first * len..(first + count) * len],
            y0: &input.y0[first * d..(first + count) * d],
            z0: rows(input.z0, &self.zeros, first, count, d),
            goal: &input.goal[first * d..(first + count) * d],
            scale: rows(input.scale, &self.ones, first, count, d),
        };
        let mut kernel = Forward {
            gains: self.gains,
            input: &lanes,
            y,
            z,
        };
        in_lane_blocks(count * d, &mut kernel);
    }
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
    let finite = ResultCheck::default();
    for_each_trajectory(&mut force, len, &mut z_now, d, |b, f, z| {
        let y = &y[b * len..(b + 1) * len];
        let last = &y[len - d..];
        let g = goal.map_or(last, |g| &g[b * d..(b + 1) * d]);
        z.copy_from_slice(rows(z0, &zeros, b, 1, d));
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
        finite.record(f.iter());
    });
    finite.result("force", force)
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

/// The most state updates (`n_steps * B * d`) one [`step`] call may run: about a second,
/// since a call cannot be interrupted.
pub const MAX_STEP_UPDATES: u64 = 1_000_000_000;

/// The largest sample index a state may reach (`i64::MAX`, so that indices convert to int64).
pub const MAX_STEP_INDEX: u64 = i64::MAX as u64;

/// Checks `n_steps` against [`MAX_STEP_UPDATES`] and every `k + n_steps` against
/// [`MAX_STEP_INDEX`].
pub(crate) fn check_step_counts(k: &[u64], n_steps: u64, lanes: usize) -> Result<()> {
    let limit = MAX_STEP_UPDATES / (lanes.max(1) as u64);
    if n_steps > limit {
        return Err(DmpError::OutOfRange {
            name: "n_steps",
            message: format!(
                "at most {limit} steps per call for {lanes} states x dimensions \
                 ({MAX_STEP_UPDATES} updates), got {n_steps}; call step repeatedly"
            ),
        });
    }
    match k.iter().position(|&k| k > MAX_STEP_INDEX - n_steps) {
        None => Ok(()),
        Some(b) => Err(DmpError::OutOfRange {
            name: "k",
            message: format!(
                "k[{b}] = {} plus n_steps = {n_steps} exceeds the largest index {MAX_STEP_INDEX}",
                k[b]
            ),
        }),
    }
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
    check_step_counts(input.k, n_steps, batch * d)?;
    let gains = StepGains::<T>::new(config);
    let ones = vec![T::one(); d];
    let last_force = (config.n_steps - 2) as u64;
    let mut y = input.y.to_vec();
    let mut z = input.z.to_vec();
    for_each_trajectory(&mut y, d, &mut z, d, |b, y, z| {
        let force = &input.force[b * len..(b + 1) * len];
        let goal = &input.goal[b * d..(b + 1) * d];
        let scale = rows(input.scale, &ones, b, 1, d);
        for k in input.k[b]..input.k[b] + n_steps {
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
    let k = input.k.iter().map(|k| k + n_steps).collect();
    Ok(StepState {
        y: check_result("y", y)?,
        z: check_result("z", z)?,
        k,
    })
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

/// A group of `c` trajectories for [`adjoint_lanes`]: force, grad_y, grad_z `(c, L, d)`,
/// scale `(c, d)`; the outputs grad_force `(c, L, d)` and `[d y0 | d z0 | d goal | d scale]`
/// `(c, 4, d)`. Lane `l` is dimension `l % d` of trajectory `l / d`.
struct Backward<'a, 'b, T> {
    gains: StepGains<T>,
    dims: usize,
    force: &'a [T],
    scale: &'a [T],
    grad_y: &'a [T],
    grad_z: Option<&'a [T]>,
    grad_force: &'b mut [T],
    packed: &'b mut [T],
}

impl<T: Real> LaneKernel for Backward<'_, '_, T> {
    fn run<const N: usize>(&mut self, first: usize) {
        adjoint_lanes::<T, N>(self, first);
    }
}

/// The reverse sweep of `docs/dynamics.md` over the lanes `first..first + N` of a group.
#[inline(always)]
fn adjoint_lanes<T: Real, const N: usize>(sweep: &mut Backward<T>, first: usize) {
    let (gains, d) = (sweep.gains, sweep.dims);
    let len = sweep.force.len() / (sweep.scale.len() / d);
    let offset: [usize; N] = std::array::from_fn(|i| (first + i) / d * len + (first + i) % d);
    let at = |v: &[T], k: usize| -> [T; N] { std::array::from_fn(|i| v[offset[i] + k * d]) };
    let grad_z = |k: usize| sweep.grad_z.map_or([T::zero(); N], |gz| at(gz, k));
    let last = len / d - 1;
    let force_gain: [T; N] = std::array::from_fn(|i| gains.gain * sweep.scale[first + i]);
    let mut lam_y = at(sweep.grad_y, last);
    let mut lam_z = grad_z(last);
    for i in 0..N {
        lam_z[i] += gains.gain * lam_y[i];
    }
    let (mut g_goal, mut g_scale) = ([T::zero(); N], [T::zero(); N]);
    for k in (0..last).rev() {
        let (f, gy, gz) = (at(sweep.force, k), at(sweep.grad_y, k), grad_z(k));
        let through_y = if k > 0 { gains.gain } else { T::zero() };
        for i in 0..N {
            sweep.grad_force[offset[i] + k * d] = force_gain[i] * lam_z[i];
            g_goal[i] += gains.spring * lam_z[i];
            g_scale[i] += gains.gain * f[i] * lam_z[i];
            lam_y[i] += gy[i] - gains.spring * lam_z[i];
            lam_z[i] = gz[i] + gains.decay * lam_z[i] + through_y * lam_y[i];
        }
    }
    for i in 0..N {
        let (t, j) = ((first + i) / d, (first + i) % d);
        for (c, values) in [lam_y, lam_z, g_goal, g_scale].iter().enumerate() {
            sweep.packed[t * 4 * d + c * d + j] = values[i];
        }
    }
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
    let mut grad_force = vec![T::zero(); batch * len];
    // Per trajectory: [lambda_y -> d y0 | lambda_z -> d z0 | d goal | d scale], 4 x (d,).
    let mut packed = vec![T::zero(); batch * 4 * d];
    let ones = vec![T::one(); GROUP * d];
    let finite = ResultCheck::default();
    for_each_trajectory(
        &mut grad_force,
        GROUP * len,
        &mut packed,
        GROUP * 4 * d,
        |group, gf, out| {
            let (first, count) = (group * GROUP, gf.len() / len);
            let span = first * len..(first + count) * len;
            let mut kernel = Backward {
                gains,
                dims: d,
                force: &force[span.clone()],
                scale: rows(scale, &ones, first, count, d),
                grad_y: &grad.y[span.clone()],
                grad_z: grad.z.map(|gz| &gz[span.clone()]),
                grad_force: gf,
                packed: out,
            };
            in_lane_blocks(count * d, &mut kernel);
            finite.record(kernel.grad_force.iter());
        },
    );
    let column = |c: usize| -> Vec<T> {
        packed
            .chunks(4 * d)
            .flat_map(|p| p[c * d..(c + 1) * d].iter().copied())
            .collect()
    };
    Ok(RolloutGradients {
        y0: check_result("grad y0", column(0))?,
        z0: check_result("grad z0", column(1))?,
        goal: check_result("grad goal", column(2))?,
        scale: check_result("grad scale", column(3))?,
        force: finite.result("grad force", grad_force)?,
    })
}
