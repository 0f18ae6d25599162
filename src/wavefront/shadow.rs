//! Stage `trace_shadow_rays`: occlusion test for every light sample; unoccluded contributions are
//! added to the owning pixel's radiance. Reads `ShadowQueue`; writes the wave radiance buffer.

use super::queues::{ShadowQueue, SHADOW_TMAX};
use crate::bvh::Accel;
use glam::Vec3A;

#[inline(never)]
pub fn trace_shadow_rays(accel: &Accel, shadows: &ShadowQueue, radiance: &mut [[f32; 3]]) {
    let n = shadows.len();
    let s = shadows;
    for i in 0..n {
        let o = Vec3A::new(s.origin_x[i], s.origin_y[i], s.origin_z[i]);
        let d = Vec3A::new(s.dir_x[i], s.dir_y[i], s.dir_z[i]);
        debug_assert!(s.tmax[i] == SHADOW_TMAX || s.tmax[i] == f32::INFINITY);
        if !accel.occluded(o, d, s.tmax[i]) {
            let l = &mut radiance[s.slot[i] as usize];
            l[0] += s.contrib_r[i];
            l[1] += s.contrib_g[i];
            l[2] += s.contrib_b[i];
        }
    }
}
