//! The integration tests, one binary (as parry keeps them): each module
//! is the test file of one part of the twin, `common` their shared helpers.
//! One binary links rapier, rerun and arrow once instead of once a file.

mod common;

mod accuracy;
mod architecture;
mod calibration;
mod campaign;
mod cli;
mod collision;
mod corpus;
mod docs;
mod fragile;
mod frames;
mod fuzz;
mod imaging;
mod inputs;
mod kinematics;
mod library;
mod model;
mod outputs;
mod reach;
mod record;
mod rom;
mod schedule;
mod serve;
mod sim;
mod slicer;
mod standalone;
mod sweep;
mod tissue;
mod traps;
mod units;
mod viewer;
