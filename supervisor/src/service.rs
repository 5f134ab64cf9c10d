//! The supervisor as a service (DESIGN §12): the sd_notify protocol, spoken by the supervisor
//! alone, when the service manager gave it a `NOTIFY_SOCKET`.
//!
//! - `READY=1` once every stage is attached and the flight has begun (after Go).
//! - `WATCHDOG=1` every half `WATCHDOG_USEC`, but only while every stage is healthy (each
//!   beat within [`HEALTHY_SILENCE`], none being restarted) — the pattern of F Prime's Health
//!   component: the watchdog is fed by the supervisor's own loop and gated on the stages, so
//!   a hung supervisor, or a hung stage that the restart policy cannot bring back, stops the
//!   pings and the service manager restarts the service.
//! - `STATUS=` once a second: the phase, the frames navigated, the sensors isolated.
//! - `STOPPING=1` when the flight ends.
//!
//! The stages never inherit `NOTIFY_SOCKET` (nor the watchdog's variables): the spawner
//! removes them ([`CHILD_ENV_REMOVED`]). `sd-notify` allocates per message: this runs on the
//! supervisor's loop, off every stage's real-time path, a few times a second at most.

use sd_notify::NotifyState;
use std::time::{Duration, Instant};

/// The variables of the protocol a child must not inherit.
pub const CHILD_ENV_REMOVED: [&str; 3] = ["NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID"];

/// A stage whose last heartbeat is older than this is not known to be healthy: no ping until
/// it beats again (three heartbeat periods: one late beat is noise, three are a stage that
/// has stopped — long before the hang timeout has it killed).
pub const HEALTHY_SILENCE: Duration = Duration::from_millis(3 * bus::stage_loop::HEARTBEAT_PERIOD.as_millis() as u64);

/// How often `STATUS=` is sent.
pub const STATUS_PERIOD: Duration = Duration::from_secs(1);

/// The service manager's side of the flight: a no-op without `NOTIFY_SOCKET`.
#[derive(Debug)]
pub struct ServiceManager {
    enabled: bool,
    /// Half the watchdog timeout, when the manager asked for pings.
    ping_every: Option<Duration>,
    last_ping: Option<Instant>,
    last_status: Option<Instant>,
    ready: bool,
}

impl ServiceManager {
    /// From the environment the service manager set (read once, at start).
    pub fn from_env() -> ServiceManager {
        let enabled = std::env::var_os("NOTIFY_SOCKET").is_some();
        let watchdog = if enabled { sd_notify::watchdog_enabled() } else { None };
        ServiceManager::new(enabled, watchdog)
    }

    pub fn new(enabled: bool, watchdog: Option<Duration>) -> ServiceManager {
        let ping_every = watchdog.filter(|w| !w.is_zero()).map(|w| w / 2);
        if enabled {
            tracing::info!(?ping_every, "a service manager is listening (NOTIFY_SOCKET)");
        }
        ServiceManager { enabled, ping_every, last_ping: None, last_status: None, ready: false }
    }

    pub fn ping_every(&self) -> Option<Duration> {
        self.ping_every
    }

    fn send(&self, states: &[NotifyState]) {
        if !self.enabled {
            return;
        }
        if let Err(e) = sd_notify::notify(states) {
            tracing::warn!("sd_notify: {e}");
        }
    }

    /// The flight has begun with every stage attached.
    pub fn ready(&mut self, now: Instant, status: &str) {
        self.ready = true;
        self.last_ping = Some(now);
        self.last_status = Some(now);
        let mut states = vec![NotifyState::Ready, NotifyState::Status(status)];
        if self.ping_every.is_some() {
            states.push(NotifyState::Watchdog);
        }
        self.send(&states);
    }

