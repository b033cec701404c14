// Tiled deferred shading's light pass (runtime/src/renderer/tiled_deferred.rs): one workgroup
// per 16 × 16 screen tile over deferred shading's G-buffer. The tile's depth range comes from
// the G-buffer depth, the local lights of the tile's bin (binned on the CPU by conservative
// screen rectangles) are culled against the tile's side planes and depth range into a bit mask
// in workgroup memory, and every pixel of the tile is shaded with the global list and the
// tile's lights (light_terms of lighting.inc.wgsl) in the same dispatch, writing the HDR
// target.
//
// Defines: NORMAL_*; the light kinds of the frame (tiled_deferred::light_kinds): lavapipe runs
// every case of a switch and both sides of a branch, so kinds the frame lacks are left out.

#ifndef SPOT_LIGHTS
#define GRID_NO_SPOTS
#endif
#include "lighting.inc.wgsl"
#include "gbuffer.inc.wgsl"
#include "light_grid.inc.wgsl"

@group(2) @binding(2) var gbuffer_depth: texture_depth_2d;
#ifdef NORMAL_OCT16
@group(2) @binding(3) var gbuffer_normal: texture_2d<u32>;
#else
@group(2) @binding(3) var gbuffer_normal: texture_2d<f32>;
#endif
@group(2) @binding(4) var gbuffer_albedo: texture_2d<f32>;
@group(2) @binding(5) var gbuffer_specular: texture_2d<f32>;
@group(2) @binding(6) var gbuffer_emissive: texture_2d<f32>;
@group(2) @binding(7) var<storage, read> lights: array<Light>;
@group(2) @binding(8) var<storage, read> global_lights: array<u32>;
@group(2) @binding(9) var<storage, read_write> counters: GridCounters;
@group(2) @binding(10) var hdr_out: texture_storage_2d<rgba16float, write>;
@group(2) @binding(11) var<storage, read> light_bounds: array<vec4<f32>>;
// tile_bins in light_grid.rs: per tile (row by row) the offsets of its entries, then the
// entries: the local lights whose screen rectangle holds the tile, in the frame's order.
@group(2) @binding(12) var<storage, read> bins: array<u32>;

const TILE: u32 = 16u;
// 8 × 8 threads per tile, each for 2 × 2 pixels 8 apart: lavapipe runs 64-thread workgroups
// several times faster per thread than 256-thread ones.
const TILE_THREADS: u32 = 64u;

fn load_normal(c: vec2<i32>) -> vec3<f32> {
#ifdef NORMAL_OCT16
    return unpack_oct16(textureLoad(gbuffer_normal, c, 0).x);
#endif
#ifdef NORMAL_RGBA8
    return safe_normalize(textureLoad(gbuffer_normal, c, 0).xyz * 2.0 - 1.0, vec3<f32>(0.0, 0.0, 1.0));
#endif
#ifdef NORMAL_RGBA16F
    return safe_normalize(textureLoad(gbuffer_normal, c, 0).xyz, vec3<f32>(0.0, 0.0, 1.0));
#endif
}

var<workgroup> tile_depth_min: atomic<u32>;
var<workgroup> tile_depth_max: atomic<u32>;
var<workgroup> tile_pixels: atomic<u32>;
var<workgroup> tile_count: atomic<u32>;
var<workgroup> tile_overflow: atomic<u32>;
var<workgroup> tile_mask: array<atomic<u32>, GRID_MASK_WORDS>;
// The tile's lights in the frame's order: indices, and the first TILE_CACHED lights
// themselves (read from workgroup memory while shading).
const TILE_LIST: u32 = 1024u;
const TILE_CACHED: u32 = 96u;
var<workgroup> tile_list: array<u32, TILE_LIST>;
var<workgroup> tile_lights: array<Light, TILE_CACHED>;
var<workgroup> tile_listed: u32;

fn add_terms(sum: ptr<function, LightSum>, t: LightSum) {
    (*sum).diffuse = (*sum).diffuse + t.diffuse;
    (*sum).specular = (*sum).specular + t.specular;
}

// The pixel of thread `local` (8 × 8) for its k-th pixel (0..4) in tile `tile`.
fn tile_pixel(tile: vec2<u32>, local: vec2<u32>, k: u32) -> vec2<u32> {
    return tile * TILE + local + vec2<u32>(k & 1u, k >> 1u) * 8u;
}

// A pixel's surface, read from the G-buffer once (`live` false for a pixel without a surface
// or outside the target): eye-relative position, unit normal, unit view vector, exponent.
struct Surface {
    p: vec3<f32>,
    n: vec3<f32>,
    v: vec3<f32>,
    s: f32,
    live: bool,
    m_s: vec3<f32>,
}

fn load_surface(px: vec2<u32>, depth: f32, size: vec2<u32>) -> Surface {
    if (depth <= 0.0 || px.x >= size.x || px.y >= size.y) {
        return Surface(vec3<f32>(0.0), vec3<f32>(0.0, 0.0, 1.0), vec3<f32>(0.0, 0.0, 1.0), 0.0, false, vec3<f32>(0.0));
    }
    let coord = vec2<i32>(px);
    let p = reconstruct_position(vec2<f32>(px) + 0.5, depth, deferred.gbuffer_size);
    let v = safe_normalize(-p, vec3<f32>(0.0, 0.0, 1.0));
    let spec = textureLoad(gbuffer_specular, coord, 0);
    return Surface(p, load_normal(coord), v, spec.w, true, spec.rgb);
}

