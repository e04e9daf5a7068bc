//! The GPU path: the variants in WGSL compute shaders through wgpu, one
//! invocation per variant running all its trials, one dispatch per chunk of
//! variants (as many as the adapter's largest storage buffer holds
//! profiles for). A real GPU where there is one; Mesa's software Vulkan
//! (lavapipe) or GL (llvmpipe) otherwise.

use wgpu::util::DeviceExt;

use crate::model::{MIN_TRIAL_SPEED_M_S, SessionModel, Variant};
use crate::outcome::{BLOW_UP_N, Trace};
use crate::{LabError, Progress};

const SHADER: &str = include_str!("sweep.wgsl");

/// The shader with the constants it shares with the rest of silc (the trial
/// time limit) defined in front.
fn shader_source() -> String {
    format!(
        "const TRIAL_TIME_FACTOR: f32 = {:?};\nconst TRIAL_TIME_MARGIN_S: f32 = {:?};\n{SHADER}",
        silc_learner::TRIAL_TIME_FACTOR as f32,
        silc_learner::TRIAL_TIME_MARGIN_S as f32,
    )
}
const WORKGROUP: u32 = 64;
/// Storage buffers the shader binds.
const STORAGE_BUFFERS: u32 = 5;

#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    nodes: u32,
    trials: u32,
    count: u32,
    budget: u32,
    cell: f32,
    inv_cell: f32,
    length: f32,
    dt: f32,
    min_speed: f32,
    follow: f32,
    min_trial_speed: f32,
    blow_up: f32,
}

/// A variant between dispatches (the shader's `State`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct State {
    trial: u32,
    rest: [u32; 19],
}

/// Loop iterations a dispatch may take per invocation: Mesa's software
/// rasterisers end an invocation after 65 535; on a GPU a dispatch may run
/// a whole sweep of `surface-fd0` (a variant's 10 trials are at most 1.3
/// million ticks), well under a second there.
const LOOP_BUDGET_SOFTWARE: u32 = 60_000;
const LOOP_BUDGET_GPU: u32 = 8_000_000;
/// Dispatches per submission, between which progress is counted.
const DISPATCHES_PER_SUBMIT: u32 = 8;

#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuVariant {
    learning_rate: f32,
    mass: f32,
    damping: f32,
    stiffness: f32,
    environment_scale: f32,
    rest_scale: f32,
    speed: f32,
    speed_change: f32,
    noise: f32,
    seed: u32,
    pad: [u32; 2],
}

impl From<&Variant> for GpuVariant {
    fn from(v: &Variant) -> Self {
        Self {
            learning_rate: v.learning_rate_m_n as f32,
            mass: v.mass_kg as f32,
            damping: v.damping_n_s_m as f32,
            stiffness: v.stiffness_n_m as f32,
            environment_scale: v.environment_scale as f32,
            rest_scale: v.rest_scale as f32,
            speed: v.speed_m_s as f32,
            speed_change: v.speed_change_m_s as f32,
            noise: v.noise_n as f32,
            seed: v.seed,
            pad: [0; 2],
        }
    }
}

/// A device that runs the sweep shader.
pub struct Gpu {
    info: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
    max_binding: u64,
}

impl Gpu {
    /// The best adapter there is (a real GPU before a software one), with
    /// the shader compiled.
    ///
    /// # Errors
    /// No adapter, or one that cannot create the device.
    pub fn new() -> Result<Self, LabError> {
        pollster::block_on(Self::open(true))
    }

    /// A hardware GPU only: none where the best adapter is a software
    /// rasteriser (checked before any device is made or shader compiled).
    ///
    /// # Errors
    /// As [`new`](Self::new), and a software adapter.
    pub fn hardware() -> Result<Self, LabError> {
        pollster::block_on(Self::open(false))
    }

