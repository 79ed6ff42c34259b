//! The options shared by the subcommands: `--key value` and `--flag` parsing (`Opts`), the
//! named choices (`--fit-weight ultimate`, ...) with their names for the CSV files, and the
//! option groups that several subcommands take (the law and fit rules, the small plate).
//! Defaults come from `dlsm::pmma::defaults`, so that every subcommand runs the same set-up.

use dlsm::pmma::{defaults, BreakableSet, PmmaConfig, Precrack, RateWindow, Springs};
use dlsm::{DamagedShear, FitUpdate, FitWeight, LawKind, LawVariable, ShearModel};
use std::collections::{HashMap, HashSet};

/// The error of a subcommand: a message for stderr (the command then exits with 2).
pub type R<T> = std::result::Result<T, String>;

/// Whether the arguments ask for the subcommand's usage (`--help` or `-h` anywhere).
pub fn wants_help(args: &[String]) -> bool {
    args.iter().any(|a| a == "--help" || a == "-h")
}

/// `--key value` options (and `--flag`s without a value) after the subcommand.
pub struct Opts(HashMap<String, String>, HashSet<String>);

impl Opts {
    pub fn parse(args: &[String], known: &[&str]) -> R<Self> {
        Self::parse_with_flags(args, known, &[])
    }
    pub fn parse_with_flags(args: &[String], known: &[&str], flags: &[&str]) -> R<Self> {
        let mut m = HashMap::new();
        let mut f = HashSet::new();
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let key = a
                .strip_prefix("--")
                .ok_or_else(|| format!("unexpected argument `{a}`"))?;
            if flags.contains(&key) {
                f.insert(key.to_string());
                continue;
            }
            if !known.contains(&key) {
                return Err(format!("unknown option `--{key}`"));
            }
            let v = it
                .next()
                .ok_or_else(|| format!("option `--{key}` needs a value"))?;
            m.insert(key.to_string(), v.clone());
        }
        Ok(Opts(m, f))
    }
    pub fn flag(&self, key: &str) -> bool {
        self.1.contains(key)
    }
    pub fn has(&self, key: &str) -> bool {
        self.0.contains_key(key)
    }
    pub fn get(&self, key: &str) -> Option<&str> {
        self.0.get(key).map(|s| s.as_str())
    }
    pub fn f64(&self, key: &str, default: f64) -> R<f64> {
        match self.0.get(key) {
            None => Ok(default),
            Some(v) => v
                .parse::<f64>()
                .map_err(|_| format!("--{key}: `{v}` is not a number")),
        }
    }
    pub fn usize(&self, key: &str, default: usize) -> R<usize> {
        match self.0.get(key) {
            None => Ok(default),
            Some(v) => v
                .parse::<usize>()
                .map_err(|_| format!("--{key}: `{v}` is not a count")),
        }
    }
    pub fn str<'a>(&'a self, key: &str, default: &'a str) -> &'a str {
        self.0.get(key).map(|s| s.as_str()).unwrap_or(default)
    }

    /// The value of `--key` among `table`'s names, `default` without the option.
    pub fn choice<T: Copy>(&self, key: &str, table: &[(&str, T)], default: T) -> R<T> {
        let Some(v) = self.get(key) else {
            return Ok(default);
        };
        match table.iter().find(|(name, _)| *name == v) {
            Some((_, x)) => Ok(*x),
            None => {
                let names: Vec<&str> = table.iter().map(|(n, _)| *n).collect();
                let (last, rest) = names.split_last().expect("a choice has names");
                Err(format!(
                    "--{key} must be {} or {last}, got `{v}`",
                    rest.join(", ")
                ))
            }
        }
    }
}

