//! Serial transport to the VESC (work in progress).
