//! Stream traversal: a whole queue of rays walks the BVH together, depth first over nodes, each
//! node visited once with the list of rays that reached it. The node's quantised child planes are
//! decoded to f32 once per visit and tested against its list W rays at a time (the rays in
//! lanes, one child box after another, so each child's rays come out as a lane mask that one
//! vector compress turns into the child's list); each leaf's primitives are tested W rays at a
//! time (`lanes`; W = 4, 8 or 16, the width of the vector level
//! `simd::Isa` the traversal runs at); the rays themselves are built W at a time from the
//! queue's columns (`build_rays`). What a stream can share and a single path cannot. Once a
//! node's list is short (`SINGLE_RAY_BELOW`), sharing costs more than it saves: each of its rays
//! finishes that subtree alone, by obvhs's single-ray traversal with the same tests. Those
//! single-ray walks wait in a batch (`PENDING_WALKS`) and then run interleaved, a node visit of
//! each in turn, so that one walk's cache misses are in flight while the others compute.
//!
//! The box test is obvhs's `intersect_ray_simd` operation for operation (same products, sums,
//! min/max order and NaN behaviour), so a ray reaches exactly the leaves single-ray traversal
//! reaches, and an any-hit answer, which does not depend on the order leaves are tested in, is
//! identical to `Accel::occluded`'s. Closest hits are the same too: the primitive tests are the
//! same, the boxes are padded so culling never decides between hits, and both traversals give a
//! tie of distances to the lower BVH slot (`tests` checks all of it on hostile rays).
//! Reads `StreamRay`s and the BVH; writes one answer per ray.

use super::lanes::{LaneHits, Lanes};
use super::{Accel, ClosestSoFar, Hit, NO_INSTANCE};
use crate::geometry::{intersect_triangle, ShearedRay};
use crate::simd::lanes::{transpose_xyz, transpose_xyz_at};
use crate::simd::{F32s, Isa, Kernel, Mask};
use bumpalo::collections::Vec as BumpVec;
use bumpalo::Bump;
use glam::{Mat3A, Vec3A};
use obvhs::cwbvh::node::CwBvhNode;
use std::mem::MaybeUninit;

/// obvhs's lower bound on a box's entry distance (`cwbvh::node::EPSILON`, crate-private there).
const BOX_TMIN: f32 = 0.0001;

/// A node reached by fewer rays than this is traversed one ray at a time (`StreamQuery::single`).
/// (Measured before the walks were interleaved, at 16 lanes, 2 threads, 4 spp: 0 / 4 / 8 / 16 /
/// 32 on the dragon box 0.41 / 0.53 / 0.54 / 0.53 / 0.54 M samples/s, the bunny box 0.65 / 0.90
/// / 0.87 / 0.92, the kitchen 0.33 / 0.34 / 0.36 / 0.34, the Cornell box unchanged within noise.
/// With interleaved walks, at 8 lanes, 16 came out 1-5% ahead of 8 on the dragon box, the bunny
/// box, the kitchen and the Cornell box: docs/optimisation-notes.md.)
pub const SINGLE_RAY_BELOW: usize = 16;

/// How many single-ray walks (`SINGLE_RAY_BELOW`) wait to run interleaved, so that their cache
/// misses overlap (32 was no faster on the dragon box or the kitchen).
const PENDING_WALKS: usize = 16;

/// One ray of a stream with what the node and primitive tests need, computed once per ray.
#[derive(Clone, Copy, Debug)]
pub struct StreamRay {
    pub sheared: ShearedRay,
    /// obvhs's reciprocal direction (`Ray::new`'s `safe_inverse`).
    inv_dir: Vec3A,
    pub tmax: f32,
    /// Bit a set when the direction's component a is negative (obvhs picks the far plane first).
    negative: u32,
}

impl StreamRay {
    /// The ray origin + t dir, t in (0, tmax).
    #[inline(always)]
    pub fn new(origin: Vec3A, dir: Vec3A, tmax: f32) -> StreamRay {
        let box_ray = super::box_ray(origin, dir, tmax);
        let d = box_ray.direction;
        StreamRay {
            sheared: ShearedRay::new(origin, dir),
            inv_dir: box_ray.inv_direction,
            tmax,
            negative: (d.x < 0.0) as u32 | ((d.y < 0.0) as u32) << 1 | ((d.z < 0.0) as u32) << 2,
        }
    }
}

/// Builds the stream of rays (origin_i, dir_i, tmax(i)) from SoA columns, `Isa::active()`'s
/// width at a time: the reciprocal direction, octant and shear matrix of W rays are computed in
/// lanes with the IEEE operations `StreamRay::new` performs on one ray (selects where it
/// branches), so the rays are the same bit for bit (`tests::batch_build_matches_new`).
pub fn build_rays<'b>(
    origin: [&[f32]; 3],
    dir: [&[f32]; 3],
    tmax: impl Fn(usize) -> f32,
    scratch: &'b Bump,
) -> &'b [StreamRay] {
    build_rays_at(Isa::active(), origin, dir, tmax, scratch)
}

/// [`build_rays`] at vector level `isa`.
pub fn build_rays_at<'b>(
    isa: Isa,
    origin: [&[f32]; 3],
    dir: [&[f32]; 3],
    tmax: impl Fn(usize) -> f32,
    scratch: &'b Bump,
) -> &'b [StreamRay] {
    let n = dir[0].len();
    let (origin, dir) = (origin.map(|c| &c[..n]), dir.map(|c| &c[..n]));
    // Not filled first: at wave sizes the fill is a pass over hundreds of KB (the L2 cache).
    let out = scratch.alloc_slice_fill_with(n, |_| MaybeUninit::<StreamRay>::uninit());
    isa.run_kernel(BuildRays {
        origin,
        dir,
        tmax,
        out: &mut *out,
    });
    // SAFETY: the kernel wrote every entry (W at a time, then the rest one by one).
    unsafe { &*(out as *const [MaybeUninit<StreamRay>] as *const [StreamRay]) }
}

struct BuildRays<'a, F> {
    origin: [&'a [f32]; 3],
    dir: [&'a [f32]; 3],
    tmax: F,
    out: &'a mut [MaybeUninit<StreamRay>],
}

impl<F: Fn(usize) -> f32> Kernel for BuildRays<'_, F> {
    type Output = ();

    #[inline(always)]
    fn run<const W: usize>(self) {
        let n = self.out.len();
        let mut i = 0;
        while i + W <= n {
            build_lanes::<W>(
                self.origin,
                self.dir,
                i,
                &self.tmax,
                &mut self.out[i..i + W],
            );
            i += W;
        }
        for i in i..n {
            let v = |c: [&[f32]; 3]| Vec3A::new(c[0][i], c[1][i], c[2][i]);
            self.out[i].write(StreamRay::new(v(self.origin), v(self.dir), (self.tmax)(i)));
        }
    }
}

/// obvhs's `safe_inverse` of d + 0.0 (see `super::box_ray`) and the lanes where it is negative.
#[inline(always)]
fn box_inverse<const W: usize>(d: F32s<W>) -> (F32s<W>, u32) {
    let splat = F32s::<W>::splat;
    let b = d + splat(0.0);
    let tiny = b.abs().le(splat(f32::EPSILON));
    let signum_over_eps = splat(1.0 / f32::EPSILON).with_sign_of(b);
    (
        tiny.select(signum_over_eps, splat(1.0) / b),
        b.lt(splat(0.0)).bitmask(),
    )
}

/// The component of `d` a one-hot mask triple picks (0 where none is set).
#[inline(always)]
fn pick<const W: usize>(m: [Mask<W>; 3], d: &[F32s<W>; 3]) -> F32s<W> {
    m[0].select(d[0], m[1].select(d[1], m[2].select(d[2], F32s::splat(0.0))))
}

/// `a` where `neg`, else `b`.
#[inline(always)]
fn either<const W: usize>(neg: Mask<W>, a: Mask<W>, b: Mask<W>) -> Mask<W> {
    (a & neg) | b.and_not(neg)
}

/// Lane `l` of three lane registers as a vector.
#[inline(always)]
fn lane<const W: usize>(c: &[F32s<W>; 3], l: usize) -> Vec3A {
    Vec3A::new(c[0].0[l], c[1].0[l], c[2].0[l])
}

