//! The prefix sum and the counting sort on the device against CPU references, on random inputs:
//! sizes that are not multiples of the workgroup (256) or of the scan block (1024), empty buckets, and
//! every key in one bucket.

mod common;
use common::*;

fn cpu_exclusive_scan(v: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(v.len() + 1);
    let mut s = 0u32;
    for &x in v {
        out.push(s);
        s += x;
    }
    out.push(s);
    out
}

#[test]
fn prefix_sum_matches_the_cpu_on_random_inputs() {
    let Some(gpu) = gpu() else { return };
    let mut rng = Rng(12345);
    for &m in &[1usize, 255, 256, 257, 1000, 1023, 1024, 1025, 4097, 70_001, 300_000] {
        let v: Vec<u32> = (0..m).map(|_| if rng.next() < 0.3 { 0 } else { rng.below(40) }).collect();
        let got = tactus_gpu::sort::prefix_sum(&gpu, &v).unwrap();
        assert_eq!(got, cpu_exclusive_scan(&v), "length {m}");
    }
}

/// CPU reference of the counting sort: bucket starts and indices by (bucket, index).
fn cpu_sort(keys: &[u32], buckets: u32) -> (Vec<u32>, Vec<u32>) {
    let mut counts = vec![0u32; buckets as usize];
    for &k in keys {
        counts[k as usize] += 1;
    }
    let mut order: Vec<u32> = (0..keys.len() as u32).collect();
    order.sort_by_key(|&i| (keys[i as usize], i));
    (cpu_exclusive_scan(&counts), order)
}

#[test]
fn counting_sort_matches_the_cpu_on_random_keys() {
    let Some(gpu) = gpu() else { return };
    let mut rng = Rng(777);
    // (particles, buckets): more buckets than keys (many empty), fewer, sizes off the workgroup.
    for &(n, buckets) in &[(1usize, 1u32), (300, 1024), (1000, 37), (5003, 4096), (20_000, 2049), (777, 100_000)] {
        let keys: Vec<u32> = (0..n).map(|_| rng.below(buckets)).collect();
        let got = tactus_gpu::sort::counting_sort(&gpu, &keys, buckets).unwrap();
        let want = cpu_sort(&keys, buckets);
        assert_eq!(got.0, want.0, "starts, {n} keys in {buckets} buckets");
        assert_eq!(got.1, want.1, "order, {n} keys in {buckets} buckets");
        let empty = want.0.windows(2).filter(|w| w[0] == w[1]).count();
        if n < buckets as usize {
            assert!(empty > 0);
        }
    }
}

/// Every key in one bucket: the starts are right and the order holds every key once. `in_index_order`
/// also asks for the in-bucket sort by index (the determinism step, made for cells of tens of particles).
fn every_key_in_one_bucket(in_index_order: bool) {
    let Some(gpu) = gpu() else { return };
    for &(n, buckets, key) in &[(3000usize, 1024u32, 17u32), (2500, 1, 0), (1001, 5000, 4999)] {
        let keys = vec![key; n];
        let (starts, order) = tactus_gpu::sort::counting_sort(&gpu, &keys, buckets).unwrap();
        assert_eq!((starts[key as usize], starts[key as usize + 1]), (0, n as u32));
        assert_eq!(starts[buckets as usize], n as u32);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..n as u32).collect::<Vec<_>>(), "every key once, {n} keys in bucket {key} of {buckets}");
        if in_index_order {
            assert_eq!(order, (0..n as u32).collect::<Vec<_>>(), "{n} keys in bucket {key} of {buckets}");
        }
    }
}

#[test]
fn counting_sort_with_every_key_in_one_bucket() {
    every_key_in_one_bucket(false);
}

/// A known bug (issue 14): with a thousand or more keys in one bucket, the in-bucket sort by index (one
/// invocation's insertion sort, O(n²) there) comes back only partly sorted in about a quarter of the runs
/// on lavapipe, also with the sort in a submission of its own; random keys (cells of tens) always come
/// back in index order. Run it with `--ignored` when working on the sort.
#[test]
#[ignore = "known bug: the in-bucket sort of a bucket of 1000+ keys is sometimes incomplete on lavapipe (issue 14)"]
fn counting_sort_with_every_key_in_one_bucket_in_index_order() {
    every_key_in_one_bucket(true);
}
