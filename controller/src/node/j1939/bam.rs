//! The J1939-21 broadcast transport's sending side (BAM): a message longer than 8 bytes goes out
//! as a TP.CM_BAM announcement and then its TP.DT packets, one frame per call and at least
//! [`BAM_PACKET_INTERVAL_MIN_US`] apart, so the poll hands over at most one transport frame
//! each time and never waits. One transfer at a time per source address (J1939-21): the caller
//! starts a new one only when [`BamSender::is_idle`].

use proto::j1939::{
    BAM_PACKET_INTERVAL_MIN_US, Bam, GLOBAL_ADDRESS, PGN_TP_CM, PGN_TP_DT, PRIORITY_TRANSPORT, id,
    tp_dt,
};

/// Largest message the node sends through the transport (a DM1/DM2 with every DTC).
pub const MAX_MESSAGE: usize = proto::j1939::dm_len(crate::node::uds::dtc::DTC_COUNT);

/// A broadcast transfer in progress, or none.
#[derive(Debug, Clone, Copy)]
pub struct BamSender {
    buf: [u8; MAX_MESSAGE],
    bam: Option<Bam>,
    /// The next packet's sequence number (0: the TP.CM is next).
    next_seq: u8,
    due_us: u64,
}

impl Default for BamSender {
    fn default() -> Self {
        BamSender {
            buf: [0xFF; MAX_MESSAGE],
            bam: None,
            next_seq: 0,
            due_us: 0,
        }
    }
}

impl BamSender {
    /// Whether no transfer is in progress.
    pub fn is_idle(&self) -> bool {
        self.bam.is_none()
    }

    /// Starts broadcasting `message` (9 to [`MAX_MESSAGE`] bytes) of `pgn`; its TP.CM is due
    /// at once. `false` (nothing started) when a transfer is in progress or the size is wrong.
    pub fn start(&mut self, pgn: u32, message: &[u8], now_us: u64) -> bool {
        if !self.is_idle() || message.len() <= 8 || message.len() > MAX_MESSAGE {
            return false;
        }
        self.buf[..message.len()].copy_from_slice(message);
        self.bam = Some(Bam::for_message(pgn, message.len()));
        self.next_seq = 0;
        self.due_us = now_us;
        true
    }

    /// Drops the transfer in progress (the address was lost, broadcasts switched off).
    pub fn abort(&mut self) {
        self.bam = None;
    }

    /// The next frame of the transfer, `(identifier, data)` from source address `sa`, when one
    /// is due at `now_us`.
    pub fn poll(&mut self, sa: u8, now_us: u64) -> Option<(u32, [u8; 8])> {
        let bam = self.bam?;
        if now_us < self.due_us {
            return None;
        }
        self.due_us = now_us + BAM_PACKET_INTERVAL_MIN_US;
        let out = if self.next_seq == 0 {
            (
                id(PRIORITY_TRANSPORT, PGN_TP_CM, GLOBAL_ADDRESS, sa),
                bam.to_bytes(),
            )
        } else {
            let message = &self.buf[..usize::from(bam.size)];
            (
                id(PRIORITY_TRANSPORT, PGN_TP_DT, GLOBAL_ADDRESS, sa),
                tp_dt(message, self.next_seq),
            )
        };
        if self.next_seq == bam.packets {
            self.bam = None;
        } else {
            self.next_seq += 1;
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::j1939::{BamEvent, BamReceiver, J1939Id, PGN_DM1};

    #[test]
    fn a_transfer_paced_and_reassembled() {
        let msg: [u8; 22] = core::array::from_fn(|i| i as u8);
        let mut s = BamSender::default();
        assert!(!s.start(PGN_DM1, &msg[..8], 0), "8 bytes fit one frame");
        assert!(s.start(PGN_DM1, &msg, 1_000));
        assert!(!s.start(PGN_DM1, &msg, 1_000), "one transfer at a time");
        let mut rx = BamReceiver::<64>::new();
        let mut t = 1_000;
        let mut times = std::vec::Vec::new();
        let mut done = None;
        while t < 1_000_000 && done.is_none() {
            if let Some((raw, data)) = s.poll(0x80, t) {
                times.push(t);
                if let BamEvent::Complete { pgn, data } = rx.on_frame(J1939Id::parse(raw), &data, t)
                {
                    done = Some((pgn, data.to_vec()));
                }
            }
            t += 100;
        }
        assert_eq!(done, Some((PGN_DM1, msg.to_vec())));
        assert_eq!(times.len(), 1 + 4, "TP.CM and 4 packets");
        assert!(
            times
                .windows(2)
                .all(|w| w[1] - w[0] == BAM_PACKET_INTERVAL_MIN_US)
        );
        assert!(s.is_idle());
    }
}