#[inline(always)]
fn build_lanes<const W: usize>(
    origin: [&[f32]; 3],
    dir: [&[f32]; 3],
    i: usize,
    tmax: &impl Fn(usize) -> f32,
    out: &mut [MaybeUninit<StreamRay>],
) {
    let load = |c: &[f32]| F32s::<W>::from_slice(&c[i..]);
    let o = [load(origin[0]), load(origin[1]), load(origin[2])];
    let d = [load(dir[0]), load(dir[1]), load(dir[2])];
    let splat = F32s::<W>::splat;
    let (zero, one) = (splat(0.0), splat(1.0));
    let ((ix, nx), (iy, ny), (iz, nz)) = (box_inverse(d[0]), box_inverse(d[1]), box_inverse(d[2]));

    // `geometry::permutation` and `ShearedRay::new`: kz the dominant axis, (kx, ky) the other
    // two, swapped when dir[kz] < 0; as one-hot lane masks per source axis.
    let (ax, ay, az) = (d[0].abs(), d[1].abs(), d[2].abs());
    let gt_xy = ax.gt(ay);
    let kz0 = gt_xy & ax.gt(az);
    let kz1 = ay.gt(az).and_not(gt_xy);
    let kz2 = !(kz0 | kz1);
    let d_kz = pick([kz0, kz1, kz2], &d);
    let neg = d_kz.lt(zero);
    let kx = [
        either(neg, kz1, kz2),
        either(neg, kz2, kz0),
        either(neg, kz0, kz1),
    ];
    let ky = [
        either(neg, kz2, kz1),
        either(neg, kz0, kz2),
        either(neg, kz1, kz0),
    ];
    let kz = [kz0, kz1, kz2];
    let sz = one / d_kz;
    let minus_sx = -(pick(kx, &d) * sz);
    let minus_sy = -(pick(ky, &d) * sz);
    // Column j of the matrix: (row x, row y, row z) entries for source axis j; every entry is
    // one of 1, -sx, -sy, sz or 0 (the masks are one-hot per row).
    let mut col = [[zero; 3]; 3];
    for j in 0..3 {
        col[j] = [
            kx[j].select(one, kz[j].select(minus_sx, zero)),
            ky[j].select(one, kz[j].select(minus_sy, zero)),
            kz[j].select(sz, zero),
        ];
    }
    let inv = [ix, iy, iz];
    for (l, ray) in out.iter_mut().enumerate().take(W) {
        let negative = (nx >> l & 1) | (ny >> l & 1) << 1 | (nz >> l & 1) << 2;
        ray.write(StreamRay {
            sheared: ShearedRay::from_parts(
                lane(&o, l),
                lane(&d, l),
                Mat3A::from_cols(lane(&col[0], l), lane(&col[1], l), lane(&col[2], l)),
            ),
            inv_dir: lane(&inv, l),
            tmax: tmax(i + l),
            negative,
        });
    }
}

/// Bit c set for every nonzero byte c of `meta` (a child slot in use), without a branch or a
/// loop: bit 7 of each byte becomes "the byte is nonzero", and one multiply gathers the eight.
#[inline(always)]
fn occupied_slots(meta: [u8; 8]) -> u32 {
    const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    let m = u64::from_le_bytes(meta);
    let nonzero = ((m & LOW7) + LOW7 | m) >> 7 & 0x0101_0101_0101_0101;
    (nonzero.wrapping_mul(0x0102_0408_1020_4080) >> 56) as u32
}

/// A node's child planes in its local grid as f32, indexed [axis][min, max][child].
struct DecodedNode {
    planes: [[[f32; 8]; 2]; 3],
    extent: Vec3A,
    p: Vec3A,
    /// Bit c set for every occupied child slot.
    occupied: u32,
}

impl DecodedNode {
    #[inline(always)]
    fn of(node: &CwBvhNode) -> DecodedNode {
        let q = |v: &[u8; 8]| F32s::<8>::from_fn(|c| v[c] as f32).0;
        DecodedNode {
            planes: [
                [q(&node.child_min_x), q(&node.child_max_x)],
                [q(&node.child_min_y), q(&node.child_max_y)],
                [q(&node.child_min_z), q(&node.child_max_z)],
            ],
            extent: node.compute_extent(),
            p: Vec3A::from(node.p),
            occupied: occupied_slots(node.child_meta),
        }
    }

    /// Bit c set when `ray` enters child c's box within (BOX_TMIN, tmax), tested in lanes of
    /// the kernel's width `W` (one 8-lane pass at 8 and 16, two 4-lane passes at 4).
    #[inline(always)]
    fn child_hits<const W: usize>(&self, ray: &StreamRay, tmax: f32) -> u32 {
        if W >= 8 {
            self.child_hits_in::<8>(ray, tmax)
        } else {
            self.child_hits_in::<4>(ray, tmax)
        }
    }

    #[inline(always)]
    fn child_hits_in<const H: usize>(&self, ray: &StreamRay, tmax: f32) -> u32 {
        let adj_inv = self.extent * ray.inv_dir;
        let adj_origin = (self.p - ray.sheared.origin) * ray.inv_dir;
        let splat = F32s::<H>::splat;
        let mut mask = 0;
        let mut first = 0;
        while first < 8 {
            let mut near = [splat(0.0); 3];
            let mut far = [splat(0.0); 3];
            for a in 0..3 {
                let k = (ray.negative >> a & 1) as usize;
                let (inv, org) = (splat(adj_inv[a]), splat(adj_origin[a]));
                near[a] = F32s::from_slice(&self.planes[a][k][first..]) * inv + org;
                far[a] = F32s::from_slice(&self.planes[a][1 - k][first..]) * inv + org;
            }
            let tmin = near[0].max(near[1].max(near[2])).max(splat(BOX_TMIN));
            let tmax = far[0].min(far[1].min(far[2])).min(splat(tmax));
            mask |= tmin.le(tmax).bitmask() << first;
            first += H;
        }
        mask & self.occupied
    }
}

/// Per child slot c, bit l set when ray `chunk[l]` enters child c's box within (BOX_TMIN,
/// `tmax` lane l): the rays in lanes, one child at a time, with the operations `child_hits`
/// performs per ray (the near and far planes picked by the ray's signs), so each ray enters
/// the same children. Lanes past `chunk.len()` repeat its last ray and are cleared.
#[inline(always)]
fn chunk_child_hits<const W: usize>(
    decoded: &DecodedNode,
    rays: &[StreamRay],
    chunk: &[u32],
    tmax: F32s<W>,
) -> [u32; 8] {
    let last = chunk.len() - 1;
    let first = &rays[chunk[0] as usize];
    let (mut origin, mut inv) = ([&first.sheared.origin; W], [&first.inv_dir; W]);
    let mut negative = [0u32; W];
    for l in 0..W {
        let ray = &rays[chunk[l.min(last)] as usize];
        origin[l] = &ray.sheared.origin;
        inv[l] = &ray.inv_dir;
        negative[l] = ray.negative;
    }
    let (origin, inv) = (transpose_xyz(origin), transpose_xyz(inv));
    let splat = F32s::<W>::splat;
    let (p, extent) = (decoded.p, decoded.extent);
    let mut adj_inv = [splat(0.0); 3];
    let mut adj_origin = [splat(0.0); 3];
    let mut neg = [Mask([0; W]); 3];
    for a in 0..3 {
        adj_inv[a] = splat(extent[a]) * inv[a];
        adj_origin[a] = (splat(p[a]) - origin[a]) * inv[a];
        for l in 0..W {
            neg[a].0[l] = (negative[l] >> a & 1).wrapping_neg();
        }
    }
    let valid = ((1u64 << chunk.len()) - 1) as u32;
    let mut hits = [0u32; 8];
    for c in bits(decoded.occupied) {
        let mut near = [splat(0.0); 3];
        let mut far = [splat(0.0); 3];
        for a in 0..3 {
            let (lo, hi) = (
                splat(decoded.planes[a][0][c]),
                splat(decoded.planes[a][1][c]),
            );
            near[a] = neg[a].select(hi, lo) * adj_inv[a] + adj_origin[a];
            far[a] = neg[a].select(lo, hi) * adj_inv[a] + adj_origin[a];
        }
        let tmin = near[0].max(near[1].max(near[2])).max(splat(BOX_TMIN));
        let t_far = far[0].min(far[1].min(far[2])).min(tmax);
        hits[c] = tmin.le(t_far).bitmask() & valid;
    }
    hits
}

/// The entries of `list` (chunks of W, `masks[k]` the chunk k's per-child lane bits) entering
/// each child whose bit is set in `children`, in list order, child after child in `out` (one
/// vector compress per chunk and child). Returns each child's range of `out`; `alloc` gets the
/// total and gives `out` with 16 entries more than that.
#[inline(always)]
fn split_chunks<'o, const W: usize>(
    list: &[u32],
    masks: &[[u32; 8]],
    children: u32,
    alloc: impl FnOnce(usize) -> &'o mut [u32],
) -> (&'o [u32], [std::ops::Range<usize>; 8]) {
    let mut count = [0usize; 8];
    for c in bits(children) {
        count[c] = masks.iter().map(|m| m[c].count_ones() as usize).sum();
    }
    let mut start = [0usize; 8];
    for c in 1..8 {
        start[c] = start[c - 1] + count[c - 1];
    }
    let out = alloc(start[7] + count[7]);
    let mut ids = [0u32; 16];
    for c in bits(children) {
        let mut at = start[c];
        for (chunk, m) in list.chunks(W).zip(masks) {
            at = compress_chunk::<W>(chunk, m[c], out, at, &mut ids);
        }
    }
    let mut ranges: [std::ops::Range<usize>; 8] = Default::default();
    for c in 0..8 {
        ranges[c] = start[c]..start[c] + count[c];
    }
    (out, ranges)
}

