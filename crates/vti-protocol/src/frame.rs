//! The wire types as bytes, for transports that carry bytes instead of shared memory (the
//! Zenoh transport, docs/PROTOCOL.md "Over the network"): a message is its `#[repr(C)]` bytes,
//! a slice message its header's bytes followed by the elements' — the same layouts as the
//! shared-memory samples, little-endian. Reading checks the length; every field is then
//! checked where it is used, as for shared memory (the daemon's validation).

use bytemuck::Pod;

/// A frame whose length does not fit its type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameError {
    /// The type expected (`vti::WheelState`, …).
    pub what: &'static str,
    /// Bytes received.
    pub len: usize,
    /// What the type needs: the exact size, or the header size plus whole elements.
    pub expected: String,
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "a {} frame of {} bytes (expected {})", self.what, self.len, self.expected)
    }
}

impl std::error::Error for FrameError {}

/// The bytes of one message.
pub fn bytes_of<T: Pod>(t: &T) -> &[u8] {
    bytemuck::bytes_of(t)
}

/// One message of type `T` from exactly `size_of::<T>()` bytes (any alignment).
pub fn read<T: Pod>(what: &'static str, b: &[u8]) -> Result<T, FrameError> {
    if b.len() != size_of::<T>() {
        return Err(FrameError { what, len: b.len(), expected: format!("{} bytes", size_of::<T>()) });
    }
    Ok(bytemuck::pod_read_unaligned(b))
}

/// A slice message: `header` then `items`, appended to `out` (cleared first).
pub fn write_slice<H: Pod, T: Pod>(header: &H, items: &[T], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(size_of::<H>() + size_of_val(items));
    out.extend_from_slice(bytemuck::bytes_of(header));
    out.extend_from_slice(bytemuck::cast_slice(items));
}

/// A slice message's header, its elements appended to `items` (cleared first). The byte
/// count must be the header's size plus a whole number of elements; whether the header's
/// own count agrees is for the reader to check, as with a shared-memory sample.
pub fn read_slice<H: Pod, T: Pod>(what: &'static str, b: &[u8], items: &mut Vec<T>) -> Result<H, FrameError> {
    let (h, t) = (size_of::<H>(), size_of::<T>());
    if b.len() < h || !(b.len() - h).is_multiple_of(t) {
        return Err(FrameError { what, len: b.len(), expected: format!("{h} + a multiple of {t} bytes") });
    }
    items.clear();
    items.extend(b[h..].chunks_exact(t).map(bytemuck::pod_read_unaligned::<T>));
    Ok(bytemuck::pod_read_unaligned(&b[..h]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::*;

    #[test]
    fn messages_round_trip_through_bytes_at_any_alignment() {
        let mut s = WheelState { version: PROTOCOL_VERSION, wheel_id: 3, tick: 77, radius_m: 0.47, ..WheelState::default() };
        s.position_m = [1.5, -2.25, 0.125];
        let b = bytes_of(&s);
        assert_eq!(b.len(), 144);
        // Shifted by one byte, as a network buffer may be.
        let mut odd = vec![0u8];
        odd.extend_from_slice(b);
        assert_eq!(read::<WheelState>("vti::WheelState", &odd[1..]), Ok(s));
        let e = read::<WheelState>("vti::WheelState", &odd).unwrap_err();
        assert_eq!((e.len, e.expected.as_str()), (145, "144 bytes"));
    }

    #[test]
    fn slices_round_trip_and_a_torn_element_is_refused() {
        let h = ContactHeader { version: PROTOCOL_VERSION, wheel_id: 1, tick: 9, count: 2, _pad: 0 };
        let pts = [
            ContactPoint {
                position_m: [1.0, 2.0, 3.0],
                force_n: [0.0, 0.0, -100.0],
                area_m2: 0.01,
                slip_velocity_m_s: [0.5, 0.0],
            },
            ContactPoint {
                position_m: [4.0, 5.0, 6.0],
                force_n: [10.0, 0.0, -50.0],
                area_m2: 0.02,
                slip_velocity_m_s: [0.0, 0.1],
            },
        ];
        let mut b = Vec::new();
        write_slice(&h, &pts, &mut b);
        assert_eq!(b.len(), 24 + 2 * 48);
        let mut back = Vec::new();
        assert_eq!(read_slice::<ContactHeader, ContactPoint>("contacts", &b, &mut back), Ok(h));
        assert_eq!(back, pts);
        b.pop();
        assert!(read_slice::<ContactHeader, ContactPoint>("contacts", &b, &mut back).is_err());
        assert!(read_slice::<ContactHeader, ContactPoint>("contacts", &b[..10], &mut back).is_err());
        // A header alone is an empty slice.
        assert_eq!(read_slice::<ContactHeader, ContactPoint>("contacts", &b[..24], &mut back), Ok(h));
        assert!(back.is_empty());
    }
}
