//! Link faults (`crate::faults`): a direction held down, and what loss, delay and
//! corruption do to one transfer, drawn per event so that a run repeats.

use iceoryx2::prelude::Service;
use xpdcs_topology::Ns;

use super::super::{Core, EventKind};
use crate::faults::FaultKind;

/// What link faults do to one transfer.
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct Strike {
    pub(super) lost: bool,
    pub(super) delay_ns: Ns,
    /// (value, bit of its 32-bit wire form) to flip.
    pub(super) corrupt: Option<(usize, u32)>,
}

impl<S: Service> Core<S> {
    /// Whether a link-down fault holds the direction's head message now; if so, the
    /// direction is woken when the fault ends.
    pub(super) fn link_down(&mut self, o: usize, slot: usize) -> bool {
        let now = self.now;
        let dir = self.links.out[o].dir;
        let Some(f) = self.links.out[o].faults.iter().copied().find(|&f| {
            self.plan.faults[f].spec.kind == FaultKind::LinkDown && self.plan.faults[f].active(now)
        }) else {
            return false;
        };
        if !self.links.msgs[slot].held {
            self.links.msgs[slot].held = true;
            self.hit(f);
        }
        let until = self.plan.faults[f].spec.until_ns;
        if until != xpdcs_topology::NEVER && self.links.out[o].resume_at != Some(until) {
            self.links.out[o].resume_at = Some(until);
            self.push_local(until, EventKind::LinkUp(dir));
        }
        true
    }

    /// What the direction's loss, delay and corruption faults do to the message in `slot`,
    /// whose transfer starts now.
    pub(super) fn link_faults(&mut self, o: usize, slot: usize) -> Strike {
        let mut strike = Strike::default();
        let now = self.now;
        let m = &self.links.msgs[slot];
        let (channel, seq, hop, len) = (m.channel as u64, m.seq, m.hop as u64, m.len);
        for i in 0..self.links.out[o].faults.len() {
            let f = self.links.out[o].faults[i];
            let fault = &self.plan.faults[f];
            if !fault.active(now) {
                continue;
            }
            let draw = fault.uniform(channel, seq, hop);
            let struck = match fault.spec.kind {
                FaultKind::LinkDelay => {
                    strike.delay_ns += fault.spec.delay_ns;
                    true
                }
                FaultKind::LinkLoss if draw < fault.spec.probability => {
                    strike.lost = true;
                    true
                }
                FaultKind::LinkCorrupt if draw < fault.spec.probability => {
                    // Which bit of which value: further draws of the same event.
                    let pick = fault.uniform(channel, seq, hop ^ 0x5a5a);
                    let value = ((pick * len as f64) as usize).min(len.saturating_sub(1));
                    let bit = (fault.uniform(channel, seq, hop ^ 0xa5a5) * 32.0) as u32 % 32;
                    strike.corrupt = Some((value, bit));
                    true
                }
                _ => false,
            };
            if struck {
                self.hit(f);
            }
        }
        strike
    }
}
