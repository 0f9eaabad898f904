//! The GPU soil step: state resident on the device; per tick the contacts go up, the stages run
//! (distribute → stress → compact → column → reduce) and only the 16-byte step report comes
//! back. Patches are cut on the GPU too; the full state is read back only when asked for.

use crate::device::{GpuContext, GpuError};
use crate::layout::{Contact, Params, Soil, PATCH_NODE_FLOATS};
use std::sync::Arc;
use std::time::Instant;
use vti_soil::DriverStress;
use vti_terrain::cpu::Region;
use vti_terrain::loads::{validate, StepError};
use vti_terrain::patch::{node_range, patch_datum, PatchError};
use vti_terrain::terrain::GRAVITY_M_S2;
use vti_terrain::{
    Cause, ContactForce, Patch, PatchNode, PatchRequest, SoilBackend, StateError, StepMemory, StepReport, Terrain,
};

const COMMON: &str = include_str!("../../../shaders/common.wgsl");
/// The stage shaders, in pipeline order, with their file names.
pub const STAGES: [(&str, &str); 6] = [
    ("distribute.wgsl", include_str!("../../../shaders/distribute.wgsl")),
    ("stress.wgsl", include_str!("../../../shaders/stress.wgsl")),
    ("compact.wgsl", include_str!("../../../shaders/compact.wgsl")),
    ("column.wgsl", include_str!("../../../shaders/column.wgsl")),
    ("reduce.wgsl", include_str!("../../../shaders/reduce.wgsl")),
    ("patch.wgsl", include_str!("../../../shaders/patch.wgsl")),
];

/// The full WGSL source of a stage: the shared declarations, then the stage.
pub fn stage_source(stage: &str) -> String {
    format!("{COMMON}\n{stage}")
}

const WG: u32 = 64;

struct Buffers {
    params: wgpu::Buffer,
    elem: wgpu::Buffer,
    cols: wgpu::Buffer,
    tables: wgpu::Buffer,
    soils: wgpu::Buffer,
    contacts: wgpu::Buffer,
    work: wgpu::Buffer,
    patch_out: wgpu::Buffer,
    report: wgpu::Buffer,
    /// Read-back buffer of patches (grows; reused every tick).
    patch_staging: wgpu::Buffer,
}

/// The wgpu implementation of [`SoilBackend`].
pub struct GpuBackend {
    ctx: Arc<GpuContext>,
    shadow: Terrain,
    dirty: bool,
    pipelines: Vec<wgpu::ComputePipeline>,
    layout: wgpu::BindGroupLayout,
    bind: wgpu::BindGroup,
    buf: Buffers,
    contacts: Vec<Contact>,
    active: vti_terrain::ActiveRegions,
    datum: f64,
}

impl std::fmt::Debug for GpuBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuBackend").field("adapter", &self.ctx.info.name).field("tick", &self.shadow.tick).finish()
    }
}

fn storage(device: &wgpu::Device, label: &str, bytes: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16).next_multiple_of(16),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    })
}

fn extent(r: Option<Region>) -> (u32, u32, u32, u32) {
    r.map_or((0, 0, 0, 0), |r| (r.i0 as u32, r.j0 as u32, (r.i1 - r.i0 + 1) as u32, (r.j1 - r.j0 + 1) as u32))
}

impl GpuBackend {
    /// The current state, read back from the GPU when it changed.
    pub fn terrain(&mut self) -> Result<&Terrain, GpuError> {
        if self.dirty {
            self.download()?;
        }
        Ok(&self.shadow)
    }

