// The debug views (runtime/src/renderer/debug.rs), one program for every technique:
//
// - overlays drawn on the technique's finished image: the wireframe (vs_position + fs_color in
//   line polygon mode, or vs_pull + fs_barycentric where the adapter has no line mode), and
//   lines (vs_line + fs_line: instance boxes, light volumes);
// - replacement views drawn instead of the lit picture: the scene's geometry coloured by a
//   vertex attribute (vs_attribute + fs_attribute, or fs_missing where the mesh lacks it), by
//   its draw's light count (fs_draw_heat), or a full-screen pass over one of the technique's
//   targets (vs_fullscreen + fs_buffer).
//
// Colours are display values: with SRGB_OUTPUT (an *Srgb output) they are decoded first so
// the stored bytes are the value × 255 whatever the output format.
//
// Defines: SRGB_OUTPUT; ATTR_NORMAL | ATTR_TANGENT | ATTR_UV (vs_attribute's input);
// VIEW_BUFFER and one VIEW_* for fs_buffer (with NORMAL_* for VIEW_GBUFFER_NORMALS); PULL_U16 (vs_pull's
// 16-bit indices).

#include "scene.inc.wgsl"
#include "heat.inc.wgsl"

// GpuDebugFrame in debug.rs.
struct DebugFrame {
    inv_view_proj: mat4x4<f32>, // clip → eye-relative world
    source_size: vec4<f32>,     // w, h, 1/w, 1/h of the target fs_buffer reads
    output_size: vec4<f32>,     // w, h, 1/w, 1/h of the output
    color: vec4<f32>,           // the wireframe's colour
    params: vec4<f32>,          // depth view's far distance; inferred filter: normal cos, relative and absolute plane tolerance
}

@group(2) @binding(0) var<uniform> debug: DebugFrame;

fn srgb_decode(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

fn to_output(c: vec3<f32>) -> vec4<f32> {
    let d = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
#ifdef SRGB_OUTPUT
    return vec4<f32>(srgb_decode(d), 1.0);
#else
    return vec4<f32>(d, 1.0);
#endif
}

// ---------------------------------------------------------------- geometry

struct GeometryOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) value: vec4<f32>,
    @location(1) @interpolate(flat) draw: u32,
}

fn place(draw: u32, position: vec3<f32>) -> GeometryOut {
    var out: GeometryOut;
    let p = draws[draw].model * vec4<f32>(position, 1.0);
    out.clip = frame.view_proj * p;
    out.value = vec4<f32>(0.0);
    out.draw = draw;
    return out;
}

@vertex
fn vs_position(@builtin(instance_index) draw: u32, @location(0) position: vec3<f32>) -> GeometryOut {
    return place(draw, position);
}

#ifdef ATTR_NORMAL
@vertex
fn vs_attribute(@builtin(instance_index) draw: u32, @location(0) position: vec3<f32>, @location(1) normal: vec3<f32>) -> GeometryOut {
    var out = place(draw, position);
    out.value = vec4<f32>(draws[draw].normal_matrix * normal, 0.0);
    return out;
}
#endif
#ifdef ATTR_TANGENT
@vertex
fn vs_attribute(@builtin(instance_index) draw: u32, @location(0) position: vec3<f32>, @location(1) tangent: vec4<f32>) -> GeometryOut {
    var out = place(draw, position);
    out.value = vec4<f32>((draws[draw].model * vec4<f32>(tangent.xyz, 0.0)).xyz, tangent.w);
    return out;
}
#endif
#ifdef ATTR_UV
@vertex
fn vs_attribute(@builtin(instance_index) draw: u32, @location(0) position: vec3<f32>, @location(1) uv: vec2<f32>) -> GeometryOut {
    var out = place(draw, position);
    out.value = vec4<f32>(uv, 0.0, 0.0);
    return out;
}
#endif

// Normals and tangents (world axes) as n·½ + ½; UVs as (fract u, fract v, 0).
@fragment
fn fs_attribute(in: GeometryOut) -> @location(0) vec4<f32> {
#ifdef ATTR_UV
    return to_output(vec3<f32>(fract(in.value.xy), 0.0));
#else
    return to_output(safe_normalize(in.value.xyz, vec3<f32>(0.0)) * 0.5 + 0.5);
#endif
}

// A mesh without the attribute shown: magenta and black stripes.
@fragment
fn fs_missing(in: GeometryOut) -> @location(0) vec4<f32> {
    let stripe = (u32(in.clip.x + in.clip.y) / 8u) % 2u;
    return to_output(select(vec3<f32>(0.0), vec3<f32>(1.0, 0.0, 1.0), stripe == 0u));
}

// Forward shading's lights per pixel: the length of the draw's light list.
@fragment
fn fs_draw_heat(in: GeometryOut) -> @location(0) vec4<f32> {
    return to_output(heat_color(draws[in.draw].light_count, HEATMAP_FULL, 0xffffffffu));
}

@fragment
fn fs_color(in: GeometryOut) -> @location(0) vec4<f32> {
    return to_output(debug.color.rgb);
}

