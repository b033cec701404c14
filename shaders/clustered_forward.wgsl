// Clustered forward shading (runtime/src/renderer/clustered_forward.rs): forward shading's
// geometry pass, each fragment summing the frame's global lights and the lights of its
// cluster (screen tile × depth slice), as cluster_assign.wgsl listed them. Transparent
// surfaces read the same clusters.
//
// Defines: the surface variant's; COUNT_FRAGMENTS counts fragments and light evaluations (a
// storage write, which turns the early depth test off: left out with the depth pre-pass).

#include "scene.inc.wgsl"
#include "light_grid.inc.wgsl"

@group(2) @binding(2) var<storage, read> cluster_counts: array<u32>;
@group(2) @binding(3) var<storage, read> cluster_lights: array<u32>;
@group(2) @binding(4) var<storage, read> global_lights: array<u32>;
@group(2) @binding(5) var<storage, read_write> counters: GridCounters;

@vertex
fn vs_main(in: VertexIn) -> VertexOut {
    return scene_vertex(in);
}

fn add_terms(sum: ptr<function, LightSum>, t: LightSum) {
    (*sum).diffuse = (*sum).diffuse + t.diffuse;
    (*sum).specular = (*sum).specular + t.specular;
}

@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front_facing: bool) -> @location(0) vec4<f32> {
    let s = scene_surface(in, front_facing);
    let cluster = cluster_of(in.clip.xy, s.p);
    let budget = grid.params.y;
    let global_count = grid.params.w;
    let count = cluster_counts[cluster];
    let n = min(count, budget);
    var sum = LightSum(vec3<f32>(0.0), vec3<f32>(0.0));
    for (var g = 0u; g < global_count; g = g + 1u) {
        add_terms(&sum, light_terms(lights[global_lights[g]], s.p, s.n, s.v, s.s));
    }
    let base = cluster * (budget / 2u);
    for (var k = 0u; k < n; k = k + 1u) {
        let i = (cluster_lights[base + k / 2u] >> ((k & 1u) * 16u)) & 0xffffu;
        add_terms(&sum, light_terms(lights[i], s.p, s.n, s.v, s.s));
    }
#ifdef COUNT_FRAGMENTS
    atomicAdd(&counters.evaluations, n + global_count);
    atomicAdd(&counters.fragments, 1u);
#endif
    var c = shade(s.e, frame.ambient.rgb, s.m_d, s.m_s, sum);
    if (grid.params.z == DEBUG_LIGHT_HEATMAP) {
        c = heat_color(count, HEATMAP_FULL, budget);
    }
#ifdef ALPHA_BLEND
    return vec4<f32>(c, s.alpha);
#else
    return vec4<f32>(c, 1.0);
#endif
}
