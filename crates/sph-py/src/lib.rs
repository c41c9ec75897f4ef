//! placeholder: the Python bindings are being written
