//! The plant side of the external model slots (`crate::external`): attaching the
//! models, stepping them at their communication points, and what a replaced ECS
//! gives the cabin.

use super::Plant;
use super::layout::Signals;
use crate::external::{ExternalHost, ExternalInstantiateError, ExternalStepError, PlantSignal};
use crate::models::ecs;
use crate::ports::{Commands, N_CHANNELS, ch};

impl Plant {
    /// Instantiates the model of every `[[fmu]]` block of the scenario with `host`,
    /// starting at the plant's current time (call after [`Plant::trim`], before the
    /// first frame is stepped). A block without a model fails the first frame that
    /// would step it ([`Plant::external_error`]).
    pub fn attach_externals(
        &mut self,
        host: &dyn ExternalHost,
    ) -> Result<(), ExternalInstantiateError> {
        let t0 = self.t_s;
        let f0 = self.frame;
        let cmd = self.last_cmd;
        for slot in self.slots.iter_mut() {
            slot.start_frame = f0;
            gather_inputs(slot, &self.meas, &cmd);
            let (model, y0) = host.instantiate(&slot.block, t0, &slot.u)?;
            if y0.len() == slot.y.len() {
                slot.y.copy_from_slice(&y0);
                slot.apply_outputs();
            }
            slot.model = Some(model);
        }
        self.ext_p_w = crate::external::channel_power_w(&self.slots);
        self.refresh();
        Ok(())
    }

    /// Number of external model slots (the scenario's `[[fmu]]` blocks).
    pub fn external_slots(&self) -> usize {
        self.slots.len()
    }

    /// The first failed step of an external model, if any: the run should end there
    /// (the failed model's outputs are held from then on).
    pub fn external_error(&self) -> Option<&ExternalStepError> {
        self.ext_error.as_ref()
    }

    /// A slot is due at the start of frame `f`.
    #[inline]
    pub(super) fn externals_due(&self, f: u64) -> bool {
        self.slots.iter().any(|s| s.due(f))
    }

    /// At a slot's communication point `t`: puts the outputs of its last step (its
    /// values at `t`) in force, then sets its inputs from the signals at the end of the
    /// last frame (the plant at `t`) and steps it to `t + step_s`; those outputs come
    /// into force at the next point (each side uses the other's values of the last
    /// point: Jacobi co-simulation). `true` when a channel's external power changed.
    /// Allocation-free (the buffers are the slots' own).
    pub(super) fn step_externals(&mut self, cmd: &Commands) -> bool {
        let f = self.frame;
        let t = self.t_s;
        let m = &self.meas;
        let mut changed = false;
        for (i, slot) in self.slots.iter_mut().enumerate() {
            if slot.failed || !slot.due(f) {
                continue;
            }
            let before = (slot.power_w, slot.flow_kg_s, slot.t_out_c);
            slot.apply_outputs();
            changed |= before != (slot.power_w, slot.flow_kg_s, slot.t_out_c);
            gather_inputs(slot, m, cmd);
            let h = slot.block.step_frames as f64 * super::FRAME_S;
            let res = match slot.model.as_mut() {
                Some(model) => model.do_step(t, h, &slot.u, &mut slot.y),
                None => Err(ExternalStepError {
                    message: format!(
                        "{}: fmu[{i}]: no model attached (no FMU host in this tool)",
                        slot.block.path.display()
                    ),
                }),
            };
            if let Err(e) = res {
                slot.failed = true;
                if self.ext_error.is_none() {
                    self.ext_error = Some(e);
                }
            }
        }
        if changed {
            self.ext_p_w = crate::external::channel_power_w(&self.slots);
        }
        changed
    }

    /// Adds the external power to the channels' constant-power parts and, with the
    /// ECS replaced, takes the built-in ECS's power off its channel and gives the cabin
    /// the replacement's supply air: its outlet ports if it has them, else the full
    /// nominal flow at the cabin controller's target temperature while the ECS channel
    /// is supplied (an ideal supply), none while it is not.
    pub(super) fn apply_externals(&self, s: &mut Signals) {
        if self.ecs_replaced {
            s.p_const[ch::ECS] = 0.0;
            s.ecs.power_w = 0.0;
            s.ecs.x = 1.0;
            let slot = self
                .slots
                .iter()
                .find(|sl| sl.block.replaces == crate::external::Replaces::Ecs);
            let (flow, t_c) = slot.map_or((None, None), |sl| (sl.flow_kg_s, sl.t_out_c));
            // the ideal supply blows only while the ECS channel is supplied
            let ideal = if self.sspc[ch::ECS].frac > 0.0 {
                ecs::M_FULL_KG_S
            } else {
                0.0
            };
            s.ecs.flow_kg_s = flow.unwrap_or(ideal);
            s.ecs.t_out_k = t_c.map_or(s.t_target_k, |c| c + 273.15);
        }
        for k in 0..N_CHANNELS {
            s.p_const[k] += self.ext_p_w[k];
        }
    }
}

/// The plant signals of a slot's inputs, from the measurements at the end of the last
/// frame and the commands in force, into its input buffer.
fn gather_inputs(slot: &mut crate::external::Slot, m: &crate::ports::Measurements, cmd: &Commands) {
    let c = &m.channels[slot.block.channel];
    for (k, (_, sig)) in slot.block.inputs.iter().enumerate() {
        slot.u[k] = match sig {
            PlantSignal::ChannelVoltageV => c.voltage_v,
            PlantSignal::ChannelSupplyFraction => c.supply_fraction,
            PlantSignal::BusVoltageV => m.gen_voltage_v,
            PlantSignal::EcsModeCmd => f64::from(cmd.ecs_mode.min(4)),
            PlantSignal::EcsTargetTempC => m.ecs.target_temp_c,
            PlantSignal::CabinTempC => m.cabin.cabin_temp_c,
            PlantSignal::CabinTempRefC => m.cabin.temp_ref_c,
            PlantSignal::OatK => m.flight.oat_k,
            PlantSignal::AltitudeM => m.flight.altitude_m,
            PlantSignal::TasMps => m.flight.tas_mps,
        };
    }
}
