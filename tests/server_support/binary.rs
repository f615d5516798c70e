//! The real `grasp-force serve` binary as a child process on a loopback port: started
//! with the flags a caller sets, found by the address it logs (no port race), stopped by
//! SIGTERM or killed on drop; and its resident memory from /proc. Shared by the server
//! tests that need the process itself (signals) and, through `#[path]`, by the soak and
//! latency benches.

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;

/// The flags a bench passes to `grasp-force serve`, in order; a later `set` of the same
/// flag replaces the earlier value, and `GRASP_FORCE_BENCH_ARGS` (whitespace-separated,
/// e.g. `--max-connections 4096` once that flag exists) is appended last, so a flag this
/// file does not know about can still be raised without editing it.
#[derive(Debug, Clone, Default)]
pub struct ServerFlags(Vec<(String, String)>);

impl ServerFlags {
    pub fn set(mut self, flag: &str, value: impl ToString) -> ServerFlags {
        let value = value.to_string();
        match self.0.iter_mut().find(|(name, _)| name == flag) {
            Some(entry) => entry.1 = value,
            None => self.0.push((flag.to_owned(), value)),
        }
        self
    }

    pub fn args(&self) -> Vec<String> {
        let mut args: Vec<String> = self
            .0
            .iter()
            .flat_map(|(flag, value)| [flag.clone(), value.clone()])
            .collect();
        if let Ok(extra) = std::env::var("GRASP_FORCE_BENCH_ARGS") {
            args.extend(extra.split_whitespace().map(str::to_owned));
        }
        args
    }
}

/// A running `grasp-force serve` child.
pub struct Server {
    pub child: Child,
    pub addr: SocketAddr,
    /// Log lines at WARN or ERROR, for the report.
    pub complaints: Arc<Mutex<Vec<String>>>,
}

impl Server {
    /// Starts the binary on 127.0.0.1 with a port the kernel picks, and waits until it
    /// says where it listens (its JSON log line), so there is no port race.
    pub fn spawn(flags: &ServerFlags) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_grasp-force"))
            .arg("serve")
            .args(["--addr", "127.0.0.1:0", "--log-format", "json"])
            .args(flags.args())
            // Per-request lines would cost the server more CPU than the work itself.
            .env(
                "RUST_LOG",
                "warn,grasp_force::server=info,grasp_force::server::runner=warn",
            )
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start grasp-force serve");
        let stdout = child.stdout.take().expect("a piped stdout");
        let complaints = Arc::new(Mutex::new(Vec::new()));
        let (found, addr) = std::sync::mpsc::channel();
        let kept = complaints.clone();
        std::thread::spawn(move || {
            let mut found = Some(found);
            // The pipe must be drained for the server's whole life, or its logging blocks.
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let Ok(record) = serde_json::from_str::<Value>(&line) else {
                    continue;
                };
                if let Some(addr) = record["addr"].as_str()
                    && record["message"] == "listening"
                    && let Some(sender) = found.take()
                {
                    let _ = sender.send(addr.parse::<SocketAddr>().expect("an address"));
                }
                if matches!(record["level"].as_str(), Some("WARN" | "ERROR")) {
                    kept.lock().unwrap().push(line);
                }
            }
        });
        let addr = match addr.recv_timeout(Duration::from_secs(30)) {
            Ok(addr) => addr,
            Err(_) => {
                // No `Server` yet to kill it on drop: do not leave it running.
                let _ = child.kill();
                let _ = child.wait();
                panic!("the server did not log its address within 30 s");
            }
        };
        Server {
            child,
            addr,
            complaints,
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }

    /// Sends SIGTERM.
    pub fn terminate(&self) {
        let pid = libc::pid_t::try_from(self.pid()).expect("a pid fits pid_t");
        // SAFETY: kill has no memory-safety preconditions; the pid is our own child's.
        let result = unsafe { libc::kill(pid, libc::SIGTERM) };
        assert_eq!(result, 0, "kill(SIGTERM) failed");
    }

    /// Waits for the child to exit, polling, at most `limit`.
    pub fn wait_exit(&mut self, limit: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + limit;
        loop {
            if let Some(status) = self.child.try_wait().expect("wait on the child") {
                return Some(status);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A field of /proc/<pid>/status in KiB (`VmRSS`, `VmHWM`).
pub fn proc_status_kib(pid: u32, field: &str) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status.lines().find_map(|line| {
        let rest = line.strip_prefix(field)?.strip_prefix(':')?;
        rest.trim().strip_suffix("kB")?.trim().parse().ok()
    })
}
