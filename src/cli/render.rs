//! `occmap render`: a map (any format occmap reads) to PNG.

use super::choice::{choice, name};
use clap::Args;
use occmap::render::{
    self, world_file, Axis, Cells, Picture, RenderOptions, Slice, SliceRange, Style, View,
};
use occmap::Result;
use occmap::{BetaPrior, Estimate};
use std::path::{Path, PathBuf};

/// Flags of `occmap render` (its description is on `Command::Render`).
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The map: .occ, OctoMap .bt, or any map format occmap reads.
    pub map: PathBuf,
    /// Only the part of the map with x in [X0, X1) and y in [Y0, Y1)
    /// (metres); of a tile store, only the tiles it overlaps are read.
    #[arg(long, value_name = "X0,Y0:X1,Y1", value_parser = super::tiles::parse_region,
          allow_hyphen_values = true)]
    pub region: Option<super::tiles::Region>,
    /// The PNG to write. With --slices, the name the slices' PNGs are made
    /// from: `-o room.png --slices z=0.2:1.0:0.2` writes room-z0.20.png,
    /// room-z0.40.png, ... room-z1.00.png.
    #[arg(short, long, value_name = "PNG")]
    pub output: PathBuf,
    /// Cell colours (--heightmap colours by height instead).
    #[arg(long, value_parser = choice::<Style>(), default_value = name(Style::MapServer))]
    pub style: Style,
    /// One slice across an axis at a coordinate in metres: `z=1.2` (a
    /// horizontal slice, +x right, +y up), `y=0.5` (+x right, +z up) or
    /// `x=-2` (+y right, +z up). The slice is the cell layer holding that
    /// coordinate; on a boundary, the layer above (z=1.2 at 5 cm: 1.20 to 1.25 m).
    #[arg(long, value_name = "AXIS=METRES", group = "view")]
    pub slice: Option<Slice>,
    /// Many slices, one PNG each (see -o for the names), from START to STOP
    /// inclusive every STEP metres, e.g. `z=0.2:2.0:0.2`; at most 1000. All
    /// share one frame (the whole map's extent) so they line up.
    #[arg(long, value_name = "AXIS=START:STOP:STEP", group = "view")]
    pub slices: Option<SliceRange>,
    /// Max projection along an axis: each pixel shows the most occupied
    /// cell of its column (occupied over free over unknown; in the
    /// probability style the highest probability).
    #[arg(long, value_parser = choice::<Axis>(), value_name = "AXIS", group = "view")]
    pub project: Option<Axis>,
    /// Height map: each (x, y) column coloured by the height (metres, the
    /// voxel's lower face) of its top occupied voxel, with a colour bar;
    /// known columns with nothing occupied light grey, unknown dark grey.
    #[arg(long, group = "view")]
    pub heightmap: bool,
    /// Draw only the cells: no resolution text, scale bar or colour key.
    #[arg(long)]
    pub no_annotations: bool,
    /// Also write a file beside the PNG that places it in the world: yaml
    /// (ROS map_server: resolution, origin of the lower-left corner) or pgw
    /// (ESRI world file). For map_server loading, add --no-annotations.
    #[arg(long, value_parser = choice::<world_file::WorldFile>(), value_name = "KIND")]
    pub world_file: Option<world_file::WorldFile>,
    /// Refuse pictures with more map pixels than this (pixels).
    #[arg(long, value_name = "PIXELS", default_value_t = occmap::render::DEFAULT_MAX_PIXELS)]
    pub max_pixels: u64,
    /// What each cell shows. ml, map and mean need a map built with
    /// --counts. The map-server style thresholds the estimate at the map's
    /// occupied threshold; the probability style shows its value.
    #[arg(long, value_parser = choice::<Estimate>(), default_value = name(Estimate::LogOdds))]
    pub estimate: Estimate,
    /// Beta prior alpha (pseudo hits) of the map and mean estimates, > 0.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub prior_alpha: f64,
    /// Beta prior beta (pseudo misses) of the map and mean estimates, > 0.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub prior_beta: f64,
}

pub fn run(a: RenderArgs) -> Result<i32> {
    // A tile store is drawn a tile at a time, never loaded whole.
    let m: Box<dyn Cells> = if a.map.is_dir() {
        Box::new(occmap::tiles::StoreTiles::open(&a.map, a.region)?)
    } else {
        Box::new(super::tiles::read_region(&a.map, a.region)?)
    };
    let m = m.as_ref();
    let view = match (a.slice, a.project, a.heightmap) {
        (Some(s), _, _) => View::Slice(s),
        (_, Some(axis), _) => View::Project(axis),
        (_, _, true) => View::HeightMap,
        _ => View::Auto,
    };
    let opts = RenderOptions {
        style: a.style,
        view,
        max_pixels: a.max_pixels,
        estimate: a.estimate,
        prior: BetaPrior {
            alpha: a.prior_alpha,
            beta: a.prior_beta,
        },
        annotations: !a.no_annotations,
    };
    let world = a.world_file;
    if let Some(range) = a.slices {
        let decimals = range.decimals();
        let outside = render::slices_of(m, &opts, &range, |at, pic| {
            let path = render::slice_path(&a.output, range.axis, at, decimals);
            write(&pic, &path, world)
        })?;
        if !outside.is_empty() {
            let at: Vec<String> = outside.iter().map(|v| format!("{v:.decimals$}")).collect();
            println!(
                "note: {} of the slices ({}={} m) lie outside the map's known layers: drawn all unknown",
                outside.len(),
                range.axis,
                at.join(", ")
            );
        }
    } else {
        let pic = render::picture_of(m, &opts)?;
        write(&pic, &a.output, world)?;
        if view == View::Auto && m.config().dims == occmap::Dims::Three {
            println!(
                "rendered {} of a 3D map, the known layer nearest the middle of its heights; \
                 choose with --slice, --slices, --project or --heightmap",
                pic.caption
            );
        }
    }
    if let Some(note) = estimate_note(m.config(), &opts) {
        println!("note: {note}");
    }
    Ok(0)
}

fn write(pic: &Picture, path: &Path, world: Option<world_file::WorldFile>) -> Result<()> {
    render::write_picture(pic, path)?;
    let (w, h) = pic.image.dimensions();
    print!(
        "wrote {} ({w} x {h} pixels, {})",
        path.display(),
        pic.caption
    );
    if let Some(kind) = world {
        let p = world_file::write(&pic.placement, path, kind)?;
        print!(" and {}", p.display());
    }
    println!();
    Ok(())
}

/// When the map-server style cannot show a difference between counting
/// estimates, says so: with a uniform prior and a threshold of 0.5, ml, map
/// and mean are each above 0.5 exactly when hits > misses.
fn estimate_note(config: &occmap::MapConfig, o: &RenderOptions) -> Option<String> {
    let uniform = o.prior.alpha == 1.0 && o.prior.beta == 1.0;
    (o.style == Style::MapServer
        && o.view != View::HeightMap
        && o.estimate.needs_counts()
        && uniform
        && config.occupied_threshold == 0.5)
        .then(|| {
            format!(
                "the map-server style shows only estimate > 0.5, and with the uniform prior \
                 ml, map and mean are all above 0.5 exactly where hits > misses: their \
                 map-server pictures are the same cells. --style probability shows the {} \
                 estimate itself",
                o.estimate.name()
            )
        })
}
