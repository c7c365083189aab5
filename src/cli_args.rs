//! Command-line parsing of the engine's own types, on the door side: the engine itself does not depend on clap.

use clap::builder::{PossibleValuesParser, TypedValueParser};

use crate::model::ModelKind;

/// `--model`: one of the model names, each listed in `--help`.
pub fn model_kind() -> impl TypedValueParser<Value = ModelKind> {
    PossibleValuesParser::new(ModelKind::ALL.map(ModelKind::name)).map(|name| name.parse().expect("a listed name"))
}
