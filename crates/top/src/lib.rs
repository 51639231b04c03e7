//! `teleop top`: a live view of a running set. Finds the runs on this host, attaches to the
//! chosen one's `supervisor/status` (a few samples a second, no channel of the run) and draws
//! it in the terminal until `q`; a run that ends stays on screen with its outcome.

mod draw;
pub mod runs;
mod view;

use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use iceoryx2::prelude::{LogLevel, set_log_level};
use ratatui::DefaultTerminal;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use teleop_scenario::topology::STATUS;
use teleop_transport::payload::StatusSample;
use teleop_transport::pin::publisher_pid;
use teleop_transport::port::Inbox;
use teleop_transport::service::{Service, Session, root_dir};
use teleop_transport::stale::has_live_nodes;

use runs::RunningSet;
use view::{Phase, View};

/// `teleop top`'s exit code when there is no running set to watch (or none matches `--run`).
pub const EXIT_NO_RUN: u8 = 3;

/// How long the view waits for a key between two refreshes: 4 a second, the status's rate.
const REFRESH: Duration = Duration::from_millis(250);

/// Runs `teleop top [--run RUN]`.
pub fn main(run: Option<&str>) -> Result<ExitCode> {
    let sets = runs::running_sets();
    let chosen = match run {
        Some(arg) => match runs::find(&sets, arg) {
            Some(set) => Some(set.clone()),
            None => {
                eprintln!(
                    "teleop top: no running set `{arg}` on this host ({} running)",
                    sets.len()
                );
                return Ok(ExitCode::from(EXIT_NO_RUN));
            }
        },
        None if sets.is_empty() => {
            eprintln!("teleop top: no running set on this host (start one with `teleop run`)");
            return Ok(ExitCode::from(EXIT_NO_RUN));
        }
        None if sets.len() == 1 => Some(sets[0].clone()),
        None => None,
    };
    let mut terminal = ratatui::try_init().context("taking over the terminal")?;
    let result = match chosen {
        Some(set) => watch(&mut terminal, &set),
        None => match pick(&mut terminal, &sets) {
            Ok(Some(set)) => watch(&mut terminal, &set),
            other => other.map(|_| ()),
        },
    };
    ratatui::restore();
    result.map(|()| ExitCode::SUCCESS)
}

/// The next key pressed within `REFRESH`, if any.
fn next_key() -> Result<Option<KeyEvent>> {
    if event::poll(REFRESH)?
        && let Event::Key(key) = event::read()?
        && key.kind == KeyEventKind::Press
    {
        return Ok(Some(key));
    }
    Ok(None)
}

/// `q`, Esc or Ctrl-C (raw mode turns Ctrl-C into a key).
fn quits(key: &KeyEvent) -> bool {
    match key.code {
        KeyCode::Char('q') | KeyCode::Esc => true,
        KeyCode::Char('c') => key.modifiers.contains(KeyModifiers::CONTROL),
        _ => false,
    }
}

/// Lets the user choose one of `sets`; `None`: quit.
fn pick(terminal: &mut DefaultTerminal, sets: &[RunningSet]) -> Result<Option<RunningSet>> {
    let mut selected = 0;
    loop {
        terminal.draw(|f| draw::draw_picker(f, sets, selected))?;
        let Some(key) = next_key()? else { continue };
        match key.code {
            _ if quits(&key) => return Ok(None),
            KeyCode::Up | KeyCode::Char('k') => selected = selected.saturating_sub(1),
            KeyCode::Down | KeyCode::Char('j') => selected = (selected + 1).min(sets.len() - 1),
            KeyCode::Enter => return Ok(Some(sets[selected].clone())),
            _ => {}
        }
    }
}

/// The viewer's ports on a run, dropped (in this order) once the run is over: its files are
/// about to go.
struct Attached {
    inbox: Inbox<StatusSample>,
    _service: Service<StatusSample>,
    _session: Session,
}

impl Attached {
    /// `None`: the run is over already (its root gone: a node made now would make it anew).
    /// An error: not yet (or never: a run without a status service).
    fn to(set: &RunningSet) -> Result<Option<Attached>> {
        if !root_dir(set.id).exists() {
            return Ok(None);
        }
        let name = format!("top-{}", std::process::id());
        let session = Session::observe(set.id, &name)?;
        // The terminal is the view's: a complaint of iceoryx2's about a run removed under it
        // would draw over it.
        set_log_level(LogLevel::Fatal);
        let service = session.open::<StatusSample>(STATUS).with_context(|| {
            format!(
                "run {:016x} publishes no status (a `teleop bench`, or a run of an older build)",
                set.id
            )
        })?;
        let inbox = service.quiet_subscriber(2)?;
        Ok(Some(Attached {
            inbox,
            _service: service,
            _session: session,
        }))
    }
}

/// Where the view is with its run.
enum Link {
    /// Not attached yet: a run that is starting has its root before its services. Holds why
    /// the last try failed.
    Waiting(String),
    /// Reading its status.
    Attached(Box<Attached>),
    /// The run is over.
    Over,
}

/// Shows `set` until the user quits.
fn watch(terminal: &mut DefaultTerminal, set: &RunningSet) -> Result<()> {
    let mut link = Link::Waiting(String::new());
    let mut view: Option<View> = None;
    let mut supervisor = None;
    loop {
        if let Link::Waiting(_) = link {
            link = match Attached::to(set) {
                Ok(Some(a)) => Link::Attached(Box::new(a)),
                Ok(None) => Link::Over,
                Err(_) if !has_live_nodes(set.id) => Link::Over,
                Err(e) => Link::Waiting(format!("{e:#}")),
            };
        }
        if let Link::Attached(a) = &mut link {
            let mut latest = None;
            // A receive that fails once the run is gone ends the watch like the run's end.
            while let Ok(Some((status, _))) = a.inbox.try_receive() {
                latest = Some(status);
            }
            if let Some(status) = latest {
                supervisor = Some(publisher_pid(a.inbox.last_origin));
                view = Some(View::of(set.id, &status));
            }
            let said_so = view
                .as_ref()
                .is_some_and(|v| matches!(v.phase, Phase::Ended { .. }));
            let gone = supervisor.is_some_and(|pid| !Path::new(&format!("/proc/{pid}")).exists())
                || !root_dir(set.id).exists();
            if said_so || gone {
                // Dropped now: the run's files are about to go.
                link = Link::Over;
                if let Some(v) = &mut view {
                    v.ended(set.folder.as_deref().and_then(summary_outcome));
                }
            }
        }
        terminal.draw(|f| match (&view, &link) {
            (Some(v), _) => draw::draw(f, v),
            (None, Link::Waiting(why)) => draw::draw_waiting(f, set, Some(why)),
            (None, _) => draw::draw_waiting(f, set, None),
        })?;
        if next_key()?.is_some_and(|k| quits(&k)) {
            return Ok(());
        }
    }
}

/// The outcome a run's `summary.json` gives, with its reason: for a run whose supervisor ended
/// before the view read its last word.
fn summary_outcome(folder: &Path) -> Option<String> {
    let bytes = std::fs::read(folder.join("summary.json")).ok()?;
    let summary: serde_json::Value = serde_json::from_slice(&bytes).ok()?;
    let outcome = summary["outcome"].as_str()?;
    Some(match summary["reason"].as_str() {
        Some(reason) => format!("{outcome}: {reason}"),
        None => outcome.to_string(),
    })
}
