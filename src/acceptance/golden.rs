//! Golden time histories: a compact committed trace of an accepted set's model
//! response to each maneuver (or check-value step), in record units at a low rate,
//! which `uh1h-fit check` compares sample by sample.  Metrics can hold while a
//! response changes shape (a faster rise and a larger overshoot that cost the same
//! RMS); the trace catches that.
//!
//! Format (CSV, our own): `#` comment lines, a header `maneuver,t_s,<channel>...`
//! with the channels' record units in a comment above it, then one row per sample.

use std::fmt::Write as _;

use super::table::CheckRow;

/// Why a golden trace file cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GoldenError {
    #[error("no header line")]
    NoHeader,
    #[error("the header `{0}` is not `maneuver,t_s,<channels>`")]
    Header(String),
    #[error("line {line}: {found} fields, the header has {header}")]
    Fields { line: usize, found: usize, header: usize },
    #[error("line {line}: column {column} is `{text}`, not a finite number")]
    Number { line: usize, column: String, text: String },
    #[error("line {line}: time {t_s} s does not advance")]
    Time { line: usize, t_s: f64 },
}

/// Read and verify a set's golden trace `g` (its path relative to the set's
/// folder, its SHA-256).
pub fn read(set_path: &std::path::Path, g: &super::table::GoldenRef) -> Result<Golden, super::table::AcceptanceError> {
    let path = super::table::set_dir(set_path).join(&g.path);
    let err = |message: String| super::table::AcceptanceError::Golden {
        set: set_path.display().to_string(),
        path: path.display().to_string(),
        message,
    };
    let bytes = std::fs::read(&path).map_err(|e| err(format!("cannot be read: {e}")))?;
    let sha = crate::io::sha256_hex(&bytes);
    if sha != g.sha256 {
        return Err(err(format!("has changed since acceptance (SHA-256 now {sha}, accepted {})", g.sha256)));
    }
    let text = String::from_utf8(bytes).map_err(|_| err("is not UTF-8 text".into()))?;
    Golden::parse(&text).map_err(|e| err(e.to_string()))
}

/// Traces of every maneuver of one set.
#[derive(Debug, Clone, PartialEq)]
pub struct Golden {
    /// Channel names (record convention), one column each.
    pub channels: Vec<String>,
    /// Units of the columns, for the reader.
    pub units: Vec<String>,
    /// Per maneuver, in acceptance order.
    pub traces: Vec<GoldenTrace>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct GoldenTrace {
    pub maneuver: String,
    pub t_s: Vec<f64>,
    /// `[channel][sample]`, record units.
    pub values: Vec<Vec<f64>>,
}

impl Golden {
    /// The CSV text; `title` goes in the first comment line.
    pub fn to_csv(&self, title: &str) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# uh1h-fit golden trace: {title}");
        let _ = writeln!(
            s,
            "# units: t_s=s {}",
            self.channels.iter().zip(&self.units).map(|(c, u)| format!("{c}={u}")).collect::<Vec<_>>().join(" ")
        );
        let _ = writeln!(s, "maneuver,t_s,{}", self.channels.join(","));
        for tr in &self.traces {
            for (k, t) in tr.t_s.iter().enumerate() {
                let _ = write!(s, "{},{t:.3}", tr.maneuver);
                for v in &tr.values {
                    let _ = write!(s, ",{:.6e}", v[k]);
                }
                s.push('\n');
            }
        }
        s
    }

