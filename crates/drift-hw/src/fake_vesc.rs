//! A fake VESC speaking the serial protocol (work in progress).
