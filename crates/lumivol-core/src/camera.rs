//! Cameras: perspective and orthographic, placed by VTK's orbit convention.
//!
//! `Camera::orbit` puts the eye at `c + d·(sin az·cos el, −cos az·cos el, sin el)` around the
//! centre `c` with view-up +z (world LPS: +z is superior, so a head stands upright; at az = 0
//! the eye is anterior, so the patient's left is on the image's right). Angles in degrees,
//! distances in world units (millimetres for medical data).

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Perspective or orthographic projection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "kind")]
pub enum Projection {
    /// Pinhole with a vertical field of view `fov_y_deg`.
    Perspective,
    /// Parallel rays; `height` is the world height of the view.
    Orthographic {
        /// World height of the view.
        height: f64,
    },
}

/// A camera: eye, target, view-up, vertical field of view, projection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Eye position (world).
    pub eye: DVec3,
    /// Point looked at (world).
    pub center: DVec3,
    /// View-up direction (world).
    pub up: DVec3,
    /// Vertical field of view in degrees (perspective).
    pub fov_y_deg: f64,
    /// The projection.
    pub projection: Projection,
}

/// A ray: origin and unit direction, in world space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Origin.
    pub origin: DVec3,
    /// Unit direction.
    pub dir: DVec3,
}

/// Where the camera is, VTK style (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Orbit {
    /// Azimuth in degrees.
    pub azimuth: f64,
    /// Elevation in degrees.
    pub elevation: f64,
    /// Eye distance from the centre in world units; `None` = the volume fits the view.
    pub distance: Option<f64>,
    /// Vertical field of view in degrees.
    pub fov_y_deg: f64,
    /// Orthographic instead of perspective.
    pub orthographic: bool,
}

impl Default for Orbit {
    fn default() -> Self {
        Orbit { azimuth: 30.0, elevation: 20.0, distance: None, fov_y_deg: 30.0, orthographic: false }
    }
}

impl Camera {
    /// The camera of `orbit` around a bounding sphere (`center`, `radius`), for an image of
    /// `aspect` = width / height. The default distance makes the sphere fit the narrower field
    /// of view: `d = r / sin(fov/2)`.
    pub fn orbit(orbit: &Orbit, center: DVec3, radius: f64, aspect: f64) -> Camera {
        let (az, el) = (orbit.azimuth.to_radians(), orbit.elevation.to_radians());
        let dir = DVec3::new(az.sin() * el.cos(), -az.cos() * el.cos(), el.sin());
        let half_v = (orbit.fov_y_deg.to_radians() * 0.5).clamp(1e-4, 1.5);
        let half_h = (half_v.tan() * aspect.max(1e-6)).atan();
        let half = half_v.min(half_h);
        let d = orbit.distance.unwrap_or(radius / half.sin());
        // Looking straight down the view-up, pick another up so the basis stays defined.
        let up = if dir.cross(DVec3::Z).length() < 1e-9 { DVec3::Y } else { DVec3::Z };
        let projection = if orbit.orthographic {
            Projection::Orthographic { height: 2.0 * radius / (aspect.min(1.0)) }
        } else {
            Projection::Perspective
        };
        Camera { eye: center + dir * d, center, up, fov_y_deg: orbit.fov_y_deg, projection }
    }

    /// The orthonormal basis (right, up, forward).
    pub fn basis(&self) -> (DVec3, DVec3, DVec3) {
        let f = (self.center - self.eye).normalize_or(DVec3::Y);
        let r = f.cross(self.up).normalize_or(DVec3::X);
        let u = r.cross(f);
        (r, u, f)
    }

    /// The ray through the centre of pixel (`px`, `py`) of a `w`×`h` image, row 0 at the top.
    pub fn ray(&self, px: f64, py: f64, w: usize, h: usize) -> Ray {
        self.rays(w, h).ray(px, py)
    }

    /// A generator of the rays of a `w`×`h` image, with the basis computed once.
    pub fn rays(&self, w: usize, h: usize) -> RayGen {
        let (r, u, f) = self.basis();
        let aspect = w as f64 / h as f64;
        let (half_w, half_h, ortho) = match self.projection {
            Projection::Perspective => {
                let t = (self.fov_y_deg.to_radians() * 0.5).tan();
                (t * aspect, t, false)
            }
            Projection::Orthographic { height } => (height * 0.5 * aspect, height * 0.5, true),
        };
        RayGen {
            eye: self.eye,
            right: r * half_w,
            up: u * half_h,
            forward: f,
            w: w as f64,
            h: h as f64,
            ortho,
        }
    }
}

/// The rays of one image: `dir = f + sx·R + sy·U` (perspective) with (sx, sy) the pixel
/// centre in normalised device coordinates, or parallel rays from `eye + sx·R + sy·U`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayGen {
    /// Eye.
    pub eye: DVec3,
    /// Right vector scaled to the half-width of the view (at unit distance for perspective).
    pub right: DVec3,
    /// Up vector scaled to the half-height.
    pub up: DVec3,
    /// Unit forward vector.
    pub forward: DVec3,
    w: f64,
    h: f64,
    ortho: bool,
}

