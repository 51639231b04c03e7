//! The binary's one error: what a command refused or failed with, printed as `error: ...`, and
//! the exit code each kind has (docs/running.md, "Exit status").

use std::process::ExitCode;

use teleop_rundir::recover::Refused;
use teleop_scenario::ScenarioError;
use teleop_supervisor::SiteRefused;

/// Why a command did not succeed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scenario, a flag or a grid refused before anything ran: exit 2.
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    /// A site's link could not join its peer: the code it names (2: the peer runs another
    /// scenario or build; 1: no peer, or the link failed).
    #[error("{0}")]
    Site(#[from] SiteRefused),
    /// A folder `teleop recover` will not touch: exit 2.
    #[error("{0}")]
    Recovery(#[from] Refused),
    /// A URDF, tip or state `teleop model` will not report on: exit 2.
    #[error("{0}")]
    Model(#[from] crate::model::Refused),
    /// Anything else: exit 1, with its whole chain of causes.
    #[error("{0:#}")]
    Failed(anyhow::Error),
}

impl Error {
    /// The process's exit code.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            Error::Scenario(_) | Error::Recovery(_) | Error::Model(_) => ExitCode::from(2),
            Error::Site(refused) => ExitCode::from(refused.code),
            Error::Failed(_) => ExitCode::from(1),
        }
    }
}

/// The libraries report through `anyhow`; a refusal among the causes (a scenario refused inside
/// `teleop sweep`, a site's peer refusing in the supervisor, a folder refused by the recovery)
/// is taken out here, once, as the variant it is.
impl From<anyhow::Error> for Error {
    fn from(e: anyhow::Error) -> Self {
        let e = match e.downcast::<ScenarioError>() {
            Ok(refused) => return Error::Scenario(refused),
            Err(e) => e,
        };
        let e = match e.downcast::<SiteRefused>() {
            Ok(refused) => return Error::Site(refused),
            Err(e) => e,
        };
        match e.downcast::<Refused>() {
            Ok(refused) => Error::Recovery(refused),
            Err(e) => Error::Failed(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    fn scenario_error() -> ScenarioError {
        ScenarioError {
            origin: "--pin".into(),
            key: None,
            reason: "CPU 1023 is not one this process may run on".into(),
        }
    }

    #[test]
    fn each_kind_has_its_exit_code_and_message() {
        let refused = Error::from(scenario_error());
        assert_eq!(refused.exit_code(), ExitCode::from(2));
        assert_eq!(refused.to_string(), scenario_error().to_string());
        let site = Error::from(SiteRefused {
            code: 1,
            reason: "no peer answered within 1 s (--wait-s)".into(),
        });
        assert_eq!(site.exit_code(), ExitCode::from(1));
        assert_eq!(site.to_string(), "no peer answered within 1 s (--wait-s)");
        let folder = Error::from(Refused {
            dir: "runs/x".into(),
            reason: "not a run folder (no trace.csv)".into(),
        });
        assert_eq!(folder.exit_code(), ExitCode::from(2));
        assert_eq!(
            folder.to_string(),
            "runs/x: not a run folder (no trace.csv)"
        );
        let model = Error::from(crate::model::Refused(
            "r.urdf: no link named `x` (the tip)".into(),
        ));
        assert_eq!(model.exit_code(), ExitCode::from(2));
        assert_eq!(model.to_string(), "r.urdf: no link named `x` (the tip)");
        let failed = Error::from(anyhow::anyhow!("disk full").context("writing trace.csv"));
        assert_eq!(failed.exit_code(), ExitCode::from(1));
        assert_eq!(failed.to_string(), "writing trace.csv: disk full");
    }

    #[test]
    fn a_refusal_is_found_under_context_and_printed_without_it() {
        let wrapped: anyhow::Result<()> = Err(scenario_error()).context("reading the scenario");
        let e = Error::from(wrapped.unwrap_err());
        assert!(matches!(e, Error::Scenario(_)), "{e:?}");
        assert_eq!(e.to_string(), scenario_error().to_string());
        let site = anyhow::Error::new(SiteRefused {
            code: 2,
            reason: "another scenario".into(),
        })
        .context("meeting the peer");
        let e = Error::from(site);
        assert_eq!(e.exit_code(), ExitCode::from(2));
        assert_eq!(e.to_string(), "another scenario");
    }
}
