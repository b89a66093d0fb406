// Shared by the neighbour passes (needs `cell_start` and `hdr` bound by the including module).

// The runs of sorted particles to visit around a particle: on the dense grid the 9 rows of three cells
// (each one run), on the hashed grid the distinct buckets of the 27 cells (several cells may share one).
struct Runs {
    lo: array<u32, 27>,
    hi: array<u32, 27>,
    n: u32,
}

fn runs_around(x: vec3<f32>) -> Runs {
    var out: Runs;
    out.n = 0u;
    if hdr[HDR_DENSE] == 1u {
        let dims = vec3<u32>(hdr[HDR_DIMS], hdr[HDR_DIMS + 1u], hdr[HDR_DIMS + 2u]);
        let origin = bitcast<vec3<f32>>(vec3<u32>(hdr[HDR_ORIGIN], hdr[HDR_ORIGIN + 1u], hdr[HDR_ORIGIN + 2u]));
        let c = dense_cell(x, origin, dims);
        let top = vec3<i32>(dims) - vec3<i32>(1);
        let x0 = max(c.x - 1, 0);
        let x1 = min(c.x + 1, top.x);
        for (var z = max(c.z - 1, 0); z <= min(c.z + 1, top.z); z++) {
            for (var y = max(c.y - 1, 0); y <= min(c.y + 1, top.y); y++) {
                out.lo[out.n] = cell_start[dense_key(vec3<i32>(x0, y, z), dims)];
                out.hi[out.n] = cell_start[dense_key(vec3<i32>(x1, y, z), dims) + 1u];
                out.n += 1u;
            }
        }
        return out;
    }
    let c = cell_of(x);
    var seen: array<u32, 27>;
    var ns = 0u;
    for (var dz = -1; dz <= 1; dz++) {
        for (var dy = -1; dy <= 1; dy++) {
            for (var dx = -1; dx <= 1; dx++) {
                let b = bucket_of(c + vec3<i32>(dx, dy, dz));
                var dup = false;
                for (var k = 0u; k < ns; k++) {
                    if seen[k] == b {
                        dup = true;
                    }
                }
                if !dup {
                    seen[ns] = b;
                    ns += 1u;
                    out.lo[out.n] = cell_start[b];
                    out.hi[out.n] = cell_start[b + 1u];
                    out.n += 1u;
                }
            }
        }
    }
    return out;
}

