// The light grid of the tiled and clustered techniques (runtime/src/renderer/light_grid.rs):
// the grid uniform, the view-space geometry of a screen tile and of a depth slice, the
// conservative light-versus-volume tests (point lights as spheres, spot lights as their cone
// clipped to the radius) and the per-frame counters; the heat-map colour is heat.inc.wgsl's.
// Needs lighting.inc.wgsl (Light) before it.
//
// Defines: GRID_NO_SPOTS leaves the spot cone test out (for a frame without spot lights).
//
// Conventions: a light with radius 0 (no finite radius) and a directional light reach
// everything; they are never culled here and go in the frame's global list instead.

#include "heat.inc.wgsl"

// GpuLightGrid in light_grid.rs.
struct LightGrid {
    view_from_clip: mat4x4<f32>, // clip → view space (the view looks down −z)
    view: mat4x4<f32>,           // eye-relative world → view (rotation)
    size: vec4<f32>,             // output w, h, 1/w, 1/h
    tiles: vec4<u32>,            // tile size in pixels, tiles across, tiles down, depth slices
    slicing: vec4<f32>,          // first slice's near distance, last slice's far distance, log(far/near), near plane
    params: vec4<u32>,           // frame light count, cluster budget, debug view, global light count
}

@group(2) @binding(1) var<uniform> grid: LightGrid;

// GpuGridCounters in light_grid.rs: what the cull and shading passes count per frame.
struct GridCounters {
    assigned: atomic<u32>,      // Σ lights per tile or cluster (after the budget)
    max_assigned: atomic<u32>,  // most lights in one tile or cluster (before the budget)
    overflow: atomic<u32>,      // lights dropped by a full tile or cluster
    evaluations: atomic<u32>,   // Σ lights evaluated per shaded fragment
    fragments: atomic<u32>,     // fragments shaded
    occupied: atomic<u32>,      // tiles or clusters with at least one light
    pad0: u32,
    pad1: u32,
}

// Most lights a frame's tile masks can hold (bits of workgroup memory per tile); lights with
// a higher index are counted as overflow.
const GRID_MAX_LIGHTS: u32 = 8192u;
const GRID_MASK_WORDS: u32 = 256u;

// Debug views (DebugView in light_grid.rs).
const DEBUG_NONE: u32 = 0u;
const DEBUG_LIGHT_HEATMAP: u32 = 1u;

// True for a light that reaches everything (directional, or no finite radius): the global list.
fn light_is_global(l: Light) -> bool {
    return l.kind == LIGHT_DIRECTIONAL || l.radius <= 0.0;
}

// The view-space point of framebuffer pixel position `px` at reversed-Z `depth`.
fn grid_unproject(px: vec2<f32>, depth: f32) -> vec3<f32> {
    let ndc = vec2<f32>(px.x * grid.size.z * 2.0 - 1.0, 1.0 - px.y * grid.size.w * 2.0);
    let h = grid.view_from_clip * vec4<f32>(ndc, depth, 1.0);
    return h.xyz / max(h.w, 1e-30);
}

// The view-space line through pixel position `px` (perspective: through the eye; orthographic:
// parallel to the view), as two points: at the near plane and at depth 0.5.
struct GridLine {
    a: vec3<f32>,
    b: vec3<f32>,
}

fn grid_line(px: vec2<f32>) -> GridLine {
    return GridLine(grid_unproject(px, 1.0), grid_unproject(px, 0.5));
}

// The point of `line` at view distance `z` (view-space z = −z).
fn line_at(line: GridLine, z: f32) -> vec3<f32> {
    let dz = line.b.z - line.a.z;
    let t = select(0.0, (-z - line.a.z) / dz, abs(dz) > 1e-30);
    return line.a + (line.b - line.a) * t;
}

// The view-space distance of reversed-Z `depth` at pixel position `px`.
fn view_distance(px: vec2<f32>, depth: f32) -> f32 {
    return -grid_unproject(px, depth).z;
}

// The lines through the four corners of the screen rectangle [p0, p1] (pixels): top left,
// top right, bottom left, bottom right.
struct TileLines {
    c00: GridLine,
    c10: GridLine,
    c01: GridLine,
    c11: GridLine,
}

fn tile_lines(p0: vec2<f32>, p1: vec2<f32>) -> TileLines {
    return TileLines(
        grid_line(p0),
        grid_line(vec2<f32>(p1.x, p0.y)),
        grid_line(vec2<f32>(p0.x, p1.y)),
        grid_line(p1),
    );
}

