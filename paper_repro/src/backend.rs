//! `--backend`: the burn backend a command runs on, picked at run time.
//!
//! Every command body is generic over `B: PatchBackend` ([`OnBackend`]);
//! [`BackendKind::run`] is the one place that names the concrete backends. `ndarray` is
//! always there; `wgpu` needs a build with the `wgpu` cargo feature
//! (`cargo run --release -p paper_repro --features wgpu -- train --backend wgpu ...`), and
//! without it asking for `wgpu` is an error, not a panic.

use anyhow::Result;
use clap::ValueEnum;
use daml_nn::PatchBackend;

/// The backend of `train`, `eval`, `table1` and `bench meta-step`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackendKind {
    /// burn-ndarray on the CPU (f32, bitwise repeatable runs; the default).
    Ndarray,
    /// burn-wgpu on the default GPU adapter (f32; needs the `wgpu` cargo feature).
    Wgpu,
}

/// A command body generic over the backend.
pub trait OnBackend {
    /// What the command returns.
    type Output;

    /// Runs the command on backend `B` (its default device).
    fn run<B: PatchBackend>(self) -> Result<Self::Output>;
}

impl BackendKind {
    /// The name `--backend` takes.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Ndarray => "ndarray",
            BackendKind::Wgpu => "wgpu",
        }
    }

    /// Runs `job` on this backend.
    pub fn run<J: OnBackend>(self, job: J) -> Result<J::Output> {
        match self {
            BackendKind::Ndarray => job.run::<daml_pipeline::CpuBackend>(),
            BackendKind::Wgpu => run_wgpu(job),
        }
    }
}

/// Runs `job` on burn-wgpu, after checking that a GPU adapter can be opened.
#[cfg(feature = "wgpu")]
fn run_wgpu<J: OnBackend>(job: J) -> Result<J::Output> {
    check_wgpu_adapter()?;
    job.run::<daml_pipeline::WgpuBackend>()
}

/// Without the `wgpu` feature: the error that says how to get it.
#[cfg(not(feature = "wgpu"))]
fn run_wgpu<J: OnBackend>(_job: J) -> Result<J::Output> {
    anyhow::bail!(
        "--backend wgpu: this paper_repro was built without the `wgpu` cargo feature; \
         rebuild with `cargo run --release -p paper_repro --features wgpu -- ...` \
         (needs a GPU with Vulkan, Metal or DirectX 12 drivers), or use --backend ndarray"
    )
}

/// Opens the default wgpu device with one tiny op, so that a machine without a usable
/// adapter gets an error instead of a panic in the middle of a run: cubecl panics (on its
/// device thread, then on the caller's) when it finds no adapter. The panic messages are
/// kept from the terminal while the probe runs and the first one goes into the error.
#[cfg(feature = "wgpu")]
fn check_wgpu_adapter() -> Result<()> {
    use std::sync::{Arc, Mutex};

    use burn_tensor::Tensor;
    type W = daml_pipeline::WgpuBackend;

    let messages = Arc::new(Mutex::new(Vec::<String>::new()));
    let hook = std::panic::take_hook();
    {
        let messages = messages.clone();
        std::panic::set_hook(Box::new(move |info| {
            let payload = info.payload();
            let text = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "no message".into());
            if let Ok(mut m) = messages.lock() {
                m.push(text);
            }
        }));
    }
    let probe = std::panic::catch_unwind(|| {
        let device = burn_tensor::Device::<W>::default();
        Tensor::<W, 1>::ones([4], &device).sum().into_scalar()
    });
    std::panic::set_hook(hook);
    match probe {
        Ok(4.0) => Ok(()),
        Ok(sum) => anyhow::bail!("--backend wgpu: the probe op summed four ones to {sum}"),
        Err(_) => {
            let why = messages
                .lock()
                .ok()
                .and_then(|m| m.first().cloned())
                .unwrap_or_else(|| "no message".into());
            anyhow::bail!("--backend wgpu: no usable GPU adapter ({why}); use --backend ndarray")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Records which backend it was run on.
    struct Name;

    impl OnBackend for Name {
        type Output = &'static str;

        fn run<B: PatchBackend>(self) -> Result<&'static str> {
            Ok(std::any::type_name::<B>())
        }
    }

    #[test]
    fn ndarray_runs_on_the_cpu_backend() {
        assert_eq!(
            BackendKind::Ndarray.run(Name).unwrap(),
            std::any::type_name::<daml_pipeline::CpuBackend>()
        );
    }

    #[cfg(not(feature = "wgpu"))]
    #[test]
    fn wgpu_without_the_feature_is_an_error_naming_it() {
        let e = BackendKind::Wgpu.run(Name).unwrap_err().to_string();
        assert!(e.contains("`wgpu` cargo feature"), "{e}");
        assert!(e.contains("--features wgpu"), "{e}");
    }

    #[test]
    fn names_parse_back() {
        for b in [BackendKind::Ndarray, BackendKind::Wgpu] {
            assert_eq!(BackendKind::from_str(b.name(), false), Ok(b));
        }
    }
}
