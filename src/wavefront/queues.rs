//! Structure-of-arrays queues: one column per field, allocated once per worker and reused for every
//! wave. `PathQueue` holds live paths (their next ray and throughput), `HitQueue` the closest hits
//! index-aligned with it, `ShadowQueue` the light samples awaiting a visibility test. Each queue's
//! columns are declared once (`soa_columns!`), which derives the column set, its slices, resizing,
//! per-entry moves and byte counts.

/// Marks a miss in `HitQueue::prim`.
pub const NO_HIT: u32 = u32::MAX;

/// Declares a set of equally long columns, `name: type = fresh value`, as the struct `$Set` of
/// `Vec`s, `$Slices` (the first n entries of every column as slices of one common length, so
/// loops over `0..n` index them without bounds checks) and `$View`, the same read-only.
macro_rules! soa_columns {
    (
        $(#[$doc:meta])*
        $Set:ident / $Slices:ident / $View:ident {
            $( $(#[$fdoc:meta])* $f:ident: $t:ty = $fresh:expr, )*
        }
    ) => {
        $(#[$doc])*
        #[derive(Default, Clone)]
        pub struct $Set {
            $( $(#[$fdoc])* pub $f: Vec<$t>, )*
        }

        /// The first n entries of every column (see the column set's `slices`).
        pub struct $Slices<'a> {
            $( pub $f: &'a mut [$t], )*
        }

        /// The first n entries of every column, read-only (see the column set's `view`).
        pub struct $View<'a> {
            $( pub $f: &'a [$t], )*
        }

        impl $Set {
            /// Bytes one entry takes across all columns.
            pub const BYTES_PER_ENTRY: usize = 0 $( + std::mem::size_of::<$t>() )*;

            pub fn with_capacity(n: usize) -> Self {
                $Set { $( $f: Vec::with_capacity(n), )* }
            }

            pub fn clear(&mut self) {
                $( self.$f.clear(); )*
            }

            pub fn truncate(&mut self, n: usize) {
                $( self.$f.truncate(n); )*
            }

            /// Sets every column to `n` entries; new entries take the fresh values.
            pub fn resize(&mut self, n: usize) {
                $( self.$f.resize(n, $fresh); )*
            }

            /// Bytes held by the columns (capacity, not length).
            pub fn bytes(&self) -> usize {
                0 $( + self.$f.capacity() * std::mem::size_of::<$t>() )*
            }

            #[inline(always)]
            pub fn slices(&mut self, n: usize) -> $Slices<'_> {
                $Slices { $( $f: &mut self.$f[..n], )* }
            }

            #[inline(always)]
            pub fn view(&self, n: usize) -> $View<'_> {
                $View { $( $f: &self.$f[..n], )* }
            }
        }

        impl $Slices<'_> {
            /// Copies entry `from` over entry `to` in every column.
            #[inline(always)]
            pub fn copy_entry(&mut self, from: usize, to: usize) {
                $( self.$f[to] = self.$f[from]; )*
            }

            /// `simd::compress8_within` in every column: entries from..from + 8 whose bit is
            /// set in `keep` move to `to..`; returns `to` plus their count.
            #[inline(always)]
            pub fn compress8<const W: usize>(&mut self, from: usize, to: usize, keep: u32) -> usize {
                $( crate::simd::compress8_within::<W, $t>(self.$f, from, to, keep); )*
                to + (keep & 0xff).count_ones() as usize
            }
        }
    };
}

soa_columns! {
    /// Live paths of one wave, densely packed in a stable order (ascending pixel).
    PathQueue / PathColumns / PathView {
        /// Wave-local pixel slot (index into the wave's radiance buffer).
        slot: u32 = 0,
        /// Random-number key of (seed, pixel, sample).
        key: u64 = 0,
        origin_x: f32 = 0.0,
        origin_y: f32 = 0.0,
        origin_z: f32 = 0.0,
        dir_x: f32 = 0.0,
        dir_y: f32 = 0.0,
        dir_z: f32 = 0.0,
        beta_r: f32 = 1.0,
        beta_g: f32 = 1.0,
        beta_b: f32 = 1.0,
        /// Product of eta^2 over refractions (Russian roulette uses beta x eta_scale).
        eta_scale: f32 = 1.0,
        /// Solid-angle pdf of the BSDF sample that produced the ray; infinity for camera rays and
        /// delta lobes, which makes the MIS weight of an emitter hit 1.
        prev_pdf: f32 = f32::INFINITY,
        /// Written by shade: does the path continue?
        alive: bool = true,
    }
}

impl PathQueue {
    pub fn len(&self) -> usize {
        self.slot.len()
    }

    pub fn is_empty(&self) -> bool {
        self.slot.is_empty()
    }

    /// Sets the queue to `n` fresh camera paths (beta = 1, eta_scale = 1, prev_pdf = infinity,
    /// alive) whose slot, key, origin and direction the caller then writes.
    pub fn reset_fresh(&mut self, n: usize) {
        self.clear();
        self.resize(n);
    }

    /// Every column's live entries (see `slices`).
    #[inline(always)]
    pub fn columns(&mut self) -> PathColumns<'_> {
        let n = self.len();
        self.slices(n)
    }

    /// Drops every path whose `alive` flag is false, keeping the survivors' order; returns the
    /// number kept. In place: the write index never passes the read index. Eight entries at a
    /// time, every column moved by one permute (`simd::compress8_within`), until the first
    /// death nothing moves; the last n mod 8 one by one.
    #[inline(always)]
    pub fn compact<const W: usize>(&mut self) -> usize {
        let mut c = self.columns();
        let n = c.slot.len();
        let (mut w, mut r) = (0, 0);
        while r + 8 <= n {
            // SAFETY: r + 8 <= n entries of `alive`; a bool is one byte, 0 or 1.
            let bytes = unsafe { (c.alive.as_ptr().add(r) as *const u64).read_unaligned() };
            // The multiply gathers byte l's bit into bit 56 + l.
            let keep = (u64::from_le(bytes).wrapping_mul(0x0102_0408_1020_4080) >> 56) as u32;
            w = if keep == 0xff && w == r {
                w + 8
            } else {
                c.compress8::<W>(r, w, keep)
            };
            r += 8;
        }
        for r in r..n {
            if c.alive[r] {
                if w != r {
                    c.copy_entry(r, w);
                }
                w += 1;
            }
        }
        self.truncate(w);
        w
    }
}

soa_columns! {
    /// Closest hits, index-aligned with a `PathQueue`.
    HitQueue / HitSlices / HitView {
        t: f32 = 0.0,
        /// Primitive id, or `NO_HIT`.
        prim: u32 = NO_HIT,
        b1: f32 = 0.0,
        b2: f32 = 0.0,
        /// The instance hit, or `NO_INSTANCE`.
        inst: u32 = crate::bvh::NO_INSTANCE,
    }
}

impl HitView<'_> {
    #[inline(always)]
    pub fn at(&self, i: usize) -> crate::bvh::Hit {
        crate::bvh::Hit {
            t: self.t[i],
            prim: self.prim[i],
            b1: self.b1[i],
            b2: self.b2[i],
            inst: self.inst[i],
        }
    }
}

impl HitQueue {
    /// Makes room for `n` hits: the columns only grow (the intersect stage overwrites the first
    /// `n` entries; readers slice them to the path queue's length), so no bounce pays a memset.
    pub fn make_room(&mut self, n: usize) {
        if self.t.len() < n {
            self.resize(n);
        }
    }
}

/// A shadow ray: origin + t dir for t in (0, tmax) must be free for `contribution` to reach the
/// wave-local pixel `slot`.
#[derive(Clone, Copy, Debug)]
pub struct ShadowItem {
    pub origin: [f32; 3],
    pub dir: [f32; 3],
    pub contribution: [f32; 3],
    pub tmax: f32,
    pub slot: u32,
}

soa_columns! {
    /// The columns of a `ShadowQueue`.
    ShadowRays / ShadowSlices / ShadowView {
        origin_x: f32 = 0.0,
        origin_y: f32 = 0.0,
        origin_z: f32 = 0.0,
        dir_x: f32 = 0.0,
        dir_y: f32 = 0.0,
        dir_z: f32 = 0.0,
        contrib_r: f32 = 0.0,
        contrib_g: f32 = 0.0,
        contrib_b: f32 = 0.0,
        /// SHADOW_TMAX toward a point (dir reaches it), infinity toward the environment or a
        /// directional light.
        tmax: f32 = 0.0,
        slot: u32 = 0,
    }
}

/// Shadow rays of one bounce, in the order of the paths that spawned them. The columns are kept
/// at their allocated length (never shrunk, so no per-bounce clearing or capacity checks); `len`
/// says how many entries are live.
#[derive(Default, Clone)]
pub struct ShadowQueue {
    pub rays: ShadowRays,
    len: usize,
}

impl ShadowQueue {
    pub fn with_capacity(n: usize) -> Self {
        let mut q = ShadowQueue::default();
        q.reserve(n);
        q
    }

    /// Grows every column to at least `n` entries.
    fn reserve(&mut self, n: usize) {
        if self.rays.slot.len() < n {
            self.rays.resize(n);
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Empties the queue and returns an appender for at most `max` rays: every column sliced to
    /// one length, so an append is one bounds check and eleven stores.
    #[inline(always)]
    pub fn writer(&mut self, max: usize) -> ShadowWriter<'_> {
        // Room for `push_lanes`'s last 16-entry stores past `max`.
        self.reserve(max + 16);
        self.len = 0;
        let n = self.rays.slot.len();
        ShadowWriter {
            rays: self.rays.slices(n),
            written: 0,
            len: &mut self.len,
        }
    }

    pub fn bytes(&self) -> usize {
        self.rays.bytes()
    }
}

/// Appends shadow rays to a `ShadowQueue` (see `ShadowQueue::writer`); the queue's length is set
/// when the writer is dropped.
pub struct ShadowWriter<'a> {
    rays: ShadowSlices<'a>,
    written: usize,
    len: &'a mut usize,
}

impl ShadowWriter<'_> {
    /// Panics past the `max` given to `ShadowQueue::writer` (one ray per path is the most shade
    /// writes).
    #[inline(always)]
    pub fn push(&mut self, s: ShadowItem) {
        let (w, r) = (self.written, &mut self.rays);
        r.origin_x[w] = s.origin[0];
        r.origin_y[w] = s.origin[1];
        r.origin_z[w] = s.origin[2];
        r.dir_x[w] = s.dir[0];
        r.dir_y[w] = s.dir[1];
        r.dir_z[w] = s.dir[2];
        r.contrib_r[w] = s.contribution[0];
        r.contrib_g[w] = s.contribution[1];
        r.contrib_b[w] = s.contribution[2];
        r.tmax[w] = s.tmax;
        r.slot[w] = s.slot;
        self.written = w + 1;
    }

    /// Appends the lanes of `keep` (bit l: lane l) of W shadow rays given as columns, in lane
    /// order: what `push` of each kept lane would append, in 8-lane permutes (W a multiple of
    /// 8; at other widths lane by lane).
    #[inline(always)]
    pub fn push_lanes<const W: usize>(&mut self, keep: u32, lanes: &ShadowLanes<W>) {
        if !W.is_multiple_of(8) {
            for l in 0..W {
                if keep >> l & 1 != 0 {
                    self.push(lanes.item(l));
                }
            }
            return;
        }
        let (w, r) = (self.written, &mut self.rays);
        let mut at = w;
        for c in (0..W).step_by(8) {
            let k = keep >> c & 0xff;
            let columns: [(&mut [f32], &[f32; W]); 10] = [
                (&mut *r.origin_x, &lanes.origin[0]),
                (&mut *r.origin_y, &lanes.origin[1]),
                (&mut *r.origin_z, &lanes.origin[2]),
                (&mut *r.dir_x, &lanes.dir[0]),
                (&mut *r.dir_y, &lanes.dir[1]),
                (&mut *r.dir_z, &lanes.dir[2]),
                (&mut *r.contrib_r, &lanes.contribution[0]),
                (&mut *r.contrib_g, &lanes.contribution[1]),
                (&mut *r.contrib_b, &lanes.contribution[2]),
                (&mut *r.tmax, &lanes.tmax),
            ];
            for (column, v) in columns {
                let v: &[f32; 8] = (&v[c..c + 8]).try_into().unwrap();
                crate::simd::compress8_to::<W, f32>(v, k, column, at);
            }
            let slots: &[u32; 8] = (&lanes.slot[c..c + 8]).try_into().unwrap();
            at = crate::simd::compress8_to::<W, u32>(slots, k, r.slot, at);
        }
        self.written = at;
    }
}

