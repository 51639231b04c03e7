//! Classic fourth-order Runge–Kutta for time-invariant systems `ẏ = f(y)`.
//!
//! The plant's input is held constant over a tick (zero-order hold), so the right-hand side does
//! not depend on time and the integrator needs none.

use nalgebra::SVector;

/// One RK4 step of length `h`.
pub fn rk4_step<const N: usize>(
    f: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
    y: &SVector<f64, N>,
    h: f64,
) -> SVector<f64, N> {
    let k1 = f(y);
    let k2 = f(&(y + k1 * (h / 2.0)));
    let k3 = f(&(y + k2 * (h / 2.0)));
    let k4 = f(&(y + k3 * h));
    y + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}
