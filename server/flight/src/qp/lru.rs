//! A few set-up structures kept for reuse, the least recently used one making room for a new one.
//!
//! Both QP backends analyse a problem's structure once (clarabel: a set-up solver per sparsity
//! and bound pattern; the fast kernel: a symbolic analysis per set of fixed inputs) and only
//! update values afterwards. The MPC alternates between a couple of structures, so each backend
//! keeps a handful; this is the one bookkeeping they share. Lookups scan in slot order and ties
//! in age go to the lowest slot, so which entry is reused is deterministic.

/// Entries with the solve (clock tick) at which each was last used.
#[derive(Debug, Clone)]
pub(crate) struct Lru<T> {
    entries: Vec<T>,
    last_used: Vec<u64>,
    capacity: usize,
    clock: u64,
}

impl<T> Lru<T> {
    /// An empty cache holding at most `capacity` entries (at least one).
    pub(crate) fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            entries: Vec::with_capacity(capacity),
            last_used: Vec::with_capacity(capacity),
            capacity,
            clock: 0,
        }
    }

    /// Starts a new use of the cache (one per solve) and returns the first entry `matches`
    /// accepts, marked as used by it.
    pub(crate) fn find(&mut self, matches: impl FnMut(&T) -> bool) -> Option<usize> {
        self.clock += 1;
        let found = self.entries.iter().position(matches)?;
        self.last_used[found] = self.clock;
        Some(found)
    }

    /// Stores `entry` as used now, in a free slot or over the least recently used entry when
    /// full; returns its slot.
    pub(crate) fn insert(&mut self, entry: T) -> usize {
        if self.entries.len() < self.capacity {
            self.entries.push(entry);
            self.last_used.push(self.clock);
            return self.entries.len() - 1;
        }
        let slot = self.oldest();
        self.entries[slot] = entry;
        self.last_used[slot] = self.clock;
        slot
    }

    /// The least recently used slot, marked as used now, for the caller to rebuild in place
    /// (no allocation); `None` when the cache is empty.
    pub(crate) fn reuse_oldest(&mut self) -> Option<usize> {
        if self.entries.is_empty() {
            return None;
        }
        let slot = self.oldest();
        self.last_used[slot] = self.clock;
        Some(slot)
    }

    /// The entry in `slot`, mutably.
    pub(crate) fn get_mut(&mut self, slot: usize) -> &mut T {
        &mut self.entries[slot]
    }

    fn oldest(&self) -> usize {
        // `min_by_key` keeps the first of equal keys: the lowest slot wins ties.
        (0..self.entries.len())
            .min_by_key(|&k| self.last_used[k])
            .unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::Lru;

    #[test]
    fn evicts_the_least_recently_used_entry() {
        let mut lru = Lru::new(2);
        assert_eq!(lru.find(|&v| v == 1), None);
        assert_eq!(lru.insert(1), 0);
        assert_eq!(lru.find(|&v| v == 2), None);
        assert_eq!(lru.insert(2), 1);
        // Using 1 again makes 2 the oldest.
        assert_eq!(lru.find(|&v| v == 1), Some(0));
        assert_eq!(lru.find(|&v| v == 3), None);
        assert_eq!(lru.insert(3), 1, "2 was used longest ago");
        assert_eq!((*lru.get_mut(0), *lru.get_mut(1)), (1, 3));
        assert_eq!(lru.find(|&v| v == 3), Some(1));
        assert_eq!(lru.find(|&v| v == 4), None);
        assert_eq!(lru.reuse_oldest(), Some(0));
        *lru.get_mut(0) = 4;
        assert_eq!(lru.find(|&v| v == 4), Some(0));
    }

    #[test]
    fn ties_and_edge_cases() {
        let mut empty: Lru<u8> = Lru::new(0);
        assert_eq!(empty.reuse_oldest(), None, "nothing to reuse");
        assert_eq!(empty.insert(7), 0, "capacity is at least one");
        assert_eq!(empty.insert(8), 0);
        assert_eq!(*empty.get_mut(0), 8);
        // Entries stored before any use all have age 0: the first slot is reused first, and a
        // lookup returns the first matching slot.
        let mut lru = Lru::new(3);
        for _ in 0..3 {
            lru.insert(0u8);
        }
        assert_eq!(lru.find(|&v| v == 0), Some(0));
        assert_eq!(lru.find(|&v| v == 9), None);
        assert_eq!(lru.reuse_oldest(), Some(1));
    }
}
