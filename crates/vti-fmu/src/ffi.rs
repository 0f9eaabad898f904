//! What the FMI 3.0 and 2.0 C layers share: the instance behind the C handle, its logger, and
//! the wrapper every C function goes through (null check, no unwinding into the importer,
//! errors logged with the call's name).
#![allow(unsafe_code, reason = "the FMI C ABI hands raw pointers; each is checked for null before use")]

use crate::wheel::{FmuError, Wheel};
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// FMI status codes (the same numbers in FMI 2.0 and 3.0).
pub const OK: c_int = 0;
pub const WARNING: c_int = 1;
pub const ERROR: c_int = 3;
pub const FATAL: c_int = 4;

/// FMI 3.0 `fmi3LogMessageCallback`.
pub type Fmi3Log = Option<unsafe extern "C" fn(env: *mut c_void, status: c_int, category: *const c_char, message: *const c_char)>;
/// FMI 2.0 `fmi2CallbackLogger` (printf-style; called with "%s").
pub type Fmi2Log = Option<
    unsafe extern "C" fn(
        env: *mut c_void,
        instance: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
        ...
    ),
>;

/// Where log messages go.
#[derive(Debug)]
pub enum Logger {
    Fmi3 { cb: Fmi3Log, env: *mut c_void },
    Fmi2 { cb: Fmi2Log, env: *mut c_void, name: CString },
}

/// The instance behind an FMI handle.
#[derive(Debug)]
pub struct Fmu {
    pub wheel: Wheel,
    pub logger: Logger,
    /// Debug logging on (`loggingOn`), and the categories enabled (empty: all).
    pub logging_on: bool,
    pub categories: Vec<String>,
    /// The strings handed out by the last GetString (valid until the next call).
    pub strings: Vec<CString>,
    /// FMI 2.0: the start time of fmi2SetupExperiment.
    pub start_time_s: f64,
}

fn cstring(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

impl Fmu {
    pub fn new(name: &str, logger: Logger, logging_on: bool) -> Fmu {
        Fmu { wheel: Wheel::new(name), logger, logging_on, categories: Vec::new(), strings: Vec::new(), start_time_s: 0.0 }
    }

    /// Logs `message`: errors and warnings always (as the FMI reference FMUs do, so a tool
    /// shows why a call failed), the other categories when debug logging enabled them.
    pub fn log(&self, status: c_int, category: &str, message: &str) {
        let always = status >= WARNING;
        let enabled = self.logging_on && (self.categories.is_empty() || self.categories.iter().any(|c| c == category));
        if !(always || enabled) {
            return;
        }
        let (cat, msg) = (cstring(category), cstring(message));
        // SAFETY: the callbacks are the importer's, called with valid NUL-terminated strings.
        unsafe {
            match &self.logger {
                Logger::Fmi3 { cb: Some(cb), env } => cb(*env, status, cat.as_ptr(), msg.as_ptr()),
                Logger::Fmi2 { cb: Some(cb), env, name } => {
                    // FMI 2.0 reads `#…#` as a variable reference; a literal '#' is "##".
                    let msg = cstring(&message.replace('#', "##"));
                    cb(*env, name.as_ptr(), status, cat.as_ptr(), c"%s".as_ptr(), msg.as_ptr())
                }
                _ => {}
            }
        }
    }

    fn flush_notes(&mut self) {
        for (category, note) in self.wheel.take_notes() {
            let status = if category == "logStatusWarning" { WARNING } else { OK };
            self.log(status, category, &note);
        }
    }
}

/// Reads a C string (`None` for NULL or invalid UTF-8).
///
/// # Safety
/// `s` is NULL or a NUL-terminated string.
pub unsafe fn text<'a>(s: *const c_char) -> Option<&'a str> {
    if s.is_null() {
        None
    } else {
        CStr::from_ptr(s).to_str().ok()
    }
}

/// Runs `f` on the instance behind `instance`: NULL is an error, a panic is Fatal (never
/// unwinds into the importer), an `Err` is logged naming `what` and returns Error; warnings
/// noted on the way are logged too.
///
/// # Safety
/// `instance` is NULL or a handle from this library's Instantiate, not yet freed.
pub unsafe fn call(instance: *mut c_void, what: &str, f: impl FnOnce(&mut Fmu) -> Result<c_int, FmuError>) -> c_int {
    if instance.is_null() {
        return ERROR;
    }
    let fmu = &mut *(instance as *mut Fmu);
    let result = catch_unwind(AssertUnwindSafe(|| f(&mut *fmu)));
    fmu.flush_notes();
    match result {
        Ok(Ok(status)) => status,
        Ok(Err(e)) => {
            fmu.log(ERROR, "logStatusError", &format!("{what}: {}", vti_client::report(&e)));
            ERROR
        }
        Err(panic) => {
            let why = panic.downcast_ref::<String>().cloned().or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()));
            fmu.log(FATAL, "logStatusError", &format!("{what}: internal error: {}", why.unwrap_or_default()));
            FATAL
        }
    }
}

/// The slice behind a C array of `n` values (empty for n = 0; an error for NULL with n > 0).
///
/// # Safety
/// `p` is NULL or points to `n` values.
pub unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], FmuError> {
    match (p.is_null(), n) {
        (_, 0) => Ok(&[]),
        (true, _) => Err(FmuError::Usage(format!("{what} is NULL"))),
        (false, _) => Ok(std::slice::from_raw_parts(p, n)),
    }
}

