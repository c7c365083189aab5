//! Resident memory from Linux `/proc/<pid>/status`: this process's peak (`VmHWM`), or any process's current
//! (`VmRSS`, the DDS tests watch the node with it).

/// The high-water mark of this process's resident memory, MiB (`None` where `/proc` does not say).
pub fn peak_mib() -> Option<f64> {
    status_mib(&std::fs::read_to_string("/proc/self/status").ok()?, "VmHWM")
}

/// Resident memory of process `pid` now, MiB.
pub fn current_mib(pid: u32) -> Option<f64> {
    status_mib(&std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?, "VmRSS")
}

/// A `key:  N kB` line of a status file, in MiB.
fn status_mib(status: &str, key: &str) -> Option<f64> {
    let line = status.lines().find(|l| l.strip_prefix(key).is_some_and(|rest| rest.starts_with(':')))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_high_water_mark_in_mib() {
        let status = "Name:\tlidar_upsampler\nVmPeak:\t  900000 kB\nVmHWM:\t  204800 kB\nVmRSS:\t  102400 kB\n";
        assert_eq!(status_mib(status, "VmHWM"), Some(200.0));
        assert_eq!(status_mib(status, "VmRSS"), Some(100.0));
        assert_eq!(status_mib("Name:\tx\n", "VmHWM"), None);
        // This process has touched some memory.
        assert!(peak_mib().unwrap() > 1.0);
        assert!(current_mib(std::process::id()).unwrap() > 1.0);
    }
}
