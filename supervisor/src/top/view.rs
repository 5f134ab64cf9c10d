//! What `supervisor top` draws: one status frame as a terminal page — the flight's line,
//! the stages, the sensors, the navigation and the latest events. Pure (a status and a
//! note in, widgets out), so a test draws it into ratatui's test backend.

use icd::frames::{FdiMode, StageState};
use icd::stage::Stage;
use icd::status::{FlightPhase, NO_HEARTBEAT, StatusFrame, text_of};
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Row, Table};

/// A heartbeat older than this is shown as a warning (the stages beat every 50 ms; the
/// supervisor's hang timeout is far longer).
const HEARTBEAT_WARN_MS: f64 = 250.0;

/// What to draw.
pub struct View<'a> {
    /// The run attached to.
    pub run_id: &'a str,
    /// The latest status, if one came.
    pub status: Option<&'a StatusFrame>,
    /// What the monitor itself has to say (waiting, silence, detached).
    pub note: &'a str,
}

/// The name of a stage state code.
pub fn state_name(code: u32) -> &'static str {
    if code == NO_HEARTBEAT {
        return "not heard";
    }
    match StageState::from_code(code) {
        StageState::Starting => "starting",
        StageState::Ready => "ready",
        StageState::Running => "running",
        StageState::Done => "done",
        StageState::Failed => "failed",
        StageState::Blocked => "blocked",
    }
}

fn fdi_mode_name(code: u8) -> &'static str {
    match FdiMode::from_code(code) {
        FdiMode::DetectIsolate => "detect + isolate",
        FdiMode::DetectOnly => "detect only",
        FdiMode::NoDetection => "no detection",
        FdiMode::NoSolution => "no solution",
    }
}

/// The flight's line: run, scenario, pace, phase, progress, supervisor.
pub fn headline(run_id: &str, s: &StatusFrame) -> String {
    let pace = if s.pace == 1 { "realtime" } else { "fast" };
    let share = if s.frames_total > 0 { s.frames_navigated as f64 / s.frames_total as f64 * 100.0 } else { 0.0 };
    let late = if s.pace == 1 { format!(" · {} late", s.frames_late) } else { String::new() };
    format!(
        "run {run_id} · {} · {pace} {} Hz · {} · frame {} of {} ({share:.0} %){late}",
        text_of(&s.scenario),
        s.sensor_rate_hz,
        s.phase().name(),
        s.frames_navigated,
        s.frames_total,
    )
}

/// The supervisor's line: its pid, its take-overs, and what the monitor has to say.
fn supervisor_line(s: &StatusFrame, note: &str) -> Line<'static> {
    let mut spans = vec![Span::raw(format!("supervisor pid {} · {} take-over(s)", s.supervisor_pid, s.supervisor_restarts))];
    if !note.is_empty() {
        spans.push(Span::raw(" · "));
        spans.push(Span::styled(note.to_string(), Style::default().fg(Color::Yellow)));
    }
    Line::from(spans)
}

/// Draws the page.
pub fn draw(frame: &mut Frame, view: &View) {
    let [head, stages, middle, events, foot, _] = Layout::vertical([
        Constraint::Length(2),
        Constraint::Length(8),
        Constraint::Length(9),
        Constraint::Max(icd::status::STATUS_EVENTS as u16 + 2),
        Constraint::Length(1),
        Constraint::Min(0),
    ])
    .areas(frame.area());
    let title = Span::styled("hexad top", Style::default().add_modifier(Modifier::BOLD));
    let Some(s) = view.status else {
        frame.render_widget(Paragraph::new(vec![Line::from(vec![title, Span::raw(format!(" · run {}", view.run_id))])]), head);
        frame.render_widget(Paragraph::new(view.note), stages);
        frame.render_widget(Paragraph::new("q or Ctrl-C: detach"), foot);
        return;
    };
    let phase_style = match s.phase() {
        FlightPhase::Over => Style::default().fg(Color::Yellow),
        _ => Style::default().fg(Color::Green),
    };
    let lines =
        vec![Line::from(vec![title, Span::raw(" · "), Span::styled(headline(view.run_id, s), phase_style)]), supervisor_line(s, view.note)];
    frame.render_widget(Paragraph::new(lines), head);
    frame.render_widget(stage_table(s), stages);
    let [sensors, nav] = Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(middle);
    frame.render_widget(sensor_table(s), sensors);
    frame.render_widget(nav_page(s), nav);
    frame.render_widget(event_list(s), events);
    frame.render_widget(Paragraph::new("q or Ctrl-C: detach (the flight goes on)"), foot);
}

