//! Stage `intersect_closest`: closest hit for every ray of the path queue.
//! Reads `PathQueue` origin/dir; writes `HitQueue` (t, prim, b1, b2), index-aligned.

use super::queues::{HitQueue, PathQueue, NO_HIT};
use crate::bvh::Accel;
use glam::Vec3A;

#[inline(never)]
pub fn intersect_closest(accel: &Accel, paths: &PathQueue, hits: &mut HitQueue) {
    let n = paths.len();
    hits.make_room(n);
    let (ox, oy, oz) = (
        &paths.origin_x[..n],
        &paths.origin_y[..n],
        &paths.origin_z[..n],
    );
    let (dx, dy, dz) = (&paths.dir_x[..n], &paths.dir_y[..n], &paths.dir_z[..n]);
    let (t, prim, b1, b2) = (
        &mut hits.t[..n],
        &mut hits.prim[..n],
        &mut hits.b1[..n],
        &mut hits.b2[..n],
    );
    for i in 0..n {
        let o = Vec3A::new(ox[i], oy[i], oz[i]);
        let d = Vec3A::new(dx[i], dy[i], dz[i]);
        debug_assert!(o.is_finite() && d.is_finite());
        match accel.closest(o, d, f32::INFINITY) {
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
