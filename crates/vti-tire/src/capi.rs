//! The C API of the traction model and the tires (header: `crates/vti-tire/include/vti_tire.h`,
//! library `libvti_tire.so`), so C and C++ tire models use the same pressure, shear and
//! bulldozing code as the Rust and Python ones. Patches come from `vti_patch` of the client's C
//! API (`vti.h`). Functions return 0 on success and −1 on failure, with the reason in
//! [`vti_tire_last_error`] (per thread).
#![allow(unsafe_code, reason = "a C ABI needs raw pointers; each function checks them for null")]

use crate::flex::{FlexTire, FlexTireSpec};
use crate::rigid::{Pose, RigidTire, RigidTireSpec, TireSpecError};
use crate::traction::{bulldozing_force, point_force, ContactSample, PointForce, TractionParams};
use std::cell::RefCell;
use std::ffi::{c_char, c_int, CString};
use vti_client::{ContactPoint, Patch, PatchHeader, PatchNode};

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn fail(msg: impl std::fmt::Display) -> c_int {
    let s = CString::new(msg.to_string().replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = s);
    -1
}

/// The last error of this thread (never NULL; empty when none).
#[no_mangle]
pub extern "C" fn vti_tire_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

// `VtiTractionParams`, `VtiContactSample`, `VtiPointForce`, `VtiRigidTireSpec`,
// `VtiFlexTireSpec` and `VtiPose` of vti_tire.h are the `#[repr(C)]` Rust types themselves
// (layouts pinned by `c_layouts_match_vti_tire_h` below and `_Static_assert`s in tests/c).

/// A tire contact's outcome for C; the contact points go to the caller's buffer.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct VtiTireForces {
    pub spindle_force_n: [f64; 3],
    pub spindle_moment_nm: [f64; 3],
    pub max_penetration_m: f64,
    pub bulldozing_n: f64,
    pub damping_n_s_m: f64,
    pub n_contacts: u32,
    pub _pad: u32,
}

/// A tire, rigid or flexible, with its points' memory.
#[derive(Debug)]
pub enum VtiTire {
    Rigid(RigidTire),
    Flex(FlexTire),
}

/// Writes `T::default()` through a C pointer (NULL ignored).
///
/// # Safety
/// `out` is NULL or points to a writable `T`.
unsafe fn write_default<T: Default>(out: *mut T) {
    // SAFETY: checked for null by as_mut.
    if let Some(o) = unsafe { out.as_mut() } {
        *o = T::default();
    }
}

/// Fills `out` with the default interface parameters (the paper's).
///
/// # Safety
/// `out` is NULL or points to a writable `VtiTractionParams`.
#[no_mangle]
pub unsafe extern "C" fn vti_traction_defaults(out: *mut TractionParams) {
    // SAFETY: forwarded.
    unsafe { write_default(out) }
}

/// Fills `out` with the default rigid tire (the paper's).
///
/// # Safety
/// `out` is NULL or points to a writable `VtiRigidTireSpec`.
#[no_mangle]
pub unsafe extern "C" fn vti_rigid_tire_defaults(out: *mut RigidTireSpec) {
    // SAFETY: forwarded.
    unsafe { write_default(out) }
}

/// Fills `out` with the default flexible tire.
///
/// # Safety
/// `out` is NULL or points to a writable `VtiFlexTireSpec`.
#[no_mangle]
pub unsafe extern "C" fn vti_flex_tire_defaults(out: *mut FlexTireSpec) {
    // SAFETY: forwarded.
    unsafe { write_default(out) }
}

thread_local! {
    /// The patch a call works on, its node buffer kept from call to call: a C tire model calls
    /// once a tick per wheel, and a fresh copy would allocate every time.
    static PATCH: RefCell<Patch> = RefCell::new(Patch { header: PatchHeader::default(), nodes: Vec::new() });
}

/// Runs `f` on the patch given by its C header and nodes, checked, copied into this thread's
/// buffer.
///
/// # Safety
/// `header` is NULL or valid; `nodes` is NULL or points to `n_nodes` nodes.
unsafe fn with_patch<R>(
    header: *const PatchHeader,
    nodes: *const PatchNode,
    n_nodes: u32,
    f: impl FnOnce(&Patch) -> Result<R, String>,
) -> Result<R, String> {
    // SAFETY: as_ref checks for null; the caller's contract gives a valid header.
    let Some(h) = (unsafe { header.as_ref() }) else { return Err("patch header is NULL".into()) };
    let want = h.nx as u64 * h.ny as u64;
    if want != n_nodes as u64 {
        return Err(format!("the patch header says {} × {} nodes; {n_nodes} were given", h.nx, h.ny));
    }
    if n_nodes > 0 && nodes.is_null() {
        return Err("patch nodes is NULL".into());
    }
    PATCH.with(|cell| {
        let mut patch = cell.borrow_mut();
        patch.header = *h;
        patch.nodes.clear();
        if n_nodes > 0 {
            // SAFETY: the caller passes n_nodes valid nodes.
            patch.nodes.extend_from_slice(unsafe { std::slice::from_raw_parts(nodes, n_nodes as usize) });
        }
        f(&patch)
    })
}

