//! Units at the edge of the loop: ADC codes in, SI inside, volts out.
//!
//! The unit chain (see `docs/architecture.md`):
//! ```text
//! z (m) --eddy-current sensor--> V_z (V) --12-bit ADC, 3 V--> z_code [LSB] --controller--> z (m)
//! i (A) --current sensor-------> V_i (V) --12-bit ADC, 3 V--> i_code [LSB] --controller--> i (A)
//! controller --> u (V) (amplifier reference) --amplifier--> i (A) --bearing--> F (N) --rotor--> z
//! ```
//! The plant simulator uses the same functions in the other direction (SI to code), so both
//! sides quantise identically.

/// Resolution of the on-chip ADC, bits.
pub const ADC_BITS: u32 = 12;
/// Largest ADC code.
pub const ADC_MAX_CODE: u16 = (1 << ADC_BITS) - 1;
/// ADC reference (full scale), volts.
pub const ADC_FULL_SCALE_V: f32 = 3.0;
/// Volts represented by one ADC code: `3 V / 4096`.
pub const VOLT_PER_LSB: f32 = ADC_FULL_SCALE_V / (1 << ADC_BITS) as f32;

/// Displacement sensor output at the centre (z = 0), volts.
pub const Z_SENSOR_OFFSET_V: f32 = 1.5;
/// Displacement sensor sensitivity: 2.5 V over 0.6 mm, volts per metre.
pub const Z_SENSOR_V_PER_M: f32 = 2.5 / 0.6e-3;
/// Lowest valid displacement sensor output (at -0.3 mm), volts.
pub const Z_SENSOR_MIN_V: f32 = 0.25;
/// Highest valid displacement sensor output (at +0.3 mm), volts.
pub const Z_SENSOR_MAX_V: f32 = 2.75;
/// Half of the sensor's measuring range, metres (±0.3 mm).
pub const Z_SENSOR_HALF_RANGE_M: f32 = 0.3e-3;
/// Displacement represented by one ADC code, metres (about 0.176 µm).
pub const METRE_PER_LSB: f32 = VOLT_PER_LSB / Z_SENSOR_V_PER_M;

/// Current sensor output at zero current, volts.
pub const I_SENSOR_OFFSET_V: f32 = 1.5;
/// Current sensor sensitivity, volts per ampere (±1.5 A span).
pub const I_SENSOR_V_PER_A: f32 = 1.0;
/// Current represented by one ADC code, amperes.
pub const AMPERE_PER_LSB: f32 = VOLT_PER_LSB / I_SENSOR_V_PER_A;

/// A raw 12-bit ADC code, `0..=4095`. The only form in which measurements enter the loop.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct AdcCode(u16);

impl AdcCode {
    /// The code at mid-scale (1.5 V): z = 0 and i = 0.
    pub const MID: Self = Self(2048);

    /// A code from a raw register value, or `None` if it exceeds 12 bits.
    pub const fn new(code: u16) -> Option<Self> {
        if code <= ADC_MAX_CODE {
            Some(Self(code))
        } else {
            None
        }
    }

    /// A code from a raw register value, saturated to 12 bits (what the ADC does).
    pub const fn saturating(code: u16) -> Self {
        if code <= ADC_MAX_CODE {
            Self(code)
        } else {
            Self(ADC_MAX_CODE)
        }
    }

    /// The raw code.
    pub const fn get(self) -> u16 {
        self.0
    }

    /// True at either end of the scale (the input is clipped).
    pub const fn is_rail(self) -> bool {
        self.0 == 0 || self.0 == ADC_MAX_CODE
    }

    /// The voltage the code stands for, volts.
    pub fn volts(self) -> f32 {
        self.0 as f32 * VOLT_PER_LSB
    }

    /// Quantises a voltage as the ADC does: round to the nearest code, clamp to `0..=4095`;
    /// NaN reads as 0 (a floating input).
    pub fn from_volts(v: f32) -> Self {
        let c = libm::roundf(v / VOLT_PER_LSB);
        if c.is_nan() || c <= 0.0 {
            Self(0)
        } else if c >= ADC_MAX_CODE as f32 {
            Self(ADC_MAX_CODE)
        } else {
            Self(c as u16)
        }
    }
}