/// The name of `value` in `table` (as the option is typed, and as the CSV files record it).
pub fn name_of<T: PartialEq>(table: &[(&'static str, T)], value: T) -> &'static str {
    table
        .iter()
        .find(|(_, x)| *x == value)
        .map(|(n, _)| *n)
        .unwrap_or("?")
}

pub const LAW_VARIABLES: &[(&str, LawVariable)] = &[
    ("norm", LawVariable::Norm),
    ("normal", LawVariable::Normal),
    ("tensile-norm", LawVariable::TensileNorm),
];
pub const FIT_WEIGHTS: &[(&str, FitWeight)] = &[
    ("binary", FitWeight::Binary),
    ("fade", FitWeight::Fade),
    ("ultimate", FitWeight::Ultimate),
];
pub const FIT_UPDATES: &[(&str, FitUpdate)] = &[
    ("refit", FitUpdate::Refit),
    ("freeze", FitUpdate::Freeze),
    ("freeze-mid", FitUpdate::FreezeMidstep),
];
pub const DAMAGED_SHEARS: &[(&str, DamagedShear)] = &[
    ("same", DamagedShear::SameRatio),
    ("squared", DamagedShear::NegativeSquared),
    ("off", DamagedShear::NegativeOff),
];
pub const ON_OFF: &[(&str, bool)] = &[("off", false), ("on", true)];
pub const SPRINGS: &[(&str, Springs)] = &[("eq2", Springs::Eq2), ("plate", Springs::Plate)];
pub const BREAKABLES: &[(&str, BreakableSet)] = &[
    ("paper", BreakableSet::Paper),
    ("plane", BreakableSet::Plane),
    ("all", BreakableSet::All),
];
pub const PRECRACKS: &[(&str, Precrack)] =
    &[("static", Precrack::Static), ("dynamic", Precrack::Dynamic)];
pub const SHEARS: &[(&str, ShearModel)] = &[
    ("multibody", ShearModel::MultiBody),
    ("literal", ShearModel::MultiBodyLiteral),
    ("twobody", ShearModel::TwoBody),
];

/// `--rate-window shear|instant|US` (default `defaults::RATE_WINDOW`: d / c_S).
pub fn rate_window_option(o: &Opts) -> R<RateWindow> {
    match o.get("rate-window") {
        None => Ok(defaults::RATE_WINDOW),
        Some("shear") => Ok(RateWindow::ShearCrossing),
        Some("instant") => Ok(RateWindow::Instantaneous),
        Some(v) => match v.parse::<f64>() {
            Ok(x) if x > 0.0 && x.is_finite() => Ok(RateWindow::Seconds(x * 1e-6)),
            _ => Err(format!(
                "--rate-window must be shear, instant or a time in us > 0, got `{v}`"
            )),
        },
    }
}

/// The law and fit options that `dlsm pmma`, `sweep` and `calibrate` share, onto `cfg`:
/// `--law-variable`, `--fit-weight`, `--damaged-shear`, `--energy-payback`, `--springs` and
/// `--rate-window`, each defaulting to `dlsm::pmma::defaults`.
pub fn law_options(o: &Opts, cfg: &mut PmmaConfig) -> R<()> {
    cfg.law_variable = o.choice("law-variable", LAW_VARIABLES, defaults::LAW_VARIABLE)?;
    cfg.fit_weight = o.choice("fit-weight", FIT_WEIGHTS, defaults::FIT_WEIGHT)?;
    cfg.damaged_shear = o.choice("damaged-shear", DAMAGED_SHEARS, defaults::DAMAGED_SHEAR)?;
    cfg.energy_payback = o.choice("energy-payback", ON_OFF, defaults::ENERGY_PAYBACK)?;
    cfg.springs = o.choice("springs", SPRINGS, defaults::SPRINGS)?;
    cfg.rate_window = rate_window_option(o)?;
    Ok(())
}

/// The option names of `law_options`.
pub const LAW_OPTIONS: [&str; 6] = [
    "law-variable",
    "fit-weight",
    "damaged-shear",
    "energy-payback",
    "springs",
    "rate-window",
];

/// `--length-mm`, `--height-mm`, `--crack-mm` (a smaller plate for quick checks) onto `cfg`,
/// with the speed-fit window at 0.25 and 0.875 of the length (8 and 28 mm on the paper's plate).
pub fn plate_options(o: &Opts, cfg: &mut PmmaConfig) -> R<()> {
    cfg.length = o.f64("length-mm", cfg.length * 1e3)? * 1e-3;
    cfg.height = o.f64("height-mm", cfg.height * 1e3)? * 1e-3;
    cfg.crack_length = o.f64("crack-mm", cfg.crack_length * 1e3)? * 1e-3;
    if !(cfg.length > 0.0 && cfg.height > 0.0 && cfg.crack_length > 0.0)
        || cfg.crack_length >= 0.25 * cfg.length
    {
        return Err(
            "the plate needs positive --length-mm and --height-mm, and 0 < --crack-mm < a quarter of the length"
                .into(),
        );
    }
    cfg.window = (0.25 * cfg.length, 0.875 * cfg.length);
    Ok(())
}

/// The option names of `plate_options`.
pub const PLATE_OPTIONS: [&str; 3] = ["length-mm", "height-mm", "crack-mm"];

/// A comma list of numbers (`--delta 0.06,0.08`); empty items are skipped.
pub fn parse_list(key: &str, v: &str) -> R<Vec<f64>> {
    v.split(',')
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<f64>()
                .map_err(|_| format!("--{key}: `{s}` is not a number"))
        })
        .collect()
}

/// The default load list in mm, as a `--delta` value would give it.
pub fn default_deltas_mm() -> Vec<f64> {
    defaults::DELTAS_MM.to_vec()
}

/// `--law ri|rdp|rdf|all`, a comma list, each law once in the order given.
pub fn parse_laws(v: &str) -> R<Vec<LawKind>> {
    let mut out = Vec::new();
    for w in v.split(',').map(|s| s.trim()) {
        let add: &[LawKind] = match w {
            "all" => &[LawKind::Ri, LawKind::RdP, LawKind::RdF],
            "ri" => &[LawKind::Ri],
            "rdp" => &[LawKind::RdP],
            "rdf" => &[LawKind::RdF],
            other => return Err(format!("--law must be ri, rdp, rdf or all, got `{other}`")),
        };
        for l in add {
            if !out.contains(l) {
                out.push(*l);
            }
        }
    }
    Ok(out)
}
