//! The run's services held open with their ports listed, each with the process holding it:
//! what tells the graph's ports from foreign ones (`crate::admission`).

use super::{PubSubFactory, Svc};
use crate::admission::{Admission, Verdict};
use iceoryx2::prelude::*;
use std::fmt::Debug;
use std::sync::Arc;

/// A port of one of the run's services and the process holding it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortHolder {
    /// The topic, or `wake/<stage>` for a stage's wake event.
    pub service: String,
    /// publisher | subscriber | notifier | listener
    pub kind: &'static str,
    pub port_id: u128,
    pub pid: u32,
}

/// A service whose ports can be listed with the processes holding them.
pub(super) trait ListPorts {
    fn ports(&self, out: &mut Vec<PortHolder>);
}

fn holder(service: &str, kind: &'static str, port_id: u128, node: &iceoryx2::identifiers::UniqueNodeId) -> Option<PortHolder> {
    let pid = node.pid::<Svc>().ok()?.value() as u32;
    Some(PortHolder { service: service.to_string(), kind, port_id, pid })
}

impl<T: ZeroCopySend + Debug + Copy + 'static> ListPorts for (&'static str, PubSubFactory<T>) {
    fn ports(&self, out: &mut Vec<PortHolder>) {
        let (topic, factory) = self;
        let config = factory.dynamic_config();
        config.list_publishers(|d| {
            out.extend(holder(topic, "publisher", d.publisher_id.value(), &d.node_id));
            CallbackProgression::Continue
        });
        config.list_subscribers(|d| {
            out.extend(holder(topic, "subscriber", d.subscriber_id.value(), &d.node_id));
            CallbackProgression::Continue
        });
    }
}

impl ListPorts for (&'static str, iceoryx2::service::port_factory::event::PortFactory<Svc>) {
    fn ports(&self, out: &mut Vec<PortHolder>) {
        let (stage, factory) = self;
        let config = factory.dynamic_config();
        let service = format!("wake/{stage}");
        config.list_notifiers(|d| {
            out.extend(holder(&service, "notifier", d.notifier_id.value(), &d.node_id));
            CallbackProgression::Continue
        });
        config.list_listeners(|d| {
            out.extend(holder(&service, "listener", d.listener_id.value(), &d.node_id));
            CallbackProgression::Continue
        });
    }
}

/// Every service of a run, held open.
pub struct GraphServices {
    pub(super) held: Vec<Box<dyn ListPorts>>,
    pub(super) admission: Arc<Admission>,
}

impl GraphServices {
    /// Every port of the run held by a process outside its graph (see [`crate::admission`]).
    pub fn foreign_ports(&self) -> Vec<PortHolder> {
        let mut ports = Vec::new();
        for service in &self.held {
            service.ports(&mut ports);
        }
        ports.retain(|p| matches!(self.admission.verdict(p.port_id, || Some(p.pid)), Verdict::Foreign { .. }));
        ports
    }
}