/// The mutable slice behind a C array of `n` values.
///
/// # Safety
/// `p` is NULL or points to `n` writable values.
pub unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T], FmuError> {
    match (p.is_null(), n) {
        (_, 0) => Ok(&mut []),
        (true, _) => Err(FmuError::Usage(format!("{what} is NULL"))),
        (false, _) => Ok(std::slice::from_raw_parts_mut(p, n)),
    }
}

/// Gets scalar variables: one value per reference.
///
/// # Safety
/// As [`slice()`] and [`slice_mut()`].
pub unsafe fn get_values<T>(
    fmu: &Fmu,
    vrs: *const u32,
    n_vrs: usize,
    values: *mut T,
    n_values: usize,
    get: impl Fn(&Fmu, u32) -> Result<T, FmuError>,
) -> Result<c_int, FmuError> {
    if n_vrs != n_values {
        return Err(FmuError::Usage(format!("{n_vrs} value references but {n_values} values (every variable is a scalar)")));
    }
    let vrs = slice(vrs, n_vrs, "valueReferences")?;
    let out = slice_mut(values, n_values, "values")?;
    for (slot, &vr) in out.iter_mut().zip(vrs) {
        *slot = get(fmu, vr)?;
    }
    Ok(OK)
}

/// Sets scalar variables: one value per reference.
///
/// # Safety
/// As [`slice()`].
pub unsafe fn set_values<T: Copy>(
    fmu: &mut Fmu,
    vrs: *const u32,
    n_vrs: usize,
    values: *const T,
    n_values: usize,
    set: impl Fn(&mut Fmu, u32, T) -> Result<(), FmuError>,
) -> Result<c_int, FmuError> {
    if n_vrs != n_values {
        return Err(FmuError::Usage(format!("{n_vrs} value references but {n_values} values (every variable is a scalar)")));
    }
    let vrs = slice(vrs, n_vrs, "valueReferences")?;
    let vals = slice(values, n_values, "values")?;
    for (&vr, &x) in vrs.iter().zip(vals) {
        set(fmu, vr, x)?;
    }
    Ok(OK)
}

/// Gets string variables; the pointers stay valid until the next call on the instance.
///
/// # Safety
/// As [`slice()`] and [`slice_mut()`].
pub unsafe fn get_strings(
    fmu: &mut Fmu,
    vrs: *const u32,
    n_vrs: usize,
    values: *mut *const c_char,
    n_values: usize,
) -> Result<c_int, FmuError> {
    if n_vrs != n_values {
        return Err(FmuError::Usage(format!("{n_vrs} value references but {n_values} values")));
    }
    let vrs = slice(vrs, n_vrs, "valueReferences")?;
    let out = slice_mut(values, n_values, "values")?;
    fmu.strings = vrs.iter().map(|&vr| fmu.wheel.get_string(vr).map(cstring)).collect::<Result<_, _>>()?;
    for (slot, s) in out.iter_mut().zip(&fmu.strings) {
        *slot = s.as_ptr();
    }
    Ok(OK)
}

/// Sets string variables.
///
/// # Safety
/// As [`slice()`]; each string NULL or NUL-terminated.
pub unsafe fn set_strings(
    fmu: &mut Fmu,
    vrs: *const u32,
    n_vrs: usize,
    values: *const *const c_char,
    n_values: usize,
) -> Result<c_int, FmuError> {
    if n_vrs != n_values {
        return Err(FmuError::Usage(format!("{n_vrs} value references but {n_values} values")));
    }
    let vrs = slice(vrs, n_vrs, "valueReferences")?;
    let vals = slice(values, n_values, "values")?;
    for (&vr, &s) in vrs.iter().zip(vals) {
        let s = text(s).ok_or_else(|| FmuError::Usage(format!("the string for value reference {vr} is NULL or not UTF-8")))?;
        fmu.wheel.set_string(vr, s)?;
    }
    Ok(OK)
}

/// Enables debug logging and its categories.
///
/// # Safety
/// `categories` is NULL or points to `n` NUL-terminated strings.
pub unsafe fn set_debug_logging(fmu: &mut Fmu, on: bool, n: usize, categories: *const *const c_char) -> Result<c_int, FmuError> {
    let names = slice(categories, n, "categories")?;
    fmu.logging_on = on;
    fmu.categories = names.iter().filter_map(|&c| text(c)).map(str::to_string).collect();
    Ok(OK)
}

/// The error of a function this FMU does not provide.
pub fn unsupported(what: &str, why: &str) -> Result<c_int, FmuError> {
    Err(FmuError::Usage(format!("{what} is not supported: {why}")))
}

/// Frees an instance.
///
/// # Safety
/// `instance` is NULL or a live handle of this library; it is invalid afterwards.
pub unsafe fn free(instance: *mut c_void) {
    if !instance.is_null() {
        let fmu = Box::from_raw(instance as *mut Fmu);
        // Releases the wheel (the client's Drop) without unwinding into the importer.
        let _ = catch_unwind(AssertUnwindSafe(move || drop(fmu)));
    }
}

/// Boxes a new instance and returns its handle.
pub fn instantiate(fmu: Fmu) -> *mut c_void {
    fmu.log(OK, "logEvents", &format!("instantiated `{}`", fmu.wheel.name));
    Box::into_raw(Box::new(fmu)) as *mut c_void
}
