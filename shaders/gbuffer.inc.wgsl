// Shared by the deferred techniques (runtime/src/renderer/gbuffer.rs): normal encodings of the
// G-buffer, the techniques' per-frame uniform (group 2, binding 0) and position
// reconstruction from depth. Needs scene.inc.wgsl (safe_normalize) before it.
//
// Defines: NORMAL_OCT16 | NORMAL_RGBA8 | NORMAL_RGBA16F (one of them, for encode_normal).

struct DeferredFrame {
    inv_view_proj: mat4x4<f32>,  // clip → eye-relative world
    gbuffer_size: vec4<f32>,     // w, h, 1/w, 1/h of the G-buffer and light buffers
    output_size: vec4<f32>,      // w, h, 1/w, 1/h of the output
    filter_params: vec4<f32>,          // inferred: relative plane tolerance, normal cos, absolute tolerance, -
}

@group(2) @binding(0) var<uniform> deferred: DeferredFrame;

fn sign_not_zero(v: vec2<f32>) -> vec2<f32> {
    return select(vec2<f32>(-1.0), vec2<f32>(1.0), v >= vec2<f32>(0.0));
}

// Unit vector → the octahedron's square [-1, 1]².
fn oct_encode(n: vec3<f32>) -> vec2<f32> {
    let p = n.xy / max(abs(n.x) + abs(n.y) + abs(n.z), 1e-20);
    if (n.z < 0.0) {
        return (1.0 - abs(p.yx)) * sign_not_zero(p);
    }
    return p;
}

fn oct_decode(e: vec2<f32>) -> vec3<f32> {
    var v = vec3<f32>(e, 1.0 - abs(e.x) - abs(e.y));
    if (v.z < 0.0) {
        v = vec3<f32>((1.0 - abs(v.yx)) * sign_not_zero(v.xy), v.z);
    }
    return safe_normalize(v, vec3<f32>(0.0, 0.0, 1.0));
}

fn pack_oct16(n: vec3<f32>) -> u32 {
    return pack2x16unorm(oct_encode(n) * 0.5 + 0.5);
}

fn unpack_oct16(x: u32) -> vec3<f32> {
    return oct_decode(unpack2x16unorm(x) * 2.0 - 1.0);
}

#ifdef NORMAL_OCT16
alias NormalTexel = u32;
fn encode_normal(n: vec3<f32>) -> u32 {
    return pack_oct16(n);
}
#endif
#ifdef NORMAL_RGBA8
alias NormalTexel = vec4<f32>;
fn encode_normal(n: vec3<f32>) -> vec4<f32> {
    return vec4<f32>(n * 0.5 + 0.5, 0.0);
}
#endif
#ifdef NORMAL_RGBA16F
alias NormalTexel = vec4<f32>;
fn encode_normal(n: vec3<f32>) -> vec4<f32> {
    return vec4<f32>(n, 0.0);
}
#endif

// The eye-relative position of the surface at framebuffer position `pixel` (a texel centre of
// a target of `size`) with reversed-Z `depth` > 0.
fn reconstruct_position(pixel: vec2<f32>, depth: f32, size: vec4<f32>) -> vec3<f32> {
    let ndc = vec2<f32>(pixel.x * size.z * 2.0 - 1.0, 1.0 - pixel.y * size.w * 2.0);
    let h = deferred.inv_view_proj * vec4<f32>(ndc, depth, 1.0);
    return h.xyz / max(h.w, 1e-30);
}
