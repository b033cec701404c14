// Clustered forward's light assignment (runtime/src/renderer/clustered_forward.rs): one
// workgroup per screen tile. Its threads first cull the local lights of the tile's bin (binned
// on the CPU by conservative screen rectangles, light_grid::tile_bins) against the tile's side
// planes and the slices' depth range, and mark each light that passes in the bit mask of every
// group of SLICE_GROUP slices that its depth interval reaches (workgroup memory; a light
// touches a contiguous range of slices). Then one thread per depth slice walks its group's
// mask, tests those lights against its cluster's view-space box (point lights as spheres,
// spot lights as their cone clipped to the radius) and writes the cluster's list, in the
// frame's light order, two 16-bit indices per word, up to the budget. Lights past the budget
// are counted as overflow. The threads of a group walk the same mask: on lavapipe, whose SIMD
// lanes run both sides of every branch, only the loop's trip count saves work.
//
// Defines: the light kinds of the frame (SPOT_LIGHTS): without spot lights the cone test is
// left out.

#ifndef SPOT_LIGHTS
#define GRID_NO_SPOTS
#endif
#include "lighting.inc.wgsl"
#include "light_grid.inc.wgsl"

@group(2) @binding(2) var<storage, read> lights: array<Light>;
@group(2) @binding(3) var<storage, read_write> cluster_counts: array<u32>;
@group(2) @binding(4) var<storage, read_write> cluster_lights: array<u32>;
@group(2) @binding(5) var<storage, read_write> counters: GridCounters;
@group(2) @binding(6) var<storage, read> light_bounds: array<vec4<f32>>;
// tile_bins in light_grid.rs: per tile (row by row) the offsets of its entries, then the
// entries: the local lights whose screen rectangle holds the tile, in the frame's order.
@group(2) @binding(7) var<storage, read> bins: array<u32>;

// Threads per tile: at least the most slices (64).
const ASSIGN_THREADS: u32 = 64u;
// Slices per mask: the SIMD width lavapipe runs a workgroup's threads in (8 lanes of 32 bits
// on a 256-bit machine), so that the threads of one SIMD group share a mask.
const SLICE_GROUP: u32 = 8u;
const SLICE_GROUPS: u32 = 8u; // ASSIGN_THREADS / SLICE_GROUP

// Bit k of group g: entry k of the tile's bin passed the tile's planes and depth range, and
// its depth interval reaches a slice of group g.
var<workgroup> group_mask: array<array<atomic<u32>, GRID_MASK_WORDS>, SLICE_GROUPS>;
var<workgroup> tile_overflow: atomic<u32>;

