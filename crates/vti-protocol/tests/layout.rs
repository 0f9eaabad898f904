//! Pins every size and field offset docs/PROTOCOL.md states, so the document stays true.

use std::mem::{offset_of, size_of};
use vti_protocol::*;

#[test]
fn wire_layouts_match_protocol_md() {
    assert_eq!(size_of::<WheelState>(), 144);
    let w = [
        offset_of!(WheelState, version),
        offset_of!(WheelState, wheel_id),
        offset_of!(WheelState, tick),
        offset_of!(WheelState, sim_time_s),
        offset_of!(WheelState, position_m),
        offset_of!(WheelState, orientation_wxyz),
        offset_of!(WheelState, linear_velocity_m_s),
        offset_of!(WheelState, angular_velocity_rad_s),
        offset_of!(WheelState, radius_m),
        offset_of!(WheelState, width_m),
    ];
    assert_eq!(w, [0, 4, 8, 16, 24, 48, 80, 104, 128, 136]);
    assert_eq!(size_of::<ContactHeader>(), 24);
    assert_eq!([offset_of!(ContactHeader, tick), offset_of!(ContactHeader, count), offset_of!(ContactHeader, _pad)], [8, 16, 20]);
    assert_eq!(size_of::<ContactPoint>(), 48);
    assert_eq!(
        [offset_of!(ContactPoint, force_n), offset_of!(ContactPoint, area_m2), offset_of!(ContactPoint, slip_velocity_m_s)],
        [24, 36, 40]
    );
    assert_eq!(size_of::<PatchHeader>(), 72);
    assert_eq!(
        [
            offset_of!(PatchHeader, origin_m),
            offset_of!(PatchHeader, height_datum_m),
            offset_of!(PatchHeader, spacing_m),
            offset_of!(PatchHeader, nx),
            offset_of!(PatchHeader, ny),
            offset_of!(PatchHeader, soil_step),
            offset_of!(PatchHeader, contacts_tick)
        ],
        [16, 32, 40, 48, 52, 56, 64]
    );
    assert_eq!(size_of::<PatchNode>(), 44);
    assert_eq!(offset_of!(PatchNode, surface_stress_pa), 40);
    assert_eq!(
        [
            offset_of!(PatchNode, normal),
            offset_of!(PatchNode, stiffness_pa_m),
            offset_of!(PatchNode, damping_pa_s_m),
            offset_of!(PatchNode, cohesion_pa),
            offset_of!(PatchNode, friction_angle_rad),
            offset_of!(PatchNode, shear_modulus_k_m),
            offset_of!(PatchNode, uscs),
            offset_of!(PatchNode, _pad)
        ],
        [4, 16, 20, 24, 28, 32, 36, 37]
    );
    assert_eq!(size_of::<SoilEnergy>(), 56);
    assert_eq!(
        [
            offset_of!(SoilEnergy, energy_step_j),
            offset_of!(SoilEnergy, energy_total_j),
            offset_of!(SoilEnergy, power_w),
            offset_of!(SoilEnergy, peak_sinkage_m),
            offset_of!(SoilEnergy, soil_step)
        ],
        [16, 24, 32, 40, 48]
    );
    assert_eq!(size_of::<ControlRequest>(), 200);
    assert_eq!(
        [
            offset_of!(ControlRequest, request_id),
            offset_of!(ControlRequest, node_id),
            offset_of!(ControlRequest, pid),
            offset_of!(ControlRequest, wheel_id),
            offset_of!(ControlRequest, client_name),
            offset_of!(ControlRequest, path)
        ],
        [8, 16, 32, 36, 40, 72]
    );
    assert_eq!(size_of::<ControlReply>(), 200);
    assert_eq!(
        [
            offset_of!(ControlReply, node_id),
            offset_of!(ControlReply, status),
            offset_of!(ControlReply, wheel_id),
            offset_of!(ControlReply, tick),
            offset_of!(ControlReply, values),
            offset_of!(ControlReply, message)
        ],
        [16, 32, 36, 40, 48, 80]
    );
}

#[test]
#[allow(unsafe_code, reason = "ZeroCopySend::type_name is an unsafe fn")]
fn type_names_are_stable() {
    use iceoryx2::prelude::ZeroCopySend;
    // SAFETY: type_name only returns the attribute string.
    let names = unsafe {
        [
            WheelState::type_name(),
            ContactHeader::type_name(),
            ContactPoint::type_name(),
            PatchHeader::type_name(),
            PatchNode::type_name(),
            SoilEnergy::type_name(),
            ControlRequest::type_name(),
            ControlReply::type_name(),
        ]
    };
    assert_eq!(
        names,
        [
            "vti::WheelState",
            "vti::ContactHeader",
            "vti::ContactPoint",
            "vti::PatchHeader",
            "vti::PatchNode",
            "vti::SoilEnergy",
            "vti::ControlRequest",
            "vti::ControlReply"
        ]
    );
}

/// The cells of the QoS table row of `topic` in docs/PROTOCOL.md.
fn qos_row(doc: &str, topic: &str) -> Vec<String> {
    let line = doc
        .lines()
        .find(|l| l.starts_with(&format!("| `{topic}` |")))
        .unwrap_or_else(|| panic!("docs/PROTOCOL.md has no QoS row for {topic}"));
    line.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect()
}

fn leading_number(cell: &str) -> usize {
    let digits: String = cell.chars().take_while(|c| c.is_ascii_digit()).collect();
    digits.parse().unwrap_or_else(|_| panic!("not a number: {cell:?}"))
}

#[test]
fn protocol_md_states_this_version_and_these_buffers() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/PROTOCOL.md")).unwrap();
    assert!(doc.starts_with(&format!("# VTI wire protocol (version {PROTOCOL_VERSION})")), "title names another version");
    // Columns: topic, pattern, payload, header, publishers, subscribers, buffer, history, …
    for (topic, publishers, subscribers, buffer) in [
        ("control/request", MAX_CLIENTS, 1, qos::CONTROL_INPUT_BUFFER),
        ("control/reply", 2, MAX_CLIENTS, qos::CLIENT_INPUT_BUFFER),
        ("wheel_state", MAX_CLIENTS, 1, qos::DAEMON_INPUT_BUFFER),
        ("patch/<wheel_id>", 1, qos::PATCH_SUBSCRIBERS, qos::PATCH_BUFFER),
        ("contacts", MAX_CLIENTS, 1, qos::DAEMON_INPUT_BUFFER),
        ("energy", 2, MAX_CLIENTS, qos::CLIENT_INPUT_BUFFER),
    ] {
        let row = qos_row(&doc, topic);
        assert_eq!(
            [leading_number(&row[4]), leading_number(&row[5]), leading_number(&row[6]), leading_number(&row[7])],
            [publishers, subscribers, buffer, qos::HISTORY],
            "{topic}: publishers, subscribers, buffer, history"
        );
    }
    assert_eq!(topic::patch(7), "patch/7");
}
