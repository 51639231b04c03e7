//! The inputs of one chain controller at tick `k` (the n-joint counterpart of
//! `controller::ControlInputs`): the local joint state with its measured acceleration, both tips
//! as exchanged, and the forces.

use nalgebra::Vector6;

use super::motion::TaskMotion;

/// One tick's inputs. Joint vectors have `n` entries; tips and forces are full 6-vectors in
/// root-frame axes (`(force, moment)` for a wrench), of which an `m`-dimensional task reads the
/// first `m` entries only.
#[derive(Debug, Clone, Copy)]
pub struct ChainInputs<'a> {
    /// Local joint positions `q`, rad or m.
    pub q: &'a [f64],
    /// Local joint rates `q̇`.
    pub qd: &'a [f64],
    /// Local joint accelerations `q̈` as measured (a backward difference of `q̇`, as the tip's
    /// acceleration is in docs/model.md §3): what the update law's regressor is evaluated at.
    pub qdd: &'a [f64],
    /// The local tip.
    pub local: TaskMotion,
    /// The remote tip as received.
    pub remote: TaskMotion,
    /// The force measured on this side: `f_h` at the master, `f_e` at the slave.
    pub local_force: Vector6<f64>,
    /// The force received: `f_e` at the master, `f_h` at the slave.
    pub remote_force: Vector6<f64>,
    /// Ticks since the remote sample was published (unused by these laws, as in §4.2).
    pub remote_age: u64,
}
