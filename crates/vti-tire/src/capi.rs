//! The C API of the traction model and the tires (header: `crates/vti-tire/include/vti_tire.h`,
//! library `libvti_tire.so`), so C and C++ tire models use the same pressure, shear and
//! bulldozing code as the Rust and Python ones. Patches come from `vti_patch` of the client's C
//! API (`vti.h`). Functions return 0 on success and −1 on failure, with the reason in
//! [`vti_tire_last_error`] (per thread).
#![allow(unsafe_code, reason = "a C ABI needs raw pointers; each function checks them for null")]

use crate::flex::{FlexTire, FlexTireSpec};
use crate::rigid::{Pose, RigidTire, RigidTireSpec};
use crate::traction::{bulldozing_force, point_force, ContactSample, TractionParams};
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

/// Interface parameters for C (the fields of [`TractionParams`]).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct VtiTractionParams {
    pub rubber_friction: f64,
    pub interlock_velocity_m_s: f64,
    pub unit_weight_n_m3: f64,
    pub damping_scale: f64,
}

impl VtiTractionParams {
    fn rust(&self) -> Result<TractionParams, String> {
        let p = TractionParams {
            rubber_friction: self.rubber_friction,
            interlock_velocity_m_s: self.interlock_velocity_m_s,
            unit_weight_n_m3: self.unit_weight_n_m3,
            damping_scale: self.damping_scale,
        };
        p.validate().map_err(|e| e.to_string())?;
        Ok(p)
    }
}

/// One tire-surface point for [`vti_point_forces`].
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct VtiContactSample {
    pub position_m: [f64; 3],
    pub velocity_m_s: [f64; 3],
    pub area_m2: f64,
}

/// What the traction model found at a point.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct VtiPointForce {
    pub force_on_soil_n: [f64; 3],
    pub penetration_m: f64,
    pub pressure_pa: f64,
    pub shear_pa: f64,
    pub slip_velocity_m_s: [f64; 2],
    pub damping_n_s_m: f64,
}

/// Rigid tire geometry for C.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct VtiRigidTireSpec {
    pub radius_m: f64,
    pub width_m: f64,
    pub lugs: u32,
    pub _pad: u32,
    pub lug_height_m: f64,
    pub lug_width_m: f64,
    pub chevron_deg: f64,
    pub point_spacing_m: f64,
}

/// Flexible tire geometry and bed for C.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct VtiFlexTireSpec {
    pub radius_m: f64,
    pub width_m: f64,
    pub radial_stiffness_pa_m: f64,
    pub radial_damping_pa_s_m: f64,
    pub max_deflection_m: f64,
    pub point_spacing_m: f64,
}

/// The spindle's pose for C (the fields of [`Pose`]).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct VtiPose {
    pub centre_m: [f64; 3],
    pub spin_angle_rad: f64,
    pub velocity_m_s: [f64; 3],
    pub spin_rate_rad_s: f64,
    pub heading_rad: f64,
}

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

/// Fills `out` with the default interface parameters (the paper's).
///
/// # Safety
/// `out` is NULL or points to a writable `VtiTractionParams`.
#[no_mangle]
pub unsafe extern "C" fn vti_traction_defaults(out: *mut VtiTractionParams) {
    let d = TractionParams::default();
    // SAFETY: checked for null by as_mut.
    if let Some(o) = unsafe { out.as_mut() } {
        *o = VtiTractionParams {
            rubber_friction: d.rubber_friction,
            interlock_velocity_m_s: d.interlock_velocity_m_s,
            unit_weight_n_m3: d.unit_weight_n_m3,
            damping_scale: d.damping_scale,
        };
    }
}