/// W shadow rays as columns of lanes (`ShadowWriter::push_lanes`).
pub struct ShadowLanes<const W: usize> {
    pub origin: [[f32; W]; 3],
    pub dir: [[f32; W]; 3],
    pub contribution: [[f32; W]; 3],
    pub tmax: [f32; W],
    pub slot: [u32; W],
}

impl<const W: usize> ShadowLanes<W> {
    /// Lane `l` as one shadow ray.
    #[inline(always)]
    pub fn item(&self, l: usize) -> ShadowItem {
        let (o, d, c) = (&self.origin, &self.dir, &self.contribution);
        ShadowItem {
            origin: [o[0][l], o[1][l], o[2][l]],
            dir: [d[0][l], d[1][l], d[2][l]],
            contribution: [c[0][l], c[1][l], c[2][l]],
            tmax: self.tmax[l],
            slot: self.slot[l],
        }
    }
}

impl Drop for ShadowWriter<'_> {
    fn drop(&mut self) {
        *self.len = self.written;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::SHADOW_TMAX;

    /// `n` fresh paths with slot i, key 7 i, origin (i, 0, 0), direction +z.
    fn fill(q: &mut PathQueue, n: u32) {
        q.reset_fresh(n as usize);
        for i in 0..n as usize {
            q.slot[i] = i as u32;
            q.key[i] = i as u64 * 7;
            q.origin_x[i] = i as f32;
            q.dir_z[i] = 1.0;
        }
    }

    /// Compaction keeps exactly the live paths, in order, with every column's values (each
    /// column its own values, the u64 key's high half included), at the widths this CPU runs:
    /// queue lengths around multiples of 8, every-third and random deaths, all and none dead.
    #[test]
    fn compaction_keeps_order_and_drops_exactly_the_dead() {
        crate::simd::at_widths!(compaction_at; 4);
    }

    fn compaction_at<const W: usize>() {
        let mut q = PathQueue::with_capacity(300);
        let mut k = 9u64;
        for n in [0u32, 1, 5, 7, 8, 9, 16, 100, 257] {
            for pattern in 0..6 {
                fill(&mut q, n);
                for i in 0..n as usize {
                    q.key[i] |= (i as u64) << 40;
                    q.dir_y[i] = -(i as f32);
                    q.beta_g[i] = i as f32 + 0.5;
                    q.prev_pdf[i] = 1.0 / (i as f32 + 1.0);
                    k = crate::sampling::rng::mix64(k.wrapping_add(0x9e37_79b9_7f4a_7c15));
                    q.alive[i] = match pattern {
                        0 => i % 3 == 1 || i + 1 == n as usize,
                        1 => false,
                        2 => true,
                        3 => i >= 11,
                        _ => k & 3 != 0,
                    };
                }
                let expect: Vec<u32> = (0..n).filter(|&i| q.alive[i as usize]).collect();
                assert_eq!(q.compact::<W>(), expect.len(), "n {n} pattern {pattern}");
                assert_eq!(q.slot, expect, "n {n} pattern {pattern}");
                assert!(q.alive.iter().all(|&a| a) && q.alive.len() == expect.len());
                for (i, &s) in expect.iter().enumerate() {
                    assert_eq!(q.key[i], (s as u64 * 7) | ((s as u64) << 40));
                    assert_eq!(q.origin_x[i], s as f32);
                    assert_eq!(q.dir_y[i], -(s as f32));
                    assert_eq!(q.beta_g[i], s as f32 + 0.5);
                    assert_eq!(q.prev_pdf[i], 1.0 / (s as f32 + 1.0));
                    assert_eq!((q.dir_z[i], q.beta_r[i]), (1.0, 1.0));
                }
                assert!(q.origin_z.len() == expect.len() && q.eta_scale.len() == expect.len());
            }
        }
    }

    #[test]
    fn byte_counts_follow_the_declared_columns() {
        assert_eq!(PathQueue::BYTES_PER_ENTRY, 4 + 8 + 11 * 4 + 1);
        assert_eq!(HitQueue::BYTES_PER_ENTRY, 20);
        assert_eq!(ShadowRays::BYTES_PER_ENTRY, 44);
        let q = PathQueue::with_capacity(1000);
        assert!(q.bytes() >= 1000 * PathQueue::BYTES_PER_ENTRY);
        let mut h = HitQueue::default();
        h.make_room(10);
        assert_eq!(h.prim, vec![NO_HIT; 10]);
    }

    #[test]
    fn shadow_writer_appends_in_order_and_sets_the_length_on_drop() {
        let mut q = ShadowQueue::with_capacity(2);
        let item = |k: u32| ShadowItem {
            origin: [k as f32, 0.0, 0.0],
            dir: [0.0, 0.0, 1.0],
            contribution: [0.5 * k as f32; 3],
            tmax: SHADOW_TMAX,
            slot: 10 + k,
        };
        {
            let mut w = q.writer(3);
            for k in 0..3 {
                w.push(item(k));
            }
        }
        assert_eq!(q.len(), 3);
        assert_eq!(&q.rays.slot[..3], &[10, 11, 12]);
        assert_eq!(&q.rays.origin_x[..3], &[0.0, 1.0, 2.0]);
        assert_eq!(&q.rays.contrib_b[..3], &[0.0, 0.5, 1.0]);
        // A new writer starts empty; the columns keep their length.
        drop(q.writer(3));
        assert!(q.is_empty() && q.rays.slot.len() >= 3);
    }

    /// Appending lanes is appending each kept lane in order, every column, at the widths this
    /// CPU runs: masks with none, all, the first, the last and scattered lanes, one append
    /// after another up to the writer's `max`.
    #[test]
    fn shadow_lanes_append_as_one_at_a_time() {
        crate::simd::at_widths!(shadow_lanes_at; 4);
    }

    fn shadow_lanes_at<const W: usize>() {
        let all = if W == 32 { u32::MAX } else { (1u32 << W) - 1 };
        let masks = [
            0,
            all,
            1,
            1 << (W - 1),
            0x5a5a_5a5a & all,
            0x9249_2492 & all,
            all,
        ];
        let max = masks.iter().map(|m| m.count_ones() as usize).sum::<usize>();
        let (mut by_lanes, mut by_items) = (ShadowQueue::with_capacity(1), ShadowQueue::default());
        let (mut lanes_w, mut items_w) = (by_lanes.writer(max), by_items.writer(max));
        for (call, &keep) in masks.iter().enumerate() {
            let v = |k: usize| std::array::from_fn(|l| (100 * call + 10 * k + l) as f32 + 0.25);
            let lanes = ShadowLanes::<W> {
                origin: [v(0), v(1), v(2)],
                dir: [v(3), v(4), v(5)],
                contribution: [v(6), v(7), v(8)],
                tmax: v(9),
                slot: std::array::from_fn(|l| (1000 * call + l) as u32),
            };
            lanes_w.push_lanes::<W>(keep, &lanes);
            for l in (0..W).filter(|l| keep >> l & 1 != 0) {
                items_w.push(lanes.item(l));
            }
        }
        drop((lanes_w, items_w));
        assert_eq!(by_lanes.len(), max);
        assert_eq!(by_items.len(), max);
        let (a, b) = (by_lanes.rays.view(max), by_items.rays.view(max));
        assert_eq!(a.slot, b.slot);
        for (x, y) in [
            (a.origin_x, b.origin_x),
            (a.origin_y, b.origin_y),
            (a.origin_z, b.origin_z),
            (a.dir_x, b.dir_x),
            (a.dir_y, b.dir_y),
            (a.dir_z, b.dir_z),
            (a.contrib_r, b.contrib_r),
            (a.contrib_g, b.contrib_g),
            (a.contrib_b, b.contrib_b),
            (a.tmax, b.tmax),
        ] {
            assert_eq!(x, y);
        }
    }
}
