//! A user-written adaptation loss, defined outside the workspace's loss crate, registered in
//! one line and used for the DAML row of Table 1 without touching the learners.

use daml_core::burn_tensor::{backend::Backend, Tensor};
use daml_core::{AdaptationLoss, Init, LossInput, ParamSet, ParamSpec};
use daml_losses::{builtin_losses, LossError, LossSpec, NestedLoss};
use table1::{RunOptions, Table1Config};

/// A learned per-unit weighting of the mean square of the feature points `f`.
struct FeatureEnergy {
    specs: Vec<ParamSpec>,
}

impl<B: Backend> AdaptationLoss<B> for FeatureEnergy {
    fn name(&self) -> &str {
        "feature-energy"
    }
    fn param_specs(&self) -> &[ParamSpec] {
        &self.specs
    }
    fn loss(&self, psi: &ParamSet<B>, input: &LossInput<B>) -> daml_core::Result<Tensor<B, 1>> {
        let [n, t, f] = input.features.dims();
        let w: Tensor<B, 3> = psi.get::<2>(0).reshape([1, 1, f]);
        Ok((input.features.clone().powi_scalar(2) * w)
            .sum_dim(2)
            .sum_dim(1)
            .reshape([n])
            .div_scalar(t as f32))
    }
}

fn feature_energy<B: Backend>(spec: &LossSpec<'_>) -> Result<Box<dyn NestedLoss<B>>, LossError> {
    Ok(Box::new(FeatureEnergy {
        specs: vec![ParamSpec::new(
            "weight",
            &[spec.feature_dim],
            false,
            Init::Ones,
        )],
    }))
}

#[test]
fn a_user_loss_runs_through_table1() {
    let mut losses = builtin_losses::<daml_pipeline::CpuBackend>();
    losses
        .register(
            "feature-energy",
            "user loss: weighted energy of f",
            feature_energy,
        )
        .unwrap();
    let config = Table1Config::preset("smoke")
        .unwrap()
        .only_scenes(&["pushing".to_string()])
        .unwrap()
        .with_loss("feature-energy");
    let out = tempfile::tempdir().unwrap();
    let options = RunOptions {
        out: out.path().to_path_buf(),
        progress: false,
        jobs: 1,
    };
    let table = table1::run_with_losses(&config, &options, &losses).unwrap();
    let cell = table
        .cell("pushing", "daml-feature-energy")
        .expect("user-loss cell");
    assert_eq!(cell.status, "measured");
    assert!(cell.counts.unwrap().episodes > 0);
    assert!(table.markdown().contains("DAML, feature-energy loss"));
    // Without the registration the same config is refused before anything runs.
    let e = table1::run(&config, &options).unwrap_err();
    assert!(format!("{e:#}").contains("feature-energy"), "{e:#}");
}
