//! Local shading: Blinn-Phong from the gradient (TECHNIQUES.md §0, "diffuse surface shading").

use glam::{Vec3, Vec4};
use lumivol_core::render::{Material, Shading};

/// Shades a premultiplied sample `c = [α·r, α·g, α·b, α]` with Blinn-Phong:
/// `rgb = c_rgb·(k_a + k_d·max(n·l, 0)) + α·k_s·max(n·h, 0)^p`, white specular.
///
/// `normal` is the world gradient (any length; flipped to face the viewer, so both sides of a
/// surface are lit); `to_light` and `to_eye` are unit vectors. Where the gradient vanishes
/// (`normal` = 0, a homogeneous region) the sample is lit as if it faced the light, without
/// highlight.
#[inline(always)]
pub fn blinn_phong(c: [f32; 4], normal: Vec3, to_light: Vec3, to_eye: Vec3, m: &Material) -> [f32; 4] {
    shade(c, Shading::Phong, [1.0; 4], normal, to_light, to_eye, m)
}

/// Shades `c` with the model `shading`, `illum` the illumination volume's channels at the
/// sample ([`crate::sample::IllumSampler::sample`]; ignored by the models that do not use it).
#[inline(always)]
pub fn shade(
    c: [f32; 4],
    shading: Shading,
    illum: [f32; 4],
    normal: Vec3,
    to_light: Vec3,
    to_eye: Vec3,
    m: &Material,
) -> [f32; 4] {
    let (d, s) = terms(normal, to_light, to_eye, m);
    combine(c, shading, illum, d, s, m)
}

/// The two lighting terms of a normal: the Lambert term `d = max(n·l, 0)` and the highlight
/// `s = k_s·max(n·h, 0)^p` (0 where `d` = 0), with `h` Blinn's half vector. A vanishing
/// normal gives `(1, 0)`: lit head-on, no highlight.
#[inline(always)]
pub fn terms(normal: Vec3, to_light: Vec3, to_eye: Vec3, m: &Material) -> (f32, f32) {
    let len2 = normal.length_squared();
    if len2 <= 0.0 {
        return (1.0, 0.0);
    }
    let mut n = normal * len2.sqrt().recip();
    // Step 1: face the viewer.
    if n.dot(to_eye) < 0.0 {
        n = -n;
    }
    // Step 2: Lambert term.
    let d = n.dot(to_light).max(0.0);
    // Step 3: Blinn's half vector for the highlight.
    let s = if d > 0.0 && m.specular > 0.0 {
        let h = (to_light + to_eye).normalize_or_zero();
        m.specular * pow_shininess(n.dot(h).max(0.0), m.shininess)
    } else {
        0.0
    };
    (d, s)
}

/// Applies the model to the lighting terms `(d, s)` of [`terms`], `I = illum[0]`:
/// - Phong: `c_rgb·(k_a + k_d·d) + α·s`
/// - Lao: `c_rgb·I`
/// - LaoDiffuse: `c_rgb·I·(k_a + k_d·d)`
/// - Vicinity, VicinityDiffuse: as Lao and LaoDiffuse, with the vicinity volume as I
/// - LaoPhong: `c_rgb·(k_a·I + k_d·d) + α·s`
/// - Dao: `c_rgb ⊙ I_rgb`, `I_rgb = illum[0..3]` (Ropinski et al. 2008, ambient light with
///   colour bleeding)
/// - Glp: `c_rgb ⊙ (k_a·I_a + k_d·L_rgb)`, `I_a = illum[0]`, `L_rgb = illum[1..4]` (Hernell
///   et al. 2008, "global + ambient")
#[inline(always)]
pub fn combine(c: [f32; 4], shading: Shading, illum: [f32; 4], d: f32, s: f32, m: &Material) -> [f32; 4] {
    let ao = illum[0];
    let (k, s) = match shading {
        Shading::None => return c,
        Shading::Phong => (m.ambient + m.diffuse * d, s),
        Shading::Lao | Shading::Vicinity => (ao, 0.0),
        Shading::LaoDiffuse | Shading::VicinityDiffuse => (ao * (m.ambient + m.diffuse * d), 0.0),
        Shading::LaoPhong => (m.ambient * ao + m.diffuse * d, s),
        Shading::Dao => return [c[0] * illum[0], c[1] * illum[1], c[2] * illum[2], c[3]],
        Shading::Glp => {
            let k = |l: f32| m.ambient * ao + m.diffuse * l;
            return [c[0] * k(illum[1]), c[1] * k(illum[2]), c[2] * k(illum[3]), c[3]];
        }
    };
    // c·k + α·s on the colour, α kept: in lanes (the same products and sums as per channel).
    let v = Vec4::from_array(c) * k + Vec4::splat(c[3] * s);
    v.with_w(c[3]).to_array()
}

