//! The library's named choices (backend, policy, sensor model, estimate,
//! input format, ...) read from text. Each value has one name, perhaps
//! other spellings, and a line saying what it means, all in the tables
//! below; the command line (`--help` lists them), the Python bindings and
//! error messages use these names and this one parser.

use crate::config::{Backend, Policy, SensorModel};
use crate::input::{CloudFrame, Up};
use crate::io::carmen::PoseSource;
use crate::map::estimate::Estimate;

/// One value of a choice, as it is read and written.
#[derive(Clone, Copy, Debug)]
pub struct Named<T: 'static> {
    /// The value.
    pub value: T,
    /// Its name: what is printed, and what is read.
    pub name: &'static str,
    /// Other spellings that are read too.
    pub aliases: &'static [&'static str],
    /// What it means, in one line (`--help`).
    pub help: &'static str,
}

/// A type whose values are chosen by name.
pub trait Choice: Copy + PartialEq + 'static {
    /// Every value, in the order `--help` and error messages list them.
    const VALUES: &'static [Named<Self>];
}

/// The value named `s` (its name or an alias, case sensitive, as on the
/// command line).
pub fn find<T: Choice>(s: &str) -> Option<T> {
    T::VALUES
        .iter()
        .find(|v| v.name == s || v.aliases.contains(&s))
        .map(|v| v.value)
}

/// `s` as a value of `T`, by its name or an alias (case sensitive, as on
/// the command line). The error names `field` and every accepted value:
/// "invalid policy: `sometimes` (expected per-scan or per-ray)".
pub fn parse_choice<T: Choice>(field: &str, s: &str) -> Result<T, String> {
    find(s).ok_or_else(|| format!("invalid {field}: `{s}` (expected {})", names::<T>()))
}

/// The name of a value, as `parse_choice` reads it.
pub fn name_of<T: Choice>(v: &T) -> String {
    T::VALUES
        .iter()
        .find(|n| n.value == *v)
        .map(|n| n.name.to_string())
        .unwrap_or_default()
}

/// "a, b or c": every value of `T` by name.
pub fn names<T: Choice>() -> String {
    let all: Vec<&str> = T::VALUES.iter().map(|v| v.name).collect();
    match all.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        Some((last, _)) => (*last).to_string(),
        None => String::new(),
    }
}

/// A value with its name and help line (no other spellings).
pub(crate) const fn named<T>(value: T, name: &'static str, help: &'static str) -> Named<T> {
    Named {
        value,
        name,
        aliases: &[],
        help,
    }
}

/// A value with its name, other spellings and help line.
pub(crate) const fn aka<T>(
    value: T,
    name: &'static str,
    aliases: &'static [&'static str],
    help: &'static str,
) -> Named<T> {
    Named {
        value,
        name,
        aliases,
        help,
    }
}

impl Choice for Backend {
    const VALUES: &'static [Named<Self>] = &[
        named(
            Backend::Cpu,
            "cpu",
            "The CPU twins of the shaders, on every core",
        ),
        named(
            Backend::Gpu,
            "gpu",
            "The WGSL stages on any adapter, software (lavapipe) included",
        ),
        named(
            Backend::Auto,
            "auto",
            "A hardware GPU if there is one, otherwise the CPU",
        ),
    ];
}

impl Choice for Policy {
    const VALUES: &'static [Named<Self>] = &[
        aka(
            Policy::PerScan,
            "per-scan",
            &["per_scan"],
            "OctoMap's semantics: a cell is updated at most once per scan; a hit in the scan \
             wins over a free pass. Scans are applied in order, each clamped",
        ),
        aka(
            Policy::PerRay,
            "per-ray",
            &["per_ray"],
            "Every ray adds its increment; the sum over a batch of scans is clamped once per \
             batch (`batch_scans` scans per batch)",
        ),
    ];
}

impl Choice for SensorModel {
    const VALUES: &'static [Named<Self>] = &[
        named(
            SensorModel::Constant,
            "constant",
            "OctoMap's: `logit(p_hit)` at the measured cell, `logit(p_miss)` on the way",
        ),
        named(
            SensorModel::Gaussian,
            "gaussian",
            "For a sensor with range noise `sigma`: the occupied increment spread around the \
             measured range by a Gaussian, free before it, unknown beyond (3 sigma past the \
             measurement). Needs the per-ray policy",
        ),
        named(
            SensorModel::Sonar,
            "sonar",
            "Sonar cones: each reading is a fan of rays over the opening angle, free inside the \
             cone, occupied on the arc, weighted by the angle off the axis and by how densely \
             the fan covers each cell (per-ray policy for the weights; per-scan maps the cone \
             unweighted)",
        ),
    ];
}

impl Choice for CloudFrame {
    const VALUES: &'static [Named<Self>] = &[
        named(
            CloudFrame::Sensor,
            "sensor",
            "PCL's meaning: the points are in the sensor frame, and the pose (`VIEWPOINT`, or a \
             pose file) takes them to the world",
        ),
        named(
            CloudFrame::World,
            "world",
            "The points are already in the world frame; the pose gives only the sensor's \
             origin, where every ray starts",
        ),
    ];
}

impl Choice for Up {
    const VALUES: &'static [Named<Self>] = &[
        named(Up::X, "x", "+x is up"),
        named(Up::Y, "y", "+y is up (SUN3D, 3DMatch)"),
        named(Up::Z, "z", "+z is up (the map's own frame)"),
        named(Up::NegX, "-x", "-x is up"),
        named(Up::NegY, "-y", "-y is up"),
        named(Up::NegZ, "-z", "-z is up"),
    ];
}

