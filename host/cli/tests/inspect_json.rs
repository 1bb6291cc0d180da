//! `egi inspect --json LOG` prints the message counts by NovAtel name (whatever the
//! encoding), rejected bytes, CRC failures, duplicates and the first/last GPS time.

use std::process::Command;

fn inspect(rel: &str) -> serde_json::Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/datasets/novatel/").to_string() + rel;
    let out = Command::new(env!("CARGO_BIN_EXE_egi")).args(["inspect", "--json", &path]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

#[test]
fn inspect_json_has_counts_errors_and_gps_time_span_matching_the_reference_decode() {
    let v = inspect("oem7_driver/bestpos.gps");
    assert_eq!(v["format"], "novatel");
    for (name, n) in [("BESTPOS", 5), ("BESTVEL", 5), ("INSPVAS", 10), ("INSPVAX", 2), ("BESTUTM", 2), ("PSRDOP2", 2)] {
        assert_eq!(v["messages"][name], n, "{name}: {}", v["messages"]);
    }
    assert_eq!(v["crc_failures"], 0);
    assert_eq!(v["duplicates"], 0);
    assert!(v["rejected_bytes"].is_u64());
    assert!(v["first_gps_time"].is_object() && v["last_gps_time"].is_object());

    // ASCII BESTPOS and NMEA interleaved, counted by name
    let v = inspect("swri_gps_driver/gpgga-gprmc-bestpos.stream.bin");
    for (name, n) in [("BESTPOS", 40), ("TIME", 2), ("GPGGA", 40), ("GPRMC", 40)] {
        assert_eq!(v["messages"][name], n, "{name}: {}", v["messages"]);
    }
}
