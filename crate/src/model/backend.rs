//! The compute device of a native run: burn's flex backend on the CPU, or, in a build with
//! the `wgpu` feature, wgpu's default adapter (Vulkan, Metal, DirectX or OpenGL).
//!
//! The browser picks its device itself (WebGPU or the CPU, in `web/`); this is for the
//! command line and other native callers, which name a device and get a clear error when
//! the build or the machine cannot provide it.

use burn::prelude::*;

crate::names::named! {
    /// Which device a native run computes on.
    pub enum DeviceChoice as "device" {
        /// burn's flex backend on the CPU (one thread per computation).
        Cpu = "cpu",
        /// burn's wgpu backend on the machine's default adapter.
        Gpu = "gpu",
    }
}

impl DeviceChoice {
    /// The backend, as the benchmark tables record it.
    pub fn backend(self) -> &'static str {
        match self {
            DeviceChoice::Cpu => "flex (CPU)",
            DeviceChoice::Gpu => "wgpu (default adapter)",
        }
    }

    /// Opens the device, or says why it cannot be had.
    pub fn open(self) -> Result<Device, DeviceError> {
        match self {
            DeviceChoice::Cpu => Ok(Device::flex()),
            DeviceChoice::Gpu => open_gpu(),
        }
    }
}

/// Why a device cannot be had.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DeviceError {
    #[error("this c2t was built without a GPU backend: rebuild it with `--features wgpu`")]
    NoGpuBackend,
    #[error("no wgpu adapter could be opened ({0}); wgpu needs a Vulkan, Metal, DirectX 12 or OpenGL driver")]
    NoAdapter(String),
    #[error("the wgpu adapter computed 1 + 1 = {0}")]
    Wrong(f32),
    #[error("the wgpu adapter could not be read back: {0}")]
    ReadBack(String),
}

#[cfg(feature = "wgpu")]
fn open_gpu() -> Result<Device, DeviceError> {
    let device = Device::wgpu(DeviceKind::DefaultDevice);
    // The device is opened lazily, and wgpu panics when it finds no adapter; a first tiny
    // computation, with the panic caught and its message kept, turns that into an error.
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let probe = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        Tensor::<1>::ones([2], &device).sum().into_data().try_to_vec::<f32>().map(|v| v[0])
    }));
    std::panic::set_hook(previous);
    match probe {
        Ok(Ok(sum)) if sum == 2.0 => Ok(device),
        Ok(Ok(sum)) => Err(DeviceError::Wrong(sum)),
        Ok(Err(e)) => Err(DeviceError::ReadBack(format!("{e:?}"))),
        Err(panic) => {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "no message".into());
            Err(DeviceError::NoAdapter(message))
        }
    }
}

#[cfg(not(feature = "wgpu"))]
fn open_gpu() -> Result<Device, DeviceError> {
    Err(DeviceError::NoGpuBackend)
}
