//! A patch as the Python `vti.Patch`: every field a numpy array built in Rust, and the road
//! query on arrays of points.

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use vti_client::Patch as RustPatch;

/// A wheel's heightmap patch: the deformed surface and the soil's contact properties on a grid
/// of `ny` × `nx` nodes (row j, column i at `origin + (i, j) · spacing`).
#[pyclass(module = "vti", frozen)]
pub(crate) struct Patch(pub(crate) RustPatch);

impl Patch {
    fn grid<'py, T: numpy::Element>(&self, py: Python<'py>, f: impl Fn(&vti_client::PatchNode) -> T) -> Bound<'py, PyArray2<T>> {
        let h = &self.0.header;
        let v: Vec<T> = self.0.nodes.iter().map(f).collect();
        Array2::from_shape_vec((h.ny as usize, h.nx as usize), v).expect("the patch holds nx · ny nodes").into_pyarray(py)
    }
}

#[pymethods]
impl Patch {
    #[getter]
    fn wheel_id(&self) -> u32 {
        self.0.header.wheel_id
    }
    /// The tick this patch answers.
    #[getter]
    fn tick(&self) -> u64 {
        self.0.header.tick
    }
    /// The soil step whose surface this is.
    #[getter]
    fn soil_step(&self) -> u64 {
        self.0.header.soil_step
    }
    /// The newest vehicle tick whose contacts this surface has seen (`None`: none yet).
    #[getter]
    fn contacts_tick(&self) -> Option<u64> {
        let t = self.0.header.contacts_tick;
        (t != vti_client::NO_TICK).then_some(t)
    }
    /// World (x, y) of node (0, 0), m.
    #[getter]
    fn origin_m(&self) -> (f64, f64) {
        (self.0.header.origin_m[0], self.0.header.origin_m[1])
    }
    /// Node spacing, m.
    #[getter]
    fn spacing_m(&self) -> f64 {
        self.0.header.spacing_m
    }
    /// (ny, nx): the shape of every grid array.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.0.header.ny as usize, self.0.header.nx as usize)
    }
    /// World height of the surface, m, as float64 (ny, nx).
    #[getter]
    fn height_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let datum = self.0.header.height_datum_m;
        self.grid(py, |n| datum + n.height_m as f64)
    }
    /// Unit surface normals, (ny, nx, 3) float32.
    #[getter]
    fn normal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f32>> {
        let h = &self.0.header;
        let v: Vec<f32> = self.0.nodes.iter().flat_map(|n| n.normal).collect();
        Array3::from_shape_vec((h.ny as usize, h.nx as usize, 3), v).expect("nx · ny nodes").into_pyarray(py)
    }
    /// Contact stiffness, Pa/m (ny, nx).
    #[getter]
    fn stiffness_pa_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.stiffness_pa_m)
    }
    /// Contact damping, Pa·s/m (ny, nx).
    #[getter]
    fn damping_pa_s_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.damping_pa_s_m)
    }
    /// Cohesion, Pa (ny, nx).
    #[getter]
    fn cohesion_pa<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.cohesion_pa)
    }
    /// Friction angle, rad (ny, nx).
    #[getter]
    fn friction_angle_rad<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.friction_angle_rad)
    }
    /// Janosi shear deformation modulus K, m (ny, nx).
    #[getter]
    fn shear_modulus_k_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.shear_modulus_k_m)
    }
    /// USCS class code of each node (ny, nx).
    #[getter]
    fn uscs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<u8>> {
        self.grid(py, |n| n.uscs)
    }
    /// The equilibrium pressure the surface carries, Pa (ny, nx).
    #[getter]
    fn surface_stress_pa<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.surface_stress_pa)
    }

    /// The road query at world points: a dict of float64 arrays `height_m`, `dzdx`, `dzdy`,
    /// `stiffness_pa_m`, `damping_pa_s_m`, `cohesion_pa`, `friction_angle_rad`,
    /// `shear_modulus_k_m`, `surface_stress_pa`, bilinear in the four surrounding nodes, NaN
    /// outside the patch; and `inside` (bool).
    fn road<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray1<'_, f64>,
        y: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let (x, y) = (x.as_array(), y.as_array());
        if x.len() != y.len() {
            return Err(PyValueError::new_err(format!("`x` has {} entries and `y` {}: they must match", x.len(), y.len())));
        }
        let names = [
            "height_m",
            "dzdx",
            "dzdy",
            "stiffness_pa_m",
            "damping_pa_s_m",
            "cohesion_pa",
            "friction_angle_rad",
            "shear_modulus_k_m",
            "surface_stress_pa",
        ];
        let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(x.len()); names.len()];
        let mut inside = Vec::with_capacity(x.len());
        for (&xi, &yi) in x.iter().zip(y.iter()) {
            let r = self.0.road(xi, yi);
            inside.push(r.is_some());
            let v = r.map_or([f64::NAN; 9], |r| {
                [
                    r.height_m,
                    r.dzdx,
                    r.dzdy,
                    r.stiffness_pa_m,
                    r.damping_pa_s_m,
                    r.cohesion_pa,
                    r.friction_angle_rad,
                    r.shear_modulus_k_m,
                    r.surface_stress_pa,
                ]
            });
            for (c, vk) in cols.iter_mut().zip(v) {
                c.push(vk);
            }
        }
        let d = pyo3::types::PyDict::new(py);
        for (name, c) in names.iter().zip(cols) {
            d.set_item(name, PyArray1::from_vec(py, c))?;
        }
        d.set_item("inside", PyArray1::from_vec(py, inside))?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let h = &self.0.header;
        format!(
            "Patch(wheel_id={}, tick={}, soil_step={}, shape=({}, {}), origin_m=({}, {}), spacing_m={})",
            h.wheel_id, h.tick, h.soil_step, h.ny, h.nx, h.origin_m[0], h.origin_m[1], h.spacing_m
        )
    }
}
