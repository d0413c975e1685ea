//! The RT loop's wake-up latency: how late each period's wake-up came
//! after its deadline, in a fixed histogram (no allocation, O(1) per
//! sample): 1 µs buckets to 100 µs, 10 µs to 1 ms, 100 µs to 10 ms, one
//! bucket beyond. Percentiles are read from the buckets (their upper edges:
//! at most one bucket width above the true value).

/// Buckets of [`Histogram`].
pub const BUCKETS: usize = 100 + 90 + 90 + 1;

/// Wake-up latencies, µs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Histogram {
    counts: [u32; BUCKETS],
    samples: u64,
    min_us: u64,
    max_us: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            counts: [0; BUCKETS],
            samples: 0,
            min_us: u64::MAX,
            max_us: 0,
        }
    }
}

/// The bucket of `us`.
fn bucket(us: u64) -> usize {
    match us {
        0..100 => us as usize,
        100..1000 => 100 + ((us - 100) / 10) as usize,
        1000..10_000 => 190 + ((us - 1000) / 100) as usize,
        _ => BUCKETS - 1,
    }
}

/// The upper edge (µs) of bucket `i` (`u64::MAX` for the last).
pub fn upper_edge(i: usize) -> u64 {
    match i {
        0..100 => i as u64 + 1,
        100..190 => 100 + (i as u64 - 99) * 10,
        190..280 => 1000 + (i as u64 - 189) * 100,
        _ => u64::MAX,
    }
}

impl Histogram {
    /// One wake-up `us` late.
    ///
    /// # Real-time
    /// O(1), no allocation.
    pub fn record(&mut self, us: u64) {
        let b = &mut self.counts[bucket(us)];
        *b = b.saturating_add(1);
        self.samples += 1;
        self.min_us = self.min_us.min(us);
        self.max_us = self.max_us.max(us);
    }

    /// Wake-ups recorded.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Smallest and largest, µs (`None` before the first).
    pub fn range(&self) -> Option<(u64, u64)> {
        (self.samples > 0).then_some((self.min_us, self.max_us))
    }

    /// The latency below which a share `p` (0..=1) of the wake-ups came:
    /// the upper edge of its bucket, capped at the largest seen.
    pub fn percentile(&self, p: f64) -> Option<u64> {
        if self.samples == 0 {
            return None;
        }
        let want = (p.clamp(0.0, 1.0) * self.samples as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (i, c) in self.counts.iter().enumerate() {
            seen += u64::from(*c);
            if seen >= want {
                return Some(upper_edge(i).min(self.max_us));
            }
        }
        Some(self.max_us)
    }

    /// (upper edge µs, count) of every bucket with a count, the edges
    /// capped at the largest seen (the last bucket's, beyond 10 ms, is it).
    pub fn nonzero(&self) -> impl Iterator<Item = (u64, u32)> + '_ {
        self.counts
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > 0)
            .map(|(i, c)| (upper_edge(i).min(self.max_us), *c))
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn buckets_cover_the_range_in_order() {
        for us in [0, 1, 99, 100, 109, 110, 999, 1000, 1099, 9999, 10_000, 1_000_000] {
            let b = bucket(us);
            assert!(us < upper_edge(b), "{us} in bucket {b} up to {}", upper_edge(b));
            if b > 0 {
                assert!(us >= upper_edge(b - 1), "{us} in bucket {b}");
            }
        }
        assert_eq!(bucket(10_000), BUCKETS - 1);
    }

    #[test]
    fn percentiles_come_from_the_buckets() {
        let mut h = Histogram::default();
        assert_eq!(h.percentile(0.5), None);
        for us in 1..=1000u64 {
            h.record(us);
        }
        assert_eq!(h.samples(), 1000);
        assert_eq!(h.range(), Some((1, 1000)));
        // p50: the 500th sample is 500 µs, in the 500..510 bucket.
        assert_eq!(h.percentile(0.5), Some(510));
        assert_eq!(h.percentile(0.99), Some(1000));
        assert_eq!(h.percentile(0.0), Some(2));
        assert_eq!(h.nonzero().map(|(_, c)| u64::from(c)).sum::<u64>(), 1000);
    }

    #[test]
    fn the_bucket_beyond_10_ms_has_the_largest_seen_as_its_edge() {
        let mut h = Histogram::default();
        for us in [150, 28_000, 12_500] {
            h.record(us);
        }
        assert_eq!(h.nonzero().collect::<Vec<_>>(), [(160, 1), (28_000, 2)]);
    }
}
