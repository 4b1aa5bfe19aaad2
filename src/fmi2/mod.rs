//! The FMI 2.0 Co-Simulation layer: the C ABI an importer loads, built on the solver without
//! doing any physics itself.
//!
//! - `types`: the FMI C types, written out (no C headers needed to build).
//! - `state`: the state machine, one table of which calls each state allows.
//! - `variables`: value references generated from the case.
//! - `model_description`: `modelDescription.xml` and the GUID.
//! - `location`: `fmuResourceLocation` URIs to folders, for POSIX and Windows paths.
//! - `instance`: one instance, mapping variables to solver operations.
//! - `fmu_state`: serialised FMU states with a checked header.
//! - `exports`: the 34 exported functions, thin.
//! - `package`: writes the `.fmu` archive.

pub mod exports;
pub mod fmu_state;
pub mod instance;
pub mod location;
pub mod model_description;
pub mod package;
pub mod state;
pub mod surface_maps;
pub mod types;
pub mod variables;
