//! An arbitrary file as a bare `.mcap` bag: opened, its topics listed, every message read and decoded.
#![no_main]

#[path = "../src/read_bag.rs"]
mod read_bag;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| read_bag::read_bag_file(bytes, "input.mcap"));
