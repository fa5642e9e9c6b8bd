//! Shared helpers for the vcan integration tests.
#![deny(missing_docs)]