// Beyond its radius a local light's window is exactly 0 (docs/SHADING.md), so its terms are
// zeros: a pixel farther than this factor of r² from the light skips it, which changes no bit
// of the sum (the factor covers the rounding of the squared distance).
const REACH2: f32 = 1.002;

// Adds a local light's terms to a pixel's sum when the pixel is within the light's radius.
fn add_local(sum: ptr<function, LightSum>, l: Light, s: Surface) {
    let to_light = l.position - s.p;
    if (s.live && dot(to_light, to_light) <= l.radius * l.radius * REACH2) {
        add_terms(sum, light_terms(l, s.p, s.n, s.v, s.s));
    }
}

// Adds a global light's terms to a pixel's sum (every pixel with a surface).
fn add_global(sum: ptr<function, LightSum>, l: Light, s: Surface) {
    if (s.live) {
        add_terms(sum, light_terms(l, s.p, s.n, s.v, s.s));
    }
}

fn no_light() -> LightSum {
    return LightSum(vec3<f32>(0.0), vec3<f32>(0.0));
}

// The depth at a pixel (0 outside the target).
fn load_depth(px: vec2<u32>, size: vec2<u32>) -> f32 {
    if (px.x >= size.x || px.y >= size.y) {
        return 0.0;
    }
    return textureLoad(gbuffer_depth, vec2<i32>(px), 0);
}

// The bits of a surface's depth, or `none` where there is no surface.
fn depth_bits(d: f32, none: u32) -> u32 {
    return select(none, bitcast<u32>(d), d > 0.0);
}

// Writes a pixel's lit colour, e + c_amb·m_d (from the G-buffer pass) + m_d·D + m_s·S
// (nothing outside the target); the heat map shows `heat` lights instead.
fn store_pixel(px: vec2<u32>, sum: LightSum, s: Surface, size: vec2<u32>, heat: u32) {
    if (px.x >= size.x || px.y >= size.y) {
        return;
    }
    let coord = vec2<i32>(px);
    var c = textureLoad(gbuffer_emissive, coord, 0).rgb;
    if (s.live) {
        let m_d = textureLoad(gbuffer_albedo, coord, 0).rgb;
        c = c + m_d * sum.diffuse + s.m_s * sum.specular;
    }
    if (grid.params.z == DEBUG_LIGHT_HEATMAP) {
        c = heat_color(heat, HEATMAP_FULL, GRID_MAX_LIGHTS);
    }
    textureStore(hdr_out, vec2<i32>(px), vec4<f32>(c, 1.0));
}

