// Local shading: a port of lumivol-cpu's shading.rs (Blinn-Phong from the gradient), with the
// same function names and `// Step N:` comments.

// x^p by repeated squaring when p is a whole number up to 256, else pow.
fn pow_shininess(x: f32, p: f32) -> f32 {
    if p >= 0.0 && p <= 256.0 && fract(p) == 0.0 {
        var base = x;
        var e = u32(p);
        var acc = 1.0;
        while e > 0u {
            if (e & 1u) == 1u {
                acc *= base;
            }
            base *= base;
            e = e >> 1u;
        }
        return acc;
    }
    return pow(x, p);
}

// The two lighting terms of a normal: the Lambert term d = max(n·l, 0) and the highlight
// s = k_s·max(n·h, 0)^p (0 where d = 0), with h Blinn's half vector; two-sided. A vanishing
// normal gives (1, 0): lit head-on, no highlight.
fn terms(normal: vec3<f32>, to_light: vec3<f32>, to_eye: vec3<f32>) -> vec2<f32> {
    let m = frame.material; // ambient, diffuse, specular, shininess
    let len2 = dot(normal, normal);
    if len2 <= 0.0 {
        return vec2<f32>(1.0, 0.0);
    }
    var n = normal * (1.0 / sqrt(len2));
    // Step 1: face the viewer.
    if dot(n, to_eye) < 0.0 {
        n = -n;
    }
    // Step 2: Lambert term.
    let d = max(dot(n, to_light), 0.0);
    // Step 3: Blinn's half vector for the highlight.
    var s = 0.0;
    if d > 0.0 && m.z > 0.0 {
        // normalize_or_zero
        let hv = to_light + to_eye;
        let hl2 = dot(hv, hv);
        var h = vec3<f32>(0.0);
        if hl2 > 0.0 {
            h = hv * (1.0 / sqrt(hl2));
        }
        s = m.z * pow_shininess(max(dot(n, h), 0.0), m.w);
    }
    return vec2<f32>(d, s);
}

// Applies the pipeline's model to the lighting terms (d, s) of terms, I = illum.x (as
// shading.rs's combine):
// - Phong: c_rgb·(k_a + k_d·d) + α·s
// - Lao (and Vicinity): c_rgb·I;  LaoDiffuse (and VicinityDiffuse): c_rgb·I·(k_a + k_d·d)
// - LaoPhong: c_rgb·(k_a·I + k_d·d) + α·s
// - Dao: c_rgb ⊙ I_rgb (Ropinski et al. 2008)
// - Glp: c_rgb ⊙ (k_a·I_a + k_d·L_rgb), I_a = illum.x, L_rgb = illum.yzw (Hernell et al. 2008)
fn combine(c: vec4<f32>, illum: vec4<f32>, d: f32, s: f32) -> vec4<f32> {
    let m = frame.material;
    let ao = illum.x;
    if SHADING == SHADING_DAO {
        return vec4<f32>(c.xyz * illum.xyz, c.w);
    }
    if SHADING == SHADING_GLP {
        return vec4<f32>(c.xyz * (m.x * ao + m.y * illum.yzw), c.w);
    }
    var k = m.x + m.y * d;
    var sp = s;
    if SHADING == SHADING_LAO {
        k = ao;
        sp = 0.0;
    } else if SHADING == SHADING_LAO_DIFFUSE {
        k = ao * (m.x + m.y * d);
        sp = 0.0;
    } else if SHADING == SHADING_LAO_PHONG {
        k = m.x * ao + m.y * d;
    }
    return vec4<f32>(c.xyz * k + c.w * sp, c.w);
}
