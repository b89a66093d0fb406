//! The uniform grid's counting sort on the device: cell keys (hashed), counts by integer atomics, an
//! exclusive prefix sum by reduce-then-scan (per-block sums, one workgroup scanning the block sums, then
//! each block scanning itself with its offset: three dispatches, no decoupled look-back, so no assumption
//! of forward progress between workgroups), the scatter, and each bucket put in particle index order so
//! that every neighbour sum has the same order on every run: by rank counting for buckets of at most
//! [`SMALL_BUCKET`] keys, by a workgroup's bitonic sort for larger ones (grid.wgsl `cell_rank`,
//! `bucket_sort`).
//!
//! [`prefix_sum`] and [`counting_sort`] run the same pipelines on given data, for the tests.

use crate::gpu::{groups, Gpu, Params};
use crate::GpuError;

/// Elements per prefix-sum block (grid.wgsl `BLOCK`).
pub const SCAN_BLOCK: u32 = 1024;

/// Buckets of at most this many keys are ordered by rank counting (grid.wgsl `SMALL_BUCKET`), larger ones
/// by `bucket_sort`.
pub const SMALL_BUCKET: u32 = 64;

/// Workgroups of `bucket_sort` (grid.wgsl `LARGE_GROUPS`).
const LARGE_GROUPS: u32 = 64;

pub(crate) const GRID_WGSL: &str = include_str!("shaders/grid.wgsl");

/// The grid pipelines.
pub(crate) struct GridPipelines {
    pub bounds: wgpu::ComputePipeline,
    pub grid_setup: wgpu::ComputePipeline,
    pub hash: wgpu::ComputePipeline,
    pub count_keys: wgpu::ComputePipeline,
    pub scan_reduce: wgpu::ComputePipeline,
    pub scan_blocks: wgpu::ComputePipeline,
    pub scan_down: wgpu::ComputePipeline,
    pub scatter: wgpu::ComputePipeline,
    pub cell_rank: wgpu::ComputePipeline,
    pub bucket_sort: wgpu::ComputePipeline,
    pub gather: wgpu::ComputePipeline,
}

impl GridPipelines {
    pub fn new(gpu: &Gpu) -> Self {
        let mut p = gpu
            .pipelines("grid", GRID_WGSL, &["bounds", "grid_setup", "hash", "count_keys", "scan_reduce", "scan_blocks", "scan_down", "scatter", "cell_rank", "bucket_sort", "gather"])
            .into_iter();
        let mut next = || p.next().unwrap();
        GridPipelines {
            bounds: next(),
            grid_setup: next(),
            hash: next(),
            count_keys: next(),
            scan_reduce: next(),
            scan_blocks: next(),
            scan_down: next(),
            scatter: next(),
            cell_rank: next(),
            bucket_sort: next(),
            gather: next(),
        }
    }
}

/// Buffers of one counting sort of `n` keys into `buckets` buckets.
pub(crate) struct SortBuffers {
    pub keys: wgpu::Buffer,
    pub counts: wgpu::Buffer,
    pub cell_start: wgpu::Buffer,
    pub block_sums: wgpu::Buffer,
    pub cursor: wgpu::Buffer,
    /// The scatter's output: each bucket's indices in scheduling order.
    pub scattered: wgpu::Buffer,
    pub sorted_index: wgpu::Buffer,
    /// The buckets of more than [`SMALL_BUCKET`] keys: their count, then their ids.
    pub large: wgpu::Buffer,
}

impl SortBuffers {
    pub fn new(gpu: &Gpu, n: u32, buckets: u32) -> Self {
        let blocks = buckets.div_ceil(SCAN_BLOCK) as u64;
        SortBuffers {
            keys: gpu.storage_zeroed("keys", 4 * n as u64),
            counts: gpu.storage_zeroed("counts", 4 * buckets as u64),
            cell_start: gpu.storage_zeroed("cell_start", 4 * (buckets as u64 + 1)),
            block_sums: gpu.storage_zeroed("block_sums", 4 * blocks),
            cursor: gpu.storage_zeroed("cursor", 4 * buckets as u64),
            scattered: gpu.storage_zeroed("scattered", 4 * n as u64),
            sorted_index: gpu.storage_zeroed("sorted_index", 4 * n as u64),
            large: gpu.storage_zeroed("large", 4 * (1 + (n / (SMALL_BUCKET + 1)) as u64)),
        }
    }
}

/// Bind groups of the scan and the sort, after the key pass (which fills `keys` and `counts`).
pub(crate) struct SortBinds {
    pub scan_reduce: wgpu::BindGroup,
    pub scan_blocks: wgpu::BindGroup,
    pub scan_down: wgpu::BindGroup,
    pub scatter: wgpu::BindGroup,
    pub cell_rank: wgpu::BindGroup,
    pub bucket_sort: wgpu::BindGroup,
}

impl SortBinds {
    pub fn new(gpu: &Gpu, p: &GridPipelines, params: &wgpu::Buffer, b: &SortBuffers) -> Self {
        SortBinds {
            scan_reduce: gpu.bind(&p.scan_reduce, &[(0, params), (11, &b.counts), (5, &b.block_sums)]),
            scan_blocks: gpu.bind(&p.scan_blocks, &[(0, params), (5, &b.block_sums), (4, &b.cell_start)]),
            scan_down: gpu.bind(&p.scan_down, &[(0, params), (11, &b.counts), (5, &b.block_sums), (4, &b.cell_start)]),
            scatter: gpu.bind(&p.scatter, &[(0, params), (2, &b.keys), (4, &b.cell_start), (6, &b.cursor), (16, &b.scattered), (17, &b.large)]),
            cell_rank: gpu.bind(
                &p.cell_rank,
                &[(0, params), (2, &b.keys), (4, &b.cell_start), (16, &b.scattered), (7, &b.sorted_index), (17, &b.large)],
            ),
            bucket_sort: gpu.bind(&p.bucket_sort, &[(4, &b.cell_start), (16, &b.scattered), (7, &b.sorted_index), (17, &b.large)]),
        }
    }
}

