//! The primary ray of one (pixel, sample): its random-number key and the camera ray through a
//! jittered point of the pixel (and of the lens). Reads the camera; writes nothing.

use crate::sampling::{path_key_for, samples, Dim, SamplerKind};
use crate::scene::Camera;
use glam::{Vec2, Vec3A};

/// The primary ray of (pixel, sample): its random-number key, origin and unit direction (how far
/// it may go is `Camera::clip_distance`).
#[inline(always)]
pub fn camera_ray(
    camera: &Camera,
    seed: u64,
    sampler: SamplerKind,
    sample: u32,
    pixel: u32,
) -> (u64, Vec3A, Vec3A) {
    let key = path_key_for(sampler, seed, pixel, sample);
    let (x, y) = (pixel % camera.width, pixel / camera.width);
    if camera.is_pinhole() {
        let [fx, fy] = samples::<2>(key, 0, Dim::FILM_X);
        let film = camera.filter.film_point(x, y, Vec2::new(fx, fy));
        return (key, camera.origin, camera.direction(film));
    }
    let [fx, fy, lu, lv] = samples::<4>(key, 0, Dim::FILM_X);
    let film = camera.filter.film_point(x, y, Vec2::new(fx, fy));
    let (o, d) = camera.ray(film, Vec2::new(lu, lv));
    (key, o, d)
}
