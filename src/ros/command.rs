//! Checking a GNC command before it reaches the model: pure functions, so
//! the rules are tested without DDS. Three message types command the same
//! model: the twin's `ApproachCommand` (a mode and its value), and the
//! standard `geometry_msgs/TwistStamped` (velocity hold, `twist.linear.z`)
//! and `geometry_msgs/WrenchStamped` (thrust, `wrench.force.z`) that GNC
//! stacks and generic tools speak.

use crate::model::Command;
use crate::record::msgs::{ApproachCommand, TwistStamped, WrenchStamped};
use crate::record::topics;

/// Largest accepted speed component, m/s: ten times the OSIRIS-REx TAG
/// approach (0.1 m/s) and back-away (0.4 m/s) speeds allow, and more.
pub const MAX_SPEED_MPS: f64 = 5.0;
/// Largest accepted force component, N: several times the lander's
/// thrusters (OSIRIS-REx: 4 x 265 N main engines).
pub const MAX_FORCE_N: f64 = 5000.0;
/// Largest accepted angular rate component, rad/s (TwistStamped; the
/// vertical model ignores it, but nonsense is still refused).
pub const MAX_RATE_RADPS: f64 = 10.0;
/// Largest accepted torque component, N m (WrenchStamped; ignored likewise).
pub const MAX_TORQUE_NM: f64 = 5000.0;

/// Why a command was rejected; each names the topic and the message field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    #[error("{topic}: `{field}` is {value}, not a finite number; command rejected")]
    NonFinite {
        topic: &'static str,
        field: &'static str,
        value: f64,
    },
    #[error("/tag/approach_cmd: `mode` is {0}, not MODE_VELOCITY (0), MODE_FORCE (1) or MODE_COAST (2); command rejected")]
    UnknownMode(u8),
    #[error(
        "{topic}: `{field}` is {value}, beyond the accepted +-{limit} ({unit}); command rejected"
    )]
    TooLarge {
        topic: &'static str,
        field: &'static str,
        value: f64,
        limit: f64,
        unit: &'static str,
    },
}

/// Every field finite and within its limit, in the order given.
fn check(
    topic: &'static str,
    fields: &[(&'static str, f64, f64, &'static str)],
) -> Result<(), CommandError> {
    for &(field, value, limit, unit) in fields {
        if !value.is_finite() {
            return Err(CommandError::NonFinite {
                topic,
                field,
                value,
            });
        }
        if value.abs() > limit {
            return Err(CommandError::TooLarge {
                topic,
                field,
                value,
                limit,
                unit,
            });
        }
    }
    Ok(())
}

/// The model's command for a message, or why it is refused. Every field is
/// checked whatever the mode, so a message with a NaN anywhere is refused.
/// The model is vertical: only the z components act (see [`lateral`]).
pub fn validate(c: &ApproachCommand) -> Result<Command, CommandError> {
    if c.mode > ApproachCommand::MODE_COAST {
        return Err(CommandError::UnknownMode(c.mode));
    }
    check(
        topics::APPROACH_CMD,
        &[
            ("velocity_mps.x", c.velocity_mps.x, MAX_SPEED_MPS, "m/s"),
            ("velocity_mps.y", c.velocity_mps.y, MAX_SPEED_MPS, "m/s"),
            ("velocity_mps.z", c.velocity_mps.z, MAX_SPEED_MPS, "m/s"),
            ("force_n.x", c.force_n.x, MAX_FORCE_N, "N"),
            ("force_n.y", c.force_n.y, MAX_FORCE_N, "N"),
            ("force_n.z", c.force_n.z, MAX_FORCE_N, "N"),
        ],
    )?;
    Ok(match c.mode {
        ApproachCommand::MODE_VELOCITY => Command::Velocity(c.velocity_mps.z),
        ApproachCommand::MODE_FORCE => Command::Force(c.force_n.z),
        _ => Command::Coast,
    })
}

/// A velocity hold from a TwistStamped (`twist.linear.z`, m/s, z up in the
/// surface frame), or why it is refused.
pub fn validate_twist(c: &TwistStamped) -> Result<Command, CommandError> {
    let (l, a) = (&c.twist.linear, &c.twist.angular);
    check(
        topics::CMD_VEL,
        &[
            ("twist.linear.x", l.x, MAX_SPEED_MPS, "m/s"),
            ("twist.linear.y", l.y, MAX_SPEED_MPS, "m/s"),
            ("twist.linear.z", l.z, MAX_SPEED_MPS, "m/s"),
            ("twist.angular.x", a.x, MAX_RATE_RADPS, "rad/s"),
            ("twist.angular.y", a.y, MAX_RATE_RADPS, "rad/s"),
            ("twist.angular.z", a.z, MAX_RATE_RADPS, "rad/s"),
        ],
    )?;
    Ok(Command::Velocity(l.z))
}

