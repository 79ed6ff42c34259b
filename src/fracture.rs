//! Fracture bookkeeping of a lattice: which bonds may break, each bond's law state and energy
//! account, pre-cracks, and the log of broken bonds. The law itself is in `law.rs`.

use crate::lattice::Lattice;
use crate::law::{BondState, CohesiveLaw};
use crate::springs::BondKinematics;

/// What the cohesive law reads as a bond's deformation `u`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LawVariable {
    /// The normal elongation u_ij . n.
    Normal,
    /// Default. The norm of normal plus shear deformation, sqrt(u_n^2 + |u_s|^2), while the
    /// bond is in tension (u_n > 0); in compression the normal elongation (contact, no cohesive
    /// damage). The paper writes "u represents the norm of u".
    Norm,
    /// The norm of the tensile normal and the shear deformation, sqrt(max(u_n, 0)^2 + |u_s|^2),
    /// in tension and compression alike: a bond sheared while pressed is damaged by its shear
    /// (its normal contact stays elastic). Under `Norm` such a bond never leaves phase I
    /// however far it is sheared: a torn-out surface fibre held by bonds that are pressed and
    /// sheared far (the small-displacement kinematics see no stretch) can be pushed off by
    /// their negative shear springs until the run goes unstable (docs/validation.md).
    TensileNorm,
}

/// How a softening bond's shear spring follows its damage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DamagedShear {
    /// Default. The shear force is scaled by the same ratio f / (k_n u) as the normal force.
    SameRatio,
    /// As `SameRatio` when k_s >= 0; when k_s < 0 the shear spring is scaled once more by the
    /// damage ratio d = k_sec / k_n (shear ~ d^2, normal ~ d). Scaled like the normal spring, the
    /// damaged bonds of a fracture zone can build up negative shear energy faster than their
    /// normal springs resist it, and a run then runs away with its energy conserved while the
    /// stored energy goes negative. This option is an experiment against that, not yet a cure
    /// (where it helps: docs/validation.md).
    NegativeSquared,
    /// When k_s < 0 a bond that has left phase I carries no shear spring. Past delta_1 u* its
    /// normal tangent stiffness is zero (the plateau) or negative, and the negative shear spring
    /// then gives the bond a negative shear stiffness: with more than one layer and every bond
    /// breakable that localises at 45 degrees at the tip and ejects particles
    /// (docs/validation.md). This
    /// keeps those runs stable, but it is not energy-honest: the (negative) shear energy the
    /// bond held is removed without work, so the energy rises by 1/2 |k_s| |u_s|^2
    /// (`Model::energy_created` counts it then). A bond that later breaks pays it back from its
    /// fracture work; one that never breaks ends with negative dissipation
    /// (`Model::bond_energies`). The default of `dlsm pmma`, not of the library.
    NegativeOff,
}

/// Extra factor on a damaged bond's shear spring (see [`DamagedShear`]).
#[inline]
pub fn shear_damage(ds: DamagedShear, ks: f64, d: f64) -> f64 {
    match ds {
        DamagedShear::NegativeSquared if ks < 0.0 => d,
        DamagedShear::NegativeOff if ks < 0.0 => 0.0,
        _ => 1.0,
    }
}

/// Which bonds may break.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Breakable {
    /// Every bond.
    All,
    /// Only bonds that cross the plane `x[axis] = value` (their ends lie strictly on both sides).
    CrossingPlane { axis: usize, value: f64 },
    /// Only bonds whose midpoint lies inside the box [lo, hi].
    InsideBox { lo: [f64; 3], hi: [f64; 3] },
}

impl Breakable {
    pub(crate) fn admits(&self, lat: &Lattice, b: usize) -> bool {
        let (pi, pj) = (
            lat.pos[lat.bond_i[b] as usize],
            lat.pos[lat.bond_j[b] as usize],
        );
        match *self {
            Breakable::All => true,
            Breakable::CrossingPlane { axis, value } => {
                (pi[axis] - value) * (pj[axis] - value) < 0.0
            }
            Breakable::InsideBox { lo, hi } => (0..3).all(|a| {
                let m = 0.5 * (pi[a] + pj[a]);
                m >= lo[a] && m <= hi[a]
            }),
        }
    }
}

