// Deferred lighting's material pass (runtime/src/renderer/deferred_lighting.rs): the opaque
// geometry again, depth-tested against the G-buffer's depth; each fragment reads the two light
// sums at its pixel and applies its material: c = e + c_amb·m_d + m_d·D + m_s·S (shade() of
// lighting.inc.wgsl).
//
// Defines: the colour-slot defines of scene.inc.wgsl.

#include "scene.inc.wgsl"

@group(2) @binding(0) var light_diffuse: texture_2d<f32>;
@group(2) @binding(1) var light_specular: texture_2d<f32>;

@vertex
fn vs_main(in: VertexIn) -> VertexOut {
    return scene_vertex(in);
}

@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front_facing: bool) -> @location(0) vec4<f32> {
    let s = scene_surface(in, front_facing);
    let c = vec2<i32>(in.clip.xy);
    let sum = LightSum(textureLoad(light_diffuse, c, 0).rgb, textureLoad(light_specular, c, 0).rgb);
    return vec4<f32>(shade(s.e, frame.ambient.rgb, s.m_d, s.m_s, sum), 1.0);
}
