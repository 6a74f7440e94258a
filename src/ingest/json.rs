//! A small allocation-free scanner that pulls chosen numeric fields out of a JSON
//! message (`{"p_rad_s": 0.01, "imu": {"gyro": {"x": ...}}}`).
//!
//! Flight records carry millions of small JSON messages; decoding each into a
//! generic value tree costs more than the rest of ingest together.  The scanner
//! walks the bytes once, follows nested objects by key, skips arrays and other
//! values, and reports for each wanted dotted path either its number, that it is
//! absent, or why it is not a usable number.  Anything that is not well-formed
//! JSON is an error; it never panics on any input.

/// What a wanted field turned out to be.
#[derive(Debug, Clone, PartialEq)]
pub enum Field {
    Absent,
    Number(f64),
    /// Present but not a finite number (string, bool, null, NaN, Infinity): the raw text.
    NotNumber(String),
}

/// Why a message is not the JSON object the scanner reads.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JsonError {
    #[error("trailing characters after the JSON object at byte {at}")]
    Trailing { at: usize },
    #[error("expected `{expected}` at byte {at}")]
    Expected { expected: &'static str, at: usize },
    #[error("unterminated string")]
    Unterminated,
    #[error("JSON nested too deeply")]
    TooDeep,
    #[error("missing value at byte {at}")]
    Missing { at: usize },
    #[error("invalid UTF-8 at byte {at}")]
    Utf8 { at: usize },
    #[error("invalid value `{text}` at byte {at}")]
    Invalid { text: String, at: usize },
    #[error("unexpected end of message")]
    End,
}

/// Scan `bytes` (one JSON object) for `paths` (each a list of keys); fills `out`
/// (same length as `paths`).
pub fn extract(bytes: &[u8], paths: &[Vec<String>], out: &mut [Field]) -> Result<(), JsonError> {
    for f in out.iter_mut() {
        *f = Field::Absent;
    }
    let mut s = Scanner { b: bytes, i: 0 };
    s.ws();
    let mut stack: Vec<&[u8]> = Vec::with_capacity(4);
    s.object(&mut stack, paths, out, 0)?;
    s.ws();
    if s.i != s.b.len() {
        return Err(JsonError::Trailing { at: s.i });
    }
    Ok(())
}

const MAX_DEPTH: usize = 64;

struct Scanner<'a> {
    b: &'a [u8],
    i: usize,
}

impl<'a> Scanner<'a> {
    fn ws(&mut self) {
        while self.i < self.b.len() && matches!(self.b[self.i], b' ' | b'\t' | b'\n' | b'\r') {
            self.i += 1;
        }
    }

    fn peek(&self) -> Option<u8> {
        self.b.get(self.i).copied()
    }

    fn expect(&mut self, c: u8, expected: &'static str) -> Result<(), JsonError> {
        if self.peek() == Some(c) {
            self.i += 1;
            Ok(())
        } else {
            Err(JsonError::Expected { expected, at: self.i })
        }
    }

