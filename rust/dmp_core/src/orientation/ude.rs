//! Ude et al.'s orientation DMP (ICRA 2014), for comparison with the log-space system.
//!
//! The state is the orientation `q` and the scaled angular velocity `eta` (world frame);
//! with `a = dt / tau`, one semi-implicit Euler step is
//!
//! ```text
//! eta[k+1] = eta[k] + a (alpha_z (beta_z 2 log(g ⊗ conj(q[k])) - eta[k]) + s f[k])
//! q[k+1]   = exp(a eta[k+1] / 2) ⊗ q[k]
//! ```
//!
//! Its exact inverse reads `a eta[k+1] = 2 log(q[k+1] ⊗ conj(q[k]))` off the track (steps
//! below half a turn), its adjoint sweeps the recurrence backwards through the derivatives
//! of both maps. Every kernel here runs one trajectory.

use nalgebra::{Vector3, Vector4};

use super::quaternion::{
    conjugate, left, quaternion_at, quaternion_jacobian, quaternion_of, right, rotation_vector,
    rotation_vector_jacobian, vector_at,
};
use crate::config::DmpConfig;
use crate::{real, Real};

/// The constants of one step: `eta' = decay eta + spring e + gain s f`, `q' = exp(gain eta' / 2) q`.
#[derive(Clone, Copy)]
pub(super) struct Gains<T> {
    gain: T,
    decay: T,
    spring: T,
    alpha_z: T,
    beta_z: T,
}

impl<T: Real> Gains<T> {
    pub(super) fn new(config: &DmpConfig) -> Self {
        let a = config.step_gain();
        Gains {
            gain: real(a),
            decay: real(1.0 - a * config.alpha_z),
            spring: real(a * config.alpha_z * config.beta_z),
            alpha_z: real(config.alpha_z),
            beta_z: real(config.beta_z),
        }
    }

    /// One step from `(q, eta)` under the scaled force `f` (`s f`) towards `goal`.
    pub(super) fn step(
        &self,
        q: &Vector4<T>,
        eta: &Vector3<T>,
        f: &Vector3<T>,
        goal: &Vector4<T>,
    ) -> (Vector4<T>, Vector3<T>) {
        let error = rotation_vector(&(left(goal) * conjugate(q)));
        let eta = eta * self.decay + error * self.spring + f * self.gain;
        (left(&quaternion_of(&(eta * self.gain))) * q, eta)
    }
}

/// The scaled force `s f` of sample `k`.
fn scaled<T: Real>(force: &[T], k: usize, scale: &Vector3<T>) -> Vector3<T> {
    vector_at(force, k).component_mul(scale)
}

/// Rolls out one trajectory: force `(L, 3)`, scale, start and goal; writes `q` `(L, 4)` and
/// `eta` `(L, 3)`.
#[allow(clippy::too_many_arguments)]
pub(super) fn rollout<T: Real>(
    gains: &Gains<T>,
    force: &[T],
    scale: &Vector3<T>,
    q0: &Vector4<T>,
    goal: &Vector4<T>,
    eta0: &Vector3<T>,
    q: &mut [T],
    eta: &mut [T],
) {
    let (mut qk, mut ek) = (*q0, *eta0);
    q[..4].copy_from_slice(qk.as_slice());
    eta[..3].copy_from_slice(ek.as_slice());
    for k in 0..force.len() / 3 - 1 {
        (qk, ek) = gains.step(&qk, &ek, &scaled(force, k, scale), goal);
        q[4 * (k + 1)..4 * (k + 2)].copy_from_slice(qk.as_slice());
        eta[3 * (k + 1)..3 * (k + 2)].copy_from_slice(ek.as_slice());
    }
}

/// The force `(L, 3)` that reproduces the (normalised) track `q` `(L, 4)` from `eta0`
/// towards `goal`; the last sample repeats the one before it.
pub(super) fn inverse<T: Real>(
    gains: &Gains<T>,
    q: &[T],
    goal: &Vector4<T>,
    eta0: &Vector3<T>,
    force: &mut [T],
) {
    let len = q.len() / 4;
    let mut eta = *eta0;
    for k in 0..len - 1 {
        let (now, next) = (quaternion_at(q, k), quaternion_at(q, k + 1));
        let eta_next = rotation_vector(&(left(&next) * conjugate(&now))) / gains.gain;
        let error = rotation_vector(&(left(goal) * conjugate(&now)));
        let f = (eta_next - eta) / gains.gain - (error * gains.beta_z - eta) * gains.alpha_z;
        force[3 * k..3 * k + 3].copy_from_slice(f.as_slice());
        eta = eta_next;
    }
    force.copy_within(3 * (len - 2)..3 * (len - 1), 3 * (len - 1));
}

/// One trajectory's inputs and incoming gradients for [`adjoint`].
pub(super) struct AdjointInput<'a, T: Real> {
    pub force: &'a [T],
    pub scale: Vector3<T>,
    pub q0: Vector4<T>,
    pub goal: Vector4<T>,
    pub eta0: Vector3<T>,
    /// `(L, 4)` and `(L, 3)`.
    pub grad_q: &'a [T],
    pub grad_eta: Option<&'a [T]>,
}

/// The gradients of one trajectory: the force's into `grad_force` `(L, 3)`, and
/// `(q0, eta0, goal, scale)` returned (the start and goal as normalised).
pub(super) fn adjoint<T: Real>(
    gains: &Gains<T>,
    input: &AdjointInput<T>,
    grad_force: &mut [T],
) -> (Vector4<T>, Vector3<T>, Vector4<T>, Vector3<T>) {
    let len = input.force.len() / 3;
    let (mut q, mut eta) = (vec![T::zero(); 4 * len], vec![T::zero(); 3 * len]);
    rollout(
        gains,
        input.force,
        &input.scale,
        &input.q0,
        &input.goal,
        &input.eta0,
        &mut q,
        &mut eta,
    );
    let grad_eta = |k: usize| input.grad_eta.map_or(Vector3::zeros(), |g| vector_at(g, k));
    // lam_q: the whole adjoint of q[k + 1]; lam_eta: eta[k + 1]'s, but for its path through q[k + 1]
    let mut lam_q = quaternion_at(input.grad_q, len - 1);
    let mut lam_eta = grad_eta(len - 1);
    let (mut g_goal, mut g_scale) = (Vector4::zeros(), Vector3::zeros());
    for k in (0..len - 1).rev() {
        let (qk, turn) = (quaternion_at(&q, k), vector_at(&eta, k + 1) * gains.gain);
        lam_eta +=
            quaternion_jacobian(&turn).transpose() * (right(&qk).transpose() * lam_q) * gains.gain;
        let f = vector_at(input.force, k);
        grad_force[3 * k..3 * k + 3].copy_from_slice(
            lam_eta
                .component_mul(&input.scale)
                .scale(gains.gain)
                .as_slice(),
        );
        g_scale += f.component_mul(&lam_eta) * gains.gain;
        let p = left(&input.goal) * conjugate(&qk);
        let back = rotation_vector_jacobian(&p).transpose() * (lam_eta * gains.spring);
        g_goal += right(&conjugate(&qk)).transpose() * back;
        let through_error = conjugate(&(left(&input.goal).transpose() * back));
        lam_q = quaternion_at(input.grad_q, k)
            + left(&quaternion_of(&turn)).transpose() * lam_q
            + through_error;
        lam_eta = grad_eta(k) + lam_eta * gains.decay;
    }
    grad_force[3 * (len - 1)..]
        .iter_mut()
        .for_each(|v| *v = T::zero());
    (lam_q, lam_eta, g_goal, g_scale)
}
