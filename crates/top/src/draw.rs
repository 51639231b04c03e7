//! `teleop top`'s screens, drawn with ratatui from a `View` (or the list of running sets)
//! alone: a run header, the channels' table, the robots' table and the latest faults.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, List, ListItem, ListState, Paragraph, Row, Table, Wrap};

use teleop_transport::payload::STATUS_FAULTS;

use super::runs::RunningSet;
use super::view::{ChannelLine, Phase, RobotLine, View};

/// The header of the channels' table; `draw`'s test reads the columns by these names.
pub const CHANNEL_COLUMNS: [&str; 10] = [
    "channel", "rate Hz", "p50 µs", "p99 µs", "max µs", "received", "lost", "late", "rejected",
    "foreign",
];

/// The header of the robots' table.
pub const ROBOT_COLUMNS: [&str; 7] = [
    "robot",
    "health",
    "first safe",
    "θ̂",
    "tracking error",
    "misses",
    "late in",
];

/// The whole screen of a watched run.
pub fn draw(frame: &mut Frame, view: &View) {
    let channels = view.channels.len() as u16 + 3;
    let robots = view.robots.len() as u16 + 3;
    let [head, channel_area, robot_area, fault_area] = Layout::vertical([
        Constraint::Length(2),
        Constraint::Length(channels),
        Constraint::Length(robots),
        Constraint::Length(STATUS_FAULTS as u16 + 2),
    ])
    .areas(frame.area());
    frame.render_widget(Paragraph::new(header(view)), head);
    frame.render_widget(channel_table(&view.channels), channel_area);
    frame.render_widget(robot_table(&view.robots), robot_area);
    draw_faults(frame, view, fault_area);
}

/// The run's line and the keys' line.
fn header(view: &View) -> Vec<Line<'static>> {
    let phase = match &view.phase {
        Phase::Starting => "starting".to_string(),
        Phase::Running => "running".to_string(),
        Phase::Ended { outcome: Some(o) } => format!("ended: {o}"),
        Phase::Ended { outcome: None } => "ended (no outcome reported)".to_string(),
    };
    let done = if view.ticks > 0 {
        100.0 * view.tick as f64 / view.ticks as f64
    } else {
        0.0
    };
    let run = format!(
        "run {:016x} · {} · {} · {phase} · tick {} / {} ({done:.1} %) · {:.1} s",
        view.run_id, view.scenario, view.mode, view.tick, view.ticks, view.elapsed_s
    );
    let bold = Style::default().add_modifier(Modifier::BOLD);
    // What publishing this costs the supervisor, as a share of one CPU over the run.
    let cost = match view.elapsed_s {
        s if s > 0.0 => format!("{:.3} %", 100.0 * view.cost_s / s),
        _ => "-".into(),
    };
    vec![
        Line::styled(run, bold),
        Line::from(format!(
            "q quits · latency and rate: the last whole second · counts: the run so far · \
             this status: {cost} of a CPU"
        )),
    ]
}

/// µs with one decimal, or `-` for no sample.
fn micros(ns: u64, rate: u64) -> String {
    if ns == 0 && rate == 0 {
        "-".into()
    } else {
        format!("{:.1}", ns as f64 / 1e3)
    }
}

fn channel_table(channels: &[ChannelLine]) -> Table<'static> {
    let rows = channels.iter().map(|c| {
        let f = &c.figures;
        Row::new(vec![
            c.name.to_string(),
            f.rate_hz.to_string(),
            micros(f.p50_ns, f.rate_hz),
            micros(f.p99_ns, f.rate_hz),
            micros(f.max_ns, f.rate_hz),
            f.received.to_string(),
            f.lost.to_string(),
            f.late.to_string(),
            f.rejected.to_string(),
            f.foreign.to_string(),
        ])
    });
    let mut widths = vec![Constraint::Length(18)];
    widths.extend([Constraint::Length(8); 9]);
    Table::new(rows, widths)
        .header(Row::new(CHANNEL_COLUMNS).style(Style::default().add_modifier(Modifier::BOLD)))
        .block(Block::bordered().title(" channels "))
}