/// Fills `out` with the default rigid tire (the paper's).
///
/// # Safety
/// `out` is NULL or points to a writable `VtiRigidTireSpec`.
#[no_mangle]
pub unsafe extern "C" fn vti_rigid_tire_defaults(out: *mut VtiRigidTireSpec) {
    let d = RigidTireSpec::default();
    // SAFETY: checked for null by as_mut.
    if let Some(o) = unsafe { out.as_mut() } {
        *o = VtiRigidTireSpec {
            radius_m: d.radius_m,
            width_m: d.width_m,
            lugs: d.lugs,
            _pad: 0,
            lug_height_m: d.lug_height_m,
            lug_width_m: d.lug_width_m,
            chevron_deg: d.chevron_deg,
            point_spacing_m: d.point_spacing_m,
        };
    }
}

/// Fills `out` with the default flexible tire.
///
/// # Safety
/// `out` is NULL or points to a writable `VtiFlexTireSpec`.
#[no_mangle]
pub unsafe extern "C" fn vti_flex_tire_defaults(out: *mut VtiFlexTireSpec) {
    let d = FlexTireSpec::default();
    // SAFETY: checked for null by as_mut.
    if let Some(o) = unsafe { out.as_mut() } {
        *o = VtiFlexTireSpec {
            radius_m: d.radius_m,
            width_m: d.width_m,
            radial_stiffness_pa_m: d.radial_stiffness_pa_m,
            radial_damping_pa_s_m: d.radial_damping_pa_s_m,
            max_deflection_m: d.max_deflection_m,
            point_spacing_m: d.point_spacing_m,
        };
    }
}

/// A patch from its C header and nodes, checked.
///
/// # Safety
/// `header` is NULL or valid; `nodes` is NULL or points to `n_nodes` nodes.
unsafe fn patch(header: *const PatchHeader, nodes: *const PatchNode, n_nodes: u32) -> Result<Patch, String> {
    // SAFETY: as_ref checks for null; the caller's contract gives a valid header.
    let Some(h) = (unsafe { header.as_ref() }) else { return Err("patch header is NULL".into()) };
    let want = h.nx as u64 * h.ny as u64;
    if want != n_nodes as u64 {
        return Err(format!("the patch header says {} × {} nodes; {n_nodes} were given", h.nx, h.ny));
    }
    if n_nodes > 0 && nodes.is_null() {
        return Err("patch nodes is NULL".into());
    }
    let nodes = if n_nodes == 0 {
        Vec::new()
    } else {
        // SAFETY: the caller passes n_nodes valid nodes.
        unsafe { std::slice::from_raw_parts(nodes, n_nodes as usize) }.to_vec()
    };
    Ok(Patch { header: *h, nodes })
}