    /// Called on every pass of the supervisor's loop: a ping when one is due and every
    /// stage is `healthy`, the status when it is due. Returns what it sent (for the tests).
    pub fn tick(&mut self, now: Instant, healthy: bool, status: impl FnOnce() -> String) -> Sent {
        if !self.enabled || !self.ready {
            return Sent::default();
        }
        let due = |last: Option<Instant>, every: Duration| last.is_none_or(|t| now.saturating_duration_since(t) >= every);
        let ping = healthy && self.ping_every.is_some_and(|every| due(self.last_ping, every));
        let status = due(self.last_status, STATUS_PERIOD).then(status);
        if ping {
            self.last_ping = Some(now);
        }
        if status.is_some() {
            self.last_status = Some(now);
        }
        let mut states = Vec::new();
        if ping {
            states.push(NotifyState::Watchdog);
        }
        if let Some(s) = &status {
            states.push(NotifyState::Status(s));
        }
        if !states.is_empty() {
            self.send(&states);
        }
        Sent { ping, status: status.is_some() }
    }

    /// The flight is over (whatever ended it).
    pub fn stopping(&mut self, status: &str) {
        self.send(&[NotifyState::Stopping, NotifyState::Status(status)]);
    }
}

/// What one [`ServiceManager::tick`] sent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Sent {
    pub ping: bool,
    pub status: bool,
}

/// The `STATUS=` text: the phase, the frames navigated and the sensors isolated (1-based).
pub fn status_line(phase: &str, navigated: u64, total: u64, isolated: icd::frames::SensorMask) -> String {
    let sensors: Vec<String> = (0..icd::ACCELS).filter(|i| isolated & (1 << i) != 0).map(|i| (i + 1).to_string()).collect();
    let isolated = if sensors.is_empty() { "none".to_string() } else { sensors.join(", ") };
    format!("{phase}: {navigated} of {total} frames navigated; isolated: {isolated}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pings_every_half_timeout_only_while_healthy_and_only_once_ready() {
        let mut m = ServiceManager::new(true, Some(Duration::from_millis(400)));
        assert_eq!(m.ping_every(), Some(Duration::from_millis(200)));
        let t0 = Instant::now();
        // Nothing before READY.
        assert_eq!(m.tick(t0, true, String::new), Sent::default());
        m.ready(t0, "flying");
        let at = |ms| t0 + Duration::from_millis(ms);
        assert!(!m.tick(at(199), true, String::new).ping);
        assert!(m.tick(at(200), true, String::new).ping);
        // Unhealthy: no ping however late; healthy again: one at once.
        assert!(!m.tick(at(450), false, String::new).ping);
        assert!(!m.tick(at(900), false, String::new).ping);
        assert!(m.tick(at(901), true, String::new).ping);
        assert!(!m.tick(at(950), true, String::new).ping);
    }

    #[test]
    fn the_status_goes_once_a_second_healthy_or_not() {
        let mut m = ServiceManager::new(true, None);
        let t0 = Instant::now();
        m.ready(t0, "flying");
        let at = |ms| t0 + Duration::from_millis(ms);
        assert_eq!(m.tick(at(999), false, || "x".into()), Sent { ping: false, status: false });
        assert_eq!(m.tick(at(1000), false, || "x".into()), Sent { ping: false, status: true });
        assert_eq!(m.tick(at(1500), true, || "x".into()), Sent { ping: false, status: false }, "no watchdog asked for");
    }

    #[test]
    fn without_a_socket_nothing_is_sent_and_a_zero_timeout_asks_no_pings() {
        let mut m = ServiceManager::new(false, Some(Duration::from_millis(400)));
        m.ready(Instant::now(), "flying");
        assert_eq!(m.tick(Instant::now() + Duration::from_secs(5), true, || "x".into()), Sent::default());
        assert_eq!(ServiceManager::new(true, Some(Duration::ZERO)).ping_every(), None);
    }

    #[test]
    fn the_status_names_the_phase_the_frames_and_the_isolated_sensors() {
        assert_eq!(status_line("flying", 10, 20, 0), "flying: 10 of 20 frames navigated; isolated: none");
        assert_eq!(status_line("flying", 10, 20, 0b100_100), "flying: 10 of 20 frames navigated; isolated: 3, 6");
    }
}
