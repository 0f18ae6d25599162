//! The camera: a pinhole or a thin lens, mapping a film position (and a lens sample) to a primary
//! ray. Reads camera parameters; writes rays.

use crate::sampling::filter::PixelFilter;
use crate::sampling::warps::sample_concentric_disk;
use crate::simd::F32s;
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
    /// Thin-lens aperture radius (0 = pinhole) and focus distance along `forward`.
    lens_radius: f32,
    focus_distance: f32,
    /// Rays start where they cross the plane this far along `forward`.
    near_clip: f32,
    /// Camera rays see nothing beyond the plane this far along `forward` (infinity = no clip).
    pub far_clip: f32,
    pub width: u32,
    pub height: u32,
    /// Where in (and around) its pixel a camera sample lands.
    pub filter: PixelFilter,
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
            lens_radius: 0.0,
            focus_distance: 1.0,
            near_clip: 0.0,
            far_clip: f32::INFINITY,
            width,
            height,
            filter: PixelFilter::Box,
        }
    }

    /// Turns the pinhole into a thin lens (`lens_radius` > 0) focused at `focus_distance`, starts
    /// rays at `near_clip`, and mirrors the image left-right when `flip_x`.
    pub fn set_lens(
        &mut self,
        lens_radius: f32,
        focus_distance: f32,
        near_clip: f32,
        flip_x: bool,
    ) {
        self.lens_radius = lens_radius;
        self.focus_distance = focus_distance;
        self.near_clip = near_clip;
        if flip_x {
            self.right = -self.right;
        }
    }

    /// How far a camera ray with unit direction `dir` (from its origin, on the near-clip plane or
    /// the lens) may go before it crosses the far-clip plane.
    #[inline(always)]
    pub fn clip_distance(&self, dir: Vec3A) -> f32 {
        if self.far_clip == f32::INFINITY {
            return f32::INFINITY;
        }
        (self.far_clip - self.near_clip) / dir.dot(self.forward)
    }

    pub fn is_pinhole(&self) -> bool {
        self.lens_radius == 0.0 && self.near_clip == 0.0
    }

    /// Unit direction of the pinhole ray through film position `film` in pixels ((0, 0) is the
    /// top-left corner).
    #[inline(always)]
    pub fn direction(&self, film: Vec2) -> Vec3A {
        let sx = (2.0 * film.x / self.width as f32 - 1.0) * self.tan_half_x;
        let sy = (1.0 - 2.0 * film.y / self.height as f32) * self.tan_half_y;
        (self.forward + self.right * sx + self.up * sy).normalize()
    }

    /// `direction` for W film positions in lanes, bit for bit (glam's order of operations; the
    /// length divides each coordinate).
    #[inline(always)]
    pub fn directions_lanes<const W: usize>(&self, x: F32s<W>, y: F32s<W>) -> [F32s<W>; 3] {
        let c = F32s::<W>::splat;
        let sx = (c(2.0) * x / c(self.width as f32) - c(1.0)) * c(self.tan_half_x);
        let sy = (c(1.0) - c(2.0) * y / c(self.height as f32)) * c(self.tan_half_y);
        let (f, r, u) = (self.forward, self.right, self.up);
        let d = [
            c(f.x) + c(r.x) * sx + c(u.x) * sy,
            c(f.y) + c(r.y) * sx + c(u.y) * sy,
            c(f.z) + c(r.z) * sx + c(u.z) * sy,
        ];
        let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        [d[0] / length, d[1] / length, d[2] / length]
    }

    /// Origin and unit direction of the ray through `film` and lens sample `lens` in [0, 1)^2.
    /// A thin lens keeps every ray through one film point meeting at the same point of the focus
    /// plane, so that plane is sharp.
    #[inline(always)]
    pub fn ray(&self, film: Vec2, lens: Vec2) -> (Vec3A, Vec3A) {
        let d = self.direction(film);
        if self.is_pinhole() {
            return (self.origin, d);
        }
        let (mut origin, mut dir) = (self.origin, d);
        if self.lens_radius > 0.0 {
            let focus = d * (self.focus_distance / d.dot(self.forward));
            let p = sample_concentric_disk(lens) * self.lens_radius;
            let offset = self.right * p.x + self.up * p.y;
            origin += offset;
            dir = (focus - offset).normalize();
        }
        if self.near_clip > 0.0 {
            origin += dir * (self.near_clip / dir.dot(self.forward));
        }
        (origin, dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        Camera::look_at(
            Vec3A::new(0.0, 0.0, -4.0),
            Vec3A::ZERO,
            Vec3A::Y,
            40.0,
            64,
            48,
        )
    }

    #[test]
    fn thin_lens_rays_through_one_film_point_meet_on_the_focus_plane() {
        let mut c = camera();
        c.set_lens(0.2, 3.0, 0.0, false);
        for film in [Vec2::new(32.0, 24.0), Vec2::new(3.5, 40.25)] {
            let (o0, d0) = c.ray(film, Vec2::new(0.5, 0.5));
            let focus0 = o0 + d0 * ((3.0 - (o0.z + 4.0)) / d0.z);
            for lens in [
                Vec2::new(0.1, 0.9),
                Vec2::new(0.95, 0.05),
                Vec2::new(0.3, 0.3),
            ] {
                let (o, d) = c.ray(film, lens);
                // The origin lies on the aperture disk, in the lens plane.
                assert!((o.z + 4.0).abs() < 1e-6 && (o - c.origin).length() <= 0.2 + 1e-6);
                assert!((d.length() - 1.0).abs() < 1e-6);
                let focus = o + d * ((3.0 - (o.z + 4.0)) / d.z);
                assert!((focus - focus0).length() < 1e-5, "{focus} vs {focus0}");
            }
        }
        // Spread at another depth grows with the aperture.
        let spread = |r: f32| {
            let mut c = camera();
            c.set_lens(r, 3.0, 0.0, false);
            let at = |lens| {
                let (o, d) = c.ray(Vec2::new(32.0, 24.0), lens);
                o + d * ((6.0 - (o.z + 4.0)) / d.z)
            };
            (at(Vec2::new(0.0, 0.5)) - at(Vec2::new(0.999, 0.5))).length()
        };
        assert!(spread(0.0) < 1e-6 && spread(0.1) > 0.1 && spread(0.2) > 1.9 * spread(0.1));
    }

    #[test]
    fn pinhole_is_unchanged_and_near_clip_moves_the_origin_to_the_plane() {
        let c = camera();
        let film = Vec2::new(10.0, 7.0);
        assert_eq!(
            c.ray(film, Vec2::new(0.3, 0.6)),
            (c.origin, c.direction(film))
        );
        let mut n = camera();
        n.set_lens(0.0, 1.0, 0.5, false);
        let (o, d) = n.ray(film, Vec2::ZERO);
        assert_eq!(d, c.direction(film));
        assert!((o.z - (-3.5)).abs() < 1e-6, "{o}");
        let mut f = camera();
        f.set_lens(0.0, 1.0, 0.0, true);
        let (a, b) = (c.direction(film), f.direction(film));
        assert!((a.x + b.x).abs() < 1e-6 && (a.y - b.y).abs() < 1e-6);
    }
}
