//! Batch bodies' buffers, kept for the next batch.
//!
//! A 10,000-candidate body is 12 MB. Read into a fresh buffer, it is memory the kernel
//! maps a page at a time as the body is copied in: about 2,900 page faults, which made
//! the copies 5-7 ms instead of 0.3-0.9 (BENCHMARKS.md, "Batches over HTTP"). The
//! buffer of a batch that has ended is kept instead (at most `limit` bytes of them: the
//! server's idle memory grows by at most one large body), and the next batch's body is
//! read into it. A new buffer's pages are mapped in bulk ahead of the body ([`append`]),
//! not one fault at a time as it is copied in.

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

/// How far ahead of the bytes copied in a body's pages are mapped, at most.
const MAP_AHEAD: usize = 1 << 20;

/// Appends `chunk` to a body's `buffer`, first having the kernel map the pages it will
/// fill, and ahead of them as many as the body holds so far (up to a MiB), in one call;
/// `mapped` is how far the buffer is mapped (0 for a new one). Copied into fresh memory,
/// a 12 MB body took about 2,900 page faults, each a trap into the kernel;
/// `MADV_POPULATE_WRITE` (Linux 5.14) maps them in bulk. Ahead only in proportion to
/// what has come: a client that declares a large body and sends a few bytes makes the
/// server map a few pages, not the body's length nor a MiB.
pub fn append(buffer: &mut BytesMut, mapped: &mut usize, chunk: &[u8]) {
    let needed = buffer.len() + chunk.len();
    if needed > buffer.capacity() {
        // A new allocation: none of it mapped but what is copied into it.
        buffer.reserve(chunk.len());
        *mapped = buffer.len();
    }
    if needed > *mapped {
        let upto = needed
            .saturating_add(needed.min(MAP_AHEAD))
            .min(buffer.capacity());
        map_pages(buffer, *mapped..upto);
        *mapped = upto;
    }
    buffer.extend_from_slice(chunk);
}

/// Maps the whole pages inside `range` (offsets into `buffer`'s allocation); a hint,
/// whose failure changes nothing (the pages then fault in as they are written).
#[cfg(target_os = "linux")]
fn map_pages(buffer: &BytesMut, range: std::ops::Range<usize>) {
    static PAGE: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    let page = *PAGE.get_or_init(|| {
        // SAFETY: sysconf reads only its argument.
        let size = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
        usize::try_from(size)
            .ok()
            .filter(|size| size.is_power_of_two())
            .unwrap_or(4096)
    });
    let base = buffer.as_ptr() as usize;
    let first = (base + range.start).next_multiple_of(page);
    let last = (base + range.end) / page * page;
    if last > first {
        // SAFETY: `first..last` is whole pages inside the buffer's own allocation
        // (`range.end` is at most its capacity, and the end is rounded down);
        // populating writes no byte a program can see (fresh pages read as zero,
        // mapped ones are left as they are).
        unsafe {
            libc::madvise(
                first as *mut libc::c_void,
                last - first,
                libc::MADV_POPULATE_WRITE,
            );
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn map_pages(_buffer: &BytesMut, _range: std::ops::Range<usize>) {}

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
    fn appended_chunks_make_the_body_whatever_the_buffer_held() {
        // Into a buffer too small (it grows), and into one large enough, mapped a MiB
        // ahead: the same bytes, and never mapped past the allocation.
        let chunks: Vec<Vec<u8>> = (0..40u8)
            .map(|index| vec![index; 100_000 + 997 * usize::from(index)])
            .collect();
        let whole: Vec<u8> = chunks.concat();
        for capacity in [10, 5 << 20, 8 << 20] {
            let mut buffer = BytesMut::with_capacity(capacity);
            let mut mapped = 0;
            for chunk in &chunks {
                append(&mut buffer, &mut mapped, chunk);
                assert!(mapped >= buffer.len() && mapped <= buffer.capacity());
            }
            assert_eq!(&buffer[..], &whole[..], "capacity {capacity}");
        }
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