// A view-space box.
struct Aabb {
    lo: vec3<f32>,
    hi: vec3<f32>,
}

// The view-space box of a tile (its corner lines) between view distances z0 < z1.
fn tile_aabb(t: TileLines, z0: f32, z1: f32) -> Aabb {
    var lo = min(min(line_at(t.c00, z0), line_at(t.c00, z1)), min(line_at(t.c10, z0), line_at(t.c10, z1)));
    var hi = max(max(line_at(t.c00, z0), line_at(t.c00, z1)), max(line_at(t.c10, z0), line_at(t.c10, z1)));
    lo = min(lo, min(min(line_at(t.c01, z0), line_at(t.c01, z1)), min(line_at(t.c11, z0), line_at(t.c11, z1))));
    hi = max(hi, max(max(line_at(t.c01, z0), line_at(t.c01, z1)), max(line_at(t.c11, z0), line_at(t.c11, z1))));
    return Aabb(lo, hi);
}

// The four side planes of a tile (xyz: unit normal pointing inside, w: offset; inside where
// dot(n, p) + w ≥ 0), in view space.
struct TilePlanes {
    p: array<vec4<f32>, 4>,
}

fn plane_through(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, inside: vec3<f32>) -> vec4<f32> {
    var n = safe_normalize(cross(b - a, c - a), vec3<f32>(0.0));
    if (dot(n, inside - a) < 0.0) {
        n = -n;
    }
    return vec4<f32>(n, -dot(n, a));
}

fn tile_planes(t: TileLines) -> TilePlanes {
    // A point inside the tile's frustum: the mean of the corners at depth 0.5.
    let centre = (t.c00.b + t.c10.b + t.c01.b + t.c11.b) * 0.25;
    var out: TilePlanes;
    out.p[0] = plane_through(t.c00.a, t.c00.b, t.c01.a, centre); // left
    out.p[1] = plane_through(t.c10.a, t.c10.b, t.c11.a, centre); // right
    out.p[2] = plane_through(t.c00.a, t.c00.b, t.c10.a, centre); // top
    out.p[3] = plane_through(t.c01.a, t.c01.b, t.c11.a, centre); // bottom
    return out;
}

// Relative slack of every test: a light is kept when it comes within this fraction of its
// radius of a volume (f32 rounding of the planes must never drop a lit pixel).
const GRID_SLACK: f32 = 1e-3;

fn sphere_outside_planes(c: vec3<f32>, r: f32, t: TilePlanes) -> bool {
    // Unrolled: a dynamically indexed array is slow on lavapipe.
    return dot(t.p[0].xyz, c) + t.p[0].w < -r
        || dot(t.p[1].xyz, c) + t.p[1].w < -r
        || dot(t.p[2].xyz, c) + t.p[2].w < -r
        || dot(t.p[3].xyz, c) + t.p[3].w < -r;
}

fn sphere_touches_aabb(c: vec3<f32>, r: f32, b: Aabb) -> bool {
    let q = clamp(c, b.lo, b.hi);
    let d = c - q;
    return dot(d, d) <= r * r;
}

// True when the cone (apex, unit axis, cos and sin of its half angle ≤ 90°) clipped to the
// ball of radius r lies entirely on the negative side of the plane dot(n, p) + w ≥ 0 (n unit):
// its highest point along n is apex + r·u with u the cone direction closest to n (or the
// apex, when every direction points away).
fn cone_outside_plane(apex: vec3<f32>, axis: vec3<f32>, cos_t: f32, sin_t: f32, r: f32, n: vec3<f32>, w: f32) -> bool {
    let cos_phi = clamp(dot(axis, n), -1.0, 1.0);
    let sin_phi = sqrt(max(1.0 - cos_phi * cos_phi, 0.0));
    let highest = select(cos_phi * cos_t + sin_phi * sin_t, 1.0, cos_phi >= cos_t);
    return dot(n, apex) + w + max(0.0, r * highest) < -r * GRID_SLACK;
}

