//! Live sample packets as the flight's samples (`[source] kind = "udp"`, DESIGN §11): the
//! state machine between the socket and the raw stream, with no socket in it.
//!
//! The first good packet is flight sample 0; after it, packet `seq0 + k` is sample k at
//! flight time (k + 1)·dt. A packet that skips ahead is a loss: the samples it skipped are
//! flown by holding the last one (as a log's gap is), with one `frame_gap` event. A packet
//! behind the stream is either a repeat (its sample came already) or late (its slot was
//! flown held meanwhile); both are dropped, since the navigation has already integrated that
//! slot and cannot take it back. A datagram that is not a sample packet, or one of another
//! sample interval, is malformed. Every case is counted; none stops the flight.

use icd::frames::{EventFrame, RawFrame};
use icd::guard::BadFrameCause;
use icd::packet::{PacketFault, SamplePacket};
use icd::source::{GAP_HELD, GAP_SILENCE, gap_event};
use icd::stage::Stage;

/// How many recent samples' arrival is remembered to tell a repeat from a late packet.
pub const WINDOW: u64 = 1024;

/// What the stream has seen, by packet.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct UdpCounts {
    /// Datagrams handed in.
    pub datagrams: u64,
    /// Packets that became the flight's samples.
    pub accepted: u64,
    /// Samples no packet came for in time (flown held).
    pub lost: u64,
    /// Packets of a sample that had come already.
    pub repeated: u64,
    /// Packets of a sample flown held before they came (out of order, or late).
    pub late: u64,
    /// Datagrams that are not sample packets, or of another sample interval.
    pub malformed: u64,
}

/// What one datagram was.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Arrival {
    /// The next sample, after `held` samples lost before it.
    Sample {
        held: u64,
    },
    Repeated {
        seq: u64,
    },
    Late {
        seq: u64,
    },
    Malformed(PacketFault),
    /// A good packet of another sample interval (its dt_ns).
    OffRate(u64),
}

/// The packet stream of one flight.
#[derive(Debug, Clone)]
pub struct PacketStream {
    dt_ns: u64,
    /// The sender's seq minus the flight sample it carries, once the first good packet
    /// came (i128: a stage restarted mid-flight takes its first packet as the sample it
    /// resumes at, whatever the sender's numbering).
    offset: Option<i128>,
    /// The flight sample the next packet should carry.
    next: u64,
    /// Arrival bits of the last [`WINDOW`] samples (bit k % WINDOW: sample k came by packet).
    came: [u64; (WINDOW / 64) as usize],
    last: RawFrame,
    /// Held copies still to hand out before `pending`.
    held_left: u64,
    pending: Option<RawFrame>,
    counts: UdpCounts,
}

impl PacketStream {
    pub fn new(dt_ns: u64) -> PacketStream {
        PacketStream::resuming_at(dt_ns, 0)
    }

    /// A stream whose first packet is flight sample `next` (a restarted stage: the packets
    /// of its outage are gone, as on any live link).
    pub fn resuming_at(dt_ns: u64, next: u64) -> PacketStream {
        PacketStream {
            dt_ns,
            offset: None,
            next,
            came: [0; (WINDOW / 64) as usize],
            last: RawFrame::default(),
            held_left: 0,
            pending: None,
            counts: UdpCounts::default(),
        }
    }

    pub fn counts(&self) -> UdpCounts {
        self.counts
    }

    /// The sender's seq minus the flight sample it carries (a stream from the flight's
    /// start: the sender's seq of sample 0); none before the first good packet.
    pub fn first_seq(&self) -> Option<i128> {
        self.offset
    }

    /// The flight sample the next packet should carry.
    pub fn next_sample(&self) -> u64 {
        self.next
    }

