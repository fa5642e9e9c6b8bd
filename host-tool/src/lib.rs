//! Library behind the `host-tool` command line: talks to an AMB controller node over SocketCAN.
#![deny(missing_docs)]
