//! Stage `generate_camera_rays`: one primary ray per pixel of the wave for one sample index.
//! Reads the camera, the wave's pixel range and sample index; writes a fresh `PathQueue`.

use super::queues::{PathColumns, PathQueue};
use crate::sampling::SamplerKind;
use crate::scene::Camera;
use crate::simd::{Isa, Kernel};
use crate::transport::{camera_ray, camera_rays_lanes};

#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub fn generate_camera_rays(
    camera: &Camera,
    seed: u64,
    sampler: SamplerKind,
    sample: u32,
    first_pixel: u32,
    count: u32,
    paths: &mut PathQueue,
    isa: Isa,
) {
    paths.reset_fresh(count as usize);
    isa.run_kernel(Generate {
        camera,
        seed,
        sampler,
        sample,
        first_pixel,
        paths: paths.columns(),
    });
}

/// The stage's loop, compiled per vector level (scalar code: it gains the wider encodings).
struct Generate<'a> {
    camera: &'a Camera,
    seed: u64,
    sampler: SamplerKind,
    sample: u32,
    first_pixel: u32,
    paths: PathColumns<'a>,
}

impl Kernel for Generate<'_> {
    type Output = ();

    #[inline(always)]
    fn run<const W: usize>(self) {
        let (p, camera) = (self.paths, self.camera);
        let n = p.slot.len();
        let mut i = 0;
        // W pixels at a time in lanes where the camera allows (`camera_rays_lanes`).
        while i + W <= n {
            let first = self.first_pixel + i as u32;
            let Some((keys, d)) =
                camera_rays_lanes::<W>(camera, self.seed, self.sampler, self.sample, first)
            else {
                break;
            };
            let o = camera.origin;
            for l in 0..W {
                p.slot[i + l] = (i + l) as u32;
                (p.origin_x[i + l], p.origin_y[i + l], p.origin_z[i + l]) = (o.x, o.y, o.z);
            }
            p.key[i..i + W].copy_from_slice(&keys);
            p.dir_x[i..i + W].copy_from_slice(&d[0].0);
            p.dir_y[i..i + W].copy_from_slice(&d[1].0);
            p.dir_z[i..i + W].copy_from_slice(&d[2].0);
            i += W;
        }
        for i in i..n {
            let pixel = self.first_pixel + i as u32;
            let (k, o, d) = camera_ray(camera, self.seed, self.sampler, self.sample, pixel);
            p.slot[i] = i as u32;
            p.key[i] = k;
            (p.origin_x[i], p.origin_y[i], p.origin_z[i]) = (o.x, o.y, o.z);
            (p.dir_x[i], p.dir_y[i], p.dir_z[i]) = (d.x, d.y, d.z);
        }
    }
}
