//! Property tests of request authentication: the authenticated request decoder never panics,
//! and a MAC verifies only with its own key, node, request and freshness value.

use proptest::prelude::*;
use proto::NodeId;
use proto::auth::{self, AuthTrailer, Key, TRAILER_LEN};

fn any_node() -> impl Strategy<Value = NodeId> {
    (0u8..=NodeId::MAX).prop_map(|n| NodeId::new(n).unwrap())
}

fn any_key() -> impl Strategy<Value = [u8; 16]> {
    any::<[u8; 16]>()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Any bytes: the split into request and trailer returns, and what it returns is
    /// consistent (the request is a prefix, a trailer takes exactly the rest).
    #[test]
    fn split_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..64)) {
        if let Ok((req, trailer)) = auth::split_payload(&bytes) {
            prop_assert!(bytes.starts_with(req));
            let rest = bytes.len() - req.len();
            prop_assert_eq!(rest, if trailer.is_some() { TRAILER_LEN } else { 0 });
            if let Some(t) = trailer {
                prop_assert_eq!(&t.to_bytes()[..], &bytes[req.len()..]);
            }
        }
        let _ = AuthTrailer::from_bytes(&bytes);
    }

    /// The tag verifies with everything as signed and fails when any one input differs.
    #[test]
    fn mac_verifies_only_with_its_own_inputs(
        k in any_key(), k2 in any_key(),
        node in any_node(), node2 in any_node(),
        req in proptest::collection::vec(any::<u8>(), 1..40),
        flip in any::<(usize, u8)>(),
        f in any::<u32>(), f2 in any::<u32>(),
    ) {
        let key = Key::from_bytes(k);
        let t = AuthTrailer::sign(&key, node, &req, f);
        prop_assert!(t.verifies(&key, node, &req));
        if k2 != k {
            prop_assert!(!t.verifies(&Key::from_bytes(k2), node, &req));
        }
        if node2 != node {
            prop_assert!(!t.verifies(&key, node2, &req));
        }
        if f2 != f {
            let replayed = AuthTrailer { freshness: f2, ..t };
            prop_assert!(!replayed.verifies(&key, node, &req));
        }
        let (i, bit) = (flip.0 % req.len(), 1u8 << (flip.1 % 8));
        let mut other = req.clone();
        other[i] ^= bit;
        prop_assert!(!t.verifies(&key, node, &other));
        prop_assert!(!t.verifies(&key, node, &req[..req.len() - 1]));
    }
}
