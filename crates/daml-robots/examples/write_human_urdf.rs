//! Writes the human-arm URDF for the default dimensions (or for the `key = value` lines of
//! a file given as the second argument) to the path given as the first argument. With
//! `--portable` it writes the variant without `<capsule>` geometry, for URDF tools:
//!
//! `cargo run -p daml-robots --example write_human_urdf -- robots/human/human_arm.urdf`
//!
//! `cargo run -p daml-robots --example write_human_urdf -- --portable robots/human/human_arm_portable.urdf`

const USAGE: &str = "usage: write_human_urdf [--portable] OUT.urdf [DIMS.txt]";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (flags, mut args): (Vec<String>, Vec<String>) =
        std::env::args().skip(1).partition(|a| a.starts_with("--"));
    let portable = match flags.as_slice() {
        [] => false,
        [f] if f == "--portable" => true,
        _ => return Err(format!("unknown flags {flags:?}; {USAGE}").into()),
    };
    if args.is_empty() || args.len() > 2 {
        return Err(USAGE.into());
    }
    let dims = match args.get(1) {
        Some(path) => parse_dims(&std::fs::read_to_string(path)?)?,
        None => daml_robots::HumanArmDims::default(),
    };
    let out = args.swap_remove(0);
    let urdf = if portable {
        daml_robots::human_arm_urdf_portable(&dims)?
    } else {
        daml_robots::human_arm_urdf(&dims)?
    };
    std::fs::write(&out, urdf)?;
    println!("wrote {out}");
    Ok(())
}

/// Reads `key = value` lines (the numeric fields of `HumanArmDims`) over the defaults.
fn parse_dims(text: &str) -> Result<daml_robots::HumanArmDims, Box<dyn std::error::Error>> {
    let mut d = daml_robots::HumanArmDims::default();
    for line in text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
    {
        let (k, v) = line
            .split_once('=')
            .ok_or_else(|| format!("expected key = value, got '{line}'"))?;
        let v: f64 = v.trim().parse()?;
        match k.trim() {
            "upper_arm" => d.upper_arm = v,
            "forearm" => d.forearm = v,
            "hand" => d.hand = v,
            "upper_arm_radius" => d.upper_arm_radius = v,
            "forearm_radius" => d.forearm_radius = v,
            "hand_width" => d.hand_width = v,
            "hand_thickness" => d.hand_thickness = v,
            other => return Err(format!("unknown dimension '{other}'").into()),
        }
    }
    Ok(d)
}
