//! Process exit codes: each class of failure has its own, so scripts can tell them apart.

use std::process::ExitCode;

/// The documented exit statuses of `host-tool`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Exit {
    /// 0: the command did what was asked.
    Success = 0,
    /// 1: a local failure: a file could not be read or written, or an unexpected error.
    Failure = 1,
    /// 2: usage error: bad command line, a value that does not parse, a malformed backup file
    /// or log CSV.
    Usage = 2,
    /// 3: the request was refused (by the node, or before sending by the catalogue check):
    /// out of range, not finite, read-only, unknown parameter, not allowed in this state.
    Refused = 3,
    /// 4: transport failure: the CAN interface is missing or down, or the socket failed.
    Transport = 4,
    /// 5: the node did not answer within `--timeout`, each of `--retries` + 1 times (silent,
    /// absent, or another `--node` id), or `scan` heard no node.
    Silent = 5,
    /// 6: the node speaks another protocol version or schema, or answered with frames that do
    /// not decode.
    Protocol = 6,
    /// 7: `log`/`monitor` finished but frames were lost (counter gaps or socket drops).
    Lost = 7,
    /// 8: `tune --watch`: the change was applied and the node rolled it back by itself (the
    /// vibration grew or a fault tripped within the watch window).
    RolledBack = 8,
}

impl Exit {
    /// The numeric status.
    pub fn code(self) -> u8 {
        self as u8
    }
}

impl From<Exit> for ExitCode {
    fn from(e: Exit) -> Self {
        ExitCode::from(e.code())
    }
}

/// The exit-code table as shown at the end of `host-tool --help`.
pub const EXIT_HELP: &str = "\
Exit status:
  0  success
  1  local failure (file I/O, unexpected error)
  2  usage error (bad command line, unparsable value, malformed backup file or log CSV)
  3  request refused (out of range, not finite, read-only, unknown parameter, refused by the node)
  4  transport failure (CAN interface missing or down, socket error)
  5  node silent (no answer within --timeout, after --retries more attempts; scan: no node heard)
  6  protocol mismatch (other protocol version or schema, undecodable answer)
  7  frames lost while logging (sample-counter gaps or socket drops)
  8  tune --watch: applied, then rolled back by the node (vibration grew or a fault tripped)

Environment:
  AMB_CAN_IFACE  default for --iface (else can0)
  AMB_NODE       default for --node (else 0x80 = 128, the factory node id)
  AMB_CATALOGUE_CACHE  default for --catalogue-cache (else $XDG_CACHE_HOME/amb-host-tool)
  AMB_KEY_FILE   default for --key-file (else the node's development key, if any)
  AMB_KEY_DIR    folder of development keys (else $XDG_CONFIG_HOME/amb-pump/keys)";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn help_lists_every_code() {
        for e in [
            Exit::Success,
            Exit::Failure,
            Exit::Usage,
            Exit::Refused,
            Exit::Transport,
            Exit::Silent,
            Exit::Protocol,
            Exit::Lost,
        ] {
            assert!(
                EXIT_HELP.contains(&format!("\n  {}  ", e.code())),
                "{e:?} missing from help"
            );
        }
    }
}