/// `x^p` by repeated squaring when `p` is a whole number up to 256 (the usual case), else
/// `powf`.
#[inline(always)]
fn pow_shininess(x: f32, p: f32) -> f32 {
    if (0.0..=256.0).contains(&p) && p.fract() == 0.0 {
        let (mut base, mut e, mut acc) = (x, p as u32, 1.0f32);
        while e > 0 {
            if e & 1 == 1 {
                acc *= base;
            }
            base *= base;
            e >>= 1;
        }
        acc
    } else {
        x.powf(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambert_and_highlight() {
        let m = Material { ambient: 0.1, diffuse: 0.9, specular: 0.5, shininess: 8.0 };
        let c = [0.5, 0.5, 0.5, 0.5];
        // Facing the light and the eye: full diffuse and full highlight.
        let s = blinn_phong(c, Vec3::Z, Vec3::Z, Vec3::Z, &m);
        assert!((s[0] - (0.5 * 1.0 + 0.5 * 0.5)).abs() < 1e-6);
        // Grazing light: ambient only.
        let s = blinn_phong(c, Vec3::Z, Vec3::X, Vec3::Z, &m);
        assert!((s[0] - 0.05).abs() < 1e-6);
        // A normal facing away is flipped toward the eye.
        let s = blinn_phong(c, -Vec3::Z, Vec3::Z, Vec3::Z, &m);
        assert!((s[0] - 0.75).abs() < 1e-6);
        // No gradient: lit head-on, no highlight.
        let s = blinn_phong(c, Vec3::ZERO, Vec3::Z, Vec3::Z, &m);
        assert!((s[0] - 0.5).abs() < 1e-6 && s[3] == 0.5);
        // LAO models: ambient occlusion scales what it should.
        let s = shade(c, Shading::Lao, [0.5; 4], Vec3::Z, Vec3::Z, Vec3::Z, &m);
        assert!((s[0] - 0.25).abs() < 1e-6 && s[3] == 0.5);
        let s = shade(c, Shading::LaoDiffuse, [0.5; 4], Vec3::Z, Vec3::Z, Vec3::Z, &m);
        assert!((s[0] - 0.5 * 0.5 * (0.1 + 0.9)).abs() < 1e-6, "no highlight, all scaled by I");
        let s = shade(c, Shading::LaoPhong, [0.0; 4], Vec3::Z, Vec3::Z, Vec3::Z, &m);
        assert!((s[0] - (0.5 * 0.9 + 0.5 * 0.5)).abs() < 1e-6, "I = 0 removes the ambient only");
        // DAO: the ambient colour multiplies each channel; the gradient plays no part.
        let s = shade(c, Shading::Dao, [1.0, 0.5, 0.0, 0.0], Vec3::Z, Vec3::X, Vec3::Z, &m);
        assert_eq!(s, [0.5, 0.25, 0.0, 0.5]);
        // Global + ambient: k_a·I_a + k_d·L per channel, no highlight.
        let s = shade(c, Shading::Glp, [0.5, 1.0, 0.0, 2.0], Vec3::Z, Vec3::Z, Vec3::Z, &m);
        let k = |l: f32| 0.1 * 0.5 + 0.9 * l;
        assert!((s[0] - 0.5 * k(1.0)).abs() < 1e-6 && (s[1] - 0.5 * k(0.0)).abs() < 1e-6);
        assert!((s[2] - 0.5 * k(2.0)).abs() < 1e-6 && s[3] == 0.5);
        assert!((pow_shininess(0.9, 16.0) - 0.9f32.powf(16.0)).abs() < 1e-6);
        assert!((pow_shininess(0.9, 2.5) - 0.9f32.powf(2.5)).abs() < 1e-6);
    }
}
