/* Plain C reference of the cvae_dmp rollout (docs/dynamics.md), for benches/compare_peers.py.
 *
 * Semi-implicit Euler with z0 = 0 and force scale 1, one trajectory after another, one thread:
 *     z[k+1] = z[k] + a * (alpha_z * (beta_z * (g - y[k]) - z[k]) + f[k])
 *     y[k+1] = y[k] + a * z[k+1]
 * Arrays are C-contiguous: force and y (n_traj, n_steps, n_dims), y0 and goal (n_traj, n_dims).
 * Returns 0, or -1 when n_dims exceeds MAX_DIMS.
 */
#include <stddef.h>

#define MAX_DIMS 16

int rollout(const double *force, const double *y0, const double *goal, double *y,
            size_t n_traj, size_t n_steps, size_t n_dims, double a, double alpha_z,
            double beta_z) {
    if (n_dims > MAX_DIMS) {
        return -1;
    }
    for (size_t b = 0; b < n_traj; ++b) {
        const double *f = force + b * n_steps * n_dims;
        const double *g = goal + b * n_dims;
        double *yb = y + b * n_steps * n_dims;
        double z[MAX_DIMS] = {0.0};
        for (size_t j = 0; j < n_dims; ++j) {
            yb[j] = y0[b * n_dims + j];
        }
        for (size_t k = 0; k + 1 < n_steps; ++k) {
            const double *yk = yb + k * n_dims;
            const double *fk = f + k * n_dims;
            double *ynext = yb + (k + 1) * n_dims;
            for (size_t j = 0; j < n_dims; ++j) {
                z[j] += a * (alpha_z * (beta_z * (g[j] - yk[j]) - z[j]) + fk[j]);
                ynext[j] = yk[j] + a * z[j];
            }
        }
    }
    return 0;
}
