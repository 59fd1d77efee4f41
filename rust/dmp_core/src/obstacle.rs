//! How deep the samples of trajectories lie inside boxes, and the gradient.
//!
//! A box is axis-aligned on the first `k` dimensions of a trajectory (`k <= d`: the
//! position of an `(x, y, z, grip)` trajectory, say), given by its centre `c` and half
//! extents `h`. The depth of a sample `y` is its distance to the nearest face where it is
//! inside, `max(0, min_j (h_j - |y_j - c_j|))`, and 0 outside: a polyline whose samples all
//! lie outside a box grown by a margin `m` does not enter the box itself wherever its
//! segments are shorter than `2 m` (the distance to a box changes by at most the distance
//! moved).

use crate::error::{check_array, check_finite, check_result, DmpError, Result};
use crate::parallel::for_each_trajectory;
use crate::Real;

/// Trajectories `(B, L, d)` and boxes: centres and half extents `(P, M, k)` with `P` either
/// 1 (shared by the whole batch) or `B`.
#[derive(Clone, Copy)]
pub struct BoxInput<'a, T> {
    pub y: &'a [T],
    pub n_steps: usize,
    pub n_dims: usize,
    pub centres: &'a [T],
    pub half_extents: &'a [T],
    pub n_boxes: usize,
    pub box_dims: usize,
}

impl<T: Real> BoxInput<'_, T> {
    /// Checks shapes and values; returns the batch size `B`.
    fn validate(&self) -> Result<usize> {
        let (l, d, m, k) = (self.n_steps, self.n_dims, self.n_boxes, self.box_dims);
        let shape = |name: &'static str, message: String| Err(DmpError::Shape { name, message });
        if l == 0 || d == 0 || !self.y.len().is_multiple_of(l * d) {
            return shape(
                "y",
                format!("expected shape (B, L, d) with L, d >= 1, got L = {l}, d = {d}"),
            );
        }
        let batch = self.y.len() / (l * d);
        if m == 0 || k == 0 || k > d {
            return shape(
                "centres",
                format!("expected shape (M, k) or (B, M, k) with M >= 1 and 1 <= k <= d = {d}"),
            );
        }
        let sets = self.centres.len() / (m * k);
        if !self.centres.len().is_multiple_of(m * k) || !(sets == 1 || sets == batch) {
            return shape(
                "centres",
                format!("expected shape ({m}, {k}) or ({batch}, {m}, {k})"),
            );
        }
        if self.half_extents.len() != self.centres.len() {
            return shape(
                "half_extents",
                format!(
                    "expected the shape of centres, {} values",
                    self.centres.len()
                ),
            );
        }
        check_finite("y", self.y)?;
        check_finite("centres", self.centres)?;
        check_finite("half_extents", self.half_extents)?;
        if let Some(i) = self.half_extents.iter().position(|h| *h < T::zero()) {
            return Err(DmpError::Value {
                name: "half_extents",
                message: format!("must be >= 0, got a negative one at flat index {i}"),
            });
        }
        Ok(batch)
    }

    /// Centre and half extents `(k,)` of box `i` of trajectory `b`.
    fn boxes(&self, b: usize, i: usize) -> (&[T], &[T]) {
        let k = self.box_dims;
        let set = if self.centres.len() == self.n_boxes * k {
            0
        } else {
            b
        };
        let at = (set * self.n_boxes + i) * k;
        (&self.centres[at..at + k], &self.half_extents[at..at + k])
    }
}

/// The depth of `p` inside the box `(c, h)`, with the dimension of the nearest face and the
/// side of the centre `p` lies on there (+1 or -1, 0 on the centre); `None` outside or on
/// the surface.
fn depth<T: Real>(p: &[T], c: &[T], h: &[T]) -> Option<(T, usize, T)> {
    let mut best: Option<(T, usize, T)> = None;
    for j in 0..c.len() {
        let offset = p[j] - c[j];
        let room = h[j] - offset.abs();
        if room <= T::zero() {
            return None;
        }
        if best.is_none_or(|(nearest, _, _)| room < nearest) {
            let side = if offset > T::zero() {
                T::one()
            } else if offset < T::zero() {
                -T::one()
            } else {
                T::zero()
            };
            best = Some((room, j, side));
        }
    }
    best
}

/// The depth of every sample of every trajectory in every box, shape `(B, M, L)`.
pub fn box_penetration<T: Real>(input: &BoxInput<T>) -> Result<Vec<T>> {
    let batch = input.validate()?;
    let (l, d, m) = (input.n_steps, input.n_dims, input.n_boxes);
    let mut out = vec![T::zero(); batch * m * l];
    let mut unused = vec![(); batch];
    for_each_trajectory(&mut out, m * l, &mut unused, 1, |b, depths, _| {
        let y = &input.y[b * l * d..(b + 1) * l * d];
        for i in 0..m {
            let (c, h) = input.boxes(b, i);
            for (s, p) in y.chunks_exact(d).enumerate() {
                if let Some((value, _, _)) = depth(p, c, h) {
                    depths[i * l + s] = value;
                }
            }
        }
    });
    check_result("penetration", out)
}

/// Gradients of a loss through [`box_penetration`]: trajectories `(B, L, d)`, centres and
/// half extents `(B, M, k)` (per trajectory, also where the boxes were shared: sum them
/// over the batch).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxGradients<T> {
    pub y: Vec<T>,
    pub centres: Vec<T>,
    pub half_extents: Vec<T>,
}

