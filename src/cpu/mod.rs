//! CPU twins of the GPU stages.