fn robot_table(robots: &[RobotLine]) -> Table<'static> {
    let rows = robots.iter().map(|r| {
        // The planar arm's task has two axes, a URDF arm's translation three.
        let axes = if r.joints == 0 { 2 } else { 3 };
        let along = |scale: f64, digits: usize| {
            r.tracking_error[..axes]
                .iter()
                .map(|e| format!("{:+.digits$}", e * scale))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let error = match r.name {
            // The master's is a force, the slave's a position (shown in mm).
            "master" => format!("f_h-f_e {} N", along(1.0, 2)),
            _ => format!("x_m-x_s {} mm", along(1e3, 3)),
        };
        let estimates = match r.joints as usize {
            0 => format!(
                "{:.3} {:.3} {:.3}",
                r.estimates[0], r.estimates[1], r.estimates[2]
            ),
            // One mass a body does not fit a column: their sum, the arm's estimated mass.
            n => format!("Σm̂ {:.2} kg", r.estimates[..n].iter().sum::<f64>()),
        };
        Row::new(vec![
            r.name.to_string(),
            r.health.clone(),
            r.first_safe_tick
                .map_or_else(|| "-".into(), |t| t.to_string()),
            estimates,
            error,
            r.deadline_misses.to_string(),
            r.late_inputs.to_string(),
        ])
    });
    let widths = [
        Constraint::Length(7),
        Constraint::Length(20),
        Constraint::Length(10),
        Constraint::Length(20),
        Constraint::Length(28),
        Constraint::Length(8),
        Constraint::Length(8),
    ];
    Table::new(rows, widths)
        .header(Row::new(ROBOT_COLUMNS).style(Style::default().add_modifier(Modifier::BOLD)))
        .block(Block::bordered().title(" robots "))
}

fn draw_faults(frame: &mut Frame, view: &View, area: Rect) {
    let mut lines: Vec<Line> = view
        .last_faults
        .iter()
        .map(|f| Line::from(f.clone()))
        .collect();
    if lines.is_empty() {
        lines.push(Line::from("none"));
    }
    let title = format!(" faults: {} (latest first) ", view.faults);
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(title)),
        area,
    );
}

/// Before the run's first status (`waiting`: why it is not attached yet, if a try failed), or
/// a run that ended before the view read any (`waiting` `None`).
pub fn draw_waiting(frame: &mut Frame, set: &RunningSet, waiting: Option<&str>) {
    let what = match waiting {
        None => "ended before its first status was read".to_string(),
        Some("") => "waiting for its first status".to_string(),
        Some(why) => format!("waiting for its status ({why})"),
    };
    let text = vec![
        Line::from(format!("run {:016x} ({}): {what}", set.id, set.label())),
        Line::from("q quits"),
    ];
    frame.render_widget(
        Paragraph::new(text).wrap(Wrap { trim: false }),
        frame.area(),
    );
}

