//! What happens when a peer sets a parameter while the node runs: refused unless it is live and the whole set
//! still resolves (the reason goes back in the result, the old value stays), else applied to the worker.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use ros2_client::ParameterValue;

use super::parameters;
use super::worker::{Event, Shared};
use crate::pipeline::{Parameters, Schedule, UpsamplerConfig};

/// The parameter callbacks' shared state.
pub struct LiveParams {
    /// Off while the node declares its parameters (those values were validated at start).
    started: AtomicBool,
    current: Mutex<Parameters>,
    /// Every input's lane: a live change applies to all of them.
    lanes: Vec<Arc<Shared>>,
    live: Vec<String>,
    schedule: Mutex<Schedule>,
}

impl LiveParams {
    pub fn new(params: Parameters, lanes: Vec<Arc<Shared>>, schedule: Schedule) -> Arc<Self> {
        Arc::new(Self {
            started: AtomicBool::new(false),
            current: Mutex::new(params),
            lanes,
            live: parameters::specs().into_iter().filter(|s| s.live).map(|s| s.name).collect(),
            schedule: Mutex::new(schedule),
        })
    }

    /// From now on, sets are checked and applied.
    pub fn start(&self) {
        self.started.store(true, Ordering::SeqCst);
    }

    /// The schedule in force (it changes with live sets).
    pub fn schedule(&self) -> Schedule {
        *self.schedule.lock().expect("schedule lock")
    }

    pub fn validate(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        if !self.started.load(Ordering::SeqCst) {
            return Ok(());
        }
        if !self.live.iter().any(|n| n == name) {
            return Err(format!(
                "parameter '{name}' is read-only while the node runs: set it with -p or --params-file"
            ));
        }
        let mut candidate = self.current.lock().expect("params lock").clone();
        candidate.set(name, parameters::to_yaml(value));
        parameters::resolve(&candidate).map(|_| ()).map_err(|e| e.to_string())
    }

    pub fn apply(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        if !self.started.load(Ordering::SeqCst) {
            return Ok(());
        }
        let mut current = self.current.lock().expect("params lock");
        current.set(name, parameters::to_yaml(value));
        let config =
            UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), &current).map_err(|e| e.to_string())?;
        let event = || match name {
            "publish_originals" => Event::PublishOriginals(config.output.publish_originals),
            _ => Event::Schedule(config.schedule),
        };
        if name != "publish_originals" {
            *self.schedule.lock().expect("schedule lock") = config.schedule;
        }
        for lane in &self.lanes {
            lane.push(event());
        }
        Ok(())
    }
}
