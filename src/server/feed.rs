//! A job's event feed: a ring of its last events, by id, that its watchers read at
//! their own pace and a reconnecting client replays from (`Last-Event-ID`).
//!
//! Publishing is the EP thread's per-generation cost, so it is O(1) and shares nothing
//! with watchers but a slot's lock, which a watcher takes only to copy one event out
//! (a watcher a whole ring behind may meet the EP there): no serialisation, no
//! allocation for a progress record, no wake-up of each watcher. One wake-up goes to
//! the job's relay task, which rings a bell all watchers wait on, at most once per
//! [`fan_out_pause`], so the watchers' work, however many they are, comes in bounded
//! bursts instead of once per generation. Each event's rendered form (its JSON) is
//! built by the first watcher that sends it and shared by all the others.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use tokio::sync::Notify;
use tokio::sync::futures::Notified;

/// The relay's pause after ringing the bell: a millisecond per watcher (at least one,
/// at most a second), so that a job's watchers together are woken about 1,000 times a
/// second at most, however many they are: their cost to the server's CPU is bounded
/// (each wake-up then carries more events, or a `lagged` jump). One watcher is woken
/// every millisecond; 1,000 every second (BENCHMARKS.md, "Watchers").
fn fan_out_pause(watchers: usize) -> Duration {
    const FLOOR: Duration = Duration::from_millis(1);
    const PER_WATCHER: Duration = Duration::from_millis(1);
    const CEILING: Duration = Duration::from_secs(1);
    PER_WATCHER
        .saturating_mul(u32::try_from(watchers).unwrap_or(u32::MAX))
        .clamp(FLOOR, CEILING)
}

struct Slot<E> {
    id: u64,
    event: Option<E>,
    /// The event's rendered form, built once by the first watcher that sends it.
    rendered: Option<Arc<str>>,
}

/// The feed of events `E` (cheap to clone: plain data or an `Arc`).
pub struct Feed<E> {
    slots: Box<[Mutex<Slot<E>>]>,
    /// The id of the last event written; publishers take it in turn.
    written: Mutex<u64>,
    /// The same, for readers.
    head: AtomicU64,
    /// The last event has been published: the relay stops after ringing for it.
    closed: AtomicBool,
    /// Wakes the relay (one waiter: O(1) for the publisher).
    kick: Notify,
    /// Wakes every watcher.
    bell: Notify,
    watchers: AtomicUsize,
}

/// One event read from the feed.
pub struct Read<E> {
    pub event: E,
    /// Its rendered form, unless the reader chose not to render it.
    pub rendered: Option<Arc<str>>,
}

/// A watcher's count in its feed, given back when dropped.
pub struct Watching<E> {
    feed: Arc<Feed<E>>,
}

impl<E> Drop for Watching<E> {
    fn drop(&mut self) {
        self.feed.watchers.fetch_sub(1, Ordering::Relaxed);
    }
}

impl<E: Clone> Feed<E> {
    /// A feed keeping the last `capacity` events (at least one).
    pub fn new(capacity: usize) -> Feed<E> {
        let slots = (0..capacity.max(1))
            .map(|_| {
                Mutex::new(Slot {
                    id: 0,
                    event: None,
                    rendered: None,
                })
            })
            .collect();
        Feed {
            slots,
            written: Mutex::new(0),
            head: AtomicU64::new(0),
            closed: AtomicBool::new(false),
            kick: Notify::new(),
            bell: Notify::new(),
            watchers: AtomicUsize::new(0),
        }
    }

    /// What a feed of `capacity` events holds, besides the events' own heap data.
    pub fn bytes(capacity: usize) -> u64 {
        (capacity.max(1) * std::mem::size_of::<Mutex<Slot<E>>>()) as u64
    }

    fn slot(&self, id: u64) -> MutexGuard<'_, Slot<E>> {
        let index = (id % self.slots.len() as u64) as usize;
        // A slot is a plain value: a panic elsewhere cannot leave it half-written.
        self.slots[index]
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Appends an event, taking the next id; `last` closes the feed. O(1): one slot
    /// written, one wake-up of the relay.
    pub fn publish(&self, event: E, last: bool) -> u64 {
        let mut written = self
            .written
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let id = *written + 1;
        let overwritten = {
            let mut slot = self.slot(id);
            let event = slot.event.replace(event);
            let rendered = slot.rendered.take();
            slot.id = id;
            (event, rendered)
        };
        *written = id;
        self.head.store(id, Ordering::SeqCst);
        if last {
            self.closed.store(true, Ordering::SeqCst);
        }
        drop(written);
        self.kick.notify_one();
        // Freed outside the locks.
        drop(overwritten);
        id
    }