/// A thrust from a WrenchStamped (`wrench.force.z`, N, z up), or why it is
/// refused.
pub fn validate_wrench(c: &WrenchStamped) -> Result<Command, CommandError> {
    let (f, t) = (&c.wrench.force, &c.wrench.torque);
    check(
        topics::CMD_THRUST,
        &[
            ("wrench.force.x", f.x, MAX_FORCE_N, "N"),
            ("wrench.force.y", f.y, MAX_FORCE_N, "N"),
            ("wrench.force.z", f.z, MAX_FORCE_N, "N"),
            ("wrench.torque.x", t.x, MAX_TORQUE_NM, "N m"),
            ("wrench.torque.y", t.y, MAX_TORQUE_NM, "N m"),
            ("wrench.torque.z", t.z, MAX_TORQUE_NM, "N m"),
        ],
    )?;
    Ok(Command::Force(f.z))
}

/// The lateral components a command asks for that the vertical model ignores.
pub fn lateral(c: &ApproachCommand) -> Option<&'static str> {
    match c.mode {
        ApproachCommand::MODE_VELOCITY if c.velocity_mps.x != 0.0 || c.velocity_mps.y != 0.0 => {
            Some("velocity_mps.x/y")
        }
        ApproachCommand::MODE_FORCE if c.force_n.x != 0.0 || c.force_n.y != 0.0 => {
            Some("force_n.x/y")
        }
        _ => None,
    }
}

/// What of a TwistStamped the vertical model ignores.
pub fn lateral_twist(c: &TwistStamped) -> Option<&'static str> {
    let (l, a) = (&c.twist.linear, &c.twist.angular);
    (l.x != 0.0 || l.y != 0.0 || a.x != 0.0 || a.y != 0.0 || a.z != 0.0)
        .then_some("twist.linear.x/y and twist.angular")
}

