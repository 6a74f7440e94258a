//! The `linearize` verb: the TM-73254 model at a set and a flight condition,
//! trimmed and linearised into a model file's form (the file's parameters set
//! to the nonlinear model's derivatives), or into a full linear model of its
//! own; the file written for a derivative model's fit to start from, whose
//! report then sets the identified derivatives beside these.

use std::path::PathBuf;
use std::sync::Arc;

use super::VerbError;
use super::simulate::{ConditionChoice, ModelChoice};
use crate::io::write_atomic;
use crate::linear::linearize::{Linearization, full_model, linearize_into};
use crate::linear::{LinearModel, LinearSet, ModelFile};
use crate::record::channels::{Channel, FT_S_PER_KT};
use crate::tm73254::Tm73254;

/// A linearisation as the command line asks for it.
#[derive(Debug, Clone)]
pub struct LinearizeRequest {
    pub model: ModelChoice,
    pub condition: ConditionChoice,
    /// The model file whose form is filled (`None`: the full linear model).
    pub template: Option<PathBuf>,
    /// Where the file goes (default `fits/models/<template or set>-<condition>.toml`).
    pub out: Option<PathBuf>,
    pub fits_dir: PathBuf,
    /// The full model's outputs (record channels).
    pub outputs: Vec<Channel>,
    /// Write the file.
    pub write: bool,
}

/// A finished linearisation.
#[derive(Debug)]
pub struct LinearizeRun {
    pub out: PathBuf,
    pub text: String,
    /// A template's filling (`None` for the full model).
    pub filled: Option<Linearization>,
    pub written: bool,
}

/// Run the linearisation `req` asks for.
pub fn run(req: &LinearizeRequest) -> Result<LinearizeRun, VerbError> {
    let coeffs = req.model.coefficients()?;
    let request = req.condition.request()?;
    let kt = request.airspeed_ft_s / FT_S_PER_KT;
    let set = coeffs.at_airspeed(kt)?;
    let model = Tm73254 { density_altitude_ft: req.model.density_altitude_ft, accelerometer_in: None };
    let from = coeffs.origin().to_string();
    let cond = crate::review::plain_of(&req.condition.condition);
    let set_stem = req.model.coeffs.as_ref().map_or("tm73254-baseline".to_string(), |p| super::stem(p));
    let (text, filled, default_name) = match &req.template {
        Some(path) => {
            let file = Arc::new(ModelFile::load(path)?);
            let lm = LinearModel::new(file.clone());
            let rho =
                crate::linear::isa_density_kg_m3(req.model.density_altitude_ft * crate::record::channels::M_PER_FT);
            let lm = LinearModel {
                conditions: vec![crate::linear::ConditionConstants::of(kt, request.airspeed_ft_s, rho, 0.0, 0.0)],
                ..lm
            };
            let slots = lm.slots(&LinearSet::of(file.clone()), kt);
            let date = crate::io::utc_now_rfc3339();
            let l = linearize_into(&file, &model, &set, kt, &request, &slots, &from, &date)
                .map_err(|e| VerbError::Request(e.to_string()))?;
            (l.text.clone(), Some(l), format!("{}-{cond}-{set_stem}", super::stem(path)))
        }
        None => {
            let outputs = if req.outputs.is_empty() {
                vec![Channel::P, Channel::Q, Channel::R, Channel::Phi, Channel::Theta, Channel::Az]
            } else {
                req.outputs.clone()
            };
            let name = format!("{set_stem}-{cond}-linear");
            let text = full_model(&model, &set, kt, &request, &outputs, &name, &from)
                .map_err(|e| VerbError::Request(e.to_string()))?;
            (text, None, name)
        }
    };
    // (the file must read back as a model file)
    let out = req.out.clone().unwrap_or_else(|| req.fits_dir.join("models").join(format!("{default_name}.toml")));
    ModelFile::from_toml_str(&text, &out.display().to_string())?;
    if req.write {
        write_atomic(&out, text.as_bytes())?;
    }
    Ok(LinearizeRun { out, text, filled, written: req.write })
}