impl RayGen {
    /// True for an orthographic camera (rays parallel to `forward` from the image plane),
    /// false for a perspective one (rays from `eye`).
    pub fn is_orthographic(&self) -> bool {
        self.ortho
    }

    /// The (fractional) pixel position `(px, py)` whose ray [`RayGen::ray`]`(px, py)` passes
    /// through world point `x`, or `None` for a perspective camera when `x` is not in front of
    /// the eye: the inverse of [`RayGen::ray`], for screen-space bounds.
    pub fn pixel_of(&self, x: DVec3) -> Option<(f64, f64)> {
        let v = x - self.eye;
        let (sx, sy) = if self.ortho {
            (v.dot(self.right) / self.right.length_squared(), v.dot(self.up) / self.up.length_squared())
        } else {
            let z = v.dot(self.forward);
            if z <= 0.0 {
                return None;
            }
            (
                v.dot(self.right) / (z * self.right.length_squared()),
                v.dot(self.up) / (z * self.up.length_squared()),
            )
        };
        Some(((sx + 1.0) * 0.5 * self.w - 0.5, (1.0 - sy) * 0.5 * self.h - 0.5))
    }

    /// The ray through the centre of pixel (`px`, `py`), row 0 at the top.
    #[inline]
    pub fn ray(&self, px: f64, py: f64) -> Ray {
        let sx = ((px + 0.5) / self.w) * 2.0 - 1.0;
        let sy = 1.0 - ((py + 0.5) / self.h) * 2.0;
        if self.ortho {
            Ray { origin: self.eye + self.right * sx + self.up * sy, dir: self.forward }
        } else {
            Ray { origin: self.eye, dir: (self.forward + self.right * sx + self.up * sy).normalize() }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `pixel_of` inverts `ray`: the point at distance 7 along the ray of a pixel maps back to
    /// that pixel, perspective and orthographic; a point behind the eye has no pixel.
    #[test]
    fn pixel_of_inverts_ray() {
        for orthographic in [false, true] {
            let o = Orbit {
                azimuth: 30.0,
                elevation: 20.0,
                distance: Some(10.0),
                orthographic,
                ..Default::default()
            };
            let c = Camera::orbit(&o, DVec3::new(1.0, 2.0, 3.0), 2.0, 1.5);
            let g = c.rays(60, 40);
            for (px, py) in [(0.0, 0.0), (59.0, 39.0), (12.5, 30.25)] {
                let r = g.ray(px, py);
                let (qx, qy) = g.pixel_of(r.origin + r.dir * 7.0).unwrap();
                assert!((qx - px).abs() < 1e-9 && (qy - py).abs() < 1e-9, "{px},{py} -> {qx},{qy}");
            }
            if !orthographic {
                assert!(g.pixel_of(c.eye - g.forward).is_none());
            }
        }
    }

    #[test]
    fn vtk_orbit_convention() {
        let o = Orbit { azimuth: 0.0, elevation: 0.0, distance: Some(10.0), ..Default::default() };
        let c = Camera::orbit(&o, DVec3::ZERO, 1.0, 1.0);
        assert!((c.eye - DVec3::new(0.0, -10.0, 0.0)).length() < 1e-12);
        let o = Orbit { azimuth: 90.0, elevation: 0.0, distance: Some(10.0), ..Default::default() };
        let c = Camera::orbit(&o, DVec3::ZERO, 1.0, 1.0);
        assert!((c.eye - DVec3::new(10.0, 0.0, 0.0)).length() < 1e-9);
        let o = Orbit { azimuth: 0.0, elevation: 90.0, distance: Some(10.0), ..Default::default() };
        let c = Camera::orbit(&o, DVec3::ZERO, 1.0, 1.0);
        assert!((c.eye - DVec3::new(0.0, 0.0, 10.0)).length() < 1e-9);
        let (r, u, _) = c.basis();
        assert!(r.is_finite() && u.is_finite());
    }

    #[test]
    fn default_distance_fits_the_sphere() {
        let o = Orbit { fov_y_deg: 60.0, ..Default::default() };
        let c = Camera::orbit(&o, DVec3::ZERO, 1.0, 1.0);
        assert!(((c.eye.length()) - 2.0).abs() < 1e-9);
        // The ray through the top edge of the image grazes the sphere.
        let top = c.ray(0.0, -0.5, 1, 1);
        let closest = (top.origin + top.dir * (-top.origin).dot(top.dir)).length();
        assert!((closest - 1.0).abs() < 1e-9, "{closest}");
    }

    #[test]
    fn image_right_is_patient_left_from_the_front() {
        let o = Orbit { azimuth: 0.0, elevation: 0.0, distance: Some(10.0), ..Default::default() };
        let c = Camera::orbit(&o, DVec3::ZERO, 1.0, 1.0);
        let (r, u, _) = c.basis();
        assert!((r - DVec3::X).length() < 1e-12, "right {r}");
        assert!((u - DVec3::Z).length() < 1e-12);
    }
}
