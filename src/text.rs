//! Numbers as tables and summaries print them: one formatting for the report,
//! the command line's summaries and the searches' lines, so that a value reads
//! the same wherever it is shown.

/// Five significant digits for tables: plain decimals in a readable range, else exponent.
pub fn sig(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-3..1e5).contains(&a) {
        let digits = (4 - a.log10().floor() as i32).clamp(0, 7) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

/// `s` with its first letter upper-case: a line written to follow a label
/// (`note: every ...`) as a sentence of its own.
pub fn capitalised(s: &str) -> String {
    let mut chars = s.chars();
    match chars.next() {
        Some(first) => first.to_uppercase().chain(chars).collect(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capitalised_takes_the_first_letter_alone() {
        assert_eq!(capitalised("every intensity"), "Every intensity");
        assert_eq!(capitalised("σ_u below"), "Σ_u below");
        assert_eq!(capitalised("Already"), "Already");
        assert_eq!(capitalised(""), "");
    }

    #[test]
    fn significant_digits() {
        assert_eq!(sig(17.50469), "17.505");
        assert_eq!(sig(0.0334412), "0.033441");
        assert_eq!(sig(9.09e-5), "9.090e-5");
        assert_eq!(sig(-0.47174), "-0.47174");
        assert_eq!(sig(1.4663e8), "1.466e8");
        assert_eq!(sig(0.0), "0");
        assert_eq!(sig(f64::NAN), "-");
    }
}