/// The list of running sets to pick from; `selected` is highlighted.
pub fn draw_picker(frame: &mut Frame, sets: &[RunningSet], selected: usize) {
    let [head, list] =
        Layout::vertical([Constraint::Length(2), Constraint::Min(3)]).areas(frame.area());
    let text = vec![
        Line::styled(
            format!("{} running sets on this host", sets.len()),
            Style::default().add_modifier(Modifier::BOLD),
        ),
        Line::from("↑/↓ choose · Enter watches · q quits"),
    ];
    frame.render_widget(Paragraph::new(text), head);
    let items: Vec<ListItem> = sets
        .iter()
        .map(|s| ListItem::new(format!("{:016x}  {}", s.id, s.label())))
        .collect();
    let widget = List::new(items)
        .block(Block::bordered().title(" runs "))
        .highlight_symbol("> ")
        .highlight_style(Style::default().add_modifier(Modifier::REVERSED));
    let mut state = ListState::default().with_selected(Some(selected));
    frame.render_stateful_widget(widget, list, &mut state);
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    use teleop_scenario::Channel;
    use teleop_transport::payload::{ChannelStatus, STATE_RUNNING, StatusSample, text_field};

    /// The screen `draw` gives `view` in a terminal of `w` × `h`, one string a line.
    fn screen(w: u16, h: u16, paint: impl FnOnce(&mut Frame)) -> Vec<String> {
        let mut terminal = Terminal::new(TestBackend::new(w, h)).unwrap();
        terminal.draw(paint).unwrap();
        let buffer = terminal.backend().buffer();
        (0..h)
            .map(|y| (0..w).map(|x| buffer[(x, y)].symbol()).collect::<String>())
            .collect()
    }

    fn running() -> View {
        let mut s = StatusSample {
            ticks: 20_000,
            mode: 1,
            state: STATE_RUNNING,
            scenario: text_field("paper-fig4"),
            elapsed_ns: 6_100_000_000,
            faults: 2,
            cost_ns: 6_100_000,
            ..StatusSample::default()
        };
        s.header.tick = 6_123;
        s.channels[1] = ChannelStatus {
            rate_hz: 1000,
            p50_ns: 52_300,
            p99_ns: 101_000,
            max_ns: 1_450_000,
            received: 6_124,
            late: 3,
            ..ChannelStatus::default()
        };
        s.robots[1].health = 1;
        s.robots[1].first_safe_tick = 6_000;
        s.robots[0].first_safe_tick = u64::MAX;
        s.robots[0].tracking_error = [2.5, -1.0, 0.0];
        s.last_faults[0] = text_field("slave safe state at tick 6000");
        s.last_faults[1] = text_field("kill slave at row 998");
        View::of(0x1a2b, &s)
    }

    /// The line that starts (after the border) with `name`.
    fn line_of<'a>(lines: &'a [String], name: &str) -> &'a str {
        lines
            .iter()
            .find(|l| l.trim_start_matches('│').starts_with(name))
            .unwrap_or_else(|| panic!("no line for {name} in\n{}", lines.join("\n")))
    }

    #[test]
    fn every_channel_and_robot_has_its_line_with_its_figures() {
        let lines = screen(120, 40, |f| draw(f, &running()));
        assert!(
            lines[0].contains("run 0000000000001a2b · paper-fig4 · realtime · running"),
            "{}",
            lines[0]
        );
        assert!(lines[0].contains("tick 6123 / 20000 (30.6 %) · 6.1 s"));
        // 6.1 ms of CPU in 6.1 s.
        assert!(
            lines[1].contains("this status: 0.100 % of a CPU"),
            "{}",
            lines[1]
        );
        for c in Channel::ALL
            .into_iter()
            .filter(|c| c.driven_robot().is_none())
        {
            line_of(&lines, c.name());
        }
        let tool = Channel::SlaveTool.name();
        let line: Vec<&str> = line_of(&lines, tool).split_whitespace().collect();
        assert_eq!(line[0], format!("│{tool}"));
        let figures = [
            "1000", "52.3", "101.0", "1450.0", "6124", "0", "3", "0", "0",
        ];
        assert_eq!(line[1..10], figures);
        // A channel with no sample in the last second has no latency.
        let handle = Channel::MasterHandle.name();
        let idle: Vec<&str> = line_of(&lines, handle).split_whitespace().collect();
        assert_eq!(idle[1..5], ["0", "-", "-", "-"]);
        let master = line_of(&lines, "master ");
        assert!(master.contains("nominal") && master.contains("f_h-f_e +2.50 -1.00 N"));
        let slave = line_of(&lines, "slave ");
        assert!(slave.contains("safe state") && slave.contains("6000"));
        assert!(lines.iter().any(|l| l.contains("faults: 2")));
        let newest = lines.iter().position(|l| l.contains("slave safe state at"));
        let older = lines
            .iter()
            .position(|l| l.contains("kill slave at row 998"));
        assert!(newest.unwrap() < older.unwrap());
    }

    #[test]
    fn an_ended_run_says_how_it_ended() {
        let mut view = running();
        view.ended(Some("safe-stop: tip outside the workspace".into()));
        let lines = screen(120, 40, |f| draw(f, &view));
        assert!(
            lines[0].contains("ended: safe-stop: tip outside the workspace"),
            "{}",
            lines[0]
        );
        view.phase = Phase::Ended { outcome: None };
        let lines = screen(120, 40, |f| draw(f, &view));
        assert!(lines[0].contains("ended (no outcome reported)"));
    }

    #[test]
    fn the_picker_lists_every_set_and_marks_the_chosen_one() {
        let sets = [
            RunningSet {
                id: 1,
                folder: Some("/r/first".into()),
            },
            RunningSet {
                id: 2,
                folder: None,
            },
        ];
        let lines = screen(60, 10, |f| draw_picker(f, &sets, 1));
        assert!(lines[0].starts_with("2 running sets on this host"));
        let chosen = lines.iter().find(|l| l.contains("> ")).unwrap();
        assert!(chosen.contains("0000000000000002  ?"), "{chosen}");
        assert!(lines.iter().any(|l| l.contains("0000000000000001  first")));
    }
}
