//! Recording demonstrations as `daml-core` demos, running the experts, and closed-loop
//! rollouts of any policy.

use daml_core::{Action, AdaptedPolicy, DemoMeta, Frames, HumanDemo, RobotDemo, Sequence};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::actor::ActorKind;
use crate::config::SimConfig;
use crate::demonstrators::demonstrator;
use crate::domain::Domain;
use crate::expert::Expert;
use crate::outcome::Outcome;
use crate::scene::Control;
use crate::task::TaskSpec;
use crate::world::{ActorSpec, Observation, World};
use crate::{Result, SimError};

/// How a robot demonstration is collected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RobotDemoKind {
    /// Teleoperated: actions are the commanded 6-D tool twist (sim-push: joint velocities).
    Teleoperated,
    /// Kinesthetic: a visible human hand guides the arm; the action is the commanded tool
    /// pose as 9-D gripper points.
    Kinesthetic,
}

/// Anything that picks an action from an observation: a policy, a scripted baseline, a closure.
pub trait Controller {
    /// The action for this observation.
    fn act(&mut self, obs: &Observation) -> Result<Action>;
}

impl<F: FnMut(&Observation) -> Result<Action>> Controller for F {
    fn act(&mut self, obs: &Observation) -> Result<Action> {
        self(obs)
    }
}

/// An adapted policy (`daml_core::AdaptedPolicy`) as a [`Controller`].
pub struct PolicyController<P>(pub P);

impl<P: AdaptedPolicy> Controller for PolicyController<P> {
    fn act(&mut self, obs: &Observation) -> Result<Action> {
        Ok(self.0.act(&obs.rgb, obs.depth.as_deref(), &obs.state)?)
    }
}

/// Result of a closed-loop rollout.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    /// How it ended.
    pub outcome: Outcome,
    /// Steps taken.
    pub steps: usize,
    /// The frames seen, when requested.
    pub frames: Option<Frames>,
}

/// Runs `controller` in `world` for the scene's episode length (from the current step),
/// rendering an observation every step.
pub fn rollout(
    world: &mut World,
    controller: &mut dyn Controller,
    keep_frames: bool,
) -> Result<Rollout> {
    let total = world.episode_steps();
    let res = world.config().resolution;
    let mut frames = Vec::new();
    let mut t = 0;
    while world.steps() < total {
        let obs = world.observe()?;
        if keep_frames {
            frames.extend_from_slice(&obs.rgb);
            t += 1;
        }
        let action = controller.act(&obs)?;
        world.apply(&action)?;
    }
    let frames = keep_frames
        .then(|| Frames::new(t, 3, res.height, res.width, frames))
        .transpose()?;
    Ok(Rollout {
        outcome: world.outcome(),
        steps: world.steps(),
        frames,
    })
}

/// Runs the scripted expert of the world's actor to the end without rendering (fast), and
/// returns the outcome. A teleoperating robot executes [`SimConfig::expert_noise`] as a
/// recorded demo does, so the outcome split measures the demos a noisy dataset keeps.
pub fn run_expert(world: &mut World) -> Result<Outcome> {
    let mut expert = Expert::for_world(world);
    let mut noise = ExpertNoise::for_world(world);
    let total = world.episode_steps();
    while world.steps() < total {
        let step_noise = noise.draw(expert.phase());
        step_expert_with_noise(world, &mut expert, step_noise)?;
    }
    Ok(world.outcome())
}

/// One expert step; returns the action a policy would have had to output.
fn step_expert(world: &mut World, expert: &mut Expert) -> Result<Action> {
    step_expert_with_noise(world, expert, None)
}

