//! Stage `generate_camera_rays`: one primary ray per pixel of the wave for one sample index.
//! Reads the camera, the wave's pixel range and sample index; writes a fresh `PathQueue`.

use super::queues::PathQueue;
use crate::sampling::SamplerKind;
use crate::scene::Camera;
use crate::transport::camera_ray;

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
