//! Structure-of-arrays queues: one column per field, allocated once per worker and reused for every
//! wave. `PathQueue` holds live paths (their next ray and throughput), `HitQueue` the closest hits
//! index-aligned with it, `ShadowQueue` the light samples awaiting a visibility test.

/// Marks a miss in `HitQueue::prim`.
pub const NO_HIT: u32 = u32::MAX;

/// Live paths of one wave, densely packed in a stable order (ascending pixel).
#[derive(Default, Clone)]
pub struct PathQueue {
    /// Wave-local pixel slot (index into the wave's radiance buffer).
    pub slot: Vec<u32>,
    /// Random-number key of (seed, pixel, sample).
    pub key: Vec<u64>,
    pub origin_x: Vec<f32>,
    pub origin_y: Vec<f32>,
    pub origin_z: Vec<f32>,
    pub dir_x: Vec<f32>,
    pub dir_y: Vec<f32>,
    pub dir_z: Vec<f32>,
    pub beta_r: Vec<f32>,
    pub beta_g: Vec<f32>,
    pub beta_b: Vec<f32>,
    /// Product of eta^2 over refractions (Russian roulette uses beta x eta_scale).
    pub eta_scale: Vec<f32>,
    /// Solid-angle pdf of the BSDF sample that produced the ray; infinity for camera rays (and,
    /// later, delta lobes), which makes the MIS weight of an emitter hit 1.
    pub prev_pdf: Vec<f32>,
    /// Written by shade: does the path continue?
    pub alive: Vec<bool>,
}

impl PathQueue {
    pub fn with_capacity(n: usize) -> Self {
        let f = || Vec::<f32>::with_capacity(n);
        PathQueue {
            slot: Vec::with_capacity(n),
            key: Vec::with_capacity(n),
            origin_x: f(),
            origin_y: f(),
            origin_z: f(),
            dir_x: f(),
            dir_y: f(),
            dir_z: f(),
            beta_r: f(),
            beta_g: f(),
            beta_b: f(),
            eta_scale: f(),
            prev_pdf: f(),
            alive: Vec::with_capacity(n),
        }
    }

    pub fn len(&self) -> usize {
        self.slot.len()
    }

    pub fn is_empty(&self) -> bool {
        self.slot.is_empty()
    }

    pub fn clear(&mut self) {
        self.slot.clear();
        self.key.clear();
        for c in self.f32_columns_mut() {
            c.clear();
        }
        self.alive.clear();
    }

    fn f32_columns_mut(&mut self) -> [&mut Vec<f32>; 11] {
        [
            &mut self.origin_x,
            &mut self.origin_y,
            &mut self.origin_z,
            &mut self.dir_x,
            &mut self.dir_y,
            &mut self.dir_z,
            &mut self.beta_r,
            &mut self.beta_g,
            &mut self.beta_b,
            &mut self.eta_scale,
            &mut self.prev_pdf,
        ]
    }

    /// Sets the queue to `n` fresh camera paths (beta = 1, eta_scale = 1, prev_pdf = infinity,
    /// alive) whose slot, key, origin and direction the caller then writes.
    pub fn reset_fresh(&mut self, n: usize) {
        self.clear();
        self.slot.resize(n, 0);
        self.key.resize(n, 0);
        // Column order of `f32_columns_mut`: origin, dir, beta, eta_scale, prev_pdf.
        let fresh = [
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            1.0,
            1.0,
            1.0,
            f32::INFINITY,
        ];
        for (c, v) in self.f32_columns_mut().into_iter().zip(fresh) {
            c.resize(n, v);
        }
        self.alive.resize(n, true);
    }

