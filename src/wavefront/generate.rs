//! Stage `generate_camera_rays`: one primary ray per pixel of the wave for one sample index.
//! Reads the camera, the wave's pixel range and sample index; writes a fresh `PathQueue`.

use super::queues::PathQueue;
use crate::sampling::{path_key_for, samples, Dim, SamplerKind};
use crate::scene::Camera;
use glam::{Vec2, Vec3A};

/// The primary ray of (pixel, sample): its random-number key, origin and unit direction.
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
        let film = Vec2::new(x as f32 + fx, y as f32 + fy);
        return (key, camera.origin, camera.direction(film));
    }
    let [fx, fy, lu, lv] = samples::<4>(key, 0, Dim::FILM_X);
    let film = Vec2::new(x as f32 + fx, y as f32 + fy);
    let (o, d) = camera.ray(film, Vec2::new(lu, lv));
    (key, o, d)
}

#[inline(never)]
pub fn generate_camera_rays(
    camera: &Camera,
    seed: u64,
    sampler: SamplerKind,
    sample: u32,
    first_pixel: u32,
    count: u32,
    paths: &mut PathQueue,
) {
    let n = count as usize;
    paths.reset_fresh(n);
    let (slot, key) = (&mut paths.slot[..n], &mut paths.key[..n]);
    let (ox, oy, oz) = (
        &mut paths.origin_x[..n],
        &mut paths.origin_y[..n],
        &mut paths.origin_z[..n],
    );
    let (dx, dy, dz) = (
        &mut paths.dir_x[..n],
        &mut paths.dir_y[..n],
        &mut paths.dir_z[..n],
    );
    for i in 0..n {
        let (k, o, d) = camera_ray(camera, seed, sampler, sample, first_pixel + i as u32);
        slot[i] = i as u32;
        key[i] = k;
        (ox[i], oy[i], oz[i]) = (o.x, o.y, o.z);
        (dx[i], dy[i], dz[i]) = (d.x, d.y, d.z);
    }
}
