//! The terrain database: a grid of columns of layered soil elements, state as
//! structure-of-arrays, with height and normal queries.

use crate::grid::{GridError, GroundModel, TerrainGrid};
use crate::tables::InfluenceTables;
use vti_soil::compaction::{elastic_compliance_m_pa, known_below_preconsolidation, preconsolidation_pa, tangent_compliance_m_pa};
use vti_soil::{ElementState, SoilModel};

/// Standard gravity, m/s², for the optional overburden.
pub const GRAVITY_M_S2: f64 = 9.80665;

/// Per-element state, structure-of-arrays. Element `e` of column `c` is at index
/// `c * layers + e` (columns contiguous, top element first); column `c = j * nx + i`.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ElementArrays {
    /// Bulk density, kg/m³.
    pub rho_kg_m3: Vec<f32>,
    /// Plastic density (labels the rebound line; gives σ_pc), kg/m³.
    pub rho_plastic_kg_m3: Vec<f32>,
    /// Thickness, m.
    pub thickness_m: Vec<f32>,
    /// Driver stress of the last tick, Pa.
    pub sigma_last_pa: Vec<f32>,
    /// Accumulated deformation energy, J.
    pub energy_j: Vec<f32>,
    /// Dry mass per unit area (constant), kg/m².
    pub mass_kg_m2: Vec<f32>,
    /// Index into the terrain's soil palette.
    pub soil: Vec<u16>,
}

/// Per-column state.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ColumnArrays {
    /// Undisturbed surface height, m (world z).
    pub undisturbed_m: Vec<f64>,
    /// Initial total thickness of the column's elements, m.
    pub thickness0_m: Vec<f64>,
    /// Current surface height, m: undisturbed − sinkage.
    pub height_m: Vec<f64>,
    /// Accumulated deformation energy of the column, J.
    pub energy_j: Vec<f64>,
    /// Power of the last tick, W.
    pub power_w: Vec<f64>,
}

/// The energy absorbed per element in a vertical section of the terrain
/// ([`Terrain::energy_section`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EnergySection {
    pub layers: usize,
    pub columns: usize,
    /// J/m³, layer-major (layer 0 at the top).
    pub energy_j_m3: Vec<f32>,
}

/// A terrain: its configuration, soil palette, influence tables and state.
#[derive(Debug, Clone)]
pub struct Terrain {
    pub(crate) grid: TerrainGrid,
    pub(crate) soils: Vec<SoilModel>,
    pub(crate) tables: std::sync::Arc<InfluenceTables>,
    /// Element state.
    pub elements: ElementArrays,
    /// Column state.
    pub columns: ColumnArrays,
    /// Ticks stepped so far.
    pub tick: u64,
    /// Total deformation energy, J (the sum of the columns').
    pub energy_total_j: f64,
}

impl Terrain {
    /// A fresh, undisturbed terrain on `ground`, with the grid's own load reach.
    pub fn build(grid: TerrainGrid, ground: &dyn GroundModel) -> Result<Terrain, GridError> {
        grid.validate()?;
        let tables = std::sync::Arc::new(grid.influence_tables(grid.reach_columns()));
        Terrain::build_valid(grid, ground, tables)
    }

    /// As [`Terrain::build`], with influence tables made before (tiles of one world share
    /// theirs, whose reach is the world's and not limited by the tile's size). The tables must
    /// be this grid's ([`TerrainGrid::influence_tables`]).
    pub fn build_with(
        grid: TerrainGrid,
        ground: &dyn GroundModel,
        tables: std::sync::Arc<InfluenceTables>,
    ) -> Result<Terrain, GridError> {
        grid.validate()?;
        Terrain::build_valid(grid, ground, tables)
    }

