//! The `vti` Python package's native part (`vti._vti`): the client of a running daemon, patches
//! as numpy arrays, the road query and the traction model on arrays of points, and the tires.
//! Every loop over nodes or points runs here, in Rust; Python sees whole arrays.

mod patch;
mod tire;

use iceoryx2::prelude::ipc;
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use patch::Patch;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use std::time::Duration;
use tire::{bulldozing_force, traction, FlexTire, RigidTire, TireForces, TractionParams};
use vti_client::{Client as RustClient, ClientError, ContactPoint, WheelState, PROTOCOL_VERSION};

create_exception!(_vti, VtiError, PyException, "Something the daemon or the bus refused or did not answer.");
create_exception!(_vti, NoDaemon, VtiError, "No VTI daemon serves the instance (start `vti serve` first).");
create_exception!(_vti, VersionMismatch, VtiError, "The daemon speaks another protocol version.");
create_exception!(_vti, Timeout, VtiError, "A reply, patch or energy message did not come in time.");
create_exception!(_vti, Refused, VtiError, "The daemon refused a request; the message gives its reason.");
create_exception!(
    _vti,
    Rejected,
    VtiError,
    "The daemon rejected an input (the terrain is untouched); the message gives its reason."
);
create_exception!(_vti, Reconnected, VtiError, "The daemon restarted; the client reconnected and registered its wheels again.");

/// A client error as the Python exception of its kind, with the daemon's reason.
fn py_err(e: ClientError) -> PyErr {
    let msg = vti_client::report(&e);
    match e {
        ClientError::NoDaemon { .. } => NoDaemon::new_err(msg),
        ClientError::VersionMismatch { .. } => VersionMismatch::new_err(msg),
        ClientError::Timeout { .. } => Timeout::new_err(msg),
        ClientError::Refused { .. } => Refused::new_err(msg),
        ClientError::Rejected(_) => Rejected::new_err(msg),
        ClientError::Reconnected { .. } => Reconnected::new_err(msg),
        ClientError::Invalid(_) => PyValueError::new_err(msg),
        ClientError::Bus { .. } | ClientError::Protocol(_) => VtiError::new_err(msg),
    }
}

fn seconds(name: &str, t: f64) -> PyResult<Duration> {
    if t.is_finite() && (0.0..1e6).contains(&t) {
        Ok(Duration::from_secs_f64(t))
    } else {
        Err(PyValueError::new_err(format!("`{name}` = {t} s: must be finite, 0 ≤ t < 1e6")))
    }
}

/// Rows of an (n, k) array as fixed arrays, or an error naming the argument and its shape.
pub(crate) fn rows<const K: usize, T: numpy::Element + Copy>(name: &str, a: &PyReadonlyArray2<'_, T>) -> PyResult<Vec<[T; K]>> {
    let v = a.as_array();
    if v.ncols() != K {
        return Err(PyValueError::new_err(format!("`{name}` has shape {:?}: expected (n, {K})", v.shape())));
    }
    Ok(v.rows().into_iter().map(|r| std::array::from_fn(|k| r[k])).collect())
}

pub(crate) fn column<'a>(
    name: &str,
    a: &'a PyReadonlyArray1<'_, f64>,
    n: usize,
) -> PyResult<numpy::ndarray::ArrayView1<'a, f64>> {
    let v = a.as_array();
    if v.len() != n {
        return Err(PyValueError::new_err(format!("`{name}` has {} entries: expected {n} (one per point)", v.len())));
    }
    Ok(v)
}

/// What the daemon answered to a registration.
#[pyclass(module = "vti", frozen, get_all)]
#[derive(Clone, Copy)]
struct Registration {
    /// The wheel's id.
    wheel_id: u32,
    /// The first tick the wheel takes part in (lock-step: the tick the daemon steps next).
    start_tick: u64,
    /// The terrain's column spacing (the patch node spacing), m.
    spacing_m: f64,
}

#[pymethods]
impl Registration {
    fn __repr__(&self) -> String {
        format!("Registration(wheel_id={}, start_tick={}, spacing_m={})", self.wheel_id, self.start_tick, self.spacing_m)
    }
}

/// The soil's answer for one tick (lock-step) or one soil step (real time).
#[pyclass(module = "vti", frozen, get_all)]
#[derive(Clone, Copy)]
struct Energy {
    wheel_id: u32,
    tick: u64,
    /// Energy the soil absorbed this tick under this wheel, J.
    energy_step_j: f64,
    /// Since the terrain was created (or reset), J.
    energy_total_j: f64,
    /// This tick's power, W.
    power_w: f64,
    /// Peak sinkage among the columns updated this tick, m.
    peak_sinkage_m: f64,
    /// Soil steps done, this one included.
    soil_step: u64,
}

