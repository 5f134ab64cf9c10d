//! Ports of the run's services held by processes outside the graph: named once each in an
//! event, never waited for nor listened to (`bus::admission`). A child module of `graph`,
//! as it looks at the flight's private state.

use super::*;

/// How often the flight loop looks over the run's ports for foreign ones.
const FOREIGN_SCAN: Duration = Duration::from_millis(200);

impl Flight<'_> {
    /// Names, once each, the ports of the run held by processes outside the graph (a
    /// look over every service every [`FOREIGN_SCAN`]). They cannot stall the flight nor
    /// feed it (`bus::admission`); the event says they were there.
    pub(super) fn note_foreign_ports(&mut self) {
        if self.last_foreign_scan.elapsed() < FOREIGN_SCAN {
            return;
        }
        self.last_foreign_scan = Instant::now();
        for p in self.services.foreign_ports() {
            if !self.foreign_seen.insert(p.port_id) {
                continue;
            }
            let command = bus::admission::command_of(p.pid);
            let what = match p.kind {
                "subscriber" => "it is given frames only while it keeps up; the flight never waits for it",
                "publisher" => "what it sends is dropped on receipt, never used",
                _ => "its wake-ups are not the graph's; no frame depends on them",
            };
            tracing::warn!(service = %p.service, kind = p.kind, pid = p.pid, %command, "a foreign port on the run's services");
            let seq = self.recorder.navigated();
            self.recorder.on_supervision(Event {
                t_s: self.t_ns(seq) as f64 * 1e-9,
                kind: "foreign_port".into(),
                sensor: None,
                process: Some(format!("{command} (pid {})", p.pid)),
                detail: format!("a {} on {} held by a process outside the graph (pid {}, {command}): {what}", p.kind, p.service, p.pid),
                seq,
            });
        }
    }
}
