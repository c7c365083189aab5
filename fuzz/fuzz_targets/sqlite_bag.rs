//! An arbitrary file as a bare `.db3` bag (rosbag2's sqlite3 storage): opened, its topics listed, every
//! message read and decoded.
#![no_main]

#[path = "../src/read_bag.rs"]
mod read_bag;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| read_bag::read_bag_file(bytes, "input.db3"));
