//! The gains and bounds of the controllers (docs/model.md §§4–5 and the P+d comparison of `pd.rs`),
//! by their names there: the constant part of a controller, read from the scenario's
//! `[controller]` table.

use nalgebra::Vector3;

/// Which controller runs on both robots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum ControllerKind {
    /// Liu & Tavakoli's adaptive inverse-dynamics 4-channel controller (docs/model.md §4).
    #[default]
    Proposed,
    /// Conventional Slotine–Li-type adaptive bilateral control (docs/model.md §5).
    Baseline,
    /// Nuño, Basañez and Ortega's P+damping controller, robust to bounded variable delay
    /// (`pd.rs`).
    Pd,
}

/// The passivity layer around the bilateral channel (docs/passivity.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Passivity {
    /// The controllers as published.
    #[default]
    Off,
    /// The time-domain passivity approach: observers and passivity controllers at both ports.
    Tdpa,
}

/// Whether the master renders a model of the remote contact (docs/mediation.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Mediation {
    /// The slave's force comes back over the channel (Lawrence's four channels).
    #[default]
    Off,
    /// Model-mediated: the slave estimates the contact and sends the model on `slave/contact`;
    /// the master renders it locally and sends its position only.
    Model,
}

/// How the proposed controller forms `M̂`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum InertiaMode {
    /// `M̂ = M0(θ̂(k), q)`.
    #[default]
    Adaptive,
    /// Remark 2: `M̂ = M0(θ̂(0), q)`, never updated.
    APriori,
}

/// A gain or bound given either for all three parameters or per parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(untagged))]
pub enum PerParameter {
    /// The same value for `θ1, θ2, θ3`.
    All(f64),
    /// One value per parameter.
    Each([f64; 3]),
}

impl PerParameter {
    /// As a vector (the diagonal of a gain matrix).
    pub fn vector(&self) -> Vector3<f64> {
        match *self {
            PerParameter::All(v) => Vector3::repeat(v),
            PerParameter::Each(v) => Vector3::from(v),
        }
    }
}

/// `[controller]`: the gains of docs/model.md §4.4 and §5 by their names there.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct ControllerConfig {
    /// Which controller.
    pub kind: ControllerKind,
    /// The passivity layer around the bilateral channel.
    pub passivity: Passivity,
    /// The passivity layer's initial energy reserve at each port, J (docs/passivity.md §6,
    /// (P13)): what a port may output beyond what its partner has reported putting in.
    pub passivity_reserve_j: f64,
    /// Model-mediated teleoperation (docs/mediation.md), with the settings of `[mediation]`.
    pub mediation: Mediation,
    /// `α`, 1/s.
    pub alpha: f64,
    /// `K_mv`, 1/s.
    pub kmv: f64,
    /// `K_sv`, 1/s.
    pub ksv: f64,
    /// `K_mp`, 1/s².
    pub kmp: f64,
    /// `K_sp`, 1/s².
    pub ksp: f64,
    /// `C2`, m/(N·s²).
    pub c2: f64,
    /// `C3`, m/(N·s²).
    pub c3: f64,
    /// `L_md` (diagonal).
    pub l_md: PerParameter,
    /// `L_sd` (diagonal).
    pub l_sd: PerParameter,
    /// `θ̂(0)`.
    pub theta0: [f64; 3],
    /// Projection lower bound.
    pub theta_min: PerParameter,
    /// Projection upper bound (`inf`: unbounded).
    pub theta_max: PerParameter,
    /// Remark 2's variant.
    pub inertia: InertiaMode,
    /// Baseline `λ`, 1/s.
    pub lambda: f64,
    /// Baseline `K_d`, N·s/m.
    pub kd: f64,
    /// Baseline `Γ` (diagonal).
    pub gamma: PerParameter,
    /// P+d position gain `K = K_m = K_s`, N/m: the spring between the tip and the remote tip
    /// as received.
    pub pd_kp: f64,
    /// P+d damping `B = B_m = B_s`, N·s/m: it must exceed `K` times the mean of the two
    /// one-way delay bounds (`pd::DampingCondition`).
    pub pd_damping: f64,
}

/// Default P+d `K`, N/m: stiff enough that the slave follows the master against the paper's
/// 1 kN/m tissue (a softer spring leaves the slave behind the environment's).
const PD_KP: f64 = 1000.0;
/// Default P+d `B`, N·s/m: with `PD_KP`, the damping condition holds while the two one-way
/// delay bounds sum to less than `2 B / K = 2.2 s`, so a second each way is never refused.
/// The price is a heavy handle: the operator's force goes mostly into this damping.
const PD_DAMPING: f64 = 1100.0;

/// Default passivity reserve, J: above the one-tick lag's largest deficit at zero delay on the
/// scenarios measured (`T P_max`: 13 mJ on the paper's, 73 mJ against the 10 kN/m wall,
/// docs/passivity.md §6), so that at zero delay the layer has nothing to correct.
pub const PASSIVITY_RESERVE_J: f64 = 0.1;

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            kind: ControllerKind::Proposed,
            passivity: Passivity::Off,
            passivity_reserve_j: PASSIVITY_RESERVE_J,
            mediation: Mediation::Off,
            alpha: 0.1,
            kmv: 1.0,
            ksv: 1.0,
            kmp: 2.0,
            ksp: 2.0,
            c2: 0.05,
            c3: 0.05,
            l_md: PerParameter::All(0.1),
            l_sd: PerParameter::All(0.1),
            theta0: [3.22, 1.61, 3.22],
            theta_min: PerParameter::All(0.05),
            theta_max: PerParameter::All(f64::INFINITY),
            inertia: InertiaMode::Adaptive,
            lambda: 20.0,
            kd: 100.0,
            gamma: PerParameter::All(0.1),
            pd_kp: PD_KP,
            pd_damping: PD_DAMPING,
        }
    }
}