@compute @workgroup_size(8, 8, 1)
fn cs_main(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let light_count = grid.params.x;
    let global_count = grid.params.w;
    if (li == 0u) {
        atomicStore(&tile_depth_min, 0xffffffffu);
        atomicStore(&tile_depth_max, 0u);
        atomicStore(&tile_pixels, 0u);
        atomicStore(&tile_count, 0u);
        atomicStore(&tile_overflow, 0u);
    }
    let words = min((light_count + 31u) / 32u, GRID_MASK_WORDS);
    for (var w = li; w < words; w = w + TILE_THREADS) {
        atomicStore(&tile_mask[w], 0u);
    }
    workgroupBarrier();

    // 1. The tile's depth range over the pixels that hold a surface (reversed Z: 0 = none;
    //    positive floats order as their bits).
    let size = vec2<u32>(textureDimensions(gbuffer_depth));
    // Four pixels per thread, unrolled (a dynamically indexed array is slow on lavapipe).
    let px0 = tile_pixel(wid.xy, lid.xy, 0u);
    let px1 = tile_pixel(wid.xy, lid.xy, 1u);
    let px2 = tile_pixel(wid.xy, lid.xy, 2u);
    let px3 = tile_pixel(wid.xy, lid.xy, 3u);
    let d0 = load_depth(px0, size);
    let d1 = load_depth(px1, size);
    let d2 = load_depth(px2, size);
    let d3 = load_depth(px3, size);
    let lo = min(min(depth_bits(d0, 0xffffffffu), depth_bits(d1, 0xffffffffu)),
                 min(depth_bits(d2, 0xffffffffu), depth_bits(d3, 0xffffffffu)));
    let hi = max(max(depth_bits(d0, 0u), depth_bits(d1, 0u)), max(depth_bits(d2, 0u), depth_bits(d3, 0u)));
    let count = u32(d0 > 0.0) + u32(d1 > 0.0) + u32(d2 > 0.0) + u32(d3 > 0.0);
    if (count > 0u) {
        atomicMin(&tile_depth_min, lo);
        atomicMax(&tile_depth_max, hi);
        atomicAdd(&tile_pixels, count);
    }
    workgroupBarrier();

    // 2. Cull the local lights against the tile's side planes and depth range.
    let pixels = atomicLoad(&tile_pixels);
    if (pixels > 0u) {
        let p0 = vec2<f32>(wid.xy * TILE);
        let p1 = min(p0 + f32(TILE), vec2<f32>(size));
        let centre = (p0 + p1) * 0.5;
        let z_near = view_distance(centre, bitcast<f32>(atomicLoad(&tile_depth_max)));
        let z_far = view_distance(centre, bitcast<f32>(atomicLoad(&tile_depth_min)));
        let slack = (abs(z_near) + abs(z_far)) * 1e-5;
        let lines = tile_lines(p0, p1);
        let box = tile_aabb(lines, z_near - slack, z_far + slack);
        let planes = tile_planes(lines);
        // The lights binned to the tile on the CPU (coarse screen rectangles), each tested
        // against the tile's planes and depth range.
        let tiles = grid.tiles.y * grid.tiles.z;
        let tile = wid.y * grid.tiles.y + wid.x;
        let end = tiles + 1u + bins[tile + 1u];
        for (var e = tiles + 1u + bins[tile] + li; e < end; e = e + TILE_THREADS) {
            let i = bins[e];
            let lb = light_bounds[i];
            if (bounds_outside_tile(lb, planes, z_near - slack, z_far + slack)
                || !light_touches_aabb(lights[i], box)) {
                continue;
            }
            if (i >= GRID_MAX_LIGHTS) {
                atomicAdd(&tile_overflow, 1u);
                continue;
            }
            atomicOr(&tile_mask[i / 32u], 1u << (i % 32u));
            atomicAdd(&tile_count, 1u);
        }
    }
    workgroupBarrier();

    // 3. The tile's list, in the frame's order (one thread walks the mask), and its first
    //    lights copied to workgroup memory.
    if (li == 0u) {
        let budget = min(grid.params.y, TILE_LIST);
        var listed = 0u;
        // Only the words of the bin's lights (a bin is in the frame's order).
        let tiles = grid.tiles.y * grid.tiles.z;
        let tile = wid.y * grid.tiles.y + wid.x;
        let begin = tiles + 1u + bins[tile];
        let end = tiles + 1u + bins[tile + 1u];
        var w_end = 0u;
        var w = 0u;
        if (end > begin) {
            w = bins[begin] / 32u;
            w_end = min(bins[end - 1u] / 32u + 1u, words);
        }
        for (; w < w_end; w = w + 1u) {
            var bits = atomicLoad(&tile_mask[w]);
            while (bits != 0u && listed < budget) {
                let b = firstTrailingBit(bits);
                bits = bits & (bits - 1u);
                tile_list[listed] = w * 32u + b;
                listed = listed + 1u;
            }
        }
        tile_listed = listed;
    }
    workgroupBarrier();
    let listed = tile_listed;
    for (var j = li; j < min(listed, TILE_CACHED); j = j + TILE_THREADS) {
        tile_lights[j] = lights[tile_list[j]];
    }
    workgroupBarrier();

    let n = atomicLoad(&tile_count);
    let overflow = atomicLoad(&tile_overflow) + (n - listed);
    if (li == 0u) {
        atomicAdd(&counters.assigned, listed);
        atomicMax(&counters.max_assigned, n + atomicLoad(&tile_overflow));
        atomicAdd(&counters.overflow, overflow);
        if (n > 0u) {
            atomicAdd(&counters.occupied, 1u);
        }
        atomicAdd(&counters.evaluations, pixels * (listed + global_count));
        atomicAdd(&counters.fragments, pixels);
    }

    // 4. Shade the thread's four pixels, light by light: each light is read once for the four
    //    (global list first, then the tile's, in the frame's order).
    let s0 = load_surface(px0, d0, size);
    let s1 = load_surface(px1, d1, size);
    let s2 = load_surface(px2, d2, size);
    let s3 = load_surface(px3, d3, size);
    var sum0 = no_light();
    var sum1 = no_light();
    var sum2 = no_light();
    var sum3 = no_light();
    for (var g = 0u; g < global_count; g = g + 1u) {
        let l = lights[global_lights[g]];
        add_global(&sum0, l, s0);
        add_global(&sum1, l, s1);
        add_global(&sum2, l, s2);
        add_global(&sum3, l, s3);
    }
    let cached = min(listed, TILE_CACHED);
    for (var j = 0u; j < cached; j = j + 1u) {
        let l = tile_lights[j];
        add_local(&sum0, l, s0);
        add_local(&sum1, l, s1);
        add_local(&sum2, l, s2);
        add_local(&sum3, l, s3);
    }
    for (var j = cached; j < listed; j = j + 1u) {
        let l = lights[tile_list[j]];
        add_local(&sum0, l, s0);
        add_local(&sum1, l, s1);
        add_local(&sum2, l, s2);
        add_local(&sum3, l, s3);
    }
    let heat = select(listed, 0xffffffffu, overflow > 0u);
    store_pixel(px0, sum0, s0, size, heat);
    store_pixel(px1, sum1, s1, size, heat);
    store_pixel(px2, sum2, s2, size, heat);
    store_pixel(px3, sum3, s3, size, heat);
}