/// One expert step that executes its linear velocity plus `noise` (m/s; twist control
/// only) and returns the clean command ([`SimConfig::expert_noise`]).
fn step_expert_with_noise(
    world: &mut World,
    expert: &mut Expert,
    noise: Option<[f64; 3]>,
) -> Result<Action> {
    let cmd = expert.command(world)?;
    let gripper_close = if world.scene().has_gripper_action() {
        Some(cmd.gripper_close.unwrap_or(world.last_gripper_close))
    } else {
        None
    };
    if world.scene.control() == Control::JointVelocities {
        let qdot = world
            .actor
            .joint_velocities_for(&cmd.twist, world.config().damping)?;
        world.step_joint_velocities(&qdot)?;
        // The action is what was applied (after the joint limits).
        Ok(Action {
            command: world.joint_velocities().iter().map(|v| *v as f32).collect(),
            gripper_close: None,
            poses: Vec::new(),
        })
    } else {
        let mut t = cmd.twist;
        clamp(&mut t.linear, world.config().max_linear_speed);
        clamp(&mut t.angular, world.config().max_angular_speed);
        let command = t.to_array().iter().map(|v| *v as f32).collect();
        if let Some(n) = noise {
            (0..3).for_each(|i| t.linear[i] += n[i]);
            clamp(&mut t.linear, world.config().max_linear_speed);
        }
        world.step_twist(&t, gripper_close)?;
        Ok(Action {
            command,
            gripper_close,
            poses: Vec::new(),
        })
    }
}

/// The Gaussian velocity noise of a recording ([`SimConfig::expert_noise`]), seeded by the
/// episode: only for a robot driven by twists (a teleoperated demo), none for a human, a
/// kinesthetic demo, a joint-velocity scene or a zero setting.
struct ExpertNoise {
    std: f64,
    phases: Option<usize>,
    rng: Option<ChaCha8Rng>,
}

impl ExpertNoise {
    fn for_world(world: &World) -> Self {
        let std = world.config().expert_noise;
        let applies = std > 0.0
            && matches!(world.actor.kind, ActorKind::Robot(_))
            && world.scene.control() != Control::JointVelocities;
        let rng = applies.then(|| {
            let mut rng = ChaCha8Rng::seed_from_u64(world.seed());
            rng.set_stream(NOISE_STREAM);
            rng
        });
        ExpertNoise {
            std,
            phases: world.config().expert_noise_phases,
            rng,
        }
    }

