//! The bit layout of the telemetry frames: one table per frame ([`MEASURED`], [`ESTIMATES`])
//! that the encoder, the decoder, the DBC export and the written spec all read.
//!
//! Bits are numbered as a DBC numbers Intel (little-endian) signals: bit `b` is bit `b % 8`
//! of byte `b / 8`, and a field of `w` bits from `start` holds its value's bits `0..w` there
//! (value codes are two's complement). Every 8-byte pattern decodes: there is no invalid frame,
//! only fields that say "not available".

use crate::messages::NodeState;

use super::{
    CODE_MAX, Channel, FAULTS_NOT_AVAILABLE, NOT_AVAILABLE, STATE_NOT_AVAILABLE, TelemetryFrame,
};

/// Length of every telemetry frame, bytes.
pub const LEN: usize = 8;

/// Which sample of its pair a field or frame belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Slot {
    /// Sample `2p` of pair `p`.
    First = 0,
    /// Sample `2p + 1`.
    Second = 1,
}

impl Slot {
    /// Both slots, in sample order.
    pub const ALL: [Slot; 2] = [Slot::First, Slot::Second];

    /// The estimates frame of this slot.
    pub const fn frame(self) -> TelemetryFrame {
        match self {
            Slot::First => TelemetryFrame::First,
            Slot::Second => TelemetryFrame::Second,
        }
    }
}

/// What a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldKind {
    /// The pair number's low bits.
    Counter,
    /// A value channel's code, of the sample in `slot` (`None`: the frame's own sample).
    Value(Channel, Option<Slot>),
    /// The node state byte (mode and flags, as in the heartbeat) of the frame's sample.
    State,
    /// Controller fault bits 0-5 of the sample in the slot.
    Faults(Slot),
}

/// One field of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Base name (a DBC signal name adds `_0`/`_1` for the sample's slot, see [`Field::slot`]).
    pub name: &'static str,
    /// First bit.
    pub start: u8,
    /// Width, bits.
    pub bits: u8,
    /// What it holds.
    pub kind: FieldKind,
}

impl Field {
    /// Whether the field is a two's complement code (value channels).
    pub const fn is_signed(&self) -> bool {
        matches!(self.kind, FieldKind::Value(..))
    }

    /// The slot of the sample this field belongs to when it is in `frame` (`None` for the
    /// pair counter).
    pub const fn slot(&self, frame: TelemetryFrame) -> Option<Slot> {
        match self.kind {
            FieldKind::Counter => None,
            FieldKind::Value(_, Some(s)) | FieldKind::Faults(s) => Some(s),
            FieldKind::Value(_, None) | FieldKind::State => frame.slot(),
        }
    }

    const fn mask(&self) -> u64 {
        (1u64 << self.bits) - 1
    }

    /// The field's raw bits in `data`.
    pub fn get(&self, data: &[u8; LEN]) -> u32 {
        ((u64::from_le_bytes(*data) >> self.start) & self.mask()) as u32
    }

    /// Writes the low bits of `raw` into the field.
    fn put(&self, data: &mut [u8; LEN], raw: u32) {
        let mut w = u64::from_le_bytes(*data);
        w &= !(self.mask() << self.start);
        w |= (u64::from(raw) & self.mask()) << self.start;
        *data = w.to_le_bytes();
    }

    /// A value code's raw bits: clamped to the code range first (never wraps).
    fn code_bits(code: i16) -> u32 {
        code.clamp(NOT_AVAILABLE, CODE_MAX) as u16 as u32
    }

    /// The code of a signed field's raw bits (sign-extended).
    fn code(&self, raw: u32) -> i16 {
        let shift = 32 - u32::from(self.bits);
        (((raw << shift) as i32) >> shift) as i16
    }
}

const fn field(name: &'static str, start: u8, bits: u8, kind: FieldKind) -> Field {
    Field {
        name,
        start,
        bits,
        kind,
    }
}

use Channel::{CoilCurrent, Command, D1, D2, DHat, Displacement};
use FieldKind::{Counter, Faults, State, Value};

/// `measured` (`0xFFB0`): `z`, `i` and the faults of both samples, sent with the second.
pub const MEASURED: [Field; 7] = [
    field("counter", 0, 4, Counter),
    field("z", 4, 12, Value(Displacement, Some(Slot::First))),
    field("i", 16, 12, Value(CoilCurrent, Some(Slot::First))),
    field("z", 28, 12, Value(Displacement, Some(Slot::Second))),
    field("i", 40, 12, Value(CoilCurrent, Some(Slot::Second))),
    field("faults", 52, 6, Faults(Slot::First)),
    field("faults", 58, 6, Faults(Slot::Second)),
];