/// The traction model at `n` points against a patch: `out[i]` the force of point i on the soil;
/// `shear_memory[i]` (its Janosi shear displacement, m) is advanced in place and zeroed where
/// the point is out of contact or off the patch.
///
/// # Safety
/// `params`, `header` valid; `nodes` `n_nodes` nodes; `samples`, `shear_memory`, `out` each `n`
/// entries (may be NULL when n = 0).
#[no_mangle]
pub unsafe extern "C" fn vti_point_forces(
    params: *const TractionParams,
    header: *const PatchHeader,
    nodes: *const PatchNode,
    n_nodes: u32,
    samples: *const ContactSample,
    shear_memory: *mut f64,
    n: u32,
    dt_s: f64,
    out: *mut PointForce,
) -> c_int {
    let r = (|| {
        // SAFETY: forwarded from the caller's contract; each pointer checked.
        let p = *unsafe { params.as_ref() }.ok_or("params is NULL")?;
        p.validate().map_err(|e| e.to_string())?;
        let dt_s = TireSpecError::check_dt(dt_s).map_err(|e| e.to_string())?;
        if n > 0 && (samples.is_null() || shear_memory.is_null() || out.is_null()) {
            return Err("samples, shear_memory or out is NULL".to_string());
        }
        let forces = |patch: &Patch| {
            if n == 0 {
                return Ok(());
            }
            // SAFETY: n valid entries each (the caller's contract), none NULL (checked).
            let (samples, memory, out) = unsafe {
                (
                    std::slice::from_raw_parts(samples, n as usize),
                    std::slice::from_raw_parts_mut(shear_memory, n as usize),
                    std::slice::from_raw_parts_mut(out, n as usize),
                )
            };
            for ((s, j), o) in samples.iter().zip(memory.iter_mut()).zip(out.iter_mut()) {
                *o = match patch.road(s.position_m[0], s.position_m[1]) {
                    Some(road) => point_force(&p, &road, s, j, dt_s),
                    None => {
                        *j = 0.0;
                        PointForce::default()
                    }
                };
            }
            Ok(())
        };
        // SAFETY: the patch pointers are forwarded from the caller's contract.
        unsafe { with_patch(header, nodes, n_nodes, forces) }
    })();
    match r {
        Ok(()) => 0,
        Err(e) => fail(e),
    }
}

/// Rankine passive bulldozing force, N.
#[no_mangle]
pub extern "C" fn vti_bulldozing_force(
    width_m: f64,
    depth_m: f64,
    unit_weight_n_m3: f64,
    cohesion_pa: f64,
    friction_angle_rad: f64,
) -> f64 {
    bulldozing_force(width_m, depth_m, unit_weight_n_m3, cohesion_pa, friction_angle_rad)
}

fn boxed(t: Result<VtiTire, TireSpecError>) -> *mut VtiTire {
    match t {
        Ok(t) => Box::into_raw(Box::new(t)),
        Err(e) => {
            fail(e);
            std::ptr::null_mut()
        }
    }
}

/// A rigid lugged tire (NULL on a bad spec, with the reason in `vti_tire_last_error`).
///
/// # Safety
/// `spec` is NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn vti_rigid_tire_new(spec: *const RigidTireSpec) -> *mut VtiTire {
    // SAFETY: checked for null by as_ref.
    match unsafe { spec.as_ref() } {
        Some(s) => boxed(RigidTire::new(*s).map(VtiTire::Rigid)),
        None => {
            fail("spec is NULL");
            std::ptr::null_mut()
        }
    }
}

/// A flexible tire (NULL on a bad spec).
///
/// # Safety
/// `spec` is NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn vti_flex_tire_new(spec: *const FlexTireSpec) -> *mut VtiTire {
    // SAFETY: checked for null by as_ref.
    match unsafe { spec.as_ref() } {
        Some(s) => boxed(FlexTire::new(*s).map(VtiTire::Flex)),
        None => {
            fail("spec is NULL");
            std::ptr::null_mut()
        }
    }
}

/// Frees a tire (NULL is ignored).
///
/// # Safety
/// `t` came from `vti_rigid_tire_new` or `vti_flex_tire_new` and is not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn vti_tire_free(t: *mut VtiTire) {
    if !t.is_null() {
        // SAFETY: created by Box::into_raw.
        drop(unsafe { Box::from_raw(t) });
    }
}