    /// A string; returns its raw bytes (escapes left in place).
    fn string(&mut self) -> Result<&'a [u8], JsonError> {
        self.expect(b'"', "\"")?;
        let start = self.i;
        while let Some(c) = self.peek() {
            match c {
                b'"' => {
                    let raw = &self.b[start..self.i];
                    self.i += 1;
                    return Ok(raw);
                }
                b'\\' => self.i += 2,
                _ => self.i += 1,
            }
        }
        Err(JsonError::Unterminated)
    }

    fn object(
        &mut self,
        stack: &mut Vec<&'a [u8]>,
        paths: &[Vec<String>],
        out: &mut [Field],
        depth: usize,
    ) -> Result<(), JsonError> {
        if depth > MAX_DEPTH {
            return Err(JsonError::TooDeep);
        }
        self.expect(b'{', "{")?;
        self.ws();
        if self.peek() == Some(b'}') {
            self.i += 1;
            return Ok(());
        }
        loop {
            self.ws();
            let key = self.string()?;
            self.ws();
            self.expect(b':', ":")?;
            self.ws();
            stack.push(key);
            self.value(stack, paths, out, depth + 1)?;
            stack.pop();
            self.ws();
            match self.peek() {
                Some(b',') => self.i += 1,
                Some(b'}') => {
                    self.i += 1;
                    return Ok(());
                }
                _ => return Err(JsonError::Expected { expected: ",` or `}", at: self.i }),
            }
        }
    }

    /// Index of the wanted path equal to the current key stack, if any.
    fn wanted(stack: &[&[u8]], paths: &[Vec<String>]) -> Option<usize> {
        paths.iter().position(|p| p.len() == stack.len() && p.iter().zip(stack).all(|(a, b)| a.as_bytes() == *b))
    }

    fn is_prefix(stack: &[&[u8]], paths: &[Vec<String>]) -> bool {
        paths.iter().any(|p| p.len() > stack.len() && p.iter().zip(stack).all(|(a, b)| a.as_bytes() == *b))
    }

    fn value(
        &mut self,
        stack: &mut Vec<&'a [u8]>,
        paths: &[Vec<String>],
        out: &mut [Field],
        depth: usize,
    ) -> Result<(), JsonError> {
        let want = Self::wanted(stack, paths);
        match self.peek() {
            Some(b'{') => {
                if let Some(k) = want {
                    out[k] = Field::NotNumber("an object".into());
                }
                if Self::is_prefix(stack, paths) { self.object(stack, paths, out, depth) } else { self.skip(depth) }
            }
            Some(b'[') => {
                if let Some(k) = want {
                    out[k] = Field::NotNumber("an array".into());
                }
                self.skip(depth)
            }
            Some(b'"') => {
                let s = self.string()?;
                if let Some(k) = want {
                    out[k] = Field::NotNumber(format!("\"{}\"", String::from_utf8_lossy(s)));
                }
                Ok(())
            }
            Some(_) => {
                let start = self.i;
                while let Some(c) = self.peek() {
                    if matches!(c, b',' | b'}' | b']' | b' ' | b'\t' | b'\n' | b'\r') {
                        break;
                    }
                    self.i += 1;
                }
                let tok = &self.b[start..self.i];
                if tok.is_empty() {
                    return Err(JsonError::Missing { at: start });
                }
                let text = std::str::from_utf8(tok).map_err(|_| JsonError::Utf8 { at: start })?;
                let parsed = match text {
                    "true" | "false" | "null" => None,
                    // Python's json module writes these; they are not numbers a sensor gives.
                    "NaN" | "Infinity" | "-Infinity" => None,
                    _ => match text.parse::<f64>() {
                        Ok(v) if is_json_number(tok) => Some(v),
                        _ => return Err(JsonError::Invalid { text: text.to_string(), at: start }),
                    },
                };
                if let Some(k) = want {
                    out[k] = match parsed {
                        Some(v) if v.is_finite() => Field::Number(v),
                        _ => Field::NotNumber(text.to_string()),
                    };
                }
                Ok(())
            }
            None => Err(JsonError::End),
        }
    }

    /// Skip any value (used for arrays and objects nobody asked for).
    fn skip(&mut self, depth: usize) -> Result<(), JsonError> {
        if depth > MAX_DEPTH {
            return Err(JsonError::TooDeep);
        }
        match self.peek() {
            Some(b'{') => {
                let mut dummy = Vec::new();
                self.object(&mut dummy, &[], &mut [], depth + 1)
            }
            Some(b'[') => {
                self.i += 1;
                self.ws();
                if self.peek() == Some(b']') {
                    self.i += 1;
                    return Ok(());
                }
                loop {
                    self.ws();
                    self.skip(depth + 1)?;
                    self.ws();
                    match self.peek() {
                        Some(b',') => self.i += 1,
                        Some(b']') => {
                            self.i += 1;
                            return Ok(());
                        }
                        _ => return Err(JsonError::Expected { expected: ",` or `]", at: self.i }),
                    }
                }
            }
            _ => {
                let mut dummy = Vec::new();
                self.value(&mut dummy, &[], &mut [], depth)
            }
        }
    }
}

