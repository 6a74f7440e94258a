//! Writing a coefficient set back to TOML, keeping the comments and layout of the
//! text it was read from.

use super::{CoeffError, Coefficients, EXTRA_TABLES};

/// The largest document position of a table in `t` (or in it).
fn max_position(t: &toml_edit::Table) -> isize {
    let mut m = t.position().unwrap_or(0);
    for (_, item) in t.iter() {
        match item {
            toml_edit::Item::Table(sub) => m = m.max(max_position(sub)),
            toml_edit::Item::ArrayOfTables(a) => {
                for sub in a.iter() {
                    m = m.max(max_position(sub));
                }
            }
            _ => {}
        }
    }
    m
}

/// Give `t` and its tables consecutive document positions from `next`.
fn renumber(t: &mut toml_edit::Table, next: &mut isize) {
    t.set_position(Some(*next));
    *next += 1;
    for (_, item) in t.iter_mut() {
        match item {
            toml_edit::Item::Table(sub) => renumber(sub, next),
            toml_edit::Item::ArrayOfTables(a) => {
                for sub in a.iter_mut() {
                    renumber(sub, next);
                }
            }
            _ => {}
        }
    }
}

/// Write the small tables two or more levels down an extra table
/// (`[provenance.estimates]` entries, `[acceptance.metrics.<maneuver>]` channel
/// tables) inline, one line each, so a set with hundreds of them stays readable.
fn inline_leaf_tables(table: &mut toml_edit::Table, depth: usize) {
    for (mut key, item) in table.iter_mut() {
        let Some(sub) = item.as_table_mut() else { continue };
        let leaf = sub.iter().all(|(_, v)| v.is_value());
        if leaf && depth >= 1 {
            key.leaf_decor_mut().clear();
            let inline = std::mem::take(sub).into_inline_table();
            *item = toml_edit::Item::Value(toml_edit::Value::InlineTable(inline));
        } else {
            inline_leaf_tables(sub, depth + 1);
        }
    }
}

impl Coefficients {
    /// The set as TOML: the text it was read from, with every changed value
    /// replaced and the extra tables (`provenance`, `acceptance`) replaced by
    /// `extras`: an extra table not given is dropped (a fitted set does not inherit
    /// its starting set's acceptance).  Comments and layout of the source are kept.
    pub fn to_toml_string(&self, extras: &[(&str, toml::Table)]) -> Result<String, CoeffError> {
        let malformed = |key: &str, message: String| CoeffError::Malformed {
            key: key.to_string(),
            origin: self.origin.clone(),
            message,
        };
        let mut doc: toml_edit::DocumentMut =
            self.source_text.parse().map_err(|e: toml_edit::TomlError| malformed("", e.to_string()))?;
        let original = Self::from_toml_str(&self.source_text, &self.origin)?;
        for (name, _, new) in self.differences(&original) {
            let mut parts = name.split('.').peekable();
            let mut table: &mut dyn toml_edit::TableLike = doc.as_table_mut();
            let mut leaf = None;
            while let Some(part) = parts.next() {
                if parts.peek().is_none() {
                    leaf = Some(part);
                    break;
                }
                table = table
                    .get_mut(part)
                    .and_then(|item| item.as_table_like_mut())
                    .ok_or_else(|| malformed(name, "table not found while writing".into()))?;
            }
            let leaf = leaf.ok_or_else(|| malformed(name, "empty name".into()))?;
            let quantity = table
                .get_mut(leaf)
                .and_then(|item| item.as_table_like_mut())
                .ok_or_else(|| malformed(name, "entry not found while writing".into()))?;
            let mut formatted = toml_edit::Value::from(new);
            if let Some(old) = quantity.get("value").and_then(|v| v.as_value()) {
                *formatted.decor_mut() = old.decor().clone();
            }
            quantity.insert("value", toml_edit::Item::Value(formatted));
        }
        for name in EXTRA_TABLES {
            if !extras.iter().any(|(n, _)| *n == name) {
                doc.remove(name);
            }
        }
        // The structure as the set holds it.
        doc.remove("structure");
        if let Some(t) = self.structure.to_table() {
            let text = toml::to_string(&toml::Value::Table(t)).map_err(|e| malformed("structure", e.to_string()))?;
            let sub: toml_edit::DocumentMut =
                text.parse().map_err(|e: toml_edit::TomlError| malformed("structure", e.to_string()))?;
            let mut table = sub.as_table().clone();
            inline_leaf_tables(&mut table, 1);
            let mut next = max_position(doc.as_table()) + 1;
            renumber(&mut table, &mut next);
            let mut item = toml_edit::Item::Table(table);
            if let Some(t) = item.as_table_mut() {
                t.set_implicit(false);
            }
            doc.insert("structure", item);
        }
        // The schedules as the set holds them, after the coefficients' tables.
        doc.remove("schedule");
        if !self.schedules.is_empty() {
            let mut array = toml_edit::ArrayOfTables::new();
            let first = max_position(doc.as_table()) + 1;
            for (next, s) in (first..).zip(&self.schedules) {
                let text = toml::to_string(&toml::Value::Table(s.to_table()))
                    .map_err(|e| malformed("schedule", e.to_string()))?;
                let sub: toml_edit::DocumentMut =
                    text.parse().map_err(|e: toml_edit::TomlError| malformed("schedule", e.to_string()))?;
                let mut t = sub.as_table().clone();
                t.set_position(Some(next));
                array.push(t);
            }
            doc.insert("schedule", toml_edit::Item::ArrayOfTables(array));
        }
        for (table_name, table) in extras {
            let text = toml::to_string(&toml::Value::Table(table.clone()))
                .map_err(|e| malformed(table_name, e.to_string()))?;
            let sub: toml_edit::DocumentMut =
                text.parse().map_err(|e: toml_edit::TomlError| malformed(table_name, e.to_string()))?;
            let mut table = sub.as_table().clone();
            inline_leaf_tables(&mut table, 0);
            // After every table already in the document, in the order written.
            let mut next = max_position(doc.as_table()) + 1;
            renumber(&mut table, &mut next);
            let mut item = toml_edit::Item::Table(table);
            if let Some(t) = item.as_table_mut() {
                t.set_implicit(false);
            }
            doc.insert(table_name, item);
        }
        Ok(doc.to_string())
    }
}
