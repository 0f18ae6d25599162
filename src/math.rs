//! Small numeric helpers shared by every stage: floating-point error bounds (pbrt's `gamma`),
//! ulp stepping, ray-origin offsetting, orthonormal frames and colour luminance.
//! Reads and writes nothing but its arguments.

use glam::Vec3A;

/// Half an ulp of 1.0 in f32: the unit roundoff of one IEEE operation.
pub const MACHINE_EPSILON: f32 = f32::EPSILON * 0.5;

/// Bound on the relative error accumulated by `n` floating-point operations (Higham's gamma_n).
#[inline(always)]
pub fn gamma(n: i32) -> f32 {
    let ne = n as f32 * MACHINE_EPSILON;
    ne / (1.0 - ne)
}

/// The next representable f32 above `v` (infinity stays infinity).
#[inline(always)]
pub fn next_float_up(v: f32) -> f32 {
    if v.is_infinite() && v > 0.0 {
        return v;
    }
    let v = if v == -0.0 { 0.0 } else { v };
    let bits = v.to_bits();
    let bits = if v >= 0.0 { bits + 1 } else { bits - 1 };
    f32::from_bits(bits)
}

/// The next representable f32 below `v`.
#[inline(always)]
pub fn next_float_down(v: f32) -> f32 {
    if v.is_infinite() && v < 0.0 {
        return v;
    }
    let v = if v == 0.0 { -0.0 } else { v };
    let bits = v.to_bits();
    let bits = if v > 0.0 { bits - 1 } else { bits + 1 };
    f32::from_bits(bits)
}

/// Moves a surface point `p` with absolute error bound `p_error` off the surface with geometric
/// normal `n_geom`, to the side that direction `w` leaves towards, far enough that a ray spawned
/// there cannot re-hit the surface it left (pbrt-v4 `OffsetRayOrigin`, re-derived).
#[inline(always)]
pub fn offset_ray_origin(p: Vec3A, p_error: Vec3A, n_geom: Vec3A, w: Vec3A) -> Vec3A {
    let d = n_geom.abs().dot(p_error);
    let mut offset = n_geom * d;
    if w.dot(n_geom) < 0.0 {
        offset = -offset;
    }
    let po = p + offset;
    let step = |po: f32, off: f32| {
        if off > 0.0 {
            next_float_up(po)
        } else if off < 0.0 {
            next_float_down(po)
        } else {
            po
        }
    };
    Vec3A::new(
        step(po.x, offset.x),
        step(po.y, offset.y),
        step(po.z, offset.z),
    )
}

/// An orthonormal basis around a unit normal `n` (Duff et al. 2017, branchless).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub s: Vec3A,
    pub t: Vec3A,
    pub n: Vec3A,
}

impl Frame {
    #[inline(always)]
    pub fn from_normal(n: Vec3A) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3A::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3A::new(b, sign + n.y * n.y * a, -n.y);
        Frame { s, t, n }
    }

    /// Local (s, t, n) coordinates to world.
    #[inline(always)]
    pub fn to_world(&self, v: Vec3A) -> Vec3A {
        self.s * v.x + self.t * v.y + self.n * v.z
    }

    /// World to local (s, t, n) coordinates.
    #[inline(always)]
    pub fn to_local(&self, v: Vec3A) -> Vec3A {
        Vec3A::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }
}

/// atan2(y, x) in (-pi, pi] without a libm call: reduced to an angle of at most pi/8 and its
/// Taylor series to the 15th power (truncation below 2e-8); within 4e-7 of the exact angle
/// (tested), signed zeros and the axes as libm answers them.
#[inline(always)]
pub fn atan2(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let steep = ay > ax;
    let (num, den) = if steep { (ax, ay) } else { (ay, ax) };
    let t = if den == 0.0 { 0.0 } else { num / den };
    // tan(pi/8): above it, atan t = pi/4 + atan((t - 1) / (t + 1)).
    let far = t > 0.414_213_57;
    let z = if far { (t - 1.0) / (t + 1.0) } else { t };
    let z2 = z * z;
    let series = z + z
        * z2
        * (-1.0 / 3.0
            + z2 * (1.0 / 5.0
                + z2 * (-1.0 / 7.0
                    + z2 * (1.0 / 9.0
                        + z2 * (-1.0 / 11.0 + z2 * (1.0 / 13.0 + z2 * (-1.0 / 15.0)))))));
    let mut a = if far { FRAC_PI_4 + series } else { series };
    if steep {
        a = FRAC_PI_2 - a;
    }
    if x.is_sign_negative() {
        a = PI - a;
    }
    a.copysign(y)
}

