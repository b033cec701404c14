// The scene as every surface shader sees it: frame constants, draws, lights, materials and
// their textures, the shared vertex stage and the material evaluation at a fragment. Rust
// twins: GpuFrame, GpuDraw (runtime/src/renderer/gpu_scene.rs), GpuMaterial, GpuLight
// (runtime/src/scene.rs). Positions are eye-relative: the eye is at the origin.
//
// Defines: DIFFUSE_TEXTURE, SPECULAR_TEXTURE, EMISSION_TEXTURE, NORMAL_MAP, HAS_UV,
// ALPHA_BLEND, ALPHA_TEST (discard below ALPHA_CUTOFF of the diffuse texture's alpha; it
// samples the diffuse texture even in passes that keep no colour), VERTEX_COLOR (the vertex
// colour multiplies m_d, and the opacity when blended; docs/SHADING.md), and the light kinds
// of lighting.inc.wgsl.

#ifdef DIFFUSE_TEXTURE
#define SAMPLE_DIFFUSE
#endif
#ifdef ALPHA_TEST
#define SAMPLE_DIFFUSE
#endif

#include "lighting.inc.wgsl"

struct Frame {
    view_proj: mat4x4<f32>,  // eye-relative world → clip, reversed Z
    ambient: vec4<f32>,      // c_amb, -
    viewport: vec4<f32>,     // width, height, 1/width, 1/height
    light_count: u32,
    draw_count: u32,
    time: f32,
    flags: u32,
}

struct Draw {
    model: mat4x4<f32>,           // mesh → eye-relative world
    normal_matrix: mat3x3<f32>,   // inverse transpose of model's 3×3
    material: u32,
    light_offset: u32,            // into light_indices
    light_count: u32,
    flags: u32,                   // DRAW_* bits
}

struct Material {
    diffuse: vec4<f32>,   // m_d (white when textured)
    specular: vec4<f32>,  // m_s, exponent s
    emission: vec4<f32>,  // e, opacity
    flags: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var<storage, read> draws: array<Draw>;
@group(0) @binding(2) var<storage, read> lights: array<Light>;
@group(0) @binding(3) var<storage, read> light_indices: array<u32>;
@group(0) @binding(4) var<storage, read> materials: array<Material>;

@group(1) @binding(0) var diffuse_texture: texture_2d<f32>;
@group(1) @binding(1) var specular_texture: texture_2d<f32>;
@group(1) @binding(2) var emission_texture: texture_2d<f32>;
@group(1) @binding(3) var normal_texture: texture_2d<f32>;
@group(1) @binding(4) var material_sampler: sampler;

struct VertexIn {
    @builtin(instance_index) draw: u32,
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
#ifdef HAS_UV
    @location(2) uv: vec2<f32>,
#endif
#ifdef NORMAL_MAP
    @location(3) tangent: vec4<f32>,
#endif
#ifdef VERTEX_COLOR
    @location(5) color: vec4<f32>,     // linear RGBA
#endif
}

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) position: vec3<f32>,  // eye-relative world
    @location(1) normal: vec3<f32>,
    @location(2) @interpolate(flat) draw: u32,
#ifdef HAS_UV
    @location(3) uv: vec2<f32>,
#endif
#ifdef NORMAL_MAP
    @location(4) tangent: vec4<f32>,   // world tangent, bitangent sign
#endif
#ifdef VERTEX_COLOR
    @location(5) color: vec4<f32>,
#endif
}

fn scene_vertex(in: VertexIn) -> VertexOut {
    let d = draws[in.draw];
    var out: VertexOut;
    let p = d.model * vec4<f32>(in.position, 1.0);
    out.clip = frame.view_proj * p;
    out.position = p.xyz;
    out.normal = d.normal_matrix * in.normal;
    out.draw = in.draw;
#ifdef HAS_UV
    out.uv = in.uv;
#endif
#ifdef NORMAL_MAP
    var sign = select(1.0, -1.0, in.tangent.w < 0.0);
    if ((d.flags & DRAW_NEGATIVE_DETERMINANT) != 0u) {
        sign = -sign;
    }
    out.tangent = vec4<f32>((d.model * vec4<f32>(in.tangent.xyz, 0.0)).xyz, sign);
#endif
#ifdef VERTEX_COLOR
    out.color = in.color;
#endif
    return out;
}

