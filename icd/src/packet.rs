//! The UDP sample packet of a live sensor source (`[source] kind = "udp"`, DESIGN §11): one
//! datagram per sample, 104 bytes, little-endian, as an IMU gateway or a hardware-in-the-loop
//! rig sends them. The layout is the contract; it is written and read field by field (never
//! by casting memory), so it holds on any host.

/// Bytes of one packet.
pub const PACKET_BYTES: usize = 104;
/// "HXAD" read as a little-endian u32.
pub const PACKET_MAGIC: u32 = 0x4441_5848;
pub const PACKET_VERSION: u16 = 1;

/// One sample as it travels.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SamplePacket {
    /// The sender's sample number (consecutive: a jump is a loss).
    pub seq: u64,
    /// Sample time (end of the interval), the sender's clock.
    pub t_ns: u64,
    pub dt_ns: u64,
    /// Each accelerometer's measured output.
    pub accel_mps2: [f64; 6],
    /// Each gyro's angle increment over the interval.
    pub gyro_rad: [f64; 3],
}

/// Why a datagram is not a sample packet; each is counted as malformed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PacketFault {
    /// Not 104 bytes (the length received).
    Length(usize),
    Magic(u32),
    Version(u16),
    /// Flags are reserved: 0.
    Flags(u16),
    /// An output that is not a finite number (index 0–5 accelerometers, 6–8 gyros).
    NotFinite(usize),
}

impl PacketFault {
    /// A number for an event's value field: 1 length, 2 magic, 3 version, 4 flags, 10 + k
    /// output k not finite.
    pub fn code(self) -> f64 {
        match self {
            PacketFault::Length(_) => 1.0,
            PacketFault::Magic(_) => 2.0,
            PacketFault::Version(_) => 3.0,
            PacketFault::Flags(_) => 4.0,
            PacketFault::NotFinite(k) => 10.0 + k as f64,
        }
    }
}

impl PacketFault {
    /// Code for a good packet of another sample interval.
    pub const OFF_RATE: f64 = 100.0;

    /// What a [`PacketFault::code`] (or [`PacketFault::OFF_RATE`]) says, for the report.
    pub fn describe_code(code: f64) -> String {
        match code as u32 {
            1 => format!("a datagram not {PACKET_BYTES} bytes long"),
            2 => "a datagram without the \"HXAD\" magic".to_string(),
            3 => format!("a sample packet of a version other than {PACKET_VERSION}"),
            4 => "a sample packet with reserved flags set".to_string(),
            100 => "a sample packet of another sample interval".to_string(),
            k @ 10..=15 => format!("a sample packet whose accelerometer {} output is not finite", k - 9),
            k @ 16..=18 => format!("a sample packet whose gyro {} increment is not finite", k - 15),
            _ => format!("a malformed datagram (code {code})"),
        }
    }
}

impl std::fmt::Display for PacketFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PacketFault::Length(n) => write!(f, "{n} bytes: want {PACKET_BYTES}"),
            PacketFault::Magic(m) => write!(f, "magic {m:#010x}: want {PACKET_MAGIC:#010x} (\"HXAD\")"),
            PacketFault::Version(v) => write!(f, "version {v}: want {PACKET_VERSION}"),
            PacketFault::Flags(x) => write!(f, "flags {x:#06x}: want 0"),
            PacketFault::NotFinite(k) if *k < 6 => write!(f, "accelerometer {} output not finite", k + 1),
            PacketFault::NotFinite(k) => write!(f, "gyro {} increment not finite", k - 5),
        }
    }
}

impl SamplePacket {
    pub fn encode(&self) -> [u8; PACKET_BYTES] {
        let mut b = [0u8; PACKET_BYTES];
        b[0..4].copy_from_slice(&PACKET_MAGIC.to_le_bytes());
        b[4..6].copy_from_slice(&PACKET_VERSION.to_le_bytes());
        // 6..8: flags, 0.
        for (i, v) in [self.seq, self.t_ns, self.dt_ns].into_iter().enumerate() {
            b[8 + 8 * i..16 + 8 * i].copy_from_slice(&v.to_le_bytes());
        }
        for (i, v) in self.accel_mps2.iter().chain(&self.gyro_rad).enumerate() {
            b[32 + 8 * i..40 + 8 * i].copy_from_slice(&v.to_le_bytes());
        }
        b
    }

