//! The core knows no doors (issue #12): `nn`, `cloud`, `metrics`, `model` and `pipeline` use nothing of ROS,
//! rosbag2 I/O, the `bag` subcommand, clap or the file system. Checked on the sources, comments excluded.

use std::path::{Path, PathBuf};

const CORE: [&str; 5] = ["nn", "cloud", "metrics", "model", "pipeline"];
const DOORS: [&str; 6] = ["crate::ros", "crate::bag", "crate::offline", "crate::params_file", "clap", "std::fs"];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Every `file:line: text` under `src/<module>` that names one of `DOORS` outside a comment.
fn door_uses(module: &str) -> Vec<String> {
    let mut files = Vec::new();
    rust_files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src").join(module), &mut files);
    assert!(!files.is_empty(), "src/{module} has no sources");
    let mut found = Vec::new();
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        for (i, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            if DOORS.iter().any(|door| code.contains(door)) {
                found.push(format!("{}:{}: {}", file.display(), i + 1, line.trim()));
            }
        }
    }
    found
}

#[test]
fn the_core_modules_use_no_door() {
    for module in CORE {
        let found = door_uses(module);
        assert!(found.is_empty(), "src/{module} reaches into a door:\n{}", found.join("\n"));
    }
}

#[test]
fn the_check_sees_a_door_where_there_is_one() {
    // The doors themselves use each other: the scan must find that, or it finds nothing anywhere.
    assert!(door_uses("bag_upsampling").iter().any(|l| l.contains("crate::bag::")), "the scan is blind");
    assert!(door_uses("ros").iter().any(|l| l.contains("crate::params_file")), "the scan is blind");
}
