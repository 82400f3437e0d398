//! Prepares items on worker threads while the consumer (a training step)
//! works, and hands them out in a fixed order, so that a run's data and
//! augmentations do not depend on thread timing. Workers run at most
//! `lookahead` items ahead of the consumer; the time the consumer waits is
//! measured, to tell whether the step is starved.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

struct Shared {
    next_job: AtomicUsize,
    consumed: Mutex<usize>,
    progress: Condvar,
    stop: AtomicBool,
}

/// An ordered stream of prepared items.
pub struct Loader<T> {
    results: Receiver<(usize, T)>,
    pending: BTreeMap<usize, T>,
    next: usize,
    total: usize,
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    waited: Duration,
}

impl<T: Send + 'static> Loader<T> {
    /// Prepares `prepare(position, order[position])` for every position, on
    /// `workers` threads, at most `lookahead` positions ahead.
    pub fn spawn<F>(order: Vec<usize>, workers: usize, lookahead: usize, prepare: F) -> Self
    where
        F: Fn(usize, usize) -> T + Send + Sync + 'static,
    {
        let total = order.len();
        let lookahead = lookahead.max(1);
        let shared = Arc::new(Shared {
            next_job: AtomicUsize::new(0),
            consumed: Mutex::new(0),
            progress: Condvar::new(),
            stop: AtomicBool::new(false),
        });
        let (sender, results) = sync_channel(lookahead);
        let order = Arc::new(order);
        let prepare = Arc::new(prepare);
        let workers = (0..workers.max(1))
            .map(|_| {
                let (shared, sender, order, prepare) = (
                    shared.clone(),
                    sender.clone(),
                    order.clone(),
                    prepare.clone(),
                );
                std::thread::spawn(move || {
                    yield_to_the_consumer();
                    loop {
                        let position = shared.next_job.fetch_add(1, Ordering::SeqCst);
                        if position >= order.len() {
                            return;
                        }
                        {
                            let mut consumed =
                                shared.consumed.lock().unwrap_or_else(|e| e.into_inner());
                            while position >= *consumed + lookahead
                                && !shared.stop.load(Ordering::SeqCst)
                            {
                                consumed = shared
                                    .progress
                                    .wait(consumed)
                                    .unwrap_or_else(|e| e.into_inner());
                            }
                        }
                        if shared.stop.load(Ordering::SeqCst) {
                            return;
                        }
                        let item = prepare(position, order[position]);
                        if sender.send((position, item)).is_err() {
                            return;
                        }
                    }
                })
            })
            .collect();
        Self {
            results,
            pending: BTreeMap::new(),
            next: 0,
            total,
            shared,
            workers,
            waited: Duration::ZERO,
        }
    }
}

/// Lowers the calling worker's priority (nice 10): the consumer gets the
/// cores first and the workers fill the time it leaves, their lookahead
/// covering the gaps. On 2 cores a training step ran 8.3 samples/s so, 7.1
/// with workers at the step's priority (bench/README.md).
#[cfg(target_os = "linux")]
fn yield_to_the_consumer() {
    // SAFETY: on Linux, setpriority with a thread id sets that thread's
    // nice value; a failure leaves the priority as it was.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, 10);
    }
}

#[cfg(not(target_os = "linux"))]
fn yield_to_the_consumer() {}

impl<T> Loader<T> {
    /// Time `next` spent waiting for items so far.
    pub fn waited(&self) -> Duration {
        self.waited
    }

    pub fn len(&self) -> usize {
        self.total
    }

    pub fn is_empty(&self) -> bool {
        self.total == 0
    }
}

impl<T> Iterator for Loader<T> {
    type Item = T;

    fn next(&mut self) -> Option<T> {
        if self.next >= self.total {
            return None;
        }
        let started = Instant::now();
        while !self.pending.contains_key(&self.next) {
            match self.results.recv() {
                Ok((position, item)) => {
                    self.pending.insert(position, item);
                }
                Err(_) => return None,
            }
        }
        self.waited += started.elapsed();
        let item = self.pending.remove(&self.next);
        self.next += 1;
        *self
            .shared
            .consumed
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = self.next;
        self.shared.progress.notify_all();
        item
    }
}

impl<T> Drop for Loader<T> {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.progress.notify_all();
        // Unblock workers stuck on a full channel, then wait for them.
        while self.results.try_recv().is_ok() {}
        for worker in self.workers.drain(..) {
            while !worker.is_finished() {
                while self.results.try_recv().is_ok() {}
                std::thread::yield_now();
            }
            let _ = worker.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_come_in_order_whatever_the_timing() {
        let order: Vec<usize> = (0..50).rev().collect();
        let loader = Loader::spawn(order.clone(), 3, 4, |position, index| {
            // Uneven work: later positions finish first sometimes.
            std::thread::sleep(Duration::from_micros(((index * 7919) % 13) as u64 * 100));
            (position, index * 2)
        });
        let items: Vec<(usize, usize)> = loader.collect();
        assert_eq!(items.len(), 50);
        for (i, (position, value)) in items.iter().enumerate() {
            assert_eq!(*position, i);
            assert_eq!(*value, order[i] * 2);
        }
    }

    #[test]
    fn dropping_early_stops_the_workers() {
        let mut loader = Loader::spawn((0..1000).collect(), 2, 3, |_, i| i);
        assert_eq!(loader.next(), Some(0));
        drop(loader);
    }
}
