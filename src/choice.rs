//! The library's named choices (backend, policy, sensor model, estimate,
//! input format, ...) read from text: clap's `ValueEnum` gives each value
//! its one name, so the command line (`--help` lists them), the Python
//! bindings and error messages all use the same names and one parser.

use crate::config::Backend;
use clap::builder::PossibleValue;
use clap::ValueEnum;

/// A named choice: any `clap::ValueEnum` (so users of the library need not
/// depend on clap to name the bound).
pub trait Choice: ValueEnum {}

impl<T: ValueEnum> Choice for T {}

/// `s` as a value of `T`, by its name or an alias (case sensitive, as on
/// the command line). The error names `field` and every accepted value:
/// "invalid policy: `sometimes` (expected per-scan or per-ray)".
pub fn parse_choice<T: Choice>(field: &str, s: &str) -> Result<T, String> {
    T::from_str(s, false).map_err(|_| format!("invalid {field}: `{s}` (expected {})", names::<T>()))
}

/// The name of a value, as `parse_choice` reads it.
pub fn name_of<T: ValueEnum>(v: &T) -> String {
    v.to_possible_value()
        .map(|p| p.get_name().to_string())
        .unwrap_or_default()
}

/// "a, b or c": every value of `T` by name.
pub fn names<T: Choice>() -> String {
    let all: Vec<String> = T::value_variants().iter().map(name_of).collect();
    match all.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        Some((last, _)) => last.clone(),
        None => String::new(),
    }
}

// `Backend` lives with the mapper; its names are given here.
impl ValueEnum for Backend {
    fn value_variants<'a>() -> &'a [Self] {
        &[Backend::Cpu, Backend::Gpu, Backend::Auto]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            Backend::Cpu => {
                PossibleValue::new("cpu").help("The CPU twins of the shaders, on every core")
            }
            Backend::Gpu => PossibleValue::new("gpu")
                .help("The WGSL stages on any adapter, software (lavapipe) included"),
            Backend::Auto => {
                PossibleValue::new("auto").help("A hardware GPU if there is one, otherwise the CPU")
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Policy, SensorModel};
    use crate::input::{InputFormat, Up};
    use crate::io::carmen::PoseSource;
    use crate::map::estimate::Estimate;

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
    }

    /// The names the library prints (JSON, summaries, .occ headers) are the
    /// names it reads.
    #[test]
    fn printed_names_are_the_parsed_names() {
        for p in Policy::value_variants() {
            assert_eq!(p.name(), name_of(p));
        }
        for m in SensorModel::value_variants() {
            assert_eq!(m.name(), name_of(m));
        }
        for e in Estimate::value_variants() {
            assert_eq!(e.name(), name_of(e));
        }
        // serde (the .occ header) writes the same kebab-case names.
        for p in Policy::value_variants() {
            assert_eq!(
                serde_json::to_string(p).unwrap(),
                format!("\"{}\"", name_of(p))
            );
        }
    }
}
