//! Hop latency and delivery accounting per topic.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// What a subscriber saw on one topic: latency histogram plus lost / out-of-order counts.
#[derive(Debug, Clone)]
pub struct TopicLatency {
    hist: Histogram<u64>,
    /// Last sequence number per publisher.
    last_seq: std::collections::BTreeMap<u64, u64>,
    /// Samples skipped unread per publisher since its last received one.
    skipped_since: std::collections::BTreeMap<u64, u64>,
    pub received: u64,
    pub lost: u64,
    pub out_of_order: u64,
    pub rejected: u64,
    /// Samples the reader left unread ([`TopicLatency::skip`]).
    pub skipped: u64,
}

/// Serialisable summary (microseconds), as it appears in `report.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencySummary {
    pub count: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub lost: u64,
    pub out_of_order: u64,
    pub rejected: u64,
    /// Left unread by a reader that uses only some samples (the launcher's recorder).
    #[serde(default)]
    pub skipped: u64,
}

impl Default for TopicLatency {
    fn default() -> Self {
        Self::new()
    }
}

impl TopicLatency {
    pub fn new() -> TopicLatency {
        TopicLatency {
            // 1 ns .. 100 s at 3 significant digits: low >= 1, high >= 2 * low and at most 5
            // significant digits, the only conditions under which construction can fail.
            hist: Histogram::new_with_bounds(1, 100_000_000_000, 3)
                .expect("valid histogram bounds"),
            last_seq: std::collections::BTreeMap::new(),
            skipped_since: std::collections::BTreeMap::new(),
            received: 0,
            lost: 0,
            out_of_order: 0,
            rejected: 0,
            skipped: 0,
        }
    }

    /// Record one delivery from `publisher`: `seq` from the header, latency in ns (0 =
    /// unknown). Gaps in a publisher's sequence count as lost, steps back as out of order.
    pub fn record(&mut self, publisher: u64, seq: u64, latency_ns: u64) {
        self.received += 1;
        if latency_ns > 0 {
            self.hist.saturating_record(latency_ns);
        }
        let skipped = self.skipped_since.remove(&publisher).unwrap_or(0);
        let last = self.last_seq.entry(publisher).or_insert(0);
        if *last != 0 && seq != 0 {
            if seq == *last + 1 {
                // in order
            } else if seq > *last {
                self.lost += (seq - *last - 1).saturating_sub(skipped);
            } else {
                self.out_of_order += 1;
                return;
            }
        }
        *last = seq;
    }

    /// A sample the reader skipped unread ([`super::Subscriber::drain_sampled`]), from what
    /// its unchecked header calls `publisher`: neither received nor lost. Only the count is
    /// kept (not the sequence number, which nobody checked), and a gap before the next
    /// received sample is lost only beyond it.
    pub fn skip(&mut self, publisher: u64) {
        *self.skipped_since.entry(publisher).or_insert(0) += 1;
        self.skipped += 1;
    }

    pub fn reject(&mut self) {
        self.rejected += 1;
    }

    /// Merge another recorder of the same topic (e.g. from a restarted process).
    pub fn merge(&mut self, other: &TopicLatency) {
        let _ = self.hist.add(&other.hist);
        self.received += other.received;
        self.lost += other.lost;
        self.out_of_order += other.out_of_order;
        self.rejected += other.rejected;
        self.skipped += other.skipped;
    }

    pub fn record_value_ns(&mut self, ns: u64) {
        self.hist.saturating_record(ns.max(1));
    }

    pub fn summary(&self) -> LatencySummary {
        let us = |q: f64| self.hist.value_at_quantile(q) as f64 / 1000.0;
        LatencySummary {
            count: self.hist.len(),
            p50_us: us(0.5),
            p99_us: us(0.99),
            p999_us: us(0.999),
            max_us: self.hist.max() as f64 / 1000.0,
            lost: self.lost,
            out_of_order: self.out_of_order,
            rejected: self.rejected,
            skipped: self.skipped,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_losses_and_reordering() {
        let mut t = TopicLatency::new();
        t.record(7, 1, 1000);
        t.record(7, 2, 2000);
        t.record(7, 5, 3000); // 3, 4 lost
        t.record(7, 4, 3000); // out of order
        t.record(7, 6, 3000);
        t.record(8, 1, 3000); // another (e.g. restarted) publisher counts on its own
        t.record(8, 2, 3000);
        t.record(7, 7, 3000);
        assert_eq!(t.lost, 2);
        assert_eq!(t.out_of_order, 1);
        assert_eq!(t.received, 8);
        let s = t.summary();
        assert_eq!(s.count, 8);
        assert!(s.p50_us >= 2.9 && s.p50_us <= 3.1, "{s:?}");
    }

    #[test]
    fn samples_skipped_unread_are_not_lost_but_a_gap_beyond_them_is() {
        let mut t = TopicLatency::new();
        t.record(7, 1, 1000);
        t.skip(7);
        t.skip(7);
        t.record(7, 4, 1000); // 2, 3 skipped
        t.skip(7);
        t.record(7, 8, 1000); // 5 skipped, 6 and 7 lost
        t.skip(8); // another publisher's skip does not excuse 7's gap
        t.record(7, 10, 1000); // 9 lost
        assert_eq!(t.lost, 3);
        assert_eq!(t.skipped, 4);
        assert_eq!(t.received, 4);
        assert_eq!(t.summary().count, 4);
    }
}
