//! The `dlsm` command line: a dispatcher to one module per subcommand. `dlsm params` prints
//! micro-parameters, `dlsm pmma` runs the paper's PMMA strip tests and writes their tables and
//! charts, `dlsm sweep` and `dlsm calibrate` run series of them, `dlsm bench` times the step.
//! Every subcommand answers `--help` (or `-h`) with its usage on stdout.

// The options are checked with negated comparisons (`!(x > 0.0)`) on purpose: they refuse NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod bench;
mod calibrate;
mod mpi;
mod opts;
mod params;
mod pmma;
mod progress;
mod report;
mod sweep;

use std::process::ExitCode;

/// A subcommand: its name, its usage (`dlsm <name> --help`) and what runs it.
type Command = (&'static str, &'static str, fn(&[String]) -> opts::R<()>);

const COMMANDS: [Command; 5] = [
    ("params", params::USAGE, params::main),
    ("bench", bench::USAGE, bench::main),
    ("sweep", sweep::USAGE, sweep::main),
    ("calibrate", calibrate::USAGE, calibrate::main),
    ("pmma", pmma::USAGE, pmma::main),
];

const USAGE: &str = "usage: dlsm <command> [options]

commands:
  params   micro-parameters of a box lattice and its cohesive law, as `name = value` lines (SI),
           with the modelled plate's in-plane moduli and Rayleigh speed
  bench    ms per step of the full step (normal + multi-body shear + RD-F law, fracture on) on
           the PMMA plate at given sizes and thread counts, interleaved; static preload time
  sweep    crack-speed error against run time over spacing, layers and time step (RD-F at
           0.10 and 0.16 mm by default): sweep.csv, a Pareto chart, the cheapest configuration
           within 3 % of the finest run
  calibrate  fit the RD-F rate parameters of Eq. 15 to the six speeds of Eq. 1 (Nelder-Mead,
           each evaluation a set of PMMA runs)
  pmma     the paper's PMMA strip tests: crack speed against stored energy for each law and load;
           prints a table, writes DIR/pmma.csv, DIR/pmma_extra.csv, DIR/tip_<law>_<delta>.csv,
           DIR/branches_<law>_<delta>.csv (every bond breakable) and PNG charts

`dlsm <command> --help` lists a command's options.
";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(|s| s.as_str()) {
        Some("-h") | Some("--help") | Some("help") => {
            print!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Some(name) => match COMMANDS.iter().find(|c| c.0 == name) {
            Some((_, usage, _)) if opts::wants_help(&args[1..]) => {
                print!("{usage}");
                return ExitCode::SUCCESS;
            }
            Some((_, _, run)) => run(&args[1..]),
            None => Err(format!("unknown command `{name}`\n\n{USAGE}")),
        },
        None => Err(USAGE.to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dlsm: {e}");
            ExitCode::from(2)
        }
    }
}
