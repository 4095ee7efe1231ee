//! The scenes, one file each; [`SceneKind::scene`](crate::SceneKind::scene) is their
//! registry.

mod containers;
mod pick_place;
mod placing;
mod pushing;
mod sim_push;

pub use pick_place::{PickPlace, GRASP_RADIUS, KNOCKED_AWAY};
pub use placing::Placing;
pub use pushing::{Pushing, LEFT_GRIPPER_RADIUS, LEFT_GRIPPER_Y, PUSH_GOAL_DISTANCE};
pub use sim_push::{
    SimPush, SIM_PUSH_CHOSEN_DISPLACEMENT, SIM_PUSH_GOAL, SIM_PUSH_GOAL_SQ, SIM_PUSH_GOAL_STEPS,
};
