//! The AMB controller on a Cortex-M4F, in `qemu-system-arm -M mps2-an386`.
//!
//! **Design: a plain SysTick interrupt and an idle loop**, no RTIC: there are exactly two
//! contexts and they share nothing but `controller::link`'s wait-free queues and a few
//! atomics, so there is no resource to lock and a priority-ceiling framework would add nothing
//! but a dependency. The 10 kHz SysTick exception (`sample`) owns the controller's interrupt
//! half (`Realtime`): measurement, step, command, the step's report enqueued for telemetry.
//! The idle loop (`script`) owns the background half and the CAN node: requests, building new
//! coefficients (f64, `tan`), storage, telemetry frames. A tuning reaches the interrupt through
//! the link at a period boundary, so a parameter change never delays a step.
//!
//! The run, all of it checked (`@fw check` lines, exit status 1 if any fails):
//! 1. paint the stack; replay the determinism trace and print its outputs;
//! 2. start the sample interrupt (one period = 15,000 instructions: `firmware_core::report`);
//!    the scripted host lifts the rotor off, checks the node's answers, sends 16 malformed
//!    frames, and measures the 50 Hz displacement under PID, DOB and CDOB; the rejection
//!    must match the simulator's linear model;
//! 3. stop the interrupt, time the background's work alone (`bench`);
//! 4. print every figure and the stack's high-water mark, exit.
#![no_std]
#![no_main]

#[macro_use]
mod out;
mod bench;
mod node_slot;
mod sample;
mod script;
mod stack;
mod timer;

use core::sync::atomic::Ordering;

use controller::Controller;
use controller::link::Link;
use controller::node::Node;
use cortex_m_semihosting::debug;
use firmware_core::generated::{PID_AMPLITUDE_M, PLANT, RATIO_CDOB, RATIO_DOB};
use firmware_core::host::ScriptedHost;
use firmware_core::mailbox::Mailbox;
use firmware_core::plant::Rotor;
use firmware_core::report::Item;
use firmware_core::{replay, store};

use out::Verdicts;
use sample::{HANDOFF, Loop, PERIODS, RETURNED, STOP, STOPPED};
use script::{IMAGE_KEY, Idle, NODE};

/// Relative tolerance of the 50 Hz figures against the linear model (docs/performance.md).
const REJECTION_TOLERANCE: f32 = 0.01;
/// The interrupt's worst case must stay under this share of the 15,000-cycle period.
const BUDGET_SHARE: f32 = 0.20;
const BUDGET_CYCLES: f32 = 15_000.0;

#[cortex_m_rt::entry]
fn main() -> ! {
    stack::paint();
    let ok = run();
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::wfi();
    }
}

