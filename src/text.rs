//! Text as occmap writes and reads it, for people and scripts alike:
//! numbers (thousands separators, counts with their noun, decimals rounded
//! away from float noise, numbers in error messages), the names of the
//! library's choices (backend, policy, estimate, input format, ...) and the
//! cell classes and map comparisons as reports show them.
//!
//! The items live beside what they format (`numbers`, `choice`, `error`,
//! `map`); this module is their one public home.

pub use crate::choice::{find, name_of, names, parse_choice, Choice, Named};
pub use crate::error::num;
pub use crate::map::compare::{class_name, CLASSES};
pub use crate::map::compare_json::{compare_json, to_json as comparison_json};
pub use crate::numbers::{count, round_to, s_int};
