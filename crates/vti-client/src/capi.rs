//! The C API (header: `crates/vti-client/include/vti.h`). Every function returns 0 (or a
//! non-negative id) on success and −1 on failure, with the reason in [`vti_last_error`] (per
//! thread). Structs are the `#[repr(C)]` wire types of vti-protocol, so C and Rust share them.
#![allow(unsafe_code, reason = "a C ABI needs raw pointers; each function checks them for null")]

use crate::{Client, ClientError};
use iceoryx2::prelude::ipc;
use std::cell::RefCell;
use std::ffi::{c_char, c_int, CStr, CString};
use std::time::Duration;
use vti_protocol::{ContactPoint, PatchHeader, PatchNode, SoilEnergy, WheelState};

/// The opaque handle C code holds.
#[derive(Debug)]
pub struct VtiClient(Client<ipc::Service>);

/// The road query result for C.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct VtiRoadSample {
    pub height_m: f64,
    pub dzdx: f64,
    pub dzdy: f64,
    pub stiffness_pa_m: f64,
    pub damping_pa_s_m: f64,
    pub cohesion_pa: f64,
    pub friction_angle_rad: f64,
    pub shear_modulus_k_m: f64,
    pub uscs: u32,
    pub _pad: u32,
    pub surface_stress_pa: f64,
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn fail(msg: impl std::fmt::Display) -> c_int {
    let s = CString::new(msg.to_string().replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = s);
    -1
}

fn secs(t: f64) -> Duration {
    Duration::from_secs_f64(if t.is_finite() && t > 0.0 { t } else { 0.0 })
}

