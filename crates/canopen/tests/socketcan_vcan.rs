//! SocketCAN round trip on a real (virtual) CAN interface. Built only with
//! the private feature `_vcan_tests` (scripts/test passes `--all-features`);
//! needs `vcan0` up (`RTARM_VCAN` overrides the name). On a kernel without
//! CAN run it in a guest that has vcan, e.g.
//! `scripts/vcan-vm cargo test -p rtarm-canopen --features _vcan_tests --test socketcan_vcan`.
#![cfg(feature = "socketcan")]

use rtarm_canopen::bus::CanBus;
use rtarm_canopen::ds402::DriveConfig;
use rtarm_canopen::node::{DEVICE_TYPE, DriveNode};
use rtarm_canopen::sdo::{Client, Completion, Mux, Value};
use rtarm_canopen::socketcan::{Filter, SocketCanBus};
use rtarm_canopen::time::{Duration, Instant};
use rtarm_canopen::wire::cob_id::NodeId;
use rtarm_canopen::{CanFrame, IgnoredFrames};
use std::time::SystemTime;

fn now() -> Instant {
    let d = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).unwrap();
    Instant::from_micros(d.as_micros() as u64)
}

fn interface() -> String {
    std::env::var("RTARM_VCAN").unwrap_or_else(|_| "vcan0".into())
}

#[test]
fn sdo_round_trip_over_socketcan_with_filters_and_timestamps() {
    let node = NodeId::new(5).unwrap();
    let ifname = interface();
    // Master hears only node 5's responses; drive hears NMT, SYNC and node 5.
    let mut master = SocketCanBus::open(&ifname, &[Filter::exact(0x585), Filter::exact(0x705)])
        .unwrap_or_else(|e| panic!("open {ifname}: {e} (is vcan up? see docs/vcan.md)"));
    let mut drive_bus = SocketCanBus::open(
        &ifname,
        &[Filter::exact(0x000), Filter::exact(0x080), Filter::node(5)],
    )
    .unwrap();
    let mut drive = DriveNode::new(node, DriveConfig::default());
    let mut client = Client::new(node, Duration::from_millis(500));

    // Noise the master's filter must drop.
    drive_bus
        .try_send(&CanFrame::new(0x123, &[1, 2, 3]).unwrap())
        .unwrap();

    let mut results = Vec::new();
    let mut boot_up_seen = false;
    let mut last_stamp = Instant::ZERO;
    let mut stamps = 0;
    let requests = [
        (Mux::new(0x1000, 0), None),
        (Mux::new(0x6071, 0), Some(Value::i16(-321))),
        (Mux::new(0x6071, 0), None),
        (Mux::new(0x2000, 0), None),
    ];
    let mut next = 0;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while results.len() < requests.len() {
        assert!(
            std::time::Instant::now() < deadline,
            "no progress; results so far {results:?}"
        );
        let t = now();
        drive.poll(t, &mut drive_bus).unwrap();
        while let Some((f, _)) = drive_bus.try_recv().unwrap() {
            drive.receive(t, &f);
        }
        drive.poll(t, &mut drive_bus).unwrap();
        while let Some((f, at)) = master.try_recv().unwrap() {
            assert_ne!(f.id(), 0x123, "kernel filter let a foreign id through");
            assert!(at >= last_stamp, "receive timestamps go backwards");
            assert!(
                at <= now() && now() - at < Duration::from_millis(5000),
                "stamp {at} not near now"
            );
            last_stamp = at;
            stamps += 1;
            if f.id() == 0x705 && f.data() == [0x00] {
                boot_up_seen = true;
            }
            client.receive(&f);
        }
        if let Some(r) = client.take_result() {
            results.push(r);
        }
        if !client.is_busy() && next < requests.len() && next == results.len() {
            let (mux, value) = requests[next];
            match value {
                Some(v) => client.download(now(), mux, v).unwrap(),
                None => client.upload(now(), mux).unwrap(),
            }
            next += 1;
        }
        client.poll(now(), &mut master).unwrap();
        std::thread::sleep(std::time::Duration::from_micros(200));
    }
    assert!(boot_up_seen, "boot-up message 0x705 [00] not received");
    assert_eq!(results[0], Ok(Completion::Uploaded(Value::u32(DEVICE_TYPE))));
    assert_eq!(results[1], Ok(Completion::Downloaded));
    assert_eq!(results[2], Ok(Completion::Uploaded(Value::i16(-321))));
    assert_eq!(
        results[3],
        Err(rtarm_canopen::sdo::SdoError::Abort(
            rtarm_canopen::sdo::AbortCode::NO_OBJECT
        ))
    );
    assert!(stamps >= 5, "boot-up + 4 responses, got {stamps}");
    assert_eq!(*client.ignored(), IgnoredFrames::default());
    assert_eq!(master.dropped(), 0);
    println!("vcan round trip ok: {stamps} timestamped frames on {ifname}");
}

/// Error frames reach every socket on the interface: bus-off and
/// error-passive come out of `try_recv` as errors, a warning is counted
/// only. On vcan1, so the other test's sockets on vcan0 see none.
#[test]
fn error_frames_say_bus_off_and_error_passive() {
    use rtarm_canopen::bus::BusError;
    use rtarm_canopen::socketcan::{CAN_ERR_BUSOFF, CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE};
    let ifname = "vcan1";
    let mut watcher = SocketCanBus::open(ifname, &[Filter::exact(0x181)])
        .unwrap_or_else(|e| panic!("open {ifname}: {e} (is vcan1 up? see docs/vcan.md)"));
    let mut controller = SocketCanBus::open(ifname, &[]).unwrap();
    let next = |w: &mut SocketCanBus| {
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        loop {
            match w.try_recv() {
                Ok(None) if std::time::Instant::now() < deadline => std::thread::yield_now(),
                other => return other.map(|f| f.map(|(f, _)| f)),
            }
        }
    };
    // A warning (rx warning, 0x04 in data byte 1) is counted, not an error;
    // the data frame after it comes through.
    controller
        .send_error_frame(CAN_ERR_CRTL, &[0, 0x04, 0, 0, 0, 0, 0, 0])
        .unwrap();
    controller.try_send(&CanFrame::new(0x181, &[1]).unwrap()).unwrap();
    assert_eq!(next(&mut watcher), Ok(Some(CanFrame::new(0x181, &[1]).unwrap())));
    controller
        .send_error_frame(CAN_ERR_CRTL, &[0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 0, 0])
        .unwrap();
    assert_eq!(next(&mut watcher), Err(BusError::ErrorPassive));
    controller.send_error_frame(CAN_ERR_BUSOFF, &[0; 8]).unwrap();
    assert_eq!(next(&mut watcher), Err(BusError::BusOff));
    assert_eq!(watcher.error_frames(), 3);
}
