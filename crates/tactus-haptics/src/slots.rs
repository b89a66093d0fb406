//! Lock-free single-writer, single-reader slots: a triple buffer over `Copy` data.
//!
//! The writer owns one buffer, the reader another, and the third sits in the middle. Publishing writes
//! the writer's buffer and swaps it with the middle one (one atomic swap); reading swaps the middle one
//! with the reader's if it holds something new. Neither side ever waits or retries, and the reader always
//! gets the newest complete value: wait-free, no torn reads, no `unsafe` data races (each buffer is
//! touched by one side at a time, handed over by the acquire/release swap).

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;

const INDEX: u8 = 0b011;
const FRESH: u8 = 0b100;

struct Shared<T> {
    buffers: [UnsafeCell<(u64, T)>; 3],
    /// Index of the middle buffer, with FRESH set when the writer put a value there the reader has not
    /// taken.
    middle: AtomicU8,
}

// Safety: a buffer is accessed only by the side that owns its index; ownership changes hands only through
// the AcqRel swap of `middle`, which orders the accesses.
unsafe impl<T: Send> Sync for Shared<T> {}
unsafe impl<T: Send> Send for Shared<T> {}

/// The writing half.
pub struct SlotWriter<T> {
    shared: Arc<Shared<T>>,
    back: u8,
    seq: u64,
}

/// The reading half.
pub struct SlotReader<T> {
    shared: Arc<Shared<T>>,
    front: u8,
}

/// A new slot holding `initial` with sequence number 0 (nothing published yet).
pub fn slot<T: Copy + Send>(initial: T) -> (SlotWriter<T>, SlotReader<T>) {
    let shared = Arc::new(Shared {
        buffers: [UnsafeCell::new((0, initial)), UnsafeCell::new((0, initial)), UnsafeCell::new((0, initial))],
        middle: AtomicU8::new(1),
    });
    (SlotWriter { shared: shared.clone(), back: 0, seq: 0 }, SlotReader { shared, front: 2 })
}

impl<T: Copy + Send> SlotWriter<T> {
    /// Publishes `value`; returns its sequence number (1, 2, ...).
    pub fn publish(&mut self, value: T) -> u64 {
        self.seq += 1;
        // Safety: `back` is owned by the writer until the swap below hands it over.
        unsafe { *self.shared.buffers[self.back as usize].get() = (self.seq, value) };
        let old = self.shared.middle.swap(self.back | FRESH, Ordering::AcqRel);
        self.back = old & INDEX;
        self.seq
    }

    /// How many values were published.
    pub fn published(&self) -> u64 {
        self.seq
    }
}

impl<T: Copy + Send> SlotReader<T> {
    /// The newest value and its sequence number (0 for the initial value).
    pub fn read(&mut self) -> (u64, T) {
        if self.shared.middle.load(Ordering::Relaxed) & FRESH != 0 {
            let old = self.shared.middle.swap(self.front, Ordering::AcqRel);
            self.front = old & INDEX;
        }
        // Safety: `front` is owned by the reader.
        unsafe { *self.shared.buffers[self.front as usize].get() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn newest_value_wins() {
        let (mut w, mut r) = slot(0u32);
        assert_eq!(r.read(), (0, 0));
        w.publish(5);
        w.publish(6);
        assert_eq!(r.read(), (2, 6));
        assert_eq!(r.read(), (2, 6));
        w.publish(7);
        assert_eq!(r.read(), (3, 7));
        assert_eq!(w.published(), 3);
    }

    /// A writer and a reader hammer one slot from two threads: every value read is one that was written
    /// whole (its fields agree), and sequence numbers never go back.
    #[test]
    fn no_torn_or_stale_reads_under_contention() {
        #[derive(Clone, Copy)]
        struct Big {
            a: u64,
            b: [u64; 15],
        }
        let (mut w, mut r) = slot(Big { a: 0, b: [0; 15] });
        const N: u64 = 300_000;
        let writer = std::thread::spawn(move || {
            for i in 1..=N {
                w.publish(Big { a: i, b: [i.wrapping_mul(0x9E37_79B9_7F4A_7C15); 15] });
            }
        });
        let mut last = 0;
        let mut reads = 0u64;
        let mut distinct = 0u64;
        loop {
            let (seq, v) = r.read();
            reads += 1;
            assert_eq!(seq, v.a, "sequence and payload disagree");
            assert!(v.b.iter().all(|&x| x == v.a.wrapping_mul(0x9E37_79B9_7F4A_7C15)), "torn read at {seq}");
            assert!(seq >= last, "went back from {last} to {seq}");
            if seq > last {
                distinct += 1;
            }
            last = seq;
            if seq == N {
                break;
            }
            if writer.is_finished() && reads > 10 * N {
                break;
            }
        }
        writer.join().unwrap();
        assert_eq!(r.read().0, N, "the last value published must be read");
        assert!(distinct >= 1);
    }
}