/// The entries of `chunk` (at most W <= 16) whose bit in `keep` is set to `out[at..]`, by
/// `simd::compress16` at 16 lanes and `simd::compress8` below (which may write 16 and 8
/// entries); `pad` holds a chunk shorter than the compress.
#[inline(always)]
fn compress_chunk<const W: usize>(
    chunk: &[u32],
    keep: u32,
    out: &mut [u32],
    at: usize,
    pad: &mut [u32; 16],
) -> usize {
    let width = if W > 8 { 16 } else { 8 };
    let ids: &[u32] = if chunk.len() == width {
        chunk
    } else {
        pad[..chunk.len()].copy_from_slice(chunk);
        &pad[..width]
    };
    if width == 16 {
        crate::simd::compress16::<W>(ids.try_into().unwrap(), keep, out, at)
    } else {
        crate::simd::compress8::<W>(ids.try_into().unwrap(), keep, out, at)
    }
}

/// The BVH slots of leaf child `c` of `node`.
#[inline(always)]
fn leaf_slots(node: &CwBvhNode, c: usize) -> std::ops::Range<usize> {
    let meta = node.child_meta[c] as u32;
    let first = (node.primitive_base_idx + (meta & 0x1f)) as usize;
    first..first + ((meta >> 5) & 7).count_ones() as usize
}

/// The slot index (0..8) internal child `c` of `node` is stored under, or None for a leaf or an
/// empty child.
#[inline(always)]
fn inner_slot(node: &CwBvhNode, c: usize) -> Option<u32> {
    let meta = node.child_meta[c] as u32;
    (node.imask as u32 >> c & 1 != 0).then(|| (meta & 0x1f) - 24)
}

/// The node index of internal child `c` of `node` (children are stored in slot order).
#[inline(always)]
fn inner_child(node: &CwBvhNode, c: usize) -> usize {
    let slot = (node.child_meta[c] & 0x1f) as u32 - 24;
    (node.child_base_idx + (node.imask as u32 & ((1u32 << slot) - 1)).count_ones()) as usize
}

/// obvhs's `CwBvhNode::intersect_ray` answer (Ylitie et al.'s hit mask: internal children's
/// traversal-order bits in 24..32, leaf primitives' unary counts in 0..24) from the same box test
/// in lanes of the kernel's width (`DecodedNode::child_hits`: the planes widened to f32 eight at a
/// time, where obvhs builds them four scalars at a time), so the same children are entered.
#[inline(always)]
fn node_hits<const W: usize>(node: &CwBvhNode, ray: &StreamRay, tmax: f32, oct_inv4: u32) -> u32 {
    let entered = DecodedNode::of(node).child_hits::<W>(ray, tmax);
    let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
    let mut hit_mask = 0;
    for c in bits(entered) {
        let child_bits = (child_bits8 >> (8 * c)) as u32 & 0xff;
        hit_mask |= child_bits << ((bit_index8 >> (8 * c)) as u32 & 0xff);
    }
    hit_mask
}

/// Iterates the set bits of `mask`, lowest first.
#[inline(always)]
fn bits(mut mask: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let c = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            c
        })
    })
}

/// What a stream query does with the rays and leaves `Accel::traverse_stream` brings it.
trait StreamQuery {
    /// Internal children are pushed near first for the first ray of their list.
    const NEAR_FIRST: bool;
    /// A ray can be finished by a leaf (then `finished` is asked after the node's leaves).
    const CAN_FINISH: bool;
    /// The tmax of ray `r`'s box tests, or None when the ray needs no more work.
    fn box_tmax(&self, rays: &[StreamRay], r: usize) -> Option<f32>;
    /// Tests leaf child `c` of `node` against the rays `idx`.
    fn leaf<const W: usize>(
        &mut self,
        accel: &Accel,
        node: &CwBvhNode,
        c: usize,
        rays: &[StreamRay],
        idx: &[u32],
    );
    /// Ray `r` is answered and enters no more nodes.
    fn finished(&self, r: usize) -> bool;
    /// The per-ray query of ray `r`'s single-ray walks (`Accel::walk_interleaved`: the same box
    /// and primitive tests as obvhs's single-ray traversal), or None when the ray needs no more
    /// work.
    type Single: SingleQuery;
    fn single(&self, rays: &[StreamRay], r: usize) -> Option<Self::Single>;
    /// Takes ray `r`'s answer from one of its single-ray walks.
    fn single_done(&mut self, r: usize, answer: Self::Single);
}

/// What single-ray traversal (`Accel::walk_single`) does at each primitive slot it reaches.
pub(super) trait SingleQuery {
    /// The box tests' tmax now.
    fn tmax(&self) -> f32;
    /// Tests slot `slot`; true stops the traversal.
    fn test(&mut self, accel: &Accel, ray: &StreamRay, slot: usize) -> bool;
    /// Whether `test_group` is worth gathering triangles into lanes for.
    const LANE_GROUPS: bool = false;
    /// Tests the triangles of `group` against the ray in every lane of `lanes`; true stops the
    /// traversal. The answer may not depend on the order the slots are tested in (the queries'
    /// tie rules see to it). By default one slot at a time.
    #[inline(always)]
    fn test_group<const W: usize>(
        &mut self,
        accel: &Accel,
        ray: &StreamRay,
        _lanes: &Lanes<W>,
        group: &TriangleGroup<W>,
    ) -> bool {
        for l in bits(group.valid) {
            if self.test(accel, ray, group.slots[l] as usize) {
                return true;
            }
        }
        false
    }
}

/// Tests the slots `base + b` for the set bits b of `prims`; true stops the traversal. Two or
/// more triangles go W at a time to `SingleQuery::test_group` where the query has it.
#[inline(always)]
fn test_prims<const W: usize, Q: SingleQuery>(
    query: &mut Q,
    accel: &Accel,
    ray: &StreamRay,
    base: u32,
    mut prims: u32,
) -> bool {
    if !Q::LANE_GROUPS || accel.has_spheres || prims.count_ones() < 2 {
        return test_one_by_one(query, accel, ray, base, prims);
    }
    let lanes = Lanes::<W>::splat(&ray.sheared);
    while prims != 0 {
        let group = accel.slot_triangles::<W>(base, &mut prims);
        if query.test_group(accel, ray, &lanes, &group) {
            return true;
        }
    }
    false
}

/// Up to W triangle slots in lanes: their slot numbers (a short group repeats its last), the
/// mask of lanes that hold one, and their vertices (`v[k][axis]`, lane l for slot l).
pub(super) struct TriangleGroup<const W: usize> {
    slots: [u32; W],
    valid: u32,
    v: [[F32s<W>; 3]; 3],
}

/// `test_prims` one slot at a time, the highest first.
#[inline(always)]
fn test_one_by_one<Q: SingleQuery + ?Sized>(
    query: &mut Q,
    accel: &Accel,
    ray: &StreamRay,
    base: u32,
    mut prims: u32,
) -> bool {
    while prims != 0 {
        let b = 31 - prims.leading_zeros();
        prims &= !(1 << b);
        if query.test(accel, ray, (base + b) as usize) {
            return true;
        }
    }
    false
}

/// Keeps in its copy of the ray's `ClosestSoFar` what `closer_hit` keeps, so the answer is the
/// stream's.
pub(super) struct ClosestSingle(pub(super) ClosestSoFar);

impl SingleQuery for ClosestSingle {
    #[inline(always)]
    fn tmax(&self) -> f32 {
        self.0.t
    }

    #[inline(always)]
    fn test(&mut self, accel: &Accel, ray: &StreamRay, slot: usize) -> bool {
        accel.closer_hit(&ray.sheared, slot, &mut self.0);
        false
    }

    const LANE_GROUPS: bool = true;

    /// Each lane that hits beats the answer so far (its range is that answer's, with the tie
    /// rule); the closest of them, ties to the lowest slot, is the answer `closer_hit` one slot
    /// at a time would reach. The lanes' rare cases take `closer_hit`.
    #[inline(always)]
    fn test_group<const W: usize>(
        &mut self,
        accel: &Accel,
        ray: &StreamRay,
        lanes: &Lanes<W>,
        group: &TriangleGroup<W>,
    ) -> bool {
        let so_far = self.0.slot as i32;
        let mut tie = Mask([0; W]);
        for l in 0..W {
            tie.0[l] = ((so_far > group.slots[l] as i32) as u32).wrapping_neg();
        }
        let got = lanes.triangles(&group.v, F32s::splat(self.0.t), tie);
        for l in bits(got.hit & group.valid) {
            let (t, slot) = (got.t[l], group.slots[l]);
            if t < self.0.t || (t == self.0.t && slot < self.0.slot) {
                self.0 = ClosestSoFar {
                    t,
                    slot,
                    b1: got.b1[l],
                    b2: got.b2[l],
                };
            }
        }
        for l in bits(got.fallback & group.valid) {
            accel.closer_hit(&ray.sheared, group.slots[l] as usize, &mut self.0);
        }
        false
    }
}

/// Where one ray's single-ray walk stands (`Accel::walk_single`): the query, the box tests'
/// tmax, obvhs's octant code, the node group and the primitives to visit next, and the stack of
/// groups still to visit.
pub(super) struct Walker<Q> {
    query: Q,
    /// The ray's index in the stream.
    ray: u32,
    tmax: f32,
    /// obvhs's octant code: per byte, 7 - (the octant's bits) (x = 4, y = 2, z = 1).
    oct_inv4: u32,
    /// (first child index, hit bits 24..31 | the parent's imask): the root alone is "child 0 of
    /// a node with no internal children" at index `root`.
    group: (u32, u32),
    prims: (u32, u32),
    depth: usize,
    stack: [(u32, u32); 32],
}

