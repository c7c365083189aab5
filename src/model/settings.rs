//! Choosing and configuring a model: the model kinds and the YAML settings every kind reads its part of.
//!
//! ```yaml
//! rigid:
//!   icp: { voxel: 0.4, max_correspondence: 0.8 }
//! ```
//! Every key is optional (defaults fill the rest); unknown keys are errors, so a typo is not silently ignored.

use std::path::Path;

use super::neuralpci::{neuralpci, NeuralPciConfig};
use super::neurogauss::{neurogauss, NeuroGaussConfig};
use super::{ModelError, NearestSweep, RigidConfig, RigidEgoMotion, SceneModel};

/// The models `eval`, `bag` and the node can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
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
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Nearest => "nearest",
            ModelKind::Rigid => "rigid",
            ModelKind::Neuralpci => "neuralpci",
            ModelKind::Neurogauss => "neurogauss",
        }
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
    /// Reads settings from a YAML file: either a ROS 2 params file (the node's `config/*.yaml`; its
    /// `model_settings.*` parameters are used) or a bare `ModelSettings` map.
    pub fn from_yaml_file(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ModelError::Config(format!("cannot read {}: {e}", path.display())))?;
        if text.contains("ros__parameters") {
            let params = crate::pipeline::Parameters::from_params_yaml(&text, "/lidar_upsampler")
                .map_err(|e| ModelError::Config(format!("{}: {e}", path.display())))?;
            let config = crate::pipeline::UpsamplerConfig::from_parameters(&Default::default(), &params)
                .map_err(|e| ModelError::Config(format!("{}: {e}", path.display())))?;
            return Ok(config.model.settings);
        }
        let settings: Self =
            serde_yaml::from_str(&text).map_err(|e| ModelError::Config(format!("{}: {e}", path.display())))?;
        settings.validate().map_err(|e| ModelError::Config(format!("{}: {e}", path.display())))?;
        Ok(settings)
    }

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
    use crate::model::fit::Assembly;

    #[test]
    fn yaml_settings_override_defaults_and_reject_typos() {
        let s: ModelSettings = serde_yaml::from_str("rigid:\n  icp:\n    voxel: 0.25\n").unwrap();
        assert_eq!(s.rigid.icp.voxel, 0.25);
        assert_eq!(s.rigid.icp.max_iterations, RigidConfig::default().icp.max_iterations);
        assert!(serde_yaml::from_str::<ModelSettings>("rigid:\n  icp:\n    voxle: 0.25\n").is_err());
    }

    #[test]
    fn the_dhb_settings_file_follows_points_through_the_window() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/dhb.yaml");
        let s = ModelSettings::from_yaml_file(&path).unwrap();
        for fit in [s.neurogauss.fit, s.neuralpci.fit] {
            assert_eq!((fit.assembly, fit.iterations, fit.losses.emd_weight), (Assembly::Trajectory, 300, 50.0));
        }
        assert_eq!((s.neurogauss.gaussians, s.neuralpci.width), (64, 128));
    }
}
