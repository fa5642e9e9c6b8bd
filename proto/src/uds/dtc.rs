//! The node's diagnostic trouble codes (DTCs): one per supervision fault and per node
//! condition, each with its 3-byte UDS number (SAE J2012 format: a manufacturer `P1Axx` code
//! and a failure-type byte), its J1939 SPN (manufacturer range 520192-524287) and FMI; the
//! ISO 14229-1 status bits; the snapshot and extended-data record layouts.

/// Status bit 0: the test failed at its last run.
pub const TEST_FAILED: u8 = 0x01;
/// Status bit 1: the test failed in this operation cycle.
pub const TEST_FAILED_THIS_CYCLE: u8 = 0x02;
/// Status bit 2: failed in this or the last completed cycle (pending).
pub const PENDING: u8 = 0x04;
/// Status bit 3: confirmed (failed in [`CONFIRM_CYCLES`] cycles).
pub const CONFIRMED: u8 = 0x08;
/// Status bit 4: the test has not completed since the last clear.
pub const NOT_COMPLETED_SINCE_CLEAR: u8 = 0x10;
/// Status bit 5: the test failed since the last clear.
pub const FAILED_SINCE_CLEAR: u8 = 0x20;
/// Status bit 6: the test has not completed in this operation cycle.
pub const NOT_COMPLETED_THIS_CYCLE: u8 = 0x40;
/// Status bit 7: the warning indicator (DM1's amber lamp) is requested.
pub const WARNING_INDICATOR: u8 = 0x80;
/// Status bits the node supports: all eight.
pub const AVAILABILITY_MASK: u8 = 0xFF;
/// Status of every DTC after a clear and at its first power-up.
pub const STATUS_AFTER_CLEAR: u8 = NOT_COMPLETED_SINCE_CLEAR | NOT_COMPLETED_THIS_CYCLE;

/// Names of the status bits, bit 0 first (for the spec and host-tool).
pub const STATUS_BITS: [&str; 8] = [
    "testFailed",
    "testFailedThisOperationCycle",
    "pendingDTC",
    "confirmedDTC",
    "testNotCompletedSinceLastClear",
    "testFailedSinceLastClear",
    "testNotCompletedThisOperationCycle",
    "warningIndicatorRequested",
];

/// Operation cycles (power-up to power-down) with a failure before a DTC is confirmed.
pub const CONFIRM_CYCLES: u8 = 2;
/// Consecutive completed cycles without a failure after which a confirmed DTC ages out.
pub const AGING_CYCLES: u8 = 40;

/// `19 01`'s DTCFormatIdentifier: ISO 14229-1 DTC format.
pub const FORMAT_ISO14229_1: u8 = 0x01;

/// Snapshot record numbers (`19 04`): the first failure and the most recent one.
pub const SNAPSHOT_FIRST: u8 = 0x01;
/// The most recent failure's snapshot.
pub const SNAPSHOT_LATEST: u8 = 0x02;
/// The DIDs of a snapshot, in record order (their encodings are the DID table's).
pub const SNAPSHOT_DIDS: [u16; 5] = [
    super::did::LIVE_Z,
    super::did::LIVE_I,
    super::did::LIVE_MODE,
    super::did::PARAMETER_BASE + 0x02, // g_ob
    super::did::LIVE_UPTIME,
];
/// Bytes of one snapshot's data (z f32, i f32, mode u8, g_ob f32, uptime u32).
pub const SNAPSHOT_DATA_LEN: usize = 4 + 4 + 1 + 4 + 4;

/// Extended data record (`19 06`): occurrence counter (failing cycles, saturating at 255).
pub const EXT_OCCURRENCE: u8 = 0x01;
/// Extended data record: aging counter (completed cycles without a failure since the last).
pub const EXT_AGING: u8 = 0x02;

/// Where a DTC's condition comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// A supervision fault bit of the controller (`Faults`), latched until cleared.
    Fault(u16),
    /// The node's comm timeout (`NodeState::FLAG_COMM_TIMEOUT`).
    CommTimeout,
    /// The store was unreadable or corrupt at power-up (`NodeState::FLAG_STORE_DEFAULTED`).
    StorageDefaulted,
    /// SecurityAccess locked out after too many wrong keys.
    SecurityLockout,
}

/// One DTC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DtcSpec {
    /// The 3-byte UDS DTC number.
    pub code: u32,
    /// J1939 suspect parameter number.
    pub spn: u32,
    /// J1939 failure mode identifier.
    pub fmi: u8,
    /// Short name.
    pub name: &'static str,
    /// What sets it.
    pub sets: &'static str,
    /// What ends the failure (the test passes again).
    pub passes: &'static str,
    /// Its condition.
    pub source: Source,
}

impl DtcSpec {
    /// The DTC's 3 bytes, big-endian.
    pub const fn bytes(&self) -> [u8; 3] {
        [
            (self.code >> 16) as u8,
            (self.code >> 8) as u8,
            self.code as u8,
        ]
    }

