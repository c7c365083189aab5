//! Grouping items by a small integer key in one pass (a counting sort), for the hash grids and columns that bin
//! a sweep's points.

/// Items grouped by their bucket (`bucket_of[i] < buckets`), keeping their order within a bucket: bucket `b`'s
/// items are `order[start[b]..start[b + 1]]`.
pub fn counting_sort(bucket_of: &[u32], buckets: usize) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; buckets + 1];
    for &b in bucket_of {
        start[b as usize + 1] += 1;
    }
    for b in 0..buckets {
        start[b + 1] += start[b];
    }
    let mut next = start.clone();
    let mut order = vec![0u32; bucket_of.len()];
    for (i, &b) in bucket_of.iter().enumerate() {
        order[next[b as usize] as usize] = i as u32;
        next[b as usize] += 1;
    }
    (start, order)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_are_grouped_by_bucket_in_their_order() {
        let (start, order) = counting_sort(&[2, 0, 2, 1, 0], 4);
        assert_eq!(start, vec![0, 2, 3, 5, 5]);
        assert_eq!(order, vec![1, 4, 3, 0, 2]);
        assert_eq!(counting_sort(&[], 2), (vec![0, 0, 0], vec![]));
    }
}
