//! A process outside the graph that opens one of a running flight's services, as a
//! third-party tool would (plain iceoryx2, the run's configuration): the tests' foreign
//! port (issue 11). Not part of hexad's flight software.
//!
//! usage: hexad-foreign-port RUN_DIR subscriber TOPIC   — subscribes and never reads
//!        hexad-foreign-port RUN_DIR publisher events    — forges events (seq 777777)
//!        hexad-foreign-port RUN_DIR publisher heartbeat — forges heartbeats of every stage
//! It prints "attached" once its port exists, and runs until SIGTERM/SIGKILL.

use icd::frames::{CompFrame, EstFrame, EventFrame, EventKind, Heartbeat, NavFrame, RawFrame, StageState};
use icd::stage::Stage;
use iceoryx2::prelude::*;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// The seq every forged frame carries, so a test can look for it.
const FORGED_SEQ: u64 = 777_777;

fn open<T: ZeroCopySend + std::fmt::Debug + Copy + 'static>(
    node: &Node<ipc::Service>,
    run_id: &str,
    topic: &str,
) -> iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [T], ()> {
    let name = icd::services::service_name(run_id, topic);
    node.service_builder(&name.as_str().try_into().expect("service name"))
        .publish_subscribe::<[T]>()
        .open()
        .unwrap_or_else(|e| panic!("opening {name}: {e:?}"))
}

fn subscribe_and_never_read<T: ZeroCopySend + std::fmt::Debug + Copy + 'static>(node: &Node<ipc::Service>, run_id: &str, topic: &str) -> ! {
    let _subscriber = open::<T>(node, run_id, topic).subscriber_builder().create().expect("subscriber");
    println!("attached");
    loop {
        std::thread::sleep(Duration::from_secs(1));
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let [_, run_dir, role, topic] = &args[..] else {
        eprintln!("usage: hexad-foreign-port RUN_DIR subscriber|publisher TOPIC");
        return ExitCode::from(2);
    };
    let run_dir = PathBuf::from(run_dir);
    let run_id = run_dir.file_name().expect("run folder").to_string_lossy().to_string();
    let config = bus::ports::run_config(&run_id, &run_dir).expect("run config");
    let node = NodeBuilder::new().config(&config).create::<ipc::Service>().expect("node");
    match (role.as_str(), topic.as_str()) {
        ("subscriber", "raw") => subscribe_and_never_read::<RawFrame>(&node, &run_id, topic),
        ("subscriber", "comp") => subscribe_and_never_read::<CompFrame>(&node, &run_id, topic),
        ("subscriber", "est") => subscribe_and_never_read::<EstFrame>(&node, &run_id, topic),
        ("subscriber", "nav") => subscribe_and_never_read::<NavFrame>(&node, &run_id, topic),
        ("publisher", "events") => {
            let publisher = open::<EventFrame>(&node, &run_id, topic).publisher_builder().create().expect("publisher");
            println!("attached");
            loop {
                let forged = EventFrame::new(EventKind::Isolated, Stage::FdiWeigher, FORGED_SEQ, 0).with_sensor(0);
                let _ = publisher.loan_slice_uninit(1).map(|s| s.write_from_slice(&[forged]).send());
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        ("publisher", "heartbeat") => {
            let publisher = open::<Heartbeat>(&node, &run_id, topic).publisher_builder().create().expect("publisher");
            println!("attached");
            loop {
                for stage in Stage::GRAPH {
                    let forged = Heartbeat {
                        stage: stage as u32,
                        state: StageState::Failed as u32,
                        frames_done: FORGED_SEQ,
                        t_mono_ns: icd::frames::monotonic_ns(),
                        ..Default::default()
                    };
                    let _ = publisher.loan_slice_uninit(1).map(|s| s.write_from_slice(&[forged]).send());
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        _ => {
            eprintln!("unknown role/topic {role} {topic}");
            ExitCode::from(2)
        }
    }
}