@compute @workgroup_size(64, 1, 1)
fn cs_assign(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let budget = grid.params.y;
    let slices = grid.tiles.w;
    let groups = (slices + SLICE_GROUP - 1u) / SLICE_GROUP;
    let tiles = grid.tiles.y * grid.tiles.z;
    let tile = wid.y * grid.tiles.y + wid.x;
    let begin = tiles + 1u + bins[tile];
    let end = tiles + 1u + bins[tile + 1u];
    // The bin's entries the masks hold (at most GRID_MAX_LIGHTS; the rest are overflow).
    let binned = min(end - begin, GRID_MAX_LIGHTS);
    let words = (binned + 31u) / 32u;
    if (li == 0u) {
        atomicStore(&tile_overflow, (end - begin) - binned);
    }
    for (var g = 0u; g < groups; g = g + 1u) {
        for (var w = li; w < words; w = w + ASSIGN_THREADS) {
            atomicStore(&group_mask[g][w], 0u);
        }
    }
    workgroupBarrier();

    // 1. The tile's column: side planes, and the depth range of all its slices; then the
    //    light's slices, from its view distance ± radius (widened: the cluster test below is
    //    the exact one, this only has to be conservative).
    let p0 = vec2<f32>(wid.xy * grid.tiles.x);
    let p1 = min(p0 + f32(grid.tiles.x), grid.size.xy);
    let lines = tile_lines(p0, p1);
    let planes = tile_planes(lines);
    let z0 = slice_start(0u);
    let z1 = slice_start(slices);
    for (var k = li; k < binned; k = k + ASSIGN_THREADS) {
        let i = bins[begin + k];
        let lb = light_bounds[i];
        if (bounds_outside_tile(lb, planes, z0, z1)) {
            continue;
        }
        if (i >= GRID_MAX_LIGHTS) {
            atomicAdd(&tile_overflow, 1u);
            continue;
        }
        let r = lb.w * (1.0 + GRID_SLACK);
        let g0 = slice_of((-lb.z - r) * (1.0 - 1e-3)) / SLICE_GROUP;
        let g1 = slice_of((-lb.z + r) * (1.0 + 1e-3)) / SLICE_GROUP;
        for (var g = g0; g <= g1; g = g + 1u) {
            atomicOr(&group_mask[g][k / 32u], 1u << (k % 32u));
        }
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
        for (var w = 0u; w < words; w = w + 1u) {
            var bits = atomicLoad(&group_mask[slice / SLICE_GROUP][w]);
            while (bits != 0u) {
                let bit = firstTrailingBit(bits);
                bits = bits & (bits - 1u);
                let i = bins[begin + w * 32u + bit];
                let lb = light_bounds[i];
                if (!sphere_touches_aabb(lb.xyz, lb.w * (1.0 + GRID_SLACK), b)) {
                    continue;
                }
#ifndef GRID_NO_SPOTS
                if (lights[i].kind == LIGHT_SPOT && !light_touches_aabb(lights[i], b)) {
                    continue;
                }
#endif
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

// The light count after a depth pre-pass (cs_count, 8 × 8 threads per workgroup, each for
// 2 × 2 pixels 8 apart): the forward pass then counts nothing itself (its storage writes would
// turn the early depth test off), so this pass counts, for every pixel with an opaque surface,
// the lights its cluster lists (found from the depth buffer: the pixel's view distance) and
// the global ones, as the forward pass evaluates them there. Transparent fragments are not
// counted. The threads' sums are added up in workgroup memory (no per-pixel atomics: slow on
// lavapipe).
@group(2) @binding(8) var scene_depth: texture_depth_2d;

var<workgroup> count_partial: array<vec2<u32>, 64>;

// (1, lights evaluated) for a pixel with an opaque surface, (0, 0) for one without.
fn count_pixel(px: vec2<u32>, size: vec2<u32>) -> vec2<u32> {
    if (px.x >= size.x || px.y >= size.y) {
        return vec2<u32>(0u);
    }
    let depth = textureLoad(scene_depth, vec2<i32>(px), 0);
    if (depth <= 0.0) {
        return vec2<u32>(0u);
    }
    let tile = px / max(grid.tiles.x, 1u);
    let tx = min(tile.x, grid.tiles.y - 1u);
    let ty = min(tile.y, grid.tiles.z - 1u);
    let z = view_distance(vec2<f32>(px) + 0.5, depth);
    let cluster = (slice_of(z) * grid.tiles.z + ty) * grid.tiles.y + tx;
    return vec2<u32>(1u, min(cluster_counts[cluster], grid.params.y) + grid.params.w);
}

@compute @workgroup_size(8, 8, 1)
fn cs_count(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let size = vec2<u32>(textureDimensions(scene_depth));
    let p = wid.xy * 16u + lid.xy;
    count_partial[li] = count_pixel(p, size) + count_pixel(p + vec2<u32>(8u, 0u), size)
        + count_pixel(p + vec2<u32>(0u, 8u), size) + count_pixel(p + vec2<u32>(8u, 8u), size);
    workgroupBarrier();
    if (li == 0u) {
        var sum = vec2<u32>(0u);
        for (var k = 0u; k < 64u; k = k + 1u) {
            sum = sum + count_partial[k];
        }
        atomicAdd(&counters.fragments, sum.x);
        atomicAdd(&counters.evaluations, sum.y);
    }
}
