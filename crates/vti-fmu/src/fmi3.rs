//! The FMI 3.0 C API (co-simulation). Every function of `fmi3Functions.h` is exported, as the
//! standard asks; those a co-simulation wheel has no use for (model exchange, scheduled
//! execution, clocks, FMU state, derivatives) log why and return `fmi3Error`.
#![allow(unsafe_code, reason = "the FMI C ABI hands raw pointers; each is checked for null before use")]
#![allow(non_snake_case, reason = "the FMI standard's function names")]
#![allow(clippy::missing_safety_doc, reason = "the safety contract is the FMI 3.0 standard's")]

use crate::ffi::{self, call, text, Fmi3Log, Fmu, Logger, ERROR, OK};
use crate::model::{self, Type};
use std::ffi::{c_char, c_int, c_void};

type Instance = *mut c_void;
type Status = c_int;
type Vr = u32;

#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: Instance,
    logging_on: bool,
    n: usize,
    categories: *const *const c_char,
) -> Status {
    call(instance, "fmi3SetDebugLogging", |f| ffi::set_debug_logging(f, logging_on, n, categories))
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    logging_on: bool,
    _event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate_variables: *const Vr,
    _n_required_intermediate_variables: usize,
    instance_environment: *mut c_void,
    log_message: Fmi3Log,
    _intermediate_update: *mut c_void,
) -> Instance {
    let name = text(instance_name).unwrap_or("vti-wheel");
    let fmu = Fmu::new(name, Logger::Fmi3 { cb: log_message, env: instance_environment }, logging_on);
    let token = model::token();
    match text(instantiation_token) {
        Some(t) if t == token => ffi::instantiate(fmu),
        other => {
            fmu.log(
                ERROR,
                "logStatusError",
                &format!("fmi3InstantiateCoSimulation: instantiation token {other:?} is not this binary's {token} (modelDescription.xml and binary from different builds)"),
            );
            std::ptr::null_mut()
        }
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: Fmi3Log,
) -> Instance {
    let fmu = Fmu::new(text(instance_name).unwrap_or(""), Logger::Fmi3 { cb: log_message, env: instance_environment }, true);
    fmu.log(ERROR, "logStatusError", "this FMU is co-simulation only: the soil steps in the VTI daemon, not in an integrator");
    std::ptr::null_mut()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: Fmi3Log,
    _clock_update: *mut c_void,
    _lock_preemption: *mut c_void,
    _unlock_preemption: *mut c_void,
) -> Instance {
    let fmu = Fmu::new(text(instance_name).unwrap_or(""), Logger::Fmi3 { cb: log_message, env: instance_environment }, true);
    fmu.log(ERROR, "logStatusError", "this FMU is co-simulation only (no scheduled execution)");
    std::ptr::null_mut()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: Instance) {
    ffi::free(instance)
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: Instance,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Status {
    call(instance, "fmi3EnterInitializationMode", |f| f.wheel.enter_initialization(start_time).map(|()| OK))
}

#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: Instance) -> Status {
    call(instance, "fmi3ExitInitializationMode", |f| f.wheel.exit_initialization().map(|()| OK))
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: Instance) -> Status {
    call(instance, "fmi3Terminate", |f| f.wheel.terminate().map(|()| OK))
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: Instance) -> Status {
    call(instance, "fmi3Reset", |f| f.wheel.reset().map(|()| OK))
}

#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    instance: Instance,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    for flag in [event_handling_needed, terminate_simulation, early_return] {
        if !flag.is_null() {
            *flag = false;
        }
    }
    if !last_successful_time.is_null() {
        *last_successful_time = current_communication_point;
    }
    call(instance, "fmi3DoStep", |f| {
        f.wheel.do_step(current_communication_point, communication_step_size)?;
        if !last_successful_time.is_null() {
            *last_successful_time = current_communication_point + communication_step_size;
        }
        Ok(OK)
    })
}

/// A getter and a setter of scalar variables of the C type `$t`, for variables of
/// the table's types `$types`, converting through the instance's f64 store.
macro_rules! accessors {
    ($( $get:ident / $set:ident: $t:ty, [$($types:expr),+], $to:expr, $from:expr; )*) => { $(
        #[no_mangle]
        pub unsafe extern "C" fn $get(instance: Instance, vrs: *const Vr, n_vrs: usize, values: *mut $t, n_values: usize) -> Status {
            call(instance, stringify!($get), |f| {
                ffi::get_values(f, vrs, n_vrs, values, n_values, |f, vr| Ok($to(f.wheel.get(vr, &[$($types),+])?)))
            })
        }

        #[no_mangle]
        pub unsafe extern "C" fn $set(instance: Instance, vrs: *const Vr, n_vrs: usize, values: *const $t, n_values: usize) -> Status {
            call(instance, stringify!($set), |f| {
                ffi::set_values(f, vrs, n_vrs, values, n_values, |f, vr, x: $t| f.wheel.set(vr, &[$($types),+], $from(x)))
            })
        }
    )* };
}