    /// Uploads `terrain` and builds the pipelines (once).
    pub fn new(ctx: Arc<GpuContext>, terrain: Terrain) -> Result<GpuBackend, GpuError> {
        let device = &ctx.device;
        let (elem_bytes, table_bytes) = Self::check_limits(&ctx, &terrain)?;
        let (layout, pipelines) = Self::pipelines(device);
        let (elem, cols, soils, datum) = Self::state_arrays(&terrain);
        let bytes = |len: usize, size: usize| (len * size) as u64;
        let buf = Self::buffers(
            device,
            elem_bytes,
            bytes(cols.len(), size_of::<f32>()),
            table_bytes,
            bytes(soils.len(), size_of::<Soil>()),
        );
        let q = &ctx.queue;
        q.write_buffer(&buf.elem, 0, bytemuck::cast_slice(&elem));
        q.write_buffer(&buf.cols, 0, bytemuck::cast_slice(&cols));
        q.write_buffer(&buf.tables, 0, bytemuck::cast_slice(terrain.tables().raw()));
        q.write_buffer(&buf.soils, 0, bytemuck::cast_slice(&soils));
        let bind = Self::bind_group(device, &layout, &buf);
        Ok(GpuBackend {
            ctx,
            shadow: terrain,
            dirty: false,
            pipelines,
            layout,
            bind,
            buf,
            contacts: Vec::new(),
            active: vti_terrain::ActiveRegions::default(),
            datum,
        })
    }

    /// Refuses a terrain whose buffers the adapter cannot bind; returns the element state's and
    /// the influence tables' sizes, bytes.
    fn check_limits(ctx: &GpuContext, terrain: &Terrain) -> Result<(u64, u64), GpuError> {
        let n = terrain.elements.rho_kg_m3.len();
        let m = terrain.columns.height_m.len();
        let max = ctx.limits.max_storage_buffer_binding_size;
        let elem_bytes = 7 * n as u64 * 4;
        let table_bytes = terrain.tables().raw().len() as u64 * 4;
        // The step's work buffer at its largest (every column loaded and in the region): a
        // header, 3 traction words per loaded cell, 8 per region element (6 stresses, driver
        // change, advanced flag) and 3 per column.
        let work_bytes = (4 + 3 * m as u64 + 8 * n as u64 + 3 * m as u64) * 4;
        for (what, bytes) in [("element state", elem_bytes), ("influence tables", table_bytes), ("work buffer", work_bytes)] {
            if bytes > max {
                return Err(GpuError::TooLarge(format!("{what} need {bytes} bytes, the adapter binds at most {max}")));
            }
        }
        Ok((elem_bytes, table_bytes))
    }

