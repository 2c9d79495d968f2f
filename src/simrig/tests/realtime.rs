//! The rig as its own real-time participant on an iceoryx2 bus.
mod common;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use gustrig_frames::{Frame, Heartbeat, NmtState, NodeId, SyncTick, id};
use gustrig_rig::CanBackend;
use gustrig_rig::can::ipc_bus::{IpcBus, RigPresence};
use gustrig_simrig::{FaultSchedule, run_realtime};

#[test]
fn answers_sync_over_ipc_in_real_time() {
    let bus = format!("simrig-test-{}", std::process::id());
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let rig =
            scope.spawn(|| run_realtime(&common::config(), FaultSchedule::none(), 1, &bus, &stop));
        let start = Instant::now();
        while RigPresence::check(&bus).is_err() {
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "rig never came up"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        let mut ctrl = IpcBus::open_active(&bus).expect("controller port");
        let t0 = Instant::now();
        let mut got = Vec::new();
        let mut counter = 0u8;
        let mut next_sync = Duration::from_millis(20);
        let mut next_hb = Duration::ZERO;
        while t0.elapsed() < Duration::from_millis(600) {
            let now = t0.elapsed();
            if now >= next_hb {
                let hb = Heartbeat {
                    node: NodeId::Controller,
                    state: NmtState::Operational,
                };
                ctrl.send(&hb.encode().expect("hb")).expect("send");
                next_hb += Duration::from_millis(50);
            }
            if now >= next_sync {
                counter = counter.wrapping_add(1);
                ctrl.send(
                    &SyncTick {
                        sync_counter: counter,
                    }
                    .encode()
                    .expect("sync"),
                )
                .expect("send");
                next_sync += Duration::from_nanos(3_906_250);
            }
            while let Some(f) = ctrl.try_recv().expect("recv") {
                got.push(f.frame);
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        stop.store(true, Ordering::Relaxed);
        let report = rig.join().expect("rig thread").expect("rig ran");
        assert!(report.frames_sent > 100, "{report:?}");
        let daq: Vec<u8> = got
            .iter()
            .filter(|f| f.id() == id::DAQ_SAMPLE_A)
            .filter_map(|f| match Frame::decode(f) {
                Ok(Frame::DaqSampleA(a)) => Some(a.sync_counter),
                _ => None,
            })
            .collect();
        // Scheduler noise on a shared machine may cost a few, not most.
        assert!(
            daq.len() > usize::from(counter) / 2,
            "{} answers to {counter} SYNCs",
            daq.len()
        );
        for node in [NodeId::Daq, NodeId::Drive, NodeId::Tunnel] {
            assert!(
                got.iter().any(|f| f.id() == node.heartbeat_id()),
                "{node:?} heartbeat"
            );
        }
    });
}
