//! The record queue between the server thread and the MCAP writer thread: a bounded ring
//! with one producer and one consumer.
//!
//! Each side owns one index and only reads the other's: the producer writes the slot, then
//! publishes it by advancing `tail` (release); the consumer reads `tail` (acquire), takes
//! the slot, then frees it by advancing `head` (release). Neither side ever waits for the
//! other: a push into a full ring fails at once (the record is counted as dropped), a pop
//! of an empty ring returns `None` at once.
//!
//! That last point is why this is not a multi-producer queue such as crossbeam's
//! `ArrayQueue`: there a producer first claims a slot and only then fills it, and a consumer
//! that finds a claimed slot not yet filled spins until it is. A server thread preempted in
//! the middle of its push (a 5.6 KiB copy) then kept the writer spinning for as long as the
//! server was off the CPU: measured on the 2-vCPU reference VM under load, runs of the
//! writer of 50–150 ms in which no record reached the OS (BENCHMARKS.md, issue 26). Here a
//! slot is visible to the consumer only once it is filled.
//!
//! The single producer and the single consumer are enforced by ownership: [`ring`] returns
//! one [`Producer`] and one [`Consumer`], neither of which can be cloned.

use std::cell::UnsafeCell;
use std::mem::MaybeUninit;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// An index on a cache line of its own, so that the producer's and the consumer's writes do
/// not contend for one line.
#[repr(align(128))]
struct Padded(AtomicUsize);

struct Ring<T> {
    slots: Box<[UnsafeCell<MaybeUninit<T>>]>,
    /// Next slot to pop (written by the consumer only); counts up without wrapping.
    head: Padded,
    /// Next slot to push (written by the producer only); counts up without wrapping.
    tail: Padded,
}

// SAFETY: a slot is accessed by the producer only while it is not between head and tail,
// and by the consumer only while it is; the release/acquire pairs on head and tail order
// the accesses. `T: Send` moves values from one thread to the other.
unsafe impl<T: Send> Sync for Ring<T> {}
// SAFETY: as above; the ring owns its values.
unsafe impl<T: Send> Send for Ring<T> {}

impl<T> Drop for Ring<T> {
    fn drop(&mut self) {
        let head = self.head.0.load(Ordering::Relaxed);
        let tail = self.tail.0.load(Ordering::Relaxed);
        for i in head..tail {
            let slot = &mut self.slots[i % self.slots.len()];
            // SAFETY: slots between head and tail hold values pushed and not popped; both
            // handles are gone (this is the last reference), so nothing else touches them.
            unsafe { slot.get_mut().assume_init_drop() };
        }
    }
}

/// The pushing side (the server thread).
pub struct Producer<T> {
    ring: Arc<Ring<T>>,
}

/// The popping side (the writer thread).
pub struct Consumer<T> {
    ring: Arc<Ring<T>>,
}

/// A ring of `capacity` values (at least 1). The slots are allocated here and not touched,
/// so pages the ring never uses are never made resident.
pub fn ring<T>(capacity: usize) -> (Producer<T>, Consumer<T>) {
    let capacity = capacity.max(1);
    let slots = (0..capacity)
        .map(|_| UnsafeCell::new(MaybeUninit::uninit()))
        .collect();
    let ring = Arc::new(Ring {
        slots,
        head: Padded(AtomicUsize::new(0)),
        tail: Padded(AtomicUsize::new(0)),
    });
    (Producer { ring: ring.clone() }, Consumer { ring })
}

impl<T> Producer<T> {
    /// Pushes `value`, or gives it back if the ring is full. Never waits.
    pub fn push(&mut self, value: T) -> Result<(), T> {
        let r = &*self.ring;
        let tail = r.tail.0.load(Ordering::Relaxed);
        let head = r.head.0.load(Ordering::Acquire);
        if tail - head == r.slots.len() {
            return Err(value);
        }
        let slot = &r.slots[tail % r.slots.len()];
        // SAFETY: the slot is outside head..tail, so the consumer does not read it (the
        // acquire load of head orders its last read of it before this write), and this is
        // the only producer.
        unsafe { (*slot.get()).write(value) };
        r.tail.0.store(tail + 1, Ordering::Release);
        Ok(())
    }
}

impl<T> Consumer<T> {
    /// Pops the oldest value, or `None` if the ring is empty. Never waits.
    pub fn pop(&mut self) -> Option<T> {
        let r = &*self.ring;
        let head = r.head.0.load(Ordering::Relaxed);
        let tail = r.tail.0.load(Ordering::Acquire);
        if head == tail {
            return None;
        }
        let slot = &r.slots[head % r.slots.len()];
        // SAFETY: the slot is inside head..tail: the producer filled it before its release
        // store of tail (which the acquire load above saw) and does not touch it again until
        // head passes it; this is the only consumer.
        let value = unsafe { (*slot.get()).assume_init_read() };
        r.head.0.store(head + 1, Ordering::Release);
        Some(value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifo_order_full_and_empty() {
        let (mut p, mut c) = ring::<u32>(3);
        assert_eq!(c.pop(), None);
        for i in 0..3 {
            p.push(i).unwrap();
        }
        assert_eq!(p.push(9), Err(9), "full");
        assert_eq!(c.pop(), Some(0));
        p.push(3).unwrap();
        assert_eq!(
            (c.pop(), c.pop(), c.pop(), c.pop()),
            (Some(1), Some(2), Some(3), None)
        );
    }

    #[test]
    fn values_left_in_the_ring_are_dropped_once() {
        let counter = Arc::new(());
        {
            let (mut p, mut c) = ring(4);
            for _ in 0..4 {
                p.push(counter.clone()).unwrap();
            }
            drop(c.pop());
            assert_eq!(Arc::strong_count(&counter), 4);
        }
        assert_eq!(Arc::strong_count(&counter), 1);
    }

    #[test]
    fn two_threads_pass_a_million_values_in_order() {
        let (mut p, mut c) = ring::<u64>(64);
        let n = 1_000_000u64;
        let producer = std::thread::spawn(move || {
            let mut i = 0;
            let mut full = 0u64;
            while i < n {
                match p.push(i) {
                    Ok(()) => i += 1,
                    Err(_) => {
                        full += 1;
                        std::hint::spin_loop();
                    }
                }
            }
            full
        });
        let mut next = 0;
        while next < n {
            if let Some(v) = c.pop() {
                assert_eq!(v, next);
                next += 1;
            }
        }
        producer.join().unwrap();
        assert_eq!(c.pop(), None);
    }
}
