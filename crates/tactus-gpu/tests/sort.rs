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

/// Every key in one bucket (up to 20,000: a collapse into one cell): the starts are right and the bucket
/// comes back in index order, the determinism of every neighbour sum. (The former one-thread insertion
/// sort failed this in about a quarter of the runs on lavapipe: llvmpipe's loop limiter, grid.wgsl.)
#[test]
fn counting_sort_with_every_key_in_one_bucket_in_index_order() {
    let Some(gpu) = gpu() else { return };
    for &(n, buckets, key) in &[(3000usize, 1024u32, 17u32), (2500, 1, 0), (1001, 5000, 4999), (20_000, 4096, 4095)] {
        let keys = vec![key; n];
        let (starts, order) = tactus_gpu::sort::counting_sort(&gpu, &keys, buckets).unwrap();
        assert_eq!((starts[key as usize], starts[key as usize + 1]), (0, n as u32));
        assert_eq!(starts[buckets as usize], n as u32);
        assert_eq!(order, (0..n as u32).collect::<Vec<_>>(), "{n} keys in bucket {key} of {buckets}");
    }
}

/// Buckets on both sides of the rank-counting bound (`SMALL_BUCKET` keys and one more), and more large
/// buckets than `bucket_sort` has workgroups, so that a workgroup sorts several: the same starts and
/// order as the CPU's, exactly.
#[test]
fn counting_sort_of_buckets_around_the_small_bound_and_many_large_ones() {
    let Some(gpu) = gpu() else { return };
    let small = tactus_gpu::sort::SMALL_BUCKET;
    let mut sizes = vec![small - 1, small, small + 1, small + 2, 3 * small, 1, 0];
    sizes.extend((0..150).map(|k| small + 1 + k % 40));
    let mut keys: Vec<u32> = sizes.iter().enumerate().flat_map(|(b, &s)| std::iter::repeat_n(b as u32, s as usize)).collect();
    // Shuffled, so that index order and bucket order differ.
    let mut rng = Rng(4242);
    for i in (1..keys.len()).rev() {
        keys.swap(i, rng.below(i as u32 + 1) as usize);
    }
    let buckets = sizes.len() as u32 + 3;
    let got = tactus_gpu::sort::counting_sort(&gpu, &keys, buckets).unwrap();
    let want = cpu_sort(&keys, buckets);
    assert_eq!(got.0, want.0, "starts");
    assert_eq!(got.1, want.1, "order");
}
