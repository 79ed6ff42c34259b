//! The per-bond reference passes: the force of every bond into its own slot, then a gather
//! per particle. The multi-body step runs the per-particle kernel instead (`step::kernel`);
//! these serve the other shear models, `Model::bond_forces`, and the check of the kernel
//! (`Model::set_reference_kernel`):
//!   1. per particle: least-squares strain (`fit_strains`, not for two-body shear);
//!   2. per bond: the bond's normal force (its law, with one), its shear force vector, or its
//!      whole force (`bond_pass`);
//!   3. per particle (multi-body shear): T_p and M_p = T_p B_p^-1 from its bonds' shear forces;
//!   4. per bond (multi-body shear): the shear part w (M_i + M_j) dx_b added to its force;
//!   5. per particle: the forces of its bonds summed in the adjacency's fixed order (`gather`).
//!
//! No pass writes to another element's slot, and the chunks are fixed, so the results are
//! bit-identical for any number of threads.

use super::kernel::CHUNK;
use super::shared::SharedMut;
use crate::fracture::{law_bond_step, BondRecord, FitEvent, LawStep, RecordIndex};
use crate::lattice::Lattice;
use crate::springs::{bond_force, bond_kin, BondKinematics, ShearModel};
use crate::strain::{self, FitData, Sym3};
use rayon::prelude::*;

/// Particle strains for `u` when the shear model needs them (the two-body spring does not).
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_strains(
    lat: &Lattice,
    shear: ShearModel,
    fit: FitData,
    fit_inv: &[Sym3],
    fit_ok: &[bool],
    u: &[[f64; 3]],
    eps: &mut [Sym3],
) {
    if shear != ShearModel::TwoBody {
        strain::particle_strains(lat, fit, fit_inv, fit_ok, u, eps);
    }
}

/// Scratch arrays of the force passes.
#[derive(Clone, Default)]
pub(crate) struct Scratch {
    /// Bond shear force vector s k_s u_s (N), pass 2.
    pub q: Vec<[f64; 3]>,
    /// M_p = T_p B_p^-1 (row-major 3x3) of the energy-consistent multi-body spring, pass 3.
    pub m: Vec<[f64; 9]>,
    /// The displacements a step writes (then swapped with the model's).
    pub u_new: Vec<[f64; 3]>,
    /// Energy each particle paid back in the step (J; `Model::set_energy_payback`).
    pub paid: Vec<f64>,
}

/// How pass 2 treats bonds.
pub(crate) enum PassMode<'a> {
    /// Linear operator of the intact lattice (static solve): broken bonds open, no contact.
    Linear,
    /// A time step: broken bonds keep compression-only contact; with `law`, breakable intact
    /// bonds follow it and their records are updated.
    Dynamic { law: Option<LawCtx<'a>> },
}

/// The law of a time step's bond pass: what the law bonds follow, which bonds they are, and
/// their records (each written by the pass over its own bond only).
pub(crate) struct LawCtx<'a> {
    pub step: LawStep<'a>,
    pub breakable: &'a [u8],
    pub recs: SharedMut<BondRecord>,
    /// Where each bond's record is, and the number of records.
    pub rec: RecordIndex<'a>,
    pub nrec: usize,
}

