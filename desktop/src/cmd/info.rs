//! `gtpfa tasks` and `gtpfa grippers`.

use anyhow::Result;
use gtpfa::gripper::{Gripper, PRESETS};

use crate::stdout::{out, outln};

/// Arguments of `gtpfa tasks`.
#[derive(Debug, clap::Args)]
pub struct TasksArgs {}

/// Arguments of `gtpfa grippers`.
#[derive(Debug, clap::Args)]
pub struct GrippersArgs {
    /// Print this preset as TOML (a starting point for a custom gripper file).
    #[arg(long)]
    pub show: Option<String>,
}

/// Lists the built-in tasks.
pub fn tasks(_: &TasksArgs) -> Result<()> {
    for name in gtpfa::assets::task_names() {
        let t = gtpfa::assets::task(name)?;
        let target = &t.target_object().model;
        let parts: Vec<String> =
            target.parts().iter().map(|p| if target.is_functional(p) { format!("{p}*") } else { p.clone() }).collect();
        outln!("{name:<18} {:<20} target `{}` parts: {}", t.spec.env_id, target.name, parts.join(", "))?;
    }
    outln!("(* = functional part the task needs free)")?;
    Ok(())
}

/// Lists or prints gripper presets.
pub fn grippers(a: &GrippersArgs) -> Result<()> {
    if let Some(name) = &a.show {
        let g = Gripper::preset(name)?;
        out!("{}", toml::to_string_pretty(&g)?)?;
        return Ok(());
    }
    for name in PRESETS {
        let g = Gripper::preset(name)?;
        outln!(
            "{name:<14} opening {:.3}–{:.3} m, fingers {:.0}×{:.0}×{:.0} mm, tcp depth {:.1} mm",
            g.min_width,
            g.max_width,
            g.finger.length * 1e3,
            g.finger.thickness * 1e3,
            g.finger.height * 1e3,
            g.tcp_depth * 1e3
        )?;
    }
    outln!("custom: `gtpfa grippers --show panda > my.toml`, edit, then pass `--gripper my.toml`")?;
    Ok(())
}
