//! Smoothing kernels of support radius h (paper eq. 1-3).
//!
//! W and ∇W: the cubic B-spline (Monaghan) written with compact support h, normalised in 3-D.
//! ∇²W for viscosity (eq. 3): the Müller et al. (2003) viscosity kernel Laplacian 45/(π h⁶)(h − r),
//! which is positive on the whole support so viscosity always damps relative motion.

use glam::{DVec3, Vec3, Vec4};
use std::f32::consts::PI;

/// Kernel constants precomputed for one support radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kernel {
    /// Support radius h: W(r) = 0 for r ≥ h.
    pub h: f32,
    inv_h: f32,
    sigma: f32,
    lap: f32,
}

impl Kernel {
    pub fn new(h: f32) -> Self {
        assert!(h > 0.0 && h.is_finite(), "support radius must be positive and finite");
        Self {
            h,
            inv_h: 1.0 / h,
            sigma: 8.0 / (PI * h * h * h),
            lap: 45.0 / (PI * h.powi(6)),
        }
    }

    /// W(r), r = |x_i − x_j|. Written branch-free as σ (2 a³ − 8 b³) with a = (1 − q)₊, b = (½ − q)₊,
    /// which equals both pieces of the spline and 0 outside the support (neighbour loops mispredict
    /// a piecewise branch about half the time).
    #[inline(always)]
    pub fn w(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        let a = (1.0 - q).max(0.0);
        let b = (0.5 - q).max(0.0);
        self.sigma * (2.0 * a * a * a - 8.0 * b * b * b)
    }

    /// W from a squared distance.
    #[inline(always)]
    pub fn w_r2(&self, r2: f32) -> f32 {
        self.w(r2.sqrt())
    }

    /// dW/dr divided by r, so that ∇W(d) = d · grad_scale(r). Zero at r = 0 and outside the support;
    /// branch-free: dW/dq = σ (24 b² − 6 a²).
    #[inline(always)]
    pub fn grad_scale(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        let a = (1.0 - q).max(0.0);
        let b = (0.5 - q).max(0.0);
        self.sigma * self.inv_h * (24.0 * b * b - 6.0 * a * a) / r.max(1e-12)
    }

    /// ∇W(d) with d = x_i − x_j. Antisymmetric: gradient(−d) = −gradient(d) exactly.
    #[inline(always)]
    pub fn gradient(&self, d: Vec3) -> Vec3 {
        d * self.grad_scale(d.length())
    }

    /// ∇²W(r) of the viscosity kernel (eq. 3).
    #[inline(always)]
    pub fn laplacian(&self, r: f32) -> f32 {
        self.lap * (self.h - r).max(0.0)
    }

    /// W of four distances at once, with the same operations as [`Kernel::w`] (so the same values).
    #[inline(always)]
    pub fn w4(&self, r: Vec4) -> Vec4 {
        let q = r * self.inv_h;
        let a = (Vec4::ONE - q).max(Vec4::ZERO);
        let b = (Vec4::splat(0.5) - q).max(Vec4::ZERO);
        (Vec4::splat(2.0) * a * a * a - Vec4::splat(8.0) * b * b * b) * self.sigma
    }

    /// [`Kernel::grad_scale`] of four distances at once, with the same operations.
    #[inline(always)]
    pub fn grad_scale4(&self, r: Vec4) -> Vec4 {
        let q = r * self.inv_h;
        let a = (Vec4::ONE - q).max(Vec4::ZERO);
        let b = (Vec4::splat(0.5) - q).max(Vec4::ZERO);
        (Vec4::splat(24.0) * b * b - Vec4::splat(6.0) * a * a) * (self.sigma * self.inv_h) / r.max(Vec4::splat(1e-12))
    }

    /// [`Kernel::laplacian`] of four distances at once, with the same operations.
    #[inline(always)]
    pub fn laplacian4(&self, r: Vec4) -> Vec4 {
        (Vec4::splat(self.h) - r).max(Vec4::ZERO) * self.lap
    }

