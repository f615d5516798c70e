//! Batch bodies' buffers, kept for the next batch.
//!
//! A 10,000-candidate body is 12 MB. Read into a fresh buffer, it is memory the kernel
//! maps a page at a time as the body is copied in: about 2,900 page faults, 3 ms of the
//! time between a client's last byte and its first result (BENCHMARKS.md, "Batches over
//! HTTP"). The buffer of a batch that has ended is kept instead (at most `limit` bytes
//! of them: the server's idle memory grows by at most one large body), and the next
//! batch's body is read into it.

use std::sync::{Mutex, MutexGuard, PoisonError};

use bytes::{Bytes, BytesMut};

#[derive(Debug)]
pub struct BodyBuffers {
    idle: Mutex<Vec<BytesMut>>,
    limit: usize,
}

impl BodyBuffers {
    /// Keeps at most `limit` bytes of idle buffers.
    pub fn new(limit: usize) -> BodyBuffers {
        BodyBuffers {
            idle: Mutex::new(Vec::new()),
            limit,
        }
    }

    /// An empty buffer for a body of about `capacity` bytes: the smallest kept one that
    /// holds it and is not far larger (a small body does not take the buffer a large
    /// one would want), else a new one.
    pub fn take(&self, capacity: usize) -> BytesMut {
        let largest_fitting = capacity.max(1 << 20).saturating_mul(4);
        let mut idle = self.idle();
        let fitting = idle
            .iter()
            .enumerate()
            .filter(|(_, buffer)| (capacity..=largest_fitting).contains(&buffer.capacity()))
            .min_by_key(|(_, buffer)| buffer.capacity())
            .map(|(at, _)| at);
        if let Some(at) = fitting {
            return idle.swap_remove(at);
        }
        drop(idle);
        BytesMut::with_capacity(capacity)
    }

    /// Keeps the buffer behind `bytes` when nothing else holds it and it fits in the
    /// limit (in place of smaller kept ones if need be); otherwise it is freed.
    pub fn give_back(&self, bytes: Bytes) {
        let Ok(mut buffer) = bytes.try_into_mut() else {
            return;
        };
        if buffer.capacity() > self.limit {
            return;
        }
        buffer.clear();
        let mut idle = self.idle();
        let size = buffer.capacity();
        // Room is made by freeing smaller buffers only, smallest first: a large body is
        // the one that pays for a new buffer.
        let smaller: usize = idle
            .iter()
            .map(BytesMut::capacity)
            .filter(|&capacity| capacity < size)
            .sum();
        if held(&idle) - smaller + size > self.limit {
            return;
        }
        idle.sort_by_key(BytesMut::capacity);
        while held(&idle) + size > self.limit {
            idle.remove(0);
        }
        idle.push(buffer);
    }

    /// Bytes kept now (`/metrics`: `grasp_force_batch_buffers_bytes`).
    pub fn held(&self) -> usize {
        held(&self.idle())
    }

    fn idle(&self) -> MutexGuard<'_, Vec<BytesMut>> {
        // A buffer list is valid whatever panicked while it was held.
        self.idle.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

fn held(idle: &[BytesMut]) -> usize {
    idle.iter().map(BytesMut::capacity).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(capacity: usize) -> Bytes {
        let mut buffer = BytesMut::with_capacity(capacity);
        buffer.extend_from_slice(b"{\"candidates\": []}");
        buffer.freeze()
    }

    #[test]
    fn a_buffer_given_back_is_taken_again_empty() {
        let buffers = BodyBuffers::new(1 << 20);
        let bytes = filled(4096);
        let address = bytes.as_ptr();
        buffers.give_back(bytes);
        assert_eq!(buffers.held(), 4096);
        let again = buffers.take(1000);
        assert!(again.is_empty());
        assert_eq!(again.as_ptr(), address, "the same memory");
        assert_eq!(buffers.held(), 0);
        // Too small for what is asked: a new one.
        buffers.give_back(again.freeze());
        assert!(buffers.take(8192).capacity() >= 8192);
        assert_eq!(buffers.held(), 4096);
        // Far larger than a small body needs: kept for a large one.
        let buffers = BodyBuffers::new(64 << 20);
        buffers.give_back(filled(32 << 20));
        assert!(buffers.take(1000).capacity() < 32 << 20);
        assert_eq!(buffers.held(), 32 << 20);
        assert_eq!(buffers.take(20 << 20).capacity(), 32 << 20);
    }

    #[test]
    fn what_is_shared_or_over_the_limit_is_not_kept() {
        let buffers = BodyBuffers::new(10_000);
        let bytes = filled(4096);
        let other = bytes.clone();
        buffers.give_back(bytes);
        assert_eq!(buffers.held(), 0, "still read elsewhere");
        drop(other);
        buffers.give_back(filled(20_000));
        assert_eq!(buffers.held(), 0, "larger than the limit");
        buffers.give_back(filled(4096));
        buffers.give_back(filled(4096));
        assert_eq!(buffers.held(), 8192);
        // A larger one replaces the smaller ones it needs the room of (both here).
        buffers.give_back(filled(6000));
        assert_eq!(buffers.held(), 6000);
        buffers.give_back(filled(1000));
        assert_eq!(buffers.held(), 7000);
        // Room for this one means pushing out a larger one: it is not kept, and the
        // others stay.
        buffers.give_back(filled(4096));
        assert_eq!(buffers.held(), 7000);
    }
}
