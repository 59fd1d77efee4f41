//! The canonical phase `x(t) = exp(-alpha_x t / tau)`, in closed form.

use crate::config::DmpConfig;

/// The phase at the `L` sample times `t_k = k dt`, shape `(L,)`.
pub fn phase(config: &DmpConfig) -> Vec<f64> {
    let rate = config.alpha_x * config.dt() / config.tau;
    (0..config.n_steps)
        .map(|k| (-rate * k as f64).exp())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_at_one_and_decays_to_the_closed_form_end() {
        let c = DmpConfig::default();
        let x = phase(&c);
        assert_eq!(x.len(), c.n_steps);
        assert_eq!(x[0], 1.0);
        let end = (-c.alpha_x * c.run_time / c.tau).exp();
        assert!((x[c.n_steps - 1] - end).abs() < 1e-14);
        assert!(x.windows(2).all(|w| w[1] < w[0]));
    }
}