/// JSON's number grammar (Rust's float parser also takes `inf`, `1.`, `+1`).
fn is_json_number(tok: &[u8]) -> bool {
    let mut i = 0;
    if tok.get(i) == Some(&b'-') {
        i += 1;
    }
    let int_start = i;
    while tok.get(i).is_some_and(u8::is_ascii_digit) {
        i += 1;
    }
    if i == int_start || (tok[int_start] == b'0' && i - int_start > 1) {
        return false;
    }
    if tok.get(i) == Some(&b'.') {
        i += 1;
        let s = i;
        while tok.get(i).is_some_and(u8::is_ascii_digit) {
            i += 1;
        }
        if i == s {
            return false;
        }
    }
    if matches!(tok.get(i), Some(b'e' | b'E')) {
        i += 1;
        if matches!(tok.get(i), Some(b'+' | b'-')) {
            i += 1;
        }
        let s = i;
        while tok.get(i).is_some_and(u8::is_ascii_digit) {
            i += 1;
        }
        if i == s {
            return false;
        }
    }
    i == tok.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn paths(p: &[&str]) -> Vec<Vec<String>> {
        p.iter().map(|s| s.split('.').map(str::to_string).collect()).collect()
    }

    #[test]
    fn flat_and_nested_fields() {
        let msg =
            br#"{"p_rad_s": 0.5, "x": [1, {"y": 2}], "imu": {"gyro": {"x": -1.5e-3}}, "s": "a\"b", "q_rad_s": 2}"#;
        let p = paths(&["p_rad_s", "imu.gyro.x", "q_rad_s", "r_rad_s", "s"]);
        let mut out = vec![Field::Absent; p.len()];
        extract(msg, &p, &mut out).unwrap();
        assert_eq!(out[0], Field::Number(0.5));
        assert_eq!(out[1], Field::Number(-1.5e-3));
        assert_eq!(out[2], Field::Number(2.0));
        assert_eq!(out[3], Field::Absent);
        assert!(matches!(out[4], Field::NotNumber(_)));
    }

    #[test]
    fn non_finite_and_garbage() {
        let p = paths(&["a"]);
        let mut out = vec![Field::Absent];
        extract(br#"{"a": NaN}"#, &p, &mut out).unwrap();
        assert_eq!(out[0], Field::NotNumber("NaN".into()));
        extract(br#"{"a": null}"#, &p, &mut out).unwrap();
        assert_eq!(out[0], Field::NotNumber("null".into()));
        for bad in [&br#"{"a": 1"#[..], br#"{"a" 1}"#, br#"{"a": 01}"#, br#"{"a": inf}"#, b"", b"[1]", br#"{"a": 1} x"#]
        {
            assert!(extract(bad, &p, &mut out).is_err(), "{}", String::from_utf8_lossy(bad));
        }
    }

    proptest! {
        #[test]
        fn agrees_with_serde_json(values in proptest::collection::btree_map("[a-z_]{1,8}", -1e6f64..1e6, 1..8)) {
            let text = serde_json::to_string(&values).unwrap();
            let keys: Vec<&String> = values.keys().collect();
            let p: Vec<Vec<String>> = keys.iter().map(|k| vec![(*k).clone()]).collect();
            let mut out = vec![Field::Absent; p.len()];
            extract(text.as_bytes(), &p, &mut out).unwrap();
            for (k, f) in keys.iter().zip(&out) {
                prop_assert_eq!(f, &Field::Number(values[*k]));
            }
        }

        #[test]
        fn never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..64)) {
            let p = paths(&["a", "b.c"]);
            let mut out = vec![Field::Absent; 2];
            let _ = extract(&bytes, &p, &mut out);
        }
    }
}
