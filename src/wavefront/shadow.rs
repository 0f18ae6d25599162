//! Stage `trace_shadow_rays`: occlusion test for every light sample; unoccluded contributions are
//! added to the owning pixel's radiance. Reads `ShadowQueue`; writes the wave radiance buffer.

use super::queues::{ShadowQueue, SHADOW_TMAX};
use crate::bvh::Accel;
use glam::Vec3A;

#[inline(never)]
pub fn trace_shadow_rays(accel: &Accel, shadows: &ShadowQueue, radiance: &mut [[f32; 3]]) {
    let n = shadows.len();
    let s = shadows;
    let (ox, oy, oz) = (&s.origin_x[..n], &s.origin_y[..n], &s.origin_z[..n]);
    let (dx, dy, dz) = (&s.dir_x[..n], &s.dir_y[..n], &s.dir_z[..n]);
    let (cr, cg, cb) = (&s.contrib_r[..n], &s.contrib_g[..n], &s.contrib_b[..n]);
    let (tmax, slot) = (&s.tmax[..n], &s.slot[..n]);
    for i in 0..n {
        let o = Vec3A::new(ox[i], oy[i], oz[i]);
        let d = Vec3A::new(dx[i], dy[i], dz[i]);
        debug_assert!(tmax[i] == SHADOW_TMAX || tmax[i] == f32::INFINITY);
        if !accel.occluded(o, d, tmax[i]) {
            let l = &mut radiance[slot[i] as usize];
            l[0] += cr[i];
            l[1] += cg[i];
            l[2] += cb[i];
        }
    }
}
