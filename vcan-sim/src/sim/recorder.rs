//! Recorded signals of a run.

use serde::Serialize;
use std::io::Write as _;

/// One recorded control step (SI units; `d*` in volts at the amplifier input).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Record {
    /// Time of the sample, s.
    pub t: f64,
    /// True displacement, m.
    pub z: f64,
    /// Measured displacement (from the ADC code), m.
    pub z_meas: f64,
    /// Coil current, A.
    pub i: f64,
    /// Measured coil current (from the ADC code), A.
    pub i_meas: f64,
    /// Command applied to the amplifier during this step (computed one step before), V.
    pub u_applied: f64,
    /// Command computed at this step, V.
    pub u_cmd: f64,
    /// Amplifier-input disturbance at `t`, V.
    pub amplifier_v: f64,
    /// Rotor-force disturbance at `t`, N.
    pub rotor_force_n: f64,
    /// DOB A estimate, V.
    pub d1: f64,
    /// DOB B estimate, V.
    pub d2: f64,
    /// Fused estimate, V.
    pub d_hat: f64,
    /// The law was faulted.
    pub faulted: bool,
}

impl Record {
    /// The disturbance at `injection`, in volts at the amplifier input (a rotor force through
    /// [`crate::experiments::volts_equivalent`]).
    pub fn disturbance_volts(&self, injection: crate::sim::disturbance::Injection) -> f64 {
        match injection {
            crate::sim::disturbance::Injection::Amplifier => self.amplifier_v,
            crate::sim::disturbance::Injection::RotorForce => {
                crate::experiments::volts_equivalent(injection, self.rotor_force_n)
            }
        }
    }
}

/// A sequence of records.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Recorder {
    records: Vec<Record>,
}

impl Recorder {
    /// Append a record.
    pub fn push(&mut self, r: Record) {
        self.records.push(r);
    }

    /// All records.
    pub fn records(&self) -> &[Record] {
        &self.records
    }

    /// Records with `t0 <= t < t1`.
    pub fn window(&self, t0: f64, t1: f64) -> &[Record] {
        let a = self.records.partition_point(|r| r.t < t0);
        let b = self.records.partition_point(|r| r.t < t1);
        &self.records[a..b]
    }

    /// Peak-to-peak of the measured displacement over `[t0, t1)`, m.
    pub fn z_pp(&self, t0: f64, t1: f64) -> f64 {
        let z: Vec<f64> = self.window(t0, t1).iter().map(|r| r.z_meas).collect();
        crate::measure::peak_to_peak(&z)
    }

    /// Write the records as CSV.
    pub fn write_csv(&self, w: impl std::io::Write) -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(w);
        writeln!(
            w,
            "t_s,z_m,z_meas_m,i_a,u_applied_v,u_cmd_v,amplifier_v,rotor_force_n,d1_v,d2_v,d_hat_v,faulted"
        )?;
        for r in &self.records {
            writeln!(
                w,
                "{:.6},{:.9e},{:.9e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{}",
                r.t,
                r.z,
                r.z_meas,
                r.i,
                r.u_applied,
                r.u_cmd,
                r.amplifier_v,
                r.rotor_force_n,
                r.d1,
                r.d2,
                r.d_hat,
                r.faulted as u8
            )?;
        }
        Ok(())
    }
}