impl<Q: SingleQuery> Walker<Q> {
    /// The walk of `ray` (the stream's ray `r`) from node `root`.
    #[inline(always)]
    fn new(root: usize, r: usize, ray: &StreamRay, query: Q) -> Walker<Q> {
        let octant =
            7 - (((ray.negative & 1) << 2) | (ray.negative & 2) | ((ray.negative >> 2) & 1));
        Walker {
            tmax: query.tmax(),
            query,
            ray: r as u32,
            oct_inv4: octant * 0x0101_0101,
            group: (root as u32, 0x8000_0000u32),
            prims: (0, 0),
            depth: 0,
            stack: [(0, 0); 32],
        }
    }
}

impl<Q: SingleQuery> SingleQuery for &mut Q {
    #[inline(always)]
    fn tmax(&self) -> f32 {
        (**self).tmax()
    }

    #[inline(always)]
    fn test(&mut self, accel: &Accel, ray: &StreamRay, slot: usize) -> bool {
        (**self).test(accel, ray, slot)
    }
}

/// (blocked, the ray's tmax)
pub(super) struct OccludedSingle(pub(super) bool, pub(super) f32);

impl SingleQuery for OccludedSingle {
    #[inline(always)]
    fn tmax(&self) -> f32 {
        self.1
    }

    #[inline(always)]
    fn test(&mut self, accel: &Accel, ray: &StreamRay, slot: usize) -> bool {
        let (mut b1, mut b2) = (0.0, 0.0);
        let t = if accel.has_spheres {
            accel.slot_test(&ray.sheared, self.1, false, slot, &mut b1, &mut b2)
        } else {
            intersect_triangle(&ray.sheared, &accel.vertices(slot), 0.0, self.1)
                .map_or(f32::INFINITY, |h| h.t)
        };
        self.0 = t < self.1;
        self.0
    }

    const LANE_GROUPS: bool = true;

    /// Any lane that hits blocks the ray; the lanes' rare cases take the scalar test.
    #[inline(always)]
    fn test_group<const W: usize>(
        &mut self,
        accel: &Accel,
        ray: &StreamRay,
        lanes: &Lanes<W>,
        group: &TriangleGroup<W>,
    ) -> bool {
        let got = lanes.triangles(&group.v, F32s::splat(self.1), Mask([0; W]));
        self.0 = got.hit & group.valid != 0;
        for l in bits(got.fallback & group.valid) {
            let tri = &accel.vertices(group.slots[l] as usize);
            self.0 |= intersect_triangle(&ray.sheared, tri, 0.0, self.1).is_some();
        }
        self.0
    }
}

/// Any-hit: a ray is finished once blocked; the order of the leaves does not matter.
struct Occlusion<'a> {
    occluded: &'a mut [bool],
}

impl StreamQuery for Occlusion<'_> {
    const NEAR_FIRST: bool = false;
    const CAN_FINISH: bool = true;

    #[inline(always)]
    fn box_tmax(&self, rays: &[StreamRay], r: usize) -> Option<f32> {
        // Blocked meanwhile in a subtree visited since this list was made: done.
        (!self.occluded[r]).then(|| rays[r].tmax)
    }

    #[inline(always)]
    fn leaf<const W: usize>(
        &mut self,
        accel: &Accel,
        node: &CwBvhNode,
        c: usize,
        rays: &[StreamRay],
        idx: &[u32],
    ) {
        accel.leaf_occlusion::<W>(node, c, rays, idx, self.occluded);
    }

    #[inline(always)]
    fn finished(&self, r: usize) -> bool {
        self.occluded[r]
    }

    type Single = OccludedSingle;

    #[inline(always)]
    fn single(&self, rays: &[StreamRay], r: usize) -> Option<OccludedSingle> {
        (!self.occluded[r]).then(|| OccludedSingle(false, rays[r].tmax))
    }

    #[inline(always)]
    fn single_done(&mut self, r: usize, answer: OccludedSingle) {
        self.occluded[r] |= answer.0;
    }
}

/// Closest hit: boxes are culled behind the hit found so far, so near leaves first pay.
struct Closest<'a> {
    best: &'a mut [ClosestSoFar],
}

impl StreamQuery for Closest<'_> {
    const NEAR_FIRST: bool = true;
    const CAN_FINISH: bool = false;

    #[inline(always)]
    fn box_tmax(&self, _: &[StreamRay], r: usize) -> Option<f32> {
        Some(self.best[r].t)
    }

    #[inline(always)]
    fn leaf<const W: usize>(
        &mut self,
        accel: &Accel,
        node: &CwBvhNode,
        c: usize,
        rays: &[StreamRay],
        idx: &[u32],
    ) {
        accel.leaf_closest::<W>(node, c, rays, idx, self.best);
    }

    #[inline(always)]
    fn finished(&self, _: usize) -> bool {
        false
    }

    type Single = ClosestSingle;

    #[inline(always)]
    fn single(&self, _: &[StreamRay], r: usize) -> Option<ClosestSingle> {
        Some(ClosestSingle(self.best[r]))
    }

    #[inline(always)]
    fn single_done(&mut self, r: usize, answer: ClosestSingle) {
        self.best[r].keep_closer(answer.0);
    }
}

/// One stream traversal as a lane kernel.
struct Traverse<'a, Q> {
    accel: &'a Accel,
    rays: &'a [StreamRay],
    query: Q,
    scratch: &'a Bump,
}

impl<Q: StreamQuery> Kernel for Traverse<'_, Q> {
    type Output = ();

    #[inline(always)]
    fn run<const W: usize>(mut self) {
        self.accel
            .traverse_stream::<W, Q>(self.rays, &mut self.query, self.scratch);
    }
}

impl Accel {
    /// `occluded[i] = self.occluded(ray i)` for every ray of the stream, by stream traversal at
    /// `Isa::active()`'s width. `scratch` holds the per-node ray lists (4 bytes per ray of the
    /// parent's list for every internal child entered) until the caller resets it.
    pub fn occluded_stream(&self, rays: &[StreamRay], occluded: &mut [bool], scratch: &Bump) {
        self.occluded_stream_at(Isa::active(), rays, occluded, scratch)
    }

    /// [`Accel::occluded_stream`] at vector level `isa` (the answers are the same at every level).
    pub fn occluded_stream_at(
        &self,
        isa: Isa,
        rays: &[StreamRay],
        occluded: &mut [bool],
        scratch: &Bump,
    ) {
        let occluded = &mut occluded[..rays.len()];
        occluded.fill(false);
        if !self.own_is_empty() && !rays.is_empty() {
            self.occluded_stream_own(isa, rays, occluded, scratch);
        }
        if let Some(set) = &self.instances {
            set.occluded_stream(isa, rays, occluded, scratch);
        }
    }

    pub(super) fn occluded_stream_own(
        &self,
        isa: Isa,
        rays: &[StreamRay],
        occluded: &mut [bool],
        scratch: &Bump,
    ) {
        isa.run_kernel(Traverse {
            accel: self,
            rays,
            query: Occlusion { occluded },
            scratch,
        });
    }

    /// The closest hit of every ray of the stream, by stream traversal at `Isa::active()`'s
    /// width: `hits[i]` is what `self.closest(ray i)` returns. The hit distance is the same (the
    /// same primitive tests, and boxes padded so culling never decides between hits); the
    /// primitive can differ only where two primitives report exactly the same distance, which
    /// single-ray traversal breaks by visit order and this by BVH slot order (so it does not
    /// depend on the stream's composition or the lane width).
    pub fn closest_stream(&self, rays: &[StreamRay], hits: &mut [Option<Hit>], scratch: &Bump) {
        self.closest_stream_at(Isa::active(), rays, hits, scratch)
    }

    /// [`Accel::closest_stream`] at vector level `isa` (the answers are the same at every level).
    pub fn closest_stream_at(
        &self,
        isa: Isa,
        rays: &[StreamRay],
        hits: &mut [Option<Hit>],
        scratch: &Bump,
    ) {
        let hits = &mut hits[..rays.len()];
        if self.own_is_empty() {
            hits.fill(None);
        } else if !rays.is_empty() {
            // Writes every entry.
            self.closest_stream_own(isa, rays, hits, scratch);
        }
        if let Some(set) = &self.instances {
            set.closest_stream(isa, rays, hits, scratch);
        }
    }

    /// Stream traversal of this BVH's own primitives from the closest hits found so far in
    /// `best` (whose `t` is each ray's tmax), updating them.
    pub(super) fn closest_stream_from(
        &self,
        isa: Isa,
        rays: &[StreamRay],
        best: &mut [ClosestSoFar],
        scratch: &Bump,
    ) {
        isa.run_kernel(Traverse {
            accel: self,
            rays,
            query: Closest { best },
            scratch,
        });
    }

