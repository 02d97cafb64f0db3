//! What the GPU backend does when the device fails: detect, retry smaller, give up cleanly.
//!
//! Contract: every batch runs inside [`guarded`], which captures the device's
//! out-of-memory, validation and internal errors in error scopes (wgpu's default for an
//! uncaptured error is to panic, which would lose the run) and checks the device-lost
//! flag, so a failed batch comes back as a [`GpuError`] and never as a plausible result.
//! [`GpuError::retry_smaller`] says whether the same work may be tried again in smaller
//! batches (out of memory, a failed dispatch); [`Health::shrink`] halves the batch size
//! for the rest of the run. A lost device is final: the caller (the runner) integrates the
//! remaining work on the CPU and records why in the run's warnings.
//!
//! Faults can be injected, so that the recovery is tested on the real code path:
//! [`Fault`] in [`super::GpuOptions`], or `VALVETOL_GPU_FAULT` for a whole command
//! (`oom_above=N`: batches of more than N variants fail as out of memory;
//! `lose_device_at=K`: the device is destroyed before batch K, counted from 0 over the
//! run — a genuine device loss; `fail_dispatch_from=K`: batch K and every later one fail as
//! failed dispatches, whatever their size).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use super::{GpuContext, GpuError};

/// A buffer holding `contents`, written through the queue. Not `create_buffer_init`:
/// that maps the buffer at creation and panics when the device is lost (seen with a
/// destroyed device), where this leaves an invalid buffer whose error the scopes of
/// [`guarded`] catch.
pub fn upload(
    ctx: &GpuContext,
    label: &str,
    contents: &[u8],
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    // Copies move whole 4-byte words; a buffer is never empty.
    let size = (contents.len() as u64)
        .div_ceil(wgpu::COPY_BUFFER_ALIGNMENT)
        .max(1)
        * wgpu::COPY_BUFFER_ALIGNMENT;
    let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: usage | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    if !contents.is_empty() {
        if contents.len() as u64 == size {
            ctx.queue.write_buffer(&buffer, 0, contents);
        } else {
            let mut padded = contents.to_vec();
            padded.resize(size as usize, 0);
            ctx.queue.write_buffer(&buffer, 0, &padded);
        }
    }
    buffer
}

/// A failure injected into the GPU path (tests and `VALVETOL_GPU_FAULT`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// Batches of more than this many variants fail as out of memory.
    OutOfMemoryAbove(usize),
    /// The device is destroyed just before the batch with this number (from 0).
    LoseDeviceAt(usize),
    /// The batch with this number and every later one fail as failed dispatches.
    FailDispatchFrom(usize),
    /// The driver rejects every network-specialised shader (the generic one compiles).
    RejectSpecialised,
}

impl Fault {
    /// Parses `VALVETOL_GPU_FAULT` (`oom_above=N`, `lose_device_at=K`,
    /// `fail_dispatch_from=K`, `reject_specialised=1`).
    ///
    /// # Errors
    /// A message naming the variable and the forms it accepts.
    pub fn parse(text: &str) -> Result<Fault, String> {
        let bad = || {
            format!(
                "VALVETOL_GPU_FAULT=`{text}`: expected oom_above=N, lose_device_at=K, \
                 fail_dispatch_from=K or reject_specialised=1 with N, K whole numbers"
            )
        };
        let (key, value) = text.split_once('=').ok_or_else(bad)?;
        let n: usize = value.trim().parse().map_err(|_| bad())?;
        match key.trim() {
            "oom_above" => Ok(Fault::OutOfMemoryAbove(n)),
            "lose_device_at" => Ok(Fault::LoseDeviceAt(n)),
            "fail_dispatch_from" => Ok(Fault::FailDispatchFrom(n)),
            "reject_specialised" => Ok(Fault::RejectSpecialised),
            _ => Err(bad()),
        }
    }
}

/// The device's state as seen by the backend, shared with wgpu's callbacks.
#[derive(Debug, Default)]
pub struct Health {
    /// Why the device was lost, once it has been.
    lost: Arc<Mutex<Option<String>>>,
    /// Errors no scope captured (recorded instead of wgpu's default panic).
    uncaptured: Arc<Mutex<Vec<String>>>,
    /// Most variants per batch after failures (`usize::MAX`: no cap yet).
    lane_cap: AtomicUsize,
    /// Batches started over the context's life (numbers injected faults).
    batches: AtomicUsize,
    /// What happened, for the run's warnings (drained by [`Health::take_notes`]).
    notes: Mutex<Vec<String>>,
}

