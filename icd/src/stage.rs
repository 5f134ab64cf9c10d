//! The processes of the graph (DESIGN §1). Their names are the executable names
//! (`hexad-<name>`), the `process` field of reports and scenario process faults.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[repr(u32)]
pub enum Stage {
    SensorEmulator = 1,
    Compensator = 2,
    FdiWeigher = 3,
    Calibrator = 4,
    Navigator = 5,
    Supervisor = 6,
}

impl Stage {
    /// The stages the supervisor launches, upstream first.
    pub const GRAPH: [Stage; 5] = [Stage::SensorEmulator, Stage::Compensator, Stage::FdiWeigher, Stage::Calibrator, Stage::Navigator];

    pub fn name(self) -> &'static str {
        match self {
            Stage::SensorEmulator => "sensor-emulator",
            Stage::Compensator => "compensator",
            Stage::FdiWeigher => "fdi-weigher",
            Stage::Calibrator => "calibrator",
            Stage::Navigator => "navigator",
            Stage::Supervisor => "supervisor",
        }
    }

    /// Executable name of the stage's thin binary.
    pub fn executable(self) -> String {
        format!("hexad-{}", self.name())
    }

    pub fn from_name(name: &str) -> Option<Stage> {
        Stage::GRAPH.into_iter().chain([Stage::Supervisor]).find(|s| s.name() == name)
    }

    pub fn from_code(code: u32) -> Option<Stage> {
        Stage::GRAPH.into_iter().chain([Stage::Supervisor]).find(|s| *s as u32 == code)
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_codes_round_trip() {
        // The executable the supervisor starts for a stage is `hexad-<name>` (Cargo's bins).
        assert_eq!(Stage::FdiWeigher.executable(), "hexad-fdi-weigher");
        for s in Stage::GRAPH.into_iter().chain([Stage::Supervisor]) {
            assert_eq!(Stage::from_name(s.name()), Some(s));
            assert_eq!(Stage::from_code(s as u32), Some(s));
        }
        assert_eq!(Stage::from_name("gyro"), None);
        // Logs and messages say a stage by its name.
        assert_eq!(format!("{} and {}", Stage::FdiWeigher, Stage::Supervisor), "fdi-weigher and supervisor");
    }
}
