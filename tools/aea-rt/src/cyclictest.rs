//! The machine's own limit: Debian's `cyclictest` (package `rt-tests`) with the loop's
//! period and priority, its histogram parsed into the same distribution as ours.
//!
//! `cyclictest -S` runs one measuring thread per CPU, each pinned, `SCHED_FIFO`,
//! sleeping on absolute deadlines like our loop; `-h` makes it print a histogram
//! (1 us buckets) at exit, which we parse. Samples above the histogram's range
//! (`Histogram Overflows`) are counted at the thread's maximum, which makes the high
//! percentiles conservative (never better than measured).
//!
//! ```no_run
//! let run = aea_rt::cyclictest::Cyclictest::spawn(&aea_rt::cyclictest::CyclictestConfig {
//!     interval_us: 1000,
//!     priority: 80,
//!     duration_s: Some(10),
//!     histogram_us: 20_000,
//! })?;
//! let result = run.finish()?;
//! println!("cyclictest p99.9 {} us", result.hist.dist().p999_us);
//! # Ok::<(), aea_rt::cyclictest::CyclictestError>(())
//! ```

use crate::accounting::LatencyHist;
use std::io::Read;
use std::process::{Child, Command, Stdio};

/// How to run cyclictest.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CyclictestConfig {
    /// Period of its threads, us (`-i`).
    pub interval_us: u64,
    /// `SCHED_FIFO` priority of its threads (`-p`).
    pub priority: u8,
    /// Stop after this many seconds (`-D`); `None`: until [`Cyclictest::finish`].
    pub duration_s: Option<u64>,
    /// Histogram range, us (`-h`); samples above it count as overflows.
    pub histogram_us: u64,
}

/// Why cyclictest could not be run or read.
#[derive(Debug)]
pub enum CyclictestError {
    /// The `cyclictest` binary could not be started (not installed: Debian `rt-tests`).
    Spawn(std::io::Error),
    /// Waiting for it or reading its output failed.
    Io(std::io::Error),
    /// It exited with a failure status; its stderr's last line.
    Failed(String),
    /// Its output held no histogram.
    NoHistogram,
}

impl std::fmt::Display for CyclictestError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Spawn(e) => write!(
                f,
                "cannot start cyclictest ({e}); install Debian's rt-tests"
            ),
            Self::Io(e) => write!(f, "cyclictest: {e}"),
            Self::Failed(s) => write!(f, "cyclictest failed: {s}"),
            Self::NoHistogram => f.write_str("cyclictest printed no histogram"),
        }
    }
}

impl std::error::Error for CyclictestError {}

/// A cyclictest run and what it measured (`cyclictest.json` of a real-time run, so that
/// `aea report` can draw its histogram again).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct CyclictestResult {
    /// Wake-up latency of every thread together, ns (1 us resolution).
    pub hist: LatencyHist,
    /// Measuring threads (one per CPU).
    pub threads: usize,
    /// Samples above the histogram range (counted at the thread's maximum).
    pub overflows: u64,
    /// The command line that ran.
    pub command: String,
}

/// A running cyclictest.
pub struct Cyclictest {
    child: Child,
    command: String,
}

impl Cyclictest {
    /// The arguments of a run.
    pub fn args(cfg: &CyclictestConfig) -> Vec<String> {
        let mut a: Vec<String> = vec![
            "-S".into(),
            "-m".into(),
            "-q".into(),
            format!("-p{}", cfg.priority.clamp(1, 99)),
            format!("-i{}", cfg.interval_us.max(1)),
            format!("-h{}", cfg.histogram_us.max(1)),
        ];
        if let Some(d) = cfg.duration_s {
            a.push(format!("-D{d}"));
        }
        a
    }

