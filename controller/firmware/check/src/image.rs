//! Builds the image and runs it in `qemu-system-arm`.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail, ensure};

use crate::repo_root;
use crate::report::Report;

/// The image's crate (its own workspace), from the repository's root.
pub const IMAGE_DIR: &str = "controller/firmware/image";
/// Where the image is built, from the repository's root (inside the git-ignored `target/`).
pub const TARGET_DIR: &str = "target/firmware";
/// The Rust target of the image.
pub const TARGET: &str = "thumbv7em-none-eabihf";
/// The emulator's arguments before the image's path: the MPS2 AN386 board (Cortex-M4 with
/// FPU), output and exit status over semihosting, and one instruction = 2^6 ns of virtual
/// time, not slowed to real time and never sleeping, so SysTick counts instructions and a run
/// is the same on every machine.
pub const QEMU_ARGS: [&str; 14] = [
    "-M",
    "mps2-an386",
    "-cpu",
    "cortex-m4",
    "-nographic",
    "-monitor",
    "none",
    "-serial",
    "none",
    "-semihosting-config",
    "enable=on,target=native",
    "-icount",
    "shift=6,align=off,sleep=off",
    "-kernel",
];
/// The longest a run may take before it is killed (about 10 s warm on a shared 2-core host).
pub const QEMU_TIMEOUT: Duration = Duration::from_secs(180);

/// Static memory of the image, bytes (from the ELF's section headers).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sizes {
    /// Flash: code, read-only data, the vector table and the initial values of `.data`.
    pub flash: u64,
    /// RAM: `.data`, `.bss` and `.uninit` (the stack comes on top).
    pub ram: u64,
}

/// One run of the image.
#[derive(Debug)]
pub struct Run {
    /// What the image printed.
    pub stdout: String,
    /// QEMU's exit status (semihosting `exit`).
    pub status: ExitStatus,
    /// Exit status 0.
    pub status_ok: bool,
    /// The parsed report.
    pub report: Report,
    /// Flash and RAM of the ELF that ran.
    pub sizes: Sizes,
}

/// Builds the release image; returns the ELF's path.
pub fn build() -> Result<PathBuf> {
    let root = repo_root();
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.args(["build", "--release", "--quiet"])
        .current_dir(root.join(IMAGE_DIR))
        .env("CARGO_TARGET_DIR", root.join(TARGET_DIR));
    // an outer cargo's or the user's flags would replace the image's linker script flags
    for v in [
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_BUILD_TARGET",
        "CARGO_BUILD_RUSTFLAGS",
    ] {
        cmd.env_remove(v);
    }
    // The image's panic locations name source paths; remapped, its size (in the generated
    // docs/performance.md) is the same whatever directory or CARGO_HOME the checkout has.
    let cargo_home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")));
    let mut flags = vec![
        "-C".to_string(),
        "link-arg=-Tlink.x".to_string(),
        format!(
            "--remap-path-prefix={}=/amb-pump",
            canonical(&root).display()
        ),
    ];
    if let Some(home) = cargo_home {
        flags.push(format!(
            "--remap-path-prefix={}=/cargo",
            canonical(&home).display()
        ));
    }
    cmd.env("CARGO_ENCODED_RUSTFLAGS", flags.join("\x1f"));
    let status = cmd.status().context(
        "running cargo for the image (the Rust target thumbv7em-none-eabihf is needed: \
         rustup target add thumbv7em-none-eabihf)",
    )?;
    ensure!(status.success(), "building the image failed ({status})");
    Ok(root
        .join(TARGET_DIR)
        .join(TARGET)
        .join("release/amb-firmware"))
}

/// `path` with `..` resolved, as rustc sees the sources (falls back to `path`).
fn canonical(path: &Path) -> PathBuf {
    path.canonicalize().unwrap_or_else(|_| path.to_path_buf())
}

/// Runs `elf` under QEMU, with [`QEMU_TIMEOUT`].
pub fn run(elf: &Path) -> Result<(String, ExitStatus)> {
    let mut child = Command::new("qemu-system-arm")
        .args(QEMU_ARGS)
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .context("starting qemu-system-arm (Debian: apt-get install qemu-system-arm; tools/test-all installs it)")?;
    let mut out = child.stdout.take().expect("piped");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        out.read_to_string(&mut s).map(|_| s)
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if start.elapsed() > QEMU_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            bail!("the image did not finish within {QEMU_TIMEOUT:?}: killed");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stdout = reader
        .join()
        .map_err(|_| anyhow::anyhow!("reader thread panicked"))??;
    Ok((stdout, status))
}

/// Builds and runs the image, parses its report.
pub fn build_and_run() -> Result<Run> {
    let elf = build()?;
    let sizes = sizes(&elf)?;
    let (stdout, status) = run(&elf)?;
    let report = Report::parse(&stdout)?;
    Ok(Run {
        status_ok: status.success(),
        stdout,
        status,
        report,
        sizes,
    })
}

/// Flash and RAM from the section headers of a 32-bit little-endian ELF.
pub fn sizes(elf: &Path) -> Result<Sizes> {
    let b = std::fs::read(elf).with_context(|| format!("reading {}", elf.display()))?;
    ensure!(
        b.len() > 52 && &b[..4] == b"\x7fELF" && b[4] == 1 && b[5] == 1,
        "{} is no 32-bit little-endian ELF",
        elf.display()
    );
    let u16_at = |o: usize| u16::from_le_bytes([b[o], b[o + 1]]) as usize;
    let u32_at = |o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    let (shoff, shentsize, shnum) = (u32_at(0x20) as usize, u16_at(0x2E), u16_at(0x30));
    ensure!(
        shoff + shentsize * shnum <= b.len(),
        "truncated section headers"
    );
    const SHF_WRITE: u32 = 1;
    const SHF_ALLOC: u32 = 2;
    const SHT_NOBITS: u32 = 8;
    let mut s = Sizes::default();
    for k in 0..shnum {
        let h = shoff + k * shentsize;
        let (ty, flags, size) = (u32_at(h + 4), u32_at(h + 8), u64::from(u32_at(h + 20)));
        if flags & SHF_ALLOC == 0 {
            continue;
        }
        if flags & SHF_WRITE != 0 {
            s.ram += size;
        }
        if ty != SHT_NOBITS {
            s.flash += size; // code, rodata, and .data's load image
        }
    }
    Ok(s)
}