    fn closest_stream_own(
        &self,
        isa: Isa,
        rays: &[StreamRay],
        hits: &mut [Option<Hit>],
        scratch: &Bump,
    ) {
        // Per ray: the distance found so far (the box tests' tmax) and what was hit there.
        let best = scratch.alloc_slice_fill_iter(rays.iter().map(|r| ClosestSoFar {
            t: r.tmax,
            slot: u32::MAX,
            b1: 0.0,
            b2: 0.0,
        }));
        isa.run_kernel(Traverse {
            accel: self,
            rays,
            query: Closest { best: &mut *best },
            scratch,
        });
        for (h, b) in hits.iter_mut().zip(best.iter()) {
            *h = (b.slot != u32::MAX).then(|| Hit {
                t: b.t,
                prim: self.slot_prim[b.slot as usize],
                b1: b.b1,
                b2: b.b2,
                inst: NO_INSTANCE,
            });
        }
    }

    /// The traversal both queries share: depth first from the root, each node visited once with
    /// the rays that reached it; the node's leaf children go to `query` at once, its internal
    /// children are pushed with the rays that entered them and are not finished.
    #[inline(always)]
    fn traverse_stream<const W: usize, Q: StreamQuery>(
        &self,
        rays: &[StreamRay],
        query: &mut Q,
        scratch: &Bump,
    ) {
        let n = rays.len();
        let root: &[u32] = scratch.alloc_slice_fill_iter(0..n as u32);
        let mut stack = BumpVec::new_in(scratch);
        stack.push((0usize, root));
        // Per W-entry chunk of the current node's list: per child, the lanes entering it.
        let masks = scratch.alloc_slice_fill_copy(n.div_ceil(W), [0u32; 8]);
        // The rays of every leaf child of the current node, child after child (a ray enters at
        // most the 8 children), and room for `split_chunks`'s last 16-entry store.
        let leaf_rays = scratch.alloc_slice_fill_copy(8 * n + 16, 0u32);
        // Single-ray walks waiting to be interleaved: (subtree root, ray).
        let mut pending = [(0u32, 0u32); PENDING_WALKS];
        let mut n_pending = 0;
        while let Some((node_index, list)) = stack.pop() {
            if list.len() < SINGLE_RAY_BELOW {
                // Too few rays left to share a node's decoding or fill the leaf lanes: each
                // goes on alone, without the list bookkeeping.
                for &r in list {
                    pending[n_pending] = (node_index as u32, r);
                    n_pending += 1;
                    if n_pending == PENDING_WALKS {
                        self.walk_pending::<W, Q>(rays, query, &pending);
                        n_pending = 0;
                    }
                }
                continue;
            }
            let node = &self.bvh.nodes[node_index];
            let decoded = DecodedNode::of(node);
            let imask = node.imask as u32;
            let masks = &mut masks[..list.len().div_ceil(W)];
            let mut entered = 0;
            for (chunk, m) in list.chunks(W).zip(masks.iter_mut()) {
                let mut tmax = [0.0; W];
                for l in 0..W {
                    let r = chunk[l.min(chunk.len() - 1)] as usize;
                    tmax[l] = query.box_tmax(rays, r).unwrap_or(f32::NEG_INFINITY);
                }
                *m = chunk_child_hits::<W>(&decoded, rays, chunk, F32s(tmax));
                for c in 0..8 {
                    entered |= ((m[c] != 0) as u32) << c;
                }
            }
            let mut any_inner = entered & imask;
            let any_leaf = entered & !imask;
            if any_leaf != 0 {
                let (lists, of) =
                    split_chunks::<W>(list, masks, any_leaf, |n| &mut leaf_rays[..n + 16]);
                for c in bits(any_leaf) {
                    query.leaf::<W>(self, node, c, rays, &lists[of[c].clone()]);
                }
            }
            if Q::CAN_FINISH && any_leaf != 0 && any_inner != 0 {
                // Rays finished in this node's leaves go no further.
                let mut still = 0;
                for (chunk, m) in list.chunks(W).zip(masks.iter_mut()) {
                    let mut open = 0;
                    for (l, &r) in chunk.iter().enumerate() {
                        open |= (!query.finished(r as usize) as u32) << l;
                    }
                    for c in bits(any_inner) {
                        m[c] &= open;
                        still |= ((m[c] != 0) as u32) << c;
                    }
                }
                any_inner = still;
            }
            let mut order = [0, 1, 2, 3, 4, 5, 6, 7];
            if Q::NEAR_FIRST && any_inner != 0 {
                // Far to near for the first ray's octant (obvhs's order, popped near first), so
                // the stream tends to find near hits first and cull behind them.
                let octant = 7 - rays[list[0] as usize].negative;
                order.sort_unstable_by_key(|&c| inner_slot(node, c).map_or(0, |s| s ^ octant));
            }
            if any_inner != 0 {
                let (lists, of) = split_chunks::<W>(list, masks, any_inner, |n| {
                    scratch.alloc_slice_fill_copy(n + 16, 0u32)
                });
                for c in order.into_iter().filter(|&c| any_inner >> c & 1 != 0) {
                    stack.push((inner_child(node, c), &lists[of[c].clone()]));
                }
            }
        }
        self.walk_pending::<W, Q>(rays, query, &pending[..n_pending]);
    }

    /// The single-ray walks `pending` ((subtree root, ray) pairs) interleaved, each starting
    /// from the ray's answer so far; each answer goes back to `query`. A ray's answer does not
    /// depend on the order its subtrees are walked in (`Accel::closer_hit`), so walks can wait
    /// for a batch to fill.
    #[inline(always)]
    fn walk_pending<const W: usize, Q: StreamQuery>(
        &self,
        rays: &[StreamRay],
        query: &mut Q,
        pending: &[(u32, u32)],
    ) {
        let mut walkers = [const { None }; PENDING_WALKS];
        for (w, &(node, r)) in walkers.iter_mut().zip(pending) {
            let r = r as usize;
            *w = query
                .single(rays, r)
                .map(|q| Walker::new(node as usize, r, &rays[r], q));
        }
        self.walk_interleaved::<W, _>(rays, &mut walkers);
        for w in walkers.into_iter().flatten() {
            query.single_done(w.ray as usize, w.query);
        }
    }

    /// Depth-first single-ray traversal of the subtree under node `root` (the compressed-wide
    /// BVH walk of Ylitie et al. 2017, with obvhs's node test, so it reaches the leaves obvhs's
    /// own traversal reaches): every primitive slot the ray reaches goes to `query`, which says
    /// when to stop. When a node is tested, the children and primitives it lets the ray into are
    /// prefetched together, so their cache misses overlap instead of following one another.
    #[inline(always)]
    pub(super) fn walk_single<const W: usize>(
        &self,
        root: usize,
        ray: &StreamRay,
        query: &mut impl SingleQuery,
    ) {
        let mut walker = Walker::new(root, 0, ray, query);
        while !self.walk_step::<W, _>(ray, &mut walker) {}
    }

    /// `walk_single` for several rays at once, a step of each in turn: each step tests the
    /// primitives and prefetches the nodes the previous step of the same ray let it into, so
    /// one ray's cache misses are in flight while the others compute. Every ray takes exactly
    /// its own `walk_single` steps, so every answer is the same.
    #[inline(always)]
    fn walk_interleaved<const W: usize, Q: SingleQuery>(
        &self,
        rays: &[StreamRay],
        walkers: &mut [Option<Walker<Q>>],
    ) {
        let mut active = 0u32;
        for (k, w) in walkers.iter().enumerate() {
            active |= (w.is_some() as u32) << k;
        }
        while active != 0 {
            let mut left = active;
            while left != 0 {
                let k = left.trailing_zeros() as usize;
                left &= left - 1;
                if let Some(w) = &mut walkers[k] {
                    if self.walk_step::<W, _>(&rays[w.ray as usize], w) {
                        active &= !(1 << k);
                    }
                }
            }
        }
    }

    /// One step of a single-ray walk: the primitives the last node visit let the ray into, then
    /// the next node (or the next group from the stack). True when the walk is over.
    #[inline(always)]
    fn walk_step<const W: usize, Q: SingleQuery>(
        &self,
        ray: &StreamRay,
        w: &mut Walker<Q>,
    ) -> bool {
        let nodes = &self.bvh.nodes;
        if w.prims.1 != 0 {
            let (base, prims) = w.prims;
            w.prims.1 = 0;
            // Four lanes at every level: the leaves a node visit reaches hold a few triangles,
            // so 8 or 16 lanes would run mostly empty (docs/optimisation-notes.md).
            if test_prims::<4, _>(&mut w.query, self, ray, base, prims) {
                return true;
            }
            w.tmax = w.query.tmax();
        }
        let oct_inv4 = w.oct_inv4;
        if w.group.1 & 0xff00_0000 != 0 {
            let bits = w.group.1;
            let offset = 31 - bits.leading_zeros();
            w.group.1 &= !(1 << offset);
            if w.group.1 & 0xff00_0000 != 0 {
                w.stack[w.depth] = w.group;
                w.depth += 1;
            }
            let slot = (offset - 24) ^ (oct_inv4 & 0xff);
            let index = w.group.0 + (bits & !(u32::MAX << slot)).count_ones();
            let node = &nodes[index as usize];
            let hits = node_hits::<W>(node, ray, w.tmax, oct_inv4);
            w.group = (
                node.child_base_idx,
                (hits & 0xff00_0000) | node.imask as u32,
            );
            w.prims = (node.primitive_base_idx, hits & 0x00ff_ffff);
            let mut inner = hits >> 24;
            while inner != 0 {
                let c = inner.trailing_zeros();
                inner &= inner - 1;
                let slot = c ^ (oct_inv4 & 7);
                let rel = (node.imask as u32 & !(u32::MAX << slot)).count_ones();
                let child = &nodes[(node.child_base_idx + rel) as usize];
                // 80 bytes: its first and last fields cover the lines it spans but rarely one.
                crate::simd::prefetch(child);
                crate::simd::prefetch(&child.child_max_z);
            }
            let mut leaf = w.prims.1;
            while leaf != 0 {
                let b = leaf.trailing_zeros();
                leaf &= leaf - 1;
                // (The instances' top level has no primitive data.)
                if let Some(d) = self.slot_data.get((w.prims.0 + b) as usize) {
                    // 36 bytes: often across two lines.
                    crate::simd::prefetch(&d[0]);
                    crate::simd::prefetch(&d[8]);
                }
            }
        } else {
            w.group.1 = 0;
        }
        if w.prims.1 == 0 && w.group.1 & 0xff00_0000 == 0 {
            if w.depth == 0 {
                return true;
            }
            w.depth -= 1;
            w.group = w.stack[w.depth];
        }
        false
    }

