use super::*;

/// Which of `sends` sends of one frame each, `period_us` apart (numbered from 1), wake
/// a consumer woken lazily.
fn woken_at(lazy: &Lazy, period_us: u64, sends: u64) -> Vec<u64> {
    (1..=sends).filter(|i| lazy.due(1, 1, 1_000_000_000 + i * period_us * 1000)).collect()
}

#[test]
fn a_lazily_woken_consumer_is_woken_before_a_frame_waits_longer_than_the_limit() {
    let limit_us = LazyWake::MAX_WAIT_NS / 1000;
    // The first send wakes it (nothing says when the next comes); then at 1 kHz every
    // third, so the oldest frame waits 2 ms (< 3 ms) for its wake-up.
    assert_eq!(woken_at(&Lazy::new(32), 1000, 12), [1, 4, 7, 10]);
    // 400 Hz: every second send (2.5 ms), never a third (5 ms).
    assert_eq!(woken_at(&Lazy::new(32), 2500, 8), [1, 3, 5, 7]);
    for period_us in [400, 1000, 2500, 10_000] {
        let at = woken_at(&Lazy::new(32), period_us, 40);
        let mut last = at[0];
        for a in at.into_iter().skip(1) {
            // The first frame a wake-up covers was sent right after the last wake-up.
            assert!((a - last - 1) * period_us < limit_us, "{period_us} µs: waits {} µs", (a - last - 1) * period_us);
            last = a;
        }
    }
    // 10 kHz: half the consumer's buffer in slices comes first.
    assert_eq!(woken_at(&Lazy::new(32), 100, 24), [1, 9, 17]);
}

#[test]
fn a_lazily_woken_consumer_is_woken_within_the_producers_frame_limit() {
    // Fast pace: slices of 64 frames against a limit of 32 wake it on every send.
    let lazy = Lazy::new(32);
    assert!((1..=10).all(|i| lazy.due(64, 1, 1_000_000_000 + i * 100)));
    // A limit of 4 frames at 10 kHz wakes it every fourth.
    let lazy = Lazy::new(4);
    assert_eq!((1..=12).filter(|i| lazy.due(1, 1, 1_000_000_000 + i * 100_000)).collect::<Vec<_>>(), [1, 5, 9]);
}
