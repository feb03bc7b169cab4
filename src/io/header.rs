//! The text header at the start of a binary file (PCD, PLY, OctoMap `.bt`),
//! read line by line with the line number and byte offset errors must name.

/// One header line: its 1-based number, its first byte, its bytes (no `\n`).
pub struct HeaderLine<'a> {
    pub number: usize,
    pub start: usize,
    pub bytes: &'a [u8],
}

pub struct HeaderLines<'a> {
    bytes: &'a [u8],
    pos: usize,
    number: usize,
}

impl<'a> HeaderLines<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        HeaderLines {
            bytes,
            pos: 0,
            number: 0,
        }
    }

    /// Byte offset just past the last line read: where data after it starts.
    pub fn offset(&self) -> usize {
        self.pos
    }

    /// How many lines have been read.
    pub fn number(&self) -> usize {
        self.number
    }

    /// The next line, or None when the bytes end first.
    pub fn next_line(&mut self) -> Option<HeaderLine<'a>> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let start = self.pos;
        let end = self.bytes[start..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(self.bytes.len(), |i| start + i);
        self.number += 1;
        self.pos = (end + 1).min(self.bytes.len());
        Some(HeaderLine {
            number: self.number,
            start,
            bytes: &self.bytes[start..end],
        })
    }
}
