//! Fuzzing by proptest (bounded: a fixed number of cases, so CI time is
//! bounded): random frames (any 11-bit id, length 0..=8, random bytes) fed
//! to every parser, every receiver and the SDO server. Nothing may panic,
//! frames of the wrong length on a receiver's COB-ID must be counted, and
//! the SDO server must answer every non-abort request exactly once.

use proptest::prelude::*;
use rtarm_canopen::bus::{CanBus, MemoryBus, Slot};
use rtarm_canopen::ds402::DriveConfig;
use rtarm_canopen::emcy::Listener;
use rtarm_canopen::heartbeat;
use rtarm_canopen::nmt;
use rtarm_canopen::node::DriveNode;
use rtarm_canopen::pdo::{MappingEntry, PdoMapping};
use rtarm_canopen::sdo::{Client, Mux, Server, Value};
use rtarm_canopen::sync;
use rtarm_canopen::time::{Duration, Instant};
use rtarm_canopen::wire::cob_id::{CobId, NodeId};
use rtarm_canopen::wire::emcy::EmcyRepr;
use rtarm_canopen::wire::heartbeat::HeartbeatRepr;
use rtarm_canopen::wire::nmt::NmtRepr;
use rtarm_canopen::wire::sdo::{SdoRequest, SdoResponse};
use rtarm_canopen::wire::sync::SyncRepr;
use rtarm_canopen::{CanFrame, wire};

/// Cases per property; `PROPTEST_CASES` overrides (e.g. a longer nightly run).
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000)
}

fn frame() -> impl Strategy<Value = CanFrame> {
    (0u16..=0x7FF, prop::collection::vec(any::<u8>(), 0..=8))
        .prop_map(|(id, data)| CanFrame::new(id, &data).unwrap())
}

/// Frames biased towards the ids a node with id 5 listens to.
fn targeted_frame() -> impl Strategy<Value = CanFrame> {
    let id = prop_oneof![
        Just(0x000u16),
        Just(0x080),
        Just(0x085),
        Just(0x205),
        Just(0x305),
        Just(0x585),
        Just(0x605),
        Just(0x705),
        0u16..=0x7FF,
    ];
    (id, prop::collection::vec(any::<u8>(), 0..=8)).prop_map(|(id, data)| CanFrame::new(id, &data).unwrap())
}