#[pymethods]
impl Energy {
    fn __repr__(&self) -> String {
        format!(
            "Energy(wheel_id={}, tick={}, energy_step_j={:.6e}, energy_total_j={:.6e}, power_w={:.6e}, peak_sinkage_m={:.6e}, soil_step={})",
            self.wheel_id, self.tick, self.energy_step_j, self.energy_total_j, self.power_w, self.peak_sinkage_m, self.soil_step
        )
    }
}

/// A connection to one daemon instance (`vti serve`). Dropping it releases its wheels.
#[pyclass(module = "vti", unsendable)]
struct Client {
    inner: Option<RustClient<ipc::Service>>,
    timeout: Duration,
}

impl Client {
    fn get(&mut self) -> PyResult<&mut RustClient<ipc::Service>> {
        self.inner.as_mut().ok_or_else(|| VtiError::new_err("the client is closed"))
    }
}

#[pymethods]
impl Client {
    /// Connects to the daemon serving `instance`, waiting up to `timeout_s` for it to come up.
    /// `name` (≤ 31 bytes) is how the daemon's logs and `admin_clients` know this client.
    /// `remote`: Zenoh endpoint(s) of a `vti bridge` ("tcp/host:7447", comma-separated) for a
    /// daemon on another machine; default: `$VTI_REMOTE`, else shared memory.
    #[new]
    #[pyo3(signature = (instance = "default", name = "python", timeout_s = 10.0, remote = None))]
    fn new(instance: &str, name: &str, timeout_s: f64, remote: Option<&str>) -> PyResult<Self> {
        let timeout = seconds("timeout_s", timeout_s)?;
        let transport = match remote {
            Some(r) => vti_client::Transport::zenoh(r),
            None => vti_client::Transport::FromEnv,
        };
        let inner = RustClient::<ipc::Service>::connect_with(instance, name, timeout, transport).map_err(py_err)?;
        Ok(Client { inner: Some(inner), timeout })
    }

    /// Whether this client speaks to its daemon over Zenoh (through a `vti bridge`).
    #[getter]
    fn remote(&self) -> bool {
        self.inner.as_ref().is_some_and(|c| c.is_remote())
    }

    /// The protocol version this package speaks.
    #[classattr]
    fn protocol_version() -> u32 {
        PROTOCOL_VERSION
    }

    /// Registers a wheel: `wheel_id` or any free one.
    #[pyo3(signature = (wheel_id = None))]
    fn register(&mut self, wheel_id: Option<u32>) -> PyResult<Registration> {
        let t = self.timeout;
        let r = self.get()?.register(wheel_id, t).map_err(py_err)?;
        Ok(Registration { wheel_id: r.wheel_id, start_tick: r.start_tick, spacing_m: r.spacing_m })
    }

    /// Releases a wheel this client registered.
    fn release(&mut self, wheel_id: u32) -> PyResult<()> {
        let t = self.timeout;
        self.get()?.release_wheel(wheel_id, t).map_err(py_err)
    }

    /// Sends a wheel's state for `tick` (the daemon answers with its patch). World frame, SI.
    #[pyo3(signature = (wheel_id, tick, position_m, radius_m, width_m, orientation_wxyz = [1.0, 0.0, 0.0, 0.0], linear_velocity_m_s = [0.0; 3], angular_velocity_rad_s = [0.0; 3], sim_time_s = 0.0))]
    fn send_state(
        &mut self,
        wheel_id: u32,
        tick: u64,
        position_m: [f64; 3],
        radius_m: f64,
        width_m: f64,
        orientation_wxyz: [f64; 4],
        linear_velocity_m_s: [f64; 3],
        angular_velocity_rad_s: [f64; 3],
        sim_time_s: f64,
    ) -> PyResult<()> {
        let state = WheelState {
            version: PROTOCOL_VERSION,
            wheel_id,
            tick,
            sim_time_s,
            position_m,
            orientation_wxyz,
            linear_velocity_m_s,
            angular_velocity_rad_s,
            radius_m,
            width_m,
        };
        self.get()?.send_wheel_state(&state).map_err(py_err)
    }

    /// Waits for the wheel's patch of `tick` (or a newer one).
    #[pyo3(signature = (wheel_id, tick, timeout_s = None))]
    fn wait_patch(&mut self, wheel_id: u32, tick: u64, timeout_s: Option<f64>) -> PyResult<Patch> {
        let t = match timeout_s {
            Some(s) => seconds("timeout_s", s)?,
            None => self.timeout,
        };
        let p = self.get()?.wait_patch(wheel_id, tick, t).map_err(py_err)?;
        Ok(Patch(p.clone()))
    }