/// A bond broken by the law.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct BrokenBond {
    pub i: u32,
    pub j: u32,
    /// Time (s) of the step in which it broke (the law evaluated at that time level).
    pub time: f64,
    /// Reference midpoint (m).
    pub midpoint: [f64; 3],
}

/// No slot: the bond has no law record (`RecordIndex::slot`).
pub(crate) const NO_SLOT: u32 = u32::MAX;

/// Where each bond's law record is among a model's records (which are in bond order): a
/// per-bond index when the records are many (more than one bond in `DENSE_RECORDS`), else a
/// binary search of the records' bonds, so a model where few bonds may break holds no
/// per-bond array for them. The hot loops find their records by a list built once
/// (`Kernel::law_slots`); a search serves the sparse readers (damaged bonds, energies).
#[derive(Clone, Copy)]
pub struct RecordIndex<'a> {
    /// Per bond: its record's slot or `NO_SLOT`; empty when `bonds` is searched instead.
    pub slot: &'a [u32],
    /// The bond of each record, increasing.
    pub bonds: &'a [u32],
}

/// The per-bond index is kept when more than one bond in this many holds a record.
pub(crate) const DENSE_RECORDS: usize = 8;

impl RecordIndex<'_> {
    /// Bond b's record slot, if it holds one.
    #[inline]
    pub fn get(&self, b: usize) -> Option<usize> {
        if self.slot.is_empty() {
            self.bonds.binary_search(&(b as u32)).ok()
        } else {
            match self.slot[b] {
                NO_SLOT => None,
                s => Some(s as usize),
            }
        }
    }
}

/// A bond's law record. A model holds one only for the bonds that may break (and for any
/// bond whose record already has a history), found through the per-bond slot index.
#[derive(Clone, Copy, Debug, Default)]
pub struct BondRecord {
    pub state: BondState,
    /// Work done on the bond since fracture was switched on, plus the energy it then stored (J).
    pub work: f64,
    /// Previous (u_n, u_s), for the trapezoidal work increment.
    pub x_old: [f64; 4],
    /// Previous normal force (N) and shear stiffness k_s x shear scale (N/m): the previous
    /// shear force is `fs_old * x_old[1..4]`, the same products as when it was applied (a
    /// smaller record for the law pass, which is bound by its loads).
    pub fn_old: f64,
    pub fs_old: f64,
    /// True once the record was started (fracture switched on with this bond intact).
    pub started: bool,
    /// What the bond stored after its last evaluation (J), for the energy it creates in a step
    /// (`law_response`); f32 fits in the record's padding.
    pub stored_prev: f32,
}

// The law pass is bound by loading the records: `stored_prev` must stay in the padding.
#[cfg(target_pointer_width = "64")]
const _: () = assert!(std::mem::size_of::<BondRecord>() == 104);

/// Forces and stored energy of one bond for its kinematics and law record.
#[derive(Clone, Copy, Debug, Default)]
pub struct BondResponse {
    /// Normal force (N, > 0 tension).
    pub fnorm: f64,
    /// Factor on k_s u_s.
    pub shear_scale: f64,
    /// Stored (recoverable) energy (J): the damaged secant's.
    pub stored: f64,
}

/// Response of a broken bond: compression-only contact, no shear.
#[inline]
pub fn broken_response(kn: f64, k: &BondKinematics) -> BondResponse {
    let c = k.un.min(0.0);
    BondResponse {
        fnorm: kn * c,
        shear_scale: 0.0,
        stored: 0.5 * kn * c * c,
    }
}

/// Response of an intact linear spring.
#[inline]
pub fn elastic_response(kn: f64, ks: f64, k: &BondKinematics) -> BondResponse {
    let us2 = k.us[0] * k.us[0] + k.us[1] * k.us[1] + k.us[2] * k.us[2];
    BondResponse {
        fnorm: kn * k.un,
        shear_scale: 1.0,
        stored: 0.5 * kn * k.un * k.un + 0.5 * ks * us2,
    }
}

