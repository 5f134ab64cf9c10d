//! Items on a few threads, each thread taking the next item as it finishes one: for work
//! that is single-threaded and CPU-bound per item (a campaign's runs, a test's flights),
//! so that every core stays busy to the end whatever each item costs.

use std::sync::atomic::{AtomicUsize, Ordering};

/// `f` of every item on `jobs` threads (at least one); the results in the items' order.
/// Once `stop()` says so no further item is begun, and the results are those of the items
/// begun. A panic in `f` is raised again here, as it was.
pub fn map_on_threads<T: Sync, R: Send>(items: &[T], jobs: usize, stop: impl Fn() -> bool + Sync, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let mut done: Vec<(usize, R)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..jobs.max(1))
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        if k >= items.len() || stop() {
                            return mine;
                        }
                        mine.push((k, f(&items[k])));
                    }
                })
            })
            .collect();
        workers.into_iter().flat_map(|w| w.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))).collect()
    });
    done.sort_by_key(|(k, _)| *k);
    done.into_iter().map(|(_, r)| r).collect()
}

/// The cores this process may run on (two, this project's machine, when the system
/// cannot say).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(2, |n| n.get())
}

/// `f` of every item on a thread per core ([`cores`]); the results in the items' order.
pub fn map_on_every_core<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    map_on_threads(items, cores(), || false, f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicBool;

    #[test]
    fn every_item_once_in_order_and_none_begun_after_the_stop() {
        let items: Vec<u64> = (0..50).collect();
        assert_eq!(map_on_threads(&items, 3, || false, |x| x * x), items.iter().map(|x| x * x).collect::<Vec<_>>());
        assert_eq!(map_on_threads(&items, 0, || false, |x| *x), items, "no jobs asked: one thread");
        let stopped = AtomicBool::new(false);
        let got = map_on_threads(
            &items,
            2,
            || stopped.load(Ordering::SeqCst),
            |x| {
                if *x == 9 {
                    stopped.store(true, Ordering::SeqCst);
                }
                *x
            },
        );
        assert!(got.len() >= 10 && got.len() < 50 && got.iter().zip(&items).all(|(a, b)| a == b), "{got:?}");
    }
}
