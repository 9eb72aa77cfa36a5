//! Checking a GNC command before it reaches the model: a pure function, so
//! the rules are tested without DDS.

use crate::model::Command;
use crate::record::msgs::ApproachCommand;

/// Largest accepted speed component, m/s: ten times the OSIRIS-REx TAG
/// approach (0.1 m/s) and back-away (0.4 m/s) speeds allow, and more.
pub const MAX_SPEED_MPS: f64 = 5.0;
/// Largest accepted force component, N: several times the lander's
/// thrusters (OSIRIS-REx: 4 x 265 N main engines).
pub const MAX_FORCE_N: f64 = 5000.0;

/// Why a command was rejected; each names the message field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    #[error("/tag/approach_cmd: `{field}` is {value}, not a finite number; command rejected")]
    NonFinite { field: &'static str, value: f64 },
    #[error("/tag/approach_cmd: `mode` is {0}, not MODE_VELOCITY (0), MODE_FORCE (1) or MODE_COAST (2); command rejected")]
    UnknownMode(u8),
    #[error("/tag/approach_cmd: `{field}` is {value}, beyond the accepted +-{limit} ({unit}); command rejected")]
    TooLarge {
        field: &'static str,
        value: f64,
        limit: f64,
        unit: &'static str,
    },
}

/// The model's command for a message, or why it is refused. Every field is
/// checked whatever the mode, so a message with a NaN anywhere is refused.
/// The model is vertical: only the z components act (see [`lateral`]).
pub fn validate(c: &ApproachCommand) -> Result<Command, CommandError> {
    let fields = [
        ("velocity_mps.x", c.velocity_mps.x, MAX_SPEED_MPS, "m/s"),
        ("velocity_mps.y", c.velocity_mps.y, MAX_SPEED_MPS, "m/s"),
        ("velocity_mps.z", c.velocity_mps.z, MAX_SPEED_MPS, "m/s"),
        ("force_n.x", c.force_n.x, MAX_FORCE_N, "N"),
        ("force_n.y", c.force_n.y, MAX_FORCE_N, "N"),
        ("force_n.z", c.force_n.z, MAX_FORCE_N, "N"),
    ];
    if c.mode > ApproachCommand::MODE_COAST {
        return Err(CommandError::UnknownMode(c.mode));
    }
    for (field, value, limit, unit) in fields {
        if !value.is_finite() {
            return Err(CommandError::NonFinite { field, value });
        }
        if value.abs() > limit {
            return Err(CommandError::TooLarge {
                field,
                value,
                limit,
                unit,
            });
        }
    }
    Ok(match c.mode {
        ApproachCommand::MODE_VELOCITY => Command::Velocity(c.velocity_mps.z),
        ApproachCommand::MODE_FORCE => Command::Force(c.force_n.z),
        _ => Command::Coast,
    })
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
