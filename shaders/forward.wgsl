// Forward shading (runtime/src/renderer/forward.rs): one geometry pass; each fragment sums
// the lights of its draw's light list with the shared lighting include.

#include "scene.inc.wgsl"

@vertex
fn vs_main(in: VertexIn) -> VertexOut {
    return scene_vertex(in);
}

@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front_facing: bool) -> @location(0) vec4<f32> {
    let s = scene_surface(in, front_facing);
    let sum = sum_draw_lights(in.draw, s);
    let c = shade(s.e, frame.ambient.rgb, s.m_d, s.m_s, sum);
#ifdef ALPHA_BLEND
    return vec4<f32>(c, s.alpha);
#else
    return vec4<f32>(c, 1.0);
#endif
}
