//! Stage `generate_camera_rays`: one primary ray per pixel of the wave for one sample index.
//! Reads the camera, the wave's pixel range and sample index; writes a fresh `PathQueue`.

use super::queues::{PathColumns, PathQueue};
use crate::sampling::SamplerKind;
use crate::scene::Camera;
use crate::simd::{Isa, Kernel};
use crate::transport::camera_ray;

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
        let p = self.paths;
        for i in 0..p.slot.len() {
            let pixel = self.first_pixel + i as u32;
            let (k, o, d) = camera_ray(self.camera, self.seed, self.sampler, self.sample, pixel);
            p.slot[i] = i as u32;
            p.key[i] = k;
            (p.origin_x[i], p.origin_y[i], p.origin_z[i]) = (o.x, o.y, o.z);
            (p.dir_x[i], p.dir_y[i], p.dir_z[i]) = (d.x, d.y, d.z);
        }
    }
}