    async fn open(software: bool) -> Result<Self, LabError> {
        // Vulkan, Metal, DX12 first; GL (llvmpipe) only when none of those.
        let mut adapter = None;
        for backends in [wgpu::Backends::PRIMARY, wgpu::Backends::GL] {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
            desc.backends &= backends;
            if desc.backends.is_empty() {
                continue;
            }
            let instance = wgpu::Instance::new(desc);
            if let Ok(a) = instance
                .request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::HighPerformance,
                    ..Default::default()
                })
                .await
            {
                adapter = Some(a);
                break;
            }
        }
        let adapter = adapter.ok_or_else(|| {
            LabError::NoAdapter(
                "none found (on Debian without a GPU: apt-get install mesa-vulkan-drivers)".into(),
            )
        })?;
        let info = adapter.get_info();
        if !software && info.device_type == wgpu::DeviceType::Cpu {
            return Err(LabError::NoAdapter(format!(
                "{} is a software rasteriser",
                info.name
            )));
        }
        let limits = adapter.limits();
        let max_binding = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("silc-lab"),
                required_limits: wgpu::Limits {
                    max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
                    max_buffer_size: limits.max_buffer_size,
                    max_storage_buffers_per_shader_stage: limits
                        .max_storage_buffers_per_shader_stage,
                    ..wgpu::Limits::downlevel_defaults()
                },
                ..Default::default()
            })
            .await
            .map_err(|e| LabError::NoAdapter(format!("{}: {e}", info.name)))?;
        if limits.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS {
            return Err(LabError::NoAdapter(format!(
                "{} binds {} storage buffers per stage, the shader needs {STORAGE_BUFFERS}",
                info.name, limits.max_storage_buffers_per_shader_stage
            )));
        }
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("sweep.wgsl"),
            source: wgpu::ShaderSource::Wgsl(shader_source().into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("sweep"),
            layout: None,
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = scope.pop().await {
            return Err(LabError::Gpu(format!("the sweep shader: {e}")));
        }
        Ok(Self {
            info,
            device,
            queue,
            pipeline,
            max_binding,
        })
    }

    /// The adapter's name and backend, e.g. `llvmpipe (LLVM 15.0.6, 256
    /// bits), Vulkan (cpu)`.
    pub fn adapter_name(&self) -> String {
        format!(
            "{}, {:?} ({:?})",
            self.info.name, self.info.backend, self.info.device_type
        )
        .replace("(Cpu)", "(software)")
    }

    /// Whether the adapter is a software rasteriser rather than a GPU.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Simulates `variants`, counting the ticks done into `progress`.
    ///
    /// # Errors
    /// The device failed or was lost.
    pub fn run(
        &self,
        model: &SessionModel,
        variants: &[Variant],
        progress: &Progress,
    ) -> Result<Vec<Trace>, LabError> {
        let nodes = model.grid.nodes();
        let per_variant = (nodes * 4) as u64;
        let chunk = ((self.max_binding / per_variant) as usize)
            .clamp(1, 65_535 * WORKGROUP as usize)
            .min(variants.len().max(1));
        let tables: Vec<[f32; 4]> = (0..nodes)
            .map(|i| {
                [
                    model.stiffness_n_m[i] as f32,
                    model.rest_m[i] as f32,
                    model.desired_n[i] as f32,
                    model.initial_m[i] as f32,
                ]
            })
            .collect();
        let tables = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("tables"),
                contents: bytemuck::cast_slice(&tables),
                usage: wgpu::BufferUsages::STORAGE,
            });
        let mut traces = Vec::with_capacity(variants.len());
        for part in variants.chunks(chunk) {
            let memory = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
            let valid = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
            let result = self.run_chunk(model, &tables, part, progress);
            for scope in [valid, memory] {
                if let Some(e) = pollster::block_on(scope.pop()) {
                    return Err(LabError::Gpu(e.to_string()));
                }
            }
            traces.extend(result?);
        }
        Ok(traces)
    }

    fn run_chunk(
        &self,
        model: &SessionModel,
        tables: &wgpu::Buffer,
        part: &[Variant],
        progress: &Progress,
    ) -> Result<Vec<Trace>, LabError> {
        let plan = self.plan(model, part);
        let buffers = self.buffers(model, tables, part, &plan.params);
        self.dispatch(&buffers, &plan, progress)?;
        self.read_traces(&buffers.readback, part.len(), model.trials as usize)
    }

    /// The chunk's parameters, and how many dispatches its longest variant
    /// takes within the loop budget.
    fn plan(&self, model: &SessionModel, part: &[Variant]) -> ChunkPlan {
        let nodes = model.grid.nodes();
        let count = part.len();
        let dt = 1.0 / model.rate_hz;
        // Each tick takes one iteration, and one more per node it crosses
        // and to leave the node loop.
        let fastest = part
            .iter()
            .flat_map(|v| (1..=model.trials).map(|j| v.trial_speed(j)))
            .fold(0.0, f64::max);
        let per_tick = 2 + (fastest * dt / model.grid.cell).ceil() as u32 + 1;
        let budget = if self.is_software() {
            LOOP_BUDGET_SOFTWARE
        } else {
            LOOP_BUDGET_GPU
        } / per_tick;
        let ticks: Vec<f64> = part.iter().map(|v| model.ticks(v)).collect();
        let longest = ticks.iter().copied().fold(0.0, f64::max) + f64::from(model.trials);
        let dispatches = (longest / f64::from(budget)).ceil() as u32 + 1;
        let params = Params {
            nodes: nodes as u32,
            trials: model.trials,
            count: count as u32,
            budget,
            cell: model.grid.cell as f32,
            inv_cell: (1.0 / model.grid.cell) as f32,
            length: model.grid.length as f32,
            dt: dt as f32,
            min_speed: model.min_speed_m_s as f32,
            follow: (dt / (model.reference_time_constant_s + dt)) as f32,
            min_trial_speed: MIN_TRIAL_SPEED_M_S as f32,
            blow_up: BLOW_UP_N as f32,
        };
        ChunkPlan {
            params,
            ticks,
            dispatches,
        }
    }

    /// The chunk's buffers (parameters, variants, their profiles and states,
    /// results and their read-back copy) bound to the pipeline.
    fn buffers(
        &self,
        model: &SessionModel,
        tables: &wgpu::Buffer,
        part: &[Variant],
        params: &Params,
    ) -> ChunkBuffers {
        let count = part.len();
        let trials = model.trials as usize;
        let d = &self.device;
        let uniform = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let gv: Vec<GpuVariant> = part.iter().map(GpuVariant::from).collect();
        let vbuf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("variants"),
            contents: bytemuck::cast_slice(&gv),
            usage: wgpu::BufferUsages::STORAGE,
        });
        // The initial path for every variant, node-major.
        let initial: Vec<f32> = model
            .initial_m
            .iter()
            .flat_map(|&x| std::iter::repeat_n(x as f32, count))
            .collect();
        let profile = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("profile"),
            contents: bytemuck::cast_slice(&initial),
            usage: wgpu::BufferUsages::STORAGE,
        });
        drop(initial);
        let states = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("states"),
            contents: bytemuck::cast_slice(&vec![
                State {
                    trial: 1,
                    ..State::default()
                };
                count
            ]),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let out_len = (count * (2 * trials + 1) * 4) as u64;
        let results = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("results"),
            size: out_len,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let readback = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: out_len,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sweep"),
            layout: &self.pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: tables.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: vbuf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: profile.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: results.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: states.as_entire_binding(),
                },
            ],
        });
        ChunkBuffers {
            bind,
            results,
            readback,
            out_len,
        }
    }

    /// Runs the chunk's dispatches, a few per submission, telling the
    /// progress as the variants' ticks advance; the results are copied for
    /// reading after the last.
    fn dispatch(
        &self,
        buffers: &ChunkBuffers,
        plan: &ChunkPlan,
        progress: &Progress,
    ) -> Result<(), LabError> {
        let d = &self.device;
        let count = plan.params.count;
        let (dispatches, budget) = (plan.dispatches, plan.params.budget);
        let groups = count.div_ceil(WORKGROUP);
        let mut remaining = plan.ticks.clone();
        let mut sent = 0;
        while sent < dispatches {
            let n = DISPATCHES_PER_SUBMIT.min(dispatches - sent);
            let mut encoder = d.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sweep"),
            });
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("sweep"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &buffers.bind, &[]);
                for _ in 0..n {
                    pass.dispatch_workgroups(groups, 1, 1);
                }
            }
            sent += n;
            if sent == dispatches {
                encoder.copy_buffer_to_buffer(
                    &buffers.results,
                    0,
                    &buffers.readback,
                    0,
                    buffers.out_len,
                );
            }
            self.queue.submit([encoder.finish()]);
            self.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| LabError::Gpu(e.to_string()))?;
            let step = f64::from(n * budget);
            let advanced: f64 = remaining
                .iter_mut()
                .map(|r| {
                    let a = r.min(step);
                    *r -= a;
                    a
                })
                .sum();
            progress.add(advanced);
        }
        Ok(())
    }

    /// The traces the shader wrote: per variant, each trial's mean and peak
    /// force error and the trial it blew up in (0: none).
    fn read_traces(
        &self,
        readback: &wgpu::Buffer,
        count: usize,
        trials: usize,
    ) -> Result<Vec<Trace>, LabError> {
        let (tx, rx) = std::sync::mpsc::channel();
        readback.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| LabError::Gpu(e.to_string()))?;
        rx.recv()
            .map_err(|e| LabError::Gpu(e.to_string()))?
            .map_err(|e| LabError::Gpu(e.to_string()))?;
        let view = readback
            .slice(..)
            .get_mapped_range()
            .map_err(|e| LabError::Gpu(e.to_string()))?;
        let raw: &[f32] = bytemuck::cast_slice(&view);
        let stride = 2 * trials + 1;
        let traces = (0..count)
            .map(|v| {
                let r = &raw[v * stride..(v + 1) * stride];
                let blew = r[2 * trials] as u32;
                let simulated = if blew > 0 { blew as usize } else { trials };
                Trace {
                    mean_force_n: (0..simulated).map(|j| f64::from(r[2 * j])).collect(),
                    peak_force_n: (0..simulated).map(|j| f64::from(r[2 * j + 1])).collect(),
                    blew_up_at: (blew > 0).then_some(blew),
                }
            })
            .collect();
        drop(view);
        readback.unmap();
        Ok(traces)
    }
}

/// What a chunk runs: its parameters, each variant's ticks, the dispatches.
struct ChunkPlan {
    params: Params,
    ticks: Vec<f64>,
    dispatches: u32,
}

/// A chunk's buffers bound to the pipeline.
struct ChunkBuffers {
    bind: wgpu::BindGroup,
    results: wgpu::Buffer,
    readback: wgpu::Buffer,
    out_len: u64,
}