    /// Read the CSV text of [`Self::to_csv`].
    pub fn parse(text: &str) -> Result<Self, GoldenError> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let mut units = Vec::new();
        let header = loop {
            let Some((_, line)) = lines.next() else { return Err(GoldenError::NoHeader) };
            if let Some(rest) = line.strip_prefix("# units:") {
                units =
                    rest.split_whitespace().skip(1).map(|kv| kv.split('=').nth(1).unwrap_or("").to_string()).collect();
            } else if !line.starts_with('#') {
                break line;
            }
        };
        let cols: Vec<&str> = header.split(',').collect();
        if cols.len() < 3 || cols[0] != "maneuver" || cols[1] != "t_s" {
            return Err(GoldenError::Header(header.to_string()));
        }
        let channels: Vec<String> = cols[2..].iter().map(|c| c.to_string()).collect();
        units.resize(channels.len(), String::new());
        let mut traces: Vec<GoldenTrace> = Vec::new();
        for (i, line) in lines {
            if line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != cols.len() {
                return Err(GoldenError::Fields { line: i + 1, found: fields.len(), header: cols.len() });
            }
            let num = |k: usize| -> Result<f64, GoldenError> {
                fields[k].trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| GoldenError::Number {
                    line: i + 1,
                    column: cols[k].to_string(),
                    text: fields[k].to_string(),
                })
            };
            let t = num(1)?;
            if traces.last().is_none_or(|tr| tr.maneuver != fields[0]) {
                traces.push(GoldenTrace {
                    maneuver: fields[0].to_string(),
                    t_s: Vec::new(),
                    values: vec![Vec::new(); channels.len()],
                });
            }
            let Some(tr) = traces.last_mut() else { continue };
            if tr.t_s.last().is_some_and(|&last| t <= last) {
                return Err(GoldenError::Time { line: i + 1, t_s: t });
            }
            tr.t_s.push(t);
            for c in 0..channels.len() {
                tr.values[c].push(num(c + 2)?);
            }
        }
        Ok(Self { channels, units, traces })
    }

    pub fn trace(&self, maneuver: &str) -> Option<&GoldenTrace> {
        self.traces.iter().find(|t| t.maneuver == maneuver)
    }
}

