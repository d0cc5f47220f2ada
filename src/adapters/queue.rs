//! A bounded hand-off between the simulation thread and a sender thread that
//! drops the oldest item when full, so a slow consumer never stalls a step.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

/// A bounded queue that drops its oldest item instead of blocking the producer.
pub struct DropOldest<T> {
    inner: Mutex<(VecDeque<T>, bool, u64)>,
    ready: Condvar,
    capacity: usize,
}

impl<T> DropOldest<T> {
    /// A queue holding at most `capacity` (≥ 1) items.
    pub fn new(capacity: usize) -> Self {
        Self {
            inner: Mutex::new((VecDeque::new(), false, 0)),
            ready: Condvar::new(),
            capacity: capacity.max(1),
        }
    }

    /// Adds an item, dropping the oldest when full; never blocks for long.
    pub fn push(&self, item: T) {
        let mut g = self.inner.lock().expect("queue lock");
        if g.0.len() == self.capacity {
            g.0.pop_front();
            g.2 += 1;
        }
        g.0.push_back(item);
        self.ready.notify_one();
    }

    /// Waits up to `timeout` for an item; `None` on time-out or once closed and empty.
    pub fn pop(&self, timeout: Duration) -> Option<T> {
        let mut g = self.inner.lock().expect("queue lock");
        if g.0.is_empty() && !g.1 {
            g = self.ready.wait_timeout(g, timeout).expect("queue lock").0;
        }
        g.0.pop_front()
    }

    /// Marks the queue closed: consumers drain what is left, then stop.
    pub fn close(&self) {
        self.inner.lock().expect("queue lock").1 = true;
        self.ready.notify_all();
    }

    /// True once closed.
    pub fn is_closed(&self) -> bool {
        self.inner.lock().expect("queue lock").1
    }

    /// Items dropped so far because the consumer was slow.
    pub fn dropped(&self) -> u64 {
        self.inner.lock().expect("queue lock").2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A full queue keeps the newest items and counts the dropped ones.
    #[test]
    fn drops_the_oldest() {
        let q = DropOldest::new(2);
        for i in 0..5 {
            q.push(i);
        }
        assert_eq!(q.dropped(), 3);
        assert_eq!(q.pop(Duration::ZERO), Some(3));
        assert_eq!(q.pop(Duration::ZERO), Some(4));
        assert_eq!(q.pop(Duration::from_millis(1)), None);
        q.close();
        assert!(q.is_closed());
    }
}
