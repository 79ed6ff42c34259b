//! `dlsm bench`: milliseconds per step of the full step (normal and multi-body shear springs,
//! the RD-F law, fracture on) on the PMMA plate at given sizes and thread counts, interleaved
//! round by round, and the static preload's time. docs/performance.md discusses the numbers.

use crate::opts::{Opts, BREAKABLES, R};
use dlsm::pmma::{self, defaults, BreakableSet, PmmaConfig};
use dlsm::LawKind;

pub const USAGE: &str = "usage: dlsm bench [options]

Milliseconds per step of the full step (normal + multi-body shear + RD-F law, fracture on) on
the PMMA plate at the given sizes and thread counts, interleaved round by round (the best of the
rounds is kept), after the static preload, whose time is printed too. The plate is as large as
the size asks at 0.1 mm spacing, loaded to the strain of the paper's Delta = 0.10 mm.

options:
  --sizes NXxNYxNZ[,...]      lattice sizes (default 320x160x1,320x160x10)
  --threads N[,...]           thread counts (default 1,2)
  --steps N                   steps per timing (default 20)
  --rounds R                  rounds of timings (default 3)
  --breakable paper|plane|all bonds that may break (default paper: the crack plane)
  --no-static                 skip the preload: start from the affine field
  --csv FILE                  also write the rows to FILE
  --breakdown                 also print the memory per particle array by array
";

/// The plan: sizes, thread counts, steps per timing, rounds, and how the plate starts.
struct Plan {
    threads: Vec<usize>,
    steps: u64,
    rounds: usize,
    breakable: BreakableSet,
    no_static: bool,
    breakdown: bool,
}

/// `dlsm bench`: the full step on the PMMA plate (RD-F, fracture on, after the static stage).
pub fn main(args: &[String]) -> R<()> {
    let o = Opts::parse_with_flags(
        args,
        &["sizes", "threads", "steps", "rounds", "csv", "breakable"],
        &["no-static", "breakdown"],
    )?;
    let sizes: Vec<[usize; 3]> = o
        .str("sizes", "320x160x1,320x160x10")
        .split(',')
        .map(|t| {
            let v: Vec<usize> = t.split('x').filter_map(|x| x.parse().ok()).collect();
            if v.len() == 3 {
                Ok([v[0], v[1], v[2]])
            } else {
                Err(format!("--sizes: `{t}` is not NXxNYxNZ"))
            }
        })
        .collect::<R<_>>()?;
    let plan = Plan {
        threads: o
            .str("threads", "1,2")
            .split(',')
            .map(|t| {
                t.parse()
                    .map_err(|_| format!("--threads: `{t}` is not a count"))
            })
            .collect::<R<_>>()?,
        steps: o.usize("steps", 20)? as u64,
        rounds: o.usize("rounds", 3)?,
        breakable: o.choice("breakable", BREAKABLES, defaults::BREAKABLE)?,
        no_static: o.flag("no-static"),
        breakdown: o.flag("breakdown"),
    };
    println!(
        "{:>9} {:>9} {:>7} {:>11} {:>15} {:>10} {:>9}",
        "particles",
        "bonds",
        "threads",
        "ms_per_step",
        "bond_steps_per_s",
        "B/particle",
        "static_s"
    );
    let mut rows = Vec::new();
    for n in sizes {
        rows.extend(time_size(n, &plan).map_err(|e| e.to_string())?);
    }
    if let Some(path) = o.get("csv") {
        crate::report::write_csv(
            std::path::Path::new(path),
            "particles,bonds,threads,ms_per_step,bond_steps_per_s,bytes_per_particle",
            rows.iter().map(|r| r.to_string()),
        )?;
    }
    Ok(())
}

/// One plate size (particles in x, y, z): its table rows printed, its CSV rows returned.
fn time_size(n: [usize; 3], plan: &Plan) -> dlsm::Result<Vec<String>> {
    let mut cfg = PmmaConfig::paper(LawKind::RdF, 0.1e-3);
    // Spacing 0.1 mm; the plate is as large as the size asks (the paper's is 320 x 160).
    cfg.length = cfg.spacing * n[0] as f64;
    cfg.height = cfg.spacing * n[1] as f64;
    cfg.crack_length = cfg.length / 8.0;
    cfg.layers = n[2];
    // The strain of the paper's Delta = 0.10 mm load on its 16 mm plate, whatever the size.
    cfg.delta = 0.1e-3 * cfg.height / 16e-3;
    cfg.breakable = plan.breakable;
    let rss0 = resident_bytes();
    let (mut m, _) = pmma::build(&cfg)?;
    let rss_built = resident_bytes();
    let bytes_built = m.memory_bytes();
    let t = std::time::Instant::now();
    m.set_fracture(false)?;
    // Without the preload the plate starts from the affine field (u_y linear from -Delta to
    // +Delta between the loaded rows), so the rows do not jump by Delta in the first step;
    // the step costs the same.
    let static_s = if plan.no_static {
        dlsm::pmma::set_affine_preload(&mut m, cfg.delta)?;
        f64::NAN
    } else {
        m.static_solve(1e-8, 50_000)?;
        t.elapsed().as_secs_f64()
    };
    m.set_dt(defaults::DT_FRAC * m.critical_dt())?;
    m.set_fracture(true)?;
    m.step(2)?;
    // Interleave thread counts round by round (the second core comes and goes); keep the best.
    let threads = &plan.threads;
    let mut best = vec![f64::INFINITY; threads.len()];
    for _ in 0..plan.rounds {
        for (k, &th) in threads.iter().enumerate() {
            m.set_threads(th)?;
            let t = std::time::Instant::now();
            m.step(plan.steps)?;
            best[k] = best[k].min(t.elapsed().as_secs_f64() * 1e3 / plan.steps as f64);
        }
    }
    let np = m.num_particles() as f64;
    let bpp = m.memory_bytes() as f64 / np;
    let rss_run = resident_bytes();
    let mut rows = Vec::new();
    for (k, &th) in threads.iter().enumerate() {
        let bsps = m.num_bonds() as f64 / (best[k] * 1e-3);
        println!(
            "{:>9} {:>9} {:>7} {:>11.2} {:>15.3e} {:>10.0} {:>9.2}",
            m.num_particles(),
            m.num_bonds(),
            th,
            best[k],
            bsps,
            bpp,
            static_s
        );
        rows.push(format!(
            "{},{},{},{:.4},{:.6e},{:.1}",
            m.num_particles(),
            m.num_bonds(),
            th,
            best[k],
            bsps,
            bpp
        ));
    }
    let growth = |r: Option<usize>| match (rss0, r) {
        (Some(a), Some(b)) => format!("{:.0}", b.saturating_sub(a) as f64 / np),
        _ => "n/a".to_string(),
    };
    println!(
        "memory ({} particles): {:.0} B/particle after creation (resident growth {}), \
         {bpp:.0} after the steps (resident growth {})",
        m.num_particles(),
        bytes_built as f64 / np,
        growth(rss_built),
        growth(rss_run)
    );
    if plan.breakdown {
        for (name, bytes) in m.memory_breakdown() {
            if bytes > 0 {
                println!("  {name:<20} {:>9.1} B/particle", bytes as f64 / np);
            }
        }
    }
    Ok(rows)
}

/// The process's resident memory (bytes, `/proc/self/statm`; None where it cannot be read).
fn resident_bytes() -> Option<usize> {
    let s = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: usize = s.split_whitespace().nth(1)?.parse().ok()?;
    // SAFETY: sysconf has no preconditions.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    Some(pages * usize::try_from(page).ok()?)
}
