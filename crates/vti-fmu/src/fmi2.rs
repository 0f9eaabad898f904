//! The FMI 2.0 C API (co-simulation), for the many tools that still import only 2.0. Every
//! common and co-simulation function of `fmi2Functions.h` is exported; those without a use
//! here log why and return `fmi2Error`.
#![allow(unsafe_code, reason = "the FMI C ABI hands raw pointers; each is checked for null before use")]
#![allow(non_snake_case, reason = "the FMI standard's function names")]
#![allow(clippy::missing_safety_doc, reason = "the safety contract is the FMI 2.0 standard's")]

use crate::ffi::{self, call, text, Fmi2Log, Fmu, Logger, ERROR, OK};
use crate::model::{self, Type};
use std::ffi::{c_char, c_int, c_void, CString};

type Component = *mut c_void;
type Status = c_int;
type Vr = u32;

/// `fmi2CallbackFunctions`.
#[repr(C)]
#[derive(Debug)]
pub struct CallbackFunctions {
    pub logger: Fmi2Log,
    pub allocate_memory: *mut c_void,
    pub free_memory: *mut c_void,
    pub step_finished: *mut c_void,
    pub component_environment: *mut c_void,
}

/// `fmi2CoSimulation` of `fmi2Type`.
const FMI2_COSIMULATION: c_int = 1;
/// `fmi2LastSuccessfulTime` of `fmi2StatusKind`.
const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    _resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    logging_on: c_int,
) -> Component {
    let name = text(instance_name).unwrap_or("vti-wheel");
    let (cb, env) = if functions.is_null() {
        (None, std::ptr::null_mut())
    } else {
        ((*functions).logger, (*functions).component_environment)
    };
    let logger = Logger::Fmi2 { cb, env, name: CString::new(name).unwrap_or_default() };
    let fmu = Fmu::new(name, logger, logging_on != 0);
    let token = model::token();
    if fmu_type != FMI2_COSIMULATION {
        fmu.log(ERROR, "logStatusError", "fmi2Instantiate: this FMU is co-simulation only (fmi2CoSimulation)");
        return std::ptr::null_mut();
    }
    match text(guid) {
        Some(g) if g == token => ffi::instantiate(fmu),
        other => {
            fmu.log(
                ERROR,
                "logStatusError",
                &format!("fmi2Instantiate: GUID {other:?} is not this binary's {token} (modelDescription.xml and binary from different builds)"),
            );
            std::ptr::null_mut()
        }
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
    ffi::free(c)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Component,
    logging_on: c_int,
    n: usize,
    categories: *const *const c_char,
) -> Status {
    call(c, "fmi2SetDebugLogging", |f| ffi::set_debug_logging(f, logging_on != 0, n, categories))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Component,
    _tolerance_defined: c_int,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: c_int,
    _stop_time: f64,
) -> Status {
    call(c, "fmi2SetupExperiment", |f| {
        f.start_time_s = start_time;
        Ok(OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Component) -> Status {
    call(c, "fmi2EnterInitializationMode", |f| f.wheel.enter_initialization(f.start_time_s).map(|()| OK))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Component) -> Status {
    call(c, "fmi2ExitInitializationMode", |f| f.wheel.exit_initialization().map(|()| OK))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Component) -> Status {
    call(c, "fmi2Terminate", |f| f.wheel.terminate().map(|()| OK))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Component) -> Status {
    call(c, "fmi2Reset", |f| f.wheel.reset().map(|()| OK))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: Component,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_prior: c_int,
) -> Status {
    call(c, "fmi2DoStep", |f| f.wheel.do_step(current_communication_point, communication_step_size).map(|()| OK))
}

/// A getter and a setter of scalar variables of the C type `$t`, for variables of
/// the table's types `$types`, converting through the instance's f64 store.
macro_rules! accessors {
    ($( $get:ident / $set:ident: $t:ty, [$($types:expr),+], $to:expr, $from:expr; )*) => { $(
        #[no_mangle]
        pub unsafe extern "C" fn $get(c: Component, vrs: *const Vr, n: usize, values: *mut $t) -> Status {
            call(c, stringify!($get), |f| ffi::get_values(f, vrs, n, values, n, |f, vr| Ok($to(f.wheel.get(vr, &[$($types),+])?))))
        }

        #[no_mangle]
        pub unsafe extern "C" fn $set(c: Component, vrs: *const Vr, n: usize, values: *const $t) -> Status {
            call(c, stringify!($set), |f| ffi::set_values(f, vrs, n, values, n, |f, vr, x: $t| f.wheel.set(vr, &[$($types),+], $from(x))))
        }
    )* };
}

// Integers and the tire-kind Enumeration share fmi2GetInteger; fmi2Boolean is an int.
accessors! {
    fmi2GetReal / fmi2SetReal: f64, [Type::Float64], |x: f64| x, |x: f64| x;
    fmi2GetInteger / fmi2SetInteger: c_int, [Type::Int32, Type::Enum], |x: f64| x as c_int, |x: c_int| x as f64;
    fmi2GetBoolean / fmi2SetBoolean: c_int, [Type::Boolean], |x: f64| (x != 0.0) as c_int, |x: c_int| if x != 0 { 1.0 } else { 0.0 };
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(c: Component, vrs: *const Vr, n: usize, values: *mut *const c_char) -> Status {
    call(c, "fmi2GetString", |f| ffi::get_strings(f, vrs, n, values, n))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(c: Component, vrs: *const Vr, n: usize, values: *const *const c_char) -> Status {
    call(c, "fmi2SetString", |f| ffi::set_strings(f, vrs, n, values, n))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Component, kind: c_int, value: *mut f64) -> Status {
    call(c, "fmi2GetRealStatus", |f| {
        if kind != FMI2_LAST_SUCCESSFUL_TIME || value.is_null() {
            return ffi::unsupported("fmi2GetRealStatus", "only fmi2LastSuccessfulTime, with a value pointer");
        }
        *value = f.wheel.get(model::vr::TIME, &[Type::Float64])?;
        Ok(OK)
    })
}

/// Functions without a use here: each logs its name and why, and returns `fmi2Error`.
macro_rules! refuse {
    ($why:expr => $( fn $name:ident($($arg:ident: $ty:ty),*); )*) => { $(
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: Component, $($arg: $ty),*) -> Status {
            let _ = ($($arg,)*);
            call(c, stringify!($name), |_| ffi::unsupported(stringify!($name), $why))
        }
    )* };
}

refuse! { "canGetAndSetFMUstate and canSerializeFMUstate are false: the soil lives in the daemon (use its checkpoints)" =>
    fn fmi2GetFMUstate(state: *mut *mut c_void);
    fn fmi2SetFMUstate(state: *mut c_void);
    fn fmi2FreeFMUstate(state: *mut *mut c_void);
    fn fmi2SerializedFMUstateSize(state: *mut c_void, size: *mut usize);
    fn fmi2SerializeFMUstate(state: *mut c_void, bytes: *mut c_char, size: usize);
    fn fmi2DeSerializeFMUstate(bytes: *const c_char, size: usize, state: *mut *mut c_void);
}

refuse! { "the FMU provides no derivatives (providesDirectionalDerivative, MaxOutputDerivativeOrder 0)" =>
    fn fmi2GetDirectionalDerivative(unknowns: *const Vr, n_unknowns: usize, knowns: *const Vr, n_knowns: usize, dv_known: *const f64, dv_unknown: *mut f64);
    fn fmi2SetRealInputDerivatives(vrs: *const Vr, n: usize, orders: *const c_int, values: *const f64);
    fn fmi2GetRealOutputDerivatives(vrs: *const Vr, n: usize, orders: *const c_int, values: *mut f64);
}

refuse! { "doStep is synchronous (canRunAsynchronuously is false)" =>
    fn fmi2CancelStep();
    fn fmi2GetStatus(kind: c_int, value: *mut c_int);
    fn fmi2GetIntegerStatus(kind: c_int, value: *mut c_int);
    fn fmi2GetBooleanStatus(kind: c_int, value: *mut c_int);
    fn fmi2GetStringStatus(kind: c_int, value: *mut *const c_char);
}
