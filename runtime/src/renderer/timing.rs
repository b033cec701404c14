//! Per-pass GPU timings (timestamp queries) and, where the adapter has them, pipeline
//! statistics (vertex and fragment shader invocations, primitives after clipping).
//!
//! A renderer asks for a [`PassSlot`] per pass with [`GpuProfiler::pass`], passes
//! [`GpuProfiler::timestamp_writes`] to the render pass descriptor, and brackets its draws with
//! [`GpuProfiler::begin_stats`] / [`GpuProfiler::end_stats`]. [`GpuProfiler::end_frame`]
//! resolves the queries into a read-back buffer; [`GpuProfiler::collect`] returns the newest
//! finished frame's timings (waiting for this frame's when asked, as the headless renderer
//! does; the window takes them a frame or two late and never stalls).
//!
//! Without `TIMESTAMP_QUERY` the profiler records nothing and reports no passes; without
//! `PIPELINE_STATISTICS_QUERY` the `stats` of each pass are `None`.

use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::Arc;

use crate::gpu::GpuContext;

/// Most passes a frame can time.
pub const MAX_PASSES: u32 = 16;
const STATS_OFFSET: u64 = 256; // QUERY_RESOLVE_BUFFER_ALIGNMENT
const STATS_VALUES: u64 = 3;
const BUFFER_SIZE: u64 = STATS_OFFSET + MAX_PASSES as u64 * STATS_VALUES * 8;
const SLOTS: usize = 3;

const FREE: u32 = 0;
const PENDING: u32 = 1;
const READY: u32 = 2;
const FAILED: u32 = 3;

/// Counts from a pipeline statistics query.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PipelineStats {
    pub vertex_invocations: u64,
    pub clipper_primitives_out: u64,
    pub fragment_invocations: u64,
}

/// One pass of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PassTiming {
    pub name: &'static str,
    /// GPU time between the pass's start and end, milliseconds.
    pub gpu_ms: f64,
    pub stats: Option<PipelineStats>,
}

/// A pass registered in the current frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PassSlot(u32);

struct Slot {
    timestamps: wgpu::QuerySet,
    stats: Option<wgpu::QuerySet>,
    resolve: wgpu::Buffer,
    readback: wgpu::Buffer,
    names: Vec<&'static str>,
    state: Arc<AtomicU32>,
}

/// Timestamp and statistics queries for a few frames in flight.
pub struct GpuProfiler {
    slots: Vec<Slot>,
    current: Option<usize>,
    period_ns: f64,
    last: Vec<PassTiming>,
    /// Frame number of `last`, increasing.
    serial: u64,
    recorded: Vec<u64>,
    /// When the last frame was submitted (the end of its CPU work).
    submitted: Option<std::time::Instant>,
}

