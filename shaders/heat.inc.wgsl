// The heat-map colour every lights-per-pixel view shares: the light grid's tiles and clusters
// (light_grid.inc.wgsl) and the debug views' per-object and light-volume counts (debug.wgsl).

// The heat-map colour of `n` lights: black for none, then blue → green → yellow → red up to
// `full` lights; magenta beyond the budget (an overflow).
fn heat_color(n: u32, full: u32, budget: u32) -> vec3<f32> {
    if (n > budget) {
        return vec3<f32>(1.0, 0.0, 1.0);
    }
    if (n == 0u) {
        return vec3<f32>(0.0);
    }
    let t = clamp(f32(n) / f32(max(full, 1u)), 0.0, 1.0);
    var stops = array<vec3<f32>, 4>(
        vec3<f32>(0.0, 0.0, 1.0), vec3<f32>(0.0, 1.0, 0.0),
        vec3<f32>(1.0, 1.0, 0.0), vec3<f32>(1.0, 0.0, 0.0),
    );
    let x = t * 3.0;
    let i = min(u32(x), 2u);
    return mix(stops[i], stops[i + 1u], x - f32(i));
}

// Lights at which the heat map reaches red (HEATMAP_FULL in light_grid.rs).
const HEATMAP_FULL: u32 = 32u;
