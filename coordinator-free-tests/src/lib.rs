//! placeholder: built in its own issue
