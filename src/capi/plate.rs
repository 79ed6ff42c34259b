//! C ABI of `plate`: the in-plane elasticity of a thin lattice plate, its Rayleigh speed, and
//! springs matched to a material.
// The safety contract of every function here is the header's: valid pointers to the buffers and
// lengths given.
#![allow(clippy::missing_safety_doc)]

use super::{deref_mut, dlsm_status, slice, slice_mut, FfiError};
use crate::error::Error;
use crate::material::Material;
use crate::plate::{matched_springs, PlateModuli};

fn moduli_of(m: &[f64]) -> Result<PlateModuli, FfiError> {
    if m[..4].iter().any(|x| !x.is_finite()) {
        return Err(Error::invalid("moduli must be finite").into());
    }
    Ok(PlateModuli {
        c11: m[0],
        c22: m[1],
        c12: m[2],
        c66: m[3],
    })
}

/// In-plane moduli of an infinite plate of the lattice, `layers` particle layers thick (>= 1) at
/// spacing `spacing` (m, > 0), with normal and shear spring stiffnesses `kn` (N/m, > 0) and
/// `ks` (N/m, finite; negative for nu > 0.25). Plane stress, per unit of the modelled
/// thickness layers x spacing; axes x and y of the lattice. Written to `moduli[4]` (required,
/// a fixed-size output) as C11, C22, C12, C66 (Pa).
///
/// Computed from the energy of the central 8 x 8 cells of a 24 x 24 x `layers` block moved
/// affinely in x and y with z relaxed by a static solve (held at one layer, as the PMMA scene
/// holds it), so the free faces count. A thin plate with Eq. 2's springs is not the material:
/// compare these moduli with the material's to see how far it is (`docs/formulation.md`).
/// DLSM_STATUS_NUMERICAL when, with more than one layer, the springs leave the plate without a
/// positive-definite stiffness. The block is checked as `dlsm_lattice_new_box` checks it: a
/// spacing out of range or springs whose critical step is not finite and > 0 give
/// DLSM_STATUS_INVALID_ARGUMENT, a `layers` whose block does not fit in memory
/// DLSM_STATUS_OUT_OF_MEMORY, before it is allocated. Cost: four 24 x 24 x `layers` lattices
/// built, with more than one layer each strained one relaxed by a static solve (up to 20000
/// conjugate-gradient iterations each).
#[no_mangle]
pub unsafe extern "C" fn dlsm_plate_moduli(
    layers: usize,
    spacing: f64,
    kn: f64,
    ks: f64,
    moduli: *mut f64,
) -> dlsm_status {
    export!({
        let out = slice_mut(moduli, 4, "moduli")?;
        let c = PlateModuli::measure(layers, spacing, kn, ks)?;
        out[..4].copy_from_slice(&[c.c11, c.c22, c.c12, c.c66]);
        Ok(())
    })
}

/// Speed (m/s) of a Rayleigh wave along x on a free face normal to y of a medium with the
/// in-plane moduli `moduli[4]` (required: C11, C22, C12, C66 in Pa, finite, as
/// `dlsm_plate_moduli` writes them) and density `rho` (kg/m^3, > 0), into `*speed` (required): the speed that bounds
/// a crack running along x. DLSM_STATUS_NUMERICAL when the moduli admit no surface wave below
/// the shear-wave speed.
#[no_mangle]
pub unsafe extern "C" fn dlsm_plate_rayleigh_speed(
    moduli: *const f64,
    rho: f64,
    speed: *mut f64,
) -> dlsm_status {
    export!({
        let c = moduli_of(slice(moduli, 4, "moduli")?)?;
        let out = deref_mut(speed, "speed")?;
        if !(rho > 0.0 && rho.is_finite()) {
            return Err(Error::invalid(format!("rho must be finite and > 0, got {rho}")).into());
        }
        *out = c.rayleigh_speed(rho).ok_or_else(|| {
            Error::numerical("these moduli have no Rayleigh wave below the shear-wave speed")
        })?;
        Ok(())
    })
}

/// Spring stiffnesses that give a plate of `layers` layers (>= 1) at spacing `spacing` (m)
/// the material's Young's modulus `e` (Pa) and Poisson ratio `nu` in plane stress, loaded
/// along y: Eq. 2's two conditions taken on the plate, free faces included, instead of the
/// bulk. `*kn` and `*ks` (N/m, both required) receive them; set them with
/// `dlsm_lattice_set_stiffness`. Why a thin plate needs other springs than Eq. 2's:
/// `docs/formulation.md`. DLSM_STATUS_INVALID_ARGUMENT when no ratio k_s / k_n in (-0.5, 1)
/// gives nu.
#[no_mangle]
pub unsafe extern "C" fn dlsm_plate_matched_springs(
    e: f64,
    nu: f64,
    layers: usize,
    spacing: f64,
    kn: *mut f64,
    ks: *mut f64,
) -> dlsm_status {
    export!({
        let kn = deref_mut(kn, "kn")?;
        let ks = deref_mut(ks, "ks")?;
        let mat = Material {
            youngs_modulus: e,
            poisson_ratio: nu,
            // Only the stiffness is matched; the mass does not enter.
            density: 1.0,
        };
        let (a, b) = matched_springs(&mat, layers, spacing)?;
        *kn = a;
        *ks = b;
        Ok(())
    })
}
