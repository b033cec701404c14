// Clustered forward's light assignment (runtime/src/renderer/clustered_forward.rs): one
// workgroup per screen tile. Its threads first cull the frame's local lights against the
// tile's side planes and the slices' depth range into a bit mask in workgroup memory; then one
// thread per depth slice tests the tile's lights against its cluster's view-space box (point
// lights as spheres, spot lights as their cone clipped to the radius) and writes the
// cluster's list, in the frame's light order, two 16-bit indices per word, up to the budget.
// Lights past the budget are counted as overflow.

#include "lighting.inc.wgsl"
#include "light_grid.inc.wgsl"

@group(2) @binding(2) var<storage, read> lights: array<Light>;
@group(2) @binding(3) var<storage, read_write> cluster_counts: array<u32>;
@group(2) @binding(4) var<storage, read_write> cluster_lights: array<u32>;
@group(2) @binding(5) var<storage, read_write> counters: GridCounters;
@group(2) @binding(6) var<storage, read> light_bounds: array<vec4<f32>>;

// Threads per tile: at least the most slices (64).
const ASSIGN_THREADS: u32 = 64u;

var<workgroup> tile_mask: array<atomic<u32>, GRID_MASK_WORDS>;
var<workgroup> tile_overflow: atomic<u32>;

@compute @workgroup_size(64, 1, 1)
fn cs_assign(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let light_count = grid.params.x;
    let budget = grid.params.y;
    if (li == 0u) {
        atomicStore(&tile_overflow, 0u);
    }
    for (var w = li; w < GRID_MASK_WORDS; w = w + ASSIGN_THREADS) {
        atomicStore(&tile_mask[w], 0u);
    }
    workgroupBarrier();

    // 1. The tile's column: side planes, and the depth range of all its slices.
    let p0 = vec2<f32>(wid.xy * grid.tiles.x);
    let p1 = min(p0 + f32(grid.tiles.x), grid.size.xy);
    let lines = tile_lines(p0, p1);
    let planes = tile_planes(lines);
    let z0 = slice_start(0u);
    let z1 = slice_start(grid.tiles.w);
    for (var i = li; i < light_count; i = i + ASSIGN_THREADS) {
        let lb = light_bounds[i];
        if (lb.w <= 0.0 || bounds_outside_tile(lb, planes, z0, z1)) {
            continue;
        }
        if (i >= GRID_MAX_LIGHTS) {
            atomicAdd(&tile_overflow, 1u);
            continue;
        }
        atomicOr(&tile_mask[i / 32u], 1u << (i % 32u));
    }
    workgroupBarrier();

    // 2. One thread per slice: its cluster's list.
    let slice = li;
    if (slice < grid.tiles.w) {
        let b = tile_aabb(lines, slice_start(slice), slice_start(slice + 1u));
        let cluster = (slice * grid.tiles.z + wid.y) * grid.tiles.y + wid.x;
        let base = cluster * (budget / 2u);
        var n = 0u;
        var word = 0u;
        let words = min((light_count + 31u) / 32u, GRID_MASK_WORDS);
        for (var w = 0u; w < words; w = w + 1u) {
            var bits = atomicLoad(&tile_mask[w]);
            while (bits != 0u) {
                let bit = firstTrailingBit(bits);
                bits = bits & (bits - 1u);
                let i = w * 32u + bit;
                let lb = light_bounds[i];
                if (!sphere_touches_aabb(lb.xyz, lb.w * (1.0 + GRID_SLACK), b)
                    || (lights[i].kind == LIGHT_SPOT && !light_touches_aabb(lights[i], b))) {
                    continue;
                }
                if (n < budget) {
                    if ((n & 1u) == 0u) {
                        word = i;
                    } else {
                        cluster_lights[base + n / 2u] = word | (i << 16u);
                    }
                }
                n = n + 1u;
            }
        }
        let kept = min(n, budget);
        if ((kept & 1u) == 1u) {
            cluster_lights[base + kept / 2u] = word;
        }
        cluster_counts[cluster] = n;
        atomicAdd(&counters.assigned, kept);
        atomicMax(&counters.max_assigned, n);
        atomicAdd(&counters.overflow, n - kept);
        if (n > 0u) {
            atomicAdd(&counters.occupied, 1u);
        }
    }
    if (li == 0u) {
        atomicAdd(&counters.overflow, atomicLoad(&tile_overflow));
    }
}