    /// Continues the ids of a feed that had published `head` events (a job restored
    /// as finished: its `done` keeps its id). Before any publication only.
    pub fn resume_after(&self, head: u64) {
        let mut written = self
            .written
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        *written = head;
        self.head.store(head, Ordering::SeqCst);
    }

    /// The id of the last event published (0 before the first).
    pub fn head(&self) -> u64 {
        self.head.load(Ordering::SeqCst)
    }

    /// The oldest id still held, given the head.
    pub fn oldest(&self, head: u64) -> u64 {
        head.saturating_sub(self.slots.len() as u64 - 1).max(1)
    }

    /// The most events a live watcher takes in one wake-up before it counts as lagged
    /// (and skips to the latest): the whole ring for one watcher, a share of it for
    /// many (at least 16), so that the events all watchers send per second stay
    /// bounded as their number grows, as their wake-ups do.
    pub fn batch_limit(&self) -> u64 {
        let capacity = self.slots.len();
        let share = capacity / self.watchers.load(Ordering::Relaxed).max(1);
        share.max(16).min(capacity) as u64
    }

    /// The event `id`, rendered by `render` unless already rendered (`render` returns
    /// `None` to skip it: nothing is kept); `None` once it has been overwritten.
    pub fn read(&self, id: u64, render: impl FnOnce(&E) -> Option<String>) -> Option<Read<E>> {
        let mut slot = self.slot(id);
        if slot.id != id {
            return None;
        }
        let event = slot.event.clone()?;
        if slot.rendered.is_none()
            && let Some(text) = render(&event)
        {
            slot.rendered = Some(Arc::from(text));
        }
        Some(Read {
            event,
            rendered: slot.rendered.clone(),
        })
    }

    /// Counts a watcher (for the relay's pace) until the guard drops.
    pub fn watch(self: &Arc<Self>) -> Watching<E> {
        self.watchers.fetch_add(1, Ordering::Relaxed);
        Watching { feed: self.clone() }
    }

    /// Resolves at the next bell. Enable it (`Notified::enable`) before checking
    /// [`Feed::head`], so that an event published in between still wakes the watcher.
    pub fn bell(&self) -> Notified<'_> {
        self.bell.notified()
    }

    /// The relay: rings the bell [`fan_out_pause`] after a publication (at once for the
    /// last), until the feed closes.
    pub async fn relay(self: Arc<Self>) {
        loop {
            self.kick.notified().await;
            // The pause comes first: the events of the next `pause` ring together.
            if !self.closed.load(Ordering::SeqCst) {
                let pause = fan_out_pause(self.watchers.load(Ordering::Relaxed));
                tokio::time::sleep(pause).await;
            }
            self.bell.notify_waiters();
            if self.closed.load(Ordering::SeqCst) {
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reader_gets_each_event_until_it_is_overwritten_and_renders_it_once() {
        let feed: Feed<u64> = Feed::new(4);
        for value in 1..=6 {
            assert_eq!(feed.publish(value * 10, false), value);
        }
        assert_eq!(feed.head(), 6);
        assert_eq!(feed.oldest(6), 3);
        assert!(
            feed.read(2, |_| Some(String::new())).is_none(),
            "overwritten"
        );
        let mut renders = 0;
        for _ in 0..3 {
            let read = feed
                .read(5, |value| {
                    renders += 1;
                    Some(value.to_string())
                })
                .unwrap();
            assert_eq!(read.event, 50);
            assert_eq!(read.rendered.as_deref(), Some("50"));
        }
        assert_eq!(renders, 1, "rendered once, shared");
        let skipped = feed.read(6, |_| None).unwrap();
        assert!(skipped.rendered.is_none());
    }

    #[test]
    fn the_pause_grows_with_the_watchers_within_bounds() {
        assert_eq!(fan_out_pause(0), Duration::from_millis(1));
        assert_eq!(fan_out_pause(64), Duration::from_millis(64));
        assert_eq!(fan_out_pause(1_000_000), Duration::from_secs(1));
    }
}