fn node() -> NodeId {
    NodeId::new(5).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn every_parser_accepts_any_frame_without_panic(f in frame()) {
        let cob = CobId::classify(f.id());
        prop_assert_eq!(cob.raw(), f.id());
        let _ = NmtRepr::from_frame(&f);
        let _ = SyncRepr::from_frame(&f);
        let _ = HeartbeatRepr::from_frame(&f);
        let _ = EmcyRepr::from_frame(&f);
        let _ = SdoRequest::from_frame(&f, node());
        let _ = SdoResponse::from_frame(&f, node());
        let mapping = PdoMapping::new(&[MappingEntry::new(0x6041, 0, 16), MappingEntry::new(0x6064, 0, 32)]).unwrap();
        let mut out = [0u32; 2];
        let r = mapping.unpack(f.data(), &mut out);
        prop_assert_eq!(r.is_ok(), f.len() == 6);
        // Whatever parses emits back to the same bytes (for fixed layouts).
        // An abort's command byte is 0x80 with bits 4..0 "not used, always
        // 0" (CiA 301); one with them set is still taken as an abort, and
        // emits canonically.
        if let Ok(repr @ SdoRequest::Abort { .. }) = SdoRequest::from_frame(&f, node()) {
            let mut canonical = f;
            if let Some(first) = canonical.data_mut().first_mut() {
                *first = 0x80;
            }
            prop_assert_eq!(repr.to_frame(node()), canonical);
        }
        if let Ok(repr) = NmtRepr::from_frame(&f) {
            prop_assert_eq!(repr.to_frame(), f);
        }
        if let Ok((n, repr)) = EmcyRepr::from_frame(&f) {
            prop_assert_eq!(repr.to_frame(n), f);
        }
        if let Ok((n, repr)) = HeartbeatRepr::from_frame(&f) {
            prop_assert_eq!(repr.to_frame(n), f);
        }
    }

    #[test]
    fn receivers_count_wrong_length_and_never_panic(frames in prop::collection::vec(targeted_frame(), 1..40)) {
        let mut slave = nmt::Slave::new(node());
        let mut syncs = sync::Consumer::new();
        let mut hb = heartbeat::Consumer::new(node(), Duration::from_millis(10));
        let mut emcy = Listener::new();
        let mut client = Client::new(node(), Duration::from_millis(10));
        client.upload(Instant::ZERO, Mux::new(0x6041, 0)).unwrap();
        let mut expected_client_wrong = 0;
        let mut expected_nmt_wrong = 0;
        let mut expected_sync_wrong = 0;
        let mut expected_hb_wrong = 0;
        for (i, f) in frames.iter().enumerate() {
            let t = Instant::from_micros(i as u64);
            let n = f.len();
            match f.id() {
                0x000 if n != 2 => expected_nmt_wrong += 1,
                0x080 if n > 1 => expected_sync_wrong += 1,
                0x705 if n != 1 => expected_hb_wrong += 1,
                0x585 if n != 8 => expected_client_wrong += 1,
                _ => {}
            }
            slave.receive(f);
            let _ = syncs.receive(f);
            let _ = hb.receive(t, f);
            let _ = hb.poll(t);
            let _ = emcy.receive(f);
            client.receive(f);
        }
        prop_assert_eq!(slave.ignored().wrong_length, expected_nmt_wrong);
        prop_assert_eq!(syncs.ignored().wrong_length, expected_sync_wrong);
        prop_assert_eq!(hb.ignored().wrong_length, expected_hb_wrong);
        prop_assert_eq!(client.ignored().wrong_length, expected_client_wrong);
    }

    #[test]
    fn sdo_server_answers_every_request_once(bytes in prop::array::uniform8(any::<u8>()), short in 0usize..8) {
        let mut drive = rtarm_canopen::ds402::Drive::new(DriveConfig::default());
        let mut server = Server::new(node());
        let (mut tx, mut rx) = ([Slot::default(); 4], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let f = CanFrame::new(0x605, &bytes).unwrap();
        prop_assert!(server.receive(&f, &mut drive));
        server.poll(&mut bus).unwrap();
        let is_abort = bytes[0] >> 5 == 4;
        match bus.take_sent() {
            None => prop_assert!(is_abort, "no answer to {:02X?}", bytes),
            Some((reply, _)) => {
                prop_assert!(!is_abort);
                prop_assert_eq!(reply.id(), 0x585);
                let resp = SdoResponse::from_frame(&reply, node()).unwrap();
                prop_assert_eq!(resp.mux(), Mux::new(u16::from_le_bytes([bytes[1], bytes[2]]), bytes[3]));
                let other = matches!(resp, SdoResponse::Other { .. });
                prop_assert!(!other);
            }
        }
        prop_assert!(bus.take_sent().is_none());
        // Truncated requests: counted, never answered.
        let g = CanFrame::new(0x605, &bytes[..short]).unwrap();
        prop_assert!(server.receive(&g, &mut drive));
        server.poll(&mut bus).unwrap();
        prop_assert!(bus.take_sent().is_none());
        prop_assert_eq!(server.ignored().wrong_length, 1);
    }

    #[test]
    fn drive_node_survives_random_traffic(frames in prop::collection::vec(targeted_frame(), 1..60)) {
        let mut node = DriveNode::new(node(), DriveConfig::default());
        let (mut tx, mut rx) = ([Slot::default(); 256], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut unknown = 0;
        for (i, f) in frames.iter().enumerate() {
            if matches!(CobId::classify(f.id()), CobId::Unknown(_)) {
                unknown += 1;
            }
            let now = Instant::from_millis(i as u64);
            node.receive(now, f);
            node.poll(now, &mut bus).unwrap();
            while bus.take_sent().is_some() {}
        }
        prop_assert_eq!(node.ignored().unknown_id, unknown);
    }

    #[test]
    fn sdo_values_round_trip(index in any::<u16>(), sub in any::<u8>(), raw in any::<u32>(), len in 1usize..=4) {
        let value = Value::from_raw(raw, len);
        let req = SdoRequest::Download { mux: Mux::new(index, sub), value };
        prop_assert_eq!(SdoRequest::from_frame(&req.to_frame(node()), node()), Ok(req));
        let resp = SdoResponse::Upload { mux: Mux::new(index, sub), value };
        prop_assert_eq!(SdoResponse::from_frame(&resp.to_frame(node()), node()), Ok(resp));
    }
}

#[test]
fn wrong_id_is_not_an_sdo_frame() {
    let f = CanFrame::new(0x606, &[0x40, 0, 0, 0, 0, 0, 0, 0]).unwrap();
    assert_eq!(SdoRequest::from_frame(&f, node()), Err(wire::Error::WrongId));
    let (mut tx, mut rx) = ([Slot::default(); 1], [Slot::default(); 1]);
    let mut bus = MemoryBus::new(&mut tx, &mut rx);
    assert!(bus.try_recv().unwrap().is_none());
}

/// Found by the fuzzer above: an abort whose command byte has the unused
/// low bits set (0x81) is an abort, and emits as the canonical 0x80.
#[test]
fn abort_with_unused_bits_set_is_an_abort_and_emits_canonically() {
    let f = CanFrame::new(0x605, &[0x81, 0x00, 0x10, 0x00, 0x00, 0x00, 0x02, 0x06]).unwrap();
    let repr = SdoRequest::from_frame(&f, node()).unwrap();
    assert!(matches!(repr, SdoRequest::Abort { .. }), "{repr:?}");
    assert_eq!(repr.to_frame(node()).data()[0], 0x80);
}
