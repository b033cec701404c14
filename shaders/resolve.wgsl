// The final pass of every renderer: the HDR linear colour, clamped to [0, 1] (docs/SHADING.md: no
// tone mapping), written to the output. With ENCODE_SRGB the shader encodes sRGB itself (for
// non-sRGB outputs such as the headless Rgba8Unorm image); otherwise the output format is
// *Srgb and the hardware encodes.

@group(0) @binding(0) var hdr: texture_2d<f32>;

struct Out {
    @builtin(position) clip: vec4<f32>,
}

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> Out {
    // One triangle covering the screen.
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    var out: Out;
    out.clip = vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
    return out;
}

fn srgb_encode(c: vec3<f32>) -> vec3<f32> {
    let lo = c * 12.92;
    let hi = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(hi, lo, c <= vec3<f32>(0.0031308));
}

@fragment
fn fs_main(in: Out) -> @location(0) vec4<f32> {
    let c = textureLoad(hdr, vec2<i32>(in.clip.xy), 0).rgb;
    // Nothing upstream may produce NaN (docs/SHADING.md: the tests check the HDR target); the
    // max(…, 0) first keeps negative values of a bad input out of the sRGB curve.
    let linear = clamp(max(c, vec3<f32>(0.0)), vec3<f32>(0.0), vec3<f32>(1.0));
#ifdef ENCODE_SRGB
    return vec4<f32>(srgb_encode(linear), 1.0);
#else
    return vec4<f32>(linear, 1.0);
#endif
}