    /// The event an arrival raises (none for a packet in order), at the flight sample the
    /// stream is at: a loss is a `frame_gap` (value: samples held, value2 = 1), a repeat, a
    /// late packet and a malformed datagram are `bad_frame`s of their cause. Call it right
    /// after [`PacketStream::on_datagram`], before [`PacketStream::pop`].
    pub fn event_of(&self, arrival: Arrival) -> Option<EventFrame> {
        let (seq, t_ns, stage) = (self.next, (self.next + 1) * self.dt_ns, Stage::SensorEmulator);
        Some(match arrival {
            Arrival::Sample { held: 0 } => return None,
            Arrival::Sample { held } => gap_event(seq, self.dt_ns, held as f64, GAP_HELD),
            Arrival::Repeated { seq: sent } => BadFrameCause::Repeat.event(stage, seq, t_ns, sent as f64),
            Arrival::Late { seq: sent } => BadFrameCause::LatePacket.event(stage, seq, t_ns, sent as f64),
            Arrival::Malformed(fault) => BadFrameCause::MalformedPacket.event(stage, seq, t_ns, fault.code()),
            Arrival::OffRate(_) => BadFrameCause::MalformedPacket.event(stage, seq, t_ns, PacketFault::OFF_RATE),
        })
    }

    /// The `frame_gap` event that ends a flight whose source fell silent (value: seconds
    /// without a datagram; value2 = 2) at the sample the stream is at.
    pub fn silence_event(&self, silent_s: f64) -> EventFrame {
        gap_event(self.next, self.dt_ns, silent_s, GAP_SILENCE)
    }

    /// Whether samples are waiting in [`PacketStream::pop`]: hand them out before the next
    /// datagram (one datagram's samples at a time keeps the order exact).
    pub fn has_pending(&self) -> bool {
        self.pending.is_some()
    }

    /// Takes one datagram. Its samples (held copies for a loss, then its own) wait in
    /// [`PacketStream::pop`]; call only when nothing is pending.
    pub fn on_datagram(&mut self, bytes: &[u8]) -> Arrival {
        debug_assert!(self.pending.is_none(), "hand out the last datagram's samples first");
        self.counts.datagrams += 1;
        let p = match SamplePacket::decode(bytes) {
            Ok(p) => p,
            Err(fault) => {
                self.counts.malformed += 1;
                return Arrival::Malformed(fault);
            }
        };
        if p.dt_ns != self.dt_ns {
            self.counts.malformed += 1;
            return Arrival::OffRate(p.dt_ns);
        }
        let offset = *self.offset.get_or_insert(p.seq as i128 - self.next as i128);
        let Ok(k) = u64::try_from(p.seq as i128 - offset) else {
            // Before the first packet of the flight: its slot never existed here.
            self.counts.late += 1;
            return Arrival::Late { seq: p.seq };
        };
        if k < self.next {
            let remembered = self.next - k <= WINDOW;
            if remembered && self.came(k) {
                self.counts.repeated += 1;
                return Arrival::Repeated { seq: p.seq };
            }
            self.counts.late += 1;
            return Arrival::Late { seq: p.seq };
        }
        let held = k - self.next;
        self.counts.lost += held;
        self.counts.accepted += 1;
        self.held_left = held;
        self.pending = Some(RawFrame {
            seq: k,
            t_ns: (k + 1) * self.dt_ns,
            t_emit_ns: 0,
            dt_ns: self.dt_ns,
            accel_mps2: p.accel_mps2,
            gyro_rad: p.gyro_rad,
        });
        Arrival::Sample { held }
    }

    /// The next flight sample of the last datagram: held copies of the last sample for
    /// each one lost (numbered and timed as their own slots), then the packet's own.
    pub fn pop(&mut self) -> Option<RawFrame> {
        let own = self.pending?;
        let k = self.next;
        self.next += 1;
        self.mark(k, self.held_left == 0);
        if self.held_left > 0 {
            self.held_left -= 1;
            return Some(RawFrame { seq: k, t_ns: (k + 1) * self.dt_ns, ..self.last });
        }
        self.pending = None;
        self.last = own;
        Some(own)
    }

    fn came(&self, k: u64) -> bool {
        let bit = k % WINDOW;
        self.came[(bit / 64) as usize] & (1 << (bit % 64)) != 0
    }