    /// Three standard normal draws (Box-Muller) times the deviation while the expert is in
    /// `phase`; none without noise or in a phase the noise spares (drawn all the same, so a
    /// step's noise does not depend on the phases before it).
    fn draw(&mut self, phase: usize) -> Option<[f64; 3]> {
        let noisy = self.phases.is_none_or(|n| phase < n);
        let rng = self.rng.as_mut()?;
        let mut normal = || {
            let u: f64 = 1.0 - rng.random::<f64>();
            let v: f64 = rng.random::<f64>();
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let draws = [normal(), normal(), normal()];
        noisy.then(|| draws.map(|x| x * self.std))
    }
}

/// The stream of the episode's seed that the expert noise draws from (the world's own
/// draws use the default stream).
const NOISE_STREAM: u64 = 7;

fn clamp(v: &mut [f64; 3], max: f64) {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if n > max {
        v.iter_mut().for_each(|x| *x *= max / n);
    }
}

fn meta(world: &World, demonstrator: String, kind: &str, robot: &str) -> DemoMeta {
    DemoMeta {
        robot: robot.into(),
        objects: world.task().object_ids(),
        generator: crate::generator_name(),
        scene: world.scene().name().into(),
        task_id: world.task().id(),
        domain: world.domain().name().into(),
        demonstrator,
        kind: kind.into(),
        background: world.domain().background(),
        seed: world.seed(),
    }
}

/// Records a robot demonstration of `task` by the scripted expert on robot `robot`
/// (`pr2`, `sawyer`), in the robot's own room. Returns the demo and its outcome; callers that
/// build datasets keep only successful demos.
pub fn record_robot_demo(
    task: &TaskSpec,
    robot: &str,
    kind: RobotDemoKind,
    config: &SimConfig,
    seed: u64,
) -> Result<(RobotDemo, Outcome)> {
    let actor = match kind {
        RobotDemoKind::Teleoperated => ActorSpec::Robot {
            name: robot.into(),
            arm: None,
        },
        RobotDemoKind::Kinesthetic => {
            if task.scene.scene().robot_only() {
                return Err(SimError::Unsupported(format!(
                    "{} demos are teleoperated",
                    task.scene.name()
                )));
            }
            let pool = crate::demonstrators::demonstrator_pool(crate::objects::Split::Train);
            ActorSpec::Kinesthetic {
                name: robot.into(),
                demonstrator: demonstrator(pool[(seed % pool.len() as u64) as usize]),
            }
        }
    };
    let mut world = World::new(task, Domain::Robot, actor, config, seed)?;
    record_robot_demo_in(&mut world, kind, robot)
}

/// Records a robot demonstration in an already built world (for example one whose arm came
/// from another URDF).
pub fn record_robot_demo_in(
    world: &mut World,
    kind: RobotDemoKind,
    robot: &str,
) -> Result<(RobotDemo, Outcome)> {
    let mut expert = Expert::for_world(world);
    let mut noise = ExpertNoise::for_world(world);
    let total = world.episode_steps();
    let res = world.config().resolution;
    let depth = world.scene().has_depth();
    let (mut rgb, mut dep, mut states, mut actions, mut gripper) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..total {
        let obs = world.observe()?;
        rgb.extend_from_slice(&obs.rgb);
        if let Some(d) = &obs.depth {
            dep.extend_from_slice(d);
        }
        states.extend_from_slice(&obs.state);
        let step_noise = noise.draw(expert.phase());
        let action = step_expert_with_noise(world, &mut expert, step_noise)?;
        match kind {
            RobotDemoKind::Teleoperated => actions.extend_from_slice(&action.command),
            RobotDemoKind::Kinesthetic => actions.extend_from_slice(&world.gripper_points()?),
        }
        if let Some(c) = action.gripper_close {
            gripper.push(if c { 1.0 } else { 0.0 });
        }
    }
    let action_dim = match kind {
        RobotDemoKind::Teleoperated => world.scene().action_dim(),
        RobotDemoKind::Kinesthetic => 9,
    };
    let demo = RobotDemo {
        frames: Frames::new(total, 3, res.height, res.width, rgb)?,
        depth: if depth {
            Some(Frames::new(total, 1, res.height, res.width, dep)?)
        } else {
            None
        },
        states: Sequence::new(total, world.scene().state_dim(), states)?,
        actions: Sequence::new(total, action_dim, actions)?,
        gripper,
        final_pose: world.gripper_points()?.to_vec(),
        // The gripper pose at first contact with the target or item (every scene but placing,
        // whose item starts in the hand; the paper's pushing and pick-and-place heads), or the
        // final pose if it never touched.
        contact_pose: if !world.scene.starts_holding() {
            Some(world.contact_pose().map_or_else(
                || world.gripper_points().map(|p| p.to_vec()),
                |p| Ok(p.to_vec()),
            )?)
        } else {
            None
        },
        meta: meta(
            world,
            robot.into(),
            match kind {
                RobotDemoKind::Teleoperated => "teleoperated",
                RobotDemoKind::Kinesthetic => "kinesthetic",
            },
            robot,
        ),
    };
    let outcome = world.outcome();
    Ok((demo, outcome))
}

/// Records a human demonstration of `task` by demonstrator `demonstrator_id` in `domain`
/// (`HumanSameView` or `HumanOtherRoom`), for the scene of robot `robot` (whose camera the
/// same-view domain uses). No actions or robot states are recorded.
pub fn record_human_demo(
    task: &TaskSpec,
    domain: Domain,
    demonstrator_id: u32,
    robot: &str,
    config: &SimConfig,
    seed: u64,
) -> Result<(HumanDemo, Outcome)> {
    if !domain.is_human() {
        return Err(SimError::Unsupported(
            "a human demo needs a human domain".into(),
        ));
    }
    let actor = ActorSpec::Human {
        demonstrator: demonstrator(demonstrator_id),
        robot: robot.into(),
    };
    let mut world = World::new(task, domain, actor, config, seed)?;
    let mut expert = Expert::for_world(&world);
    let total = world.episode_steps();
    let res = world.config().resolution;
    let depth = world.scene().has_depth();
    let (mut rgb, mut dep) = (Vec::new(), Vec::new());
    for _ in 0..total {
        let img = world.render()?;
        rgb.extend_from_slice(&img.rgb);
        if let Some(d) = &img.depth {
            dep.extend_from_slice(d);
        }
        step_expert(&mut world, &mut expert)?;
    }
    let demo = HumanDemo {
        frames: Frames::new(total, 3, res.height, res.width, rgb)?,
        depth: if depth {
            Some(Frames::new(total, 1, res.height, res.width, dep)?)
        } else {
            None
        },
        meta: meta(&world, format!("human-{demonstrator_id}"), "human", robot),
    };
    let outcome = world.outcome();
    Ok((demo, outcome))
}