    /// The first `len()` entries of every column as slices of one common length, so loops over
    /// `0..len()` index them without bounds checks.
    #[inline(always)]
    pub fn columns(&mut self) -> PathColumns<'_> {
        let n = self.len();
        PathColumns {
            slot: &self.slot[..n],
            key: &self.key[..n],
            origin_x: &mut self.origin_x[..n],
            origin_y: &mut self.origin_y[..n],
            origin_z: &mut self.origin_z[..n],
            dir_x: &mut self.dir_x[..n],
            dir_y: &mut self.dir_y[..n],
            dir_z: &mut self.dir_z[..n],
            beta_r: &mut self.beta_r[..n],
            beta_g: &mut self.beta_g[..n],
            beta_b: &mut self.beta_b[..n],
            eta_scale: &mut self.eta_scale[..n],
            prev_pdf: &mut self.prev_pdf[..n],
            alive: &mut self.alive[..n],
        }
    }

    /// Drops every path whose `alive` flag is false, keeping the survivors' order; returns the
    /// number kept. In place: the write index never passes the read index.
    pub fn compact(&mut self) -> usize {
        let n = self.len();
        let (slot, key) = (&mut self.slot[..n], &mut self.key[..n]);
        let mut c = [
            &mut self.origin_x[..n],
            &mut self.origin_y[..n],
            &mut self.origin_z[..n],
            &mut self.dir_x[..n],
            &mut self.dir_y[..n],
            &mut self.dir_z[..n],
            &mut self.beta_r[..n],
            &mut self.beta_g[..n],
            &mut self.beta_b[..n],
            &mut self.eta_scale[..n],
            &mut self.prev_pdf[..n],
        ];
        let alive = &mut self.alive[..n];
        let mut w = 0;
        for r in 0..n {
            if alive[r] {
                if w != r {
                    slot[w] = slot[r];
                    key[w] = key[r];
                    for col in c.iter_mut() {
                        col[w] = col[r];
                    }
                    alive[w] = true;
                }
                w += 1;
            }
        }
        self.slot.truncate(w);
        self.key.truncate(w);
        for c in self.f32_columns_mut() {
            c.truncate(w);
        }
        self.alive.truncate(w);
        w
    }

    /// Bytes held by the columns (capacity, not length).
    pub fn bytes(&self) -> usize {
        self.slot.capacity() * 4
            + self.key.capacity() * 8
            + self.origin_x.capacity() * 4 * 11
            + self.alive.capacity()
    }
}

/// Slices of a `PathQueue`'s live entries (see `PathQueue::columns`).
pub struct PathColumns<'a> {
    pub slot: &'a [u32],
    pub key: &'a [u64],
    pub origin_x: &'a mut [f32],
    pub origin_y: &'a mut [f32],
    pub origin_z: &'a mut [f32],
    pub dir_x: &'a mut [f32],
    pub dir_y: &'a mut [f32],
    pub dir_z: &'a mut [f32],
    pub beta_r: &'a mut [f32],
    pub beta_g: &'a mut [f32],
    pub beta_b: &'a mut [f32],
    pub eta_scale: &'a mut [f32],
    pub prev_pdf: &'a mut [f32],
    pub alive: &'a mut [bool],
}

/// Closest hits, index-aligned with a `PathQueue`.
#[derive(Default, Clone)]
pub struct HitQueue {
    pub t: Vec<f32>,
    /// Primitive id, or `NO_HIT`.
    pub prim: Vec<u32>,
    pub b1: Vec<f32>,
    pub b2: Vec<f32>,
}

impl HitQueue {
    pub fn with_capacity(n: usize) -> Self {
        HitQueue {
            t: Vec::with_capacity(n),
            prim: Vec::with_capacity(n),
            b1: Vec::with_capacity(n),
            b2: Vec::with_capacity(n),
        }
    }

    /// Makes room for `n` hits: the columns only grow (the intersect stage overwrites the first
    /// `n` entries; readers slice them to the path queue's length), so no bounce pays a memset.
    pub fn make_room(&mut self, n: usize) {
        if self.t.len() < n {
            self.t.resize(n, 0.0);
            self.prim.resize(n, NO_HIT);
            self.b1.resize(n, 0.0);
            self.b2.resize(n, 0.0);
        }
    }

    pub fn bytes(&self) -> usize {
        self.t.capacity() * 16
    }
}

/// A shadow ray: origin + t dir for t in (0, tmax) must be free for `contribution` to reach
/// the wave-local pixel `slot`.
#[derive(Clone, Copy, Debug)]
pub struct ShadowItem {
    pub origin: [f32; 3],
    pub dir: [f32; 3],
    pub contribution: [f32; 3],
    pub tmax: f32,
    pub slot: u32,
}

