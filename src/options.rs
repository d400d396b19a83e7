//! Configuration by name: the options of the command line as (name, text)
//! pairs, so that every front end (C, Python, the CLI's files) sets a
//! [`Config`] the same way and refuses a bad value with the same message.
//!
//! Names are the CLI's long options; `-` and `_` are the same. Setting
//! `kernel` also sets that kernel's default neighbour target and `scheme`
//! sets every scheme option at once, so set them before the options they
//! contain (the CLI applies its options in that order too).

use crate::config::{AlphaSource, Config, TimeStepping, ViscosityForm};
use crate::eos::Eos;
use crate::error::{Error, Result};
use crate::kernel::KernelKind;

/// Every option [`set`] knows, in the order a caller should apply them.
pub const NAMES: [&str; 20] = [
    "kernel",
    "scheme",
    "gamma",
    "eos",
    "alpha",
    "beta",
    "viscosity",
    "balsara",
    "alpha_min",
    "alpha_source",
    "grad_h",
    "conduction",
    "neighbours",
    "cfl",
    "dt",
    "timestep",
    "max_step_ratio",
    "h_tolerance",
    "simd",
    "threads",
];

/// The canonical spelling of an option name (`max-step-ratio` ->
/// `max_step_ratio`), or None for an unknown name.
pub fn canonical(name: &str) -> Option<&'static str> {
    let name = name.trim().replace('-', "_");
    NAMES.iter().copied().find(|&n| n == name)
}

fn unknown(name: &str) -> Error {
    Error::InvalidConfig {
        name: "option",
        value: name.to_string(),
        reason: format!("unknown option; the options are {}", NAMES.join(", ")),
    }
}

fn refuse(name: &'static str, value: &str, expected: &str) -> Error {
    Error::InvalidConfig {
        name,
        value: value.to_string(),
        reason: format!("expected {expected}"),
    }
}

fn number(name: &'static str, value: &str) -> Result<f64> {
    value
        .trim()
        .parse::<f64>()
        .map_err(|_| refuse(name, value, "a number"))
}

fn switch(name: &'static str, value: &str) -> Result<bool> {
    match value.trim().to_ascii_lowercase().as_str() {
        "on" | "true" | "1" | "yes" => Ok(true),
        "off" | "false" | "0" | "no" => Ok(false),
        _ => Err(refuse(name, value, "on or off")),
    }
}

/// A number, or None for "off" / "none".
fn number_or_off(name: &'static str, value: &str) -> Result<Option<f64>> {
    match value.trim().to_ascii_lowercase().as_str() {
        "off" | "none" => Ok(None),
        _ => number(name, value).map(Some),
    }
}

/// Sets option `name` of `config` from its text, then checks the whole
/// config ([`Config::validate`]); on error `config` is unchanged.
pub fn set(config: &mut Config, name: &str, value: &str) -> Result<()> {
    let name = canonical(name).ok_or_else(|| unknown(name))?;
    let mut c = config.clone();
    let v = value.trim();
    match name {
        "kernel" => {
            let kind: KernelKind = v
                .parse()
                .map_err(|_| refuse(name, value, "cubic, wendland-c2 or wendland-c4"))?;
            c = c.with_kernel(kind);
        }
        "scheme" => match v {
            "recommended" => c.use_recommended_scheme(),
            "seed" => c.use_seed_scheme(),
            _ => return Err(refuse(name, value, "recommended or seed")),
        },
        "gamma" => {
            c.eos = Eos::IdealGas {
                gamma: number(name, v)?,
            }
        }
        "eos" => {
            c.eos = match v.split_once(':') {
                // Plain "ideal" keeps gamma (5/3 coming from isothermal).
                None if v == "ideal" => Eos::IdealGas {
                    gamma: if config.eos.evolves_energy() {
                        config.eos.gamma()
                    } else {
                        5.0 / 3.0
                    },
                },
                Some(("ideal", g)) => Eos::IdealGas {
                    gamma: number("gamma", g)?,
                },
                Some(("isothermal", cs)) => Eos::Isothermal {
                    sound_speed: number("sound_speed", cs)?,
                },
                _ => {
                    return Err(refuse(
                        name,
                        value,
                        "ideal, ideal:GAMMA or isothermal:SOUND_SPEED",
                    ))
                }
            }
        }
        "alpha" => {
            // As on the command line: beta follows alpha (beta = 2 alpha).
            c.alpha = number(name, v)?;
            c.beta = 2.0 * c.alpha;
        }
        "beta" => c.beta = number(name, v)?,
        "viscosity" => {
            c.viscosity = match v {
                "m92" => ViscosityForm::Monaghan1992,
                "m97" => ViscosityForm::SignalVelocity,
                _ => return Err(refuse(name, value, "m92 or m97")),
            }
        }
        "balsara" => c.balsara = switch(name, v)?,
        "alpha_min" => c.alpha_min = number_or_off(name, v)?,
        "alpha_source" => {
            c.alpha_source = match v {
                "mm97" => AlphaSource::Compression,
                "cd10" => AlphaSource::CompressionRate,
                _ => return Err(refuse(name, value, "mm97 or cd10")),
            }
        }
        "grad_h" => c.grad_h = switch(name, v)?,
        "conduction" => c.conduction = number(name, v)?,
        "neighbours" => c.neighbours = number(name, v)?,
        "cfl" => c.cfl = number(name, v)?,
        "dt" => c.fixed_dt = number_or_off(name, v)?,
        "timestep" => {
            c.timestep = match v {
                "global" => TimeStepping::Global,
                "bins" => TimeStepping::Bins,
                _ => return Err(refuse(name, value, "global or bins")),
            }
        }
        "max_step_ratio" => c.max_step_ratio = number_or_off(name, v)?,
        "h_tolerance" => c.h_tolerance = number(name, v)?,
        "simd" => c.simd = switch(name, v)?,
        "threads" => {
            c.threads = v
                .parse::<usize>()
                .map_err(|_| refuse(name, value, "a whole number >= 0"))?
        }
        _ => unreachable!("every name of NAMES is matched"),
    }
    c.validate()?;
    *config = c;
    Ok(())
}