#[inline]
pub fn law_variable(var: LawVariable, k: &BondKinematics) -> f64 {
    match var {
        LawVariable::Normal => k.un,
        LawVariable::Norm => {
            if k.un > 0.0 {
                (k.un * k.un + k.us[0] * k.us[0] + k.us[1] * k.us[1] + k.us[2] * k.us[2]).sqrt()
            } else {
                k.un
            }
        }
        LawVariable::TensileNorm => {
            let un = k.un.max(0.0);
            (un * un + k.us[0] * k.us[0] + k.us[1] * k.us[1] + k.us[2] * k.us[2]).sqrt()
        }
    }
}

/// Ratio of a state's damaged secant to k_n (1 undamaged, 0 broken).
#[inline]
pub fn secant_ratio(kn: f64, s: &BondState) -> f64 {
    if s.broken != 0 {
        0.0
    } else if s.u_max > 0.0 {
        (s.f_max / s.u_max) / kn
    } else {
        1.0
    }
}

/// Evaluate the law for one breakable bond and update its record. Returns the response,
/// whether it broke now, the energy the bond created in this step (J, >= 0): the negative
/// part of its dissipation increment, work done on it over the step less the change of what
/// it stores, and the change over the step of its net creation max(0, -net dissipation) (J,
/// either sign: what `Model::set_energy_payback` owes or is owed; a bond that pays its
/// creation back from its fracture work cancels its own debt). Normal and shear forces are
/// scaled by the same ratio f / (k_n u); an undamaged bond (`CohesiveLaw::undamaged`) gives
/// the elastic response exactly.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn law_response(
    law: &CohesiveLaw,
    var: LawVariable,
    ds: DamagedShear,
    kn: f64,
    ks: f64,
    dt: f64,
    k: &BondKinematics,
    rec: &mut BondRecord,
) -> (BondResponse, bool, f64, f64) {
    let u = law_variable(var, k);
    let e = law.eval(&rec.state, u, dt);
    // Whether the step can create energy (below): not for a bond broken before it (its
    // account closed; the contact spring is elastic), nor for one undamaged before and after.
    let may_create =
        rec.state.broken == 0 && !(law.undamaged(&rec.state) && law.undamaged(&e.state));
    rec.state = e.state;
    let resp = if e.state.broken != 0 {
        broken_response(kn, k)
    } else if law.undamaged(&e.state) {
        // Exactly the linear spring (the ratio below is 1 only to rounding), so the kernel can
        // treat an undamaged law bond as a plain spring.
        elastic_response(kn, ks, k)
    } else {
        let d = secant_ratio(kn, &e.state);
        let g = shear_damage(ds, ks, d);
        let us2 = k.us[0] * k.us[0] + k.us[1] * k.us[1] + k.us[2] * k.us[2];
        if u > 0.0 {
            let s = e.force / (kn * u);
            // Pressed (only `TensileNorm` reaches here so): the contact stays elastic.
            let (kn_st, fnorm) = if k.un > 0.0 {
                (d * kn, s * kn * k.un)
            } else {
                (kn, kn * k.un)
            };
            BondResponse {
                fnorm,
                shear_scale: s * g,
                stored: 0.5 * kn_st * k.un * k.un + 0.5 * g * d * ks * us2,
            }
        } else {
            BondResponse {
                fnorm: kn * k.un,
                shear_scale: g * d,
                stored: 0.5 * kn * k.un * k.un + 0.5 * g * d * ks * us2,
            }
        }
    };
    // Work done on the bond over the step (trapezoid in u_n and u_s).
    let fs = ks * resp.shear_scale;
    let x = [k.un, k.us[0], k.us[1], k.us[2]];
    let f = [resp.fnorm, fs * k.us[0], fs * k.us[1], fs * k.us[2]];
    let xo = rec.x_old;
    let fo = [
        rec.fn_old,
        rec.fs_old * xo[1],
        rec.fs_old * xo[2],
        rec.fs_old * xo[3],
    ];
    let work_before = rec.work;
    for a in 0..4 {
        rec.work += 0.5 * (fo[a] + f[a]) * (x[a] - xo[a]);
    }
    // Energy created over the step: the negative part of the dissipation increment, work done
    // less the change of stored energy (for the linear spring the trapezoid increment is the
    // change of its stored energy, so an undamaged bond is skipped). The previous stored
    // energy is kept in f32 (the record's padding): its rounding, 6e-8 of a bond's energy,
    // moved the PMMA table's figures in their 9th digit. With k_s < 0 this is what a damaged
    // bond's fading or dropped negative shear spring releases, when it releases it, even if
    // the bond pays it back later from its fracture work (its net dissipation,
    // `Model::bond_energies`, would hide that).
    let (created, owed) = if may_create {
        let dissipated = (rec.work - work_before) - (resp.stored - rec.stored_prev as f64);
        let net_before = work_before - rec.stored_prev as f64;
        let net_after = rec.work - resp.stored;
        (
            (-dissipated).max(0.0),
            (-net_after).max(0.0) - (-net_before).max(0.0),
        )
    } else {
        (0.0, 0.0)
    };
    rec.stored_prev = resp.stored as f32;
    rec.x_old = x;
    rec.fn_old = resp.fnorm;
    rec.fs_old = fs;
    (resp, e.broke_now, created, owed)
}