    /// [`Terrain::build_with`] on a grid already validated.
    fn build_valid(
        grid: TerrainGrid,
        ground: &dyn GroundModel,
        tables: std::sync::Arc<InfluenceTables>,
    ) -> Result<Terrain, GridError> {
        let [nx, ny] = grid.columns;
        let nz = grid.layers;
        let soils = ground.soils();
        // One column's undisturbed elements per distinct stack of soils, settled under the
        // overburden when that is on, each with its dry mass per area m = ρ h (f32) and its
        // thickness as m/ρ: the thickness every step of the law leaves (h = m/ρ), so a step
        // that leaves ρ as it is (the quiet path) leaves h as it is too, to the bit.
        let column_of = |stack: &[u16]| -> Vec<(ElementState, f32)> {
            let mut above_kg_m2 = 0.0;
            stack
                .iter()
                .map(|&s| {
                    let soil = &soils[s as usize];
                    let e = ElementState::undisturbed(soil, grid.layer_thickness_m);
                    let m = e.thickness_m as f64 * e.rho_kg_m3 as f64;
                    let geo = GRAVITY_M_S2 * (above_kg_m2 + 0.5 * m);
                    above_kg_m2 += m;
                    let e = if grid.overburden { ElementState::settled(soil, grid.layer_thickness_m, geo) } else { e };
                    let mass = e.thickness_m * e.rho_kg_m3;
                    (ElementState { thickness_m: mass / e.rho_kg_m3, ..e }, mass)
                })
                .collect()
        };
        let n = nx * ny * nz;
        let mut elements = ElementArrays {
            rho_kg_m3: Vec::with_capacity(n),
            rho_plastic_kg_m3: Vec::with_capacity(n),
            thickness_m: Vec::with_capacity(n),
            sigma_last_pa: Vec::with_capacity(n),
            energy_j: Vec::with_capacity(n),
            mass_kg_m2: Vec::with_capacity(n),
            soil: Vec::with_capacity(n),
        };
        // Per distinct stack: its soils, its elements with their masses, its total thickness.
        type Stack = (Vec<u16>, Vec<(ElementState, f32)>, f64);
        let mut stacks: Vec<Stack> = Vec::new();
        let mut undisturbed = Vec::with_capacity(nx * ny);
        let mut thickness0 = Vec::with_capacity(nx * ny);
        let mut soils_here = vec![0u16; nz];
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = grid.column_centre(i, j);
                let z =
                    ground.height(x, y).ok_or_else(|| GridError::NotCovered { i, j, x, y, why: ground.why_no_height(x, y) })?;
                undisturbed.push(z);
                for (k, s) in soils_here.iter_mut().enumerate() {
                    *s = ground.soil_at(x, y, (k as f64 + 0.5) * grid.layer_thickness_m);
                }
                let at = match stacks.iter().position(|(s, _, _)| *s == soils_here) {
                    Some(p) => p,
                    None => {
                        let column = column_of(&soils_here);
                        let total: f64 = column.iter().map(|(e, _)| e.thickness_m as f64).sum();
                        stacks.push((soils_here.clone(), column, total));
                        stacks.len() - 1
                    }
                };
                let (soil, column, total) = &stacks[at];
                for ((e, mass), &s) in column.iter().zip(soil) {
                    elements.rho_kg_m3.push(e.rho_kg_m3);
                    elements.rho_plastic_kg_m3.push(e.rho_plastic_kg_m3);
                    elements.thickness_m.push(e.thickness_m);
                    elements.sigma_last_pa.push(e.sigma_last_pa);
                    elements.energy_j.push(e.energy_j);
                    elements.mass_kg_m2.push(*mass);
                    elements.soil.push(s);
                }
                thickness0.push(*total);
            }
        }
        let columns = ColumnArrays {
            height_m: undisturbed.clone(),
            undisturbed_m: undisturbed,
            thickness0_m: thickness0,
            energy_j: vec![0.0; nx * ny],
            power_w: vec![0.0; nx * ny],
        };
        Ok(Terrain { grid, soils: soils.to_vec(), tables, elements, columns, tick: 0, energy_total_j: 0.0 })
    }

    /// A terrain in a saved state (a tile read back from disk): the state as it was, on this
    /// grid, with these soils and tables. The arrays must have the grid's sizes.
    pub fn from_state(
        grid: TerrainGrid,
        soils: Vec<SoilModel>,
        tables: std::sync::Arc<InfluenceTables>,
        elements: ElementArrays,
        columns: ColumnArrays,
        tick: u64,
        energy_total_j: f64,
    ) -> Result<Terrain, GridError> {
        let cells = grid.columns[0] * grid.columns[1];
        let n = cells * grid.layers;
        let sizes = [
            ("elements.rho_kg_m3", elements.rho_kg_m3.len(), n),
            ("elements.rho_plastic_kg_m3", elements.rho_plastic_kg_m3.len(), n),
            ("elements.thickness_m", elements.thickness_m.len(), n),
            ("elements.sigma_last_pa", elements.sigma_last_pa.len(), n),
            ("elements.energy_j", elements.energy_j.len(), n),
            ("elements.mass_kg_m2", elements.mass_kg_m2.len(), n),
            ("elements.soil", elements.soil.len(), n),
            ("columns.undisturbed_m", columns.undisturbed_m.len(), cells),
            ("columns.thickness0_m", columns.thickness0_m.len(), cells),
            ("columns.height_m", columns.height_m.len(), cells),
            ("columns.energy_j", columns.energy_j.len(), cells),
            ("columns.power_w", columns.power_w.len(), cells),
        ];
        if let Some(&(what, got, expected)) = sizes.iter().find(|(_, got, expected)| got != expected) {
            return Err(GridError::StateSize { what, expected, got });
        }
        if let Some(&s) = elements.soil.iter().find(|&&s| s as usize >= soils.len()) {
            return Err(GridError::OutOfRange { field: "elements.soil", value: s as f64, allowed: "an index into the soils" });
        }
        Ok(Terrain { grid, soils, tables, elements, columns, tick, energy_total_j })
    }

    /// The grid and the stress model.
    pub fn grid(&self) -> &TerrainGrid {
        &self.grid
    }

    /// Soil palette (indexed by [`ElementArrays::soil`]).
    pub fn soils(&self) -> &[SoilModel] {
        &self.soils
    }

    /// The influence tables.
    pub fn tables(&self) -> &std::sync::Arc<InfluenceTables> {
        &self.tables
    }

    /// Columns along x and y.
    pub fn size(&self) -> [usize; 2] {
        self.grid.columns
    }

    /// Elements per column.
    pub fn layers(&self) -> usize {
        self.grid.layers
    }

    /// Grid spacing, m.
    pub fn spacing(&self) -> f64 {
        self.grid.spacing_m
    }

    /// Column index of (i, j).
    #[inline]
    pub fn column_index(&self, i: usize, j: usize) -> usize {
        j * self.grid.columns[0] + i
    }

    /// World (x, y) of the centre of column (i, j).
    pub fn column_centre(&self, i: usize, j: usize) -> (f64, f64) {
        self.grid.column_centre(i, j)
    }

    /// The state of element `k` (0 = top) of column (i, j).
    pub fn element(&self, i: usize, j: usize, k: usize) -> ElementState {
        let e = self.column_index(i, j) * self.layers() + k;
        let a = &self.elements;
        ElementState {
            rho_kg_m3: a.rho_kg_m3[e],
            rho_plastic_kg_m3: a.rho_plastic_kg_m3[e],
            thickness_m: a.thickness_m[e],
            sigma_last_pa: a.sigma_last_pa[e],
            energy_j: a.energy_j[e],
        }
    }

    /// Soil model of element `k` of column (i, j).
    pub fn soil_of(&self, i: usize, j: usize, k: usize) -> &SoilModel {
        &self.soils[self.elements.soil[self.column_index(i, j) * self.layers() + k] as usize]
    }

    /// Sinkage of column (i, j), m: Σ(h_initial − h).
    pub fn sinkage(&self, i: usize, j: usize) -> f64 {
        let c = self.column_index(i, j);
        self.columns.undisturbed_m[c] - self.columns.height_m[c]
    }

    /// Preconsolidation stress of element `k` of column (i, j), Pa.
    pub fn preconsolidation(&self, i: usize, j: usize, k: usize) -> f64 {
        preconsolidation_pa(self.soil_of(i, j, k), &self.element(i, j, k))
    }

    /// The energy each element of the column row through `y_m` has absorbed, over its volume
    /// (J/m³), layer-major: `[k * nx + i]` (`None` off the terrain).
    pub fn energy_section(&self, y_m: f64) -> Option<EnergySection> {
        let c = &self.grid;
        let [nx, ny] = c.columns;
        let nz = c.layers;
        let j = ((y_m - c.origin_m[1]) / c.spacing_m).floor();
        if !(0.0..ny as f64).contains(&j) {
            return None;
        }
        let row = j as usize * nx * nz;
        let area = c.spacing_m * c.spacing_m;
        let e = &self.elements;
        let mut energy_j_m3 = vec![0.0f32; nz * nx];
        for i in 0..nx {
            for k in 0..nz {
                let idx = row + i * nz + k;
                energy_j_m3[k * nx + i] = (e.energy_j[idx] as f64 / (area * e.thickness_m[idx] as f64)) as f32;
            }
        }
        Some(EnergySection { layers: nz, columns: nx, energy_j_m3 })
    }

    /// Material depth of the centre of layer k below the surface, m (where stresses are taken).
    pub fn layer_depth(&self, k: usize) -> f64 {
        (k as f64 + 0.5) * self.grid.layer_thickness_m
    }

    /// Fractional grid coordinates of world (x, y) in column-centre units, or `None` outside
    /// the terrain's extent.
    pub fn grid_coords(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let s = self.grid.spacing_m;
        let [nx, ny] = self.grid.columns;
        let (u, v) = ((x - self.grid.origin_m[0]) / s, (y - self.grid.origin_m[1]) / s);
        if u >= 0.0 && v >= 0.0 && u <= nx as f64 && v <= ny as f64 {
            Some((u - 0.5, v - 0.5))
        } else {
            None
        }
    }

    /// The four column-centre nodes around fractional coordinates and the bilinear weights
    /// (clamped at the edges, where the outermost half cell is flat).
    #[inline]
    pub fn bilinear_stencil(&self, gu: f64, gv: f64) -> ([usize; 2], [usize; 2], f64, f64) {
        let [nx, ny] = self.grid.columns;
        let (i0, i1, wx) = crate::stencil::axis(gu, nx);
        let (j0, j1, wy) = crate::stencil::axis(gv, ny);
        ([i0, i1], [j0, j1], wx, wy)
    }

    /// Current surface height at world (x, y), bilinear in the four nearest column centres;
    /// `None` outside the terrain.
    pub fn height_at(&self, x: f64, y: f64) -> Option<f64> {
        self.surface_at(x, y).map(|(z, _, _)| z)
    }

    /// Unit surface normal at world (x, y) from the same bilinear stencil.
    pub fn normal_at(&self, x: f64, y: f64) -> Option<[f64; 3]> {
        self.surface_at(x, y).map(|(_, dzdx, dzdy)| normal_from_slopes(dzdx, dzdy))
    }

    /// Height and slopes (dz/dx, dz/dy) of the bilinear surface at (x, y).
    pub fn surface_at(&self, x: f64, y: f64) -> Option<(f64, f64, f64)> {
        let (gu, gv) = self.grid_coords(x, y)?;
        let ([i0, i1], [j0, j1], wx, wy) = self.bilinear_stencil(gu, gv);
        let h = |i, j| self.columns.height_m[self.column_index(i, j)];
        let (h00, h10, h01, h11) = (h(i0, j0), h(i1, j0), h(i0, j1), h(i1, j1));
        let z = h00 * (1.0 - wx) * (1.0 - wy) + h10 * wx * (1.0 - wy) + h01 * (1.0 - wx) * wy + h11 * wx * wy;
        let s = self.grid.spacing_m;
        // Slopes are zero across the flat outer half cells.
        let inside_x = gu > 0.0 && gu < (self.grid.columns[0] - 1) as f64;
        let inside_y = gv > 0.0 && gv < (self.grid.columns[1] - 1) as f64;
        let dzdx = if inside_x { ((h10 - h00) * (1.0 - wy) + (h11 - h01) * wy) / s } else { 0.0 };
        let dzdy = if inside_y { ((h01 - h00) * (1.0 - wx) + (h11 - h10) * wx) / s } else { 0.0 };
        Some((z, dzdx, dzdy))
    }

    /// Contact stiffness (Pa/m) of column (i, j) for a pressure increment over a footprint of
    /// half-size `a_m` (PHYSICS.md §5): k = 1 / Σ h_k I_k / M_k with I_k = 1 − c^ν the
    /// circular-load factor at the element's depth and M_k its constrained tangent modulus.
    pub fn contact_stiffness(&self, i: usize, j: usize, a_m: f64) -> f64 {
        self.contact_stiffness_for(i, j, &Footprint::new(&self.grid, a_m))
    }

    /// [`Terrain::contact_stiffness`] with the layers' factors computed once (a patch's nodes
    /// share them); the same bits. Each layer's h_k/M_k is its
    /// [`tangent_compliance_m_pa`] (without the void ratio).
    ///
    /// A column of one soil whose every element is [`known_below_preconsolidation`] (all but
    /// those under a wheel's highest stresses) takes the elastic branch's compliance
    /// ([`elastic_compliance_m_pa`]) eight layers at a time, the divisions side by side, summed
    /// in layer order as the element-by-element sum: the same bits.
    pub fn contact_stiffness_for(&self, i: usize, j: usize, footprint: &Footprint) -> f64 {
        let nz = self.layers();
        let c = self.column_index(i, j) * nz;
        let e = &self.elements;
        let (mass, last, rho_p, soil) =
            (&e.mass_kg_m2[c..c + nz], &e.sigma_last_pa[c..c + nz], &e.rho_plastic_kg_m3[c..c + nz], &e.soil[c..c + nz]);
        let factors = &footprint.factors[..nz];
        let model = &self.soils[soil[0] as usize];
        let elastic = soil
            .iter()
            .zip(last)
            .zip(rho_p)
            .map(|((&s, &l), &r)| u32::from((s == soil[0]) & known_below_preconsolidation(model, l, r)))
            .sum::<u32>();
        let mut compliance = 0.0;
        if elastic as usize == nz {
            const LANES: usize = 8;
            let mut terms = [0.0f64; LANES];
            for ((f, m), l) in factors.chunks(LANES).zip(mass.chunks(LANES)).zip(last.chunks(LANES)) {
                for (t, ((&f, &m), &l)) in terms.iter_mut().zip(f.iter().zip(m).zip(l)) {
                    *t = f * elastic_compliance_m_pa(model, l, m);
                }
                compliance = terms[..f.len()].iter().fold(compliance, |a, &t| a + t);
            }
        } else {
            // Element by element, the exponential only where the elastic branch is not known.
            for k in 0..nz {
                let model = &self.soils[soil[k] as usize];
                compliance += factors[k]
                    * if known_below_preconsolidation(model, last[k], rho_p[k]) {
                        elastic_compliance_m_pa(model, last[k], mass[k])
                    } else {
                        tangent_compliance_m_pa(model, &self.element(i, j, k), mass[k])
                    };
            }
        }
        1.0 / compliance
    }

    /// Total dry mass per unit area of column (i, j) from the current state, Σ ρ h (kg/m²).
    pub fn column_mass(&self, i: usize, j: usize) -> f64 {
        let c = self.column_index(i, j) * self.layers();
        (c..c + self.layers()).map(|e| self.elements.rho_kg_m3[e] as f64 * self.elements.thickness_m[e] as f64).sum()
    }
}

