//! How close to the law's limits the static stage leaves the bonds near the pre-crack tip of the
//! PMMA plate (every bond breakable, RD-F): the largest law variable against the static u*, on
//! the crack plane and off it, and how many bonds are past delta_1 u* and u*. Then the whole
//! plate: how many bonds the linear preload leaves past delta_1 u* (they leave phase I at the
//! first dynamic step when every bond is breakable), the share of particles that have one, how
//! far from the tip they reach, and the far field's largest u / u* (x > 24 mm).
//!
//! usage: cargo run --release --example tip_static_field -- LAYERS DELTA_MM
use dlsm::fracture::law_variable;
use dlsm::pmma::{self, BreakableSet, PmmaConfig};
use dlsm::springs::{kinematics, ShearModel};
use dlsm::{LawKind, LawVariable};
fn main() {
    let arg = |k: usize| {
        std::env::args()
            .nth(k)
            .expect("usage: tip_static_field LAYERS DELTA_MM")
    };
    let layers: usize = arg(1).parse().expect("LAYERS must be a count");
    let delta = arg(2).parse::<f64>().expect("DELTA_MM must be a number") * 1e-3;
    let mut cfg = PmmaConfig::paper(LawKind::RdF, delta);
    cfg.layers = layers;
    cfg.breakable = BreakableSet::All;
    cfg.threads = 1;
    let (mut m, _) = pmma::build(&cfg).unwrap();
    m.set_fracture(false).unwrap();
    m.static_solve(1e-8, 50_000).unwrap();
    let law = m.law().unwrap().clone();
    let us = law.params().u_ult;
    let u1 = law.params().delta1 * us;
    let u = m.displacements().to_vec();
    let eps = m.strains().to_vec();
    let lat = m.lattice().clone();
    let x = m.positions().to_vec();
    // The crack plane lies half a spacing below the plate's mid-height (160 rows).
    let ymid = 0.5 * (cfg.height - cfg.spacing);
    let tip = cfg.crack_length;
    let broken = m.broken_mask().to_vec();
    // Per class (0 = crossing the crack plane, 1 = off it): bonds past delta_1 u* and past u*,
    // the largest u / u* and where (bond midpoint from the tip in spacings, n_x n_y).
    let mut st = [[0usize; 2]; 2];
    let mut mx = [0.0f64; 2];
    let mut where_max = [[0.0f64; 3]; 2];
    for (b, &gone) in broken.iter().enumerate().take(lat.num_bonds()) {
        if gone != 0 {
            continue;
        }
        let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
        let mid = [
            0.5 * (x[i][0] + x[j][0]),
            0.5 * (x[i][1] + x[j][1]),
            0.5 * (x[i][2] + x[j][2]),
        ];
        if (mid[0] - tip).abs() > 1e-3 || (mid[1] - ymid).abs() > 1e-3 {
            continue;
        }
        let plane = ((x[i][1] - ymid) * (x[j][1] - ymid) < 0.0) as usize;
        let c = 1 - plane; // 0 = plane, 1 = off
        let (n, l) = lat.geom(b);
        let k = kinematics(ShearModel::MultiBody, n, l, &u[i], &u[j], &eps[i], &eps[j]);
        let v = law_variable(LawVariable::Norm, &k);
        if v > u1 {
            st[c][0] += 1;
        }
        if v > us {
            st[c][1] += 1;
        }
        if v / us > mx[c] {
            mx[c] = v / us;
            where_max[c] = [(mid[0] - tip) / 1e-4, (mid[1] - ymid) / 1e-4, n[0] * n[1]];
        }
    }
    // The whole plate, for both law variables (the norm, the default, and u_n alone).
    let u2 = law.params().delta2 * us;
    let mut past = [[0usize; 3]; 2];
    let mut far = [0.0f64; 2];
    let mut reach = [0.0f64; 2];
    let mut has = vec![[false; 2]; lat.num_particles()];
    for (b, &gone) in broken.iter().enumerate().take(lat.num_bonds()) {
        if gone != 0 {
            continue;
        }
        let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
        let (n, l) = lat.geom(b);
        let k = kinematics(ShearModel::MultiBody, n, l, &u[i], &u[j], &eps[i], &eps[j]);
        let norm = law_variable(LawVariable::Norm, &k);
        let mid = [0.5 * (x[i][0] + x[j][0]), 0.5 * (x[i][1] + x[j][1])];
        for (v_i, v) in [norm, k.un].into_iter().enumerate() {
            for (t, lim) in [u1, u2, us].into_iter().enumerate() {
                past[v_i][t] += (v > lim) as usize;
            }
            if v > u1 {
                has[i][v_i] = true;
                has[j][v_i] = true;
                let r = ((mid[0] - tip).powi(2) + (mid[1] - ymid).powi(2)).sqrt();
                reach[v_i] = reach[v_i].max(r);
            }
            if mid[0] > 24e-3 {
                far[v_i] = far[v_i].max(v / us);
            }
        }
    }
    for (v_i, name) in ["norm", "normal"].into_iter().enumerate() {
        let share = has.iter().filter(|h| h[v_i]).count() as f64 / has.len() as f64;
        println!(
            "layers {layers} delta {:.2} mm, whole plate, u = {name}: bonds >u1 {} >u2 {} >u* {} of {}; particles with one {:.1} %; farthest from the tip {:.2} mm; far field max u/u* {:.3}",
            delta * 1e3,
            past[v_i][0],
            past[v_i][1],
            past[v_i][2],
            lat.num_bonds(),
            100.0 * share,
            reach[v_i] * 1e3,
            far[v_i]
        );
    }
    println!("layers {layers} delta {:.2} mm: plane: >u1 {} >u* {} max u/u* {:.3} at {:?}; off-plane: >u1 {} >u* {} max u/u* {:.3} at {:?}",
        delta*1e3, st[0][0], st[0][1], mx[0], where_max[0], st[1][0], st[1][1], mx[1], where_max[1]);
}