/// Start a record at the current kinematics: no rate spike on the first step, work = stored.
pub fn start_record(var: LawVariable, kn: f64, ks: f64, k: &BondKinematics, rec: &mut BondRecord) {
    let r = elastic_response(kn, ks, k);
    rec.state.u_prev = law_variable(var, k);
    rec.x_old = [k.un, k.us[0], k.us[1], k.us[2]];
    rec.fn_old = r.fnorm;
    rec.fs_old = ks;
    rec.work = r.stored;
    rec.stored_prev = r.stored as f32;
    rec.started = true;
}

/// Stored energy of a breakable bond for its record at kinematics k (no state change).
#[inline]
pub fn stored_energy(
    law: &CohesiveLaw,
    var: LawVariable,
    ds: DamagedShear,
    kn: f64,
    ks: f64,
    k: &BondKinematics,
    s: &BondState,
) -> f64 {
    if s.broken != 0 {
        return broken_response(kn, k).stored;
    }
    if law.undamaged(s) {
        // As `law_response`: exactly the linear spring.
        return elastic_response(kn, ks, k).stored;
    }
    let d = secant_ratio(kn, s);
    let us2 = k.us[0] * k.us[0] + k.us[1] * k.us[1] + k.us[2] * k.us[2];
    let u = law_variable(var, k);
    let kn_st = if u > 0.0 && k.un > 0.0 { d * kn } else { kn };
    0.5 * kn_st * k.un * k.un + 0.5 * shear_damage(ds, ks, d) * d * ks * us2
}

/// Does the bond from a to b cross the axis-aligned rectangle in the plane `x[axis] = value`,
/// spanning [lo, hi] in the other two axes (lo/hi given as 3-vectors; the `axis` entry ignored)?
pub fn crosses_rectangle(
    a: &[f64; 3],
    b: &[f64; 3],
    axis: usize,
    value: f64,
    lo: &[f64; 3],
    hi: &[f64; 3],
) -> bool {
    let (da, db) = (a[axis] - value, b[axis] - value);
    if da * db >= 0.0 {
        return false;
    }
    let t = da / (da - db);
    (0..3).filter(|&c| c != axis).all(|c| {
        let x = a[c] + t * (b[c] - a[c]);
        x >= lo[c] && x <= hi[c]
    })
}