// The cone clipped to its radius against a view-space box: it misses when it lies outside one
// of the box's six face planes, or when it misses the box's bounding sphere (Wronski, "Cull
// that cone"). Both are necessary conditions of an intersection, so the test is conservative.
fn cone_touches_aabb(apex: vec3<f32>, axis: vec3<f32>, cos_t: f32, r: f32, b: Aabb) -> bool {
    let sin_t = sqrt(max(1.0 - cos_t * cos_t, 0.0));
    if (cone_outside_plane(apex, axis, cos_t, sin_t, r, vec3<f32>(1.0, 0.0, 0.0), -b.lo.x)
        || cone_outside_plane(apex, axis, cos_t, sin_t, r, vec3<f32>(-1.0, 0.0, 0.0), b.hi.x)
        || cone_outside_plane(apex, axis, cos_t, sin_t, r, vec3<f32>(0.0, 1.0, 0.0), -b.lo.y)
        || cone_outside_plane(apex, axis, cos_t, sin_t, r, vec3<f32>(0.0, -1.0, 0.0), b.hi.y)
        || cone_outside_plane(apex, axis, cos_t, sin_t, r, vec3<f32>(0.0, 0.0, 1.0), -b.lo.z)
        || cone_outside_plane(apex, axis, cos_t, sin_t, r, vec3<f32>(0.0, 0.0, -1.0), b.hi.z)) {
        return false;
    }
    let centre = (b.lo + b.hi) * 0.5;
    let radius = length(b.hi - b.lo) * 0.5 + r * GRID_SLACK;
    let v = centre - apex;
    let along = dot(v, axis);
    let across = sqrt(max(dot(v, v) - along * along, 0.0));
    let closest = cos_t * across - along * sin_t;
    return !(closest > radius || along > radius + r || along < -radius);
}

// The light in view space.
fn light_view_position(l: Light) -> vec3<f32> {
    return (grid.view * vec4<f32>(l.position, 0.0)).xyz;
}

// True when a local light (not global) can reach the view-space box: its sphere touches the
// box and, for a spot light of half angle ≤ 90°, its cone clipped to the radius does too.
fn light_touches_aabb(l: Light, b: Aabb) -> bool {
    let c = light_view_position(l);
    let r = l.radius * (1.0 + GRID_SLACK);
    if (!sphere_touches_aabb(c, r, b)) {
        return false;
    }
#ifndef GRID_NO_SPOTS
    if (l.kind == LIGHT_SPOT && l.spot.x > 0.0) {
        let axis = safe_normalize((grid.view * vec4<f32>(l.direction, 0.0)).xyz, vec3<f32>(0.0, 0.0, -1.0));
        return cone_touches_aabb(c, axis, min(l.spot.x, 1.0), l.radius, b);
    }
#endif
    return true;
}

// The first test of a local light against a tile, on its view-space bounding sphere
// (light_bounds in light_grid.rs: xyz centre, w radius): outside a side plane, or beyond the
// view distances [z0, z1].
fn bounds_outside_tile(b: vec4<f32>, planes: TilePlanes, z0: f32, z1: f32) -> bool {
    let r = b.w * (1.0 + GRID_SLACK);
    let z = -b.z;
    return z + r < z0 || z - r > z1 || sphere_outside_planes(b.xyz, r, planes);
}


// The view distance where depth slice k (0 ..= slices) begins: exponential from the near
// distance to the far one; the last slice ends a little past the far distance.
fn slice_start(k: u32) -> f32 {
    let slices = max(grid.tiles.w, 1u);
    if (k >= slices) {
        return grid.slicing.y * (1.0 + GRID_SLACK);
    }
    return grid.slicing.x * exp(grid.slicing.z * f32(k) / f32(slices));
}

// The depth slice of view distance z.
fn slice_of(z: f32) -> u32 {
    let slices = max(grid.tiles.w, 1u);
    let t = log(max(z, grid.slicing.x) / grid.slicing.x) / max(grid.slicing.z, 1e-30);
    return min(u32(max(t * f32(slices), 0.0)), slices - 1u);
}

// The cluster of the fragment at framebuffer position `frag` with eye-relative position `p`.
fn cluster_of(frag: vec2<f32>, p: vec3<f32>) -> u32 {
    let tile = vec2<u32>(max(frag, vec2<f32>(0.0))) / max(grid.tiles.x, 1u);
    let tx = min(tile.x, grid.tiles.y - 1u);
    let ty = min(tile.y, grid.tiles.z - 1u);
    let z = -(grid.view * vec4<f32>(p, 0.0)).z;
    return (slice_of(z) * grid.tiles.z + ty) * grid.tiles.y + tx;
}
