//! `occmap map`: scan inputs streamed into one map, written as asked; and
//! the default job (no subcommand).

use super::flags::{input_options, map_config, InputFlags, MapFlags};
use super::output::{print_json, MapOutput};
use clap::Args;
use occmap::input;
use occmap::io::LoadReport;
use occmap::job::{self, MapRun};
use occmap::render::{picture, render_png, write_picture, RenderOptions, Style, View};
use occmap::{Dims, Map, Mapper, Result};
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
    /// Map file to write, in the format its extension names: .occ
    /// (occmap's own, lossless: log-odds and counts; also without an
    /// extension), .bt, .ot or .png.
    #[arg(short, long, value_name = "FILE.occ")]
    pub output: Option<PathBuf>,
    /// Also write the map as an OctoMap .bt (occupied / free leaves).
    #[arg(long, value_name = "FILE.bt")]
    pub bt: Option<PathBuf>,
    /// Also write the map as an OctoMap .ot (log-odds per node).
    #[arg(long, value_name = "FILE.ot")]
    pub ot: Option<PathBuf>,
    /// Also write a picture of the map (map_server colours; a 3D map: the
    /// layer at the first sensor's height).
    #[arg(long, value_name = "FILE.png")]
    pub png: Option<PathBuf>,
    /// Print the summary as JSON (alone, it is the only output).
    #[arg(long)]
    pub json: bool,
    /// Make an output's missing folder (else it is an error).
    #[arg(long)]
    pub mkdir: bool,
    #[command(flatten)]
    pub tiles: super::tiles::TileFlags,
}

pub fn run(a: MapArgs) -> Result<i32> {
    let MapArgs {
        inputs,
        map,
        input,
        output,
        bt,
        ot,
        png,
        json,
        mkdir,
        tiles,
    } = a;
    let mut opts = input_options(&input);
    // Bad flags are reported before any input is read.
    map_config(&map, Dims::Two)?;
    if input.clear_no_return && map.ignore_no_return {
        return Err(occmap::Error::Invalid {
            what: "--clear-no-return",
            reason: "contradicts --ignore-no-return: give one".into(),
        });
    }
    if tiles.tiles.is_some() {
        if output.is_some() || bt.is_some() || ot.is_some() || png.is_some() {
            return Err(occmap::Error::Invalid {
                what: "outputs",
                reason: "--tiles writes a tile store only; `occmap merge DIR` writes the map files"
                    .into(),
            });
        }
        let config = map_config(&map, input::map_dims(&inputs, &opts)?)?;
        opts.reach = Some(input::pose_reach(&config));
        return super::tiles::map_tiled(&inputs, &config, &map, &opts, &tiles, json);
    }
    if output.is_none() && bt.is_none() && ot.is_none() && png.is_none() && !json {
        return Err(occmap::Error::Invalid {
            what: "outputs",
            reason: "`occmap map` writes nothing without one of -o FILE.occ, --bt FILE.bt, \
                     --ot FILE.ot, --png FILE.png (or --json for the summary alone)"
                .into(),
        });
    }
    // Every output is checked before any input is read: one that cannot be
    // written fails the run before the mapping, with nothing written.
    let outputs = outputs_asked(&output, &bt, &ot, &png)?;
    let paths: Vec<&Path> = outputs.iter().map(|(_, p)| p.as_path()).collect();
    let _held_fifos = super::output::check_outputs(&paths, &inputs, mkdir)?;
    let config = map_config(&map, input::map_dims(&inputs, &opts)?)?;
    opts.reach = Some(input::pose_reach(&config));
    // The engine is set up (a GPU probed) while the first inputs are read.
    let mapper = || Mapper::new(config.clone(), map.backend);
    let files = job::map_inputs_with(mapper, &inputs, &opts, &mut |runner, report| {
        print_notes(runner, report, input.verbose)
    })?;
    let skipped = files.skipped;
    print_skipped(&skipped);
    let run = files.run;
    // Where the wall time went: mapping is the runner's busy time, reading
    // the rest of the input loop's; then the outputs.
    let read = (files.wall - run.elapsed).as_secs_f64();
    // The map's facts are counted while the outputs go to disk (most of
    // writing is waiting for it).
    let ((wrote, write), summary) = rayon::join(
        || {
            let written = std::time::Instant::now();
            let wrote = write_outputs(&run.map, &outputs);
            (wrote, written.elapsed().as_secs_f64())
        },
        || run.map.summary(),
    );
    wrote?;
    let round = |v: f64| occmap::text::round_to(v, 3);
    if json {
        print_json(&serde_json::json!({
            "stats": run.stats,
            "map": job::summary_json(&summary),
            "backend": run.backend,
            "seconds": round(run.elapsed.as_secs_f64()),
            "read_seconds": round(read),
            "write_seconds": round(write),
            "rays_per_second": run.rays_per_second().round(),
            "prepare_seconds": occmap::text::round_to(run.times.prepare_seconds, 3),
            "engine_seconds": occmap::text::round_to(run.times.engine_seconds, 3),
            "stage_seconds": stage_seconds(&run.times),
            "host_waits": run.times.host_waits,
            "peak_rss_bytes": job::peak_rss_bytes(),
            "skipped_readings": skipped.len(),
        }));
        return Ok(0);
    }
    println!("{}", run.summary_line_of(&summary));
    println!(
        "time: read {:.2} s, map {:.2} s, write {:.2} s",
        read,
        run.elapsed.as_secs_f64(),
        write
    );
    print_written(skipped.len(), &outputs);
    Ok(0)
}