// The barycentric wireframe: non-indexed draws over the index range pull their positions
// (group 3), each corner of a triangle gets one barycentric axis, and fragments away from
// the edges (measured in pixels with the coordinates' derivatives) are dropped.
@group(3) @binding(0) var<storage, read> pull_positions: array<f32>;
@group(3) @binding(1) var<storage, read> pull_indices: array<u32>;

fn pulled_index(i: u32) -> u32 {
#ifdef PULL_U16
    let word = pull_indices[i / 2u];
    return select(word & 0xffffu, word >> 16u, (i & 1u) == 1u);
#else
    return pull_indices[i];
#endif
}

struct PullOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) barycentric: vec3<f32>,
}

@vertex
fn vs_pull(@builtin(instance_index) draw: u32, @builtin(vertex_index) vertex: u32) -> PullOut {
    let i = pulled_index(vertex);
    let position = vec3<f32>(pull_positions[3u * i], pull_positions[3u * i + 1u], pull_positions[3u * i + 2u]);
    var out: PullOut;
    out.clip = place(draw, position).clip;
    let corner = vertex % 3u;
    out.barycentric = vec3<f32>(f32(corner == 0u), f32(corner == 1u), f32(corner == 2u));
    return out;
}

@fragment
fn fs_barycentric(in: PullOut) -> @location(0) vec4<f32> {
    let width = fwidth(in.barycentric);
    let edge = in.barycentric / max(width, vec3<f32>(1e-6));
    if (min(edge.x, min(edge.y, edge.z)) > 1.0) {
        discard;
    }
    return to_output(debug.color.rgb);
}

// ---------------------------------------------------------------- lines

struct LineOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
}

@vertex
fn vs_line(@location(0) position: vec3<f32>, @location(1) color: vec4<f32>) -> LineOut {
    var out: LineOut;
    out.clip = frame.view_proj * vec4<f32>(position, 1.0);
    out.color = color;
    return out;
}

@fragment
fn fs_line(in: LineOut) -> @location(0) vec4<f32> {
    return to_output(in.color.rgb);
}

// ---------------------------------------------------------------- buffers
#ifdef VIEW_BUFFER