    fn mark(&mut self, k: u64, came: bool) {
        let bit = k % WINDOW;
        let word = &mut self.came[(bit / 64) as usize];
        if came {
            *word |= 1 << (bit % 64);
        } else {
            *word &= !(1 << (bit % 64));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use icd::frames::EventKind;

    const DT: u64 = 2_500_000;

    fn packet(seq: u64) -> [u8; icd::packet::PACKET_BYTES] {
        SamplePacket { seq, t_ns: 123, dt_ns: DT, accel_mps2: [seq as f64; 6], gyro_rad: [1e-6; 3] }.encode()
    }

    /// Feeds datagrams and returns what the flight got: (seq, accelerometer 1) per sample.
    fn fly(stream: &mut PacketStream, datagrams: &[Vec<u8>]) -> Vec<(u64, f64)> {
        let mut got = Vec::new();
        for d in datagrams {
            stream.on_datagram(d);
            while let Some(r) = stream.pop() {
                assert_eq!((r.t_ns, r.dt_ns), ((r.seq + 1) * DT, DT));
                got.push((r.seq, r.accel_mps2[0]));
            }
        }
        got
    }

    #[test]
    fn packets_in_order_are_the_samples_numbered_from_the_first() {
        let mut s = PacketStream::new(DT);
        let got = fly(&mut s, &[100, 101, 102].map(|k| packet(k).to_vec()));
        assert_eq!(got, [(0, 100.0), (1, 101.0), (2, 102.0)]);
        assert_eq!(s.counts(), UdpCounts { datagrams: 3, accepted: 3, ..UdpCounts::default() });
        assert_eq!(s.first_seq(), Some(100));
        assert_eq!(s.next_sample(), 3);
        assert!(!s.has_pending());
        s.on_datagram(&packet(105));
        assert!(s.has_pending(), "two held and its own to hand out");
        while s.pop().is_some() {}
        assert!(!s.has_pending() && s.next_sample() == 6);
    }

    /// A restarted stage: its first packet is the sample it resumes at.
    #[test]
    fn a_resumed_stream_numbers_from_where_the_flight_is() {
        let mut s = PacketStream::resuming_at(DT, 500);
        let got = fly(&mut s, &[3, 4, 6].map(|k| packet(k).to_vec()));
        assert_eq!(got, [(500, 3.0), (501, 4.0), (502, 4.0), (503, 6.0)]);
        assert_eq!(s.on_datagram(&packet(2)), Arrival::Late { seq: 2 });
    }

    /// Each arrival's event names the sample the stream is at and the cause.
    #[test]
    fn every_arrival_but_an_ordered_one_raises_its_event() {
        let mut s = PacketStream::new(DT);
        fly(&mut s, &[packet(0).to_vec()]);
        let a = s.on_datagram(&packet(3));
        let gap = s.event_of(a).unwrap();
        assert_eq!((gap.kind, gap.seq, gap.t_ns, gap.value, gap.value2), (EventKind::FrameGap as u32, 1, 2 * DT, 2.0, 1.0));
        while s.pop().is_some() {}
        let a = s.on_datagram(&packet(3));
        let e = s.event_of(a).unwrap();
        assert_eq!(
            (e.kind, e.seq, e.t_ns, e.value, e.value2),
            (EventKind::BadFrame as u32, 4, 5 * DT, 3.0, BadFrameCause::Repeat as u32 as f64)
        );
        assert_eq!(e.stage, Stage::SensorEmulator as u32);
        let e = s.event_of(s.clone().on_datagram(&packet(1))).unwrap();
        assert_eq!(e.value2, BadFrameCause::LatePacket as u32 as f64);
        let e = s.event_of(s.clone().on_datagram(b"x")).unwrap();
        assert_eq!((e.value, e.value2), (1.0, BadFrameCause::MalformedPacket as u32 as f64));
        assert!(s.event_of(s.clone().on_datagram(&packet(4))).is_none());
        let quiet = s.silence_event(2.5);
        assert_eq!(
            (quiet.kind, quiet.seq, quiet.t_ns, quiet.value, quiet.value2),
            (EventKind::FrameGap as u32, 4, 5 * DT, 2.5, GAP_SILENCE)
        );
        let mut off = SamplePacket::decode(&packet(4)).unwrap();
        off.dt_ns = DT / 2;
        let e = s.event_of(s.clone().on_datagram(&off.encode())).unwrap();
        assert_eq!((e.value, e.value2), (PacketFault::OFF_RATE, BadFrameCause::MalformedPacket as u32 as f64));
    }

    /// A loss is held; the same packet again is a repeat; a packet of a held slot is late;
    /// garbage and another rate are malformed. The flight's samples stay one per slot.
    #[test]
    fn losses_are_held_and_repeats_late_and_garbage_counted_and_dropped() {
        let mut s = PacketStream::new(DT);
        let mut other_rate = SamplePacket::decode(&packet(3)).unwrap();
        other_rate.dt_ns = 1_000_000;
        let datagrams = vec![
            packet(0).to_vec(),
            packet(1).to_vec(),
            packet(4).to_vec(), // 2 and 3 lost: held from 1
            packet(4).to_vec(), // repeat
            packet(2).to_vec(), // late: its slot was flown held
            b"not a packet".to_vec(),
            other_rate.encode().to_vec(),
            packet(5).to_vec(),
        ];
        let got = fly(&mut s, &datagrams);
        assert_eq!(got, [(0, 0.0), (1, 1.0), (2, 1.0), (3, 1.0), (4, 4.0), (5, 5.0)]);
        assert_eq!(s.counts(), UdpCounts { datagrams: 8, accepted: 4, lost: 2, repeated: 1, late: 1, malformed: 2 });
        // A held slot that later gets its packet stays late, even when it comes again.
        assert_eq!(s.on_datagram(&packet(3)), Arrival::Late { seq: 3 });
        assert_eq!(s.on_datagram(&packet(1)), Arrival::Repeated { seq: 1 });
    }

    #[test]
    fn a_packet_from_before_the_window_or_the_flight_is_late() {
        let mut s = PacketStream::new(DT);
        let all: Vec<Vec<u8>> = (10..10 + WINDOW + 5).map(|k| packet(k).to_vec()).collect();
        fly(&mut s, &all);
        // Sample 0 came, but so long ago that it is no longer remembered: late, not a repeat.
        assert_eq!(s.on_datagram(&packet(10)), Arrival::Late { seq: 10 });
        assert_eq!(s.on_datagram(&packet(10 + 5)), Arrival::Repeated { seq: 15 });
        assert_eq!(s.on_datagram(&packet(3)), Arrival::Late { seq: 3 });
    }
    /// Whatever comes (random seqs around the stream, random bytes, cut packets), the
    /// stream never panics, hands out exactly one sample per slot up to the furthest
    /// accepted seq, and every datagram is counted once.
    #[test]
    fn any_datagram_stream_keeps_the_books() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
        let mut s = PacketStream::new(DT);
        let mut flown = 0u64;
        for _ in 0..20_000 {
            let d: Vec<u8> = match rng.random_range(0..4) {
                0 => (0..rng.random_range(0..200)).map(|_| rng.random()).collect(),
                1 => packet(s.next_sample().saturating_sub(5) + rng.random_range(0..8)).to_vec(),
                2 => packet(s.next_sample() + rng.random_range(0..3)).to_vec(),
                _ => {
                    let mut p = packet(s.next_sample()).to_vec();
                    p.truncate(rng.random_range(0..104));
                    p
                }
            };
            s.on_datagram(&d);
            while let Some(r) = s.pop() {
                assert_eq!(r.seq, flown);
                flown += 1;
            }
        }
        let c = s.counts();
        assert_eq!(c.datagrams, c.accepted + c.repeated + c.late + c.malformed, "{c:?}");
        assert_eq!(flown, c.accepted + c.lost, "{c:?}");
        assert!(c.accepted > 1000 && c.repeated > 100 && c.late > 10 && c.malformed > 5000, "{c:?}");
    }
}
