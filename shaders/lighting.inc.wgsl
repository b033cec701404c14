// The lighting of docs/SHADING.md, shared by every renderer. Nothing here may produce NaN or
// infinity: zero-length vectors, s = 0, a light on the surface and an eye on a light all give
// finite results. The float64 reference (testkit/src/reference.rs) mirrors these functions
// guard for guard.
//
// Needs from the prelude: LIGHT_AMBIENT, LIGHT_DIRECTIONAL, LIGHT_POINT, LIGHT_SPOT.
// Defines: POINT_LIGHTS, SPOT_LIGHTS, DIRECTIONAL_LIGHTS select the kinds compiled in.

// A light, eye-relative (GpuLight in runtime/src/scene.rs).
struct Light {
    position: vec3<f32>,
    kind: u32,
    direction: vec3<f32>,   // unit, the way the light shines
    radius: f32,            // 0 = unbounded (no window)
    color: vec3<f32>,
    falloff_exponent: f32,
    attenuation: vec4<f32>, // kc, kl, kq, -
    spot: vec4<f32>,        // cos_outer, cos_inner, 1 − cos_outer, 1 − cos_inner
}

// The two sums of docs/SHADING.md's equation, kept apart so deferred lighting can store them:
// diffuse = Σ spot·att·col·max(N·L, 0), specular = Σ spot·att·col·[N·L > 0]·max(N·H, 0)^s.
struct LightSum {
    diffuse: vec3<f32>,
    specular: vec3<f32>,
}

// v / |v|, or `fallback` when v is (nearly) zero.
fn safe_normalize(v: vec3<f32>, fallback: vec3<f32>) -> vec3<f32> {
    let l2 = dot(v, v);
    if (l2 > 1e-20) {
        return v * inverseSqrt(l2);
    }
    return fallback;
}

// x^e with 0^0 = 1 and x ≤ 0 → 0 (e > 0); e ≤ 0 is taken as 0.
fn safe_pow(x: f32, e: f32) -> f32 {
    if (e <= 0.0) {
        return 1.0;
    }
    if (x <= 0.0) {
        return 0.0;
    }
    return pow(x, e);
}

// win(d, r) = clamp(1 − (d/r)⁴, 0, 1)²; 1 for an unbounded light (r = 0).
fn light_window(d: f32, r: f32) -> f32 {
    if (r <= 0.0) {
        return 1.0;
    }
    let q = d / r;
    let q2 = q * q;
    let w = clamp(1.0 - q2 * q2, 0.0, 1.0);
    return w * w;
}

// att(d) = win(d, r) / (kc + kl·d' + kq·d'²), d' = max(d, 0.01 m). A denominator that is not
// positive (all coefficients 0) is taken as 1e-6.
fn light_attenuation(d: f32, k: vec3<f32>, r: f32) -> f32 {
    let dp = max(d, 0.01);
    let den = k.x + k.y * dp + k.z * dp * dp;
    return light_window(d, r) / max(den, 1e-6);
}

// 1 − dot(−L, D) for unit L and D, as |−L − D|²/2: accurate where the dot product is near 1
// (docs/SHADING.md, "Spot lights").
fn spot_versine(l: vec3<f32>, d: vec3<f32>) -> f32 {
    let w = -l - d;
    return 0.5 * dot(w, w);
}

// smoothstep(cos_o, cos_i, x) · x^exponent, x = dot(−L, D), evaluated on 1 − cos so that cones
// down to 0.001° keep their edges in f32: with u = 1 − x, a_o = 1 − cos_o and a_i = 1 − cos_i
// (from half-angle sines on the CPU), the smoothstep's t is (a_o − u) / (a_o − a_i). A
// zero-width cone (a_o ≤ a_i) is a step at a_o.
fn spot_factor(u: f32, vers_outer: f32, vers_inner: f32, exponent: f32) -> f32 {
    var s: f32;
    if (vers_outer - vers_inner > 0.0) {
        let t = clamp((vers_outer - u) / (vers_outer - vers_inner), 0.0, 1.0);
        s = t * t * (3.0 - 2.0 * t);
    } else {
        s = select(0.0, 1.0, u <= vers_outer);
    }
    return s * safe_pow(1.0 - u, exponent);
}

// The specular gate [N·L > 0] compares with this instead of 0: a light lying on the surface
// has N·L = 0 there, and rounding of positions and stored normals (up to about 2e-5 in a
// 16-bit octahedral G-buffer) must not switch a full-strength specular term on
// (docs/SHADING.md, "Finite results").
const SPECULAR_GATE: f32 = 1e-4;

// One light's terms at p (eye-relative) with unit normal n, unit view vector v, exponent s.
fn light_terms(light: Light, p: vec3<f32>, n: vec3<f32>, v: vec3<f32>, s: f32) -> LightSum {
    var out = LightSum(vec3<f32>(0.0), vec3<f32>(0.0));
    var l = vec3<f32>(0.0, 1.0, 0.0);
    var scale = 0.0;
    switch light.kind {
#ifdef DIRECTIONAL_LIGHTS
        case LIGHT_DIRECTIONAL: {
            l = safe_normalize(-light.direction, n);
            scale = 1.0;
        }
#endif
#ifdef POINT_LIGHTS
        case LIGHT_POINT: {
            let to_light = light.position - p;
            let d = length(to_light);
            l = safe_normalize(to_light, n);
            scale = light_attenuation(d, light.attenuation.xyz, light.radius);
        }
#endif
#ifdef SPOT_LIGHTS
        case LIGHT_SPOT: {
            let to_light = light.position - p;
            let d = length(to_light);
            l = safe_normalize(to_light, n);
            scale = light_attenuation(d, light.attenuation.xyz, light.radius)
                * spot_factor(spot_versine(l, light.direction), light.spot.z, light.spot.w,
                              light.falloff_exponent);
        }
#endif
        default: {
            return out;
        }
    }
    let ndl = dot(n, l);
    let c = light.color * scale;
    out.diffuse = c * max(ndl, 0.0);
    if (ndl > SPECULAR_GATE) {
        let h = safe_normalize(l + v, n);
        out.specular = c * safe_pow(max(dot(n, h), 0.0), s);
    }
    return out;
}

// docs/SHADING.md's equation from the two sums: c = e + c_amb ⊗ m_d + m_d ⊗ D + m_s ⊗ S.
fn shade(e: vec3<f32>, ambient: vec3<f32>, m_d: vec3<f32>, m_s: vec3<f32>, sum: LightSum) -> vec3<f32> {
    return e + ambient * m_d + m_d * sum.diffuse + m_s * sum.specular;
}