@vertex
fn vs_fullscreen(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

#ifdef VIEW_GBUFFER_NORMALS
#ifdef NORMAL_OCT16
@group(2) @binding(1) var source: texture_2d<u32>;
#else
@group(2) @binding(1) var source: texture_2d<f32>;
#endif
@group(2) @binding(2) var source_depth: texture_depth_2d;
#endif
#ifdef VIEW_IDS
@group(2) @binding(1) var source: texture_2d<u32>;
#endif
#ifdef VIEW_EDGES
@group(2) @binding(1) var source: texture_2d<u32>;
@group(2) @binding(2) var source_depth: texture_depth_2d;
#endif
#ifdef VIEW_DEPTH
@group(2) @binding(1) var source: texture_depth_2d;
#endif
#ifdef VIEW_FLOAT
@group(2) @binding(1) var source: texture_2d<f32>;
#endif

// The source texel under output pixel `frag` (nearest: inferred lighting's targets are
// smaller than the output).
fn source_texel(frag: vec2<f32>) -> vec2<i32> {
    let c = vec2<i32>(floor(frag * debug.source_size.xy * debug.output_size.zw));
    return clamp(c, vec2<i32>(0), vec2<i32>(debug.source_size.xy) - 1);
}

fn source_position(c: vec2<i32>, depth: f32) -> vec3<f32> {
    let pixel = vec2<f32>(c) + 0.5;
    let ndc = vec2<f32>(pixel.x * debug.source_size.z * 2.0 - 1.0, 1.0 - pixel.y * debug.source_size.w * 2.0);
    let h = debug.inv_view_proj * vec4<f32>(ndc, depth, 1.0);
    return h.xyz / max(h.w, 1e-30);
}

// A colour per object id (a hash of it); black where no object is.
fn id_color(id: u32) -> vec3<f32> {
    if (id == 0xffffffffu) {
        return vec3<f32>(0.0);
    }
    var h = id * 747796405u + 2891336453u;
    h = ((h >> ((h >> 28u) + 4u)) ^ h) * 277803737u;
    h = (h >> 22u) ^ h;
    return vec3<f32>(f32(h & 255u), f32((h >> 8u) & 255u), f32((h >> 16u) & 255u)) / 255.0 * 0.8 + 0.2;
}

#ifdef VIEW_GBUFFER_NORMALS
fn decode_normal(c: vec2<i32>) -> vec3<f32> {
#ifdef NORMAL_OCT16
    let x = textureLoad(source, c, 0).x;
    return oct_decode(unpack2x16unorm(x) * 2.0 - 1.0);
#endif
#ifdef NORMAL_RGBA8
    return safe_normalize(textureLoad(source, c, 0).xyz * 2.0 - 1.0, vec3<f32>(0.0));
#endif
#ifdef NORMAL_RGBA16F
    return safe_normalize(textureLoad(source, c, 0).xyz, vec3<f32>(0.0));
#endif
}

fn sign_not_zero(v: vec2<f32>) -> vec2<f32> {
    return select(vec2<f32>(-1.0), vec2<f32>(1.0), v >= vec2<f32>(0.0));
}

fn oct_decode(e: vec2<f32>) -> vec3<f32> {
    var v = vec3<f32>(e, 1.0 - abs(e.x) - abs(e.y));
    if (v.z < 0.0) {
        v = vec3<f32>((1.0 - abs(v.yx)) * sign_not_zero(v.xy), v.z);
    }
    return safe_normalize(v, vec3<f32>(0.0, 0.0, 1.0));
}
#endif

#ifdef VIEW_EDGES
fn unpack_normal(x: u32) -> vec3<f32> {
    let e = unpack2x16unorm(x) * 2.0 - 1.0;
    var v = vec3<f32>(e, 1.0 - abs(e.x) - abs(e.y));
    if (v.z < 0.0) {
        let s = select(vec2<f32>(-1.0), vec2<f32>(1.0), v.xy >= vec2<f32>(0.0));
        v = vec3<f32>((1.0 - abs(v.yx)) * s, v.z);
    }
    return safe_normalize(v, vec3<f32>(0.0, 0.0, 1.0));
}
#endif

@fragment
fn fs_buffer(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<f32> {
    let c = source_texel(frag.xy);
#ifdef VIEW_GBUFFER_NORMALS
    // Black where the G-buffer holds no surface (its depth at the far plane).
    let n = decode_normal(c);
    if (textureLoad(source_depth, c, 0) <= 0.0 || dot(n, n) < 0.5) {
        return to_output(vec3<f32>(0.0));
    }
    return to_output(n * 0.5 + 0.5);
#endif
#ifdef VIEW_DEPTH
    // View distance: white at the eye, black at the farthest visible box; dark blue where
    // nothing was drawn.
    let depth = textureLoad(source, c, 0);
    if (depth <= 0.0) {
        return to_output(vec3<f32>(0.0, 0.0, 0.25));
    }
    let d = length(source_position(c, depth));
    let far = max(debug.params.x, 1e-3);
    return to_output(vec3<f32>(1.0 - clamp(log2(1.0 + d) / log2(1.0 + far), 0.0, 1.0)));
#endif
#ifdef VIEW_IDS
    return to_output(id_color(textureLoad(source, c, 0).x));
#endif
#ifdef VIEW_EDGES
    // The texels inferred lighting's filter weighs for this pixel (the 2 × 2 around it), each
    // tested against the texel under it as the filter tests them against the fragment: red
    // where another object's texel is among them, yellow at a crease (vertex normals apart),
    // cyan at a depth step off the tangent plane; elsewhere the object's colour, dimmed.
    let id = textureLoad(source, c, 0);
    if (id.x == 0xffffffffu) {
        return to_output(vec3<f32>(0.0));
    }
    let nv = unpack_normal(id.y);
    let p = source_position(c, textureLoad(source_depth, c, 0));
    let tolerance = debug.params.z * length(p) + debug.params.w;
    let size = vec2<i32>(debug.source_size.xy);
    let uv = frag.xy * debug.source_size.xy * debug.output_size.zw - 0.5;
    let base = vec2<i32>(floor(uv));
    var foreign = false;
    var crease = false;
    var stepped = false;
    for (var k = 0; k < 4; k = k + 1) {
        let t = clamp(base + vec2<i32>(k & 1, k >> 1u), vec2<i32>(0), size - 1);
        let other = textureLoad(source, t, 0);
        if (other.x != id.x) {
            foreign = true;
        } else if (dot(unpack_normal(other.y), nv) < debug.params.y) {
            crease = true;
        } else {
            let pt = source_position(t, textureLoad(source_depth, t, 0));
            if (abs(dot(pt - p, nv)) > tolerance) {
                stepped = true;
            }
        }
    }
    if (foreign) {
        return to_output(vec3<f32>(1.0, 0.0, 0.0));
    }
    if (crease) {
        return to_output(vec3<f32>(1.0, 1.0, 0.0));
    }
    if (stepped) {
        return to_output(vec3<f32>(0.0, 1.0, 1.0));
    }
    return to_output(id_color(id.x) * 0.3);
#endif
#ifdef VIEW_FLOAT
    let t = textureLoad(source, c, 0);
#ifdef VIEW_EXPONENT_ALPHA
    // The exponent s, log-scaled: black at 0, white at 2048.
    return to_output(vec3<f32>(log2(1.0 + max(t.w, 0.0)) / 11.0));
#endif
#ifdef VIEW_EXPONENT_RED
    return to_output(vec3<f32>(log2(1.0 + max(t.x, 0.0)) / 11.0));
#endif
#ifdef VIEW_RGB
    return to_output(t.rgb);
#endif
#ifdef VIEW_HEAT_COUNT
    return to_output(heat_color(u32(round(max(t.x, 0.0))), HEATMAP_FULL, 0xffffffffu));
#endif
#endif
}
#endif