    /// Marks the rays `idx` (all reaching leaf child `c` of `node`) that a primitive of the leaf
    /// blocks: W rays at a time (`lanes`), the triangle test's rare cases one ray at a time,
    /// each lane answering as `Accel::occluded`'s test would.
    #[inline(always)]
    fn leaf_occlusion<const W: usize>(
        &self,
        node: &CwBvhNode,
        c: usize,
        rays: &[StreamRay],
        idx: &[u32],
        occluded: &mut [bool],
    ) {
        for chunk in idx.chunks(W) {
            let (lanes, at, valid) = self.gather_chunk::<W>(rays, chunk);
            let tmax = F32s::<W>::from_fn(|l| rays[at[l]].tmax);
            let mut open = valid;
            for slot in leaf_slots(node, c) {
                if open == 0 {
                    break;
                }
                let got = self.lane_test(&lanes, slot, tmax, Mask([0; W]));
                open &= !got.hit;
                for l in bits(got.fallback & open) {
                    let ray = &rays[at[l]];
                    if intersect_triangle(&ray.sheared, &self.vertices(slot), 0.0, ray.tmax)
                        .is_some()
                    {
                        open &= !(1 << l);
                    }
                }
            }
            for l in bits(valid & !open) {
                occluded[at[l]] = true;
            }
        }
    }

    /// Updates the closest hits of the rays `idx` (all reaching leaf child `c` of `node`) with
    /// the leaf's primitives: W rays at a time (`lanes`), the triangle test's rare cases
    /// through `closer_hit`, each lane deciding as `Accel::closest` would.
    #[inline(always)]
    fn leaf_closest<const W: usize>(
        &self,
        node: &CwBvhNode,
        c: usize,
        rays: &[StreamRay],
        idx: &[u32],
        best: &mut [ClosestSoFar],
    ) {
        for chunk in idx.chunks(W) {
            let (lanes, at, valid) = self.gather_chunk::<W>(rays, chunk);
            // The lanes' answers so far stay in lanes across the leaf's primitives; they go back
            // to `best` at the end, for the lanes a primitive changed.
            let (mut t, mut best_slot) = ([0.0; W], [0; W]);
            for l in 0..W {
                (t[l], best_slot[l]) = (best[at[l]].t, best[at[l]].slot);
            }
            let (mut t, mut best_slot) = (F32s(t), Mask(best_slot));
            let (mut b1, mut b2) = (F32s::splat(0.0), F32s::splat(0.0));
            let mut changed = 0;
            for slot in leaf_slots(node, c) {
                // A lower slot wins a tie with a hit so far (whose distance is finite; no hit
                // so far is slot u32::MAX, -1 as i32).
                let tie = best_slot.above_signed(slot as u32);
                let got = self.lane_test(&lanes, slot, t, tie);
                let hit = got.hit_lanes;
                t = hit.select(F32s(got.t), t);
                b1 = hit.select(F32s(got.b1), b1);
                b2 = hit.select(F32s(got.b2), b2);
                best_slot = hit.pick(Mask([slot as u32; W]), best_slot);
                changed |= got.hit;
                for l in bits(got.fallback & valid) {
                    let mut so_far = ClosestSoFar {
                        t: t.0[l],
                        slot: best_slot.0[l],
                        b1: b1.0[l],
                        b2: b2.0[l],
                    };
                    self.closer_hit(&rays[at[l]].sheared, slot, &mut so_far);
                    // (b1 and b2 lanes hold the answer only in lanes already changed: the
                    // others take all four fields only when this primitive is closer.)
                    if so_far.slot == slot as u32 {
                        (t.0[l], best_slot.0[l], b1.0[l], b2.0[l]) =
                            (so_far.t, so_far.slot, so_far.b1, so_far.b2);
                        changed |= 1 << l;
                    }
                }
            }
            for l in bits(changed & valid) {
                best[at[l]] = ClosestSoFar {
                    t: t.0[l],
                    slot: best_slot.0[l],
                    b1: b1.0[l],
                    b2: b2.0[l],
                };
            }
        }
    }

    /// The triangles of the lowest W slots `base + b` of the set bits b of `prims` (taken out
    /// of it).
    #[inline(always)]
    fn slot_triangles<const W: usize>(&self, base: u32, prims: &mut u32) -> TriangleGroup<W> {
        let mut slots = [0; W];
        let mut n = 0;
        while *prims != 0 && n < W {
            slots[n] = base + prims.trailing_zeros();
            *prims &= *prims - 1;
            n += 1;
        }
        for l in n..W {
            slots[l] = slots[n - 1];
        }
        let mut vertex = [[std::ptr::null::<f32>(); W]; 3];
        for (l, &s) in slots.iter().enumerate() {
            for (k, v) in vertex.iter_mut().enumerate() {
                v[l] = self.vertex_ptr(s as usize, k);
            }
        }
        TriangleGroup {
            slots,
            valid: ((1u64 << n) - 1) as u32,
            // SAFETY: `vertex_ptr`s are valid for 16 bytes.
            v: unsafe {
                [
                    transpose_xyz_at(vertex[0]),
                    transpose_xyz_at(vertex[1]),
                    transpose_xyz_at(vertex[2]),
                ]
            },
        }
    }

    /// BVH slot `slot` against the W rays of `lanes`, within each lane's range.
    #[inline(always)]
    fn lane_test<const W: usize>(
        &self,
        lanes: &Lanes<W>,
        slot: usize,
        tmax: F32s<W>,
        tie: Mask<W>,
    ) -> LaneHits<W> {
        let d = &self.slot_data[slot];
        if self.has_spheres && self.slot_prim[slot] >= self.first_sphere {
            lanes.sphere(Vec3A::new(d[0], d[1], d[2]), d[3], tmax, tie)
        } else {
            let splat = F32s::<W>::splat;
            let v = [
                [splat(d[0]), splat(d[1]), splat(d[2])],
                [splat(d[3]), splat(d[4]), splat(d[5])],
                [splat(d[6]), splat(d[7]), splat(d[8])],
            ];
            lanes.triangles(&v, tmax, tie)
        }
    }

    /// Up to W stream rays in lanes (a short chunk repeats its last ray; directions only when
    /// there are spheres to test), their indices, and the mask of lanes that hold a ray of the
    /// chunk.
    #[inline(always)]
    fn gather_chunk<const W: usize>(
        &self,
        rays: &[StreamRay],
        chunk: &[u32],
    ) -> (Lanes<W>, [usize; W], u32) {
        let last = chunk.len() - 1;
        let mut at = [0; W];
        for (l, a) in at.iter_mut().enumerate() {
            *a = chunk[l.min(last)] as usize;
        }
        (
            Lanes::gather(rays, at, self.has_spheres),
            at,
            ((1u64 << chunk.len()) - 1) as u32,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::BvhPrimitive;

    /// A leaf's slots tested W at a time reach the answer of one slot at a time, bit for bit, for
    /// both queries: every triangle is in the BVH twice (equal distances in two slots), rays aim
    /// at shared vertices and edges, and the answer so far is none or one a subset reached.
    #[test]
    fn lane_leaf_tests_match_one_slot_at_a_time() {
        crate::simd::at_widths!(lane_leaf_tests; 4);
    }

    fn lane_leaf_tests<const W: usize>() {
        let n = 6;
        let at = |i: usize, j: usize| Vec3A::new(i as f32 / n as f32, j as f32 / n as f32, 0.0);
        let mut prims = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                for _ in 0..2 {
                    prims.push(BvhPrimitive::Triangle([a, b, c]));
                    prims.push(BvhPrimitive::Triangle([a, c, d]));
                }
            }
        }
        let accel = Accel::build(&prims);
        let slots = accel.slot_prim.len() as u32;
        let mut next = crate::bvh::test_numbers(17);
        let mut pick = |m: u32| ((next() + 1.0) * 0.5 * m as f32) as u32 % m;
        let key = |c: &ClosestSoFar| (c.t.to_bits(), c.slot, c.b1.to_bits(), c.b2.to_bits());
        let (mut hits, mut ties) = (0, 0);
        for k in 0..3000 {
            let (i, j) = (
                1 + pick(n as u32 - 1) as usize,
                1 + pick(n as u32 - 1) as usize,
            );
            let target = match k % 3 {
                0 => at(i, j),
                1 => (at(i, j) + at(i + 1, j)) * 0.5,
                _ => at(i, j) * 0.3 + at(i + 1, j + 1) * 0.7,
            };
            let o = target + Vec3A::new(0.3, -0.2, 1.0) * (0.5 + pick(100) as f32 * 0.01);
            let tmax = if k % 5 == 0 { 0.9 } else { f32::INFINITY };
            let ray = StreamRay::new(o, target - o, tmax);
            let base = pick(slots - 24);
            let prims = pick(1 << 24) | 1 << pick(24);
            let none = ClosestSoFar {
                t: tmax,
                slot: u32::MAX,
                b1: 0.0,
                b2: 0.0,
            };
            let mut part = ClosestSingle(none);
            test_one_by_one(&mut part, &accel, &ray, base, prims & pick(1 << 24));
            for start in [none, part.0] {
                let mut lanes = ClosestSingle(start);
                test_prims::<W, _>(&mut lanes, &accel, &ray, base, prims);
                let mut one = ClosestSingle(start);
                test_one_by_one(&mut one, &accel, &ray, base, prims);
                assert_eq!(key(&lanes.0), key(&one.0), "W {W} ray {k}: {ray:?}");
                hits += (one.0.slot != start.slot) as usize;
                ties += (one.0.slot != start.slot && one.0.t == start.t) as usize;
            }
            let mut lanes = OccludedSingle(false, tmax);
            let mut one = OccludedSingle(false, tmax);
            let stop = test_prims::<W, _>(&mut lanes, &accel, &ray, base, prims);
            assert_eq!(stop, test_one_by_one(&mut one, &accel, &ray, base, prims));
            assert_eq!(lanes.0, one.0, "W {W} ray {k}");
        }
        // The cases reach hits, and hits at the distance of the answer so far.
        assert!(hits > 500 && ties > 20, "W {W}: {hits} hits, {ties} ties");
    }

