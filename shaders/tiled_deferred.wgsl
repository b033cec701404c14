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

const TILE: u32 = 16u;
const TILE_THREADS: u32 = 256u;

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

fn add_terms(sum: ptr<function, LightSum>, t: LightSum) {
    (*sum).diffuse = (*sum).diffuse + t.diffuse;
    (*sum).specular = (*sum).specular + t.specular;
}

@compute @workgroup_size(16, 16, 1)
fn cs_main(
    @builtin(global_invocation_id) gid: vec3<u32>,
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
    for (var w = li; w < GRID_MASK_WORDS; w = w + TILE_THREADS) {
        atomicStore(&tile_mask[w], 0u);
    }
    workgroupBarrier();

    // 1. The tile's depth range over the pixels that hold a surface (reversed Z: 0 = none;
    //    positive floats order as their bits).
    let size = vec2<u32>(textureDimensions(gbuffer_depth));
    let inside = gid.x < size.x && gid.y < size.y;
    let coord = vec2<i32>(gid.xy);
    var depth = 0.0;
    if (inside) {
        depth = textureLoad(gbuffer_depth, coord, 0);
    }
    if (depth > 0.0) {
        atomicMin(&tile_depth_min, bitcast<u32>(depth));
        atomicMax(&tile_depth_max, bitcast<u32>(depth));
        atomicAdd(&tile_pixels, 1u);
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
        let box = tile_aabb(p0, p1, z_near - slack, z_far + slack);
        let planes = tile_planes(p0, p1);
        for (var i = li; i < light_count; i = i + TILE_THREADS) {
            let l = lights[i];
            if (light_is_global(l) || light_outside_tile(l, planes) || !light_touches_aabb(l, box)) {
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

    let n = atomicLoad(&tile_count);
    let overflow = atomicLoad(&tile_overflow);
    if (li == 0u) {
        atomicAdd(&counters.assigned, n);
        atomicMax(&counters.max_assigned, n + overflow);
        atomicAdd(&counters.overflow, overflow);
        if (n > 0u) {
            atomicAdd(&counters.occupied, 1u);
        }
        atomicAdd(&counters.evaluations, pixels * (n + global_count));
        atomicAdd(&counters.fragments, pixels);
    }
    if (!inside) {
        return;
    }

    // 3. Shade the pixel: e + c_amb·m_d (from the G-buffer pass) + m_d·D + m_s·S.
    var c = textureLoad(gbuffer_emissive, coord, 0).rgb;
    if (depth > 0.0) {
        let p = reconstruct_position(vec2<f32>(gid.xy) + 0.5, depth, deferred.gbuffer_size);
        let v = safe_normalize(-p, vec3<f32>(0.0, 0.0, 1.0));
        let nrm = load_normal(coord);
        let spec = textureLoad(gbuffer_specular, coord, 0);
        let m_d = textureLoad(gbuffer_albedo, coord, 0).rgb;
        var sum = LightSum(vec3<f32>(0.0), vec3<f32>(0.0));
        for (var g = 0u; g < global_count; g = g + 1u) {
            add_terms(&sum, light_terms(lights[global_lights[g]], p, nrm, v, spec.w));
        }
        let words = min((light_count + 31u) / 32u, GRID_MASK_WORDS);
        for (var w = 0u; w < words; w = w + 1u) {
            var bits = atomicLoad(&tile_mask[w]);
            while (bits != 0u) {
                let b = firstTrailingBit(bits);
                bits = bits & (bits - 1u);
                add_terms(&sum, light_terms(lights[w * 32u + b], p, nrm, v, spec.w));
            }
        }
        c = c + m_d * sum.diffuse + spec.rgb * sum.specular;
    }
    if (grid.params.z == DEBUG_LIGHT_HEATMAP) {
        c = heat_color(select(n, 0xffffffffu, overflow > 0u), HEATMAP_FULL, GRID_MAX_LIGHTS);
    }
    textureStore(hdr_out, coord, vec4<f32>(c, 1.0));
}
