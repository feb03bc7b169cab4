//! Printing machine-readable output.

use occmap::Error;

pub fn json_err(e: serde_json::Error) -> Error {
    Error::Invalid {
        what: "json",
        reason: e.to_string(),
    }
}

pub fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string_pretty(v).unwrap_or_else(|e| e.to_string())
    );
}
