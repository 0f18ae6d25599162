//! Stage `trace_shadow_rays`: occlusion test for every light sample; unoccluded contributions are
//! added to the owning pixel's radiance. The whole queue walks the BVH as one stream
//! (`Accel::occluded_stream`: each node decoded once per stream, not once per ray), with answers
//! identical to per-ray `Accel::occluded`. Reads `ShadowQueue`; writes the wave radiance buffer.

use super::queues::ShadowQueue;
use crate::bvh::{build_rays_at, Accel};
use crate::simd::Isa;
use crate::transport::SHADOW_TMAX;
use bumpalo::Bump;

#[inline(never)]
pub fn trace_shadow_rays(
    isa: Isa,
    accel: &Accel,
    shadows: &ShadowQueue,
    radiance: &mut [[f32; 3]],
    scratch: &mut Bump,
) {
    let n = shadows.len();
    let s = &shadows.rays;
    let (cr, cg, cb) = (&s.contrib_r[..n], &s.contrib_g[..n], &s.contrib_b[..n]);
    let (tmax, slot) = (&s.tmax[..n], &s.slot[..n]);
    debug_assert!(tmax.iter().all(|&t| t == SHADOW_TMAX || t == f32::INFINITY));
    scratch.reset();
    let rays = build_rays_at(
        isa,
        [&s.origin_x, &s.origin_y, &s.origin_z],
        [&s.dir_x[..n], &s.dir_y[..n], &s.dir_z[..n]],
        |i| tmax[i],
        scratch,
    );
    let occluded = scratch.alloc_slice_fill_copy(n, false);
    accel.occluded_stream_at(isa, rays, occluded, scratch);
    for i in 0..n {
        if !occluded[i] {
            let l = &mut radiance[slot[i] as usize];
            l[0] += cr[i];
            l[1] += cg[i];
            l[2] += cb[i];
        }
    }
}