/// The outputs of the flags, each with its kind.
fn outputs_asked(
    output: &Option<PathBuf>,
    bt: &Option<PathBuf>,
    ot: &Option<PathBuf>,
    png: &Option<PathBuf>,
) -> Result<Vec<(MapOutput, PathBuf)>> {
    use super::output::{output_kind, MapOutput::*};
    let mut outputs = Vec::new();
    for (flag, p, allowed) in [
        ("-o", output, &[Occ, Bt, Ot, Png][..]),
        ("--bt", bt, &[Bt]),
        ("--ot", ot, &[Ot]),
        ("--png", png, &[Png]),
    ] {
        if let Some(p) = p {
            outputs.push((output_kind(flag, p, allowed)?, p.clone()));
        }
    }
    Ok(outputs)
}

/// How many readings were skipped, and what was written.
fn print_written(skipped: usize, outputs: &[(MapOutput, PathBuf)]) {
    use super::output::MapOutput::*;
    if skipped > 0 {
        println!(
            "skipped {}",
            occmap::text::count(skipped as u64, "bad reading")
        );
    }
    for (kind, p) in outputs {
        let what = match kind {
            Occ => "map",
            Bt => "OctoMap tree",
            Ot => "OctoMap full tree",
            Png => "picture",
        };
        println!("wrote {what} {}", p.display());
    }
}

/// The outputs asked for, each in the format of its kind. Every output is
/// made before any is written: one that cannot be made (a map OctoMap
/// cannot hold, an empty picture) leaves no file behind. A 3D map's picture
/// is the layer `occmap render` draws by default (one rule for both).
fn write_outputs(map: &Map, outputs: &[(super::output::MapOutput, PathBuf)]) -> Result<()> {
    use super::output::MapOutput::*;
    let three = map.config.dims == Dims::Three;
    let mut made = Vec::new();
    for (kind, p) in outputs {
        let bytes = match kind {
            Bt => Some(occmap::io::bt::encode_bt(map).map_err(|e| occmap::Error::write(p, e))?),
            Ot => Some(occmap::io::ot::encode_ot(map).map_err(|e| occmap::Error::write(p, e))?),
            Occ | Png => None,
        };
        let pic = match kind {
            Png => {
                let opts = RenderOptions {
                    view: View::Auto,
                    ..Default::default()
                };
                Some(picture(map, &opts)?)
            }
            _ => None,
        };
        made.push((kind, p, bytes, pic));
    }
    for (kind, p, bytes, pic) in made {
        match (kind, bytes, pic) {
            // Encoded straight into the file: a large map is never held twice.
            (Occ, _, _) => occmap::io::occ::write_occ(map, p)?,
            (_, Some(bytes), _) => occmap::io::write_atomic(p, &bytes)?,
            (_, _, Some(pic)) => {
                write_picture(&pic, p)?;
                if three {
                    eprintln!(
                        "occmap: picture: {} (the known layer nearest the middle of the map's heights, as `occmap render` chooses; it draws others)",
                        pic.caption
                    );
                }
            }
            _ => unreachable!("every output kind was made above"),
        }
    }
    Ok(())
}

/// The readings skipped under --skip-bad: how many, and the first few.
fn print_skipped(skipped: &[occmap::Error]) {
    if !skipped.is_empty() {
        eprintln!(
            "occmap: skipped {} (--skip-bad); the first:",
            occmap::text::count(skipped.len() as u64, "bad reading")
        );
        for e in skipped.iter().take(5) {
            eprintln!("  {e}");
        }
    }
}

/// What reading an input noted, above the progress bar.
fn print_notes(runner: &job::Runner, report: &LoadReport, verbose: bool) {
    for n in &report.notes {
        runner.note(&format!("occmap: {n}"));
    }
    if verbose {
        for n in &report.details {
            runner.note(&format!("occmap: {n}"));
        }
    }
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

/// The engine's time by stage, as a JSON object in pipeline order.
fn stage_seconds(times: &occmap::MapperTimes) -> serde_json::Value {
    let stages: serde_json::Map<String, serde_json::Value> = times
        .stages
        .iter()
        .map(|t| {
            (
                t.stage.to_string(),
                occmap::text::round_to(t.seconds, 3).into(),
            )
        })
        .collect();
    stages.into()
}