/// `estimates_first` (`0xFFB1`) and `estimates_second` (`0xFFB2`): one sample's command,
/// estimates and node state, sent with that sample.
pub const ESTIMATES: [Field; 6] = [
    field("counter", 0, 8, Counter),
    field("u", 8, 12, Value(Command, None)),
    field("d1", 20, 12, Value(D1, None)),
    field("d2", 32, 12, Value(D2, None)),
    field("d_hat", 44, 12, Value(DHat, None)),
    field("state", 56, 8, State),
];

// The tables tile their frame exactly: no gap, no overlap, nothing past 64 bits.
const _: () = {
    const fn tiles(fields: &[Field]) -> bool {
        let mut next = 0;
        let mut k = 0;
        while k < fields.len() {
            if fields[k].start != next {
                return false;
            }
            next += fields[k].bits;
            k += 1;
        }
        next as usize == 8 * LEN
    }
    assert!(tiles(&MEASURED));
    assert!(tiles(&ESTIMATES));
    assert!(matches!(MEASURED[0].kind, Counter) && matches!(ESTIMATES[0].kind, Counter));
};

/// What one frame says about one sample: the channels it carries for it, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplePart {
    /// The sample's slot in its pair.
    pub slot: Slot,
    /// Values of the value channels in channel order ([`Channel::VALUES`]); `None`: not
    /// carried here or not available.
    pub values: [Option<f32>; 6],
    /// Node state (status channel), if carried and available.
    pub state: Option<NodeState>,
    /// Fault bits 0-5 (status channel), if carried and available.
    pub faults: Option<u8>,
}

impl SamplePart {
    fn empty(slot: Slot) -> Self {
        Self {
            slot,
            values: [None; 6],
            state: None,
            faults: None,
        }
    }

    fn is_empty(&self) -> bool {
        self.values.iter().all(Option::is_none) && self.state.is_none() && self.faults.is_none()
    }
}

/// The `measured` frame of a pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Measured {
    /// Pair number, low 4 bits.
    pub counter: u8,
    /// Displacement codes (ADC code minus 2048) of the first and second sample.
    pub z: [i16; 2],
    /// Current codes (ADC code minus 2048).
    pub i: [i16; 2],
    /// Fault bits 0-5; [`FAULTS_NOT_AVAILABLE`] when not available.
    pub faults: [u8; 2],
}

impl Measured {
    fn raw(&self, f: &Field) -> u32 {
        match f.kind {
            Counter => u32::from(self.counter),
            Value(Displacement, Some(s)) => Field::code_bits(self.z[s as usize]),
            Value(CoilCurrent, Some(s)) => Field::code_bits(self.i[s as usize]),
            Faults(s) => u32::from(self.faults[s as usize]),
            Value(..) | State => 0, // not in this frame
        }
    }

    fn set(&mut self, f: &Field, raw: u32) {
        match f.kind {
            Counter => self.counter = raw as u8,
            Value(Displacement, Some(s)) => self.z[s as usize] = f.code(raw),
            Value(CoilCurrent, Some(s)) => self.i[s as usize] = f.code(raw),
            Faults(s) => self.faults[s as usize] = raw as u8,
            Value(..) | State => {}
        }
    }

    /// The 8 data bytes (codes clamped to the code range, counter and faults to their bits).
    pub fn encode(&self) -> [u8; LEN] {
        let mut data = [0; LEN];
        for f in &MEASURED {
            f.put(&mut data, self.raw(f));
        }
        data
    }

    /// The frame of 8 data bytes.
    pub fn decode(data: &[u8; LEN]) -> Self {
        let mut m = Measured {
            counter: 0,
            z: [0; 2],
            i: [0; 2],
            faults: [0; 2],
        };
        for f in &MEASURED {
            m.set(f, f.get(data));
        }
        m
    }

    /// What this frame says of the sample in `slot`; `None` when nothing of it is available
    /// (the sample was not taken, or none of its channels here is selected).
    pub fn part(&self, slot: Slot) -> Option<SamplePart> {
        let k = slot as usize;
        let mut p = SamplePart::empty(slot);
        p.values[Displacement as usize] = Displacement.decode(self.z[k]);
        p.values[CoilCurrent as usize] = CoilCurrent.decode(self.i[k]);
        p.faults = (self.faults[k] != FAULTS_NOT_AVAILABLE).then_some(self.faults[k]);
        (!p.is_empty()).then_some(p)
    }
}

/// An estimates frame: one sample's command, disturbance estimates and node state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Estimates {
    /// Which sample of the pair (not on the wire: the frame's id says it).
    pub slot: Slot,
    /// Pair number, low 8 bits.
    pub counter: u8,
    /// Command code, [`super::VOLT_PER_LSB`].
    pub u: i16,
    /// DOB A estimate code.
    pub d1: i16,
    /// DOB B estimate code.
    pub d2: i16,
    /// Fused estimate code.
    pub d_hat: i16,
    /// Mode and node flags; [`STATE_NOT_AVAILABLE`] when the status channel is not selected.
    pub state: NodeState,
}