/// Encode the exclusive prefix sum of `counts` into `cell_start` (with the total at the end), the
/// scatter and the in-bucket order (rank counting, then the large buckets' sort), for `n` keys and
/// `buckets` buckets (`counts` filled, `cursor` cleared by the caller's encoder).
pub(crate) fn encode_sort(pass: &mut wgpu::ComputePass, p: &GridPipelines, binds: &SortBinds, n: u32, buckets: u32, max_x: u32) {
    let blocks = buckets.div_ceil(SCAN_BLOCK).max(1);
    let (bx, by) = if blocks <= max_x { (blocks, 1) } else { (max_x, blocks.div_ceil(max_x)) };
    pass.set_pipeline(&p.scan_reduce);
    pass.set_bind_group(0, &binds.scan_reduce, &[]);
    pass.dispatch_workgroups(bx, by, 1);
    pass.set_pipeline(&p.scan_blocks);
    pass.set_bind_group(0, &binds.scan_blocks, &[]);
    pass.dispatch_workgroups(1, 1, 1);
    pass.set_pipeline(&p.scan_down);
    pass.set_bind_group(0, &binds.scan_down, &[]);
    pass.dispatch_workgroups(bx, by, 1);
    let (x, y) = groups(n, max_x);
    pass.set_pipeline(&p.scatter);
    pass.set_bind_group(0, &binds.scatter, &[]);
    pass.dispatch_workgroups(x, y, 1);
    pass.set_pipeline(&p.cell_rank);
    pass.set_bind_group(0, &binds.cell_rank, &[]);
    pass.dispatch_workgroups(x, y, 1);
    pass.set_pipeline(&p.bucket_sort);
    pass.set_bind_group(0, &binds.bucket_sort, &[]);
    pass.dispatch_workgroups(LARGE_GROUPS, 1, 1);
}

fn sort_params(n: u32, buckets: u32) -> Params {
    Params { n, table: buckets, scan_len: buckets, scan_blocks: buckets.div_ceil(SCAN_BLOCK).max(1), ..Default::default() }
}

/// Exclusive prefix sum of `values` on the device: `values.len() + 1` entries, the last the total.
pub fn prefix_sum(gpu: &Gpu, values: &[u32]) -> Result<Vec<u32>, GpuError> {
    let m = values.len() as u32;
    let p = GridPipelines::new(gpu);
    let params = gpu.uniform("params", &sort_params(0, m));
    let b = SortBuffers::new(gpu, 0, m);
    gpu.queue.write_buffer(&b.counts, 0, bytemuck::cast_slice(values));
    let binds = SortBinds::new(gpu, &p, &params, &b);
    let max_x = gpu.limits.max_compute_workgroups_per_dimension;
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        let blocks = m.div_ceil(SCAN_BLOCK).max(1);
        pass.set_pipeline(&p.scan_reduce);
        pass.set_bind_group(0, &binds.scan_reduce, &[]);
        pass.dispatch_workgroups(blocks.min(max_x), blocks.div_ceil(max_x), 1);
        pass.set_pipeline(&p.scan_blocks);
        pass.set_bind_group(0, &binds.scan_blocks, &[]);
        pass.dispatch_workgroups(1, 1, 1);
        pass.set_pipeline(&p.scan_down);
        pass.set_bind_group(0, &binds.scan_down, &[]);
        pass.dispatch_workgroups(blocks.min(max_x), blocks.div_ceil(max_x), 1);
    }
    gpu.queue.submit([enc.finish()]);
    let mut out = vec![0u32; values.len() + 1];
    gpu.read_buffer(&b.cell_start, &mut out)?;
    Ok(out)
}

/// Counting sort of `keys` (each < `buckets`) on the device: (bucket starts, `buckets + 1` entries; the
/// indices 0..keys.len() in bucket order, by index inside a bucket).
pub fn counting_sort(gpu: &Gpu, keys: &[u32], buckets: u32) -> Result<(Vec<u32>, Vec<u32>), GpuError> {
    assert!(keys.iter().all(|&k| k < buckets), "keys must be below the bucket count");
    let n = keys.len() as u32;
    let p = GridPipelines::new(gpu);
    let params = gpu.uniform("params", &sort_params(n, buckets));
    let b = SortBuffers::new(gpu, n, buckets);
    gpu.queue.write_buffer(&b.keys, 0, bytemuck::cast_slice(keys));
    let binds = SortBinds::new(gpu, &p, &params, &b);
    let count = gpu.bind(&p.count_keys, &[(0, &params), (2, &b.keys), (3, &b.counts)]);
    let max_x = gpu.limits.max_compute_workgroups_per_dimension;
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        let (x, y) = groups(n, max_x);
        pass.set_pipeline(&p.count_keys);
        pass.set_bind_group(0, &count, &[]);
        pass.dispatch_workgroups(x, y, 1);
        encode_sort(&mut pass, &p, &binds, n, buckets, max_x);
    }
    gpu.queue.submit([enc.finish()]);
    let mut starts = vec![0u32; buckets as usize + 1];
    gpu.read_buffer(&b.cell_start, &mut starts)?;
    let mut order = vec![0u32; keys.len()];
    gpu.read_buffer(&b.sorted_index, &mut order)?;
    Ok((starts, order))
}
