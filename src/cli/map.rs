//! `occmap map`: scan inputs streamed into one map, written as asked; and
//! the default job (no subcommand).

use super::args::{InputFlags, MapFlags};
use super::output::print_json;
use clap::Args;
use occmap::io::carmen::CarmenOptions;
use occmap::io::depth::DepthOptions;
use occmap::job::{self, InputOptions, MapRun};
use occmap::render::{picture, render_png, write_picture, Axis, RenderOptions, Slice, Style, View};
use occmap::{Dims, MapConfig, Result};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct MapArgs {
    /// Inputs, mapped in order into one map.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    #[command(flatten)]
    pub map: MapFlags,
    #[command(flatten)]
    pub input: InputFlags,
    /// Native map file to write (.occ).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Also write the map as an OctoMap .bt.
    #[arg(long)]
    pub bt: Option<PathBuf>,
    /// Also write a picture of the map (map_server style).
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: MapArgs) -> Result<i32> {
    let MapArgs {
        inputs,
        map,
        input,
        output,
        bt,
        png,
        json,
    } = a;
    let opts = input_options(&input);
    let config = map_config(&map, Dims::Two)?;
    let job::FilesRun {
        run,
        skipped,
        notes,
        first_origin,
    } = job::map_files(&inputs, &config, map.backend, &opts)?;
    for n in &notes {
        eprintln!("occmap: {n}");
    }
    if !skipped.is_empty() {
        eprintln!(
            "occmap: skipped {} bad reading(s) (--skip-bad); the first:",
            skipped.len()
        );
        for e in skipped.iter().take(5) {
            eprintln!("  {e}");
        }
    }
    // A 3D map's picture: the layer at the first sensor's height.
    let slice_z = first_origin.map(|o| o.z);
    if let Some(out) = &output {
        occmap::io::occ::write_occ(&run.map, out)?;
    }
    if let Some(p) = &bt {
        occmap::io::bt::write_bt(&run.map, p)?;
    }
    if let Some(p) = &png {
        let view = match slice_z.filter(|_| run.map.config.dims == Dims::Three) {
            Some(at) => View::Slice(Slice { axis: Axis::Z, at }),
            None => View::Auto,
        };
        let opts = RenderOptions {
            view,
            ..Default::default()
        };
        let pic = picture(&run.map, &opts)?;
        write_picture(&pic, p)?;
        if run.map.config.dims == Dims::Three {
            eprintln!(
                "occmap: picture: {} (the first sensor's height; `occmap render` draws others)",
                pic.caption
            );
        }
    }
    if json {
        print_json(&serde_json::json!({
            "stats": run.stats,
            "map": run.map.summary(),
            "backend": run.backend,
            "seconds": run.elapsed.as_secs_f64(),
            "rays_per_second": run.rays_per_second(),
            "skipped_readings": skipped.len(),
        }));
    } else {
        println!("{}", run.summary_line());
        if !skipped.is_empty() {
            println!("skipped {} bad reading(s)", skipped.len());
        }
        for (what, p) in [("map", &output), ("OctoMap tree", &bt), ("picture", &png)] {
            if let Some(p) = p {
                println!("wrote {what} {}", p.display());
            }
        }
    }
    Ok(0)
}

/// The map configuration from flags, validated.
pub fn map_config(f: &MapFlags, dims: Dims) -> Result<MapConfig> {
    let c = MapConfig {
        resolution: f.resolution,
        dims,
        p_hit: f.p_hit,
        p_miss: f.p_miss,
        clamp_min: f.clamp_min,
        clamp_max: f.clamp_max,
        min_range: f.min_range,
        max_range: f.max_range,
        policy: f.policy,
        batch_scans: f.batch_scans,
        model: f.model,
        sigma: f.sigma,
        counts: f.counts,
        ignore_no_return: f.ignore_no_return,
        ..MapConfig::default()
    };
    c.validate()?;
    Ok(c)
}

/// No subcommand: the embedded floor scene, mapped and pictured.
pub fn default_job(out_dir: &Path, flags: &MapFlags) -> Result<i32> {
    let config = map_config(flags, Dims::Two)?;
    let scene = occmap::sim::default_scene();
    let scans = occmap::sim::simulate(&scene)?;
    let run: MapRun = job::map_laser_scans(&config, flags.backend, &scans)?;
    let png = out_dir.join("map.png");
    let prob = out_dir.join("map-probability.png");
    let occ = out_dir.join("map.occ");
    render_png(&run.map, &RenderOptions::default(), &png)?;
    render_png(
        &run.map,
        &RenderOptions {
            style: Style::Probability,
            ..Default::default()
        },
        &prob,
    )?;
    occmap::io::occ::write_occ(&run.map, &occ)?;
    println!("occmap: scene `{}`: {}", scene.name, run.summary_line());
    println!(
        "wrote {}, {}, {}",
        png.display(),
        prob.display(),
        occ.display()
    );
    Ok(0)
}

/// Reading options from the input flags.
pub fn input_options(f: &InputFlags) -> InputOptions {
    InputOptions {
        format: f.format,
        carmen: CarmenOptions {
            no_return: f.no_return,
            pose: f.pose,
            skip_bad: f.skip_bad,
        },
        depth: DepthOptions {
            scale: f.depth_scale,
            trunc: f.depth_trunc,
            stride: f.depth_stride,
        },
        skip_bad: f.skip_bad,
        up: f.up,
    }
}
