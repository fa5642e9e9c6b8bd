//! The CAN node's statics, no heap: the full-rate capture's 24 KiB ring is a zero-initialised
//! static (`.bss`, never on the stack), and the node, which records into it, is built once
//! into a static of its own. Built on the stack with its ring inside and moved into the idle
//! loop's struct, the node was the stack's largest item, twice (docs/performance.md).

use core::cell::UnsafeCell;
use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicBool, Ordering};

use controller::capture::{Ring, empty_ring};
use controller::node::{MemStorage, Node};

/// The node this image runs: its capture ring is [`RING`].
pub type TheNode = Node<MemStorage, &'static mut Ring>;

/// A static handed out once, as `&'static mut`.
struct Once<T> {
    value: UnsafeCell<T>,
    taken: AtomicBool,
}

// SAFETY: the cell is borrowed exactly once, by the caller that wins `taken`.
#[allow(unsafe_code)]
unsafe impl<T> Sync for Once<T> {}

impl<T> Once<T> {
    const fn new(value: T) -> Self {
        Self {
            value: UnsafeCell::new(value),
            taken: AtomicBool::new(false),
        }
    }

    // A `&mut` out of `&self` is what this type is for: `taken` hands it out once.
    #[allow(clippy::mut_from_ref)]
    fn take(&'static self) -> Option<&'static mut T> {
        if self.taken.swap(true, Ordering::AcqRel) {
            return None;
        }
        // SAFETY: `taken` was false, so this is the one and only borrow of the cell, and it
        // lives as long as the static.
        #[allow(unsafe_code)]
        Some(unsafe { &mut *self.value.get() })
    }
}

/// The capture's ring: all zeros, so in `.bss` and built by the start-up code, not the stack.
static RING: Once<Ring> = Once::new(empty_ring());

/// Room for the node.
static NODE: Once<MaybeUninit<TheNode>> = Once::new(MaybeUninit::uninit());

/// The node `build` makes with the ring, in its static; `None` on a second call. Not
/// inlined: the node's own 9 KiB may pass through this frame while it is built, which is
/// gone before the run's deep calls.
#[inline(never)]
pub fn place(build: impl FnOnce(&'static mut Ring) -> TheNode) -> Option<&'static mut TheNode> {
    let ring = RING.take()?;
    Some(NODE.take()?.write(build(ring)))
}
