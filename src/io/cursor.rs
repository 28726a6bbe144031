use super::{IoError, Location};
use std::path::Path;
use std::str::FromStr;

/// A read position in a file held in memory, reading whitespace-separated ASCII tokens or
/// little-endian binary numbers, and turning every fault into an [`IoError`] at the current
/// line (ASCII) or byte offset (binary).
pub struct Cursor<'a> {
    path: &'a Path,
    data: &'a [u8],
    pos: usize,
    /// Whether numbers are read as binary (MSH binary sections) rather than ASCII tokens.
    pub binary: bool,
    /// Bytes of a binary `size_t` (MSH header's data-size field).
    pub size_t: usize,
    /// A byte that starts a comment running to the end of its line (Medit's `#`), skipped
    /// like whitespace between tokens.
    pub comment: Option<u8>,
}

impl<'a> Cursor<'a> {
    /// A cursor at the start of `data`, which was read from `path`.
    pub fn new(path: &'a Path, data: &'a [u8]) -> Self {
        Cursor {
            path,
            data,
            pos: 0,
            binary: false,
            size_t: 8,
            comment: None,
        }
    }

    /// 1-based line number of the current position.
    pub fn line(&self) -> usize {
        1 + self.data[..self.pos.min(self.data.len())]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
    }

    /// An error at the current position.
    pub fn err(&self, fault: impl Into<String>) -> IoError {
        IoError {
            path: self.path.to_path_buf(),
            location: Some(if self.binary {
                Location::Byte(self.pos)
            } else {
                Location::Line(self.line())
            }),
            fault: fault.into(),
        }
    }

    fn skip_ws(&mut self) {
        while let Some(&b) = self.data.get(self.pos) {
            if b.is_ascii_whitespace() {
                self.pos += 1;
            } else if Some(b) == self.comment {
                while self.data.get(self.pos).is_some_and(|&b| b != b'\n') {
                    self.pos += 1;
                }
            } else {
                break;
            }
        }
    }

    /// Skip whitespace (and comments) and return the next ASCII token, or None at the end of
    /// the data. A token that is not UTF-8 is an error, not an end: bytes a text reader cannot
    /// read must not silently cut the file short.
    pub fn try_token(&mut self) -> Result<Option<&'a str>, IoError> {
        self.skip_ws();
        let start = self.pos;
        while self.pos < self.data.len() && !self.data[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if start == self.pos {
            return Ok(None);
        }
        match std::str::from_utf8(&self.data[start..self.pos]) {
            Ok(t) => Ok(Some(t)),
            Err(e) => {
                let bad = self.data[start + e.valid_up_to()];
                self.pos = start;
                Err(self.err(format!(
                    "byte 0x{bad:02x} is not text (UTF-8) where a token was expected"
                )))
            }
        }
    }

    /// The next ASCII token; `what` names what was expected, for the error.
    pub fn token(&mut self, what: &str) -> Result<&'a str, IoError> {
        match self.try_token()? {
            Some(t) => Ok(t),
            None => Err(self.err(format!(
                "unexpected end of file, expected {what} (truncated file?)"
            ))),
        }
    }

    /// Parse the next ASCII token as `T`.
    pub fn parse<T: FromStr>(&mut self, what: &str) -> Result<T, IoError> {
        let t = self.token(what)?;
        t.parse()
            .map_err(|_| self.err(format!("expected {what}, found `{t}`")))
    }

    /// The rest of the current line (without the newline), and move past it; an error if
    /// it is not UTF-8.
    pub fn rest_of_line(&mut self) -> Result<&'a str, IoError> {
        let start = self.pos;
        self.next_line();
        let end = if self.data[..self.pos].ends_with(b"\n") {
            self.pos - 1
        } else {
            self.pos
        };
        std::str::from_utf8(&self.data[start..end])
            .map(|s| s.trim_end_matches('\r'))
            .map_err(|_| self.err("a line that is not text (UTF-8)"))
    }

    /// Skip to the start of the next line.
    pub fn next_line(&mut self) {
        while self.pos < self.data.len() && self.data[self.pos] != b'\n' {
            self.pos += 1;
        }
        if self.pos < self.data.len() {
            self.pos += 1;
        }
    }

    /// Expect the next token to be `word` (a section end marker, say).
    pub fn expect(&mut self, word: &str) -> Result<(), IoError> {
        let t = self.token(word)?;
        if t != word {
            return Err(self.err(format!("expected `{word}`, found `{t}`")));
        }
        Ok(())
    }

    fn bytes(&mut self, n: usize, what: &str) -> Result<&'a [u8], IoError> {
        if self.pos + n > self.data.len() {
            return Err(self.err(format!(
                "unexpected end of file, expected {what} (truncated file?)"
            )));
        }
        let b = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(b)
    }

    /// A size (MSH `size_t`): binary of `size_t` bytes, or an ASCII integer.
    pub fn size(&mut self, what: &str) -> Result<u64, IoError> {
        if !self.binary {
            return self.parse(what);
        }
        let n = self.size_t;
        let b = self.bytes(n, what)?;
        Ok(match n {
            4 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64,
            _ => u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        })
    }

    /// A 32-bit integer: binary little-endian or ASCII.
    pub fn int(&mut self, what: &str) -> Result<i32, IoError> {
        if !self.binary {
            return self.parse(what);
        }
        let b = self.bytes(4, what)?;
        Ok(i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// A double: binary little-endian or ASCII.
    pub fn real(&mut self, what: &str) -> Result<f64, IoError> {
        if !self.binary {
            return self.parse(what);
        }
        let b = self.bytes(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }

    /// A count that must fit memory sensibly: refuse counts above `limit` (a corrupt or
    /// hostile header must not make the reader allocate without bound).
    pub fn count(&mut self, what: &str, limit: u64) -> Result<usize, IoError> {
        let n = self.size(what)?;
        if n > limit {
            return Err(self.err(format!("{what} {n} is larger than the file can hold")));
        }
        Ok(n as usize)
    }

    /// Bytes left after the current position.
    pub fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    /// How many of `n` announced records, each taking at least `min_bytes` in the file, the
    /// bytes left can hold: the capacity to reserve for them. A header may claim anything;
    /// memory is committed only for what the file could really contain.
    pub fn capacity_for(&self, n: usize, min_bytes: usize) -> usize {
        n.min(self.remaining() / min_bytes.max(1))
    }

    /// Move to the first line starting with `marker` at or after the current position.
    /// Returns false if there is none.
    pub fn seek_line(&mut self, marker: &str) -> bool {
        let m = marker.as_bytes();
        let mut p = self.pos;
        loop {
            if self.data[p.min(self.data.len())..].starts_with(m) {
                self.pos = p;
                return true;
            }
            match self.data[p.min(self.data.len())..]
                .iter()
                .position(|&b| b == b'\n')
            {
                Some(k) => p += k + 1,
                None => return false,
            }
        }
    }
}
