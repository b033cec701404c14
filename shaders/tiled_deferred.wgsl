// Tiled deferred shading's light pass (runtime/src/renderer/tiled_deferred.rs): one workgroup
// per 16 × 16 screen tile over deferred shading's G-buffer. The tile's depth range comes from
// the G-buffer depth, the local lights are culled against the tile's side planes and depth
// range into a bit mask in workgroup memory, and every pixel of the tile is shaded with the
// global list and the tile's lights (light_terms of lighting.inc.wgsl) in the same dispatch,
// writing the HDR target.
//
// Defines: NORMAL_*; the light kinds.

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

// The pixel's lit colour: e + c_amb·m_d (from the G-buffer pass) + m_d·D + m_s·S over the
// global list and the tile's lights.
fn shade_pixel(px: vec2<u32>, depth: f32, light_count: u32, global_count: u32) -> vec3<f32> {
    let coord = vec2<i32>(px);
    var c = textureLoad(gbuffer_emissive, coord, 0).rgb;
    if (depth <= 0.0) {
        return c;
    }
    let p = reconstruct_position(vec2<f32>(px) + 0.5, depth, deferred.gbuffer_size);
    let v = safe_normalize(-p, vec3<f32>(0.0, 0.0, 1.0));
    let nrm = load_normal(coord);
    let spec = textureLoad(gbuffer_specular, coord, 0);
    let m_d = textureLoad(gbuffer_albedo, coord, 0).rgb;
    var sum = LightSum(vec3<f32>(0.0), vec3<f32>(0.0));
    for (var g = 0u; g < global_count; g = g + 1u) {
        add_terms(&sum, light_terms(lights[global_lights[g]], p, nrm, v, spec.w));
    }
    let n = tile_listed;
    let cached = min(n, TILE_CACHED);
    for (var j = 0u; j < cached; j = j + 1u) {
        add_terms(&sum, light_terms(tile_lights[j], p, nrm, v, spec.w));
    }
    for (var j = cached; j < n; j = j + 1u) {
        add_terms(&sum, light_terms(lights[tile_list[j]], p, nrm, v, spec.w));
    }
    return c + m_d * sum.diffuse + spec.rgb * sum.specular;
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

// Shades and writes a pixel (nothing outside the target); the heat map shows `heat` lights.
fn store_pixel(px: vec2<u32>, depth: f32, size: vec2<u32>, light_count: u32, global_count: u32, heat: u32) {
    if (px.x >= size.x || px.y >= size.y) {
        return;
    }
    var c = shade_pixel(px, depth, light_count, global_count);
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
        for (var i = li; i < light_count; i = i + TILE_THREADS) {
            let lb = light_bounds[i];
            if (lb.w <= 0.0 || bounds_outside_tile(lb, planes, z_near - slack, z_far + slack)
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
        var listed = 0u;
        for (var w = 0u; w < words; w = w + 1u) {
            var bits = atomicLoad(&tile_mask[w]);
            while (bits != 0u && listed < TILE_LIST) {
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

    // 4. Shade the thread's pixels.
    let heat = select(listed, 0xffffffffu, overflow > 0u);
    store_pixel(px0, d0, size, light_count, global_count, heat);
    store_pixel(px1, d1, size, light_count, global_count, heat);
    store_pixel(px2, d2, size, light_count, global_count, heat);
    store_pixel(px3, d3, size, light_count, global_count, heat);
}