/// Shadow rays of one bounce, in the order of the paths that spawned them. The columns are kept
/// at their allocated length (never shrunk, so no per-bounce clearing or capacity checks); `len`
/// says how many entries are live.
#[derive(Default, Clone)]
pub struct ShadowQueue {
    pub origin_x: Vec<f32>,
    pub origin_y: Vec<f32>,
    pub origin_z: Vec<f32>,
    pub dir_x: Vec<f32>,
    pub dir_y: Vec<f32>,
    pub dir_z: Vec<f32>,
    pub contrib_r: Vec<f32>,
    pub contrib_g: Vec<f32>,
    pub contrib_b: Vec<f32>,
    /// SHADOW_TMAX for area lights (dir reaches the light point), infinity for the environment.
    pub tmax: Vec<f32>,
    pub slot: Vec<u32>,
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
        if self.slot.len() >= n {
            return;
        }
        for c in [
            &mut self.origin_x,
            &mut self.origin_y,
            &mut self.origin_z,
            &mut self.dir_x,
            &mut self.dir_y,
            &mut self.dir_z,
            &mut self.contrib_r,
            &mut self.contrib_g,
            &mut self.contrib_b,
            &mut self.tmax,
        ] {
            c.resize(n, 0.0);
        }
        self.slot.resize(n, 0);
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
        self.reserve(max);
        self.len = 0;
        let n = self.slot.len();
        ShadowWriter {
            origin_x: &mut self.origin_x[..n],
            origin_y: &mut self.origin_y[..n],
            origin_z: &mut self.origin_z[..n],
            dir_x: &mut self.dir_x[..n],
            dir_y: &mut self.dir_y[..n],
            dir_z: &mut self.dir_z[..n],
            contrib_r: &mut self.contrib_r[..n],
            contrib_g: &mut self.contrib_g[..n],
            contrib_b: &mut self.contrib_b[..n],
            tmax: &mut self.tmax[..n],
            slot: &mut self.slot[..n],
            written: 0,
            len: &mut self.len,
        }
    }

    pub fn bytes(&self) -> usize {
        self.slot.capacity() * 44
    }
}

/// Appends shadow rays to a `ShadowQueue` (see `ShadowQueue::writer`); the queue's length is set
/// when the writer is dropped.
pub struct ShadowWriter<'a> {
    origin_x: &'a mut [f32],
    origin_y: &'a mut [f32],
    origin_z: &'a mut [f32],
    dir_x: &'a mut [f32],
    dir_y: &'a mut [f32],
    dir_z: &'a mut [f32],
    contrib_r: &'a mut [f32],
    contrib_g: &'a mut [f32],
    contrib_b: &'a mut [f32],
    tmax: &'a mut [f32],
    slot: &'a mut [u32],
    written: usize,
    len: &'a mut usize,
}

impl ShadowWriter<'_> {
    /// Panics past the `max` given to `ShadowQueue::writer` (one ray per path is the most shade
    /// writes).
    #[inline(always)]
    pub fn push(&mut self, s: ShadowItem) {
        let w = self.written;
        self.origin_x[w] = s.origin[0];
        self.origin_y[w] = s.origin[1];
        self.origin_z[w] = s.origin[2];
        self.dir_x[w] = s.dir[0];
        self.dir_y[w] = s.dir[1];
        self.dir_z[w] = s.dir[2];
        self.contrib_r[w] = s.contribution[0];
        self.contrib_g[w] = s.contribution[1];
        self.contrib_b[w] = s.contribution[2];
        self.tmax[w] = s.tmax;
        self.slot[w] = s.slot;
        self.written = w + 1;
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

    #[test]
    fn compaction_keeps_order_and_drops_exactly_the_dead() {
        let mut q = PathQueue::with_capacity(100);
        fill(&mut q, 100);
        for i in 0..100 {
            q.beta_g[i] = i as f32;
        }
        for i in 0..100 {
            q.alive[i] = i % 3 == 1 || i == 99;
        }
        let expect: Vec<u32> = (0..100).filter(|i| i % 3 == 1 || *i == 99).collect();
        assert_eq!(q.compact(), expect.len());
        assert_eq!(q.slot, expect);
        for (i, &s) in expect.iter().enumerate() {
            assert_eq!(q.key[i], s as u64 * 7);
            assert_eq!(q.origin_x[i], s as f32);
            assert_eq!(q.beta_g[i], s as f32);
            assert!(q.alive[i]);
        }
        // All dead, none dead.
        q.alive.iter_mut().for_each(|a| *a = false);
        assert_eq!(q.compact(), 0);
        assert!(q.is_empty() && q.origin_z.is_empty() && q.prev_pdf.is_empty());
        fill(&mut q, 5);
        assert_eq!(q.compact(), 5);
        assert_eq!(q.slot, vec![0, 1, 2, 3, 4]);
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
        assert_eq!(&q.slot[..3], &[10, 11, 12]);
        assert_eq!(&q.origin_x[..3], &[0.0, 1.0, 2.0]);
        assert_eq!(&q.contrib_b[..3], &[0.0, 0.5, 1.0]);
        // A new writer starts empty; the columns keep their length.
        drop(q.writer(3));
        assert!(q.is_empty() && q.slot.len() >= 3);
    }
}