/// Passes 2-4: the force on each bond's first particle into `out`. Returns the bonds that
/// broke in this pass, in increasing order.
#[allow(clippy::too_many_arguments)]
pub(crate) fn bond_pass(
    lat: &Lattice,
    shear: ShearModel,
    kn: f64,
    ks: f64,
    u: &[[f64; 3]],
    eps: &[Sym3],
    fit_w: &[f64],
    fit_inv: &[Sym3],
    broken: &[u8],
    mode: &PassMode,
    scratch: &mut Scratch,
    out: &mut [[f64; 3]],
) -> (Vec<FitEvent>, f64, Vec<(u32, f64)>) {
    let nb = lat.num_bonds();
    let n = lat.num_particles();
    let multibody = shear == ShearModel::MultiBody;
    if multibody {
        scratch.q.resize(nb, [0.0; 3]);
        scratch.m.resize(n, [0.0; 9]);
    }
    let respond = |b: usize, k: &BondKinematics| -> (f64, f64, Option<FitEvent>, f64, f64) {
        if broken[b] != 0 {
            return match mode {
                PassMode::Linear => (0.0, 0.0, None, 0.0, 0.0),
                PassMode::Dynamic { .. } => (kn * k.un.min(0.0), 0.0, None, 0.0, 0.0),
            };
        }
        if let PassMode::Dynamic { law: Some(c) } = mode {
            if c.breakable[b] != 0 {
                let s = c.rec.get(b).expect("a breakable bond holds a law record");
                assert!(s < c.nrec);
                // SAFETY: bond b's record is only touched by this iteration (see LawCtx; each
                // bond has its own slot), and s is in bounds (checked above).
                let rec = unsafe { c.recs.at(s) };
                let x = law_bond_step(&c.step, kn, ks, k, rec, lat, u, b, fit_w[b]);
                let r = x.response;
                return (r.fnorm, r.shear_scale, x.event, x.created, x.owed);
            }
        }
        (kn * k.un, 1.0, None, 0.0, 0.0)
    };
    // Pass 2, in fixed chunks so the list of broken bonds comes out in bond order.
    let qs: &mut [[f64; 3]] = if multibody { &mut scratch.q } else { &mut [] };
    // Per chunk: events, energy created, (bond, owed).
    type ChunkOut = (Vec<FitEvent>, f64, Vec<(u32, f64)>);
    // One chunk of bonds: each bond's force into `fc`, and with `qc` (multi-body shear) its
    // normal force alone, its shear force vector into `qc`.
    let chunk = |c: usize, fc: &mut [[f64; 3]], mut qc: Option<&mut [[f64; 3]]>| -> ChunkOut {
        let mut now = Vec::new();
        let mut created = 0.0;
        let mut owed_by = Vec::new();
        for k in 0..fc.len() {
            let b = c * CHUNK + k;
            let kin = bond_kin(lat, shear, u, eps, b);
            let (fnorm, sc, ev, c, owed) = respond(b, &kin);
            created += c;
            if owed != 0.0 {
                owed_by.push((b as u32, owed));
            }
            if let Some(e) = ev {
                now.push(e);
            }
            match qc.as_deref_mut() {
                Some(qc) => {
                    let nrm = lat.geom(b).0;
                    fc[k] = [fnorm * nrm[0], fnorm * nrm[1], fnorm * nrm[2]];
                    let s = ks * sc;
                    qc[k] = [s * kin.us[0], s * kin.us[1], s * kin.us[2]];
                }
                None => fc[k] = bond_force(lat.geom(b).0, &kin, fnorm, ks, sc),
            }
        }
        (now, created, owed_by)
    };
    let lists: Vec<ChunkOut> = if multibody {
        out.par_chunks_mut(CHUNK)
            .zip(qs.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (fc, qc))| chunk(c, fc, Some(qc)))
            .collect()
    } else {
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .map(|(c, fc)| chunk(c, fc, None))
            .collect()
    };
    let created: f64 = lists.iter().map(|l| l.1).sum();
    let mut broke = Vec::new();
    let mut owed_by = Vec::new();
    for (e, _, cb) in lists {
        broke.extend(e);
        owed_by.extend(cb);
    }
    if !multibody {
        return (broke, created, owed_by);
    }
    // Pass 3: T_p = dU_s/deps_p = 1/2 sum_b sym(q_b dx_b^T) over p's bonds, M_p = T_p B_p^-1.
    let q = &scratch.q;
    scratch
        .m
        .par_iter_mut()
        .enumerate()
        .with_min_len(512)
        .for_each(|(p, m)| {
            let mut t = [0.0f64; 6];
            for k in lat.adj(p) {
                let b = lat.adj_bond[k] as usize;
                // dx orientation cancels in q dx^T (q flips with n), so no sign is needed. No fit
                // weight here: a bond's shear energy depends on eps_b whatever its own weight.
                let (nb_, l) = lat.geom(b);
                let w = 0.5 * l;
                let qb = &q[b];
                t[0] += w * qb[0] * nb_[0];
                t[1] += w * qb[1] * nb_[1];
                t[2] += w * qb[2] * nb_[2];
                t[3] += w * 0.5 * (qb[1] * nb_[2] + qb[2] * nb_[1]);
                t[4] += w * 0.5 * (qb[0] * nb_[2] + qb[2] * nb_[0]);
                t[5] += w * 0.5 * (qb[0] * nb_[1] + qb[1] * nb_[0]);
            }
            let g = strain::times_sym(&strain::sym_full(&t), &fit_inv[p]);
            for r in 0..3 {
                m[3 * r..3 * r + 3].copy_from_slice(&g[r]);
            }
        });
    // Pass 4: shear part of the bond force, w (M_i + M_j) dx_b (w: the bond's fit weight).
    // (Not fused into the gather: there the partner's M would be a scattered read.)
    let m = &scratch.m;
    out.par_iter_mut()
        .enumerate()
        .with_min_len(2048)
        .for_each(|(b, f)| {
            let w = fit_w[b];
            if w == 0.0 {
                return;
            }
            let sh = mb_bond_force(
                lat,
                b,
                w,
                &m[lat.bond_i[b] as usize],
                &m[lat.bond_j[b] as usize],
            );
            f[0] += sh[0];
            f[1] += sh[1];
            f[2] += sh[2];
        });
    (broke, created, owed_by)
}

/// Shear part of bond b's force on its first particle: w (M_i + M_j) dx_b.
#[inline(always)]
fn mb_bond_force(lat: &Lattice, b: usize, w: f64, mi: &[f64; 9], mj: &[f64; 9]) -> [f64; 3] {
    let (nb_, l) = lat.geom(b);
    let lw = l * w;
    let mut f = [0.0; 3];
    for r in 0..3 {
        f[r] = lw
            * ((mi[3 * r] + mj[3 * r]) * nb_[0]
                + (mi[3 * r + 1] + mj[3 * r + 1]) * nb_[1]
                + (mi[3 * r + 2] + mj[3 * r + 2]) * nb_[2]);
    }
    f
}

/// Pass 5 gather: total bond force on particle p, summed in the adjacency's fixed order.
#[inline]
pub(crate) fn gather(lat: &Lattice, bond_f: &[[f64; 3]], p: usize) -> [f64; 3] {
    let mut f = [0.0; 3];
    for k in lat.adj(p) {
        let s = lat.sign(p, k);
        let fb = &bond_f[lat.adj_bond[k] as usize];
        f[0] += s * fb[0];
        f[1] += s * fb[1];
        f[2] += s * fb[2];
    }
    f
}
