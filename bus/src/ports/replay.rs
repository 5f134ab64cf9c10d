//! The replay side of the frame streams: a producer keeps its last frames to send again to
//! a restarted consumer ([`ReplayOutbox`]), and a consumer hands each seq on once, in
//! order, whatever the replays repeat ([`SeqInbox`]).

use super::{BusError, Connect, Inbox, Outbox};
use icd::frames::Sequenced;
use iceoryx2::prelude::*;
use std::fmt::Debug;

/// Frames a producer keeps after sending them, to replay to a restarted consumer: more
/// than a consumer can hold (its buffer: 16 slices of 64) plus how far its last heartbeat
/// can lag behind it in fast pace (50 ms at ~500 000 frames/s).
pub const REPLAY_FRAMES: usize = 1 << 16;

/// An [`Outbox`] of a frame stream that keeps its last [`REPLAY_FRAMES`] frames.
pub struct ReplayOutbox<T: ZeroCopySend + Debug + Copy + Sequenced + 'static> {
    outbox: Outbox<T>,
    ring: std::cell::RefCell<std::collections::VecDeque<T>>,
}

impl<T: ZeroCopySend + Debug + Copy + Sequenced + 'static> ReplayOutbox<T> {
    pub fn new(outbox: Outbox<T>) -> Self {
        ReplayOutbox { outbox, ring: std::cell::RefCell::new(std::collections::VecDeque::with_capacity(REPLAY_FRAMES)) }
    }

    pub fn send(&self, frames: &[T]) -> Result<(), BusError> {
        {
            let mut ring = self.ring.borrow_mut();
            let kept = &frames[frames.len().saturating_sub(REPLAY_FRAMES)..];
            let excess = (ring.len() + kept.len()).saturating_sub(REPLAY_FRAMES);
            ring.drain(..excess);
            ring.extend(kept.iter().copied());
        }
        self.outbox.send(frames)
    }

    /// Sends again every kept frame from `seq` on; returns how many, or the oldest seq
    /// still kept when `seq` is older (the replay is then incomplete).
    ///
    /// Straight from the ring, without a copy (BU-9): the kept frames are in seq order, so
    /// those from `seq` on are its tail, at most two slices of its storage. Collected into
    /// a `Vec`, a replay of the whole ring (64 Ki frames, ~13 MB of nav frames) was a fresh
    /// allocation whose every page faulted on first touch, in a stage just taken over.
    pub fn replay_from(&self, seq: u64) -> Result<Result<usize, u64>, BusError> {
        let ring = self.ring.borrow();
        let oldest = ring.front().map_or(seq, |f| f.seq());
        let from = ring.partition_point(|f| f.seq() < seq);
        let (front, back) = ring.as_slices();
        let (front, back) = if from <= front.len() { (&front[from..], back) } else { (&front[..0], &back[from - front.len()..]) };
        self.outbox.send(front)?;
        self.outbox.send(back)?;
        Ok(if oldest > seq { Err(oldest) } else { Ok(front.len() + back.len()) })
    }
}

impl<T: ZeroCopySend + Debug + Copy + Sequenced + 'static> Connect for ReplayOutbox<T> {
    fn connect(&self) -> Result<(), BusError> {
        self.outbox.connect()
    }
}

/// An [`Inbox`] of a frame stream that hands on each seq once, in order: replays after a
/// restart repeat frames, which are dropped here.
pub struct SeqInbox<T: ZeroCopySend + Debug + Copy + Sequenced + 'static> {
    inbox: Inbox<T>,
    next: std::cell::Cell<u64>,
    /// Age at receipt past which a frame counts as old (see `Heartbeat::input_frames_old`).
    old_after_ns: u64,
    /// Waiting for the frame `next` itself (a replay asked for): later ones that come
    /// first are not taken — they are in the replay, which follows them.
    resync: std::cell::Cell<bool>,
}

impl<T: ZeroCopySend + Debug + Copy + Sequenced + 'static> SeqInbox<T> {
    /// Frames before `next` are taken as already had.
    pub fn new(inbox: Inbox<T>, next: u64) -> Self {
        SeqInbox { inbox, next: std::cell::Cell::new(next), old_after_ns: icd::frames::OLD_INPUT_NS, resync: std::cell::Cell::new(false) }
    }

    /// Takes nothing until the frame `next` comes (BU-10): for a consumer that joins a
    /// running stream and asks its producer for a replay from `next`. The producer's new
    /// frames can reach it before the replay does (a publisher connects to a new subscriber
    /// on its next send); the replay sends them again, in order, after the missed ones.
    pub fn awaiting_replay(self) -> Self {
        self.resync.set(true);
        self
    }

    /// For a stage that waits longer by design (woken lazily, see
    /// [`icd::services::old_input_ns`]).
    pub fn old_after_ns(self, old_after_ns: u64) -> Self {
        SeqInbox { old_after_ns, ..self }
    }

    /// The seq expected next.
    pub fn next(&self) -> u64 {
        self.next.get()
    }

    /// Like [`Inbox::drain_while`], skipping repeats (a skipped frame does not count).
    pub fn drain_while(&self, mut f: impl FnMut(&T) -> bool) -> Result<usize, BusError> {
        let mut n = 0;
        // One clock reading for the batch: the ages are for the slow-stage signal, not a
        // latency measurement.
        let now_ns = icd::frames::monotonic_ns();
        let (mut aged, mut old) = (0u64, 0u64);
        self.inbox.drain_while(|frame| {
            if frame.seq() < self.next.get() {
                return true;
            }
            if self.resync.get() {
                if frame.seq() != self.next.get() {
                    return true;
                }
                self.resync.set(false);
            }
            if frame.t_emit_ns() != 0 {
                aged += 1;
                old += (now_ns.saturating_sub(frame.t_emit_ns()) > self.old_after_ns) as u64;
            }
            if frame.seq() > self.next.get() {
                // Never silent: the stage's own frame guard raises it as a frame_gap too.
                tracing::warn!(topic = self.inbox.topic, expected = self.next.get(), got = frame.seq(), "frames missing");
            }
            self.next.set(frame.seq() + 1);
            n += 1;
            f(frame)
        })?;
        crate::stage_loop::note_input_frames(aged, old);
        Ok(n)
    }

    pub fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize, BusError> {
        self.drain_while(|frame| {
            f(frame);
            true
        })
    }
}

impl<T: ZeroCopySend + Debug + Copy + Sequenced + 'static> Connect for SeqInbox<T> {
    fn connect(&self) -> Result<(), BusError> {
        self.inbox.connect()
    }
}