/// The current value of option `name`, as text [`set`] reads back.
pub fn get(config: &Config, name: &str) -> Result<String> {
    let name = canonical(name).ok_or_else(|| unknown(name))?;
    let off = |x: Option<f64>| x.map_or("off".to_string(), |v| v.to_string());
    let on = |b: bool| if b { "on" } else { "off" }.to_string();
    Ok(match name {
        "kernel" => config.kernel.to_string(),
        "scheme" => {
            let mut seed = config.clone();
            seed.use_seed_scheme();
            let mut recommended = config.clone();
            recommended.use_recommended_scheme();
            if *config == recommended {
                "recommended".into()
            } else if *config == seed {
                "seed".into()
            } else {
                "custom".into()
            }
        }
        "gamma" => config.eos.gamma().to_string(),
        "eos" => match config.eos {
            Eos::IdealGas { gamma } => format!("ideal:{gamma}"),
            Eos::Isothermal { sound_speed } => format!("isothermal:{sound_speed}"),
        },
        "alpha" => config.alpha.to_string(),
        "beta" => config.beta.to_string(),
        "viscosity" => match config.viscosity {
            ViscosityForm::Monaghan1992 => "m92".into(),
            ViscosityForm::SignalVelocity => "m97".into(),
        },
        "balsara" => on(config.balsara),
        "alpha_min" => off(config.alpha_min),
        "alpha_source" => match config.alpha_source {
            AlphaSource::Compression => "mm97".into(),
            AlphaSource::CompressionRate => "cd10".into(),
        },
        "grad_h" => on(config.grad_h),
        "conduction" => config.conduction.to_string(),
        "neighbours" => config.neighbours.to_string(),
        "cfl" => config.cfl.to_string(),
        "dt" => off(config.fixed_dt),
        "timestep" => match config.timestep {
            TimeStepping::Global => "global".into(),
            TimeStepping::Bins => "bins".into(),
        },
        "max_step_ratio" => off(config.max_step_ratio),
        "h_tolerance" => config.h_tolerance.to_string(),
        "simd" => on(config.simd),
        "threads" => config.threads.to_string(),
        _ => unreachable!("every name of NAMES is matched"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_option_reads_back_what_was_set() {
        let cases = [
            ("kernel", "wendland-c2"),
            ("scheme", "seed"),
            ("gamma", "1.4"),
            ("eos", "isothermal:0.5"),
            ("alpha", "0.5"),
            ("beta", "0.7"),
            ("viscosity", "m92"),
            ("balsara", "off"),
            ("alpha_min", "0.1"),
            ("alpha_source", "cd10"),
            ("grad_h", "off"),
            ("conduction", "0.3"),
            ("neighbours", "22"),
            ("cfl", "0.2"),
            ("dt", "0.001"),
            ("timestep", "bins"),
            ("max_step_ratio", "8"),
            ("h_tolerance", "0.001"),
            ("simd", "off"),
            ("threads", "3"),
        ];
        assert_eq!(cases.len(), NAMES.len());
        for (name, value) in cases {
            let mut c = Config::new(2, 5.0 / 3.0);
            set(&mut c, name, value).unwrap();
            let back = get(&c, name).unwrap();
            let mut again = Config::new(2, 5.0 / 3.0);
            set(&mut again, name, &back).unwrap();
            assert_eq!(c, again, "{name} = {value} read back as {back}");
            assert_ne!(
                c,
                Config::new(2, 5.0 / 3.0),
                "{name} = {value} changed nothing"
            );
        }
    }

    #[test]
    fn bad_values_name_the_option_and_leave_the_config() {
        let mut c = Config::new(2, 5.0 / 3.0);
        let before = c.clone();
        for (name, value, says) in [
            ("gamma", "0.9", "gamma"),
            ("gamma", "fast", "a number"),
            ("cfl", "2", "cfl"),
            ("kernel", "gauss", "wendland-c2"),
            ("timestep", "local", "global or bins"),
            ("threads", "-1", "whole number"),
            ("warp", "9", "unknown option"),
        ] {
            let e = set(&mut c, name, value).unwrap_err().to_string();
            assert!(e.contains(says), "{name}={value}: {e}");
            assert_eq!(c, before);
        }
        // A fixed step and bins exclude each other, whichever comes second.
        set(&mut c, "timestep", "bins").unwrap();
        assert!(set(&mut c, "dt", "0.01").is_err());
        assert_eq!(canonical("max-step-ratio"), Some("max_step_ratio"));
    }
}
