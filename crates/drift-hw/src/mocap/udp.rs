//! Motion-capture reception over UDP (work in progress).