    /// The SAE J2012 text, e.g. `P1A10-1C`.
    pub fn display(&self) -> impl core::fmt::Display + '_ {
        struct D(u32);
        impl core::fmt::Display for D {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                let letter = ['P', 'C', 'B', 'U'][(self.0 >> 22) as usize & 3];
                let digits = (self.0 >> 8) & 0x3FFF;
                write!(f, "{letter}{digits:04X}-{:02X}", self.0 & 0xFF)
            }
        }
        D(self.code)
    }
}

/// Fault bits of the controller (`controller::Faults`; the controller's tests check they match).
pub mod fault_bit {
    /// Displacement sensor out of range.
    pub const SENSOR_RANGE: u16 = 1 << 0;
    /// Rotor at the protective bearing.
    pub const CLEARANCE: u16 = 1 << 1;
    /// Non-finite state.
    pub const NON_FINITE: u16 = 1 << 2;
    /// Command saturated too long.
    pub const SATURATION: u16 = 1 << 3;
    /// Current sensor implausible.
    pub const CURRENT_SENSOR: u16 = 1 << 4;
    /// Lift-off did not reach the setpoint.
    pub const LIFTOFF: u16 = 1 << 5;
}

/// Every DTC, in table order.
pub const DTCS: &[DtcSpec] = &[
    DtcSpec {
        code: 0x1A_10_1C,
        spn: 520_192,
        fmi: 2,
        name: "displacement sensor out of range",
        sets: "the supervisor's sensor-range fault (ADC code at its limits)",
        passes: "the fault is cleared (ClearFaults, `14`) and does not return",
        source: Source::Fault(fault_bit::SENSOR_RANGE),
    },
    DtcSpec {
        code: 0x1A_11_00,
        spn: 520_193,
        fmi: 0,
        name: "rotor at the protective bearing (touchdown)",
        sets: "the clearance fault (z within 30 µm of the protective bearing)",
        passes: "the fault is cleared and does not return",
        source: Source::Fault(fault_bit::CLEARANCE),
    },
    DtcSpec {
        code: 0x1A_12_47,
        spn: 520_194,
        fmi: 12,
        name: "non-finite controller state",
        sets: "the non-finite fault (NaN or infinity in the loop)",
        passes: "the fault is cleared and does not return",
        source: Source::Fault(fault_bit::NON_FINITE),
    },
    DtcSpec {
        code: 0x1A_13_00,
        spn: 520_195,
        fmi: 7,
        name: "command saturated",
        sets: "the saturation fault (command at its limit too long)",
        passes: "the fault is cleared and does not return",
        source: Source::Fault(fault_bit::SATURATION),
    },
    DtcSpec {
        code: 0x1A_14_29,
        spn: 520_196,
        fmi: 2,
        name: "coil current sensor implausible",
        sets: "the current-sensor fault",
        passes: "the fault is cleared and does not return",
        source: Source::Fault(fault_bit::CURRENT_SENSOR),
    },
    DtcSpec {
        code: 0x1A_15_00,
        spn: 520_197,
        fmi: 7,
        name: "lift-off failed",
        sets: "the lift-off fault (setpoint not reached in time)",
        passes: "the fault is cleared and does not return",
        source: Source::Fault(fault_bit::LIFTOFF),
    },
    DtcSpec {
        code: 0xD1_00_87,
        spn: 520_198,
        fmi: 9,
        name: "host communication timeout",
        sets: "an open host session without keep-alive for comm_timeout_ms",
        passes: "the flag is cleared (ClearFaults, `14`) and a host session is open",
        source: Source::CommTimeout,
    },
    DtcSpec {
        code: 0x1A_20_45,
        spn: 520_199,
        fmi: 12,
        name: "parameter store unreadable, factory defaults in force",
        sets: "a corrupt or unreadable store at power-up",
        passes: "a power-up that reads the store (or the flag cleared)",
        source: Source::StorageDefaulted,
    },
    DtcSpec {
        code: 0x1A_21_00,
        spn: 520_200,
        fmi: 14,
        name: "security access locked out",
        sets: "the third wrong SecurityAccess key in a row (`27 02`)",
        passes: "a right key, or the delay ends",
        source: Source::SecurityLockout,
    },
];

/// The DTC with UDS number `code`.
pub fn by_code(code: u32) -> Option<&'static DtcSpec> {
    DTCS.iter().find(|d| d.code == code)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dtcs_are_unique_and_in_the_manufacturer_spn_range() {
        for (i, d) in DTCS.iter().enumerate() {
            assert!((520_192..=524_287).contains(&d.spn), "{}", d.name);
            assert!(d.fmi <= 31);
            assert!(d.code < 0xFF_FFFF, "3 bytes, not the all-groups value");
            for e in &DTCS[i + 1..] {
                assert_ne!(d.code, e.code);
                assert_ne!((d.spn, d.fmi), (e.spn, e.fmi));
            }
        }
        assert_eq!(format!("{}", DTCS[0].display()), "P1A10-1C");
        assert_eq!(format!("{}", DTCS[6].display()), "U1100-87");
        assert_eq!(DTCS[0].bytes(), [0x1A, 0x10, 0x1C]);
    }
}
