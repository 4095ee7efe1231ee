//! Scripted demonstrators with privileged state: the robot expert (teleoperation style:
//! straight moves at constant speed under a proportional controller) and the human motion
//! generator (minimum-jerk timing along arcs with the demonstrator's own speed, lift and sway).
//! Both follow the same task phases; neither sees the rendered images.

use daml_core::{Pose, Twist};

use crate::actor::ActorKind;
use crate::demonstrators::Demonstrator;
use crate::math::{add, norm, planar_distance, scale, sub};
use crate::task::SceneKind;
use crate::world::{World, SIM_PUSH_GOAL};
use crate::Result;

/// What the expert does this step.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpertCommand {
    /// World-frame tool twist.
    pub twist: Twist,
    /// Gripper command (close = true), where the scene uses the gripper.
    pub gripper_close: Option<bool>,
}

/// One phase of a task: bring a point of the hand to `pos`.
#[derive(Debug, Clone, Copy)]
struct Phase {
    pos: [f64; 3],
    gripper: Option<bool>,
    speed: f64,
    tol: f64,
    hold: usize,
    /// Ends the phase early (pushing: the object reached the goal).
    done: bool,
    /// Whether `pos` is for the grip point (else the tool point).
    grip: bool,
}

fn phase(pos: [f64; 3], gripper: Option<bool>, speed: f64, tol: f64) -> Phase {
    Phase {
        pos,
        gripper,
        speed,
        tol,
        hold: 0,
        done: false,
        grip: false,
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
        let human = self.human;
        let tool = world.tool_pose().ok()?.translation;
        let phase_at = index;
        match world.scene() {
            SceneKind::Pushing => {
                let o = world.object_pose(0).translation;
                let w = world.object_spec(0).shape.half_width_y();
                let (face, z) = match &human {
                    Some(d) => (
                        d.arm.hand_thickness / 2.0 + 0.004,
                        d.arm.hand_width / 2.0 + 0.012,
                    ),
                    None => (0.012, 0.035),
                };
                let behind = o[1] - w - face - 0.06;
                // A human hand is long: push with its palm end so the fingers stay clear of
                // the other lane.
                let x = if human.is_some() { o[0] + 0.04 } else { o[0] };
                match phase_at {
                    0 => Some(phase([x, behind, z + 0.07], None, 0.2, 0.02)),
                    1 => Some(phase([x, behind, z], None, 0.15, 0.012)),
                    2 => {
                        let mut p = phase([x, o[1] - w - face + 0.04, z], None, 0.12, 0.0);
                        p.done = world.gap_to_left_gripper(0) < 0.012;
                        Some(p)
                    }
                    3 => Some(Phase {
                        hold: usize::MAX,
                        ..phase([tool[0], o[1] - w - 0.08, z + 0.09], None, 0.15, 0.02)
                    }),
                    _ => None,
                }
            }
            SceneKind::Placing => {
                let (c, spec) = world.container(0);
                let h = world.object_spec(0).shape.half_height();
                let g = |pos, close, speed, tol| Phase {
                    grip: true,
                    ..phase(pos, Some(close), speed, tol)
                };
                match phase_at {
                    0 => Some(g([c[0], c[1], 0.2], true, 0.2, 0.015)),
                    1 => Some(g(
                        [c[0], c[1], spec.wall_height + h + 0.025],
                        true,
                        0.15,
                        0.01,
                    )),
                    2 => Some(Phase {
                        hold: 4,
                        ..g([c[0], c[1], spec.wall_height + h + 0.025], false, 0.1, 1.0)
                    }),
                    3 => Some(Phase {
                        hold: usize::MAX,
                        ..g([c[0], c[1], 0.22], false, 0.15, 0.02)
                    }),
                    _ => None,
                }
            }
            SceneKind::PickPlace => {
                let (c, spec) = world.container(0);
                let h = world.object_spec(0).shape.half_height();
                // While held, the item sits at the grip point, so it is always the reference.
                let item = world.object_pose(0).translation;
                let grip_z = item[2].max(0.03);
                let g = |pos, close, speed, tol| Phase {
                    grip: true,
                    ..phase(pos, Some(close), speed, tol)
                };
                match phase_at {
                    0 => Some(g([item[0], item[1], 0.16], false, 0.2, 0.015)),
                    1 => Some(g([item[0], item[1], grip_z], false, 0.12, 0.006)),
                    2 => Some(Phase {
                        hold: 3,
                        ..g([item[0], item[1], grip_z], true, 0.05, 1.0)
                    }),
                    3 => Some(g([item[0], item[1], 0.18], true, 0.15, 0.03)),
                    4 => Some(g([c[0], c[1], 0.18], true, 0.2, 0.015)),
                    5 => Some(g(
                        [c[0], c[1], spec.wall_height + h + 0.03],
                        true,
                        0.15,
                        0.01,
                    )),
                    6 => Some(Phase {
                        hold: 4,
                        ..g([c[0], c[1], spec.wall_height + h + 0.03], false, 0.1, 1.0)
                    }),
                    7 => Some(Phase {
                        hold: usize::MAX,
                        ..g([c[0], c[1], 0.22], false, 0.15, 0.02)
                    }),
                    _ => None,
                }
            }
            SceneKind::SimPush => {
                let o = world.object_pose(0).translation;
                let r = world.object_spec(0).shape.footprint_radius();
                let d = sub(SIM_PUSH_GOAL, [o[0], o[1], SIM_PUSH_GOAL[2]]);
                let n = norm(d).max(1e-6);
                let dir = [d[0] / n, d[1] / n, 0.0];
                let behind = |k: f64, z: f64| [o[0] - dir[0] * k, o[1] - dir[1] * k, z];
                match phase_at {
                    0 => Some(phase(behind(r + 0.08, 0.1), None, 0.2, 0.02)),
                    1 => Some(phase(behind(r + 0.08, 0.03), None, 0.15, 0.012)),
                    2 => {
                        let mut p = phase(
                            add(behind(r + 0.015, 0.03), scale(dir, 0.04)),
                            None,
                            0.12,
                            0.0,
                        );
                        p.done = planar_distance(o, SIM_PUSH_GOAL) < 0.02;
                        Some(p)
                    }
                    3 => Some(Phase {
                        hold: usize::MAX,
                        ..phase(
                            [tool[0] - dir[0] * 0.05, tool[1] - dir[1] * 0.05, 0.1],
                            None,
                            0.1,
                            0.02,
                        )
                    }),
                    _ => None,
                }
            }
        }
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
                let lateral = if p.grip || world.scene() != SceneKind::Pushing || self.phase != 0 {
                    0.0
                } else {
                    d.sway
                };
                let arc = if self.phase == 0 || p.grip && matches!(self.phase, 4) {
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
