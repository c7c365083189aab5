//! Choosing and configuring a model: the model kinds and the YAML settings every kind reads its part of.
//!
//! ```yaml
//! rigid:
//!   icp: { voxel: 0.4, max_correspondence: 0.8 }
//! ```
//! Every key is optional (defaults fill the rest); unknown keys are errors, so a typo is not silently ignored.
//! Reading them from a file is the doors' business (`params_file`).

use super::neuralpci::{neuralpci, NeuralPciConfig};
use super::neurogauss::{neurogauss, NeuroGaussConfig};
use super::{NearestSweep, RigidConfig, RigidEgoMotion, SceneModel};

/// The models `eval`, `bag` and the node can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// Copy the nearest real sweep.
    Nearest,
    /// Rigid ego-motion: ICP between sweeps, SE(3) interpolation.
    Rigid,
    /// NeuralPCI: the 4D neural field alone.
    Neuralpci,
    /// NeuroGauss4D-PCI: the 4D neural field fused with a Gaussian deformation field.
    Neurogauss,
}

impl ModelKind {
    pub const ALL: [ModelKind; 4] = [ModelKind::Nearest, ModelKind::Rigid, ModelKind::Neuralpci, ModelKind::Neurogauss];
    /// The names of [`Self::ALL`], in that order.
    pub const NAMES: [&'static str; 4] = ["nearest", "rigid", "neuralpci", "neurogauss"];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A model by its name (`nearest`, `rigid`, `neuralpci`, `neurogauss`; any case).
impl std::str::FromStr for ModelKind {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| format!("'{name}' is not one of {}", Self::NAMES.join(", ")))
    }
}

/// Settings of every model kind.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelSettings {
    pub rigid: RigidConfig,
    pub neuralpci: NeuralPciConfig,
    pub neurogauss: NeuroGaussConfig,
}

impl ModelSettings {
    /// A fresh, unfitted model of the given kind.
    /// The same model at `scale`× the compute: learned models fit `scale`× the iterations from a fresh network
    /// (no warm start, no early stop); the rigid baseline runs `scale`× the ICP iterations.
    pub fn scaled_compute(&self, scale: usize) -> Self {
        let mut out = self.clone();
        for fit in [&mut out.neuralpci.fit, &mut out.neurogauss.fit] {
            fit.iterations *= scale;
            fit.warm_start = false;
            fit.patience = 0;
        }
        out.rigid.icp.max_iterations *= scale;
        out.rigid.icp.coarse_iterations *= scale;
        out
    }

    pub fn build(&self, kind: ModelKind) -> Box<dyn SceneModel> {
        match kind {
            ModelKind::Nearest => Box::new(NearestSweep::new()),
            ModelKind::Rigid => Box::new(RigidEgoMotion::new(self.rigid.clone())),
            ModelKind::Neuralpci => Box::new(neuralpci(self.neuralpci)),
            ModelKind::Neurogauss => Box::new(neurogauss(self.neurogauss)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_kinds_by_name() {
        for (i, kind) in ModelKind::ALL.into_iter().enumerate() {
            assert_eq!(kind.name().to_uppercase().parse::<ModelKind>(), Ok(kind));
            assert_eq!(kind as usize, i, "NAMES is indexed by the variant");
        }
        assert_eq!(
            "magic".parse::<ModelKind>().unwrap_err(),
            "'magic' is not one of nearest, rigid, neuralpci, neurogauss"
        );
    }

    #[test]
    fn yaml_settings_override_defaults_and_reject_typos() {
        let s: ModelSettings = serde_norway::from_str("rigid:\n  icp:\n    voxel: 0.25\n").unwrap();
        assert_eq!(s.rigid.icp.voxel, 0.25);
        assert_eq!(s.rigid.icp.max_iterations, RigidConfig::default().icp.max_iterations);
        assert!(serde_norway::from_str::<ModelSettings>("rigid:\n  icp:\n    voxle: 0.25\n").is_err());
    }
}
