//! `frozen_in_inner_step`: parameters the inner step leaves at theta, named by name or by
//! dotted prefix.

use crate::support::{adapted_names, pose_head_policy};
use daml_core::AuxPose;
use daml_nn::{AdaptedParams, ConvLayerConfig, ConvPolicy, NnError, PolicyConfig};

fn policy(frozen: &[&str]) -> Result<ConvPolicy, NnError> {
    let layer = ConvLayerConfig {
        filters: 3,
        kernel: 3,
        stride: 1,
    };
    ConvPolicy::new(PolicyConfig {
        aux_poses: vec![AuxPose::Final, AuxPose::Contact],
        frozen_in_inner_step: frozen.iter().map(|s| s.to_string()).collect(),
        ..pose_head_policy(vec![layer; 2], AdaptedParams::All)
    })
}

#[test]
fn a_prefix_freezes_every_tensor_below_it_and_nothing_else() {
    let all = adapted_names(&policy(&[]).unwrap());
    let frozen = adapted_names(&policy(&["conv", "pose.contact.weight"]).unwrap());
    let expected: Vec<String> = all
        .iter()
        .filter(|n| !n.starts_with("conv.") && n.as_str() != "pose.contact.weight")
        .cloned()
        .collect();
    assert_eq!(frozen, expected);
    assert!(
        frozen.contains(&"pose.contact.bias".to_string()),
        "{frozen:?}"
    );
    assert!(
        frozen.contains(&"pose.final.weight".to_string()),
        "{frozen:?}"
    );
    assert!(all.iter().any(|n| n.starts_with("conv.")), "{all:?}");
}

#[test]
fn an_entry_must_name_whole_dotted_parts_of_an_adapted_parameter() {
    for bad in ["pose.con", "conv.0.weigh", "fc.9", "nothing"] {
        let err = policy(&[bad]).expect_err(bad).to_string();
        assert!(
            err.contains("frozen_in_inner_step") && err.contains(bad),
            "{err}"
        );
        assert!(
            err.contains("pose.final.weight"),
            "lists the adapted names: {err}"
        );
    }
}

#[test]
fn the_default_is_left_out_of_the_serialised_config() {
    let plain = serde_json::to_string(policy(&[]).unwrap().config()).unwrap();
    assert!(!plain.contains("frozen_in_inner_step"), "{plain}");
    let frozen = serde_json::to_string(policy(&["conv"]).unwrap().config()).unwrap();
    assert!(
        frozen.contains("\"frozen_in_inner_step\":[\"conv\"]"),
        "{frozen}"
    );
}

#[test]
fn the_list_does_not_change_the_network() {
    let plain = policy(&[]).unwrap().config().clone();
    let frozen = policy(&["conv"]).unwrap().config().clone();
    assert!(plain.same_network(&frozen) && frozen.same_network(&plain));
    let wider = PolicyConfig {
        hidden: vec![5],
        ..frozen.clone()
    };
    assert!(!wider.same_network(&plain));
}
