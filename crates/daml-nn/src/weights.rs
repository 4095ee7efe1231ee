//! Loading pretrained weights for the first conv layer from safetensors.
//!
//! The paper initialises the first conv layer from VGG-19; those weights cannot be
//! downloaded here, so the default is random initialisation and a user may pass a
//! safetensors file holding `conv.0.weight` (`[filters, 3, k, k]`, f32) and optionally
//! `conv.0.bias` (`[filters]`).

use std::path::Path;

use daml_core::ParamValues;
use safetensors::{Dtype, SafeTensors};

use crate::NnError;

/// Replaces `conv.0.weight` (and `conv.0.bias` when present) in `values` with the file's.
pub fn load_first_conv(path: &Path, values: &mut ParamValues) -> Result<(), NnError> {
    let err = |reason: String| NnError::Weights {
        path: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| err(e.to_string()))?;
    for (name, required) in [("conv.0.weight", true), ("conv.0.bias", false)] {
        let view = match st.tensor(name) {
            Ok(v) => v,
            Err(_) if !required => continue,
            Err(e) => return Err(err(format!("{name}: {e}"))),
        };
        let i = values
            .specs
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| err(format!("the policy has no parameter {name}")))?;
        let spec = &values.specs[i];
        if view.shape() != spec.shape.as_slice() {
            return Err(err(format!(
                "{name} has shape {:?}, the policy needs {:?}",
                view.shape(),
                spec.shape
            )));
        }
        if view.dtype() != Dtype::F32 {
            return Err(err(format!("{name} is {:?}, expected F32", view.dtype())));
        }
        let data: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        if data.iter().any(|v| !v.is_finite()) {
            return Err(err(format!("{name} contains non-finite values")));
        }
        values.values[i] = data;
    }
    Ok(())
}

/// Writes parameter values as a safetensors file (f32, names = parameter names, shapes =
/// their logical shapes), atomically.
pub fn save_safetensors(values: &ParamValues, path: &Path) -> Result<(), NnError> {
    let err = |reason: String| NnError::Weights {
        path: path.to_path_buf(),
        reason,
    };
    let bytes: Vec<Vec<u8>> = values
        .values
        .iter()
        .map(|v| v.iter().flat_map(|x| x.to_le_bytes()).collect())
        .collect();
    let views = values
        .specs
        .iter()
        .zip(&bytes)
        .map(|(s, b)| {
            safetensors::tensor::TensorView::new(Dtype::F32, s.shape.clone(), b)
                .map(|v| (s.name.clone(), v))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| err(e.to_string()))?;
    let data = safetensors::serialize(views, None).map_err(|e| err(e.to_string()))?;
    daml_core::write_atomic(path, &data).map_err(|e| err(e.to_string()))
}