    /// The bind group layout every stage shares and one compute pipeline per stage.
    fn pipelines(device: &wgpu::Device) -> (wgpu::BindGroupLayout, Vec<wgpu::ComputePipeline>) {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("vti"),
            entries: &(0..8)
                .map(|b| wgpu::BindGroupLayoutEntry {
                    binding: b,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: if b == 0 {
                            wgpu::BufferBindingType::Uniform
                        } else {
                            wgpu::BufferBindingType::Storage { read_only: false }
                        },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                })
                .collect::<Vec<_>>(),
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("vti"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipelines: Vec<wgpu::ComputePipeline> = STAGES
            .iter()
            .map(|(name, src)| {
                let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(name),
                    source: wgpu::ShaderSource::Wgsl(stage_source(src).into()),
                });
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(name),
                    layout: Some(&pl),
                    module: &module,
                    entry_point: Some("main"),
                    compilation_options: Default::default(),
                    cache: None,
                })
            })
            .collect();

        (layout, pipelines)
    }

    /// The terrain as the device holds it: the element arrays (seven f32 arrays end to end),
    /// the column arrays (sinkage, energy, power, initial thickness, undisturbed height about
    /// the datum), the soils, and the datum (the undisturbed height at the centre).
    fn state_arrays(terrain: &Terrain) -> (Vec<f32>, Vec<f32>, Vec<Soil>, f64) {
        let n = terrain.elements.rho_kg_m3.len();
        let m = terrain.columns.height_m.len();
        let e = &terrain.elements;
        let mut elem = Vec::with_capacity(7 * n);
        for a in [&e.rho_kg_m3, &e.rho_plastic_kg_m3, &e.thickness_m, &e.sigma_last_pa, &e.energy_j, &e.mass_kg_m2] {
            elem.extend_from_slice(a);
        }
        elem.extend(e.soil.iter().map(|&s| s as f32));
        let c = &terrain.columns;
        let [nx, ny] = terrain.size();
        let datum = c.undisturbed_m[(ny / 2) * nx + nx / 2];
        let mut cols = Vec::with_capacity(5 * m);
        cols.extend(c.undisturbed_m.iter().zip(&c.height_m).map(|(u, h)| (u - h) as f32));
        cols.extend(c.energy_j.iter().map(|&v| v as f32));
        cols.extend(c.power_w.iter().map(|&v| v as f32));
        cols.extend(c.thickness0_m.iter().map(|&v| v as f32));
        cols.extend(c.undisturbed_m.iter().map(|&u| (u - datum) as f32));
        let soils: Vec<Soil> = terrain
            .soils()
            .iter()
            .map(|s| {
                let p = s.params();
                let l = s.line();
                let r = l.recompression;
                Soil {
                    rho_s: p.particle_density_kg_m3 as f32,
                    lambda: l.lambda as f32,
                    kappa: l.kappa as f32,
                    e_lambda: l.e_lambda as f32,
                    sigma_ref: l.sigma_ref_pa as f32,
                    tau_s: p.viscous_time_s as f32,
                    shear_d: p.shear_compaction_d as f32,
                    cohesion_pa: p.cohesion_pa as f32,
                    friction_rad: p.friction_angle_rad as f32,
                    janosi_k_m: p.janosi_k_m as f32,
                    uscs: p.uscs.code() as f32,
                    three_line: if r.is_some() { 1.0 } else { 0.0 },
                    // The initial state in f32 as the device computes an undisturbed
                    // element's (ρ_s / ρ_p − 1), so it sits on it.
                    e_init: r.map_or(0.0, |_| p.particle_density_kg_m3 as f32 / p.bulk_density_kg_m3 as f32 - 1.0),
                    x1: r.map_or(0.0, |r| r.x1 as f32),
                    x2: r.map_or(0.0, |r| r.x2 as f32),
                    e2: r.map_or(0.0, |r| r.e2 as f32),
                    k2: r.map_or(0.0, |r| r.k2 as f32),
                    _pad0: 0.0,
                    _pad1: 0.0,
                    _pad2: 0.0,
                }
            })
            .collect();
        (elem, cols, soils, datum)
    }

    /// The device buffers: the state's at their sizes, the others at their first sizes (they
    /// grow with the work).
    fn buffers(device: &wgpu::Device, elem_bytes: u64, cols_bytes: u64, table_bytes: u64, soils_bytes: u64) -> Buffers {
        Buffers {
            params: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("params"),
                size: size_of::<Params>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            elem: storage(device, "elem", elem_bytes),
            cols: storage(device, "cols", cols_bytes),
            tables: storage(device, "tables", table_bytes),
            soils: storage(device, "soils", soils_bytes),
            contacts: storage(device, "contacts", 1024 * size_of::<Contact>() as u64),
            work: storage(device, "work", 1 << 20),
            patch_out: storage(device, "patch", 4096 * PATCH_NODE_FLOATS as u64 * 4),
            report: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("report"),
                size: 16,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            patch_staging: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("patch staging"),
                size: 4096 * PATCH_NODE_FLOATS as u64 * 4,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        }
    }

    fn bind_group(device: &wgpu::Device, layout: &wgpu::BindGroupLayout, b: &Buffers) -> wgpu::BindGroup {
        let all = [&b.params, &b.elem, &b.cols, &b.tables, &b.soils, &b.contacts, &b.work, &b.patch_out];
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("vti"),
            layout,
            entries: &all
                .iter()
                .enumerate()
                .map(|(i, buf)| wgpu::BindGroupEntry { binding: i as u32, resource: buf.as_entire_binding() })
                .collect::<Vec<_>>(),
        })
    }

    /// Grows a buffer to at least `bytes` (doubling), rebuilding the bind group.
    fn ensure(&mut self, which: fn(&mut Buffers) -> &mut wgpu::Buffer, bytes: u64, label: &str) -> Result<(), GpuError> {
        let max = self.ctx.limits.max_storage_buffer_binding_size;
        if bytes > max {
            return Err(GpuError::TooLarge(format!("{label} needs {bytes} bytes, the adapter binds at most {max}")));
        }
        if which(&mut self.buf).size() < bytes {
            let size = bytes.next_power_of_two().min(max);
            *which(&mut self.buf) = storage(&self.ctx.device, label, size);
            self.bind = Self::bind_group(&self.ctx.device, &self.layout, &self.buf);
        }
        Ok(())
    }

    /// The adapter this backend runs on.
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    fn base_params(&self) -> Params {
        let cfg = self.shadow.grid();
        Params {
            nx: cfg.columns[0] as u32,
            ny: cfg.columns[1] as u32,
            nz: cfg.layers as u32,
            reach: self.shadow.tables().reach() as u32,
            driver: match cfg.driver {
                DriverStress::SigmaZ => 0,
                DriverStress::MeanP => 1,
            },
            overburden: cfg.overburden as u32,
            n_soils: self.shadow.soils().len() as u32,
            n_elements: self.shadow.elements.rho_kg_m3.len() as u32,
            spacing_m: cfg.spacing_m as f32,
            layer_m: cfg.layer_thickness_m as f32,
            area_m2: (cfg.spacing_m * cfg.spacing_m) as f32,
            nu: cfg.concentration_nu as f32,
            gravity: GRAVITY_M_S2 as f32,
            harmonics: self.shadow.tables().harmonics() as u32,
            ..Params::default()
        }
    }

    fn dispatch(pass: &mut wgpu::ComputePass<'_>, invocations: u32) {
        let groups = invocations.div_ceil(WG).max(1);
        let gx = groups.min(65_535);
        pass.dispatch_workgroups(gx, groups.div_ceil(gx), 1);
    }

    /// Runs `stages` (indices into STAGES) with `params`, copies `copy` (src, offset, dst, bytes)
    /// and waits for the map of `map` if given.
    fn run(&self, params: &Params, stages: &[(usize, u32)], copy: Option<(&wgpu::Buffer, u64, &wgpu::Buffer, u64)>) {
        let (device, queue) = (&self.ctx.device, &self.ctx.queue);
        queue.write_buffer(&self.buf.params, 0, bytemuck::bytes_of(params));
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("vti step") });
        for &(stage, invocations) in stages {
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(STAGES[stage].0), timestamp_writes: None });
            pass.set_pipeline(&self.pipelines[stage]);
            pass.set_bind_group(0, &self.bind, &[]);
            if stage == 4 {
                pass.dispatch_workgroups(1, 1, 1);
            } else {
                Self::dispatch(&mut pass, invocations);
            }
        }
        if let Some((src, off, dst, bytes)) = copy {
            enc.copy_buffer_to_buffer(src, off, dst, 0, bytes);
        }
        queue.submit([enc.finish()]);
    }

    fn read(&self, buffer: &wgpu::Buffer, bytes: u64) -> Result<Vec<u8>, GpuError> {
        let slice = buffer.slice(0..bytes);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.ctx.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| GpuError::Readback(e.to_string()))?;
        rx.recv().map_err(|e| GpuError::Readback(e.to_string()))?.map_err(|e| GpuError::Readback(e.to_string()))?;
        let data = slice.get_mapped_range().map_err(|e| GpuError::Readback(e.to_string()))?.to_vec();
        buffer.unmap();
        Ok(data)
    }

    fn staging(&self, bytes: u64) -> wgpu::Buffer {
        self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("staging"),
            size: bytes.next_multiple_of(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// Reads the whole state back into the host copy.
    fn download(&mut self) -> Result<(), GpuError> {
        let n = self.shadow.elements.rho_kg_m3.len();
        let m = self.shadow.columns.height_m.len();
        let (eb, cb) = (5 * n as u64 * 4, 5 * m as u64 * 4);
        let se = self.staging(eb);
        let sc = self.staging(cb);
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("download") });
        enc.copy_buffer_to_buffer(&self.buf.elem, 0, &se, 0, eb);
        enc.copy_buffer_to_buffer(&self.buf.cols, 0, &sc, 0, cb);
        self.ctx.queue.submit([enc.finish()]);
        let ev: Vec<f32> = bytemuck::cast_slice(&self.read(&se, eb)?).to_vec();
        let cv: Vec<f32> = bytemuck::cast_slice(&self.read(&sc, cb)?).to_vec();
        let el = &mut self.shadow.elements;
        for (k, a) in [&mut el.rho_kg_m3, &mut el.rho_plastic_kg_m3, &mut el.thickness_m, &mut el.sigma_last_pa, &mut el.energy_j]
            .into_iter()
            .enumerate()
        {
            a.copy_from_slice(&ev[k * n..(k + 1) * n]);
        }
        let co = &mut self.shadow.columns;
        for c in 0..m {
            co.height_m[c] = co.undisturbed_m[c] - cv[c] as f64;
            co.energy_j[c] = cv[m + c] as f64;
            co.power_w[c] = cv[2 * m + c] as f64;
        }
        self.dirty = false;
        Ok(())
    }
}

