//! The primary ray of one (pixel, sample): its random-number key and the camera ray through a
//! jittered point of the pixel (and of the lens). Reads the camera; writes nothing.

use crate::sampling::filter::PixelFilter;
use crate::sampling::rng::samples_lanes;
use crate::sampling::{path_key_for, samples, Dim, SamplerKind};
use crate::scene::Camera;
use crate::simd::F32s;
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

/// `camera_ray` for the W pixels `first_pixel..first_pixel + W` of a pinhole camera with the box
/// filter, bit for bit: their keys and unit directions (in lanes; the origin is the camera's).
/// None for other cameras and filters.
#[inline(always)]
pub fn camera_rays_lanes<const W: usize>(
    camera: &Camera,
    seed: u64,
    sampler: SamplerKind,
    sample: u32,
    first_pixel: u32,
) -> Option<([u64; W], [F32s<W>; 3])> {
    if !camera.is_pinhole() || !matches!(camera.filter, PixelFilter::Box) {
        return None;
    }
    let (mut keys, mut x, mut y) = ([0u64; W], [0.0f32; W], [0.0f32; W]);
    for l in 0..W {
        let pixel = first_pixel.wrapping_add(l as u32);
        keys[l] = path_key_for(sampler, seed, pixel, sample);
        (x[l], y[l]) = ((pixel % camera.width) as f32, (pixel / camera.width) as f32);
    }
    let [fx, fy] = samples_lanes::<2, W>(&keys, 0, Dim::FILM_X);
    let film = (F32s(x) + F32s(fx), F32s(y) + F32s(fy));
    Some((keys, camera.directions_lanes(film.0, film.1)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lane camera rays are `camera_ray`'s bit for bit (key, origin, direction) for every
    /// sampler, at the widths this CPU runs, over a wide and a tall image (rows wrap inside a
    /// group of lanes); a thin lens or another filter takes `camera_ray` path by path.
    #[test]
    fn lane_camera_rays_are_camera_ray() {
        crate::simd::at_widths!(lanes_at; 4);
    }

    fn lanes_at<const W: usize>() {
        for (width, height, fov) in [(37u32, 5u32, 39.3f32), (6, 50, 90.0)] {
            let mut camera = Camera::look_at(
                Vec3A::new(1.0, 2.0, -3.0),
                Vec3A::new(0.3, -0.2, 1.0),
                Vec3A::Y,
                fov,
                width,
                height,
            );
            for sampler in [
                SamplerKind::PaddedSobol,
                SamplerKind::Independent,
                SamplerKind::Sobol,
            ] {
                for (sample, first) in [(0u32, 0u32), (3, 17), (70_000, 101)] {
                    let (keys, d) = camera_rays_lanes::<W>(&camera, 5, sampler, sample, first)
                        .expect("a pinhole with the box filter");
                    for l in 0..W {
                        let (k, o, want) =
                            camera_ray(&camera, 5, sampler, sample, first + l as u32);
                        assert_eq!(keys[l], k, "{sampler:?} lane {l}");
                        assert_eq!(o, camera.origin);
                        let got = [d[0].0[l], d[1].0[l], d[2].0[l]].map(f32::to_bits);
                        assert_eq!(
                            got,
                            want.to_array().map(f32::to_bits),
                            "{sampler:?} lane {l}"
                        );
                    }
                }
            }
            camera.set_lens(0.1, 3.0, 0.0, false);
            assert!(camera_rays_lanes::<W>(&camera, 5, SamplerKind::PaddedSobol, 0, 0).is_none());
        }
    }
}