    /// Starts cyclictest.
    pub fn spawn(cfg: &CyclictestConfig) -> Result<Self, CyclictestError> {
        let args = Self::args(cfg);
        let child = Command::new("cyclictest")
            .args(&args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(CyclictestError::Spawn)?;
        Ok(Self {
            child,
            command: format!("cyclictest {}", args.join(" ")),
        })
    }

    /// Stops it (SIGINT, which makes it print its histogram) unless it has ended, and
    /// parses its output.
    pub fn finish(mut self) -> Result<CyclictestResult, CyclictestError> {
        if let Ok(None) = self.child.try_wait() {
            // SAFETY: kill(2) on our own child's pid; no memory is involved.
            unsafe {
                libc::kill(self.child.id() as libc::pid_t, libc::SIGINT);
            }
        }
        let mut out = String::new();
        let mut err = String::new();
        if let Some(mut s) = self.child.stdout.take() {
            s.read_to_string(&mut out).map_err(CyclictestError::Io)?;
        }
        if let Some(mut s) = self.child.stderr.take() {
            let _ = s.read_to_string(&mut err);
        }
        let status = self.child.wait().map_err(CyclictestError::Io)?;
        match parse(&out) {
            Some(mut r) => {
                r.command = self.command;
                Ok(r)
            }
            None if !status.success() => Err(CyclictestError::Failed(
                err.lines()
                    .rev()
                    .find(|l| !l.trim().is_empty())
                    .unwrap_or("")
                    .to_string(),
            )),
            None => Err(CyclictestError::NoHistogram),
        }
    }
}

fn numbers(s: &str) -> Vec<u64> {
    s.split_whitespace()
        .filter_map(|t| t.parse().ok())
        .collect()
}

/// Parses the output of `cyclictest -q -h N`: bucket lines `US COUNT COUNT ...` (one
/// count per thread), then `# Max Latencies:` and `# Histogram Overflows:`.
pub fn parse(out: &str) -> Option<CyclictestResult> {
    let mut hist = LatencyHist::new();
    let mut threads = 0;
    let mut maxes: Vec<u64> = Vec::new();
    let mut overflow: Vec<u64> = Vec::new();
    let mut seen_histogram = false;
    for line in out.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix('#') {
            let rest = rest.trim();
            if rest.starts_with("Histogram") && !rest.contains("Overflow") {
                seen_histogram = true;
            } else if let Some(v) = rest.strip_prefix("Max Latencies:") {
                maxes = numbers(v);
            } else if let Some(v) = rest.strip_prefix("Histogram Overflows:") {
                overflow = numbers(v);
            }
            continue;
        }
        let v = numbers(line);
        if v.len() < 2 {
            continue;
        }
        threads = threads.max(v.len() - 1);
        for &n in &v[1..] {
            if n > 0 {
                hist.record_n(v[0] * 1000, n);
            }
        }
    }
    if !seen_histogram {
        return None;
    }
    for (i, &n) in overflow.iter().enumerate() {
        if n > 0 {
            let at = maxes.get(i).copied().unwrap_or(0);
            hist.record_n(at * 1000, n);
        }
    }
    // The largest sample is the largest thread maximum (a bucketed sample is never
    // above it; an overflow is recorded at it above).
    if let Some(&m) = maxes.iter().max()
        && m * 1000 > hist.quantile_ns(1.0)
    {
        hist.record_ns(m * 1000);
    }
    Some(CyclictestResult {
        hist,
        threads: threads.max(maxes.len()),
        overflows: overflow.iter().sum(),
        command: String::new(),
    })
}

/// True when a `cyclictest` binary is on the `PATH`.
pub fn available() -> bool {
    std::env::var_os("PATH").is_some_and(|p| {
        std::env::split_paths(&p).any(|d| {
            let f = d.join("cyclictest");
            f.is_file()
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "# /dev/cpu_dma_latency set to 0us
# Histogram
000014 000000\t000001
000020 000010\t000006
000030 000005\t000000
# Total: 000000016 000000008
# Min Latencies: 00020 00014
# Avg Latencies: 00025 00021
# Max Latencies: 07013 00020
# Histogram Overflows: 00001 00000
# Histogram Overflow at cycle number:
# Thread 0: 01320
";

    #[test]
    fn parses_buckets_overflows_and_max() {
        let r = parse(SAMPLE).unwrap();
        assert_eq!(r.threads, 2);
        assert_eq!(r.overflows, 1);
        // 1 + 16 + 5 bucketed samples, the overflow at 7013 us.
        assert_eq!(r.hist.len(), 23);
        let d = r.hist.dist();
        assert!((d.max_us - 7013.0).abs() < 8.0, "{d:?}");
        assert!((d.p50_us - 20.0).abs() < 0.5, "{d:?}");
    }

    #[test]
    fn no_histogram_is_none() {
        assert!(parse("T: 0 ( 1) P:80 I:1000 C: 10 Min: 1 Act: 2 Avg: 3 Max: 4\n").is_none());
    }

    #[test]
    fn arguments_carry_period_and_priority() {
        let a = Cyclictest::args(&CyclictestConfig {
            interval_us: 1000,
            priority: 80,
            duration_s: Some(5),
            histogram_us: 20_000,
        });
        assert!(a.contains(&"-p80".to_string()) && a.contains(&"-i1000".to_string()));
        assert!(a.contains(&"-D5".to_string()));
    }
}
