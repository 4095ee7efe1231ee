//! Scripted demonstrators with privileged state: the robot expert (teleoperation style:
//! straight moves at constant speed under a proportional controller) and the human motion
//! generator (minimum-jerk timing along arcs with the demonstrator's own speed, lift and sway).
//! Both follow the same task phases; neither sees the rendered images.

use daml_core::{Pose, Twist};

use crate::actor::ActorKind;
use crate::demonstrators::Demonstrator;
use crate::math::{add, norm, scale, sub};
use crate::world::World;
use crate::Result;

/// What the expert does this step.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpertCommand {
    /// World-frame tool twist.
    pub twist: Twist,
    /// Gripper command (close = true), where the scene uses the gripper.
    pub gripper_close: Option<bool>,
}

/// A scene's scripted task phases, which the robot expert follows with straight moves and a
/// human demonstrator with its own motion.
pub trait SceneExpert {
    /// Phase `index` of the task (`None` after the last one), from the current state: the
    /// tool position `tool`, and the demonstrator when a human acts. The last phase holds
    /// forever (`hold: usize::MAX`).
    fn phase(
        &self,
        world: &World,
        tool: [f64; 3],
        human: Option<&Demonstrator>,
        index: usize,
    ) -> Option<Phase>;

    /// Whether a human demonstrator's first approach (phase 0) sways sideways by its
    /// [`Demonstrator::sway`].
    fn human_sways(&self) -> bool {
        false
    }
}

/// One phase of a task: bring a point of the hand to `pos`.
#[derive(Debug, Clone, Copy)]
pub struct Phase {
    /// Where the point goes (world frame).
    pub pos: [f64; 3],
    /// Gripper command during the phase (close = true), where the scene uses the gripper.
    pub gripper: Option<bool>,
    /// Speed (m/s) of the robot expert.
    pub speed: f64,
    /// Distance within which `pos` counts as reached (1.0 or more: at once).
    pub tol: f64,
    /// Steps to stay after reaching `pos` (`usize::MAX`: the last phase, forever).
    pub hold: usize,
    /// Ends the phase early (pushing: the object reached the goal).
    pub done: bool,
    /// Whether `pos` is for the grip point (else the tool point).
    pub grip: bool,
    /// Whether a human's move to `pos` arcs up by the demonstrator's lift (the first phase's
    /// always does).
    pub lifts: bool,
}

impl Phase {
    /// A phase bringing the tool point to `pos`, not held, not done.
    pub fn new(pos: [f64; 3], gripper: Option<bool>, speed: f64, tol: f64) -> Phase {
        Phase {
            pos,
            gripper,
            speed,
            tol,
            hold: 0,
            done: false,
            grip: false,
            lifts: false,
        }
    }

    /// The same phase for the grip point.
    pub fn for_grip(self) -> Phase {
        Phase { grip: true, ..self }
    }
}

/// Minimum-jerk progress in `[0, 1]` for time fraction `s`.
fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

#[derive(Debug, Clone)]
struct Segment {
    from: [f64; 3],
    to: [f64; 3],
    steps: usize,
    t: usize,
}

/// A scripted demonstrator for every scene.
#[derive(Debug, Clone)]
pub struct Expert {
    human: Option<Demonstrator>,
    phase: usize,
    held_for: usize,
    segment: Option<Segment>,
}

impl Expert {
    /// The expert matching the world's actor (robot expert or the demonstrator's own motion).
    pub fn for_world(world: &World) -> Expert {
        let human = match &world.actor.kind {
            ActorKind::Human(d) => Some(*d),
            _ => None,
        };
        Expert {
            human,
            phase: 0,
            held_for: 0,
            segment: None,
        }
    }

    /// The current task phase (for tests and debugging).
    pub fn phase(&self) -> usize {
        self.phase
    }

    fn phases(&self, world: &World, index: usize) -> Option<Phase> {
        let tool = world.tool_pose().ok()?.translation;
        world.scene.phase(world, tool, self.human.as_ref(), index)
    }

    /// The command for this step.
    pub fn command(&mut self, world: &mut World) -> Result<ExpertCommand> {
        let dt = world.config().control_dt();
        let tool = world.tool_pose()?;
        let grip_delta = sub(world.actor.grip_point(&tool), tool.translation);
        let Some(mut p) = self.phases(world, self.phase) else {
            return Ok(ExpertCommand {
                twist: Twist::default(),
                gripper_close: None,
            });
        };
        // Targets given for the grip point are turned into targets for the tool point.
        let target_of = |p: &Phase| {
            if p.grip {
                sub(p.pos, grip_delta)
            } else {
                p.pos
            }
        };
        let mut target = target_of(&p);
        let reached = |target: [f64; 3], tol: f64| norm(sub(target, tool.translation)) < tol;
        let segment_done = self.segment.as_ref().is_none_or(|s| s.t >= s.steps);
        let tol = if self.human.is_some() {
            1.5 * p.tol
        } else {
            p.tol
        };
        if p.done
            || (reached(target, tol) && (self.human.is_none() || segment_done))
            || (p.tol >= 1.0)
        {
            self.held_for += 1;
            if (p.done || self.held_for > p.hold) && p.hold != usize::MAX {
                self.phase += 1;
                self.held_for = 0;
                self.segment = None;
                if let Some(next) = self.phases(world, self.phase) {
                    p = next;
                    target = target_of(&p);
                }
            }
        }
        let desired = match &self.human {
            None => target,
            Some(d) => {
                // Minimum-jerk arc from where the phase started to its (moving) target.
                let seg = self.segment.get_or_insert_with(|| {
                    let dist = norm(sub(target, tool.translation));
                    // The demonstrator's own pace, but no faster than 1.5x the phase's pace (a fast
                    // push tips objects over).
                    let secs = 1.6 * dist / d.speed.min(1.5 * p.speed);
                    Segment {
                        from: tool.translation,
                        to: target,
                        steps: ((secs / dt).ceil() as usize).max(2),
                        t: 0,
                    }
                });
                seg.t = (seg.t + 1).min(seg.steps);
                let s = seg.t as f64 / seg.steps as f64;
                let drift = sub(target, seg.to);
                let base = add(
                    add(seg.from, scale(sub(seg.to, seg.from), min_jerk(s))),
                    scale(drift, min_jerk(s)),
                );
                let bump = (std::f64::consts::PI * s).sin();
                let lateral = if p.grip || !world.scene.human_sways() || self.phase != 0 {
                    0.0
                } else {
                    d.sway
                };
                let arc = if self.phase == 0 || p.lifts {
                    d.lift
                } else {
                    0.0
                };
                add(base, [lateral * bump, 0.0, arc * bump])
            }
        };
        if self.human.is_some() {
            world.lean_toward(add(desired, grip_delta));
        }
        let gain = if self.human.is_some() { 1.0 / dt } else { 3.0 };
        let speed = if self.human.is_some() {
            (1.6 * p.speed).min(0.5)
        } else {
            p.speed
        };
        let mut linear = scale(sub(desired, tool.translation), gain);
        let n = norm(linear);
        if n > speed {
            linear = scale(linear, speed / n);
        }
        let want = Pose {
            translation: tool.translation,
            rotation: world.down,
        };
        let rot = tool.rotation_error_to(&want);
        let mut angular = scale(rot, 2.0);
        let an = norm(angular);
        if an > 0.8 {
            angular = scale(angular, 0.8 / an);
        }
        Ok(ExpertCommand {
            twist: Twist { linear, angular },
            gripper_close: p.gripper,
        })
    }
}
