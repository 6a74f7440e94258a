//! The check of the known-good sets as `check --json` prints it.

use schemars::JsonSchema;
use serde::Serialize;

use super::check::{SetCheck, SetStatus};
use super::table::Kind;
use crate::json::Num;

/// One check of a set: a quantity accepted, and what it is now.
#[derive(Debug, Serialize, JsonSchema)]
pub struct CheckRowJson {
    pub maneuver: String,
    pub channel: String,
    pub quantity: String,
    pub accepted: Num,
    pub now: Num,
    pub limit: Num,
    /// The tolerance as the acceptance states it.
    pub tolerance: String,
    pub pass: bool,
    pub detail: String,
}

/// The check of one set.
#[derive(Debug, Serialize, JsonSchema)]
pub struct SetCheckJson {
    pub set: String,
    /// What the set was accepted against (null: not accepted).
    pub kind: Option<Kind>,
    #[schemars(extend("enum" = ["holds", "fails", "not_accepted", "cannot_check"]))]
    pub status: &'static str,
    /// Why a set cannot be checked: the kind of error, and its message.
    pub error_kind: Option<&'static str>,
    pub error: Option<String>,
    pub verdict: String,
    pub notes: Vec<String>,
    pub checks: Vec<CheckRowJson>,
}

/// `check --json`.
#[derive(Debug, Serialize, JsonSchema)]
pub struct CheckJson {
    /// Every accepted set holds (and one at least was accepted).
    pub all_hold: bool,
    pub sets: Vec<SetCheckJson>,
}

impl SetCheck {
    /// The check's view.
    pub fn json(&self) -> SetCheckJson {
        let (status, error_kind, error) = match &self.status {
            SetStatus::Holds => ("holds", None, None),
            SetStatus::Fails => ("fails", None, None),
            SetStatus::NotAccepted => ("not_accepted", None, None),
            SetStatus::CannotCheck { kind, message } => ("cannot_check", Some(*kind), Some(message.clone())),
        };
        SetCheckJson {
            set: self.path.display().to_string(),
            kind: self.kind,
            status,
            error_kind,
            error,
            verdict: self.verdict(),
            notes: self.notes.clone(),
            checks: self
                .rows
                .iter()
                .map(|r| CheckRowJson {
                    maneuver: r.maneuver.clone(),
                    channel: r.channel.clone(),
                    quantity: r.quantity.clone(),
                    accepted: Num(r.accepted),
                    now: Num(r.now),
                    limit: Num(r.limit),
                    tolerance: r.tolerance.clone(),
                    pass: r.pass,
                    detail: r.detail.clone(),
                })
                .collect(),
        }
    }
}
