//! Shared state of the server.