    /// Sends a wheel's contacts for `tick`: `position_m` (n, 3), `force_n` (n, 3) the force on
    /// the soil, `area_m2` (n,), `slip_velocity_m_s` (n, 2) or None (zero).
    #[pyo3(signature = (wheel_id, tick, position_m, force_n, area_m2, slip_velocity_m_s = None))]
    fn send_contacts(
        &mut self,
        wheel_id: u32,
        tick: u64,
        position_m: PyReadonlyArray2<'_, f64>,
        force_n: PyReadonlyArray2<'_, f64>,
        area_m2: PyReadonlyArray1<'_, f64>,
        slip_velocity_m_s: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<()> {
        let pos = rows::<3, f64>("position_m", &position_m)?;
        let force = rows::<3, f64>("force_n", &force_n)?;
        let n = pos.len();
        if force.len() != n {
            return Err(PyValueError::new_err(format!("`force_n` has {} rows: expected {n} (one per point)", force.len())));
        }
        let area = column("area_m2", &area_m2, n)?;
        let slip = match &slip_velocity_m_s {
            Some(s) => {
                let s = rows::<2, f64>("slip_velocity_m_s", s)?;
                if s.len() != n {
                    return Err(PyValueError::new_err(format!("`slip_velocity_m_s` has {} rows: expected {n}", s.len())));
                }
                s
            }
            None => vec![[0.0; 2]; n],
        };
        self.get()?
            .send_contacts_with(wheel_id, tick, n, |i| ContactPoint {
                position_m: pos[i],
                force_n: force[i].map(|v| v as f32),
                area_m2: area[i] as f32,
                slip_velocity_m_s: slip[i].map(|v| v as f32),
            })
            .map_err(py_err)
    }

    /// Sends the contacts a tire's `contact` gave, written straight into shared memory.
    fn send_tire_contacts(&mut self, wheel_id: u32, tick: u64, forces: &TireForces) -> PyResult<()> {
        let c = &forces.0.contacts;
        self.get()?.send_contacts_with(wheel_id, tick, c.len(), |i| c[i]).map_err(py_err)
    }

    /// Waits for the wheel's energy message of `tick`.
    #[pyo3(signature = (wheel_id, tick, timeout_s = None))]
    fn wait_energy(&mut self, wheel_id: u32, tick: u64, timeout_s: Option<f64>) -> PyResult<Energy> {
        let t = match timeout_s {
            Some(s) => seconds("timeout_s", s)?,
            None => self.timeout,
        };
        let e = self.get()?.wait_energy(wheel_id, tick, t).map_err(py_err)?;
        Ok(Energy {
            wheel_id: e.wheel_id,
            tick: e.tick,
            energy_step_j: e.energy_step_j,
            energy_total_j: e.energy_total_j,
            power_w: e.power_w,
            peak_sinkage_m: e.peak_sinkage_m,
            soil_step: e.soil_step,
        })
    }

    /// Patches and energy messages received for this client's wheels so far.
    fn received(&mut self) -> PyResult<(u64, u64)> {
        let r = self.get()?.received();
        Ok((r.patches, r.energy))
    }

    /// Closes the connection, releasing every wheel it holds.
    fn close(&mut self) {
        self.inner = None;
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __exit__(&mut self, _a: Py<PyAny>, _b: Py<PyAny>, _c: Py<PyAny>) {
        self.close();
    }
}

#[pymodule]
fn _vti(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Client>()?;
    m.add_class::<Registration>()?;
    m.add_class::<Energy>()?;
    m.add_class::<Patch>()?;
    m.add_class::<TractionParams>()?;
    m.add_class::<TireForces>()?;
    m.add_class::<RigidTire>()?;
    m.add_class::<FlexTire>()?;
    m.add_function(wrap_pyfunction!(traction, m)?)?;
    m.add_function(wrap_pyfunction!(bulldozing_force, m)?)?;
    for (name, e) in [
        ("VtiError", py.get_type::<VtiError>()),
        ("NoDaemon", py.get_type::<NoDaemon>()),
        ("VersionMismatch", py.get_type::<VersionMismatch>()),
        ("Timeout", py.get_type::<Timeout>()),
        ("Refused", py.get_type::<Refused>()),
        ("Rejected", py.get_type::<Rejected>()),
        ("Reconnected", py.get_type::<Reconnected>()),
    ] {
        m.add(name, e)?;
    }
    m.add("PROTOCOL_VERSION", PROTOCOL_VERSION)?;
    Ok(())
}