fn stage_table(s: &StatusFrame) -> Table<'static> {
    let rows = s.stages.iter().map(|st| {
        let name = Stage::from_code(st.stage).map_or("?", |x| x.name());
        let heard = st.state != NO_HEARTBEAT;
        let style = match st.state {
            _ if !heard => Style::default().fg(Color::DarkGray),
            c if StageState::from_code(c) == StageState::Failed => Style::default().fg(Color::Red),
            _ if st.heartbeat_age_ms > HEARTBEAT_WARN_MS => Style::default().fg(Color::Yellow),
            _ => Style::default(),
        };
        let or_dash = |text: String| if heard { text } else { "–".to_string() };
        Row::new(vec![
            name.to_string(),
            state_name(st.state).to_string(),
            or_dash(st.pid.to_string()),
            or_dash(format!("{:.0}", st.frames_per_s)),
            or_dash(st.frames_done.to_string()),
            or_dash(format!("{:.0} ms", st.heartbeat_age_ms)),
            st.restarts.to_string(),
            or_dash(format!("{:.1}", st.cpu_percent)),
            or_dash(st.deadline_misses.to_string()),
        ])
        .style(style)
    });
    let header = Row::new(["stage", "state", "pid", "frames/s", "frames", "heartbeat", "restarts", "CPU %", "late"])
        .style(Style::default().add_modifier(Modifier::BOLD));
    let widths = [16, 10, 8, 9, 10, 10, 9, 7, 6].map(Constraint::Length);
    Table::new(rows, widths).header(header).block(Block::bordered().title(" stages "))
}

fn sensor_table(s: &StatusFrame) -> Table<'static> {
    let rows = s.sensors.iter().enumerate().map(|(i, x)| {
        let out = s.nav.isolated & (1 << i) != 0;
        Row::new(vec![
            format!("{}", i + 1),
            format!("{:.2}", x.weight),
            if out { "isolated" } else { "in" }.to_string(),
            format!("{:+.1}", x.c0_mps2 / icd::UG_MPS2),
            format!("{:+.1}", x.c1 * 1e6),
        ])
        .style(if out { Style::default().fg(Color::Red) } else { Style::default() })
    });
    let header = Row::new(["sensor", "weight", "state", "c0 µg", "c1 ppm"]).style(Style::default().add_modifier(Modifier::BOLD));
    let widths = [7, 7, 9, 10, 10].map(Constraint::Length);
    Table::new(rows, widths).header(header).block(Block::bordered().title(" sensors (latest correction) "))
}

fn nav_page(s: &StatusFrame) -> Paragraph<'static> {
    let n = &s.nav;
    let lines = if n.valid == 0 {
        vec![Line::from("no navigation output yet")]
    } else {
        vec![
            Line::from(format!("frame {} · t {:.2} s", n.seq, n.t_ns as f64 * 1e-9)),
            Line::from(format!("altitude {:.3} km", n.altitude_km)),
            Line::from(format!("speed {:.2} m/s", n.speed_mps)),
            Line::from(format!("apogee {:.1} km · perigee {:.1} km", n.apogee_km, n.perigee_km)),
            Line::from(format!("inclination {:.3}°", n.inclination_deg)),
            Line::from(format!("{}{}", fdi_mode_name(n.fdi_mode), if n.coasting == 1 { " · coasting on gravity" } else { "" })),
        ]
    };
    Paragraph::new(lines).block(Block::bordered().title(" navigation "))
}

