// Inferred lighting's material pass (runtime/src/renderer/inferred_lighting.rs): the opaque
// geometry at full resolution; each fragment upsamples the low-resolution light sums with a
// discontinuity-sensitive bilinear filter, then applies its material as deferred lighting
// does: c = e + c_amb·m_d + m_d·D + m_s·S.
//
// The filter takes the 2×2 low-resolution texels around the fragment with their bilinear
// weights and drops each texel that
//   - belongs to another draw (object id), or
//   - lies off the fragment's tangent plane by more than
//     filter.x · |p| + filter.z (a depth discontinuity within the object), or
//   - has a vertex normal whose cosine with the fragment's is below filter.y (a crease);
// the kept weights are renormalised. When all four are dropped: the texel with the fragment's
// id nearest to it in the 3×3 around the texel under the fragment, else that texel itself.
//
// Defines: the colour-slot defines of scene.inc.wgsl.

#include "scene.inc.wgsl"
#include "gbuffer.inc.wgsl"

@group(2) @binding(1) var gbuffer_depth: texture_depth_2d;
@group(2) @binding(2) var gbuffer_id: texture_2d<u32>;
@group(2) @binding(3) var light_diffuse: texture_2d<f32>;
@group(2) @binding(4) var light_specular: texture_2d<f32>;

fn light_at(c: vec2<i32>) -> LightSum {
    return LightSum(textureLoad(light_diffuse, c, 0).rgb, textureLoad(light_specular, c, 0).rgb);
}

// Whether texel c may light the fragment (id, eye-relative position p, vertex normal nv).
fn accept(c: vec2<i32>, id: u32, p: vec3<f32>, nv: vec3<f32>, tolerance: f32) -> bool {
    let t = textureLoad(gbuffer_id, c, 0).xy;
    if (t.x != id) {
        return false;
    }
    if (dot(unpack_oct16(t.y), nv) < deferred.filter_params.y) {
        return false;
    }
    let depth = textureLoad(gbuffer_depth, c, 0);
    let pt = reconstruct_position(vec2<f32>(c) + 0.5, depth, deferred.gbuffer_size);
    return abs(dot(pt - p, nv)) <= tolerance;
}

fn upsample(frag: vec2<f32>, id: u32, p: vec3<f32>, nv: vec3<f32>) -> LightSum {
    let size = vec2<i32>(deferred.gbuffer_size.xy);
    let ratio = deferred.gbuffer_size.xy * deferred.output_size.zw;
    // The fragment in low-resolution texel space (texel centres at integers).
    let uv = frag * ratio - 0.5;
    let base = vec2<i32>(floor(uv));
    let f = uv - floor(uv);
    let tolerance = deferred.filter_params.x * length(p) + deferred.filter_params.z;
    var d = vec3<f32>(0.0);
    var sp = vec3<f32>(0.0);
    var total = 0.0;
    for (var k = 0; k < 4; k = k + 1) {
        let o = vec2<i32>(k & 1, k >> 1u);
        let c = clamp(base + o, vec2<i32>(0), size - 1);
        let w = select(1.0 - f.x, f.x, o.x == 1) * select(1.0 - f.y, f.y, o.y == 1);
        if (w > 0.0 && accept(c, id, p, nv, tolerance)) {
            let l = light_at(c);
            d = d + w * l.diffuse;
            sp = sp + w * l.specular;
            total = total + w;
        }
    }
    if (total > 1e-4) {
        return LightSum(d / total, sp / total);
    }
    // Fallback: the nearest texel of the same object in the 3×3 around the texel under the
    // fragment, else that texel.
    let under = clamp(vec2<i32>(floor(frag * ratio)), vec2<i32>(0), size - 1);
    var best = under;
    var best_distance = 1e30;
    for (var dy = -1; dy <= 1; dy = dy + 1) {
        for (var dx = -1; dx <= 1; dx = dx + 1) {
            let c = clamp(under + vec2<i32>(dx, dy), vec2<i32>(0), size - 1);
            if (textureLoad(gbuffer_id, c, 0).x == id) {
                let e = vec2<f32>(c) - uv;
                let distance = dot(e, e);
                if (distance < best_distance) {
                    best_distance = distance;
                    best = c;
                }
            }
        }
    }
    return light_at(best);
}

@vertex
fn vs_main(in: VertexIn) -> VertexOut {
    return scene_vertex(in);
}

@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front_facing: bool) -> @location(0) vec4<f32> {
    let s = scene_surface(in, front_facing);
    var nv = safe_normalize(in.normal, s.v);
    if (!front_facing) {
        nv = -nv;
    }
    let sum = upsample(in.clip.xy, in.draw, s.p, nv);
    return vec4<f32>(shade(s.e, frame.ambient.rgb, s.m_d, s.m_s, sum), 1.0);
}
