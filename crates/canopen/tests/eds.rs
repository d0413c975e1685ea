//! docs/rtarm-sim.eds against the dictionary of `DriveNode`, both ways:
//! every object and sub-index of the EDS exists with its data type's size,
//! its default value and its access type; every object the node answers in
//! 0x1000..=0x1FFF and 0x6000..=0x67FF is in the EDS.

use rtarm_canopen::bus::{MemoryBus, Slot};
use rtarm_canopen::ds402::DriveConfig;
use rtarm_canopen::node::{DriveNode, NodeObjects};
use rtarm_canopen::sdo::{AbortCode, ObjectDictionary, Value};
use rtarm_canopen::time::Instant;
use rtarm_canopen::wire::cob_id::NodeId;
use std::collections::BTreeMap;

const NODE: u8 = 7;

/// Sections of an INI file: name (upper case) → key → value.
fn parse_ini(text: &str) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut out: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    let mut current = None;
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with(';') {
            continue;
        }
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            let name = name.to_ascii_uppercase();
            assert!(!out.contains_key(&name), "section [{name}] twice");
            out.insert(name.clone(), BTreeMap::new());
            current = Some(name);
            continue;
        }
        let (k, v) = line
            .split_once('=')
            .unwrap_or_else(|| panic!("not key=value: {line}"));
        let section = current
            .as_ref()
            .unwrap_or_else(|| panic!("key outside a section: {line}"));
        out.get_mut(section)
            .unwrap()
            .insert(k.trim().to_string(), v.trim().to_string());
    }
    out
}

fn number(s: &str) -> i64 {
    let s = s.trim();
    if let Some(rest) = s.strip_prefix("$NODEID+") {
        return i64::from(NODE) + number(rest);
    }
    let (neg, s) = match s.strip_prefix('-') {
        Some(r) => (true, r),
        None => (false, s),
    };
    let v = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => i64::from_str_radix(hex, 16).unwrap_or_else(|_| panic!("bad number {s}")),
        None => s.parse().unwrap_or_else(|_| panic!("bad number {s}")),
    };
    if neg { -v } else { v }
}

/// (size in bytes, signed) of a CiA 301 basic data type.
fn data_type(code: &str) -> (usize, bool) {
    match number(code) {
        0x2 => (1, true),
        0x3 => (2, true),
        0x4 => (4, true),
        0x5 => (1, false),
        0x6 => (2, false),
        0x7 => (4, false),
        other => panic!("data type {other:#x} not in this subset"),
    }
}

fn as_i64(v: Value, signed: bool) -> i64 {
    let raw = v.raw();
    match (v.len(), signed) {
        (1, true) => i64::from(raw as u8 as i8),
        (2, true) => i64::from(raw as u16 as i16),
        (4, true) => i64::from(raw as i32),
        _ => i64::from(raw),
    }
}

fn booted_objects() -> NodeObjects {
    let (mut tx, mut rx) = ([Slot::default(); 4], [Slot::default(); 1]);
    let mut bus = MemoryBus::new(&mut tx, &mut rx);
    let mut node = DriveNode::new(NodeId::new(NODE).unwrap(), DriveConfig::default());
    node.poll(Instant::ZERO, &mut bus).unwrap();
    node.objects.clone()
}

fn eds() -> BTreeMap<String, BTreeMap<String, String>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/rtarm-sim.eds");
    parse_ini(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}")))
}

/// (index, sub) → section for every variable (ObjectType 0x7) of the EDS.
fn variables(
    eds: &BTreeMap<String, BTreeMap<String, String>>,
) -> BTreeMap<(u16, u8), &BTreeMap<String, String>> {
    let mut vars = BTreeMap::new();
    for (name, keys) in eds {
        let (index, sub) = match name.split_once("SUB") {
            Some((i, s)) => (i, s),
            None => (name.as_str(), "0"),
        };
        let Ok(index) = u16::from_str_radix(index, 16) else {
            continue; // FileInfo, DeviceInfo, ...
        };
        let sub = u8::from_str_radix(sub, 16).unwrap();
        if keys.get("ObjectType").map(|t| number(t)) == Some(0x7) {
            vars.insert((index, sub), keys);
        }
    }
    vars
}

#[test]
fn every_eds_entry_matches_the_node() {
    let eds = eds();
    let vars = variables(&eds);
    assert!(vars.len() > 100, "parsed only {} variables", vars.len());
    for (&(index, sub), keys) in &vars {
        let mut od = booted_objects();
        let what = format!("{index:04X}sub{sub} {:?}", keys["ParameterName"]);
        let (size, signed) = data_type(&keys["DataType"]);
        let value = od.read(index, sub).unwrap_or_else(|e| panic!("{what}: read {e}"));
        assert_eq!(value.len(), size, "{what}: size");
        assert_eq!(
            as_i64(value, signed),
            number(&keys["DefaultValue"]),
            "{what}: default value"
        );
        let access = keys["AccessType"].as_str();
        let rewrite = od.write(index, sub, value);
        match access {
            "ro" | "const" => assert_eq!(rewrite, Err(AbortCode::READ_ONLY), "{what}: read-only"),
            "rw" | "rww" | "rwr" => {
                // Mapping entries change only while the PDO is disabled.
                let mapping = matches!(index & 0xFE00, 0x1600 | 0x1A00);
                if !mapping {
                    assert_eq!(rewrite, Ok(()), "{what}: writable");
                }
            }
            other => panic!("{what}: access type {other}"),
        }
        if keys["PDOMapping"] == "1" {
            let entry = rtarm_canopen::pdo::MappingEntry::new(index, sub, (size * 8) as u8);
            assert_eq!(
                rtarm_canopen::pdo::check_mappable(&mut od, entry),
                Ok(()),
                "{what}: mappable"
            );
        }
    }
    // Records declare their sub-indices.
    for (name, keys) in &eds {
        if keys.get("ObjectType").map(|t| number(t)) == Some(0x9) {
            let index = u16::from_str_radix(name, 16).unwrap();
            let n = number(&keys["SubNumber"]) as usize;
            let subs = vars.keys().filter(|(i, _)| *i == index).count();
            assert_eq!(subs, n, "[{name}] SubNumber");
            assert_eq!(
                booted_objects().read(index, n as u8),
                Err(AbortCode::NO_SUB),
                "[{name}] sub {n}"
            );
        }
    }
}

#[test]
fn every_object_of_the_node_is_in_the_eds() {
    let eds = eds();
    let listed: Vec<u16> = ["MANDATORYOBJECTS", "OPTIONALOBJECTS"]
        .iter()
        .flat_map(|s| {
            let keys = &eds[*s];
            let n = number(&keys["SupportedObjects"]);
            (1..=n).map(move |i| number(&keys[&i.to_string()]) as u16)
        })
        .collect();
    let mut od = booted_objects();
    let mut found = 0;
    for index in (0x1000..=0x1FFFu16).chain(0x6000..=0x67FF) {
        let exists = !matches!(od.read(index, 0), Err(AbortCode::NO_OBJECT));
        let section = format!("{index:04X}");
        assert_eq!(
            exists,
            eds.contains_key(&section),
            "{section}: in the node vs in the EDS"
        );
        assert_eq!(
            exists,
            listed.contains(&index),
            "{section}: in the node vs in the object lists"
        );
        found += usize::from(exists);
    }
    assert_eq!(found, listed.len());
    assert!(found >= 34, "the issue's objects are all there ({found})");
}