impl Choice for PoseSource {
    const VALUES: &'static [Named<Self>] = &[
        aka(
            PoseSource::Laser,
            "laser",
            &["corrected"],
            "The first triple: FLASER `x y theta`, ROBOTLASER1 `laser_x laser_y laser_theta`",
        ),
        aka(
            PoseSource::Odometry,
            "odom",
            &["odometry"],
            "The second: FLASER `odom_x odom_y odom_theta`, ROBOTLASER1 `robot_x ...`",
        ),
    ];
}

impl Choice for Estimate {
    const VALUES: &'static [Named<Self>] = &[
        named(
            Estimate::LogOdds,
            "logodds",
            "The Bayes filter's log-odds, as the map holds them",
        ),
        named(
            Estimate::Ml,
            "ml",
            "Maximum likelihood: hits / (hits + misses)",
        ),
        named(Estimate::Map, "map", "Mode of the Beta posterior"),
        named(Estimate::Mean, "mean", "Mean of the Beta posterior"),
    ];
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::InputFormat;
    use crate::render::{view::Axis, world_file::WorldFile, Style};

    #[test]
    fn names_aliases_and_errors() {
        assert_eq!(
            parse_choice::<Policy>("policy", "per-ray"),
            Ok(Policy::PerRay)
        );
        assert_eq!(
            parse_choice::<Policy>("policy", "per_scan"),
            Ok(Policy::PerScan)
        );
        assert_eq!(parse_choice::<Up>("up", "-y"), Ok(Up::NegY));
        assert_eq!(
            parse_choice::<PoseSource>("pose", "odom"),
            Ok(PoseSource::Odometry)
        );
        assert_eq!(
            parse_choice::<PoseSource>("pose", "corrected"),
            Ok(PoseSource::Laser)
        );
        assert_eq!(
            parse_choice::<InputFormat>("format", "graph-log"),
            Ok(InputFormat::GraphLog)
        );
        assert_eq!(parse_choice::<Backend>("backend", "gpu"), Ok(Backend::Gpu));
        assert_eq!(
            parse_choice::<Policy>("policy", "sometimes").unwrap_err(),
            "invalid policy: `sometimes` (expected per-scan or per-ray)"
        );
        assert_eq!(
            parse_choice::<Backend>("backend", "tpu").unwrap_err(),
            "invalid backend: `tpu` (expected cpu, gpu or auto)"
        );
        // Names are case sensitive, as clap's were.
        assert_eq!(find::<Policy>("Per-Scan"), None);
    }

    /// Every value is in its table once, and no two values share a spelling.
    #[test]
    fn each_value_once_each_spelling_once() {
        fn check<T: Choice + std::fmt::Debug>(every: &[T]) {
            assert_eq!(T::VALUES.len(), every.len(), "{every:?}");
            for v in every {
                assert_eq!(T::VALUES.iter().filter(|n| n.value == *v).count(), 1);
                assert_eq!(find::<T>(&name_of(v)), Some(*v));
            }
            let mut spellings: Vec<&str> = T::VALUES
                .iter()
                .flat_map(|n| std::iter::once(n.name).chain(n.aliases.iter().copied()))
                .collect();
            let n = spellings.len();
            spellings.sort_unstable();
            spellings.dedup();
            assert_eq!(spellings.len(), n, "{every:?}");
        }
        // Written out by hand so a new variant must be added here too.
        check(&[Backend::Cpu, Backend::Gpu, Backend::Auto]);
        check(&[Policy::PerScan, Policy::PerRay]);
        check(&[
            SensorModel::Constant,
            SensorModel::Gaussian,
            SensorModel::Sonar,
        ]);
        check(&[
            InputFormat::Scene,
            InputFormat::Carmen,
            InputFormat::Graph,
            InputFormat::GraphLog,
            InputFormat::Pcd,
            InputFormat::Ply,
            InputFormat::Depth,
            InputFormat::Bag,
        ]);
        check(&[CloudFrame::Sensor, CloudFrame::World]);
        check(&[Up::X, Up::Y, Up::Z, Up::NegX, Up::NegY, Up::NegZ]);
        check(&[PoseSource::Laser, PoseSource::Odometry]);
        check(&[
            Estimate::LogOdds,
            Estimate::Ml,
            Estimate::Map,
            Estimate::Mean,
        ]);
        check(&[Style::MapServer, Style::Probability]);
        check(&[Axis::X, Axis::Y, Axis::Z]);
        check(&[WorldFile::Yaml, WorldFile::Pgw]);
    }

    /// The names the library prints (JSON, summaries, .occ headers) are the
    /// names it reads.
    #[test]
    fn printed_names_are_the_parsed_names() {
        for p in Policy::VALUES {
            assert_eq!(p.value.name(), p.name);
        }
        for m in SensorModel::VALUES {
            assert_eq!(m.value.name(), m.name);
        }
        for e in Estimate::VALUES {
            assert_eq!(e.value.name(), e.name);
        }
        // serde (the .occ header) writes the same kebab-case names.
        for p in Policy::VALUES {
            assert_eq!(
                serde_json::to_string(&p.value).unwrap(),
                format!("\"{}\"", p.name)
            );
        }
    }
}
