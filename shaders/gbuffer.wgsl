// The G-buffer pass of the deferred techniques (runtime/src/renderer/gbuffer.rs and the three
// technique modules): the scene's opaque geometry, the material evaluated as forward shading
// does (scene.inc.wgsl), stored instead of lit.
//
// Defines: GBUFFER_FULL (deferred shading: HDR colour with e + c_amb·m_d, albedo, specular
// colour and exponent, normal) or GBUFFER_THIN (deferred lighting: normal, exponent), with
// GBUFFER_ID (inferred lighting: also draw index and vertex normal); NORMAL_*; the material
// defines of scene.inc.wgsl.

#include "scene.inc.wgsl"
#include "gbuffer.inc.wgsl"

struct GBufferOut {
#ifdef GBUFFER_FULL
    @location(0) hdr: vec4<f32>,
    @location(1) albedo: vec4<f32>,
    @location(2) specular: vec4<f32>,
    @location(3) normal: NormalTexel,
#else
    @location(0) normal: NormalTexel,
    @location(1) exponent: vec4<f32>,
#ifdef GBUFFER_ID
    @location(2) id: vec2<u32>,
#endif
#endif
}

@vertex
fn vs_main(in: VertexIn) -> VertexOut {
    return scene_vertex(in);
}

@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front_facing: bool) -> GBufferOut {
    let s = scene_surface(in, front_facing);
    var out: GBufferOut;
    out.normal = encode_normal(s.n);
#ifdef GBUFFER_FULL
    let none = LightSum(vec3<f32>(0.0), vec3<f32>(0.0));
    out.hdr = vec4<f32>(shade(s.e, frame.ambient.rgb, s.m_d, s.m_s, none), 1.0);
    out.albedo = vec4<f32>(s.m_d, 0.0);
    out.specular = vec4<f32>(s.m_s, s.s);
#else
    out.exponent = vec4<f32>(s.s, 0.0, 0.0, 0.0);
#ifdef GBUFFER_ID
    // The interpolated vertex normal (before normal mapping), facing the viewer like s.n.
    var nv = safe_normalize(in.normal, s.v);
    if (!front_facing) {
        nv = -nv;
    }
    out.id = vec2<u32>(in.draw, pack_oct16(nv));
#endif
#endif
    return out;
}
