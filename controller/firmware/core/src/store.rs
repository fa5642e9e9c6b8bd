//! The image's non-volatile store, in RAM: it holds a record saying "do not levitate at power
//! up", as a pump whose vehicle lets the host decide when to lift off would, so the lift-off
//! the image measures is the one its scripted host requests with `Enable`.

use controller::node::MemStorage;
use controller::node::storage::{RECORD_MAX, RecordKind, encode_record, save_record};
use proto::Value;
use proto::catalogue::id;

/// A store whose record has `levitate_at_power_up = false` (everything else at its default).
pub fn landed_until_enabled() -> MemStorage {
    let mut buf = [0u8; RECORD_MAX];
    let entry = (id::LEVITATE_AT_POWER_UP, Value::Bool(false).to_raw());
    let n = encode_record(core::iter::once(entry), &mut buf);
    let mut s = MemStorage::default();
    // a record of one entry fits its page of erased RAM flash: cannot fail (the test below
    // boots a node from it)
    let _ = save_record(&mut s, RecordKind::Params, &buf[..n]);
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::node::Node;
    use proto::ids::NodeId;

    #[test]
    fn the_node_boots_from_it_with_its_record_not_defaulted() {
        let node = Node::new(NodeId::DEFAULT, landed_until_enabled());
        assert_eq!(node.flags() & proto::NodeState::FLAG_STORE_DEFAULTED, 0);
        assert!(!node.config().levitate_at_power_up);
    }
}
