//! The library's named choices (`occmap::text`) as clap arguments: the
//! same possible values, help lines and errors as a `clap::ValueEnum`,
//! without the library depending on clap.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use occmap::text::Choice;
use std::ffi::OsStr;
use std::marker::PhantomData;

/// Parses one of `T`'s names or aliases: `value_parser = choice::<Policy>()`.
pub fn choice<T: Choice + Send + Sync>() -> ChoiceParser<T> {
    let values = T::VALUES.iter().map(|v| {
        PossibleValue::new(v.name)
            .aliases(v.aliases.iter().copied())
            .help(v.help)
    });
    ChoiceParser {
        values: PossibleValuesParser::new(values),
        of: PhantomData,
    }
}

/// `v`'s name, for `default_value = name(Policy::PerScan)`.
pub fn name<T: Choice>(v: T) -> &'static str {
    T::VALUES
        .iter()
        .find(|n| n.value == v)
        .map_or("", |n| n.name)
}

/// See [`choice`].
#[derive(Clone)]
pub struct ChoiceParser<T> {
    values: PossibleValuesParser,
    of: PhantomData<T>,
}

impl<T: Choice + Send + Sync> TypedValueParser for ChoiceParser<T> {
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<T, clap::Error> {
        // Text that is not UTF-8 is refused as an invalid value (shown
        // lossily), as clap's `ValueEnum` parser does.
        let text = value.to_string_lossy();
        let ignore_case = arg.is_some_and(clap::Arg::is_ignore_case_set);
        let found = T::VALUES.iter().find(|v| {
            PossibleValue::new(v.name)
                .aliases(v.aliases.iter().copied())
                .matches(&text, ignore_case)
        });
        match found {
            Some(v) => Ok(v.value),
            // clap's own error: the accepted values, and the nearest one.
            None => Err(self
                .values
                .parse_ref(cmd, arg, OsStr::new(text.as_ref()))
                .expect_err("no value of T matches")),
        }
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        self.values.possible_values()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use occmap::input::Up;
    use occmap::Policy;

    #[derive(Parser)]
    struct Flags {
        #[arg(long, value_parser = choice::<Policy>(), default_value = name(Policy::PerScan))]
        policy: Policy,
        #[arg(long, value_parser = choice::<Up>(), allow_hyphen_values = true)]
        up: Option<Up>,
    }

    #[test]
    fn names_aliases_defaults_and_errors() {
        let f = Flags::try_parse_from(["t", "--policy", "per_ray", "--up", "-y"]).unwrap();
        assert_eq!(f.policy, Policy::PerRay);
        assert_eq!(f.up, Some(Up::NegY));
        let f = Flags::try_parse_from(["t"]).unwrap();
        assert_eq!(f.policy, Policy::PerScan);
        assert_eq!(f.up, None);
        let e = Flags::try_parse_from(["t", "--policy", "per_scn"])
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("invalid value 'per_scn' for '--policy <POLICY>'"),
            "{e}"
        );
        assert!(e.contains("[possible values: per-scan, per-ray]"), "{e}");
        assert!(e.contains("a similar value exists: 'per-scan'"), "{e}");
    }
}