    pub fn decode(bytes: &[u8]) -> Result<SamplePacket, PacketFault> {
        let b: &[u8; PACKET_BYTES] = bytes.try_into().map_err(|_| PacketFault::Length(bytes.len()))?;
        let u16_at = |i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
        let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"));
        let magic = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        if magic != PACKET_MAGIC {
            return Err(PacketFault::Magic(magic));
        }
        if u16_at(4) != PACKET_VERSION {
            return Err(PacketFault::Version(u16_at(4)));
        }
        if u16_at(6) != 0 {
            return Err(PacketFault::Flags(u16_at(6)));
        }
        let mut outputs = [0.0; 9];
        for (k, x) in outputs.iter_mut().enumerate() {
            *x = f64::from_le_bytes(b[32 + 8 * k..40 + 8 * k].try_into().expect("8 bytes"));
            if !x.is_finite() {
                return Err(PacketFault::NotFinite(k));
            }
        }
        let mut p = SamplePacket { seq: u64_at(8), t_ns: u64_at(16), dt_ns: u64_at(24), ..SamplePacket::default() };
        p.accel_mps2.copy_from_slice(&outputs[..6]);
        p.gyro_rad.copy_from_slice(&outputs[6..]);
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> SamplePacket {
        SamplePacket {
            seq: 7,
            t_ns: 20_000_000,
            dt_ns: 2_500_000,
            accel_mps2: [1.5, -2.25, 9.80665, 0.0, -0.0, 1e-300],
            gyro_rad: [1e-6, -2e-6, 3.5],
        }
    }

    /// The layout of DESIGN §11 byte by byte: magic, version, flags, seq, t_ns, dt_ns, six
    /// accelerometer outputs, three gyro increments; every bit of a float kept.
    #[test]
    fn a_packet_is_the_contracts_104_bytes_and_reads_back_bit_for_bit() {
        let p = sample();
        let b = p.encode();
        assert_eq!(&b[0..4], b"HXAD");
        assert_eq!(&b[4..8], &[1, 0, 0, 0]);
        assert_eq!(u64::from_le_bytes(b[8..16].try_into().unwrap()), 7);
        assert_eq!(u64::from_le_bytes(b[24..32].try_into().unwrap()), 2_500_000);
        assert_eq!(f64::from_le_bytes(b[48..56].try_into().unwrap()), 9.80665);
        assert_eq!(f64::from_le_bytes(b[96..104].try_into().unwrap()), 3.5);
        let back = SamplePacket::decode(&b).unwrap();
        assert_eq!(back, p);
        assert!(back.accel_mps2[4].is_sign_negative(), "-0.0 kept");
    }

    #[test]
    fn every_malformed_datagram_is_told_apart() {
        let good = sample().encode();
        assert_eq!(SamplePacket::decode(&good[..103]), Err(PacketFault::Length(103)));
        assert_eq!(SamplePacket::decode(&[good.as_slice(), &[0]].concat()), Err(PacketFault::Length(105)));
        let with = |i: usize, v: u8| {
            let mut b = good;
            b[i] = v;
            SamplePacket::decode(&b)
        };
        assert!(matches!(with(0, b'X'), Err(PacketFault::Magic(_))));
        assert_eq!(with(4, 2), Err(PacketFault::Version(2)));
        assert_eq!(with(7, 1), Err(PacketFault::Flags(0x100)));
        let mut nan = good;
        nan[88..96].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(SamplePacket::decode(&nan), Err(PacketFault::NotFinite(7)));
        assert_eq!(PacketFault::NotFinite(7).to_string(), "gyro 2 increment not finite");
        assert_eq!(PacketFault::NotFinite(0).to_string(), "accelerometer 1 output not finite");
        assert_eq!(PacketFault::NotFinite(5).to_string(), "accelerometer 6 output not finite");
        assert_eq!(PacketFault::NotFinite(6).to_string(), "gyro 1 increment not finite");
    }

    /// Each fault's code, and the report's words for each code.
    #[test]
    fn every_fault_has_its_code_and_words() {
        let faults = [
            (PacketFault::Length(3), 1.0, "a datagram not 104 bytes long"),
            (PacketFault::Magic(0), 2.0, "a datagram without the \"HXAD\" magic"),
            (PacketFault::Version(9), 3.0, "a sample packet of a version other than 1"),
            (PacketFault::Flags(1), 4.0, "a sample packet with reserved flags set"),
            (PacketFault::NotFinite(0), 10.0, "a sample packet whose accelerometer 1 output is not finite"),
            (PacketFault::NotFinite(5), 15.0, "a sample packet whose accelerometer 6 output is not finite"),
            (PacketFault::NotFinite(6), 16.0, "a sample packet whose gyro 1 increment is not finite"),
            (PacketFault::NotFinite(8), 18.0, "a sample packet whose gyro 3 increment is not finite"),
        ];
        for (fault, code, words) in faults {
            assert_eq!(fault.code(), code, "{fault:?}");
            assert_eq!(PacketFault::describe_code(code), words, "{fault:?}");
        }
        assert_eq!(PacketFault::describe_code(PacketFault::OFF_RATE), "a sample packet of another sample interval");
        assert_eq!(PacketFault::describe_code(19.0), "a malformed datagram (code 19)");
        assert_eq!(PacketFault::Length(3).to_string(), "3 bytes: want 104");
        assert_eq!(PacketFault::Magic(1).to_string(), "magic 0x00000001: want 0x44415848 (\"HXAD\")");
        assert_eq!(PacketFault::Version(2).to_string(), "version 2: want 1");
        assert_eq!(PacketFault::Flags(16).to_string(), "flags 0x0010: want 0");
        // t_ns is read from its own place.
        let p = SamplePacket { t_ns: 0x0102_0304_0506_0708, ..sample() };
        assert_eq!(SamplePacket::decode(&p.encode()).unwrap().t_ns, 0x0102_0304_0506_0708);
    }
}
