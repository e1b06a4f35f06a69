//! Camera paths for turntables and flights (`lumivol animate`, the viewer's recorder): the
//! camera of every frame, and nothing else, changes along a path, so the illumination volumes
//! (which never depend on the camera, see [`crate::illum::Depends`]) are computed once.

use crate::camera::Orbit;
use crate::scene::ViewCamera;
use crate::{CoreError, Result};

/// Which orbit angle a turntable turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OrbitAxis {
    /// About the world's up axis (z): the usual turntable.
    Azimuth,
    /// Over the top: the elevation turns.
    Elevation,
}

/// A camera path sampled at `frames` frames.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraPath {
    /// A turntable: `start` turned by `degrees` over the frames along `axis`. A full turn
    /// (±360°) leaves out the last frame, which would repeat the first, so the movie loops
    /// without a stutter; any other angle ends exactly at `start + degrees`.
    Orbit {
        /// The first frame's camera.
        start: ViewCamera,
        /// The angle turned over the path, in degrees (negative: the other way).
        degrees: f64,
        /// The angle that turns.
        axis: OrbitAxis,
    },
    /// Key-framed cameras, passed through in order at evenly spaced frames, first and last
    /// included; between two keys every camera value is linear in the frame, the zoom
    /// geometric (a constant factor per frame).
    Keys(Vec<ViewCamera>),
}

impl CameraPath {
    /// Checks the path for `frames` frames: at least one frame, a finite angle, at least two
    /// keys that share their projection and either all give a distance or none.
    pub fn validate(&self, frames: usize) -> Result<()> {
        let bad = |m: String| Err(CoreError::InvalidParameter(m));
        if frames == 0 {
            return bad("an animation needs at least 1 frame".into());
        }
        match self {
            CameraPath::Orbit { start, degrees, .. } => {
                start.validate()?;
                if !degrees.is_finite() {
                    return bad(format!("orbit angle {degrees} must be finite"));
                }
            }
            CameraPath::Keys(keys) => {
                if keys.len() < 2 {
                    return bad(format!("a camera path needs at least 2 key frames, got {}", keys.len()));
                }
                for k in keys {
                    k.validate()?;
                }
                let first = &keys[0].orbit;
                if keys.iter().any(|k| k.orbit.orthographic != first.orthographic) {
                    return bad("key frames mix perspective and orthographic cameras".into());
                }
                if keys.iter().any(|k| k.orbit.distance.is_some() != first.distance.is_some()) {
                    return bad("key frames must all give a camera distance, or none".into());
                }
                if frames < keys.len() {
                    return bad(format!(
                        "{} key frames need at least as many frames, got {frames}",
                        keys.len()
                    ));
                }
            }
        }
        Ok(())
    }

    /// The camera of frame `i` of `frames` (checked by [`CameraPath::validate`]).
    pub fn camera_at(&self, i: usize, frames: usize) -> ViewCamera {
        match self {
            CameraPath::Orbit { start, degrees, axis } => {
                let full = (degrees.abs() - 360.0).abs() < 1e-9;
                let span = if full || frames < 2 { frames.max(1) } else { frames - 1 };
                let angle = degrees * i as f64 / span as f64;
                let mut c = *start;
                match axis {
                    OrbitAxis::Azimuth => c.orbit.azimuth += angle,
                    OrbitAxis::Elevation => c.orbit.elevation += angle,
                }
                c
            }
            CameraPath::Keys(keys) => {
                let segments = keys.len().saturating_sub(1).max(1);
                let t = if frames < 2 { 0.0 } else { i as f64 * segments as f64 / (frames - 1) as f64 };
                let k = (t.floor() as usize).min(segments - 1);
                let (a, b) = (&keys[k], &keys[(k + 1).min(keys.len() - 1)]);
                between(a, b, t - k as f64)
            }
        }
    }
}