impl Estimates {
    fn code_mut(&mut self, c: Channel) -> Option<&mut i16> {
        match c {
            Command => Some(&mut self.u),
            D1 => Some(&mut self.d1),
            D2 => Some(&mut self.d2),
            DHat => Some(&mut self.d_hat),
            _ => None,
        }
    }

    /// The code of value channel `c` (`None` if this frame does not carry it).
    pub fn code(&self, c: Channel) -> Option<i16> {
        match c {
            Command => Some(self.u),
            D1 => Some(self.d1),
            D2 => Some(self.d2),
            DHat => Some(self.d_hat),
            _ => None,
        }
    }

    /// The 8 data bytes.
    pub fn encode(&self) -> [u8; LEN] {
        let mut data = [0; LEN];
        for f in &ESTIMATES {
            let raw = match f.kind {
                Counter => u32::from(self.counter),
                Value(c, _) => self.code(c).map_or(0, Field::code_bits),
                State => u32::from(self.state.0),
                Faults(_) => 0, // not in this frame
            };
            f.put(&mut data, raw);
        }
        data
    }

    /// The frame of `slot` from 8 data bytes.
    pub fn decode(slot: Slot, data: &[u8; LEN]) -> Self {
        let mut e = Estimates {
            slot,
            counter: 0,
            u: 0,
            d1: 0,
            d2: 0,
            d_hat: 0,
            state: NodeState(0),
        };
        for f in &ESTIMATES {
            let raw = f.get(data);
            match f.kind {
                Counter => e.counter = raw as u8,
                Value(c, _) => {
                    if let Some(code) = e.code_mut(c) {
                        *code = f.code(raw);
                    }
                }
                State => e.state = NodeState(raw as u8),
                Faults(_) => {}
            }
        }
        e
    }

    /// What this frame says of its sample; `None` when nothing is available.
    pub fn part(&self) -> Option<SamplePart> {
        let mut p = SamplePart::empty(self.slot);
        for c in [Command, D1, D2, DHat] {
            p.values[c as usize] = self.code(c).and_then(|code| c.decode(code));
        }
        p.state = (self.state.0 != STATE_NOT_AVAILABLE).then_some(self.state);
        (!p.is_empty()).then_some(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_put_and_get_their_own_bits_only() {
        for table in [&MEASURED[..], &ESTIMATES[..]] {
            for f in table {
                let mut d = [0u8; LEN];
                f.put(&mut d, u32::MAX);
                let w = u64::from_le_bytes(d);
                assert_eq!(w, f.mask() << f.start, "{}", f.name);
                assert_eq!(f.get(&d) as u64, f.mask());
                let mut d = [0xFF; LEN];
                f.put(&mut d, 0);
                assert_eq!(u64::from_le_bytes(d), !(f.mask() << f.start), "{}", f.name);
            }
        }
    }

    #[test]
    fn codes_sign_extend_and_clamp() {
        let m = Measured {
            counter: 0x1F, // 5 bits: only the low 4 are sent
            z: [NOT_AVAILABLE, CODE_MAX],
            i: [-1, i16::MAX], // out of range: clamped, not wrapped
            faults: [0x15, 0xFF],
        };
        let back = Measured::decode(&m.encode());
        assert_eq!(back.counter, 0x0F);
        assert_eq!(back.z, [NOT_AVAILABLE, CODE_MAX]);
        assert_eq!(back.i, [-1, CODE_MAX]);
        assert_eq!(back.faults, [0x15, FAULTS_NOT_AVAILABLE]);
        assert_eq!(back.part(Slot::First).unwrap().values[0], None);
        assert!(back.part(Slot::Second).unwrap().faults.is_none());
    }

    #[test]
    fn a_sample_without_any_field_has_no_part() {
        let m = Measured {
            counter: 3,
            z: [10, NOT_AVAILABLE],
            i: [NOT_AVAILABLE; 2],
            faults: [0, FAULTS_NOT_AVAILABLE],
        };
        assert!(m.part(Slot::First).is_some());
        assert_eq!(m.part(Slot::Second), None);
        let e = Estimates {
            slot: Slot::Second,
            counter: 3,
            u: NOT_AVAILABLE,
            d1: NOT_AVAILABLE,
            d2: NOT_AVAILABLE,
            d_hat: NOT_AVAILABLE,
            state: NodeState(STATE_NOT_AVAILABLE),
        };
        assert_eq!(e.part(), None);
    }
}