    #[test]
    fn occupied_slots_are_the_nonzero_bytes() {
        let mut next = crate::bvh::test_numbers(5);
        for k in 0..2000 {
            let meta: [u8; 8] = std::array::from_fn(|c| match (k + c) % 4 {
                0 => 0,
                1 => 0x80,
                2 => 1,
                _ => ((next() + 1.0) * 127.9) as u8,
            });
            let want = (0..8).fold(0, |m, c| m | ((meta[c] != 0) as u32) << c);
            assert_eq!(occupied_slots(meta), want, "{meta:?}");
        }
        assert_eq!(occupied_slots([0; 8]), 0);
        assert_eq!(occupied_slots([0xff; 8]), 0xff);
    }

    /// A deterministic scatter of triangles (some sharing edges, some degenerate) and spheres.
    fn scene(with_spheres: bool, n: usize) -> Vec<BvhPrimitive> {
        let mut next = crate::bvh::test_numbers(3);
        let mut prims = Vec::new();
        for i in 0..n {
            let c = Vec3A::new(next(), next(), next()) * 4.0;
            let a = c + Vec3A::new(next(), next(), next());
            let b = c + Vec3A::new(next(), next(), next());
            prims.push(BvhPrimitive::Triangle([c, a, b]));
            // A neighbour sharing the edge (c, a), and every 7th a sliver.
            let d = c + Vec3A::new(next(), next(), next());
            prims.push(BvhPrimitive::Triangle([a, c, d]));
            if i % 7 == 0 {
                prims.push(BvhPrimitive::Triangle([c, a, a]));
            }
        }
        if with_spheres {
            for _ in 0..n / 4 {
                prims.push(BvhPrimitive::Sphere {
                    center: Vec3A::new(next(), next(), next()) * 4.0,
                    radius: 0.2 + 0.5 * next().abs(),
                });
            }
        }
        prims
    }

    /// Rays from everywhere to everywhere, aimed at vertices and edges, axis-aligned, tiny and
    /// huge, with finite and infinite tmax.
    fn rays(prims: &[BvhPrimitive], n: usize) -> Vec<StreamRay> {
        let mut next = crate::bvh::test_numbers(4);
        let verts: Vec<Vec3A> = prims
            .iter()
            .flat_map(|p| match *p {
                BvhPrimitive::Triangle(v) => v.to_vec(),
                BvhPrimitive::Sphere { center, .. } => vec![center],
            })
            .collect();
        (0..n)
            .map(|i| {
                let o = Vec3A::new(next(), next(), next()) * 6.0;
                let target = match i % 4 {
                    0 => verts[i % verts.len()],
                    1 => (verts[i % verts.len()] + verts[(i + 1) % verts.len()]) * 0.5,
                    _ => Vec3A::new(next(), next(), next()) * 6.0,
                };
                let mut dir = target - o;
                if i % 11 == 0 {
                    dir = Vec3A::new(0.0, 0.0, -1.0);
                }
                if i % 13 == 0 {
                    dir *= 1e-3;
                }
                let tmax = if i % 3 == 0 {
                    f32::INFINITY
                } else {
                    1.0 - 1e-4
                };
                StreamRay::new(o, dir, tmax)
            })
            .collect()
    }

    /// (with spheres, triangle count) of the test scenes: one leaf to a few hundred.
    const SCENES: [(bool, usize); 5] = [
        (false, 3),
        (false, 40),
        (true, 40),
        (false, 900),
        (true, 600),
    ];

    /// A hit as bits (distance, primitive, barycentrics), for exact comparison.
    fn hit_bits(h: Option<Hit>) -> Option<(u32, u32, u32, u32)> {
        h.map(|h| (h.t.to_bits(), h.prim, h.b1.to_bits(), h.b2.to_bits()))
    }

    /// The vector levels this CPU runs (each streams at its own lane width).
    fn levels() -> Vec<Isa> {
        Isa::ALL.into_iter().filter(|l| l.supported()).collect()
    }

    #[test]
    fn stream_occlusion_matches_single_ray_occlusion_exactly() {
        for (isa, (spheres, n)) in levels().into_iter().flat_map(|l| SCENES.map(|s| (l, s))) {
            let prims = scene(spheres, n);
            let accel = Accel::build(&prims);
            let rays = rays(&prims, 5000);
            let mut got = vec![true; rays.len()];
            accel.occluded_stream_at(isa, &rays, &mut got, &Bump::new());
            let mut blocked = 0;
            for (i, (r, &g)) in rays.iter().zip(&got).enumerate() {
                let want = accel.occluded(r.sheared.origin, r.sheared.dir, r.tmax);
                assert_eq!(
                    g, want,
                    "{isa}: ray {i} ({n} prims, spheres {spheres}): {r:?}"
                );
                blocked += want as usize;
            }
            // Both answers occur, so the comparison means something.
            assert!(
                blocked > 100 && blocked < rays.len() - 100,
                "{blocked} blocked"
            );
        }
    }

    #[test]
    fn stream_closest_hit_matches_single_ray_closest_hit_exactly() {
        for (isa, (spheres, n)) in levels().into_iter().flat_map(|l| SCENES.map(|s| (l, s))) {
            let prims = scene(spheres, n);
            let accel = Accel::build(&prims);
            let rays = rays(&prims, 5000);
            let mut got = vec![None; rays.len()];
            accel.closest_stream_at(isa, &rays, &mut got, &Bump::new());
            let mut hit = 0;
            for (i, (r, g)) in rays.iter().zip(&got).enumerate() {
                let want = accel.closest(r.sheared.origin, r.sheared.dir, r.tmax);
                assert_eq!(
                    hit_bits(*g),
                    hit_bits(want),
                    "{isa}: ray {i} ({n} prims, spheres {spheres}): {r:?}"
                );
                hit += want.is_some() as usize;
            }
            assert!(hit > 100 && hit < rays.len() - 100, "{hit} hit");
        }
    }

    /// Rays through shared vertices reach several primitives at exactly the same distance; both
    /// traversals must pick the lowest BVH slot among them.
    #[test]
    fn ties_go_to_the_lowest_slot() {
        // A fan of four triangles around the origin in the z = 0 plane, rays down -z through the
        // shared centre vertex and along the shared edges.
        let c = Vec3A::ZERO;
        let corners = [Vec3A::X, Vec3A::Y, -Vec3A::X, -Vec3A::Y];
        let prims: Vec<BvhPrimitive> = (0..4)
            .map(|k| BvhPrimitive::Triangle([c, corners[k], corners[(k + 1) % 4]]))
            .collect();
        let accel = Accel::build(&prims);
        let lowest_slot_prim = accel.slot_prim[0];
        for target in [c, Vec3A::new(0.5, 0.0, 0.0), Vec3A::new(0.0, -0.25, 0.0)] {
            let o = target + Vec3A::Z;
            let want = accel.closest(o, -Vec3A::Z, f32::INFINITY).unwrap();
            let mut got = [None];
            let ray = [StreamRay::new(o, -Vec3A::Z, f32::INFINITY)];
            accel.closest_stream(&ray, &mut got, &Bump::new());
            assert_eq!(got[0], Some(want));
            assert_eq!(want.t, 1.0);
            // Every primitive this ray touches sits at t = 1: the winner is the lowest slot of them.
            let touching: Vec<usize> = (0..4)
                .filter(|&s| {
                    let r = ShearedRay::new(o, -Vec3A::Z);
                    intersect_triangle(&r, &accel.vertices(s), 0.0, f32::INFINITY).is_some()
                })
                .collect();
            assert!(touching.len() >= 2, "{target}: {touching:?}");
            assert_eq!(want.prim, accel.slot_prim[touching[0]]);
            if target == c {
                assert_eq!(want.prim, lowest_slot_prim);
            }
        }
    }