impl GpuProfiler {
    pub fn new(ctx: &GpuContext, label: &str) -> GpuProfiler {
        let mut slots = Vec::new();
        if ctx.caps.timestamps() {
            for i in 0..SLOTS {
                let timestamps = ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some(&format!("{label} timestamps {i}")),
                    ty: wgpu::QueryType::Timestamp,
                    count: MAX_PASSES * 2,
                });
                let stats = ctx.caps.pipeline_statistics().then(|| {
                    ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                        label: Some(&format!("{label} pipeline statistics {i}")),
                        ty: wgpu::QueryType::PipelineStatistics(
                            wgpu::PipelineStatisticsTypes::VERTEX_SHADER_INVOCATIONS
                                | wgpu::PipelineStatisticsTypes::CLIPPER_PRIMITIVES_OUT
                                | wgpu::PipelineStatisticsTypes::FRAGMENT_SHADER_INVOCATIONS,
                        ),
                        count: MAX_PASSES,
                    })
                });
                let resolve = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(&format!("{label} query resolve {i}")),
                    size: BUFFER_SIZE,
                    usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                });
                let readback = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(&format!("{label} query readback {i}")),
                    size: BUFFER_SIZE,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                slots.push(Slot {
                    timestamps,
                    stats,
                    resolve,
                    readback,
                    names: Vec::new(),
                    state: Arc::new(AtomicU32::new(FREE)),
                });
            }
        }
        GpuProfiler {
            recorded: vec![0; slots.len()],
            slots,
            current: None,
            period_ns: ctx.caps.timestamp_period_ns as f64,
            last: Vec::new(),
            serial: 0,
            submitted: None,
        }
    }

    /// True when the adapter can time passes.
    pub fn enabled(&self) -> bool {
        !self.slots.is_empty()
    }

    /// When the last frame's command buffer was submitted: the end of the frame's CPU work
    /// (`player bench` measures CPU time up to here).
    pub fn submitted_at(&self) -> Option<std::time::Instant> {
        self.submitted
    }

    /// Starts a frame: picks a free query slot (none free: this frame is not timed).
    pub fn begin_frame(&mut self) {
        self.current = self
            .slots
            .iter()
            .position(|s| s.state.load(Ordering::Acquire) == FREE);
        if let Some(i) = self.current {
            self.slots[i].names.clear();
        }
    }

    /// Registers a pass of the current frame.
    pub fn pass(&mut self, name: &'static str) -> Option<PassSlot> {
        let slot = self.slots.get_mut(self.current?)?;
        if slot.names.len() as u32 >= MAX_PASSES {
            return None;
        }
        slot.names.push(name);
        Some(PassSlot(slot.names.len() as u32 - 1))
    }

    /// The timestamp writes for a render pass descriptor.
    pub fn timestamp_writes(
        &self,
        pass: Option<PassSlot>,
    ) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        let (PassSlot(i), slot) = (pass?, self.slots.get(self.current?)?);
        Some(wgpu::RenderPassTimestampWrites {
            query_set: &slot.timestamps,
            beginning_of_pass_write_index: Some(2 * i),
            end_of_pass_write_index: Some(2 * i + 1),
        })
    }

    /// The timestamp writes for a compute pass descriptor.
    pub fn compute_timestamp_writes(
        &self,
        pass: Option<PassSlot>,
    ) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        let (PassSlot(i), slot) = (pass?, self.slots.get(self.current?)?);
        Some(wgpu::ComputePassTimestampWrites {
            query_set: &slot.timestamps,
            beginning_of_pass_write_index: Some(2 * i),
            end_of_pass_write_index: Some(2 * i + 1),
        })
    }

    /// Starts the pipeline statistics query of `pass` (when supported).
    pub fn begin_stats(&self, render_pass: &mut wgpu::RenderPass<'_>, pass: Option<PassSlot>) {
        if let (Some(PassSlot(i)), Some(slot)) =
            (pass, self.current.and_then(|c| self.slots.get(c)))
        {
            if let Some(q) = &slot.stats {
                render_pass.begin_pipeline_statistics_query(q, i);
            }
        }
    }

    /// Ends the query started by [`begin_stats`](Self::begin_stats).
    pub fn end_stats(&self, render_pass: &mut wgpu::RenderPass<'_>, pass: Option<PassSlot>) {
        if let (Some(_), Some(slot)) = (pass, self.current.and_then(|c| self.slots.get(c))) {
            if slot.stats.is_some() {
                render_pass.end_pipeline_statistics_query();
            }
        }
    }

    /// Resolves this frame's queries into its read-back buffer.
    pub fn end_frame(&mut self, encoder: &mut wgpu::CommandEncoder) {
        let Some(slot) = self.current.and_then(|c| self.slots.get(c)) else {
            return;
        };
        let n = slot.names.len() as u32;
        if n == 0 {
            return;
        }
        encoder.resolve_query_set(&slot.timestamps, 0..2 * n, &slot.resolve, 0);
        if let Some(q) = &slot.stats {
            encoder.resolve_query_set(q, 0..n, &slot.resolve, STATS_OFFSET);
        }
        encoder.copy_buffer_to_buffer(&slot.resolve, 0, &slot.readback, 0, BUFFER_SIZE);
    }

    /// After the frame's command buffer was submitted: maps its read-back buffer.
    pub fn after_submit(&mut self) {
        self.submitted = Some(std::time::Instant::now());
        let Some(c) = self.current.take() else {
            return;
        };
        let Some(slot) = self.slots.get(c) else {
            return;
        };
        if slot.names.is_empty() {
            return;
        }
        self.serial += 1;
        self.recorded[c] = self.serial;
        slot.state.store(PENDING, Ordering::Release);
        let state = slot.state.clone();
        slot.readback.map_async(wgpu::MapMode::Read, .., move |r| {
            state.store(if r.is_ok() { READY } else { FAILED }, Ordering::Release);
        });
    }

    /// The newest finished frame's timings. With `wait`, blocks until every submitted frame
    /// has finished (so the result is the frame just submitted).
    pub fn collect(&mut self, ctx: &GpuContext, wait: bool) -> Vec<PassTiming> {
        if self.slots.is_empty() {
            return Vec::new();
        }
        let poll = if wait {
            wgpu::PollType::wait_indefinitely()
        } else {
            wgpu::PollType::Poll
        };
        let _ = ctx.device.poll(poll);
        let mut newest = 0;
        for (i, slot) in self.slots.iter().enumerate() {
            match slot.state.load(Ordering::Acquire) {
                READY => {
                    if self.recorded[i] > newest {
                        if let Some(t) = read_slot(slot, self.period_ns) {
                            self.last = t;
                            newest = self.recorded[i];
                        }
                    }
                    slot.readback.unmap();
                    slot.state.store(FREE, Ordering::Release);
                }
                FAILED => slot.state.store(FREE, Ordering::Release),
                _ => {}
            }
        }
        self.last.clone()
    }
}

fn read_slot(slot: &Slot, period_ns: f64) -> Option<Vec<PassTiming>> {
    let view = slot.readback.get_mapped_range(..).ok()?;
    let word = |i: usize| -> u64 {
        view.get(i * 8..i * 8 + 8)
            .and_then(|b| b.try_into().ok())
            .map(u64::from_le_bytes)
            .unwrap_or(0)
    };
    let stats_base = (STATS_OFFSET / 8) as usize;
    let out = slot
        .names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let (t0, t1) = (word(2 * i), word(2 * i + 1));
            PassTiming {
                name,
                gpu_ms: t1.saturating_sub(t0) as f64 * period_ns / 1e6,
                stats: slot.stats.as_ref().map(|_| {
                    let b = stats_base + i * STATS_VALUES as usize;
                    PipelineStats {
                        vertex_invocations: word(b),
                        clipper_primitives_out: word(b + 1),
                        fragment_invocations: word(b + 2),
                    }
                }),
            }
        })
        .collect();
    Some(out)
}