/// Displacement sensor voltage for a displacement `z` (m) (the sensor's linear law).
pub fn volts_from_displacement(z: f32) -> f32 {
    Z_SENSOR_OFFSET_V + z * Z_SENSOR_V_PER_M
}

/// Displacement (m) for a displacement sensor voltage.
pub fn displacement_from_volts(v: f32) -> f32 {
    (v - Z_SENSOR_OFFSET_V) / Z_SENSOR_V_PER_M
}

/// ADC code of the displacement sensor for a displacement `z` (m).
pub fn code_from_displacement(z: f32) -> AdcCode {
    AdcCode::from_volts(volts_from_displacement(z))
}

/// Displacement (m) for a displacement ADC code.
pub fn displacement_from_code(c: AdcCode) -> f32 {
    (c.0 as f32 - Z_SENSOR_OFFSET_V / VOLT_PER_LSB) * METRE_PER_LSB
}

/// True if the code lies within the sensor's specified output (0.25-2.75 V, ±0.3 mm)
/// widened by `margin_v` volts on each side.
pub fn displacement_code_valid(c: AdcCode, margin_v: f32) -> bool {
    let v = c.volts();
    !c.is_rail() && v >= Z_SENSOR_MIN_V - margin_v && v <= Z_SENSOR_MAX_V + margin_v
}

/// Current sensor voltage for a coil current `i` (A).
pub fn volts_from_current(i: f32) -> f32 {
    I_SENSOR_OFFSET_V + i * I_SENSOR_V_PER_A
}

/// Coil current (A) for a current sensor voltage.
pub fn current_from_volts(v: f32) -> f32 {
    (v - I_SENSOR_OFFSET_V) / I_SENSOR_V_PER_A
}

/// ADC code of the current sensor for a coil current `i` (A).
pub fn code_from_current(i: f32) -> AdcCode {
    AdcCode::from_volts(volts_from_current(i))
}

/// Coil current (A) for a current ADC code.
pub fn current_from_code(c: AdcCode) -> f32 {
    (c.0 as f32 - I_SENSOR_OFFSET_V / VOLT_PER_LSB) * AMPERE_PER_LSB
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_chain_matches_the_paper() {
        // 0.25 V at -0.3 mm, 2.75 V at +0.3 mm.
        assert!((volts_from_displacement(-0.3e-3) - 0.25).abs() < 1e-6);
        assert!((volts_from_displacement(0.3e-3) - 2.75).abs() < 1e-6);
        // about 0.176 µm per code
        assert!((METRE_PER_LSB - 0.17578e-6).abs() < 1e-10);
        assert_eq!(code_from_displacement(0.0), AdcCode::MID);
        assert_eq!(code_from_current(0.0), AdcCode::MID);
    }

    #[test]
    fn round_trip_within_half_a_code() {
        for k in -300..=300 {
            let z = k as f32 * 1e-6;
            let back = displacement_from_code(code_from_displacement(z));
            assert!(
                (back - z).abs() <= 0.5 * METRE_PER_LSB + 1e-9,
                "{z} -> {back}"
            );
        }
        for k in -14..=14 {
            let i = k as f32 * 0.1;
            let back = current_from_code(code_from_current(i));
            assert!((back - i).abs() <= 0.5 * AMPERE_PER_LSB + 1e-7);
        }
    }

    #[test]
    fn adc_clamps_and_rejects() {
        assert_eq!(AdcCode::from_volts(-1.0).get(), 0);
        assert_eq!(AdcCode::from_volts(5.0).get(), ADC_MAX_CODE);
        assert_eq!(AdcCode::from_volts(f32::NAN).get(), 0);
        assert_eq!(AdcCode::new(4096), None);
        assert_eq!(AdcCode::saturating(9999).get(), 4095);
        assert!(!displacement_code_valid(AdcCode::from_volts(0.1), 0.02));
        assert!(displacement_code_valid(AdcCode::from_volts(0.26), 0.02));
        assert!(!displacement_code_valid(AdcCode::saturating(4095), 1.0));
    }
}
