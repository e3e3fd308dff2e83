//! Integration tests of the models crate: one module per problem class.

mod controller;
mod controller_reference;
mod fit_recovery;
mod sim;
mod thesis;
