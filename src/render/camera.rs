//! Cameras for the paper's views (figures 3-5): orthographic top, side (from the south) and
//! front (from the east), and a perspective bird's-eye view. World coordinates are map
//! coordinates in metres, z up.

use nalgebra::{Isometry3, Matrix4, Orthographic3, Perspective3, Point3, Vector3};

/// Which view.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum View {
    /// From above, north up.
    Top,
    /// From the south, looking north.
    Side,
    /// From the east, looking west.
    Front,
    /// Perspective from the south-east and above.
    Bird,
}

impl View {
    pub fn name(&self) -> &'static str {
        match self {
            View::Top => "top",
            View::Side => "side",
            View::Front => "front",
            View::Bird => "bird",
        }
    }
}

/// A perspective camera the scene can set (`[output.camera]`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BirdCamera {
    /// Eye position, map coordinates and metres.
    pub eye: [f64; 3],
    /// Point looked at.
    pub target: [f64; 3],
    /// Vertical field of view, degrees.
    #[serde(default = "default_fov")]
    pub fov_deg: f64,
}

impl BirdCamera {
    /// Why this camera cannot draw a picture, if it cannot: a coordinate that is not a
    /// number, the eye on its target, a field of view outside (0, 180) degrees.
    pub fn problem(&self) -> Option<String> {
        if !self.eye.iter().chain(&self.target).all(|c| c.is_finite()) {
            return Some(format!(
                "the camera's eye {:?} and target {:?} must be finite numbers",
                self.eye, self.target
            ));
        }
        if self.eye == self.target {
            return Some(
                "the camera's eye and target are the same point; it needs a direction to look in"
                    .to_string(),
            );
        }
        if !(self.fov_deg > 0.0 && self.fov_deg < 180.0) {
            return Some(format!(
                "the camera's field of view is {} degrees; give more than 0 and less than 180 (40 by default)",
                self.fov_deg
            ));
        }
        None
    }
}

fn default_fov() -> f64 {
    40.0
}

/// A camera: view-projection matrix plus what the rasteriser needs.
#[derive(Clone, Debug)]
pub struct Camera {
    view: Isometry3<f64>,
    proj: Matrix4<f64>,
    width: f64,
    height: f64,
    /// Pixels per metre at unit view depth (perspective) or everywhere (orthographic).
    pixels_per_m: f64,
    perspective: bool,
}

/// A projected point: pixel coordinates and view depth (metres in front of the camera).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projected {
    pub x: f64,
    pub y: f64,
    pub depth: f64,
}

impl Camera {
    /// The camera of `view` framing the box `lo..hi` (metres) in a `width` x `height` image.
    pub fn for_view(
        view: View,
        lo: [f64; 3],
        hi: [f64; 3],
        width: u32,
        height: u32,
        bird: Option<&BirdCamera>,
    ) -> Camera {
        let (w, h) = (width as f64, height as f64);
        let centre = Point3::new(
            (lo[0] + hi[0]) / 2.0,
            (lo[1] + hi[1]) / 2.0,
            (lo[2] + hi[2]) / 2.0,
        );
        let size = Vector3::new(hi[0] - lo[0], hi[1] - lo[1], (hi[2] - lo[2]).max(1e-6));
        let far = 4.0 * size.norm() + 1.0;
        let ortho = |eye_dir: Vector3<f64>, up: Vector3<f64>, sx: f64, sy: f64| {
            let eye = centre + eye_dir * (2.0 * size.norm() + 1.0);
            let view = Isometry3::look_at_rh(&eye, &centre, &up);
            // Fit sx x sy metres into the image, keeping the aspect ratio, with a 4 % margin.
            let scale = (w / sx).min(h / sy) / 1.04;
            let (half_w, half_h) = (w / scale / 2.0, h / scale / 2.0);
            let proj = Orthographic3::new(-half_w, half_w, -half_h, half_h, 0.01, far * 2.0)
                .to_homogeneous();
            Camera {
                view,
                proj,
                width: w,
                height: h,
                pixels_per_m: scale,
                perspective: false,
            }
        };
        match view {
            View::Top => ortho(Vector3::z(), Vector3::y(), size.x, size.y),
            View::Side => ortho(-Vector3::y(), Vector3::z(), size.x, size.z),
            View::Front => ortho(Vector3::x(), Vector3::z(), size.y, size.z),
            View::Bird => {
                let (eye, target, fov) = match bird {
                    Some(b) => (Point3::from(b.eye), Point3::from(b.target), b.fov_deg),
                    None => {
                        let reach = size.x.max(size.y);
                        (
                            centre + Vector3::new(0.7 * reach, -1.15 * reach, 0.95 * reach),
                            centre,
                            40.0,
                        )
                    }
                };
                // Up is north where the camera looks straight down (or up), where z cannot
                // be: a view direction along it leaves look_at no plane to turn in.
                let dir = target - eye;
                let up = if dir.cross(&Vector3::z()).norm() <= 1e-9 * dir.norm() {
                    Vector3::y()
                } else {
                    Vector3::z()
                };
                let view = Isometry3::look_at_rh(&eye, &target, &up);
                let fovy = fov.to_radians();
                let proj = Perspective3::new(w / h, fovy, 0.1, far * 4.0).to_homogeneous();
                Camera {
                    view,
                    proj,
                    width: w,
                    height: h,
                    pixels_per_m: h / 2.0 / (fovy / 2.0).tan(),
                    perspective: true,
                }
            }
        }
    }

    /// Projects a world point; `None` behind the camera.
    #[inline]
    pub fn project(&self, p: [f64; 3]) -> Option<Projected> {
        let v = self.view.transform_point(&Point3::from(p));
        let depth = -v.z;
        if depth <= 0.0 {
            return None;
        }
        let clip = self.proj * v.to_homogeneous();
        if clip.w.abs() < 1e-12 {
            return None;
        }
        let (nx, ny) = (clip.x / clip.w, clip.y / clip.w);
        Some(Projected {
            x: (nx + 1.0) / 2.0 * self.width,
            y: (1.0 - ny) / 2.0 * self.height,
            depth,
        })
    }

    /// Radius in pixels of a sphere of `radius_m` metres at view depth `depth`.
    #[inline]
    pub fn radius_px(&self, radius_m: f64, depth: f64) -> f64 {
        if self.perspective {
            radius_m * self.pixels_per_m / depth
        } else {
            radius_m * self.pixels_per_m
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bird camera straight above its target sees north up and east right (its up vector
    /// cannot be z there), and one looking obliquely still has the target at the centre.
    #[test]
    fn a_camera_looking_straight_down_keeps_north_up() {
        let (lo, hi) = ([0.0, 0.0, 0.0], [30.0, 30.0, 5.0]);
        for eye in [[15.0, 15.0, 100.0], [40.0, -20.0, 60.0]] {
            let bird = BirdCamera {
                eye,
                target: [15.0, 15.0, 0.0],
                fov_deg: 40.0,
            };
            let cam = Camera::for_view(View::Bird, lo, hi, 200, 100, Some(&bird));
            let at = |p| cam.project(p).expect("in front of the camera");
            let centre = at([15.0, 15.0, 0.0]);
            assert!((centre.x - 100.0).abs() < 1e-6 && (centre.y - 50.0).abs() < 1e-6);
            if eye[0] == 15.0 {
                let (east, north) = (at([20.0, 15.0, 0.0]), at([15.0, 20.0, 0.0]));
                assert!(east.x > centre.x + 1.0 && (east.y - centre.y).abs() < 1e-6);
                assert!(north.y < centre.y - 1.0 && (north.x - centre.x).abs() < 1e-6);
            }
        }
    }
}