/// Rec. 709 luminance of a linear RGB triple.
#[inline(always)]
pub fn luminance(c: Vec3A) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Power heuristic with beta = 2 (Veach), for one sample of each strategy.
#[inline(always)]
pub fn power_heuristic(pdf_a: f32, pdf_b: f32) -> f32 {
    let a2 = pdf_a * pdf_a;
    let b2 = pdf_b * pdf_b;
    if a2.is_infinite() {
        return 1.0;
    }
    if a2 + b2 == 0.0 {
        return 0.0;
    }
    a2 / (a2 + b2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan2_is_within_4e7_of_the_exact_angle() {
        let mut k = 11u64;
        let mut unit = || {
            k = crate::sampling::rng::mix64(k.wrapping_add(0x9e37_79b9_7f4a_7c15));
            (k >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
        };
        let mut points: Vec<(f32, f32)> = (0..200_000).map(|_| (unit(), unit())).collect();
        for a in [0.0f32, -0.0, 1.0, -1.0, 1e-30, -1e-30, 0.414_213_57, 3.0] {
            for b in [0.0f32, -0.0, 1.0, -1.0, 1e-30, -1e-30, 0.414_213_57, 3.0] {
                points.push((a, b));
            }
        }
        for (y, x) in points {
            let got = atan2(y, x);
            let want = (y as f64).atan2(x as f64);
            assert!(
                (got as f64 - want).abs() <= 4e-7,
                "atan2({y}, {x}) = {got}, want {want}"
            );
            assert_eq!(
                got.is_sign_negative(),
                want.is_sign_negative(),
                "atan2({y}, {x})"
            );
        }
    }

    #[test]
    fn ulp_steps_are_one_ulp() {
        for v in [0.0f32, -0.0, 1.0, -1.0, 1e-30, -3.5e20, f32::MIN_POSITIVE] {
            let up = next_float_up(v);
            let down = next_float_down(v);
            assert!(up > v && down < v, "{v}: {down} < {v} < {up}");
            assert_eq!(next_float_down(up), if v == -0.0 { 0.0 } else { v });
        }
    }

    #[test]
    fn frame_is_orthonormal_for_any_normal() {
        for n in [
            Vec3A::Z,
            -Vec3A::Z,
            Vec3A::X,
            Vec3A::new(0.0, -0.0, -1.0),
            Vec3A::new(1.0, 2.0, -3.0).normalize(),
            Vec3A::new(1e-8, 0.0, -1.0).normalize(),
        ] {
            let f = Frame::from_normal(n);
            assert!((f.s.length() - 1.0).abs() < 1e-5);
            assert!((f.t.length() - 1.0).abs() < 1e-5);
            assert!(
                f.s.dot(f.t).abs() < 1e-5 && f.s.dot(n).abs() < 1e-5 && f.t.dot(n).abs() < 1e-5
            );
            let v = Vec3A::new(0.3, -0.4, 0.5);
            assert!((f.to_local(f.to_world(v)) - v).length() < 1e-5);
        }
    }

    #[test]
    fn offset_origin_moves_to_the_requested_side() {
        let p = Vec3A::new(1.0, 2.0, 3.0);
        let err = Vec3A::splat(1e-6);
        let n = Vec3A::Y;
        let above = offset_ray_origin(p, err, n, Vec3A::Y);
        let below = offset_ray_origin(p, err, n, -Vec3A::Y);
        assert!(above.y > p.y + 1e-6 && below.y < p.y - 1e-6);
        assert_eq!(above.x, p.x);
    }
}
