//! Batches scans and runs them on a backend.
