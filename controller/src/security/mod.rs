//! The node's secret: where its key lives and how it gets there.
//!
//! One AES-128 key per node ([`proto::auth::Key`]) authenticates every request that changes
//! state (see `docs/security.md`). The key sits in a [`KeyStore`]: on a target a write-once
//! area (an OTP block, or a flash page the boot code write-protects once it holds a key), in
//! the simulator a file given with `vcan-sim run --key-file`.
//!
//! **Provisioning** ([`provision`]) is a local step, never a bus request: end-of-line
//! programming over the debug port, or the factory's first boot, calls it with the key the
//! production system generated and registered for the pump. It refuses once a key is set, and
//! no request of the protocol reaches it: a node with a key keeps that key for life (a key
//! change is a re-flash over the debug port, which a vehicle's bus does not offer). A node
//! without a key refuses every write ([`proto::ErrorCode`]'s authentication errors) and
//! serves reads.
//!
//! The MAC primitive itself is [`proto::auth`] (AES-128-CMAC, constant-time tag comparison),
//! shared with the host so both sides compute the same bytes. A UDS SecurityAccess server
//! answers with [`proto::auth::security_access_key`] under [`KeyStore::load`]'s key.

pub mod guard;

pub use guard::{AuthError, Guard, GuardState};
pub use proto::auth::Key;

/// Why a key could not be provisioned.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProvisionError {
    /// The node already holds a key: provisioning is once per node.
    AlreadyProvisioned,
    /// The key store failed to program.
    Io,
}

impl core::fmt::Display for ProvisionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ProvisionError::AlreadyProvisioned => "the node already holds a key",
            ProvisionError::Io => "the key store failed to program",
        })
    }
}

impl core::error::Error for ProvisionError {}

/// Where a node keeps its key: write-once from the node's point of view.
pub trait KeyStore {
    /// The provisioned key, or `None` when the node has none (or its store is unreadable).
    fn load(&mut self) -> Option<Key>;
    /// Programs `key` into an empty store. Implementations refuse a second key
    /// ([`ProvisionError::AlreadyProvisioned`]) even if [`provision`] was bypassed.
    fn program(&mut self, key: &Key) -> Result<(), ProvisionError>;
}

/// Provisions `key` into `store` if it holds none yet; refuses otherwise and changes nothing.
///
/// Call it from local code only (a factory test mode, the debug port): never wire it to a
/// request the bus can send.
pub fn provision<K: KeyStore>(store: &mut K, key: &Key) -> Result<(), ProvisionError> {
    if store.load().is_some() {
        return Err(ProvisionError::AlreadyProvisioned);
    }
    store.program(key)
}

/// A key store in RAM (tests; a target reading its key from OTP would implement
/// [`KeyStore`] over that instead).
#[derive(Debug, Clone, Default)]
pub struct MemKeyStore {
    key: Option<Key>,
}

impl MemKeyStore {
    /// A store already holding `key` (a node provisioned before this boot).
    pub fn with_key(key: Key) -> Self {
        MemKeyStore { key: Some(key) }
    }
}

impl KeyStore for MemKeyStore {
    fn load(&mut self) -> Option<Key> {
        self.key.clone()
    }

    fn program(&mut self, key: &Key) -> Result<(), ProvisionError> {
        if self.key.is_some() {
            return Err(ProvisionError::AlreadyProvisioned);
        }
        self.key = Some(key.clone());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn provisioning_is_once() {
        let first = Key::from_bytes([1; 16]);
        let second = Key::from_bytes([2; 16]);
        let mut store = MemKeyStore::default();
        assert!(store.load().is_none());
        assert_eq!(provision(&mut store, &first), Ok(()));
        assert_eq!(
            provision(&mut store, &second),
            Err(ProvisionError::AlreadyProvisioned)
        );
        // Programming directly is refused too, and the first key stays.
        assert_eq!(
            store.program(&second),
            Err(ProvisionError::AlreadyProvisioned)
        );
        let key = store.load().unwrap();
        assert_eq!(key.as_bytes(), first.as_bytes());
    }
}
