//! The identification through the node: bad requests refused, changing nothing; a run to the
//! end; the excitation stopped by a mode change and by the host's comm timeout.

use proto::sysid::{SysidAbort, SysidPhase, SysidStatus, amplitude_code, freq_code};

use super::*;

fn start(b: &mut Bench, freq_hz: f64, amplitude_v: f64, periods: u8) -> Reply<'static> {
    b.reply(Op::SysidStart {
        freq: freq_code(freq_hz).unwrap(),
        amplitude: amplitude_code(amplitude_v).unwrap(),
        periods,
    })
}

fn status(b: &mut Bench) -> SysidStatus {
    match b.reply(Op::SysidStatus) {
        Reply::Sysid(s) => s,
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_requests_are_refused_and_change_nothing() {
    let mut b = Bench::new();
    b.steps(2);
    assert_eq!(
        start(&mut b, 100.0, 0.02, 10),
        Reply::Error(ErrorCode::NoSession),
        "no excitation without a host session to time out"
    );
    b.open_session(7);
    let cases = [
        (4600.0, 0.02, 10, ErrorCode::BeyondNyquist),
        (0.5, 0.02, 10, ErrorCode::BeyondNyquist),
        (100.0, 0.3, 10, ErrorCode::AmplitudeOutOfRange),
        (100.0, 0.0, 10, ErrorCode::AmplitudeOutOfRange),
        (100.0, 0.02, 0, ErrorCode::OutOfRange),
        (1.0, 0.02, 11, ErrorCode::OutOfRange),
    ];
    for (f, a, n, code) in cases {
        let refused_before = b.node.counters().refused_writes;
        assert_eq!(
            start(&mut b, f, a, n),
            Reply::Error(code),
            "{f} Hz {a} V {n}"
        );
        assert_eq!(b.node.counters().refused_writes, refused_before + 1);
        b.steps(3);
        assert_eq!(b.ctl().sysid().phase, SysidPhase::Idle, "{f} Hz {a} V {n}");
        assert_eq!(status(&mut b).phase, SysidPhase::Idle);
    }
    // landed: nothing to identify
    assert!(matches!(b.reply(Op::Land), Reply::Value { .. }));
    b.steps(3000);
    assert_ne!(b.ctl().bearing_state(), BearingState::Levitating);
    assert_eq!(
        start(&mut b, 100.0, 0.02, 10),
        Reply::Error(ErrorCode::NotLevitating)
    );
    b.steps(3);
    assert_eq!(b.ctl().sysid().phase, SysidPhase::Idle);
}

#[test]
fn a_run_adds_the_sine_and_ends_with_its_phasors() {
    let mut b = Bench::new();
    b.steps(2);
    b.open_session(7);
    // PID: with the bench's still measurement an observer would take the sine for a
    // disturbance (the current does not follow it) and cancel it
    assert!(matches!(
        b.reply(Op::SetMode(Mode::Pid)),
        Reply::Value { .. }
    ));
    b.steps(2);
    let Reply::Sysid(s) = start(&mut b, 500.0, 0.02, 5) else {
        panic!()
    };
    assert_eq!(s.phase, SysidPhase::Settling);
    assert_eq!(s.steps.0, 100);
    assert!(s.running());
    b.step();
    let settle = proto::catalogue::defaults::SYSID_SETTLE_MS as usize * 10;
    b.steps(settle);
    assert_eq!(b.ctl().sysid().phase, SysidPhase::Measuring);
    b.steps(100);
    let s = status(&mut b);
    assert_eq!(s.phase, SysidPhase::Done, "{s:?}");
    assert_eq!(s.measured.0, 100);
    assert!((SysidStatus::f(s.freq_hz) - 500.0).abs() < 1e-3);
    // the bench holds the measurement still: u is the PID's constant plus the sine
    let [_, _, (re, im)] = s.phasors();
    assert!((re.hypot(im) - 0.02).abs() < 1e-4, "{re} {im}");
    assert!(im.abs() < 1e-4, "in phase with sin θ: {re} {im}");
    // excitation off after the end
    let u0 = b.ctl().sample().u;
    b.steps(7);
    assert_eq!(b.ctl().sample().u, u0);
}

#[test]
fn a_mode_change_and_the_comm_timeout_stop_the_excitation() {
    let mut b = Bench::new();
    b.steps(2);
    b.open_session(7);
    // PID for the runs: the bench has no plant, so under CDOB the observers drift to the
    // current limit within about 0.1 s (a saturation fault would end the second run); the
    // switch to CDOB and back each wait for the guard's check
    assert!(matches!(
        b.reply(Op::SetMode(Mode::Pid)),
        Reply::Value { .. }
    ));
    assert!(matches!(start(&mut b, 50.0, 0.02, 10), Reply::Sysid(_)));
    b.steps(20);
    assert!(b.ctl().sysid().phase.running());
    assert!(matches!(
        b.reply(Op::SetMode(Mode::Cdob)),
        Reply::Value { .. }
    ));
    b.steps(3);
    assert_eq!(b.ctl().sysid().phase, SysidPhase::Aborted);
    assert_eq!(b.ctl().sysid().abort, SysidAbort::ModeChanged);
    assert!(matches!(
        b.reply(Op::SetMode(Mode::Pid)),
        Reply::Value { .. }
    ));

    // 10 periods at 5 Hz: 2 s, longer than the timeout
    assert!(matches!(start(&mut b, 5.0, 0.02, 10), Reply::Sysid(_)));
    assert_eq!(
        start(&mut b, 5.0, 0.02, 10),
        Reply::Error(ErrorCode::SysidRunning)
    );
    // the host goes silent: no keep-alive past comm_timeout_ms
    let timeout = proto::catalogue::defaults::COMM_TIMEOUT_MS as usize * 10;
    b.steps(timeout + 10);
    assert!(!b.node.session_open());
    assert_eq!(b.ctl().sysid().phase, SysidPhase::Aborted);
    assert_eq!(
        b.ctl().sysid().abort,
        SysidAbort::CommTimeout,
        "{:?}",
        b.ctl().faults()
    );
    let u0 = b.ctl().sample().u;
    b.steps(7);
    assert_eq!(b.ctl().sample().u, u0, "no sine any more");
}
