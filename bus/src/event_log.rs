//! A stage's events, numbered and kept: the supervisor that adopts a flight (DESIGN §12)
//! asks each stage for the events it missed while no supervisor was there, and tells a
//! repeat from a new one by its number.

use crate::ports::{BusError, Connect, Outbox};
use icd::frames::EventFrame;
use std::cell::{Cell, RefCell};
use std::collections::VecDeque;

/// Events kept for a replay: a flight raises a few hundred (detections, isolations,
/// updates); the supervisor is away for seconds.
pub const KEPT_EVENTS: usize = 1024;

/// The events outbox of a stage.
pub struct EventLog {
    outbox: Outbox<EventFrame>,
    next_number: Cell<u32>,
    /// The last [`KEPT_EVENTS`] sent, oldest first (made before the flight: no allocation).
    kept: RefCell<VecDeque<EventFrame>>,
}

impl EventLog {
    pub fn new(outbox: Outbox<EventFrame>) -> EventLog {
        EventLog { outbox, next_number: Cell::new(0), kept: RefCell::new(VecDeque::with_capacity(KEPT_EVENTS)) }
    }

    /// Numbers each event (whatever number it carried), keeps it and sends it.
    pub fn send(&self, events: &[EventFrame]) -> Result<(), BusError> {
        for e in events {
            let numbered = EventFrame { number: self.next_number.get(), ..*e };
            self.next_number.set(numbered.number.wrapping_add(1));
            {
                let mut kept = self.kept.borrow_mut();
                if kept.len() == KEPT_EVENTS {
                    kept.pop_front();
                }
                kept.push_back(numbered);
            }
            self.outbox.send(&[numbered])?;
        }
        Ok(())
    }

    /// Events sent so far.
    pub fn sent(&self) -> u32 {
        self.next_number.get()
    }

    /// Sends again every kept event numbered `from` or later; returns how many, or the
    /// oldest number still kept when `from` is older (those before it are lost, and the
    /// receiver sees the gap in the numbers).
    pub fn replay_from(&self, from: u32) -> Result<Result<usize, u32>, BusError> {
        let kept = self.kept.borrow();
        let mut n = 0;
        for e in kept.iter().filter(|e| e.number >= from) {
            self.outbox.send(&[*e])?;
            n += 1;
        }
        let oldest = kept.front().map_or(from, |e| e.number);
        Ok(if oldest > from { Err(oldest) } else { Ok(n) })
    }
}

impl Connect for EventLog {
    fn connect(&self) -> Result<(), BusError> {
        self.outbox.connect()
    }
}
