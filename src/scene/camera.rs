//! The pinhole camera: maps a film position to a primary ray. Reads camera parameters; writes rays.

use glam::{Vec2, Vec3A};

#[derive(Clone, Debug)]
pub struct Camera {
    pub origin: Vec3A,
    forward: Vec3A,
    right: Vec3A,
    up: Vec3A,
    /// tan(fov_y / 2) and the same scaled by the aspect ratio.
    tan_half_y: f32,
    tan_half_x: f32,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// `fov_y_degrees` is the vertical field of view. `up` must not be parallel to the view direction
    /// (the scene loader checks). +x of the image is `forward x up` (right-handed).
    pub fn look_at(
        origin: Vec3A,
        target: Vec3A,
        up: Vec3A,
        fov_y_degrees: f32,
        width: u32,
        height: u32,
    ) -> Camera {
        let forward = (target - origin).normalize();
        let right = forward.cross(up).normalize();
        let up = right.cross(forward);
        let tan_half_y = (fov_y_degrees.to_radians() * 0.5).tan();
        let tan_half_x = tan_half_y * width as f32 / height as f32;
        Camera {
            origin,
            forward,
            right,
            up,
            tan_half_y,
            tan_half_x,
            width,
            height,
        }
    }

    /// Unit direction through film position `film` in pixels ((0, 0) is the top-left corner).
    #[inline(always)]
    pub fn direction(&self, film: Vec2) -> Vec3A {
        let sx = (2.0 * film.x / self.width as f32 - 1.0) * self.tan_half_x;
        let sy = (1.0 - 2.0 * film.y / self.height as f32) * self.tan_half_y;
        (self.forward + self.right * sx + self.up * sy).normalize()
    }
}