/// How a damaged bond's weight in the particles' strain fit follows its damage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitWeight {
    /// Default. 1 while intact, 0 once broken (the paper's DLSM). With `FitUpdate::Freeze` the
    /// strain stays continuous when the bond leaves and no energy is created.
    Binary,
    /// The bond's damaged-secant ratio d = k_sec / k_n (1 intact, 0 broken): the bond fades out
    /// of the fit as it softens. Also energy-honest with `Freeze`, but a softening bond then
    /// stops carrying its share of the strain early, which slows RD-F cracks (docs/validation.md).
    Fade,
    /// 1 until the bond's history maximum passes the static ultimate deformation u* (its
    /// damaged secant is then zero: the rate-independent law would have broken it), 0 from then
    /// on, though the rate boost of Eq. 15 (RD-P, RD-F) still holds it together. Such a bond is a
    /// crack bridged by a rate-held cohesive force: its opening is a displacement jump, not
    /// strain. Kept in the fit (`Binary`), openings of many u* (RD-P bonds open beyond a
    /// spacing) become the crack-face particles' fitted strain; with k_s < 0 the shear energy
    /// of their intact neighbours then falls as the square of the opening while the bridging
    /// force stays bounded: an energy unbounded below, and a kinetic-energy runaway (RD-P with
    /// more than one layer). With `Freeze` the weight leaves without creating energy.
    /// Softening bonds below u* keep their full weight, as in `Binary`. Not the default: how it
    /// changes the runs' stability, energy audits and crack speeds is in docs/validation.md.
    Ultimate,
}

impl FitWeight {
    /// The fit weight this rule gives a bond with law state `s` (k_n for the secant ratio).
    #[inline]
    pub(crate) fn weight(self, kn: f64, s: &BondState) -> f64 {
        match self {
            FitWeight::Binary => 1.0,
            FitWeight::Fade => secant_ratio(kn, s).clamp(0.0, 1.0),
            FitWeight::Ultimate => {
                if secant_ratio(kn, s) > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }
}

/// What happens to the fit when a bond's weight drops.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitUpdate {
    /// Remove the lost weight from the fit (A and B) and refit: the literal reading of "broken
    /// bonds drop out of the fit". Removing a stretched bond changes its particles' strain at
    /// fixed displacements, and with k_s < 0 the shear energy of their other bonds with it, with
    /// no work paid: energy is created (how much: docs/validation.md).
    Refit,
    /// The bond's current relative displacement leaves the fit (A), but the part of it that the
    /// lost weight carried is kept, frozen at its value when the weight dropped (at t_n, the
    /// level whose strains found the drop), and the fit matrix B keeps the bond. The strain is
    /// then continuous when a bond leaves, the forces stay the exact gradient of the energy,
    /// and no energy is created in the continuous limit; the fit never becomes ill-conditioned.
    /// The cost: a frozen residual in the strain of crack-face particles. In the time-discrete
    /// run each drop still costs an energy error of order dt: the step from t_n to t_n+1 used
    /// the live map from displacements to strain at t_n and the frozen one from t_n+1 on, and
    /// the two differ at t_n+1 by the bond's motion over the step (docs/validation.md).
    Freeze,
    /// Default. As `Freeze`, but frozen at the mean of the relative displacements at t_n and
    /// t_n+1, the two levels around the step in which the weight dropped. The live and frozen
    /// maps then differ by half the bond's motion over the step, with opposite signs at the two
    /// levels, and the first-order parts of the energy error cancel: what is left is of order
    /// dt^2 (docs/validation.md). Bonds cut at rest
    /// (`cut_rectangle_loaded`) freeze their current relative displacement.
    FreezeMidstep,
}

/// A change of one bond's fit weight found by a step's law pass (`law_bond_step`), or a cut.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FitEvent {
    pub bond: u32,
    pub weight: f64,
    pub broke_now: bool,
    /// Relative displacement u_j - u_i when the weight dropped (m).
    pub du: [f64; 3],
}

/// What a step's law bonds follow: the law, the deformation it reads, the damaged shear
/// spring, the fit-weight rule and the time step.
#[derive(Clone, Copy)]
pub(crate) struct LawStep<'a> {
    pub law: &'a CohesiveLaw,
    pub var: LawVariable,
    pub shear_damage: DamagedShear,
    pub fit: FitWeight,
    pub dt: f64,
}