impl SoilBackend for GpuBackend {
    fn name(&self) -> String {
        format!("gpu {}", self.ctx.describe())
    }

    fn step(&mut self, contacts: &[ContactForce], dt_s: f64) -> Result<StepReport, StepError> {
        let t0 = Instant::now();
        validate(&self.shadow, contacts, dt_s)?;
        let (columns, nz, origin) = {
            let g = self.shadow.grid();
            (g.columns, g.layers, g.origin_m)
        };
        let [nx, ny] = columns;
        // Load window: the cells the contacts' stencils touch.
        let mut window: Option<Region> = None;
        self.contacts.clear();
        for c in contacts {
            let Some((gu, gv)) = self.shadow.grid_coords(c.position_m[0], c.position_m[1]) else {
                unreachable!("validate() refused contacts outside the grid")
            };
            let ([i0, i1], [j0, j1], _, _) = self.shadow.bilinear_stencil(gu, gv);
            window = Region::union_of(window, Some(Region { i0, i1, j0, j1 }));
            self.contacts.push(Contact {
                x: (c.position_m[0] - origin[0]) as f32,
                y: (c.position_m[1] - origin[1]) as f32,
                fx: c.force_n[0] as f32,
                fy: c.force_n[1] as f32,
                fz: c.force_n[2] as f32,
                ..Contact::default()
            });
        }
        let reach = self.shadow.tables().reach();
        let current = window.map(|w| w.grown(reach, [nx, ny]));
        let plan = self.active.plan_hull(current);
        let (region, columns) = (plan.region, plan.columns());
        self.active.commit_hull(current, plan);
        let mut p = self.base_params();
        p.dt_s = dt_s as f32;
        p.n_contacts = self.contacts.len() as u32;
        (p.w_i0, p.w_j0, p.w_nx, p.w_ny) = extent(window);
        (p.r_i0, p.r_j0, p.r_nx, p.r_ny) = extent(region);
        (p.c_i0, p.c_j0, p.c_nx, p.c_ny) = extent(columns);
        let wcells = p.w_nx * p.w_ny;
        let relems = p.r_nx * p.r_ny * nz as u32;
        let ccells = p.c_nx * p.c_ny;
        p.off_traction = 4;
        p.off_stress = p.off_traction + 3 * wcells;
        p.off_de = p.off_stress + 6 * relems;
        p.off_adv = p.off_de + relems;
        p.off_col_de = p.off_adv + relems;
        p.off_col_sink = p.off_col_de + ccells;
        p.off_col_adv = p.off_col_sink + ccells;
        let words = p.off_col_adv + ccells;
        let cbytes = (self.contacts.len().max(1) * size_of::<Contact>()) as u64;
        // The work buffer's largest size is checked when the terrain is uploaded; the contact
        // list can still be too long for a small adapter, which refuses the step untouched.
        let device = |e: GpuError| StepError::Device(Cause::new(e));
        self.ensure(|b| &mut b.contacts, cbytes, "contacts").map_err(device)?;
        self.ensure(|b| &mut b.work, words as u64 * 4, "work").map_err(device)?;
        if !self.contacts.is_empty() {
            self.ctx.queue.write_buffer(&self.buf.contacts, 0, bytemuck::cast_slice(&self.contacts));
        }
        let mut stages = Vec::new();
        if wcells > 0 {
            stages.push((0, wcells));
        }
        if relems > 0 {
            stages.push((1, relems));
            stages.push((2, relems));
        }
        stages.push((3, ccells));
        stages.push((4, 1));
        self.run(&p, &stages, Some((&self.buf.work, 0, &self.buf.report, 16)));
        let raw = self.read(&self.buf.report, 16).map_err(device)?;
        let r: &[f32] = bytemuck::cast_slice(&raw);
        let (energy, peak, touched) = (r[0] as f64, r[1] as f64, r[2] as usize);
        self.shadow.tick += 1;
        self.shadow.energy_total_j += energy;
        self.dirty = true;
        Ok(StepReport {
            tick: self.shadow.tick,
            contacts: contacts.len(),
            loaded_cells: wcells as usize,
            energy_step_j: energy,
            energy_total_j: self.shadow.energy_total_j,
            power_w: energy / dt_s,
            peak_sinkage_m: peak,
            elements_touched: touched,
            elapsed: t0.elapsed(),
        })
    }

