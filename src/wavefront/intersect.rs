//! Stage `intersect_closest`: closest hit for every ray of the path queue. The queue walks the
//! BVH as one stream (`Accel::closest_stream`: each node decoded once per stream, not once per
//! ray), with the hits per-ray `Accel::closest` finds.
//! Reads `PathQueue` origin/dir; writes `HitQueue` (t, prim, b1, b2), index-aligned.

use super::queues::{HitQueue, PathQueue, NO_HIT};
use crate::bvh::{build_rays, Accel};
use bumpalo::Bump;

#[inline(never)]
pub fn intersect_closest(
    accel: &Accel,
    paths: &PathQueue,
    hits: &mut HitQueue,
    scratch: &mut Bump,
) {
    let n = paths.len();
    hits.make_room(n);
    let p = paths;
    scratch.reset();
    let rays = build_rays(
        [&p.origin_x, &p.origin_y, &p.origin_z],
        [&p.dir_x[..n], &p.dir_y[..n], &p.dir_z[..n]],
        |_| f32::INFINITY,
        scratch,
    );
    let found = scratch.alloc_slice_fill_copy(n, None);
    accel.closest_stream(rays, found, scratch);
    let (t, prim, b1, b2) = (
        &mut hits.t[..n],
        &mut hits.prim[..n],
        &mut hits.b1[..n],
        &mut hits.b2[..n],
    );
    for (i, h) in found.iter().enumerate() {
        match h {
            Some(h) => {
                t[i] = h.t;
                prim[i] = h.prim;
                b1[i] = h.b1;
                b2[i] = h.b2;
            }
            None => prim[i] = NO_HIT,
        }
    }
}