/// The camera a fraction `f` of the way from `a` to `b`.
fn between(a: &ViewCamera, b: &ViewCamera, f: f64) -> ViewCamera {
    let lerp = |x: f64, y: f64| x + (y - x) * f;
    let (oa, ob) = (&a.orbit, &b.orbit);
    ViewCamera {
        orbit: Orbit {
            azimuth: lerp(oa.azimuth, ob.azimuth),
            elevation: lerp(oa.elevation, ob.elevation),
            distance: match (oa.distance, ob.distance) {
                (Some(x), Some(y)) => Some(lerp(x, y)),
                (d, _) => d,
            },
            fov_y_deg: lerp(oa.fov_y_deg, ob.fov_y_deg),
            orthographic: oa.orthographic,
        },
        zoom: a.zoom * (b.zoom / a.zoom).powf(f),
        pan: [lerp(a.pan[0], b.pan[0]), lerp(a.pan[1], b.pan[1])],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(az: f64, el: f64, zoom: f64) -> ViewCamera {
        ViewCamera { orbit: Orbit { azimuth: az, elevation: el, ..Orbit::default() }, zoom, pan: [0.0, 0.0] }
    }

    #[test]
    fn a_full_turn_loops_without_repeating_the_first_frame() {
        let p = CameraPath::Orbit { start: cam(30.0, 20.0, 1.0), degrees: 360.0, axis: OrbitAxis::Azimuth };
        p.validate(8).unwrap();
        let az: Vec<f64> = (0..8).map(|i| p.camera_at(i, 8).orbit.azimuth).collect();
        assert_eq!(az, vec![30.0, 75.0, 120.0, 165.0, 210.0, 255.0, 300.0, 345.0]);
        assert!((0..8).all(|i| p.camera_at(i, 8).orbit.elevation == 20.0));
    }

    #[test]
    fn a_part_turn_ends_on_its_angle_and_elevation_turns_over_the_top() {
        let p = CameraPath::Orbit { start: cam(0.0, 10.0, 1.0), degrees: -90.0, axis: OrbitAxis::Elevation };
        let el: Vec<f64> = (0..4).map(|i| p.camera_at(i, 4).orbit.elevation).collect();
        assert_eq!(el, vec![10.0, -20.0, -50.0, -80.0]);
        assert_eq!(p.camera_at(0, 1).orbit.elevation, 10.0);
    }

    #[test]
    fn keys_are_passed_through_with_linear_angles_and_geometric_zoom() {
        let p = CameraPath::Keys(vec![cam(0.0, 0.0, 1.0), cam(90.0, 30.0, 4.0), cam(90.0, 60.0, 4.0)]);
        p.validate(5).unwrap();
        let c: Vec<ViewCamera> = (0..5).map(|i| p.camera_at(i, 5)).collect();
        assert_eq!(c[0], cam(0.0, 0.0, 1.0));
        assert_eq!(c[2], cam(90.0, 30.0, 4.0));
        assert_eq!(c[4], cam(90.0, 60.0, 4.0));
        assert_eq!((c[1].orbit.azimuth, c[1].orbit.elevation), (45.0, 15.0));
        assert!((c[1].zoom - 2.0).abs() < 1e-12, "{}", c[1].zoom);
        assert_eq!((c[3].orbit.elevation, c[3].zoom), (45.0, 4.0));
    }

    #[test]
    fn bad_paths_are_refused_with_a_reason() {
        let one = CameraPath::Keys(vec![cam(0.0, 0.0, 1.0)]);
        assert!(one.validate(4).unwrap_err().to_string().contains("at least 2 key frames"));
        let orbit =
            CameraPath::Orbit { start: cam(0.0, 0.0, 1.0), degrees: f64::NAN, axis: OrbitAxis::Azimuth };
        assert!(orbit.validate(4).unwrap_err().to_string().contains("must be finite"));
        assert!(orbit.validate(0).unwrap_err().to_string().contains("at least 1 frame"));
        let mut ortho = cam(0.0, 0.0, 1.0);
        ortho.orbit.orthographic = true;
        let mixed = CameraPath::Keys(vec![cam(0.0, 0.0, 1.0), ortho]);
        assert!(mixed.validate(4).unwrap_err().to_string().contains("mix perspective"));
        let few = CameraPath::Keys(vec![cam(0.0, 0.0, 1.0), cam(1.0, 0.0, 1.0), cam(2.0, 0.0, 1.0)]);
        assert!(few.validate(2).unwrap_err().to_string().contains("at least as many frames"));
    }
}