    /// Σ_j W(x_i − x_j) over a cubic lattice of step `spacing`, self included: the rest number density δ0.
    pub fn lattice_sum(&self, spacing: f32) -> f32 {
        let n = (self.h / spacing).ceil() as i32 + 1;
        let mut sum = 0.0f64;
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let d = Vec3::new(i as f32, j as f32, k as f32) * spacing;
                    sum += self.w(d.length()) as f64;
                }
            }
        }
        sum as f32
    }

    /// The largest Courant number c dt / spacing at which the leapfrog step (stage 4: kick, drift, kick)
    /// keeps the acoustic waves of the weakly compressible fluid bounded, on a cubic lattice of step
    /// `spacing` at rest: 2 / (ω_max spacing / c).
    ///
    /// Linearised about the rest lattice, a displacement u e^{i k·x} changes the number density (eq. 1)
    /// by i u·S(k), S(k) = Σ_j ∇W(x_j) sin(k·x_j) over the lattice offsets x_j, and the pressure force
    /// −Σ_j (P_i V_i² + P_j V_j²) ∇W_ij (eq. 2, `fluid.rs`) with P = B (δ/δ0 − 1), B = ρ0 c², mass ρ0 V0,
    /// V0 = 1/δ0, gives the acceleration −c² V0² (S·u) S: a longitudinal wave of frequency
    /// ω(k) = c V0 |S(k)|. Leapfrog is stable for ω dt < 2. The largest ω lies on the lattice's symmetry
    /// lines (the axis, face and body diagonals; test `acoustic_limit_is_the_maximum_over_all_wave_vectors`
    /// checks it against a search over the whole Brillouin zone), searched here in 400 steps each. For
    /// h = 2 spacings (the default) the limit is 1.83; it is lowest, 1.73, at h = 1.8 spacings, and grows
    /// with h beyond (docs/physics.md, *Time step*).
    pub fn acoustic_cfl_limit(&self, spacing: f32) -> f32 {
        let n = (self.h / spacing).ceil() as i32;
        let offsets: Vec<(DVec3, DVec3)> = (-n..=n)
            .flat_map(|i| (-n..=n).flat_map(move |j| (-n..=n).map(move |k| DVec3::new(i as f64, j as f64, k as f64))))
            .filter_map(|x| {
                let g = self.gradient((x * spacing as f64).as_vec3()).as_dvec3();
                (g != DVec3::ZERO).then_some((x * spacing as f64, g))
            })
            .collect();
        let v0 = 1.0 / self.lattice_sum(spacing) as f64;
        let mut omega_over_c = 0.0f64;
        for dir in [DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::ONE] {
            for step in 1..=400 {
                let k = dir * (std::f64::consts::PI / spacing as f64 * step as f64 / 400.0);
                let s: DVec3 = offsets.iter().map(|&(x, g)| g * k.dot(x).sin()).sum();
                omega_over_c = omega_over_c.max(v0 * s.length());
            }
        }
        if omega_over_c > 0.0 {
            (2.0 / (omega_over_c * spacing as f64)) as f32
        } else {
            f32::INFINITY
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The leapfrog limit of the linearised acoustic waves (`Kernel::acoustic_cfl_limit`) for the default
    /// support h = 2 spacings: 1.83, which the Figure 2 cuboid confirms (stable for 1,000 steps at cfl 1.8,
    /// diverged at 1.9 within 41 steps; docs/physics.md). The limit does not depend on the spacing.
    #[test]
    fn acoustic_limit_of_the_default_kernel() {
        for s in [0.01f32, 0.02, 0.05] {
            let limit = Kernel::new(2.0 * s).acoustic_cfl_limit(s);
            assert!((limit - 1.827).abs() < 0.005, "spacing {s}: {limit}");
        }
        // Its lowest over the allowed supports (h from 1 to 4 spacings), near h = 1.8 spacings, is what
        // bounds the Courant number a scene may set (`model::MAX_CFL` with `ACOUSTIC_CFL_MARGIN`).
        let lowest = (20..=80).map(|t| Kernel::new(0.05 * t as f32 * 0.02).acoustic_cfl_limit(0.02)).fold(f32::MAX, f32::min);
        assert!((lowest - 1.73).abs() < 0.01, "lowest {lowest}");
        assert!(crate::model::MAX_CFL <= crate::model::ACOUSTIC_CFL_MARGIN * Kernel::new(0.04).acoustic_cfl_limit(0.02));
    }

    /// The symmetry lines hold the largest frequency: a search over the whole zone 0 ≤ k_a ≤ π/s (a 25³
    /// grid, with S(k) summed the same way) finds none above them, for short, default and long supports.
    #[test]
    fn acoustic_limit_is_the_maximum_over_all_wave_vectors() {
        let s = 1.0f32;
        for h in [1.5f32, 2.0, 3.0] {
            let k = Kernel::new(h);
            let n = h.ceil() as i32;
            let v0 = 1.0 / k.lattice_sum(s) as f64;
            let mut omega = 0.0f64;
            for a in 0..=24 {
                for b in 0..=24 {
                    for c in 0..=24 {
                        let kv = DVec3::new(a as f64, b as f64, c as f64) * (std::f64::consts::PI / 24.0);
                        let mut sum = DVec3::ZERO;
                        for i in -n..=n {
                            for j in -n..=n {
                                for l in -n..=n {
                                    let x = DVec3::new(i as f64, j as f64, l as f64);
                                    sum += k.gradient(x.as_vec3()).as_dvec3() * kv.dot(x).sin();
                                }
                            }
                        }
                        omega = omega.max(v0 * sum.length());
                    }
                }
            }
            let from_grid = 2.0 / omega;
            let from_lines = k.acoustic_cfl_limit(s) as f64;
            assert!(from_lines <= from_grid * 1.001 && from_lines >= from_grid * 0.99, "h {h}: lines {from_lines}, grid {from_grid}");
        }
    }

    #[test]
    fn lattice_sum_is_one_within_one_percent() {
        for s in [0.01f32, 0.02, 0.05] {
            let k = Kernel::new(2.0 * s);
            let sum = k.lattice_sum(s) * s * s * s;
            assert!((sum - 1.0).abs() < 0.01, "spacing {s}: Σ V W = {sum}");
        }
    }

    #[test]
    fn integral_of_w_is_one() {
        // Radial quadrature of 4π ∫ W r² dr.
        let k = Kernel::new(0.04);
        let n = 20_000;
        let dr = k.h / n as f32;
        let integral: f64 = (0..n)
            .map(|i| {
                let r = (i as f32 + 0.5) * dr;
                4.0 * std::f64::consts::PI * (k.w(r) * r * r * dr) as f64
            })
            .sum();
        assert!((integral - 1.0).abs() < 1e-4, "∫W = {integral}");
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let k = Kernel::new(0.04);
        let mut seed = 12345u32;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            (seed as f32 / u32::MAX as f32) * 2.0 - 1.0
        };
        for _ in 0..200 {
            let d = Vec3::new(rnd(), rnd(), rnd()) * 0.035;
            let r = d.length();
            if r < 0.002 || (r - 0.02).abs() < 1e-3 || r > 0.039 {
                continue;
            }
            let g = k.gradient(d);
            let e = 1e-5f64;
            let wd = |v: [f64; 3]| {
                // f64 evaluation of the same polynomial for a clean finite difference.
                let r = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                let q = r / k.h as f64;
                let s = 8.0 / (std::f64::consts::PI * (k.h as f64).powi(3));
                if q <= 0.5 {
                    s * (6.0 * q * q * (q - 1.0) + 1.0)
                } else if q < 1.0 {
                    s * 2.0 * (1.0 - q).powi(3)
                } else {
                    0.0
                }
            };
            let p = [d.x as f64, d.y as f64, d.z as f64];
            for a in 0..3 {
                let mut hi = p;
                let mut lo = p;
                hi[a] += e;
                lo[a] -= e;
                let fd = (wd(hi) - wd(lo)) / (2.0 * e);
                let ga = g[a] as f64;
                assert!((fd - ga).abs() <= 1e-3 * fd.abs().max(1.0), "axis {a} at {d}: fd {fd} vs {ga}");
            }
        }
    }

    #[test]
    fn lane_kernels_equal_the_scalar_ones_bit_for_bit() {
        let k = Kernel::new(0.04);
        for n in 0..2000 {
            let r = Vec4::new(0.0, 0.021, 0.0399, 0.05) + Vec4::splat(n as f32 * 2.3e-5);
            let (w, g, l) = (k.w4(r), k.grad_scale4(r), k.laplacian4(r));
            for c in 0..4 {
                assert_eq!(w[c].to_bits(), k.w(r[c]).to_bits());
                assert_eq!(g[c].to_bits(), k.grad_scale(r[c]).to_bits());
                assert_eq!(l[c].to_bits(), k.laplacian(r[c]).to_bits());
                assert_eq!(crate::math::sqrt4(r * r)[c].to_bits(), (r[c] * r[c]).sqrt().to_bits());
            }
        }
    }

    #[test]
    fn symmetry_and_support() {
        let k = Kernel::new(0.04);
        let d = Vec3::new(0.011, -0.007, 0.013);
        assert_eq!(k.w(d.length()), k.w((-d).length()));
        assert_eq!(k.gradient(-d), -k.gradient(d));
        assert_eq!(k.w(0.04), 0.0);
        assert_eq!(k.gradient(Vec3::new(0.05, 0.0, 0.0)), Vec3::ZERO);
        assert!(k.laplacian(0.0) > 0.0 && k.laplacian(0.039) > 0.0 && k.laplacian(0.04) == 0.0);
        // The gradient points from j towards i times a negative slope: attraction direction for positive d.
        assert!(k.gradient(Vec3::X * 0.01).x < 0.0);
        // W is continuous at q = 0.5.
        assert!((k.w(0.02 - 1e-6) - k.w(0.02 + 1e-6)).abs() < 1e-2 * k.w(0.02));
    }
}