/// The vector-Jacobian product of [`box_penetration`] for `grad` `(B, M, L)`.
///
/// A sample inside a box moves its depth along the normal of the nearest face only: by
/// `-side` per unit of the sample's coordinate, `+side` of the centre's and 1 of the half
/// extent's; outside (and on the surface) the depth is 0 and so is its gradient.
pub fn box_penetration_vjp<T: Real>(input: &BoxInput<T>, grad: &[T]) -> Result<BoxGradients<T>> {
    let batch = input.validate()?;
    let (l, d, m, k) = (input.n_steps, input.n_dims, input.n_boxes, input.box_dims);
    check_array("grad", grad, batch * m * l, "(B, M, L)")?;
    let mut grad_y = vec![T::zero(); batch * l * d];
    // Per trajectory: centres' gradients, then the half extents'.
    let mut grad_boxes = vec![T::zero(); batch * 2 * m * k];
    for_each_trajectory(
        &mut grad_y,
        l * d,
        &mut grad_boxes,
        2 * m * k,
        |b, gy, gb| {
            let y = &input.y[b * l * d..(b + 1) * l * d];
            let (gc, gh) = gb.split_at_mut(m * k);
            for i in 0..m {
                let (c, h) = input.boxes(b, i);
                for (s, p) in y.chunks_exact(d).enumerate() {
                    if let Some((_, j, side)) = depth(p, c, h) {
                        let g = grad[(b * m + i) * l + s];
                        gy[s * d + j] -= side * g;
                        gc[i * k + j] += side * g;
                        gh[i * k + j] += g;
                    }
                }
            }
        },
    );
    let mut centres = Vec::with_capacity(batch * m * k);
    let mut half_extents = Vec::with_capacity(batch * m * k);
    for chunk in grad_boxes.chunks_exact(2 * m * k) {
        centres.extend_from_slice(&chunk[..m * k]);
        half_extents.extend_from_slice(&chunk[m * k..]);
    }
    Ok(BoxGradients {
        y: check_result("grad y", grad_y)?,
        centres: check_result("grad centres", centres)?,
        half_extents: check_result("grad half_extents", half_extents)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input<'a>(y: &'a [f64], c: &'a [f64], h: &'a [f64], k: usize) -> BoxInput<'a, f64> {
        BoxInput {
            y,
            n_steps: y.len() / 3,
            n_dims: 3,
            centres: c,
            half_extents: h,
            n_boxes: c.len() / k,
            box_dims: k,
        }
    }

    #[test]
    fn depth_is_to_the_nearest_face_inside_and_zero_outside() {
        // Samples in (x, y, grip); one box on (x, y).
        let y = [0.0, 0.0, 7.0, 0.9, 0.2, 7.0, 2.0, 0.0, 7.0, 1.0, 0.5, 7.0];
        let depths = box_penetration(&input(&y, &[0.0, 0.0], &[1.0, 0.5], 2)).unwrap();
        let expected = [0.5, 0.1, 0.0, 0.0];
        for (a, b) in depths.iter().zip(expected) {
            assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let y = [
            0.1, -0.2, 0.3, 0.5, 0.1, 0.0, -0.4, 0.3, 0.25, 3.0, 0.0, 0.0,
        ];
        let (c, h) = (
            [0.05, 0.0, 0.1, 0.0, 0.2, 0.0],
            [0.6, 0.5, 0.4, 0.7, 0.45, 0.5],
        );
        let grad: Vec<f64> = (0..8).map(|i| 0.5 + 0.25 * i as f64).collect();
        let g = box_penetration_vjp(&input(&y, &c, &h, 3), &grad).unwrap();
        let loss = |y: &[f64], c: &[f64], h: &[f64]| -> f64 {
            let depths = box_penetration(&input(y, c, h, 3)).unwrap();
            depths.iter().zip(&grad).map(|(a, b)| a * b).sum()
        };
        let step = 1e-6;
        let fd = |f: &dyn Fn(f64) -> f64| (f(step) - f(-step)) / (2.0 * step);
        for i in 0..y.len() {
            let shifted = |e: f64| {
                let mut moved = y;
                moved[i] += e;
                loss(&moved, &c, &h)
            };
            assert!((fd(&shifted) - g.y[i]).abs() < 1e-7, "y[{i}]");
        }
        for i in 0..c.len() {
            let centre = |e: f64| {
                let mut moved = c;
                moved[i] += e;
                loss(&y, &moved, &h)
            };
            assert!((fd(&centre) - g.centres[i]).abs() < 1e-7, "centres[{i}]");
            let half = |e: f64| {
                let mut moved = h;
                moved[i] += e;
                loss(&y, &c, &moved)
            };
            assert!(
                (fd(&half) - g.half_extents[i]).abs() < 1e-7,
                "half_extents[{i}]"
            );
        }
    }

    #[test]
    fn bad_boxes_are_named() {
        let y = [0.0; 6];
        let err = box_penetration(&input(&y, &[0.0; 4], &[1.0; 4], 4)).unwrap_err();
        assert!(matches!(
            err,
            DmpError::Shape {
                name: "centres",
                ..
            }
        ));
        let err = box_penetration(&input(&y, &[0.0; 3], &[1.0, -1.0, 1.0], 3)).unwrap_err();
        assert!(matches!(
            err,
            DmpError::Value {
                name: "half_extents",
                ..
            }
        ));
        let err = box_penetration(&input(&y, &[0.0; 3], &[1.0, f64::NAN, 1.0], 3)).unwrap_err();
        assert!(matches!(
            err,
            DmpError::NonFinite {
                name: "half_extents"
            }
        ));
    }
}
