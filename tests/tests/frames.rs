//! Frames written on one raw socket arrive on another socket of the same vcan interface with
//! identical identifier, format, DLC/length, flags and data: classic standard, extended and
//! remote frames, and CAN FD frames of every valid length.

use socketcan::{CanFdSocket, CanSocket, Socket};
use vcan_tests::{PlainFrame, vcan, vcan_fd};

fn send_classic(tx: &CanSocket, frame: &PlainFrame) {
    tx.write_frame(&frame.to_classic())
        .expect("write classic frame");
}

fn receive(rx: &CanFdSocket) -> PlainFrame {
    let any = rx.read_frame().expect("frame within the read timeout");
    PlainFrame::from_socketcan(&any).expect("a data, remote or FD frame, not an error frame")
}

fn pattern(len: usize, seed: u8) -> Vec<u8> {
    (0..len)
        .map(|i| seed.wrapping_add((i as u8).wrapping_mul(37)))
        .collect()
}

#[test]
fn standard_and_extended_frames_arrive_identical() {
    let iface = vcan("amb-frames");
    let tx = iface.socket();
    let rx = iface.fd_socket();
    let mut sent = Vec::new();
    for len in 0..=8 {
        sent.push(PlainFrame::standard(
            0x100 + len as u16,
            &pattern(len, 0xA0),
        ));
        sent.push(PlainFrame::extended(
            0x1ABC_D000 + len as u32,
            &pattern(len, 0x0F),
        ));
    }
    // Identifier edges of both formats.
    sent.push(PlainFrame::standard(0x000, &[0x00]));
    sent.push(PlainFrame::standard(0x7FF, &[0xFF; 8]));
    sent.push(PlainFrame::extended(0x0000_0000, &[0x01]));
    sent.push(PlainFrame::extended(0x1FFF_FFFF, &[0xFE; 8]));
    // An extended frame whose id fits 11 bits must stay extended.
    sent.push(PlainFrame::extended(0x123, &[0x12, 0x34]));

    for frame in &sent {
        send_classic(&tx, frame);
        let got = receive(&rx);
        assert_eq!(&got, frame, "frame changed on the way");
    }
}

#[test]
fn remote_frames_keep_their_dlc() {
    let iface = vcan("amb-remote");
    let tx = iface.socket();
    let rx = iface.socket();
    for (id, ext, dlc) in [(0x321, false, 0), (0x321, false, 8), (0x1234_5678, true, 3)] {
        let frame = PlainFrame::remote(id, ext, dlc);
        tx.write_frame(&frame.to_classic())
            .expect("write remote frame");
        let got = rx.read_frame().expect("frame within the read timeout");
        assert_eq!(PlainFrame::from_socketcan(&got.into()), Some(frame));
    }
}

#[test]
fn fd_frames_of_every_length_arrive_identical() {
    let iface = vcan_fd("amb-fd");
    let tx = iface.fd_socket();
    let rx = iface.fd_socket();
    let lengths = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];
    for (i, &len) in lengths.iter().enumerate() {
        let (brs, esi) = (i % 2 == 0, i % 3 == 0);
        for frame in [
            PlainFrame::fd(0x0F0 + i as u32, false, &pattern(len, i as u8), brs, esi),
            PlainFrame::fd(
                0x1F00_0000 + i as u32,
                true,
                &pattern(len, !(i as u8)),
                brs,
                esi,
            ),
        ] {
            tx.write_frame(&frame.to_socketcan())
                .expect("write FD frame");
            assert_eq!(receive(&rx), frame, "FD frame changed on the way");
        }
    }
}

#[test]
fn classic_socket_sees_classic_frames_but_never_fd_frames() {
    let iface = vcan_fd("amb-mixed");
    let tx = iface.fd_socket();
    let classic_rx = iface.socket();
    let fd_rx = iface.fd_socket();
    let fd = PlainFrame::fd(0x200, false, &[0x55; 16], true, false);
    let classic = PlainFrame::standard(0x201, &[1, 2, 3]);
    tx.write_frame(&fd.to_socketcan()).expect("write FD frame");
    tx.write_frame(&classic.to_socketcan())
        .expect("write classic frame");
    // The FD socket gets both, in order; the classic socket only the classic one.
    assert_eq!(receive(&fd_rx), fd);
    assert_eq!(receive(&fd_rx), classic);
    let got = classic_rx
        .read_frame()
        .expect("classic frame within the read timeout");
    assert_eq!(PlainFrame::from_socketcan(&got.into()), Some(classic));
}

#[test]
fn fd_frame_is_refused_on_a_classic_interface() {
    let iface = vcan("amb-nofd");
    let tx = iface.fd_socket();
    let frame = PlainFrame::fd(0x300, false, &[0xAA; 12], false, false);
    let result = tx.write_frame(&frame.to_socketcan());
    assert!(
        result.is_err(),
        "an MTU-16 interface accepted a 12-byte FD frame"
    );
}