impl Health {
    /// Installs the device-lost and uncaptured-error callbacks on `device`.
    pub fn watch(device: &wgpu::Device) -> Health {
        let h = Health {
            lane_cap: AtomicUsize::new(usize::MAX),
            ..Default::default()
        };
        let lost = Arc::clone(&h.lost);
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut l) = lost.lock() {
                l.get_or_insert_with(|| {
                    if message.is_empty() {
                        format!("{reason:?}")
                    } else {
                        format!("{reason:?}: {message}")
                    }
                });
            }
        });
        let uncaptured = Arc::clone(&h.uncaptured);
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut u) = uncaptured.lock() {
                u.push(e.to_string());
            }
        }));
        h
    }

    /// Why the device was lost, if it was.
    pub fn lost(&self) -> Option<String> {
        self.lost.lock().ok().and_then(|l| l.clone())
    }

    /// The batch size cap after failures.
    pub fn lane_cap(&self) -> usize {
        self.lane_cap.load(Ordering::Relaxed)
    }

    /// Halves the batch size for the rest of the run after a batch of `lanes` failed;
    /// false when it is already down to [`MIN_RETRY_LANES`] (nothing smaller to try).
    pub fn shrink(&self, lanes: usize, why: &GpuError) -> bool {
        if lanes <= MIN_RETRY_LANES {
            return false;
        }
        let smaller = (lanes / 2).max(MIN_RETRY_LANES);
        self.lane_cap.fetch_min(smaller, Ordering::Relaxed);
        self.note(format!(
            "a GPU batch of {lanes} variants failed ({why}); retried in batches of {smaller}"
        ));
        true
    }

    /// Records something the run's warnings must say.
    pub fn note(&self, text: String) {
        if let Ok(mut n) = self.notes.lock() {
            n.push(text);
        }
    }

    /// The notes recorded since the last call.
    pub fn take_notes(&self) -> Vec<String> {
        self.notes
            .lock()
            .map(|mut n| std::mem::take(&mut *n))
            .unwrap_or_default()
    }
}

/// Smallest batch a failure is retried at; below this a failure is the device's, not the
/// batch size's (one workgroup of the shader).
pub const MIN_RETRY_LANES: usize = super::layout::WORKGROUP_SIZE as usize;

impl GpuError {
    /// Whether the same work may succeed in smaller batches.
    pub fn retry_smaller(&self) -> bool {
        matches!(self, GpuError::OutOfMemory(_) | GpuError::Dispatch(_))
    }
}

/// Runs one batch of `lanes` variants with every device error captured.
///
/// # Errors
/// [`GpuError::DeviceLost`] when the device is (or becomes) lost,
/// [`GpuError::OutOfMemory`] or [`GpuError::Dispatch`] for an error the scopes caught,
/// or the batch's own error.
pub fn guarded<T>(
    device: &wgpu::Device,
    health: &Health,
    fault: Option<Fault>,
    lanes: usize,
    batch: impl FnOnce() -> Result<T, GpuError>,
) -> Result<T, GpuError> {
    let number = health.batches.fetch_add(1, Ordering::Relaxed);
    match fault {
        Some(Fault::LoseDeviceAt(k)) if k == number => device.destroy(),
        Some(Fault::OutOfMemoryAbove(n)) if lanes > n => {
            return Err(GpuError::OutOfMemory(format!(
                "injected: batch of {lanes} variants above {n}"
            )))
        }
        Some(Fault::FailDispatchFrom(k)) if number >= k => {
            return Err(GpuError::Dispatch(format!("injected: batch {number}")))
        }
        _ => {}
    }
    if let Some(why) = health.lost() {
        return Err(GpuError::DeviceLost(why));
    }
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let internal = device.push_error_scope(wgpu::ErrorFilter::Internal);
    let result = batch();
    // Scopes pop innermost first.
    let internal = pollster::block_on(internal.pop());
    let validation = pollster::block_on(validation.pop());
    let oom = pollster::block_on(oom.pop());
    if result.is_err() || internal.is_some() || validation.is_some() || oom.is_some() {
        // Let a device-lost callback that is due run before the failure is named.
        let _ = device.poll(wgpu::PollType::Poll);
    }
    // A lost device also fails the batch's own calls; name the loss, not the symptom.
    if let Some(why) = health.lost() {
        return Err(GpuError::DeviceLost(why));
    }
    if let Some(e) = oom {
        return Err(GpuError::OutOfMemory(e.to_string()));
    }
    if let Some(e) = validation.or(internal) {
        return Err(GpuError::Dispatch(e.to_string()));
    }
    if let Some(e) = health.uncaptured.lock().ok().and_then(|mut u| u.pop()) {
        return Err(GpuError::Dispatch(e));
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_text_parses_or_names_the_forms() {
        assert_eq!(
            Fault::parse("oom_above=64"),
            Ok(Fault::OutOfMemoryAbove(64))
        );
        assert_eq!(Fault::parse("lose_device_at=2"), Ok(Fault::LoseDeviceAt(2)));
        assert_eq!(
            Fault::parse("fail_dispatch_from=0"),
            Ok(Fault::FailDispatchFrom(0))
        );
        let e = Fault::parse("melt=1").unwrap_err();
        assert!(
            e.contains("VALVETOL_GPU_FAULT") && e.contains("oom_above=N"),
            "{e}"
        );
        assert!(Fault::parse("oom_above=x").is_err());
    }

    #[test]
    fn shrinking_halves_down_to_one_workgroup() {
        let h = Health {
            lane_cap: AtomicUsize::new(usize::MAX),
            ..Default::default()
        };
        let e = GpuError::OutOfMemory("x".into());
        assert!(h.shrink(1000, &e));
        assert_eq!(h.lane_cap(), 500);
        assert!(h.shrink(MIN_RETRY_LANES + 1, &e));
        assert_eq!(h.lane_cap(), MIN_RETRY_LANES);
        assert!(!h.shrink(MIN_RETRY_LANES, &e));
        assert_eq!(h.take_notes().len(), 2);
        assert!(h.take_notes().is_empty());
    }
}
