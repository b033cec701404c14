// The light pass of the deferred techniques (runtime/src/renderer/light_volumes.rs): each
// light draws its volume (sphere, cone or full-screen triangle); each covered pixel rebuilds its
// position from depth and evaluates the light with light_terms of lighting.inc.wgsl.
//
// Defines: LIGHT_FULL (deferred shading: reads albedo and specular, writes the lit colour) or
// LIGHT_SPLIT (deferred and inferred lighting: reads the exponent, writes the diffuse and
// specular sums to two targets) or LIGHT_COUNT (the lights-per-pixel debug view of
// runtime/src/renderer/debug.rs: reads depth only and adds 1 per light that reaches the pixel,
// after the same tests); NORMAL_*; the light kinds.

#include "scene.inc.wgsl"
#include "gbuffer.inc.wgsl"

@group(2) @binding(1) var<storage, read> volume_lights: array<u32>;
@group(2) @binding(2) var gbuffer_depth: texture_depth_2d;
#ifndef LIGHT_COUNT
#ifdef NORMAL_OCT16
@group(2) @binding(3) var gbuffer_normal: texture_2d<u32>;
#else
@group(2) @binding(3) var gbuffer_normal: texture_2d<f32>;
#endif
#ifdef LIGHT_FULL
@group(2) @binding(4) var gbuffer_albedo: texture_2d<f32>;
@group(2) @binding(5) var gbuffer_specular: texture_2d<f32>;
#else
@group(2) @binding(4) var gbuffer_exponent: texture_2d<f32>;
#endif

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
#endif

struct VolumeOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) @interpolate(flat) light: u32,
}

// Unit icosphere (circumscribing the unit sphere) scaled to the light's radius.
@vertex
fn vs_sphere(@builtin(instance_index) instance: u32, @location(0) local: vec3<f32>) -> VolumeOut {
    let index = volume_lights[instance];
    let light = lights[index];
    let p = light.position + local * light.radius;
    var out: VolumeOut;
    out.clip = frame.view_proj * vec4<f32>(p, 1.0);
    out.light = index;
    return out;
}

// Unit cone (apex at 0, axis +z, base at z = 1) along the light's direction, height r, base
// radius r·tan(θ/2). The basis (t1, t2, d) is right-handed so the winding is kept.
@vertex
fn vs_cone(@builtin(instance_index) instance: u32, @location(0) local: vec3<f32>) -> VolumeOut {
    let index = volume_lights[instance];
    let light = lights[index];
    let d = safe_normalize(light.direction, vec3<f32>(0.0, 0.0, -1.0));
    let up = select(vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(1.0, 0.0, 0.0), abs(d.y) > 0.9);
    let t1 = safe_normalize(cross(up, d), vec3<f32>(1.0, 0.0, 0.0));
    let t2 = cross(d, t1);
    // tan(θ/2) from a = 1 − cos(θ/2): sin² = a·(2 − a), accurate for the narrowest cones.
    let a = light.spot.z;
    let c = clamp(1.0 - a, 1e-3, 1.0);
    let tan_half = sqrt(max(a * (2.0 - a), 0.0)) / c;
    let radial = light.radius * tan_half;
    let p = light.position + (t1 * local.x + t2 * local.y) * radial + d * (local.z * light.radius);
    var out: VolumeOut;
    out.clip = frame.view_proj * vec4<f32>(p, 1.0);
    out.light = index;
    return out;
}

@vertex
fn vs_fullscreen(@builtin(vertex_index) vertex: u32, @builtin(instance_index) instance: u32) -> VolumeOut {
    let uv = vec2<f32>(f32((vertex << 1u) & 2u), f32(vertex & 2u));
    var out: VolumeOut;
    out.clip = vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
    out.light = volume_lights[instance];
    return out;
}

struct LightOut {
#ifdef LIGHT_COUNT
    @location(0) count: vec4<f32>,
#else
#ifdef LIGHT_FULL
    @location(0) color: vec4<f32>,
#else
    @location(0) diffuse: vec4<f32>,
    @location(1) specular: vec4<f32>,
#endif
#endif
}

@fragment
fn fs_light(in: VolumeOut) -> LightOut {
    let c = vec2<i32>(in.clip.xy);
    let depth = textureLoad(gbuffer_depth, c, 0);
    if (depth <= 0.0) {
        discard; // no surface
    }
    let p = reconstruct_position(in.clip.xy, depth, deferred.gbuffer_size);
    let v = safe_normalize(-p, vec3<f32>(0.0, 0.0, 1.0));
#ifdef LIGHT_COUNT
    let n = v;
#else
    let n = load_normal(c);
#endif
    let light = lights[in.light];
    // Pixels the volume's mesh reaches but the light does not (beyond the radius, outside the
    // cone): light_terms would add exactly 0, so they stop here.
    if (light.kind == LIGHT_POINT || light.kind == LIGHT_SPOT) {
        let to_light = light.position - p;
        if (light.radius > 0.0 && length(to_light) >= light.radius) {
            discard;
        }
        if (light.kind == LIGHT_SPOT && spot_versine(safe_normalize(to_light, n), light.direction) > light.spot.z) {
            discard;
        }
    }
    var out: LightOut;
#ifdef LIGHT_COUNT
    out.count = vec4<f32>(1.0, 0.0, 0.0, 0.0);
    return out;
#else
#ifdef LIGHT_FULL
    let spec = textureLoad(gbuffer_specular, c, 0);
    let t = light_terms(light, p, n, v, spec.w);
    let m_d = textureLoad(gbuffer_albedo, c, 0).rgb;
    out.color = vec4<f32>(m_d * t.diffuse + spec.rgb * t.specular, 0.0);
#else
    let s = textureLoad(gbuffer_exponent, c, 0).x;
    let t = light_terms(light, p, n, v, s);
    out.diffuse = vec4<f32>(t.diffuse, 0.0);
    out.specular = vec4<f32>(t.specular, 0.0);
#endif
    return out;
#endif
}