/// What one step did to one intact law bond (`law_bond_step`).
pub(crate) struct LawBondStep {
    /// Its normal force and shear scale for this step.
    pub response: BondResponse,
    /// Its break, or the drop of its fit weight, if either happened.
    pub event: Option<FitEvent>,
    /// Energy it created in the step (J, see `law_response`).
    pub created: f64,
    /// The change of its net creation: what its particles owe the payback (J).
    pub owed: f64,
    /// It left the undamaged state in this step.
    pub damaged_now: bool,
}

/// The outcome of one step for the intact law bond `b` with kinematics `k`: its record
/// advanced once by the law (`law_response`), and the fit event its new state gives under
/// `c.fit` against its current fit weight `fit_w`, with its relative displacement in `u`.
/// The kernel's law pass and the reference bond pass both call this, so a law bond does the
/// same on either path.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn law_bond_step(
    c: &LawStep,
    kn: f64,
    ks: f64,
    k: &BondKinematics,
    rec: &mut BondRecord,
    lat: &Lattice,
    u: &[[f64; 3]],
    b: usize,
    fit_w: f64,
) -> LawBondStep {
    let was_undamaged = c.law.undamaged(&rec.state);
    let (response, now, created, owed) =
        law_response(c.law, c.var, c.shear_damage, kn, ks, c.dt, k, rec);
    let du = || {
        let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
        [u[j][0] - u[i][0], u[j][1] - u[i][1], u[j][2] - u[i][2]]
    };
    let event = if now {
        Some(FitEvent {
            bond: b as u32,
            weight: 0.0,
            broke_now: true,
            du: du(),
        })
    } else if c.fit != FitWeight::Binary {
        let w = c.fit.weight(kn, &rec.state);
        (w < fit_w).then(|| FitEvent {
            bond: b as u32,
            weight: w,
            broke_now: false,
            du: du(),
        })
    } else {
        None
    };
    LawBondStep {
        response,
        event,
        created,
        owed,
        damaged_now: was_undamaged && !c.law.undamaged(&rec.state),
    }
}

#[cfg(test)]
mod tests {
    use super::FitWeight;
    use crate::law::{BondState, CohesiveLaw, LawKind, MaterialLawInputs, RateParams};

    /// `Ultimate` keeps a softening bond at full weight and drops it once it is past the static
    /// u* but still held by the rate boost; `Binary` keeps both, `Fade` follows the secant.
    #[test]
    fn ultimate_fit_weight_drops_at_the_static_ultimate_deformation() {
        let kn = 2.204e5;
        let law = CohesiveLaw::from_material(
            LawKind::RdP,
            kn,
            &MaterialLawInputs::pmma(),
            RateParams::paper_rdp(),
        )
        .unwrap();
        let u_ult = law.params().u_ult;
        let rate = 500.0; // m/s: u*-hat well above u*
        assert!(law.u_ult_hat(rate) > 1.5 * u_ult);
        let soft = law.eval_with_rate(&BondState::default(), 0.9 * u_ult, rate);
        assert!(soft.state.broken == 0 && soft.state.past_peak == 1);
        assert_eq!(FitWeight::Ultimate.weight(kn, &soft.state), 1.0);
        let fade = FitWeight::Fade.weight(kn, &soft.state);
        assert!(fade > 0.0 && fade < 1.0, "{fade}");
        let held = law.eval_with_rate(&soft.state, 1.2 * u_ult, rate);
        assert!(
            held.state.broken == 0 && held.force > 0.0,
            "rate-held bridging bond"
        );
        assert_eq!(FitWeight::Ultimate.weight(kn, &held.state), 0.0);
        assert_eq!(FitWeight::Fade.weight(kn, &held.state), 0.0);
        assert_eq!(FitWeight::Binary.weight(kn, &held.state), 1.0);
    }
}
