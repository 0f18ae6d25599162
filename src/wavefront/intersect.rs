//! Stage `intersect_closest`: closest hit for every ray of the path queue. The queue walks the
//! BVH as one stream (`Accel::closest_stream`: each node decoded once per stream, not once per
//! ray), with the hits per-ray `Accel::closest` finds.
//! Camera rays stop at the far-clip plane when the camera has one. Reads `PathQueue` origin/dir;
//! writes `HitQueue` (t, prim, b1, b2, inst), index-aligned.

use super::queues::{HitQueue, PathQueue, NO_HIT};
use crate::bvh::{build_rays_at, Accel};
use crate::scene::Camera;
use crate::simd::Isa;
use bumpalo::Bump;
use glam::Vec3A;

#[inline(never)]
pub fn intersect_closest(
    isa: Isa,
    accel: &Accel,
    paths: &PathQueue,
    hits: &mut HitQueue,
    scratch: &mut Bump,
    far_clip: Option<&Camera>,
) {
    let n = paths.len();
    hits.make_room(n);
    let p = paths;
    scratch.reset();
    let dirs = [&p.dir_x[..n], &p.dir_y[..n], &p.dir_z[..n]];
    let origins: [&[f32]; 3] = [&p.origin_x, &p.origin_y, &p.origin_z];
    let rays = match far_clip {
        None => build_rays_at(isa, origins, dirs, |_| f32::INFINITY, scratch),
        // Camera rays: as far as the far-clip plane.
        Some(camera) => build_rays_at(
            isa,
            origins,
            dirs,
            |i| camera.clip_distance(Vec3A::new(dirs[0][i], dirs[1][i], dirs[2][i])),
            scratch,
        ),
    };
    let found = scratch.alloc_slice_fill_copy(n, None);
    accel.closest_stream_at(isa, rays, found, scratch);
    let (t, prim, b1, b2, inst) = (
        &mut hits.t[..n],
        &mut hits.prim[..n],
        &mut hits.b1[..n],
        &mut hits.b2[..n],
        &mut hits.inst[..n],
    );
    for (i, h) in found.iter().enumerate() {
        match h {
            Some(h) => {
                t[i] = h.t;
                prim[i] = h.prim;
                b1[i] = h.b1;
                b2[i] = h.b2;
                inst[i] = h.inst;
            }
            None => prim[i] = NO_HIT,
        }
    }
}