// What docs/SHADING.md's equation needs at one fragment.
struct Surface {
    p: vec3<f32>,     // eye-relative position
    n: vec3<f32>,     // unit normal (facing the viewer on double-sided back faces)
    v: vec3<f32>,     // unit vector towards the eye
    m_d: vec3<f32>,
    m_s: vec3<f32>,
    s: f32,
    e: vec3<f32>,
    alpha: f32,
}

fn scene_surface(in: VertexOut, front_facing: bool) -> Surface {
    let d = draws[in.draw];
    let m = materials[d.material];
    var out: Surface;
    out.p = in.position;
    out.v = safe_normalize(-in.position, vec3<f32>(0.0, 0.0, 1.0));
    var n = safe_normalize(in.normal, out.v);
    // Textures are sampled in uniform control flow, before any branch.
#ifdef SAMPLE_DIFFUSE
    let diffuse_sample = textureSample(diffuse_texture, material_sampler, in.uv);
#endif
#ifdef SPECULAR_TEXTURE
    let specular_sample = textureSample(specular_texture, material_sampler, in.uv);
#endif
#ifdef EMISSION_TEXTURE
    let emission_sample = textureSample(emission_texture, material_sampler, in.uv);
#endif
#ifdef NORMAL_MAP
    let normal_sample = textureSample(normal_texture, material_sampler, in.uv);
    // BC5 / linear RG: x, y in [-1, 1], z reconstructed; +Y green (NORMAL_MAP_GREEN_SIGN).
    let txy = normal_sample.xy * 2.0 - 1.0;
    let tz = sqrt(max(1.0 - dot(txy, txy), 0.0));
    let t = in.tangent.xyz - n * dot(n, in.tangent.xyz);
    let t_unit = safe_normalize(t, vec3<f32>(0.0));
    let b = in.tangent.w * cross(n, t_unit);
    n = safe_normalize(t_unit * txy.x + b * (txy.y * NORMAL_MAP_GREEN_SIGN) + n * tz, n);
#endif
    if (!front_facing) {
        n = -n;
    }
    out.n = n;
    out.m_d = m.diffuse.rgb;
    out.m_s = m.specular.rgb;
    out.s = m.specular.w;
    out.e = m.emission.rgb;
    out.alpha = m.emission.w;
#ifdef ALPHA_TEST
    // After every sample (they need uniform control flow).
    if (diffuse_sample.a < ALPHA_CUTOFF) {
        discard;
    }
#endif
#ifdef DIFFUSE_TEXTURE
    out.m_d = out.m_d * diffuse_sample.rgb;
#ifdef ALPHA_BLEND
    out.alpha = out.alpha * diffuse_sample.a;
#endif
#endif
#ifdef VERTEX_COLOR
    out.m_d = out.m_d * in.color.rgb;
#ifdef ALPHA_BLEND
    out.alpha = out.alpha * in.color.a;
#endif
#endif
#ifdef SPECULAR_TEXTURE
    out.m_s = out.m_s * specular_sample.rgb;
#endif
#ifdef EMISSION_TEXTURE
    out.e = out.e * emission_sample.rgb;
#endif
    return out;
}

// Σ over the draw's light list (lighting.inc.wgsl).
fn sum_draw_lights(draw: u32, s: Surface) -> LightSum {
    let d = draws[draw];
    var sum = LightSum(vec3<f32>(0.0), vec3<f32>(0.0));
    for (var i = 0u; i < d.light_count; i = i + 1u) {
        let light = lights[light_indices[d.light_offset + i]];
        let t = light_terms(light, s.p, s.n, s.v, s.s);
        sum.diffuse = sum.diffuse + t.diffuse;
        sum.specular = sum.specular + t.specular;
    }
    return sum;
}