/// What of a WrenchStamped the vertical model ignores.
pub fn lateral_wrench(c: &WrenchStamped) -> Option<&'static str> {
    let (f, t) = (&c.wrench.force, &c.wrench.torque);
    (f.x != 0.0 || f.y != 0.0 || t.x != 0.0 || t.y != 0.0 || t.z != 0.0)
        .then_some("wrench.force.x/y and wrench.torque")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::msgs::Vector3;

    fn cmd(mode: u8, v: [f64; 3], f: [f64; 3]) -> ApproachCommand {
        ApproachCommand {
            mode,
            velocity_mps: Vector3 {
                x: v[0],
                y: v[1],
                z: v[2],
            },
            force_n: Vector3 {
                x: f[0],
                y: f[1],
                z: f[2],
            },
            ..Default::default()
        }
    }

    #[test]
    fn good_commands_map_to_the_model() {
        assert_eq!(
            validate(&cmd(0, [0.0, 0.0, -0.1], [0.0; 3])),
            Ok(Command::Velocity(-0.1))
        );
        assert_eq!(
            validate(&cmd(1, [0.0; 3], [0.0, 0.0, 40.0])),
            Ok(Command::Force(40.0))
        );
        assert_eq!(validate(&cmd(2, [0.0; 3], [0.0; 3])), Ok(Command::Coast));
        // the limits themselves are accepted
        assert!(validate(&cmd(0, [0.0, 0.0, -MAX_SPEED_MPS], [0.0; 3])).is_ok());
        assert!(validate(&cmd(1, [0.0; 3], [0.0, 0.0, MAX_FORCE_N])).is_ok());
    }

    #[test]
    fn bad_commands_name_the_field() {
        let e = validate(&cmd(0, [0.0, 0.0, f64::NAN], [0.0; 3])).unwrap_err();
        assert!(matches!(
            e,
            CommandError::NonFinite {
                field: "velocity_mps.z",
                ..
            }
        ));
        assert!(e.to_string().contains("`velocity_mps.z` is NaN"), "{e}");
        // a NaN in the field the mode does not use is refused too
        let e = validate(&cmd(0, [0.0; 3], [f64::INFINITY, 0.0, 0.0])).unwrap_err();
        assert!(e.to_string().contains("`force_n.x` is inf"), "{e}");
        let e = validate(&cmd(1, [0.0; 3], [0.0, 0.0, -f64::INFINITY])).unwrap_err();
        assert!(matches!(
            e,
            CommandError::NonFinite {
                field: "force_n.z",
                ..
            }
        ));
        let e = validate(&cmd(3, [0.0; 3], [0.0; 3])).unwrap_err();
        assert_eq!(e, CommandError::UnknownMode(3));
        assert!(e.to_string().contains("`mode` is 3"), "{e}");
        let e = validate(&cmd(1, [0.0; 3], [0.0, 0.0, 1e9])).unwrap_err();
        assert!(e.to_string().contains("`force_n.z` is 1000000000"), "{e}");
        let e = validate(&cmd(0, [0.0, -5.5, 0.0], [0.0; 3])).unwrap_err();
        assert!(matches!(
            e,
            CommandError::TooLarge {
                field: "velocity_mps.y",
                ..
            }
        ));
        // the mode is checked first: an unknown mode with NaN says "mode"
        let e = validate(&cmd(200, [f64::NAN; 3], [0.0; 3])).unwrap_err();
        assert_eq!(e, CommandError::UnknownMode(200));
    }

    #[test]
    fn standard_commands_map_to_the_model_and_name_their_fields() {
        use crate::record::msgs::{Twist, Wrench};
        let tw = |l: [f64; 3], a: [f64; 3]| TwistStamped {
            twist: Twist {
                linear: Vector3 {
                    x: l[0],
                    y: l[1],
                    z: l[2],
                },
                angular: Vector3 {
                    x: a[0],
                    y: a[1],
                    z: a[2],
                },
            },
            ..Default::default()
        };
        let wr = |f: [f64; 3], t: [f64; 3]| WrenchStamped {
            wrench: Wrench {
                force: Vector3 {
                    x: f[0],
                    y: f[1],
                    z: f[2],
                },
                torque: Vector3 {
                    x: t[0],
                    y: t[1],
                    z: t[2],
                },
            },
            ..Default::default()
        };
        assert_eq!(
            validate_twist(&tw([0.0, 0.0, 0.2], [0.0; 3])),
            Ok(Command::Velocity(0.2))
        );
        assert_eq!(
            validate_wrench(&wr([0.0, 0.0, 30.0], [0.0; 3])),
            Ok(Command::Force(30.0))
        );
        let e = validate_twist(&tw([0.0, 0.0, f64::NAN], [0.0; 3])).unwrap_err();
        assert_eq!(
            e.to_string(),
            "/spacecraft/cmd_vel: `twist.linear.z` is NaN, not a finite number; command rejected"
        );
        let e = validate_twist(&tw([0.0; 3], [0.0, 11.0, 0.0])).unwrap_err();
        assert!(e.to_string().contains("`twist.angular.y` is 11"), "{e}");
        let e = validate_wrench(&wr([0.0, 0.0, 1e9], [0.0; 3])).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/spacecraft/cmd_thrust: `wrench.force.z` is 1000000000"),
            "{e}"
        );
        let e = validate_wrench(&wr([0.0; 3], [f64::INFINITY, 0.0, 0.0])).unwrap_err();
        assert!(e.to_string().contains("`wrench.torque.x` is inf"), "{e}");
        assert_eq!(lateral_twist(&tw([0.0, 0.0, 0.2], [0.0; 3])), None);
        assert!(lateral_twist(&tw([0.0, 0.0, 0.2], [0.0, 0.0, 0.1])).is_some());
        assert_eq!(lateral_wrench(&wr([0.0, 0.0, 9.0], [0.0; 3])), None);
        assert!(lateral_wrench(&wr([1.0, 0.0, 9.0], [0.0; 3])).is_some());
    }

    #[test]
    fn lateral_components_are_reported() {
        assert_eq!(
            lateral(&cmd(0, [0.1, 0.0, 0.0], [0.0; 3])),
            Some("velocity_mps.x/y")
        );
        assert_eq!(lateral(&cmd(1, [0.1, 0.0, 0.0], [0.0; 3])), None);
        assert_eq!(
            lateral(&cmd(1, [0.0; 3], [0.0, 2.0, 1.0])),
            Some("force_n.x/y")
        );
        assert_eq!(lateral(&cmd(2, [1.0; 3], [1.0; 3])), None);
    }
}
