//! Running other programs from a test: the workspace's binaries (via `AMB_BIN_DIR`) and
//! can-utils, always with a timeout and with their output captured.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Path of the workspace binary `name` (`"vcan-sim"`, `"host-tool"`).
///
/// Looks in `AMB_BIN_DIR` (set by `tools/vcan-run`: the musl build in the VM, `target/debug` on
/// the host); without it, in the Cargo target folder this test executable was built into.
/// Panics when the binary is not there, saying how to build it.
pub fn bin_path(name: &str) -> PathBuf {
    let dir = match std::env::var_os("AMB_BIN_DIR") {
        Some(dir) => PathBuf::from(dir),
        // target/<profile>/deps/<test exe> -> target/<profile>
        None => std::env::current_exe()
            .ok()
            .and_then(|exe| Some(exe.parent()?.parent()?.to_path_buf()))
            .unwrap_or_default(),
    };
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "binary {name} not found in {} (AMB_BIN_DIR): build it with `cargo build -p {name}` or run \
         the tests with tools/vcan-run",
        dir.display()
    );
    path
}

/// Path of the can-utils program `tool` (`"candump"`, `"cansend"`, `"isotpsend"`, ...) found on
/// `PATH`; panics when can-utils is not installed.
pub fn can_util(tool: &str) -> PathBuf {
    find_on_path(tool).unwrap_or_else(|| {
        panic!(
            "can-utils program {tool} not found on PATH: install can-utils (tools/test-all does)"
        )
    })
}

fn find_on_path(tool: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(tool))
        .find(|p| p.is_file())
}

/// Runs `cmd` to completion with captured output; kills it and panics after `timeout`.
pub fn run(cmd: &mut Command, timeout: Duration) -> Output {
    Background::spawn(cmd).finish(timeout)
}

/// Runs `cmd` like [`run`] and returns its standard output as text; panics (showing the
/// standard error) when it exits unsuccessfully.
pub fn run_ok(cmd: &mut Command, timeout: Duration) -> String {
    let shown = format!("{cmd:?}");
    let out = run(cmd, timeout);
    assert!(
        out.status.success(),
        "{shown} failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap_or_else(|e| panic!("{shown} printed non-UTF-8: {e}"))
}

/// A program running beside the test, its standard output and error collected as they come.
/// Killed when dropped, so a failing test leaves nothing running.
pub struct Background {
    shown: String,
    child: Child,
    stdout: Collector,
    stderr: Collector,
}

struct Collector {
    buf: Arc<Mutex<Vec<u8>>>,
    thread: Option<JoinHandle<()>>,
}

impl Collector {
    fn start(mut source: impl Read + Send + 'static) -> Self {
        let buf = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&buf);
        let thread = std::thread::spawn(move || {
            let mut chunk = [0u8; 4096];
            while let Ok(n) = source.read(&mut chunk) {
                if n == 0 {
                    break;
                }
                sink.lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .extend_from_slice(&chunk[..n]);
            }
        });
        Self {
            buf,
            thread: Some(thread),
        }
    }

    fn snapshot(&self) -> Vec<u8> {
        self.buf.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    fn finish(mut self) -> Vec<u8> {
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.snapshot()
    }
}

impl Background {
    /// Starts `cmd` with standard input closed and standard output and error captured; panics
    /// when it cannot be started.
    pub fn spawn(cmd: &mut Command) -> Self {
        let shown = format!("{cmd:?}");
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {shown}: {e}"));
        let stdout = Collector::start(child.stdout.take().expect("piped stdout"));
        let stderr = Collector::start(child.stderr.take().expect("piped stderr"));
        Self {
            shown,
            child,
            stdout,
            stderr,
        }
    }

    /// Standard output so far, as text (lossy).
    pub fn stdout_so_far(&self) -> String {
        String::from_utf8_lossy(&self.stdout.snapshot()).into_owned()
    }

    /// Standard error so far, as text (lossy).
    pub fn stderr_so_far(&self) -> String {
        String::from_utf8_lossy(&self.stderr.snapshot()).into_owned()
    }

    /// Exit status if the program has ended.
    pub fn try_status(&mut self) -> Option<ExitStatus> {
        self.child.try_wait().expect("poll child")
    }

    /// Waits until standard output contains `text`; panics (showing both outputs) after
    /// `timeout` or when the program ends first.
    pub fn wait_for_stdout(&mut self, text: &str, timeout: Duration) {
        let start = Instant::now();
        while !self.stdout_so_far().contains(text) {
            if let Some(status) = self.try_status() {
                // Its last output may still be in the pipe.
                std::thread::sleep(Duration::from_millis(50));
                assert!(
                    self.stdout_so_far().contains(text),
                    "{} ended ({status}) without printing {text:?}; stdout: {}; stderr: {}",
                    self.shown,
                    self.stdout_so_far(),
                    self.stderr_so_far()
                );
                return;
            }
            assert!(
                start.elapsed() < timeout,
                "{} did not print {text:?} within {timeout:?}; stdout: {}; stderr: {}",
                self.shown,
                self.stdout_so_far(),
                self.stderr_so_far()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits for the program to end by itself and returns its output; kills it and panics
    /// (showing what it printed) after `timeout`.
    pub fn finish(mut self, timeout: Duration) -> Output {
        let start = Instant::now();
        let status = loop {
            if let Some(status) = self.try_status() {
                break status;
            }
            if start.elapsed() >= timeout {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!(
                    "{} did not finish within {timeout:?}; stdout: {}; stderr: {}",
                    self.shown,
                    self.stdout_so_far(),
                    self.stderr_so_far()
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        self.collect(status)
    }

    /// Asks the program to stop (SIGTERM), then waits for it like [`Background::finish`].
    pub fn terminate(self, timeout: Duration) -> Output {
        let pid = nix::unistd::Pid::from_raw(i32::try_from(self.child.id()).expect("pid"));
        // It may have ended already; `finish` then reports how.
        let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
        self.finish(timeout)
    }

    /// Stops the program (SIGKILL) and returns what it printed.
    pub fn kill(mut self) -> Output {
        let _ = self.child.kill();
        let status = self.child.wait().expect("wait for killed child");
        self.collect(status)
    }

    fn collect(mut self, status: ExitStatus) -> Output {
        let stdout = std::mem::replace(&mut self.stdout, Collector::empty()).finish();
        let stderr = std::mem::replace(&mut self.stderr, Collector::empty()).finish();
        Output {
            status,
            stdout,
            stderr,
        }
    }
}

impl Collector {
    fn empty() -> Self {
        Self {
            buf: Arc::default(),
            thread: None,
        }
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

impl std::fmt::Debug for Background {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Background")
            .field("cmd", &self.shown)
            .finish()
    }
}

/// Whether `path` names an executable file (used by the presence tests).
pub fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    path.metadata()
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}