fn event_list(s: &StatusFrame) -> Paragraph<'static> {
    let lines: Vec<Line> = s
        .events()
        .iter()
        .rev()
        .map(|e| {
            let sensor = if e.sensor > 0 { format!(" sensor {}", e.sensor) } else { String::new() };
            let process = text_of(&e.process);
            let by = if process.is_empty() { String::new() } else { format!(" [{process}]") };
            Line::from(format!("{:>9.3} s  {}{sensor}{by}: {}", e.t_s, text_of(&e.kind), text_of(&e.detail)))
        })
        .collect();
    let title = format!(" latest events, newest first ({} in all) ", s.events_total);
    Paragraph::new(if lines.is_empty() { vec![Line::from("none yet")] } else { lines }).block(Block::bordered().title(title))
}

#[cfg(test)]
mod tests {
    use super::*;
    use icd::status::{EventLine, put_text};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn screen(view: &View, w: u16, h: u16) -> String {
        let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
        t.draw(|f| draw(f, view)).unwrap();
        let buf = t.backend().buffer().clone();
        (0..h).map(|y| (0..w).map(|x| buf[(x, y)].symbol().to_string()).collect::<String>() + "\n").collect()
    }

    fn status() -> StatusFrame {
        let mut s = StatusFrame {
            frames_navigated: 1200,
            frames_total: 2400,
            pace: 1,
            sensor_rate_hz: 400,
            phase: 1,
            supervisor_pid: 42,
            ..Default::default()
        };
        put_text(&mut s.scenario, "stand");
        for (slot, stage) in s.stages.iter_mut().zip(Stage::GRAPH) {
            slot.stage = stage as u32;
            slot.state = StageState::Running as u32;
            slot.pid = 1000 + stage as u32;
            slot.frames_per_s = 400.0;
            slot.heartbeat_age_ms = 12.0;
        }
        s.stages[4].state = NO_HEARTBEAT;
        s.sensors[2].c0_mps2 = 50.0 * icd::UG_MPS2;
        s.sensors[2].c1 = -3e-6;
        s.nav = icd::status::NavStatus {
            valid: 1,
            altitude_km: 0.25,
            isolated: 0b10_0000,
            seq: 1199,
            t_ns: 3_000_000_000,
            ..Default::default()
        };
        let mut e = EventLine { t_s: 2.5, sensor: 6, ..Default::default() };
        put_text(&mut e.kind, "isolated");
        put_text(&mut e.process, "fdi-weigher");
        put_text(&mut e.detail, "by operator command");
        s.events[0] = e;
        s.events_shown = 1;
        s.events_total = 7;
        s
    }

    #[test]
    fn the_page_shows_every_stage_sensor_the_navigation_and_the_events() {
        let s = status();
        let text = screen(&View { run_id: "r1", status: Some(&s), note: "" }, 140, 40);
        assert!(text.contains("run r1 · stand · realtime 400 Hz · flying · frame 1200 of 2400 (50 %) · 0 late"), "{text}");
        assert!(text.contains("supervisor pid 42 · 0 take-over(s)"), "{text}");
        for stage in Stage::GRAPH {
            assert!(text.contains(stage.name()), "{stage}: {text}");
        }
        assert!(
            text.contains(&format!("{}", 1000 + Stage::SensorEmulator as u32)) && text.contains("running") && text.contains("not heard"),
            "{text}"
        );
        assert!(text.contains("+50.0") && text.contains("-3.0"), "sensor 3's c0 in µg, c1 in ppm: {text}");
        assert!(text.contains("isolated"), "{text}");
        assert!(text.contains("altitude 0.250 km") && text.contains("frame 1199 · t 3.00 s"), "{text}");
        assert!(text.contains("2.500 s  isolated sensor 6 [fdi-weigher]: by operator command"), "{text}");
        assert!(text.contains("(7 in all)"), "{text}");
    }

    #[test]
    fn before_the_first_status_the_note_says_why() {
        let text = screen(&View { run_id: "r1", status: None, note: "waiting for the supervisor's first status" }, 80, 24);
        assert!(text.contains("run r1") && text.contains("waiting for the supervisor's first status"), "{text}");
    }

    #[test]
    fn state_names_cover_every_code() {
        assert_eq!(state_name(NO_HEARTBEAT), "not heard");
        assert_eq!(state_name(StageState::Blocked as u32), "blocked");
        assert_eq!(state_name(StageState::Failed as u32), "failed");
        assert_eq!(fdi_mode_name(FdiMode::DetectOnly as u8), "detect only");
    }
}
