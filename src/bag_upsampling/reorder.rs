//! Writing messages in log-time order although the engine hands out synthetic sweeps a little late: messages
//! wait in a heap until nothing earlier can come any more (the caller's watermark), then go out in (log time,
//! arrival) order, so ties keep the input's order.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// A message waiting to be written.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Pending {
    pub log_time_ns: u64,
    /// Arrival order, to keep ties stable.
    pub sequence: u64,
    pub topic: String,
    pub data: Vec<u8>,
}

/// The reorder buffer.
#[derive(Debug, Default)]
pub struct ReorderBuffer {
    heap: BinaryHeap<Reverse<Pending>>,
    next_sequence: u64,
}

impl ReorderBuffer {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn len(&self) -> usize {
        self.heap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    pub fn push(&mut self, topic: &str, log_time_ns: u64, data: Vec<u8>) {
        let sequence = self.next_sequence;
        self.next_sequence += 1;
        self.heap.push(Reverse(Pending { log_time_ns, sequence, topic: topic.to_string(), data }));
    }

    /// Takes the messages with a log time at or before `watermark_ns`, earliest first.
    pub fn pop_until(&mut self, watermark_ns: u64) -> Vec<Pending> {
        let mut out = Vec::new();
        while self.heap.peek().is_some_and(|m| m.0.log_time_ns <= watermark_ns) {
            out.push(self.heap.pop().expect("peeked").0);
        }
        out
    }

    /// Takes every message, earliest first.
    pub fn drain(&mut self) -> Vec<Pending> {
        self.pop_until(u64::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn releases_in_time_order_up_to_the_watermark_with_stable_ties() {
        let mut buffer = ReorderBuffer::new();
        buffer.push("/a", 30, vec![1]);
        buffer.push("/b", 10, vec![2]);
        buffer.push("/c", 30, vec![3]);
        buffer.push("/d", 20, vec![4]);
        let first: Vec<String> = buffer.pop_until(20).into_iter().map(|m| m.topic).collect();
        assert_eq!(first, ["/b", "/d"]);
        let rest: Vec<String> = buffer.drain().into_iter().map(|m| m.topic).collect();
        assert_eq!(rest, ["/a", "/c"]);
        assert!(buffer.is_empty());
    }
}