    fn patch(&mut self, request: &PatchRequest) -> Result<Patch, PatchError> {
        let (i0, i1, j0, j1) = node_range(&self.shadow, request)?;
        let (pnx, pny) = (i1 - i0 + 1, j1 - j0 + 1);
        let nodes = pnx * pny;
        let bytes = (nodes * PATCH_NODE_FLOATS * 4) as u64;
        let device = |e: GpuError| PatchError::Device(Cause::new(e));
        self.ensure(|b| &mut b.patch_out, bytes, "patch").map_err(device)?;
        let mut p = self.base_params();
        (p.p_i0, p.p_j0, p.p_nx, p.p_ny) = (i0 as u32, j0 as u32, pnx as u32, pny as u32);
        p.footprint_m = request.footprint_half_size_m as f32;
        if self.buf.patch_staging.size() < bytes {
            self.buf.patch_staging = self.staging(bytes.next_power_of_two());
        }
        self.run(&p, &[(5, nodes as u32)], Some((&self.buf.patch_out, 0, &self.buf.patch_staging, bytes)));
        let raw = self.read(&self.buf.patch_staging, bytes).map_err(device)?;
        let v: &[f32] = bytemuck::cast_slice(&raw);
        let datum = patch_datum(&self.shadow, i0, i1, j0, j1);
        let shift = (self.datum - datum) as f32;
        let nodes = v
            .chunks_exact(PATCH_NODE_FLOATS)
            .map(|n| PatchNode {
                height_m: n[0] + shift,
                normal: [n[1], n[2], n[3]],
                stiffness_pa_m: n[4],
                damping_pa_s_m: n[5],
                cohesion_pa: n[6],
                friction_angle_rad: n[7],
                shear_modulus_k_m: n[8],
                uscs: n[9] as u8,
                surface_stress_pa: n[10],
            })
            .collect();
        let (x0, y0) = self.shadow.column_centre(i0, j0);
        Ok(Patch {
            origin_m: [x0, y0],
            height_datum_m: datum,
            spacing_m: self.shadow.spacing(),
            size: [pnx, pny],
            tick: self.shadow.tick,
            nodes,
        })
    }

    fn snapshot(&mut self) -> Result<&Terrain, StateError> {
        self.terrain().map_err(|e| StateError::Device(Cause::new(e)))
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }

    fn step_memory(&self) -> StepMemory {
        self.active.memory()
    }

    fn set_step_memory(&mut self, memory: StepMemory) {
        self.active = vti_terrain::ActiveRegions::from_memory(memory);
    }
}
