//! Repository checks run as tests.
