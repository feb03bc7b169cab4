//! What each subcommand does.

use super::args::{BenchArgs, Cli, Command, InputFlags, MapFlags, OneDArgs, StyleArg};
use occmap::io::carmen::{write_carmen, CarmenOptions};
use occmap::io::depth::DepthOptions;
use occmap::job::{self, InputOptions, MapRun};
use occmap::render::{render_png, RenderOptions, Style};
use occmap::{Dims, Error, MapConfig, Mapper, Result};
use std::path::{Path, PathBuf};

pub fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        None => default_job(&cli.out_dir, &cli.map),
        Some(Command::Simulate { scene, output }) => {
            let scans = job::load_laser_scans(
                &scene,
                &InputOptions {
                    format: Some(job::InputFormat::Scene),
                    ..Default::default()
                },
            )?;
            write_carmen(&output, &scans)?;
            let rays: usize = scans.iter().map(|s| s.ranges.len()).sum();
            println!(
                "simulated {} scans, {} beams -> {}",
                job::s_int(scans.len() as u64),
                job::s_int(rays as u64),
                output.display()
            );
            Ok(0)
        }
        Some(Command::Map {
            inputs,
            map,
            input,
            output,
            bt,
            png,
            json,
        }) => {
            let opts = input_options(&input);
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
            let mut runner = job::Runner::new(Mapper::new(config.clone(), map.backend)?, None);
            let mut skipped = Vec::new();
            for path in &inputs {
                // Measurements go to the map as they are read: a long depth
                // sequence never has to fit in memory.
                let report = job::stream_input(path, &opts, &mut |m| runner.insert(&m))?;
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
            if let Some(out) = &output {
                occmap::io::occ::write_occ(&run.map, out)?;
            }
            if let Some(p) = &bt {
                occmap::io::bt::write_bt(&run.map, p)?;
            }
            if let Some(p) = &png {
                let opts = RenderOptions {
                    slice_z: slice_z.filter(|_| config.dims == Dims::Three),
                    ..Default::default()
                };
                render_png(&run.map, &opts, p)?;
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
        Some(Command::Export {
            map,
            output,
            slice,
            log_odds,
        }) => export(&map, &output, slice, log_odds),
        Some(Command::Render {
            map,
            output,
            style,
            slice,
            max_pixels,
            estimate,
            prior_alpha,
            prior_beta,
        }) => {
            let m = occmap::io::read_map(&map)?;
            let opts = RenderOptions {
                style: match style {
                    StyleArg::MapServer => Style::MapServer,
                    StyleArg::Probability => Style::Probability,
                },
                slice_z: slice,
                max_pixels,
                estimate,
                prior: occmap::estimate::BetaPrior {
                    alpha: prior_alpha,
                    beta: prior_beta,
                },
            };
            let (w, h) = render_png(&m, &opts, &output)?;
            println!("wrote {} ({w} x {h} pixels)", output.display());
            Ok(0)
        }
        Some(Command::Info { map, gpu, json }) => {
            if gpu {
                return gpu_info(json);
            }
            let path = map.expect("clap requires MAP unless --gpu");
            let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
            // A .bt: OctoMap's own counts first, then the map it expands to.
            let bt = if occmap::io::bt::is_bt(&bytes) {
                Some(occmap::io::bt::decode_bt(&bytes, &path)?)
            } else {
                None
            };
            let m = match &bt {
                Some(t) => t.to_map(&path)?,
                None => occmap::io::read_map(&path)?,
            };
            let s = m.summary();
            if json {
                let v = match &bt {
                    Some(t) => {
                        let mut v = serde_json::to_value(&t.info).map_err(json_err)?;
                        v["format"] = "bt".into();
                        v["map"] = serde_json::to_value(&s).map_err(json_err)?;
                        v
                    }
                    None => serde_json::to_value(&s).map_err(json_err)?,
                };
                print_json(&v);
            } else {
                println!("{}", path.display());
                if let Some(t) = &bt {
                    let i = &t.info;
                    println!(
                        "  OctoMap .bt     id {}, resolution {} m",
                        i.id, i.resolution
                    );
                    println!("  nodes           {}", job::s_int(i.nodes));
                    println!(
                        "  leaves          {} occupied, {} free",
                        job::s_int(i.occupied_leaves),
                        job::s_int(i.free_leaves)
                    );
                    println!(
                        "  volume          {:.6} m^3 occupied, {:.6} m^3 free",
                        i.occupied_volume_m3, i.free_volume_m3
                    );
                    println!("  as an occmap map:");
                }
                println!("  resolution      {} m ({:?})", s.resolution, s.dims);
                println!(
                    "  bricks          {} of {} cells",
                    job::s_int(s.bricks as u64),
                    s.cells_per_brick
                );
                println!("  known cells     {}", job::s_int(s.known_cells));
                println!("  occupied cells  {}", job::s_int(s.occupied_cells));
                println!("  free cells      {}", job::s_int(s.free_cells));
                println!("  memory          {} bytes", job::s_int(s.memory_bytes));
                match (s.bounds_min, s.bounds_max) {
                    (Some(lo), Some(hi)) => println!(
                        "  bounds          [{:.3}, {:.3}, {:.3}] .. [{:.3}, {:.3}, {:.3}] m",
                        lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
                    ),
                    _ => println!("  bounds          (empty map)"),
                }
            }
            Ok(0)
        }
        Some(Command::Compare { a, b, exact, json }) => {
            let ma = occmap::io::read_map(&a)?;
            let mb = occmap::io::read_map(&b)?;
            let d = occmap::compare(&ma, &mb);
            if json {
                print_json(&serde_json::json!({
                    "agree": d.agree,
                    "differ": d.differ,
                    "only_a": d.only_a,
                    "only_b": d.only_b,
                    "agreement": d.agreement(),
                    "exact": d.is_exact(),
                }));
            } else {
                println!(
                    "{} cells agree, {} differ, {} only in {}, {} only in {}; {:.6} agree{}",
                    job::s_int(d.agree),
                    job::s_int(d.differ),
                    job::s_int(d.only_a),
                    a.display(),
                    job::s_int(d.only_b),
                    b.display(),
                    d.agreement(),
                    if ma.config.resolution != mb.config.resolution {
                        " (different resolutions: no cell can agree)"
                    } else {
                        ""
                    }
                );
                for (c, x, y) in &d.examples {
                    println!("  cell {c:?}: {x:?} vs {y:?}");
                }
            }
            Ok(if exact && !d.is_exact() { 1 } else { 0 })
        }
        Some(Command::Bench(args)) => bench(args),
        Some(Command::OneD(args)) => one_d(args),
    }
}

/// `occmap one-d`: warnings go to stderr before anything is written.
fn one_d(a: OneDArgs) -> Result<i32> {
    let params = occmap::one_d::OneDParams {
        obstacle: a.obstacle,
        sigma: a.sigma,
        cell: a.cell,
        length: a.length,
        samples: a.samples,
        seed: a.seed,
        prior: a.prior,
    };
    let run = occmap::one_d::simulate(&params)?;
    for w in &run.warnings {
        eprintln!("occmap: warning: {w}");
    }
    let files = run.write(&a.out_dir)?;
    let zs: Vec<String> = run.steps.iter().map(|s| format!("{:.3}", s.z)).collect();
    let peak = run.peak_cell();
    println!(
        "one-d: {} cells of {} m; readings z = [{}] m",
        run.centres.len(),
        params.cell,
        zs.join(", ")
    );
    println!(
        "final P(m^O) peaks at cell {peak} (centre {:.3} m, P = {:.4}); the obstacle is in cell {}",
        run.centres[peak],
        run.final_posterior()[peak],
        run.obstacle_cell()
    );
    println!("wrote {} files to {}", files.len(), a.out_dir.display());
    Ok(0)
}

fn json_err(e: serde_json::Error) -> Error {
    Error::Invalid {
        what: "json",
        reason: e.to_string(),
    }
}

fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string_pretty(v).unwrap_or_else(|e| e.to_string())
    );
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
fn default_job(out_dir: &Path, flags: &MapFlags) -> Result<i32> {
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

fn gpu_info(json: bool) -> Result<i32> {
    let adapters = occmap::gpu::adapters();
    if json {
        print_json(&serde_json::json!({ "adapters": adapters }));
    } else if adapters.is_empty() {
        println!("{}", occmap::gpu::LAVAPIPE_HINT);
    } else {
        for a in &adapters {
            println!("adapter  {}", a.name);
            println!("  backend       {}", a.backend);
            println!("  device type   {}", a.device_type);
            println!("  driver        {}", a.driver);
            println!(
                "  limits        storage binding {} B, buffer {} B, {} workgroups per dimension, {} invocations per workgroup",
                job::s_int(a.max_storage_buffer_binding_size),
                job::s_int(a.max_buffer_size),
                a.max_compute_workgroups_per_dimension,
                a.max_compute_invocations_per_workgroup
            );
        }
        let auto = if adapters.iter().any(|a| a.device_type != "Cpu") {
            "gpu"
        } else {
            "cpu (only software adapters; `--backend gpu` uses them)"
        };
        println!("auto backend picks: {auto}");
    }
    Ok(if adapters.is_empty() { 1 } else { 0 })
}

/// Reading options from the input flags.
fn input_options(f: &InputFlags) -> InputOptions {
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

fn bench(args: BenchArgs) -> Result<i32> {
    let (name, scans) = match &args.input {
        Some(p) => (
            p.display().to_string(),
            job::load_measurements(p, &input_options(&args.read))?,
        ),
        None => {
            let scene = occmap::sim::default_scene();
            let scans = occmap::sim::simulate(&scene)?;
            (
                format!("embedded scene `{}`", scene.name),
                scans.into_iter().map(job::Measurement::Laser).collect(),
            )
        }
    };
    let config = map_config(&args.map, job::dims_of(&scans))?;
    let report = occmap::bench::run(
        &name,
        &config,
        &scans,
        &args.backends,
        args.repeats,
        args.octomap,
        &PathBuf::from("target/occmap-bench"),
    )?;
    if args.json {
        print_json(&serde_json::to_value(&report).map_err(json_err)?);
    } else {
        print!("{}", report.table());
    }
    Ok(0)
}

/// `occmap export`: the output's extension picks the writer.
fn export(input: &Path, output: &Path, slice: Option<f64>, log_odds: bool) -> Result<i32> {
    use occmap::io;
    let m = io::read_map(input)?;
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "bt" => io::bt::write_bt(&m, output)?,
        "occ" => io::occ::write_occ(&m, output)?,
        "pgm" | "yaml" => {
            let pgm = output.with_extension("pgm");
            let layer = occmap::render::layer_of(
                &m,
                &RenderOptions {
                    slice_z: slice,
                    ..Default::default()
                },
            )?;
            let s = io::pgm::write_map_server(&m, &pgm, layer)?;
            println!(
                "wrote {} ({} x {} pixels) and {}",
                pgm.display(),
                s.width,
                s.height,
                io::pgm::yaml_path(&pgm).display()
            );
            return Ok(0);
        }
        "npy" => {
            let values = if log_odds {
                io::npy::NpyValues::LogOdds
            } else {
                io::npy::NpyValues::Probability
            };
            io::npy::write_npy(&m, output, values)?;
            println!(
                "wrote {} and {}",
                output.display(),
                io::npy::sidecar_path(output).display()
            );
            return Ok(0);
        }
        _ => {
            return Err(Error::input(
                output,
                0,
                "extension",
                "unknown export format (expected .bt, .pgm, .yaml, .npy or .occ)",
            ))
        }
    }
    println!("wrote {}", output.display());
    Ok(0)
}
