//! Range checks of every model setting configuration can reach: a value outside its range is refused with its
//! full parameter name (`model_settings.<kind>.<…>`), the value and the allowed range, before any model is built,
//! so that no constructor or sampler meets a zero voxel or an empty layer.
//!
//! The ranges are what the algorithms need (a voxel edge > 0, at least one Gaussian) and generous bounds against
//! typos that would allocate without limit (a 10⁹-wide layer).

use super::baselines::IcpConfig;
use super::blend::MAX_NEIGHBORS;
use super::fit::{EgoMotionConfig, FitConfig};
use super::losses::LossConfig;
use super::moving_points::MovingPointsConfig;
use super::neurogauss::NeuroGaussConfig;
use super::ModelSettings;

/// A setting outside its range.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InvalidSetting {
    /// `model_settings.rigid.icp.voxel`, …
    pub name: String,
    /// `0 must lie in (0, 100]`, …
    pub reason: String,
}

impl std::fmt::Display for InvalidSetting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.name, self.reason)
    }
}

type Checked = Result<(), InvalidSetting>;

fn refuse(name: String, reason: String) -> Checked {
    Err(InvalidSetting { name, reason })
}

/// `lo < v ≤ hi` (`open`) or `lo ≤ v ≤ hi`, finite.
fn real(prefix: &str, name: &str, v: f64, lo: f64, open: bool, hi: f64) -> Checked {
    let above = if open { v > lo } else { v >= lo };
    if v.is_finite() && above && v <= hi {
        return Ok(());
    }
    let bracket = if open { "(" } else { "[" };
    refuse(format!("{prefix}.{name}"), format!("{v} must lie in {bracket}{lo}, {hi}]"))
}

fn count(prefix: &str, name: &str, v: usize, lo: usize, hi: usize) -> Checked {
    if (lo..=hi).contains(&v) {
        return Ok(());
    }
    refuse(format!("{prefix}.{name}"), format!("{v} must lie in {lo}..={hi}"))
}

/// A check written as `validate(what) -> Result<(), String>` whose message already names the setting.
fn named(prefix: &str, result: Result<(), String>) -> Checked {
    result.map_err(|message| match message.split_once(" = ") {
        Some((name, reason)) => InvalidSetting { name: name.to_string(), reason: reason.to_string() },
        None => InvalidSetting { name: prefix.to_string(), reason: message },
    })
}

fn icp(prefix: &str, c: &IcpConfig) -> Checked {
    real(prefix, "voxel", c.voxel as f64, 0.0, true, 100.0)?;
    count(prefix, "normal_neighbors", c.normal_neighbors, 3, 100)?;
    real(prefix, "max_correspondence", c.max_correspondence as f64, 0.0, true, 1000.0)?;
    count(prefix, "coarse_iterations", c.coarse_iterations, 0, 10_000)?;
    count(prefix, "max_iterations", c.max_iterations, 1, 10_000)?;
    real(prefix, "tolerance", c.tolerance, 0.0, true, 1.0)
}

fn losses(prefix: &str, c: &LossConfig) -> Checked {
    real(prefix, "cd_weight", c.cd_weight as f64, 0.0, false, 1e6)?;
    real(prefix, "emd_weight", c.emd_weight as f64, 0.0, false, 1e6)?;
    count(prefix, "emd_every", c.emd_every, 1, 1_000_000)?;
    real(prefix, "smooth_weight", c.smooth_weight as f64, 0.0, false, 1e6)?;
    count(prefix, "smooth_neighbors", c.smooth_neighbors, 1, 256)
}

fn moving_points(prefix: &str, c: &MovingPointsConfig) -> Checked {
    real(prefix, "voxel", c.voxel as f64, 0.0, true, 100.0)?;
    real(prefix, "threshold", c.threshold as f64, 0.0, true, 1000.0)?;
    real(prefix, "range_share", c.range_share as f64, 0.0, false, 1.0)
}

fn ego_motion(prefix: &str, c: &EgoMotionConfig) -> Checked {
    real(prefix, "residual_gate", c.residual_gate as f64, 0.0, false, 100.0)?;
    icp(&format!("{prefix}.icp"), &c.icp)?;
    moving_points(&format!("{prefix}.moving_points"), &c.moving_points)?;
    let ground = format!("{prefix}.ground_rays");
    named(&ground, c.ground_rays.validate(&ground))?;
    let objects = format!("{prefix}.objects");
    named(&objects, c.objects.validate(&objects))?;
    let render = format!("{prefix}.render");
    named(&render, c.render.validate(&render))?;
    if c.render.enabled && c.render.min_range <= 0.0 {
        let message = format!(
            "{render}.min_range = {} must be above 0: a learned sweep renders only its far field",
            c.render.min_range
        );
        named(&render, Err(message))?;
    }
    Ok(())
}

fn fit(prefix: &str, c: &FitConfig) -> Checked {
    count(prefix, "iterations", c.iterations, 0, 1_000_000)?;
    real(prefix, "lr", c.lr as f64, 0.0, true, 10.0)?;
    real(prefix, "weight_decay", c.weight_decay as f64, 0.0, false, 10.0)?;
    count(prefix, "fit_points", c.fit_points, 0, 10_000_000)?;
    real(prefix, "min_improvement", c.min_improvement as f64, 0.0, false, 1.0)?;
    losses(&format!("{prefix}.losses"), &c.losses)?;
    real(prefix, "blend_radius", c.blend_radius as f64, 0.0, true, 1000.0)?;
    count(prefix, "blend_neighbors", c.blend_neighbors, 1, MAX_NEIGHBORS)?;
    real(prefix, "snap_radius", c.snap_radius as f64, 0.0, true, 1000.0)?;
    real(prefix, "predict_voxel", c.predict_voxel as f64, 0.0, false, 100.0)?;
    ego_motion(&format!("{prefix}.ego_motion"), &c.ego_motion)
}

