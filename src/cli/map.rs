//! `occmap map`: scan inputs streamed into one map, written as asked; and
//! the default job (no subcommand).

use super::args::{InputFlags, MapFlags};
use super::output::print_json;
use clap::Args;
use occmap::io::carmen::CarmenOptions;
use occmap::io::depth::DepthOptions;
use occmap::job::{self, InputOptions, MapRun};
use occmap::render::{picture, render_png, write_picture, Axis, RenderOptions, Slice, Style, View};
use occmap::{Dims, MapConfig, Mapper, Result};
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
    let mut opts = input_options(&input);
    // Bad flags are reported before any input is read.
    map_config(&map, Dims::Two)?;
    // Planar inputs make a 2D map; any 3D input makes it 3D.
    let dims = if inputs
        .iter()
        .any(|p| job::input_dims(p, &opts) == Dims::Three)
    {
        Dims::Three
    } else {
        Dims::Two
    };
    let config = map_config(&map, dims)?;
    opts.reach = Some(job::pose_reach(&config));
    let mut runner = job::Runner::new(Mapper::new(config.clone(), map.backend)?, None);
    let mut skipped = Vec::new();
    for path in &inputs {
        // Measurements go to the map as they are read: a long depth
        // sequence never has to fit in memory.
        let report = job::stream_input(path, &opts, &mut |m| match runner.rays_of(&m) {
            Ok(scan) => runner.insert_rays(&scan),
            // A reading the mapper cannot take (a pose beyond the map's
            // reach) is a bad reading like one that does not parse.
            Err(e) => {
                let e = job::in_file(path, e);
                if opts.skip_bad {
                    skipped.push(e);
                    Ok(())
                } else {
                    Err(e)
                }
            }
        })?;
        for n in &report.notes {
            eprintln!("occmap: {n}");
        }
        skipped.extend(report.skipped);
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
    let slice_z = runner.first_origin().map(|o| o.z);
    let run = runner.finish()?;
    // Every output is made before any is written: one that cannot be made
    // (a map OctoMap cannot hold, an empty picture) leaves no file behind.
    let bt_bytes = bt
        .as_ref()
        .map(|p| occmap::io::bt::encode_bt(&run.map).map_err(|e| occmap::Error::write(p, e)))
        .transpose()?;
    let pic = png
        .as_ref()
        .map(|_| {
            let view = match slice_z.filter(|_| config.dims == Dims::Three) {
                Some(at) => View::Slice(Slice { axis: Axis::Z, at }),
                None => View::Auto,
            };
            let opts = RenderOptions {
                view,
                ..Default::default()
            };
            picture(&run.map, &opts)
        })
        .transpose()?;
    if let Some(out) = &output {
        occmap::io::write_atomic(out, &occmap::io::occ::encode_occ(&run.map))?;
    }
    if let (Some(p), Some(bytes)) = (&bt, bt_bytes) {
        occmap::io::write_atomic(p, &bytes)?;
    }
    if let (Some(p), Some(pic)) = (&png, pic) {
        write_picture(&pic, p)?;
        if config.dims == Dims::Three {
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
            reach: None,
        },
        depth: DepthOptions {
            scale: f.depth_scale,
            trunc: f.depth_trunc,
            stride: f.depth_stride,
        },
        skip_bad: f.skip_bad,
        up: f.up,
        reach: None,
    }
}