/// Compare the model's response now with the accepted trace: per maneuver and
/// channel, the largest deviation against `fraction` of the accepted trace's
/// peak-to-peak excursion (plus the trace's printing precision).
pub fn compare(accepted: &Golden, now: &Golden, fraction: f64) -> Vec<CheckRow> {
    let mut rows = Vec::new();
    // What is flown now must all be in the accepted trace: a trace cut down by
    // hand (and its hash updated) must not check less than it did.
    for tr in &now.traces {
        if accepted.trace(&tr.maneuver).is_none() {
            rows.push(CheckRow::missing(&tr.maneuver, "trace", "flown now but not in the accepted golden trace"));
        }
    }
    for name in now.channels.iter().filter(|c| !accepted.channels.contains(c)) {
        rows.push(CheckRow::missing(
            "-",
            "trace",
            &format!("channel {name} flown now but not in the accepted golden trace"),
        ));
    }
    for tr in &accepted.traces {
        let Some(cur) = now.trace(&tr.maneuver) else {
            rows.push(CheckRow::missing(&tr.maneuver, "trace", "no response now (not flown)"));
            continue;
        };
        for (c, name) in accepted.channels.iter().enumerate() {
            let g = &tr.values[c];
            let Some(nc) = now.channels.iter().position(|n| n == name) else {
                rows.push(CheckRow::missing(&tr.maneuver, "trace", &format!("channel {name} not flown now")));
                continue;
            };
            let v = &cur.values[nc];
            let finite = || g.iter().copied().filter(|x| x.is_finite());
            let lo = finite().fold(f64::INFINITY, f64::min);
            let hi = finite().fold(f64::NEG_INFINITY, f64::max);
            let span = if hi >= lo { hi - lo } else { 0.0 };
            let magnitude = finite().fold(0.0f64, |a, x| a.max(x.abs()));
            let allowed = fraction * span + 1e-6 * magnitude + 1e-9;
            let (dev, at) = if v.len() != g.len() {
                (f64::INFINITY, f64::NAN)
            } else {
                g.iter()
                    .zip(v)
                    .zip(&tr.t_s)
                    .filter(|((a, _), _)| a.is_finite())
                    .map(|((a, b), t)| ((a - b).abs(), *t))
                    .map(|(d, t)| if d.is_nan() { (f64::INFINITY, t) } else { (d, t) })
                    .fold((0.0, f64::NAN), |acc, x| if x.0 > acc.0 { x } else { acc })
            };
            rows.push(CheckRow {
                maneuver: tr.maneuver.clone(),
                channel: name.clone(),
                quantity: "trace".into(),
                accepted: span,
                now: dev,
                limit: allowed,
                tolerance: format!("max |dev| <= {:.1}% of the accepted excursion", 100.0 * fraction),
                pass: dev <= allowed,
                detail: if v.len() != g.len() {
                    format!("{} samples now, {} accepted", v.len(), g.len())
                } else if at.is_finite() {
                    format!("worst at t = {at:.1} s")
                } else {
                    String::new()
                },
            });
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Golden {
        Golden {
            channels: vec!["p".into(), "q".into()],
            units: vec!["deg/s".into(), "deg/s".into()],
            traces: vec![
                GoldenTrace {
                    maneuver: "a".into(),
                    t_s: vec![0.0, 0.1, 0.2],
                    values: vec![vec![0.0, 1.0, 2.0], vec![-1.0, 0.5, 1e-7]],
                },
                GoldenTrace { maneuver: "b".into(), t_s: vec![5.0, 5.1], values: vec![vec![3.0, 4.0], vec![0.0, 0.0]] },
            ],
        }
    }

    #[test]
    fn csv_round_trip_keeps_seven_digits() {
        let g = sample();
        let back = Golden::parse(&g.to_csv("test")).unwrap();
        assert_eq!(back.channels, g.channels);
        assert_eq!(back.units, g.units);
        assert_eq!(back.traces.len(), 2);
        for (a, b) in g.traces.iter().zip(&back.traces) {
            for (x, y) in a.values.iter().flatten().zip(b.values.iter().flatten()) {
                assert!((x - y).abs() <= 1e-6 * x.abs().max(1e-30));
            }
        }
        assert!(compare(&g, &back, 0.01).iter().all(|r| r.pass));
    }

    #[test]
    fn a_changed_response_fails_and_a_bad_file_is_named() {
        let g = sample();
        let mut now = g.clone();
        now.traces[0].values[0][2] = 2.1; // 5 % of the excursion of 2
        let rows = compare(&g, &now, 0.01);
        let bad: Vec<_> = rows.iter().filter(|r| !r.pass).collect();
        assert_eq!(bad.len(), 1);
        assert_eq!((bad[0].maneuver.as_str(), bad[0].channel.as_str()), ("a", "p"));
        let err = Golden::parse("maneuver,t_s,p\na,0.0,x\n").unwrap_err();
        assert_eq!(err, GoldenError::Number { line: 2, column: "p".into(), text: "x".into() });
        assert!(err.to_string().contains("line 2") && err.to_string().contains("not a finite number"), "{err}");
        let err = Golden::parse("maneuver,t_s,p\na,0.0,nan\n").unwrap_err();
        assert!(err.to_string().contains("not a finite number"), "{err}");
        // A trace cut down (a maneuver or a channel removed) fails against what is flown.
        let mut cut = g.clone();
        cut.traces.pop();
        assert!(compare(&cut, &g, 0.01).iter().any(|r| !r.pass && r.maneuver == "b"));
        let mut narrow = g.clone();
        narrow.channels.pop();
        narrow.units.pop();
        for t in &mut narrow.traces {
            t.values.pop();
        }
        assert!(compare(&narrow, &g, 0.01).iter().any(|r| !r.pass && r.detail.contains("channel q")));
        let err = Golden::parse("maneuver,t_s,p\na,0.1,1\na,0.1,2\n").unwrap_err();
        assert!(matches!(err, GoldenError::Time { line: 3, .. }), "{err}");
    }
}