unsafe fn text(p: *const c_char, what: &str) -> Result<String, ClientError> {
    if p.is_null() {
        return Err(ClientError::Invalid(format!("{what} is NULL")));
    }
    // SAFETY: the caller passes a NUL-terminated string (documented in vti.h).
    Ok(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

/// The last error of this thread (never NULL; empty when none).
#[no_mangle]
pub extern "C" fn vti_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// Connects to the daemon serving `instance`, waiting up to `timeout_s`. NULL on failure.
///
/// # Safety
/// `instance` and `name` are NUL-terminated strings.
#[no_mangle]
pub unsafe extern "C" fn vti_connect(instance: *const c_char, name: *const c_char, timeout_s: f64) -> *mut VtiClient {
    let r = (|| {
        // SAFETY: forwarded from the caller's contract.
        let (i, n) = unsafe { (text(instance, "instance")?, text(name, "name")?) };
        Client::<ipc::Service>::connect(&i, &n, secs(timeout_s))
    })();
    match r {
        Ok(c) => Box::into_raw(Box::new(VtiClient(c))),
        Err(e) => {
            fail(crate::report(&e));
            std::ptr::null_mut()
        }
    }
}

/// Closes a connection (NULL is ignored).
///
/// # Safety
/// `c` came from [`vti_connect`] and is not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn vti_disconnect(c: *mut VtiClient) {
    if !c.is_null() {
        // SAFETY: created by Box::into_raw in vti_connect.
        drop(unsafe { Box::from_raw(c) });
    }
}

unsafe fn client<'a>(c: *mut VtiClient) -> Result<&'a mut Client<ipc::Service>, ClientError> {
    // SAFETY: the caller passes a live handle from vti_connect (or NULL, refused here).
    unsafe { c.as_mut() }.map(|c| &mut c.0).ok_or_else(|| ClientError::Invalid("client handle is NULL".into()))
}

fn status(r: Result<(), ClientError>) -> c_int {
    match r {
        Ok(()) => 0,
        Err(e) => fail(crate::report(&e)),
    }
}

/// Registers a wheel (`wanted` < 0: any free id). Returns the id, or −1.
///
/// # Safety
/// `c` is a live handle.
#[no_mangle]
pub unsafe extern "C" fn vti_register_wheel(c: *mut VtiClient, wanted: i32, timeout_s: f64) -> i32 {
    // SAFETY: forwarded.
    match unsafe { client(c) }.and_then(|c| c.register_wheel((wanted >= 0).then_some(wanted as u32), secs(timeout_s))) {
        Ok(id) => id as i32,
        Err(e) => fail(crate::report(&e)),
    }
}

/// The tick a wheel this client registered starts at (its first wheel state and contacts
/// are for that tick), or `UINT64_MAX` when the wheel is not registered by this client.
///
/// # Safety
/// `c` is a live handle.
#[no_mangle]
pub unsafe extern "C" fn vti_wheel_start_tick(c: *mut VtiClient, wheel: u32) -> u64 {
    // SAFETY: forwarded.
    match unsafe { client(c) } {
        Ok(c) => c.start_tick(wheel).unwrap_or(u64::MAX),
        Err(_) => u64::MAX,
    }
}

/// Releases a wheel.
///
/// # Safety
/// `c` is a live handle.
#[no_mangle]
pub unsafe extern "C" fn vti_release_wheel(c: *mut VtiClient, wheel: u32, timeout_s: f64) -> c_int {
    // SAFETY: forwarded.
    status(unsafe { client(c) }.and_then(|c| c.release_wheel(wheel, secs(timeout_s))))
}

/// Sends a wheel state.
///
/// # Safety
/// `c` is a live handle; `state` points to a `VtiWheelState`.
#[no_mangle]
pub unsafe extern "C" fn vti_send_wheel_state(c: *mut VtiClient, state: *const WheelState) -> c_int {
    // SAFETY: forwarded; state checked for null.
    status(unsafe { client(c) }.and_then(|c| match unsafe { state.as_ref() } {
        Some(s) => c.send_wheel_state(s),
        None => Err(ClientError::Invalid("state is NULL".into())),
    }))
}

/// Sends `n` contact points of a wheel for `tick`.
///
/// # Safety
/// `c` is a live handle; `points` points to `n` `VtiContactPoint`s (may be NULL when n = 0).
#[no_mangle]
pub unsafe extern "C" fn vti_send_contacts(
    c: *mut VtiClient,
    wheel: u32,
    tick: u64,
    points: *const ContactPoint,
    n: u32,
) -> c_int {
    let pts: &[ContactPoint] = if n == 0 {
        &[]
    } else if points.is_null() {
        return fail("points is NULL");
    } else {
        // SAFETY: the caller passes n valid points.
        unsafe { std::slice::from_raw_parts(points, n as usize) }
    };
    // SAFETY: forwarded.
    status(unsafe { client(c) }.and_then(|c| c.send_contacts(wheel, tick, pts)))
}

/// Waits for the patch of `wheel` for terrain tick ≥ `tick`.
///
/// # Safety
/// `c` is a live handle.
#[no_mangle]
pub unsafe extern "C" fn vti_wait_patch(c: *mut VtiClient, wheel: u32, tick: u64, timeout_s: f64) -> c_int {
    // SAFETY: forwarded.
    status(unsafe { client(c) }.and_then(|c| c.wait_patch(wheel, tick, secs(timeout_s)).map(|_| ())))
}

/// Road query on the latest patch of `wheel` at world (x, y).
///
/// # Safety
/// `c` is a live handle; `out` points to a `VtiRoadSample`.
#[no_mangle]
pub unsafe extern "C" fn vti_road(c: *mut VtiClient, wheel: u32, x: f64, y: f64, out: *mut VtiRoadSample) -> c_int {
    // SAFETY: forwarded; out checked for null.
    let (Ok(c), Some(out)) = (unsafe { client(c) }, unsafe { out.as_mut() }) else {
        return fail("client or out is NULL");
    };
    let Some(p) = c.patch(wheel) else { return fail(format!("no patch received for wheel {wheel} yet")) };
    match p.road(x, y) {
        Some(r) => {
            *out = VtiRoadSample {
                height_m: r.height_m,
                dzdx: r.dzdx,
                dzdy: r.dzdy,
                stiffness_pa_m: r.stiffness_pa_m,
                damping_pa_s_m: r.damping_pa_s_m,
                cohesion_pa: r.cohesion_pa,
                friction_angle_rad: r.friction_angle_rad,
                shear_modulus_k_m: r.shear_modulus_k_m,
                uscs: r.uscs as u32,
                _pad: 0,
                surface_stress_pa: r.surface_stress_pa,
            };
            0
        }
        None => fail(format!("({x}, {y}) is outside the latest patch of wheel {wheel}")),
    }
}

/// Waits for the soil energy of `wheel` (or the total, wheel = 0xFFFFFFFF) for tick ≥ `tick`.
///
/// # Safety
/// `c` is a live handle; `out` points to a `VtiSoilEnergy`.
#[no_mangle]
pub unsafe extern "C" fn vti_wait_energy(
    c: *mut VtiClient,
    wheel: u32,
    tick: u64,
    timeout_s: f64,
    out: *mut SoilEnergy,
) -> c_int {
    // SAFETY: forwarded; out checked for null.
    let (Ok(c), Some(out)) = (unsafe { client(c) }, unsafe { out.as_mut() }) else {
        return fail("client or out is NULL");
    };
    match c.wait_energy(wheel, tick, secs(timeout_s)) {
        Ok(e) => {
            *out = e;
            0
        }
        Err(e) => fail(crate::report(&e)),
    }
}

/// Copies the latest patch of `wheel`: its header into `header`, and its nodes (x fastest) into
/// `nodes` when `capacity` holds them all; `*count` gets the number of nodes either way (call
/// with `capacity` 0 to size the buffer). Fails, writing nothing to `nodes`, if they do not fit.
///
/// # Safety
/// `c` is a live handle; `header` and `count` point to writable values; `nodes` to `capacity`
/// `VtiPatchNode`s (may be NULL when `capacity` is 0).
#[no_mangle]
pub unsafe extern "C" fn vti_patch(
    c: *mut VtiClient,
    wheel: u32,
    header: *mut PatchHeader,
    nodes: *mut PatchNode,
    capacity: u32,
    count: *mut u32,
) -> c_int {
    // SAFETY: forwarded; header and count checked for null.
    let (Ok(c), Some(header), Some(count)) = (unsafe { client(c) }, unsafe { header.as_mut() }, unsafe { count.as_mut() }) else {
        return fail("client, header or count is NULL");
    };
    let Some(p) = c.patch(wheel) else { return fail(format!("no patch received for wheel {wheel} yet")) };
    *header = p.header;
    *count = p.nodes.len() as u32;
    if capacity == 0 && nodes.is_null() {
        return 0;
    }
    if (capacity as usize) < p.nodes.len() || nodes.is_null() {
        return fail(format!("the patch has {} nodes; the buffer holds {capacity}", p.nodes.len()));
    }
    // SAFETY: the caller passes `capacity` ≥ len writable nodes.
    unsafe { std::slice::from_raw_parts_mut(nodes, p.nodes.len()) }.copy_from_slice(&p.nodes);
    0
}