fn neurogauss(prefix: &str, c: &NeuroGaussConfig) -> Checked {
    count(prefix, "width", c.width, 1, 4096)?;
    count(prefix, "field_layers", c.field_layers, 0, 64)?;
    count(prefix, "head_layers", c.head_layers, 0, 64)?;
    count(prefix, "gaussians", c.gaussians, 1, 4096)?;
    count(prefix, "feature_dim", c.feature_dim, 1, 4096)?;
    count(prefix, "cluster_iterations", c.cluster_iterations, 0, 10_000)?;
    real(prefix, "covariance_epsilon", c.covariance_epsilon as f64, 0.0, true, 1000.0)?;
    count(prefix, "rbf_kernels", c.rbf_kernels, 1, 1024)?;
    count(prefix, "graph_neighbors", c.graph_neighbors, 1, 256)?;
    count(prefix, "deform_width", c.deform_width, 1, 4096)?;
    count(prefix, "attention_dim", c.attention_dim, 1, 4096)?;
    count(&format!("{prefix}.outliers"), "neighbors", c.outliers.neighbors, 1, 256)?;
    real(&format!("{prefix}.outliers"), "std_ratio", c.outliers.std_ratio as f64, 0.0, true, 100.0)?;
    fit(&format!("{prefix}.fit"), &c.fit)
}

impl ModelSettings {
    /// Checks every setting (see the module doc); the first one out of range is the error.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let rigid = "model_settings.rigid";
        icp(&format!("{rigid}.icp"), &self.rigid.icp)?;
        real(&format!("{rigid}.blend"), "radius", self.rigid.blend.radius as f64, 0.0, true, 1000.0)?;
        count(&format!("{rigid}.blend"), "neighbors", self.rigid.blend.neighbors, 1, MAX_NEIGHBORS)?;
        let render = format!("{rigid}.render");
        named(&render, self.rigid.render.validate(&render))?;
        let ground = format!("{rigid}.ground_rays");
        named(&ground, self.rigid.ground_rays.validate(&ground))?;
        count("model_settings.neuralpci", "width", self.neuralpci.width, 1, 4096)?;
        fit("model_settings.neuralpci.fit", &self.neuralpci.fit)?;
        neurogauss("model_settings.neurogauss", &self.neurogauss)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid() {
        ModelSettings::default().validate().unwrap();
    }

    #[test]
    fn a_blend_neighbour_count_outside_one_to_four_is_refused() {
        for bad in [0, MAX_NEIGHBORS + 1] {
            let mut s = ModelSettings::default();
            s.rigid.blend.neighbors = bad;
            let e = s.validate().unwrap_err();
            assert_eq!(e.name, "model_settings.rigid.blend.neighbors");
            assert_eq!(e.reason, format!("{bad} must lie in 1..=4"));
            let mut s = ModelSettings::default();
            s.neurogauss.fit.blend_neighbors = bad;
            assert_eq!(s.validate().unwrap_err().name, "model_settings.neurogauss.fit.blend_neighbors");
        }
        let mut s = ModelSettings::default();
        (s.rigid.blend.neighbors, s.neurogauss.fit.blend_neighbors) = (3, MAX_NEIGHBORS);
        s.validate().unwrap();
    }

    #[test]
    fn a_value_out_of_range_is_named_with_its_range() {
        let mut s = ModelSettings::default();
        s.rigid.icp.voxel = 0.0;
        let e = s.validate().unwrap_err();
        assert_eq!((e.name.as_str(), e.reason.as_str()), ("model_settings.rigid.icp.voxel", "0 must lie in (0, 100]"));
        let mut s = ModelSettings::default();
        s.rigid.icp.voxel = f32::NAN;
        assert_eq!(s.validate().unwrap_err().reason, "NaN must lie in (0, 100]");
        let mut s = ModelSettings::default();
        s.neurogauss.gaussians = 0;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "model_settings.neurogauss.gaussians: 0 must lie in 1..=4096"
        );
        let mut s = ModelSettings::default();
        s.neurogauss.fit.ego_motion.ground_rays.cell = 0.05;
        let e = s.validate().unwrap_err();
        assert_eq!(e.name, "model_settings.neurogauss.fit.ego_motion.ground_rays.cell");
        assert_eq!(e.reason, "0.05 must lie in [0.2, 10]");
        let mut s = ModelSettings::default();
        s.neurogauss.fit.ego_motion.objects.voxel = 0.0;
        let e = s.validate().unwrap_err();
        assert_eq!(e.name, "model_settings.neurogauss.fit.ego_motion.objects.voxel");
        assert_eq!(e.reason, "0 must lie in [0.1, 5]");
        let mut s = ModelSettings::default();
        s.rigid.render.column_deg = -1.0;
        assert_eq!(s.validate().unwrap_err().name, "model_settings.rigid.render.column_deg");
        // A learned sweep keeps its points: it renders only its far field.
        let mut s = ModelSettings::default();
        s.neurogauss.fit.ego_motion.render.enabled = true;
        let e = s.validate().unwrap_err();
        assert_eq!(e.name, "model_settings.neurogauss.fit.ego_motion.render.min_range");
        s.neurogauss.fit.ego_motion.render.min_range = 40.0;
        s.validate().unwrap();
    }
}
