//! The package's integration tests, one binary for all of them: each file beside this one is a
//! module of it (a test's name starts with its file's, `site::…`), and `common/` holds what they
//! share. One binary links iceoryx2, zenoh and the rest once instead of twenty times.

mod common;

mod bench;
mod cli;
mod clients_doc;
mod drivers;
mod faults;
mod interrupted;
mod intrusion;
mod mcap;
mod model_cmd;
mod mujoco;
mod netns;
mod outside;
mod paper;
mod passivity;
mod pd;
mod pinocchio;
mod realtime;
mod run;
mod site;
mod site_refusals;
mod sweep;
mod top;
mod walls;