/// The circular-load factors I_k = 1 − c_k^ν, c_k = z_k / √(a² + z_k²), of every layer for a
/// footprint of half-size a (the contact stiffness's depth weights, PHYSICS.md §5).
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    pub half_size_m: f64,
    pub factors: [f64; crate::grid::MAX_LAYERS],
}

impl Footprint {
    /// The factors of the layers of `cfg` for half-size `a_m`.
    pub fn new(cfg: &TerrainGrid, a_m: f64) -> Footprint {
        let nu = cfg.concentration_nu;
        let mut factors = [0.0; crate::grid::MAX_LAYERS];
        for (k, f) in factors.iter_mut().enumerate().take(cfg.layers) {
            let z = (k as f64 + 0.5) * cfg.layer_thickness_m;
            let c = z / (a_m * a_m + z * z).sqrt();
            *f = 1.0 - c.powf(nu);
        }
        Footprint { half_size_m: a_m, factors }
    }
}

/// Unit normal of a surface with slopes dz/dx, dz/dy.
pub fn normal_from_slopes(dzdx: f64, dzdy: f64) -> [f64; 3] {
    let n = (dzdx * dzdx + dzdy * dzdy + 1.0).sqrt();
    [-dzdx / n, -dzdy / n, 1.0 / n]
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn on(grid: TerrainGrid, height: impl Fn(f64, f64) -> f64 + Sync) -> Result<Terrain, GridError> {
        Terrain::build(grid, &crate::grid::PlainGround::new(height, SoilModel::new(&vti_soil::SoilParams::paper_cl()).unwrap()))
    }

    fn small(height: impl Fn(f64, f64) -> f64 + Sync) -> Terrain {
        on(TerrainGrid { columns: [8, 6], layers: 4, ..Default::default() }, height).unwrap()
    }

    #[test]
    fn the_energy_section_is_each_elements_energy_over_its_volume_in_the_row() {
        let mut t = small(|_, _| 0.0);
        let (nx, nz) = (8, 4);
        let c = t.grid().clone();
        // One element (i 5, j 2, k 1) in the row, one in another row.
        t.elements.energy_j.fill(0.0);
        t.elements.energy_j[(2 * nx + 5) * nz + 1] = 2.0;
        t.elements.energy_j[(nx + 5) * nz + 1] = 7.0;
        let s = t.energy_section(c.origin_m[1] + 2.5 * c.spacing_m).unwrap();
        assert_eq!((s.layers, s.columns), (nz, nx));
        let h = t.elements.thickness_m[(2 * nx + 5) * nz + 1] as f64;
        assert_relative_eq!(s.energy_j_m3[nx + 5] as f64, 2.0 / (c.spacing_m * c.spacing_m * h), max_relative = 1e-6);
        assert_eq!(s.energy_j_m3.iter().filter(|&&v| v != 0.0).count(), 1);
        assert!(t.energy_section(c.origin_m[1] - 0.01).is_none());
        assert!(t.energy_section(c.origin_m[1] + 6.2 * c.spacing_m).is_none());
    }

    #[test]
    fn bilinear_queries_reproduce_a_plane_exactly() {
        let t = small(|x, y| 1.0 + 0.1 * x - 0.05 * y);
        for &(x, y) in &[(0.04, 0.03), (0.1, 0.1), (0.123, 0.0871)] {
            let z = t.height_at(x, y).unwrap();
            assert_relative_eq!(z, 1.0 + 0.1 * x - 0.05 * y, max_relative = 1e-12);
            let n = t.normal_at(x, y).unwrap();
            let norm = (0.1f64 * 0.1 + 0.05 * 0.05 + 1.0).sqrt();
            assert_relative_eq!(n[0], -0.1 / norm, max_relative = 1e-9);
            assert_relative_eq!(n[1], 0.05 / norm, max_relative = 1e-9);
        }
        assert!(t.height_at(-0.01, 0.05).is_none());
        assert!(t.height_at(0.05, 6.0 * 0.0254 + 1e-6).is_none());
    }

    #[test]
    fn undisturbed_state() {
        let t = small(|_, _| 2.0);
        assert_eq!(t.sinkage(3, 3), 0.0);
        assert_relative_eq!(t.column_mass(1, 1), 4.0 * 0.0254 * 1250.0, max_relative = 1e-6);
        assert_relative_eq!(t.preconsolidation(0, 0, 0), 71_402.1, max_relative = 1e-5);
    }

    #[test]
    fn stiffness_grows_with_compaction_stress() {
        let mut t = small(|_, _| 0.0);
        let soft = t.contact_stiffness(2, 2, 0.05);
        assert!(soft.is_finite() && soft > 0.0);
        let e = t.column_index(2, 2) * 4;
        for k in 0..4 {
            t.elements.sigma_last_pa[e + k] = 50e3;
        }
        assert!(t.contact_stiffness(2, 2, 0.05) > 10.0 * soft);
    }

    /// The contact stiffness is 1/Σ I_k·h_k/M_k over the column's elements, element by element
    /// ([`tangent_compliance_m_pa`]), to the bit, whichever way it is summed: columns all on the
    /// elastic branch (the eight-at-a-time sum), and columns with one element on the virgin line,
    /// one of another soil, or one looser than the undisturbed state; 3, 20 and 61 layers (fewer
    /// than eight, and not a multiple of eight).
    #[test]
    fn the_contact_stiffness_is_the_element_by_element_sum_to_the_bit() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = move || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for nz in [3, 20, 61] {
            let mut t = on(TerrainGrid { columns: [6, 5], layers: nz, ..Default::default() }, |_, _| 0.0).unwrap();
            let ml = SoilModel::new(&vti_soil::SoilParams::preset(vti_soil::Uscs::ML).unwrap()).unwrap();
            t.soils.push(ml);
            let footprint = Footprint::new(t.grid(), 0.16);
            let (mut fast, mut slow) = (0, 0);
            for c in 0..30 {
                let (i, j) = (c % 6, c / 6);
                let e0 = t.column_index(i, j) * nz;
                let q = *t.soils[0].quiet();
                for k in 0..nz {
                    // Denser than undisturbed and below σ_e: the elastic branch without its exponential.
                    t.elements.sigma_last_pa[e0 + k] = (uniform() * 0.99 * q.sigma_elastic_pa) as f32;
                    t.elements.rho_plastic_kg_m3[e0 + k] = (q.rho_plastic_elastic * (1.0 + 0.2 * uniform())) as f32;
                }
                let k = (uniform() * nz as f64) as usize;
                match c % 4 {
                    0 => {}
                    1 => {
                        let st = t.element(i, j, k);
                        t.elements.sigma_last_pa[e0 + k] = preconsolidation_pa(&t.soils[0], &st) as f32;
                    }
                    2 => t.elements.soil[e0 + k] = 1,
                    _ => t.elements.rho_plastic_kg_m3[e0 + k] = (0.97 * q.rho_plastic_elastic) as f32,
                }
                let all_elastic = (0..nz).all(|k| {
                    let st = t.element(i, j, k);
                    t.elements.soil[e0 + k] == t.elements.soil[e0]
                        && known_below_preconsolidation(t.soil_of(i, j, k), st.sigma_last_pa, st.rho_plastic_kg_m3)
                });
                fast += usize::from(all_elastic);
                slow += usize::from(!all_elastic);
                let mut compliance = 0.0;
                for k in 0..nz {
                    let mass = t.elements.mass_kg_m2[e0 + k];
                    compliance += footprint.factors[k] * tangent_compliance_m_pa(t.soil_of(i, j, k), &t.element(i, j, k), mass);
                }
                let got = t.contact_stiffness_for(i, j, &footprint);
                assert_eq!(
                    got.to_bits(),
                    (1.0 / compliance).to_bits(),
                    "{nz} layers, column ({i}, {j}): {got} vs {}",
                    1.0 / compliance
                );
            }
            assert!(fast >= 7 && slow >= 15, "{nz} layers: {fast} columns all elastic, {slow} not");
        }
    }

    #[test]
    fn overburden_settles_deeper_elements_more() {
        let t = on(TerrainGrid { columns: [4, 4], layers: 10, overburden: true, ..Default::default() }, |_, _| 0.0).unwrap();
        let top = t.element(0, 0, 0).rho_kg_m3;
        let deep = t.element(0, 0, 9).rho_kg_m3;
        // The top element's γz (~160 Pa) is below the 1 kPa log floor: unchanged.
        assert!(deep > top && top == 1250.0, "{top} {deep}");
        assert_relative_eq!(t.column_mass(0, 0), 10.0 * 0.0254 * 1250.0, max_relative = 1e-6);
    }

    #[test]
    fn bad_config_names_the_field() {
        for (cfg, field) in [
            (TerrainGrid { spacing_m: -1.0, ..Default::default() }, "spacing_m"),
            (TerrainGrid { layers: 0, ..Default::default() }, "layers"),
            (TerrainGrid { columns: [1, 5], ..Default::default() }, "columns[0]"),
            (TerrainGrid { concentration_nu: 1.5, ..Default::default() }, "concentration_nu"),
            (TerrainGrid { influence_radius_m: f64::NAN, ..Default::default() }, "influence_radius_m"),
        ] {
            let err = on(cfg, |_, _| 0.0).unwrap_err().to_string();
            assert!(err.contains(field), "{field}: {err}");
        }
    }

    #[test]
    fn a_ground_without_a_height_names_the_column() {
        let grid = TerrainGrid { columns: [6, 4], layers: 2, ..Default::default() };
        // No height east of x = 0.1 m: column 4 (centre 0.1143 m) is the first without.
        let err = on(grid, |x, _| if x < 0.1 { 0.0 } else { f64::NAN }).unwrap_err();
        assert!(matches!(err, GridError::NotCovered { i: 4, j: 0, .. }), "{err}");
        assert!(err.to_string().contains("the surface has no height there"), "{err}");
    }

    #[test]
    fn a_saved_state_comes_back_bitwise_and_a_short_one_is_refused_by_name() {
        let mut t = small(|x, _| x);
        t.elements.rho_kg_m3[7] = 1400.0;
        t.tick = 3;
        let back = Terrain::from_state(
            t.grid().clone(),
            t.soils().to_vec(),
            t.tables().clone(),
            t.elements.clone(),
            t.columns.clone(),
            t.tick,
            t.energy_total_j,
        )
        .unwrap();
        assert_eq!((back.elements.clone(), back.columns.clone(), back.tick), (t.elements.clone(), t.columns.clone(), 3));
        let mut short = t.columns.clone();
        short.power_w.pop();
        let err =
            Terrain::from_state(t.grid().clone(), t.soils().to_vec(), t.tables().clone(), t.elements.clone(), short, 0, 0.0)
                .unwrap_err();
        assert_eq!(err, GridError::StateSize { what: "columns.power_w", expected: 48, got: 47 });
        let mut foreign = t.elements.clone();
        foreign.soil[0] = 1;
        let err =
            Terrain::from_state(t.grid().clone(), t.soils().to_vec(), t.tables().clone(), foreign, t.columns.clone(), 0, 0.0);
        assert!(matches!(err, Err(GridError::OutOfRange { field: "elements.soil", .. })));
    }

    /// Every element starts with h = m/ρ to the bit (what every step of the law leaves, so the
    /// quiet path need not write it): with and without the overburden's settling, for layer
    /// thicknesses whose products with ρ round.
    #[test]
    fn every_element_starts_with_its_thickness_its_mass_over_its_density() {
        for overburden in [false, true] {
            for thickness in [0.05, 0.0254, 0.013] {
                let grid =
                    TerrainGrid { columns: [3, 3], layers: 30, layer_thickness_m: thickness, overburden, ..Default::default() };
                let t = on(grid, |_, _| 0.0).unwrap();
                let e = &t.elements;
                for (n, ((&h, &m), &rho)) in e.thickness_m.iter().zip(&e.mass_kg_m2).zip(&e.rho_kg_m3).enumerate() {
                    assert_eq!(
                        h.to_bits(),
                        (m / rho).to_bits(),
                        "element {n} (overburden {overburden}, h {thickness}): {h} vs {}",
                        m / rho
                    );
                }
                // And the undisturbed heights are those of the thicknesses.
                for c in 0..9 {
                    let sum = e.thickness_m[c * 30..(c + 1) * 30].iter().fold(0.0, |a, &h| a + h as f64);
                    assert_eq!(t.columns.thickness0_m[c].to_bits(), sum.to_bits());
                }
            }
        }
    }
}
