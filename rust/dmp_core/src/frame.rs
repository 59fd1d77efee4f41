//! The frame `S(y0, g)` that maps the canonical forcing term to a start and a goal.
//!
//! Every operation takes the displacement `v = g - y0` of one trajectory (length `d`) and
//! works on one sample (length `d`) at a time, so no `d x d` matrix is ever built.
//! The similarity frame in two dimensions is `S = [[v_x, -v_y], [v_y, v_x]]`.

use crate::config::Scaling;
use crate::error::{DmpError, Result};
use crate::Real;

/// `out = S(v) u`.
#[inline]
pub fn apply<T: Real>(scaling: Scaling, v: &[T], u: &[T], out: &mut [T]) {
    match scaling {
        Scaling::None => out.copy_from_slice(u),
        Scaling::Paper => {
            for ((o, vj), uj) in out.iter_mut().zip(v).zip(u) {
                *o = *vj * *uj;
            }
        }
        Scaling::Similarity => similarity(v, u, out, false),
    }
}

/// `out = S(v)^T u`.
#[inline]
pub fn apply_transpose<T: Real>(scaling: Scaling, v: &[T], u: &[T], out: &mut [T]) {
    match scaling {
        Scaling::Similarity => similarity(v, u, out, true),
        _ => apply(scaling, v, u, out),
    }
}

/// `S(v) u` (or `S(v)^T u`) for the similarity frame of one or two dimensions.
#[inline]
fn similarity<T: Real>(v: &[T], u: &[T], out: &mut [T], transpose: bool) {
    if v.len() == 1 {
        out[0] = v[0] * u[0];
        return;
    }
    let (vx, vy) = if transpose {
        (v[0], -v[1])
    } else {
        (v[0], v[1])
    };
    out[0] = vx * u[0] - vy * u[1];
    out[1] = vy * u[0] + vx * u[1];
}

/// Whether `S(v)` is singular (not invertible).
pub fn is_singular<T: Real>(scaling: Scaling, v: &[T]) -> bool {
    match scaling {
        Scaling::None => false,
        Scaling::Paper => v.iter().any(|vj| *vj == T::zero()),
        Scaling::Similarity => v.iter().all(|vj| *vj == T::zero()),
    }
}

/// Checks that `S(v)` is invertible; the error names the trajectory `trajectory`.
pub fn check_invertible<T: Real>(scaling: Scaling, v: &[T], trajectory: usize) -> Result<()> {
    if !is_singular(scaling, v) {
        return Ok(());
    }
    let which = if scaling == Scaling::Paper {
        "in a dimension"
    } else {
        ""
    };
    Err(DmpError::Singular(format!(
        "scaling '{scaling}' is singular for trajectory {trajectory}: its goal equals its start \
         {which}; use scaling 'similarity' or 'none'"
    )))
}

/// `out = S(v)^{-1} f`, for an invertible frame (see [`check_invertible`]).
pub fn solve<T: Real>(scaling: Scaling, v: &[T], f: &[T], out: &mut [T]) {
    match scaling {
        Scaling::None => out.copy_from_slice(f),
        Scaling::Paper => {
            for ((o, vj), fj) in out.iter_mut().zip(v).zip(f) {
                *o = *fj / *vj;
            }
        }
        Scaling::Similarity => {
            // S^{-1} = S^T / |v|^2 for a rotation-and-scaling frame.
            similarity(v, f, out, true);
            let norm2 = v.iter().fold(T::zero(), |acc, vj| acc + *vj * *vj);
            for o in out.iter_mut() {
                *o /= norm2;
            }
        }
    }
}

/// Accumulates `gv += d <gf, S(v) u> / dv` (the gradient of the frame with respect to `v`).
#[inline]
pub fn accumulate_vjp<T: Real>(scaling: Scaling, u: &[T], gf: &[T], gv: &mut [T]) {
    match scaling {
        Scaling::None => {}
        Scaling::Paper => {
            for ((g, uj), gj) in gv.iter_mut().zip(u).zip(gf) {
                *g += *gj * *uj;
            }
        }
        Scaling::Similarity => {
            if gv.len() == 1 {
                gv[0] += gf[0] * u[0];
            } else {
                gv[0] += gf[0] * u[0] + gf[1] * u[1];
                gv[1] += gf[1] * u[0] - gf[0] * u[1];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [Scaling; 3] = [Scaling::None, Scaling::Paper, Scaling::Similarity];

    #[test]
    fn solve_inverts_apply() {
        let v = [0.7f64, -0.3];
        let u = [1.5, 2.0];
        for s in ALL {
            let mut f = [0.0; 2];
            let mut back = [0.0; 2];
            apply(s, &v, &u, &mut f);
            solve(s, &v, &f, &mut back);
            assert!((back[0] - u[0]).abs() < 1e-14 && (back[1] - u[1]).abs() < 1e-14);
        }
    }

    #[test]
    fn similarity_maps_the_first_axis_onto_v() {
        let v = [0.3, 0.4];
        let mut out = [0.0; 2];
        apply(Scaling::Similarity, &v, &[1.0, 0.0], &mut out);
        assert_eq!(out, v);
    }

    #[test]
    fn transpose_is_the_adjoint() {
        let v = [0.3f64, -1.2];
        let (u, w) = ([0.5, 2.0], [-1.0, 0.25]);
        for s in ALL {
            let (mut su, mut stw) = ([0.0; 2], [0.0; 2]);
            apply(s, &v, &u, &mut su);
            apply_transpose(s, &v, &w, &mut stw);
            let lhs = w[0] * su[0] + w[1] * su[1];
            let rhs = u[0] * stw[0] + u[1] * stw[1];
            assert!((lhs - rhs).abs() < 1e-14);
        }
    }

    #[test]
    fn vjp_matches_finite_differences() {
        let v = [0.3, -1.2];
        let (u, gf) = ([0.5, 2.0], [-1.0, 0.25]);
        let objective = |s: Scaling, v: &[f64]| {
            let mut out = [0.0; 2];
            apply(s, v, &u, &mut out);
            gf[0] * out[0] + gf[1] * out[1]
        };
        for s in ALL {
            let mut gv = [0.0; 2];
            accumulate_vjp(s, &u, &gf, &mut gv);
            for j in 0..2 {
                let (mut plus, mut minus) = (v, v);
                plus[j] += 1e-6;
                minus[j] -= 1e-6;
                let fd = (objective(s, &plus) - objective(s, &minus)) / 2e-6;
                assert!((fd - gv[j]).abs() < 1e-8, "{s} dim {j}: {fd} vs {}", gv[j]);
            }
        }
    }

    #[test]
    fn singular_frames_are_reported() {
        assert!(check_invertible(Scaling::Paper, &[0.0, 1.0], 3).is_err());
        assert!(check_invertible(Scaling::Similarity, &[0.0, 1.0], 3).is_ok());
        assert!(check_invertible(Scaling::Similarity, &[0.0, 0.0], 3).is_err());
        assert!(check_invertible(Scaling::None, &[0.0, 0.0], 3).is_ok());
    }
}
