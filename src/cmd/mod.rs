//! One module per subcommand; each opens with its usage text.
pub mod check;
pub mod eval;
pub mod label;
pub mod preprocess;
pub mod schema;
