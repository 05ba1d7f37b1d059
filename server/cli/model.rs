//! `jetcodesign model …`: a design's robot at the home posture (mass properties, jets,
//! parameters, screening), or its export as URDF/MJCF.

use std::path::{Path, PathBuf};

use anyhow::bail;
use clap::{Args, Subcommand, ValueEnum};
use jc_design::Workbench;
use jc_design::io::read_designs;
use jc_design::screening::ScreeningReport;
use jc_model::kinematics::{link_poses, whole_body};
use jc_model::variation::VariationSpec;
use jc_model::{DesignParams, PARAMETERS, Robot};
use nalgebra::{Isometry3, Vector3};
use serde::Serialize;

use crate::robot::RobotArgs;

/// Robot-model commands for one design.
#[derive(Args)]
pub struct ModelArgs {
    #[command(subcommand)]
    command: ModelCommand,
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Print a design's mass, CoM, centroidal inertia, jets, parameters and screening at the
    /// home posture with root_link at the world origin.
    Show(ShowArgs),
    /// Export a design's robot as URDF or MJCF, meshes written beside it.
    Export(ExportArgs),
}

/// Which design of which base robot (shared by `model`, `fly` and `sim`).
#[derive(Args)]
pub(crate) struct Source {
    /// Design id (from --designs) or `nominal`.
    #[arg(long, default_value = "nominal")]
    design: String,
    /// Design file (JSON or CSV) holding the id.
    #[arg(long)]
    designs: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

#[derive(Args)]
struct ShowArgs {
    #[command(flatten)]
    source: Source,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum ExportFormat {
    Urdf,
    Mjcf,
}

#[derive(Args)]
struct ExportArgs {
    #[command(flatten)]
    source: Source,
    /// Output format.
    #[arg(long, value_enum)]
    format: ExportFormat,
    /// Output folder (created; a previous export there is replaced).
    #[arg(long)]
    out: PathBuf,
}

/// Runs a `model` subcommand.
pub fn run(args: ModelArgs) -> anyhow::Result<()> {
    match args.command {
        ModelCommand::Show(a) => show(&a),
        ModelCommand::Export(a) => export(&a),
    }
}

/// A design picked on the command line.
pub(crate) struct Picked {
    pub(crate) label: String,
    pub(crate) params: DesignParams,
    pub(crate) bench: Workbench,
}

impl Picked {
    /// The design's robot: the base with the parameters applied.
    pub(crate) fn realise(&self) -> anyhow::Result<Robot> {
        Ok(self.bench.realise(&self.params)?)
    }
}

pub(crate) fn pick(source: &Source) -> anyhow::Result<Picked> {
    let (label, params) = design_params(&source.design, source.designs.as_deref())?;
    Ok(Picked {
        label,
        params,
        bench: source.robot.workbench()?,
    })
}

fn design_params(design: &str, designs: Option<&Path>) -> anyhow::Result<(String, DesignParams)> {
    if design == "nominal" {
        return Ok(("nominal".into(), DesignParams::nominal()));
    }
    let id: u32 = design.parse().map_err(|_| {
        anyhow::anyhow!(
            "--design '{design}' is neither 'nominal' nor a design id (a non-negative integer)"
        )
    })?;
    let Some(path) = designs else {
        bail!("--design {id} needs --designs FILE (the design file holding it)");
    };
    let all = read_designs(path)?;
    match all.iter().find(|d| d.id == id) {
        Some(d) => Ok((id.to_string(), d.params)),
        None => {
            let range = match (
                all.iter().map(|d| d.id).min(),
                all.iter().map(|d| d.id).max(),
            ) {
                (Some(lo), Some(hi)) => format!("ids {lo}..={hi}"),
                _ => "no designs".into(),
            };
            bail!(
                "design id {id} is not in {} ({} designs, {range})",
                path.display(),
                all.len()
            )
        }
    }
}

#[derive(Serialize)]
struct JetOut {
    name: String,
    position_m: [f64; 3],
    /// Direction of the thrust force in world axes (the jet frame's −z).
    thrust_axis: [f64; 3],
}

#[derive(Serialize)]
struct ShowOut {
    design: String,
    model: String,
    robot: String,
    parameters: DesignParams,
    mass_kg: f64,
    com_m: [f64; 3],
    centroidal_inertia_kgm2: [[f64; 3]; 3],
    jets: Vec<JetOut>,
    screening: ScreeningReport,
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn show(args: &ShowArgs) -> anyhow::Result<()> {
    let picked = pick(&args.source)?;
    let robot = picked.realise()?;
    let screening = picked.bench.screener().screen(&picked.params)?;
    let root = Isometry3::identity();
    let wb = whole_body(&robot, &root, &robot.home_posture);
    let poses = link_poses(&robot, &root, &robot.home_posture);
    let mut jets = Vec::new();
    for name in &robot.jets {
        let pose = poses[robot.link_index(name)?];
        jets.push(JetOut {
            name: name.clone(),
            position_m: arr(&pose.translation.vector),
            thrust_axis: arr(&(pose.rotation * -Vector3::z())),
        });
    }
    let i = wb.centroidal_inertia_kgm2;
    let out = ShowOut {
        design: picked.label,
        model: args.source.robot.model.clone(),
        robot: robot.name.clone(),
        parameters: picked.params,
        mass_kg: wb.mass_kg,
        com_m: arr(&wb.com_m),
        centroidal_inertia_kgm2: [0, 1, 2].map(|r| [i[(r, 0)], i[(r, 1)], i[(r, 2)]]),
        jets,
        screening,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print_table(&out, picked.bench.spec());
    }
    Ok(())
}

fn print_table(out: &ShowOut, spec: &VariationSpec) {
    println!(
        "design {} of {} ({}) at the home posture, root_link at the world origin",
        out.design, out.model, out.robot
    );
    println!("\nparameters (increments per side)");
    for (p, v) in PARAMETERS.iter().zip(out.parameters.values()) {
        println!(
            "  {:<14} {:>6} {:<3} (0..{}, step {})",
            p.name, v, p.unit, p.max, p.step
        );
    }
    println!("\nmass        {:.4} kg", out.mass_kg);
    let c = out.com_m.map(|x| x * 1e3);
    println!("CoM         ({:.3}, {:.3}, {:.3}) mm", c[0], c[1], c[2]);
    println!("centroidal inertia (kg m^2, about the CoM, world axes)");
    for row in &out.centroidal_inertia_kgm2 {
        println!("  {:>10.5} {:>10.5} {:>10.5}", row[0], row[1], row[2]);
    }
    println!(
        "\n  {:<20} {:^27}   {:^24}",
        "jet", "position (mm)", "thrust axis"
    );
    for j in &out.jets {
        let p = j.position_m.map(|x| x * 1e3);
        let a = j.thrust_axis;
        println!(
            "  {:<20} ({:>7.1}, {:>7.1}, {:>7.1})   ({:>6.3}, {:>6.3}, {:>6.3})",
            j.name, p[0], p[1], p[2], a[0], a[1], a[2]
        );
    }
    let s = &out.screening;
    let lim = &spec.screening;
    let ok = |pass: bool| if pass { "ok" } else { "FAIL" };
    println!("\nscreening");
    println!(
        "  jetpack bracket safety factor {:>7.1}  (>= {})  {}",
        s.bracket_safety_factor,
        lim.min_safety_factor,
        ok(s.bracket_safety_factor >= lim.min_safety_factor)
    );
    println!(
        "  forearm safety factor         {:>7.1}  (>= {})  {}",
        s.forearm_safety_factor,
        lim.min_safety_factor,
        ok(s.forearm_safety_factor >= lim.min_safety_factor)
    );
    println!(
        "  min clearance                 {:>7.1}  mm (>= {} mm, {} – {})  {}",
        s.min_clearance_mm,
        lim.min_clearance_mm,
        s.closest_pair[0],
        s.closest_pair[1],
        ok(s.min_clearance_mm >= lim.min_clearance_mm)
    );
    println!("  feasible: {}", if s.feasible { "yes" } else { "no" });
    for r in &s.reasons {
        println!("    - {r}");
    }
}

fn export(args: &ExportArgs) -> anyhow::Result<()> {
    let picked = pick(&args.source)?;
    let robot = picked.realise()?;
    let path = match args.format {
        ExportFormat::Urdf => jc_model::export::urdf::write_urdf(&robot, &args.out)?,
        ExportFormat::Mjcf => jc_model::export::mjcf::write_mjcf(&robot, &args.out)?,
    };
    println!(
        "wrote design {} ({:.4} kg) to {}",
        picked.label,
        robot.total_mass_kg(),
        path.display()
    );
    Ok(())
}
