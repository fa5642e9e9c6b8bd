//! The host session: its timing, shared by the node and every host.
//!
//! A host that watches or tunes the bearing for a while (`host-tool monitor`, `log`) opens a
//! session with `Op::OpenSession`, keeps it alive with `Op::KeepAlive` every
//! [`keepalive_period_ms`] and closes it with `Op::CloseSession`. Only while a session is
//! open does the node watch for a silent host: `comm_timeout_ms` after the last keep-alive
//! it ends the session, raises the comm-timeout flag and, with `comm_fallback`, switches to
//! the safe baseline. A request outside a session (a one-shot `get` or `set`) never arms the
//! timeout. One session per node: `OpenSession` with another token is refused with
//! `ErrorCode::SessionBusy` until the holder closes it or it expires.
//!
//! The CAN id cannot tell hosts apart (every host sends from source address 0xF9), so the
//! session is named by a token the host draws at random; keep-alive and close carry it.
//! Authentication (a key-based proof of the host) belongs to opening this same session: it
//! adds a step to `OpenSession`, not a second kind of session.

/// Longest keep-alive period a host uses, ms.
pub const KEEPALIVE_MAX_MS: u32 = 250;

/// Keep-alives per comm timeout: a host may miss three in a row before the session expires.
pub const KEEPALIVES_PER_TIMEOUT: u32 = 4;

/// How often a host sends `KeepAlive` for a session whose timeout is `timeout_ms`:
/// a quarter of the timeout, at most [`KEEPALIVE_MAX_MS`] (250 ms at the default 1 s).
pub const fn keepalive_period_ms(timeout_ms: u32) -> u32 {
    let quarter = timeout_ms / KEEPALIVES_PER_TIMEOUT;
    if quarter < KEEPALIVE_MAX_MS {
        quarter
    } else {
        KEEPALIVE_MAX_MS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keepalive_period() {
        assert_eq!(keepalive_period_ms(1000), 250);
        assert_eq!(keepalive_period_ms(600_000), 250);
        assert_eq!(keepalive_period_ms(400), 100);
        assert_eq!(keepalive_period_ms(100), 25);
    }
}