fn run() -> bool {
    let mut v = Verdicts::default();
    let Some(cp) = cortex_m::Peripherals::take() else {
        report!("panic core peripherals taken twice");
        return false;
    };

    // 1. the determinism trace, on the target's arithmetic
    let replayed = replay::replay(|k, o| {
        report!("trace {k} {:08x} {:08x}", o.u.to_bits(), o.d_hat.to_bits());
    });
    v.check("replay", replayed.is_ok(), format_args!("{replayed:?}"));

    // 2. the live run: node and background here, the controller's realtime half in SysTick.
    // The node (with the capture's 24 KiB ring) lives in a static, built there once: on the
    // stack and moved into `Idle` it took the stack's high-water mark from 25 to 75-89 KiB.
    let Some(node) =
        node_slot::place(|ring| Node::with_capture_ring(NODE, store::landed_until_enabled(), ring))
    else {
        return false;
    };
    // The end-of-line provisioning step (docs/security.md): local code, not a bus request.
    node.set_security_key(Some(IMAGE_KEY));
    let ctl = match Controller::new(&node.boot_params()) {
        Ok(c) => c.landed(),
        Err(e) => {
            v.check("boot_params", false, format_args!("{e:?}"));
            return false;
        }
    };
    // SAFETY-free 'static: the link lives in a static the singleton hands out exactly once
    let Some(link) = cortex_m::singleton!(: Link = Link::new()) else {
        return false;
    };
    let (rt, bg) = link.split(ctl);
    let mut syst = cp.SYST;
    timer::configure_sample_interrupt(&mut syst);
    let l = Loop::new(syst, rt, Rotor::landed(PLANT));
    critical_section::with(|cs| *HANDOFF.borrow_ref_mut(cs) = Some(l));
    // the handler's first run takes the loop and starts the periods
    cortex_m::peripheral::SCB::set_pendst();
    let mut idle = Idle {
        node,
        bg,
        bus: Mailbox::new(),
        host: ScriptedHost::new(NODE, IMAGE_KEY),
    };
    let levitated = idle.session(&mut v);
    STOP.store(true, Ordering::Release);
    while !STOPPED.load(Ordering::Acquire) {
        // sleep until the next interrupt (a `yield` spin would make QEMU leave its
        // translated code on every iteration)
        cortex_m::asm::wfi();
    }
    let Some(mut l) = critical_section::with(|cs| RETURNED.borrow_ref_mut(cs).take()) else {
        return false;
    };
    let periods = PERIODS.load(Ordering::Acquire);
    timer::free_running(&mut l.syst);

    // the 50 Hz rejection against the simulator's linear model
    if levitated {
        let amp = l.lockin.map(|w| w.amplitude().unwrap_or(f32::NAN));
        let [pid, dob, cdob] = amp;
        out::value("pid_amplitude_m", pid);
        out::value("dob_amplitude_m", dob);
        out::value("cdob_amplitude_m", cdob);
        let close = |x: f32, want: f32| (x / want - 1.0).abs() <= REJECTION_TOLERANCE;
        v.check(
            "pid_amplitude",
            close(pid, PID_AMPLITUDE_M),
            format_args!(
                "{:.2} um, linear model {:.2} um, tolerance {:.0} %",
                pid * 1e6,
                PID_AMPLITUDE_M * 1e6,
                REJECTION_TOLERANCE * 100.0
            ),
        );
        for (name, x, want) in [
            ("rejection_dob", dob / pid, RATIO_DOB),
            ("rejection_cdob", cdob / pid, RATIO_CDOB),
        ] {
            v.check(
                name,
                close(x, want),
                format_args!(
                    "displacement ratio to PID {x:.5} (factor {:.2}), linear model {want:.5} (factor {:.2}), tolerance {:.0} %",
                    1.0 / x,
                    1.0 / want,
                    REJECTION_TOLERANCE * 100.0
                ),
            );
        }
        v.check(
            "no_touchdown_levitating",
            l.touchdowns_levitating == 0,
            format_args!("touchdowns={}", l.touchdowns_levitating),
        );
    }

    // 3. the background alone
    bench::run(&mut idle, &mut l, periods, &mut v);

    // 4. the figures
    let s = &l.stats;
    for (item, stats) in [
        (Item::StepPid, &s.step[0]),
        (Item::StepDob, &s.step[1]),
        (Item::StepCdob, &s.step[2]),
        (Item::StepInstall, &s.step_install),
        (Item::Interrupt, &s.interrupt),
        (Item::InterruptEntry, &s.entry),
        (Item::Plant, &s.plant),
    ] {
        out::stat(item, stats);
    }
    let worst = s.interrupt.max as f32 / firmware_core::report::TICKS_PER_INSTRUCTION as f32;
    v.check(
        "interrupt_budget",
        worst <= BUDGET_SHARE * BUDGET_CYCLES && s.overruns == 0,
        format_args!(
            "worst {worst:.0} instructions = {:.1} % of {BUDGET_CYCLES:.0} (limit {:.0} %), {} overruns",
            100.0 * worst / BUDGET_CYCLES,
            100.0 * BUDGET_SHARE,
            s.overruns
        ),
    );
    v.check(
        "reports_dropped",
        l.rt.reports_dropped() == 0,
        format_args!("dropped={}", l.rt.reports_dropped()),
    );
    out::value("periods", periods as f32);
    out::value("stack_bytes", stack::high_water_bytes() as f32);
    out::value(
        "node_bytes",
        core::mem::size_of::<node_slot::TheNode>() as f32,
    );
    out::value("stack_region_bytes", stack::size_bytes() as f32);
    let ok = v.all_ok();
    report!("end {}", if ok { "ok" } else { "FAIL" });
    ok
}

/// Reports the panic over semihosting and ends the emulation with a failure status.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    report!("panic {info}");
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