/// Outer radius of a tire (undeflected), m; NaN for NULL.
///
/// # Safety
/// `t` is NULL or a live tire.
#[no_mangle]
pub unsafe extern "C" fn vti_tire_outer_radius(t: *const VtiTire) -> f64 {
    // SAFETY: checked for null by as_ref.
    match unsafe { t.as_ref() } {
        Some(VtiTire::Rigid(r)) => r.outer_radius_m(),
        Some(VtiTire::Flex(f)) => f.spec().radius_m,
        None => f64::NAN,
    }
}

/// A tire's contact with a patch at `pose` over `dt_s`: the spindle force and moment in `out`,
/// the contact points (to send with `vti_send_contacts`) in `points`, `out->n_contacts` of them.
/// Fails if `capacity` cannot hold them (`out` is written either way).
///
/// # Safety
/// `t`, `params`, `header`, `pose`, `out` valid; `nodes` `n_nodes` nodes; `points` `capacity`
/// writable points (may be NULL when capacity is 0).
#[no_mangle]
pub unsafe extern "C" fn vti_tire_contact(
    t: *mut VtiTire,
    params: *const TractionParams,
    header: *const PatchHeader,
    nodes: *const PatchNode,
    n_nodes: u32,
    pose: *const Pose,
    dt_s: f64,
    out: *mut VtiTireForces,
    points: *mut ContactPoint,
    capacity: u32,
) -> c_int {
    let r = (|| {
        // SAFETY: forwarded from the caller's contract; each pointer checked.
        let tire = unsafe { t.as_mut() }.ok_or("tire is NULL")?;
        let p = *unsafe { params.as_ref() }.ok_or("params is NULL")?;
        p.validate().map_err(|e| e.to_string())?;
        let pose = *unsafe { pose.as_ref() }.ok_or("pose is NULL")?;
        let out = unsafe { out.as_mut() }.ok_or("out is NULL")?;
        pose.validate().map_err(|e| e.to_string())?;
        let dt_s = TireSpecError::check_dt(dt_s).map_err(|e| e.to_string())?;
        // SAFETY: the patch pointers are forwarded from the caller's contract.
        let f = unsafe {
            with_patch(header, nodes, n_nodes, |patch| {
                Ok(match tire {
                    VtiTire::Rigid(r) => r.contact(&p, patch, &pose, dt_s),
                    VtiTire::Flex(x) => x.contact(&p, patch, &pose, dt_s),
                })
            })
        }?;
        *out = VtiTireForces {
            spindle_force_n: f.spindle_force_n,
            spindle_moment_nm: f.spindle_moment_nm,
            max_penetration_m: f.max_penetration_m,
            bulldozing_n: f.bulldozing_n,
            damping_n_s_m: f.damping_n_s_m,
            n_contacts: f.contacts.len() as u32,
            _pad: 0,
        };
        if f.contacts.len() > capacity as usize || (capacity > 0 && points.is_null()) {
            return Err(format!("{} contact points; the buffer holds {capacity}", f.contacts.len()));
        }
        if !f.contacts.is_empty() {
            // SAFETY: capacity ≥ len writable points (checked above).
            unsafe { std::slice::from_raw_parts_mut(points, f.contacts.len()) }.copy_from_slice(&f.contacts);
        }
        Ok(())
    })();
    match r {
        Ok(()) => 0,
        Err(e) => fail(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{offset_of, size_of};

    /// The Rust types the C API passes by pointer have vti_tire.h's layouts.
    #[test]
    fn c_layouts_match_vti_tire_h() {
        assert_eq!(size_of::<TractionParams>(), 32);
        assert_eq!(offset_of!(TractionParams, damping_scale), 24);
        assert_eq!(size_of::<ContactSample>(), 56);
        assert_eq!(offset_of!(ContactSample, area_m2), 48);
        assert_eq!(size_of::<PointForce>(), 72);
        assert_eq!(offset_of!(PointForce, slip_velocity_m_s), 48);
        assert_eq!(offset_of!(PointForce, damping_n_s_m), 64);
        assert_eq!(size_of::<RigidTireSpec>(), 56);
        assert_eq!(offset_of!(RigidTireSpec, lugs), 16);
        assert_eq!(offset_of!(RigidTireSpec, lug_height_m), 24);
        assert_eq!(offset_of!(RigidTireSpec, point_spacing_m), 48);
        assert_eq!(size_of::<FlexTireSpec>(), 48);
        assert_eq!(offset_of!(FlexTireSpec, point_spacing_m), 40);
        assert_eq!(size_of::<Pose>(), 72);
        assert_eq!(offset_of!(Pose, velocity_m_s), 32);
        assert_eq!(offset_of!(Pose, heading_rad), 64);
    }
}
