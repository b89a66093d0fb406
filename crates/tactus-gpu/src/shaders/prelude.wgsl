// Shared by every pass: the step's constants, the kernels of kernel.rs (same operations), index helpers.

struct Params {
    n: u32,
    table: u32,
    scan_len: u32,
    scan_blocks: u32,
    h: f32,
    inv_h: f32,
    sigma: f32,
    lap: f32,
    h2: f32,
    w0: f32,
    inv_d0: f32,
    stiffness: f32,
    dt: f32,
    half_dt: f32,
    max_speed2: f32,
    rest_volume: f32,
    inv_cell: f32,
    chunks: u32,
    allow_dense: u32,
    // dt δ ℓ c of the density diffusion for this submission (0: forces only, d is not advanced).
    diffusion_scale: f32,
    origin: vec4<f32>,
    domain_min: vec4<f32>,
    domain_max: vec4<f32>,
    gravity: vec4<f32>,
    // Friction: (κ / dt, 1 when some solid body has friction, 0, 0).
    friction: vec4<f32>,
}

@group(0) @binding(0) var<uniform> P: Params;

const FLUID: u32 = 0u;
const DEFORMABLE: u32 = 1u;
const RIGID: u32 = 2u;
const STATIC: u32 = 3u;
const NO_GROUP: u32 = 0xffffffffu;
const WG: u32 = 256u;

// A pair is used unless both particles are in one pair group (Model::pair_group), as the CPU's lists.
fn paired(gi: u32, gj: u32) -> bool {
    return gi == NO_GROUP || gi != gj;
}

// A particle's (group, body, state | static force flag << 8, index) says fluid.
fn is_fluid(g: vec4<u32>) -> bool {
    return (g.z & 0xffu) == FLUID;
}

// Hamilton product a ⊗ b of (x, y, z, w) quaternions, in glam's order of operations (Quat * Quat).
fn quat_mul(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(
        a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
        a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
        a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
        a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
    );
}

// Global index of a 1-D range dispatched as a 2-D grid of workgroups (x up to the per-dimension limit).
fn flat(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.y * (nwg.x * WG) + gid.x;
}

// W(r): σ (2a³ − 8b³), a = (1 − q)₊, b = (½ − q)₊ (kernel.rs `w`).
fn kernel_w(r: f32) -> f32 {
    let q = r * P.inv_h;
    let a = max(1.0 - q, 0.0);
    let b = max(0.5 - q, 0.0);
    return P.sigma * (2.0 * a * a * a - 8.0 * b * b * b);
}

// dW/dr / r (kernel.rs `grad_scale4`): ∇W(d) = d · grad_scale(|d|).
fn grad_scale(r: f32) -> f32 {
    let q = r * P.inv_h;
    let a = max(1.0 - q, 0.0);
    let b = max(0.5 - q, 0.0);
    return (24.0 * b * b - 6.0 * a * a) * (P.sigma * P.inv_h) / max(r, 1e-12);
}

// ∇²W of the viscosity kernel (eq. 3).
fn laplacian(r: f32) -> f32 {
    return max(P.h - r, 0.0) * P.lap;
}

fn not_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) == 0x7f800000u;
}

fn vec_not_finite(v: vec3<f32>) -> bool {
    return not_finite(v.x) || not_finite(v.y) || not_finite(v.z);
}

// Sortable bits of a float (monotonic for finite values), for min/max by integer atomics.
fn sortable(x: f32) -> u32 {
    let b = bitcast<u32>(x);
    return select(b ^ 0x80000000u, ~b, (b & 0x80000000u) != 0u);
}

fn unsortable(k: u32) -> f32 {
    return bitcast<f32>(select(~k, k ^ 0x80000000u, (k & 0x80000000u) != 0u));
}

// The grid header (16 words, written by grid.wgsl `grid_setup` each step): words 0-5 the bounds as
// sortable bits (lower bound inverted), 8-10 the dense grid's origin, 11-13 its cells per axis, 14 whether
// the dense grid is used (1) or the hashed one (0).
const HDR_ORIGIN: u32 = 8u;
const HDR_DIMS: u32 = 11u;
const HDR_DENSE: u32 = 14u;

// Uniform grid of cells of size 1/inv_cell (h and a margin of 1e-4 h, so that round-off never puts a
// pair closer than h two cells apart) from the domain's lower corner, hashed into `P.table` buckets (a power
// of two). Distinct cells may share a bucket: traversals visit each distinct bucket of the 27 cells once
// and keep the candidates within h, so a collision costs candidates, never a wrong or double pair.
fn cell_of(x: vec3<f32>) -> vec3<i32> {
    return vec3<i32>(floor((x - P.origin.xyz) * P.inv_cell));
}

fn bucket_of(c: vec3<i32>) -> u32 {
    let u = bitcast<vec3<u32>>(c);
    return ((u.x * 73856093u) ^ (u.y * 19349663u) ^ (u.z * 83492791u)) & (P.table - 1u);
}

// The dense grid over the particles' bounds (see `grid_setup`): cells x-fastest, so that a row of three
// cells is one run of the sorted particles.
fn dense_cell(x: vec3<f32>, origin: vec3<f32>, dims: vec3<u32>) -> vec3<i32> {
    return clamp(vec3<i32>(floor((x - origin) * P.inv_cell)), vec3<i32>(0), vec3<i32>(dims) - vec3<i32>(1));
}

fn dense_key(c: vec3<i32>, dims: vec3<u32>) -> u32 {
    return u32(c.x) + dims.x * (u32(c.y) + dims.y * u32(c.z));
}

// A rigid body's pose and velocities as the host uploads them (friction.wgsl, integrate.wgsl).
struct RigidPose {
    centre: vec4<f32>,
    orientation: vec4<f32>,
    velocity: vec4<f32>,
    angular_velocity: vec4<f32>,
}

// v rotated by the unit quaternion q (x, y, z, w).
fn quat_rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let t = 2.0 * cross(q.xyz, v);
    return v + q.w * t + cross(q.xyz, t);
}