    /// Walks of one ray's subtrees wait in a batch and merge their answers (`keep_closer`):
    /// through the shared vertices and edges of a big grid, where each ray touches several
    /// triangles at one distance in different subtrees, the merged answer is still the per-ray
    /// query's lowest slot, bit for bit, at every level.
    #[test]
    fn batched_walks_keep_ties_at_the_lowest_slot() {
        let n = 40;
        let at = |i: usize, j: usize| Vec3A::new(i as f32 / n as f32, j as f32 / n as f32, 0.0);
        let mut prims = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                prims.push(BvhPrimitive::Triangle([a, b, c]));
                prims.push(BvhPrimitive::Triangle([a, c, d]));
            }
        }
        let accel = Accel::build(&prims);
        let mut next = crate::bvh::test_numbers(11);
        let rays: Vec<StreamRay> = (0..6000)
            .map(|k| {
                let (i, j) = (1 + k % (n - 1), 1 + (k / 7) % (n - 1));
                // Grid vertices (six triangles meet), edge midpoints (two) and diagonals.
                let target = match k % 3 {
                    0 => at(i, j),
                    1 => (at(i, j) + at(i + 1, j)) * 0.5,
                    _ => (at(i, j) + at(i + 1, j + 1)) * 0.5,
                };
                let o = target + Vec3A::new(next() * 0.5, next() * 0.5, 0.5 + next().abs());
                StreamRay::new(o, target - o, f32::INFINITY)
            })
            .collect();
        for isa in levels() {
            let mut got = vec![None; rays.len()];
            accel.closest_stream_at(isa, &rays, &mut got, &Bump::new());
            let mut ties = 0;
            for (k, (r, g)) in rays.iter().zip(&got).enumerate() {
                let want = accel.closest(r.sheared.origin, r.sheared.dir, r.tmax);
                assert_eq!(hit_bits(*g), hit_bits(want), "{isa}: ray {k}: {r:?}");
                let touching = (0..accel.slot_prim.len())
                    .filter(|&s| {
                        intersect_triangle(&r.sheared, &accel.vertices(s), 0.0, f32::INFINITY)
                            .is_some_and(|h| Some(h.t) == want.map(|w| w.t))
                    })
                    .count();
                ties += (touching >= 2) as usize;
            }
            // Most rays really do reach several triangles at the winning distance.
            assert!(ties > rays.len() / 2, "{isa}: {ties} ties");
        }
        // One batch holding a walk from each of the root's subtrees per ray: where the tied
        // triangles lie in different subtrees, only the merge decides.
        let root = &accel.bvh.nodes[0];
        assert!((0..8).all(|c| root.child_meta[c] == 0 || inner_slot(root, c).is_some()));
        let children: Vec<usize> = (0..8)
            .filter(|&c| inner_slot(root, c).is_some())
            .map(|c| inner_child(root, c))
            .collect();
        assert!(children.len() >= 2);
        // The answer of the walks `pending` of a one-ray stream.
        let walked = |ray: &[StreamRay], pending: &[(u32, u32)]| {
            let mut best = [ClosestSoFar {
                t: ray[0].tmax,
                slot: u32::MAX,
                b1: 0.0,
                b2: 0.0,
            }];
            accel.walk_pending::<4, _>(ray, &mut Closest { best: &mut best }, pending);
            let b = best[0];
            (b.slot != u32::MAX).then(|| (b.t, accel.slot_prim[b.slot as usize]))
        };
        let mut across = 0;
        for (k, r) in rays.iter().enumerate() {
            let ray = std::slice::from_ref(r);
            let pending: Vec<(u32, u32)> = children.iter().map(|&c| (c as u32, 0)).collect();
            let want = accel.closest(r.sheared.origin, r.sheared.dir, r.tmax);
            let want = want.map(|w| (w.t, w.prim));
            assert_eq!(walked(ray, &pending), want, "ray {k}: {r:?}");
            // How many subtrees reach a triangle at the winning distance on their own.
            let reaching = pending
                .iter()
                .filter(|&&p| walked(ray, &[p]).map(|h| h.0) == want.map(|w| w.0))
                .count();
            across += (reaching >= 2) as usize;
        }
        assert!(across > 20, "{across} rays tie across subtrees");
        // And the merge itself: the nearer answer, at equal distances the lower slot.
        let hit = |t: f32, slot: u32| ClosestSoFar {
            t,
            slot,
            b1: slot as f32,
            b2: 0.0,
        };
        let mut so_far = hit(2.0, 5);
        so_far.keep_closer(hit(2.0, 7));
        assert_eq!(so_far.slot, 5);
        so_far.keep_closer(hit(2.0, 3));
        assert_eq!(so_far.slot, 3);
        so_far.keep_closer(hit(1.5, 9));
        assert_eq!((so_far.t, so_far.slot), (1.5, 9));
        let mut none = hit(f32::INFINITY, u32::MAX);
        none.keep_closer(hit(f32::INFINITY, u32::MAX));
        assert_eq!(none.slot, u32::MAX);
    }

    #[test]
    fn batch_build_matches_new() {
        // Directions with ties in |d|, zeros of both signs, tiny components, all octants.
        let mut dirs = Vec::new();
        let comps = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            -0.5,
            1e-9,
            -1e-9,
            2.0,
            -3.0,
            f32::EPSILON,
            1e30,
        ];
        for &x in &comps {
            for &y in &comps {
                for &z in &comps {
                    if x != 0.0 || y != 0.0 || z != 0.0 {
                        dirs.push(Vec3A::new(x, y, z));
                    }
                }
            }
        }
        let prims = scene(false, 10);
        dirs.extend(rays(&prims, 3001).iter().map(|r| r.sheared.dir));
        let n = dirs.len();
        let origin: Vec<Vec3A> = (0..n)
            .map(|i| Vec3A::new(i as f32, -0.5, 1e3 / (1 + i) as f32))
            .collect();
        let col = |v: &[Vec3A], a: usize| v.iter().map(|p| p[a]).collect::<Vec<f32>>();
        let (ox, oy, oz) = (col(&origin, 0), col(&origin, 1), col(&origin, 2));
        let (dx, dy, dz) = (col(&dirs, 0), col(&dirs, 1), col(&dirs, 2));
        let tmax = |i: usize| {
            if i.is_multiple_of(2) {
                1.0 - 1e-4
            } else {
                f32::INFINITY
            }
        };
        for isa in levels() {
            build_matches_new_at(isa, &origin, &dirs, [&ox, &oy, &oz], [&dx, &dy, &dz], tmax);
        }
    }

    fn build_matches_new_at(
        isa: Isa,
        origin: &[Vec3A],
        dirs: &[Vec3A],
        o: [&[f32]; 3],
        d: [&[f32]; 3],
        tmax: impl Fn(usize) -> f32 + Copy,
    ) {
        let n = dirs.len();
        let bump = Bump::new();
        let built = build_rays_at(isa, o, d, tmax, &bump);
        assert_eq!(built.len(), n);
        let bits = |v: Vec3A| v.to_array().map(f32::to_bits);
        for (i, b) in built.iter().enumerate() {
            let want = StreamRay::new(origin[i], dirs[i], tmax(i));
            let m = |r: &StreamRay| {
                let s = r.sheared.shear();
                [bits(s.x_axis), bits(s.y_axis), bits(s.z_axis)]
            };
            let context = format!("{isa}: ray {i}: dir {:?}", dirs[i].to_array());
            assert_eq!(
                bits(b.sheared.origin),
                bits(want.sheared.origin),
                "{context}"
            );
            assert_eq!(bits(b.sheared.dir), bits(want.sheared.dir), "{context}");
            assert_eq!(m(b), m(&want), "{context}");
            assert_eq!(bits(b.inv_dir), bits(want.inv_dir), "{context}");
            assert_eq!(
                (b.tmax.to_bits(), b.negative),
                (want.tmax.to_bits(), want.negative),
                "{context}"
            );
        }
    }

    #[test]
    fn empty_scene_and_empty_stream() {
        let accel = Accel::build(&[]);
        let r = [StreamRay::new(Vec3A::ZERO, Vec3A::X, 1.0)];
        let mut got = [true];
        accel.occluded_stream(&r, &mut got, &Bump::new());
        assert!(!got[0]);
        let accel = Accel::build(&scene(false, 3));
        accel.occluded_stream(&[], &mut [], &Bump::new());
        accel.closest_stream(&[], &mut [], &Bump::new());
        let accel = Accel::build(&[]);
        let mut hit = [Some(Hit {
            t: 1.0,
            prim: 0,
            b1: 0.0,
            b2: 0.0,
            inst: NO_INSTANCE,
        })];
        accel.closest_stream(&r, &mut hit, &Bump::new());
        assert_eq!(hit[0], None);
    }
}
