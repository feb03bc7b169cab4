//! The mapping job: inputs streamed in order into one map (`occmap map`,
//! `occmap.map_files`), or measurements already in memory.

use super::produce::{read_beside, Item};
use super::runner::{MapRun, Runner};
use crate::config::Backend;
use crate::engine::fixed::MAX_SCANS_PER_BATCH;
use crate::engine::mapper::Mapper;
use crate::error::{Error, Result};
use crate::input::{count_measurements, map_dims, pose_reach, InputOptions};
use crate::io::LoadReport;
use crate::measurement::Measurement;
use crate::sensor::LaserScan;
use crate::MapConfig;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What [`map_inputs`] did: the run, and what reading the inputs reported.
#[derive(Debug)]
pub struct FilesRun {
    /// The mapping run.
    pub run: MapRun,
    /// Readings skipped under `skip_bad`, with their errors.
    pub skipped: Vec<Error>,
    /// Facts worth telling the user, in input order.
    pub notes: Vec<String>,
    /// The sensor origin of the first ray mapped, if any.
    pub first_origin: Option<glam::DVec3>,
    /// Wall time of reading and mapping every input (the run's `elapsed`
    /// is the mapping's share).
    pub wall: Duration,
}

/// `occmap.map_files`: the inputs streamed in order into one map on
/// `backend`. Planar inputs make a 2D map, any 3D input a 3D map
/// (`config.dims` is replaced). The configuration is checked before any
/// input is read.
pub fn map_files(
    paths: &[PathBuf],
    config: &MapConfig,
    backend: Backend,
    opts: &InputOptions,
) -> Result<FilesRun> {
    config.validate()?;
    let config = MapConfig {
        dims: map_dims(paths, opts)?,
        ..config.clone()
    };
    let opts = InputOptions {
        reach: opts.reach.or(Some(pose_reach(&config))),
        ..opts.clone()
    };
    map_inputs_with(
        || Mapper::new(config, backend),
        paths,
        &opts,
        &mut |_, _| {},
    )
}

/// The one mapping loop (`occmap map`, [`map_files`]): every input streamed
/// into `mapper`'s map, in order, a measurement at a time, so none has to
/// fit in memory. `read` is told each input's report once it is read (to
/// print its notes above the progress bar as they come).
pub fn map_inputs(
    mapper: Mapper,
    paths: &[PathBuf],
    opts: &InputOptions,
    read: &mut dyn FnMut(&Runner, &LoadReport),
) -> Result<FilesRun> {
    map_inputs_with(|| Ok(mapper), paths, opts, read)
}

/// [`map_inputs`] with the mapper made by `make` while the first inputs
/// are read (a GPU probe or a device's setup overlaps reading). Its error
/// is the run's.
pub fn map_inputs_with(
    make: impl FnOnce() -> Result<Mapper>,
    paths: &[PathBuf],
    opts: &InputOptions,
    read: &mut dyn FnMut(&Runner, &LoadReport),
) -> Result<FilesRun> {
    let start = Instant::now();
    // A full batch read ahead: the next batch is read (or simulated) while
    // this one maps.
    read_beside(paths, opts, MAX_SCANS_PER_BATCH as usize, |next| {
        let mut runner = Runner::new(make()?, Some(0));
        let (mut skipped, mut notes) = (Vec::new(), Vec::new());
        let mut at = 0;
        while let Some(item) = next()? {
            match item {
                Item::Start(i) => {
                    at = i;
                    runner.reading(&paths[i]);
                    // An input whose length is known without reading it (a
                    // directory, a scan graph) gives the progress bar its total.
                    if let Some(n) = count_measurements(&paths[i], opts) {
                        runner.add_total(n);
                    }
                }
                Item::Scan(m) => {
                    runner.insert_checked(&m, &paths[at], opts.skip_bad, &mut skipped)?
                }
                Item::Done(report) => {
                    read(&runner, &report);
                    notes.extend(report.notes);
                    skipped.extend(report.skipped);
                }
            }
        }
        let first_origin = runner.first_origin();
        let run = runner.finish()?;
        Ok(FilesRun {
            run,
            skipped,
            notes,
            first_origin,
            wall: start.elapsed(),
        })
    })
}

/// Maps measurements with a new mapper on `backend`.
pub fn map_measurements(
    config: &MapConfig,
    backend: Backend,
    scans: &[Measurement],
) -> Result<MapRun> {
    let mapper = Mapper::new(config.clone(), backend)?;
    run_mapper(mapper, scans)
}

/// Maps laser scans with a new mapper on `backend`.
pub fn map_laser_scans(
    config: &MapConfig,
    backend: Backend,
    scans: &[LaserScan],
) -> Result<MapRun> {
    let ms: Vec<Measurement> = scans.iter().cloned().map(Measurement::Laser).collect();
    map_measurements(config, backend, &ms)
}

/// Feeds measurements to a mapper and times it (conversion to rays included).
pub fn run_mapper(mapper: Mapper, scans: &[Measurement]) -> Result<MapRun> {
    let mut runner = Runner::new(mapper, Some(scans.len() as u64));
    for m in scans {
        runner.insert(m)?;
    }
    runner.finish()
}
