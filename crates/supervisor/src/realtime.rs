//! `--rt PRIO` on the supervisor's side: its own scheduling (one priority below the roles, so a
//! busy recorder never delays a tick, while it still runs ahead of every ordinary process), what
//! each process was granted as the summary states it, and the one line said when not granted.

use teleop_transport::sys::{self, Scheduling};

use super::launch::{Granted, RoleProcess, granted, locked_kib};
use teleop_record::summary::Scheduled;

/// What the supervisor itself was granted.
pub struct Own {
    /// Its main thread's scheduling (the reaper thread, started after, inherits it; the cleaner
    /// thread, started before, does not).
    granted: Granted,
    /// Why `mlockall` failed, if it was asked and failed.
    lock_refusal: Option<String>,
}

/// The supervisor's priority under `--rt PRIO`: one below the roles, but at least 1 (SCHED_FIFO
/// has no 0), so that under `--rt 1` it shares the roles' priority.
pub fn supervisor_priority(rt: i32) -> i32 {
    (rt - 1).max(*sys::FIFO_PRIORITIES.start())
}

/// Puts the calling thread, the supervisor's, under SCHED_FIFO and locks its memory, as `rt`
/// asks (`None`: leaves both as they are, and reports them).
pub fn supervisor(rt: Option<i32>) -> Own {
    let Some(rt) = rt else {
        return Own {
            granted: granted(0, None),
            lock_refusal: None,
        };
    };
    let priority = supervisor_priority(rt);
    let refusal = sys::set_fifo(0, priority).err();
    Own {
        granted: Granted {
            sched: sys::scheduling_of(0).unwrap_or(Scheduling::Other),
            refusal: refusal.map(|e| sys::errno_text(&e)),
        },
        lock_refusal: sys::lock_memory().err().map(|e| sys::errno_text(&e)),
    }
}

impl Own {
    /// The supervisor's entry in the summary (its locked memory read now).
    pub fn scheduled(&self) -> Scheduled {
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        Scheduled {
            sched: self.granted.sched.to_string(),
            sched_reason: self.granted.refusal.clone(),
            memory_locked: locked_kib(&status).is_some_and(|k| k > 0),
        }
    }
}

/// A child's entry in the summary.
pub fn of_child(child: &RoleProcess) -> Scheduled {
    Scheduled {
        sched: child.sched.sched.to_string(),
        sched_reason: child.sched.refusal.clone(),
        memory_locked: child.locked_kib > 0,
    }
}

/// Says in one line on stderr what `--rt` did not get; nothing when it got everything.
pub fn say_if_refused(rt: Option<i32>, own: &Own, children: &[RoleProcess]) {
    let Some(rt) = rt else { return };
    let grants: Vec<(Scheduling, &Granted)> = children
        .iter()
        .map(|c| (Scheduling::Fifo(rt), &c.sched))
        .chain([(Scheduling::Fifo(supervisor_priority(rt)), &own.granted)])
        .collect();
    if let Some(line) = refusal_line(rt, &grants, own.lock_refusal.as_deref()) {
        eprintln!("{line}");
    }
}

/// The line for processes granted other than what they asked (`(asked, granted)`), and the
/// supervisor's `mlockall` refusal; `None` when nothing was refused.
fn refusal_line(rt: i32, grants: &[(Scheduling, &Granted)], lock: Option<&str>) -> Option<String> {
    let refused: Vec<&Granted> = grants
        .iter()
        .filter(|(asked, g)| g.sched != *asked)
        .map(|(_, g)| *g)
        .collect();
    let mut reasons: Vec<&str> = refused
        .iter()
        .map(|g| {
            g.refusal
                .as_deref()
                .unwrap_or("another policy was in force")
        })
        .collect();
    reasons.dedup();
    let sched = (!refused.is_empty()).then(|| {
        format!(
            "SCHED_FIFO not granted to {} of {} processes ({})",
            refused.len(),
            grants.len(),
            reasons.join(", ")
        )
    });
    let lock = lock.map(|e| format!("memory not locked ({e})"));
    let what: Vec<String> = sched.into_iter().chain(lock).collect();
    (!what.is_empty()).then(|| {
        format!(
            "teleop: --rt {rt}: {}; the run goes on with what was granted (summary.json \
             processes.*.sched)",
            what.join(", ")
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn granted(sched: Scheduling, refusal: Option<&str>) -> Granted {
        Granted {
            sched,
            refusal: refusal.map(str::to_string),
        }
    }

    #[test]
    fn a_refused_priority_is_said_once_with_the_kernels_reason() {
        let eperm = granted(Scheduling::Other, Some("EPERM: Operation not permitted"));
        let grants = vec![(Scheduling::Fifo(50), &eperm); 4];
        let supervisor = (Scheduling::Fifo(49), &eperm);
        let all: Vec<_> = grants.into_iter().chain([supervisor]).collect();
        let line = refusal_line(50, &all, Some("ENOMEM: Out of memory")).unwrap();
        assert_eq!(
            line,
            "teleop: --rt 50: SCHED_FIFO not granted to 5 of 5 processes (EPERM: Operation not \
             permitted), memory not locked (ENOMEM: Out of memory); the run goes on with what \
             was granted (summary.json processes.*.sched)"
        );
        assert!(!line.contains('\n'));
    }

    #[test]
    fn nothing_is_said_when_everything_was_granted() {
        let fifo = granted(Scheduling::Fifo(50), None);
        let below = granted(Scheduling::Fifo(49), None);
        let all = [
            (Scheduling::Fifo(50), &fifo),
            (Scheduling::Fifo(49), &below),
        ];
        assert_eq!(refusal_line(50, &all, None), None);
        // A role that got the supervisor's priority did not get what it asked.
        let wrong = [(Scheduling::Fifo(50), &below)];
        assert!(refusal_line(50, &wrong, None).unwrap().contains("1 of 1"));
    }

    #[test]
    fn the_supervisor_runs_one_below_the_roles_but_never_below_one() {
        assert_eq!(supervisor_priority(50), 49);
        assert_eq!(supervisor_priority(1), 1);
        assert_eq!(supervisor_priority(99), 98);
    }
}
