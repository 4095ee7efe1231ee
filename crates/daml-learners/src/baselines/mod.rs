//! The baselines of Table 1, as the paper defines them (section 6 and appendix A): the
//! contextual network and DA-LSTM. Both share DAML's conv layers and spatial soft-argmax (the
//! same [`daml_nn::PolicyConfig`] conv stack), its action head (regression or mixture, as the
//! config says), gripper head and auxiliary pose heads, receive the same data and
//! supervision, and are trained end to end by behavioural cloning of the robot demo given the
//! human demo (state zero) with Adam at its default settings.
//!
//! They need no second-order gradients, so they are burn modules (`burn::nn::Linear`,
//! `Lstm`, `Conv2d`, `LayerNorm`) trained with burn's own Adam
//! ([`burn::optim::AdamConfig`]); only the conv forward pass is DAML's op (see
//! [`encoder`]). Each file is one part: [`encoder`] (conv stack and soft-argmax), [`heads`]
//! (pose, action and gripper heads), [`learner`] (training, checkpoint state, export, the
//! adapted policy), [`contextual`] and [`da_lstm`] (the two networks and their options).

pub mod contextual;
pub mod da_lstm;
pub mod encoder;
pub mod heads;
pub mod learner;
