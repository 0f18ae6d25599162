//! The primary ray of one (pixel, sample): its random-number key and the camera ray through a
//! jittered point of the pixel (and of the lens). Reads the camera; writes nothing.

use crate::sampling::{path_key_for, samples, Dim, SamplerKind};
use crate::scene::Camera;
use glam::{Vec2, Vec3A};

/// The primary ray of (pixel, sample): its random-number key, origin, unit direction and how far
/// it may go (the far clip; infinity without one).
#[inline(always)]
pub fn camera_ray(
    camera: &Camera,
    seed: u64,
    sampler: SamplerKind,
    sample: u32,
    pixel: u32,
) -> (u64, Vec3A, Vec3A, f32) {
    let key = path_key_for(sampler, seed, pixel, sample);
    let (x, y) = (pixel % camera.width, pixel / camera.width);
    if camera.is_pinhole() {
        let [fx, fy] = samples::<2>(key, 0, Dim::FILM_X);
        let film = camera.filter.film_point(x, y, Vec2::new(fx, fy));
        let d = camera.direction(film);
        return (key, camera.origin, d, camera.clip_distance(d));
    }
    let [fx, fy, lu, lv] = samples::<4>(key, 0, Dim::FILM_X);
    let film = camera.filter.film_point(x, y, Vec2::new(fx, fy));
    let (o, d) = camera.ray(film, Vec2::new(lu, lv));
    (key, o, d, camera.clip_distance(d))
}
