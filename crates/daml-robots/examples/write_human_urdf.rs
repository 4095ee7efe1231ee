//! Writes the human-arm URDF for the default dimensions (or for the `key = value` lines of
//! a file given as the second argument) to the path given as the first argument:
//! `cargo run -p daml-robots --example write_human_urdf -- robots/human/human_arm.urdf`.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = args
        .next()
        .ok_or("usage: write_human_urdf OUT.urdf [DIMS.txt]")?;
    let dims = match args.next() {
        Some(path) => parse_dims(&std::fs::read_to_string(&path)?)?,
        None => daml_robots::HumanArmDims::default(),
    };
    std::fs::write(&out, daml_robots::human_arm_urdf(&dims)?)?;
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
