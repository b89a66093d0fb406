//! Vendor SDKs loaded at run time (dlopen), so no build needs them: Force Dimension ([`dhd`]),
//! 3D Systems OpenHaptics HD ([`openhaptics`]) and Haption Virtuose ([`virtuose`]). Every symbol is
//! looked up and checked; a missing library or symbol gives an error that names the library, the
//! symbol and the paths searched.

pub mod dhd;
pub mod dlopen;
pub mod openhaptics;
pub mod virtuose;

use glam::{DMat3, DVec3};

/// The frame of Force Dimension and (assumed, see docs/haptics.md) Haption devices: x towards the
/// user, y to the right, z up. `to_tactus` maps such a vector to the tactus device frame (x right, y
/// up, z towards the user): (x, y, z)_vendor -> (y, z, x)_tactus. A rotation of the axes, det = +1.
pub fn xfwd_zup_to_tactus(v: DVec3) -> DVec3 {
    DVec3::new(v.y, v.z, v.x)
}

/// The inverse of [`xfwd_zup_to_tactus`]: (x, y, z)_tactus -> (z, x, y)_vendor.
pub fn tactus_to_xfwd_zup(v: DVec3) -> DVec3 {
    DVec3::new(v.z, v.x, v.y)
}

/// The same change of frame for a rotation matrix: R_t = P R_v Pᵀ.
pub fn xfwd_zup_rotation_to_tactus(r: &DMat3) -> DMat3 {
    let p = DMat3::from_cols(DVec3::new(0.0, 0.0, 1.0), DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0));
    p * *r * p.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_change_is_a_proper_rotation() {
        let v = DVec3::new(1.0, 2.0, 3.0);
        assert_eq!(xfwd_zup_to_tactus(v), DVec3::new(2.0, 3.0, 1.0));
        assert_eq!(tactus_to_xfwd_zup(xfwd_zup_to_tactus(v)), v);
        // Vendor "up" (z) is tactus y; vendor "towards the user" (x) is tactus z.
        assert_eq!(xfwd_zup_to_tactus(DVec3::Z), DVec3::Y);
        assert_eq!(xfwd_zup_to_tactus(DVec3::X), DVec3::Z);
        // A rotation about vendor z (up) is a rotation about tactus y by the same angle.
        let r = xfwd_zup_rotation_to_tactus(&DMat3::from_rotation_z(0.4));
        assert!((r - DMat3::from_rotation_y(0.4)).abs_diff_eq(DMat3::ZERO, 1e-12));
        let p = xfwd_zup_rotation_to_tactus(&DMat3::IDENTITY);
        assert!((p.determinant() - 1.0).abs() < 1e-12);
    }
}
