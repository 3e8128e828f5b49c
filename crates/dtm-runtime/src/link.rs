//! Bounded links between stages, with a policy for when they are full.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crossbeam_channel::{
    bounded, Receiver, RecvTimeoutError, SendTimeoutError, Sender, TrySendError,
};

use super::LinkPolicy;

/// Counters of one link, shared by its two ends.
#[derive(Debug, Default)]
pub struct LinkStats {
    high_water: AtomicUsize,
    dropped: AtomicU64,
    reasons: Mutex<BTreeMap<String, u64>>,
    receiver_alive: AtomicBool,
}

impl LinkStats {
    /// Highest number of items ever queued at once.
    pub fn high_water(&self) -> usize {
        self.high_water.load(Ordering::Relaxed)
    }

    /// Items discarded by the policy.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Drop counts by reason.
    pub fn drop_reasons(&self) -> BTreeMap<String, u64> {
        self.reasons.lock().map(|r| r.clone()).unwrap_or_default()
    }

    fn record_drop(&self, reason: &str) {
        self.dropped.fetch_add(1, Ordering::Relaxed);
        if let Ok(mut r) = self.reasons.lock() {
            *r.entry(reason.to_string()).or_insert(0) += 1;
        }
    }
}

/// The sending end of a link. Dropping every sender ends the stream.
pub struct LinkSender<T> {
    tx: Sender<T>,
    /// Only for `DropOldest`: lets the sender discard the oldest queued item.
    rx: Option<Receiver<T>>,
    stats: Arc<LinkStats>,
}

/// The receiving end of a link.
pub struct LinkReceiver<T> {
    rx: Receiver<T>,
    stats: Arc<LinkStats>,
}

/// The receiver is gone: the downstream stage has stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the downstream stage has stopped")]
pub struct Disconnected;

/// Creates a link of `capacity` items with `policy`.
pub fn link<T>(capacity: usize, policy: LinkPolicy) -> (LinkSender<T>, LinkReceiver<T>) {
    let (tx, rx) = bounded(capacity.max(1));
    let stats = Arc::new(LinkStats {
        receiver_alive: AtomicBool::new(true),
        ..Default::default()
    });
    let keep = match policy {
        LinkPolicy::Block => None,
        LinkPolicy::DropOldest => Some(rx.clone()),
    };
    (
        LinkSender {
            tx,
            rx: keep,
            stats: stats.clone(),
        },
        LinkReceiver { rx, stats },
    )
}

impl<T> LinkSender<T> {
    /// Sends one item according to the link's policy. `Err` when the receiver is gone.
    pub fn send(&self, item: T) -> Result<(), Disconnected> {
        match &self.rx {
            None => {
                let mut item = item;
                loop {
                    match self.tx.send_timeout(item, Duration::from_millis(100)) {
                        Ok(()) => break,
                        Err(SendTimeoutError::Disconnected(_)) => return Err(Disconnected),
                        Err(SendTimeoutError::Timeout(back)) => {
                            if !self.stats.receiver_alive.load(Ordering::Acquire) {
                                return Err(Disconnected);
                            }
                            item = back;
                        }
                    }
                }
            }
            Some(rx) => {
                let mut item = item;
                loop {
                    if !self.stats.receiver_alive.load(Ordering::Acquire) {
                        return Err(Disconnected);
                    }
                    match self.tx.try_send(item) {
                        Ok(()) => break,
                        Err(TrySendError::Disconnected(_)) => return Err(Disconnected),
                        Err(TrySendError::Full(back)) => {
                            if rx.try_recv().is_ok() {
                                self.stats
                                    .record_drop("link full: dropped the oldest frame");
                            }
                            item = back;
                        }
                    }
                }
            }
        }
        self.stats
            .high_water
            .fetch_max(self.tx.len(), Ordering::Relaxed);
        Ok(())
    }

    /// The link's counters.
    pub fn stats(&self) -> Arc<LinkStats> {
        self.stats.clone()
    }
}

impl<T> LinkReceiver<T> {
    /// The next item, or `None` at end of stream (every sender dropped, queue empty).
    pub fn recv(&self) -> Option<T> {
        self.rx.recv().ok()
    }

    /// Like [`recv`](Self::recv) with a time limit: `Ok(None)` at end of stream,
    /// `Err(())` on time-out.
    pub fn recv_timeout(&self, d: Duration) -> Result<Option<T>, ()> {
        match self.rx.recv_timeout(d) {
            Ok(v) => Ok(Some(v)),
            Err(RecvTimeoutError::Disconnected) => Ok(None),
            Err(RecvTimeoutError::Timeout) => Err(()),
        }
    }

    /// The link's counters.
    pub fn stats(&self) -> Arc<LinkStats> {
        self.stats.clone()
    }
}

impl<T> Drop for LinkReceiver<T> {
    fn drop(&mut self) {
        self.stats.receiver_alive.store(false, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drop_oldest_keeps_the_newest_and_counts() {
        let (tx, rx) = link::<u32>(3, LinkPolicy::DropOldest);
        for i in 0..10 {
            tx.send(i).unwrap();
        }
        drop(tx);
        let got: Vec<u32> = std::iter::from_fn(|| rx.recv()).collect();
        assert_eq!(got, vec![7, 8, 9]);
        assert_eq!(rx.stats().dropped(), 7);
        assert_eq!(rx.stats().high_water(), 3);
        assert_eq!(rx.stats().drop_reasons().values().sum::<u64>(), 7);
    }

    #[test]
    fn block_loses_nothing_and_reports_disconnect() {
        let (tx, rx) = link::<u32>(2, LinkPolicy::Block);
        let h = std::thread::spawn(move || {
            for i in 0..100 {
                tx.send(i).unwrap();
            }
        });
        let got: Vec<u32> = std::iter::from_fn(|| rx.recv()).collect();
        h.join().unwrap();
        assert_eq!(got, (0..100).collect::<Vec<_>>());
        assert_eq!(rx.stats().dropped(), 0);
        let (tx, rx) = link::<u32>(1, LinkPolicy::DropOldest);
        drop(rx);
        assert_eq!(tx.send(1), Err(Disconnected));
    }
}
