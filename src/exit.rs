//! Mapping of failures to the documented exit codes.

pub const SUCCESS: i32 = 0;
pub const MISSION_FAILED: i32 = 1;
pub const BAD_INPUT: i32 = 2;
pub const INTERNAL: i32 = 3;
/// A role process (not a user command): a foreign process holds one of its publisher slots
/// or created one of its topics with other settings. The launcher ends the run (exit 3)
/// instead of restarting the role into the same wall.
pub const FOREIGN_WRITER: i32 = 4;

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct Failure {
    pub code: i32,
    pub error: anyhow::Error,
}

impl Failure {
    pub fn bad_input(e: impl Into<anyhow::Error>) -> Failure {
        Failure {
            code: BAD_INPUT,
            error: e.into(),
        }
    }
    pub fn internal(e: impl Into<anyhow::Error>) -> Failure {
        Failure {
            code: INTERNAL,
            error: e.into(),
        }
    }
}

/// `v` as pretty JSON on stdout (the `--json` output of every command).
pub fn print_json(v: &impl serde::Serialize) -> Result<(), Failure> {
    println!(
        "{}",
        serde_json::to_string_pretty(v).map_err(Failure::internal)?
    );
    Ok(())
}

/// Anything not classified explicitly is an internal failure.
impl From<anyhow::Error> for Failure {
    fn from(error: anyhow::Error) -> Failure {
        Failure {
            code: INTERNAL,
            error,
        }
    }
}

impl From<shared_types::MissionError> for Failure {
    fn from(e: shared_types::MissionError) -> Failure {
        Failure::bad_input(e)
    }
}

pub type CmdResult = Result<i32, Failure>;