// The tire kind is an Enumeration, which FMI 3.0 reads and writes as Int64.
accessors! {
    fmi3GetFloat64 / fmi3SetFloat64: f64, [Type::Float64], |x: f64| x, |x: f64| x;
    fmi3GetInt32 / fmi3SetInt32: i32, [Type::Int32], |x: f64| x as i32, |x: i32| x as f64;
    fmi3GetInt64 / fmi3SetInt64: i64, [Type::Enum], |x: f64| x as i64, |x: i64| x as f64;
    fmi3GetBoolean / fmi3SetBoolean: bool, [Type::Boolean], |x: f64| x != 0.0, |x: bool| if x { 1.0 } else { 0.0 };
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetString(
    instance: Instance,
    vrs: *const Vr,
    n_vrs: usize,
    values: *mut *const c_char,
    n_values: usize,
) -> Status {
    call(instance, "fmi3GetString", |f| ffi::get_strings(f, vrs, n_vrs, values, n_values))
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetString(
    instance: Instance,
    vrs: *const Vr,
    n_vrs: usize,
    values: *const *const c_char,
    n_values: usize,
) -> Status {
    call(instance, "fmi3SetString", |f| ffi::set_strings(f, vrs, n_vrs, values, n_values))
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterStepMode(instance: Instance) -> Status {
    call(instance, "fmi3EnterStepMode", |_| {
        ffi::unsupported("fmi3EnterStepMode", "the FMU has no event mode; it is in step mode after fmi3ExitInitializationMode")
    })
}

/// Functions without a use here: each logs its name and why, and returns `fmi3Error`.
macro_rules! refuse {
    ($why:expr => $( fn $name:ident($($arg:ident: $ty:ty),*); )*) => { $(
        #[no_mangle]
        pub unsafe extern "C" fn $name(instance: Instance, $($arg: $ty),*) -> Status {
            let _ = ($($arg,)*);
            call(instance, stringify!($name), |_| ffi::unsupported(stringify!($name), $why))
        }
    )* };
}

refuse! { "the FMU has no variables of this type" =>
    fn fmi3GetFloat32(vrs: *const Vr, n_vrs: usize, values: *mut f32, n_values: usize);
    fn fmi3GetInt8(vrs: *const Vr, n_vrs: usize, values: *mut i8, n_values: usize);
    fn fmi3GetUInt8(vrs: *const Vr, n_vrs: usize, values: *mut u8, n_values: usize);
    fn fmi3GetInt16(vrs: *const Vr, n_vrs: usize, values: *mut i16, n_values: usize);
    fn fmi3GetUInt16(vrs: *const Vr, n_vrs: usize, values: *mut u16, n_values: usize);
    fn fmi3GetUInt32(vrs: *const Vr, n_vrs: usize, values: *mut u32, n_values: usize);
    fn fmi3GetUInt64(vrs: *const Vr, n_vrs: usize, values: *mut u64, n_values: usize);
    fn fmi3GetBinary(vrs: *const Vr, n_vrs: usize, sizes: *mut usize, values: *mut *const u8, n_values: usize);
    fn fmi3GetClock(vrs: *const Vr, n_vrs: usize, values: *mut bool);
    fn fmi3SetFloat32(vrs: *const Vr, n_vrs: usize, values: *const f32, n_values: usize);
    fn fmi3SetInt8(vrs: *const Vr, n_vrs: usize, values: *const i8, n_values: usize);
    fn fmi3SetUInt8(vrs: *const Vr, n_vrs: usize, values: *const u8, n_values: usize);
    fn fmi3SetInt16(vrs: *const Vr, n_vrs: usize, values: *const i16, n_values: usize);
    fn fmi3SetUInt16(vrs: *const Vr, n_vrs: usize, values: *const u16, n_values: usize);
    fn fmi3SetUInt32(vrs: *const Vr, n_vrs: usize, values: *const u32, n_values: usize);
    fn fmi3SetUInt64(vrs: *const Vr, n_vrs: usize, values: *const u64, n_values: usize);
    fn fmi3SetBinary(vrs: *const Vr, n_vrs: usize, sizes: *const usize, values: *const *const u8, n_values: usize);
    fn fmi3SetClock(vrs: *const Vr, n_vrs: usize, values: *const bool);
}

refuse! { "canGetAndSetFMUState and canSerializeFMUState are false: the soil lives in the daemon (use its checkpoints)" =>
    fn fmi3GetFMUState(state: *mut *mut c_void);
    fn fmi3SetFMUState(state: *mut c_void);
    fn fmi3FreeFMUState(state: *mut *mut c_void);
    fn fmi3SerializedFMUStateSize(state: *mut c_void, size: *mut usize);
    fn fmi3SerializeFMUState(state: *mut c_void, bytes: *mut u8, size: usize);
    fn fmi3DeserializeFMUState(bytes: *const u8, size: usize, state: *mut *mut c_void);
}

refuse! { "the FMU provides no dependencies or derivatives" =>
    fn fmi3GetNumberOfVariableDependencies(vr: Vr, n: *mut usize);
    fn fmi3GetVariableDependencies(dependent: Vr, element_indices: *mut usize, independents: *mut Vr, independent_indices: *mut usize, kinds: *mut c_int, n: usize);
    fn fmi3GetDirectionalDerivative(unknowns: *const Vr, n_unknowns: usize, knowns: *const Vr, n_knowns: usize, seed: *const f64, n_seed: usize, sensitivity: *mut f64, n_sensitivity: usize);
    fn fmi3GetAdjointDerivative(unknowns: *const Vr, n_unknowns: usize, knowns: *const Vr, n_knowns: usize, seed: *const f64, n_seed: usize, sensitivity: *mut f64, n_sensitivity: usize);
    fn fmi3GetOutputDerivatives(vrs: *const Vr, n_vrs: usize, orders: *const i32, values: *mut f64, n_values: usize);
}

refuse! { "the FMU has no event mode, configuration mode or clocks" =>
    fn fmi3EnterEventMode();
    fn fmi3EnterConfigurationMode();
    fn fmi3ExitConfigurationMode();
    fn fmi3GetIntervalDecimal(vrs: *const Vr, n_vrs: usize, intervals: *mut f64, qualifiers: *mut c_int);
    fn fmi3GetIntervalFraction(vrs: *const Vr, n_vrs: usize, counters: *mut u64, resolutions: *mut u64, qualifiers: *mut c_int);
    fn fmi3GetShiftDecimal(vrs: *const Vr, n_vrs: usize, shifts: *mut f64);
    fn fmi3GetShiftFraction(vrs: *const Vr, n_vrs: usize, counters: *mut u64, resolutions: *mut u64);
    fn fmi3SetIntervalDecimal(vrs: *const Vr, n_vrs: usize, intervals: *const f64);
    fn fmi3SetIntervalFraction(vrs: *const Vr, n_vrs: usize, counters: *const u64, resolutions: *const u64);
    fn fmi3SetShiftDecimal(vrs: *const Vr, n_vrs: usize, shifts: *const f64);
    fn fmi3SetShiftFraction(vrs: *const Vr, n_vrs: usize, counters: *const u64, resolutions: *const u64);
    fn fmi3EvaluateDiscreteStates();
    fn fmi3UpdateDiscreteStates(needs_update: *mut bool, terminate: *mut bool, nominals_changed: *mut bool, values_changed: *mut bool, next_event_defined: *mut bool, next_event_time: *mut f64);
    fn fmi3ActivateModelPartition(clock: Vr, activation_time: f64);
}

refuse! { "the FMU is co-simulation only" =>
    fn fmi3EnterContinuousTimeMode();
    fn fmi3CompletedIntegratorStep(no_set_prior: bool, enter_event_mode: *mut bool, terminate: *mut bool);
    fn fmi3SetTime(time: f64);
    fn fmi3SetContinuousStates(states: *const f64, n: usize);
    fn fmi3GetContinuousStateDerivatives(derivatives: *mut f64, n: usize);
    fn fmi3GetEventIndicators(indicators: *mut f64, n: usize);
    fn fmi3GetContinuousStates(states: *mut f64, n: usize);
    fn fmi3GetNominalsOfContinuousStates(nominals: *mut f64, n: usize);
    fn fmi3GetNumberOfEventIndicators(n: *mut usize);
    fn fmi3GetNumberOfContinuousStates(n: *mut usize);
}