fn dt(dt_s: f64) -> Result<f64, String> {
    if dt_s.is_finite() && dt_s > 0.0 && dt_s <= 1.0 {
        Ok(dt_s)
    } else {
        Err(format!("dt_s = {dt_s}: must be 0 < dt_s ≤ 1"))
    }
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
    params: *const VtiTractionParams,
    header: *const PatchHeader,
    nodes: *const PatchNode,
    n_nodes: u32,
    samples: *const VtiContactSample,
    shear_memory: *mut f64,
    n: u32,
    dt_s: f64,
    out: *mut VtiPointForce,
) -> c_int {
    let r = (|| {
        // SAFETY: forwarded from the caller's contract; each pointer checked.
        let p = unsafe { params.as_ref() }.ok_or("params is NULL")?.rust()?;
        let patch = unsafe { patch(header, nodes, n_nodes) }?;
        let dt_s = dt(dt_s)?;
        if n == 0 {
            return Ok(());
        }
        if samples.is_null() || shear_memory.is_null() || out.is_null() {
            return Err("samples, shear_memory or out is NULL".to_string());
        }
        // SAFETY: n valid entries each (the caller's contract).
        let (samples, memory, out) = unsafe {
            (
                std::slice::from_raw_parts(samples, n as usize),
                std::slice::from_raw_parts_mut(shear_memory, n as usize),
                std::slice::from_raw_parts_mut(out, n as usize),
            )
        };
        for ((s, j), o) in samples.iter().zip(memory.iter_mut()).zip(out.iter_mut()) {
            let f = match patch.road(s.position_m[0], s.position_m[1]) {
                Some(road) => point_force(
                    &p,
                    &road,
                    &ContactSample { position_m: s.position_m, velocity_m_s: s.velocity_m_s, area_m2: s.area_m2 },
                    j,
                    dt_s,
                ),
                None => {
                    *j = 0.0;
                    Default::default()
                }
            };
            *o = VtiPointForce {
                force_on_soil_n: f.force_on_soil_n,
                penetration_m: f.penetration_m,
                pressure_pa: f.pressure_pa,
                shear_pa: f.shear_pa,
                slip_velocity_m_s: f.slip_velocity_m_s,
                damping_n_s_m: f.damping_n_s_m,
            };
        }
        Ok(())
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

fn boxed(t: Result<VtiTire, crate::rigid::TireSpecError>) -> *mut VtiTire {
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
pub unsafe extern "C" fn vti_rigid_tire_new(spec: *const VtiRigidTireSpec) -> *mut VtiTire {
    // SAFETY: checked for null by as_ref.
    let Some(s) = (unsafe { spec.as_ref() }) else {
        fail("spec is NULL");
        return std::ptr::null_mut();
    };
    boxed(
        RigidTire::new(RigidTireSpec {
            radius_m: s.radius_m,
            width_m: s.width_m,
            lugs: s.lugs,
            lug_height_m: s.lug_height_m,
            lug_width_m: s.lug_width_m,
            chevron_deg: s.chevron_deg,
            point_spacing_m: s.point_spacing_m,
        })
        .map(VtiTire::Rigid),
    )
}

/// A flexible tire (NULL on a bad spec).
///
/// # Safety
/// `spec` is NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn vti_flex_tire_new(spec: *const VtiFlexTireSpec) -> *mut VtiTire {
    // SAFETY: checked for null by as_ref.
    let Some(s) = (unsafe { spec.as_ref() }) else {
        fail("spec is NULL");
        return std::ptr::null_mut();
    };
    boxed(
        FlexTire::new(FlexTireSpec {
            radius_m: s.radius_m,
            width_m: s.width_m,
            radial_stiffness_pa_m: s.radial_stiffness_pa_m,
            radial_damping_pa_s_m: s.radial_damping_pa_s_m,
            max_deflection_m: s.max_deflection_m,
            point_spacing_m: s.point_spacing_m,
        })
        .map(VtiTire::Flex),
    )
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
    params: *const VtiTractionParams,
    header: *const PatchHeader,
    nodes: *const PatchNode,
    n_nodes: u32,
    pose: *const VtiPose,
    dt_s: f64,
    out: *mut VtiTireForces,
    points: *mut ContactPoint,
    capacity: u32,
) -> c_int {
    let r = (|| {
        // SAFETY: forwarded from the caller's contract; each pointer checked.
        let tire = unsafe { t.as_mut() }.ok_or("tire is NULL")?;
        let p = unsafe { params.as_ref() }.ok_or("params is NULL")?.rust()?;
        let patch = unsafe { patch(header, nodes, n_nodes) }?;
        let q = unsafe { pose.as_ref() }.ok_or("pose is NULL")?;
        let out = unsafe { out.as_mut() }.ok_or("out is NULL")?;
        let pose = Pose {
            centre_m: q.centre_m,
            spin_angle_rad: q.spin_angle_rad,
            velocity_m_s: q.velocity_m_s,
            spin_rate_rad_s: q.spin_rate_rad_s,
            heading_rad: q.heading_rad,
        };
        pose.validate().map_err(|e| e.to_string())?;
        let f = match tire {
            VtiTire::Rigid(r) => r.contact(&p, &patch, &pose, dt(dt_s)?),
            VtiTire::Flex(x) => x.contact(&p, &patch, &pose, dt(dt_s)?),
        };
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
